"""The paper's control laws, derived symbolically from a model's f and g (eqs. (7)-(37)).

Every law is one discrete-time controller step: from the measured state x, the reference r, the
controller state c and the gains k it gives the wheel torques u = (tau_l, tau_r), the next
controller state and diagnostics. The controller state is updated by explicit Euler over the
control period dt (a gain), which is how an MCU runs it. The nominal model is the model the law is
derived from; the plant may differ (that is the robustness study).

Conventions, written once here because the printed text is not consistent:

- Inner-loop errors follow (11): e_omega = omega - omega_d and e_delta = delta - delta_d with
  delta_d = integral of omega_d, so that e_delta_dot = e_omega as (11) uses. (The text defines
  e_delta = delta_r - delta; that sign would flip c_1 e_omega in (11).) Likewise e_xv = x_v - x_vd
  with x_vd = integral of v_d, and e_xv_dot = e_v where (14) and phi_2 print e_v_dot.
  The controller state holds the errors themselves, integrated directly: e_delta_next = e_delta +
  dt e_omega, e_xv_next = e_xv + dt e_v, both 0 at the first step (delta_d(0) = delta, x_vd(0) =
  x_v), rather than delta_d and x_vd, two positions that grow without bound (after an hour at
  0.5 m/s, 1800 m and rad) and whose difference with the measured delta, x_v float32 cannot keep: an
  increment of 5e-4 per period on an accumulator beyond 256 is rounded to 16 or 17 ulps of 3e-5, a
  rate error of up to 3 %. So the laws read delta and delta_r only through their sine and cosine
  (the caller may wrap both) and x_v not at all. With a measured rate that disagrees with the
  measured position (an estimator's gyro bias), e_delta is the integral of the measured e_omega; the
  outer loop's pose feedback takes the resulting heading offset out, as it does any rate bias.
- Every integrator of the laws is bounded: after its update each is clipped to +-`INTEGRATOR_LIMITS`
  (a stated limit per slot, several times the largest value of any run of the study that stays up),
  so that a stuck or wrong measurement cannot wind a state up without bound (a run with a stuck
  measurement took r_hat to 1.3e11 in 2,000 s with the anti-windup off).
- S = alpha s_2 + s_3 (15) gives S_dot = ... + alpha (f_2 + g_2 tau_v - v_d_dot); (16) prints
  -v_d_dot without the factor alpha. Here it has it.
- (12) prints tau_omega = (-phi_1 - k_1 |s_1|^(1/2) sign(s_1) + v_1_dot) / g_1 with the derivative of
  v_1 and v_1_dot = -k_2 sign(s_1) + d_1_dot: the super-twisting law adds the integral v_1 itself, as
  (17) and (23) print, and d_1 is the plant's disturbance, not part of the law.
- 2-RASMC: z_aux_dot = -tau_nom, as (25) and (31) need; (24) prints -tau_com. sigma starts at 0
  (z_aux(0) = -z(0)); r_hat starts at 0.
- v_d_dot and omega_d_dot (in phi_1, phi_2) come, by the gain ``rates_analytic``, either from the
  chain rule (1): d/dt of the outer law's expression through the measured kinematics (32)
  x_dot = v cos(delta), y_dot = v sin(delta), delta_dot = omega and the reference's own rates
  (x_r_dot = v_r cos(delta_r), ..., v_r_dot, omega_r_dot); or as backward differences of the outer
  loop's outputs over one period (0). Backstepping's omega_dot (37) is fed omega_d_dot: it equals
  omega_dot under the ideal inner loop that the proof of Theorem 5 assumes, and the measured omega
  cannot be differentiated usefully (the sliding-mode inner loop accelerates it at up to
  g_1 tau_omega, of order 10^4 rad/s^2, in the first periods; fed that, v_d of (37) jumps by tens of
  m/s). For the same reason the chain rule takes omega_dot = omega_d_dot where v_d depends on the
  measured omega (its tanh(omega) terms), and holds omega_dot itself constant over the period (the
  second derivative of omega_d is not fed).
- Actuator limits: each wheel torque is saturated to its DC motor's line at the measured shaft speed
  w, -b w +- T_s (stall torque T_s, slope b = T_s / no-load speed: `motor_limited`), then to
  +-torque_limit, the drive's limit; and the outer loops' v_d to +-v_d_limit, what the motor can
  deliver at the ground (with v_d_dot = 0 while held). With ``anti_windup`` = 1 every
  integrator of the laws (super-twisting v_1..v_4, z_aux, r_hat, the PID integrals) is frozen in a
  period whose torque was limited, by the drive or by the motor's line: clamping, or conditional
  integration (Astrom and Hagglund, Advanced PID Control, ISA 2006, sec. 3.5). The error
  integrals e_delta and e_xv are not frozen: they define the errors, not the controller's memory.
- Adaptation under noise: r_hat_dot = |sigma| / gamma of (27) never decreases, so measurement noise
  in sigma makes r_hat drift without bound. Two remedies, off when their gain is 0 (the paper's law):
  a dead zone, r_hat_dot = max(|sigma| - d_0, 0) / gamma (Slotine and Li, Applied Nonlinear Control,
  Prentice Hall 1991, sec. 8.7), and sigma-modification (leakage), r_hat_dot = |sigma| / gamma -
  sigma_0 r_hat (Ioannou and Kokotovic 1983; Ioannou and Sun, Robust Adaptive Control, 1996,
  sec. 8.4.1), which bounds r_hat by max |sigma| / (gamma sigma_0).
- The outer loop's heading error delta_e = delta_r - delta (33) is wrapped to (-pi, pi].
"""

