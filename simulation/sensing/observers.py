"""Observers: the state estimate x_hat the controller is fed, from the sensor models and the estimators.

An `Observer` is reset to the known initial state and then called once per control period with the true
state and its derivative; it reads its sensors (twip.simulation.sensing.sensor_models) and steps its estimators, whose
arithmetic is the SymPy expressions of twip.derivation.estimators, lambdified once per process
(`estimator_function`), so that the host and the generated C compute the same thing.

`make_observer` names:

- ``true``: no sensors, x_hat = x.
- ``paper``: section 6 and Fig. 13: theta by the complementary filter, theta_dot the pitch gyro, v, omega,
  x_v and the heading delta from the encoders (odometry: it does not drift here, where the wheels never
  slip; the gyro's yaw rate would drift with its bias), and (x, y) from the three-anchor closed form of
  eq. (42)'s layout (`uwb_closed_form`, height compensated) at the UWB rate, held between fixes.
- ``least_squares``: as ``paper`` but (x, y) by Gauss-Newton over the four ranges (`uwb_gauss_newton`).
- ``kalman``: theta and the gyro bias by the tilt Kalman filter (theta_dot = gyro - bias), (x, y, delta, v)
  by the EKF (UWB ranges, encoder v, the fused gyro and encoder yaw rate), omega that fused rate, x_v from
  the encoders.

Bad readings never reach the estimators: a non-finite range or a dropout is passed as 0 with its flag 0
(left out; the position is held when nothing is left), a non-finite gyro axis holds its last finite value
(flag 0 for the EKF), a non-finite accelerometer sample is skipped (acc_valid 0: gyro only), so x_hat
stays finite. A stuck gyro (constant output) is not detected: the tilt filters' accelerometer terms keep
theta bounded, and theta_dot is the stuck value.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from functools import cache

import numpy as np

from ...params import PhysicalParams
from ...params.sensors import SensorSettings
from ..loop.closed_loop import Observer, TrueState
from .sensor_models import SensorReadings, Sensors

OBSERVER_NAMES = ("true", "paper", "least_squares", "kalman")
#: The ranges' chi-square gate (twip.derivation.estimators, "Outlier gating"): the 99 % quantile of
#: chi-square with one degree of freedom, so a good range is rejected once in a hundred and a
#: non-line-of-sight range 2.6 standard deviations of its innovation long or more always.
NIS_GATE_99 = 6.635
_X, _Y, _DELTA, _OMEGA, _XV, _V, _THETA, _THETA_DOT = range(8)
#: Initial standard deviations of the EKF's (x, y, delta, v) and the tilt filter's theta: the initial
#: state is known, up to what a start pose is measured to.
INITIAL_STD = (0.01, 0.01, 0.01, 0.01)
INITIAL_THETA_STD = 0.01


@cache
def estimator_function(name: str) -> Callable[..., tuple[np.ndarray, ...]]:
    """The estimator `name` of twip.derivation.estimators as a NumPy function, built once per process.

    Parameters
    ----------
    name : str
        A key of ``ESTIMATORS``.

    Returns
    -------
    callable
        ``f(*inputs) -> outputs``: one 1-D array (or sequence) per input port, in port order; one 1-D
        array per output port.
    """
    import sympy as sp

    from ...derivation.estimators import ESTIMATORS

    estimator = ESTIMATORS[name]()
    steps = list(estimator.steps)
    function = sp.lambdify([list(port.symbols) for port in estimator.inputs],
                           [port.expr for port in estimator.outputs], modules="numpy",
                           cse=lambda exprs: (steps, exprs))

    def evaluate(*inputs):
        return tuple(np.asarray(out, dtype=float).reshape(-1) for out in function(*inputs))

    evaluate.__doc__ = estimator.summary
    evaluate.estimator = estimator
    return evaluate


def estimator_gains(sensor_settings: SensorSettings, params: PhysicalParams, dt: float) -> dict[str, np.ndarray]:
    """The settings each estimator step takes (its ``k`` port and Gauss-Newton's gate), from the sensors'
    and the fusion's settings: the observers' and the loop's (twip.simulation.loop.loop_run).

    Parameters
    ----------
    sensor_settings : SensorSettings
    params : PhysicalParams
        The vehicle's r and D.
    dt : float
        Control period [s].

    Returns
    -------
    dict
        ``complementary`` (tau, dt), ``kalman`` (dt, q_theta, q_bias, r_acc), ``odometry`` (cpr, dt,
        tau_v), ``ekf`` (dt, q_xy, q_v, var_gyro, var_enc_omega, var_v, var_range, var_heading,
        nis_gate) and ``gate`` (var_range, nis_gate).
    """
    s, p = sensor_settings, params.values
    imu, fusion = s.imu, s.fusion
    gyro_var = imu.gyro_noise_density**2 * imu.sample_rate / 2 + imu.gyro_bias**2
    count = 2 * math.pi / s.encoders.counts_per_revolution
    r, D = p["r"], p["D"]
    return {
        "complementary": np.array([1 / (2 * math.pi * fusion.crossover_hz), dt]),
        "kalman": np.array([dt, imu.gyro_noise_density**2, imu.gyro_bias_random_walk**2, fusion.accel_angle_std**2]),
        "odometry": np.array([s.encoders.counts_per_revolution, dt, fusion.speed_time_constant]),
        # EKF: var of the gyro yaw rate, of the encoders' raw omega and v per period (quantisation of two
        # counts each: (count^2 / 6) per wheel difference), of a range, of the odometry's heading
        "ekf": np.array([dt, fusion.position_process_noise**2, fusion.speed_process_noise**2, gyro_var,
                         (r * count / (D * dt))**2 / 3, (r * count / dt)**2 / 12 + r**2 * gyro_var,
                         s.uwb.range_noise**2, fusion.heading_std**2, NIS_GATE_99]),
        "gate": np.array([s.uwb.range_noise**2, NIS_GATE_99]),   # Gauss-Newton's residual test
    }


def _finite_or(value: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(value where finite else fallback, 1.0 where finite else 0.0)."""
    ok = np.isfinite(value)
    return np.where(ok, value, fallback), ok.astype(float)


def sanitized_ranges(ranges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ranges, valid): a non-finite or non-positive range becomes 0 with valid 0."""
    ok = np.isfinite(ranges) & (ranges > 0)
    return np.where(ok, ranges, 0.0), ok.astype(float)


@dataclass
class ObserverLog:
    """What an observer saw and estimated, one row per control period.

    Attributes
    ----------
    t : list of float
    x, x_hat : list of ndarray (8,)
        True state and estimate.
    ranges : list of ndarray (4,)
        UWB ranges as read (NaN between updates and for dropouts).
    gyro, accel : list of ndarray (3,)
    counts : list of ndarray (2,)
    """

    t: list = field(default_factory=list)
    x: list = field(default_factory=list)
    x_hat: list = field(default_factory=list)
    ranges: list = field(default_factory=list)
    gyro: list = field(default_factory=list)
    accel: list = field(default_factory=list)
    counts: list = field(default_factory=list)

    def append(self, t: float, x: np.ndarray, x_hat: np.ndarray, readings: SensorReadings | None) -> None:
        """Record one period: the time, the true state, the estimate and the sensors' readings."""
        self.t.append(t)
        self.x.append(np.array(x, dtype=float))
        self.x_hat.append(np.array(x_hat, dtype=float))
        if readings is not None:
            self.ranges.append(readings.ranges)
            self.gyro.append(readings.gyro)
            self.accel.append(readings.accel)
            self.counts.append(readings.counts)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every column as an array (rows = periods); ``error`` is x_hat - x."""
        out = {name: np.array(getattr(self, name)) for name in ("t", "x", "x_hat", "ranges", "gyro", "accel",
                                                                  "counts")}
        out["error"] = out["x_hat"] - out["x"] if len(self.t) else np.zeros((0, 8))
        return out


class TrueObserver(TrueState):
    """x_hat = x (no sensors), what it saw logged like a `SensorObserver`'s."""

    def __init__(self):
        self.log = ObserverLog()

    def reset(self, x0: np.ndarray) -> None:
        self.log = ObserverLog()

    def estimate(self, t: float, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        x_hat = super().estimate(t, x, xdot)
        self.log.append(t, x, x_hat, None)
        return x_hat


class SensorObserver:
    """An observer from the sensor models and the estimators (``paper``, ``least_squares``, ``kalman``).

    Parameters
    ----------
    name : str
        One of ``paper``, ``least_squares``, ``kalman``.
    sensor_settings : SensorSettings
    params : PhysicalParams
        The vehicle (sensor models) and the estimators' nominal r, D.
    dt : float
        Control period [s].
    seed : int
    functions : mapping of str to callable, optional
        The estimator steps by name, each called like `estimator_function`'s; default those, on the
        host. `twip.simulation.mcu.pil.PilEstimators` runs them on the emulated MCU instead.

    Attributes
    ----------
    sensors : Sensors
    log : ObserverLog
    fault : callable or None
        A test hook: ``fault(readings) -> readings`` before the estimators see them (a stuck gyro, an Inf).
    """

    def __init__(self, name: str, sensor_settings: SensorSettings, params: PhysicalParams, dt: float, seed: int,
                 functions: Mapping[str, Callable[..., tuple[np.ndarray, ...]]] | None = None):
        if name not in OBSERVER_NAMES[1:]:
            raise ValueError(f"observer '{name}': expected one of {', '.join(OBSERVER_NAMES[1:])}")
        self.name = name
        self.settings = sensor_settings
        self.params = params
        self.dt = float(dt)
        self.sensors = Sensors(sensor_settings, params, seed)
        self.fault: Callable[[SensorReadings], SensorReadings] | None = None
        self._functions = functions
        self.log = ObserverLog()
        s, p = sensor_settings, params.values
        self._anchors = np.array(s.uwb.anchors, dtype=float).reshape(-1)
        self._tag = np.array([s.uwb.tag_height, p["r"]])
        self._wheels = np.array([p["r"], p["D"]])
        gains = estimator_gains(sensor_settings, params, self.dt)
        self._complementary_k, self._kalman_k = gains["complementary"], gains["kalman"]
        self._odometry_k, self._ekf_k, self._gate = gains["odometry"], gains["ekf"], gains["gate"]
        self.rejected = 0   # ranges the chi-square gate left out since the reset
        for needed in self._needed():
            self._estimator(needed)
        self.reset(np.zeros(8))

    def _estimator(self, name: str) -> Callable[..., tuple[np.ndarray, ...]]:
        """The step `name`: from `functions` when given, else the host's."""
        return estimator_function(name) if self._functions is None else self._functions[name]

    def _needed(self) -> tuple[str, ...]:
        position = {"paper": "uwb_closed_form", "least_squares": "uwb_gauss_newton", "kalman": "ekf"}[self.name]
        tilt = "tilt_kalman" if self.name == "kalman" else "tilt_complementary"
        return position, tilt, "encoder_odometry"

    def reset(self, x0: np.ndarray) -> None:
        """Start at x0: the sensors from their seed, the estimators at x0, the encoders' origin where they read."""
        x0 = np.array(x0, dtype=float)
        self.sensors.reset()
        self.log = ObserverLog()
        self.rejected = 0
        self._x_hat = x0.copy()
        self._gyro = np.zeros(3)
        self._theta = x0[_THETA]
        self._tilt = np.array([x0[_THETA], 0.0, INITIAL_THETA_STD**2, 0.0, self.settings.imu.gyro_bias**2])
        counts = self.sensors.encoders.measure(x0).astype(float)
        self._origin = np.array([counts[0], counts[1], x0[_THETA], x0[_XV], x0[_DELTA]])
        self._counts_prev = counts
        self._speeds = np.array([x0[_V], x0[_OMEGA]])
        self._started = False   # the first period has no count difference: its speeds are x0's
        self._fix = x0[[_X, _Y]].copy()
        P = np.diag(np.square(INITIAL_STD))
        self._ekf = np.array([x0[_X], x0[_Y], x0[_DELTA], x0[_V], *(P[i, j] for i in range(4) for j in range(i, 4))])

    def estimate(self, t: float, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """Read the sensors at t and step the estimators; x_hat (8,)."""
        readings = self.sensors.read(t, np.asarray(x, dtype=float), np.asarray(xdot, dtype=float))
        if self.fault is not None:
            readings = self.fault(readings)
        x_hat = self.update(readings)
        self.log.append(t, x, x_hat, readings)
        return x_hat

    def update(self, readings: SensorReadings) -> np.ndarray:
        """Step the estimators on one period's readings; x_hat (8,), finite whatever the readings."""
        gyro, gyro_ok = _finite_or(np.asarray(readings.gyro, dtype=float), self._gyro)
        self._gyro = gyro
        accel = np.asarray(readings.accel, dtype=float)
        acc_ok = float(np.all(np.isfinite(accel[[0, 2]])) and readings.imu_new)
        accel = np.where(np.isfinite(accel), accel, 0.0)
        imu = (gyro[1], accel[0], accel[2], acc_ok)

        if self.name == "kalman":
            tilt, theta_dot = self._estimator("tilt_kalman")(self._tilt, imu, self._kalman_k)
            self._tilt = tilt
            theta, theta_dot = tilt[0], theta_dot[0]
        else:
            theta = self._estimator("tilt_complementary")((self._theta,), imu, self._complementary_k)[0][0]
            theta_dot = gyro[1]
        self._theta = theta

        counts = np.asarray(readings.counts, dtype=float)
        counts, _ = _finite_or(counts, self._counts_prev)
        (odometry,) = self._estimator("encoder_odometry")(
            (*counts, *self._counts_prev), self._origin, self._speeds, (theta, theta_dot), self._odometry_k,
            self._wheels)
        self._counts_prev = counts
        enc_ok = float(self._started)
        if self._started:
            self._speeds = odometry[[2, 3]]
        self._started = True
        x_v, delta_enc, _, _, v_raw, omega_raw = odometry
        v_enc, omega_enc = self._speeds

        ranges, valid = sanitized_ranges(np.asarray(readings.ranges, dtype=float))
        if not readings.uwb_new:
            valid = np.zeros(4)
        x_hat = np.empty(8)
        if self.name == "kalman":
            state, omega, rejected = self._estimator("ekf")(
                self._ekf, ranges, valid, self._anchors, self._tag, (theta,), (gyro[0], gyro[2], gyro_ok[[0, 2]].min()),
                (v_raw, omega_raw, delta_enc, enc_ok), self._ekf_k)
            self.rejected += int(round(float(np.sum(rejected))))
            self._ekf = state
            x_hat[[_X, _Y, _DELTA, _V]] = state[:4]
            x_hat[_OMEGA] = omega[0]
        else:
            attitude = (theta, delta_enc)
            if self.name == "paper":
                position, _ = self._estimator("uwb_closed_form")(ranges[:3], valid[:3], self._anchors[:9],
                                                                     self._tag, attitude, self._fix)
            else:
                position, _, rejected = self._estimator("uwb_gauss_newton")(ranges, valid, self._anchors, self._tag,
                                                                            attitude, self._fix, self._gate)
                self.rejected += int(round(float(np.sum(rejected))))
            self._fix = position
            x_hat[[_X, _Y]] = position
            x_hat[_DELTA], x_hat[_V], x_hat[_OMEGA] = delta_enc, v_enc, omega_enc
        x_hat[_XV], x_hat[_THETA], x_hat[_THETA_DOT] = x_v, theta, theta_dot
        if not np.all(np.isfinite(x_hat)):   # cannot happen with finite inputs; never hand the controller a NaN
            x_hat = np.where(np.isfinite(x_hat), x_hat, self._x_hat)
        self._x_hat = x_hat
        return x_hat.copy()


def make_observer(name: str, sensor_settings: SensorSettings, params: PhysicalParams, dt: float,
                  seed: int, functions: Mapping[str, Callable[..., tuple[np.ndarray, ...]]] | None = None
                  ) -> Observer:
    """An observer by name.

    Parameters
    ----------
    name : str
        One of `OBSERVER_NAMES`: ``true``, ``paper``, ``least_squares``, ``kalman``.
    sensor_settings : SensorSettings
        twip.params.sensors.load_sensors().
    params : PhysicalParams
        The vehicle: r, D and g of the sensor models and the estimators.
    dt : float
        Control period [s].
    seed : int
        Seeds the sensors' noise.
    functions : mapping of str to callable, optional
        Where the estimator steps run (see `SensorObserver`); default the host.

    Returns
    -------
    Observer

    Raises
    ------
    ValueError
        On an unknown name, or ``paper`` with A0, A1, A2 on one line (its closed form needs a triangle).
    """
    if name == "true":
        return TrueObserver()
    if name == "paper":
        (x0, y0, _), (x1, y1, _), (x2, y2, _) = sensor_settings.uwb.anchors[:3]
        if abs((x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)) < 1e-9:
            raise ValueError("observer 'paper': anchors A0, A1, A2 are on one line; the closed form needs a triangle")
    return SensorObserver(name, sensor_settings, params, dt, seed, functions)


# ---------------------------------------------------------------------------------------------------------
# The UWB methods under the same noise.

UWB_METHODS = ("printed", "closed_form", "gauss_newton")


def uwb_error_statistics(sensor_settings: SensorSettings, params: PhysicalParams, n: int = 400, seed: int = 0,
                         margin: float = 1.0, outliers: bool = False) -> dict[str, dict[str, float]]:
    """Position errors of each UWB method on the same noisy ranges, upright (theta = 0).

    Tag positions are uniform over the anchors' bounding rectangle shrunk by `margin`; each gets one set
    of four ranges. ``printed`` is eq. (42) in A0's frame (X_2 = A2_x - A0_x, Y_1 = A1_y - A0_y), its
    result moved by A0; ``closed_form`` the height-compensated three-anchor form; ``gauss_newton`` the
    four-range least squares from the true position plus 0.1 m of Gaussian offset (a previous fix).

    Parameters
    ----------
    sensor_settings : SensorSettings
    params : PhysicalParams
    n : int
        Number of positions.
    seed : int
    margin : float
        [m].
    outliers : bool
        With the settings' outliers and dropouts (a dropped range leaves a method's fix at its start:
        the true position for the closed forms, the offset one for Gauss-Newton); default without.

    Returns
    -------
    dict
        method -> {"rms", "max", "bias_x", "bias_y", "std_x", "std_y"} [m], the errors of the axle (x, y).
    """
    uwb = sensor_settings.uwb
    if not outliers:
        uwb = replace(uwb, outlier_probability=0.0, dropout_probability=0.0)
    settings = replace(sensor_settings, uwb=uwb)
    sensors = Sensors(settings, params, seed)
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])
    anchors = np.array(uwb.anchors)
    low, high = anchors[:, :2].min(axis=0) + margin, anchors[:, :2].max(axis=0) - margin
    flat = anchors.reshape(-1)
    tag = (uwb.tag_height, params.values["r"])
    errors = {method: [] for method in UWB_METHODS}
    for _ in range(n):
        x = np.zeros(8)
        x[[_X, _Y]] = rng.uniform(low, high)
        x[_DELTA] = rng.uniform(-math.pi, math.pi)
        sensors.uwb._rate.next = 0.0
        ranges, valid = sanitized_ranges(sensors.uwb.measure(0.0, x)[0])
        truth = x[[_X, _Y]]
        X_2, Y_1 = anchors[2, 0] - anchors[0, 0], anchors[1, 1] - anchors[0, 1]
        (printed,) = estimator_function("uwb_printed")(ranges[:3], (X_2, Y_1))
        fix = np.all(valid[:3] > 0)
        errors["printed"].append(anchors[0, :2] + printed - truth if fix else np.zeros(2))
        closed, _ = estimator_function("uwb_closed_form")(ranges[:3], valid[:3], flat[:9], tag, (0.0, x[_DELTA]),
                                                           truth)
        errors["closed_form"].append(closed - truth)
        start = truth + 0.1 * rng.standard_normal(2)
        fitted, _, _ = estimator_function("uwb_gauss_newton")(ranges, valid, flat, tag, (0.0, x[_DELTA]), start,
                                                               (uwb.range_noise**2, NIS_GATE_99))
        errors["gauss_newton"].append(fitted - truth)
    out = {}
    for method, rows in errors.items():
        e = np.array(rows)
        norm = np.hypot(e[:, 0], e[:, 1])
        out[method] = {"rms": float(np.sqrt(np.mean(norm**2))), "max": float(norm.max()),
                       "bias_x": float(e[:, 0].mean()), "bias_y": float(e[:, 1].mean()),
                       "std_x": float(e[:, 0].std(ddof=1)), "std_y": float(e[:, 1].std(ddof=1))}
    return out
