"""``report.md`` of the experiment: per estimator set, our figures beside section 6's, like with like.

Section 6's position errors are what its vehicle *recorded* through UWB against the reference: so the
figure compared with the paper's is the UWB-recorded one (the raw fixes of each run's sensors against
the reference at their times, `metrics.recorded_figures`), with the estimate the controller saw and the
true error (what the vehicle did) beside it, never the true error alone.

A verdict is a measurement: each difference from the paper's figure stands beside the noise floor
measured in the same experiment, the spread (max - min) of that figure over the set's replicas (other
noise seeds; for the true state, other RK4 step counts), and a practical margin (`MARGINS`). The paper's
figures come from one run on a real vehicle and carry an uncertainty of their own that the paper does
not give ("about").
"""

from __future__ import annotations

import math

import numpy as np

from ..params.experiment import ExperimentSettings
from ..params.names import State
from ..simulation.scenarios.trajectories import reference as trajectory_reference
from .adaptation import R_HATS, adaptation_figures
from .estimator_sets import TRUE_STATE
from .experiment_runs import (
    LATENCY_DURATION,
    PIL_DURATION,
    SENSITIVITY,
    SENSITIVITY_DURATION,
    AdaptationRun,
    Replica,
    SetRuns,
)
from .metrics import (
    ESTIMATED,
    OTHER_FIGURES,
    PAPER_FIGURES,
    PaperFigure,
    estimation_errors,
    recorded_figures,
    torque_chatter,
    tracking_figures,
)

#: Practical margins of the figures, by unit: a difference within one is no practical difference.
MARGINS = {"m": 0.01, "%": 5.0, "deg": 0.5, "s": 0.5}


def spread(values) -> float | None:
    """max - min of `values`; None when any is None (a settling time not reached)."""
    values = list(values)
    if any(v is None for v in values):
        return None
    return float(max(values) - min(values))


