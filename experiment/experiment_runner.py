"""`run_experiment`: section 6 in simulation, from the experiment file to ``build/experiment/``.

Writes, each file atomically: ``report.md``; ``fig15_<set>.png`` (Fig. 15's panels (a)-(k)) per estimator
set; ``r_hat.png``; ``figures.csv`` (one row per run, source and figure); ``runs/<set>-<replica>.npz`` and
``runs/r_hat-<remedy>[-twin].npz``, the run logs.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..atomic import write_text
from ..params.experiment import ExperimentSettings
from ..simulation.batch import Job as BatchJob
from ..simulation.batch import cached_backend, make_backend, map_tasks
from ..simulation.scenarios.trajectories import reference as trajectory_reference
from ..simulation.sensing.observers import uwb_error_statistics
from .adaptation import adaptation_figures
from .estimator_sets import TRUE_STATE
from .experiment_report import experiment_report
from .experiment_runs import (
    LOOP_SETS,
    AdaptationRun,
    Job,
    Replica,
    SetRuns,
    adaptation_jobs,
    latency_jobs,
    pil_jobs,
    run_job,
    sensitivity_jobs,
    set_jobs,
)
from .figures import fig15, r_hat_figure
from .metrics import estimation_errors, recorded_figures, tracking_figures

#: Tag positions of the UWB methods' comparison (a tenth with ``--short``).
UWB_SAMPLES = 2000
#: ``--short``: the circle's runs and the r_hat runs last at most this long [s].
SHORT_DURATION = 5.0
SHORT_ADAPTATION_DURATION = 20.0


def _r_hat_label(settings: ExperimentSettings, run: AdaptationRun) -> str:
    """``r_hat-<remedy>`` for the noisy set's runs (``-twin`` for its twin), ``r_hat-<set>-<remedy>`` for
    the others' (the true state's)."""
    middle = "" if run.estimator in ("", settings.adaptation_estimator) else f"{run.estimator}-"
    return f"r_hat-{middle}{run.remedy}" + ("-twin" if run.twin else "")


def _figures_csv(settings: ExperimentSettings, sets: dict[str, SetRuns], adaptation: list[AdaptationRun],
                 reference) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["run", "estimator", "seed", "substeps", "source", "figure", "value"])
    for name, runs in sets.items():
        for i, replica in enumerate(runs.replicas):
            groups = {"state": tracking_figures(replica.log)}
            if replica.log.estimate is not None:
                groups |= {"estimate": tracking_figures(replica.log, "estimate"),
                           "estimate_error": estimation_errors(replica.log)}
            if len(replica.fixes):
                groups["uwb_recorded"] = recorded_figures(replica.fixes, reference)
            for source, figures in groups.items():
                for key, value in figures.items():
                    writer.writerow([f"{name}-{i}", name, replica.seed, replica.substeps, source, key,
                                     "" if value is None else repr(value)])
    for run in adaptation:
        label = _r_hat_label(settings, run)
        for key, value in adaptation_figures(run.log).items():
            writer.writerow([label, run.remedy, run.seed, "", "r_hat", key, repr(value)])
    return buffer.getvalue()


_PIL: dict = {}
_LOOPS: dict = {}


def _loop_runner(model: str, build_dir: Path):
    """The vehicle's loop of `model` on the host, compiled once per process."""
    key = (model, str(build_dir))
    if key not in _LOOPS:
        from ..simulation.loop.loop_run import LoopRunner
        _LOOPS[key] = LoopRunner(model, Path(build_dir))
    return _LOOPS[key]


def _work(task: tuple) -> Replica | AdaptationRun:
    """One job in a worker: `task` = (settings, job, backend name, build dir, PIL ELF, python_observers);
    the host's backend and loop are built once per process (`cached_backend`), the emulated MCU's at its
    first job."""
    settings, job, backend, build_dir, elf, python_observers = task
    host = cached_backend(backend, settings.model, build_dir)
    runner = None if python_observers or backend != "c" else _loop_runner(settings.model, build_dir)
    if job.kind != "pil":
        return run_job(settings, host, job, runner)
    key = (settings.model, str(elf), id(host))
    if key not in _PIL:
        from ..simulation.mcu.pil import PilBackend  # unicorn, only for the MCU's runs
        _PIL[key] = PilBackend(settings.model, elf, plant=host)
    return run_job(settings, _PIL[key], job, runner)


