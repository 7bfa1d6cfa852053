"""The paper's control laws written again, independently, in plain NumPy, and the pins that hold a
controller to them.

Nothing here reads derivation/control_laws.py: every equation is typed from the paper (eqs. (7)-(37),
with the corrections its docstring documents, each marked "corrected" below), so that a law that
drifts from its equation disagrees with this file. A *law* is any controller step
``(x, r, c, k, p) -> (u, c_next, diag)`` with its slot names: the generated NumPy code
(`generated_law`) or a law built from a mutated module (tests/test_law_mutations.py). A *pin* evaluates
a law at seeded random points and returns the mismatches with this file's equations (an empty list:
the law holds). The model's f and g come from the generated ``fg`` of the model under test.

The documented corrections to the printed equations that this file takes as the intended laws:

- e_omega = omega - omega_d, e_delta = delta - delta_d with delta_d the integral of omega_d, so that
  e_delta_dot = e_omega as (11) uses (the text prints e_delta = delta_r - delta); likewise
  e_xv = x_v - x_vd, and phi_2 has c_2 e_v where (14), (16) print c_2 e_v_dot. The controller state
  holds e_delta and e_xv themselves, 0 at the first step and integrated by explicit Euler of
  e_delta_dot = e_omega, e_xv_dot = e_v (not two growing positions: float32 cannot keep them).
- Every integrator is clipped to +-its limit of `INTEGRATOR_LIMITS` after its update.
- (16): S_dot has alpha (f_2 + g_2 tau_v - v_d_dot): the printed -v_d_dot lacks the factor alpha.
- (24)/(25): z_aux_dot = -tau_nom (printed: -tau_com); sigma starts at 0; r_hat starts at 0.
- (37): backstepping's omega_dot is omega_d_dot (the ideal inner loop of Theorem 5's proof), and
  tanh(omega) is of the measured omega; the analytic rates take omega's rate as omega_d_dot and hold
  omega_dot itself constant over the period.
- The heading error delta_e of (33) is wrapped to (-pi, pi].

Read, beyond that list: (12) prints "+ v_1_dot" in tau_omega where (17) and (23) have the integral
(v_2, v_3): the super-twisting term is the integral v_1; and v_1_dot = -k_2 sign(s_1) + d_1_dot
without the disturbance d_1, which is the plant's, not the law's.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from importlib import import_module

import numpy as np

from tests.support import TABLE_1
from twip.derivation.control_symbols import CONTROLLER_STATE_NAMES, GAIN_NAMES, REFERENCE_NAMES
from twip.params.names import PARAMETER_NAMES, STATE_NAMES

#: Table 5 and the inner-loop study of 4.1.4: generated function suffix -> (inner law, outer law).
COMBINATIONS = {"p_d": ("pid", "dmlf"), "p_b": ("pid", "backstepping"), "s_d": ("smc", "dmlf"),
                "s_b": ("smc", "backstepping"), "2s_d": ("rasmc", "dmlf"), "2s_b": ("rasmc", "backstepping"),
                "stw_direct": ("stw", "direct"), "rasmc_direct": ("rasmc", "direct")}

#: Seeds of the random points of every pin; fixed so that a failure reproduces.
SEEDS = (0, 1, 2, 3, 4, 5)

#: Law outputs against this file, relative to max(1, |value|). Both evaluate the same equations in
#: IEEE double, in a different order. Terms inside a law reach ~1e3 at these points (backward
#: differences divided by dt = 1e-3; v_d of (37) fed such an omega_d_dot) and cancel to results of
#: order 1, which loses ~1e-13 (seen: 8e-14, in the PID's filtered derivative of e_v = v - v_d).
#: 1e-10 leaves three orders of margin; every mutation of tests/test_law_mutations.py moves the
#: output its pin compares by more than 1e-3.
LAW_RTOL = 1e-10
#: g_1 and psi recovered from the law by a change of 100 in an input the law is linear in (exact up
#: to rounding), then phi = target - g tau: phi_2 reaches 8e5 at these points (alpha times a
#: backward difference) as a difference of two such terms; seen: 1e-12. 1e-9 keeps that margin.
RECOVERED_RTOL = 1e-9
#: Step of the complex-step derivative: it has no difference to cancel, so any h far below the
#: scale of the variables gives the derivative exact to rounding.
COMPLEX_STEP = 1e-30

#: Integrators of each inner law (frozen by the anti-windup): (12), (17); (23), (25), (27), (31);
#: the PID's three integrals. The error integrals e_delta, e_xv define the errors: never frozen.
INTEGRATORS = {"stw": ("v_1", "v_2"), "rasmc": ("v_3", "z_aux1", "r_hat1", "v_4", "z_aux2", "r_hat2"),
               "pid": ("i_omega", "i_v", "i_theta"), "smc": ()}

#: The stated bound of each integrator (derivation/control_laws.py states them with their reasons);
#: typed again here so that a changed or dropped bound disagrees with this file.
INTEGRATOR_LIMITS = {"e_delta": np.pi, "e_xv": 2.0, "v_1": 100.0, "v_2": 100.0, "v_3": 100.0, "v_4": 100.0,
                     "z_aux1": 100.0, "z_aux2": 100.0, "r_hat1": 100.0, "r_hat2": 100.0,
                     "i_omega": 10.0, "i_v": 10.0, "i_theta": 10.0}

#: The form settings (gains that select a variant) and their value unless a pin sets them.
FORM_DEFAULTS = {"rasmc_model_based": 0.0, "rasmc_signed": 0.0, "pid_on_measurement": 0.0,
                 "pid_filtered": 0.0, "pid_implicit": 0.0, "rates_analytic": 1.0,
                 "torque_limit": np.inf, "anti_windup": 0.0, "motor_stall_torque": np.inf, "motor_damping": 0.0,
                 "v_d_limit": np.inf}
RATES = ({"rates_analytic": 1.0}, {"rates_analytic": 0.0})
PID_FORMS = {"error_difference": {}, "on_measurement": {"pid_on_measurement": 1.0},
             "filtered": {"pid_filtered": 1.0}, "implicit": {"pid_implicit": 1.0}}
RASMC_FORMS = {"model_based": {"rasmc_model_based": 1.0}, "printed": {},
               "printed_signed": {"rasmc_signed": 1.0}}


# --- points and laws ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Point:
    """One operating point by slot name: state x, reference r, controller state c, gains k, vehicle p."""

    x: dict
    r: dict
    c: dict
    k: dict
    p: dict

    def changed(self, c=None, k=None) -> Point:
        return replace(self, c=self.c | (c or {}), k=self.k | (k or {}))


def random_operating_point(seed: int, settings: Mapping | None = None, first_step: bool = False) -> Point:
    """A state over the operating range, a reference (v_r 0.1..1 m/s, |omega_r| < 1 rad/s, rates up
    to 0.5), a started controller state in (-1, 1) (zero before the first step with `first_step`),
    gains in 0.1..2 with dt = 1e-3, the forms of `FORM_DEFAULTS` updated by `settings`, and a vehicle
    of Table 1 (`TABLE_1`) scaled by 0.5..2. delta_r is unwrapped, as a reference's heading grows: at even
    seeds |delta_r - delta| is 3.5..6 rad (beyond pi: the wrap of (33)), at odd seeds below 3."""
    rng = np.random.default_rng(7000 + seed)
    x = dict(zip(STATE_NAMES, [rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi),
                               rng.uniform(-2, 2), rng.uniform(-3, 3), rng.uniform(-1.5, 1.5),
                               rng.uniform(-0.5, 0.5), rng.uniform(-2, 2)]))
    heading_error = rng.choice([-1, 1]) * rng.uniform(3.5, 6) if seed % 2 == 0 else rng.uniform(-3, 3)
    r = dict(zip(REFERENCE_NAMES, [rng.uniform(-3, 3), rng.uniform(-3, 3), x["delta"] + heading_error,
                                   rng.uniform(0.1, 1.0), rng.uniform(-1, 1), rng.uniform(-0.5, 0.5),
                                   rng.uniform(-0.5, 0.5)]))
    c = {name: rng.uniform(-1, 1) for name in CONTROLLER_STATE_NAMES} | {"started": 1.0}
    if first_step:
        c = dict.fromkeys(CONTROLLER_STATE_NAMES, 0.0)
    k = {name: rng.uniform(0.1, 2.0) for name in GAIN_NAMES} | {"dt": 1e-3} | FORM_DEFAULTS | dict(settings or {})
    p = {name: TABLE_1[name] * rng.uniform(0.5, 2.0) for name in PARAMETER_NAMES}
    return Point(x, r, c, k, p)


@dataclass(frozen=True)
class Outputs:
    u: np.ndarray      # tau_l, tau_r
    c_next: dict
    diag: dict

    def value(self, quantity: str) -> float:
        """``"u:tau_l"``, ``"c_next:<slot>"`` or ``"diag:<name>"``."""
        part, name = quantity.split(":")
        if part == "u":
            return float(self.u[("tau_l", "tau_r").index(name)])
        return float(getattr(self, part)[name])


@dataclass(frozen=True)
class Law:
    """A controller step on arrays in the slot order of `names` (keys x, r, c, k, p, diag)."""

    step: Callable
    names: Mapping[str, tuple[str, ...]]

    def __call__(self, point: Point) -> Outputs:
        args = [np.array([getattr(point, part)[n] for n in self.names[part]], dtype=float)
                for part in ("x", "r", "c", "k", "p")]
        u, c_next, diag = (np.asarray(out, dtype=float).ravel() for out in self.step(*args))
        return Outputs(u, dict(zip(self.names["c"], c_next)), dict(zip(self.names["diag"], diag)))


def generated_module(model: str):
    return import_module(f"twip.generated.{model}.param")


def generated_law(model: str, combination: str) -> Law:
    code = generated_module(model)
    names = {"x": code.STATE, "r": code.REFERENCE, "c": code.CONTROLLER_STATE, "k": code.GAINS,
             "p": code.PARAMETERS, "diag": code.DIAGNOSTICS}
    return Law(getattr(code, f"control_{combination}"), names)


def fg(model: str, point: Point):
    """f and g of (4)-(6) from the generated code of `model` at the point's state and vehicle."""
    code = generated_module(model)
    f, g = code.fg([point.x[n] for n in code.STATE], [point.p[n] for n in code.PARAMETERS])
    return np.ravel(f), np.ravel(g)


