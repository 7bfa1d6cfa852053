"""A campaign's report: success rates with Wilson intervals, KPI distributions, what drives failure.

From the table of `twip.campaigns.run_campaign` alone (``runs.parquet`` and the campaign):

- the success rate of each combination on each trajectory with its Wilson score interval
  (`wilson_interval`, 95 %), and the failures by kind;
- the KPIs' distributions over the runs that did not fail (median and 5-95 % range, box plots);
- which sampled inputs drive failure: Spearman's rank correlation of each with failure (1 failed,
  0 not), per combination, and the success rate over bins of the strongest ones.

Written as ``report.md`` with PNG figures beside it (matplotlib, headless).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa
from scipy.special import stdtr

from ..atomic import write_text
from ..figures import save, subplots
from ..simulation.evaluation.outcome import failure_kind
from .spec import Campaign
from .table import columns

#: The normal quantile of a two-sided 95 % interval.
Z_95 = 1.959963984540054
#: KPIs shown: column -> label.
KPIS = {"position.cfi_pct": "CFI (41) [%]", "theta.peak_abs": "peak abs(theta) [rad]",
        "e_delta.rms": "RMS e_delta [rad]", "e_v.rms": "RMS e_v [m/s]", "peak_torque": "peak abs(tau) [N m]",
        "saturation_fraction": "share at torque limit", "peak_friction": "peak required mu",
        "peak_wheel_speed": "peak wheel speed [rad/s]"}
#: Inputs whose success rate is drawn over bins, strongest first.
DRIVER_PANELS = 4
#: Most bins of an input in the drivers figure, and the fewest runs of a combination in a bin.
MAX_BINS = 10
RUNS_PER_BIN = 8


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion.

    Parameters
    ----------
    successes, n : int
        0 <= successes <= n.
    z : float
        Normal quantile (default two-sided 95 %).

    Returns
    -------
    (low, high)
        ``(centre -+ half)`` with ``centre = (p + z^2 / 2n) / (1 + z^2 / n)`` and
        ``half = z sqrt(p (1 - p) / n + z^2 / 4n^2) / (1 + z^2 / n)``; NaN for n = 0.
    """
    if n == 0:
        return math.nan, math.nan
    if not 0 <= successes <= n:
        raise ValueError(f"successes {successes!r}: expected 0..{n}")
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    # The bounds at 0 and n are exactly 0 and 1; rounding would leave 1e-17 and 1 - 1e-16.
    return (0.0 if successes == 0 else max(0.0, centre - half)), (1.0 if successes == n else min(1.0, centre + half))


def average_ranks(x: np.ndarray) -> np.ndarray:
    """Ranks 1..n, ties given the mean of their ranks."""
    order = np.argsort(x, kind="stable")
    ranks = np.empty(len(x))
    ranks[order] = np.arange(1, len(x) + 1)
    _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    return (np.bincount(inverse, weights=ranks) / counts)[inverse]


