"""The per-run summary `twip.simulation.evaluation.outcome`: how a run ended, its limits and KPIs, from the log."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twip.params import load_params
from twip.params.names import PARAMETER_NAMES, Diagnostic, Gain, Parameter, State
from twip.simulation import NumpyBackend, Run, RunLog, scenario_run, simulate
from twip.simulation.evaluation.kpi import world_position_errors
from twip.simulation.evaluation.outcome import Limits, failure_kind, plant_parameters, run_outcome
from twip.simulation.evaluation.traction import contact_forces, required_friction, wheel_speeds
from twip.simulation.loop.closed_loop import Saturation

#: The outcome's friction and speed repeat the traction module's arithmetic on the same rows in
#: another order (per stretch of constant parameters): a few ulps of the forces, far below 1e-12.
SAME_ARITHMETIC_RTOL = 1e-12
#: Sample period of the synthetic logs [s]; a settling time is known to one sample.
LOG_PERIOD = 0.01
#: |cos(pi / 2)| in double precision (pi / 2 is rounded): what is left of a component turned by it.
COS_HALF_PI = 1e-16
#: At rest and upright the floor carries the weight exactly; the normal forces come out of a dozen
#: products of the parameters: 1e-12 relative.
WEIGHT_RTOL = 1e-12


@pytest.fixture(scope="module")
def backend():
    return NumpyBackend("derived")


@pytest.fixture(scope="module")
def circle(backend):
    """2S-B on the circle for 0.3 s, with a mass step at 0.15 s (the start of the circle: torques,
    turning, a tilt)."""
    run = scenario_run("circle", "2S-B", duration=0.3)
    run.mass_step = (0.15, 3.0)
    return run, simulate(run, backend)


def _log(time, state, torques=None, reference=None, failed_at=None, failure=None, saturation=None):
    """A RunLog with the generated code's column names (diagnostics zero except as given)."""
    code = NumpyBackend("derived").code
    n = len(time)
    ref = np.zeros((n, len(code.REFERENCE))) if reference is None else reference
    diag = np.zeros((n, len(code.DIAGNOSTICS)))
    x, y, delta = state[:, 0], state[:, 1], state[:, 2]
    x_r, y_r = ref[:, 0], ref[:, 1]
    diag[:, Diagnostic.x_e] = np.cos(delta) * (x_r - x) + np.sin(delta) * (y_r - y)
    diag[:, Diagnostic.y_e] = -np.sin(delta) * (x_r - x) + np.cos(delta) * (y_r - y)
    names = {"state": code.STATE, "reference": code.REFERENCE, "torques": code.INPUTS,
             "diagnostics": code.DIAGNOSTICS, "controller_state": code.CONTROLLER_STATE}
    return RunLog(np.asarray(time, float), state, ref, np.zeros((n, 2)) if torques is None else torques, diag,
                  np.zeros((n, len(code.CONTROLLER_STATE))), names, failed_at, failure, saturation or Saturation())


def _run(backend, duration=1.0, **changes):
    gains = np.zeros(len(backend.code.GAINS))
    gains[Gain.dt] = 1e-3
    run = Run("control_2s_b", lambda t: np.zeros(7), np.zeros(8), duration, gains, np.array(load_params().vector()))
    for name, value in changes.items():
        setattr(run, name, value)
    return run


@pytest.mark.parametrize("reason, kind", [("fall: |theta| > 41.8 deg", "fall"),
                                          ("speed runaway: |v| > 3 m/s", "speed runaway"),
                                          ("saturation held > 1 s", "saturation held"),
                                          ("non-finite state", "non-finite state"), (None, "")])
def test_failure_kind(reason, kind):
    assert failure_kind(reason) == kind


def test_status_names_the_failure_and_its_time(backend):
    time = np.arange(0.0, 0.31, 0.01)
    log = _log(time, np.zeros((len(time), 8)), failed_at=0.31, failure="fall: |theta| > 41.8 deg")
    outcome = run_outcome(_run(backend), log)
    assert outcome.failed and outcome.status == "fall at 0.31 s"
    assert run_outcome(_run(backend), _log(time, np.zeros((len(time), 8)))).status == "ok"


def test_plant_parameters_follow_the_mismatch_and_the_mass_step(backend):
    nominal = np.array(load_params().vector())
    plant = nominal * 1.3
    time = np.array([0.0, 0.5, 1.0, 1.5])
    p = plant_parameters(_run(backend, plant_parameters=plant, mass_step=(1.0, 5.0)), time)
    m = Parameter.m
    assert np.array_equal(p[:2], np.tile(plant, (2, 1)))
    assert np.all(p[2:, m] == 5.0)
    assert np.array_equal(np.delete(p[2:], m, axis=1), np.delete(np.tile(plant, (2, 1)), m, axis=1))
    assert np.array_equal(plant_parameters(_run(backend), time), np.tile(nominal, (4, 1)))