# --- the equations ------------------------------------------------------------------------------

def wrap(angle):
    """To (-pi, pi] (up to the boundary); complex arguments keep their imaginary part."""
    return angle - 2 * np.pi * np.round(np.real(angle) / (2 * np.pi))


def tracking_errors(q):
    """(33): the pose error in the vehicle's frame; delta_e wrapped."""
    dx, dy = q["x_r"] - q["x"], q["y_r"] - q["y"]
    cos, sin = np.cos(q["delta"]), np.sin(q["delta"])
    return cos * dx + sin * dy, -sin * dx + cos * dy, wrap(q["delta_r"] - q["delta"])


def outer_law(outer: str, q, k, omega_dot):
    """v_d, omega_d of the outer law at the variables q (measured pose and omega, reference)."""
    x_e, y_e, d_e = tracking_errors(q)
    v_r, omega_r = q["v_r"], q["omega_r"]
    if outer == "dmlf":   # ref. [16] (Kanayama et al.)
        return (v_r * np.cos(d_e) + k["k_x"] * x_e,
                omega_r + v_r * (k["k_y"] * y_e + k["k_delta"] * np.sin(d_e)))
    if outer == "backstepping":   # (37); omega_dot as given (omega_d_dot, corrected)
        l1, l2, l3, l4 = (k[f"lambda_{i}"] for i in (1, 2, 3, 4))
        th = np.tanh(q["omega"])
        omega_d = omega_r + 2 * l3 * v_r * y_e * np.cos(d_e / 2) + l4 * np.sin(d_e / 2)
        v_d = (v_r * np.cos(d_e) + l1 * th * q["omega"] * x_e - l1 * th * (v_r * np.sin(d_e) + l2 * y_e)
               + l2 * x_e - l1 * (1 - th**2) * omega_dot * y_e)
        return v_d, omega_d
    return v_r, omega_r   # direct: 4.1.4, omega_d = omega_r, v_d = v_r


