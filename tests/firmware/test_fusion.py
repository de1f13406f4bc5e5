# portable: the gyro + encoder complementary filters
from firmware.config import RobotConfig
from firmware.fusion import ImuEncoderFusion

GYRO_RAD_S_PER_LSB = 0.0010642
ACCEL_M_S2_PER_LSB = 0.0023942


def test_gyro_bias_is_learned_while_the_wheels_say_at_rest():
    fusion = ImuEncoderFusion(RobotConfig(gyro_bias_shift=8))
    raw = [round(0.02 / GYRO_RAD_S_PER_LSB), 0, 0]  # a 20 mrad/s bias, robot still
    fusion.update(0, 0, 0, raw)
    assert fusion.omega_mrad_s > 15
    for _ in range(3000):
        fusion.update(0, 0, 0, raw)
    assert abs(fusion.omega_mrad_s) <= 1


def test_gyro_carries_a_fast_turn_the_wheels_miss():
    fusion = ImuEncoderFusion(RobotConfig())
    raw = [round(3.0 / GYRO_RAD_S_PER_LSB), 0, 0]  # 3 rad/s, wheels slipping report 2
    for _ in range(50):
        fusion.update(0, 0, 2000, raw)
    assert abs(fusion.omega_mrad_s - 3000) < 60


def test_velocity_converges_to_the_encoders():
    fusion = ImuEncoderFusion(RobotConfig(fusion_velocity_shift=5))
    imu = [0, 0, 0]
    for _ in range(400):
        fusion.update(1500, -700, 0, imu)
    assert abs(fusion.vx_mm_s - 1500) <= 2 and abs(fusion.vy_mm_s + 700) <= 2


def test_accelerometer_leads_the_encoders_through_a_step():
    fusion = ImuEncoderFusion(RobotConfig(fusion_velocity_shift=6))
    accel = [0, round(3.0 / ACCEL_M_S2_PER_LSB), 0]  # 3 m/s^2 forward
    # Encoders lag by 10 ms (filtered wheel speed); the fused estimate should be ahead of them.
    for k in range(100):
        truth_mm_s = 3 * k
        fusion.update(max(0, truth_mm_s - 30), 0, 0, accel)
    assert abs(fusion.vx_mm_s - 297) < 0.85 * 30  # closer to the truth than the encoders
