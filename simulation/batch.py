"""Many simulations at once: a backend by name, and tasks mapped over processes or a dask cluster.

One vocabulary names the code a closed loop runs on, for every command (`BACKENDS`, in
`twip.params.names`):

- ``"c"``: the generated C compiled on the host, each run in one C call (`WholeRunBackend`); a run
  with an observer, or the controllers of one model on the plant of another, steps it from Python;
- ``"c-step"``: the generated C stepped from Python (`CBackend`): the reference the whole run is
  tested against;
- ``"numpy"``: the generated NumPy code stepped from Python (`NumpyBackend`): no compiler needed.

`make_backend` builds one (a model ``"paper-on-derived"`` gives the paper model's controllers on the
derived plant, `MixedBackend`); `cached_backend` keeps one per process, so a worker builds each
backend once.

`map_tasks` is the one way to run many things: a function over items, on worker processes of this
machine (``workers``), on a dask.distributed cluster (``client``), or in this process (``workers=1``).
Items start costliest first, so that no long one is left for the end; results come back keyed as the
items were given, whatever the order of completion, so nothing downstream depends on the number of
workers. A follow-up may add items as results arrive, and jobs (figures) start on the same workers as
soon as the items they need are done. `run_batch` is `map_tasks` for closed-loop runs (`BatchRun`):
each simulated, summarised (`run_outcome`) and its log saved if asked, on the backend of one name.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass
from pathlib import Path

from ..params.names import BACKENDS
from .evaluation.outcome import Limits, Outcome, run_outcome
from .loop.backends import Backend, CBackend, MixedBackend, NumpyBackend
from .loop.closed_loop import Run, RunLog, simulate
from .loop.whole_run import WholeRunBackend

#: Where the generated C is compiled unless a command says otherwise.
DEFAULT_BUILD_DIR = Path("build") / "host"
#: Separates the controllers' model from the plant's in a model name: ``"paper-on-derived"``.
ON = "-on-"
#: Cost of a step run from Python against one inside a whole run in C (measured: about 120 us
#: against 1 us), for ordering the runs and the ETA.
PER_STEP_COST = 100.0


def check_backend(name: str) -> str:
    """`name` if it is one of `BACKENDS`; ValueError listing them otherwise."""
    if name not in BACKENDS:
        raise ValueError(f"backend '{name}': expected one of {', '.join(BACKENDS)}")
    return name


def make_backend(name: str, model: str = "derived", build_dir: Path = DEFAULT_BUILD_DIR,
                 single: bool = False) -> Backend:
    """The backend `name` (one of `BACKENDS`) for `model`.

    Parameters
    ----------
    name : {"c", "c-step", "numpy"}
    model : str
        ``"derived"``, ``"paper"``, or ``"<controllers' model>-on-<plant's model>"``.
    build_dir : Path
        Where the C is compiled (once per content).
    single : bool
        The float32 controller (C only; the plant stays double).

    Returns
    -------
    Backend

    Examples
    --------
    >>> backend = make_backend("numpy", "derived")
    >>> backend.model
    'derived'
    """
    check_backend(name)
    if ON in model:
        controllers, plant = model.split(ON)
        if name == "numpy":
            return MixedBackend(NumpyBackend(plant), NumpyBackend(controllers))
        return MixedBackend(CBackend(plant, Path(build_dir)), CBackend(controllers, Path(build_dir), single=single))
    if name == "numpy":
        return NumpyBackend(model)
    kind = WholeRunBackend if name == "c" else CBackend
    return kind(model, Path(build_dir), single=single)


_BACKENDS: dict[tuple, Backend] = {}


def cached_backend(name: str, model: str = "derived", build_dir: Path = DEFAULT_BUILD_DIR,
                   single: bool = False) -> Backend:
    """`make_backend`'s backend, built once per process and arguments."""
    key = (name, model, str(Path(build_dir).resolve()), single)
    if key not in _BACKENDS:
        _BACKENDS[key] = make_backend(name, model, build_dir, single)
    return _BACKENDS[key]


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:   # not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Job:
    """Work on finished items done on the same workers (a figure): ``function(make(results))``,
    started as soon as every item of `needs` has finished."""

    needs: tuple[str, ...]
    make: Callable[[dict], object]
    function: Callable[[object], object]


