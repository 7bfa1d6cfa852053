"""Key performance indicators of Table 7: overshoot, settling time and the CFI of eq. (41), with the
position errors in both frames, peak and RMS values, the same-side excursion and the settling of the
initial transient.

The paper defines neither the overshoot's base nor the settling band; here, for a signal e(t) that
starts at e(0) and settles to a final value e_f (the median of its last 5 % of samples):

- overshoot = the largest excursion beyond e_f on the side opposite to e(0), as a percentage of
  |e(0) - e_f|; 0 when the signal never crosses e_f;
- peak excursion = the largest excursion beyond e(0) on the same side as e(0), as a percentage of
  |e(0) - e_f|; 0 when the signal never moves further away than it started. The overshoot (the
  textbook one: past the final value) misses a first swing away from e_f, as the tilt's when the
  vehicle leans to accelerate; that swing is not an overshoot, so it is a KPI of its own, reported
  beside the overshoot rather than folded into it;
- settling time = the last time |e(t) - e_f| exceeds 2 % of |e(0) - e_f| (0 if it never does);
  None when the signal has not settled: the band is still left in the last 5 % of the run;
- initial settling time = the first time after which |e(t) - e_f| stays within that band for a hold
  time (1 s by default): the end of the initial transient, what the paper evidently timed (its
  settling times of 1-7 s on runs that go on being disturbed by the trajectory); None when the band
  is never held that long;
- CFI (41) = (1 - mean of d*) x 100 %, d = sqrt(e_x^2 + e_y^2) sampled every 0.05 s, d* its
  min-max normalisation over the run; d is the same in either frame.

Position errors: x_e, y_e of (33) are in the body frame (`body_position_errors`); the paper's
figures more likely show the world-frame errors x_r - x, y_r - y (`world_position_errors`).
"""

from __future__ import annotations

import numpy as np

#: Fraction of the initial deviation that bounds the settling band.
SETTLING_BAND = 0.02
#: Fraction of the run, at its end, over which the final value is taken.
FINAL_WINDOW = 0.05
#: Sample period of the CFI (41) [s].
CFI_PERIOD = 0.05
#: How long the initial settling time asks the signal to stay in the band [s].
SETTLING_HOLD = 1.0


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


def peak_excursion_pct(time: np.ndarray, e: np.ndarray) -> float:
    """Largest excursion of e(t) beyond e(0) on the side of e(0), in % of |e(0) - e_f| (NaN if that is 0).

    Parameters
    ----------
    time : ndarray
        Sample times [s] (unused; for the signature of the other KPIs).
    e : ndarray
        The signal.

    Returns
    -------
    float
        max(0, max over t of (e(t) - e_f) sign(e(0) - e_f) - |e(0) - e_f|) / |e(0) - e_f| x 100.
    """
    e = np.asarray(e, dtype=float)
    final = _final_value(e)
    initial = e[0] - final
    if initial == 0:
        return float("nan")
    away = (e - final) * np.sign(initial)
    return float(max(0.0, away.max() - abs(initial)) / abs(initial) * 100.0)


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


def initial_settling_time(time: np.ndarray, e: np.ndarray, hold: float = SETTLING_HOLD) -> float | None:
    """First time after which e(t) stays in the settling band for `hold` seconds.

    The band is the one of `settling_time` (2 % of |e(0) - e_f| about e_f). A stay counts from its
    first sample inside to its last, so it must span at least `hold`.

    Parameters
    ----------
    time : ndarray
        Sample times [s], increasing.
    e : ndarray
        The signal.
    hold : float, optional
        [s], default `SETTLING_HOLD`.

    Returns
    -------
    float or None
        The time of the first sample of the first stay that long; None when there is none.
    """
    e = np.asarray(e, dtype=float)
    final = _final_value(e)
    return settling_within(time, e, final, SETTLING_BAND * abs(e[0] - final), hold)


def settling_within(time: np.ndarray, e: np.ndarray, final: float, band: float,
                    hold: float = SETTLING_HOLD) -> float | None:
    """First time after which |e(t) - final| <= band for at least `hold` seconds (a stay counts from
    its first sample inside to its last).

    Parameters
    ----------
    time : ndarray
        Sample times [s], increasing.
    e : ndarray
        The signal.
    final : float
        Its final value.
    band : float
        Half-width of the band.
    hold : float, optional
        [s], default `SETTLING_HOLD`.

    Returns
    -------
    float or None
        The time of the first sample of the first stay that long; None when there is none.
    """
    time, e = np.asarray(time, dtype=float), np.asarray(e, dtype=float)
    inside = np.abs(e - final) <= band
    edges = np.diff(np.concatenate(([0], inside.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1   # first, last sample of each stay
    long_enough = np.flatnonzero(time[ends] - time[starts] >= hold)
    return float(time[starts[long_enough[0]]]) if long_enough.size else None


def peak_abs(e: np.ndarray) -> float:
    """max |e(t)| of a signal."""
    return float(np.max(np.abs(np.asarray(e, dtype=float))))


def rms(e: np.ndarray) -> float:
    """Root mean square of a uniformly sampled signal, sqrt(mean(e^2))."""
    e = np.asarray(e, dtype=float)
    return float(np.sqrt(np.mean(e * e)))


def world_position_errors(x_r: np.ndarray, y_r: np.ndarray, x: np.ndarray, y: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
    """World-frame position errors e_x = x_r - x, e_y = y_r - y [m]."""
    return np.asarray(x_r, dtype=float) - x, np.asarray(y_r, dtype=float) - y


def body_position_errors(x_r: np.ndarray, y_r: np.ndarray, x: np.ndarray, y: np.ndarray, delta: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame position errors x_e, y_e of (33): the world-frame ones turned by -delta [m]."""
    e_x, e_y = world_position_errors(x_r, y_r, x, y)
    c, s = np.cos(delta), np.sin(delta)
    return c * e_x + s * e_y, -s * e_x + c * e_y   # (33)


def cfi_pct(time: np.ndarray, e_x: np.ndarray, e_y: np.ndarray) -> float:
    """Coincidence factor indicator (41) of a run's position errors."""
    time = np.asarray(time, dtype=float)
    samples = np.arange(time[0], time[-1] + 1e-9, CFI_PERIOD)
    d = np.hypot(np.interp(samples, time, e_x), np.interp(samples, time, e_y))
    spread = d.max() - d.min()
    normalised = (d - d.min()) / spread if spread > 0 else np.zeros_like(d)
    return float((1.0 - normalised.mean()) * 100.0)