def verdict(figure: PaperFigure, ours: float | None, floor: float | None, margin: float = 0.0) -> str:
    """Our value against the paper's, by the paper's claim, with the noise floor `floor` and the
    practical margin `margin`.

    "about": *no measurable difference* when |ours - paper| <= floor, *no practical difference* when
    within the margin, else *larger*/*smaller* by the difference;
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
        if abs(ours - paper) <= margin:
            return "no practical difference"
        return f"{'larger' if ours > paper else 'smaller'} by {abs(ours - paper):.3g} {figure.unit}"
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


#: The sources of a set's figures: key -> what it is.
SOURCES = {"uwb": "UWB-recorded (the raw fixes against the reference: the paper's kind of number)",
           "estimate": "estimate (what the controller saw) against the reference",
           "true": "true state (what the vehicle did) against the reference"}
SOURCE_LABELS = {"uwb": "UWB-recorded", "estimate": "estimate", "true": "true"}
#: The position figures: only the UWB-recorded ones compare with the paper's.
POSITION_KEYS = ("max_e_x", "max_e_y", "rms_e_x", "rms_e_y", "within_pct")


def source_figures(runs: SetRuns, reference) -> dict[str, list[dict]]:
    """Per source of `SOURCES` present in the set: the figures of each replica."""
    logs = [replica.log for replica in runs.replicas]
    out = {}
    if all(len(replica.fixes) for replica in runs.replicas):
        out["uwb"] = [recorded_figures(replica.fixes, reference) for replica in runs.replicas]
    if runs.estimator != TRUE_STATE and all(log.estimate is not None for log in logs):
        out["estimate"] = [tracking_figures(log, "estimate") for log in logs]
    out["true"] = [tracking_figures(log) for log in logs]
    return out


def _set_section(runs: SetRuns, reference) -> list[str]:
    logs = [replica.log for replica in runs.replicas]
    truth = [tracking_figures(log) for log in logs]
    how = ("RK4 steps per period " + ", ".join(str(r.substeps) for r in runs.replicas)) if runs.estimator == "true" \
        else "noise seeds " + ", ".join(str(r.seed) for r in runs.replicas)
    lines = [f"## Estimator set `{runs.estimator}`", "",
             f"{len(logs)} runs ({how}); the figures are the first run's, the floor the spread over all "
             f"{len(logs)}. Wall time per run: " + ", ".join(f"{r.seconds:.1f} s" for r in runs.replicas) + "."]
    failed = [replica for replica in runs.replicas if replica.log.failed]
    if failed:
        lines.append("Failed: " + "; ".join(f"seed {r.seed}: {r.log.failure} at {r.log.failed_at:.3g} s"
                                            for r in failed) + " (the figures cover the run up to the failure: "
                     "not comparable with the paper's).")
    sources = source_figures(runs, reference)
    margins = ", ".join(f"{v:g} {k}" for k, v in MARGINS.items())
    lines += ["", "World frame, against the reference; each source's first run, its floor (the spread over the runs) "
              f"and the verdict against the paper's figure (margins: {margins}):", "",
              "| figure | paper | " + " | ".join(f"{SOURCE_LABELS[key]}: ours, floor, verdict" for key in sources)
              + " |",
              "|---|---|" + "---|" * len(sources)]
    for figure in PAPER_FIGURES:
        cells = []
        for source, figures in sources.items():
            if figure.key not in figures[0]:
                cells.append("-")
                continue
            ours, floor = figures[0][figure.key], spread(f[figure.key] for f in figures)
            if failed:
                judged = "fell: not comparable"
            elif source != "uwb" and figure.key in POSITION_KEYS:
                judged = "not like with like (the paper's is UWB-recorded)"
            else:
                judged = verdict(figure, ours, floor, MARGINS.get(figure.unit, 0.0))
            cells.append(f"{_number(ours)}, {_number(floor, 2)}, {judged}")
        lines.append(f"| {_cell(figure.label)} [{figure.unit}] | {_claim(figure)} | " + " | ".join(cells) + " |")
    lines += ["", "Sources: " + "; ".join(f"*{SOURCE_LABELS[key]}*: {SOURCES[key]}" for key in sources) + ".",
              "", "Beside them (true state):", "", "| figure | ours | noise floor |", "|---|---|---|"]
    for key, (label, unit) in OTHER_FIGURES.items():
        floor = spread(t[key] for t in truth)
        lines.append(f"| {_cell(label)} [{unit}] | {_number(truth[0][key])} | {_number(floor, 2)} |")
    if "estimate" in sources:
        errors = [estimation_errors(log) for log in logs]
        lines += ["", "The estimate against the truth (what the controller was fed), RMS of x_hat - x:", "",
                  "| component | RMS | noise floor |", "|---|---|---|"]
        units = ESTIMATED | {"position_peak": "m"}
        for key, unit in units.items():
            label = "peak position error" if key == "position_peak" else key
            lines.append(f"| {label} [{unit}] | {_number(errors[0][key])} | "
                         f"{_number(spread(e[key] for e in errors), 2)} |")
    return lines + [""]


def _range(values) -> str:
    values = [v for v in values if v is not None]
    if not values:
        return "n/a"
    low, high = min(values), max(values)
    return _number(low) if _number(low) == _number(high) else f"{_number(low)}-{_number(high)}"


def _like_with_like(sets: dict[str, SetRuns], reference) -> list[str]:
    """The summary: the paper's position figures beside each set's UWB-recorded, estimated and true ones."""
    keys = ("rms_e_x", "rms_e_y", "within_pct", "max_e_x", "max_e_y")
    figures = {f.key: f for f in PAPER_FIGURES}
    lines = ["## Like with like: the paper's recorded errors beside ours", "",
             "Section 6's figures are what its vehicle recorded through UWB against the reference. Ours from the "
             "same kind of record: the raw 10 Hz fixes of each run's sensors (the closed form of eq. (42)'s "
             "layout) against the reference at their times (*UWB-recorded*); beside it the estimate the controller "
             "was fed and the true error, what the vehicle did. Each cell is the range over the set's runs; a set "
             "whose runs fell is not comparable (its cells cover the runs up to the fall).", "",
             "| set | source | " + " | ".join(_cell(f"{figures[k].label} [{figures[k].unit}]") for k in keys) + " |",
             "|---|---|" + "---|" * len(keys),
             "| paper (section 6) | UWB-recorded | " + " | ".join(_claim(figures[k]) for k in keys) + " |"]
    for name, runs in sets.items():
        failed = sum(replica.log.failed for replica in runs.replicas)
        label = name + (f" ({failed} of {len(runs.replicas)} runs fell: not comparable)" if failed else "")
        for source, values in source_figures(runs, reference).items():
            cells = " | ".join(_range(v[k] for v in values) for k in keys)
            lines.append(f"| {label} | {SOURCE_LABELS[source]} | {cells} |")
    lines += ["", "The UWB-recorded error is the measurement noise of the fixes plus the tracking error; the true "
              "error is what a user of the vehicle would see. A smaller true error than the paper's recorded "
              "one says nothing of the paper's vehicle: only the UWB-recorded column compares with it.", ""]
    return lines


#: The `SENSITIVITY` rows `fall_depends_on` reads: the paper's rate without noise, and a faster rate.
NOISE_FREE, NOISE_FREE_FAST = "no range noise, NLOS or dropouts", "no range noise, NLOS or dropouts, fixes at 100 Hz"


def fall_depends_on(fell: dict[str, list[bool]], lag: float) -> str:
    """What the ``paper`` set's fall depends on, from whether each run fell (label -> one flag per seed:
    ``"paper"`` as configured and the `SENSITIVITY` labels) and `lag`, how far the vehicle moves between
    two fixes at the paper's rate [m]: the hold when noise-free fixes fall at the paper's rate on every
    seed and on none at the faster one; the noise when noise-free fixes stay up on every seed at the
    paper's rate; otherwise neither alone."""
    slow, fast = fell.get(NOISE_FREE), fell.get(NOISE_FREE_FAST)
    if not slow:
        return "Without the noise-free runs the report cannot say what the fall depends on."
    if all(slow) and fast and not any(fast):
        return ("The fall does not need the fixes' noise: noise-free fixes at the paper's rate fall on every "
                "seed, at 100 Hz on none. It comes from holding each fix until the next (the position the outer loop "
                f"sees lags the vehicle by up to {lag * 100:.2g} cm, a sawtooth that lambda_3 = 20 turns into heading "
                "rate); a position dead-reckoned between fixes removes it.")
    if not any(slow):
        return ("The fall depends on the fixes' noise: noise-free fixes at the paper's rate stay up on every seed.")
    return ("Neither the fixes' noise nor their hold alone decides the fall: noise-free fixes at the paper's rate fall "
            f"on {sum(slow)} of {len(slow)} seeds.")


