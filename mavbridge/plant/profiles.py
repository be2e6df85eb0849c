"""What each external autopilot expects of its plant: ports, rates, motor order, thrust curve.

Motor maps. An autopilot numbers its motors its own way; `motor_map[frame][i]` is the FMU rotor
(1..4) that the autopilot's output i drives. The FMU's rotors (quadfmu/core/rotors.py):
    plus: 1 left (+y), 2 rear, 3 right, 4 front;  X: 1 front-left, 2 rear-left, 3 rear-right,
    4 front-right; with spin_direction 1 rotors 1 and 3 spin clockwise seen from above.
PX4 quad X (airframe 10016): 0 front-right CCW, 1 rear-left CCW, 2 front-left CW, 3 rear-right CW.
PX4 plus: the geometry mavbridge ships for the paper's quad (params/px4_paper.params) puts PX4's
  rotor i on FMU rotor i + 1 with the paper's spins.
ArduCopter X: 0 front-right CCW, 1 back-left CCW, 2 front-left CW, 3 back-right CW.
ArduCopter plus: 0 right CCW, 1 left CCW, 2 front CW, 3 back CW: the left-right pair turns
  counter-clockwise, the mirror of the paper's, so the FMU runs with spin_direction -1.
A CCW rotor's reaction yaws the body nose-right (clockwise seen from above) in both autopilots'
conventions, which is what the FMU's spin directions give; tests/plant checks it by yawing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from quadfmu.core.codes import Frame, Mode

PLUS, X = Frame.PLUS, Frame.X
FRAME_NAMES = {"plus": PLUS, "x": X}


@dataclass(frozen=True)
class Profile:
    name: str
    default_vehicle: str  # a quadfmu.vehicles preset the autopilot's stock parameters fly
    default_frame: Frame
    rate: float  # Hz, physics steps per second of simulation time
    port_base: int  # the plant's port for instance 0
    port_step: int  # port offset per instance
    motor_map: dict = field(default_factory=dict)  # frame -> FMU rotor of each autopilot output
    spin: dict = field(default_factory=dict)  # frame -> the FMU's spin_direction
    curve: dict = field(default_factory=dict)  # FMU motor curve parameters (quadfmu/core/motors.py)
    sensor_noise: bool = False  # the default: PX4 needs noise, ArduPilot makes its own sensors
    # The FMU outputs its protocol sends, read after every step; its encoders index them by position.
    outputs: tuple[str, ...] = ()

    def port(self, instance: int) -> int:
        return self.port_base + self.port_step * instance

    def fmu_values(self, frame: Frame) -> dict:
        """FMU start values this autopilot's motor layout and output curve need."""
        return {"mode": int(Mode.MOTORS), "frame": int(frame), "spin_direction": self.spin[frame], **self.curve}


PX4 = Profile(
    name="px4", default_vehicle="iris", default_frame=X, rate=250.0, port_base=4560, port_step=1,
    motor_map={X: (4, 2, 1, 3), PLUS: (1, 2, 3, 4)}, spin={X: 1, PLUS: 1},
    # PX4 sends thrust setpoints in [0, 1] that assume thrust linear in the command (THR_MDL_FAC 0).
    curve={"motor_min": 0.0, "motor_max": 1.0, "motor_expo": 0.0},
    # PX4's sensor validators call a reading that has not changed for 100 samples stale and fail
    # it over: ideal sensors on a vehicle at rest or in a perfect hover trip that.
    sensor_noise=True,
    outputs=("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "mag_x", "mag_y", "mag_z", "baro_pressure",
             "baro_temperature", "gps_lat", "gps_lon", "gps_alt", "gps_vn", "gps_ve", "gps_vd",  # HIL_SENSOR, HIL_GPS
             "vx", "vy", "vz", "qw", "qx", "qy", "qz", "p", "q", "r"),  # HIL_STATE_QUATERNION
)
ARDUPILOT = Profile(
    name="ardupilot", default_vehicle="paper", default_frame=PLUS, rate=1200.0, port_base=9002, port_step=10,
    motor_map={X: (4, 2, 1, 3), PLUS: (3, 1, 4, 2)}, spin={X: 1, PLUS: -1},
    # The command is (pwm - 1000) / 1000. ArduCopter outputs MOT_SPIN_MIN + (MOT_SPIN_MAX - MOT_SPIN_MIN) a
    # for a thrust-linearised a, assuming thrust (1 - MOT_THST_EXPO) a + MOT_THST_EXPO a^2: its defaults.
    curve={"motor_min": 0.15, "motor_max": 0.95, "motor_expo": 0.65},
    # The JSON state: IMU, position, velocity, attitude (ArduPilot makes GPS, baro and compass itself).
    outputs=("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "x", "y", "z", "vx", "vy", "vz",
             "qw", "qx", "qy", "qz"),
)
PROFILES = {p.name: p for p in (PX4, ARDUPILOT)}

# The autopilots' default homes (lat, lon, alt): ArduPilot SITL's --home, PX4's simulator default.
# The plant's GPS, barometer and magnetic field are made for the same place.
ARDUPILOT_HOME = (-35.363262, 149.165237, 584.0)
PX4_HOME = (47.397742, 8.545594, 488.0)
