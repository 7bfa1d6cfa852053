"""``report.md`` of the experiment: per estimator set, our figures beside section 6's with the noise floor.

A verdict is a measurement: each difference from the paper's figure stands beside the noise floor
measured in the same experiment, the spread (max - min) of that figure over the set's replicas (other
noise seeds; for the true state, other RK4 step counts). The paper's figures come from one run on a
real vehicle and carry an uncertainty of their own that the paper does not give ("about").
"""

from __future__ import annotations

import math

from ..params.experiment import ExperimentSettings
from .adaptation import R_HATS, adaptation_figures
from .estimator_sets import TRUE_STATE
from .experiment_runs import AdaptationRun, Replica, SetRuns
from .metrics import ESTIMATED, OTHER_FIGURES, PAPER_FIGURES, PaperFigure, estimation_errors, tracking_figures


def spread(values) -> float | None:
    """max - min of `values`; None when any is None (a settling time not reached)."""
    values = list(values)
    if any(v is None for v in values):
        return None
    return float(max(values) - min(values))


def verdict(figure: PaperFigure, ours: float | None, floor: float | None) -> str:
    """Our value against the paper's, by the paper's claim, with the noise floor `floor`.

    "about": *no measurable difference* when |ours - paper| <= floor, else *larger*/*smaller* (x ratio);
    "more than": *holds* when ours - floor > paper, *does not hold* when ours + floor < paper;
    "within": *holds* when ours + floor <= paper, *does not hold* when ours - floor > paper;
    otherwise *within the noise floor*; *not settled* / *no floor* when a value is missing.
    """
    if ours is None:
        return "not settled"
    if floor is None:
        return "no floor (a replica did not settle)"
    paper = figure.value
    if figure.claim == "about":
        if abs(ours - paper) <= floor:
            return "no measurable difference"
        return f"{'larger' if ours > paper else 'smaller'} (x{ours / paper:.2g})"
    if figure.claim == "more than":
        holds, fails = ours - floor > paper, ours + floor < paper
    elif figure.claim == "within":
        holds, fails = ours + floor <= paper, ours - floor > paper
    else:
        raise ValueError(f"claim '{figure.claim}': expected about, more than or within")
    return "holds" if holds else "does not hold" if fails else "within the noise floor"


def _number(value: float | None, digits: int = 4) -> str:
    if value is None:
        return "not settled"
    if isinstance(value, float) and math.isnan(value):
        return "n/a"
    return f"{value:.{digits}g}"


def _cell(text: str) -> str:
    """`text` for a Markdown table cell (its bars escaped)."""
    return text.replace("|", "\\|")


def _with_floor(value: float | None, floor: float | None) -> str:
    if value is None:
        return "not settled"
    return f"{_number(value)} +- " + ("n/a (a replica did not settle)" if floor is None else _number(floor, 2))


def _claim(figure: PaperFigure) -> str:
    prefix = {"about": "about ", "more than": "> ", "within": "within +-"}[figure.claim]
    return f"{prefix}{figure.value:g}"