def _task_work(task):
    """A worker's task: a job (`_work`), the UWB methods' statistics (``("uwb", ...)``) or, after its runs,
    a figure or a log to write (``("write", function, arguments)``)."""
    if task[0] == "uwb":
        _, sensors, params, samples, seed, outliers = task
        return uwb_error_statistics(sensors, params, samples, seed, outliers=outliers)
    if task[0] == "write":
        _, function, arguments = task
        return function(*arguments)
    return _work(task)


def _save_log(log, path: Path) -> Path:
    return log.save(path)


def _run_jobs(settings: ExperimentSettings, jobs: list[Job], backend: str, build_dir: Path, elf: Path | None,
              workers: int, say, python_observers: bool = False, extra: dict | None = None,
              after=None) -> tuple[dict[Job, Replica | AdaptationRun], dict]:
    """Every job, on `workers` processes (1: in this one), longest first; a progress line each. `extra`:
    more tasks by key (`_task_work`'s), whose results come back as the second dict; `after(keys)`, with
    the jobs' task keys, the `twip.simulation.batch.Job`s to run once their runs are in (figures, logs)."""
    count = {"done": 0}

    def done(key, task, result):
        if task[0] in ("uwb", "write"):
            return
        count["done"] += 1
        job = task[1]
        failed = f", {result.log.failure} at {result.log.failed_at:.3g} s" if result.log.failed else ""
        say(f"experiment: {count['done']}/{len(jobs)} {job.label()}: {result.log.time[-1] + 0.01:.4g} s simulated "
            f"in {result.seconds:.1f} s{failed}")

    keys = {job: f"{i}: {job.label()}" for i, job in enumerate(jobs)}
    items = {keys[job]: (settings, job, backend, build_dir, elf, python_observers) for job in jobs}
    items |= extra or {}
    make_backend(backend, settings.model, build_dir)   # compiles the C once, before any worker loads it
    if backend == "c" and not python_observers:
        _loop_runner(settings.model, build_dir)

    def cost(task) -> float:   # the emulated MCU's runs, then the Python-stepped ones (r_hat's first)
        if task[0] == "uwb":
            return 1.5
        job = task[1]
        if job.kind == "pil":
            return 3.0
        stepped = job.estimator != TRUE_STATE and (python_observers or job.estimator not in LOOP_SETS)
        return (2.0 if job.kind == "adaptation" else 1.0) if stepped else float(job.kind == "adaptation") / 2

    # The long runs first; spawned workers: unicorn's emulator is not to be forked.
    results = map_tasks(_task_work, items, cost=cost, workers=workers, on_done=done, start_method="spawn",
                        key_prefix="twip-experiment", jobs=after(keys) if after is not None else ())
    return {job: results[keys[job]] for job in jobs}, {key: results[key] for key in extra or {}}