def test_normal_forces_carry_the_mass_of_each_instant(backend):
    """At rest and upright (an equilibrium: xdot = 0) the floor carries (m + 2 M_W) g, with the body
    mass before the step and after it: the rows are split at the step."""
    time = np.arange(0.0, 1.0, 0.01)
    run = _run(backend, mass_step=(0.5, 5.0))
    log = _log(time, np.zeros((len(time), 8)))
    outcome = run_outcome(run, log, backend.xdot)
    assert outcome.peak_friction == 0.0 and not outcome.lift_off
    from twip.simulation.evaluation import outcome as module

    parameters = plant_parameters(run, time)
    forces = module._contact_forces(log, module.state_rates(backend.xdot, log, parameters), parameters)
    p = dict(zip(PARAMETER_NAMES, load_params().vector()))
    for rows, mass in ((time < 0.5, p["m"]), (time >= 0.5, 5.0)):
        np.testing.assert_allclose(forces.normal[rows].sum(axis=1), (mass + 2 * p["M_W"]) * p["g"], rtol=WEIGHT_RTOL)


def test_traction_and_wheel_speed_from_the_backend_rates(backend, circle):
    """The peak friction is the traction module's on the logged rows with the plant's xdot there."""
    run, log = circle
    outcome = run_outcome(run, log, backend.xdot, Limits(friction_coefficient=0.8, wheel_speed_limit=34.56))
    parameters = plant_parameters(run, log.time)
    mu = []
    for rows in (log.time < 0.15, log.time >= 0.15):
        rates = np.array([backend.xdot(x, u, p) for x, u, p in zip(log.state[rows], log.torques[rows],
                                                                      parameters[rows])])
        mu.append(required_friction(contact_forces(log.state[rows], log.torques[rows], rates, parameters[rows][0])))
    np.testing.assert_allclose(outcome.peak_friction, np.nanmax(np.concatenate(mu)), rtol=SAME_ARITHMETIC_RTOL)
    speed = np.abs(wheel_speeds(log.state, parameters[0])).max()
    assert outcome.peak_wheel_speed == pytest.approx(speed, rel=SAME_ARITHMETIC_RTOL)
    assert math.isfinite(outcome.peak_friction) and outcome.peak_friction > 0


def test_flags_compare_with_the_limits(backend, circle):
    run, log = circle
    peak = run_outcome(run, log, backend.xdot)
    assert not peak.friction_exceeded and not peak.wheel_speed_exceeded   # no limits given: none exceeded
    low = run_outcome(run, log, backend.xdot, Limits(peak.peak_friction * 0.99, peak.peak_wheel_speed * 0.99))
    high = run_outcome(run, log, backend.xdot, Limits(peak.peak_friction * 1.01, peak.peak_wheel_speed * 1.01))
    assert low.friction_exceeded and low.wheel_speed_exceeded
    assert not high.friction_exceeded and not high.wheel_speed_exceeded
    row = low.row()
    assert row["friction_exceeded"] is True and row["status"] == "ok"


def test_without_the_plant_rates_traction_is_not_computed(backend, circle):
    run, log = circle
    outcome = run_outcome(run, log)
    assert math.isnan(outcome.peak_friction) and not outcome.friction_exceeded


def test_kpis_in_both_frames(backend):
    """A vehicle heading pi/2 with a constant offset of the reference: the world-frame errors are the
    offset, the body-frame ones the offset turned by -pi/2 (33)."""
    time = np.arange(0.0, 6.0, LOG_PERIOD)
    state = np.zeros((len(time), 8))
    state[:, State.delta] = math.pi / 2
    reference = np.zeros((len(time), 7))
    reference[:, 0] = 0.3 * np.exp(-3.0 * time)    # x_r: an error decaying from 0.3 m at 3 1/s
    outcome = run_outcome(_run(backend, duration=6.0), _log(time, state, reference=reference))
    e_x, e_y = world_position_errors(reference[:, 0], reference[:, 1], state[:, 0], state[:, 1])
    assert outcome.kpi("e_x_world", "peak_abs") == 0.3
    assert outcome.kpi("e_y_world", "peak_abs") == 0.0
    assert outcome.kpi("e_y", "peak_abs") == 0.3                      # body frame: the offset is to the right
    assert outcome.kpi("e_x", "peak_abs") == pytest.approx(0.0, abs=COS_HALF_PI * 0.3)
    assert outcome.kpi("e_x_world", "rms") == float(np.sqrt(np.mean(e_x * e_x)))
    assert outcome.kpi("e_x_world", "settling_s") == outcome.kpi("e_y", "settling_s")
    # inside the 2 % band (of 0.3 m, the final value ~0) from 0.3 exp(-3 t) = 0.006: t = ln(50) / 3
    assert outcome.kpi("e_x_world", "initial_settling_s") == pytest.approx(math.log(50) / 3, abs=LOG_PERIOD)
    with pytest.raises(KeyError, match="no KPI"):
        outcome.kpi("e_z", "rms")


def test_saturation_is_the_logs(backend):
    time = np.arange(0.0, 0.1, 0.01)
    log = _log(time, np.zeros((len(time), 8)), saturation=Saturation(0.25, 0.02, 3))
    outcome = run_outcome(_run(backend), log)
    assert (outcome.saturation_fraction, outcome.saturation_longest, outcome.saturation_episodes) == (0.25, 0.02, 3)
