"""`run_experiment`: section 6 in simulation, from the experiment file to ``build/experiment/``.

Writes, each file atomically: ``report.md``; ``fig15_<set>.png`` (Fig. 15's panels (a)-(k)) per estimator
set; ``r_hat.png``; ``figures.csv`` (one row per run, source and figure); ``runs/<set>-<replica>.npz`` and
``runs/r_hat-<remedy>[-twin].npz``, the run logs.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from twip.atomic import write_text

from .adaptation import adaptation_figures
from .figures import fig15, r_hat_figure
from .metrics import estimation_errors, tracking_figures
from .observers import TRUE_STATE, EstimatorsUnavailable
from .report import experiment_report
from .runs import AdaptationRun, SetRuns, make_backend, run_adaptation, run_set
from .settings import ExperimentSettings

#: ``--short``: the circle's runs and the r_hat runs last at most this long [s].
SHORT_DURATION = 5.0
SHORT_ADAPTATION_DURATION = 20.0


def _figures_csv(sets: dict[str, SetRuns | str], adaptation: list[AdaptationRun] | str) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["run", "estimator", "seed", "substeps", "source", "figure", "value"])
    for name, runs in sets.items():
        if isinstance(runs, str):
            continue
        for i, replica in enumerate(runs.replicas):
            groups = {"state": tracking_figures(replica.log)}
            if replica.log.estimate is not None:
                groups |= {"estimate": tracking_figures(replica.log, "estimate"),
                           "estimate_error": estimation_errors(replica.log)}
            for source, figures in groups.items():
                for key, value in figures.items():
                    writer.writerow([f"{name}-{i}", name, replica.seed, replica.substeps, source, key,
                                     "" if value is None else repr(value)])
    if not isinstance(adaptation, str):
        for run in adaptation:
            label = f"r_hat-{run.remedy}" + ("-twin" if run.twin else "")
            for key, value in adaptation_figures(run.log).items():
                writer.writerow([label, run.remedy, run.seed, "", "r_hat", key, repr(value)])
    return buffer.getvalue()


def run_experiment(settings: ExperimentSettings, out_dir: Path, backend: str = "c",
                   build_dir: Path = Path("build/host"), short: bool = False, say=lambda line: None) -> Path:
    """Run every estimator set and the r_hat runs; write the figures, logs and report.

    Parameters
    ----------
    settings : ExperimentSettings
        `twip.experiment.load_experiment`'s.
    out_dir : Path
        Output folder (``build/experiment``).
    backend : {"c", "numpy"}
        The generated C compiled in `build_dir` (`CBackend`), or the generated NumPy code.
    build_dir : Path
        Where the C is compiled.
    short : bool
        Cap the runs at `SHORT_DURATION` and `SHORT_ADAPTATION_DURATION` (a quick look).
    say : callable, optional
        Progress lines.

    Returns
    -------
    Path
        ``report.md``.
    """
    out_dir = Path(out_dir)
    if short:
        settings = settings.shortened(SHORT_DURATION, SHORT_ADAPTATION_DURATION)
    code = make_backend(backend, settings.model, build_dir)
    sets: dict[str, SetRuns | str] = {}
    for name in settings.estimators:
        try:
            sets[name] = run_set(settings, code, name, say)
        except EstimatorsUnavailable as exc:
            sets[name] = str(exc)
            say(f"experiment: {name} not run: {exc}")
    try:
        adaptation: list[AdaptationRun] | str = run_adaptation(settings, code, say)
    except EstimatorsUnavailable as exc:
        adaptation = str(exc)
        say(f"experiment: r_hat runs not run: {exc}")
    for name, runs in sets.items():
        if isinstance(runs, str):
            continue
        for i, replica in enumerate(runs.replicas):
            replica.log.save(out_dir / "runs" / f"{name}-{i}.npz")
        fig15(out_dir / f"fig15_{name}.png", runs.primary,
              f"Fig. 15 in simulation: {settings.combination} on the circle, estimator set '{name}'",
              estimate=name != TRUE_STATE)
    if not isinstance(adaptation, str):
        for run in adaptation:
            run.log.save(out_dir / "runs" / (f"r_hat-{run.remedy}" + ("-twin" if run.twin else "") + ".npz"))
        r_hat_figure(out_dir / "r_hat.png", {run.remedy: run.log for run in adaptation if not run.twin},
                     f"r_hat under noise, estimator set '{settings.adaptation_estimator}'")
    write_text(out_dir / "figures.csv", _figures_csv(sets, adaptation))
    return write_text(out_dir / "report.md", experiment_report(settings, sets, adaptation, backend))
