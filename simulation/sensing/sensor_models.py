"""Seeded models of the vehicle's sensors: UWB ranging, the MPU-6050 IMU and the wheel encoders.

Each model reads the true state x = (x, y, delta, omega, x_v, v, theta, theta_dot) and, for the
accelerometer, its derivative xdot, and returns what the sensor would report. Noise comes from a
`numpy.random.Generator` seeded by the caller, so a run is a function of its seed.

Geometry (derivation/twip_mechanics.py): world Z up, the axle midpoint at (x, y, r), the body frame
R_b = R_z(delta) R_y(theta) with X forward, Y along the axle (left wheel at +D/2), Z along the mast.
A point at height h on the mast is at (x, y, r) + h (sin(theta) cos(delta), sin(theta) sin(delta), cos(theta)).

- UWB: the 3-D distance from each anchor to the tag (at ``tag_height`` on the mast), plus Gaussian noise,
  with probability ``outlier_probability`` a positive exponential non-line-of-sight bias, with probability
  ``dropout_probability`` NaN; new ranges only at the update rate (between updates: none).
- Gyro: the body's angular velocity in body axes, R_b^T (omega e_z + theta_dot R_z e_y) =
  (-omega sin(theta), theta_dot, omega cos(theta)): the pitch axis reads theta_dot, the body's yaw axis
  omega cos(theta) (it is tilted from the world vertical). Plus a bias (a constant drawn once, plus a
  random walk) and white noise of std density * sqrt(sample_rate / 2).
- Accelerometer: the specific force in body axes, f = R_b^T (a_p + g e_z) with a_p the acceleration of the
  IMU at ``mount_height`` h on the mast. In the yaw frame (forward, left, up), which turns at omega, with
  s = sin(theta), c = cos(theta) and the rates of xdot (v_dot, omega_dot, theta_ddot):
  a_p = (v_dot + h (theta_ddot c - theta_dot^2 s) - h omega^2 s,
  v omega + 2 h theta_dot omega c + h omega_dot s,
  -h (theta_ddot s + theta_dot^2 c))
  (the axle's acceleration plus the relative, Coriolis, Euler and centripetal terms of the mast point),
  and f = R_y(theta)^T (a_p + g e_z). At rest f = g (-s, 0, c). `tests/test_sensors.py` checks it against
  the second derivative of the position by SymPy.
- Encoders: the wheel angles relative to the body, phi_l,r = theta_l,r - theta, quantised to
  counts = floor(phi cpr / (2 pi)). Rolling without slip (32) gives the absolute wheel angles from the
  state exactly, theta_l,r = (x_v -+ delta D / 2) / r (zero at x_v = delta = 0), so no integration is needed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...params import PhysicalParams
from ...params.sensors import EncoderSettings, ImuSettings, SensorSettings, UwbSettings


def noise_seeds(seed: int, count: int) -> tuple[int, ...]:
    """`count` independent integer seeds from the root `seed` (``numpy.random.SeedSequence(seed).spawn``):
    one per run of a set, each the seed of its sensors' draws."""
    return tuple(int(child.generate_state(1)[0]) for child in np.random.SeedSequence(seed).spawn(count))

_X, _Y, _DELTA, _OMEGA, _XV, _V, _THETA, _THETA_DOT = range(8)
#: Slack on update times [s]: a sample is due when t >= its time - this, against float sums of dt.
_TIME_SLACK = 1e-9


def mast_point(x: np.ndarray, height: float, r: float) -> np.ndarray:
    """World position of the point at `height` on the mast (the body's Z axis through the axle midpoint).

    Parameters
    ----------
    x : ndarray, shape (8,)
        State.
    height : float
        Distance from the axle along the body's Z axis [m].
    r : float
        Wheel radius [m] (the axle's height).

    Returns
    -------
    ndarray, shape (3,)
    """
    s, c = np.sin(x[_THETA]), np.cos(x[_THETA])
    return np.array([x[_X] + height * s * np.cos(x[_DELTA]), x[_Y] + height * s * np.sin(x[_DELTA]),
                     r + height * c])


