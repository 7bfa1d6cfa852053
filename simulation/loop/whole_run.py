"""A whole closed-loop run in one C call: `WholeRunBackend`.

`closed_loop.simulate` steps the loop from Python, with a ctypes call per controller step and per
RK4 stage. Here the same loop (simulation/loop/whole_run.c) runs in C over the generated code of one
model: the controller (double, or the float32 code an MCU runs), the DC motors, RK4 substeps of the
plant, the mass step, the failure criteria and the logging. The reference is sampled at the control
rate beforehand (vectorised where the trajectory offers it). The result is a `RunLog` like
`simulate`'s, so the two can be compared run by run; ctypes releases the GIL for the call, so
threads can run several at once.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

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
    Reference,
    State,
    Torque,
)
from .backends import GENERATED_DIR, CBackend, generated_module
from .closed_loop import Run, RunLog, Saturation
from .failure import FAILURE_KINDS, failure_text
from .host_build import compile_shared

SOURCE = Path(__file__).resolve().with_name("whole_run.c")
#: Failure codes of whole_run.c (1, 2, ...) in the order of `failure.FAILURE_KINDS`.


class _Config(ctypes.Structure):
    _fields_ = [(name, ctypes.c_int) for name in ("n_steps", "substeps", "log_every", "nr", "nc", "nk", "nd")] + [
        ("dt", ctypes.c_double), ("h", ctypes.c_double), ("mass_index", ctypes.c_int), ("mass_step_at", ctypes.c_int),
        ("mass_after", ctypes.c_double), ("theta_index", ctypes.c_int), ("v_index", ctypes.c_int),
        ("saturated_index", ctypes.c_int), ("fall_angle", ctypes.c_double), ("speed_limit", ctypes.c_double),
        ("saturation_time", ctypes.c_double), ("use_motor", ctypes.c_int), ("motor", ctypes.c_double * 2)]


class _Result(ctypes.Structure):
    _fields_ = [(name, ctypes.c_int) for name in ("failure", "steps", "logged", "periods_at_limit", "episodes")] + [
        ("failed_at", ctypes.c_double), ("longest", ctypes.c_double)]


def reference_table(reference, times: np.ndarray) -> np.ndarray:
    """The reference at each time, one row per time: the trajectory's vectorised ``table`` when it
    has one (every trajectory of `twip.simulation.scenarios.trajectories`), else one call per time."""
    table = getattr(reference, "table", None)
    if table is not None:
        return np.ascontiguousarray(table(times), dtype=float)
    return np.array([reference(t) for t in times], dtype=float)


def _pointer(array: np.ndarray):
    return array.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


class WholeRunBackend:
    """Runs whole `Run`s in C, with the generated code of one model.

    A `Backend` too (its plant, motors and controllers are `CBackend`'s), so that `simulate(run,
    backend)` takes it anywhere a backend goes and then calls `whole_run`.

    Parameters
    ----------
    model : {"derived", "paper"}
    build_dir : Path
        Where the library is compiled (once per content).
    generated : Path
        The folder of generated code (default: generated/ of this installation).
    single : bool
        Run the float32 controller (the plant stays double).
    """

    def __init__(self, model: str, build_dir: Path, generated: Path = GENERATED_DIR, single: bool = False):
        self.model, self.single = model, single
        self.code = generated_module(model)
        folder = Path(generated) / model
        depends = tuple(folder / f"twip_{model}_param{suffix}" for suffix in (".c", ".h", "_f32.c", "_f32.h"))
        library = compile_shared(SOURCE, Path(build_dir), False, defines=(f"TWIP_RUN_MODEL={model}",),
                                 include_dirs=(folder,), depends=depends)
        self._dll = ctypes.CDLL(str(library))
        self._run = self._dll.twip_whole_run
        self._run.restype = ctypes.c_int
        self._prefix = f"twip_{model}_param_f32_" if single else f"twip_{model}_param_"
        self._per_step = CBackend(model, build_dir, generated, single)
        self.xdot, self.dc_motor = self._per_step.xdot, self._per_step.dc_motor

    def controller(self, name: str):
        """The per-step C controller of generated function `name` (for runs stepped from Python)."""
        return self._per_step.controller(name)

    def estimators(self):
        """The generated estimator steps in C (`CBackend.estimators`), for the runs with an observer
        that this backend steps from Python."""
        return self._per_step.estimators()

    def whole_run(self, run: Run) -> RunLog:
        """`run` in one C call; the log of the per-step `twip.simulation.simulate`."""
        dt = run.dt
        n_steps = int(round(run.duration / dt))
        every = max(1, int(round(run.log_period / dt)))
        times = np.arange(n_steps) * dt
        table = reference_table(run.reference, times) if n_steps else np.zeros((0, len(Reference)))
        config = _Config(n_steps=n_steps, substeps=run.substeps, log_every=every, nr=len(Reference),
                         nc=len(ControllerState), nk=len(Gain), nd=len(Diagnostic), dt=dt,
                         h=dt / run.substeps, mass_index=Parameter.m, mass_step_at=-1,
                         theta_index=State.theta, v_index=State.v,
                         saturated_index=Diagnostic.saturated,
                         fall_angle=run.failure.fall_angle, speed_limit=run.failure.speed_limit,
                         saturation_time=run.failure.saturation_time, use_motor=run.motor is not None)
        if run.mass_step is not None:
            after = np.flatnonzero(times >= run.mass_step[0])   # the per-step loop's t >= time
            config.mass_step_at, config.mass_after = (int(after[0]) if after.size else -1), float(run.mass_step[1])
        if run.motor is not None:
            config.motor[:] = [float(v) for v in run.motor]
        rows = -(-n_steps // every)
        buffers = {"time": np.zeros(rows), "state": np.zeros((rows, len(State))),
                   "reference": np.zeros((rows, len(Reference))), "torques": np.zeros((rows, len(Torque))),
                   "diagnostics": np.zeros((rows, len(Diagnostic))),
                   "controller_state": np.zeros((rows, len(ControllerState)))}
        x0 = np.ascontiguousarray(run.initial_state, dtype=float)
        gains = np.ascontiguousarray(run.gains, dtype=float)
        nominal = np.ascontiguousarray(run.nominal_parameters, dtype=float)
        plant = np.ascontiguousarray(run.nominal_parameters if run.plant_parameters is None else run.plant_parameters,
                                     dtype=float)
        law = ctypes.cast(getattr(self._dll, self._prefix + run.controller), ctypes.c_void_p)
        final = np.zeros(len(State))
        result = _Result()
        status = self._run(ctypes.byref(config), None if self.single else law, law if self.single else None,
                           _pointer(x0), _pointer(table), _pointer(gains), _pointer(nominal), _pointer(plant),
                           *(_pointer(buffers[key]) for key in buffers), _pointer(final), ctypes.byref(result))
        if status != 0:
            raise ValueError(f"whole_run.c refused the run's sizes (status {status})")
        n = result.logged
        failure = failure_text(run.failure, FAILURE_KINDS[result.failure - 1]) if result.failure else None
        names = {"state": STATE_NAMES, "reference": REFERENCE_NAMES, "torques": TORQUE_NAMES,
                 "diagnostics": DIAGNOSTIC_NAMES, "controller_state": CONTROLLER_STATE_NAMES}
        saturation = Saturation(result.periods_at_limit / max(1, result.steps), result.longest, result.episodes)
        return RunLog(**{key: value[:n] for key, value in buffers.items()}, names=names,
                      failed_at=None if not result.failure else float(result.failed_at), failure=failure,
                      saturation=saturation, final_state=final)