#: The `SENSITIVITY` row of the smoothed set without any UWB error (`smoothed_fall_depends_on`).
SMOOTHED_CLEAN = "smoothed, no range noise, NLOS or dropouts"
#: The estimate's errors before a fall leave out its last 0.2 s: there the tilt passes 40 deg within a few
#: periods, and the estimate's error is the fall's, not what led to it.
BEFORE_FALL = 0.2


def errors_before_fall(log) -> tuple[float, float]:
    """(peak |theta_hat - theta| [deg], peak position estimate error [m]) of a run with an estimate, up to
    `BEFORE_FALL` before its fall (the whole run when it stayed up); NaN without an estimate or rows."""
    if log.estimate is None:
        return math.nan, math.nan
    rows = log.time <= (log.failed_at - BEFORE_FALL if log.failed else math.inf)
    if not rows.any():
        return math.nan, math.nan
    error = log.estimate[rows] - log.state[rows]
    return (float(np.degrees(np.abs(error[:, State.theta]).max())),
            float(np.hypot(error[:, State.x], error[:, State.y]).max()))


def smoothed_fall_depends_on(fell: dict[str, list[bool]]) -> str:
    """What ``paper_smoothed``'s fall depends on, from whether each run fell (``"paper_smoothed"`` as
    configured and the `SENSITIVITY` labels): "" when it stays up on every seed."""
    configured, clean = fell.get("paper_smoothed"), fell.get(SMOOTHED_CLEAN)
    if not configured or not any(configured):
        return ""
    text = f"`paper_smoothed` falls on {sum(configured)} of {len(configured)} seeds"
    if clean and not any(clean):
        return text + (": without any UWB error it stays up on every seed, so its fall comes from the fixes' errors "
                       "that pass the blend; the tilt-estimate column gives how far the tilt estimate was off before "
                       "each fall.")
    return text + ", and not only through the fixes' errors: it falls without any UWB error too."


