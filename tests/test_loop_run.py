"""The vehicle's loop on the host (twip.simulation.loop.loop_run, firmware/src/twip_loop.c): the drive's
duty limit is a limit the law's anti-windup sees, as it sees the torque limit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twip.params import load_params
from twip.params.names import CONTROLLER_STATE_NAMES, Gain, State
from twip.params.sensors import load_sensors
from twip.simulation import scenario_run
from twip.simulation.loop.loop_run import LoopRunner, LoopSettings

pytestmark = [pytest.mark.cc]

#: A motor too weak for the circle's start (stall torque [N m], no-load speed [rad/s]): its duty reaches
#: +-1 within the first 0.4 s while the torques stay below the drive's torque_limit (0.834 N m), so what
#: limits them is the duty. The run then falls (as the circle's start does with sensors): it only has to
#: reach the limit.
WEAK_MOTOR = (0.2, 55.5)
#: The 2-RASMC's integrators, which the anti-windup freezes (e_delta, e_xv are errors, not frozen).
FROZEN = ("v_3", "v_4", "z_aux1", "z_aux2", "r_hat1", "r_hat2")
#: twip_ctrl.h's flags.
SATURATED, SATURATION_HELD = 0x10, 0x20


@pytest.fixture(scope="module")
def runner(host_build):
    return LoopRunner("derived", host_build)


def weak_motor_run(motor=WEAK_MOTOR, law_motor=WEAK_MOTOR):
    """2S-B on the circle from upright, logged every period, the loop's motor `motor` and the law's
    gains' motor `law_motor`."""
    run = scenario_run("circle", "2S-B", duration=1.0)
    x0 = np.array(run.initial_state)
    x0[State.theta] = 0.0
    gains = np.array(run.gains, dtype=float)
    gains[Gain.motor_stall_torque], gains[Gain.motor_damping] = law_motor[0], law_motor[0] / law_motor[1]
    return dataclasses.replace(run, initial_state=x0, log_period=run.dt, gains=gains, motor=motor)


def test_init_refuses_a_law_whose_motor_is_not_the_loops(runner):
    """The wrong input: with the law's motor line at the shipped motor and the loop's duty map at a
    weaker one, the duty would clip torques the law thinks free, and its integrators would wind up."""
    run = weak_motor_run(law_motor=(0.834, 55.5))
    settings = LoopSettings.of_run(run, "kalman", load_sensors(), load_params())
    with pytest.raises(ValueError, match="status -17"):
        runner.loop(settings)


def test_integrators_freeze_on_the_duty_limit(runner):
    log = runner.per_step(weak_motor_run(), "kalman", load_sensors(), load_params(), 3)
    at_limit = np.abs(log.duty).max(axis=1) >= 1.0
    torques = np.abs(log.log.torques).max(axis=1)
    assert at_limit.sum() >= 10 and np.all(torques[at_limit] < 0.834)   # the duty, not the drive, limits
    assert np.all(log.faults[at_limit] & SATURATED)
    c = log.log.controller_state[:, [CONTROLLER_STATE_NAMES.index(name) for name in FROZEN]]
    moved = np.any(c[1:] != c[:-1], axis=1)
    limited = at_limit[1:]
    assert not moved[limited].any()                   # frozen in every period at the duty limit
    assert moved[~limited].mean() > 0.9               # and integrating otherwise: the check can fail


def test_a_duty_held_at_its_limit_is_a_fault(runner):
    """As a torque held at torque_limit is (twip_ctrl_step): beyond saturation_periods, duties 0 and the
    controller's state reset."""
    run = weak_motor_run()
    settings = LoopSettings.of_run(run, "kalman", load_sensors(), load_params())
    held = 20
    integers = settings.integers.copy()
    integers[2] = held
    log = runner.per_step(run, "kalman", load_sensors(), load_params(), 3, LoopSettings(settings.reals, integers))
    faulted = np.flatnonzero(log.faults & SATURATION_HELD)
    assert faulted.size > 0
    first = faulted[0]
    assert np.all(np.abs(log.duty[first - held:first]).max(axis=1) >= 1.0)   # held for `held` periods before
    np.testing.assert_array_equal(log.duty[first], 0.0)
    np.testing.assert_array_equal(log.log.controller_state[first], 0.0)


@pytest.mark.parametrize("estimators", ["paper", "least_squares", "kalman"])
def test_whole_run_is_the_per_step_run_bit_for_bit(runner, estimators):
    """One C call of the whole run (the sensor models in C on the Python models' draws) against the
    per-step reference (the Python sensor models, one C call of the loop a period): the same numbers,
    exactly, up to the fall the circle's start with sensors comes to."""
    run = dataclasses.replace(scenario_run("circle", "2S-B", duration=0.5), log_period=0.001)
    sensors, params = load_sensors(), load_params()
    per_step = runner.per_step(run, estimators, sensors, params, 3)
    whole = runner.whole_run(run, estimators, sensors, params, 3)
    for group in ("time", "state", "torques", "estimate", "controller_state"):
        np.testing.assert_array_equal(getattr(whole.log, group), getattr(per_step.log, group), err_msg=group)
    np.testing.assert_array_equal(whole.duty, per_step.duty)
    np.testing.assert_array_equal(whole.faults, per_step.faults)
    assert (whole.log.failure, whole.log.failed_at, whole.rejected) == (per_step.log.failure,
                                                                         per_step.log.failed_at, per_step.rejected)
