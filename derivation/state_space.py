"""The plant right-hand side xdot = F(x, u) from the affine form of eqs. (4)-(6) and (32).

Shared by every model variant, so that the derived and the paper's printed model differ only in
f and g.
"""

from __future__ import annotations

import sympy as sp

from .symbols import delta, omega, tau_l, tau_omega, tau_r, tau_v, theta_dot, v

#: (tau_l, tau_r) in terms of (tau_omega, tau_v) = (tau_r - tau_l, tau_r + tau_l) (below eq. 6).
TORQUE_SPLIT = sp.Matrix([[-sp.Rational(1, 2), sp.Rational(1, 2)], [sp.Rational(1, 2), sp.Rational(1, 2)]])


def plant_rhs(f: sp.Matrix, g: sp.Matrix) -> sp.Matrix:
    """xdot for the state (x, y, delta, omega, x_v, v, theta, theta_dot) and u = (tau_l, tau_r).

    Parameters
    ----------
    f, g : sympy.Matrix
        3x1 drift and input gains of omega_dot = f1 + g1 tau_omega (4), v_dot = f2 + g2 tau_v (5),
        theta_ddot = f3 + g3 tau_v (6).
    """
    torques = {tau_omega: tau_r - tau_l, tau_v: tau_r + tau_l}
    omega_dot = (f[0] + g[0] * tau_omega).subs(torques)
    v_dot = (f[1] + g[1] * tau_v).subs(torques)
    theta_ddot = (f[2] + g[2] * tau_v).subs(torques)
    return sp.Matrix([
        v * sp.cos(delta),  # (32)
        v * sp.sin(delta),  # (32)
        omega,              # (32)
        omega_dot,          # (4)
        v,                  # x_v_dot = v
        v_dot,              # (5)
        theta_dot,
        theta_ddot,         # (6)
    ])