def _sensitivity_section(settings: ExperimentSettings, sets: dict[str, SetRuns], sensitivity: dict,
                         reference) -> list[str]:
    """What the `paper` and `paper_smoothed` sets' falls depend on: each beside its `SENSITIVITY` runs."""
    if not sensitivity:
        return []
    rate, noise = settings.sensors.uwb.rate_hz, settings.sensors.uwb.range_noise
    lines = ["## The paper's set: what its fall depends on", "",
             f"The `paper` set feeds the outer loop each raw fix (range noise {noise * 100:g} cm, NLOS outliers and "
             f"dropouts as configured), held until the next at {rate:g} Hz; lambda_3 = 20 of (37) "
             "turns the position error into heading rate. Beside it the same set without NLOS or dropouts with less "
             "noise, none, and none at 100 Hz; `paper_smoothed`, the same sensors with each fix blended into the "
             "encoders' dead reckoning at a 0.05 Hz crossover (the smoothing its authors or their tag most likely "
             "did: the paper says 'cm-level' and runs no Kalman filter), as configured, without NLOS or dropouts "
             f"and without any UWB error (each seed, {min(SENSITIVITY_DURATION, settings.trajectory.duration):g} s "
             "at most: a fall after that does not show). The estimate's errors are "
             f"peaks up to {BEFORE_FALL:g} s before a fall.", "",
             "| set | seeds | outcome per seed | UWB-recorded RMS e_x, e_y [m] | true RMS e_x, e_y [m] | "
             "peak tilt estimate error [deg] | peak position estimate error [m] |",
             "|---|---|---|---|---|---|---|"]

    def row(label, replicas):
        outcomes = ", ".join("stays up" if not r.log.failed else f"falls at {r.log.failed_at:.3g} s" for r in replicas)
        recorded = [recorded_figures(r.fixes, reference) for r in replicas if len(r.fixes)]
        truth = [tracking_figures(r.log) for r in replicas]
        rec = (f"{_range(f['rms_e_x'] for f in recorded)}, {_range(f['rms_e_y'] for f in recorded)}" if recorded
               else "n/a")
        errors = [errors_before_fall(r.log) for r in replicas]
        return (f"| {label} | {len(replicas)} | {outcomes} | {rec} | {_range(f['rms_e_x'] for f in truth)}, "
                f"{_range(f['rms_e_y'] for f in truth)} | {_range(e[0] for e in errors)} | "
                f"{_range(e[1] for e in errors)} |")

    fell = {label: [r.log.failed for r in replicas] for label, replicas in sensitivity.items()}
    for name in ("paper", "paper_smoothed"):
        if name in sets:
            lines.append(row(f"{name} (as configured)", sets[name].replicas))
            fell[name] = [r.log.failed for r in sets[name].replicas]
        for label, replicas in sensitivity.items():
            if SENSITIVITY.get(label, ("paper",))[0] == name:
                lines.append(row(f"{name}, {label.removeprefix('smoothed, ')}", replicas))
    smoothed = smoothed_fall_depends_on(fell)
    lines += ["", fall_depends_on(fell, settings.trajectory.shape["v_r"] / rate) + (" " + smoothed if smoothed else ""),
              ""]
    return lines


def _latency_section(latency: dict) -> list[str]:
    """Each combination of the latency study at each computation delay, on the true state."""
    if not latency:
        return []
    lines = ["## Latency: the torques late by whole control periods", "",
             f"On the true state (no sensor noise), {LATENCY_DURATION:g} s at most, logged every period: the "
             "controller is fed the state of that many periods ago (a computation that applies its torques at "
             "the next tick, or later). Torque chatter: the RMS of the wheel torques less their 20 ms moving "
             "average over the run's second half. The UWB and IMU latencies of `[latency]` apply to the "
             "estimator sets above (0 in the shipped file).", "",
             "| combination | delay [periods] | outcome | torque chatter RMS [N m] | at a limit | "
             "max \\|theta\\| [deg] |",
             "|---|---|---|---|---|---|"]
    for (combination, delay), replica in latency.items():
        log = replica.log
        outcome = "stays up" if not log.failed else f"{log.failure} at {log.failed_at:.3g} s"
        theta = float(np.degrees(np.abs(log.column("theta")).max())) if len(log.time) else float("nan")
        lines.append(f"| {combination} | {delay} | {outcome} | {torque_chatter(log):.3g} | "
                     f"{100 * log.saturation.fraction:.3g} % | {theta:.3g} |")
    return lines + [""]