def _set_section(runs: SetRuns) -> list[str]:
    logs = [replica.log for replica in runs.replicas]
    truth = [tracking_figures(log) for log in logs]
    # the true state's estimate is the state itself: no recorded columns, no estimation errors
    noisy = runs.estimator != TRUE_STATE and logs[0].estimate is not None
    recorded = [tracking_figures(log, "estimate") for log in logs] if noisy else None
    how = ("RK4 steps per period " + ", ".join(str(r.substeps) for r in runs.replicas)) if runs.estimator == "true" \
        else "noise seeds " + ", ".join(str(r.seed) for r in runs.replicas)
    lines = [f"## Estimator set `{runs.estimator}`", "",
             f"{len(logs)} runs ({how}); the figures are the first run's, the floor the spread over all "
             f"{len(logs)}. Wall time per run: " + ", ".join(f"{r.seconds:.1f} s" for r in runs.replicas) + "."]
    failed = [replica for replica in runs.replicas if replica.log.failed]
    if failed:
        lines.append("Failed: " + "; ".join(f"seed {r.seed}: {r.log.failure} at {r.log.failed_at:.3g} s"
                                            for r in failed) + " (the figures cover the run up to the failure).")
    lines += ["", "True state (what the vehicle did) against the reference, world frame:", "",
              "| figure | paper | ours | noise floor | ours - paper | verdict |"
              + (" recorded (estimate) | its floor | its verdict |" if recorded else ""),
              "|---|---|---|---|---|---|" + ("---|---|---|" if recorded else "")]
    for figure in PAPER_FIGURES:
        ours, floor = truth[0][figure.key], spread(t[figure.key] for t in truth)
        difference = None if ours is None else ours - figure.value
        row = (f"| {_cell(figure.label)} [{figure.unit}] | {_claim(figure)} | {_number(ours)} | {_number(floor, 2)} | "
               f"{_number(difference, 3)} | {verdict(figure, ours, floor)} |")
        if recorded:
            mine, its_floor = recorded[0][figure.key], spread(r[figure.key] for r in recorded)
            row += f" {_number(mine)} | {_number(its_floor, 2)} | {verdict(figure, mine, its_floor)} |"
        lines.append(row)
    lines += ["", "Beside them (true state):", "", "| figure | ours | noise floor |", "|---|---|---|"]
    for key, (label, unit) in OTHER_FIGURES.items():
        floor = spread(t[key] for t in truth)
        lines.append(f"| {_cell(label)} [{unit}] | {_number(truth[0][key])} | {_number(floor, 2)} |")
    if recorded:
        errors = [estimation_errors(log) for log in logs]
        lines += ["", "The estimate against the truth (what the controller was fed), RMS of x_hat - x:", "",
                  "| component | RMS | noise floor |", "|---|---|---|"]
        units = ESTIMATED | {"position_peak": "m"}
        for key, unit in units.items():
            label = "peak position error" if key == "position_peak" else key
            lines.append(f"| {label} [{unit}] | {_number(errors[0][key])} | "
                         f"{_number(spread(e[key] for e in errors), 2)} |")
    return lines + [""]


def _adaptation_section(settings: ExperimentSettings, runs: list[AdaptationRun]) -> list[str]:
    main = [run for run in runs if not run.twin]
    twins = [run for run in runs if run.twin]
    figures = {run.remedy: adaptation_figures(run.log) for run in main}
    floor = {}
    if twins:
        twin = adaptation_figures(twins[0].log)
        floor = {key: abs(twin[key] - figures[twins[0].remedy][key]) for key in twin}
    duration = main[0].log.time[-1] if main[0].log.time.size else 0.0
    lines = ["## r_hat under sensor noise", "",
             f"r_hat_dot = |sigma| / gamma (27)/(31) as printed never decreases. One run of "
             f"{settings.adaptation_duration:g} s per remedy of control.toml [adaptation] "
             f"(dead_zone = {settings.control.dead_zone:g}, leakage = {settings.control.leakage:g} 1/s), estimator "
             f"set `{settings.adaptation_estimator}`, the same noise seed ({main[0].seed}) for every remedy; the "
             f"noise floor is the difference of the `{twins[0].remedy if twins else '-'}` run from its twin with "
             f"another seed ({twins[0].seed if twins else '-'}). The growth rate is the slope of r_hat over the "
             f"second half of the run. Logged up to {duration:.4g} s.", "",
             "| remedy | " + " | ".join(f"{name} final | {name} rate [1/s]" for name, _ in R_HATS)
             + " | RMS e_x [m] | RMS e_y [m] | within 0.1 m [%] | wall [s] |",
             "|---|" + "---|---|" * len(R_HATS) + "---|---|---|---|"]
    for run in main:
        f = figures[run.remedy]
        cells = [f"{_number(f[f'{name}_final'])} | {_number(f[f'{name}_rate'], 3)}" for name, _ in R_HATS]
        failed = f" (failed: {run.log.failure} at {run.log.failed_at:.4g} s)" if run.log.failed else ""
        lines.append(f"| {_cell(run.remedy + failed)} | " + " | ".join(cells)
                     + f" | {_number(f['rms_e_x'])} | {_number(f['rms_e_y'])} | {_number(f['within_pct'])} | "
                       f"{run.seconds:.1f} |")
    if floor:
        cells = [f"{_number(floor[f'{name}_final'], 2)} | {_number(floor[f'{name}_rate'], 2)}" for name, _ in R_HATS]
        lines.append("| noise floor | " + " | ".join(cells) + f" | {_number(floor['rms_e_x'], 2)} | "
                     f"{_number(floor['rms_e_y'], 2)} | {_number(floor['within_pct'], 2)} | |")
    lines += ["", "![r_hat](r_hat.png)", ""]
    return lines


