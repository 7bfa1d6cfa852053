"""Theorems 3 and 4 (2-RASMC adaptive compensation) along the runs of ``control_rasmc_direct``.

Theorem 3: with the compensation tau_com = -r_hat sgn(sigma) (26) and the adaptation (27), sigma of
(24) reaches zero in finite time; Theorem 4: S (and s_1) then reach zero and the states converge.
Its proof, (29): V_dot <= -|sigma| (r - |a|) with a the total uncertainty of (25), sigma_dot = a +
tau_com.

The uncertainty a is measured independently of the law (`twip.verify.surface_dynamics`): the
surface's measured rate less what the controller's nominal model predicts for the torques the wheels
got. (Defining a from the log as sigma_dot + r_hat sgn(sigma) makes (29) an identity, true for any
sigma; it is kept only as the implementation check `adaptive-implementation`.) With that a, the
discrete form of (29) is a statement the run can contradict: wherever the hypothesis holds in a
period (r_hat > |a|, the torque applied, no limit holding it),

    |sigma_{n+1}| <= max(|sigma_n| - dt (r_hat_n - |a_n|), dt (r_hat_n + |a_n|)),

i.e. |sigma| falls at least at the rate r_hat - |a| until it is within one period's step of zero,
and is held there: iterated, this is Theorem 3's finite-time reaching within |sigma(t_0)| /
(r_hat - sup |a|), and its holding. A compensation that is not (26) (a flipped sign, a missing term)
breaks it within a period. The check fails

- where the inequality is broken (beyond rounding) in a period where the hypothesis holds;
- when a run falls: a run of the vehicle as specified always (Theorem 4 claims convergence); a
  model-error probe unless it left the hypothesis before the fall, which the report says: a torque
  held at its limit (the theorems' plant has none), or r_hat below |a| from some time up to the
  fall (the uncertainty jumped, as at a mass step, faster than the adaptation; the proof assumes a
  slowly varying a and bounds nothing while r_hat < |a|);
- when Theorem 4's k_1..k_4 > 0 fail.

Where r_hat <= |a| (the adaptation's transient: r_hat starts at 0) the proof says nothing; the report
gives how much of each run that is, and sigma's peak there.
"""

from __future__ import annotations

import numpy as np

from .check import Check
from .surface_dynamics import surface_uncertainties
from .verify_runs import fall_finding

LOOPS = {"s_1": ("sigma_1", "r_hat1", "gamma_1"), "S": ("sigma_2", "r_hat2", "gamma_2")}
#: sigma against its one-step bound: sigma is O(1e-5..10), a is a difference over 1 ms of logged
#: doubles (rounding ~1e-13 in a, 1e-16 in dt a); 1e-10 absolute is far above that and far below
#: one period's step dt r_hat (>= 1e-6 once r_hat >= 1e-3).
SIGMA_ATOL = 1e-10
#: The implementation check: the law-based remainder sigma_dot + r_hat sgn(sigma) against the
#: independent a (rounding ~1e-12 for surfaces up to 10), and r_hat's increment against (27)
#: (increments ~1e-7, values ~1e-2..10: rounding ~1e-15).
IMPLEMENTATION_A_ATOL = 1e-8
IMPLEMENTATION_R_ATOL = 1e-12


def _form(inputs) -> str:
    form = inputs.control.rasmc_form
    return "printed" if form == "printed" else "model_based" if form == "model_based" else form


def loop_along(vrun, surface: str, inputs) -> dict:
    """One 2-RASMC loop of a run: arrays over the log's periods but the last (time, sigma, the r_hat
    each step used, the independent a, the law-based remainder, limited) and the next sigma."""
    sliding, dt = inputs.control.gains["sliding"], inputs.control.dt
    sigma_name, r_name, _ = LOOPS[surface]
    log = vrun.log
    found = surface_uncertainties(log, sliding, dt, vrun.nominal, vrun.spec.nominal_model, _form(inputs))[surface]
    sigma, r_hat = log.column(sigma_name), log.column(r_name)
    used = np.concatenate([[0.0], r_hat[:-1]])          # r_hat the step at n used (0 at the first)
    remainder = np.diff(sigma) / dt + used[:-1] * np.sign(sigma[:-1])
    return {"time": found.time, "sigma": sigma[:-1], "sigma_next": sigma[1:], "r_hat": used[:-1],
            "r_hat_next": r_hat[:-1], "a": found.a, "remainder": remainder, "limited": found.limited}


