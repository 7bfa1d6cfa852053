"""The study's report: Table 7 from our runs beside the paper's, the verdicts, the probes of the PID,
the sample rate and the robustness, what the conclusions depend on, the KPIs and each run's limits.

Nothing here is tuned or asserted: every number is read from the batch's results, and every
verdict is the rule's of `study.verdicts`. The text depends only on the results and the settings
(not on the number of workers), except `batch_line`, which gives the wall time.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..simulation.loop.backends import generated_module
from .alternatives import NO_LIMIT
from .motor_sizing import POLOLU_37D_RATIOS, demand, envelope, required_motor
from .paper_runs import COMBINATIONS, TRAJECTORIES
from .probe_runs import (
    NO_KD,
    PID_PROCEDURE,
    RATE_VARIANTS,
    SAMPLE_RATES,
    former_pid_key,
    pid_candidates,
    pid_key,
    pid_variants,
    rate_key,
    tuned_pid,
)
from .verdicts import FELL, MARGINS, STATUSES

PAPER_TABLE_7 = Path(__file__).with_name("table7_paper.csv")
TABLE_7_COLUMNS = ("trajectory", "combination", "signal", "kpi", "paper", "ours", "model")
#: Table 7's signals: its name -> the outcome's (body frame, (33), as the paper defines e_x, e_y).
TABLE_7_SIGNALS = {"theta": "theta", "e_x": "e_x", "e_y": "e_y", "e_delta": "e_delta"}


@dataclass(frozen=True)
class Context:
    """Everything the report reads."""

    params: object
    control: object
    scenarios: object
    backend: str
    models: tuple[str, ...]
    results: dict
    rules: list
    verdicts: dict        # model -> rule name -> Verdict
    robust: dict          # rule name -> Verdict (derived model)
    dependence: list      # (Alternative, rule name -> Verdict or None)
    combinations: tuple[str, ...] = COMBINATIONS
    final: dict = field(default_factory=dict)   # rule name -> Verdict as stated (undetermined where it flips)

    def result(self, model: str, key: str):
        """The result of run `key` of `model`, or None when it did not run."""
        return self.results.get(f"{model}/{key}")


def paper_table_7() -> dict[tuple[str, str, str, str], str]:
    """(trajectory, combination, signal, kpi) -> the paper's value as printed ('' where none)."""
    with open(PAPER_TABLE_7, newline="") as stream:
        rows = list(csv.DictReader(stream))
    return {(row["trajectory"], combination, row["signal"], row["kpi"]): row.get(combination, "")
            for row in rows for combination in COMBINATIONS}


def _text(value) -> str:
    if isinstance(value, str):
        return value
    if value is None:
        return "not_settled"
    return "" if math.isnan(value) else f"{value:.2f}"


def run_kpis(outcome) -> dict[tuple[str, str], float | None | str]:
    """Table 7's (signal, kpi) -> value of one run; a failed run's status (``fall at 0.155 s``) in every entry."""
    keys = [(s, k) for s in TABLE_7_SIGNALS for k in ("overshoot_pct", "settling_s")] + [("position", "cfi_pct")]
    if outcome.failed:
        return {key: outcome.status for key in keys}
    return {(signal, kpi): outcome.kpi(TABLE_7_SIGNALS.get(signal, signal), kpi) for signal, kpi in keys}


def table_7_rows(results, models) -> list[dict[str, str]]:
    """Rows of table7.csv for every model (batch keys ``<model>/<trajectory>/<combination>``)."""
    paper = paper_table_7()
    rows = []
    for model in models:
        for trajectory in TRAJECTORIES:
            for combination in COMBINATIONS:
                outcome = results[f"{model}/{trajectory}/{combination}"].outcome
                for (signal, kpi), value in run_kpis(outcome).items():
                    rows.append(dict(trajectory=trajectory, combination=combination, signal=signal, kpi=kpi,
                                     paper=paper[(trajectory, combination, signal, kpi)],
                                     ours=_text(value), model=model))
    return rows


