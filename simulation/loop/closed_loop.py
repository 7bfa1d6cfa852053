"""The closed loop: a discrete controller with zero-order hold on a plant integrated by RK4.

The controller runs at the period of its gain vector (``dt``, 1/rate of ``params/control.toml``);
between its updates the plant is integrated with fixed-step RK4 (`Run.substeps` steps per period).
The controller saturates its own torques (gain ``torque_limit``); the plant applies them as they
are, or through voltage-limited DC motors (`Run.motor`). The plant takes its parameters at run
time, so they can differ from the controller's nominal ones from the start or step mid-run (the
robustness study). The first failure of `Run.failure` (a fall, a speed runaway, saturation held
too long, a non-finite state) stops the run and is recorded with its reason and time. The code that
runs is a `twip.simulation.loop.backends.Backend`'s.

The controller sees the true state, or with `Run.observer` an estimate of it: each period the
observer gets the true state x and its rate xdot = F(x, u_previous) (u_previous the torques applied
over the last period, zeros at the start), from which sensor models take what they measure, and
returns the x_hat the controller is fed. `TrueState` is the observer that passes x through.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from ...atomic import atomic_path
from ...params.names import (
    CONTROLLER_STATE_NAMES,
    DIAGNOSTIC_NAMES,
    REFERENCE_NAMES,
    STATE_NAMES,
    TORQUE_NAMES,
    ControllerState,
    Diagnostic,
    Gain,
    Parameter,
    State,
    Torque,
)
from ...params.run_bounds import RunSize, run_size, size_problem
from .backends import Backend
from .failure import NO_LIMITS, FailureCriteria, failure_reason


class Observer(Protocol):
    """What the closed loop needs of a state estimator (sensors and the estimators behind them)."""

    def reset(self, x0: np.ndarray) -> None:
        """Start again from the initial state `x0` (called once, at t = 0)."""

    def estimate(self, t: float, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """The estimate x_hat (8,) the controller gets at time `t`, from the true state `x` and its
        rate `xdot` (what the sensors see)."""


class TrueState:
    """The observer that passes the true state through: the controller of a run without sensors.

    A run with it is the run without an observer, bit for bit (a baseline of the estimator sets).
    """

    def reset(self, x0: np.ndarray) -> None:
        """Nothing to reset."""

    def estimate(self, t: float, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """A copy of `x`."""
        return np.array(x, dtype=float)


@dataclass
class Run:
    """One closed-loop simulation.

    Attributes
    ----------
    controller : str
        Generated function name, e.g. ``control_2s_b``.
    reference : callable
        t -> (x_r, y_r, delta_r, v_r, omega_r, v_r_dot, omega_r_dot).
    initial_state : ndarray (8,)
    duration : float
        Simulated time [s].
    gains : ndarray
        The controller's k (with its torque limit and anti-windup).
    nominal_parameters : ndarray (9,)
        The controller's model parameters (never changed during a run).
    plant_parameters : ndarray (9,) or None
        The plant's, when they differ from the nominal ones from t = 0.
    mass_step : (time, mass) or None
        The plant's body mass becomes `mass` after `time`.
    failure : FailureCriteria
        When the run has failed (and stops).
    motor : (stall_torque, no_load_speed) or None
        DC gearmotors between controller and wheels (`twip.derivation.dc_motor`); None: the wheels
        get the controller's torques.
    observer : Observer or None
        What the controller sees: None, the true state; else the observer's estimate each period
        (`simulate` then runs the per-step loop, whatever the backend). It is reset at the start of
        every simulation of the run.
    """

    controller: str
    reference: Callable[[float], np.ndarray]
    initial_state: np.ndarray
    duration: float
    gains: np.ndarray
    nominal_parameters: np.ndarray
    mass_step: tuple[float, float] | None = None
    substeps: int = 1
    log_period: float = 0.01
    plant_parameters: np.ndarray | None = None
    failure: FailureCriteria = NO_LIMITS
    motor: tuple[float, float] | None = None
    observer: Observer | None = None

    @property
    def dt(self) -> float:
        """The control period [s]: the gains' `Gain.dt`."""
        return float(self.gains[Gain.dt])

    def plant_parameters_at(self, time) -> np.ndarray:
        """The plant's parameter vector at `time` [s] (a number: (9,); an array of n times: (n, 9)),
        in `twip.params.names.Parameter` order.

        The plant's own (`plant_parameters`, else the nominal ones), with the body mass of
        `mass_step` from the first control instant at or after the step, as `simulate` applies it.

        Examples
        --------
        >>> run.plant_parameters_at(np.array([0.0, 20.0]))[:, Parameter.m]   # doctest: +SKIP
        array([2., 5.])
        """
        base = np.array(self.nominal_parameters if self.plant_parameters is None else self.plant_parameters,
                        dtype=float)
        times = np.asarray(time, dtype=float)
        out = np.tile(base, times.shape + (1,))
        if self.mass_step is not None:
            out[times >= self.mass_step[0], Parameter.m] = self.mass_step[1]
        return out


