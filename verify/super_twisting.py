"""Theorems 1 and 2 (super-twisting): the gain inequality, and the disturbance each loop sees along
simulated runs against the bound L that the gains admit; reaching time of each surface.

Along a run of the 2-SMC inner loop (``control_stw_direct``) each surface obeys
s_dot = -k_a |s|^(1/2) sign(s) + v + d with v the integrator of (12)/(17) and d the lumped
disturbance: whatever the nominal model's equivalent control leaves (model error, the mass step,
zero-order hold). From the log, at every control period, d_n = (s_{n+1} - s_n) / dt - u_n with
u_n = -k_a |s_n|^(1/2) sign(s_n) + v_n (v_n the integrator the step used). Its rate is taken
over `RATE_WINDOW`: the period-to-period switching of the discrete law adds a rate the continuous
theorem does not have; the window averages it and keeps changes slower than 1 / RATE_WINDOW.
The theorems are sufficient conditions: a surface may be held beyond L. The check fails when the
gains violate the inequality, or when a run within L does not reach and hold its surface.
"""

from __future__ import annotations

import math

import numpy as np

from .check import Check
from .lyapunov import super_twisting_lipschitz_bound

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


def lumped_disturbance(log, surface: str, sliding: dict, dt: float, with_compensation: bool = False):
    """(time, d) of one loop from a log with one row per control period."""
    gain, _, v_stw, v_rasmc, sigma, r_hat = LOOPS[surface]
    s = log.column(surface)
    v = log.column(v_rasmc if with_compensation else v_stw)
    used = np.concatenate([[0.0], v[:-1]])
    u = -sliding[gain] * np.sqrt(np.abs(s)) * np.sign(s) + used
    if with_compensation:   # 2-RASMC: s_dot = tau_nom + tau_com + d, tau_com = -r_hat sgn(sigma)
        r = np.concatenate([[0.0], log.column(r_hat)[:-1]])
        u = u - r * np.sign(log.column(sigma))
    return log.time[:-1], np.diff(s) / dt - u[:-1]


def disturbance_rate(time, d, dt: float, events=()) -> tuple[float, float | None]:
    """(largest windowed |d_dot|, its time), leaving out `EXCLUDED_AFTER_EVENT` after t = 0 and
    after each event."""
    w = RATE_WINDOW_PERIODS
    if len(d) < 3 * w:
        return float("nan"), None
    mean = np.convolve(d, np.ones(w) / w, mode="valid")
    rate = (mean[w:] - mean[:-w]) / (w * dt)
    t = time[w // 2 + w // 2: w // 2 + w // 2 + len(rate)]
    keep = t > EXCLUDED_AFTER_EVENT
    for event in events:
        keep &= np.abs(t - event) > EXCLUDED_AFTER_EVENT + w * dt
    if not keep.any():
        return float("nan"), None
    i = int(np.argmax(np.where(keep, np.abs(rate), -1)))
    return float(abs(rate[i])), float(t[i])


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
                 {k: (None if math.isnan(v) else v) for k, v in bounds.items()})


def runs_check(inputs, runs) -> Check:
    """The 2-SMC runs (``stw/*``): windowed disturbance rate against L, and reaching times."""
    s, dt = inputs.control.gains["sliding"], inputs.control.dt
    bounds = gain_bounds(s)
    lines = ["| run | loop | max \\|d\\| | max \\|d_dot\\| (20 ms window) at t | L | within L | reached at "
             "| after the step |", "|---|---|---|---|---|---|---|---|"]
    numbers, contradictions = {}, []
    for name, vrun in runs.items():
        if not name.startswith("stw/"):
            continue
        log = vrun.log
        step = vrun.run.mass_step[0] if vrun.run.mass_step and vrun.run.mass_step[0] > 0 else None
        for surface in LOOPS:
            t, d = lumped_disturbance(log, surface, s, dt)
            keep = t > EXCLUDED_AFTER_EVENT
            rate, at = disturbance_rate(t, d, dt, () if step is None else (step,))
            within = bool(rate <= bounds[surface]) if not math.isnan(bounds[surface]) else False
            reached = reaching(log.time, log.column(surface), 0.0, step)
            again = reaching(log.time, log.column(surface), step) if step is not None else None
            held = reached is not None and (step is None or again is not None) and not log.failed
            if within and not held:
                contradictions.append(f"{name} {surface}")
            at_text = "" if at is None else f" at {at:.3g} s"
            first = f"{reached:.3g} s" if reached is not None else "**never**"
            after = f"{again - step:.3g} s" if again is not None else ("-" if step is None else "**never**")
            lines.append(f"| {name} | {surface} | {np.abs(d[keep]).max():.3g} | {rate:.3g}{at_text} | "
                         f"{bounds[surface]:.3g} | {'yes' if within else 'no'} | {first} | {after} |")
            numbers[f"{name}: {surface}"] = {"max_abs_d": float(np.abs(d[keep]).max()), "max_rate": rate,
                                            "rate_at": at, "L": bounds[surface], "within_L": within,
                                            "reached_at": reached, "reached_after_step": again}
    lines += ["", f"d from the log at every period; its rate over {RATE_WINDOW_PERIODS} periods, "
              f"{EXCLUDED_AFTER_EVENT:g} s after t = 0 and around a mass step left out. "
              f"Held: |s| < {HELD_BAND:g} from then on. "
              "The paper gives no bound on the reaching time; the measured times are the finding. A run "
              "beyond L is outside the theorem (the conditions are sufficient); a run within L whose surface "
              "is not held contradicts it and fails the check."]
    beyond = [k for k, v in numbers.items() if not v["within_L"]]
    summary = (f"{len(numbers) - len(beyond)} of {len(numbers)} loop-runs within L; beyond L: "
               f"{', '.join(beyond) or 'none'}") if not contradictions else \
        f"within L but surface not held: {', '.join(contradictions)}"
    return Check("super-twisting-runs", "Theorems 1-2 along runs: disturbance rate and reaching time",
                 not contradictions, summary, lines, numbers)
