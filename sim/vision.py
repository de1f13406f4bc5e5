"""Synthetic vision for tests, benchmarks and the host-side simulator: ground truth in metres in,
SSL-Vision-like VisionFrames out (mm, Gaussian noise, random dropouts, a capture-to-receive
latency), plus a kicked-ball ground-truth path built on the two-phase ball model.

It does not model cameras' fields of view, overlap or misdetections of other objects.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from host_ai.geometry import Vec
from host_ai.world.ball_model import BallModel
from host_ai.world.tracker import MM_PER_M, BallDetection, RobotDetection, VisionFrame


@dataclass
class SyntheticVision:
    rng: np.random.Generator
    noise_sigma_m: float = 0.003
    heading_noise_rad: float = 0.01
    dropout: float = 0.1
    """Probability that one object is missing from one frame."""
    latency_s: float = 0.02
    """Capture to host receive."""

    def frame(
        self,
        t_capture_s: float,
        ball_m: Vec | None,
        yellow: Mapping[int, tuple[Vec, float]] | None = None,
        blue: Mapping[int, tuple[Vec, float]] | None = None,
    ) -> tuple[VisionFrame, float]:
        """(frame, receive time) for the true ball position and robots' (position, heading)."""
        balls = ()
        if ball_m is not None and self.rng.random() >= self.dropout:
            x, y = self._noisy_mm(ball_m)
            balls = (BallDetection(x, y),)
        return (
            VisionFrame(
                t_capture_s,
                balls=balls,
                robots_yellow=self._robots(yellow or {}),
                robots_blue=self._robots(blue or {}),
            ),
            t_capture_s + self.latency_s,
        )

    def _noisy_mm(self, pos_m: Vec) -> tuple[float, float]:
        noise = self.rng.normal(0.0, self.noise_sigma_m, 2)
        return float((pos_m[0] + noise[0]) * MM_PER_M), float((pos_m[1] + noise[1]) * MM_PER_M)

    def _robots(self, robots: Mapping[int, tuple[Vec, float]]) -> tuple[RobotDetection, ...]:
        out = []
        for robot_id, (pos, heading) in robots.items():
            if self.rng.random() < self.dropout:
                continue
            x, y = self._noisy_mm(pos)
            theta = heading + float(self.rng.normal(0.0, self.heading_noise_rad))
            out.append(RobotDetection(robot_id, x, y, math.remainder(theta, 2.0 * math.pi)))
        return tuple(out)


class KickedBallPath:
    """A free ball's true path from a start point, kicked at given times with given velocities."""

    def __init__(
        self,
        start_m: Vec,
        kicks: Sequence[tuple[float, Vec]],
        model: BallModel | None = None,
    ) -> None:
        self.model = model or BallModel()
        self._segments: list[tuple[float, np.ndarray, np.ndarray, float]] = []
        pos = np.asarray(start_m, dtype=float)
        vel = np.zeros(2)
        switch = 0.0
        t_prev = -math.inf
        for t_kick, kick_vel in sorted(kicks, key=lambda k: k[0]):
            if self._segments:
                pos, vel = self.model.predict(pos, vel, switch, t_kick - t_prev)
            vel = np.asarray(kick_vel, dtype=float)
            switch = self.model.switch_speed_m_s(float(np.hypot(*vel)))
            self._segments.append((t_kick, pos.copy(), vel.copy(), switch))
            t_prev = t_kick
        self._start = np.asarray(start_m, dtype=float)

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """True (position, velocity) at t_s."""
        current = None
        for segment in self._segments:
            if segment[0] <= t_s:
                current = segment
        if current is None:
            return self._start.copy(), np.zeros(2)
        t_kick, pos, vel, switch = current
        return self.model.predict(pos, vel, switch, t_s - t_kick)
