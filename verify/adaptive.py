"""Theorems 3 and 4 (2-RASMC adaptive compensation): V = sigma^2/2 + gamma r_tilde^2/2 of (28)
along the runs of ``control_rasmc_direct``.

sigma_dot = a + tau_com (25) with tau_com = -r_hat sgn(sigma) (26), so the log gives the total
uncertainty at every period: a_n = (sigma_{n+1} - sigma_n) / dt + r_hat_n sgn(sigma_n). The
theorem's r is an unknown bound of |a|; the check takes r = r_hat at the end of the run (what the
adaptation settles on) and reports sup |a| beside it. With r_tilde = r_hat - r, (29) gives
V_dot <= -|sigma| (r - |a|), which is <= 0 where the assumption |a| < r holds. The controller runs
(26)-(27) by explicit Euler, which adds dt ((a - r_hat sgn sigma)^2 + sigma^2 / gamma) / 2 to the
measured rate; the check allows exactly that. It fails where the assumption holds and V still
rises beyond it (the adaptive law is not (27), or tau_com not (26)), and when Theorem 4's
k_3, k_4 > 0 fail. Where |a| >= r the report shows how often and what r_hat does there.
"""

from __future__ import annotations

import numpy as np

from .check import Check

LOOPS = {"s_1": ("sigma_1", "r_hat1", "gamma_1"), "S": ("sigma_2", "r_hat2", "gamma_2")}
#: The first periods initialise sigma (sigma(0) = 0 by z_aux(0) = -s(0)); left out.
EXCLUDED_START = 0.05
#: V_dot against its bound: both are ~1e-3..1e2; the log holds doubles and the rate is a
#: difference over 1 ms, so rounding ~1e-16 * |V| / 1e-3; 1e-9 absolute is far above that.
RATE_ATOL = 1e-9


def lyapunov_along(log, surface: str, sliding: dict, dt: float):
    """(time, V, V_dot measured, V_dot bound with the Euler excess, a, r_hat, r, frozen) of one loop;
    `frozen` marks the periods whose r_hat the anti-windup held (a wheel at the torque limit or the
    motor's line), where (27) is not the update."""
    sigma_name, r_name, gamma_name = LOOPS[surface]
    frozen = log.column("saturated")[:-1] > 0.5
    sigma, r_hat = log.column(sigma_name), log.column(r_name)
    gamma = sliding[gamma_name]
    used = np.concatenate([[0.0], r_hat[:-1]])          # r_hat the step at n used
    a = np.diff(sigma) / dt + used[:-1] * np.sign(sigma[:-1])
    r = float(used[-1])
    V = sigma**2 / 2 + gamma * (used - r) ** 2 / 2
    V_dot = np.diff(V) / dt
    s, sg = sigma[:-1], np.sign(sigma[:-1])
    bound = -np.abs(s) * (r - np.abs(a)) + dt * ((a - used[:-1] * sg) ** 2 + s**2 / gamma) / 2
    return log.time[:-1], V[:-1], V_dot, bound, a, used[:-1], r, frozen


def adaptive_check(inputs, runs) -> Check:
    """The ``adaptive-lyapunov`` check over the 2-RASMC runs of `runs`."""
    s, dt = inputs.control.gains["sliding"], inputs.control.dt
    problems = [f"{k} = {s[k]:g} (Theorem 4 needs {k} > 0)" for k in ("k_3", "k_4", "k_1", "k_2") if s[k] <= 0]
    lines = ["| run | loop | r = r_hat(end) | sup \\|a\\| | time with \\|a\\| < r | V_dot <= bound there "
             "| r_hat growth where \\|a\\| >= r |", "|---|---|---|---|---|---|---|"]
    numbers = {}
    for name, vrun in runs.items():
        if not name.startswith("rasmc/"):
            continue
        for surface in LOOPS:
            t, V, V_dot, bound, a, r_hat, r, frozen = lyapunov_along(vrun.log, surface, s, dt)
            keep = (t > EXCLUDED_START) & ~frozen
            holds = keep & (np.abs(a) < r)
            excess = V_dot - bound
            worst = float(excess[holds].max()) if holds.any() else float("nan")
            ok = not holds.any() or worst <= RATE_ATOL * max(1.0, float(np.abs(V_dot[holds]).max()))
            beyond = keep & ~holds
            growth = float(np.sum(np.diff(r_hat, append=r_hat[-1])[beyond])) if beyond.any() else 0.0
            if not ok:
                problems.append(f"{name} {surface}: V_dot exceeds (29) by {worst:.3g} where |a| < r")
            share = float(holds.sum() / max(1, keep.sum()))
            lines.append(f"| {name} | {surface} | {r:.4g} | {np.abs(a[keep]).max():.4g} | {100 * share:.1f} % | "
                         f"{'yes' if ok else '**no**'} (worst excess {worst:.2g}) | {growth:.4g} |")
            numbers[f"{name}: {surface}"] = {"r": r, "sup_abs_a": float(np.abs(a[keep]).max()),
                                            "share_assumption_holds": share, "worst_excess": worst,
                                            "r_hat_growth_where_violated": growth}
    lines += ["", "r_hat only grows ((27): rate |sigma| / gamma); it grows where sigma is away from zero, which is "
              "where |a| exceeds the current estimate. Where |a| >= r the proof says nothing; V may rise there."]
    lines += [f"- **{p}**" for p in problems]
    holds = [v["share_assumption_holds"] for v in numbers.values()]
    summary = "; ".join(problems) if problems else (
        f"V_dot <= (29) + Euler excess wherever |a| < r; the assumption holds {100 * min(holds):.0f}-"
        f"{100 * max(holds):.0f} % of the time" if holds else "no 2-RASMC runs")
    return Check("adaptive-lyapunov", "Theorems 3-4: V of (28) along the 2-RASMC runs", not problems, summary,
                 lines, numbers)
