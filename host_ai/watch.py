"""`host-ai watch`: what a team runs when setting up at a venue, to see that vision and the
referee reach its machine: each camera's frame rate and latency, its ball and robot counts, the
tracked ball, every robot, and the referee's stage, command and score. `Watch.snapshot()` is the
same as data (`--json`); with `--view` the same goes to the browser (view.server): the tracked
ball and robots on the field, the referee's stage, command and score, each camera's figures.

It only listens: nothing is sent, no robot is driven.
"""

from __future__ import annotations

import math
import select
import time
from collections.abc import Callable
from typing import Any

from host_ai.ssl.referee import RefereeInput, RefereeReceiver
from host_ai.ssl.udp import UdpUrl
from host_ai.ssl.vision import VisionInput, VisionReceiver
from host_ai.world.tracker import Tracker, TrackerConfig
from view import state as vs
from view.server import ViewServer


def _round(values: Any, digits: int = 3) -> list[float]:
    return [round(float(v), digits) for v in values]


class Watch:
    def __init__(self, vision_url: UdpUrl, referee_url: UdpUrl | None = None, team: str = "yellow",
                 cameras: tuple[int, ...] | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        # no prediction: the tracked world at the last frame's receive time
        self.tracker = Tracker(TrackerConfig(our_color=team, command_latency_s=0.0))
        self.vision = VisionInput(self.tracker, cameras=cameras)
        self.referee = RefereeInput(team, self.tracker)
        self.vision_rx: VisionReceiver | None = None
        self.referee_rx: RefereeReceiver | None = None
        try:
            self.vision_rx = VisionReceiver(vision_url, self.vision, clock)
            if referee_url is not None:
                self.referee_rx = RefereeReceiver(referee_url, self.referee, clock)
        except BaseException:
            self.close()
            raise
        self.started_s = clock()
        self.view: ViewServer | None = None
        """The live view to feed (sampled as it wants, after each step of run)."""

    def step(self, timeout_s: float) -> None:
        sources = [s for s in (self.vision_rx, self.referee_rx) if s is not None]
        for source in select.select(sources, [], [], max(0.0, timeout_s))[0]:
            source.read()

    def snapshot(self) -> dict[str, Any]:
        world = self.tracker.state()
        ball = None
        if world.ball is not None:
            ball = {"pos_m": _round(world.ball.pos_m), "vel_m_s": _round(world.ball.vel_m_s),
                    "seen_age_s": round(world.ball.seen_age_s, 3)}

        def robots(group: dict) -> list[dict[str, Any]]:
            return [{"id": r.robot_id, "pos_m": _round(r.pos_m), "heading_rad": round(r.heading_rad, 3),
                     "vel_m_s": _round(r.vel_m_s)} for _, r in sorted(group.items())]

        referee = self.referee.state
        return {
            "listened_s": round(self.clock() - self.started_s, 3),
            "cameras": [c.as_dict() for _, c in sorted(self.vision.camera.items())],
            "vision": vars(self.vision.counters),
            "field_m": None if self.vision.field is None else [self.vision.field.length_m, self.vision.field.width_m],
            "ball": ball,
            "robots": {"ours": robots(world.ours), "theirs": robots(world.theirs)},
            "referee": None if referee is None else referee.as_dict(),
            "referee_counters": vars(self.referee.counters),
        }

    def render(self) -> str:
        snap = self.snapshot()
        lines = [f"listening {snap['listened_s']:.1f} s; vision packets {snap['vision']['packets']} "
                 f"(bad {snap['vision']['malformed'] + snap['vision']['missing_fields']}, "
                 f"rejected {snap['vision']['rejected']}); field "
                 + ("unknown" if snap["field_m"] is None else f"{snap['field_m'][0]:g} x {snap['field_m'][1]:g} m")]
        if not snap["cameras"]:
            lines.append("no camera yet (a simulator sends on port 10020, SSL-Vision on 10006)")
        for c in snap["cameras"]:
            rate = "-" if c["rate_hz"] is None else f"{c['rate_hz']:.1f} Hz"
            latency = "-" if c["latency_ms"] is None else f"{c['latency_ms']:.1f} ms"
            lines.append(f"camera {c['camera_id']}: {rate}, latency {latency}, balls {c['balls']}, "
                         f"yellow {c['robots_yellow']}, blue {c['robots_blue']}, out of order {c['dropped_out_of_order']}")
        ball = snap["ball"]
        lines.append("ball: none" if ball is None else
                     f"ball: ({ball['pos_m'][0]:+.3f}, {ball['pos_m'][1]:+.3f}) m, "
                     f"({ball['vel_m_s'][0]:+.2f}, {ball['vel_m_s'][1]:+.2f}) m/s")
        lines.append(f"robots: ours {[r['id'] for r in snap['robots']['ours']]}, "
                     f"theirs {[r['id'] for r in snap['robots']['theirs']]}")
        ref = snap["referee"]
        if ref is None:
            lines.append("referee: none" if self.referee_rx is not None else "referee: not listened to")
        else:
            lines.append(f"referee: {ref['stage']} {ref['command']} (#{ref['command_counter']}), "
                         f"score {ref['ours']['name']} {ref['ours']['score']} : {ref['theirs']['score']} "
                         f"{ref['theirs']['name']}")
        return "\n".join(lines)

    def run(self, seconds: float | None, show: Callable[[str], None] | None, show_every_s: float = 1.0) -> dict[str, Any]:
        end = math.inf if seconds is None else self.started_s + seconds
        next_show = self.started_s + show_every_s
        try:
            while (now := self.clock()) < end:
                self.step(min(0.05, end - now, max(0.0, next_show - now)))
                if self.view is not None and self.view.wants_sample():
                    self.view.publish(self.view_state())
                if show is not None and self.clock() >= next_show:
                    show(self.render())
                    next_show += show_every_s
        except KeyboardInterrupt:
            pass
        finally:
            self.close()
        return self.snapshot()

    def view_state(self) -> dict[str, Any]:
        """What the live view shows of the venue's streams (view.state's state)."""
        world = self.tracker.state()
        referee = self.referee.state
        return vs.state(
            world.t_s, [vs.robot(i, r.pos_m, r.heading_rad) for i, r in sorted(world.ours.items())],
            [vs.robot(i, r.pos_m, r.heading_rad) for i, r in sorted(world.theirs.items())],
            None if world.ball is None else world.ball.pos_m, None if world.ball is None else world.ball.vel_m_s,
            cameras=[c.as_dict() for _, c in sorted(self.vision.camera.items())],
            referee=None if referee is None else {"stage": referee.stage, "command": referee.command,
                                                  "score": [referee.ours.score, referee.theirs.score]},
        )

    def close(self) -> None:
        for part in (self.vision_rx, self.referee_rx):
            if part is not None:
                part.close()
        self.vision_rx = self.referee_rx = None