@dataclass(frozen=True)
class Saturation:
    """How a run met its actuator limits (counted every control period).

    Attributes
    ----------
    fraction : float
        Share of the periods in which a wheel torque was at a limit (the controller's torque
        limit, or a motor's supply voltage).
    longest : float
        Longest stretch at a limit without a break [s].
    episodes : int
        Number of such stretches.
    """

    fraction: float = 0.0
    longest: float = 0.0
    episodes: int = 0


#: The names of a log's columns, per array of `RunLog` (`RunLog.column` looks a signal up in them).
LOG_NAMES = {"state": STATE_NAMES, "reference": REFERENCE_NAMES, "torques": TORQUE_NAMES,
             "diagnostics": DIAGNOSTIC_NAMES, "controller_state": CONTROLLER_STATE_NAMES}


@dataclass
class RunLog:
    """Logged time series (one row per log period) and the outcome of a run."""

    time: np.ndarray
    state: np.ndarray          # (n, 8) x, y, delta, omega, x_v, v, theta, theta_dot
    reference: np.ndarray      # (n, 7) x_r, y_r, delta_r, v_r, omega_r, v_r_dot, omega_r_dot
    torques: np.ndarray        # (n, 2) tau_l, tau_r applied to the wheels over the next period
    diagnostics: np.ndarray    # (n, 14) v_d, omega_d, x_e, y_e, delta_e, e_omega, e_v, s_1, S, ...
    controller_state: np.ndarray  # (n, 22) after the step: integrators, r_hat1, r_hat2, ...
    names: dict[str, tuple[str, ...]] = field(default_factory=dict)
    failed_at: float | None = None
    failure: str | None = None
    saturation: Saturation = Saturation()
    final_state: np.ndarray | None = None   # at the end of the run (after its last period or at its failure)
    estimate: np.ndarray | None = None      # (n, 8) what the controller saw (x_hat); None without an observer

    @property
    def failed(self) -> bool:
        return self.failed_at is not None

    def column(self, name: str) -> np.ndarray:
        """A logged signal by name (state, reference, torque, diagnostic or controller state)."""
        for group, names in self.names.items():
            if name in names:
                return getattr(self, group)[:, names.index(name)]
        raise KeyError(f"no logged signal '{name}'")

    def save(self, path: Path) -> Path:
        """NPZ with arrays time, state, reference, torques, diagnostics, controller_state (and
        estimate, for a run with an observer), the column names of each as ``<array>_names``,
        failed_at (NaN when it did not) and failure (the reason, '' when none)."""
        groups = ("time", "state", "reference", "torques", "diagnostics", "controller_state")
        arrays = {group: getattr(self, group) for group in groups + ("estimate",)
                  if getattr(self, group) is not None}
        arrays |= {f"{group}_names": np.array(names) for group, names in self.names.items()}
        arrays["failed_at"] = np.array(np.nan if self.failed_at is None else self.failed_at)
        arrays["failure"] = np.array(self.failure or "")
        with atomic_path(path) as temporary, zipfile.ZipFile(temporary, "w", zipfile.ZIP_DEFLATED,
                                                             compresslevel=1) as archive:
            for name, value in arrays.items():   # np.savez_compressed's layout at zlib's fastest level
                with archive.open(f"{name}.npy", "w", force_zip64=True) as stream:
                    np.lib.format.write_array(stream, np.asanyarray(value), allow_pickle=False)
        return Path(path)


def estimate_names(state: tuple[str, ...]) -> tuple[str, ...]:
    """The column names of `RunLog.estimate`: ``<state>_hat`` (``theta_hat``, ...)."""
    return tuple(f"{name}_hat" for name in state)


