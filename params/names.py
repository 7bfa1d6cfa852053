"""The names and slots every stage shares: one vocabulary, importable without SymPy or NumPy.

Every array the stages hand each other has one slot enum here, in slot order: the plant's state x
(`State`), its wheel torques u (`Torque`), the physical parameters p (`Parameter`, Table 1), the
controller's reference r (`Reference`), state c (`ControllerState`), gains k (`Gain`) and
diagnostics (`Diagnostic`), and a DC motor's datasheet values (`Motor`). A member is the index of
its slot (``x[State.theta]``, ``k[Gain.lambda_3]``); ``State.names()`` is the slot order. The
derivation builds its SymPy symbols from these names, the code generator writes them into the
generated code (the C header's ``TWIP_DERIVED_K_LAMBDA_3`` and the generated Python module's
``K_LAMBDA_3``), and every stage after it indexes arrays with them, never with ``.index("name")``.
Adding a gain is one line in `Gain` (and its source in ``params/control.py``).

Beside the slots: the model variants and the controllers (the combinations of Table 5 and the
baselines) by name.
"""

from __future__ import annotations

from enum import IntEnum, auto


class Slots(IntEnum):
    """The slots of one array: each member is its slot's index, numbered from 0 in the order written."""

    @staticmethod
    def _generate_next_value_(name, start, count, last_values):
        return count

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The slots' names in slot order."""
        return tuple(member.name for member in cls)


class Parameter(Slots):
    """The physical parameters of Table 1, in the order of the generated code's parameter vector p."""

    g = auto()         # acceleration due to gravity [m/s^2]
    M_W = auto()       # mass of a wheel [kg]
    m = auto()         # mass of the body [kg]
    r = auto()         # wheel radius [m]
    l = auto()         # axle to the body's centre of mass [m]
    J_W = auto()       # a wheel's inertia about the axle [kg m^2]
    J_theta = auto()   # the body's inertia about the axle (pitch) [kg m^2]
    J_delta = auto()   # the body's inertia about the vertical (yaw) [kg m^2]
    D = auto()         # track width, between the wheels [m]


class State(Slots):
    """The plant's state x of xdot = F(x, u): the pose (32), the velocities of (2) and the tilt."""

    x = auto()           # axle centre, world frame [m]
    y = auto()           # [m]
    delta = auto()       # heading [rad]
    omega = auto()       # yaw rate delta_dot [rad/s]
    x_v = auto()         # longitudinal displacement [m]
    v = auto()           # longitudinal velocity x_v_dot [m/s]
    theta = auto()       # tilt of the body, positive leaning forward [rad]
    theta_dot = auto()   # [rad/s]


class Torque(Slots):
    """The inputs u of eq. (1): the wheel motors' torques [N m]."""

    tau_l = auto()
    tau_r = auto()


class Reference(Slots):
    """The outer loop's reference (33)-(37): the reference vehicle's pose, velocities and their rates
    (v_r_dot and omega_r_dot feed the analytic rates of v_d and omega_d)."""

    x_r = auto()
    y_r = auto()
    delta_r = auto()
    v_r = auto()
    omega_r = auto()
    v_r_dot = auto()
    omega_r_dot = auto()


class ControllerState(Slots):
    """The controller's state c, passed in and out of each step (explicit Euler at the period dt)."""

    e_delta = auto()        # heading error delta - delta_d (10), delta_d the integral of omega_d: integral of e_omega
    e_xv = auto()           # e_xv = x_v - x_vd (13), x_vd the integral of v_d: integral of e_v
    v_d_prev = auto()       # v_d of the previous period, for v_d_dot by backward difference
    omega_d_prev = auto()   # omega_d of the previous period, for omega_d_dot
    v_1 = auto()            # super-twisting integral term of tau_omega (12)
    v_2 = auto()            # super-twisting integral term of tau_v (17)
    v_3 = auto()            # 2-RASMC nominal integral term, omega loop (23)
    z_aux1 = auto()         # 2-RASMC auxiliary variable, omega loop (24)
    r_hat1 = auto()         # 2-RASMC adaptive gain, omega loop (26)-(27)
    v_4 = auto()            # 2-RASMC nominal integral term, v loop (31)
    z_aux2 = auto()         # 2-RASMC auxiliary variable, v loop (31)
    r_hat2 = auto()         # 2-RASMC adaptive gain, v loop (31)
    i_omega = auto()        # PID integral of e_omega
    i_v = auto()            # PID integral of e_v
    i_theta = auto()        # PID integral of theta
    e_omega_prev = auto()   # PID: previous e_omega, for its backward-difference derivative
    e_v_prev = auto()       # PID: previous e_v
    omega_prev = auto()     # PID, derivative on the measurement: previous omega
    v_prev = auto()         # PID, derivative on the measurement: previous v
    d_omega = auto()        # PID, filtered derivative of e_omega (Simulink's N form)
    d_v = auto()            # PID, filtered derivative of e_v
    started = auto()        # 0 before the first step (initialises the integrators and differences), then 1