def _adaptation_section(settings: ExperimentSettings, runs: list[AdaptationRun]) -> list[str]:
    quiet = [run for run in runs if run.estimator == TRUE_STATE and run.estimator != settings.adaptation_estimator]
    runs = [run for run in runs if run not in quiet]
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
    if quiet:
        lines += ["", "Each remedy once more on the true state (no sensor noise at all, "
                  f"{settings.adaptation_duration:.4g} s, in one C call). " + _noiseless_growth(quiet)
                  + " Torque chatter (`metrics.torque_chatter`) on the "
                  f"log's period of {1e3 * (quiet[0].log.time[1] - quiet[0].log.time[0]):.3g} ms.", "",
                  "| remedy, true state | " + " | ".join(f"{name} at 10 s | {name} final | {name} rate [1/s]"
                                                         for name, _ in R_HATS)
                  + " | torque chatter, first 10 s [N m] | torque chatter, last half [N m] |",
                  "|---|" + "---|---|---|" * len(R_HATS) + "---|---|"]
        for run in quiet:
            f = adaptation_figures(run.log)
            log = run.log
            early = log.time <= 10.0
            at_10 = {name: float(log.column(name)[early][-1]) if early.any() else float("nan") for name, _ in R_HATS}
            cells = [f"{_number(at_10[name])} | {_number(f[f'{name}_final'])} | {_number(f[f'{name}_rate'], 3)}"
                     for name, _ in R_HATS]
            first = _first_seconds(log, 10.0)
            failed = f" (failed: {log.failure} at {log.failed_at:.4g} s)" if log.failed else ""
            lines.append(f"| {_cell(run.remedy + failed)} | " + " | ".join(cells)
                         + f" | {torque_chatter(first):.3g} | {torque_chatter(log):.3g} |")
    lines += ["", "![r_hat](r_hat.png)", ""]
    return lines


def _noiseless_growth(quiet: list[AdaptationRun]) -> str:
    """Whether r_hat of (27) as printed (remedy ``none``) grew on the true state, and by how much."""
    printed = [run for run in quiet if run.remedy == "none"]
    if not printed or len(printed[0].log.time) < 2:
        return ""
    log, parts, grew = printed[0].log, [], True
    half = len(log.time) // 2
    for name, _ in R_HATS:
        column = log.column(name)
        parts.append(f"{name} {_number(column[half])} at {log.time[half]:.4g} s, {_number(column[-1])} at the end")
        grew &= bool(column[-1] > column[half])
    if grew:
        return ("As printed r_hat grows with no noise at all (" + "; ".join(parts)
                + "): the discrete loop keeps |sigma| off zero.")
    return "As printed r_hat does not grow on every loop with no noise (" + "; ".join(parts) + ")."


def _first_seconds(log, seconds: float):
    """The log's rows up to `seconds` (a RunLog of its own)."""
    import dataclasses

    rows = log.time <= seconds
    return dataclasses.replace(log, time=log.time[rows], state=log.state[rows], reference=log.reference[rows],
                               torques=log.torques[rows], diagnostics=log.diagnostics[rows],
                               controller_state=log.controller_state[rows],
                               estimate=None if log.estimate is None else log.estimate[rows])


