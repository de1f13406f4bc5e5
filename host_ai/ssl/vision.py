"""SSL-Vision in: wrapper packets (detection frames and geometry) decoded, their times mapped to
our clock, and fed to the tracker, one camera frame at a time.

Clock mapping. A detection frame's `t_capture` and `t_sent` are seconds on the vision host's
clock, not ours. The frame's capture time on our clock is

    t_capture_local = t_receive - (t_sent - t_capture) - transmission_delay_s

(the vision's own processing time taken off the receive time, and the network's delay, a
setting: about 0.1 ms on a switch). Where a frame carries `t_capture_camera` (the camera's own
capture stamp, free of the host's scheduling jitter), the capture time is that stamp plus the
median, over the camera's last `offset_window` frames, of the difference between the mapped
capture time and the stamp: one offset per camera, robust to the odd late datagram.

Per camera: frames whose capture time (the vision host's: our mapped time cannot tell a datagram
that was delayed) does not move forward for that camera are dropped (a frame out of order, a
duplicate); a frame-number jump backwards by more than `restart_frames` (a
restarted vision) resets the camera's clock offset and order; cameras outside the whitelist are
ignored. Each camera's frame is one update of the tracker at that frame's capture time; the
tracker keys robots by colour and id, so a robot two cameras see at a seam is one robot, and
within one frame a duplicate detection of the same robot keeps only the most confident.

Geometry goes into the one field definition (host_ai.field.Field, mm -> m), and the two-phase
ball model's parameters, when the packet has them, into the tracker's ball model.

Bad input is counted and skipped, never fatal: bytes protobuf cannot parse (`malformed`, a
truncated datagram among them), a packet missing a required field (`missing_fields`), a frame
the tracker refuses (`rejected`: a non-finite value, a robot id out of range).
"""

from __future__ import annotations

import math
import statistics
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from typing import Any

from google.protobuf.message import DecodeError

from host_ai.field import Field
from host_ai.ssl.proto.vision.ssl_vision_wrapper_pb2 import SSL_WrapperPacket
from host_ai.ssl.udp import UdpUrl, open_receiver, read_all
from host_ai.world.ball_model import BallModel
from host_ai.world.tracker import (
    MM_PER_M,
    BallDetection,
    RobotDetection,
    Tracker,
    VisionFrame,
    VisionInputError,
)

VISION_GROUP = "224.5.23.2"
VISION_PORT = 10006
"""Real SSL-Vision's stream; the legacy one is 10005."""
SIMULATED_VISION_PORT = 10020
"""grSim's and the ER-Force simulator's vision (listening on 10006 against a simulator is the
classic misconfiguration)."""


@dataclass
class CameraStats:
    """One camera's figures, as `host-ai watch` shows them."""

    camera_id: int
    frames: int = 0
    dropped_out_of_order: int = 0
    last_frame_number: int | None = None
    last_capture_s: float | None = None
    """The last frame's capture time on our clock."""
    last_vision_capture_s: float | None = None
    """The last frame's capture time on the vision host's clock (what frame order is judged by)."""
    latencies_s: deque = field(default_factory=lambda: deque(maxlen=60))
    """Receive minus capture time (our clock) of the camera's last frames."""
    balls: int = 0
    robots_yellow: int = 0
    robots_blue: int = 0
    receive_times_s: deque = field(default_factory=lambda: deque(maxlen=120))
    offsets_s: deque = field(default_factory=lambda: deque(maxlen=60))

    @property
    def latency_s(self) -> float | None:
        """The median of the last frames' receive minus capture time: the vision's processing
        plus the transmission delay (a single frame's also holds this machine's jitter)."""
        return statistics.median(self.latencies_s) if self.latencies_s else None

    @property
    def rate_hz(self) -> float | None:
        """Frames per second over the last receive times (None before two frames)."""
        times = self.receive_times_s
        if len(times) < 2 or times[-1] <= times[0]:
            return None
        return (len(times) - 1) / (times[-1] - times[0])

    def as_dict(self) -> dict[str, Any]:
        return {
            "camera_id": self.camera_id, "frames": self.frames, "rate_hz": self.rate_hz,
            "latency_ms": None if self.latency_s is None else 1e3 * self.latency_s,
            "dropped_out_of_order": self.dropped_out_of_order, "balls": self.balls,
            "robots_yellow": self.robots_yellow, "robots_blue": self.robots_blue,
        }


@dataclass
class VisionCounters:
    packets: int = 0
    detections: int = 0
    geometries: int = 0
    malformed: int = 0
    missing_fields: int = 0
    rejected: int = 0
    ignored_cameras: int = 0


