"""The limits of a real vehicle in the generated code: the DC-motor model, the saturation of the
laws' torques and their anti-windup, and the analytic rates of the outer loop's outputs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.support import random_controller_inputs, random_point
from twip.params import load_params
from twip.params.control import load_control
from twip.params.names import Diagnostic, State
from twip.params.scenarios import load_scenarios
from twip.simulation import CBackend, NumpyBackend, scenario_run, simulate
from twip.simulation.evaluation.traction import wheel_speeds

#: The Pololu 37D datasheet values of params/scenarios.toml: stall torque [N m], no-load speed [rad/s].
MOTOR = np.array([1.37, 34.56])
#: The motor's torque is one product and one sum of doubles: 1e-12 relative with margin.
MOTOR_RTOL = 1e-12


@pytest.fixture(scope="module")
def code():
    return NumpyBackend("derived").code


@pytest.fixture(scope="module")
def p():
    return np.array(load_params().vector())


def _state_with_shaft_speeds(code, p, speed_left, speed_right):
    """An upright state whose motors turn at the given speeds relative to the body [rad/s]."""
    values = dict(zip(code.PARAMETERS, p))
    x = np.zeros(len(code.STATE))
    r, D = values["r"], values["D"]
    x[State.v] = r * (speed_left + speed_right) / 2
    x[State.omega] = r * (speed_right - speed_left) / D
    return x


@pytest.mark.parametrize("speeds", [(0.0, 0.0), (10.0, -5.0), (34.56, -34.56), (50.0, 20.0)])
def test_dc_motor_gives_the_datasheet_torque_speed_line(code, p, speeds):
    """tau = T_s (duty - w / w_0), duty = T_cmd / T_s + w / w_0 clipped to [-1, 1]: the command when
    the supply allows it, else the line at full voltage (stall torque at rest, zero at no load)."""
    x = _state_with_shaft_speeds(code, p, *speeds)
    w = np.array(speeds)
    assert wheel_speeds(x[None, :], p)[0] == pytest.approx(w, rel=1e-12)   # the same shaft speed as traction
    for command in (np.array([0.3, -0.2]), np.array([5.0, -5.0]), np.array([-5.0, 5.0])):
        u, duty = code.dc_motor(x, command, MOTOR, p)
        wanted = command / MOTOR[0] + w / MOTOR[1]
        expected_duty = np.clip(wanted, -1, 1)
        assert duty == pytest.approx(expected_duty, rel=MOTOR_RTOL, abs=1e-15)
        assert u == pytest.approx(MOTOR[0] * (expected_duty - w / MOTOR[1]), rel=MOTOR_RTOL, abs=1e-12)
        inside = np.abs(wanted) <= 1
        assert u[inside] == pytest.approx(command[inside], rel=MOTOR_RTOL)   # within the supply: as commanded
    at_rest = code.dc_motor(np.zeros(8), np.array([9.0, -9.0]), MOTOR, p)[0]
    assert at_rest == pytest.approx([1.37, -1.37], rel=MOTOR_RTOL)                   # stall torque
    no_load = code.dc_motor(_state_with_shaft_speeds(code, p, 34.56, 34.56), np.array([9.0, 9.0]), MOTOR, p)[0]
    assert no_load == pytest.approx([0.0, 0.0], abs=1e-12)                           # nothing forward at w_0


def test_a_run_with_dc_motors_stays_on_their_envelope(host_build):
    """2S-B on the circle for 1 s, the plant's DC motors on (the shipped default): every applied
    torque lies within the full-voltage envelope T_s (-1 - w / w_0) <= tau <= T_s (1 - w / w_0) at
    the logged state (1e-12 N m: the motor's arithmetic). The law saturates to that line itself; a
    law told of no motor (stall torque 0, no v_d limit) asks for more than the motors give, and the
    run differs."""
    scenarios = load_scenarios()
    run = scenario_run("circle", "2S-B", duration=1.0)
    assert run.motor == (scenarios.dc_motor.stall_torque, scenarios.dc_motor.no_load_speed)
    backend = CBackend("derived", host_build)
    log = simulate(run, backend)
    w = wheel_speeds(log.state, run.nominal_parameters)
    t_s, w_0 = run.motor
    assert np.all(log.torques <= t_s * (1 - w / w_0) + 1e-12)
    assert np.all(log.torques >= t_s * (-1 - w / w_0) - 1e-12)
    unaware = dataclasses.replace(run, gains=load_control().with_actuator(stall_torque=0.0, v_d_limit=0.0).vector())
    blind = simulate(unaware, backend)
    assert np.abs(blind.torques[:len(log.torques)] - log.torques[:len(blind.torques)]).max() > 1e-3


def _step(code, p, seed, **actuator):
    """One started 2-RASMC-with-backstepping step at a random point with the shipped gains."""
    state, _ = random_point(seed)
    r, c, _ = random_controller_inputs(seed)
    k = load_control().with_actuator(**actuator).vector(code.GAINS)
    return state, c, code.control_2s_b(state, r, c, k, p)


INTEGRATORS = ("v_3", "z_aux1", "r_hat1", "v_4", "z_aux2", "r_hat2")


@pytest.mark.parametrize("seed", range(3))
def test_saturated_torques_are_at_the_limit_and_freeze_the_integrators(code, p, seed):
    """A limit far below the demand: both torques are exactly +-limit, `saturated` is 1, and with
    the conditional anti-windup every integrator keeps its value; with "none" they move on."""
    limit = 1e-4
    state, c, (u, c_next, diag) = _step(code, p, seed, torque_limit=limit, anti_windup="conditional")
    _, _, (u_free, c_free, _) = _step(code, p, seed, torque_limit=0.0)
    assert np.all(np.abs(u_free) > limit)                       # the demand is beyond the limit
    assert np.abs(u).tolist() == [limit, limit] and np.all(np.sign(u) == np.sign(u_free))
    assert diag[Diagnostic.saturated] == 1.0
    slots = [code.CONTROLLER_STATE.index(name) for name in INTEGRATORS]
    assert np.all(c_next[slots] == c[slots])
    _, _, (_, c_windup, _) = _step(code, p, seed, torque_limit=limit, anti_windup="none")
    assert np.all(c_windup[slots] == c_free[slots]) and np.any(c_windup[slots] != c[slots])


def test_a_nan_demand_stays_nan_through_the_saturation(code, p, host_build):
    """fmin/fmax would turn NaN into a limit; the laws' saturation keeps it NaN, in NumPy and in the
    float32 C an MCU runs, so that the runtime's guard sees it and turns the motors off."""
    state, _ = random_point(0)
    state[State.theta_dot] = np.nan
    r, c, _ = random_controller_inputs(0)
    k = load_control().vector(code.GAINS)
    assert np.all(np.isnan(code.control_2s_b(state, r, c, k, p)[0]))
    single = CBackend("derived", host_build, single=True).controller("control_2s_b")
    assert np.all(np.isnan(single(state, r, c, k, p)[0]))


@pytest.fixture(scope="module")
def dmlf_runs(host_build):
    """2S-D on the circle for 3 s, logged every period, with analytic and differenced rates."""
    backend = CBackend("derived", host_build)
    out = {}
    for form in ("analytic", "difference"):
        run = scenario_run("circle", "2S-D", duration=3.0)
        k = load_control().with_reference_rates(form).vector(backend.code.GAINS)
        out[form] = simulate(dataclasses.replace(run, gains=k, log_period=1e-3), backend)
    return out


@pytest.mark.parametrize("signal", ["v_d", "omega_d"])
def test_analytic_rates_are_the_derivative_of_the_outer_law(dmlf_runs, signal):
    """DMLF depends on the pose and the reference only, whose rates the chain rule takes from the
    exact kinematics (32): its analytic rate is the true derivative of v_d(t), omega_d(t). A
    backward difference over dt = 1 ms is that derivative at t - dt/2, off by about dt/2 times the
    second derivative; beyond the first 0.5 s (the initial transient) the two agree within
    dt max|second derivative| + 1e-9."""
    log = dmlf_runs["analytic"]
    dt = 1e-3
    value, rate = log.column(signal), log.column(f"{signal}_dot")
    difference = np.diff(value) / dt                   # at t_n - dt/2, n >= 1
    second = np.abs(np.diff(value, 2)).max() / dt**2
    later = log.time[1:] > 0.5
    gap = np.abs(difference - rate[1:])[later]
    assert gap.max() <= dt * second + 1e-9
    difference_run = dmlf_runs["difference"]
    assert difference_run.column(f"{signal}_dot")[1:] == pytest.approx(np.diff(difference_run.column(signal)) / dt,
                                                                       rel=1e-9, abs=1e-9)
