"""The vehicle's loop on the host (twip.simulation.loop.loop_run, firmware/src/twip_loop.c): the drive's
duty limit is a limit the law's anti-windup sees, as it sees the torque limit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp

from twip.params import load_params
from twip.params.names import COMBINATIONS, CONTROLLER_STATE_NAMES, ControllerState, Diagnostic, Gain, State
from twip.params.sensors import load_sensors
from twip.simulation import scenario_run
from twip.simulation.loop.loop_run import KEPT_IN_STATE, LoopSettings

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


def weak_motor_run(motor=WEAK_MOTOR, law_motor=WEAK_MOTOR):
    """2S-B on the circle from upright, logged every period, the loop's motor `motor` and the law's
    gains' motor `law_motor`."""
    run = scenario_run("circle", "2S-B", duration=1.0)
    x0 = np.array(run.initial_state)
    x0[State.theta] = 0.0
    gains = np.array(run.gains, dtype=float)
    gains[Gain.motor_stall_torque], gains[Gain.motor_damping] = law_motor[0], law_motor[0] / law_motor[1]
    return dataclasses.replace(run, initial_state=x0, log_period=run.dt, gains=gains, motor=motor)


def test_init_refuses_a_law_whose_motor_is_not_the_loops(loop_runner):
    """The wrong input: with the law's motor line at the shipped motor and the loop's duty map at a
    weaker one, the duty would clip torques the law thinks free, and its integrators would wind up."""
    run = weak_motor_run(law_motor=(0.834, 55.5))
    settings = LoopSettings.of_run(run, "kalman", load_sensors(), load_params())
    with pytest.raises(ValueError, match="status -17"):
        loop_runner.loop(settings)


class Recording:
    """A `HostLoop` that keeps each step's torques and estimate."""

    def __init__(self, loop):
        self.loop, self.tau, self.x_hat = loop, [], []

    @property
    def rejected(self) -> int:
        return self.loop.rejected

    def step(self, readings, reference):
        out = self.loop.step(readings, reference)
        self.tau.append(out[1])
        self.x_hat.append(out[2])
        return out


def test_integrators_freeze_on_the_duty_limit(loop_runner):
    """The law freezes its integrators on its motor line, -b w_hat +- T_s at the shaft speeds w_hat of its
    estimate; the drive's duty reaches +-1 on that line at the shaft speeds the encoders count (the loop's
    duty map, twip_loop.c), so the two are the same periods but where those speeds differ."""
    run = weak_motor_run()
    settings = LoopSettings.of_run(run, "kalman", load_sensors(), load_params())
    loop = Recording(loop_runner.loop(settings))
    log = loop_runner.per_step(run, "kalman", load_sensors(), load_params(), 3, settings, loop=loop)
    p = load_params().values
    tau, x_hat = np.array(loop.tau), np.array(loop.x_hat)
    half = p["D"] / 2 * x_hat[:, State.omega]
    v = x_hat[:, State.v]
    w_hat = np.stack([v - half, v + half], axis=1) / p["r"] - x_hat[:, [State.theta_dot]]
    stall, damping = WEAK_MOTOR[0], WEAK_MOTOR[0] / WEAK_MOTOR[1]
    # on the line to float32 rounding of the law's clamp (a few ulps of T_s)
    on_line = np.any(np.abs(tau + damping * w_hat) >= stall * (1 - 1e-5), axis=1)
    at_limit = np.abs(log.duty).max(axis=1) >= 1.0
    torques = np.abs(log.log.torques).max(axis=1)
    assert at_limit.sum() >= 10 and np.all(torques[at_limit] < 0.834)   # the duty, not the drive, limits
    assert np.all(log.faults[at_limit] & SATURATED)
    assert (at_limit & on_line).sum() >= 0.8 * at_limit.sum()   # measured 57 of 62
    c = log.log.controller_state[:, [CONTROLLER_STATE_NAMES.index(name) for name in FROZEN]]
    moved = np.any(c[1:] != c[:-1], axis=1)
    assert not moved[on_line[1:]].any()                 # frozen in every period on the line
    assert moved[~(on_line | at_limit)[1:]].mean() > 0.9   # and integrating otherwise: the check can fail


