"""Theorems 1 and 2 (super-twisting): the gain inequality, and the disturbance each loop sees along
simulated runs against the bound L that the gains admit; reaching time of each surface.

Along a run of the 2-SMC inner loop (``control_stw_direct``) each surface obeys
s_dot = -k_a |s|^(1/2) sign(s) + v + d, with d the lumped disturbance: what the plant does that the
controller's nominal model does not predict (model error, the mass step, zero-order hold). d is
measured independently of the law (`twip.verify.surface_dynamics`): the surface's rate from the log
minus the rate the nominal model gives for the torques the wheels got, so a law whose switching
terms are not (12)/(17) shows as a surface that is not held, not as a larger d. Its rate is taken
over `RATE_WINDOW_PERIODS`: the period-to-period switching of the discrete law adds a rate the
continuous theorem does not have; the window averages it and keeps changes slower than the window.

The theorems' hypothesis is |d_dot| <= L and the torque applied (no limit holding it); their
conclusion, the surface reached in finite time and held. The check fails when the gains violate the
inequality (`gain_check`), when a run within the hypothesis throughout does not reach and hold its
surface, and when a run falls: a run of the vehicle as specified always, a model-error probe unless
it left the hypothesis first (the report says when and how).
"""

from __future__ import annotations

import math

import numpy as np

from .check import Check
from .lyapunov import super_twisting_lipschitz_bound
from .surface_dynamics import surface_uncertainties
from .verify_runs import fall_finding

#: Window of the disturbance-rate estimate: 20 control periods (20 ms at 1 kHz).
RATE_WINDOW_PERIODS = 20
#: Samples within this time of t = 0 or of a mass step are left out of the rate (the step makes d
#: jump, which no Lipschitz bound covers; the first period's sigma/z initialisation too).
EXCLUDED_AFTER_EVENT = 0.05
#: A surface is "held" once |s| stays below this: the discrete super-twisting holds |s| to
#: O(dt^2 (k_b + L)) ~ 1e-5, the 2-RASMC's -r_hat sgn(sigma) to O(dt r_hat) ~ 5e-3 (seen on the
#: shipped runs); surfaces that are not held stay at 1 to 5.
HELD_BAND = 1e-2

LOOPS = {"s_1": ("k_1", "k_2", "v_1", "v_3", "sigma_1", "r_hat1"),
         "S": ("k_3", "k_4", "v_2", "v_4", "sigma_2", "r_hat2")}


def gain_bounds(sliding: dict) -> dict[str, float]:
    """L admitted by each loop's gains (NaN when k_a <= 2)."""
    return {surface: super_twisting_lipschitz_bound(sliding[a], sliding[b])
            for surface, (a, b, *_) in LOOPS.items()}


def lumped_disturbance(vrun, surface: str, sliding: dict, dt: float):
    """(time, d, limited) of one loop of a verification run: `surface_dynamics.surface_uncertainties`
    with the run's nominal model."""
    model = vrun.spec.nominal_model
    found = surface_uncertainties(vrun.log, sliding, dt, vrun.nominal, model)[surface]
    return found.time, found.a, found.limited


