# portable: gyro + encoder fusion runs in the 1 kHz control tick
"""Complementary filters fusing the IMU with the wheel encoders, in fixed point.

Heading rate: the gyro, less a bias learned only while the encoders say the robot stands still
(bias += (gyro - bias) / 2**gyro_bias_shift then). While moving the gyro is trusted alone: the
encoders cannot see a worn wheel, a wrong radius or slip in rotation, and the robot's heading-rate
trim (firmware.robot) relies on the gyro being the better judge.
Body velocity: the accelerometer is integrated in the rotating body frame
(dv/dt = a - omega x v) and pulled towards the encoders' least-squares estimate by
1/2**fusion_velocity_shift per tick. Units: mm/s and mrad/s out, um/s and Q8 inside.
A Kalman filter would weigh the two by their noise; this keeps two shifts per axis instead,
which is what a 1 kHz integer tick affords. It does not estimate position.
"""


from protocol.compat import const

_REST_MRAD_S = const(20)  # encoders below these: the robot stands still
_REST_MM_S = const(5)


class ImuEncoderFusion:
    """Feed `update(enc_vx, enc_vy, enc_omega, imu_raw)` once per tick; read the estimates."""

    def __init__(self, config):
        self._gyro_q10 = round(config.gyro_rad_s_per_lsb * 1000 * 1024)
        self._accel_q10 = round(config.accel_m_s2_per_lsb * 1000 * 1024)
        self._vel_shift = config.fusion_velocity_shift
        self._bias_shift = config.gyro_bias_shift
        self._dt_ms = config.control_period_us // 1000 or 1
        self.bias_q8 = 0
        self.omega_mrad_s = 0
        self.vx_um_s = 0
        self.vy_um_s = 0

    @property
    def vx_mm_s(self):
        return self.vx_um_s // 1000

    @property
    def vy_mm_s(self):
        return self.vy_um_s // 1000

    def update(self, enc_vx_mm_s, enc_vy_mm_s, enc_omega_mrad_s, imu_raw):
        gyro = (imu_raw[0] * self._gyro_q10) >> 10
        bias = self.bias_q8
        if (
            -_REST_MRAD_S < enc_omega_mrad_s < _REST_MRAD_S
            and -_REST_MM_S < enc_vx_mm_s < _REST_MM_S
            and -_REST_MM_S < enc_vy_mm_s < _REST_MM_S
        ):
            bias += ((gyro << 8) - bias) >> self._bias_shift
            self.bias_q8 = bias
        omega = gyro - (bias >> 8)
        self.omega_mrad_s = omega
        ax = (imu_raw[1] * self._accel_q10) >> 10  # mm/s^2
        ay = (imu_raw[2] * self._accel_q10) >> 10
        vx = self.vx_um_s
        vy = self.vy_um_s
        dt = self._dt_ms
        # um/s gained in one tick: a [mm/s^2] * dt [ms]; the omega x v term likewise.
        nvx = vx + (ax + (omega * (vy // 1000)) // 1000) * dt
        nvy = vy + (ay - (omega * (vx // 1000)) // 1000) * dt
        shift = self._vel_shift
        self.vx_um_s = nvx + ((enc_vx_mm_s * 1000 - nvx) >> shift)
        self.vy_um_s = nvy + ((enc_vy_mm_s * 1000 - nvy) >> shift)