from __future__ import annotations

from functools import partial

import sympy as sp

from ..params.names import COMBINATIONS, INNER_LAWS, OUTER_LAWS
from .angles import resolve_angles, wrap_angle
from .control_symbols import (
    CONTROLLER_STATE,
    CONTROLLER_STATE_NAMES,
    DIAGNOSTIC_NAMES,
    GAIN_NAMES,
    GAINS,
    delta_r,
    omega_r,
    omega_r_dot,
    v_r,
    v_r_dot,
    x_r,
    y_r,
)
from .dc_motor import shaft_speeds
from .saturation import saturate, saturated
from .symbols import delta, omega, theta, theta_dot, v, x, y
from .unevaluated import substitute

#: Generated controllers (`COMBINATIONS`) and their laws are named in `twip.params.names`.

#: The bound of each integrator of the laws: |c_next[slot]| <= limit after every update (module
#: docstring). The largest magnitudes over the 24 runs of the study (8 combinations on the circle, the
#: trifolium and the hexagon, double, measured before these bounds): e_delta 1.36 rad and e_xv
#: 0.62 m (P-B on the hexagon and the trifolium, start-up), v_1..v_4 8.8, z_aux 10.5, r_hat 15.3
#: (2S-B on the hexagon), the PID's i_omega 1.26 rad, i_v 1.17 m, i_theta 0.15 rad s; each limit is
#: 2.3 to 60 times that, a round value in the slot's own unit. The firmware's header lists them
#: (``<PREFIX>_C_LIMITS``) and its runtime flags a state held at one.
INTEGRATOR_LIMITS = {
    "e_delta": sp.pi,                            # [rad]: half a turn of heading error
    "e_xv": sp.Integer(2),                       # [m]
    "v_1": sp.Integer(100), "v_2": sp.Integer(100), "v_3": sp.Integer(100), "v_4": sp.Integer(100),
    "z_aux1": sp.Integer(100), "z_aux2": sp.Integer(100),   # units of their surfaces
    "r_hat1": sp.Integer(100), "r_hat2": sp.Integer(100),   # units of their surfaces' rates
    "i_omega": sp.Integer(10), "i_v": sp.Integer(10), "i_theta": sp.Integer(10),
}