def _mcu_section(sets: dict[str, SetRuns], on_mcu: dict[str, Replica]) -> list[str]:
    """Each set's first replica on the emulated MCU beside the same run on the host."""
    lines = ["## On the emulated MCU (processor in the loop)", "",
             "Each set's first replica again with the controller and the estimators running on the emulated "
             "Cortex-M4F in float32 (`twip.simulation.mcu.pil`, the firmware's generated laws and estimators), the "
             "sensors and the plant on the host, the same noise seed. The floor is the host's spread over the "
             "set's replicas: a difference within it is no measurable difference.", "",
             "| set | " + " | ".join(_cell(f"{f.label} [{f.unit}] host / MCU") for f in PAPER_FIGURES)
             + " | max \\|x - x_MCU\\| [m] | wall on the MCU [s] |",
             "|---|" + "---|" * (len(PAPER_FIGURES) + 2)]
    for name, replica in on_mcu.items():
        host = sets[name].replicas[0]
        ours, theirs = tracking_figures(host.log), tracking_figures(replica.log)
        floors = [spread(tracking_figures(r.log)[f.key] for r in sets[name].replicas) for f in PAPER_FIGURES]
        cells = []
        for figure, floor in zip(PAPER_FIGURES, floors):
            a, b = ours[figure.key], theirs[figure.key]
            same = (a is not None and b is not None and floor is not None and abs(a - b) <= floor)
            cells.append(f"{_number(a)} / {_number(b)}" + (" (=)" if same else ""))
        n = min(len(host.log.time), len(replica.log.time))
        gap = float(abs(host.log.state[:n, :2] - replica.log.state[:n, :2]).max()) if n else float("nan")
        failed = f" (failed: {replica.log.failure} at {replica.log.failed_at:.3g} s)" if replica.log.failed else ""
        lines.append(f"| {_cell(name + failed)} | " + " | ".join(cells) + f" | {gap:.3g} | {replica.seconds:.1f} |")
    return lines + ["", "(=): within the noise floor.", ""]


def _uwb_section(uwb: dict[bool, dict[str, dict[str, float]]], n: int) -> list[str]:
    """The UWB methods' position errors on the same ranges (`twip.simulation.sensing.observers`'s
    `uwb_error_statistics`)."""
    names = {"printed": "(42) as printed", "closed_form": "closed form, heights compensated",
             "gauss_newton": "Gauss-Newton, four ranges"}
    lines = ["## UWB position: the three methods on the same ranges", "",
             f"{n} tag positions uniform over the anchors' rectangle (1 m in from its sides), upright, one set of four "
             "ranges each, every method fed the same ranges "
             "(`twip.simulation.sensing.observers.uwb_error_statistics`); "
             "errors of the axle position [m]. (42) as printed ignores the heights: its bias is the one paper-diff "
             "derives. Gauss-Newton starts 0.1 m off the truth (a previous fix).", "",
             "| method | outliers and dropouts | RMS | max | bias x | bias y | std x | std y |",
             "|---|---|---|---|---|---|---|---|"]
    for outliers, table in uwb.items():
        for method, row in table.items():
            lines.append(f"| {names.get(method, method)} | {'with' if outliers else 'without'} | "
                         + " | ".join(_number(row[key], 3) for key in ("rms", "max", "bias_x", "bias_y", "std_x",
                                                                      "std_y")) + " |")
    return lines + [""]


