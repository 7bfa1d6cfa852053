"""Theorem 5 (backstepping) and the DMLF law: the symbolic identities, and V along real runs.

The proofs assume an ideal inner loop (v = v_d, omega = omega_d, and in (39) omega_dot =
omega_d_dot). Along a run, V_dot of (38) splits exactly into
    the ideal part, (39) with v_d, omega_d, omega_d_dot   = (40) <= 0 when v_d, omega_d are (37),
    + x_bar (v_d - v) + sin(delta_e/2) (omega_d - omega) / lambda_3      (the inner-loop error),
    - lambda_1 (1 - tanh^2 omega) y_e x_bar (omega_dot - omega_d_dot)     (what the substitution leaves out).
By Young's inequality V_dot <= 0 is guaranteed where lambda_2 x_bar^2/2 + lambda_1 omega tanh(omega)
y_e^2 + lambda_4 sin^2(delta_e/2) / (2 lambda_3) >= e_v^2 / (2 lambda_2) + e_omega^2 / (2 lambda_3
lambda_4) + |left-out term|: the region where the hypothesis (the inner loop close enough to ideal)
holds. The left-out term uses the measured omega_dot (a forward difference of the log) against the
omega_d_dot the controller used (logged). The DMLF law is checked the same way with its V and its
region, k_x x_e^2 / 2 + v_r k_delta sin^2(delta_e) / (2 k_y) >= e_v^2 / (2 k_x) + e_omega^2 / (2 k_y
v_r k_delta).

What each run check tests:
- the conclusion, V non-increasing where the hypothesis holds: a period that starts and ends in the
  region and in which V rises (beyond rounding) contradicts the decomposition and fails;
- the conclusion, a bounded ultimate set: V over the last `ULTIMATE_SHARE` of the run must not exceed
  V(0) (posture errors that grow past where they started are not "asymptotically stable");
- a fall fails (these are runs of the vehicle as specified);
- an implementation check beside them: the logged v_d, omega_d are the law ((37), DMLF) wherever the
  outer loop did not hold v_d at ``v_d_limit`` (there v_d is not the law, by design). A flipped sign
  in (37) shows there, and in the symbolic check.
How much of each run lies outside the region (the theorem's hypothesis left) is reported.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from . import lyapunov
from .check import Check

#: The ideal part against (40), both from logged doubles: terms are O(1) (errors below ~2 m,
#: gains up to 20), rounding ~1e-15; the heading error is wrapped in both. 1e-9 absolute.
IDENTITY_ATOL = 1e-9
#: V_dot over one period, a difference of logged doubles of V <= ~1 over 1 ms: rounding ~1e-13;
#: 1e-9 absolute leaves four orders.
V_DOT_ATOL = 1e-9
#: The ultimate set is judged over this last share of a run.
ULTIMATE_SHARE = 0.1


def _b_gains(inputs):
    g = inputs.control.gains["backstepping"]
    return g["lambda_1"], g["lambda_2"], g["lambda_3"], g["lambda_4"]


def theorem5_symbolic_check() -> Check:
    """The ``theorem-5-algebra`` check: (37) makes V_dot of (38) equal (40), symbolically."""
    residual = sp.simplify(lyapunov.backstepping_residual() - lyapunov.backstepping_inner_loop_term())
    ok = residual == 0
    return Check("theorem-5-algebra", "Theorem 5: V_dot of (38) under (37) is (40) (symbolic)", ok,
                 "V_dot - (40) = sin(delta_e/2)(omega_d - omega)/lambda_3 exactly" if ok else
                 f"residual {sp.sstr(residual)[:120]}",
                 [f"Residual after simplification: `{sp.sstr(residual)[:400]}`."],
                 {"residual_is_zero": bool(ok)}, kind="implementation")


def dmlf_symbolic_check() -> Check:
    """The ``dmlf-algebra`` check: the DMLF law's V_dot, symbolically."""
    V_dot, expected = lyapunov.dmlf_lyapunov_rate()
    residual = sp.simplify(V_dot - expected)
    ok = residual == 0
    return Check("dmlf-algebra", "DMLF: V_dot = -k_x x_e^2 - v_r k_delta / k_y sin^2 delta_e (symbolic)", ok,
                 "identity holds" if ok else f"residual {sp.sstr(residual)[:120]}",
                 [f"Residual after simplification: `{sp.sstr(residual)[:400]}`."], {"residual_is_zero": bool(ok)},
                 kind="implementation")