def motor_limited(tau, speed, stall, damping, limit):
    """A wheel's torque demand within its DC motor's reach at shaft speed `speed`, then within the
    drive's `limit`: (torque, 1 when either bound held it, else 0).

    The motor gives stall (d - speed / no_load_speed) for a duty d in [-1, 1], i.e. the line
    -damping speed +- stall (`twip.derivation.dc_motor`); clipping the demand to it before the drive
    does means the plant gets what the law asked for, and the anti-windup sees the motor's limit as
    it sees the drive's. With no motor (stall inf, damping 0) this is the torque limit alone."""
    free = -damping * speed                     # the motor's torque at zero duty: back-EMF braking
    reach = saturate(tau - free, stall)
    on_line = free + reach
    torque = saturate(on_line, limit)
    return torque, 1 - (1 - saturated(tau - free, stall)) * (1 - saturated(on_line, limit))


def tracking_errors():
    """x_e, y_e, delta_e of (33), delta_e wrapped to (-pi, pi]."""
    c, s = sp.cos(delta), sp.sin(delta)
    heading = wrap_angle(delta_r - delta)   # atan2(sin, cos) of the difference; see angles.py
    return c * (x_r - x) + s * (y_r - y), -s * (x_r - x) + c * (y_r - y), heading


def dmlf(k, x_e, y_e, delta_e):
    """The direct-Lyapunov tracking law of ref. [16] (Kanayama et al.)."""
    v_d = v_r * sp.cos(delta_e) + k["k_x"] * x_e
    omega_d = omega_r + v_r * (k["k_y"] * y_e + k["k_delta"] * sp.sin(delta_e))
    return v_d, omega_d


def backstepping_omega_d(k, y_e, delta_e):
    """omega_d of (37)."""
    return omega_r + 2 * k["lambda_3"] * v_r * y_e * sp.cos(delta_e / 2) + k["lambda_4"] * sp.sin(delta_e / 2)


def backstepping_v_d(k, x_e, y_e, delta_e, omega_dot):
    """v_d of (37); tanh(omega) is of the measured omega, omega_dot as given."""
    l1, l2 = k["lambda_1"], k["lambda_2"]
    t = sp.tanh(omega)
    return (v_r * sp.cos(delta_e) + l1 * t * omega * x_e - l1 * t * (v_r * sp.sin(delta_e) + l2 * y_e)
            + l2 * x_e - l1 * (1 - t**2) * omega_dot * y_e)


#: Rates of the variables an outer law reads: the measured kinematics (32) and the reference's.
_KINEMATIC_RATES = {x: v * sp.cos(delta), y: v * sp.sin(delta), delta: omega,
                    x_r: v_r * sp.cos(delta_r), y_r: v_r * sp.sin(delta_r), delta_r: omega_r,
                    v_r: v_r_dot, omega_r: omega_r_dot}


def time_derivative(expr: sp.Expr, omega_dot: sp.Expr = sp.S.Zero, held=()) -> sp.Expr:
    """d/dt of an outer-loop expression by the chain rule through `_KINEMATIC_RATES`.

    The measured omega's rate is taken as `omega_dot` and the symbols of `held` as constant over
    the period (see the module docstring); an expression of anything else (v, a controller state)
    is refused.
    """
    rates = _KINEMATIC_RATES | {omega: omega_dot}
    unknown = expr.free_symbols - set(rates) - set(GAINS) - set(held)
    if unknown:
        raise ValueError(f"no rate for {', '.join(sorted(map(str, unknown)))} in d/dt of an outer law")
    return _chain_rule(expr, rates)