def field_from_geometry(geometry: Any, base: Field | None = None) -> Field:
    """The Field an SSL_GeometryFieldSize describes (mm -> m); settings the packet leaves out
    keep `base`'s (default: the rules' Division A field)."""
    base = base or Field()
    size = geometry.field
    values = {
        "length_m": size.field_length / MM_PER_M,
        "width_m": size.field_width / MM_PER_M,
        "goal_width_m": size.goal_width / MM_PER_M,
        "goal_depth_m": size.goal_depth / MM_PER_M,
        "boundary_m": size.boundary_width / MM_PER_M,
    }
    optional = {
        "penalty_area_width": "defense_width_m", "penalty_area_depth": "defense_depth_m",
        "ball_radius": "ball_radius_m", "max_robot_radius": "robot_radius_m",
    }
    for name, ours in optional.items():
        if size.HasField(name):
            values[ours] = getattr(size, name) / MM_PER_M
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0.0):
            raise VisionInputError(f"geometry: {name} must be > 0, got {value}")
    return replace(base, **values)


def geometry_from_field(field: Field, ball_model: BallModel | None = None) -> Any:
    """The SSL_GeometryData describing `field` (m -> mm) and the two-phase ball model: what a
    simulator publishing SSL-Vision sends (field_from_geometry reads it back)."""
    packet = SSL_WrapperPacket()
    size = packet.geometry.field
    size.field_length, size.field_width = round(field.length_m * MM_PER_M), round(field.width_m * MM_PER_M)
    size.goal_width, size.goal_depth = round(field.goal_width_m * MM_PER_M), round(field.goal_depth_m * MM_PER_M)
    size.boundary_width = round(field.boundary_m * MM_PER_M)
    size.penalty_area_depth = round(field.defense_depth_m * MM_PER_M)
    size.penalty_area_width = round(field.defense_width_m * MM_PER_M)
    size.ball_radius, size.max_robot_radius = field.ball_radius_m * MM_PER_M, field.robot_radius_m * MM_PER_M
    if ball_model is not None:
        model = packet.geometry.models.straight_two_phase
        model.acc_slide, model.acc_roll = -ball_model.slide_decel_m_s2, -ball_model.roll_decel_m_s2
        model.k_switch = ball_model.switch_ratio
    return packet.geometry


def ball_model_from_geometry(geometry: Any, base: BallModel | None = None) -> BallModel | None:
    """The two-phase ball model of the packet's `models.straight_two_phase` (accelerations in
    m/s^2, negative as SSL-Vision sends them; k_switch the fraction of the kick speed where the
    ball starts to roll), or None when the packet has none."""
    if not (geometry.HasField("models") and geometry.models.HasField("straight_two_phase")):
        return None
    model = geometry.models.straight_two_phase
    slide, roll, switch = abs(model.acc_slide), abs(model.acc_roll), model.k_switch
    if not all(math.isfinite(v) for v in (slide, roll, switch)) or slide <= 0 or roll <= 0 or not 0 < switch < 1:
        raise VisionInputError(f"geometry: unusable ball model {slide}, {roll}, {switch}")
    return replace(base or BallModel(), slide_decel_m_s2=slide, roll_decel_m_s2=roll, switch_ratio=switch)


