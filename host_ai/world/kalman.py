"""Kalman filters for one ball and one robot, fed with positions in metres at capture times.

The ball filter is constant-velocity with the two-phase friction of BallModel as a known input,
gates its measurements (Mahalanobis distance) and restarts itself when two consecutive outliers
agree with each other (a kick, a bounce off a robot). The robot filter is constant-velocity in
position and in heading, and also takes the body velocity the robot measures (radio feedback).

Measurements must come in time order: one older than the filter's time is refused (returns
False) rather than applied late. Choosing which detection belongs to which filter is the
tracker's job, not these classes'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from host_ai.geometry import Vec, wrap_angle
from host_ai.world.ball_model import BallModel

_H_POS = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
_H_VEL = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
_OUT_OF_ORDER_TOLERANCE_S = 1e-6


def _transition(dt_s: float) -> np.ndarray:
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt_s
    return f


def _white_accel_noise(dt_s: float, sigma_a: float) -> np.ndarray:
    """Process noise of a piecewise-constant white acceleration, per axis, for [p, v] states."""
    q = np.zeros((4, 4))
    a, b, c = dt_s**4 / 4.0, dt_s**3 / 2.0, dt_s**2
    for i in (0, 1):
        q[i, i] = a
        q[i, i + 2] = q[i + 2, i] = b
        q[i + 2, i + 2] = c
    return q * sigma_a * sigma_a


def _kalman_update(x: np.ndarray, p: np.ndarray, z: np.ndarray, h: np.ndarray, r: np.ndarray):
    y = z - h @ x
    pht = p @ h.T
    k = pht @ _inverse(h @ pht + r)
    x_new = x + k @ y
    p_new = p - k @ (h @ p)  # (I - K H) P
    return x_new, 0.5 * (p_new + p_new.T)


def _inverse(s: np.ndarray) -> np.ndarray:
    """The inverse of an innovation covariance: 1 x 1 and 2 x 2 in closed form (every update
    here), larger through numpy (its general routine costs more than the whole update)."""
    if s.shape == (1, 1):
        return 1.0 / s
    if s.shape == (2, 2):
        a, b, c, d = float(s[0, 0]), float(s[0, 1]), float(s[1, 0]), float(s[1, 1])
        det = a * d - b * c
        return np.array([[d, -b], [-c, a]]) / det
    return np.linalg.inv(s)


def _mahalanobis_sq(x: np.ndarray, p: np.ndarray, z: np.ndarray, h: np.ndarray, r: np.ndarray):
    y = z - h @ x
    s = h @ p @ h.T + r
    return float(y @ np.linalg.solve(s, y))


@dataclass(frozen=True)
class BallFilterConfig:
    measurement_sigma_m: float = 0.003
    accel_sigma_m_s2: float = 0.5
    """Process noise: how far the real ball strays from the friction model per unit time."""
    gate_sq: float = 20.0
    """Mahalanobis distance squared beyond which a detection is an outlier (2 dof)."""
    restart_speed_max_m_s: float = 10.0
    """Two consecutive outliers restart the filter if they imply a speed below this."""
    restart_velocity_sigma_m_s: float = 1.0
    stopped_speed_m_s: float = 0.05
    """Below this speed the kick speed is forgotten (the next motion is a new kick)."""
    carried_accel_sigma_m_s2: float = 6.0
    """Process noise while a robot of ours reports the ball in its dribbler (no friction model)."""
    phase_check_min_frames: int = 10
    phase_check_max_frames: int = 60
    phase_check_ratio: float = 0.5
    """A ball first seen moving is taken for one just kicked (sliding); a twin filter that takes
    it for rolling runs beside it for up to phase_check_max_frames, and after at least
    phase_check_min_frames the twin's state is adopted if its summed innovation (NIS) is below
    phase_check_ratio times the filter's own (0 frames: no twin)."""