def table_7_csv(rows) -> str:
    """table7.csv from the rows of `table_7_rows`."""
    stream = io.StringIO()
    writer = csv.DictWriter(stream, fieldnames=TABLE_7_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return stream.getvalue()


def table_7_markdown(rows) -> str:
    """Table 7 as markdown, one table per model, ours beside the paper's."""
    lines = []
    for model in dict.fromkeys(r["model"] for r in rows):
        lines += [f"### Table 7, model `{model}`: ours (paper)", "",
                  "| trajectory | signal | KPI | " + " | ".join(COMBINATIONS) + " |",
                  "|---|---|---|" + "---|" * len(COMBINATIONS)]
        cells = {(r["trajectory"], r["signal"], r["kpi"], r["combination"]): r for r in rows if r["model"] == model}
        for trajectory in TRAJECTORIES:
            for signal, kpi in dict.fromkeys((r["signal"], r["kpi"]) for r in rows):
                entries = []
                for combination in COMBINATIONS:
                    r = cells[(trajectory, signal, kpi, combination)]
                    entries.append(f"{r['ours'].replace('_', ' ')} ({r['paper'] or '–'})")
                lines.append(f"| {trajectory} | {signal} | {kpi} | " + " | ".join(entries) + " |")
        lines.append("")
    return "\n".join(lines)


def _csv_value(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def runs_csv(results) -> str:
    """One row per run: its key, then `Outcome.row`."""
    rows = [{"key": key, **result.outcome.row()} for key, result in results.items()]
    columns = list(dict.fromkeys(column for row in rows for column in row))
    stream = io.StringIO()
    writer = csv.writer(stream, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_csv_value(row.get(column)) for column in columns])
    return stream.getvalue()


def batch_line(runs: int, workers: int, seconds: float) -> str:
    """The header's one line that differs between batches of the same inputs."""
    return f"Runs: {runs} on {workers} worker process(es), wall time {seconds:.1f} s."


# --- header ----------------------------------------------------------------------------------

def _header(ctx: Context, batch: str) -> list[str]:
    params, control, scenarios = ctx.params, ctx.control, ctx.scenarios
    failure, limits = scenarios.failure, scenarios.limits
    n = control.gains["pid"]["n_filter"]
    paragraphs = [
        f"Generated by `twip paper`; do not edit. Models: {', '.join(ctx.models)} (each is plant and controllers' "
        f"model at once). Inputs: `{params.path.name}` (values sha256 {params.values_sha256[:12]}...), "
        f"`{control.path.name}`, `{scenarios.path.name}`.",
        batch,
        f"Controller at {control.rate_hz:g} Hz with zero-order hold; plant by RK4, {scenarios.substeps} step(s) per "
        f"period; torque limit {control.torque_limit or 'none'} N m per wheel, anti-windup {control.anti_windup}; "
        f"reference rates {control.reference_rates}; plant motors `{scenarios.motor}`; generated code run through "
        f"the `{ctx.backend}` backend.",
        f"Every 2-RASMC result (2S-D, 2S-B, Figs. 5-8) uses the `{control.rasmc_form}` form "
        f"(`controller.rasmc_form`); the PID uses the `{control.pid_form}` form"
        + (f" with N = {n:g} 1/s" if control.pid_form == "filtered" else "")
        + " (`controller.pid_form`, section 'The PID of Table 6 in four forms').",
        "A run fails, and stops, at the first of: a non-finite state; a fall (the bumper "
        f"{failure.bumper_offset:g} m ahead of the axle at {failure.bumper_height:g} m touches the floor); "
        f"|v| > {failure.speed_limit:g} m/s; a wheel torque held at its limit for more than "
        f"{failure.saturation_time:g} s. Tables give its kind and time ('fall at 0.155 s'). A run is flagged "
        f"(and goes on) when it needs a friction coefficient above {limits.friction_coefficient:g} or a wheel "
        f"speed above {limits.wheel_speed_limit:g} rad/s.",
        "KPI definitions (twip.simulation.evaluation.kpi): overshoot past the final value (median of the last 5 % "
        "of the run) "
        "in % of the initial deviation from it; settling time the last exit from a band of 2 % of that deviation, "
        "'not settled' if still leaving it in the last 5 %; CFI by (41) with samples every 0.05 s. Table 7 and the "
        "verdicts take e_x, e_y in the body frame of (33), as the paper defines them; the world-frame errors and "
        "the other KPIs are in 'KPIs in both frames'.",
        "Noise floor: every compared run has a twin, the same run with a change that should not matter (a mass "
        "step half a control period later, else the plant integrated in twice as many RK4 steps); a difference "
        "within the spread between runs and twins (and within a KPI's resolution: one logged sample, one "
        "control period) is 'no measurable difference'. A floor near 0 says the runs are reproducible to that "
        "level (numerics), not that a difference above it matters.",
        "Practical margins: beside the floor every comparison has a margin stated in physical units, "
        + ", ".join(f"{name} {margin.text()}" for name, margin in MARGINS.items())
        + "; a difference above the floor but within the margin is 'no practical difference'. 'Supported' needs "
        "an effect beyond both. Every verdict states its effect, floor and margin. Statuses: "
        + ", ".join(STATUSES) + f". A failed run is '{FELL}' in every comparison: two runs that both fell are "
        "'both fail', not ranked by their failure times. A verdict that flips under a gain the paper does not "
        "print (DMLF, SMC), a model option (actuator, model variant, PID form, rates, hexagon shape, control "
        "rate) or an unstated KPI definition is 'undetermined', and says under which.",
    ]
    return ["# The paper's study, reproduced", ""] + [line for paragraph in paragraphs for line in (paragraph, "")]


# --- verdicts --------------------------------------------------------------------------------

def _verdict_lines(verdict) -> list[str]:
    lines = [f"- **{verdict.status}**: {verdict.claim}. {verdict.evidence}."]
    lines += [f"  - {detail}" for detail in verdict.details]
    return lines


def _psi_notes(ctx: Context, model: str) -> list[str]:
    code = generated_module(model)
    _, g = code.fg(np.zeros(8), np.array(ctx.params.vector()))
    pid = ctx.control.gains["pid"]
    alpha = ctx.control.gains["sliding"]["alpha"]
    psi = alpha * g[1] + g[2]
    alone, both = ctx.result(model, "printed/2-RASMC v loop only"), ctx.result(model, "printed/2-RASMC")
    return [
        f"PID (Table 6) with the derivative as a backward difference of the error (`error_difference`): the "
        f"next period's e_omega and e_v change by g tau dt, so each period multiplies the torque by kd g: "
        f"kd_omega g1 = {pid['kd_omega'] * g[0]:.0f} and kd_v g2 = {pid['kd_v'] * g[1]:.0f} at upright "
        f"(model `{model}`).",
        f"2-RASMC as printed (tau = tau_nom + tau_com, no division by g) assumes a positive input gain (20). In "
        f"the v loop that gain is psi = alpha g2 + g3 = {alpha:g} x {g[1]:.1f} + ({g[2]:.1f}) = {psi:.0f} at "
        f"upright (model `{model}`): negative until alpha > {-g[2] / g[1]:.2f}, so the printed law pushes S away "
        f"from 0. With tau_omega held at 0 the v loop alone: {_described(alone)}; both loops: {_described(both)}. "
        f"g1 = {g[0]:.0f} > 0 only scales the omega loop.",
    ]


def _described(result) -> str:
    if result is None:
        return "not run"
    outcome = result.outcome
    if outcome.failed:
        return f"{outcome.status} ({outcome.failure})"
    return f"holds (peak |theta| {outcome.kpi('theta', 'peak_abs'):.3g} rad)"


def _verdict_sections(ctx: Context) -> list[str]:
    lines = ["## Which of the paper's conclusions our runs support", ""]
    for model in ctx.models:
        lines += [f"### model `{model}` (plant and controllers)", ""]
        for name, verdict in ctx.verdicts[model].items():
            stated = ctx.final.get(name, verdict) if model == "derived" else verdict
            lines += _verdict_lines(stated)
        lines += ["", "Why runs fail:", ""] + [f"- {note}" for note in _psi_notes(ctx, model)] + [""]
    if ctx.robust:
        lines += ["### Robustness to model error and the fair baselines (model `derived`)", ""]
        for name, verdict in ctx.robust.items():
            lines += _verdict_lines(ctx.final.get(name, verdict))
        lines.append("")
    return lines


# --- PID forms -------------------------------------------------------------------------------

#: The paper's statements about its PID: name -> (text, which runs must fail, which must track).
PID_STATEMENTS = {
    "circle": ("P-D and P-B track the circle (Fig. 10, Table 7)", (), ("circle",)),
    "trifolium": ("P-D and P-B diverge on the trifolium (Fig. A2)", ("trifolium",), ()),
    "hexagon": ("P-D and P-B diverge on the hexagon (Fig. A3)", ("hexagon",), ()),
}


def _pid_table(ctx: Context, key_of, variants) -> tuple[list[str], dict]:
    """Rows of a table of PID runs (variant x trajectory x outer loop) and the outcomes by variant."""
    runs = [(t, c) for t in TRAJECTORIES for c in ("P-D", "P-B")]
    lines = ["| PID form | " + " | ".join(f"{t} {c}" for t, c in runs) + " | reproduces |",
             "|---|" + "---|" * (len(runs) + 1)]
    outcomes = {}
    for label, form, n_filter in variants:
        found = {run: ctx.result("derived", key_of(label, form, n_filter, *run)) for run in runs}
        found = {run: result.outcome if result is not None else None for run, result in found.items()}
        agree = []
        for i, (_, must_fail, must_track) in enumerate(PID_STATEMENTS.values()):
            named = [(t, c) for t in must_fail + must_track for c in ("P-D", "P-B")]
            if all(found[run] is not None and found[run].failed == (run[0] in must_fail) for run in named):
                agree.append(f"({i + 1})")
        outcomes[label] = found
        cells = [o.status if o is not None else "not run" for o in found.values()]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {', '.join(agree) or 'none'} |")
    return lines, outcomes


def _pid_section(ctx: Context) -> list[str]:
    model, control = "derived", ctx.control
    if ctx.result(model, "pid/no kd/circle/P-D") is None:
        return []
    variants = pid_variants(control)
    variants_kd = variants + [("no kd", None, None)]
    statements = "; ".join(f"({i + 1}) {text}" for i, (text, _, _) in enumerate(PID_STATEMENTS.values()))

    def now(label, form, n_filter, t, c):
        if form is None:
            return f"pid/{NO_KD}/{t}/{c}"
        return pid_key(form, t, c, control, n_filter)

    def before(label, form, n_filter, t, c):
        return former_pid_key(label, t, c) if form is not None or c == "P-D" else "(none)"

    table_now, outcomes_now = _pid_table(ctx, now, variants_kd)
    table_before, outcomes_before = _pid_table(ctx, before, variants_kd)
    n = control.gains["pid"]["n_filter"]
    tracks = [label for label, outcomes in outcomes_now.items() if label != "no kd" and all(
        o is not None and not o.failed for (t, c), o in outcomes.items() if t in ("circle", "trifolium"))]
    changed = []
    for label in outcomes_now:
        for run, o in outcomes_now[label].items():
            b = outcomes_before[label].get(run)
            if o is not None and b is not None and o.failed != b.failed:
                changed.append(f"{label} {run[0]} {run[1]}: {b.status} -> {o.status}")
    return [
        "## The PID of Table 6 in four forms (model `derived`)", "",
        f"Each form of `controller.pid_form` with the Table 6 gains, and the filtered form at other N, under the "
        f"default limits (torque limit {control.torque_limit:g} N m, anti-windup {control.anti_windup}, reference "
        f"rates {control.reference_rates}, the fall criterion); 'no kd' is the same PID without its two derivative "
        f"terms (kd_omega = kd_v = 0: the derivative on theta only). 'reproduces' lists the paper's PID "
        f"statements the row agrees with: "
        f"{statements}.", "", *table_now, "",
        "The same runs as the previous session measured them (no torque limit, reference rates by difference, the "
        "raw hexagon, |theta| > 90 deg the only failure):", "", *table_before, "",
        "What the new defaults changed (before -> now): " + ("; ".join(changed) or "nothing") + ".", "",
        f"The default is `{control.pid_form}`" + (f" with N = {n:g} 1/s" if control.pid_form == "filtered" else "")
        + ": nobody differentiates a velocity error unfiltered when the plant's velocity answers the torque "
        "within one period: the derivative term then closes a loop of gain kd g per period (the "
        "error-difference and on-measurement forms), or, solved exactly, turns the loop around (the implicit "
        "form: 1 - kd_v g2 < 0). The filtered form is the Simulink PID block's (N s / (s + N)); N is the one "
        "choice the paper leaves open, and the paper's P-D, P-B (Table 7) run at the largest N that keeps the "
        "vehicle on the circle and the trifolium with both outer loops: the most derivative action Table 6 "
        "admits. Variants that do: " + (", ".join(tracks) or "none") + ". Above 0.5 rad/s such a derivative "
        "is an extra proportional gain with a 2 s washout, which costs CFI: as a *baseline* the PID is tuned "
        "for performance instead, below.", "", *_pid_baseline_lines(ctx),
    ]


def _pid_baseline_lines(ctx: Context) -> list[str]:
    """The PID baseline of `probe_runs.tuned_pid`: each candidate's CFI per run, and the pick."""
    control = ctx.control

    def view(key):
        return ctx.results[f"derived/{key}"]

    try:
        label, _, table = tuned_pid(view, control)
    except KeyError:
        return []
    runs = [(t, c) for t in TRAJECTORIES for c in ("P-D", "P-B")]
    lines = [f"The PID baseline (beyond the paper). Procedure: {PID_PROCEDURE}. CFI (41) [%] of each candidate "
             f"({FELL} for a run that fell):", "",
             "| candidate | " + " | ".join(f"{t} {c}" for t, c in runs) + " | worst | stays up |",
             "|---|" + "---|" * (len(runs) + 2)]
    worst = {name: (up, value) for name, up, value in table}
    for name, key_of in pid_candidates(control).items():
        cells = []
        for t, c in runs:
            outcome = view(key_of(t, c)).outcome
            cells.append(FELL if outcome.failed else f"{outcome.kpi('position', 'cfi_pct'):.4g}")
        up, value = worst[name]
        mark = " **(the baseline)**" if name == label else ""
        lines.append(f"| {name}{mark} | " + " | ".join(cells) + f" | {value:.4g} | {'yes' if up else 'no'} |")
    lines += ["", f"The baseline: **{label or 'none'}**; the verdict 'pid-baseline' judges 2S-B against it; the "
              "configured filtered PID and kd = 0 stand beside it in the table.", ""]
    return lines


# --- sample rate -----------------------------------------------------------------------------

def _rate_section(ctx: Context) -> list[str]:
    model, control = "derived", ctx.control
    if ctx.result(model, rate_key("printed", SAMPLE_RATES[0], control.torque_limit)) is None:
        return []
    lines = ["## The printed 2-RASMC and the control rate (model `derived`)", "",
             "The inner-loop study's v_d, omega_d with Table 3; `printed v loop only` holds tau_omega at 0 "
             "(k_1 = k_2 = 0, r_hat1 frozen), `printed_signed` is the printed law times the sign of its loop's "
             "input gain (psi < 0 for the v loop). Peak |tau_v| is the law's demand before the saturation; the "
             "wheel torque is what the wheels got. 'former criterion' is the same run failing only at "
             "|theta| > 90 deg, as the review measured.", "",
             "| law | rate | torque limit | outcome | former criterion | peak demand |tau_v| [N m] | "
             "peak wheel torque [N m] | periods at the limit |", "|---|---|---|---|---|---|---|---|"]
    for variant in RATE_VARIANTS:
        for rate in SAMPLE_RATES:
            for limit in dict.fromkeys((control.torque_limit, 0.0)):
                key = rate_key(variant, rate, limit)
                result = ctx.result(model, key)
                if result is None:
                    continue
                former = ctx.result(model, f"alt/fall at 90 deg/{key}")
                lines.append(f"| {variant} | {rate:g} Hz | {limit or 'none'} | {result.outcome.status} | "
                             f"{former.outcome.status if former is not None else '(same)'} | "
                             f"{float(np.abs(result.log.column('tau_v')).max()):.3g} | "
                             f"{float(np.abs(result.log.torques).max()):.3g} | "
                             f"{result.outcome.saturation_fraction:.0%} |")
    lines += ["", _review_check(ctx), ""]
    return lines


def _peak_torque(result, until: float = math.inf) -> float:
    rows = result.log.time <= until
    return float(np.abs(result.log.torques[rows]).max()) if rows.any() else math.nan


def _held(result) -> str:
    return "stays up" if not result.outcome.failed else result.outcome.status


def _review_check(ctx: Context) -> str:
    """The review's figures (issue 7, section 2) against the runs above."""
    limit = ctx.control.torque_limit

    def run(variant, rate, torque_limit, former=False):
        key = rate_key(variant, rate, torque_limit)
        return ctx.result("derived", f"alt/fall at 90 deg/{key}" if former else key) or \
            (ctx.result("derived", key) if former else None)

    slow, fast = SAMPLE_RATES[0], SAMPLE_RATES[-1]
    alone, alone_former = run("printed v loop only", slow, 0.0), run("printed v loop only", slow, 0.0, True)
    signed, signed_former = run("printed_signed", slow, 0.0), run("printed_signed", slow, 0.0, True)
    signed_fast = run("printed_signed", fast, 0.0)
    limited = [run("printed_signed", rate, limit) for rate in (slow, fast)]
    if None in (alone, alone_former, signed, signed_former, signed_fast) or None in limited or not limit:
        return ""
    ran_away_first = (signed.outcome.failed and signed_former.outcome.failed
                      and signed.outcome.failed_at < signed_former.outcome.failed_at)
    text = (f"The review's figures against these runs (it measured without a torque limit, |theta| > 90 deg the "
            f"only failure): the printed v loop alone at {slow:g} Hz: {alone.outcome.status}, "
            f"{alone_former.outcome.status} by the former criterion (the review: 12 ms). The sign-fixed form at "
            f"{slow:g} Hz: {signed.outcome.status}, {signed_former.outcome.status} by the former criterion, wheel "
            f"torques up to {_peak_torque(signed_former):.3g} N m (the review: about 2.5 s)"
            + (": the review timed the tilt reaching 90 deg, long after the speed ran away" if ran_away_first else "")
            + f". At {fast:g} Hz: {_held(signed_fast)}, with wheel torques up to {_peak_torque(signed_fast, 5.0):.3g} "
            f"N m in the first 5 s and {_peak_torque(signed_fast):.3g} N m over the {signed_fast.log.time[-1]:.3g} s "
            f"run (the review: tens of N m). With the torque limit of {limit:g} N m: ")
    parts = [f"at {rate:g} Hz {_held(r)} (a wheel at the limit in {r.outcome.saturation_fraction:.0%} of the "
             "periods)" for rate, r in zip((slow, fast), limited)]
    return text + "; ".join(parts) + "."


# --- dependence ------------------------------------------------------------------------------

def _short(rule_name: str, ctx: Context) -> str:
    for rule in ctx.rules:
        if rule.name == rule_name:
            return rule.claim.rsplit(" (", 1)[0]
    return rule_name


def _dependence_section(ctx: Context) -> list[str]:
    if not ctx.dependence:
        return []
    base = {**ctx.verdicts.get("derived", {}), **ctx.robust}
    lines = ["## What the paper's conclusions depend on (model `derived`)", "",
             "Each unstated choice set otherwise, and the verdicts judged again on the runs they need, rerun "
             "under it (only those: a run that never reached the torque limit is the same without one, a run that "
             "did not fail the same under a laxer criterion, a constant reference has the same rates either way). "
             "'not computed': a run the rule needs was not rerun under it. Noise floors come from the twins rerun "
             "under it where they were (the follow-ups, the circle's robustness runs), else from the default "
             "runs' twins. 'other numbers': the same verdict on other evidence. 'determining': a choice the "
             "paper leaves open or a model option, under which a flip makes the verdict 'undetermined' (the "
             "former failure criterion is not: it reproduces a previous session's measurement).",
             "", "| choice | default | alternative | determining | verdicts that flip | same verdict, other numbers | "
             "same | not computed |", "|---|---|---|---|---|---|---|---|"]
    changed_evidence = []
    for alternative, verdicts in ctx.dependence:
        flips, others, same, missing = [], [], 0, 0
        for name, verdict in verdicts.items():
            if verdict is None:
                missing += 1
            elif verdict.status != base[name].status:
                flips.append(f"{_short(name, ctx)}: {base[name].status} -> **{verdict.status}**")
                changed_evidence.append((alternative, verdict))
            elif verdict.evidence != base[name].evidence:
                others.append(_short(name, ctx))
            else:
                same += 1
        lines.append(f"| {alternative.choice} | {alternative.default} | {alternative.value} | "
                     f"{'yes' if alternative.determining else 'no'} | "
                     f"{'; '.join(flips) or 'none'} | {len(others)} | {same} | {missing} |")
    if "paper" in ctx.verdicts and "derived" in ctx.verdicts:
        derived, paper = ctx.verdicts["derived"], ctx.verdicts["paper"]
        flips = [f"{_short(name, ctx)}: {v.status} -> **{paper[name].status}**" for name, v in derived.items()
                 if paper[name].status != v.status]
        others = [_short(name, ctx) for name, v in derived.items()
                  if paper[name].status == v.status and paper[name].evidence != v.evidence]
        lines.append(f"| model variant | `derived` | `paper` (the printed model as plant and controllers' model) | "
                     f"yes | {'; '.join(flips) or 'none'} | {len(others)} | "
                     f"{len(derived) - len(flips) - len(others)} | 0 |")
    lines += ["", "The KPI definition of the overshoot (past the final value, or the peak excursion on the side "
              "of the start) enters no verdict; both are in 'KPIs in both frames'. The verdicts under each "
              "alternative where they flip:", ""]
    for alternative, verdict in changed_evidence:
        lines.append(f"- {alternative.choice} = {alternative.value}: **{verdict.status}**: {verdict.claim}. "
                     f"{verdict.evidence}.")
    lines.append("")
    return lines


# --- the motor each combination needs --------------------------------------------------------

#: The shipped gearmotor's ratio in its family (`motor_sizing.POLOLU_37D_RATIOS`).
SHIPPED_RATIO = 18.75


def motor_rows(ctx: Context) -> list[dict]:
    """Per combination and trajectory (model `derived`): the demand of the run with an ideal actuator
    (the follow-up of a run that reached a limit; else the run itself, whose demand no limit changed)
    and the motor it needs (`motor_sizing.required_motor`), with the margin on the shipped motor."""
    dc = ctx.scenarios.dc_motor
    stall, no_load = float(dc.stall_torque), float(dc.no_load_speed)
    p = np.array(ctx.params.vector())
    rows = []
    for c in COMBINATIONS:
        for t in TRAJECTORIES:
            shipped = ctx.result("derived", f"{t}/{c}")
            if shipped is None:
                continue
            ideal = ctx.result("derived", f"alt/{NO_LIMIT}/{t}/{c}")
            source = ideal or shipped
            time, speeds, torques = demand(source.log, p)
            need = required_motor(speeds, torques, (no_load,), (SHIPPED_RATIO, stall, no_load))
            margin = envelope(time, speeds, torques, stall, no_load, ctx.control.torque_limit or math.inf)
            rows.append(dict(combination=c, trajectory=t, shipped=shipped.outcome.status,
                             source="ideal-actuator rerun" if ideal is not None else "the run (no limit reached)",
                             ideal=source.outcome.status, need=need, margin=margin))
    return rows


def _motor_section(ctx: Context) -> list[str]:
    if "derived" not in ctx.models:
        return []
    dc = ctx.scenarios.dc_motor
    rows = motor_rows(ctx)
    lines = ["## The motor each combination needs (model `derived`)", "",
             f"The plant's motor: a DC gearmotor, {dc.stall_torque:g} N m stall, {dc.no_load_speed:g} rad/s no-load "
             f"(`{ctx.scenarios.path.name}` [plant.dc_motor], the Pololu 37D 12 V {SHIPPED_RATIO:g}:1). Each row is "
             "the "
             "controller's own demand: the law's torque per wheel before any limit at the shaft speed (sampled at "
             "the log period), from a run with an ideal actuator when the shipped run reached a limit. A motor "
             "covers it when its line T_s (1 - |w| / w_0) is above every motoring demand (and T_s (1 + |w| / w_0) "
             "above every braking one): it needs a no-load speed w_0 above the peak motoring speed, and then the "
             "stall torque given; the least-power line minimises T_s w_0. The 37D ratios are the family of the "
             f"shipped motor scaled (stall torque x N / {SHIPPED_RATIO:g}, no-load speed x {SHIPPED_RATIO:g} / N, the "
             "gearbox efficiency taken as equal): the ratios whose line covers the demand.", "",
             "| combination | trajectory | on the shipped motor | demand from | peak \\|w\\| [rad/s] | "
             "peak \\|tau\\| [N m] | margin on the shipped line [N m] | needs w_0 > [rad/s] | T_s at "
             f"{dc.no_load_speed:g} rad/s [N m] | least-power line w_0, T_s | 37D ratios that cover it |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        need, margin = row["need"], row["margin"]
        ratios = ", ".join(f"{n:g}" for n in need.ratios) or "**none**"
        source = row["source"] + (f" ({row['ideal']})" if row["ideal"] != "ok" else "")
        lines.append(f"| {row['combination']} | {row['trajectory']} | {row['shipped']} | {source} | "
                     f"{need.peak_speed:.3g} | {need.peak_torque:.3g} | {margin.margin:+.3g} | "
                     f"{need.least_no_load_speed:.3g} | {need.stall_at[float(dc.no_load_speed)]:.3g} | "
                     f"{need.least_power[0]:.3g}, {need.least_power[1]:.3g} | {ratios} |")
    lines.append("")
    for c in COMBINATIONS:
        mine = [row for row in rows if row["combination"] == c]
        if not mine:
            continue
        common = set(POLOLU_37D_RATIOS)
        for row in mine:
            common &= set(row["need"].ratios)
        speed = max(row["need"].least_no_load_speed for row in mine)
        torque = max(row["need"].stall_at[float(dc.no_load_speed)] for row in mine)
        beyond = [f"{n:g}" for n in POLOLU_37D_RATIOS if n not in common]
        shipped = "; ".join(f"{row['trajectory']} {row['shipped']}" for row in mine)
        lines.append(f"- {c}: never to saturate on any trajectory it needs a no-load speed above {speed:.3g} rad/s "
                     f"and, at {dc.no_load_speed:g} rad/s, a stall torque of {torque:.3g} N m; the 37D ratios whose "
                     "line covers its demand: " + (", ".join(f"{n:g}" for n in sorted(common)) or "**none**")
                     + "; on " + (", ".join(beyond) or "none") + " it saturates (whether it stays up there takes a run "
                     f"on that motor: `twip verify`'s motor-envelope check). On the shipped motor: {shipped}.")
    return lines + ["", "A combination that saturates on the shipped motor and stays up needs the limits its "
                    "anti-windup handles; one whose demand exceeds a motor's line and falls cannot run on it "
                    "(the paper's 2S-B on the 30:1 of the same family falls within 0.9 s on the circle: "
                    "`tests/test_verify_runs.py`).", ""]


# --- KPIs in both frames ---------------------------------------------------------------------

def _pair(a, b, digits=3) -> str:
    def one(value):
        if value is None:
            return "n.s."
        return "" if isinstance(value, float) and math.isnan(value) else f"{value:.{digits}g}"
    return f"{one(a)} / {one(b)}"


def _kpi_section(ctx: Context) -> list[str]:
    lines = ["## KPIs in both frames", "",
             "Per run of Table 5 (model `derived`): the tilt's overshoot past the final value and its peak "
             "excursion on the side of theta(0) [%]; settling over the whole run and of the initial transient "
             "(the band held 1 s) [s]; the position errors e_x, e_y in the body frame of (33) (Table 7's) and "
             "in the world frame (x_r - x, y_r - y): peak |e| and RMS [m], settling whole / initial [s]. "
             f"n.s.: not settled. A failed run is '{FELL}' in every column.", "",
             "| run | outcome | theta overshoot / excursion | theta settling | e_x body peak / RMS | e_x body settling "
             "| e_x world peak / RMS | e_x world settling | e_y body peak / RMS | e_y body settling "
             "| e_y world peak / RMS | e_y world settling |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for t in TRAJECTORIES:
        for c in COMBINATIONS:
            result = ctx.result("derived", f"{t}/{c}")
            if result is None:
                continue
            o = result.outcome
            if o.failed:
                lines.append(f"| {t} {c} | {o.status} | " + " | ".join([FELL] * 10) + " |")
                continue
            cells = [_pair(o.kpi("theta", "overshoot_pct"), o.kpi("theta", "peak_excursion_pct")),
                     _pair(o.kpi("theta", "settling_s"), o.kpi("theta", "initial_settling_s"))]
            for signal in ("e_x", "e_x_world", "e_y", "e_y_world"):
                cells += [_pair(o.kpi(signal, "peak_abs"), o.kpi(signal, "rms")),
                          _pair(o.kpi(signal, "settling_s"), o.kpi(signal, "initial_settling_s"))]
            lines.append(f"| {t} {c} | {o.status} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


# --- limits per run --------------------------------------------------------------------------

def _limits_section(ctx: Context) -> list[str]:
    limits = ctx.scenarios.limits
    lines = ["## Limits per run", "",
             f"Every run: its outcome; the share of control periods with a wheel torque at its limit and the "
             f"longest such stretch; the peak friction coefficient the rolling constraint needs (bold: above "
             f"mu = {limits.friction_coefficient:g}, or a wheel lifting off, 'lift-off'); the peak wheel speed "
             f"relative to the body (bold: above {limits.wheel_speed_limit:g} rad/s).", "",
             "| run | outcome | at the torque limit (longest) | peak mu | peak wheel speed [rad/s] |",
             "|---|---|---|---|---|"]
    flagged = {"friction": 0, "speed": 0}
    for key, result in ctx.results.items():
        o = result.outcome
        mu = "lift-off" if o.lift_off else f"{o.peak_friction:.2f}"
        mu = f"**{mu}**" if o.friction_exceeded else mu
        speed = f"{o.peak_wheel_speed:.1f}"
        speed = f"**{speed}**" if o.wheel_speed_exceeded else speed
        flagged["friction"] += o.friction_exceeded
        flagged["speed"] += o.wheel_speed_exceeded
        share = f"{o.saturation_fraction * 100:.3g}%"
        lines.append(f"| {key} | {o.status} | {share} ({o.saturation_longest:.3g} s) | {mu} | {speed} |")
    lines += ["", f"{flagged['friction']} of {len(ctx.results)} runs need more friction than mu = "
              f"{limits.friction_coefficient:g}; {flagged['speed']} exceed the wheel speed limit.", ""]
    return lines


def report(ctx: Context, rows, batch: str) -> str:
    """The whole report.md."""
    lines = _header(ctx, batch) + _verdict_sections(ctx) + _pid_section(ctx) + _rate_section(ctx)
    lines += _motor_section(ctx) + _dependence_section(ctx) + _kpi_section(ctx)
    lines += ["## Table 7", "", "The paper's six combinations and the LQR baseline's two (L-D, L-B; the paper has "
              "none: '–'). A run that fell shows its failure's kind and time in every entry: not comparable.", "",
              table_7_markdown(rows)]
    lines += _limits_section(ctx)
    return "\n".join(lines) + "\n"