def test_a_duty_held_at_its_limit_is_a_fault(loop_runner):
    """As a torque held at torque_limit is (twip_ctrl_step): beyond saturation_periods, duties 0 and the
    controller's state reset."""
    run = weak_motor_run()
    settings = LoopSettings.of_run(run, "kalman", load_sensors(), load_params())
    held = 10   # the weak motor's duty stays at +-1 for up to 20 periods in a row (the encoders' counts jitter)
    integers = settings.integers.copy()
    integers[2] = held
    log = loop_runner.per_step(run, "kalman", load_sensors(), load_params(), 3, LoopSettings(settings.reals, integers))
    faulted = np.flatnonzero(log.faults & SATURATION_HELD)
    assert faulted.size > 0
    first = faulted[0]
    assert np.all(np.abs(log.duty[first - held:first]).max(axis=1) >= 1.0)   # held for `held` periods before
    np.testing.assert_array_equal(log.duty[first], 0.0)
    np.testing.assert_array_equal(log.log.controller_state[first], 0.0)


@pytest.mark.parametrize("estimators", ["paper", "least_squares", "kalman"])
def test_whole_run_is_the_per_step_run_bit_for_bit(loop_runner, estimators):
    """One C call of the whole run (the sensor models in C on the Python models' draws) against the
    per-step reference (the Python sensor models, one C call of the loop a period): the same numbers,
    exactly, up to the fall the circle's start with sensors comes to."""
    run = dataclasses.replace(scenario_run("circle", "2S-B", duration=0.5), log_period=0.001)
    sensors, params = load_sensors(), load_params()
    per_step = loop_runner.per_step(run, estimators, sensors, params, 3)
    whole = loop_runner.whole_run(run, estimators, sensors, params, 3)
    for group in ("time", "state", "torques", "estimate", "controller_state"):
        np.testing.assert_array_equal(getattr(whole.log, group), getattr(per_step.log, group), err_msg=group)
    np.testing.assert_array_equal(whole.duty, per_step.duty)
    np.testing.assert_array_equal(whole.faults, per_step.faults)
    assert (whole.log.failure, whole.log.failed_at, whole.rejected) == (per_step.log.failure,
                                                                         per_step.log.failed_at, per_step.rejected)


def laws_not_keeping_v_d_and_omega_d(model) -> list[tuple[str, str]]:
    """(law, diagnostic) pairs of `model`'s laws whose next state does not hold the step's v_d or omega_d
    in the slot `KEPT_IN_STATE` reads it from (structurally: the same expression)."""
    return [(name, Diagnostic.names()[diagnostic])
            for name in COMBINATIONS for diagnostic, slot in KEPT_IN_STATE.items()
            if model[f"control_{name}:c_next"][slot] - model[f"control_{name}:log"][diagnostic] != 0]


def test_every_law_keeps_its_v_d_and_omega_d_in_its_state(models):
    """A loop run's log takes v_d and omega_d from the controller's next state (the firmware's laws output
    no diagnostics): every law of both models keeps them there; the wrong input, a 2S-B whose v_d_prev
    is v_d + dt a, is found."""
    from twip.derivation.model import Model

    for model in models.values():
        assert laws_not_keeping_v_d_and_omega_d(model) == []
    model = models["derived"]
    c_next = model["control_2s_b:c_next"].copy()
    c_next[ControllerState.v_d_prev] += sp.Symbol("dt") * sp.Symbol("a")
    mutated = Model("derived", model.expressions | {"control_2s_b:c_next": c_next})
    assert laws_not_keeping_v_d_and_omega_d(mutated) == [("2s_b", "v_d")]
