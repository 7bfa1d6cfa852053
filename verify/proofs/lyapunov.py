"""V = z' P z of the sampled certificate (`twip.verify.region_of_attraction.certificate`): P of
J' P J - P = -(Q + K' R K), J the Jacobian at upright rest of one period of the generated controller
and RK4 plant, Q, R the weights of ``[lqr]``. The proofs use the same V (rounded to rationals of 17
significant digits), so that their levels compare with the sampled one."""

from __future__ import annotations

from fractions import Fraction

import numpy as np


def verify_inputs():
    """The `VerifyInputs` of the shipped settings files."""
    from ...params import load_params
    from ...params.control import load_control
    from ...params.scenarios import load_scenarios
    from ..verify_runs import VerifyInputs
    return VerifyInputs(load_params(), load_control(), load_scenarios())


def sampled_P(inputs=None) -> np.ndarray:
    """P of the sampled certificate for `inputs` (a `VerifyInputs`; default the shipped files)."""
    from scipy.linalg import solve_discrete_lyapunov

    from ...params.control import LQR_GAIN_KEYS
    from .. import region_of_attraction as roa
    inputs = inputs or verify_inputs()
    J = roa.period_jacobian(roa.period_map(inputs, roa.CERTIFIED))
    lqr = inputs.control.gains["lqr"]
    K = np.array([[lqr[key] for key in LQR_GAIN_KEYS[:4]]])
    Q = np.diag([lqr[q] for q in ("q_e_xv", "q_e_v", "q_theta", "q_theta_dot")]) + lqr["r_v"] * K.T @ K
    P = solve_discrete_lyapunov(J.T, Q)
    return (P + P.T) / 2


def rational(P: np.ndarray) -> list:
    """P rounded to 17 significant digits, made exactly symmetric."""
    n = len(P)
    return [[Fraction(f"{P[min(i, j), max(i, j)]:.17g}") for j in range(n)] for i in range(n)]
