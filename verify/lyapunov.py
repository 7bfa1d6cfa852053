"""Checks of the paper's stability claims: the algebra of Theorem 5 and of the DMLF law, and the
gain conditions of Theorems 1 and 2.

The outer-loop checks differentiate the Lyapunov candidate along the error dynamics (34) with the
vehicle commanded exactly (v = v_d, omega = omega_d: the ideal inner loop the proofs assume) and
compare with the printed result (the laws are looked up in `control_laws` at call time, so a
test may substitute a mutated one); `backstepping_residual` is V_dot - (40) with omega left free, so
that it also shows how an inner-loop error omega - omega_d enters.
"""

from __future__ import annotations

import math

import sympy as sp

from ..derivation import control_laws
from ..derivation.control_symbols import GAIN_NAMES, GAINS, omega_r, v_r
from ..derivation.symbols import omega

x_e, y_e, delta_e = sp.symbols("x_e y_e delta_e", real=True)
omega_dot = sp.Symbol("omega_dot", real=True)
_k = dict(zip(GAIN_NAMES, GAINS))


def _error_dynamics(v, w):
    """(34): x_e_dot, y_e_dot, delta_e_dot for commanded v and the vehicle's omega w."""
    return (y_e * w - v + v_r * sp.cos(delta_e), -x_e * w + v_r * sp.sin(delta_e), omega_r - w)


def backstepping_residual() -> sp.Expr:
    """V_dot of (38) minus the right-hand side of (40), with v = v_d of (37) and omega free.

    Theorem 5's algebra holds when this equals sin(delta_e/2) (omega_d - omega) / lambda_3, which
    vanishes for omega = omega_d.
    """
    l1, l2, l3, l4 = (_k[f"lambda_{i}"] for i in range(1, 5))
    x_bar = x_e - l1 * sp.tanh(omega) * y_e                                   # (35)
    V = x_bar**2 / 2 + y_e**2 / 2 + 2 / l3 * (1 - sp.cos(delta_e / 2))        # (38)
    v_d = control_laws.backstepping_v_d(_k, x_e, y_e, delta_e, omega_dot)
    rates = _error_dynamics(v_d, omega)
    V_dot = (sum(sp.diff(V, s) * r for s, r in zip((x_e, y_e, delta_e), rates))
             + sp.diff(V, omega) * omega_dot)
    printed = (-l2 * x_bar**2 - l1 * omega * sp.tanh(omega) * y_e**2
               - l4 / l3 * sp.sin(delta_e / 2) ** 2)                          # (40)
    return V_dot - printed


def backstepping_inner_loop_term() -> sp.Expr:
    """What `backstepping_residual` must equal: sin(delta_e/2) (omega_d - omega) / lambda_3."""
    return sp.sin(delta_e / 2) * (control_laws.backstepping_omega_d(_k, y_e, delta_e) - omega) / _k["lambda_3"]


def dmlf_lyapunov_rate() -> tuple[sp.Expr, sp.Expr]:
    """(V_dot along (34) under the DMLF law, the expected -k_x x_e^2 - v_r k_delta/k_y sin^2 delta_e)
    for V = (x_e^2 + y_e^2)/2 + (1 - cos delta_e)/k_y."""
    V = (x_e**2 + y_e**2) / 2 + (1 - sp.cos(delta_e)) / _k["k_y"]
    v_d, omega_d = control_laws.dmlf(_k, x_e, y_e, delta_e)
    rates = _error_dynamics(v_d, omega_d)
    V_dot = sum(sp.diff(V, s) * r for s, r in zip((x_e, y_e, delta_e), rates))
    expected = -_k["k_x"] * x_e**2 - v_r * _k["k_delta"] / _k["k_y"] * sp.sin(delta_e) ** 2
    return V_dot, expected


def super_twisting_lipschitz_bound(k_a: float, k_b: float) -> float:
    """The largest L with k_b > (k_a^3 + (4 k_a - 8) L^2) / (k_a (4 k_a - 8)) (Theorems 1 and 2);
    0 when no L >= 0 satisfies it, NaN when k_a <= 2 (the theorems need k_a > 2)."""
    if k_a <= 2:
        return float("nan")
    room = k_b * k_a * (4 * k_a - 8) - k_a**3
    return math.sqrt(room / (4 * k_a - 8)) if room > 0 else 0.0