class _InProcess:
    """The executor of ``workers=1``: each call runs at once, in this process."""

    def submit(self, function, *args):
        future = concurrent.futures.Future()
        try:
            future.set_result(function(*args))
        except BaseException as exc:   # re-raised by future.result(), where a pool's would be
            future.set_exception(exc)
        return future

    @staticmethod
    def wait(futures):
        return set(futures)


class _Processes:
    def __init__(self, pool: concurrent.futures.ProcessPoolExecutor):
        self.pool = pool

    def submit(self, function, *args):
        return self.pool.submit(function, *args)

    @staticmethod
    def wait(futures):
        return concurrent.futures.wait(futures, return_when=concurrent.futures.FIRST_COMPLETED)[0]


class _Dask:
    def __init__(self, client, key_prefix: str):
        self.client, self.prefix, self.count = client, key_prefix, 0

    def submit(self, function, *args):
        self.count += 1
        return self.client.submit(function, *args, key=f"{self.prefix}-{self.count}", pure=False)

    @staticmethod
    def wait(futures):
        from distributed import wait

        return set(wait(list(futures), return_when="FIRST_COMPLETED").done)


def map_tasks(function: Callable, items: dict[str, object], *, cost: Callable[[object], float] | None = None,
              workers: int | None = None, client=None, on_done: Callable[[str, object, object], None] | None = None,
              follow_up: Callable[[str, object, object], dict] | None = None, jobs: Iterable[Job] = (),
              start_method: str = "fork", initializer: Callable | None = None, initargs: tuple = (),
              key_prefix: str = "twip-task") -> dict[str, object]:
    """``function(item)`` for every item, on `workers` processes, a dask cluster or this process.

    Parameters
    ----------
    function : callable
        A module-level function of one item (so that a process or a dask worker can run it).
    items : dict of str to object
        Key -> item (picklable); keys are unique.
    cost : callable, optional
        item -> its relative cost: items start costliest first (default: in the order given).
    workers : int, optional
        Worker processes of this machine (default: every core); 1 runs everything in this process.
    client : distributed.Client, optional
        Run on this dask cluster instead (`workers` is then ignored).
    on_done : callable, optional
        ``on_done(key, item, result)`` in this process as each item finishes (progress, saving).
    follow_up : callable, optional
        ``follow_up(key, item, result) -> {key: item}``: items that depend on a result (a rerun of a
        failed run under another criterion), started as soon as it is known.
    jobs : iterable of Job
        Done on the same workers once their items have finished; their results are not kept (an
        exception is raised here).
    start_method : {"fork", "spawn", "forkserver"}
        How the worker processes start.
    initializer, initargs : optional
        Run once in each worker process (and here, with ``workers=1``).
    key_prefix : str
        Names the tasks on a dask cluster.

    Returns
    -------
    dict of str to object
        Key -> result: `items` in their order, then each follow-up after the item it follows, in the
        order `follow_up` returned them (the same for any number of workers).

    Raises
    ------
    ValueError
        For repeated keys, a worker count below 1, or jobs that need keys that never ran.
    """
    queue = list(items.items())
    _check_unique([key for key, _ in queue])
    if cost is not None:
        queue.sort(key=lambda pair: -cost(pair[1]))
    workers = default_workers() if workers is None else workers
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers {workers!r}: expected an integer >= 1")
    results, children, known = {}, {}, set(items)
    waiting = list(jobs)

    def finished(key, item, result):
        results[key] = result
        if on_done is not None:
            on_done(key, item, result)
        extra = dict(follow_up(key, item, result)) if follow_up is not None else {}
        _check_unique(list(extra) + sorted(known & set(extra)))
        known.update(extra)
        children[key] = list(extra)
        for child in extra.items():   # in the queue by cost, after items of the same cost
            at = len(queue) if cost is None else next(
                (i for i, (_, other) in enumerate(queue) if cost(other) < cost(child[1])), len(queue))
            queue.insert(at, child)

    def ready_jobs():
        ready = [job for job in waiting if all(key in results for key in job.needs)]
        for job in ready:
            waiting.remove(job)
        return ready

    def drain(executor, slots: int):
        busy, started = {}, []
        while queue or busy or started:
            started += ready_jobs()
            while len(busy) < slots and (started or queue):
                if started:
                    job = started.pop(0)
                    busy[executor.submit(job.function, job.make(results))] = job
                else:
                    key, item = queue.pop(0)
                    busy[executor.submit(function, item)] = (key, item)
            if not busy:
                break
            for future in sorted(executor.wait(busy), key=lambda f: str(_key(busy[f]))):
                entry = busy.pop(future)
                if isinstance(entry, Job):
                    future.result()
                else:
                    finished(*entry, future.result())

    if client is not None:
        drain(_Dask(client, key_prefix), max(1, len(client.scheduler_info().get("workers", {}))) * 2)
    elif workers == 1:
        if initializer is not None:
            initializer(*initargs)
        drain(_InProcess(), 1)
    else:
        context = multiprocessing.get_context(start_method)
        with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context, initializer=initializer,
                                                    initargs=initargs) as pool:
            drain(_Processes(pool), workers)
    if waiting:
        missing = sorted({key for job in waiting for key in job.needs} - set(results))
        raise ValueError(f"jobs need items that are not in the batch: {', '.join(missing)}")
    keys = list(items)
    index = 0
    while index < len(keys):
        keys += children.get(keys[index], [])
        index += 1
    return {key: results[key] for key in keys}


