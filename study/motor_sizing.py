"""The motor a controller needs: its torque-speed demand against a DC gearmotor's line.

A voltage-limited DC gearmotor (`twip.derivation.dc_motor`) gives at shaft speed w (relative to the
body) any torque in [T_s (-1 - w / w_0), T_s (1 - w / w_0)], T_s the stall torque and w_0 the no-load
speed; the drive may clip it further to +-torque_limit. A demand (w, tau) is *motoring* when tau
and w have the same sign (the motor must push against its back-EMF: T_s (1 - |w| / w_0) >= |tau|),
*braking* otherwise (T_s (1 + |w| / w_0) >= |tau|). A run's demand is the law's torque per wheel
before any limit (diag tau_v, tau_omega: tau_l = (tau_v - tau_omega) / 2, tau_r = (tau_v + tau_omega) /
2) at the measured shaft speeds.

`envelope` gives a run's margin to a given line and the first time the demand crosses it;
`required_motor` the lines that cover a demand: the least no-load speed (the peak motoring speed),
the stall torque each no-load speed needs, the line of least power T_s w_0 / 4, and the gear ratios
of one motor family (T_s proportional to the ratio N, w_0 inversely: the shipped gearmotor's
datasheet point scaled, gearbox efficiency taken as equal across ratios) that cover it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..simulation.evaluation.traction import wheel_speeds

#: Gear ratios of the Pololu 37D metal gearmotor line (12 V), the family the shipped motor is from.
POLOLU_37D_RATIOS = (4.4, 6.3, 10.0, 18.75, 30.0, 50.0, 70.0, 100.0, 131.25, 150.0)


def demand(log, plant_parameters) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, shaft speeds (n, 2), demanded torques (n, 2)) of a run's log, left and right wheel."""
    speeds = wheel_speeds(log.state, plant_parameters)
    tau_v, tau_omega = log.column("tau_v"), log.column("tau_omega")
    torques = np.stack([(tau_v - tau_omega) / 2, (tau_v + tau_omega) / 2], axis=1)
    return log.time, speeds, torques


def reach(speeds: np.ndarray, stall_torque: float, no_load_speed: float,
          torque_limit: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """(lowest, highest) torque the line gives at `speeds` (stall_torque inf or 0: no motor line)."""
    if not (0 < stall_torque < math.inf) or not no_load_speed > 0:
        high = np.full(np.shape(speeds), math.inf)
        low = -high
    else:
        free = -stall_torque * np.asarray(speeds) / no_load_speed
        low, high = free - stall_torque, free + stall_torque
    limit = torque_limit if torque_limit and torque_limit > 0 else math.inf
    return np.maximum(low, -limit), np.minimum(high, limit)


@dataclass(frozen=True)
class Envelope:
    """A run's demand against a motor line.

    Attributes
    ----------
    margin : float
        The smallest distance of a demanded torque inside its reach [N m]; negative: crossed.
    margin_at : float
        When [s].
    first_crossing : float or None
        The first time a demand lay outside the reach [s].
    share_outside : float
        Share of the logged samples with a demand outside it.
    peak_speed, peak_torque : float
        max |w| [rad/s], max |tau| [N m] of the demand.
    """

    margin: float
    margin_at: float
    first_crossing: float | None
    share_outside: float
    peak_speed: float
    peak_torque: float


def envelope(time, speeds, torques, stall_torque: float, no_load_speed: float,
             torque_limit: float = math.inf) -> Envelope:
    """The demand (`demand`) against the line (`reach`)."""
    low, high = reach(speeds, stall_torque, no_load_speed, torque_limit)
    margin = np.minimum(high - torques, torques - low).min(axis=1)
    if not len(margin):
        return Envelope(math.nan, math.nan, None, 0.0, math.nan, math.nan)
    outside = margin < 0
    i = int(np.argmin(margin))
    return Envelope(float(margin[i]), float(time[i]), float(time[int(np.argmax(outside))]) if outside.any() else None,
                    float(outside.mean()), float(np.abs(speeds).max()), float(np.abs(torques).max()))


def stall_needed(speeds, torques, no_load_speed: float) -> float:
    """The least stall torque whose line with `no_load_speed` covers every demand [N m] (inf when a
    motoring demand is at or beyond that no-load speed)."""
    w, tau = np.abs(np.ravel(speeds)), np.abs(np.ravel(torques))
    motoring = np.ravel(speeds) * np.ravel(torques) > 0
    factor = np.where(motoring, 1 - w / no_load_speed, 1 + w / no_load_speed)
    if np.any(motoring & (factor <= 0) & (tau > 0)):
        return math.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.where(tau > 0, tau / factor, 0.0)
    return float(need.max()) if need.size else 0.0


@dataclass(frozen=True)
class Requirement:
    """The motor lines that cover a demand.

    Attributes
    ----------
    peak_speed, peak_torque : float
        max |w| [rad/s] and max |tau| [N m] of the demand.
    least_no_load_speed : float
        The largest motoring |w|: a line needs a no-load speed above it [rad/s].
    least_power : (float, float)
        (w_0, T_s) of the covering line with the least T_s w_0 (4 times the motor's peak power).
    stall_at : dict of float to float
        No-load speed -> the stall torque it needs.
    ratios : tuple of float
        The gear ratios of `POLOLU_37D_RATIOS` whose scaled line covers the demand (with the given
        reference motor).
    ratio_range : (float, float) or None
        The continuous range of ratios that covers it (None: none does).
    """

    peak_speed: float
    peak_torque: float
    least_no_load_speed: float
    least_power: tuple[float, float]
    stall_at: dict
    ratios: tuple[float, ...]
    ratio_range: tuple[float, float] | None


def required_motor(speeds, torques, no_load_speeds=(), reference=None, ratios=POLOLU_37D_RATIOS) -> Requirement:
    """`Requirement` of a demand (`demand`'s speeds and torques, any shape alike).

    Parameters
    ----------
    speeds, torques : array_like
    no_load_speeds : sequence of float
        Where to give the stall torque needed (`Requirement.stall_at`).
    reference : (ratio, stall_torque, no_load_speed), optional
        A motor of the family the ratios scale (default: none, no ratios).
    ratios : sequence of float
    """
    w, tau = np.ravel(speeds), np.ravel(torques)
    motoring = w * tau > 0
    least = float(np.abs(w[motoring]).max()) if motoring.any() else 0.0
    peak_speed = float(np.abs(w).max()) if w.size else 0.0
    grid = np.geomspace(max(least, 1e-3) * 1.0001, max(least, 1e-3) * 20, 400)
    power = np.array([g * stall_needed(w, tau, g) for g in grid])
    best = int(np.argmin(power))
    stall_at = {float(g): stall_needed(w, tau, g) for g in no_load_speeds}
    found, span = (), None
    if reference is not None:
        n_ref, t_ref, w_ref = reference

        def covers(n):
            return t_ref * n / n_ref >= stall_needed(w, tau, w_ref * n_ref / n)

        found = tuple(n for n in ratios if covers(n))
        fine = [n for n in np.geomspace(1.0, 200.0, 800) if covers(n)]
        span = (float(min(fine)), float(max(fine))) if fine else None
    return Requirement(peak_speed, float(np.abs(tau).max()) if tau.size else 0.0, least,
                       (float(grid[best]), float(power[best] / grid[best])), stall_at, found, span)
