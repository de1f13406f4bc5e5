# portable: the robot's configuration, read once at start-up on the microcontroller too
"""Every tunable of the robot firmware in one plain class, in SI units.

The firmware converts these floats to its fixed-point internals once, in the constructors; the
control tick never touches this object. It deliberately holds no hardware objects (those come
in through the HAL) and does no validation beyond what a constructor needs to run.
"""

from protocol.addresses import DEFAULT_CHANNEL, DEFAULT_TEAM_KEY

# Reply modes (what the robot does after a frame reaches it); see firmware.radio_link.
REPLY_AUTO = 0
REPLY_ONE_BY_ONE = 1
REPLY_FAST = 2
REPLY_BROADCAST = 3


class RobotConfig:
    """All numbers the firmware needs; any keyword overrides the default."""

    def __init__(self, **overrides):
        self.control_period_us = 1000  # the control tick (1 kHz); gains below assume it
        # Geometry: wheel positions measured counter-clockwise from the robot's front (x axis);
        # each wheel drives perpendicular to its radius (rim speed = -sin*vx + cos*vy + R*omega).
        self.wheel_angles_deg = (60.0, 135.0, 225.0, 300.0)
        self.wheel_radius_m = 0.028
        self.wheel_base_radius_m = 0.080
        self.gear_ratio = 3.6  # motor turns per wheel turn
        # Wheel speed sensor: a 16-bit hardware counter (encoder quadrature or hall edges).
        self.counts_per_motor_rev = 4096
        # Wheel motor (a 50 W flat BLDC) and its A3930/A3931 power stage.
        self.motor_kt_nm_a = 0.0369
        self.motor_resistance_ohm = 1.0
        self.wheel_current_max_a = 6.0
        self.current_kp_v_a = 0.2  # volts per amp of current error (R * i_ref is fed forward)
        self.current_ki_v_as = 150.0  # volts per amp-second
        self.speed_kp_a_rad_s = 0.6  # amps per rad/s of wheel speed error
        self.speed_ki_a_rad = 15.0  # amps per rad of accumulated wheel angle error
        self.wheel_inertia_ff_a_rad_s2 = 0.008  # feed-forward amps per rad/s^2 of wheel reference
        self.speed_filter_shift = 2  # wheel speed low-pass: new = old + (raw - old) >> shift
        self.fault_retry_us = 50000  # after a latched driver fault, pulse RESET and retry
        # Motion limits applied to the commanded body velocity.
        self.accel_max_m_s2 = 3.0
        self.angular_accel_max_rad_s2 = 40.0
        self.speed_max_m_s = 4.0  # the robot's own; tests tie it to host_ai.field.ROBOT_SPEED_MAX_M_S
        self.omega_max_rad_s = 15.0
        # Current and voltage sensing (ADC read_u16 counts, 0..65535 at the pin).
        self.current_a_per_count = 20.0 / 65536  # +-10 A bidirectional sense amplifier
        self.current_zero_count = 32768
        self.battery_v_per_count = 25.5 / 65536
        self.cap_v_per_count = 255.0 / 65536
        # IMU (raw signed 16-bit): +-2000 dps gyro, +-8 g accelerometer.
        self.gyro_rad_s_per_lsb = 0.0010642
        self.accel_m_s2_per_lsb = 0.0023942
        self.fusion_velocity_shift = 5  # complementary filter: encoder weight 1/2**shift per tick
        self.gyro_bias_shift = 10  # gyro bias learning rate, only while the encoders say at rest
        self.heading_rate_ki_per_s = 4.0  # gyro trim of omega: integral gain on the rate error
        self.heading_trim_max_rad_s = 1.5
        # Dribbler: a brushed DC motor on an H-bridge with a current sensor.
        self.dribbler_current_max_a = 3.0  # current at dribbler = 1.0 (maximum torque)
        self.dribbler_kp_v_a = 0.4
        self.dribbler_ki_v_as = 800.0
        self.dribbler_voltage_max_v = 6.0  # free-running speed limit of the torque loop
        self.dribbler_ball_current_a = 0.4  # current above free-running meaning "ball on it"
        self.dribbler_ball_ticks = 20  # that long (ticks) above/below before the flag changes
        self.dribbler_spinup_us = 400000  # no ball verdict before free running or this long
        # Kicker: boost charger on a capacitor, two IGBT pulse outputs (flat, chip). The pulse width
        # comes from the calibrated energy -> ball speed model of the solenoids.
        self.cap_farad = 0.0044
        self.solenoid_resistance_ohm = 2.5
        self.kick_m_s_per_joule = 0.12
        self.chip_m_s_per_joule = 0.10
        self.cap_target_v = 200.0
        self.cap_ready_v = 180.0
        self.cap_recharge_v = 195.0  # charger hysteresis: back on below this
        self.cap_safe_v = 30.0
        self.kick_min_us = 100
        self.kick_max_us = 8000
        self.discharge_pulse_us = 300
        self.discharge_period_us = 10000
        self.kick_holdoff_us = 100000  # no second kick sooner than this
        self.charge_timeout_us = 8000000  # charging longer than this without reaching target: fault
        # Battery (4S LiPo).
        self.battery_low_v = 14.0
        self.battery_cutoff_v = 13.2
        self.battery_cutoff_ticks = 200  # below cutoff this many ticks in a row -> motors off
        # Radio link: channel, reply_mode, slot_first_us and slot_spacing_us are what
        # basestation.timing.robot_radio_settings(scheme, profile) gives for the default profile
        # nrf24-2mbps (tests/basestation/test_timing.py checks it). A board on another profile needs
        # the robots configured from that function: on mrl-2020 the first slot is 66 us later.
        self.channel = DEFAULT_CHANNEL
        # The address plan's key (protocol.addresses, 0..255): the same on the team's board
        # (SchedulerConfig.team_key) and on every robot of the team; another team's differs.
        self.team_key = DEFAULT_TEAM_KEY
        self.reply_mode = REPLY_AUTO
        # Slotted scheme: the reply for the record at position p is sent at the last chunk's IRQ
        # + slot_first_us + p * slot_spacing_us (the board's slotted_timing first_slot_us and
        # reply_slot_us).
        self.slot_first_us = 74
        self.slot_spacing_us = 95
        self.failsafe_timeout_us = 100000
        self.failsafe_decel_m_s2 = 6.0  # controlled stop after the failsafe trips, then BRAKE
        # Local log: one record every log_period_ticks, log_records records kept.
        self.log_period_ticks = 100
        self.log_records = 64
        for name in overrides:
            if not hasattr(self, name):
                raise TypeError("RobotConfig has no setting " + repr(name))
            setattr(self, name, overrides[name])
