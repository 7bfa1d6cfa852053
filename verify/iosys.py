"""The generated plant and controllers as python-control systems, and their linearizations.

`plant_iosys` is the generated ``xdot`` (``param`` flavour) as a continuous
`control.NonlinearIOSystem`; `controller_iosys` a generated controller step as a discrete one
(sample time: the control period), so that closed loops can be built with python-control's own
tools: `closed_loop_iosys` interconnects it (`control.interconnect`, signals joined by name) with
`discrete_plant_iosys`, the plant over one control period by RK4 as the simulator integrates it.
`linearization_check` compares `control.linearize` (forward differences) with the generated exact
Jacobian ``linearization`` at upright rest and at the circle's steady turn.
"""

from __future__ import annotations

import control
import numpy as np
from scipy.optimize import fsolve

from ..params.names import (
    CONTROLLER_STATE_NAMES,
    MODEL_NAMES,
    REFERENCE_NAMES,
    STATE_NAMES,
    TORQUE_NAMES,
    Gain,
    State,
    Torque,
)
from ..simulation.loop.backends import generated_module
from ..simulation.loop.closed_loop import rk4
from .check import Check, fmt
from .tolerances import relative_error

#: control.linearize differentiates by forward differences with step 1e-6: truncation error
#: ~1e-6 |F''| / 2 against entries up to ~1e3 (g1 ~ 800), rounding ~1e-16 |F| / 1e-6. Norm-wise
#: relative differences seen: ~1e-8; 1e-5 leaves three orders of margin and still catches a wrong
#: Jacobian entry (any error of one entry above ~1e-2 of the largest).
LINEARIZE_RTOL = 1e-5
#: The circle of the scenario file's study: v_r = 0.5 m/s, omega_r = 0.5 rad/s.
CIRCLE_SPEED, CIRCLE_TURN_RATE = 0.5, 0.5
VELOCITY_STATES = ("omega", "v", "theta", "theta_dot")


def plant_iosys(model: str, p) -> control.NonlinearIOSystem:
    """The generated plant xdot = F(x, u) of `model` with parameters `p`, all states as outputs."""
    code = generated_module(model)
    p = np.array(p, dtype=float)
    return control.nlsys(lambda t, x, u, params: code.xdot(x, u, params.get("p", p)), None,
                         inputs=list(TORQUE_NAMES), states=list(STATE_NAMES), outputs=list(STATE_NAMES),
                         name=f"plant_{model}", params={"p": p})


def controller_iosys(model: str, function: str, gains, p) -> control.NonlinearIOSystem:
    """A generated controller step as a discrete system: state c, inputs (x, r), output u = (tau_l,
    tau_r); sample time the control period of `gains`."""
    code = generated_module(model)
    step = getattr(code, function)
    gains, p = np.array(gains, dtype=float), np.array(p, dtype=float)
    nx = len(State)

    def update(t, c, inputs, params):
        return step(inputs[:nx], inputs[nx:], c, gains, p)[1]

    def output(t, c, inputs, params):
        return step(inputs[:nx], inputs[nx:], c, gains, p)[0]

    return control.nlsys(update, output, inputs=list(STATE_NAMES) + list(REFERENCE_NAMES),
                         states=list(CONTROLLER_STATE_NAMES), outputs=list(TORQUE_NAMES),
                         dt=float(gains[Gain.dt]), name=f"{model}_{function}")


def discrete_plant_iosys(model: str, p, dt: float, substeps: int = 1) -> control.NonlinearIOSystem:
    """The generated plant over one control period of zero-order hold, by `substeps` RK4 steps
    (`twip.simulation.loop.closed_loop.rk4`, as `simulate` integrates it); all states as outputs."""
    code = generated_module(model)
    p, h = np.array(p, dtype=float), dt / substeps

    def update(t, x, u, params):
        for _ in range(substeps):
            x = rk4(code.xdot, x, u, p, h)
        return x

    return control.nlsys(update, None, inputs=list(TORQUE_NAMES), states=list(STATE_NAMES), outputs=list(STATE_NAMES),
                         dt=dt, name=f"plant_{model}_discrete")