class Gain(Slots):
    """The controller's gains and settings k; their values come from ``params/control.toml``."""

    dt = auto()                  # control period [s]
    c_1 = auto()                 # sliding surface s_1 (10)
    c_2 = auto()                 # s_2 (13)
    c_3 = auto()                 # s_3 (13)
    alpha_s = auto()             # S = alpha s_2 + s_3 (15): the paper's alpha
    k_1 = auto()                 # super-twisting gains (12), (17), (23), (31)
    k_2 = auto()
    k_3 = auto()
    k_4 = auto()
    gamma_1 = auto()             # 2-RASMC adaptation (27), (31)
    gamma_2 = auto()
    rasmc_model_based = auto()   # 0: 2-RASMC as printed (21); 1: model-based equivalent control + (24)-(27)
    rasmc_signed = auto()        # 1 (with rasmc_model_based 0): the printed law times the sign of g_1, psi
    eps_1 = auto()               # SMC exponential reaching law: -eps sign(s) - eta s
    eta_1 = auto()
    eps_2 = auto()
    eta_2 = auto()
    kp_omega = auto()            # PID, Table 6
    ki_omega = auto()
    kd_omega = auto()
    kp_v = auto()
    ki_v = auto()
    kd_v = auto()
    kp_theta = auto()
    ki_theta = auto()
    kd_theta = auto()
    n_filter = auto()            # PID filtered derivative: coefficient N [1/s] of N s / (s + N)
    pid_on_measurement = auto()  # PID form: 1 selects it; all three 0: the error difference
    pid_filtered = auto()
    pid_implicit = auto()
    lambda_1 = auto()            # backstepping (35)-(37), Table 4
    lambda_2 = auto()
    lambda_3 = auto()
    lambda_4 = auto()
    k_x = auto()                 # DMLF (direct Lyapunov tracking law of ref. [16])
    k_y = auto()
    k_delta = auto()
    lqr_k_e_xv = auto()          # LQR baseline: tau_v = -K_v (e_xv, e_v, theta, theta_dot)
    lqr_k_e_v = auto()
    lqr_k_theta = auto()
    lqr_k_theta_dot = auto()
    lqr_k_e_delta = auto()       # LQR baseline: tau_omega = -K_omega (e_delta, e_omega)
    lqr_k_e_omega = auto()
    rates_analytic = auto()      # 1: v_d_dot, omega_d_dot by the chain rule; 0: backward differences
    torque_limit = auto()        # |tau_l|, |tau_r| limit [N m] (inf: none)
    motor_stall_torque = auto()  # the DC motor's line: tau within T_s (+-1) - b w at shaft speed w [N m] (inf: none)
    motor_damping = auto()       # its slope b = T_s / w_0 [N m s/rad] (0: no back-EMF)
    v_d_limit = auto()           # |v_d| of the outer loops at most this [m/s] (inf: none)
    anti_windup = auto()         # 1: every integrator frozen while a wheel torque is at the limit
    r_hat_dead_zone = auto()     # 2-RASMC adaptation (27): no growth while |sigma| <= this (0: none)
    r_hat_leakage = auto()       # 2-RASMC adaptation (27): sigma-modification rate [1/s] (0: none)


