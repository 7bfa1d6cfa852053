"""The physical parameters' names, in the order of the generated code's parameter vector ``p``.

Kept apart from the loader: the derivation depends on these names and their order only, not on how
a parameter file is read.
"""

#: Table 1 of the paper, in the order of the run-time parameter vector `p` of the generated code.
PARAMETER_NAMES: tuple[str, ...] = ("g", "M_W", "m", "r", "l", "J_W", "J_theta", "J_delta", "D")

#: Model variants: derived from first principles (the default everywhere) and the paper's printed
#: equations (2)-(6).
MODEL_NAMES: tuple[str, ...] = ("derived", "paper")

#: State of the plant function xdot = F(x, u), in slot order.
STATE_NAMES: tuple[str, ...] = ("x", "y", "delta", "omega", "x_v", "v", "theta", "theta_dot")

#: Inputs: wheel motor torques u = [tau_l, tau_r] of eq. (1).
TORQUE_NAMES: tuple[str, ...] = ("tau_l", "tau_r")


def check_model_name(model: str) -> str:
    """`model` if it is a known variant; ValueError listing the variants otherwise."""
    if model not in MODEL_NAMES:
        raise ValueError(f"model '{model}': expected one of {', '.join(MODEL_NAMES)}")
    return model


#: The paper's combinations of Table 5 -> the suffix of their generated controller
#: (``twip_<model>_control_<suffix>``); the paper's "2-SMC" columns of Table 7 are the 2-RASMC inner
#: loop.
TABLE_5: dict[str, str] = {"P-D": "p_d", "P-B": "p_b", "S-D": "s_d", "S-B": "s_b", "2S-D": "2s_d",
                           "2S-B": "2s_b"}


#: Beyond the paper: the LQR baseline inner loop (twip.verify.lqr) with each outer loop.
BASELINES: dict[str, str] = {"L-D": "l_d", "L-B": "l_b"}


def controller_function(combination: str) -> str:
    """The generated function of a Table 5 combination or a baseline, e.g. ``"2S-B"`` ->
    ``"control_2s_b"``."""
    known = TABLE_5 | BASELINES
    if combination not in known:
        raise ValueError(f"combination '{combination}': expected one of {', '.join(known)}")
    return f"control_{known[combination]}"
