"""r_hat of (27)/(31) under sensor noise: its final value and growth rate over a long run, per remedy.

r_hat_dot = |sigma| / gamma >= 0 as printed, so noise in sigma makes r_hat grow for as long as the run
lasts; the remedies of control.toml [adaptation] (dead zone, leakage) should bound it. The growth rate is
the least-squares slope of r_hat over the second half of the run: about mean(|sigma|) / gamma when it
drifts, about 0 once bounded.
"""

from __future__ import annotations

import numpy as np

from ..simulation import RunLog
from ..simulation.evaluation.kpi import rms, world_position_errors
from .metrics import WITHIN_RADIUS

#: The adaptive gains, (controller state column, loop).
R_HATS = (("r_hat1", "omega loop"), ("r_hat2", "v loop"))


def growth_rate(time: np.ndarray, r_hat: np.ndarray) -> float:
    """Least-squares slope of `r_hat` over the second half of the run [1/s]."""
    time, r_hat = np.asarray(time, dtype=float), np.asarray(r_hat, dtype=float)
    half = time >= time[0] + 0.5 * (time[-1] - time[0])
    if np.count_nonzero(half) < 2:
        return float("nan")
    return float(np.polyfit(time[half], r_hat[half], 1)[0])


def adaptation_figures(log: RunLog) -> dict[str, float]:
    """Final value, peak and growth rate of r_hat1 and r_hat2; world-frame RMS errors [m] and the share
    within `twip.experiment.metrics.WITHIN_RADIUS` [%] of the true state."""
    figures = {}
    for name, _ in R_HATS:
        r_hat = log.column(name)
        figures |= {f"{name}_final": float(r_hat[-1]), f"{name}_peak": float(np.max(r_hat)),
                    f"{name}_rate": growth_rate(log.time, r_hat)}
    e_x, e_y = world_position_errors(log.column("x_r"), log.column("y_r"), log.column("x"), log.column("y"))
    return figures | {"rms_e_x": rms(e_x), "rms_e_y": rms(e_y),
                      "within_pct": 100.0 * float(np.mean(np.hypot(e_x, e_y) <= WITHIN_RADIUS))}