def chain_rule(function, q, rates):
    """d/dt function(q) with dq/dt = rates, by the complex step (exact up to rounding)."""
    moved = {name: value + 1j * COMPLEX_STEP * rates.get(name, 0.0) for name, value in q.items()}
    return float(np.imag(function(moved)) / COMPLEX_STEP)


def outer_reference(outer: str, point: Point) -> dict:
    """v_d, omega_d, the errors (33) and the rates v_d_dot, omega_d_dot the inner loop uses."""
    x, r, c, k = point.x, point.r, point.c, point.k
    q = {n: x[n] for n in ("x", "y", "delta", "omega")} | {n: r[n] for n in ("x_r", "y_r", "delta_r", "v_r",
                                                                               "omega_r")}
    # (32) and the reference's own motion: the rates of everything an outer law reads
    rates = {"x": x["v"] * np.cos(x["delta"]), "y": x["v"] * np.sin(x["delta"]), "delta": x["omega"],
             "x_r": r["v_r"] * np.cos(r["delta_r"]), "y_r": r["v_r"] * np.sin(r["delta_r"]),
             "delta_r": r["omega_r"], "v_r": r["v_r_dot"], "omega_r": r["omega_r_dot"]}
    _, omega_d = outer_law(outer, q, k, 0.0)
    if k["rates_analytic"] == 1:
        omega_d_dot = chain_rule(lambda s: outer_law(outer, s, k, 0.0)[1], q, rates | {"omega": 0.0})
    else:   # backward difference over one period, zero at the first step
        omega_d_dot = c["started"] * (omega_d - c["omega_d_prev"]) / k["dt"]
    v_d, _ = outer_law(outer, q, k, omega_d_dot)
    v_d_limited = float(abs(v_d) > k["v_d_limit"])   # held at the limit: what the motor delivers
    v_d = float(np.clip(v_d, -k["v_d_limit"], k["v_d_limit"]))
    if v_d_limited:
        v_d_dot = 0.0
    elif k["rates_analytic"] == 1:   # omega's rate is omega_d_dot, omega_dot held (corrected)
        v_d_dot = chain_rule(lambda s: outer_law(outer, s, k, omega_d_dot)[0], q, rates | {"omega": omega_d_dot})
    else:
        v_d_dot = c["started"] * (v_d - c["v_d_prev"]) / k["dt"]
    x_e, y_e, delta_e = tracking_errors(q)
    return dict(v_d=v_d, omega_d=omega_d, x_e=x_e, y_e=y_e, delta_e=delta_e, v_d_dot=v_d_dot,
                omega_d_dot=omega_d_dot, v_d_limited=v_d_limited)