def adaptive_check(inputs, runs) -> Check:
    """The ``theorem-3-4-runs`` check over the 2-RASMC runs of `runs` (module docstring)."""
    s, dt = inputs.control.gains["sliding"], inputs.control.dt
    problems = [f"{k} = {s[k]:g} (Theorem 4 needs {k} > 0)" for k in ("k_3", "k_4", "k_1", "k_2") if s[k] <= 0]
    notes = []
    lines = ["| run | loop | sup \\|a\\| | r_hat at the end | time with r_hat > \\|a\\| (hypothesis) | "
             "periods breaking the bound there | worst excess | peak \\|sigma\\| outside it | \\|sigma\\| at the end "
             "| first limited period |", "|---|---|---|---|---|---|---|---|---|---|"]
    numbers = {}
    if _form(inputs) not in ("model_based", "printed"):
        return Check("theorem-3-4-runs", "Theorems 3-4 along the 2-RASMC runs: sigma reaches zero and is held",
                     False, f"rasmc_form {inputs.control.rasmc_form}: Theorems 3-4 cover the model_based and "
                     "printed forms only", kind="conclusion")
    for name, vrun in runs.items():
        if not name.startswith("rasmc/"):
            continue
        first_limited, left = None, []
        for surface in LOOPS:
            a = loop_along(vrun, surface, inputs)
            holds = (np.abs(a["a"]) < a["r_hat"]) & ~a["limited"]
            bound = np.maximum(np.abs(a["sigma"]) - dt * (a["r_hat"] - np.abs(a["a"])),
                               dt * (a["r_hat"] + np.abs(a["a"])))
            excess = np.abs(a["sigma_next"]) - bound
            broken = holds & (excess > SIGMA_ATOL)
            worst = float(excess[holds].max()) if holds.any() else float("nan")
            if broken.any():
                i = int(np.argmax(broken))
                problems.append(f"{name} {surface}: |sigma| rises past (29)'s bound where r_hat > |a| "
                                f"({int(broken.sum())} periods, first at {a['time'][i]:.4g} s, by up to {worst:.3g})")
            if a["limited"].any():
                t_lim = float(a["time"][int(np.argmax(a["limited"]))])
                first_limited = t_lim if first_limited is None else min(first_limited, t_lim)
            behind = np.abs(a["a"]) >= a["r_hat"]
            if vrun.log.failed and len(behind) and behind[-1]:
                start = len(behind) - int(np.argmin(behind[::-1])) if not behind.all() else 0
                left.append((float(a["time"][start]), f"{surface}: r_hat below |a| from then to the fall"))
            outside = ~holds
            peak_out = float(np.abs(a["sigma"][outside]).max()) if outside.any() else 0.0
            share = float(holds.mean()) if len(holds) else 0.0
            end_sigma = float(abs(a["sigma_next"][-1])) if len(a["sigma_next"]) else float("nan")
            sup_a = float(np.abs(a["a"]).max()) if len(a["a"]) else float("nan")
            lines.append(f"| {name} | {surface} | {sup_a:.4g} | {a['r_hat_next'][-1] if len(a['r_hat']) else 0:.4g} | "
                         f"{100 * share:.1f} % | {int(broken.sum())} | {worst:.2g} | {peak_out:.3g} | "
                         f"{end_sigma:.2g} | {'-' if first_limited is None else f'{first_limited:.3g} s'} |")
            numbers[f"{name}: {surface}"] = {"sup_abs_a": sup_a, "share_hypothesis_holds": share,
                                            "periods_breaking_bound": int(broken.sum()), "worst_excess": worst,
                                            "peak_sigma_outside": peak_out, "sigma_at_end": end_sigma,
                                            "first_limited": first_limited, "failed_at": vrun.log.failed_at}
        if first_limited is not None:
            left.append((first_limited, "a wheel torque held by its limit"))
        problem, note = fall_finding(vrun, *min(left, default=(None, "")))
        problems += [problem] if problem else []
        notes += [note] if note else []
    lines += ["", "a is measured against the nominal model, not the law's equations (`twip.verify.surface_dynamics`). "
              "The bound is (29) over one period: where r_hat > |a| and no limit holds the torque, |sigma| must "
              "fall by dt (r_hat - |a|) or stay within dt (r_hat + |a|) of zero; iterated, that is Theorem 3's "
              "finite-time reaching and holding. Where r_hat <= |a| (the adaptation's transient from r_hat(0) = 0) "
              "the proof says nothing: sigma's peak there is given."]
    lines += [f"- {n}" for n in notes] + [f"- **{p}**" for p in problems]
    shares = [v["share_hypothesis_holds"] for v in numbers.values()]
    summary = "; ".join(problems) if problems else (
        (f"|sigma| within (29)'s one-period bound wherever r_hat > |a|; the hypothesis holds "
         f"{100 * min(shares):.0f}-{100 * max(shares):.0f} % of the time" if shares else "no 2-RASMC runs")
        + (f"; {'; '.join(notes)}" if notes else ""))
    return Check("theorem-3-4-runs", "Theorems 3-4 along the 2-RASMC runs: sigma reaches zero and is held",
                 not problems, summary, lines, numbers, kind="conclusion")


