"""What runs a campaign's runs, and the task a worker executes: `run_chunk`.

An `Engine` is a small picklable value that each worker process turns, once per model, into a
`Simulator` (``simulate(run) -> RunLog`` and the plant's ``xdot`` for the traction summary); the
simulators are cached in the worker process, so a chunk of runs pays for no build or library load.
`SimulationEngine` runs `twip.simulation.simulate` on a backend of `twip.simulation.batch.BACKENDS`
(by default ``"c"``: each run in one C call); another `Engine` handed to
`twip.campaigns.run_campaign` changes nothing else.

A result row is a pure function of its `RunSpec`: the inputs, then the outcome of
`twip.simulation.evaluation.outcome.run_outcome` (`Outcome.row`), the peak wheel torque and ``failed``.
"""

from __future__ import annotations

import fcntl
import os
import socket
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Protocol

import numpy as np

from ..codegen.flavours import c_prefix, python_module
from ..simulation.batch import DEFAULT_BUILD_DIR, check_backend, make_backend
from ..simulation.evaluation.outcome import run_outcome
from ..simulation.loop import backends, closed_loop, failure, host_build, whole_run
from ..simulation.loop.backends import GENERATED_DIR
from ..simulation.loop.closed_loop import Run, RunLog, simulate
from .sampling import RunSpec


class Simulator(NamedTuple):
    """One model's runner in a worker process."""

    simulate: Callable[[Run], RunLog]
    xdot: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


class Engine(Protocol):
    """What a campaign needs of the code that runs it (picklable and hashable: a frozen dataclass).

    Attributes
    ----------
    name : str
        Part of every run's key: results of different engines are kept apart.
    """

    name: str

    def build(self, model: str) -> Simulator:
        """The simulator of `model` (called once per worker process and model)."""

    def sources(self, model: str) -> list[Path]:
        """The files whose bytes the results depend on (part of every run's key)."""


@contextmanager
def _locked(folder: Path):
    """An exclusive lock on `folder`'s ``.build.lock`` (workers of one machine compile once; not the
    output folder's ``.campaign.lock``, which a campaign whose output folder is the build folder holds)."""
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".build.lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


@dataclass(frozen=True)
class SimulationEngine:
    """`twip.simulation.simulate` on the generated code.

    Parameters
    ----------
    backend : {"c", "c-step", "numpy"}
        A name of `twip.simulation.batch.BACKENDS`: each run in one C call (`WholeRunBackend`), a
        ctypes call per step (`CBackend`; both compiled into `build_dir`, once per content), or the
        generated NumPy code.
    build_dir : Path
        Where the C is compiled; made absolute here, so that worker processes find it.
    single : bool
        The float32 controller (C only).
    """

    backend: str = "c"
    build_dir: Path = DEFAULT_BUILD_DIR
    single: bool = False

    def __post_init__(self):
        check_backend(self.backend)
        object.__setattr__(self, "build_dir", Path(self.build_dir).resolve())

    @property
    def name(self) -> str:
        return {"c": "whole-run-c", "c-step": "per-step-c", "numpy": "per-step-numpy"}[self.backend] + (
            "-f32" if self.single else "")

    def build(self, model: str) -> Simulator:
        """The simulator of `model` on this engine's backend (the C compiled under a lock on `build_dir`)."""
        if self.backend == "numpy":
            backend = make_backend("numpy", model)
        else:
            with _locked(self.build_dir):
                backend = make_backend(self.backend, model, self.build_dir, single=self.single)
        return Simulator(lambda run: simulate(run, backend), backend.xdot)

    def sources(self, model: str) -> list[Path]:
        """The generated code and the loop's modules this engine's results depend on (part of every run's key)."""
        folder = GENERATED_DIR / model
        if self.backend == "numpy":
            generated = [folder / f"{python_module(model, 'param').rsplit('.', 1)[1]}.py"]
        else:
            prefixes = {c_prefix(model, "param", False), c_prefix(model, "param", self.single)}
            generated = [folder / f"{prefix}{suffix}" for prefix in sorted(prefixes) for suffix in (".c", ".h")]
            generated.append(Path(host_build.__file__))
            if self.backend == "c":
                generated += [Path(whole_run.__file__), whole_run.SOURCE]
        modules = (closed_loop, backends, failure)
        return [*generated, Path(__file__), *(Path(module.__file__) for module in modules)]


#: This process's simulators: (engine, model) -> Simulator, built at the first chunk that needs one.
_SIMULATORS: dict = {}


def simulator(engine: Engine, model: str) -> Simulator:
    """The cached simulator of `engine` for `model` in this process."""
    key = (engine, model)
    if key not in _SIMULATORS:
        _SIMULATORS[key] = engine.build(model)
    return _SIMULATORS[key]


def warm_up(engine: Engine, model: str) -> str:
    """Build this process's simulator of `model` (``client.run`` calls it on every worker before the
    tasks start, so that no task's time holds an import or a library load); where it ran."""
    simulator(engine, model)
    return f"{socket.gethostname()}:{os.getpid()}"


def result_row(spec: RunSpec, run: Run, log: RunLog, xdot) -> dict:
    """The table's row of one run: its inputs, then its outcome."""
    outcome = run_outcome(run, log, xdot, spec.limits)
    peak_torque = float(np.abs(log.torques).max()) if log.torques.size else float("nan")
    return {"run": spec.key, "sample": spec.sample, "combination": spec.combination, "trajectory": spec.trajectory,
            **spec.inputs, "failed": outcome.failed, **outcome.row(), "peak_torque": peak_torque}


@dataclass
class ChunkResult:
    """What a task returns: the rows of its runs (in its order), their logs when asked, and how
    long it took where (wall seconds, host and process id: kept out of the rows)."""

    rows: list[dict]
    logs: dict[str, RunLog] | None
    seconds: float
    worker: str


def run_chunk(engine: Engine, specs: list[RunSpec], logs: bool = False) -> ChunkResult:
    """Simulate and summarise `specs` in this process (the task of a campaign).

    Parameters
    ----------
    engine : Engine
    specs : list of RunSpec
    logs : bool
        Return each run's full `RunLog` too.

    Returns
    -------
    ChunkResult
    """
    start = time.perf_counter()
    rows, kept = [], {}
    for spec in specs:
        runner = simulator(engine, spec.model)
        run = spec.run()
        log = runner.simulate(run)
        rows.append(result_row(spec, run, log, runner.xdot))
        if logs:
            kept[spec.key] = log
    return ChunkResult(rows, kept if logs else None, time.perf_counter() - start,
                       f"{socket.gethostname()}:{os.getpid()}")
