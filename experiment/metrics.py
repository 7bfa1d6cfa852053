"""The figures section 6 reports, measured on a run: position errors, share within 0.1 m, tilt range and
settling time, beside the paper's values (`PAPER_FIGURES`).

Error frame: the world frame, e_x = x_r - x, e_y = y_r - y (`twip.simulation.evaluation.kpi.world_position_errors`).
Section 6 speaks of the error "for x-direction" and "for y-direction", and UWB (42) measures the world
position X, Y; Fig. 15g,h plot those. The body-frame errors x_e, y_e of (33) (Table 7's) are given beside
them (``*_body`` keys). The share within 0.1 m uses the distance sqrt(e_x^2 + e_y^2), the same in both.

Whose position: section 6's errors are the vehicle's *recorded* position (UWB) against the reference, so
they carry the measurement error ("because there is a cm-level measure error ... the position tracking
errors cannot converge to zero"). Here a run gives both: `tracking_figures` of the true state (what the
vehicle did) and of the estimate (what the vehicle's log would show, the paper's kind of number); and
`estimation_errors`, the estimate against the truth.

Tilt settling time: the paper's "about 3.5 s" is read off a noisy trace, so the figure compared with it is
`settling_within` a band widened to the tilt's noise: the larger of 2 % of |theta(0) - theta_f| and
`NOISE_BAND_SIGMAS` standard deviations of the tilt over the second half of the run, held 1 s. Table 7's KPI,
`twip.simulation.evaluation.kpi.initial_settling_time` (the 2 % band alone), is given beside it: with noisy sensors it
is rarely reached (a 2 % band of a 1 deg initial tilt is 0.02 deg, inside the jitter noise gives the tilt).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..simulation import RunLog
from ..simulation.evaluation.kpi import (
    SETTLING_BAND,
    body_position_errors,
    cfi_pct,
    initial_settling_time,
    peak_abs,
    rms,
    settling_within,
    world_position_errors,
)

#: The radius of section 6's "more than 80% of all recorded horizontal points remain in a circle" [m].
WITHIN_RADIUS = 0.1
#: Width of the noise band of the tilt settling time, in standard deviations of the steady tilt.
NOISE_BAND_SIGMAS = 3.0


@dataclass(frozen=True)
class PaperFigure:
    """One figure section 6 reports.

    Attributes
    ----------
    key : str
        Its key in `tracking_figures`.
    label : str
    unit : str
    value : float
        The paper's number.
    claim : {"about", "more than", "within"}
        How the paper states it: "about" a value, "more than" a value, "within" +- a value.
    """

    key: str
    label: str
    unit: str
    value: float
    claim: str


#: Section 6's figures of the indoor experiment (Fig. 15).
PAPER_FIGURES = (
    PaperFigure("max_e_x", "max |e_x|", "m", 0.27, "about"),
    PaperFigure("max_e_y", "max |e_y|", "m", 0.23, "about"),
    PaperFigure("rms_e_x", "RMS e_x", "m", 0.1036, "about"),
    PaperFigure("rms_e_y", "RMS e_y", "m", 0.0841, "about"),
    PaperFigure("within_pct", f"share within {WITHIN_RADIUS:g} m", "%", 80.0, "more than"),
    PaperFigure("max_abs_tilt", "max |theta|", "deg", 1.5, "within"),
    PaperFigure("tilt_settling", "tilt settling time", "s", 3.5, "about"),
)
#: The keys of `tracking_figures` beyond the paper's.
OTHER_FIGURES = {
    "tilt_min": ("min theta", "deg"), "tilt_max": ("max theta", "deg"),
    "max_abs_tilt_settled": ("max |theta| after settling", "deg"),
    "tilt_settling_kpi": ("tilt settling time, Table 7's 2 % band", "s"),
    "tilt_band": ("the settling band of the tilt", "deg"),
    "max_e_x_body": ("max |x_e| (body frame)", "m"), "max_e_y_body": ("max |y_e| (body frame)", "m"),
    "rms_e_x_body": ("RMS x_e (body frame)", "m"), "rms_e_y_body": ("RMS y_e (body frame)", "m"),
    "cfi": ("CFI (41)", "%"),
}


def tilt_figures(time: np.ndarray, theta: np.ndarray) -> dict[str, float | None]:
    """Tilt range [deg] and settling times [s] of a tilt signal [rad] (module docstring)."""
    time, theta = np.asarray(time, dtype=float), np.asarray(theta, dtype=float)
    steady = theta[time >= time[0] + 0.5 * (time[-1] - time[0])]
    final = float(np.median(steady))
    band = max(SETTLING_BAND * abs(theta[0] - final), NOISE_BAND_SIGMAS * float(np.std(steady)))
    settled = settling_within(time, theta, final, band) if band > 0 else None
    after = theta[time >= settled] if settled is not None else np.array([])
    return {"tilt_min": math.degrees(theta.min()), "tilt_max": math.degrees(theta.max()),
            "max_abs_tilt": math.degrees(peak_abs(theta)),
            "tilt_settling": settled, "tilt_settling_kpi": initial_settling_time(time, theta),
            "tilt_band": math.degrees(band),
            "max_abs_tilt_settled": math.degrees(peak_abs(after)) if after.size else None}


def position_figures(time, x_r, y_r, x, y, delta) -> dict[str, float]:
    """Peak and RMS position errors in both frames [m], the share within `WITHIN_RADIUS` [%] and the CFI."""
    e_x, e_y = world_position_errors(x_r, y_r, x, y)
    x_e, y_e = body_position_errors(x_r, y_r, x, y, delta)
    return {"max_e_x": peak_abs(e_x), "max_e_y": peak_abs(e_y), "rms_e_x": rms(e_x), "rms_e_y": rms(e_y),
            "within_pct": 100.0 * float(np.mean(np.hypot(e_x, e_y) <= WITHIN_RADIUS)),
            "max_e_x_body": peak_abs(x_e), "max_e_y_body": peak_abs(y_e),
            "rms_e_x_body": rms(x_e), "rms_e_y_body": rms(y_e), "cfi": cfi_pct(time, e_x, e_y)}


def tracking_figures(log: RunLog, source: str = "state") -> dict[str, float | None]:
    """Every figure of `PAPER_FIGURES` and `OTHER_FIGURES` of a run.

    Parameters
    ----------
    log : RunLog
    source : {"state", "estimate"}
        The true state (what the vehicle did) or the observer's estimate (what it recorded).

    Returns
    -------
    dict of str to float or None
        None for a settling time that was not reached.
    """
    if source == "state":
        column = log.column
    elif source == "estimate":
        if log.estimate is None:
            raise ValueError("the run has no estimate (it ran without an observer)")
        def column(name):
            return log.column(f"{name}_hat")
    else:
        raise ValueError(f"source '{source}': expected state or estimate")
    figures = position_figures(log.time, log.column("x_r"), log.column("y_r"), column("x"), column("y"),
                               column("delta"))
    return figures | tilt_figures(log.time, column("theta"))


#: The state components `estimation_errors` reports, with their units.
ESTIMATED = {"x": "m", "y": "m", "delta": "rad", "v": "m/s", "omega": "rad/s", "theta": "rad",
             "theta_dot": "rad/s"}


def estimation_errors(log: RunLog) -> dict[str, float]:
    """RMS of x_hat - x per component of `ESTIMATED` (the heading's wrapped to (-pi, pi]), and the peak
    position error sqrt((x_hat - x)^2 + (y_hat - y)^2) as ``position_peak``."""
    if log.estimate is None:
        raise ValueError("the run has no estimate (it ran without an observer)")
    errors = {}
    for name in ESTIMATED:
        error = log.column(f"{name}_hat") - log.column(name)
        if name == "delta":
            error = np.angle(np.exp(1j * error))
        errors[name] = rms(error)
    errors["position_peak"] = float(np.max(np.hypot(log.column("x_hat") - log.column("x"),
                                                    log.column("y_hat") - log.column("y"))))
    return errors


def recorded_fixes(observer, sensors, params) -> np.ndarray:
    """(n, 3): t, x, y of every UWB fix an observer's sensors gave in a run: the closed form of eq. (42)'s
    layout (heights compensated, `uwb_closed_form`: the ``paper`` set's position) of each new set of
    ranges as the estimators got them, with the tilt and heading the observer estimated then; a set
    without all three of A0-A2 gives no fix. Empty for an observer without sensors."""
    log = getattr(observer, "log", None)
    if log is None or not log.ranges:
        return np.zeros((0, 3))
    rows = log.arrays()
    new = np.any(np.isfinite(rows["ranges"]), axis=1)
    x_hat = rows["x_hat"]
    return fixes_of_ranges(np.column_stack([rows["t"], rows["ranges"], x_hat[:, 6], x_hat[:, 2]])[new],
                           x_hat[0][[0, 1]], sensors, params)


def fixes_of_ranges(updates: np.ndarray, start: np.ndarray, sensors, params) -> np.ndarray:
    """`recorded_fixes` of a run's range updates ((n, 7): t, the four ranges, the estimated tilt and
    heading then; `twip.simulation.loop.loop_run.LoopLog.uwb`), the closed form starting from `start`."""
    from ..simulation.sensing.observers import estimator_function, sanitized_ranges

    anchors = np.array(sensors.uwb.anchors, dtype=float).reshape(-1)[:9]
    tag = (sensors.uwb.tag_height, params.values["r"])
    closed_form = estimator_function("uwb_closed_form")
    out, previous = [], np.asarray(start, dtype=float)
    for t, *ranges, theta_hat, delta_hat in np.asarray(updates, dtype=float):
        clean, valid = sanitized_ranges(np.asarray(ranges, dtype=float))
        if not np.all(valid[:3] > 0):
            continue
        position, _ = closed_form(clean[:3], valid[:3], anchors, tag, (theta_hat, delta_hat), previous)
        previous = position
        out.append((t, *position))
    return np.array(out).reshape(-1, 3)


def recorded_figures(fixes: np.ndarray, reference) -> dict[str, float | None]:
    """The position figures of `PAPER_FIGURES` of the recorded fixes (`recorded_fixes`) against the
    reference at their times: what a log of the tag's positions shows, the paper's kind of number."""
    keys = ("max_e_x", "max_e_y", "rms_e_x", "rms_e_y", "within_pct")
    if not len(fixes):
        return dict.fromkeys(keys)
    r = np.array([reference(t) for t in fixes[:, 0]])
    e_x, e_y = r[:, 0] - fixes[:, 1], r[:, 1] - fixes[:, 2]
    return {"max_e_x": peak_abs(e_x), "max_e_y": peak_abs(e_y), "rms_e_x": rms(e_x), "rms_e_y": rms(e_y),
            "within_pct": 100.0 * float(np.mean(np.hypot(e_x, e_y) <= WITHIN_RADIUS))}


def torque_chatter(log: RunLog, window: float = 0.02) -> float:
    """RMS of the wheel torques less their centred moving average over `window` [s] (an odd number of
    samples), over the run's second half [N m]: the part of the torque that switches faster than the
    vehicle moves."""
    torques = np.asarray(log.torques, dtype=float)
    if len(torques) < 4:
        return float("nan")
    period = float(log.time[1] - log.time[0])
    n = 2 * max(1, int(round(window / period))) // 2 + 1   # odd: a centred average, exact on a ramp
    half = torques[len(torques) // 2:]
    if len(half) <= n:
        return float("nan")
    kernel = np.ones(n) / n
    smooth = np.stack([np.convolve(half[:, i], kernel, mode="same") for i in range(half.shape[1])], axis=1)
    inner = slice(n, len(half) - n) if len(half) > 2 * n else slice(None)
    return float(np.sqrt(np.mean((half - smooth)[inner] ** 2)))
