"""The sliding surfaces' uncertainty along a run, measured independently of the law that ran.

Theorems 1-4 are statements about s_dot = (what the law applies) + (an uncertainty the law does not
know). A check that takes the uncertainty as "the measured rate minus what the law's equations say it
applied" makes the theorem's inequality an identity: whatever the law did, the remainder balances it.
Here the uncertainty is the surface's measured rate minus the rate the controller's *nominal model*
predicts for the torques the wheels actually got:

    a_n = (s_{n+1} - s_n) / dt - s_dot_nominal(x_n, u_n),

    s_1_dot_nominal = c_1 e_omega + omega_dot_nom - omega_d_dot                         (10), (11)
    S_dot_nominal   = alpha (c_2 e_v + v_dot_nom - v_d_dot) + c_3 theta_dot + theta_ddot_nom  (13)-(16)

with omega_dot_nom, v_dot_nom, theta_ddot_nom the nominal model's generated xdot at the logged state
and applied torques (the controller's parameters, its model variant). So a_n holds exactly what the
plant does that the controller's model does not predict (a mass step, a wrong model, zero-order hold
over the period), and nothing of the law: a super-twisting term or a compensation -r_hat sgn(sigma)
that is not what (12), (17), (23), (26) say shows as a surface that does not follow the theorem, not
as a larger uncertainty. For a correct law a_n equals the law-based remainder to rounding (the
implementation check `adaptive-implementation` compares the two).

The periods whose torques a limit held (the drive's, or the motor's line: diag ``saturated``) are
marked: there the wheels did not get what the law asked, which the theorems do not cover.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params.names import State
from ..simulation.loop.backends import generated_module


@dataclass(frozen=True)
class SurfaceUncertainty:
    """One surface along a run (arrays over the log's periods but the last).

    Attributes
    ----------
    time : ndarray
    s : ndarray
        The surface at each period (the law's own diagnostic).
    a : ndarray
        The uncertainty of the module docstring [surface units / s].
    limited : ndarray of bool
        A wheel torque was held by a limit in that period.
    """

    time: np.ndarray
    s: np.ndarray
    a: np.ndarray
    limited: np.ndarray


def nominal_rates(model: str, state: np.ndarray, torques: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """(n, 8): the nominal model's xdot at every row of `state` (n, 8) with `torques` (n, 2)."""
    code = generated_module(model)
    n = len(state)
    p = np.tile(np.asarray(nominal, dtype=float), (n, 1))
    return np.asarray(code.xdot(state.T, torques.T, p.T), dtype=float).T.reshape(n, len(State))


def surface_uncertainties(log, sliding: dict, dt: float, nominal: np.ndarray, model: str = "derived",
                          form: str = "model_based") -> dict[str, SurfaceUncertainty]:
    """``{"s_1": ..., "S": ...}`` along `log` (one row per control period), for a controller whose
    nominal model is `model` with parameters `nominal` and surface gains `sliding`.

    `form` is the 2-RASMC's ``rasmc_form``: ``"model_based"`` (and every super-twisting law) divides
    by the model's input gain, so the nominal prediction is the model's xdot; ``"printed"`` applies
    tau = tau_nom + tau_com (21) without a model, so the paper's own a(x, tau) = phi + (g - 1) tau of
    (25) is the surface's rate less the loop's applied torque (tau_omega = tau_r - tau_l for s_1,
    tau_v = tau_r + tau_l for S)."""
    if len(log.time) < 2:
        empty = np.zeros(0)
        return {name: SurfaceUncertainty(empty, empty, empty, empty.astype(bool)) for name in ("s_1", "S")}
    c = log.column
    if form == "printed":
        tau_l, tau_r = log.torques[:, 0], log.torques[:, 1]
        predicted = {"s_1": tau_r - tau_l, "S": tau_r + tau_l}
    elif form == "model_based":
        predicted = _model_prediction(log, sliding, nominal, model)
    else:
        raise ValueError(f"form '{form}': the theorems' uncertainty is defined for model_based and printed")
    limited = c("saturated")[:-1] > 0.5
    out = {}
    for name, rate in predicted.items():
        s = c(name)
        out[name] = SurfaceUncertainty(log.time[:-1], s[:-1], np.diff(s) / dt - rate[:-1], limited)
    return out


def _model_prediction(log, sliding, nominal, model):
    rates = nominal_rates(model, log.state, log.torques, nominal)
    c = log.column
    return {
        "s_1": sliding["c_1"] * c("e_omega") + rates[:, State.omega] - c("omega_d_dot"),
        "S": (sliding["alpha"] * (sliding["c_2"] * c("e_v") + rates[:, State.v] - c("v_d_dot"))
              + sliding["c_3"] * c("theta_dot") + rates[:, State.theta_dot]),
    }