class Diagnostic(Slots):
    """What a controller step reports beside its torques (logged by the simulator)."""

    v_d = auto()           # the outer loop's desired velocities (37)
    omega_d = auto()
    x_e = auto()           # pose error in the body frame (33)
    y_e = auto()
    delta_e = auto()       # heading error, wrapped to (-pi, pi]
    e_omega = auto()       # inner-loop velocity errors
    e_v = auto()
    s_1 = auto()           # sliding surfaces (10), (15)
    S = auto()
    sigma_1 = auto()       # 2-RASMC sliding variables (24), (31)
    sigma_2 = auto()
    tau_omega = auto()     # the laws' demands, before the wheel torques' saturation
    tau_v = auto()
    saturated = auto()     # 1 when a wheel torque was limited (torque limit or motor line) in this period, else 0
    v_d_dot = auto()       # the rates the laws used
    omega_d_dot = auto()
    v_d_limited = auto()   # 1 when the outer loop's v_d was held at v_d_limit in this period, else 0


class Motor(Slots):
    """A DC gearmotor's datasheet values at its supply voltage (`twip.derivation.dc_motor`)."""

    stall_torque = auto()    # output-shaft torque at zero speed, full voltage [N m]
    no_load_speed = auto()   # output-shaft speed at full voltage, no load [rad/s]


PARAMETER_NAMES: tuple[str, ...] = Parameter.names()
STATE_NAMES: tuple[str, ...] = State.names()
TORQUE_NAMES: tuple[str, ...] = Torque.names()
REFERENCE_NAMES: tuple[str, ...] = Reference.names()
CONTROLLER_STATE_NAMES: tuple[str, ...] = ControllerState.names()
GAIN_NAMES: tuple[str, ...] = Gain.names()
DIAGNOSTIC_NAMES: tuple[str, ...] = Diagnostic.names()
MOTOR_NAMES: tuple[str, ...] = Motor.names()

#: Model variants: derived from first principles (the default everywhere) and the paper's printed
#: equations (2)-(6).
MODEL_NAMES: tuple[str, ...] = ("derived", "paper")


def check_model_name(model: str) -> str:
    """`model` if it is a known variant; ValueError listing the variants otherwise."""
    if model not in MODEL_NAMES:
        raise ValueError(f"model '{model}': expected one of {', '.join(MODEL_NAMES)}")
    return model


#: The code a closed loop runs on, for every command's ``--backend`` (`twip.simulation.batch`): the
#: generated C with each run in one C call ("c"), the generated C stepped from Python ("c-step"), or
#: the generated NumPy code ("numpy").
BACKENDS: tuple[str, ...] = ("c", "c-step", "numpy")

INNER_LAWS: tuple[str, ...] = ("pid", "smc", "stw", "rasmc", "lqr")
OUTER_LAWS: tuple[str, ...] = ("dmlf", "backstepping", "direct")

#: Generated controllers: the suffix of ``twip_<model>_control_<suffix>`` -> (inner law, outer law).
#: The first six are Table 5 (2-SMC in Table 7 is the 2-RASMC inner loop); then the inner-loop study
#: of 4.1.4, where omega_d = omega_r and v_d = v_r are given directly; then the LQR baseline (beyond
#: the paper) with each outer loop.
COMBINATIONS: dict[str, tuple[str, str]] = {
    "p_d": ("pid", "dmlf"), "p_b": ("pid", "backstepping"),
    "s_d": ("smc", "dmlf"), "s_b": ("smc", "backstepping"),
    "2s_d": ("rasmc", "dmlf"), "2s_b": ("rasmc", "backstepping"),
    "stw_direct": ("stw", "direct"), "rasmc_direct": ("rasmc", "direct"),
    "l_d": ("lqr", "dmlf"), "l_b": ("lqr", "backstepping"), "lqr_direct": ("lqr", "direct"),
}

#: The paper's combinations of Table 5 -> the suffix of their generated controller.
TABLE_5: dict[str, str] = {"P-D": "p_d", "P-B": "p_b", "S-D": "s_d", "S-B": "s_b", "2S-D": "2s_d",
                           "2S-B": "2s_b"}

#: Beyond the paper: the LQR baseline inner loop (twip.verify.lqr) with each outer loop.
BASELINES: dict[str, str] = {"L-D": "l_d", "L-B": "l_b"}


def controller_function(combination: str) -> str:
    """The generated function of a Table 5 combination or a baseline, e.g. ``"2S-B"`` ->
    ``"control_2s_b"``; ValueError listing the known ones otherwise."""
    known = TABLE_5 | BASELINES
    if combination not in known:
        raise ValueError(f"combination '{combination}': expected one of {', '.join(known)}")
    return f"control_{known[combination]}"