def _columns(log, *names):
    return [log.column(n) for n in names]


def backstepping_along(log, inputs) -> dict:
    """The decomposition of V_dot along one 2-B run (arrays over the log's periods but the last)."""
    l1, l2, l3, l4 = _b_gains(inputs)
    dt = inputs.control.dt
    x_e, y_e, d_e, w, v, v_d, w_d, v_r, w_r, e_v, e_w, w_d_dot = _columns(
        log, "x_e", "y_e", "delta_e", "omega", "v", "v_d", "omega_d", "v_r", "omega_r", "e_v", "e_omega",
        "omega_d_dot")                                              # omega_d_dot: what the controller used
    t = np.tanh(w)
    x_bar = x_e - l1 * t * y_e
    V = x_bar**2 / 2 + y_e**2 / 2 + 2 / l3 * (1 - np.cos(d_e / 2))
    w_dot = np.concatenate([np.diff(w) / dt, [np.nan]])
    ideal = (x_bar * (v_r * np.cos(d_e) - v_d - l1 * (1 - t**2) * w_d_dot * y_e
                      - l1 * t * (v_r * np.sin(d_e) - x_e * w))
             - l1 * w * t * y_e**2 + np.sin(d_e / 2) / l3 * (w_r - w_d + 2 * l3 * y_e * v_r * np.cos(d_e / 2)))
    printed = -l2 * x_bar**2 - l1 * w * t * y_e**2 - l4 / l3 * np.sin(d_e / 2) ** 2
    inner = x_bar * (v_d - v) + np.sin(d_e / 2) * (w_d - w) / l3
    left_out = -l1 * (1 - t**2) * y_e * x_bar * (w_dot - w_d_dot)
    margin = (l2 * x_bar**2 / 2 + l1 * w * t * y_e**2 + l4 * np.sin(d_e / 2) ** 2 / (2 * l3)
              - e_v**2 / (2 * l2) - e_w**2 / (2 * l3 * l4) - np.abs(left_out))
    sl = slice(None, -1)
    return {"time": log.time[sl], "V": V[sl], "V_dot": np.diff(V) / dt, "ideal": ideal[sl], "printed": printed[sl],
            "inner": inner[sl], "left_out": left_out[sl], "in_region": margin[sl] >= 0,
            "rate_gap": (w_dot - w_d_dot)[sl], "e_v": e_v, "e_omega": e_w, "held": _held(log)[sl]}


def _held(log) -> np.ndarray:
    """The periods whose v_d the outer loop held at v_d_limit (what the motor delivers): there v_d is
    not (37), by design, and (40) does not apply."""
    return log.column("v_d_limited") > 0.5


def _rise(V):
    rise = V - np.minimum.accumulate(V)
    return float(rise.max()), int(rise.argmax())


def _conclusions(name, vrun, V, V_dot, in_region, held):
    """(problems, numbers) of the two run conclusions and the fall, shared by Theorem 5 and DMLF."""
    problems = []
    both = in_region[:-1] & in_region[1:] & ~held[:-1] if len(in_region) > 1 else np.zeros(0, bool)
    rising = both & (V_dot[:len(both)] > V_DOT_ATOL)
    if rising.any():
        problems.append(f"{name}: V rises in {int(rising.sum())} period(s) inside the region where the hypothesis "
                        f"holds (by up to {V_dot[:len(both)][rising].max():.3g}/s)")
    tail = V[int((1 - ULTIMATE_SHARE) * len(V)):] if len(V) else V
    ultimate = float(tail.max()) if len(tail) else float("nan")
    if len(V) and ultimate > V[0]:
        problems.append(f"{name}: V over the last {ULTIMATE_SHARE:.0%} of the run reaches {ultimate:.3g} above "
                        f"V(0) = {V[0]:.3g} (not ultimately bounded by its start)")
    if vrun.log.failed:
        problems.append(f"{name} fell at {vrun.log.failed_at:.3g} s: the vehicle as specified does not stay up")
    return problems, {"rising_inside_region": int(rising.sum()), "V_ultimate": ultimate,
                      "failed_at": vrun.log.failed_at}