def body_rates(x: np.ndarray) -> np.ndarray:
    """Angular velocity of the body in body axes, (-omega sin(theta), theta_dot, omega cos(theta)) [rad/s]."""
    return np.array([-x[_OMEGA] * np.sin(x[_THETA]), x[_THETA_DOT], x[_OMEGA] * np.cos(x[_THETA])])


def specific_force(x: np.ndarray, xdot: np.ndarray, height: float, g: float) -> np.ndarray:
    """Specific force (acceleration minus gravity) at `height` on the mast, in body axes [m/s^2].

    Parameters
    ----------
    x, xdot : ndarray, shape (8,)
        State and its derivative (v_dot, omega_dot, theta_ddot are read from xdot).
    height : float
        IMU distance from the axle along the body's Z axis [m].
    g : float
        Gravity [m/s^2].

    Returns
    -------
    ndarray, shape (3,)
        (f_x, f_y, f_z); at rest g (-sin(theta), 0, cos(theta)).
    """
    s, c = np.sin(x[_THETA]), np.cos(x[_THETA])
    omega, v, theta_dot = x[_OMEGA], x[_V], x[_THETA_DOT]
    v_dot, omega_dot, theta_ddot = xdot[_V], xdot[_OMEGA], xdot[_THETA_DOT]
    h = height
    a1 = v_dot + h * (theta_ddot * c - theta_dot**2 * s) - h * omega**2 * s
    a2 = v * omega + 2 * h * theta_dot * omega * c + h * omega_dot * s
    a3 = -h * (theta_ddot * s + theta_dot**2 * c) + g
    return np.array([c * a1 - s * a3, a2, s * a1 + c * a3])   # R_y(theta)^T (a_p + g e_z)


def wheel_angles(x: np.ndarray, r: float, D: float) -> np.ndarray:
    """The wheels' angles relative to the body, (phi_l, phi_r) = ((x_v -+ delta D / 2) / r - theta) [rad]."""
    return np.array([(x[_XV] - x[_DELTA] * D / 2) / r - x[_THETA], (x[_XV] + x[_DELTA] * D / 2) / r - x[_THETA]])


class _Rate:
    """Sample times k / rate: `due(t)` is True once per period, at the first call at or after each."""

    def __init__(self, rate_hz: float):
        self.period = 1.0 / rate_hz
        self.next = 0.0

    def due(self, t: float) -> bool:
        if t < self.next - _TIME_SLACK:
            return False
        self.next = (np.floor((t + _TIME_SLACK) / self.period) + 1) * self.period
        return True


class UwbRanging:
    """Two-way ranging from each anchor to the tag.

    Parameters
    ----------
    settings : UwbSettings
    r : float
        Wheel radius [m].
    rng : numpy.random.Generator
    """

    def __init__(self, settings: UwbSettings, r: float, rng: np.random.Generator):
        self.settings = settings
        self.anchors = np.array(settings.anchors)
        self.r = r
        self.rng = rng
        self._rate = _Rate(settings.rate_hz)

    def true_ranges(self, x: np.ndarray) -> np.ndarray:
        """The noiseless 3-D distances anchor -> tag [m], shape (4,)."""
        tag = mast_point(x, self.settings.tag_height, self.r)
        return np.linalg.norm(self.anchors - tag, axis=1)

    def measure(self, t: float, x: np.ndarray) -> tuple[np.ndarray, bool]:
        """(ranges, new): at an update time four new ranges (NaN where dropped), else NaN and False."""
        if not self._rate.due(t):
            return np.full(len(self.anchors), np.nan), False
        s, n = self.settings, len(self.anchors)
        ranges = self.true_ranges(x) + s.range_noise * self.rng.standard_normal(n)
        outlier = self.rng.random(n) < s.outlier_probability
        ranges = ranges + outlier * self.rng.exponential(s.outlier_bias, n)   # scale 0: no bias
        ranges[self.rng.random(n) < s.dropout_probability] = np.nan
        return ranges, True


