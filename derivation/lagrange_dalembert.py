"""Equations of motion of a nonholonomic system by the Lagrange–d'Alembert principle.

For a Lagrangian L(q, q_dot) = T - V, linear velocity constraints A(q) q_dot = 0 and generalised
forces Q = B_full(q) u, the constrained equations are

    M(q) q_ddot + c(q, q_dot) + G(q) = B_full(q) u + A(q)^T lambda.

The multipliers lambda are eliminated with a velocity map q_dot = S(q) nu whose columns span the
null space of A (A S = 0): premultiplying by S^T and substituting q_ddot = S nu_dot + S_dot nu gives
the reduced equations in the independent velocities nu,

    S^T M S nu_dot + S^T (M S_dot nu + c) + S^T G = S^T B_full u.

Writing L directly in nu as if nu were the rates of free coordinates is not this, and drops the
terms that the constraint forces contribute; this module never does that.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .trig import TrigField, inverse_trig, vanishes


@dataclass(frozen=True)
class ReducedDynamics:
    """M_bar(q) nu_dot + c_bar(q, nu) + G_bar(q) = B_bar(q) u in the independent velocities nu."""

    mass_matrix: sp.Matrix
    velocity_terms: sp.Matrix
    gravity: sp.Matrix
    input_matrix: sp.Matrix
    velocity_map: sp.Matrix


def euler_lagrange_terms(T: sp.Expr, V: sp.Expr, q, q_dot):
    """Split d/dt(dL/dq_dot) - dL/dq into M(q) q_ddot + c(q, q_dot) + G(q).

    Returns
    -------
    M, c, G : sympy.Matrix
        Full mass matrix, velocity-dependent terms and gravity terms.
    """
    q, q_dot = list(q), list(q_dot)
    # differentiated as polynomials in the rates and the sines and cosines of the angles
    field = TrigField([T, V, *q_dot])
    T, V, *rates = field.elements
    d = field.derivative
    momentum = [d(T, qd) for qd in q_dot]
    M = [[d(p, qd) for qd in q_dot] for p in momentum]
    c = [sum((d(p, qj) * rate for qj, rate in zip(q, rates)), field.domain.zero) - d(T, qi)
         for p, qi in zip(momentum, q)]
    G = [d(V, qi) for qi in q]

    def expand(entries):
        return sp.Matrix([[field.simplified(e, factor=False) for e in row] for row in entries])

    return expand(M), expand([[e] for e in c]), expand([[e] for e in G])


def velocity_map(A: sp.Matrix, quasi_velocity_rows: sp.Matrix) -> sp.Matrix:
    """S(q) with q_dot = S nu for the constraints A q_dot = 0 and the definitions nu = Phi q_dot.

    Stacking [A; Phi] q_dot = [0; nu] and inverting gives S as the last columns of the inverse,
    so that A S = 0 and Phi S = I hold by construction (checked here).
    """
    stacked = A.col_join(quasi_velocity_rows)
    if stacked.shape[0] != stacked.shape[1]:
        raise ValueError(
            f"constraints ({A.shape[0]}) and velocity definitions ({quasi_velocity_rows.shape[0]}) "
            f"must add up to the number of coordinates ({A.shape[1]})"
        )
    inverse = inverse_trig(stacked, factor=False)
    S = inverse[:, A.shape[0]:]
    if not vanishes(A * S):
        raise ArithmeticError("velocity map does not annihilate the constraints")
    return S


def reduce(T, V, q, q_dot, A, quasi_velocity_rows, generalized_forces, inputs, nu) -> ReducedDynamics:
    """Reduced nonholonomic equations of motion in the velocities `nu`.

    Parameters
    ----------
    T, V : sympy.Expr
        Kinetic and potential energy in (q, q_dot).
    q, q_dot : sequence of sympy.Symbol
        Full configuration and its rates.
    A : sympy.Matrix
        Constraint matrix, A(q) q_dot = 0.
    quasi_velocity_rows : sympy.Matrix
        Phi(q) defining nu = Phi q_dot.
    generalized_forces : sympy.Matrix
        Q(q, u), linear in the inputs.
    inputs : sequence of sympy.Symbol
        u.
    nu : sequence of sympy.Symbol
        Symbols for the independent velocities.
    """
    q, q_dot, nu = sp.Matrix(q), sp.Matrix(q_dot), sp.Matrix(nu)
    M, c, G = euler_lagrange_terms(T, V, q, q_dot)
    S = velocity_map(A, quasi_velocity_rows)
    on_constraint = dict(zip(q_dot, S * nu))
    S_dot_nu = sum((S.diff(qi) * on_constraint[qd] for qi, qd in zip(q, q_dot)), sp.zeros(*S.shape)) * nu
    c_on_constraint = M.subs(on_constraint) * S_dot_nu + c.subs(on_constraint)
    B_full = sp.Matrix(generalized_forces).jacobian(sp.Matrix(inputs))
    # the products in one field, each entry reduced modulo sin^2 + cos^2 - 1 (see trig.py)
    field = TrigField([*S, *M, *c_on_constraint, *G, *B_full])
    S_, M, c_on_constraint, G, B_full = (field.domain_matrix(m) for m in (S, M, c_on_constraint, G, B_full))
    S_T = S_.transpose()
    M_bar = field.simplified_matrix(S_T * M * S_)
    c_bar = field.simplified_matrix(S_T * c_on_constraint, factor=False)
    G_bar = field.simplified_matrix(S_T * G)
    B_bar = field.simplified_matrix(S_T * B_full)
    return ReducedDynamics(M_bar, c_bar, G_bar, B_bar, S)


def velocity_matrix(velocity_terms: sp.Matrix, nu) -> sp.Matrix:
    """V(q, nu) with V nu = c for velocity terms c that are quadratic forms in nu.

    The factorisation of c into V nu is not unique; this takes the symmetric one V = (1/2) dc/dnu,
    which satisfies V nu = c by Euler's theorem for homogeneous functions of degree two.
    """
    nu = list(nu)
    field = TrigField([*velocity_terms, *nu])
    c, nu_in_field = field.elements[:len(velocity_terms)], field.elements[len(velocity_terms):]
    V = [[field.derivative(ci, symbol) / 2 for symbol in nu] for ci in c]
    if not all(field.vanishes(sum((v * n for v, n in zip(row, nu_in_field)), -ci)) for row, ci in zip(V, c)):
        raise ArithmeticError("velocity terms are not a quadratic form in nu")
    return sp.Matrix([[field.simplified(v) for v in row] for row in V])