def _mcu_section(sets: dict[str, SetRuns], on_mcu: dict[str, Replica], seconds: float) -> list[str]:
    """Each set's first replica on the emulated MCU beside the same run on the host, over the first
    `seconds`."""
    lines = ["## On the emulated MCU (processor in the loop)", "",
             f"Each set's first replica again for its first {seconds:g} s with the controller and the estimators "
             "running on the emulated Cortex-M4F in float32 (`twip.simulation.mcu.pil`: the vehicle's loop "
             "`twip_loop_step` for the sets with sensors, the firmware's law for the true state), the "
             "sensors and the plant on the host, the same noise seed, beside the host's first "
             f"{seconds:g} s. The floor is the host's spread over the "
             "set's replicas: a difference within it is no measurable difference.", "",
             "| set | " + " | ".join(_cell(f"{f.label} [{f.unit}] host / MCU") for f in PAPER_FIGURES)
             + " | max \\|x - x_MCU\\| [m] | wall on the MCU [s] |",
             "|---|" + "---|" * (len(PAPER_FIGURES) + 2)]
    for name, replica in on_mcu.items():
        host = sets[name].replicas[0]
        first = [_first_seconds(r.log, seconds - 1e-9) for r in sets[name].replicas]
        ours, theirs = tracking_figures(first[0]), tracking_figures(replica.log)
        floors = [spread(tracking_figures(log)[f.key] for log in first) for f in PAPER_FIGURES]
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
                      uwb: dict[bool, dict[str, dict[str, float]]] | None = None, uwb_samples: int = 0,
                      sensitivity: dict | None = None, latency: dict | None = None) -> str:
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
    sensitivity : dict, optional
        `experiment_runs.SENSITIVITY` label -> the ``paper`` set's replicas under it.
    latency : dict, optional
        (combination, delay [periods]) -> its run of the latency study.
    """
    s = settings
    reference = trajectory_reference(s.trajectory)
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
             "'a cm-level measure error ... the position tracking errors cannot converge to zero'), so what "
             "compares with them is the *UWB-recorded* error (the raw fixes against the reference); the "
             "*estimate* (what the controller saw) and the *true* error (what the vehicle did) stand beside it. "
             f"Latency: UWB {s.latency_uwb:g} s, IMU {s.latency_imu:g} s, computation {s.latency_computation} "
             "period(s) (`[latency]`).",
             "Tilt settling time: the first time after which theta stays, for 1 s, within a band about its final "
             "value: the larger of 2 % of |theta(0) - theta_f| and 3 standard deviations of the tilt over the "
             "second half of the run (the paper's 3.5 s is read off a noisy trace); Table 7's KPI (the 2 % band "
             "alone) beside it. max |theta| is over the whole run, the start transient included; 'max |theta| after "
             "settling' is the tilt once settled.",
             "Verdicts: 'about' figures: no measurable difference when |ours - paper| is within the noise floor, "
             "no practical difference within the margin (" + ", ".join(f"{v:g} {k}" for k, v in MARGINS.items())
             + "); 'more than'/'within' figures: holds or does not hold beyond the floor.", ""]
    if sets:
        lines += _like_with_like(sets, reference)
        lines += ["## Summary: every figure, the true state", "",
                  "The paper's figures and each set's true-state ones (value +- the noise floor, the spread over the "
                  "set's runs); the position figures compare with the paper's only in the table above:", "",
                  "| set | " + " | ".join(_cell(f"{figure.label} [{figure.unit}]") for figure in PAPER_FIGURES) + " |",
                  "|---|" + "---|" * len(PAPER_FIGURES),
                  "| paper | " + " | ".join(_claim(figure) for figure in PAPER_FIGURES) + " |"]
        for name, runs in sets.items():
            truth = [tracking_figures(replica.log) for replica in runs.replicas]
            cells = [_with_floor(truth[0][f.key], spread(t[f.key] for t in truth)) for f in PAPER_FIGURES]
            failed = sum(replica.log.failed for replica in runs.replicas)
            label = name + (f" ({failed} of {len(runs.replicas)} runs fell: not comparable)" if failed else "")
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines += ["", "A failed run's figures cover it up to its failure (its section says which and when).", ""]
    lines += _sensitivity_section(s, sets, sensitivity or {}, reference)
    for name, runs in sets.items():
        lines += _set_section(runs, reference) + [f"![Fig. 15, {name}](fig15_{name}.png)", ""]
    lines += _latency_section(latency or {})
    if uwb:
        lines += _uwb_section(uwb, uwb_samples)
    if on_mcu:
        lines += _mcu_section(sets, on_mcu, min(PIL_DURATION, settings.trajectory.duration))
    lines += _adaptation_section(settings, adaptation)
    return "\n".join(lines)
