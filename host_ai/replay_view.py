"""`host-ai replay FILE --view`: a recorded run (`mrl-sim match --record`) in the live view, with a
time slider to scrub and play it (view.server's ReplaySource; one playhead per browser).

The frames come from host_ai.cli.load_frames, which checks them; the record holds positions,
headings, roles, planned paths and the view's panels (the Active robot's action, the game state,
the referee, the foul meter's count, the radio panel every 0.25 s), so the replay shows those.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from host_ai.field import Field
from view import state as vs
from view.server import DEFAULT_RATE_HZ, ReplaySource, ViewServer


def replay_source(frames: list[dict[str, Any]], title: str, ours: str = "yellow",
                  rate_hz: float = DEFAULT_RATE_HZ) -> ReplaySource:
    """Checked frames (load_frames) as a replay; the frames are put in time order."""
    states, radio = [], None
    for frame in sorted(frames, key=lambda f: f["t"]):
        radio = frame.get("panels", {}).get("radio", radio)
        states.append(vs.record_state(frame, radio))
    return ReplaySource(vs.hello("replay", title, Field(), ours, rate_hz), states)


def serve_replay(frames: list[dict[str, Any]], path: Path, host: str, port: int) -> ViewServer:
    """The replay's server, started (OSError if the address cannot be bound)."""
    return ViewServer(replay_source(frames, f"replay of {path.name}"), host, port).start()
