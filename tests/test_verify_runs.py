"""`twip verify`'s checks along closed-loop runs (short runs on the generated C): they pass on the
shipped files, and each FAILS on a run that contradicts it: a vehicle that falls (a drive limited to
0.05 N m), the paper's 2S-B on a motor it cannot run on (the 30:1 gearmotor), a law with a flipped
sign in v_d of (37), a surface or sigma that does not follow its theorem, an r_hat that is not (27)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.support import CasadiBackend
from twip.derivation import Model, control_laws
from twip.params import load_params
from twip.params.control import load_control
from twip.params.names import ControllerState, Diagnostic
from twip.params.scenarios import load_scenarios
from twip.simulation import NumpyBackend, simulate
from twip.verify import adaptive, backstepping, motor_envelope, super_twisting
from twip.verify.verify_report import run_checks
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


#: A drive limited to this [N m] per wheel cannot balance the vehicle from theta(0) = 0.1: every
#: run falls within half a second.
WEAK_DRIVE = 0.05
#: The Pololu 37D 12 V 30:1 gearmotor (stall 140 kg mm, 330 rpm no-load), the motor the vehicle had
#: before the 18.75:1: the sliding modes ask for more shaft speed than it has.
MOTOR_30_TO_1 = (1.37, 34.56)


def _with_motor(stall, no_load):
    """Inputs whose plant and laws have the gearmotor (stall torque, no-load speed)."""
    scenarios = load_scenarios()
    scenarios = dataclasses.replace(scenarios, dc_motor=dataclasses.replace(scenarios.dc_motor, stall_torque=stall,
                                                                            no_load_speed=no_load))
    control = load_control().with_actuator(torque_limit=stall, stall_torque=stall, no_load_speed=no_load)
    return VerifyInputs(load_params(), control, scenarios)


def _replaced(vrun, **columns):
    """`vrun` with some logged diagnostics or controller states replaced (name -> array)."""
    log = vrun.log
    diagnostics, states = log.diagnostics.copy(), log.controller_state.copy()
    for name, values in columns.items():
        if name in Diagnostic.__members__:
            diagnostics[:, Diagnostic[name]] = values
        else:
            states[:, ControllerState[name]] = values
    copy = type(log)(log.time, log.state, log.reference, log.torques, diagnostics, states, log.names,
                     log.failed_at, log.failure, log.saturation)
    return VerifyRun(vrun.spec, vrun.run, copy, vrun.nominal)


def test_every_run_check_passes_on_the_shipped_files(inputs, runs):
    assert len(runs) == len(run_specs())
    for check in run_checks(inputs, runs):
        assert check.passed, f"{check.name}: {check.summary}"


def test_a_probe_that_falls_says_why_that_is_expected(inputs, runs):
    """The 3 kg body from t = 0 falls with both inner loops (at 1.04 s and 0.75 s); the checks pass
    only because they measured the run leaving the theorems' hypothesis first, and they say so."""
    assert runs["stw/mass-wrong"].log.failed and runs["rasmc/mass-wrong"].log.failed
    stw = super_twisting.runs_check(inputs, runs)
    assert "stw/mass-wrong fell at 1.04 s after leaving the hypothesis" in stw.summary and "L = " in stw.summary
    rasmc = adaptive.adaptive_check(inputs, runs)
    assert "rasmc/mass-wrong fell at 0.746 s after leaving the hypothesis" in rasmc.summary


@pytest.fixture(scope="module")
def falling(host_build):
    """Every run with a drive too weak to balance: each falls."""
    weak = VerifyInputs(load_params(), load_control().with_actuator(torque_limit=WEAK_DRIVE), load_scenarios())
    return weak, simulate_all(weak, "c", host_build, 1.0)


def test_every_run_check_fails_on_a_vehicle_that_falls(falling):
    """A check that passes on a run that falls is a defect: each run check fails, naming a fall."""
    weak, runs = falling
    assert all(vrun.log.failed for vrun in runs.values())
    checks = run_checks(weak, runs)
    assert {c.name for c in checks} == {"motor-envelope", "super-twisting-runs", "theorem-3-4-runs",
                                        "adaptive-implementation", "theorem-5-runs", "dmlf-runs"}
    for check in checks:
        if check.kind == "implementation":
            continue   # the code against its equations: a weak drive does not change them
        assert not check.passed, check.name
        assert "fell at" in check.summary or "beyond the motor's line" in check.summary, check.name


