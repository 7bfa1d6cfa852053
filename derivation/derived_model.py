"""The TWIP model derived from first principles (Lagrange–d'Alembert with rolling constraints)."""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import sympy as sp

from . import lagrange_dalembert, twip_mechanics
from .model import Model
from .state_space import TORQUE_SPLIT, plant_rhs
from .symbols import CONFIGURATION, TORQUES, delta, l, m, omega, theta, theta_dot, v
from .trig import TrigField, reduce_trig_matrix, vanishes

# Rates of the wheel-angle coordinates q = [theta_l, theta_r, theta] of eq. (1).
theta_l_dot, theta_r_dot = sp.symbols("theta_l_dot theta_r_dot", real=True)

# nu = Phi q_dot for the two choices of independent velocities.
_PHI_Z = sp.Matrix([  # z_dot = [omega, v, theta_dot]
    [0, 0, 1, 0, 0, 0],
    [sp.cos(delta), sp.sin(delta), 0, 0, 0, 0],
    [0, 0, 0, 1, 0, 0],
])
_PHI_Q = sp.Matrix([  # q_dot = [theta_l_dot, theta_r_dot, theta_dot]
    [0, 0, 0, 0, 1, 0],
    [0, 0, 0, 0, 0, 1],
    [0, 0, 0, 1, 0, 0],
])


def _mechanics():
    """T, V, A and Q of `twip_mechanics`, which both reductions start from."""
    return (twip_mechanics.kinetic_energy(), twip_mechanics.potential_energy(),
            twip_mechanics.rolling_constraints(), twip_mechanics.generalized_forces())


def _reduce(mechanics, Phi, nu):
    T, V, A, Q = mechanics
    return lagrange_dalembert.reduce(T, V, CONFIGURATION, twip_mechanics.CONFIGURATION_RATES, A, Phi, Q, TORQUES, nu)


def affine_form(reduced: lagrange_dalembert.ReducedDynamics):
    """f and g of eqs. (4)-(6): z_ddot = f + diag(g) [tau_omega, tau_v, tau_v].

    Raises
    ------
    ArithmeticError
        If tau_omega reaches v or theta, or tau_v reaches omega: the decoupling that eqs. (4)-(6)
        assume would not hold.
    """
    drift = -(reduced.velocity_terms + reduced.gravity)
    inputs = reduced.input_matrix * TORQUE_SPLIT
    field = TrigField([*reduced.mass_matrix, *drift, *inputs])
    M_inv = field.inverse(field.domain_matrix(reduced.mass_matrix))
    f = field.simplified_matrix(M_inv * field.domain_matrix(drift))
    gains = field.simplified_matrix(M_inv * field.domain_matrix(inputs))
    for (row, col) in ((0, 1), (1, 0), (2, 0)):
        if gains[row, col] != 0:
            raise ArithmeticError(f"input gain [{row}, {col}] = {gains[row, col]} should vanish")
    g = sp.Matrix([gains[0, 0], gains[1, 1], gains[2, 1]])
    return f, g


_NU_Q = (theta_l_dot, theta_r_dot, theta_dot)


def _reduce_in_q(mechanics) -> tuple[lagrange_dalembert.ReducedDynamics, sp.Matrix]:
    """Eq. (1) in q = [theta_l, theta_r, theta], and its V."""
    reduced = _reduce(mechanics, _PHI_Q, _NU_Q)
    return reduced, lagrange_dalembert.velocity_matrix(reduced.velocity_terms, _NU_Q)


def derive() -> Model:
    """Derive every matrix of the `Model` from the Lagrangian (a second or so of SymPy), cached by
    the caller.

    The reduction in q (eq. (1), which no generated function uses) runs in a second process while
    this one reduces in z and derives f and g: two cores halve the wait. Both start from the same
    energies and constraints, built once, here.
    """
    nu_z = (omega, v, theta_dot)
    mechanics = _mechanics()
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork")) as pool:
        reduction_in_q = pool.submit(_reduce_in_q, mechanics)
        in_z = _reduce(mechanics, _PHI_Z, nu_z)
        f, g = affine_form(in_z)
        in_q, V_q = reduction_in_q.result()
    M_bar = in_z.mass_matrix
    upright = {theta: 0}
    beta = sp.factor(M_bar[1:, 1:].det())
    expressions = {
        # eq. (3) in z = [omega, v, theta_dot]
        "M_bar": M_bar,
        "V_bar": lagrange_dalembert.velocity_matrix(in_z.velocity_terms, nu_z),
        "G_bar": in_z.gravity,
        "B_bar": in_z.input_matrix,
        # eq. (1) in q = [theta_l, theta_r, theta]
        "M": in_q.mass_matrix,
        "V": V_q,
        "G": in_q.gravity,
        "B": in_q.input_matrix,
        # eq. (2): q_dot = H z_dot
        "H": reduce_trig_matrix(_PHI_Q * in_z.velocity_map),
        # the paper's shorthands, read off the derived M_bar
        "alpha": sp.Matrix([sp.factor(M_bar[0, 0] - m * l**2 * sp.sin(theta) ** 2)]),
        "P": sp.Matrix([M_bar[2, 2]]),
        "Q": sp.Matrix([M_bar[1, 1]]),
        "beta": sp.Matrix([beta]),
        "f": f,
        "g": g,
        "xdot": plant_rhs(f, g),
    }
    if not vanishes(expressions["alpha"][0].subs(upright) - M_bar[0, 0].subs(upright)):
        raise ArithmeticError("M_bar[0, 0] is not alpha + m l^2 sin^2(theta)")
    return Model("derived", expressions)
