"""Table 7 from our runs beside the paper's, and which of the paper's conclusions our runs support.

Nothing here is tuned: every verdict is computed from the logs with the rule stated next to it.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from twip.derivation.names import TABLE_5
from twip.simulation import RunLog
from twip.simulation.kpi import cfi_pct, overshoot_pct, settling_time

PAPER_TABLE_7 = Path(__file__).with_name("table7_paper.csv")
TABLE_7_COLUMNS = ("trajectory", "combination", "signal", "kpi", "paper", "ours", "model")
SIGNALS = {"theta": "theta", "e_x": "x_e", "e_y": "y_e", "e_delta": "delta_e"}
TRAJECTORIES = ("circle", "trifolium", "hexagon")
COMBINATIONS = tuple(TABLE_5)


def paper_table_7() -> dict[tuple[str, str, str, str], str]:
    """(trajectory, combination, signal, kpi) -> the paper's value as printed ('' where none)."""
    with open(PAPER_TABLE_7, newline="") as stream:
        rows = list(csv.DictReader(stream))
    return {(row["trajectory"], combination, row["signal"], row["kpi"]): row[combination]
            for row in rows for combination in COMBINATIONS}


def run_kpis(log: RunLog) -> dict[tuple[str, str], float | None | str]:
    """(signal, kpi) -> value; 'diverged' for every entry of a divergent run; None: not settled."""
    keys = [(s, k) for s in SIGNALS for k in ("overshoot_pct", "settling_s")] + [("position", "cfi_pct")]
    if log.failed:
        return {key: "diverged" for key in keys}
    out = {}
    for signal, column in SIGNALS.items():
        e = log.column(column)
        out[(signal, "overshoot_pct")] = overshoot_pct(log.time, e)
        out[(signal, "settling_s")] = settling_time(log.time, e)
    out[("position", "cfi_pct")] = cfi_pct(log.time, log.column("x_e"), log.column("y_e"))
    return out


def _text(value) -> str:
    if isinstance(value, str):
        return value
    if value is None:
        return "not_settled"
    return "" if math.isnan(value) else f"{value:.2f}"


def table_7_rows(logs: dict[str, dict[str, RunLog]]) -> list[dict[str, str]]:
    """Rows of table7.csv for every model in `logs` (model -> run key -> log)."""
    paper = paper_table_7()
    rows = []
    for model, by_key in logs.items():
        for trajectory in TRAJECTORIES:
            for combination in COMBINATIONS:
                for (signal, kpi), value in run_kpis(by_key[f"{trajectory}/{combination}"]).items():
                    rows.append(dict(trajectory=trajectory, combination=combination, signal=signal, kpi=kpi,
                                     paper=paper[(trajectory, combination, signal, kpi)],
                                     ours=_text(value), model=model))
    return rows