def super_twisting(s, gain):
    """-k |s|^(1/2) sign(s) of (12), (17), (23), (31)."""
    return -gain * np.sqrt(abs(s)) * np.sign(s)


def surfaces(point: Point, outer: dict, f, g) -> dict:
    """Errors and surfaces (10), (13), (15) and phi_1 (11), phi_2 and psi (16)."""
    x, c, k = point.x, point.c, point.k
    first = c["started"] == 0
    # delta - delta_d and x_v - x_vd, held as themselves: 0 at the first step (delta_d(0) = delta)
    e_delta, e_omega = (0.0 if first else c["e_delta"]), x["omega"] - outer["omega_d"]   # corrected sign
    e_xv, e_v = (0.0 if first else c["e_xv"]), x["v"] - outer["v_d"]
    s_1 = k["c_1"] * e_delta + e_omega                                          # (10)
    s_2 = k["c_2"] * e_xv + e_v                                                 # (13)
    s_3 = k["c_3"] * x["theta"] + x["theta_dot"]                                # (13)
    S = k["alpha_s"] * s_2 + s_3                                                # (15)
    phi_1 = k["c_1"] * e_omega + f[0] - outer["omega_d_dot"]                    # (11)
    phi_2 = (k["alpha_s"] * k["c_2"] * e_v + k["c_3"] * x["theta_dot"]          # (16), corrected:
             + k["alpha_s"] * f[1] + f[2] - k["alpha_s"] * outer["v_d_dot"])    # c_2 e_v, alpha v_d_dot
    psi = k["alpha_s"] * g[1] + g[2]                                            # (16)
    return dict(e_delta=e_delta, e_omega=e_omega, e_xv=e_xv, e_v=e_v, s_1=s_1,
                S=S, phi_1=phi_1, phi_2=phi_2, psi=psi)


def inner_reference(inner: str, point: Point, outer: dict, s: dict, f, g):
    """tau_omega, tau_v, the law's other state updates, its integrators (slot -> (value, increment))
    and sigma_1, sigma_2."""
    c, k, dt = point.c, point.k, point.k["dt"]
    updates, integrators, sigmas = {}, {}, (0.0, 0.0)
    if inner == "smc":   # exponential reaching law -eps sign(s) - eta s on (10), (15)
        tau_omega = (-s["phi_1"] - k["eps_1"] * np.sign(s["s_1"]) - k["eta_1"] * s["s_1"]) / g[0]
        tau_v = (-s["phi_2"] - k["eps_2"] * np.sign(s["S"]) - k["eta_2"] * s["S"]) / s["psi"]
    elif inner == "stw":
        tau_omega = (-s["phi_1"] + super_twisting(s["s_1"], k["k_1"]) + c["v_1"]) / g[0]     # (12)
        tau_v = (-s["phi_2"] + super_twisting(s["S"], k["k_3"]) + c["v_2"]) / s["psi"]      # (17)
        integrators = {"v_1": (c["v_1"], dt * -k["k_2"] * np.sign(s["s_1"])),                # (12)
                       "v_2": (c["v_2"], dt * -k["k_4"] * np.sign(s["S"]))}                  # (17)
    elif inner == "rasmc":
        taus, sigmas = [], []
        for surface, phi, gain, k_int, nominal, v_int, z_aux, r_hat, gamma in (
                (s["s_1"], s["phi_1"], k["k_1"], k["k_2"], g[0], "v_3", "z_aux1", "r_hat1", k["gamma_1"]),
                (s["S"], s["phi_2"], k["k_3"], k["k_4"], s["psi"], "v_4", "z_aux2", "r_hat2", k["gamma_2"])):
            aux = -surface if c["started"] == 0 else c[z_aux]        # sigma(0) = 0
            tau_nom = super_twisting(surface, gain) + c[v_int]      # (23), (31)
            sigma = surface + aux                                    # (24), (31)
            tau_com = -c[r_hat] * np.sign(sigma)                     # (26), (31)
            if k["rasmc_model_based"] == 1:   # equivalent control of (12)/(17) with (23)-(27)
                tau = (-phi + tau_nom + tau_com) / nominal
            elif k["rasmc_signed"] == 1:      # (21)/(30) times the sign of the loop's input gain
                tau = (tau_nom + tau_com) * np.sign(nominal)
            else:                             # (21)/(30) as printed
                tau = tau_nom + tau_com
            taus.append(tau)
            sigmas.append(sigma)
            integrators |= {v_int: (c[v_int], dt * -k_int * np.sign(surface)),   # (23), (31)
                            z_aux: (aux, dt * -tau_nom),                          # (25) corrected
                            r_hat: (c[r_hat], dt * adaptation_rate(k, sigma, c[r_hat], gamma))}  # (27), (31)
        tau_omega, tau_v = taus
    elif inner == "pid":   # Table 6, the form the gains select
        tau_omega, tau_v, updates, integrators = pid_reference(point, outer, s, f, g)
    else:
        raise ValueError(f"inner law {inner!r}: no reference")
    return tau_omega, tau_v, updates, integrators, tuple(sigmas)


