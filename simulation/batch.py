"""The study's runs mapped over worker processes, with progress, the same results for any number of workers.

Each run is a pure function of its inputs: a `StudyRun` holds a `Run` (picklable: its reference is
a `TrajectoryReference` or a `ConstantReference` of `twip.simulation`) and the name of the backend
that runs it. A worker builds each backend once (the C backend's libraries are compiled by the parent beforehand, so the
workers only load them), simulates (a whole run in one C call, `twip.simulation.loop.whole_run`),
summarises the log (`twip.simulation.evaluation.outcome.run_outcome`) and saves it if asked. The results come
back keyed as the runs were given, whatever the order of completion, so the report does not depend
on the number of workers. Runs are started longest first, so that no long run is left for the end;
work on finished runs (the figures, `Job`) is done on the same processes as soon as it can start.
"""

from __future__ import annotations

import concurrent.futures
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from . import CBackend, NumpyBackend, Run, RunLog, simulate
from .evaluation.outcome import Limits, Outcome, run_outcome
from .loop.backends import MixedBackend
from .loop.whole_run import WholeRunBackend

BACKENDS = ("c", "numpy")
#: Separates the controllers' model from the plant's in a backend name: "paper-on-derived".
ON = "-on-"
#: Cost of a step run from Python (`MixedBackend`) against one inside a whole run in C (measured:
#: about 120 us against 1 us).
PER_STEP_COST = 100.0


@dataclass(frozen=True)
class StudyRun:
    """One run of a campaign.

    Attributes
    ----------
    key : str
        Unique in the campaign.
    run : Run
    backend : str
        A model (``"derived"``, ``"paper"``: its plant and controllers), or
        ``"<controllers' model>-on-<plant's model>"`` (`MixedBackend`).
    label : str
        Shown in figures.
    path : str
        Where the log is saved, ``<log_dir>/<path>.npz``; "" (the default): not saved.
    """

    key: str
    run: Run
    backend: str
    label: str = ""
    path: str = ""

    @property
    def steps(self) -> float:
        """Plant and controller evaluations the run costs at most (it stops at a failure), weighted by
        the backend's cost per evaluation: the estimate that orders the runs and gives the ETA."""
        periods = self.run.duration / self.run.dt
        return periods * (2.0 + 4.0 * self.run.substeps) * (PER_STEP_COST if ON in self.backend else 1.0)


@dataclass(frozen=True)
class RunResult:
    """A simulated run: its log, its outcome and how long it took [s of wall time]."""

    log: RunLog
    outcome: Outcome
    seconds: float


def make_backend(name: str, model: str, build_dir: Path):
    """The `name` backend of `model`: ``"c"`` runs whole runs in C (`WholeRunBackend`), ``"numpy"``
    the generated NumPy code; for ``a-on-b`` the controllers of a on the plant of b (`MixedBackend`,
    per step: the whole-run C holds one model's code)."""
    if name not in BACKENDS:
        raise ValueError(f"backend '{name}': expected one of {', '.join(BACKENDS)}")
    if ON in model:
        controllers, plant = model.split(ON)
        per_step = (lambda m: CBackend(m, Path(build_dir))) if name == "c" else NumpyBackend
        return MixedBackend(per_step(plant), per_step(controllers))
    return WholeRunBackend(model, Path(build_dir)) if name == "c" else NumpyBackend(model)


# One process's backends, built at its first run of each (a worker's, or the parent's with one worker).
_WORKER: dict = {"backends": {}}


def _init_worker(backend: str, build_dir: Path, log_dir: Path, limits: Limits):
    _WORKER.update(backend=backend, build_dir=build_dir, log_dir=log_dir, limits=limits, backends={})


def _simulate(study: StudyRun) -> tuple[str, RunResult]:
    backends = _WORKER["backends"]
    if study.backend not in backends:
        backends[study.backend] = make_backend(_WORKER["backend"], study.backend, _WORKER["build_dir"])
    engine = backends[study.backend]
    start = time.perf_counter()
    log = simulate(study.run, engine)
    outcome = run_outcome(study.run, log, engine.xdot, _WORKER["limits"])
    if study.path:
        log.save(Path(_WORKER["log_dir"]) / f"{study.path}.npz")
    return study.key, RunResult(log, outcome, time.perf_counter() - start)


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:   # not on Linux
        return max(1, os.cpu_count() or 1)


class Progress:
    """One line per finished run: count, its outcome, runs per second and the estimated time left.

    The ETA scales the time so far by the estimated cost (`StudyRun.steps`) still to run; runs that
    fail early make it pessimistic.
    """

    def __init__(self, runs: list[StudyRun], stream=sys.stderr, what: str = "runs"):
        self.total_steps = sum(study.steps for study in runs) or 1.0
        self.total, self.done, self.done_steps = len(runs), 0, 0.0
        self.stream, self.what, self.start = stream, what, time.perf_counter()

    def add(self, runs: list[StudyRun]) -> None:
        """Runs that became known while the campaign ran."""
        self.total += len(runs)
        self.total_steps += sum(study.steps for study in runs)

    def update(self, study: StudyRun, result: RunResult) -> None:
        self.done += 1
        self.done_steps += study.steps
        if self.stream is None:
            return
        elapsed = time.perf_counter() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = elapsed * (self.total_steps - self.done_steps) / self.done_steps if self.done_steps else 0.0
        print(f"[{self.done:3d}/{self.total} {self.what}] {study.key:46s} {result.outcome.status:26s} "
              f"{result.seconds:5.1f} s | {rate:4.1f} runs/s, elapsed {elapsed:4.0f} s, ETA {left:4.0f} s",
              file=self.stream, flush=True)


