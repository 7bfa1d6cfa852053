"""Figures 5-8, 10-12 and A2-A3 from the study's logs, in the paper's panel order (headless).

`figure_jobs` lists one model's figures as jobs of the batch (`twip.simulation.batch.Job`): each starts on a
worker as soon as the runs it draws have finished, and `render` draws it there.
"""

from __future__ import annotations

from pathlib import Path

from ..figures import save, subplots
from ..simulation import RunLog
from ..simulation.batch import Job
from ..simulation.evaluation.outcome import failure_kind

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
    save(figure, path, dpi=90)


def panels_figure(path: Path, title: str, runs: dict[str, RunLog], panels) -> Path:
    """One figure: a grid of `panels`, one line per run (a failed run up to its failure, its legend
    saying which and when)."""
    columns = 3
    rows = -(-len(panels) // columns)
    figure, axes = subplots(rows, columns, figsize=(5 * columns, 3.2 * rows), squeeze=False)
    for axis, (panel, column, ylabel) in zip(axes.flat, panels):
        for label, log in runs.items():
            name = label + (f" ({failure_kind(log.failure)} at {log.failed_at:.3g} s)" if log.failed else "")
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
    # fixed margins: tight_layout would draw the figure once more (a third of the study's figure time)
    figure.subplots_adjust(left=0.06, right=0.98, bottom=0.5 / (3.2 * rows), top=1 - 0.45 / (3.2 * rows),
                           wspace=0.28, hspace=0.45)
    _save(figure, Path(path))
    return Path(path)


def figure_jobs(keys, model: str, out_dir: Path) -> list[Job]:
    """The figures of one model's study as batch jobs: each needs the runs it draws (batch keys
    ``<model>/<group>/<name>`` among `keys`) and renders (path, title, {label: log}, panels)."""
    def group(name, keep=lambda label: True):
        prefix = f"{model}/{name}/"
        return tuple(key for key in keys if key.startswith(prefix) and "/" not in key[len(prefix):]
                     and keep(key[len(prefix):]))

    out_dir = Path(out_dir)
    specs = []
    def pid(label):
        return label.startswith("P-")

    def sliding(label):
        return not pid(label)

    for trajectory, fig in TRAJECTORY_FIGURES.items():
        specs.append((out_dir / f"{fig}.png", f"{fig}: {trajectory}, model {model}",
                      group(trajectory) if trajectory == "circle" else group(trajectory, sliding), TRAJECTORY_PANELS))
        if trajectory != "circle":
            appendix = {"trifolium": "figA2", "hexagon": "figA3"}[trajectory]
            specs.append((out_dir / f"{appendix}.png", f"{appendix}: {trajectory} with PID, model {model}",
                          group(trajectory, pid), TRAJECTORY_PANELS))
    for fig, panels in INNER_PANELS.items():
        specs.append((out_dir / f"{fig}.png", f"{fig}, model {model}", group(fig), panels))

    def make(spec):
        path, title, needs, panels = spec
        return lambda results: (path, title, {key.rsplit("/", 1)[-1]: results[key].log for key in needs}, panels)

    return [Job(spec[2], make(spec), render) for spec in specs]


def render(task: tuple) -> Path:
    """Draw one figure: (path, title, {label: log}, panels), as `panels_figure`."""
    return panels_figure(*task)
