"""Symbols of the control laws: reference, controller state, gains, in the paper's names.

The order of each tuple is the slot order of the generated controller's array arguments
``r`` (reference), ``c`` (controller state, passed in and out) and ``k`` (gains).
"""

import sympy as sp

# Reference of the outer loop (33)-(37): pose, velocities and accelerations of the reference
# vehicle (v_r_dot and omega_r_dot feed the analytic rates of v_d and omega_d).
REFERENCE_NAMES = ("x_r", "y_r", "delta_r", "v_r", "omega_r", "v_r_dot", "omega_r_dot")
REFERENCE = tuple(sp.Symbol(name, real=True) for name in REFERENCE_NAMES)
x_r, y_r, delta_r, v_r, omega_r, v_r_dot, omega_r_dot = REFERENCE

# Controller state, explicit and updated once per control period (explicit Euler at period dt).
CONTROLLER_STATE_NAMES = (
    "delta_d",        # integral of omega_d: heading the inner loop tracks, e_delta = delta - delta_d (10)
    "x_vd",           # integral of v_d: e_xv = x_v - x_vd (13)
    "v_d_prev",       # v_d of the previous period, for v_d_dot by backward difference
    "omega_d_prev",   # omega_d of the previous period, for omega_d_dot
    "v_1",            # super-twisting integral term of tau_omega (12)
    "v_2",            # super-twisting integral term of tau_v (17)
    "v_3",            # 2-RASMC nominal integral term, omega loop (23)
    "z_aux1",         # 2-RASMC auxiliary variable, omega loop (24)
    "r_hat1",         # 2-RASMC adaptive gain, omega loop (26)-(27)
    "v_4",            # 2-RASMC nominal integral term, v loop (31)
    "z_aux2",         # 2-RASMC auxiliary variable, v loop (31)
    "r_hat2",         # 2-RASMC adaptive gain, v loop (31)
    "i_omega",        # PID integral of e_omega
    "i_v",            # PID integral of e_v
    "i_theta",        # PID integral of theta
    "e_omega_prev",   # PID: previous e_omega, for its backward-difference derivative
    "e_v_prev",       # PID: previous e_v
    "omega_prev",     # PID, derivative on the measurement: previous omega
    "v_prev",         # PID, derivative on the measurement: previous v
    "d_omega",        # PID, filtered derivative of e_omega (Simulink's N form)
    "d_v",            # PID, filtered derivative of e_v
    "started",        # 0 before the first step (initialises the integrators and differences), then 1
)
CONTROLLER_STATE = tuple(sp.Symbol(name, real=True) for name in CONTROLLER_STATE_NAMES)

# Gains and settings; values come from params/control.toml.
GAIN_NAMES = (
    "dt",                               # control period [s]
    "c_1", "c_2", "c_3", "alpha_s",     # sliding surfaces (10), (13), (15); alpha_s is the paper's alpha
    "k_1", "k_2", "k_3", "k_4",         # super-twisting gains (12), (17), (23), (31)
    "gamma_1", "gamma_2",               # 2-RASMC adaptation (27), (31)
    "rasmc_model_based",                # 0: 2-RASMC as printed (21); 1: model-based equivalent control + (24)-(27)
    "rasmc_signed",                     # 1 (with rasmc_model_based 0): the printed law times the sign of g_1, psi
    "eps_1", "eta_1", "eps_2", "eta_2",  # SMC exponential reaching law: -eps sign(s) - eta s
    "kp_omega", "ki_omega", "kd_omega",  # PID, Table 6
    "kp_v", "ki_v", "kd_v",
    "kp_theta", "ki_theta", "kd_theta",
    "n_filter",                         # PID filtered derivative: coefficient N [1/s] of N s / (s + N)
    "pid_on_measurement", "pid_filtered", "pid_implicit",  # PID form: 1 selects it; all 0: error difference
    "lambda_1", "lambda_2", "lambda_3", "lambda_4",  # backstepping (35)-(37), Table 4
    "k_x", "k_y", "k_delta",            # DMLF (direct Lyapunov tracking law of ref. [16])
    "lqr_k_e_xv", "lqr_k_e_v", "lqr_k_theta", "lqr_k_theta_dot",  # LQR: tau_v = -K_v (e_xv, e_v, theta, theta_dot)
    "lqr_k_e_delta", "lqr_k_e_omega",   # LQR baseline: tau_omega = -K_omega (e_delta, e_omega)
    "rates_analytic",                   # 1: v_d_dot, omega_d_dot by the chain rule; 0: backward differences
    "torque_limit",                     # |tau_l|, |tau_r| limit [N m] (inf: none)
    "anti_windup",                      # 1: every integrator frozen while a wheel torque is at the limit
    "r_hat_dead_zone",                  # 2-RASMC adaptation (27): no growth while |sigma| <= this (0: none)
    "r_hat_leakage",                    # 2-RASMC adaptation (27): sigma-modification rate [1/s] (0: none)
)
GAINS = tuple(sp.Symbol(name, real=True) for name in GAIN_NAMES)

# Diagnostics the controller reports each period (logged by the simulator). tau_omega and tau_v are
# the laws' demands before the saturation of the wheel torques; saturated is 1 when a wheel torque
# was limited in this period, else 0; v_d_dot and omega_d_dot are the rates the laws used.
DIAGNOSTIC_NAMES = ("v_d", "omega_d", "x_e", "y_e", "delta_e", "e_omega", "e_v", "s_1", "S",
                    "sigma_1", "sigma_2", "tau_omega", "tau_v", "saturated", "v_d_dot", "omega_d_dot")