@dataclass(frozen=True)
class Job:
    """Work on finished runs done on the campaign's processes (a figure): ``function(make(results))``,
    started as soon as every run of `needs` has finished."""

    needs: tuple[str, ...]
    make: Callable[[dict], object]
    function: Callable[[object], object]


def run_campaign(runs: list[StudyRun], backend: str, build_dir: Path, log_dir: Path, limits: Limits | None = None,
                 workers: int | None = None, progress=sys.stderr, follow_up=None,
                 jobs: list[Job] = ()) -> dict[str, RunResult]:
    """Simulate `runs` on `workers` processes (default: every core); key -> result.

    Runs start longest first; a follow-up joins them in that order; a job starts before any run once
    its runs have finished, so that the processes stay busy to the end.

    Parameters
    ----------
    runs : list of StudyRun
        Keys must be unique.
    backend : {"c", "numpy"}
    build_dir : Path
        Where the C backend's libraries are compiled (once, here, before the workers start).
    log_dir : Path
        Logs are saved as ``<log_dir>/<path>.npz`` (those with a `StudyRun.path`).
    limits : Limits, optional
        The outcome's flags (default: none).
    workers : int, optional
        1 runs everything in this process.
    progress : text stream or None
        Where the progress lines go.
    follow_up : callable, optional
        ``follow_up(study, result) -> list of StudyRun``: runs that depend on a run's result (a rerun
        of a failed run under another criterion), started as soon as it is known.
    jobs : list of Job
        Done once their runs have finished; their results are not kept (an exception is raised here).

    Returns
    -------
    dict of str to RunResult
        In the order of `runs`, then the follow-ups in the order of the runs they follow (and, for
        one run, as `follow_up` returned them): the same for any number of workers.
    """
    limits = Limits() if limits is None else limits
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers {workers!r}: expected an integer >= 1")
    _check_unique([study.key for study in runs])
    for name in sorted({part for study in runs for part in study.backend.split(ON)}):
        make_backend(backend, name, build_dir)   # compiles the C once, before any worker loads it
    queue = sorted(runs, key=lambda study: -study.steps)
    meter = Progress(queue, progress)
    results, children, known = {}, {}, {study.key for study in runs}
    waiting = list(jobs)

    def finished(study, result):
        results[study.key] = result
        meter.update(study, result)
        extra = list(follow_up(study, result)) if follow_up is not None else []
        _check_unique([child.key for child in extra] + sorted(known & {child.key for child in extra}))
        known.update(child.key for child in extra)
        children[study.key] = [child.key for child in extra]
        meter.add(extra)
        for child in extra:   # in the queue by length, after runs of the same length
            queue.insert(next((i for i, other in enumerate(queue) if other.steps < child.steps), len(queue)), child)

    def ready_jobs():
        ready = [job for job in waiting if all(key in results for key in job.needs)]
        for job in ready:
            waiting.remove(job)
        return ready

    if workers == 1:
        _init_worker(backend, build_dir, log_dir, limits)
        while queue:
            study = queue.pop(0)
            finished(study, _simulate(study)[1])
            for job in ready_jobs():
                job.function(job.make(results))
    else:
        with concurrent.futures.ProcessPoolExecutor(workers, initializer=_init_worker,
                                                    initargs=(backend, build_dir, log_dir, limits)) as pool:
            busy, started = {}, []
            while queue or busy or started:
                started += ready_jobs()
                while len(busy) < workers and (started or queue):
                    if started:
                        job = started.pop(0)
                        busy[pool.submit(job.function, job.make(results))] = job
                    else:
                        study = queue.pop(0)
                        busy[pool.submit(_simulate, study)] = study
                if not busy:
                    break
                done, _ = concurrent.futures.wait(busy, return_when=concurrent.futures.FIRST_COMPLETED)
                for future in sorted(done, key=lambda f: str(getattr(busy[f], "key", ""))):
                    item = busy.pop(future)
                    if isinstance(item, StudyRun):
                        finished(item, future.result()[1])
                    else:
                        future.result()
    if waiting:
        missing = sorted({key for job in waiting for key in job.needs} - set(results))
        raise ValueError(f"jobs need runs that are not in the campaign: {', '.join(missing)}")
    keys = [study.key for study in runs]
    index = 0
    while index < len(keys):
        keys += children.get(keys[index], [])
        index += 1
    return {key: results[key] for key in keys}


def _check_unique(keys: list[str]) -> None:
    if len(set(keys)) != len(keys):
        raise ValueError(f"run keys must be unique; repeated: {sorted({k for k in keys if keys.count(k) > 1})}")