def windowed_rate(time, d, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, |d_dot|): the rate of d's mean over `RATE_WINDOW_PERIODS`, against the window's centre."""
    w = RATE_WINDOW_PERIODS
    if len(d) < 3 * w:
        return np.zeros(0), np.zeros(0)
    mean = np.convolve(d, np.ones(w) / w, mode="valid")
    rate = np.abs(mean[w:] - mean[:-w]) / (w * dt)
    return time[w: w + len(rate)], rate


def _kept(t, events, dt):
    keep = t > EXCLUDED_AFTER_EVENT
    for event in events:
        keep &= np.abs(t - event) > EXCLUDED_AFTER_EVENT + RATE_WINDOW_PERIODS * dt
    return keep


def disturbance_rate(time, d, dt: float, events=()) -> tuple[float, float | None]:
    """(largest windowed |d_dot|, its time), leaving out `EXCLUDED_AFTER_EVENT` after t = 0 and
    after each event."""
    t, rate = windowed_rate(time, d, dt)
    if not len(t):
        return float("nan"), None
    keep = _kept(t, events, dt)
    if not keep.any():
        return float("nan"), None
    i = int(np.argmax(np.where(keep, rate, -1)))
    return float(rate[i]), float(t[i])


def left_hypothesis(time, d, limited, dt: float, bound: float, events=()) -> tuple[float | None, str]:
    """(first time the run leaves the theorems' hypothesis, how): the windowed |d_dot| above `bound`
    or a wheel torque held by a limit; (None, "") when it never does."""
    t, rate = windowed_rate(time, d, dt)
    candidates = []
    if len(t) and not math.isnan(bound):
        above = _kept(t, events, dt) & (rate > bound)
        if above.any():
            i = int(np.argmax(above))
            candidates.append((float(t[i]), f"|d_dot| {rate[i]:.3g} > L = {bound:.3g}"))
    if np.any(limited):
        i = int(np.argmax(limited))
        candidates.append((float(time[i]), "a wheel torque held by its limit"))
    return min(candidates) if candidates else (None, "")


def reaching(time, s, start: float = 0.0, end: float | None = None) -> float | None:
    """First time in [start, end) after which |s| stays below HELD_BAND until `end`; None if never."""
    window = (time >= start) & (time < (end if end is not None else np.inf))
    t, outside = time[window], np.abs(s[window]) >= HELD_BAND
    if not len(t):
        return None
    if not outside.any():
        return float(t[0])
    last = int(np.nonzero(outside)[0][-1])
    return float(t[last + 1]) if last + 1 < len(t) else None


def gain_check(inputs) -> Check:
    """The ``theorem-1-2-gains`` check: each super-twisting loop's k_1 > 2 and the L its k_2 admits."""
    s = inputs.control.gains["sliding"]
    bounds = gain_bounds(s)
    problems = []
    for surface, (a, b, *_) in LOOPS.items():
        if s[a] <= 2:
            problems.append(f"{a} = {s[a]:g} <= 2 (Theorems 1-2 need {a} > 2)")
        elif bounds[surface] == 0:
            need = s[a] ** 3 / (s[a] * (4 * s[a] - 8))
            problems.append(f"{b} = {s[b]:g} admits no disturbance rate (needs {b} > {need:.4g} even for L = 0)")
    lines = ["| loop | gains | L admitted |", "|---|---|---|"] + [
        f"| {surface} | {a} = {s[a]:g}, {b} = {s[b]:g} | {bounds[surface]:.4g} |"
        for surface, (a, b, *_) in LOOPS.items()] + ["", "L is the largest rate with k_b > (k_a^3 + (4 k_a - 8) "
                                                      "L^2) / (k_a (4 k_a - 8)) (NaN: k_a <= 2)."]
    lines += [f"- **{p}**" for p in problems]
    summary = "; ".join(problems) if problems else ", ".join(f"L({k}) = {v:.4g}" for k, v in bounds.items())
    return Check("super-twisting-gains", "Theorems 1-2: the gain inequality", not problems, summary, lines,
                 {k: (None if math.isnan(v) else v) for k, v in bounds.items()}, kind="hypothesis")


def runs_check(inputs, runs) -> Check:
    """The ``super-twisting-runs`` check over the 2-SMC runs (``stw/*``): the windowed disturbance
    rate against L, reaching times, and falls (module docstring)."""
    s, dt = inputs.control.gains["sliding"], inputs.control.dt
    bounds = gain_bounds(s)
    lines = ["| run | loop | max \\|d\\| | max \\|d_dot\\| (20 ms window) at t | L | within L | reached at "
             "| after the step | left the hypothesis at |", "|---|---|---|---|---|---|---|---|---|"]
    numbers, contradictions, notes = {}, [], []
    for name, vrun in runs.items():
        if not name.startswith("stw/"):
            continue
        log = vrun.log
        step = vrun.run.mass_step[0] if vrun.run.mass_step and vrun.run.mass_step[0] > 0 else None
        events = () if step is None else (step,)
        left = []
        for surface in LOOPS:
            t, d, limited = lumped_disturbance(vrun, surface, s, dt)
            keep = t > EXCLUDED_AFTER_EVENT
            rate, at = disturbance_rate(t, d, dt, events)
            within = bool(rate <= bounds[surface]) if not math.isnan(bounds[surface]) else False
            left_at, why = left_hypothesis(t, d, limited, dt, bounds[surface], events)
            left.append((left_at, f"{surface}: {why}") if left_at is not None else (None, ""))
            reached = reaching(log.time, log.column(surface), 0.0, step)
            again = reaching(log.time, log.column(surface), step) if step is not None else None
            held = reached is not None and (step is None or again is not None) and not log.failed
            if left_at is None and not held and not log.failed:
                contradictions.append(f"{name} {surface}: within the hypothesis throughout, surface not held")
            at_text = "" if at is None else f" at {at:.3g} s"
            first = f"{reached:.3g} s" if reached is not None else "**never**"
            after = f"{again - step:.3g} s" if again is not None else ("-" if step is None else "**never**")
            peak = float(np.abs(d[keep]).max()) if keep.any() else float("nan")
            lines.append(f"| {name} | {surface} | {peak:.3g} | {rate:.3g}{at_text} | "
                         f"{bounds[surface]:.3g} | {'yes' if within else 'no'} | {first} | {after} | "
                         f"{'-' if left_at is None else f'{left_at:.3g} s ({why})'} |")
            numbers[f"{name}: {surface}"] = {"max_abs_d": peak, "max_rate": rate,
                                            "rate_at": at, "L": bounds[surface], "within_L": within,
                                            "reached_at": reached, "reached_after_step": again,
                                            "left_hypothesis_at": left_at, "failed_at": log.failed_at}
        first_left = min((entry for entry in left if entry[0] is not None), default=(None, ""))
        problem, note = fall_finding(vrun, *first_left)
        contradictions += [problem] if problem else []
        notes += [note] if note else []
    lines += ["", f"d is measured against the nominal model (`twip.verify.surface_dynamics`), not against the "
              f"law's own equations; its rate over {RATE_WINDOW_PERIODS} periods, "
              f"{EXCLUDED_AFTER_EVENT:g} s after t = 0 and around a mass step left out. "
              f"Held: |s| < {HELD_BAND:g} from then on. "
              "The paper gives no bound on the reaching time; the measured times are the finding. A run "
              "beyond L, or with a torque held by a limit, has left the theorem's hypothesis (the conditions "
              "are sufficient); a run within it throughout whose surface is not held contradicts it, and a "
              "fall fails the check unless a probe left the hypothesis before it."]
    lines += [f"- {n}" for n in notes] + [f"- **{c}**" for c in contradictions]
    beyond = [k for k, v in numbers.items() if not v["within_L"]]
    summary = "; ".join(contradictions) if contradictions else (
        f"{len(numbers) - len(beyond)} of {len(numbers)} loop-runs within L; beyond L: {', '.join(beyond) or 'none'}"
        + (f"; {'; '.join(notes)}" if notes else ""))
    return Check("super-twisting-runs", "Theorems 1-2 along runs: disturbance rate and reaching time",
                 not contradictions, summary, lines, numbers, kind="conclusion")