def run_experiment(settings: ExperimentSettings, out_dir: Path, backend: str = "c",
                   build_dir: Path = Path("build/host"), short: bool = False, say=lambda line: None,
                   pil_elf: Path | None = None, workers: int = 1, python_observers: bool = False) -> Path:
    """Run every estimator set and the r_hat runs (and, with `pil_elf`, each set once on the emulated
    MCU); write the figures, logs and report.

    Parameters
    ----------
    settings : ExperimentSettings
        `twip.experiment.load_experiment`'s.
    out_dir : Path
        Output folder (``build/experiment``).
    backend : {"c", "c-step", "numpy"}
        The generated C compiled in `build_dir` (`CBackend`; the estimators its C too; with "c" the sets of
        `experiment_runs.LOOP_SETS` run the vehicle's loop in one C call), or the generated NumPy code (the
        estimators SymPy's lambdified steps).
    build_dir : Path
        Where the C is compiled.
    short : bool
        Cap the runs at `SHORT_DURATION` and `SHORT_ADAPTATION_DURATION` (a quick look).
    say : callable, optional
        Progress lines.
    pil_elf : Path, optional
        ``make firmware``'s twip-pil.elf: each set's first replica also runs with the controller and the
        estimators on the emulated Cortex-M4F (`twip.simulation.mcu.pil`), sensors and plant on the host.
    workers : int
        Processes the runs are spread over (1: this one).
    python_observers : bool
        Step the sets the vehicle's loop runs (`experiment_runs.LOOP_SETS`) with the Python observers as
        well, the reference the loop was checked against (minutes for the r_hat runs), instead of the
        loop in one C call.

    Returns
    -------
    Path
        ``report.md``.
    """
    out_dir = Path(out_dir)
    if short:
        settings = settings.shortened(SHORT_DURATION, SHORT_ADAPTATION_DURATION)
    set_job_lists = {name: set_jobs(settings, name) for name in settings.estimators}
    jobs = [job for group in set_job_lists.values() for job in group] + adaptation_jobs(settings)
    jobs += sensitivity_jobs(settings) + latency_jobs(settings)
    jobs += pil_jobs(settings) if pil_elf is not None else []
    samples = UWB_SAMPLES // 10 if short else UWB_SAMPLES
    extra = ({f"uwb {outliers}": ("uwb", settings.sensors, settings.params, samples, settings.seed, outliers)
              for outliers in (False, True)} if settings.sensors is not None else {})
    runs_dir = out_dir / "runs"

    def after(keys: dict[Job, str]) -> list[BatchJob]:
        """The logs and figures, each written on a worker as soon as its runs are in."""
        def write(needs, make):
            return BatchJob(tuple(needs), lambda results: ("write", *make(results)), _task_work)

        out = []
        for name, group in set_job_lists.items():
            for i, job in enumerate(group):
                out.append(write([keys[job]], lambda results, k=keys[job], path=runs_dir / f"{name}-{i}.npz":
                                 (_save_log, (results[k].log, path))))
            title = f"Fig. 15 in simulation: {settings.combination} on the circle, estimator set '{name}'"
            out.append(write([keys[group[0]]], lambda results, k=keys[group[0]], name=name, title=title:
                             (fig15, (out_dir / f"fig15_{name}.png", results[k].log, title, name != TRUE_STATE))))
        for job in jobs:
            if job.kind == "pil":
                out.append(write([keys[job]], lambda results, k=keys[job], path=runs_dir / f"{job.estimator}-mcu.npz":
                                 (_save_log, (results[k].log, path))))
            elif job.kind == "adaptation":
                out.append(write([keys[job]], lambda results, k=keys[job]: (_save_log, (
                    results[k].log, runs_dir / f"{_r_hat_label(settings, results[k])}.npz"))))
        noisy = [job for job in adaptation_jobs(settings)
                 if not job.twin and job.estimator == settings.adaptation_estimator]
        out.append(write([keys[job] for job in noisy], lambda results: (r_hat_figure, (
            out_dir / "r_hat.png", {job.remedy: results[keys[job]].log for job in noisy},
            f"r_hat under noise, estimator set '{settings.adaptation_estimator}'"))))
        return out

    results, more = _run_jobs(settings, jobs, backend, Path(build_dir), pil_elf, workers, say, python_observers,
                              extra, after)
    sets = {name: SetRuns(name, [results[job] for job in group]) for name, group in set_job_lists.items()}
    adaptation = [results[job] for job in adaptation_jobs(settings)]
    on_mcu = {job.estimator: results[job] for job in jobs if job.kind == "pil"}
    sensitivity = {label: [results[job] for job in sensitivity_jobs(settings) if job.variant == label]
                   for label in dict.fromkeys(job.variant for job in sensitivity_jobs(settings))}
    latency = {(job.variant, job.delay): results[job] for job in latency_jobs(settings)}
    reference = trajectory_reference(settings.trajectory)
    write_text(out_dir / "figures.csv", _figures_csv(settings, sets, adaptation, reference))
    uwb = {outliers: more[f"uwb {outliers}"] for outliers in (False, True)} if extra else None
    return write_text(out_dir / "report.md", experiment_report(settings, sets, adaptation, backend, on_mcu, uwb,
                                                               samples, sensitivity, latency))