def adaptation_rate(k, sigma, r_hat, gamma):
    """r_hat_dot of (27), (31): |sigma| / gamma as printed; less a dead zone d_0 (no growth while
    |sigma| <= d_0) and a leakage sigma_0 r_hat when their gains are set."""
    return max(abs(sigma) - k["r_hat_dead_zone"], 0.0) / gamma - k["r_hat_leakage"] * r_hat


def pid_reference(point: Point, outer: dict, s: dict, f, g):
    """tau_omega = -(kp e_w + ki I_w + kd D_w); tau_v = kp_t theta + ki_t I_t + kd_t theta_dot
    + kp_v e_v + ki_v I_v + kd_v D_v, with D the derivative of the velocity error by the form."""
    x, c, k, dt = point.x, point.c, point.k, point.k["dt"]
    started, e_omega, e_v = c["started"], s["e_omega"], s["e_v"]
    n = k["n_filter"]
    # Simulink's N s / (s + N) by backward Euler: D_k = (D_{k-1} + N (e_k - e_{k-1})) / (1 + N dt)
    d_omega = started * (c["d_omega"] + n * (e_omega - c["e_omega_prev"])) / (1 + n * dt)
    d_v = started * (c["d_v"] + n * (e_v - c["e_v_prev"])) / (1 + n * dt)
    if k["pid_on_measurement"] == 1:   # backward difference of the measured omega, v
        D_omega = started * (x["omega"] - c["omega_prev"]) / dt
        D_v = started * (x["v"] - c["v_prev"]) / dt
    elif k["pid_filtered"] == 1:
        D_omega, D_v = d_omega, d_v
    else:                               # backward difference of the error, as printed
        D_omega = started * (e_omega - c["e_omega_prev"]) / dt
        D_v = started * (e_v - c["e_v_prev"]) / dt
    pi_omega = k["kp_omega"] * e_omega + k["ki_omega"] * c["i_omega"]
    pi_v = (k["kp_theta"] * x["theta"] + k["ki_theta"] * c["i_theta"] + k["kd_theta"] * x["theta_dot"]
            + k["kp_v"] * e_v + k["ki_v"] * c["i_v"])
    if k["pid_implicit"] == 1:
        # the continuous law with e_dot of (7), (8), linear in tau, solved for it:
        # tau_omega = -(pi_omega + kd_omega (f_1 + g_1 tau_omega - omega_d_dot))
        tau_omega = -(pi_omega + k["kd_omega"] * (f[0] - outer["omega_d_dot"])) / (1 + k["kd_omega"] * g[0])
        # tau_v = pi_v + kd_v (f_2 + g_2 tau_v - v_d_dot)
        tau_v = (pi_v + k["kd_v"] * (f[1] - outer["v_d_dot"])) / (1 - k["kd_v"] * g[1])
    else:
        tau_omega = -(pi_omega + k["kd_omega"] * D_omega)
        tau_v = pi_v + k["kd_v"] * D_v
    updates = {"e_omega_prev": e_omega, "e_v_prev": e_v, "omega_prev": x["omega"], "v_prev": x["v"],
               "d_omega": d_omega, "d_v": d_v}
    integrators = {"i_omega": (c["i_omega"], dt * e_omega), "i_v": (c["i_v"], dt * e_v),
                   "i_theta": (c["i_theta"], dt * x["theta"])}
    return tau_omega, tau_v, updates, integrators


def wheel_torques(tau_omega, tau_v):
    """tau_l, tau_r from tau_omega = tau_r - tau_l, tau_v = tau_r + tau_l (below (6))."""
    return (tau_v - tau_omega) / 2, (tau_v + tau_omega) / 2