class VisionInput:
    """Wrapper packets (bytes) and their receive times in; tracker updates out.

    `cameras`: the whitelist
    (None: every camera). `on_geometry(field, ball_model)` is called when a geometry packet
    changes the field or the ball model.
    """

    def __init__(
        self,
        tracker: Tracker,
        cameras: Iterable[int] | None = None,
        transmission_delay_s: float = 0.0,
        offset_window: int = 60,
        restart_frames: int = 1000,
        on_geometry: Callable[[Field, BallModel | None], None] | None = None,
    ) -> None:
        if not (math.isfinite(transmission_delay_s) and transmission_delay_s >= 0.0):
            raise ValueError(f"transmission delay must be a finite time >= 0, got {transmission_delay_s}")
        self.tracker = tracker
        self.cameras = None if cameras is None else frozenset(cameras)
        self.transmission_delay_s = transmission_delay_s
        self.offset_window = offset_window
        self.restart_frames = restart_frames
        self.on_geometry = on_geometry
        self.field: Field | None = None
        self.ball_model: BallModel | None = None
        self.counters = VisionCounters()
        self.camera: dict[int, CameraStats] = {}
        self.last_frames: dict[int, VisionFrame] = {}

    def feed(self, data: bytes, t_receive_s: float) -> VisionFrame | None:
        """One datagram received at `t_receive_s` (our clock); the frame given to the tracker,
        if the packet held one it accepted."""
        self.counters.packets += 1
        packet = SSL_WrapperPacket()
        try:
            packet.MergeFromString(data)
        except (DecodeError, ValueError):
            self.counters.malformed += 1
            return None
        if not packet.IsInitialized():
            self.counters.missing_fields += 1
            return None
        if packet.HasField("geometry"):
            self._geometry(packet.geometry)
        if packet.HasField("detection"):
            return self._detection(packet.detection, t_receive_s)
        return None

    def _geometry(self, geometry: Any) -> None:
        self.counters.geometries += 1
        try:
            new_field = field_from_geometry(geometry, self.field)
            model = ball_model_from_geometry(geometry, self.ball_model)
        except VisionInputError:
            self.counters.rejected += 1
            return
        if new_field == self.field and model == self.ball_model:
            return
        self.field = new_field
        self.ball_model = model or self.ball_model
        self.tracker.field = new_field
        if model is not None:
            self.tracker.ball_model = model
        if self.on_geometry is not None:
            self.on_geometry(new_field, model)

    def capture_time_s(self, frame: Any, t_receive_s: float, stats: CameraStats) -> float:
        """The frame's capture time on our clock (the mapping of this module's docstring)."""
        local = t_receive_s - (frame.t_sent - frame.t_capture) - self.transmission_delay_s
        if not frame.HasField("t_capture_camera"):
            return local
        stats.offsets_s.append(local - frame.t_capture_camera)
        return frame.t_capture_camera + statistics.median(stats.offsets_s)

    def _detection(self, frame: Any, t_receive_s: float) -> VisionFrame | None:
        self.counters.detections += 1
        camera_id = frame.camera_id
        if self.cameras is not None and camera_id not in self.cameras:
            self.counters.ignored_cameras += 1
            return None
        values = (frame.t_capture, frame.t_sent, t_receive_s)
        if not all(math.isfinite(v) for v in values) or frame.t_sent < frame.t_capture:
            self.counters.rejected += 1
            return None
        stats = self.camera.get(camera_id)
        if stats is None:
            stats = self.camera[camera_id] = CameraStats(camera_id, offsets_s=deque(maxlen=self.offset_window),
                                                         latencies_s=deque(maxlen=self.offset_window))
        last = stats.last_frame_number
        if last is not None and frame.frame_number + self.restart_frames < last:
            stats.offsets_s.clear()  # the vision restarted: its clock and numbering begin anew
            stats.last_vision_capture_s = None
        if stats.last_vision_capture_s is not None and frame.t_capture <= stats.last_vision_capture_s:
            stats.dropped_out_of_order += 1
            return None
        t_capture = self.capture_time_s(frame, t_receive_s, stats)
        vision_frame = VisionFrame(
            t_capture_s=min(t_capture, t_receive_s),
            camera_id=camera_id,
            balls=tuple(BallDetection(b.x, b.y, b.confidence) for b in frame.balls),
            robots_yellow=_robots(frame.robots_yellow),
            robots_blue=_robots(frame.robots_blue),
        )
        try:
            self.tracker.update(vision_frame, t_receive_s)
        except VisionInputError:
            self.counters.rejected += 1
            return None
        stats.frames += 1
        stats.last_frame_number = frame.frame_number
        stats.last_capture_s = t_capture
        stats.last_vision_capture_s = frame.t_capture
        stats.latencies_s.append(t_receive_s - vision_frame.t_capture_s)
        stats.receive_times_s.append(t_receive_s)
        stats.balls = len(vision_frame.balls)
        stats.robots_yellow = len(vision_frame.robots_yellow)
        stats.robots_blue = len(vision_frame.robots_blue)
        self.last_frames[camera_id] = vision_frame
        return vision_frame

    def robots_seen(self) -> dict[str, set[int]]:
        """The robot ids of each colour in the cameras' latest frames, merged (a robot two
        cameras see is counted once)."""
        seen: dict[str, set[int]] = {"yellow": set(), "blue": set()}
        for frame in self.last_frames.values():
            seen["yellow"].update(d.robot_id for d in frame.robots_yellow)
            seen["blue"].update(d.robot_id for d in frame.robots_blue)
        return seen


def _robots(detections: Any) -> tuple[RobotDetection, ...]:
    """A camera's robots of one colour; a robot without an id cannot be tracked and is left
    out, and of two detections of one id the more confident stays."""
    best: dict[int, Any] = {}
    for d in detections:
        if not d.HasField("robot_id"):
            continue
        kept = best.get(d.robot_id)
        if kept is None or d.confidence > kept.confidence:
            best[d.robot_id] = d
    return tuple(RobotDetection(d.robot_id, d.x, d.y, d.orientation, d.confidence) for d in best.values())


class VisionReceiver:
    """The socket of a vision stream feeding a VisionInput; `poll(timeout_s)` reads what has
    arrived, each datagram stamped with `clock()` as it is read."""

    def __init__(self, url: UdpUrl, vision: VisionInput, clock: Callable[[], float] = time.monotonic) -> None:
        self.url = url
        self.vision = vision
        self.clock = clock
        self.sock = open_receiver(url)

    def fileno(self) -> int:
        return self.sock.fileno()

    def read(self) -> list[VisionFrame]:
        """The datagrams waiting now, fed in arrival order; the frames the tracker took."""
        frames = []
        for data in read_all(self.sock):
            frame = self.vision.feed(data, self.clock())
            if frame is not None:
                frames.append(frame)
        return frames

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> VisionReceiver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