def experiment_report(settings: ExperimentSettings, sets: dict[str, SetRuns], adaptation: list[AdaptationRun],
                      backend: str, on_mcu: dict[str, Replica] | None = None,
                      uwb: dict[bool, dict[str, dict[str, float]]] | None = None, uwb_samples: int = 0) -> str:
    """The report's Markdown.

    Parameters
    ----------
    settings : ExperimentSettings
    sets : dict of str to SetRuns
        Estimator set -> its runs.
    adaptation : list of AdaptationRun
        The r_hat runs.
    backend : str
        The backend's name, for the record.
    on_mcu : dict of str to Replica, optional
        Set -> its first replica with controller and estimators on the emulated MCU.
    uwb : dict, optional
        Without (False) and with (True) outliers: `uwb_error_statistics` of `uwb_samples` positions.
    uwb_samples : int
        The number of tag positions behind `uwb`.
    """
    s = settings
    overrides = ", ".join(f"{key} = {value:.4g}" for section in s.gain_overrides.values()
                          for key, value in section.items())
    shape = s.trajectory.shape
    lines = ["# Section 6 in simulation: the indoor experiment (Fig. 15)", "",
             f"Settings: {s.path.name} (vehicle {s.params.path.name}, gains {s.control.path.name}, scenarios "
             f"{s.scenarios.path.name}); model `{s.model}`, {s.combination} (`{s.controller}`), backend `{backend}`, "
             f"controller at {s.control.rate_hz:g} Hz, RK4 with {s.scenarios.substeps} step(s) per period.",
             f"The section 6 gains over control.toml's: {overrides}.",
             f"Circle of radius {shape['radius']:g} m at v_r = {shape['v_r']:g} m/s (omega_r = {s.omega_r:g} rad/s), "
             f"{s.trajectory.duration:g} s, from [x, y, delta] = {list(s.trajectory.start)} with "
             f"v(0) = {s.initial_v:g} m/s, omega(0) = {s.initial_omega:g} rad/s, theta(0) = {s.initial_theta:g} rad "
             "(the paper gives no start). "
             "Torque limit "
             + (f"{s.control.torque_limit:g} N m per wheel, anti-windup `{s.control.anti_windup}`"
                if s.actuator_limits and s.control.torque_limit > 0 else "none")
             + f"; r_hat remedy `{s.control.adaptation}`; 2-RASMC form `{s.control.rasmc_form}`.", "",
             "Error frame: the world frame, e_x = x_r - x and e_y = y_r - y, which Fig. 15g,h plot (section 6 "
             "speaks of the x- and y-direction, and UWB (42) gives the world position); the body-frame x_e, y_e of "
             "(33) are given beside them. The paper's errors are of the position the vehicle *recorded* (UWB: "
             "'a cm-level measure error ... the position tracking errors cannot converge to zero'), so the "
             "column *recorded (estimate)* (the estimate against the reference) is the paper's kind of number, "
             "and *ours* (the true state) is what the vehicle did.",
             "Tilt settling time: the first time after which theta stays, for 1 s, within a band about its final "
             "value: the larger of 2 % of |theta(0) - theta_f| and 3 standard deviations of the tilt over the "
             "second half of the run (the paper's 3.5 s is read off a noisy trace); Table 7's KPI (the 2 % band "
             "alone) beside it. max |theta| is over the whole run, the start transient included; 'max |theta| after "
             "settling' is the tilt once settled.",
             "Verdicts: 'about' figures: no measurable difference when |ours - paper| is within the noise floor; "
             "'more than'/'within' figures: holds or does not hold beyond the floor.", ""]
    ran = sets
    if ran:
        lines += ["## Summary", "",
                  "The paper's figures and each set's (true state; value +- the noise floor, the spread over the "
                  "set's runs):", "",
                  "| set | " + " | ".join(_cell(f"{figure.label} [{figure.unit}]") for figure in PAPER_FIGURES) + " |",
                  "|---|" + "---|" * len(PAPER_FIGURES),
                  "| paper | " + " | ".join(_claim(figure) for figure in PAPER_FIGURES) + " |"]
        for name, runs in ran.items():
            truth = [tracking_figures(replica.log) for replica in runs.replicas]
            cells = [_with_floor(truth[0][f.key], spread(t[f.key] for t in truth)) for f in PAPER_FIGURES]
            failed = sum(replica.log.failed for replica in runs.replicas)
            label = name + (f" ({failed} of {len(runs.replicas)} runs failed)" if failed else "")
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines += ["", "A failed run's figures cover it up to its failure (its section says which and when).", ""]
    for name, runs in sets.items():
        lines += _set_section(runs) + [f"![Fig. 15, {name}](fig15_{name}.png)", ""]
    if uwb:
        lines += _uwb_section(uwb, uwb_samples)
    if on_mcu:
        lines += _mcu_section(sets, on_mcu)
    lines += _adaptation_section(settings, adaptation)
    return "\n".join(lines)
