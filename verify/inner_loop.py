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
the surfaces' zero dynamics, as sampled at the control rate, are stable. For the sliding modes that
is a necessary condition, not a conclusion: with 14-23 modes at z = 1 it says nothing about whether
the switching terms bring the loop back. For the PID and the LQR (every term differentiable) it is
the loop's local stability. The reference is at rest (v_r = omega_r = 0), where the outer laws do
not act on y (a mode at z = 1 too).

The conclusion the check tests for every loop, sliding modes included, is a bounded ultimate set of
the discrete loop itself: each loop runs at the control period from theta(0) of the scenario file at
rest, with the actuator limits and motors of the settings files, for `ULTIMATE_DURATION`; over its
last `ULTIMATE_WINDOW` |theta|, |theta_dot| and |v| must lie within `ULTIMATE_BOUNDS` (the switching
terms' chattering included), and the run must not fail. A loop whose switching gains chatter beyond
them, or that falls, fails.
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
                   "rasmc": ("k_1", "k_2", "k_3", "k_4"), "lqr": ()}
LOOPS = ("control_p_d", "control_p_b", "control_s_d", "control_s_b", "control_2s_d", "control_2s_b",
         "control_stw_direct", "control_rasmc_direct", "control_l_d", "control_l_b", "control_lqr_direct")
#: The ultimate-set runs: simulated time, the final window, and the bounds over it (rad, rad/s,
#: m/s). The shipped loops end within 1e-3 of them in 4 s from theta(0) = 0.1 (the discrete
#: sliding modes' chattering is below 2e-3 rad/s); a bound is what "back at rest" means here, the
#: same as the region of attraction's converged run.
ULTIMATE_DURATION, ULTIMATE_WINDOW = 4.0, 1.0
ULTIMATE_BOUNDS = {"theta": 0.01, "theta_dot": 0.05, "v": 0.05}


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


def ultimate_sets(inputs, backend, loops=LOOPS, duration: float = ULTIMATE_DURATION) -> dict[str, dict]:
    """Each loop of `loops` at rest from theta(0), reference at rest, for `duration`: its outcome and
    the largest |theta|, |theta_dot|, |v| over the last `ULTIMATE_WINDOW` (`backend` runs it)."""
    from ..simulation import Run, simulate
    from ..simulation.scenarios.scenario_runs import constant_reference, initial_state, simulation_settings

    settings = simulation_settings(inputs.scenarios, inputs.params) | {"log_period": inputs.control.dt}
    out = {}
    for function in loops:
        run = Run(function, constant_reference(0.0, 0.0), initial_state(inputs.scenarios), duration, inputs.gains(),
                  np.array(inputs.params.vector()), **settings)
        log = simulate(run, backend)
        window = log.time >= log.time[-1] - ULTIMATE_WINDOW
        out[function] = {"failed_at": log.failed_at, "failure": log.failure,
                         **{name: float(np.abs(log.column(name)[window]).max()) for name in ULTIMATE_BOUNDS}}
    return out


def inner_loop_check(inputs, loops=LOOPS, model: str = "derived", backend=None,
                     duration: float = ULTIMATE_DURATION) -> Check:
    """Every loop of `loops` at the control period of `inputs`: FAIL when an eigenvalue lies
    outside the unit circle (beyond `UNIT_CIRCLE_MARGIN`), or, with a `backend` to run them, when a
    loop's ultimate set from theta(0) at rest is beyond `ULTIMATE_BOUNDS` or its run fails."""
    gains, p = inputs.gains(model), inputs.params.vector()
    code = generated_module(model)
    lines = [f"Control period {inputs.control.dt * 1e3:g} ms, model `{model}`, at upright rest with the "
             "reference at rest.", "",
             "| loop | switching gains zeroed | what the eigenvalues say | spectral radius | largest eigenvalues | "
             "modes at z = 1 | verdict |",
             "|---|---|---|---|---|---|---|"]
    numbers, failed = {}, []
    for function in loops:
        z = discrete_loop_eigenvalues(model, function, gains, p)
        radius = float(np.abs(z).max())
        marginal = int(np.sum(np.abs(z - 1) < MARGINAL_BAND))
        top = sorted(z, key=lambda w: -abs(w))[:3]
        ok = radius <= 1 + UNIT_CIRCLE_MARGIN
        failed += [] if ok else [function]
        switching = SWITCHING_GAINS[code.CONTROLLERS[function][0]]
        zeroed = ", ".join(switching) or "none"
        meaning = ("necessary condition only (the switching terms left out)" if switching
                   else "the whole law: local stability")
        lines.append(f"| {function} | {zeroed} | {meaning} | {radius:.6g} | "
                     f"{', '.join(fmt(complex(w), 6) for w in top)} | {marginal} | {'PASS' if ok else 'FAIL'} |")
        numbers[function] = {"spectral_radius": radius, "modes_at_1": marginal, "switching_left_out": bool(switching),
                             "eigenvalues": [[float(w.real), float(w.imag)] for w in z]}
    lines += ["", f"Unstable: |z| > 1 + {UNIT_CIRCLE_MARGIN:g}. A mode at z = 1 (within {MARGINAL_BAND:g}) is a "
              "surface held by the equivalent control (driven to zero only by the switching terms the "
              "linearization cannot represent) or the y error, on which the outer laws do not act at v_r = 0."]
    beyond = []
    if backend is not None:
        sets = ultimate_sets(inputs, backend, loops, duration)
        bounds = ULTIMATE_BOUNDS
        lines += ["", f"The conclusion: the discrete loop's ultimate set. Each loop from theta(0) = "
                  f"{inputs.scenarios.initial_theta:g} rad at rest for {duration:g} s with the limits and motors of "
                  "the "
                  f"settings files; the largest values over the last {ULTIMATE_WINDOW:g} s against "
                  + ", ".join(f"|{k}| <= {v:g}" for k, v in bounds.items()) + ".", "",
                  "| loop | outcome | " + " | ".join(f"max \\|{k}\\|" for k in bounds) + " | verdict |",
                  "|---|---|" + "---|" * len(bounds) + "---|"]
        for function, found in sets.items():
            over = [k for k, v in bounds.items() if not found[k] <= v]
            bad = found["failed_at"] is not None or bool(over)
            if found["failed_at"] is not None:
                beyond.append(f"{function} fails at {found['failed_at']:.3g} s ({found['failure']})")
            elif over:
                beyond.append(f"{function} ends beyond the ultimate bound in " + ", ".join(
                    f"|{k}| {found[k]:.3g} > {bounds[k]:g}" for k in over))
            outcome = "stayed up" if found["failed_at"] is None else f"fell at {found['failed_at']:.3g} s"
            lines.append(f"| {function} | {outcome} | " + " | ".join(f"{found[k]:.3g}" for k in bounds)
                         + f" | {'FAIL' if bad else 'PASS'} |")
            numbers[function]["ultimate"] = found
        lines += [f"- **{b}**" for b in beyond]
    else:
        lines += ["", "The ultimate-set runs were not made (no backend given)."]
    problems = [f"{f} (|z| = {numbers[f]['spectral_radius']:.4g})" for f in failed]
    summary = ("; ".join((["unstable: " + ", ".join(problems)] if problems else []) + beyond) if problems or beyond else
               "every loop's linearized period map inside the unit circle (for the sliding modes a necessary "
               "condition only)" + ("; every loop back within the ultimate bound" if backend is not None else ""))
    return Check("inner-loop-discrete", "The discrete closed loop at the control period: linearized, and its "
                 "ultimate set", not (failed or beyond), summary, lines, numbers, kind="conclusion")
