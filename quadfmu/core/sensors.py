"""What the vehicle's sensors read: IMU, barometer, magnetometer and GPS, ideal or with noise.

All readings are plain functions of the true state (body FLU, inertial ENU like the rest of the
core; the MAVLink side converts to FRD/NED):
- accelerometer: specific force R^T (a + g e3), so a vehicle at rest reads +g on body z;
- gyroscope: body rates (p, q, r);
- barometer: ISA troposphere pressure and temperature at the altitude home_alt + z;
- magnetometer: the earth field at home (NED, tesla; from the World Magnetic Model, see
  earth_field) rotated into the body; the field is taken as constant over a flight's extent;
- GPS: WGS-84 geodetic position of the ENU offset from home (pymap3d), NED velocity, sampled
  at gps_rate and held in between.
With sensor_noise on, each reading gets white noise and the IMU a bias that random-walks
(the usual continuous-time model: noise density / sqrt(dt) per sample, bias walk * sqrt(dt)
per step), from a seeded generator: the same seed gives the same readings.
Default noise figures: the ADIS16448 IMU as identified for the EuRoC MAV data set (Burri et al.
2016, its sensor.yaml, the usual Kalibr/VIO figures of a MEMS IMU), an MS5611-class barometer,
an HMC5883-class magnetometer and a consumer GPS receiver (SensorConfig).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, fields

import pymap3d

from .errors import ParameterError
from .limits import Rule, above, at_least, check, finite

# ISA troposphere (ICAO Doc 7488): sea-level pressure and temperature, lapse rate, g0 M / (R L).
ISA_P0 = 101325.0  # Pa
ISA_T0 = 288.15  # K
ISA_LAPSE = 0.0065  # K/m
ISA_EXPONENT = 5.25588
HOME_ALT_RANGE = (-1000.0, 11000.0)  # m above mean sea level: the surface, within the ISA troposphere
HOME_ALT_REASON = f"must be in [{HOME_ALT_RANGE[0]:g}, {HOME_ALT_RANGE[1]:g}] m"


@dataclass(frozen=True)
class SensorConfig:
    """Where home is, the earth field there, and the sensors' noise (1 sigma; 0 = none)."""

    home_lat: float = 47.397742  # deg, PX4 SITL's default home (docs/fmu.md)
    home_lon: float = 8.545594  # deg
    home_alt: float = 488.0  # m above mean sea level
    # Earth field at that home (T, NED): WMM2025 for 2026.0 (test_core_sensors ties it to pygeomag).
    mag_north: float = 2.15231e-05
    mag_east: float = 1.3340e-06
    mag_down: float = 4.32900e-05
    sensor_noise: bool = False
    seed: int = 0
    gps_rate: float = 10.0  # Hz
    # The EuRoC data set's ADIS16448 (imu0/sensor.yaml); PX4's Gazebo model uses about twice these.
    gyro_noise: float = 1.6968e-4  # rad/s/sqrt(Hz)
    gyro_bias_walk: float = 1.9393e-5  # rad/s2/sqrt(Hz)
    accel_noise: float = 2.0e-3  # m/s2/sqrt(Hz)
    accel_bias_walk: float = 3.0e-3  # m/s3/sqrt(Hz)
    baro_noise: float = 1.2  # Pa per sample (about 10 cm; an MS5611 at its high-resolution setting)
    mag_noise: float = 2.0e-7  # T per sample (2 mGauss; an HMC5883-class magnetometer)
    # GPS: the fix-to-fix jitter of a receiver with a good sky view; its slow wander of a metre or
    # so (multipath, atmosphere) is not modelled, nor does white noise of that size look like it.
    gps_noise_h: float = 0.05  # m per fix, north and east
    gps_noise_v: float = 0.1  # m per fix, up
    gps_vel_noise: float = 0.02  # m/s per fix, each axis

    def __post_init__(self) -> None:
        check(SENSOR_RULES, vars(self), ParameterError)


# Where home and the earth field are may be negative; every other figure is a size or a rate.
SIGNED = ("home_lat", "home_lon", "home_alt", "mag_north", "mag_east", "mag_down")
NOT_NUMBERS = ("sensor_noise", "seed")