def implementation_check(inputs, runs) -> Check:
    """The ``adaptive-implementation`` check: the logged sigma and r_hat follow (24)-(27) (an
    implementation check: the code against its equations, not a theorem)."""
    s, dt, control = inputs.control.gains["sliding"], inputs.control.dt, inputs.control
    dead, leak = (control.dead_zone, control.leakage) if control.adaptation != "none" else (0.0, 0.0)
    dead = dead if control.adaptation == "dead_zone" else 0.0
    leak = leak if control.adaptation == "leakage" else 0.0
    lines = ["| run | loop | max \\|remainder - a\\| | max \\|r_hat step - (27)\\| |", "|---|---|---|---|"]
    numbers, problems = {}, []
    for name, vrun in runs.items():
        if not name.startswith("rasmc/"):
            continue
        for surface in LOOPS:
            a = loop_along(vrun, surface, inputs)
            free = ~a["limited"]
            gap = float(np.abs(a["remainder"] - a["a"])[free].max(initial=0.0))
            gamma = s[LOOPS[surface][2]]
            excess = np.abs(a["sigma"]) - dead
            rate = (excess + np.abs(excess)) / (2 * gamma) - leak * a["r_hat"]
            expected = a["r_hat"] + np.where(free, dt * rate, 0.0)
            r_gap = float(np.abs(a["r_hat_next"] - expected).max(initial=0.0))
            if gap > IMPLEMENTATION_A_ATOL:
                problems.append(f"{name} {surface}: the compensation is not -r_hat sgn(sigma) of (26) with "
                                f"z_aux_dot = -tau_nom (gap {gap:.3g})")
            if r_gap > IMPLEMENTATION_R_ATOL:
                problems.append(f"{name} {surface}: r_hat does not follow (27) (gap {r_gap:.3g})")
            lines.append(f"| {name} | {surface} | {gap:.2g} | {r_gap:.2g} |")
            numbers[f"{name}: {surface}"] = {"remainder_gap": gap, "r_hat_gap": r_gap}
    lines += ["", "The law-based remainder sigma_dot + r_hat sgn(sigma) equals the independently measured a only "
              "if the law applied (26) and z_aux_dot = -tau_nom; r_hat's step is (27) with the configured remedy. "
              "Periods whose torque a limit held (the anti-windup freezes r_hat and z_aux) are left out."]
    lines += [f"- **{p}**" for p in problems]
    summary = "; ".join(problems) if problems else (
        "the logged sigma and r_hat follow (24)-(27)" if numbers else "no 2-RASMC runs")
    return Check("adaptive-implementation", "2-RASMC: the logged sigma and r_hat follow (24)-(27)", not problems,
                 summary, lines, numbers, kind="implementation")
