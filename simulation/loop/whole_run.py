"""A whole closed-loop run in one C call: `WholeRunBackend`.

`closed_loop.simulate` steps the loop from Python, with a ctypes call per controller step and per
RK4 stage. Here the same loop (simulation/loop/whole_run.c) runs in C over the generated code of one
model: the controller (double, or the float32 code an MCU runs), the DC motors, RK4 substeps of the
plant, the mass step, the failure criteria and the logging. The run goes to C in chunks of
`CHUNK_PERIODS` control periods, the loop's state kept in C between them; the reference of each
chunk is sampled at the control rate just before it (vectorised where the trajectory offers it),
so a run's memory is its log and one chunk of reference rows, whatever its duration and rate. The
result is a `RunLog` like `simulate`'s, so the two can be compared run by run; ctypes releases the
GIL for each call, so threads can run several at once.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np

from ...params.names import (
    ControllerState,
    Diagnostic,
    Gain,
    Parameter,
    Reference,
    State,
    Torque,
)
from .backends import GENERATED_DIR, CBackend, generated_module
from .closed_loop import LOG_NAMES, Run, RunLog, Saturation, check_size
from .failure import FAILURE_KINDS, failure_text
from .host_build import compile_shared

SOURCE = Path(__file__).resolve().with_name("whole_run.c")
#: Control periods per call of whole_run.c: the reference rows held at once (64 Ki periods, 3.7 MB of
#: reference and times), a fixed amount whatever the run; a multiple of 64, so that NumPy's vectorised
#: sin and cos see the same alignment in every chunk. Each call costs about 20 us against 60 ms of
#: periods.
CHUNK_PERIODS = 1 << 16
#: The longest computation delay `WholeRunBackend.whole_run` takes [control periods] (whole_run.c's).
MAX_DELAY = 16
# Failure codes of whole_run.c (1, 2, ...) are in the order of `failure.FAILURE_KINDS`.


class _Config(ctypes.Structure):
    _fields_ = [("n_steps", ctypes.c_longlong), ("log_every", ctypes.c_longlong)] + [
        (name, ctypes.c_int) for name in ("substeps", "nr", "nc", "nk", "nd")] + [
        ("dt", ctypes.c_double), ("h", ctypes.c_double), ("mass_index", ctypes.c_int),
        ("mass_step_at", ctypes.c_longlong), ("mass_after", ctypes.c_double), ("theta_index", ctypes.c_int),
        ("v_index", ctypes.c_int), ("saturated_index", ctypes.c_int), ("fall_angle", ctypes.c_double),
        ("speed_limit", ctypes.c_double), ("saturation_time", ctypes.c_double), ("use_motor", ctypes.c_int),
        ("motor", ctypes.c_double * 2), ("delay", ctypes.c_int)]


class _Result(ctypes.Structure):
    _fields_ = [("failure", ctypes.c_int)] + [
        (name, ctypes.c_longlong) for name in ("steps", "logged", "periods_at_limit", "episodes")] + [
        ("failed_at", ctypes.c_double), ("longest", ctypes.c_double)]


def first_period_at(time: float, dt: float, n_steps: int) -> int:
    """The first period n (of `n_steps`) whose instant n dt is at or after `time` (the per-step
    loop's ``t >= time`` with ``t = n * dt``); -1 when none is.

    Parameters
    ----------
    time, dt : float
        [s]; `dt` > 0.
    n_steps : int

    Returns
    -------
    int
    """
    if math.isnan(time) or time == math.inf:
        return -1
    if not time > 0:
        return 0 if n_steps > 0 else -1
    n = max(0, math.ceil(time / dt))
    while n > 0 and (n - 1) * dt >= time:   # time / dt rounded up past the first such instant
        n -= 1
    while n * dt < time:                    # ... or down before it
        n += 1
    return n if n < n_steps else -1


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
        self._begin, self._chunk = self._dll.twip_run_begin, self._dll.twip_run_chunk
        self._begin.restype = self._chunk.restype = ctypes.c_int
        self._chunk.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_longlong] + [ctypes.c_void_p] * 12
        self._dll.twip_run_state_size.restype = ctypes.c_size_t
        self._state_bytes = self._dll.twip_run_state_size()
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

    def whole_run(self, run: Run, delay: int = 0) -> RunLog:
        """`run` in C, `CHUNK_PERIODS` periods a call; the log of the per-step `twip.simulation.simulate`.
        With `delay` > 0 (at most `MAX_DELAY`) the controller sees the state of that many periods ago (the
        initial state before): the run of an observer `twip.experiment.estimator_sets.DelayedEstimate` of
        the true state, torques `delay` periods late.

        Raises
        ------
        ValueError
            When the run is shorter than one control period or beyond the bounds of
            `twip.params.run_bounds` (control periods, RK4 steps, logged rows: `closed_loop.check_size`).
        """
        dt = run.dt
        size = check_size(run)
        n_steps = size.periods
        every = max(1, int(round(run.log_period / dt)))
        config = _Config(n_steps=n_steps, substeps=run.substeps, log_every=every, nr=len(Reference),
                         nc=len(ControllerState), nk=len(Gain), nd=len(Diagnostic), dt=dt,
                         h=dt / run.substeps, mass_index=Parameter.m, mass_step_at=-1,
                         theta_index=State.theta, v_index=State.v,
                         saturated_index=Diagnostic.saturated,
                         fall_angle=run.failure.fall_angle, speed_limit=run.failure.speed_limit,
                         saturation_time=run.failure.saturation_time, use_motor=run.motor is not None,
                         delay=int(delay))
        if run.mass_step is not None:
            config.mass_step_at = first_period_at(float(run.mass_step[0]), dt, n_steps)
            config.mass_after = float(run.mass_step[1])
        if run.motor is not None:
            config.motor[:] = [float(v) for v in run.motor]
        rows = size.rows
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
        state = ctypes.create_string_buffer(self._state_bytes)
        result = _Result()
        if self._begin(ctypes.byref(config), _pointer(x0), _pointer(plant), state, ctypes.byref(result)) != 0:
            raise ValueError(f"whole_run.c refused the run's sizes or its delay ({delay}: 0 to {MAX_DELAY})")
        for begin in range(0, n_steps, CHUNK_PERIODS):
            end = min(n_steps, begin + CHUNK_PERIODS)
            table = reference_table(run.reference, np.arange(begin, end) * dt)
            status = self._chunk(ctypes.byref(config), state, end, None if self.single else law,
                                 law if self.single else None, _pointer(table), _pointer(gains), _pointer(nominal),
                                 *(_pointer(buffers[key]) for key in buffers), ctypes.byref(result))
            if status != 0:
                raise ValueError(f"whole_run.c refused the chunk of periods {begin} to {end} (status {status})")
            if result.failure:
                break
        final = np.zeros(len(State))
        self._dll.twip_run_state_x(state, _pointer(final))
        n = result.logged
        failure = failure_text(run.failure, FAILURE_KINDS[result.failure - 1]) if result.failure else None
        names = dict(LOG_NAMES)
        saturation = Saturation(result.periods_at_limit / max(1, result.steps), result.longest, result.episodes)
        return RunLog(**{key: value[:n] for key, value in buffers.items()}, names=names,
                      failed_at=None if not result.failure else float(result.failed_at), failure=failure,
                      saturation=saturation, final_state=final)
