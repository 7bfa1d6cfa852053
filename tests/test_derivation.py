"""The derivation against an independent one (Kane's method), and its internal consistency."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from tests.kane_twip import kane_model
from tests.support import DERIVATION_RTOL, SEEDS, random_parameters, random_point, relative_error
from twip.derivation import cache, load_model
from twip.derivation.derived_model import affine_form
from twip.derivation.lagrange_dalembert import ReducedDynamics
from twip.derivation.symbols import (
    PARAMETERS,
    STATE,
    D,
    delta,
    omega,
    r,
    tau_l,
    tau_r,
    theta,
    theta_dot,
    v,
)
from twip.derivation.trig import vanishes


@pytest.fixture(scope="module")
def kane():
    return kane_model()


@pytest.fixture(scope="module")
def derived():
    return load_model("derived")


def _plain(kane, expr):
    """Kane's dynamicsymbols replaced by the derivation's plain symbols."""
    u_omega, u_v, u_theta = kane.speeds
    k_delta, k_theta = kane.angles
    k_tau_l, k_tau_r = kane.torques
    return expr.subs({u_omega: omega, u_v: v, u_theta: theta_dot, k_delta: delta, k_theta: theta,
                      k_tau_l: tau_l, k_tau_r: tau_r})


def test_mass_matrix_equals_kane_symbolically(kane, derived):
    """Exact: the difference reduces to 0 modulo sin^2 + cos^2 - 1 (`twip.derivation.trig.vanishes`,
    polynomial arithmetic; its own tests feed it identities and non-identities)."""
    assert vanishes(_plain(kane, kane.mass_matrix) - derived["M_bar"])
    assert not vanishes(_plain(kane, kane.mass_matrix) - sp.Rational(1001, 1000) * derived["M_bar"])   # it can fail


def test_forcing_equals_kane_symbolically(kane, derived):
    z = sp.Matrix([omega, v, theta_dot])
    ours = derived["B_bar"] * sp.Matrix([tau_l, tau_r]) - derived["G_bar"] - derived["V_bar"] * z
    assert vanishes(_plain(kane, kane.remainder) - ours)


@pytest.mark.parametrize("seed", SEEDS)
def test_accelerations_equal_kane_numerically(kane, lambdified, params, seed):
    """z_dot from Kane's equations against xdot of the derivation, at random states of random
    vehicles (parameters 0.5x..2x Table 1)."""
    state, torques = random_point(seed)
    p = random_parameters(seed, params.vector())
    values = dict(zip(STATE, state)) | dict(zip(PARAMETERS, p)) | {tau_l: torques[0], tau_r: torques[1]}
    mass = np.array(_plain(kane, kane.mass_matrix).subs(values).evalf(), dtype=float)
    rest = np.array(_plain(kane, kane.remainder).subs(values).evalf(), dtype=float).ravel()
    kane_rates = np.linalg.solve(mass, rest)
    ours = np.asarray(lambdified["derived"]["xdot"](state, torques, p), dtype=float).ravel()
    assert relative_error(ours[[3, 5, 7]], kane_rates) <= DERIVATION_RTOL


def test_velocity_map_is_paper_eq_2(derived):
    # q_dot = [theta_l_dot, theta_r_dot, theta_dot] = H [omega, v, theta_dot]  (2)
    H = sp.Matrix([[-D / (2 * r), 1 / r, 0], [D / (2 * r), 1 / r, 0], [0, 0, 1]])
    assert vanishes(derived["H"] - H)


def test_models_in_q_and_z_are_the_same_dynamics(derived):
    """With q_dot = H z_dot and H constant: M_bar = H^T M H, B_bar = H^T B, G_bar = H^T G, and
    the velocity terms map the same way (eq. 1 -> eq. 3)."""
    H = derived["H"]
    assert vanishes(H.T * derived["M"] * H - derived["M_bar"])
    assert vanishes(H.T * derived["B"] - derived["B_bar"])
    assert vanishes(H.T * derived["G"] - derived["G_bar"])
    theta_l_dot, theta_r_dot = sp.symbols("theta_l_dot theta_r_dot", real=True)
    q_dot = H * sp.Matrix([omega, v, theta_dot])
    in_q = (derived["V"] * sp.Matrix([theta_l_dot, theta_r_dot, theta_dot])).subs(
        {theta_l_dot: q_dot[0], theta_r_dot: q_dot[1]})
    assert vanishes(H.T * in_q - derived["V_bar"] * sp.Matrix([omega, v, theta_dot]))


def test_beta_is_the_determinant_of_the_balance_block(derived):
    assert vanishes(derived["beta"][0] - (derived["P"][0] * derived["Q"][0] - (derived["M_bar"][1, 2]) ** 2))


def test_affine_form_refuses_coupled_inputs():
    """tau_omega reaching v would break the split of eqs. (4)-(6); the derivation must say so."""
    coupled = ReducedDynamics(sp.eye(3), sp.zeros(3, 1), sp.zeros(3, 1),
                              sp.Matrix([[-1, 1], [1, 1], [1, 0]]), sp.eye(3))
    with pytest.raises(ArithmeticError, match="should vanish"):
        affine_form(coupled)


def _refuse(what):
    def refuse(*args):
        raise AssertionError(f"{what} reran although its sources did not change")
    return refuse


def test_cache_reruns_only_the_stale_stage(tmp_path, monkeypatch):
    first = load_model("paper", cache_dir=tmp_path)
    assert cache.current_stages("paper", tmp_path) == {"dynamics": True, "laws": True}
    monkeypatch.setattr(cache, "_MEMORY", {})  # as in a new process: read from disk
    monkeypatch.setitem(cache._BUILDERS, "paper", _refuse("the dynamics"))
    monkeypatch.setattr(cache, "_laws", _refuse("the laws stage"))
    again = load_model("paper", cache_dir=tmp_path)
    assert all(again[k] == first[k] for k in first.expressions)
    assert cache.ensure_current("paper", tmp_path) == []

    # an edit of a control law makes the laws stage stale, and only it
    laws = {k: v for k, v in first.expressions.items() if k.startswith("control_")}
    rebuilt = []
    monkeypatch.setattr(cache, "laws_hash", lambda model: "0" * 64)
    monkeypatch.setattr(cache, "_laws", lambda dynamics: rebuilt.append(1) or laws)
    assert cache.ensure_current("paper", tmp_path) == ["laws"]
    assert rebuilt == [1]

    # an edit of the dynamics reruns the dynamics
    monkeypatch.setattr(cache, "dynamics_hash", lambda model: "1" * 64)
    with pytest.raises(AssertionError, match="the dynamics reran"):
        load_model("paper", cache_dir=tmp_path)


def test_stage_hashes_cover_what_each_stage_reads():
    """Neither the parameter loader nor the cache itself nor another model's modules are
    derivation inputs; the laws' hash follows the dynamics' hash."""
    names = {path.name for path in cache.source_files("paper")}
    assert "loader.py" not in names and "cache.py" not in names and "twip_mechanics.py" not in names
    assert "control_laws.py" in names and "paper_model.py" in names
    assert cache.dynamics_hash("paper") != cache.dynamics_hash("derived")
    assert cache.laws_hash("paper") != cache.dynamics_hash("paper")


def test_symbols_follow_the_conventions():
    from twip.derivation.symbols import TORQUES
    from twip.params.names import STATE_NAMES, TORQUE_NAMES

    assert tuple(map(str, STATE)) == STATE_NAMES and tuple(map(str, TORQUES)) == TORQUE_NAMES
