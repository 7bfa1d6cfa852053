"""Closed-loop simulation of the generated controllers on the generated plant.

A discrete controller runs at the rate of ``params/control.toml`` (default 1 kHz) with zero-order
hold; between its updates the plant is integrated with fixed-step RK4 (``substeps`` steps per
period). The plant takes its parameters at run time, so the body mass can step mid-run while the
controller keeps its nominal parameters (the robustness test). Divergence (|theta| beyond the
limit, or a non-finite state) stops the run and is recorded with its time.

Both sides run generated code through a `Backend`: the generated NumPy modules (`NumpyBackend`, no
compiler needed) or the generated double C compiled on the host (`CBackend`, about 20x faster). The
loop itself is the same for both, so a later stage can put the MCU behind the same interface.
"""

from __future__ import annotations

import ctypes
import importlib
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from twip.codegen import DEFAULT_OUT_DIR
from twip.params.settings import ControlSettings

from .host_c import compile_shared

#: Where each gain of the generated controllers comes from in params/control.toml.
_GAIN_SOURCES = {"alpha_s": ("sliding", "alpha")}


def gain_vector(control: ControlSettings, names: tuple[str, ...], sliding: dict | None = None) -> np.ndarray:
    """The controller's gain input k, in the order `names` (the generated module's GAINS).

    `sliding` replaces the [sliding] section (a case of Table 2).
    """
    sections = dict(control.gains) | ({"sliding": sliding} if sliding else {})
    lookup = {key: value for table in sections.values() for key, value in table.items()}
    values = []
    for name in names:
        if name == "dt":
            values.append(control.dt)
        elif name == "rasmc_model_based":
            values.append(1.0 if control.rasmc_form == "model_based" else 0.0)
        elif name in _GAIN_SOURCES:
            section, key = _GAIN_SOURCES[name]
            values.append(sections[section][key])
        else:
            values.append(lookup[name])
    return np.array(values, dtype=float)


class NumpyBackend:
    """The generated NumPy code (``param`` flavour) of one model."""

    def __init__(self, model: str):
        self.model = model
        self.code = importlib.import_module(f"twip.generated.{model}.param")
        self.xdot = self.code.xdot

    def controller(self, name: str) -> Callable:
        return getattr(self.code, name)


class _CFunction:
    """A generated C function bound to preallocated buffers of its precision."""

    def __init__(self, function, sizes_in, sizes_out, single=False):
        dtype, real = (np.float32, ctypes.c_float) if single else (np.float64, ctypes.c_double)
        self._inputs = [np.zeros(n, dtype=dtype) for n in sizes_in]
        self._outputs = [np.zeros(n, dtype=dtype) for n in sizes_out]
        pointer = ctypes.POINTER(real)
        self._pointers = [a.ctypes.data_as(pointer) for a in self._inputs + self._outputs]
        function.restype = None
        function.argtypes = [pointer] * len(self._pointers)
        self._function = function

    def __call__(self, *args):
        for buffer, value in zip(self._inputs, args):
            buffer[:] = value
        self._function(*self._pointers)
        copies = tuple(out.astype(np.float64) for out in self._outputs)
        return copies if len(copies) > 1 else copies[0]


class CBackend:
    """The generated C (``param`` flavour) of one model, compiled on the host.

    The plant is always the double code. The controller is the double code, or with
    ``single=True`` the float32 code an MCU runs: each call rounds its arguments to float32, and
    the controller state it returns is float32-exact.
    """

    def __init__(self, model: str, build_dir: Path, generated: Path = DEFAULT_OUT_DIR, single: bool = False):
        self.model = model
        self.code = importlib.import_module(f"twip.generated.{model}.param")  # slot names only
        self._single = single
        self._libraries = {}
        for precision in {False, single}:
            prefix = f"twip_{model}_param" + ("_f32" if precision else "")
            library = compile_shared(Path(generated) / model / f"{prefix}.c", Path(build_dir), single=precision)
            self._libraries[precision] = (ctypes.CDLL(str(library)), prefix)
        self._sizes = n = {"x": 8, "u": 2, "p": len(self.code.PARAMETERS), "r": len(self.code.REFERENCE),
                           "c": len(self.code.CONTROLLER_STATE), "k": len(self.code.GAINS),
                           "d": len(self.code.DIAGNOSTICS)}
        dll, prefix = self._libraries[False]
        self.xdot = _CFunction(getattr(dll, f"{prefix}_xdot"), (n["x"], n["u"], n["p"]), (n["x"],))

    def controller(self, name: str) -> Callable:
        n = self._sizes
        dll, prefix = self._libraries[self._single]
        return _CFunction(getattr(dll, f"{prefix}_{name}"), (n["x"], n["r"], n["c"], n["k"], n["p"]),
                          (n["u"], n["c"], n["d"]), self._single)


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
    controller_state: np.ndarray  # (n, 19) after the step: integrators, r_hat1, r_hat2, ...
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
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {group: getattr(self, group) for group in
                  ("time", "state", "reference", "torques", "diagnostics", "controller_state")}
        arrays |= {f"{group}_names": np.array(names) for group, names in self.names.items()}
        arrays["diverged_at"] = np.array(np.nan if self.diverged_at is None else self.diverged_at)
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".npz")
        os.close(handle)
        np.savez_compressed(temporary, **arrays)
        os.replace(temporary, path)
        return path


def _rk4(xdot, x, u, p, h):
    k1 = xdot(x, u, p)
    k2 = xdot(x + 0.5 * h * k1, u, p)
    k3 = xdot(x + 0.5 * h * k2, u, p)
    k4 = xdot(x + h * k3, u, p)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def simulate(run: Run, backend, mass_index: int = 2) -> RunLog:
    """Simulate `run` with the plant and controller of `backend`."""
    code = backend.code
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
            x = _rk4(backend.xdot, x, u, p_plant, h)
        if not np.all(np.isfinite(x)) or abs(x[6]) > run.theta_limit:
            diverged_at = t + dt
            break
    names = {"state": code.STATE, "reference": code.REFERENCE, "torques": code.INPUTS,
             "diagnostics": code.DIAGNOSTICS, "controller_state": code.CONTROLLER_STATE}
    return RunLog(**{key: np.array(value) for key, value in rows.items()}, names=names,
                  diverged_at=diverged_at)
