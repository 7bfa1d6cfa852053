"""The discrete closed loop of each controller at upright rest, linearized at the control period.

The map is one control period: the generated controller step, then the plant integrated by RK4
over the period with the torque held (what `twip.simulation.simulate` does). Its Jacobian in the
plant state and the controller state (central differences) has eigenvalues z; |z| > 1 is a mode
that grows every period. This is the check that flags the Table 6 PID: its backward-difference
derivative on e_omega and e_v feeds back about kd g per period (|z| ~ kd_omega g_1 ~ 234).

What a linearization means for the sliding-mode laws: sign(s) has no derivative at s = 0 (an
impulse) and |s|^(1/2) an infinite one, and s = 0 is the operating point. A Jacobian there is not
defined (central differences give k / sqrt(eps), growing without bound as eps shrinks). The check
therefore linearizes what is differentiable: the equivalent control -phi/g and every linear term
(c_i, alpha, eta of the SMC), with the switching gains (k_1..k_4, eps_1, eps_2, the 2-RASMC's
r_hat sgn(sigma), whose r_hat is 0 at rest) set to zero. The surfaces are then held, not driven:
s_1 and S appear as modes at z = 1, which the switching terms (Theorems 1-4) must make converge;
the check asks that nothing else leaves the unit circle, i.e. that the equivalent-control loop and
the surfaces' zero dynamics, as sampled at the control rate, are stable. The reference is at rest
(v_r = omega_r = 0), where the outer laws do not act on y (a mode at z = 1 too).
"""

from __future__ import annotations

import numpy as np

from ..params.names import CONTROLLER_STATE_NAMES, ControllerState, Gain, Reference, State
from ..simulation.loop.backends import generated_module
from ..simulation.loop.closed_loop import rk4
from .check import Check, fmt

#: Central-difference step for the map's Jacobian (states of order 1; the map's second derivative
#: is at most ~1e3 per period, so truncation ~1e-9 and rounding ~1e-16 / 1e-6 = 1e-10).
JACOBIAN_STEP = 1e-6
#: |z| above 1 + this is unstable; below, within 1e-6 of z = 1, a marginal mode (a held surface or
#: the y error at v_r = 0). The Jacobian's error (~1e-9) is far below; the surfaces' sampled
#: dynamics under zero-order hold move them by O(dt^2 |A|) ~ 1e-6 at most.
UNIT_CIRCLE_MARGIN = 1e-6
MARGINAL_BAND = 1e-5
#: Switching gains zeroed for the linearization, per inner law (see the module docstring).
SWITCHING_GAINS = {"pid": (), "smc": ("eps_1", "eps_2"), "stw": ("k_1", "k_2", "k_3", "k_4"),
                   "rasmc": ("k_1", "k_2", "k_3", "k_4")}
LOOPS = ("control_p_d", "control_p_b", "control_s_d", "control_s_b", "control_2s_d", "control_2s_b",
         "control_stw_direct", "control_rasmc_direct")


def discrete_loop_eigenvalues(model: str, function: str, gains, p) -> np.ndarray:
    """Eigenvalues of the one-period closed-loop map at upright rest, reference at rest, with the
    switching gains of the law zeroed (`SWITCHING_GAINS`). The controller's `started` flag is
    constant 1 and left out."""
    code = generated_module(model)
    inner = code.CONTROLLERS[function][0]
    k = np.array(gains, dtype=float)
    for name in SWITCHING_GAINS[inner]:
        k[Gain[name]] = 0.0
    p = np.array(p, dtype=float)
    dt = k[Gain.dt]
    step = getattr(code, function)
    nx, names = len(State), CONTROLLER_STATE_NAMES
    kept = [i for i, n in enumerate(names) if n != "started"]
    r = np.zeros(len(Reference))

    def full_state(z):
        c = np.zeros(len(names))
        c[kept] = z[nx:]
        c[ControllerState.started] = 1.0
        return z[:nx], c

    def period(z):
        x, c = full_state(z)
        u, c_next, _ = step(x, r, c, k, p)
        return np.concatenate([rk4(code.xdot, x, u, p, dt), np.asarray(c_next)[kept]])

    z0 = np.zeros(nx + len(kept))
    J = np.empty((len(z0), len(z0)))
    for j in range(len(z0)):
        e = np.zeros(len(z0))
        e[j] = JACOBIAN_STEP
        J[:, j] = (period(z0 + e) - period(z0 - e)) / (2 * JACOBIAN_STEP)
    return np.linalg.eigvals(J)


def inner_loop_check(inputs, loops=LOOPS, model: str = "derived") -> Check:
    """Every loop of `loops` at the control period of `inputs`: FAIL when an eigenvalue lies
    outside the unit circle (beyond `UNIT_CIRCLE_MARGIN`)."""
    gains, p = inputs.gains(model), inputs.params.vector()
    code = generated_module(model)
    lines = [f"Control period {inputs.control.dt * 1e3:g} ms, model `{model}`, at upright rest with the "
             "reference at rest.", "",
             "| loop | switching gains zeroed | spectral radius | largest eigenvalues | modes at z = 1 | verdict |",
             "|---|---|---|---|---|---|"]
    numbers, failed = {}, []
    for function in loops:
        z = discrete_loop_eigenvalues(model, function, gains, p)
        radius = float(np.abs(z).max())
        marginal = int(np.sum(np.abs(z - 1) < MARGINAL_BAND))
        top = sorted(z, key=lambda w: -abs(w))[:3]
        ok = radius <= 1 + UNIT_CIRCLE_MARGIN
        failed += [] if ok else [function]
        zeroed = ", ".join(SWITCHING_GAINS[code.CONTROLLERS[function][0]]) or "none"
        lines.append(f"| {function} | {zeroed} | {radius:.6g} | {', '.join(fmt(complex(w), 6) for w in top)} | "
                     f"{marginal} | {'PASS' if ok else 'FAIL'} |")
        numbers[function] = {"spectral_radius": radius, "modes_at_1": marginal,
                             "eigenvalues": [[float(w.real), float(w.imag)] for w in z]}
    lines += ["", f"Unstable: |z| > 1 + {UNIT_CIRCLE_MARGIN:g}. A mode at z = 1 (within {MARGINAL_BAND:g}) is a "
              "surface held by the equivalent control (driven to zero only by the switching terms the "
              "linearization cannot represent) or the y error, on which the outer laws do not act at v_r = 0."]
    summary = ("every loop's linearized period map inside the unit circle" if not failed else
               "unstable: " + ", ".join(f"{f} (|z| = {numbers[f]['spectral_radius']:.4g})" for f in failed))
    return Check("inner-loop-discrete", "The discrete closed loop linearized at the control period", not failed,
                 summary, lines, numbers)