def spearman(x, failed) -> tuple[float, float]:
    """Spearman's rho of `x` with `failed` and its two-sided p-value; NaN when either is constant.

    rho is Pearson's correlation of the average ranks; p is from t = rho sqrt((n - 2) / (1 - rho^2))
    with n - 2 degrees of freedom (as scipy.stats.spearmanr, whose import costs a second).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(failed, dtype=float)
    keep = np.isfinite(x)
    x, y = x[keep], y[keep]
    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan, math.nan
    a, b = average_ranks(x) - (len(x) + 1) / 2, average_ranks(y) - (len(x) + 1) / 2
    rho = float(np.clip(a @ b / math.sqrt((a @ a) * (b @ b)), -1.0, 1.0))
    if abs(rho) == 1.0:
        return rho, 0.0
    t = rho * math.sqrt((len(x) - 2) / (1 - rho * rho))
    return rho, float(2 * stdtr(len(x) - 2, -abs(t)))


def _groups(data: dict, keys: tuple[str, ...]) -> dict[tuple, np.ndarray]:
    """Row indices by the values of `keys`, in order of first appearance."""
    out: dict[tuple, list[int]] = {}
    for i, values in enumerate(zip(*(data[k] for k in keys))):
        out.setdefault(values, []).append(i)
    return {k: np.array(v) for k, v in out.items()}


def _values(data: dict, name: str, rows: np.ndarray) -> np.ndarray:
    return np.array([np.nan if data[name][i] is None else data[name][i] for i in rows], dtype=float)


def _fmt(value: float, digits: int = 3) -> str:
    if value is None or math.isnan(value):
        return "—"
    return f"{value:.{digits}g}"


def _save(figure, path: Path) -> Path:
    return save(figure, path, dpi=110)


def _success_figure(rates: list[tuple[str, float, float, float]], path: Path) -> Path:
    figure, axes = subplots(figsize=(max(4.0, 0.9 * len(rates) + 2), 3.2))
    x = np.arange(len(rates))
    rate = np.array([r[1] for r in rates])
    low, high = np.array([r[2] for r in rates]), np.array([r[3] for r in rates])
    axes.bar(x, rate, color="tab:blue", alpha=0.7)
    axes.errorbar(x, rate, yerr=[rate - low, high - rate], fmt="none", ecolor="black", capsize=4)
    axes.set_xticks(x, [r[0] for r in rates], rotation=30, ha="right")
    axes.set_ylim(0, 1.05)
    axes.set_ylabel("success rate (Wilson 95 %)")
    figure.tight_layout()
    return _save(figure, path)


def _kpi_figure(data: dict, labels: list[str], groups: list[np.ndarray], path: Path) -> Path:
    shown = [name for name in KPIS if name in data]
    cols, lines = 4, math.ceil(len(shown) / 4)
    figure, axes = subplots(lines, cols, figsize=(3.2 * cols, 2.8 * lines), squeeze=False)
    for ax, name in zip(axes.flat, shown):
        values = [v[np.isfinite(v)] for v in (_values(data, name, rows) for rows in groups)]
        ax.boxplot([v if v.size else [np.nan] for v in values], showfliers=True)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha="right", fontsize=7)
        ax.set_title(KPIS[name], fontsize=9)
    for ax in list(axes.flat)[len(shown):]:
        ax.set_visible(False)
    figure.tight_layout()
    return _save(figure, path)


def _bins(x: np.ndarray, group: int, grid: bool) -> np.ndarray:
    """Bin edges: one bin per value of a grid, else bins of equal count with about `RUNS_PER_BIN`
    runs of a combination (`group` runs) each."""
    unique = np.unique(x[np.isfinite(x)])
    if grid:
        mids = (unique[1:] + unique[:-1]) / 2
        return np.concatenate([[unique[0] - 1], mids, [unique[-1] + 1]])
    bins = int(np.clip(group // RUNS_PER_BIN, 2, MAX_BINS))
    return np.unique(np.quantile(x[np.isfinite(x)], np.linspace(0, 1, bins + 1)))


def _drivers_figure(data: dict, inputs: list[str], grids: list[str], labels: list[str], groups: list[np.ndarray],
                    path: Path) -> Path:
    figure, axes = subplots(1, len(inputs), figsize=(3.6 * len(inputs), 3.0), squeeze=False)
    for ax, name in zip(axes.flat, inputs):
        edges = _bins(_values(data, name, np.arange(len(data[name]))), min(len(rows) for rows in groups),
                      name in grids)
        for label, rows in zip(labels, groups):
            x, failed = _values(data, name, rows), _values(data, "failed", rows)
            which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
            centres, rates = [], []
            for b in range(len(edges) - 1):
                inside = which == b
                if inside.any():
                    centres.append(float(np.mean(x[inside])))
                    rates.append(1.0 - float(np.mean(failed[inside])))
            ax.plot(centres, rates, marker="o", label=label)
        ax.set_xlabel(name)
        ax.set_ylim(-0.05, 1.05)
    axes.flat[0].set_ylabel("success rate")
    axes.flat[0].legend(fontsize=7)
    figure.tight_layout()
    return _save(figure, path)


def write_report(campaign: Campaign, table: pa.Table, out_dir: str | Path, engine: str = "", version: str = "",
                 wall: str = "") -> Path:
    """``<out_dir>/report.md`` and its figures.

    Parameters
    ----------
    campaign : Campaign
    table : pyarrow.Table
        The campaign's rows (`run_campaign`'s table).
    out_dir : path
    engine, version, wall : str, optional
        The engine's name, the code version and a line on the wall time, for the header.

    Returns
    -------
    Path
        The report.
    """
    out = Path(out_dir)
    data = columns(table)
    n = table.num_rows
    lines = [f"# Campaign {campaign.name}", "",
             f"`{campaign.path}`: {campaign.count} samples (seed {campaign.seed}) x "
             f"{len(campaign.combinations)} combinations x {len(campaign.trajectories)} trajectories = {n} runs, "
             f"{'each trajectory its own duration' if campaign.duration is None else f'{campaign.duration:g} s each'}; "
             f"model {campaign.model}. Settings: `{campaign.params.path}`, `{campaign.control.path}`, "
             f"`{campaign.scenarios.path}`."]
    if engine or version:
        lines += ["", f"Engine {engine}; code version {version[:16]}. {wall}".rstrip()]
    sampled = [name for name in campaign.sampled() if name in data]
    lines += ["", f"Sampled inputs: {', '.join(f'`{s}`' for s in sampled) or 'none'}. The table is `runs.parquet` "
              "(one row per run: inputs, outcome, KPIs)."]
    if n == 0:
        return write_text(out / "report.md", "\n".join(lines) + "\n")

    groups = _groups(data, ("trajectory", "combination"))
    labels = [f"{c}" if len(campaign.trajectories) == 1 else f"{c} {t}" for (t, c) in groups]
    rows_of = list(groups.values())

    lines += ["", "## Success rate", "",
              "A run succeeds when none of the failure criteria of the scenario file ends it. Interval: Wilson "
              "score, 95 %.", "",
              "| trajectory | combination | runs | succeeded | success rate | Wilson 95 % |",
              "|---|---|---|---|---|---|"]
    rates = []
    for (trajectory, combination), rows in groups.items():
        ok = int(sum(not data["failed"][i] for i in rows))
        low, high = wilson_interval(ok, len(rows))
        rates.append((labels[len(rates)], ok / len(rows), low, high))
        lines.append(f"| {trajectory} | {combination} | {len(rows)} | {ok} | {ok / len(rows):.1%} | "
                     f"{low:.1%} – {high:.1%} |")
    _success_figure(rates, out / "success.png")
    lines += ["", "![success rates](success.png)"]

    kinds = sorted({failure_kind(r) for r in data["failure"] if r})
    lines += ["", "## Failures", ""]
    if kinds:
        lines += ["| trajectory | combination | " + " | ".join(kinds) + " | median failed_at [s] |",
                  "|---|---|" + "---|" * (len(kinds) + 1)]
        for (trajectory, combination), rows in groups.items():
            counts = [sum(failure_kind(data["failure"][i]) == kind for i in rows) for kind in kinds]
            times = [data["failed_at"][i] for i in rows if data["failed_at"][i] is not None]
            lines.append(f"| {trajectory} | {combination} | " + " | ".join(map(str, counts))
                         + f" | {_fmt(float(np.median(times))) if times else '—'} |")
    else:
        lines.append("No run failed.")
    flags = {"friction_exceeded": "needs more friction than mu", "lift_off": "a wheel lifts off",
             "wheel_speed_exceeded": "wheel speed above the limit"}
    flags = {name: text for name, text in flags.items() if name in data}
    if flags:
        lines += ["", "Flagged (the run goes on; limits of the scenario file's [limits]):", "",
                  "| trajectory | combination | " + " | ".join(flags.values()) + " |",
                  "|---|---|" + "---|" * len(flags)]
        for (trajectory, combination), rows in groups.items():
            lines.append(f"| {trajectory} | {combination} | "
                         + " | ".join(str(sum(bool(data[name][i]) for i in rows)) for name in flags) + " |")

    ok_rows = [rows[[not data["failed"][i] for i in rows]] for rows in rows_of]
    shown = [name for name in KPIS if name in data]
    lines += ["", "## KPIs of the runs that did not fail", "",
              "Median [5 %, 95 %] over the runs of each combination that did not fail.", "",
              "| KPI | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for name in shown:
        cells = []
        for rows in ok_rows:
            v = _values(data, name, rows)
            v = v[~np.isnan(v)]   # inf stays: a required friction of a wheel that lifts off
            if v.size:
                low, high = np.quantile(v, (0.05, 0.95), method="nearest")   # no inf - inf
                with np.errstate(invalid="ignore"):
                    cells.append(f"{_fmt(np.median(v))} [{_fmt(low)}, {_fmt(high)}]")
            else:
                cells.append("—")
        lines.append(f"| {KPIS[name]} | " + " | ".join(cells) + " |")
    _kpi_figure(data, labels, ok_rows, out / "kpis.png")
    lines += ["", "![KPI distributions](kpis.png)"]

    lines += ["", "## What drives failure", ""]
    if not sampled:
        lines.append("No input is sampled.")
    else:
        lines += ["Spearman's rank correlation of each sampled input with failure (1 failed, 0 not) over the runs "
                  "of each combination, p-value in brackets; positive: larger values fail more often. — where the "
                  "input or the outcome does not vary. A rank correlation sees monotone effects only (an input "
                  "that fails at both ends of its range can show a weak rho): the figure below shows the shape.", "",
                  "| input | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
        strength = {}
        for name in sampled:
            cells = []
            for rows in rows_of:
                rho, p = spearman(_values(data, name, rows), _values(data, "failed", rows))
                cells.append("—" if not math.isfinite(rho) else f"{rho:+.2f} ({p:.2g})")
                if math.isfinite(rho):
                    strength[name] = max(strength.get(name, 0.0), abs(rho))
            lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
        top = sorted(strength, key=lambda name: -strength[name])[:DRIVER_PANELS]
        if top:
            _drivers_figure(data, top, campaign.sampled("grid"), labels, rows_of, out / "drivers.png")
            lines += ["", f"Success rate against the {len(top)} inputs of largest |rho| (one point per value of a "
                          f"grid, else bins of equal count, about {RUNS_PER_BIN} runs of a combination each):", "",
                      "![failure drivers](drivers.png)"]
        else:
            lines += ["", "No run failed, or every run did: no correlation to show."]
    return write_text(out / "report.md", "\n".join(lines) + "\n")