def _chain_rule(expr: sp.Expr, rates: dict) -> sp.Expr:
    """d/dt of `expr`, whose symbols have the rates `rates` (the others are constant), in one pass
    over its distinct subexpressions (forward mode), where the sum of `sp.diff` by each symbol
    walks it once per symbol."""
    done = {}

    def rate_of(node):
        if node in done:
            return done[node]
        if node.is_Symbol:
            result = rates.get(node, sp.S.Zero)
        elif not node.free_symbols:
            result = sp.S.Zero
        elif node.is_Add:
            result = sp.Add(*(rate_of(a) for a in node.args))
        elif node.is_Mul:
            result = sp.Add(*(sp.Mul(rate_of(a), *node.args[:i], *node.args[i + 1:])
                              for i, a in enumerate(node.args)))
        elif node.is_Pow and not node.exp.free_symbols:
            result = node.exp * node.base ** (node.exp - 1) * rate_of(node.base)
        elif isinstance(node, sp.Function):
            result = sp.Add(*(node.fdiff(i) * rate_of(a) for i, a in enumerate(node.args, 1) if rate_of(a) != 0))
        else:
            raise ValueError(f"d/dt of {node}: not a sum, product, constant power or function")
        done[node] = result
        return result

    return rate_of(expr)


def _super_twisting(surface, gain):
    """-k |s|^(1/2) sign(s) of (12), (17), (23), (31)."""
    return -gain * sp.sqrt(sp.Abs(surface)) * sp.sign(surface)


def _on_stand_in(build, value, *args):
    """build(value, *args), its functions of `value` (|value|, sign(value)) evaluated on a symbol
    and `value` substituted without evaluating them again: SymPy's evaluation of Abs of the
    surfaces takes seconds and only picks the sign of their argument (see `unevaluated`)."""
    stand_in = sp.Dummy("stand_in", real=True)
    return substitute(build(stand_in, *args), {stand_in: value})


def _adaptation_rate(k, sigma, r_hat, gamma):
    """r_hat_dot of (27) with the dead zone and leakage of the module docstring (both 0: as printed)."""
    excess = sp.Abs(sigma) - k["r_hat_dead_zone"]
    return (excess + sp.Abs(excess)) / (2 * gamma) - k["r_hat_leakage"] * r_hat


def _pid(k, c, f, g, e_omega, e_v, omega_d_dot, v_d_dot, rate):
    """tau_omega, tau_v, the state updates and the integrators (name -> (value, increment)) of the
    Table 6 PID in the form the gains select.

    tau_omega = -(kp e_omega + ki int e_omega + kd D_omega) and tau_v = kp_theta theta + ki_theta
    int theta + kd_theta theta_dot + kp_v e_v + ki_v int e_v + kd_v D_v, where D is the derivative
    of the velocity error, estimated as
    - error difference (all form slots 0): (e_k - e_{k-1}) / dt, as printed;
    - on the measurement (``pid_on_measurement``): (y_k - y_{k-1}) / dt of omega and v, which
      drops the reference's kick but keeps the loop through the plant;
    - filtered (``pid_filtered``): Simulink's N s / (s + N) by backward Euler,
      D_k = (D_{k-1} + N (e_k - e_{k-1})) / (1 + N dt);
    - implicit (``pid_implicit``): the continuous law with e_dot = f + g tau - ref_dot of (7), (8)
      solved exactly for tau (the algebraic loop kd e_dot closes through g).
    The next period's e changes by about g tau dt, so each of the first two multiplies the torque by
    kd g per period; the filter divides that by 1 + N dt; the implicit form has no such loop.
    """
    dt, started = k["dt"], c["started"]
    f_1, f_2, _ = f
    g_1, g_2, _ = g
    w_measured, w_filtered, w_implicit = k["pid_on_measurement"], k["pid_filtered"], k["pid_implicit"]

    def filtered(previous, error, error_prev):
        return started * (previous + k["n_filter"] * (error - error_prev)) / (1 + k["n_filter"] * dt)

    d_omega = filtered(c["d_omega"], e_omega, c["e_omega_prev"])
    d_v = filtered(c["d_v"], e_v, c["e_v_prev"])
    w_difference = 1 - w_measured - w_filtered
    D_omega = (w_difference * rate(e_omega, c["e_omega_prev"]) + w_measured * rate(omega, c["omega_prev"])
               + w_filtered * d_omega)
    D_v = w_difference * rate(e_v, c["e_v_prev"]) + w_measured * rate(v, c["v_prev"]) + w_filtered * d_v
    p_omega = k["kp_omega"] * e_omega + k["ki_omega"] * c["i_omega"]
    p_v = (k["kp_theta"] * theta + k["ki_theta"] * c["i_theta"] + k["kd_theta"] * theta_dot
           + k["kp_v"] * e_v + k["ki_v"] * c["i_v"])
    explicit = (-(p_omega + k["kd_omega"] * D_omega), p_v + k["kd_v"] * D_v)
    implicit = (-(p_omega + k["kd_omega"] * (f_1 - omega_d_dot)) / (1 + k["kd_omega"] * g_1),   # (7) in tau
                (p_v + k["kd_v"] * (f_2 - v_d_dot)) / (1 - k["kd_v"] * g_2))                   # (8) in tau
    tau_omega, tau_v = ((1 - w_implicit) * e + w_implicit * i for e, i in zip(explicit, implicit))
    updates = {"e_omega_prev": e_omega, "e_v_prev": e_v, "omega_prev": omega, "v_prev": v,
               "d_omega": d_omega, "d_v": d_v}
    integrators = {"i_omega": (c["i_omega"], dt * e_omega), "i_v": (c["i_v"], dt * e_v),
                   "i_theta": (c["i_theta"], dt * theta)}
    return tau_omega, tau_v, updates, integrators


