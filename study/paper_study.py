"""`twip paper`: the paper's study (sections 4.1.4 and 5) for each model variant, and what its
conclusions depend on.

Writes ``<out>/report.md``, ``<out>/table7.csv``, ``<out>/table7.md``, ``<out>/runs.csv`` (one row
per run: its outcome, `twip.simulation.evaluation.outcome.Outcome.row`), and per model the figures
(``<out>/<model>/fig*.png``) and the logs of the paper's runs (``<out>/<model>/runs/<key>.npz``).

The runs: the paper's for each model (`paper_runs`) and their twins; for the derived model also the
probes (`probe_runs`: PID forms, control rate, robustness) and the reruns under other settings
(`alternatives`). The batch service (`twip.simulation.batch.run_batch`) runs them, and draws the figures, on every
core; its results, and so every output but the report's line with the wall time, are the same for
any number of workers.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..atomic import write_text
from ..params import PhysicalParams
from ..params.control import ControlSettings
from ..params.scenarios import Scenarios
from ..simulation.batch import check_backend, default_workers, run_batch
from ..simulation.evaluation.outcome import Limits
from . import paper_report
from .alternatives import alternative_runs, alternatives, follow_ups, gain_reruns, rate_reruns
from .paper_figures import figure_jobs
from .paper_runs import COMBINATIONS, TRAJECTORIES, paper_runs, twin
from .probe_runs import (
    former_pid_runs,
    pid_baseline_rule,
    pid_runs,
    robustness_rules,
    robustness_runs,
    sample_rate_runs,
    steady_step_note,
)
from .verdicts import NOT_COMPUTED, paper_rules, undetermined

#: The model whose study goes beyond the paper (PID forms, sample rate, robustness, alternatives).
PROBED_MODEL = "derived"


def _twinned(key: str) -> bool:
    """Runs whose comparisons read a noise floor from their twin: cases 1, 3, 5 of Fig. 5, the
    compared runs of Figs. 6-8 and the sliding modes of Table 5 (the PID's and the printed law's
    verdicts are failures or not, a criterion rather than a measurement)."""
    group, _, name = key.partition("/")
    if group == "fig5":
        return name in ("case1", "case3", "case5")
    if group in ("fig6", "fig7", "fig8"):
        return True
    return group in TRAJECTORIES and not name.startswith("P-")


def study_plan(params: PhysicalParams, control: ControlSettings, scenarios: Scenarios, models) -> list:
    """Every run of the study, for `models` (beyond the paper's runs for `PROBED_MODEL` only)."""
    runs = []
    for model in models:
        base = paper_runs(model, params, control, scenarios)
        base += [twin(study) for study in base if _twinned(study.key.split("/", 1)[1])]
        runs += base
        if model == PROBED_MODEL:
            for probe in (pid_runs, former_pid_runs, sample_rate_runs, robustness_runs, alternative_runs):
                runs += probe(model, params, control, scenarios)
            runs += rate_reruns(base, control) + gain_reruns(base)
    return runs


class _View:
    """Key within a model -> RunResult, for the rules (through an alternative's `key_of`); KeyError
    for a run that is not there."""

    def __init__(self, results, model, key_of=None):
        self.results, self.prefix, self.key_of = results, f"{model}/", key_of
        self.available = {key[len(self.prefix):] for key in results if key.startswith(self.prefix)}

    def __call__(self, key):
        if self.key_of is not None:
            mapped = self.key_of(key, self.available)
            if mapped is None:
                raise KeyError(f"{key}: not rerun under this alternative")
            key = mapped
        return self.results[self.prefix + key]


def _judge(rules, results, model, alternative=None):
    """Each rule's verdict on `model`'s runs (under `alternative`); None where a run it needs was not rerun."""
    view = _View(results, model, None if alternative is None else alternative.key_of)
    out = {}
    for rule in rules:
        if alternative is None:
            out[rule.name] = rule.verdict(view)
        elif any(alternative.key_of(key, view.available) is None for key in rule.keys):
            out[rule.name] = None
        else:
            out[rule.name] = rule.verdict(view, alternative.options)
    return out


def final_verdicts(verdicts: dict, robust: dict, dependence: list) -> dict:
    """The derived model's verdicts (and the robustness ones) as the report states them: each
    `undetermined` where it flips under a determining alternative (`Alternative.determining`: an
    unstated gain or a model option) or under the other model variant; rule name -> Verdict."""
    base = {**verdicts.get(PROBED_MODEL, {}), **robust}
    flips = {name: [] for name in base}
    for alternative, judged in dependence:
        if not alternative.determining:
            continue
        for name, verdict in judged.items():
            if verdict is not None and verdict.status not in (NOT_COMPUTED, base[name].status):
                flips[name].append((f"{alternative.choice} = {alternative.value}", verdict.status))
    for model, judged in verdicts.items():
        if model == PROBED_MODEL:
            continue
        for name, verdict in judged.items():
            if name in base and verdict.status != base[name].status:
                flips[name].append((f"model variant `{model}`", verdict.status))
    return {name: undetermined(verdict, flips[name]) for name, verdict in base.items()}


def run_paper_study(params: PhysicalParams, control: ControlSettings, scenarios: Scenarios, out_dir: Path,
                    backend: str = "c", models=("derived", "paper"), progress=sys.stderr,
                    workers: int | None = None, figures: bool = True) -> Path:
    """Run the study; returns the path of the report.

    Parameters
    ----------
    params, control, scenarios
        The parameter, gain and scenario files' settings.
    out_dir : Path
    backend : {"c", "numpy"}
    models : sequence of str
        The model variants, each plant and controllers' model at once.
    progress : text stream or None
    workers : int, optional
        Processes for the runs and the figures (default: every core).
    figures : bool
        Draw the figures (drawn as their runs finish, on the same processes).
    """
    check_backend(backend)
    out_dir = Path(out_dir)
    workers = default_workers() if workers is None else workers
    start = time.perf_counter()
    runs = study_plan(params, control, scenarios, models)
    keys = [study.key for study in runs]
    jobs = [job for model in models for job in figure_jobs(keys, model, out_dir / model)] if figures else []
    results = run_batch(runs, backend, out_dir / "host", out_dir, Limits.from_scenarios(scenarios), workers=workers,
                        progress=progress, follow_up=follow_ups, jobs=jobs)

    rules = paper_rules(scenarios.mass_step_time, steady_step_note(params, scenarios.mass_step_time))
    verdicts = {model: _judge(rules, results, model) for model in models}
    probed = PROBED_MODEL in models
    robust_rules = robustness_rules(params, scenarios) + [pid_baseline_rule(control)] if probed else []
    robust = _judge(robust_rules, results, PROBED_MODEL) if probed else {}
    dependence = []
    if probed:
        for alternative in alternatives(control, scenarios):
            dependence.append((alternative, _judge(rules + robust_rules, results, PROBED_MODEL, alternative)))
    final = final_verdicts(verdicts, robust, dependence)
    rows = paper_report.table_7_rows(results, models)
    write_text(out_dir / "table7.csv", paper_report.table_7_csv(rows))
    write_text(out_dir / "table7.md", paper_report.table_7_markdown(rows))
    write_text(out_dir / "runs.csv", paper_report.runs_csv(results))
    context = paper_report.Context(params=params, control=control, scenarios=scenarios, backend=backend,
                                   models=tuple(models), results=results, rules=rules + robust_rules,
                                   verdicts=verdicts, robust=robust, dependence=dependence,
                                   combinations=COMBINATIONS, final=final)
    batch = paper_report.batch_line(len(results), workers, time.perf_counter() - start)
    write_text(out_dir / "report.md", paper_report.report(context, rows, batch))
    return out_dir / "report.md"
