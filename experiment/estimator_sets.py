"""The estimator sets of the experiment: one `twip.simulation.loop.closed_loop.Observer` per set and seed.

``"true"`` is the controller fed the true state (`twip.simulation.sensing.observers.TrueObserver`), which needs
no sensor model. Every other set but one is `twip.simulation.sensing.observers.make_observer`'s, configured by
the [sensors] tables of the scenario file (`twip.params.sensors`), its estimator steps evaluated where the
backend says: the generated C on the host (`CBackend.estimators`), the emulated MCU
(`PilBackend.estimators`), or SymPy's lambdified steps for the NumPy backend.

``"paper_smoothed"`` is the paper's set with its position smoothed (`SmoothedPosition`): in the ``paper``
set each raw fix is held until the next, 100 ms later, and drives lambda_3 = 20 of the outer loop
directly; it falls within 3 s on every seed, with noise-free ranges too (the experiment report's "what
its fall depends on"). The paper reports "cm-level" errors and runs no Kalman filter, so its vehicle (or
its tag's firmware) most likely smoothed the fixes. The reading chosen here is the simplest such
smoothing: the encoders' dead reckoning, pulled towards each held fix at a first-order crossover of
`POSITION_CROSSOVER_HZ`, one line per period.

Latency (`with_latency`): the UWB ranges and the IMU samples can reach the estimators later than they
were measured (`DelayedReadings`, through the sensor observer's reading hook), and the torques can come
whole control periods after the measurement (`DelayedEstimate`: the controller is fed the estimate of
that many periods ago, which for a discrete loop with zero-order hold is the same loop).
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

from ..params import PhysicalParams
from ..params.names import State
from ..params.sensors import SensorSettings
from ..simulation.loop.backends import Backend
from ..simulation.loop.closed_loop import Observer
from ..simulation.sensing import observers as estimation

#: The set without sensors.
TRUE_STATE = "true"
#: The paper's set with its position fixes blended with dead reckoning.
PAPER_SMOOTHED = "paper_smoothed"
#: The crossover of that blend [Hz]: a time constant of 3.2 s, about 32 fixes averaged at 10 Hz (their
#: noise falls by sqrt(2 * 32) = 8), while the encoders' heading and distance drift far less over it.
POSITION_CROSSOVER_HZ = 0.05


class SmoothedPosition:
    """An observer whose (x, y) is the dead reckoning of `inner`'s v and delta, blended with its fixes.

    Each period: p' = p + dt v_hat (cos delta_hat, sin delta_hat) (the encoders' dead reckoning, with the
    previous period's v_hat and delta_hat), then p <- p' + (2 pi f_c dt) (fix - p'), with the fix
    `inner`'s (x, y) (held between UWB updates) and f_c the crossover; every other component is
    `inner`'s. Attribute lookups it does not answer (``log``, ``sensors``, ``fault``) go to `inner`.
    """

    def __init__(self, inner, dt: float, crossover_hz: float = POSITION_CROSSOVER_HZ):
        self.inner, self.dt = inner, float(dt)
        self.gain = 2 * math.pi * crossover_hz * self.dt
        self._position = np.zeros(2)
        self._previous = None

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def __setattr__(self, name, value):
        if name == "fault":
            setattr(self.inner, name, value)
        else:
            object.__setattr__(self, name, value)

    def reset(self, x0: np.ndarray) -> None:
        """Start `inner` and the dead reckoning at `x0`."""
        self.inner.reset(x0)
        self._position = np.array(x0, dtype=float)[[State.x, State.y]]
        self._previous = np.array(x0, dtype=float)

    def estimate(self, t: float, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """`inner`'s estimate with (x, y) the blend of the class docstring."""
        x_hat = np.array(self.inner.estimate(t, x, xdot), dtype=float)
        v, delta = self._previous[State.v], self._previous[State.delta]
        fix = x_hat[[State.x, State.y]]
        predicted = self._position + self.dt * v * np.array([math.cos(delta), math.sin(delta)])
        self._position = predicted + self.gain * (fix - predicted)
        x_hat[[State.x, State.y]] = self._position
        self._previous = x_hat
        return x_hat.copy()


class DelayedReadings:
    """A reading hook (``SensorObserver.fault``) that hands the estimators the UWB ranges `uwb` periods
    and the IMU samples `imu` periods after they were measured (the encoders as read)."""

    def __init__(self, uwb: int, imu: int):
        self.uwb, self.imu = int(uwb), int(imu)
        self._queue = collections.deque()

    def __call__(self, readings):
        self._queue.append(readings)
        depth = max(self.uwb, self.imu) + 1
        while len(self._queue) > depth:
            self._queue.popleft()
        past = list(self._queue)

        def older(periods):
            return past[-1 - periods] if len(past) > periods else None

        out = readings
        late_uwb, late_imu = older(self.uwb), older(self.imu)
        out = dataclasses.replace(out, ranges=np.full(4, np.nan) if late_uwb is None else late_uwb.ranges,
                                  uwb_new=False if late_uwb is None else late_uwb.uwb_new)
        if late_imu is not None:
            out = dataclasses.replace(out, gyro=late_imu.gyro, accel=late_imu.accel, imu_new=late_imu.imu_new)
        return out


class DelayedEstimate:
    """An observer feeding the controller `inner`'s estimate of `periods` control periods ago (the
    initial state before that): a computation that applies each period's torques `periods` ticks
    later."""

    def __init__(self, inner, periods: int):
        self.inner, self.periods = inner, int(periods)
        self._queue = collections.deque()

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def reset(self, x0: np.ndarray) -> None:
        """Start `inner` at `x0`, and the queue with `x0` for the first `periods` periods."""
        self.inner.reset(x0)
        self._queue = collections.deque([np.array(x0, dtype=float)] * self.periods)

    def estimate(self, t: float, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """`inner`'s estimate of `periods` periods ago."""
        self._queue.append(np.array(self.inner.estimate(t, x, xdot), dtype=float))
        return self._queue.popleft()


def periods_of(seconds: float, dt: float) -> int:
    """A delay in whole control periods (ValueError when `seconds` is not one, to 1e-9 of a period)."""
    periods = seconds / dt
    if abs(periods - round(periods)) > 1e-9:
        raise ValueError(f"latency {seconds:g} s: expected a whole number of control periods of {dt:g} s")
    return int(round(periods))


def with_latency(observer, dt: float, uwb: float = 0.0, imu: float = 0.0, computation: int = 0):
    """`observer` with the latencies of ``[latency]`` (seconds for the sensors, periods for the
    computation); `observer` itself when all are 0. A sensor delay needs a sensor observer."""
    uwb_periods, imu_periods = periods_of(uwb, dt), periods_of(imu, dt)
    if uwb_periods or imu_periods:
        if not hasattr(observer, "fault"):
            raise ValueError("a UWB or IMU latency needs an estimator set with sensors, not the true state")
        observer.fault = DelayedReadings(uwb_periods, imu_periods)
    return DelayedEstimate(observer, computation) if computation else observer


def make_observer(name: str, sensors: SensorSettings | None, params: PhysicalParams, dt: float, seed: int,
                  backend: Backend | None = None, latency: tuple[float, float, int] = (0.0, 0.0, 0)) -> Observer:
    """The observer of estimator set `name` for one run.

    Parameters
    ----------
    name : str
        ``"true"``, ``"paper_smoothed"``, or a set of `twip.simulation.sensing.observers.make_observer`.
    sensors : twip.params.sensors.SensorSettings or None
        The [sensors] tables of the scenario file (`ExperimentSettings.sensors`; None when only the true
        state runs).
    params : PhysicalParams
        The vehicle the estimators assume.
    dt : float
        The control period [s] (the rate the observer is called at).
    seed : int
        The sensors' noise seed.
    backend : Backend, optional
        Whose ``estimators()`` evaluate the steps, when it has them (the generated C, the MCU).
    latency : (float, float, int)
        UWB and IMU latency [s] and the computation's [control periods] (`with_latency`).

    Returns
    -------
    Observer
    """
    base = "paper" if name == PAPER_SMOOTHED else name
    functions = backend.estimators() if base != TRUE_STATE and hasattr(backend, "estimators") else None
    observer = estimation.make_observer(base, sensors, params, dt, seed, functions)
    if name == PAPER_SMOOTHED:
        observer = SmoothedPosition(observer, dt)
    return with_latency(observer, dt, *latency)