def _outer_loop(outer: str) -> tuple:
    """x_e, y_e, delta_e, v_d, omega_d and the chain rule's omega_d_rate and v_d_rate of the outer
    law (33)-(37), and the symbol `held` that v_d and v_d_rate take for omega_d_dot; the same for
    every inner law (`control_expressions` builds it once per outer law)."""
    k = dict(zip(GAIN_NAMES, GAINS))
    x_e, y_e, delta_e = tracking_errors()
    held = sp.Symbol("omega_dot_held", real=True)   # backstepping's omega_dot input, held over a period
    if outer == "dmlf":
        v_d, omega_d = dmlf(k, x_e, y_e, delta_e)
        omega_d_rate = time_derivative(omega_d)
    elif outer == "backstepping":
        omega_d = backstepping_omega_d(k, y_e, delta_e)
        omega_d_rate = time_derivative(omega_d)
        v_d = backstepping_v_d(k, x_e, y_e, delta_e, held)
    else:
        v_d, omega_d = v_r, omega_r
        omega_d_rate = omega_r_dot
    v_d_rate = time_derivative(v_d, omega_dot=held, held=(held,))
    # The heading's wrap resolved in the outer loop's few terms, once the chain rule is done with
    # it, rather than in the whole step, whose trees are far larger.
    return (*(resolve_angles(e) for e in (x_e, y_e, delta_e, v_d, omega_d, omega_d_rate, v_d_rate)), held)


