"""The LQR baseline: a balance and velocity controller designed with python-control.

Beyond the paper, the design a practitioner compares a sliding-mode loop against. At upright rest
the linearization of the generated plant splits into the forward subsystem (x_v, v, theta,
theta_dot) driven by tau_v = tau_l + tau_r and the yaw subsystem (delta, omega) driven by
tau_omega = tau_r - tau_l (no coupling terms: `design` checks it). Each is discretized with a
zero-order hold at the control period (`control.c2d`) and given the discrete LQR gain of
`control.dlqr` for the weights of ``[lqr]`` in ``params/control.toml``; the generated laws
``control_l_d``, ``control_l_b`` and ``control_lqr_direct`` apply

    tau_v = -(k_e_xv e_xv + k_e_v e_v + k_theta theta + k_theta_dot theta_dot),
    tau_omega = -(k_e_delta e_delta + k_e_omega e_omega),

on the same errors as the sliding modes (e_xv = x_v - x_vd, e_delta = delta - delta_d). The gains
are numbers of the settings file, like every other gain, so that the MCU gets them without
python-control. They are a derived artefact: `write_design` (``twip lqr --write``, which ``make``
runs when the parameter or control file changes) rewrites them in place, keeping every comment;
`lqr_check` fails when they are not the design of the current vehicle and weights.
"""

from __future__ import annotations

import control
import numpy as np

from ..atomic import write_text
from ..params import ParamsError, PhysicalParams
from ..params.control import LQR_GAIN_KEYS, ControlSettings, with_section_values
from ..params.names import State, Torque
from ..simulation.loop.backends import generated_module
from .check import Check

#: States of each subsystem, with the weight and gain keys of ``[lqr]`` that go with them.
FORWARD = (("x_v", "q_e_xv", "k_e_xv"), ("v", "q_e_v", "k_e_v"), ("theta", "q_theta", "k_theta"),
           ("theta_dot", "q_theta_dot", "k_theta_dot"))
YAW = (("delta", "q_e_delta", "k_e_delta"), ("omega", "q_e_omega", "k_e_omega"))
#: The file's gains against a fresh design: both come from the same doubles through a Riccati
#: solver (relative accuracy ~1e-12) and the file prints 17 digits; 1e-6 relative flags any
#: parameter or weight change that matters and nothing else.
DESIGN_RTOL = 1e-6


class DesignError(ParamsError):
    """No discrete LQR design for these parameters, weights and control period (the Riccati
    equation has no stabilizing solution, or its gains are not finite): one line, as a settings
    file's error, since only the files' values can cause it."""


def _subsystems(model: str, p):
    code = generated_module(model)
    A, B = (np.array(a).reshape(len(State), -1)
            for a in code.linearization(np.zeros(len(State)), np.zeros(len(Torque)), np.asarray(p, float)))
    b_v, b_omega = (B[:, 0] + B[:, 1]) / 2, (B[:, 1] - B[:, 0]) / 2   # tau_l = (tau_v - tau_omega) / 2, ...
    forward = [State[name] for name, *_ in FORWARD]
    yaw = [State[name] for name, *_ in YAW]
    coupling = max(np.abs(A[np.ix_(forward, yaw)]).max(), np.abs(A[np.ix_(yaw, forward)]).max(),
                   np.abs(b_v[yaw]).max(), np.abs(b_omega[forward]).max())
    if coupling > 1e-12:
        raise ArithmeticError(f"model '{model}': forward and yaw subsystems couple at upright rest ({coupling:.3g})")
    return ((A[np.ix_(forward, forward)], b_v[forward][:, None], FORWARD, "r_v"),
            (A[np.ix_(yaw, yaw)], b_omega[yaw][:, None], YAW, "r_omega"))


def design(model: str, p, weights: dict[str, float], dt: float) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """The discrete LQR gains of both subsystems and their closed-loop eigenvalues.

    Parameters
    ----------
    model : {"derived", "paper"}
    p : sequence of float
        Physical parameters, in the generated order.
    weights : dict
        ``q_*`` and ``r_*`` of the ``[lqr]`` section.
    dt : float
        Control period [s].

    Returns
    -------
    gains : dict
        ``k_e_xv``, ..., ``k_e_omega`` (the keys of ``[lqr]``).
    eigenvalues : dict
        "forward", "yaw" -> eigenvalues of the discrete closed loop A_d - B_d K.

    Raises
    ------
    DesignError
        When a subsystem has no stabilizing discrete LQR (the Riccati solver fails, or its gains are
        not finite): at a 1 Hz rate with 100 m/s^2 gravity, say.
    """
    gains, eigenvalues = {}, {}
    for (A, B, states, r_key), label in zip(_subsystems(model, p), ("forward", "yaw")):
        Q = np.diag([weights[q] for _, q, _ in states])
        try:
            with np.errstate(all="ignore"):
                discrete = control.c2d(control.ss(A, B, np.eye(len(A)), 0), dt, method="zoh")
                K, _, closed = control.dlqr(discrete.A, discrete.B, Q, [[weights[r_key]]])
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise DesignError(f"no discrete LQR of the {label} subsystem at dt = {dt:g} s: "
                              f"{' '.join(str(exc).split())[:160]}") from None
        if not (np.all(np.isfinite(K)) and np.all(np.isfinite(closed))):
            raise DesignError(f"no discrete LQR of the {label} subsystem at dt = {dt:g} s: its gains are not finite")
        gains |= {k: float(value) for (_, _, k), value in zip(states, np.ravel(K))}
        eigenvalues[label] = np.asarray(closed)
    return gains, eigenvalues