def _sensor_rules() -> tuple[Rule, ...]:
    rules: list[Rule] = []
    for f in fields(SensorConfig):
        if f.name not in NOT_NUMBERS:
            rules += finite(f.name) + (() if f.name in SIGNED else at_least(0.0, f.name))
    low, high = HOME_ALT_RANGE
    # Earth's surface, within the ISA troposphere the barometer models (beyond it the pressure
    # formula and the WGS-84 conversion return garbage, or NaN, silently).
    return (*rules, Rule("home_lat", ">", -90.0, "must be in (-90, 90) deg"),
            Rule("home_lat", "<", 90.0, "must be in (-90, 90) deg"),
            Rule("home_lon", ">=", -180.0, "must be in [-180, 180] deg"),
            Rule("home_lon", "<=", 180.0, "must be in [-180, 180] deg"),
            Rule("home_alt", ">=", low, HOME_ALT_REASON), Rule("home_alt", "<=", high, HOME_ALT_REASON),
            *above(0.0, "gps_rate"))


SENSOR_RULES = _sensor_rules()


def earth_field(lat: float, lon: float, alt: float, year: float) -> tuple[float, float, float]:
    """The World Magnetic Model's field (north, east, down) in tesla at a place and decimal year."""
    from pygeomag import GeoMag  # only where a field is computed; the FMU takes it as parameters

    r = GeoMag().calculate(glat=lat, glon=lon, alt=alt / 1000.0, time=year, allow_date_outside_lifespan=True)
    return r.x * 1e-9, r.y * 1e-9, r.z * 1e-9


def specific_force(acceleration, g: float, rotation) -> tuple[float, float, float]:
    """Accelerometer reading in the body frame: R^T (a + g e3), with a the inertial acceleration."""
    fx, fy, fz = acceleration[0], acceleration[1], acceleration[2] + g
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation
    return (r00 * fx + r10 * fy + r20 * fz, r01 * fx + r11 * fy + r21 * fz, r02 * fx + r12 * fy + r22 * fz)


def barometer(altitude: float) -> tuple[float, float]:
    """ISA troposphere (pressure Pa, temperature K) at an altitude above mean sea level (m)."""
    temperature = ISA_T0 - ISA_LAPSE * altitude
    return ISA_P0 * (temperature / ISA_T0) ** ISA_EXPONENT, temperature


def magnetometer(field_ned, rotation) -> tuple[float, float, float]:
    """The earth field (north, east, down) seen in the body frame (FLU)."""
    north, east, down = field_ned
    return specific_force((east, north, -down), 0.0, rotation)  # R^T applied to the field in ENU


def gps_position(x: float, y: float, z: float, config: SensorConfig) -> tuple[float, float, float]:
    """(lat deg, lon deg, alt m) of the point x east, y north, z up of home (WGS-84)."""
    lat, lon, alt = pymap3d.enu2geodetic(x, y, z, config.home_lat, config.home_lon, config.home_alt)
    return float(lat), float(lon), float(alt)


SENSOR_OUTPUTS = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "mag_x", "mag_y", "mag_z",
                  "baro_pressure", "baro_temperature", "gps_lat", "gps_lon", "gps_alt", "gps_vn", "gps_ve", "gps_vd")


