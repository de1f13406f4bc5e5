# portable: omni-wheel kinematics and the acceleration limiter run in the 1 kHz control tick
"""Four-wheel omni kinematics in fixed point, and the acceleration limiter on the body command.

Body velocity (vx, vy in mm/s, omega in mrad/s, robot frame, x forward) -> wheel speeds (mrad/s)
is the exact map A; wheel speeds -> body velocity is its least-squares inverse (A^T A)^-1 A^T,
which averages out the fourth, redundant wheel (and so any disagreement such as slip). Both
matrices are built once in floats from the configured wheel angles and radii and kept as
integer Q-format coefficients, so the tick does only small-int multiplies and shifts.
It does not know about motors or the floor.
"""

import math

from protocol.compat import const

_INV_SHIFT = const(10)
_FWD_SHIFT = const(14)


def wheel_matrix(angles_deg, wheel_radius_m, base_radius_m):
    """Rows of A in SI: wheel rad/s = row . (vx m/s, vy m/s, omega rad/s)."""
    rows = []
    for angle in angles_deg:
        phi = math.radians(angle)
        rows.append(
            (-math.sin(phi) / wheel_radius_m, math.cos(phi) / wheel_radius_m, base_radius_m / wheel_radius_m)
        )
    return rows


def least_squares_inverse(rows):
    """(A^T A)^-1 A^T for an n x 3 matrix A given as rows; 3 x n result as rows."""
    ata = [[sum(r[i] * r[j] for r in rows) for j in range(3)] for i in range(3)]
    inv = _inverse3(ata)
    return [[sum(inv[i][k] * r[k] for k in range(3)) for r in rows] for i in range(3)]


def _inverse3(m):
    a, b, c = m[0]
    d, e, f = m[1]
    g, h, i = m[2]
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if abs(det) < 1e-12:
        raise ValueError("wheel geometry is singular (cannot recover body velocity)")
    return [
        [(e * i - f * h) / det, (c * h - b * i) / det, (b * f - c * e) / det],
        [(f * g - d * i) / det, (a * i - c * g) / det, (c * d - a * f) / det],
        [(d * h - e * g) / det, (b * g - a * h) / det, (a * e - b * d) / det],
    ]


class OmniKinematics:
    """Integer body <-> wheel transforms for the configured geometry."""

    def __init__(self, config):
        rows = wheel_matrix(config.wheel_angles_deg, config.wheel_radius_m, config.wheel_base_radius_m)
        # mm/s -> mrad/s needs the 1/m coefficients as they are; mrad/s -> mrad/s likewise.
        scale = 1 << _INV_SHIFT
        self.inv = [(round(r[0] * scale), round(r[1] * scale), round(r[2] * scale)) for r in rows]
        pinv = least_squares_inverse(rows)
        scale = 1 << _FWD_SHIFT
        self.fwd = [[round(c * scale) for c in row] for row in pinv]

    def to_wheels(self, vx_mm_s, vy_mm_s, omega_mrad_s, out):
        """Fill `out[i]` with wheel i's speed in mrad/s."""
        i = 0
        for cx, cy, cw in self.inv:
            out[i] = (cx * vx_mm_s + cy * vy_mm_s + cw * omega_mrad_s) >> _INV_SHIFT
            i += 1

    def to_body(self, wheels, out):
        """Least-squares body velocity from wheel speeds: out = [vx mm/s, vy mm/s, omega mrad/s]."""
        w0 = wheels[0]
        w1 = wheels[1]
        w2 = wheels[2]
        w3 = wheels[3]
        for k in range(3):
            row = self.fwd[k]
            out[k] = (row[0] * w0 + row[1] * w1 + row[2] * w2 + row[3] * w3) >> _FWD_SHIFT


def isqrt(n):
    """Integer square root (floor) by Newton's method; no floats, so no heap on MicroPython."""
    if n <= 0:
        return 0
    x = n
    y = (x + 1) >> 1
    while y < x:
        x = y
        y = (x + n // x) >> 1
    return x


class AccelLimiter:
    """Moves a reference towards the commanded body velocity at bounded acceleration.

    Translation is limited as a vector (direction kept), rotation separately. Internal units are
    um/s and urad/s so that a 1 ms step of a few m/s^2 stays exact in integers.
    """

    def __init__(self, config):
        period_s = config.control_period_us * 1e-6
        self.step_um_s = max(1, round(config.accel_max_m_s2 * period_s * 1e6))
        self.brake_step_um_s = max(1, round(config.failsafe_decel_m_s2 * period_s * 1e6))
        self.step_urad_s = max(1, round(config.angular_accel_max_rad_s2 * period_s * 1e6))
        self.speed_max_mm_s = round(config.speed_max_m_s * 1000)
        self.omega_max_mrad_s = round(config.omega_max_rad_s * 1000)
        self.vx_um_s = 0
        self.vy_um_s = 0
        self.omega_urad_s = 0
        self.target_vx_um_s = 0
        self.target_vy_um_s = 0
        self.target_omega_urad_s = 0

    def set_target(self, vx_mm_s, vy_mm_s, omega_mrad_s):
        """New commanded velocity (clamped to the configured maxima, direction kept)."""
        lim = self.speed_max_mm_s
        norm = isqrt(vx_mm_s * vx_mm_s + vy_mm_s * vy_mm_s)
        if norm > lim:
            vx_mm_s = vx_mm_s * lim // norm
            vy_mm_s = vy_mm_s * lim // norm
        lim = self.omega_max_mrad_s
        omega_mrad_s = lim if omega_mrad_s > lim else (-lim if omega_mrad_s < -lim else omega_mrad_s)
        self.target_vx_um_s = vx_mm_s * 1000
        self.target_vy_um_s = vy_mm_s * 1000
        self.target_omega_urad_s = omega_mrad_s * 1000

    def reset(self, vx_mm_s=0, vy_mm_s=0, omega_mrad_s=0):
        self.vx_um_s = vx_mm_s * 1000
        self.vy_um_s = vy_mm_s * 1000
        self.omega_urad_s = omega_mrad_s * 1000
        self.set_target(vx_mm_s, vy_mm_s, omega_mrad_s)

    def step(self, braking=False):
        """Advance one tick; `braking` uses the failsafe deceleration instead."""
        step = self.brake_step_um_s if braking else self.step_um_s
        dx = self.target_vx_um_s - self.vx_um_s
        dy = self.target_vy_um_s - self.vy_um_s
        if dx or dy:
            # Compare in mm/s units first so the square stays a small int.
            dist = isqrt((dx // 1000) ** 2 + (dy // 1000) ** 2) * 1000
            if dist > step:
                dx = dx * (step // 100) // (dist // 100)
                dy = dy * (step // 100) // (dist // 100)
            self.vx_um_s += dx
            self.vy_um_s += dy
        dw = self.target_omega_urad_s - self.omega_urad_s
        step = self.step_urad_s
        dw = step if dw > step else (-step if dw < -step else dw)
        self.omega_urad_s += dw