def test_the_paper_s_2s_b_cannot_run_on_the_30_to_1_motor(host_build):
    """On the 30:1 gearmotor 2S-B demands beyond the motor's line from 0.37 s on the circle and falls
    at 0.85 s: the motor-envelope check fails and says so; the shipped 18.75:1 keeps it up, within
    its line."""
    inputs = _with_motor(*MOTOR_30_TO_1)
    specs = [spec for spec in run_specs() if spec.name == "2S-B/circle"]
    runs = simulate_all(inputs, "c", host_build, 1.5, specs=specs)
    check = motor_envelope.envelope_check(inputs, runs)
    assert not check.passed
    assert "2S-B/circle demands beyond the motor's line from 0.3" in check.summary
    assert "2S-B/circle fell at 0.85 s: the controller cannot run on this motor" in check.summary
    shipped = VerifyInputs(load_params(), load_control(), load_scenarios())
    assert motor_envelope.envelope_check(shipped, simulate_all(shipped, "c", host_build, 1.5, specs=specs)).passed


def test_the_envelope_and_the_motor_a_demand_needs():
    """One demand at (w, tau) = (40 rad/s, 0.2 N m) motoring: on the 18.75:1 line (0.834 N m, 55.5 rad/s)
    the margin is 0.834 (1 - 40/55.5) - 0.2 = 0.0329 N m; a line needs w_0 > 40, and at w_0 = 55.5 a
    stall torque of 0.2 / (1 - 40/55.5) = 0.7171; the least-power line is w_0 = 80, T_s = 0.4 (twice each
    coordinate of one point). Exact arithmetic: 1e-9; the least-power line is on a 400-point grid: 1 %."""
    from twip.study.motor_sizing import envelope, required_motor

    time, speeds, torques = np.array([0.0]), np.array([[40.0, -10.0]]), np.array([[0.2, 0.1]])
    found = envelope(time, speeds, torques, 0.834, 55.5)
    assert found.margin == pytest.approx(0.834 * (1 - 40 / 55.5) - 0.2, abs=1e-9) and found.first_crossing is None
    crossed = envelope(time, speeds, torques * 4, 0.834, 55.5)
    assert crossed.margin < 0 and crossed.first_crossing == 0.0
    need = required_motor(speeds[:, :1], torques[:, :1], (55.5,), (18.75, 0.834, 55.5))
    assert need.least_no_load_speed == 40.0
    assert need.stall_at[55.5] == pytest.approx(0.2 / (1 - 40 / 55.5), abs=1e-9)
    assert need.least_power == pytest.approx((80.0, 0.4), rel=0.01)
    assert 18.75 in need.ratios and 30.0 not in need.ratios   # 30:1: 34.7 rad/s < 40


def test_sigma_that_does_not_follow_theorem_3_fails(inputs, runs):
    """sigma_2 of the nominal 2-RASMC run made to grow by 1e-4 per period while the measured a and
    r_hat say it must shrink: (29)'s one-period bound is broken and the check names the run."""
    vrun = runs["rasmc/nominal"]
    sigma = vrun.log.column("sigma_2") + 1e-4 * np.arange(len(vrun.log.time))
    check = adaptive.adaptive_check(inputs, {"rasmc/nominal": _replaced(vrun, sigma_2=sigma)})
    assert not check.passed and "rasmc/nominal S: |sigma| rises past (29)'s bound" in check.summary


def test_an_r_hat_that_is_not_27_fails_the_implementation_check(inputs, runs):
    """r_hat2 growing twice as fast as (27) says: the implementation check fails (the theorem's check
    need not: a faster adaptation does not contradict Theorem 3)."""
    vrun = runs["rasmc/nominal"]
    r_hat = vrun.log.column("r_hat2")
    doubled = np.concatenate([[r_hat[0]], r_hat[0] + 2 * np.cumsum(np.diff(r_hat))])
    check = adaptive.implementation_check(inputs, {"rasmc/nominal": _replaced(vrun, r_hat2=doubled)})
    assert not check.passed and check.kind == "implementation" and "r_hat does not follow (27)" in check.summary
    assert adaptive.implementation_check(inputs, runs).passed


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
    vrun = runs["stw/nominal"]
    broken = _replaced(vrun, s_1=vrun.log.column("s_1") + 0.5)   # 0.5 away from zero, the same d
    check = super_twisting.runs_check(inputs, {"stw/nominal": broken})
    assert not check.passed and "stw/nominal s_1: within the hypothesis throughout, surface not held" in check.summary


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


def test_a_report_of_capped_runs_says_so(inputs):
    """`--duration` caps every run: a run that falls after the cap reads as up, so the report's head says
    that its PASSes hold for that long."""
    from twip.verify.check import Check
    from twip.verify.verify_report import _markdown

    holds = [Check("model", "a check that holds", True, "fine")]
    assert "**The runs are capped at --duration 1.5 s**" in _markdown(inputs, holds, 1.5)
    assert "capped" not in _markdown(inputs, holds)