class Imu:
    """MPU-6050: 3-axis gyro and accelerometer in body axes, at its sample rate (held between samples).

    Parameters
    ----------
    settings : ImuSettings
    g : float
        Gravity [m/s^2].
    rng : numpy.random.Generator
    """

    def __init__(self, settings: ImuSettings, g: float, rng: np.random.Generator):
        self.settings = settings
        self.g = g
        self.rng = rng
        self._rate = _Rate(settings.sample_rate)
        bandwidth = np.sqrt(settings.sample_rate / 2)
        self.gyro_std = settings.gyro_noise_density * bandwidth
        self.accel_std = settings.accel_noise_density * bandwidth
        self.gyro_bias = settings.gyro_bias * rng.standard_normal(3)
        self.accel_bias = settings.accel_bias * rng.standard_normal(3)
        self._held = (np.zeros(3), np.array([0.0, 0.0, g]))

    def measure(self, t: float, x: np.ndarray, xdot: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """(gyro [rad/s], accel [m/s^2], new), body axes; the last sample again (new False) between samples."""
        if not self._rate.due(t):
            return self._held[0].copy(), self._held[1].copy(), False
        s = self.settings
        gyro = body_rates(x) + self.gyro_bias + self.gyro_std * self.rng.standard_normal(3)
        accel = (specific_force(x, xdot, s.mount_height, self.g) + self.accel_bias
                 + self.accel_std * self.rng.standard_normal(3))
        walk = s.gyro_bias_random_walk * np.sqrt(self._rate.period)
        self.gyro_bias = self.gyro_bias + walk * self.rng.standard_normal(3)
        self._held = (gyro, accel)
        return gyro.copy(), accel.copy(), True


class Encoders:
    """Quadrature encoders on both wheels: counts of the wheel angle relative to the body.

    Parameters
    ----------
    settings : EncoderSettings
    r, D : float
        Wheel radius and wheel base [m].
    """

    def __init__(self, settings: EncoderSettings, r: float, D: float):
        self.settings = settings
        self.r, self.D = r, D

    def measure(self, x: np.ndarray) -> np.ndarray:
        """Counts (left, right), int64: floor(phi cpr / (2 pi))."""
        phi = wheel_angles(x, self.r, self.D)
        return np.floor(phi * self.settings.counts_per_revolution / (2 * np.pi)).astype(np.int64)


@dataclass
class SensorReadings:
    """What the sensors report at one control period.

    Attributes
    ----------
    t : float
    ranges : ndarray, shape (4,)
        UWB ranges A0-A3 [m]; NaN where dropped, and all NaN when `uwb_new` is False.
    uwb_new : bool
    gyro : ndarray, shape (3,)
        Body-axis rates [rad/s].
    accel : ndarray, shape (3,)
        Body-axis specific force [m/s^2].
    imu_new : bool
    counts : ndarray, shape (2,)
        Encoder counts (left, right).
    """

    t: float
    ranges: np.ndarray
    uwb_new: bool
    gyro: np.ndarray
    accel: np.ndarray
    imu_new: bool
    counts: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=np.int64))


class Sensors:
    """The vehicle's sensors, seeded.

    Parameters
    ----------
    settings : SensorSettings
    params : PhysicalParams
        r, D and g of the vehicle.
    seed : int
        Seeds the UWB and IMU generators (`numpy.random.SeedSequence(seed).spawn(2)`).
    """

    def __init__(self, settings: SensorSettings, params: PhysicalParams, seed: int):
        self.settings = settings
        self.params = params
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        """Back to t = 0: fresh generators from the seed, a new bias draw, the next sample due now."""
        uwb_seed, imu_seed = np.random.SeedSequence(self.seed).spawn(2)
        p = self.params.values
        self.uwb = UwbRanging(self.settings.uwb, p["r"], np.random.default_rng(uwb_seed))
        self.imu = Imu(self.settings.imu, p["g"], np.random.default_rng(imu_seed))
        self.encoders = Encoders(self.settings.encoders, p["r"], p["D"])

    def read(self, t: float, x: np.ndarray, xdot: np.ndarray) -> SensorReadings:
        """Every sensor's report at time t, true state x and its derivative xdot."""
        ranges, uwb_new = self.uwb.measure(t, x)
        gyro, accel, imu_new = self.imu.measure(t, x, xdot)
        return SensorReadings(t, ranges, uwb_new, gyro, accel, imu_new, self.encoders.measure(x))