def shaft_speeds(x, p):
    """Each motor's shaft speed relative to the body (left, right): the wheel's rate minus theta_dot."""
    return ((x["v"] - x["omega"] * p["D"] / 2) / p["r"] - x["theta_dot"],
            (x["v"] + x["omega"] * p["D"] / 2) / p["r"] - x["theta_dot"])


def limited_torques(demand, point: Point):
    """Each wheel's demand within its motor's line at its shaft speed (-b w +- T_s), then within the
    drive's +-torque_limit; and whether either bound held either wheel."""
    k = point.k
    out, limited = [], False
    for tau, speed in zip(demand, shaft_speeds(point.x, point.p)):
        free = -k["motor_damping"] * speed
        on_line = free + np.clip(tau - free, -k["motor_stall_torque"], k["motor_stall_torque"])
        out.append(float(np.clip(on_line, -k["torque_limit"], k["torque_limit"])))
        limited |= abs(tau - free) > k["motor_stall_torque"] or abs(on_line) > k["torque_limit"]
    return np.array(out), float(limited)


def reference_step(combination: str, point: Point, f, g) -> Outputs:
    """One controller step of `combination` by this file's equations."""
    inner, outer_name = COMBINATIONS[combination]
    k, dt = point.k, point.k["dt"]
    outer = outer_reference(outer_name, point)
    s = surfaces(point, outer, f, g)
    tau_omega, tau_v, updates, integrators, (sigma_1, sigma_2) = inner_reference(inner, point, outer, s, f, g)
    demand = np.array(wheel_torques(tau_omega, tau_v))
    torques, limited = limited_torques(demand, point)          # either wheel
    running = 0.0 if (k["anti_windup"] == 1 and limited) else 1.0
    integrators |= {"e_delta": (s["e_delta"], dt * s["e_omega"]), "e_xv": (s["e_xv"], dt * s["e_v"])}
    c_next = dict(point.c) | updates | {"v_d_prev": outer["v_d"], "omega_d_prev": outer["omega_d"], "started": 1.0}
    c_next |= {name: float(np.clip(value + (1.0 if name in ("e_delta", "e_xv") else running) * increment,
                                   -INTEGRATOR_LIMITS[name], INTEGRATOR_LIMITS[name]))
               for name, (value, increment) in integrators.items()}
    diag = {n: outer[n] for n in ("v_d", "omega_d", "x_e", "y_e", "delta_e", "v_d_dot", "omega_d_dot",
                                  "v_d_limited")} | {
        "e_omega": s["e_omega"], "e_v": s["e_v"], "s_1": s["s_1"], "S": s["S"], "sigma_1": sigma_1,
        "sigma_2": sigma_2, "tau_omega": tau_omega, "tau_v": tau_v, "saturated": limited}
    return Outputs(torques, c_next, diag)


# --- pins ---------------------------------------------------------------------------------------

def mismatch(where: str, quantity: str, got: float, expected: float, rtol: float) -> list[str]:
    """[] when got equals expected within rtol (relative to max(1, |expected|)), else a message."""
    error = abs(got - expected) / max(1.0, abs(expected))
    if error <= rtol:   # also False for NaN
        return []
    return [f"{where}: {quantity} = {got!r}, the equation gives {expected!r} (error {error:.2g})"]


@dataclass(frozen=True)
class Pin:
    """An equation held against a law at `SEEDS` for each combination and each gain setting."""

    name: str
    combinations: tuple[str, ...]
    check: Callable[[Law, str, str, Point], list[str]]   # (law, model, combination, point) -> mismatches
    settings: tuple[Mapping, ...] = ({},)
    first_step: bool = False

    def run(self, laws: Mapping[str, Law], model: str) -> list[str]:
        """Mismatches over the combinations of `laws` this pin covers (some must be present)."""
        present = [name for name in self.combinations if name in laws]
        if not present:
            raise ValueError(f"pin {self.name!r}: none of its combinations {self.combinations} given")
        failures = []
        for name in present:
            for setting in self.settings:
                for seed in SEEDS:
                    point = random_operating_point(seed, setting, self.first_step)
                    where = f"{self.name}, {model} control_{name}, {dict(setting)}, seed {seed}"
                    failures += [f"{where}: {m}" for m in self.check(laws[name], model, name, point)]
        return failures


def compare(*quantities: str) -> Callable:
    """A check of the law's `quantities` (``"diag:v_d"``, ``"c_next:*"`` for every slot) against
    `reference_step`."""
    def check(law, model, combination, point):
        got, expected = law(point), reference_step(combination, point, *fg(model, point))
        names = [q for q in quantities if not q.endswith("*")] + [
            f"c_next:{n}" for q in quantities if q == "c_next:*" for n in CONTROLLER_STATE_NAMES]
        return [m for q in names for m in mismatch("", q, got.value(q), expected.value(q), LAW_RTOL)]
    return check


