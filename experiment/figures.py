"""Fig. 15 of section 6 from an experiment run, panels (a)-(k) in the paper's order, and the r_hat figure.

Every panel draws the true state (what the vehicle did); where the controller saw an estimate, the
estimate is drawn beside it (thin): the tilt, the speeds, the errors and the path. The estimate is what
the vehicle itself records, so it is the curve to hold against the paper's measured one; v_d and
omega_d are the law's, computed from it. The errors are world-frame
(e_x = x_r - x, e_y = y_r - y; `twip.experiment.metrics`). Headless (Agg), written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..figures import save, subplots
from ..simulation import RunLog
from ..simulation.evaluation.kpi import world_position_errors

#: Fig. 15's panels, in order: (letter, title).
PANELS = (("a", "tilt angle"), ("b", "v tracking"), ("c", "omega tracking"), ("d", "omega tracking error"),
          ("e", "delta tracking"), ("f", "delta tracking error"), ("g", "x tracking error"),
          ("h", "y tracking error"), ("i", "histogram of e_x"), ("j", "histogram of e_y"),
          ("k", "tracking trajectory"))
_ESTIMATE = dict(lw=0.6, alpha=0.6)


def _save(figure, path: Path) -> Path:
    return save(figure, path, dpi=90)


def _wrap(angle):
    return np.angle(np.exp(1j * np.asarray(angle, dtype=float)))


def _heading_reference(log: RunLog) -> np.ndarray:
    """delta_r unwrapped onto the branch of the vehicle's (continuous) heading."""
    delta, delta_r = log.column("delta"), np.unwrap(log.column("delta_r"))
    return delta_r + 2 * np.pi * np.round((delta[0] - delta_r[0]) / (2 * np.pi))


def _draw(axis, letter: str, log: RunLog, estimated: bool):
    t = log.time
    hat = (lambda name: log.column(f"{name}_hat")) if estimated else None
    e_x, e_y = world_position_errors(log.column("x_r"), log.column("y_r"), log.column("x"), log.column("y"))
    if estimated:
        recorded = world_position_errors(log.column("x_r"), log.column("y_r"), hat("x"), hat("y"))
    if letter == "a":
        axis.plot(t, np.degrees(log.column("theta")), label="theta")
        if estimated:
            axis.plot(t, np.degrees(hat("theta")), label="theta_hat", **_ESTIMATE)
        axis.set_ylabel("[deg]")
    elif letter == "b":
        axis.plot(t, log.column("v"), label="v")
        if estimated:
            axis.plot(t, hat("v"), label="v_hat", **_ESTIMATE)
        axis.plot(t, log.column("v_d"), "--", label="v_d")
        axis.set_ylabel("[m/s]")
    elif letter == "c":
        axis.plot(t, log.column("omega"), label="omega")
        if estimated:
            axis.plot(t, hat("omega"), label="omega_hat", **_ESTIMATE)
        axis.plot(t, log.column("omega_d"), "--", label="omega_d")
        axis.set_ylabel("[rad/s]")
    elif letter == "d":
        axis.plot(t, log.column("omega") - log.column("omega_d"), label="omega - omega_d")
        if estimated:
            axis.plot(t, hat("omega") - log.column("omega_d"), label="with the estimate", **_ESTIMATE)
        axis.set_ylabel("[rad/s]")
    elif letter == "e":
        axis.plot(t, log.column("delta"), label="delta")
        # the law integrates e_delta = delta - delta_d itself (float32 over hours), so delta_d is delta - e_delta
        axis.plot(t, log.column("delta") - log.column("e_delta"), "--", label="delta_d (integral of omega_d)")
        axis.plot(t, _heading_reference(log), ":", label="delta_r")
        axis.set_ylabel("[rad]")
    elif letter == "f":
        axis.plot(t, _wrap(log.column("delta_r") - log.column("delta")), label="delta_r - delta")
        if estimated:
            axis.plot(t, _wrap(log.column("delta_r") - hat("delta")), label="with the estimate", **_ESTIMATE)
        axis.set_ylabel("[rad]")
    elif letter in "gh":
        error, index = (e_x, 0) if letter == "g" else (e_y, 1)
        name = "e_x = x_r - x" if letter == "g" else "e_y = y_r - y"
        axis.plot(t, error, label=name)
        if estimated:
            axis.plot(t, recorded[index], label="with the estimate", **_ESTIMATE)
        axis.set_ylabel("[m]")
    elif letter in "ij":
        error, index = (e_x, 0) if letter == "i" else (e_y, 1)
        bins = np.histogram_bin_edges(np.concatenate([error] + ([recorded[index]] if estimated else [])), 40)
        axis.hist(error, bins=bins, label="true state")
        if estimated:
            axis.hist(recorded[index], bins=bins, histtype="step", label="with the estimate")
        axis.set_xlabel("[m]")
        axis.set_ylabel("samples")
    elif letter == "k":
        axis.plot(log.column("x_r"), log.column("y_r"), "k--", label="reference")
        axis.plot(log.column("x"), log.column("y"), label="vehicle")
        if estimated:
            axis.plot(hat("x"), hat("y"), label="estimate", **_ESTIMATE)
        axis.set_xlabel("x [m]")
        axis.set_ylabel("y [m]")
        axis.set_aspect("equal", adjustable="datalim")
    if letter not in "ijk":
        axis.set_xlabel("t [s]")


def fig15(path: Path, log: RunLog, title: str, estimate: bool = True) -> Path:
    """Fig. 15 of one run: the eleven panels on a 4 x 3 grid.

    Parameters
    ----------
    path : Path
        PNG file.
    log : RunLog
        The run (with or without an estimate).
    title : str
    estimate : bool, optional
        Draw the estimate beside the true state (when the run has one; the true-state set's is the state).

    Returns
    -------
    Path
    """
    figure, axes = subplots(4, 3, figsize=(15, 13))
    for axis, (letter, panel) in zip(axes.flat, PANELS):
        _draw(axis, letter, log, estimate and log.estimate is not None)
        axis.set_title(f"({letter}) {panel}")
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=7)
    axes.flat[-1].axis("off")
    figure.suptitle(title)
    figure.subplots_adjust(left=0.06, right=0.98, bottom=0.04, top=0.94, wspace=0.25, hspace=0.4)
    return _save(figure, path)


def r_hat_figure(path: Path, runs: dict[str, RunLog], title: str) -> Path:
    """r_hat1, r_hat2 and the position error of each remedy's long run.

    Parameters
    ----------
    path : Path
        PNG file.
    runs : dict of str to RunLog
        Remedy -> its run.
    title : str
    """
    figure, axes = subplots(1, 3, figsize=(15, 4))
    for remedy, log in runs.items():
        axes[0].plot(log.time, log.column("r_hat1"), label=remedy)
        axes[1].plot(log.time, log.column("r_hat2"), label=remedy)
        e_x, e_y = world_position_errors(log.column("x_r"), log.column("y_r"), log.column("x"), log.column("y"))
        axes[2].plot(log.time, np.hypot(e_x, e_y), label=remedy, lw=0.6)
    for axis, name in zip(axes, ("r_hat1 (omega loop)", "r_hat2 (v loop)", "position error |e| [m]")):
        axis.set_title(name)
        axis.set_xlabel("t [s]")
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=7)
    figure.suptitle(title)
    figure.subplots_adjust(left=0.05, right=0.98, bottom=0.14, top=0.84, wspace=0.25)
    return _save(figure, path)