def _key(entry) -> Hashable:
    return "" if isinstance(entry, Job) else entry[0]


def _check_unique(keys: list[str]) -> None:
    if len(set(keys)) != len(keys):
        raise ValueError(f"keys must be unique; repeated: {sorted({k for k in keys if keys.count(k) > 1})}")


@dataclass(frozen=True)
class BatchRun:
    """One closed-loop run of a batch.

    Attributes
    ----------
    key : str
        Unique in the batch.
    run : Run
        Picklable (its reference a `TrajectoryReference` or a `ConstantReference`).
    model : str
        ``"derived"``, ``"paper"`` (its plant and controllers), or ``"<controllers' model>-on-<plant's
        model>"``.
    label : str
        Shown in figures.
    path : str
        Where the log is saved, ``<log_dir>/<path>.npz``; "" (the default): not saved.
    """

    key: str
    run: Run
    model: str
    label: str = ""
    path: str = ""

    @property
    def steps(self) -> float:
        """Plant and controller evaluations the run costs at most (it stops at a failure), weighted by
        the cost of a step run from Python: the estimate that orders the runs and gives the ETA."""
        periods = self.run.duration / self.run.dt
        per_step = ON in self.model or self.run.observer is not None
        return periods * (2.0 + 4.0 * self.run.substeps) * (PER_STEP_COST if per_step else 1.0)


@dataclass(frozen=True)
class RunResult:
    """A simulated run: its log, its outcome and how long it took [s of wall time]."""

    log: RunLog
    outcome: Outcome
    seconds: float


@dataclass(frozen=True)
class _RunTask:
    """What a worker needs for one `BatchRun`."""

    study: BatchRun
    backend: str
    build_dir: Path
    log_dir: Path
    limits: Limits


def simulate_run(task: _RunTask) -> RunResult:
    """Simulate one run on its process's backend, summarise it, save its log if asked."""
    backend = cached_backend(task.backend, task.study.model, task.build_dir)
    start = time.perf_counter()
    log = simulate(task.study.run, backend)
    outcome = run_outcome(task.study.run, log, backend.xdot, task.limits)
    if task.study.path:
        log.save(Path(task.log_dir) / f"{task.study.path}.npz")
    return RunResult(log, outcome, time.perf_counter() - start)


