"""A voltage-limited DC gearmotor at each wheel: the torque it can give falls with its speed.

Beyond the paper, whose plant takes the torques as inputs. Each motor is a brushed DC motor with
a gearbox, described by two datasheet values at its supply voltage: the stall torque T_s and the
no-load speed w_0 of the output shaft. With the armature inductance neglected (its time constant,
about a millisecond, is the control period), the torque is linear in voltage and speed:

    tau = T_s (V / V_s - w / w_0),      V in [-V_s, V_s],

where w is the shaft's speed relative to the body, on which the motor is mounted: the wheel's
absolute rate (v -+ omega D / 2) / r (left -, right +; see twip_mechanics.rolling_constraints)
minus theta_dot. The drive is a torque controller: it asks for the duty V / V_s that gives the
commanded torque, T_cmd / T_s + w / w_0, and the supply clips it to [-1, 1]. At rest the motor
gives up to T_s; at w_0 it gives nothing forward.
"""

from __future__ import annotations

import sympy as sp

from ..params.names import MOTOR_NAMES
from .saturation import saturate
from .symbols import D, omega, r, tau_l, tau_r, theta_dot, v

#: The datasheet values of the motor, in the slot order of the generated function's input (`Motor`).
MOTOR = tuple(sp.Symbol(name, real=True) for name in MOTOR_NAMES)
stall_torque, no_load_speed = MOTOR


def shaft_speeds() -> sp.Matrix:
    """Each motor's output-shaft speed relative to the body [rad/s], (left, right)."""
    return sp.Matrix([(v - omega * D / 2) / r - theta_dot, (v + omega * D / 2) / r - theta_dot])


def motor_expressions() -> dict[str, sp.Matrix]:
    """``dc_motor:u`` (the torques the motors give for commanded torques tau_l, tau_r) and
    ``dc_motor:duty`` (V / V_s of each, within [-1, 1])."""
    duties, torques = [], []
    for command, speed in zip((tau_l, tau_r), shaft_speeds()):
        duty = saturate(command / stall_torque + speed / no_load_speed, 1)
        duties.append(duty)
        torques.append(stall_torque * (duty - speed / no_load_speed))
    return {"dc_motor:u": sp.Matrix(torques), "dc_motor:duty": sp.Matrix(duties)}