def recovered_phi(kind: str) -> Callable:
    """phi_1 and g_1 (kind "omega") or phi_2 and psi (kind "v") as the law uses them: the torque's
    change under a change of an input it is linear in gives the divisor g (1 / (dtau/dv_1) for
    (12)); then phi = target - g tau, with target the rest of the law's S_dot (the law's own surface).
    Compared with (11) and (16)."""
    delta = 100.0

    def check(law, model, combination, point):
        inner, _ = COMBINATIONS[combination]
        tau, surface = ("tau_omega", "s_1") if kind == "omega" else ("tau_v", "S")
        if inner == "stw":      # (12)/(17): g tau = -phi - k |s|^(1/2) sign(s) + v
            state, gain = ("v_1", "k_1") if kind == "omega" else ("v_2", "k_3")
            base, moved = law(point), law(point.changed(c={state: point.c[state] + delta}))
            s = base.diag[surface]
            divisor = delta / (moved.diag[tau] - base.diag[tau])
            target = super_twisting(s, point.k[gain]) + point.c[state]
        elif inner == "smc":    # g tau = -phi - eps sign(s) - eta s
            eps, eta = ("eps_1", "eta_1") if kind == "omega" else ("eps_2", "eta_2")
            base, moved = law(point), law(point.changed(k={eps: point.k[eps] + delta}))
            s = base.diag[surface]
            divisor = -delta * np.sign(s) / (moved.diag[tau] - base.diag[tau])
            target = -point.k[eps] * np.sign(s) - point.k[eta] * s
        else:
            raise ValueError(f"recovered_phi: no rule for the inner law {inner!r}")
        f, g = fg(model, point)
        expected = surfaces(point, outer_reference(COMBINATIONS[combination][1], point), f, g)
        name_phi, name_g, g_expected = (("phi_1", "g_1", g[0]) if kind == "omega"
                                        else ("phi_2", "psi", expected["psi"]))
        phi = target - divisor * base.diag[tau]
        return (mismatch("", name_g, divisor, g_expected, RECOVERED_RTOL)
                + mismatch("", name_phi, phi, expected[name_phi], RECOVERED_RTOL))
    return check


def check_torque_mapping(law, model, combination, point):
    """u = (tau_l, tau_r) from the law's own tau_omega, tau_v (no limit)."""
    out = law(point)
    tau_l, tau_r = wheel_torques(out.diag["tau_omega"], out.diag["tau_v"])
    return mismatch("", "u:tau_l", out.u[0], tau_l, LAW_RTOL) + mismatch("", "u:tau_r", out.u[1], tau_r, LAW_RTOL)


def check_saturation(law, model, combination, point):
    """Per-wheel saturation and the anti-windup freeze, at limits above both wheels' demands, between
    them and below both: u = clip(demand, -limit, limit); saturated = 1 when either wheel is limited;
    with anti_windup = 1 and a limited wheel, every integrator of the law keeps its value and the
    rest of the state moves as without a limit; otherwise the state is that of no limit."""
    inner, _ = COMBINATIONS[combination]
    failures = []
    for anti_windup in (0.0, 1.0):
        free = law(point.changed(k={"torque_limit": np.inf, "anti_windup": anti_windup}))
        demand = np.array(wheel_torques(free.diag["tau_omega"], free.diag["tau_v"]))
        low, high = sorted(np.abs(demand))
        for limit in (2 * high, (low + high) / 2, low / 2):
            out = law(point.changed(k={"torque_limit": limit, "anti_windup": anti_windup}))
            where = f"limit {limit:.3g}, anti_windup {anti_windup:g}"
            limited = float(np.any(np.abs(demand) > limit))
            for i, wheel in enumerate(("tau_l", "tau_r")):
                failures += mismatch(where, f"u:{wheel}", out.u[i], np.clip(demand[i], -limit, limit), LAW_RTOL)
            failures += mismatch(where, "diag:saturated", out.diag["saturated"], limited, 0.0)
            frozen = anti_windup == 1 and limited
            for slot in CONTROLLER_STATE_NAMES:
                expected = point.c[slot] if frozen and slot in INTEGRATORS[inner] else free.c_next[slot]
                failures += mismatch(where, f"c_next:{slot}", out.c_next[slot], expected, LAW_RTOL)
    return failures