def control_law(f: sp.Matrix, g: sp.Matrix, inner: str, outer: str, outer_loop: tuple | None = None
                ) -> dict[str, sp.Matrix]:
    """One controller step for the model with drift f and gains g of (4)-(6); `outer_loop`, if
    given, is ``_outer_loop(outer)`` built before.

    Returns
    -------
    dict with "u" (tau_l, tau_r), "c_next" (next controller state, in the order of
    CONTROLLER_STATE_NAMES) and "log" (DIAGNOSTIC_NAMES).
    """
    if inner not in INNER_LAWS or outer not in OUTER_LAWS:
        raise ValueError(f"law ({inner!r}, {outer!r}): expected inner in {INNER_LAWS}, outer in {OUTER_LAWS}")
    k = dict(zip(GAIN_NAMES, GAINS))
    c = dict(zip(CONTROLLER_STATE_NAMES, CONTROLLER_STATE))
    dt, started = k["dt"], c["started"]
    f_1, f_2, f_3 = f
    g_1, g_2, g_3 = g

    def since_start(previous, initial):
        """The stored value, or `initial` at the first step."""
        return started * previous + (1 - started) * initial

    def rate(value, previous):
        """Backward difference over one period; zero at the first step."""
        return started * (value - previous) / dt

    # Outer loop (33)-(37).
    analytic = k["rates_analytic"]
    x_e, y_e, delta_e, v_d, omega_d, omega_d_rate, v_d_rate, held = outer_loop or _outer_loop(outer)
    omega_d_dot = analytic * omega_d_rate + (1 - analytic) * rate(omega_d, c["omega_d_prev"])
    v_d, v_d_rate = v_d.subs(held, omega_d_dot), v_d_rate.subs(held, omega_d_dot)
    # v_d within what the motor can deliver (v_d_limit); held there, its rate is 0.
    v_d_limited = saturated(v_d, k["v_d_limit"])
    v_d = saturate(v_d, k["v_d_limit"])
    v_d_dot = (1 - v_d_limited) * (analytic * v_d_rate + (1 - analytic) * rate(v_d, c["v_d_prev"]))

    # Inner-loop errors and sliding surfaces; e_delta, e_xv integrated (module docstring).
    e_delta, e_omega = started * c["e_delta"], omega - omega_d
    e_xv, e_v = started * c["e_xv"], v - v_d
    s_1 = k["c_1"] * e_delta + e_omega                               # (10)
    s_2 = k["c_2"] * e_xv + e_v                                      # (13)
    s_3 = k["c_3"] * theta + theta_dot                               # (13)
    S = k["alpha_s"] * s_2 + s_3                                     # (15)
    phi_1 = k["c_1"] * e_omega + f_1 - omega_d_dot                   # (11)
    phi_2 = (k["alpha_s"] * k["c_2"] * e_v + k["c_3"] * theta_dot    # (16), alpha on v_d_dot
             + k["alpha_s"] * f_2 + f_3 - k["alpha_s"] * v_d_dot)
    psi = k["alpha_s"] * g_2 + g_3                                   # (16)

    updates = {"e_delta": saturate(e_delta + dt * e_omega, INTEGRATOR_LIMITS["e_delta"]),
               "e_xv": saturate(e_xv + dt * e_v, INTEGRATOR_LIMITS["e_xv"]), "v_d_prev": v_d,
               "omega_d_prev": omega_d, "started": sp.Integer(1)}
    integrators = {}   # name -> (value, increment over this period); frozen by the anti-windup
    sigma_1 = sigma_2 = sp.Integer(0)
    if inner == "pid":  # Table 6; tau_v: the balance loop on theta plus the speed loop on e_v
        tau_omega, tau_v, pid_updates, integrators = _pid(k, c, f, g, e_omega, e_v, omega_d_dot, v_d_dot, rate)
        updates |= pid_updates
    elif inner == "smc":  # exponential reaching law on the same surfaces
        tau_omega = (-phi_1 - k["eps_1"] * sp.sign(s_1) - k["eta_1"] * s_1) / g_1
        tau_v = (-phi_2 - k["eps_2"] * sp.sign(S) - k["eta_2"] * S) / psi
    elif inner == "stw":
        tau_omega = (-phi_1 + _on_stand_in(_super_twisting, s_1, k["k_1"]) + c["v_1"]) / g_1  # (12)
        tau_v = (-phi_2 + _on_stand_in(_super_twisting, S, k["k_3"]) + c["v_2"]) / psi      # (17)
        integrators = {"v_1": (c["v_1"], -dt * k["k_2"] * sp.sign(s_1)),            # (12)
                       "v_2": (c["v_2"], -dt * k["k_4"] * sp.sign(S))}              # (17)
    elif inner == "lqr":  # the baseline: state feedback about upright rest, K from verify/lqr.py
        tau_omega = -(k["lqr_k_e_delta"] * e_delta + k["lqr_k_e_omega"] * e_omega)
        tau_v = -(k["lqr_k_e_xv"] * e_xv + k["lqr_k_e_v"] * e_v + k["lqr_k_theta"] * theta
                  + k["lqr_k_theta_dot"] * theta_dot)
    else:  # rasmc, (18)-(31)
        model_based, signed = k["rasmc_model_based"], k["rasmc_signed"]
        loops = []
        for surface, equivalent, gain, k_int, z_aux, r_hat, v_int, gamma, nominal in (
                (s_1, -phi_1, k["k_1"], k["k_2"], "z_aux1", "r_hat1", "v_3", k["gamma_1"], g_1),
                (S, -phi_2, k["k_3"], k["k_4"], "z_aux2", "r_hat2", "v_4", k["gamma_2"], psi)):
            aux = since_start(c[z_aux], -surface)                     # sigma(0) = 0
            tau_nom = _on_stand_in(_super_twisting, surface, gain) + c[v_int]  # (23)
            sigma = surface + aux                                      # (24)
            tau_com = -c[r_hat] * sp.sign(sigma)                       # (26)
            printed = (tau_nom + tau_com) * (1 + signed * (sp.sign(nominal) - 1))  # (21), sign fixed if signed
            with_model = (equivalent + tau_nom + tau_com) / nominal    # (12)/(17) + (24)-(27)
            loops.append((model_based * with_model + (1 - model_based) * printed, sigma))
            integrators |= {v_int: (c[v_int], -dt * k_int * sp.sign(surface)),  # (23)
                            z_aux: (aux, -dt * tau_nom),                          # (25): z_aux_dot = -tau_nom
                            r_hat: (c[r_hat], dt * _on_stand_in(   # (27)
                                partial(_adaptation_rate, k), sigma, c[r_hat], gamma))}
        (tau_omega, sigma_1), (tau_v, sigma_2) = loops

    demand = [(tau_v - tau_omega) / 2, (tau_v + tau_omega) / 2]              # tau_l, tau_r
    torques, limited = [], sp.Integer(0)
    for tau, speed in zip(demand, shaft_speeds()):   # each wheel, its shaft speed from the measured state
        torque, wheel_limited = motor_limited(tau, speed, k["motor_stall_torque"], k["motor_damping"],
                                              k["torque_limit"])
        torques.append(torque)
        limited = 1 - (1 - limited) * (1 - wheel_limited)                       # either wheel
    torques = sp.Matrix(torques)
    running = 1 - k["anti_windup"] * limited                                     # 0: integrators frozen
    updates |= {name: saturate(value + running * increment, INTEGRATOR_LIMITS[name])
                for name, (value, increment) in integrators.items()}
    c_next = sp.Matrix([updates.get(name, c[name]) for name in CONTROLLER_STATE_NAMES])
    diagnostics = dict(v_d=v_d, omega_d=omega_d, x_e=x_e, y_e=y_e, delta_e=delta_e, e_omega=e_omega,
                       e_v=e_v, s_1=s_1, S=S, sigma_1=sigma_1, sigma_2=sigma_2, tau_omega=tau_omega,
                       tau_v=tau_v, saturated=limited, v_d_dot=v_d_dot,
                       omega_d_dot=omega_d_dot, v_d_limited=v_d_limited)
    log = sp.Matrix([diagnostics[n] for n in DIAGNOSTIC_NAMES])
    return {"u": resolve_angles(torques), "c_next": resolve_angles(c_next), "log": resolve_angles(log)}


def control_expressions(f: sp.Matrix, g: sp.Matrix) -> dict[str, sp.Matrix]:
    """Model expressions ``control_<name>:<part>`` for every combination of `COMBINATIONS`."""
    out, outer_loops = {}, {}
    for name, (inner, outer) in COMBINATIONS.items():
        if outer not in outer_loops:
            outer_loops[outer] = _outer_loop(outer)
        for part, value in control_law(f, g, inner, outer, outer_loops[outer]).items():
            out[f"control_{name}:{part}"] = value
    return out
