"""`twip verify`'s checks along closed-loop runs (short runs on the generated C): they pass on the
shipped files, and a law with a flipped sign in v_d of (37) fails Theorem 5's checks."""

from __future__ import annotations

import pytest

from tests.support import CasadiBackend
from twip.derivation import Model, control_laws
from twip.params import load_params
from twip.params.control import load_control
from twip.params.names import ControllerState, Diagnostic
from twip.params.scenarios import load_scenarios
from twip.simulation import NumpyBackend, simulate
from twip.verify import adaptive, backstepping, super_twisting
from twip.verify.verify_runs import VerifyInputs, VerifyRun, build_run, run_specs, simulate_all

#: Long enough for the surfaces to be reached (0.3 s on the shipped gains) and for the mass step
#: (at half the run) to be crossed; short enough for the suite (10 runs, ~1 s of CPU on the C).
SECONDS = 1.5


@pytest.fixture(scope="module")
def inputs():
    return VerifyInputs(load_params(), load_control(), load_scenarios())


@pytest.fixture(scope="module")
def runs(inputs, host_build):
    return simulate_all(inputs, "c", host_build, SECONDS)


def test_every_run_check_passes_on_the_shipped_files(inputs, runs):
    assert len(runs) == len(run_specs())
    for check in (super_twisting.runs_check(inputs, runs), adaptive.adaptive_check(inputs, runs),
                  backstepping.theorem5_runs_check(inputs, runs), backstepping.dmlf_runs_check(inputs, runs)):
        assert check.passed, f"{check.name}: {check.summary}"


def test_review_figures_of_theorem_5_on_the_circle(runs, inputs):
    """V of (38) rises by 0.048 above its running minimum in the first 0.3 s of 2S-B on the circle,
    with e_v up to 1.23 m/s and v_d held at its 1.1 m/s limit for a quarter second. (Without the
    motor's v_d limit and line it was 0.045 and 1.63 m/s; the review's 0.037 within 0.2 s and e_v up
    to 2 m/s hold for the defaults before that, backward-difference rates and no torque limit.)"""
    numbers = backstepping.theorem5_runs_check(inputs, runs).numbers["2S-B/circle"]
    assert numbers["V_rise"] == pytest.approx(0.0482, abs=5e-4)
    assert numbers["V_rise_at"] < 0.3
    assert numbers["max_abs_e_v"] == pytest.approx(1.23, abs=0.01)
    held_seconds = numbers["share_v_d_held"] * runs["2S-B/circle"].run.duration   # the start-up only: ~0.25 s
    assert 0.2 < held_seconds < 0.3


def test_wrong_mass_from_t0_is_beyond_l_and_not_held(runs, inputs):
    """The plant 50 % heavier than the controller's model from t = 0: the 2-SMC's disturbance rate
    is far beyond L and its surface S is not held (outside the theorem, so the check still passes);
    with the nominal mass (before the step) S is reached within 0.35 s."""
    numbers = super_twisting.runs_check(inputs, runs).numbers
    assert not numbers["stw/mass-wrong: S"]["within_L"] and numbers["stw/mass-wrong: S"]["reached_at"] is None
    assert numbers["stw/mass-step: S"]["reached_at"] < 0.35


def test_a_surface_not_held_within_l_fails(inputs, runs):
    """A run within L whose surface is never held contradicts Theorems 1-2: the check names it."""
    vrun = runs["stw/mass-step"]
    log = vrun.log
    broken, integrators = log.diagnostics.copy(), log.controller_state.copy()
    broken[:, Diagnostic.s_1] = 0.5     # held away from zero, with the integrator at 0: d constant
    integrators[:, ControllerState.v_1] = 0.0
    log_copy = type(log)(log.time, log.state, log.reference, log.torques, broken, integrators, log.names)
    check = super_twisting.runs_check(inputs, {"stw/mass-step": VerifyRun(vrun.spec, vrun.run, log_copy, vrun.nominal)})
    assert not check.passed and "stw/mass-step s_1" in check.summary


def test_a_flipped_sign_in_v_d_fails_theorem_5(models, inputs, monkeypatch):
    """The omega_dot term of v_d (37) with its sign flipped: the symbolic identity and the check
    along the circle both fail (the closed-loop acceptance check alone passes it, issue 7)."""
    original = control_laws.backstepping_v_d

    def flipped(k, x_e, y_e, delta_e, omega_dot):
        return original(k, x_e, y_e, delta_e, -omega_dot)

    monkeypatch.setattr(control_laws, "backstepping_v_d", flipped)
    assert not backstepping.theorem5_symbolic_check().passed
    derived = models["derived"]
    law = control_laws.control_law(derived["f"], derived["g"], "rasmc", "backstepping")
    expressions = dict(derived.expressions) | {f"control_2s_b:{part}": law[part] for part in ("u", "c_next", "log")}
    backend = CasadiBackend(Model("derived", expressions), NumpyBackend("derived"))
    spec = next(s for s in run_specs() if s.name == "2S-B/circle")
    run = build_run(spec, inputs, 0.5)
    log = simulate(run, backend)
    check = backstepping.theorem5_runs_check(inputs, {spec.name: VerifyRun(spec, run, log, run.nominal_parameters)})
    assert not check.passed and "not (37)" in check.summary