def design_for(params: PhysicalParams, control_settings: ControlSettings, model: str = "derived"
               ) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """`design` for the vehicle of `params` and the weights and rate of `control_settings`; a
    one-line `DesignError` naming both files when there is none.

    Parameters
    ----------
    params : PhysicalParams
    control_settings : ControlSettings
    model : {"derived", "paper"}

    Returns
    -------
    gains, eigenvalues
        As `design`'s.
    """
    try:
        return design(model, params.vector(), control_settings.gains["lqr"], control_settings.dt)
    except DesignError as exc:
        raise DesignError(f"{control_settings.path}: key 'lqr': expected weights for which the vehicle of "
                          f"{params.path} at controller.rate_hz = {control_settings.rate_hz:g} has a stabilizing "
                          f"discrete LQR, got {exc}") from None


def toml_section(gains: dict[str, float]) -> str:
    """The gain lines of ``[lqr]``, to paste into the settings file."""
    return "\n".join(f"{key} = {gains[key]!r}" for key in LQR_GAIN_KEYS)


def lqr_check(params: PhysicalParams, control_settings: ControlSettings, model: str = "derived") -> Check:
    """The file's LQR gains are the design for this vehicle and these weights, and the discrete
    closed loops they give are stable (every |z| < 1) for both models."""
    lqr = control_settings.gains["lqr"]
    try:
        designed, gap = stale_gains(params, control_settings, model)
    except DesignError as exc:
        return Check("lqr-baseline", "LQR baseline: the gains are the design, the discrete loops stable", False,
                     str(exc), [str(exc)], {})
    lines = [f"Discrete LQR (`control.c2d` + `control.dlqr`) at dt = {control_settings.dt:g} s about upright rest "
             f"of model `{model}`; weights " + ", ".join(f"{k} = {v:g}" for k, v in lqr.items() if k[0] in "qr") + ".",
             "", "| gain | file | design |", "|---|---|---|"]
    lines += [f"| {k} | {lqr[k]:.6g} | {v:.6g} |" for k, v in designed.items()]
    numbers = {"designed": designed, "largest_relative_gap": gap}
    radii = {}
    for name in ("derived", "paper"):
        file_gains = {k: lqr[k] for k in LQR_GAIN_KEYS}
        for (A, B, states, _), label in zip(_subsystems(name, params.vector()), ("forward", "yaw")):
            discrete = control.c2d(control.ss(A, B, np.eye(len(A)), 0), control_settings.dt, method="zoh")
            K = np.array([[file_gains[k] for _, _, k in states]])
            radii[f"{name} {label}"] = float(np.abs(np.linalg.eigvals(discrete.A - discrete.B @ K)).max())
    lines += ["", "Spectral radius of the discrete closed loop with the file's gains: "
              + ", ".join(f"{k} {v:.6f}" for k, v in radii.items()) + "."]
    numbers["spectral_radius"] = radii
    stale = gap > DESIGN_RTOL
    unstable = [k for k, v in radii.items() if not v < 1.0]
    problems = ([f"the [lqr] gains are not the design for these parameters and weights (relative gap {gap:.2g}); "
                 "run `twip lqr --write` (or `make`)"] if stale else []) + [f"{k} unstable" for k in unstable]
    if stale:
        lines += ["", "Paste into `[lqr]`:", "", "```toml", toml_section(designed), "```"]
    summary = "; ".join(problems) if problems else (
        f"gains are the design (gap {gap:.1e}); spectral radius up to {max(radii.values()):.4f}")
    return Check("lqr-baseline", "LQR baseline: the gains are the design, the discrete loops stable", not problems,
                 summary, lines, numbers, kind="implementation")


def stale_gains(params: PhysicalParams, control_settings: ControlSettings, model: str = "derived"
                ) -> tuple[dict[str, float], float]:
    """The design for this vehicle and these weights, and its largest relative gap from the file's
    gains (stale when above `DESIGN_RTOL`)."""
    lqr = control_settings.gains["lqr"]
    designed, _ = design_for(params, control_settings, model)
    return designed, max(abs(lqr[k] - v) / max(abs(v), 1e-300) for k, v in designed.items())


def write_design(params: PhysicalParams, control_settings: ControlSettings) -> bool:
    """Rewrite the ``[lqr]`` gains of the control file with the design, in place (comments and every
    other line kept), when they are stale; whether the file was written.

    Parameters
    ----------
    params : PhysicalParams
        The vehicle.
    control_settings : ControlSettings
        The file to rewrite (`ControlSettings.path`) and its weights.

    Returns
    -------
    bool
        False when the file's gains are within `DESIGN_RTOL` of the design (a last-digit difference
        of another machine's Riccati solver rewrites nothing).
    """
    designed, gap = stale_gains(params, control_settings)
    if gap <= DESIGN_RTOL:
        return False
    path = control_settings.path
    write_text(path, with_section_values(path.read_text(encoding="utf-8"), "lqr", designed))
    return True
