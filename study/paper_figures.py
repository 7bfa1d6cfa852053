"""Figures 5-8, 10-12 and A2-A3 from the study's logs, in the paper's panel order (headless)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from twip.atomic import atomic_path  # noqa: E402
from twip.simulation import RunLog  # noqa: E402

#: Panels of each figure: (panel title, logged column, y label). "path" draws the x-y plane.
INNER_PANELS = {
    "fig5": [("(a) v tracking error", "e_v", "e_v [m/s]"), ("(b) omega tracking error", "e_omega", "e_omega [rad/s]"),
             ("(c) tilt angle", "theta", "theta [rad]"), ("(d) tau_v", "tau_v", "[N m]"),
             ("(d) tau_omega", "tau_omega", "[N m]")],
    "fig6": [("(a) v tracking error", "e_v", "e_v [m/s]"), ("(b) omega tracking error", "e_omega", "e_omega [rad/s]"),
             ("(c) tilt angle", "theta", "theta [rad]"), ("(d) tau_v", "tau_v", "[N m]"),
             ("(e) tau_omega", "tau_omega", "[N m]"), ("(f, g) r_hat1", "r_hat1", "r_hat1"),
             ("(h) r_hat2", "r_hat2", "r_hat2")],
    "fig7": [("(a) tilt angle", "theta", "theta [rad]"), ("(b) v", "v", "v [m/s]"),
             ("(c) omega", "omega", "omega [rad/s]"),
             ("(d) adaptive value r_hat2", "r_hat2", "r_hat2"), ("(e) tau_v", "tau_v", "[N m]"),
             ("(f) tau_omega", "tau_omega", "[N m]")],
}
INNER_PANELS["fig8"] = INNER_PANELS["fig7"]
TRAJECTORY_PANELS = [("(a) tilt angle", "theta", "theta [rad]"), ("(b) v", "v", "v [m/s]"),
                     ("(c) omega", "omega", "omega [rad/s]"), ("(d) e_x", "x_e", "e_x [m]"),
                     ("(d) e_y", "y_e", "e_y [m]"), ("(d) e_delta", "delta_e", "e_delta [rad]"),
                     ("(e) tau_v", "tau_v", "[N m]"), ("(e) tau_omega", "tau_omega", "[N m]"),
                     ("(f) path", "path", "y [m]")]
TRAJECTORY_FIGURES = {"circle": "fig10", "trifolium": "fig11", "hexagon": "fig12"}


def _save(figure, path: Path):
    try:
        with atomic_path(path) as temporary:
            figure.savefig(temporary, dpi=90)
    finally:
        plt.close(figure)


def panels_figure(path: Path, title: str, runs: dict[str, RunLog], panels) -> Path:
    """One figure: a grid of `panels`, one line per run (a divergent run up to its divergence)."""
    columns = 3
    rows = -(-len(panels) // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(5 * columns, 3.2 * rows), squeeze=False)
    for axis, (panel, column, ylabel) in zip(axes.flat, panels):
        for label, log in runs.items():
            name = label + (f" (diverged {log.failed_at:.2f} s)" if log.failed else "")
            if column == "path":
                axis.plot(log.column("x"), log.column("y"), label=name)
            else:
                axis.plot(log.time, log.column(column), label=name)
        if column == "path":
            first = next(iter(runs.values()))
            axis.plot(first.column("x_r"), first.column("y_r"), "k--", label="reference")
            axis.set_xlabel("x [m]")
            axis.set_aspect("equal", adjustable="datalim")
        else:
            axis.set_xlabel("t [s]")
        axis.set_title(panel)
        axis.set_ylabel(ylabel)
        axis.grid(True, alpha=0.3)
    for axis in list(axes.flat)[len(panels):]:
        axis.axis("off")
    axes.flat[0].legend(fontsize=7)
    figure.suptitle(title)
    figure.tight_layout()
    _save(figure, Path(path))
    return Path(path)


def study_figures(logs: dict[str, RunLog], out_dir: Path, model: str) -> list[Path]:
    """Every figure of one model's study into `out_dir`."""
    written = []
    for fig, panels in INNER_PANELS.items():
        runs = {key.split("/", 1)[1]: log for key, log in logs.items() if key.startswith(f"{fig}/")}
        written.append(panels_figure(out_dir / f"{fig}.png", f"{fig}, model {model}", runs, panels))
    for trajectory, fig in TRAJECTORY_FIGURES.items():
        runs = {key.split("/", 1)[1]: log for key, log in logs.items() if key.startswith(f"{trajectory}/")}
        sliding = {k: v for k, v in runs.items() if not k.startswith("P-")}
        pid = {k: v for k, v in runs.items() if k.startswith("P-")}
        shown = runs if trajectory == "circle" else sliding
        written.append(panels_figure(out_dir / f"{fig}.png", f"{fig}: {trajectory}, model {model}", shown,
                                     TRAJECTORY_PANELS))
        if trajectory != "circle":
            appendix = {"trifolium": "figA2", "hexagon": "figA3"}[trajectory]
            written.append(panels_figure(out_dir / f"{appendix}.png",
                                         f"{appendix}: {trajectory} with PID, model {model}",
                                         pid, TRAJECTORY_PANELS))
    return written