def table_7_csv(rows) -> str:
    stream = io.StringIO()
    writer = csv.DictWriter(stream, fieldnames=TABLE_7_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return stream.getvalue()


def table_7_markdown(rows) -> str:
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
                    ours = r["ours"].replace("_", " ")
                    entries.append(f"{ours} ({r['paper'] or '–'})")
                lines.append(f"| {trajectory} | {signal} | {kpi} | " + " | ".join(entries) + " |")
        lines.append("")
    return "\n".join(lines)


def _number(value) -> float:
    """A KPI as a number for comparisons: not settled or diverged count as +inf."""
    return value if isinstance(value, float) and not math.isnan(value) else math.inf


def _rms_after(log: RunLog, column: str, start: float) -> float:
    if log.failed:
        return math.inf
    values = log.column(column)[log.time > start]
    return float(np.sqrt(np.mean(values**2)))


def conclusions(logs: dict[str, RunLog], step_time: float) -> list[tuple[str, bool, str]]:
    """(claim of the paper, supported by our runs, the numbers behind the verdict) for one model."""
    kpis = {(t, c): run_kpis(logs[f"{t}/{c}"]) for t in TRAJECTORIES for c in COMBINATIONS}
    out = []

    diverged = {t: [c for c in COMBINATIONS if logs[f"{t}/{c}"].failed] for t in TRAJECTORIES}
    pid_fails = all(c in diverged[t] for t in ("trifolium", "hexagon") for c in ("P-D", "P-B"))
    pid_circle = [c for c in ("P-D", "P-B") if c in diverged["circle"]]
    out.append(("P-D and P-B diverge on the trifolium and the hexagon but track the circle (5)",
                pid_fails and not pid_circle,
                "; ".join(f"{t}: diverged {', '.join(d) or 'none'}" for t, d in diverged.items())))

    faster, total = 0, 0
    for t in TRAJECTORIES:
        for inner in ("S", "2S"):
            for signal in ("e_x", "e_y", "e_delta"):
                b = _number(kpis[(t, f"{inner}-B")][(signal, "settling_s")])
                d = _number(kpis[(t, f"{inner}-D")][(signal, "settling_s")])
                if math.isfinite(b) or math.isfinite(d):
                    total += 1
                    faster += b < d
    out.append(("Backstepping settles e_x, e_y, e_delta faster than DMLF (5, Table 7)",
                total > 0 and faster >= 0.75 * total,
                f"backstepping faster in {faster} of {total} settling-time comparisons "
                "(S and 2S inner loops, three trajectories; rule: at least 3/4)"))

    for kpi, signal, best, claim in (("cfi_pct", "position", max, "the best CFI"),
                                     ("settling_s", "theta", min, "the shortest tilt settling time")):
        winners = {}
        for t in TRAJECTORIES:
            values = {c: kpis[(t, c)][(signal, kpi)] for c in COMBINATIONS}
            finite = {c: v for c, v in values.items() if isinstance(v, float) and not math.isnan(v)}
            winners[t] = best(finite, key=finite.get) if finite else "none"
        out.append((f"2S-B has {claim} on all three trajectories (Table 7)",
                    all(w == "2S-B" for w in winners.values()),
                    "; ".join(f"{t}: {w}" for t, w in winners.items())))

    for fig in ("fig7", "fig8"):
        smc, rasmc = logs[f"{fig}/2-SMC"], logs[f"{fig}/2-RASMC"]
        numbers = {name: (_rms_after(log, "e_v", step_time), _rms_after(log, "theta", step_time))
                   for name, log in (("2-SMC", smc), ("2-RASMC", rasmc))}
        out.append((f"2-RASMC is more robust than 2-SMC to the body-mass step of Fig. {fig[3:]}",
                    all(numbers["2-RASMC"][i] < numbers["2-SMC"][i] for i in range(2)),
                    "RMS after the step of e_v, theta: " + "; ".join(
                        f"{n} {v[0]:.3g} m/s, {v[1]:.3g} rad" for n, v in numbers.items())))

    c1, c2 = logs["fig6/case1"], logs["fig6/case2"]
    numbers = [(_rms_after(c1, col, step_time), _rms_after(c2, col, step_time)) for col in ("e_v", "theta")]
    out.append(("Case 2 (gamma = 1/8, 1/3) is more robust than case 1 (gamma = 3) (Fig. 6)",
                all(b < a for a, b in numbers),
                f"RMS after the step, case 1 against case 2: e_v {numbers[0][0]:.3g} vs {numbers[0][1]:.3g}; "
                f"theta {numbers[1][0]:.3g} vs {numbers[1][1]:.3g}"))

    same = []
    for first, second in (("case1", "case2"), ("case3", "case4"), ("case5", "case6")):
        a, b = logs[f"fig5/{first}"], logs[f"fig5/{second}"]
        if a.failed or b.failed:
            same.append((first, second, math.inf))
            continue
        scale = max(np.abs(a.column("e_v")).max(), 1e-12)
        same.append((first, second, float(np.abs(a.column("e_v") - b.column("e_v")).max() / scale)))
    out.append(("Without uncertainty, cases differing only in gamma perform the same (Fig. 5)",
                all(gap < 0.05 for *_, gap in same),
                "max |e_v difference| / max |e_v|: " + "; ".join(f"{a}-{b} {g:.3g}" for a, b, g in same)
                + " (rule: below 0.05)"))

    printed = logs["printed/2-RASMC"]
    out.append(("2-RASMC as printed (tau = tau_nom + tau_com, no division by g) balances the vehicle (4.1.3)",
                not printed.failed,
                f"diverged at {printed.failed_at:.3f} s" if printed.failed else
                f"final |theta| {abs(printed.column('theta')[-1]):.3g} rad"))
    return out


def report(rows, verdicts: dict[str, list], settings_text: str, notes: dict[str, list[str]]) -> str:
    lines = ["# The paper's study, reproduced", "", settings_text, "",
             "## Which of the paper's conclusions our runs support", ""]
    for model, items in verdicts.items():
        lines += [f"### model `{model}` (plant and controller)", ""]
        lines += [f"- **{'supported' if ok else 'not supported'}**: {claim}. {numbers}."
                  for claim, ok, numbers in items]
        lines += ["", "Why runs diverge:", ""] + [f"- {note}" for note in notes.get(model, [])]
        lines.append("")
    lines += ["## Table 7", "", table_7_markdown(rows)]
    return "\n".join(lines) + "\n"
