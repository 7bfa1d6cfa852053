"""The closed loop: a discrete controller with zero-order hold on a plant integrated by RK4.

The controller runs at the period of its gain vector (``dt``, 1/rate of ``params/control.toml``);
between its updates the plant is integrated with fixed-step RK4 (`Run.substeps` steps per period).
The plant takes its parameters at run time, so the body mass can step mid-run while the
controller keeps its nominal parameters (the robustness study). Divergence (|theta| beyond the
limit, or a non-finite state) stops the run and is recorded with its time. The code that runs is a
`twip.simulation.backends.Backend`'s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twip.atomic import atomic_path

from .backends import Backend


@dataclass
class Run:
    """One closed-loop simulation.

    Attributes
    ----------
    controller : str
        Generated function name, e.g. ``control_2s_b``.
    reference : callable
        t -> (x_r, y_r, delta_r, v_r, omega_r).
    initial_state : ndarray (8,)
    duration : float
        Simulated time [s].
    gains : ndarray
        The controller's k.
    nominal_parameters : ndarray (9,)
        The controller's model parameters (never changed during a run).
    mass_step : (time, mass) or None
        The plant's body mass becomes `mass` after `time`.
    """

    controller: str
    reference: Callable[[float], np.ndarray]
    initial_state: np.ndarray
    duration: float
    gains: np.ndarray
    nominal_parameters: np.ndarray
    mass_step: tuple[float, float] | None = None
    substeps: int = 1
    torque_limit: float = 0.0
    log_period: float = 0.01
    theta_limit: float = math.pi / 2


@dataclass
class RunLog:
    """Logged time series (one row per log period) and the outcome of a run."""

    time: np.ndarray
    state: np.ndarray          # (n, 8) x, y, delta, omega, x_v, v, theta, theta_dot
    reference: np.ndarray      # (n, 5) x_r, y_r, delta_r, v_r, omega_r
    torques: np.ndarray        # (n, 2) tau_l, tau_r applied over the next period
    diagnostics: np.ndarray    # (n, 13) v_d, omega_d, x_e, y_e, delta_e, e_omega, e_v, s_1, S, ...
    controller_state: np.ndarray  # (n, 18) after the step: integrators, r_hat1, r_hat2, ...
    names: dict[str, tuple[str, ...]] = field(default_factory=dict)
    diverged_at: float | None = None

    @property
    def diverged(self) -> bool:
        return self.diverged_at is not None

    def column(self, name: str) -> np.ndarray:
        """A logged signal by name (state, reference, torque, diagnostic or controller state)."""
        for group, names in self.names.items():
            if name in names:
                return getattr(self, group)[:, names.index(name)]
        raise KeyError(f"no logged signal '{name}'")

    def save(self, path: Path) -> Path:
        """NPZ with arrays time, state, reference, torques, diagnostics, controller_state, the
        column names of each as ``<array>_names``, and diverged_at (NaN when it did not)."""
        arrays = {group: getattr(self, group) for group in
                  ("time", "state", "reference", "torques", "diagnostics", "controller_state")}
        arrays |= {f"{group}_names": np.array(names) for group, names in self.names.items()}
        arrays["diverged_at"] = np.array(np.nan if self.diverged_at is None else self.diverged_at)
        with atomic_path(path) as temporary:
            np.savez_compressed(temporary, **arrays)
        return Path(path)


def rk4(xdot, x, u, p, h):
    """One classical Runge-Kutta step of length h of xdot(x, u, p), u held."""
    k1 = xdot(x, u, p)
    k2 = xdot(x + 0.5 * h * k1, u, p)
    k3 = xdot(x + 0.5 * h * k2, u, p)
    k4 = xdot(x + h * k3, u, p)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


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
        One row per `Run.log_period`; the run stops at divergence.
    """
    code = backend.code
    mass_index, theta_index = code.PARAMETERS.index("m"), code.STATE.index("theta")
    control = backend.controller(run.controller)
    dt = float(run.gains[code.GAINS.index("dt")])
    h = dt / run.substeps
    n_steps = int(round(run.duration / dt))
    every = max(1, int(round(run.log_period / dt)))
    x = np.array(run.initial_state, dtype=float)
    c = np.zeros(len(code.CONTROLLER_STATE))
    p_plant = np.array(run.nominal_parameters, dtype=float)
    rows = {key: [] for key in ("time", "state", "reference", "torques", "diagnostics", "controller_state")}
    diverged_at = None
    for n in range(n_steps):
        t = n * dt
        if run.mass_step is not None and t >= run.mass_step[0]:
            p_plant[mass_index] = run.mass_step[1]
        r = run.reference(t)
        u, c, diag = control(x, r, c, run.gains, run.nominal_parameters)
        if run.torque_limit > 0:
            u = np.clip(u, -run.torque_limit, run.torque_limit)
        if n % every == 0:
            for key, value in zip(rows, (t, x, r, u, diag, c)):
                rows[key].append(np.array(value, dtype=float))
        for _ in range(run.substeps):
            x = rk4(backend.xdot, x, u, p_plant, h)
        if not np.all(np.isfinite(x)) or abs(x[theta_index]) > run.theta_limit:
            diverged_at = t + dt
            break
    names = {"state": code.STATE, "reference": code.REFERENCE, "torques": code.INPUTS,
             "diagnostics": code.DIAGNOSTICS, "controller_state": code.CONTROLLER_STATE}
    return RunLog(**{key: np.array(value) for key, value in rows.items()}, names=names,
                  diverged_at=diverged_at)
