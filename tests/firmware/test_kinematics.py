# portable: omni kinematics and the acceleration limiter, under CPython and MicroPython
from firmware.config import RobotConfig
from firmware.kinematics import (
    AccelLimiter,
    OmniKinematics,
    isqrt,
    least_squares_inverse,
    wheel_matrix,
)


def test_pure_rotation_turns_every_wheel_the_same_way():
    kin = OmniKinematics(RobotConfig())
    out = [0, 0, 0, 0]
    kin.to_wheels(0, 0, 1000, out)  # 1 rad/s
    expected = round(1000 * 0.080 / 0.028)
    for w in out:
        assert abs(w - expected) <= 2, out


def test_forward_of_inverse_is_identity_within_a_few_units():
    kin = OmniKinematics(RobotConfig())
    wheels = [0, 0, 0, 0]
    body = [0, 0, 0]
    for vx, vy, om in ((2000, 0, 0), (0, -1500, 0), (1200, 800, -3000), (-3000, 2500, 6000)):
        kin.to_wheels(vx, vy, om, wheels)
        kin.to_body(wheels, body)
        # Q10/Q14 coefficients: within 0.2 % plus the floor of each shift.
        want = (vx, vy, om)
        for k in range(3):
            assert abs(body[k] - want[k]) <= 3 + abs(want[k]) // 500, (body, want)


def test_least_squares_spreads_one_slipping_wheel_over_the_estimate():
    rows = wheel_matrix((60.0, 135.0, 225.0, 300.0), 0.028, 0.08)
    pinv = least_squares_inverse(rows)
    # Pure x motion at 1 m/s, then wheel 0 slips by 10 % of its speed: a least-squares
    # estimate moves by a fraction of that, not by the whole wheel error.
    wheels = [r[0] * 1.0 for r in rows]
    wheels[0] *= 1.1
    vx = sum(pinv[0][i] * wheels[i] for i in range(4))
    assert 1.0 < vx < 1.05, vx


def test_singular_geometry_is_refused():
    try:
        least_squares_inverse(wheel_matrix((0.0, 0.0, 180.0, 180.0), 0.028, 0.08))
    except ValueError:
        return
    raise AssertionError("two pairs of parallel wheels cannot see sideways motion")


def test_isqrt_is_the_integer_floor():
    for n in (0, 1, 2, 3, 4, 15, 16, 17, 99, 100, 10**6, 123456789):
        r = isqrt(n)
        assert r * r <= n < (r + 1) * (r + 1), n


def test_limiter_ramps_at_the_configured_acceleration():
    lim = AccelLimiter(RobotConfig(accel_max_m_s2=3.0))
    lim.set_target(2000, 0, 0)
    for _ in range(100):
        lim.step()
    assert lim.vx_um_s == 300000  # 3 m/s^2 for 100 ms
    for _ in range(1000):
        lim.step()
    assert lim.vx_um_s == 2000000


def test_limiter_keeps_direction_of_a_diagonal_step():
    lim = AccelLimiter(RobotConfig(accel_max_m_s2=3.0))
    lim.set_target(1000, 1000, 0)
    for _ in range(50):
        lim.step()
    assert lim.vx_um_s == lim.vy_um_s
    speed = isqrt(lim.vx_um_s**2 + lim.vy_um_s**2)
    assert 149000 <= speed <= 151000, speed  # 50 ms at 3 m/s^2, as a vector


def test_limiter_clamps_to_the_speed_maximum():
    lim = AccelLimiter(RobotConfig(speed_max_m_s=2.0))
    lim.set_target(3000, 4000, 0)
    assert lim.target_vx_um_s == 1200000 and lim.target_vy_um_s == 1600000


def test_limiter_brakes_at_the_failsafe_deceleration():
    lim = AccelLimiter(RobotConfig(failsafe_decel_m_s2=6.0))
    lim.reset(1200, 0, 0)
    lim.set_target(0, 0, 0)
    for _ in range(100):
        lim.step(True)
    assert lim.vx_um_s == 600000