def closed_loop_iosys(model: str, function: str, gains, p, substeps: int = 1) -> control.InterconnectedSystem:
    """Controller and discrete plant joined by python-control: input the reference, output the
    plant's state; its state is the plant's then the controller's (zeros before the first step)."""
    controller = controller_iosys(model, function, gains, p)
    plant = discrete_plant_iosys(model, p, controller.dt, substeps)
    return control.interconnect([plant, controller], inplist=list(REFERENCE_NAMES), outlist=list(STATE_NAMES),
                                inputs=list(REFERENCE_NAMES), outputs=list(STATE_NAMES), name=f"closed_loop_{function}")


def steady_turn(model: str, p, speed: float = CIRCLE_SPEED, turn_rate: float = CIRCLE_TURN_RATE):
    """(x, u) of steady turning: omega, v constant, theta constant (the tilt that balances the
    centrifugal term), found by solving omega_dot = v_dot = theta_ddot = 0 for (theta, tau_l, tau_r)."""
    code = generated_module(model)
    p = np.array(p, dtype=float)
    rates = [State[n] for n in ("omega", "v", "theta_dot")]

    def state(theta):
        x = np.zeros(len(State))
        x[State.omega], x[State.v] = turn_rate, speed
        x[State.theta] = theta
        return x

    solution = fsolve(lambda z: code.xdot(state(z[0]), z[1:], p)[rates], np.zeros(3), xtol=1e-13)
    return state(solution[0]), solution[1:]


def operating_points(model: str, p) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The operating points the linearization is compared at: upright rest and a steady turn."""
    return {"upright rest": (np.zeros(len(State)), np.zeros(len(Torque))),
            f"steady turn (v = {CIRCLE_SPEED}, omega = {CIRCLE_TURN_RATE})": steady_turn(model, p)}


def _rank(A, B) -> int:
    return int(np.linalg.matrix_rank(control.ctrb(A, B)))


def linearization_check(p, models=MODEL_NAMES) -> Check:
    """control.linearize of `plant_iosys` against the generated Jacobian, with poles and
    controllability at every operating point, for each model."""
    lines = ["| model | operating point | theta [rad] | rel. diff. python-control vs exact | poles (exact) "
             "| ctrb rank full | ctrb rank (omega, v, theta, theta_dot) |", "|---|---|---|---|---|---|---|"]
    numbers, worst = {}, 0.0
    for model in models:
        code = generated_module(model)
        sub = [State[n] for n in VELOCITY_STATES]
        for point, (x0, u0) in operating_points(model, p).items():
            numeric = control.linearize(plant_iosys(model, p), x0, u0)
            A, B = (np.array(a).reshape(len(x0), -1) for a in code.linearization(x0, u0, np.asarray(p, float)))
            error = relative_error(np.hstack([numeric.A, numeric.B]), np.hstack([A, B]))
            worst = max(worst, error)
            poles = np.linalg.eigvals(A)
            full, part = _rank(A, B), _rank(A[np.ix_(sub, sub)], B[sub, :])
            shown = ", ".join(fmt(complex(z), 4) for z in sorted(poles, key=lambda z: (z.real, z.imag))
                              if abs(z) > 1e-9)
            zeros = int(sum(abs(z) <= 1e-9 for z in poles))
            lines.append(f"| {model} | {point} | {x0[code.STATE.index('theta')]:.5g} | {error:.1e} | "
                         f"{shown}, 0 (x{zeros}) | {full}/8 | {part}/4 |")
            numbers[f"{model}: {point}"] = {
                "theta": float(x0[State.theta]), "u": u0.tolist(), "relative_difference": error,
                "poles": [[float(z.real), float(z.imag)] for z in poles], "ctrb_rank": full, "ctrb_rank_velocity": part}
    lines += ["", f"Tolerance {LINEARIZE_RTOL:g} (norm-wise relative): python-control differentiates by forward "
              "differences (step 1e-6), the generated `linearization` is the exact Jacobian. At rest x, y and "
              "x against x_v are reached only by turning, which a linearization does not see (rank 5 of 8 is "
              "expected there); the 4-state block is the inner loop's subsystems (7)-(9)."]
    velocity_ok = all(entry["ctrb_rank_velocity"] == 4 for entry in numbers.values())
    passed = worst <= LINEARIZE_RTOL and velocity_ok
    summary = (f"largest difference {worst:.1e} (<= {LINEARIZE_RTOL:g}); (omega, v, theta, theta_dot) "
               f"{'controllable' if velocity_ok else 'NOT controllable'} at every point")
    return Check("linearization", "Linearization with python-control (plant as a NonlinearIOSystem)",
                 passed, summary, lines, numbers | {"worst_relative_difference": worst}, kind="implementation")