def theorem5_runs_check(inputs, runs) -> Check:
    """The ``theorem-5-runs`` check: V of (38) along the 2S-B runs of `runs` (module docstring)."""
    lines = ["| run | V(0) | largest rise of V above its running minimum (at t) | V at the end / max over the last "
             f"{ULTIMATE_SHARE:.0%} | max \\|e_v\\| | max \\|e_omega\\| "
             "| implementation: max \\|ideal - (40)\\| | time in the V_dot <= 0 region | periods in it with V rising | "
             "max \\|left-out\\| | max \\|omega_dot - omega_d_dot\\| | outcome |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    numbers, problems = {}, []
    for name, vrun in runs.items():
        if vrun.spec.controller != "control_2s_b":
            continue
        a = backstepping_along(vrun.log, inputs)
        rise, i = _rise(a["V"])
        free = ~a["held"]
        gap = float(np.abs(a["ideal"] - a["printed"])[free].max(initial=0.0))
        rate_gap = float(np.nanmax(np.abs(a["rate_gap"]))) if len(a["rate_gap"]) else float("nan")
        if gap > IDENTITY_ATOL:
            problems.append(f"{name}: the logged v_d, omega_d are not (37) (ideal part - (40) up to {gap:.3g})")
        if np.any(a["ideal"][free] > IDENTITY_ATOL):
            problems.append(f"{name}: the ideal part of V_dot is positive (up to {a['ideal'][free].max():.3g})")
        found, conclusions = _conclusions(name, vrun, a["V"], a["V_dot"], a["in_region"], a["held"])
        problems += found
        lo = np.nan_to_num(a["left_out"])
        outcome = "stayed up" if not vrun.log.failed else f"**fell at {vrun.log.failed_at:.3g} s**"
        lines.append(f"| {name} | {a['V'][0]:.4g} | {rise:.4g} (t = {a['time'][i]:.3g} s) | "
                     f"{a['V'][-1]:.3g} / {conclusions['V_ultimate']:.3g} | {np.abs(a['e_v']).max():.3g} "
                     f"| {np.abs(a['e_omega']).max():.3g} | {gap:.2g} | {100 * a['in_region'].mean():.1f} % | "
                     f"{conclusions['rising_inside_region']} | {np.abs(lo).max():.3g} | {rate_gap:.3g} | {outcome} |")
        numbers[name] = {"V0": float(a["V"][0]), "V_rise": rise, "V_rise_at": float(a["time"][i]),
                         "max_abs_e_v": float(np.abs(a["e_v"]).max()),
                         "max_abs_e_omega": float(np.abs(a["e_omega"]).max()),
                         "identity_gap": gap, "share_in_region": float(a["in_region"].mean()),
                         "max_abs_left_out": float(np.abs(lo).max()), "max_abs_omega_dot_gap": rate_gap,
                         "share_v_d_held": float(a["held"].mean())} | conclusions
    lines += ["", "A period that starts and ends inside the region, v_d not held, and in which V rises contradicts the "
              "decomposition (the region is a sufficient one, Young's inequality); outside it the inner loop's "
              "error is beyond what the theorem's ideal inner loop allows (the hypothesis left), and V may rise. "
              "The implementation check (the logged v_d, omega_d are (37)) leaves out the periods whose v_d the "
              "outer loop held at `v_d_limit`: "
              + ", ".join(f"{k} {100 * v['share_v_d_held']:.1f} %" for k, v in numbers.items()) + "."]
    lines += [f"- **{p}**" for p in problems]
    summary = "; ".join(problems) if problems else ", ".join(
        f"{k}: V rises {v['V_rise']:.3g} (outside the region, {100 * (1 - v['share_in_region']):.0f} % of the run), "
        f"ends at {v['V_ultimate']:.2g}" for k, v in numbers.items())
    return Check("theorem-5-runs", "Theorem 5 along runs: V of (38) with the real inner loop", not problems,
                 summary, lines, numbers, kind="conclusion")


def dmlf_gain_check(inputs) -> Check:
    """The ``dmlf-gains`` check: k_x, k_y, k_delta > 0."""
    g = inputs.control.gains["dmlf"]
    bad = [f"{k} = {v:g} (needs > 0)" for k, v in g.items() if not v > 0]
    return Check("dmlf-gains", "DMLF: the gains V needs (k_x, k_y, k_delta > 0)", not bad,
                 "; ".join(bad) if bad else ", ".join(f"{k} = {v:g}" for k, v in g.items()),
                 ["V = (x_e^2 + y_e^2)/2 + (1 - cos delta_e)/k_y needs k_y > 0; V_dot = -k_x x_e^2 - v_r k_delta/k_y "
                  "sin^2 delta_e is negative semi-definite only for k_x, k_delta >= 0, and LaSalle's argument "
                  "needs both > 0."] + [f"- **{b}**" for b in bad], dict(g), kind="hypothesis")


def dmlf_along(log, inputs) -> dict:
    """V of the DMLF law along one 2-D run, its ideal part (v_d, omega_d in (34)) against the expected
    -k_x x_e^2 - v_r k_delta / k_y sin^2 delta_e, and the region where V_dot <= 0 is guaranteed."""
    g, dt = inputs.control.gains["dmlf"], inputs.control.dt
    x_e, y_e, d_e, v_d, w_d, v_r, w_r, e_v, e_w = _columns(log, "x_e", "y_e", "delta_e", "v_d", "omega_d", "v_r",
                                                           "omega_r", "e_v", "e_omega")
    V = (x_e**2 + y_e**2) / 2 + (1 - np.cos(d_e)) / g["k_y"]
    ideal = x_e * (v_r * np.cos(d_e) - v_d) + y_e * v_r * np.sin(d_e) + np.sin(d_e) * (w_r - w_d) / g["k_y"]
    expected = -g["k_x"] * x_e**2 - v_r * g["k_delta"] / g["k_y"] * np.sin(d_e) ** 2
    lateral = v_r * g["k_delta"]
    with np.errstate(divide="ignore", invalid="ignore"):
        margin = (g["k_x"] * x_e**2 / 2 + lateral * np.sin(d_e) ** 2 / (2 * g["k_y"])
                  - e_v**2 / (2 * g["k_x"]) - np.where(lateral > 0, e_w**2 / (2 * g["k_y"] * lateral), np.inf))
    return {"V": V, "V_dot": np.diff(V) / dt, "ideal": ideal, "expected": expected, "in_region": margin >= 0,
            "held": _held(log), "e_v": e_v}


def dmlf_runs_check(inputs, runs) -> Check:
    """The ``dmlf-runs`` check: V of the DMLF law along the 2S-D runs of `runs` (module docstring)."""
    lines = ["| run | V(0) | largest rise (at t) | V at the end / max over the last "
             f"{ULTIMATE_SHARE:.0%} | max \\|e_v\\| | implementation: max \\|ideal - expected\\| | "
             "time in the V_dot <= 0 region | periods in it with V rising | outcome |",
             "|---|---|---|---|---|---|---|---|---|"]
    numbers, problems = {}, []
    for name, vrun in runs.items():
        if vrun.spec.controller != "control_2s_d":
            continue
        a = dmlf_along(vrun.log, inputs)
        gap = float(np.abs(a["ideal"] - a["expected"])[~a["held"]].max(initial=0.0))   # v_d held: not the law
        rise, i = _rise(a["V"])
        if gap > IDENTITY_ATOL:
            problems.append(f"{name}: logged v_d, omega_d are not the DMLF law (gap {gap:.3g})")
        found, conclusions = _conclusions(name, vrun, a["V"], a["V_dot"], a["in_region"], a["held"])
        problems += found
        outcome = "stayed up" if not vrun.log.failed else f"**fell at {vrun.log.failed_at:.3g} s**"
        lines.append(f"| {name} | {a['V'][0]:.4g} | {rise:.4g} (t = {vrun.log.time[i]:.3g} s) | "
                     f"{a['V'][-1]:.3g} / {conclusions['V_ultimate']:.3g} | {np.abs(a['e_v']).max():.3g} | "
                     f"{gap:.2g} | {100 * a['in_region'].mean():.1f} % | {conclusions['rising_inside_region']} | "
                     f"{outcome} |")
        numbers[name] = {"V0": float(a["V"][0]), "V_rise": rise, "V_rise_at": float(vrun.log.time[i]),
                         "max_abs_e_v": float(np.abs(a["e_v"]).max()), "identity_gap": gap,
                         "share_in_region": float(a["in_region"].mean())} | conclusions
    lines += [f"- **{p}**" for p in problems]
    summary = "; ".join(problems) if problems else ", ".join(
        f"{k}: V rises {v['V_rise']:.3g}, ends at {v['V_ultimate']:.2g}" for k, v in numbers.items())
    return Check("dmlf-runs", "DMLF along runs: V with the real inner loop", not problems, summary, lines, numbers,
                 kind="conclusion")
