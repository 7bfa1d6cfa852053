"""SymPy symbols of the TWIP model, named as in the paper.

Parameters stay symbolic throughout the derivation; their values come from a parameter file at code
generation time. The order of `PARAMETERS` is the order of the run-time parameter vector `p`.
"""

import sympy as sp

from ..params.names import PARAMETER_NAMES, STATE_NAMES, TORQUE_NAMES  # noqa: F401  (re-exported beside STATE, TORQUES)

PARAMETERS: tuple[sp.Symbol, ...] = tuple(sp.Symbol(name, positive=True) for name in PARAMETER_NAMES)
g, M_W, m, r, l, J_W, J_theta, J_delta, D = PARAMETERS

# Configuration of the full (unreduced) system: axle-centre position, heading, tilt, wheel angles.
# theta_l, theta_r are absolute wheel angles about the axle (not relative to the body).
x, y, delta, theta, theta_l, theta_r = sp.symbols("x y delta theta theta_l theta_r", real=True)
CONFIGURATION = (x, y, delta, theta, theta_l, theta_r)

# Reduced velocities z_dot = [omega, v, theta_dot] of eq. (2)-(3).
omega, v, theta_dot = sp.symbols("omega v theta_dot", real=True)
omega_dot, v_dot, theta_ddot = sp.symbols("omega_dot v_dot theta_ddot", real=True)

# Longitudinal displacement x_v (x_v_dot = v).
x_v = sp.Symbol("x_v", real=True)

#: State of the plant function xdot = F(x, u), in the order of STATE_NAMES.
STATE = (x, y, delta, omega, x_v, v, theta, theta_dot)

# Inputs: wheel motor torques u = [tau_l, tau_r] (eq. 1), and the paper's combinations
# tau_omega = tau_r - tau_l, tau_v = tau_r + tau_l (below eq. 6).
tau_l, tau_r = sp.symbols("tau_l tau_r", real=True)
TORQUES = (tau_l, tau_r)
tau_omega, tau_v = sp.symbols("tau_omega tau_v", real=True)
