"""Key performance indicators of Table 7: overshoot, settling time and the CFI of eq. (41).

The paper defines neither the overshoot's base nor the settling band; here, for a signal e(t) that
starts at e(0) and settles to a final value e_f (the median of its last 5 % of samples):

- overshoot = the largest excursion beyond e_f on the side opposite to e(0), as a percentage of
  |e(0) - e_f|; 0 when the signal never crosses e_f;
- settling time = the last time |e(t) - e_f| exceeds 2 % of |e(0) - e_f| (0 if it never does);
  None when the signal has not settled: the band is still left in the last 5 % of the run;
- CFI (41) = (1 - mean of d*) x 100 %, d = sqrt(e_x^2 + e_y^2) sampled every 0.05 s, d* its
  min-max normalisation over the run.
"""

from __future__ import annotations

import numpy as np

#: Fraction of the initial deviation that bounds the settling band.
SETTLING_BAND = 0.02
#: Fraction of the run, at its end, over which the final value is taken.
FINAL_WINDOW = 0.05
#: Sample period of the CFI (41) [s].
CFI_PERIOD = 0.05


def _final_value(e: np.ndarray) -> float:
    window = max(1, int(round(FINAL_WINDOW * len(e))))
    return float(np.median(e[-window:]))


def overshoot_pct(time: np.ndarray, e: np.ndarray) -> float:
    """Overshoot of e(t) past its final value, in % of the initial deviation (NaN if that is 0)."""
    e = np.asarray(e, dtype=float)
    final = _final_value(e)
    initial = e[0] - final
    if initial == 0:
        return float("nan")
    beyond = -(e - final) * np.sign(initial)
    return float(max(0.0, beyond.max()) / abs(initial) * 100.0)


def settling_time(time: np.ndarray, e: np.ndarray) -> float | None:
    """Last time e(t) leaves the band around its final value (see the module docstring)."""
    time, e = np.asarray(time, dtype=float), np.asarray(e, dtype=float)
    final = _final_value(e)
    band = SETTLING_BAND * abs(e[0] - final)
    outside = np.flatnonzero(np.abs(e - final) > band)
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last >= len(e) - max(1, int(round(FINAL_WINDOW * len(e)))):
        return None
    return float(time[min(last + 1, len(time) - 1)])


def cfi_pct(time: np.ndarray, e_x: np.ndarray, e_y: np.ndarray) -> float:
    """Coincidence factor indicator (41) of a run's position errors."""
    time = np.asarray(time, dtype=float)
    samples = np.arange(time[0], time[-1] + 1e-9, CFI_PERIOD)
    d = np.hypot(np.interp(samples, time, e_x), np.interp(samples, time, e_y))
    spread = d.max() - d.min()
    normalised = (d - d.min()) / spread if spread > 0 else np.zeros_like(d)
    return float((1.0 - normalised.mean()) * 100.0)