class BallFilter:
    def __init__(
        self,
        pos_m: Vec,
        t_s: float,
        config: BallFilterConfig | None = None,
        model: BallModel | None = None,
    ) -> None:
        self.config = config or BallFilterConfig()
        self.model = model or BallModel()
        self.x = np.array([pos_m[0], pos_m[1], 0.0, 0.0], dtype=float)
        sigma = self.config.measurement_sigma_m
        self.p = np.diag([sigma**2, sigma**2, 1.0, 1.0])
        self.t_s = t_s
        self.t_seen_s = t_s
        self.kick_speed_m_s = 0.0
        self.t_kick_s: float | None = None
        """When the last kick (restart) happened, while the ball may still be sliding from it."""
        self.carried = False
        """Set by the tracker while one of our robots holds the ball."""
        self.rolling = False
        """The ball was found rolling when first seen: it rolls from its highest speed on, until
        it stops or a kick is seen."""
        self._outlier: tuple[float, np.ndarray] | None = None
        self._twin: BallFilter | None = None
        self._nis = [0.0, 0.0, 0]  # own, twin's, frames
        if self.config.phase_check_max_frames > 0:
            twin = self._copy()
            twin.rolling = True
            self._twin = twin

    @property
    def pos_m(self) -> Vec:
        return self.x[:2].copy()

    @property
    def vel_m_s(self) -> Vec:
        return self.x[2:].copy()

    @property
    def switch_speed_m_s(self) -> float:
        if self.rolling:
            return self.kick_speed_m_s
        return self.model.switch_speed_m_s(self.kick_speed_m_s)

    def predict_to(self, t_s: float) -> None:
        dt = t_s - self.t_s
        if dt <= 0.0:
            return
        speed = math.hypot(self.x[2], self.x[3])
        decel = 0.0 if self.carried else min(self.model.decel_m_s2(speed, self.switch_speed_m_s), speed / dt)
        direction = self.x[2:] / speed if speed > 1e-9 else np.zeros(2)
        f = _transition(dt)
        self.x = f @ self.x
        self.x[:2] -= 0.5 * decel * dt * dt * direction
        self.x[2:] -= decel * dt * direction
        sigma = self.config.carried_accel_sigma_m_s2 if self.carried else self.config.accel_sigma_m_s2
        self.p = f @ self.p @ f.T + _white_accel_noise(dt, sigma)
        self.t_s = t_s

    def mahalanobis_sq(self, z_m: Vec, t_s: float) -> float:
        """How well a detection at t_s fits the prediction, without changing the filter."""
        probe = self._copy()
        probe.predict_to(t_s)
        return _mahalanobis_sq(probe.x, probe.p, z_m, _H_POS, self._r())

    def update(self, z_m: Vec, t_s: float) -> bool:
        """Take one detection; False if it was refused (out of order, or a lone outlier)."""
        if t_s < self.t_s - _OUT_OF_ORDER_TOLERANCE_S:
            return False
        self.predict_to(t_s)
        z = np.asarray(z_m, dtype=float)
        nis = _mahalanobis_sq(self.x, self.p, z, _H_POS, self._r())
        if nis > self.config.gate_sq:
            self._twin = None  # a kick (or an outlier) ends the phase check: it was not rolling
            return self._outlier_seen(z, t_s)
        self._outlier = None
        self.x, self.p = _kalman_update(self.x, self.p, z, _H_POS, self._r())
        self.t_seen_s = t_s
        self._follow_kick_speed(t_s)
        if self._twin is not None:
            self._check_phase(z, t_s, nis)
        return True

    def _check_phase(self, z: np.ndarray, t_s: float, nis: float) -> None:
        """Feed the rolling twin the same detection; adopt it, or drop it, once it is clear."""
        twin, c = self._twin, self.config
        twin.predict_to(t_s)
        twin_nis = _mahalanobis_sq(twin.x, twin.p, z, _H_POS, twin._r())
        if self.carried or twin_nis > c.gate_sq:
            self._twin = None
            return
        twin.x, twin.p = _kalman_update(twin.x, twin.p, z, _H_POS, twin._r())
        twin._follow_kick_speed(t_s)
        totals = self._nis
        totals[0] += nis
        totals[1] += twin_nis
        totals[2] += 1
        if totals[2] < c.phase_check_min_frames:
            return
        if totals[1] < c.phase_check_ratio * totals[0]:
            self.x, self.p, self.kick_speed_m_s = twin.x, twin.p, twin.kick_speed_m_s
            self.rolling, self.t_kick_s = True, None
            self._twin = None
        elif totals[0] < c.phase_check_ratio * totals[1] or totals[2] >= c.phase_check_max_frames:
            self._twin = None
    def mirror(self) -> None:
        """The same ball seen in the frame turned by half a turn (the AI's frame after a change
        of side): position and velocity negated; the covariance of a half-turn is unchanged."""
        self.x = -self.x
        if self._outlier is not None:
            self._outlier = (self._outlier[0], -self._outlier[1])
        if self._twin is not None:
            self._twin.mirror()

    def _outlier_seen(self, z: np.ndarray, t_s: float) -> bool:
        previous = self._outlier
        self._outlier = (t_s, z)
        if previous is None or t_s - previous[0] <= 0.0:
            return False
        velocity = (z - previous[1]) / (t_s - previous[0])
        if float(np.hypot(*velocity)) > self.config.restart_speed_max_m_s:
            return False
        sigma = self.config.measurement_sigma_m
        sigma_v = self.config.restart_velocity_sigma_m_s
        self.x = np.array([z[0], z[1], velocity[0], velocity[1]])
        self.p = np.diag([sigma**2, sigma**2, sigma_v**2, sigma_v**2])
        self.t_s = self.t_seen_s = t_s
        self.kick_speed_m_s = float(np.hypot(*velocity))
        self.t_kick_s = previous[0] - 0.5 * (t_s - previous[0])
        self.rolling = False
        self._outlier = None
        return True

    def _follow_kick_speed(self, t_s: float) -> None:
        """While the ball is still sliding after a restart, the kick speed is the filtered speed
        plus the sliding deceleration since the kick (the filter's speed gets better with each
        frame, the restart's two-point estimate does not); otherwise the highest speed seen."""
        speed = float(np.hypot(self.x[2], self.x[3]))
        if speed < self.config.stopped_speed_m_s:
            self.kick_speed_m_s = 0.0
            self.t_kick_s = None
            self.rolling = False
            return
        if self.t_kick_s is not None:
            since = t_s - self.t_kick_s
            slide_s = (1.0 - self.model.switch_ratio) * self.kick_speed_m_s / self.model.slide_decel_m_s2
            if since <= slide_s:
                self.kick_speed_m_s = speed + self.model.slide_decel_m_s2 * since
                return
            self.t_kick_s = None
        if speed > self.kick_speed_m_s:
            self.kick_speed_m_s = speed

    def _r(self) -> np.ndarray:
        return np.eye(2) * self.config.measurement_sigma_m**2

    def _copy(self) -> BallFilter:
        twin = BallFilter.__new__(BallFilter)
        twin.__dict__.update(self.__dict__)
        twin.x = self.x.copy()
        twin.p = self.p.copy()
        twin._twin = None
        twin._nis = list(self._nis)
        return twin