class SensorModel:
    """The noise state of one vehicle's sensors (biases, generator, the held GPS fix)."""

    def __init__(self, config: SensorConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.rng = random.Random(self.config.seed)
        self.gyro_bias = (0.0, 0.0, 0.0)
        self.accel_bias = (0.0, 0.0, 0.0)
        self.imu_noise = (0.0,) * 6
        self.baro_noise = 0.0
        self.mag_noise = (0.0, 0.0, 0.0)
        self._fix: tuple | None = None  # the last fix as taken: (x, y, z) ENU of home, then (vn, ve, vd)
        self._gps: tuple | None = None  # its geodetic form, once asked for (see gps)
        self.gps_time = -math.inf

    @property
    def gps(self) -> tuple | None:
        """(lat, lon, alt, vn, ve, vd) of the last fix, None before the first. The WGS-84
        conversion (about 0.2 ms in pymap3d, more than a whole internal step) runs when a reading
        or a snapshot asks for it, not at every fix: a host that never reads GPS never pays it."""
        if self._gps is None and self._fix is not None:
            x, y, z, vn, ve, vd = self._fix
            self._gps = (*gps_position(x, y, z, self.config), vn, ve, vd)
        return self._gps

    @gps.setter
    def gps(self, value: tuple | None) -> None:
        self._fix, self._gps = None, value

    def snapshot(self) -> dict:
        # Without noise the generator is never drawn from, so its state (625 numbers) is not copied.
        # With noise it stays a tuple (JSON turns tuples into lists when the FMU serialises its state).
        rng = self.rng.getstate() if self.config.sensor_noise else None
        return {"rng": rng, "gyro_bias": list(self.gyro_bias),
                "accel_bias": list(self.accel_bias), "imu_noise": list(self.imu_noise),
                "baro_noise": self.baro_noise, "mag_noise": list(self.mag_noise),
                "gps": None if self.gps is None else list(self.gps),
                "gps_time": None if self.gps_time == -math.inf else self.gps_time}

    def restore(self, snap: dict) -> None:
        if snap["rng"] is not None:
            version, internal, gauss_next = snap["rng"]
            self.rng.setstate((version, tuple(internal), gauss_next))
        self.gyro_bias = tuple(snap["gyro_bias"])
        self.accel_bias = tuple(snap["accel_bias"])
        self.imu_noise = tuple(snap["imu_noise"])
        self.baro_noise = snap["baro_noise"]
        self.mag_noise = tuple(snap["mag_noise"])
        self.gps = None if snap["gps"] is None else tuple(snap["gps"])
        self.gps_time = -math.inf if snap["gps_time"] is None else snap["gps_time"]

    def saved(self) -> tuple:
        """What sample() changes, to put back with roll_back() when the step it belongs to fails:
        references to immutable values (and the generator's state with noise on), no copies."""
        rng = self.rng.getstate() if self.config.sensor_noise else None
        return (rng, self.gyro_bias, self.accel_bias, self.imu_noise, self.baro_noise, self.mag_noise, self._fix,
                self._gps, self.gps_time)

    def roll_back(self, saved: tuple) -> None:
        rng, self.gyro_bias, self.accel_bias, self.imu_noise, self.baro_noise, self.mag_noise, self._fix, \
            self._gps, self.gps_time = saved
        if rng is not None:
            self.rng.setstate(rng)

    def sample(self, t: float, dt: float, position, velocity) -> None:
        """Draw this step's noise (over dt of IMU time) and take a GPS fix if one is due at t."""
        c = self.config
        if c.sensor_noise and dt > 0.0:
            g = self.rng.gauss
            root = math.sqrt(dt)
            self.gyro_bias = tuple(b + g(0.0, c.gyro_bias_walk * root) for b in self.gyro_bias)
            self.accel_bias = tuple(b + g(0.0, c.accel_bias_walk * root) for b in self.accel_bias)
            white_g, white_a = c.gyro_noise / root, c.accel_noise / root
            self.imu_noise = (g(0.0, white_a), g(0.0, white_a), g(0.0, white_a),
                              g(0.0, white_g), g(0.0, white_g), g(0.0, white_g))
            self.baro_noise = g(0.0, c.baro_noise)
            self.mag_noise = (g(0.0, c.mag_noise), g(0.0, c.mag_noise), g(0.0, c.mag_noise))
        period = 1.0 / c.gps_rate
        if t >= self.gps_time + period * (1.0 - 1e-9):
            first = self._fix is None and self._gps is None
            self.gps_time = t if first else self.gps_time + period * max(1, int((t - self.gps_time) / period + 1e-9))
            x, y, z = position
            vx, vy, vz = velocity
            if c.sensor_noise:
                g = self.rng.gauss
                x, y, z = x + g(0.0, c.gps_noise_h), y + g(0.0, c.gps_noise_h), z + g(0.0, c.gps_noise_v)
                vx, vy, vz = vx + g(0.0, c.gps_vel_noise), vy + g(0.0, c.gps_vel_noise), vz + g(0.0, c.gps_vel_noise)
            self._fix, self._gps = (x, y, z, vy, vx, -vz), None

    def readings(self, acceleration, g: float, rotation, rates, altitude: float) -> dict:
        """SENSOR_OUTPUTS but the GPS's (gps_readings) for the true acceleration, attitude, rates
        and altitude (AMSL)."""
        c = self.config
        ax, ay, az = specific_force(acceleration, g, rotation)
        n = self.imu_noise
        ba, bg = self.accel_bias, self.gyro_bias
        mx, my, mz = magnetometer((c.mag_north, c.mag_east, c.mag_down), rotation)
        pressure, temperature = barometer(altitude)
        return {
            "acc_x": ax + ba[0] + n[0], "acc_y": ay + ba[1] + n[1], "acc_z": az + ba[2] + n[2],
            "gyro_x": rates[0] + bg[0] + n[3], "gyro_y": rates[1] + bg[1] + n[4], "gyro_z": rates[2] + bg[2] + n[5],
            "mag_x": mx + self.mag_noise[0], "mag_y": my + self.mag_noise[1], "mag_z": mz + self.mag_noise[2],
            "baro_pressure": pressure + self.baro_noise, "baro_temperature": temperature,
        }

    def gps_readings(self) -> dict:
        """The GPS outputs: the last fix."""
        lat, lon, alt, vn, ve, vd = self.gps
        return {"gps_lat": lat, "gps_lon": lon, "gps_alt": alt, "gps_vn": vn, "gps_ve": ve, "gps_vd": vd}