class Progress:
    """One line per finished run: count, its outcome, runs per second and the estimated time left.

    The ETA scales the time so far by the estimated cost (`BatchRun.steps`) still to run; runs that
    fail early make it pessimistic. With `growing`, runs may still become known (follow-ups of a
    result): the total then reads "N+" and the ETA ">= T", a lower bound.
    """

    def __init__(self, runs: list[BatchRun], stream=sys.stderr, what: str = "runs", growing: bool = False):
        self.total_steps = sum(study.steps for study in runs) or 1.0
        self.total, self.done, self.done_steps = len(runs), 0, 0.0
        self.stream, self.what, self.start, self.growing = stream, what, time.perf_counter(), growing

    def add(self, runs: list[BatchRun]) -> None:
        """Runs that became known while the batch ran."""
        self.total += len(runs)
        self.total_steps += sum(study.steps for study in runs)

    def update(self, study: BatchRun, result: RunResult) -> None:
        """Count a finished run and print its line."""
        self.done += 1
        self.done_steps += study.steps
        if self.stream is None:
            return
        elapsed = time.perf_counter() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = elapsed * (self.total_steps - self.done_steps) / self.done_steps if self.done_steps else 0.0
        more, bound = ("+", ">= ") if self.growing else ("", "")
        print(f"[{self.done:3d}/{self.total}{more} {self.what}] {study.key:46s} {result.outcome.status:26s} "
              f"{result.seconds:5.1f} s | {rate:4.1f} runs/s, elapsed {elapsed:4.0f} s, ETA {bound}{left:4.0f} s",
              file=self.stream, flush=True)


def run_batch(runs: list[BatchRun], backend: str = "c", build_dir: Path = DEFAULT_BUILD_DIR,
              log_dir: Path = Path("build"), limits: Limits | None = None, workers: int | None = None,
              client=None, progress=sys.stderr,
              follow_up: Callable[[BatchRun, RunResult], list[BatchRun]] | None = None,
              jobs: Iterable[Job] = ()) -> dict[str, RunResult]:
    """Simulate `runs` on the backend `backend` (`map_tasks`); key -> result.

    Parameters
    ----------
    runs : list of BatchRun
        Keys must be unique.
    backend : {"c", "c-step", "numpy"}
    build_dir : Path
        Where the C backends' libraries are compiled (once, here, before the workers start).
    log_dir : Path
        Logs are saved as ``<log_dir>/<path>.npz`` (those with a `BatchRun.path`).
    limits : Limits, optional
        The outcome's flags (default: none).
    workers : int, optional
        Processes (default: every core); 1 runs everything in this process.
    client : distributed.Client, optional
        Run on this dask cluster instead.
    progress : text stream or None
        Where the progress lines go.
    follow_up : callable, optional
        ``follow_up(run, result) -> list of BatchRun``: runs that depend on a run's result.
    jobs : iterable of Job
        Done once their runs have finished (figures).

    Returns
    -------
    dict of str to RunResult
        In the order of `runs`, then the follow-ups after the runs they follow: the same for any
        number of workers.
    """
    check_backend(backend)
    _check_unique([study.key for study in runs])
    limits = Limits() if limits is None else limits
    build_dir, log_dir = Path(build_dir).resolve(), Path(log_dir)
    for model in sorted({part for study in runs for part in study.model.split(ON)}):
        make_backend(backend, model, build_dir)   # compiles the C once, before any worker loads it
    meter = Progress(runs, progress, growing=follow_up is not None)

    def task(study: BatchRun) -> _RunTask:
        return _RunTask(study, backend, build_dir, log_dir, limits)

    def done(key, item, result):
        meter.update(item.study, result)

    def more(key, item, result):
        extra = list(follow_up(item.study, result)) if follow_up is not None else []
        meter.add(extra)
        return {study.key: task(study) for study in extra}

    results = map_tasks(simulate_run, {study.key: task(study) for study in runs}, cost=lambda t: t.study.steps,
                        workers=workers, client=client, on_done=done, follow_up=more, jobs=jobs,
                        key_prefix="twip-run")
    return results
