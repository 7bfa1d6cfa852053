"""Geometry, energies, rolling constraints and motor forces of the TWIP vehicle.

Assumptions (section 3 of the paper, made explicit where the paper is silent):

- rigid body of mass m, centre of mass at distance l above the axle on the body's Z axis; theta is
  the tilt about the axle, positive when the centre of mass leans forward;
- body inertia about its centre of mass is diag(J_delta, J_theta, J_delta) in body axes. Table 1
  gives only J_theta (pitch) and J_delta (yaw); taking the roll inertia equal to J_delta makes the
  body's own yaw inertia independent of tilt, as the paper's M_bar[0, 0] = alpha + m l^2 sin^2(theta)
  implies;
- each wheel is a mass M_W at its centre with inertia J_W about the axle; its inertia about a
  diameter is not in Table 1 and is taken as zero;
- the wheels roll without slipping or skidding (nonholonomic constraints);
- motor dynamics, bearing friction and damping are ignored; each motor torque acts between the body
  and its wheel about the axle.
"""

from __future__ import annotations

import sympy as sp

from .symbols import (
    CONFIGURATION,
    J_W,
    M_W,
    D,
    J_delta,
    J_theta,
    delta,
    g,
    l,
    m,
    r,
    tau_l,
    tau_r,
    theta,
    theta_l,
    theta_r,
    x,
    y,
)
from .trig import TrigField, reduce_trig, reduce_trig_matrix, time_derivative_trig, vanishes

#: Rates of the configuration, in the order of `CONFIGURATION`.
CONFIGURATION_RATES = sp.symbols("x_dot y_dot delta_dot theta_dot_q theta_l_dot theta_r_dot", real=True)
_rate = dict(zip(CONFIGURATION, CONFIGURATION_RATES))


def _rot_z(angle):
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _rot_y(angle):
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _time_derivative(matrix: sp.Matrix) -> sp.Matrix:
    """d/dt of a matrix of expressions in the configuration, by the chain rule."""
    return time_derivative_trig(matrix, _rate)


def _body_angular_velocity(R: sp.Matrix) -> sp.Matrix:
    """Angular velocity in body axes: the vector of the skew matrix R^T R_dot."""
    field = TrigField([*R, *_rate.values()])
    rates = {q: field.element(rate) for q, rate in _rate.items()}
    R = field.domain_matrix(R)
    R_dot = R.applyfunc(lambda e: field.time_derivative(e, rates))
    W = field.simplified_matrix(R.transpose() * R_dot, factor=False)
    return sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])


def _kinetic_energy(mass, position, R, inertia_body):
    velocity = _time_derivative(position)
    Omega = _body_angular_velocity(R)
    return sp.Rational(1, 2) * mass * (velocity.T * velocity)[0] + sp.Rational(1, 2) * (
        Omega.T * inertia_body * Omega
    )[0]


axle_centre = sp.Matrix([x, y, r])
R_yaw = _rot_z(delta)
R_body = R_yaw * _rot_y(theta)
body_com = axle_centre + R_body * sp.Matrix([0, 0, l])
# The body frame's Y axis is the axle; the left wheel sits at +D/2 along it.
wheel_centres = {
    "left": axle_centre + R_yaw * sp.Matrix([0, D / 2, 0]),
    "right": axle_centre + R_yaw * sp.Matrix([0, -D / 2, 0]),
}
wheel_rotations = {"left": R_yaw * _rot_y(theta_l), "right": R_yaw * _rot_y(theta_r)}


def kinetic_energy() -> sp.Expr:
    """Kinetic energy of body and both wheels in (q, q_dot)."""
    T = _kinetic_energy(m, body_com, R_body, sp.diag(J_delta, J_theta, J_delta))
    for side in ("left", "right"):
        T += _kinetic_energy(M_W, wheel_centres[side], wheel_rotations[side], sp.diag(0, J_W, 0))
    return sp.expand(reduce_trig(T, factor=False))


def potential_energy() -> sp.Expr:
    """Gravity potential (wheel centres stay at height r and add a constant, dropped)."""
    return m * g * body_com[2]


def rolling_constraints() -> sp.Matrix:
    """A(q) with A q_dot = 0: the contact points of both wheels have zero velocity.

    Each contact point is r below its wheel centre; its velocity is the centre's velocity plus
    Omega_wheel x (-r e_z). Forward and lateral components of both give four rows, of which the two
    lateral rows are the same constraint (no sideways skid of the axle); three independent rows stay.
    """
    rows = []
    forward, lateral = R_yaw[:, 0], R_yaw[:, 1]
    for side in ("left", "right"):
        R = wheel_rotations[side]
        omega_world = R * _body_angular_velocity(R)
        contact_velocity = _time_derivative(wheel_centres[side]) + omega_world.cross(
            sp.Matrix([0, 0, -r])
        )
        rows.append((forward.T * contact_velocity)[0])
        rows.append((lateral.T * contact_velocity)[0])
    A4 = sp.Matrix(rows).jacobian(sp.Matrix(CONFIGURATION_RATES))
    A4 = reduce_trig_matrix(A4)
    if not vanishes(A4.row(1) - A4.row(3)):
        raise ArithmeticError("lateral no-skid rows of the two wheels should coincide")
    return sp.Matrix.vstack(A4.row(0), A4.row(2), A4.row(1))


def generalized_forces() -> sp.Matrix:
    """Q(u) from the motors' power tau_l (theta_l_dot - theta_dot) + tau_r (theta_r_dot - theta_dot)."""
    power = tau_l * (_rate[theta_l] - _rate[theta]) + tau_r * (_rate[theta_r] - _rate[theta])
    return sp.Matrix([sp.diff(power, qd) for qd in CONFIGURATION_RATES])