def check_bounds(law, model, combination, point):
    """Every integrator's bound: with each bounded slot of the controller state beyond its limit
    (1.5 times it, of either sign) the next state is clipped to +-limit (compared with
    `reference_step`, which clips to `INTEGRATOR_LIMITS`); and well inside them nothing is clipped."""
    failures = []
    rng = np.random.default_rng(abs(hash(combination)) % 1000)
    for scale in (1.5, -1.5, 0.5):
        beyond = point.changed(c={name: scale * limit * rng.uniform(0.9, 1.0)
                                  for name, limit in INTEGRATOR_LIMITS.items()})
        got, expected = law(beyond), reference_step(combination, beyond, *fg(model, beyond))
        failures += [m for n in CONTROLLER_STATE_NAMES
                     for m in mismatch(f"c at {scale:g} of the limits", f"c_next:{n}", got.c_next[n],
                                       expected.c_next[n], LAW_RTOL)]
    return failures


_OUTER = ("diag:x_e", "diag:y_e", "diag:delta_e", "diag:v_d", "diag:omega_d")
_LAW = ("diag:tau_omega", "diag:tau_v", "diag:sigma_1", "diag:sigma_2", "c_next:*")
_ALL = tuple(COMBINATIONS)

#: The pins, by name. Each law in isolation: no torque limit unless the pin is about it.
PINS = {pin.name: pin for pin in (
    Pin("tracking errors (33)", ("s_d", "s_b"), compare("diag:x_e", "diag:y_e", "diag:delta_e")),
    Pin("dmlf [16]", ("s_d", "p_d", "2s_d"), compare(*_OUTER), RATES),
    Pin("backstepping (37)", ("s_b", "p_b"), compare(*_OUTER), RATES),
    Pin("direct (4.1.4)", ("stw_direct", "rasmc_direct"), compare(*_OUTER), RATES),
    Pin("analytic rates (chain rule)", ("s_d", "s_b", "stw_direct"), compare("diag:v_d_dot", "diag:omega_d_dot"),
        (RATES[0],)),
    Pin("difference rates", ("s_d", "s_b", "stw_direct"), compare("diag:v_d_dot", "diag:omega_d_dot"),
        (RATES[1],)),
    Pin("surfaces (10) (13) (15)", ("s_d", "s_b", "stw_direct"),
        compare("diag:e_omega", "diag:e_v", "diag:s_1", "diag:S", "c_next:e_delta", "c_next:e_xv"), RATES),
    Pin("first step", ("s_b", "stw_direct", "rasmc_direct", "p_d"), compare("u:tau_l", "u:tau_r", *_LAW, *_OUTER),
        ({"rates_analytic": 0.0, "pid_filtered": 1.0}, {"rates_analytic": 1.0, "rasmc_model_based": 1.0}),
        first_step=True),
    Pin("phi_1, g_1 (11)", ("stw_direct", "s_d", "s_b"), recovered_phi("omega"), RATES),
    Pin("phi_2, psi (16)", ("stw_direct", "s_d", "s_b"), recovered_phi("v"), RATES),
    Pin("smc", ("s_d", "s_b"), compare(*_LAW), RATES),
    Pin("stw (12) (17)", ("stw_direct",), compare(*_LAW), RATES),
    *(Pin(f"rasmc {form} (18)-(31)", ("2s_d", "2s_b", "rasmc_direct"), compare(*_LAW), (setting | RATES[0],
                                                                                        setting | RATES[1]))
      for form, setting in RASMC_FORMS.items()),
    *(Pin(f"pid {form} (Table 6)", ("p_d", "p_b"), compare(*_LAW), (setting | RATES[0], setting | RATES[1]))
      for form, setting in PID_FORMS.items()),
    Pin("torque mapping", _ALL, check_torque_mapping),
    Pin("motor line and anti-windup", ("stw_direct", "rasmc_direct", "2s_b", "p_d"),
        compare("u:tau_l", "u:tau_r", "diag:saturated", "c_next:*"),
        ({"motor_stall_torque": 0.3, "motor_damping": 0.01, "anti_windup": 1.0},
         {"motor_stall_torque": 0.05, "motor_damping": 0.002, "torque_limit": 0.5, "anti_windup": 1.0},
         {"motor_stall_torque": 2.0, "motor_damping": 0.05, "anti_windup": 0.0})),
    Pin("v_d limit", ("s_b", "2s_d", "p_b"),
        compare("diag:v_d", "diag:v_d_dot", "diag:v_d_limited", "c_next:e_xv", "c_next:v_d_prev", "u:tau_l"),
        ({"v_d_limit": 0.3} | RATES[0], {"v_d_limit": 0.3} | RATES[1])),
    Pin("integrator bounds", ("stw_direct", "rasmc_direct", "p_d", "s_b"), check_bounds,
        ({}, {"anti_windup": 1.0, "torque_limit": 0.05})),
    Pin("saturation and anti-windup", ("stw_direct", "rasmc_direct", "2s_d", "p_d", "s_b"), check_saturation,
        ({}, RASMC_FORMS["model_based"] | PID_FORMS["filtered"])),
)}