def rk4(xdot, x, u, p, h):
    """One classical Runge-Kutta step of length h of xdot(x, u, p), u held."""
    k1 = xdot(x, u, p)
    k2 = xdot(x + 0.5 * h * k1, u, p)
    k3 = xdot(x + 0.5 * h * k2, u, p)
    k4 = xdot(x + h * k3, u, p)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def check_size(run: Run) -> RunSize:
    """The size of `run` (`twip.params.run_bounds.run_size`); ValueError when it is shorter than one
    control period or beyond a bound of `twip.params.run_bounds` (a settings file's values are
    refused before, in one line; this is the simulator's own guard, for runs built in code)."""
    size = run_size(run.duration, run.dt, run.substeps, run.log_period)
    problem = size_problem(size)
    if problem is not None:
        raise ValueError(f"run of {run.controller} for {run.duration:g} s at dt = {run.dt:g} s, {run.substeps} "
                         f"RK4 steps a period, logged every {run.log_period:g} s: expected {problem[0]}, "
                         f"got {problem[1]}")
    return size


def simulate(run: Run, backend: Backend) -> RunLog:
    """Simulate `run` with the plant and controller of `backend`.

    Parameters
    ----------
    run : Run
    backend : Backend
        E.g. ``NumpyBackend("derived")`` or ``CBackend("derived", build_dir)``.

    Returns
    -------
    RunLog
        One row per `Run.log_period`; the run stops at its first failure.

    Raises
    ------
    ValueError
        When the run is shorter than one control period or beyond the bounds of
        `twip.params.run_bounds` (`check_size`).

    Notes
    -----
    A backend with a ``whole_run`` method (`twip.simulation.loop.whole_run.WholeRunBackend`) runs the
    same loop in one call of its own, unless the run has an observer (the C loop has none): then the
    per-step loop below runs on the backend's plant and controllers.
    """
    check_size(run)
    if hasattr(backend, "whole_run") and run.observer is None:
        return backend.whole_run(run)
    mass_index, saturated_index = int(Parameter.m), int(Diagnostic.saturated)
    theta_index, v_index = int(State.theta), int(State.v)
    control = backend.controller(run.controller)
    dt = run.dt
    h = dt / run.substeps
    n_steps = int(round(run.duration / dt))
    every = max(1, int(round(run.log_period / dt)))
    x = np.array(run.initial_state, dtype=float)
    c = np.zeros(len(ControllerState))
    p_plant = np.array(run.nominal_parameters if run.plant_parameters is None else run.plant_parameters,
                       dtype=float)
    motor = None if run.motor is None else np.array(run.motor, dtype=float)
    observer = run.observer
    if observer is not None:
        observer.reset(np.array(x))
    applied = np.zeros(len(Torque))   # the torques of the last period, for the observer's xdot
    rows = {key: [] for key in ("time", "state", "reference", "torques", "diagnostics", "controller_state")}
    estimates = []
    failed_at = failure = None
    held = longest = 0.0
    periods_at_limit = episodes = steps = 0
    for n in range(n_steps):
        steps += 1
        t = n * dt
        if run.mass_step is not None and t >= run.mass_step[0]:
            p_plant[mass_index] = run.mass_step[1]
        r = run.reference(t)
        seen = x if observer is None else observer.estimate(t, x, backend.xdot(x, applied, p_plant))
        u, c, diag = control(seen, r, c, run.gains, run.nominal_parameters)
        at_limit = diag[saturated_index] > 0.5
        if motor is not None:
            u, duty = backend.dc_motor(x, u, motor, p_plant)
            at_limit = at_limit or bool(np.any(np.abs(duty) >= 1.0))
        if at_limit:
            episodes += held == 0.0
            held += dt
            periods_at_limit += 1
            longest = max(longest, held)
        else:
            held = 0.0
        if n % every == 0:
            for key, value in zip(rows, (t, x, r, u, diag, c)):
                rows[key].append(np.array(value, dtype=float))
            if observer is not None:
                estimates.append(np.array(seen, dtype=float))
        applied = u
        for _ in range(run.substeps):
            x = rk4(backend.xdot, x, u, p_plant, h)
        failure = failure_reason(run.failure, float(x[theta_index]), float(x[v_index]),
                                 bool(np.all(np.isfinite(x))), held)
        if failure is not None:
            failed_at = t + dt
            break
    names = dict(LOG_NAMES)
    estimate = None
    if observer is not None:
        names["estimate"] = estimate_names(STATE_NAMES)
        estimate = np.array(estimates).reshape(len(estimates), len(State))
    saturation = Saturation(periods_at_limit / max(1, steps), longest, episodes)
    return RunLog(**{key: np.array(value) for key, value in rows.items()}, names=names,
                  failed_at=failed_at, failure=failure, saturation=saturation, final_state=x, estimate=estimate)