@dataclass(frozen=True)
class RobotFilterConfig:
    position_sigma_m: float = 0.003
    heading_sigma_rad: float = 0.02
    accel_sigma_m_s2: float = 4.0
    angular_accel_sigma_rad_s2: float = 20.0
    feedback_velocity_sigma_m_s: float = 0.05
    feedback_omega_sigma_rad_s: float = 0.1
    jump_m: float = 0.5
    """A detection this far from the estimate is a different robot: the filter restarts there."""


class RobotFilter:
    def __init__(
        self, pos_m: Vec, heading_rad: float, t_s: float, config: RobotFilterConfig | None = None
    ) -> None:
        self.config = config or RobotFilterConfig()
        self._restart(np.asarray(pos_m, dtype=float), heading_rad, t_s)
        self.has_ball = False

    def _restart(self, pos_m: np.ndarray, heading_rad: float, t_s: float) -> None:
        c = self.config
        self.x = np.array([pos_m[0], pos_m[1], 0.0, 0.0])
        self.p = np.diag([c.position_sigma_m**2, c.position_sigma_m**2, 1.0, 1.0])
        self.heading = np.array([heading_rad, 0.0])
        self.p_heading = np.diag([c.heading_sigma_rad**2, 4.0])
        self.t_s = self.t_seen_s = t_s

    def predict_to(self, t_s: float) -> None:
        dt = t_s - self.t_s
        if dt <= 0.0:
            return
        f = _transition(dt)
        self.x = f @ self.x
        self.p = f @ self.p @ f.T + _white_accel_noise(dt, self.config.accel_sigma_m_s2)
        fh = np.array([[1.0, dt], [0.0, 1.0]])
        self.heading = fh @ self.heading
        self.heading[0] = wrap_angle(self.heading[0])
        qh = _white_accel_noise(dt, self.config.angular_accel_sigma_rad_s2)[np.ix_([0, 2], [0, 2])]
        self.p_heading = fh @ self.p_heading @ fh.T + qh
        self.t_s = t_s

    def mirror(self) -> None:
        """The same robot in the frame turned by half a turn: position and velocity negated,
        heading turned by pi (the covariances of a half-turn are unchanged)."""
        self.x = -self.x
        self.heading = np.array([wrap_angle(self.heading[0] + math.pi), self.heading[1]])

    def update_vision(self, pos_m: Vec, heading_rad: float, t_s: float) -> bool:
        if t_s < self.t_s - _OUT_OF_ORDER_TOLERANCE_S:
            return False
        self.predict_to(t_s)
        z = np.asarray(pos_m, dtype=float)
        if float(np.hypot(*(z - self.x[:2]))) > self.config.jump_m:
            self._restart(z, heading_rad, t_s)
            return True
        r = np.eye(2) * self.config.position_sigma_m**2
        self.x, self.p = _kalman_update(self.x, self.p, z, _H_POS, r)
        innovation = wrap_angle(heading_rad - self.heading[0])
        hh = np.array([[1.0, 0.0]])
        rh = np.array([[self.config.heading_sigma_rad**2]])
        state, self.p_heading = _kalman_update(
            np.array([0.0, self.heading[1]]), self.p_heading, np.array([innovation]), hh, rh
        )
        self.heading = np.array([wrap_angle(self.heading[0] + state[0]), state[1]])
        self.t_seen_s = t_s
        return True

    def update_body_velocity(self, vx_m_s: float, vy_m_s: float, omega_rad_s: float) -> None:
        """The robot's own measured body velocity (x forward, y left), applied at the filter's
        time: feedback is newer than the last vision frame by about the vision latency, which
        changes a velocity far less than it would move a position.
        """
        c, s = math.cos(self.heading[0]), math.sin(self.heading[0])
        z = np.array([c * vx_m_s - s * vy_m_s, s * vx_m_s + c * vy_m_s])
        r = np.eye(2) * self.config.feedback_velocity_sigma_m_s**2
        self.x, self.p = _kalman_update(self.x, self.p, z, _H_VEL, r)
        hw = np.array([[0.0, 1.0]])
        rw = np.array([[self.config.feedback_omega_sigma_rad_s**2]])
        self.heading, self.p_heading = _kalman_update(
            self.heading, self.p_heading, np.array([omega_rad_s]), hw, rw
        )
