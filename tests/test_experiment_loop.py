"""The experiment's runs in one C call (issue 18 section 5): each is its per-step reference bit for bit.

- a set with sensors: the vehicle's loop (`LoopRunner.whole_run`) against `LoopRunner.per_step` (the
  Python sensor models, one C call of the loop a period), ``paper_smoothed``'s position blend included,
  and the range updates it logs for the recorded fixes are the ranges the Python sensor models give;
- the latency study: the true state with the torques late (`WholeRunBackend.whole_run` with a delay)
  against `simulate` with the observer `DelayedEstimate` (stepped from Python).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twip.experiment.estimator_sets import POSITION_CROSSOVER_HZ, DelayedEstimate
from twip.params.names import State
from twip.simulation import scenario_run, simulate
from twip.simulation.loop.backends import CBackend
from twip.simulation.loop.closed_loop import TrueState
from twip.simulation.loop.loop_run import LoopSettings, experiment_loop_run
from twip.simulation.loop.whole_run import WholeRunBackend
from twip.simulation.sensing.sensor_models import noise_seeds

pytestmark = [pytest.mark.cc]

GROUPS = ("time", "state", "reference", "torques", "controller_state")


class Recording:
    """A `HostLoop` that keeps, at each range update, t, the ranges as the loop got them (float32) and the
    tilt and heading it estimated: what `LoopLog.uwb` holds."""

    def __init__(self, loop, dt):
        self.loop, self.dt, self.n, self.updates = loop, dt, 0, []

    @property
    def rejected(self) -> int:
        return self.loop.rejected

    def step(self, readings, reference):
        out = self.loop.step(readings, reference)
        if readings.uwb_new:
            ranges = np.asarray(readings.ranges, np.float32).astype(float)
            self.updates.append([self.n * self.dt, *ranges, out[2][State.theta], out[2][State.delta]])
        self.n += 1
        return out


@pytest.mark.parametrize("estimators", ["paper_smoothed", "kalman"])
def test_an_experiment_run_in_one_c_call_is_its_per_step_run(loop_runner, experiment_settings, estimators):
    """The loop's whole run against its per-step reference on the experiment's circle (1.5 s: past the
    first fixes, before the paper sets fall), and its range log against the ranges the loop was handed."""
    seed = noise_seeds(experiment_settings.seed, 1)[0]
    base = "paper" if estimators == "paper_smoothed" else estimators
    run = dataclasses.replace(experiment_loop_run(experiment_settings, base, seed, duration=1.5), log_period=0.001)
    crossover = POSITION_CROSSOVER_HZ if estimators == "paper_smoothed" else 0.0
    settings = LoopSettings.of_run(run, base, experiment_settings.sensors,
                                   experiment_settings.params, position_crossover=crossover)
    recording = Recording(loop_runner.loop(settings), run.dt)
    per_step = loop_runner.per_step(run, base, experiment_settings.sensors,
                                    experiment_settings.params, seed, settings, loop=recording)
    whole = loop_runner.whole_run(run, base, experiment_settings.sensors, experiment_settings.params, seed, settings)
    for group in GROUPS + ("estimate",):
        np.testing.assert_array_equal(getattr(whole.log, group), getattr(per_step.log, group), err_msg=group)
    np.testing.assert_array_equal(whole.duty, per_step.duty)
    assert len(whole.uwb) == 15   # 10 Hz from t = 0
    np.testing.assert_array_equal(whole.uwb, np.array(recording.updates))


def test_the_blend_moves_the_position(loop_runner, experiment_settings):
    """The check above can fail: ``paper_smoothed``'s blend changes the estimate the law sees."""
    seed = noise_seeds(experiment_settings.seed, 1)[0]
    run = experiment_loop_run(experiment_settings, "paper", seed, duration=1.0)
    logs = [loop_runner.whole_run(run, "paper", experiment_settings.sensors, experiment_settings.params, seed,
                             LoopSettings.of_run(run, "paper", experiment_settings.sensors, experiment_settings.params,
                                                 position_crossover=crossover)).log
            for crossover in (0.0, POSITION_CROSSOVER_HZ)]
    moved = np.abs(logs[0].estimate[:, [State.x, State.y]] - logs[1].estimate[:, [State.x, State.y]]).max()
    assert moved > 1e-3   # the raw fixes' noise is 5 cm; the blend averages some 30 of them


@pytest.mark.parametrize("delay", [1, 5])
def test_a_late_torque_run_in_one_c_call_is_the_per_step_run(host_build, delay):
    run = dataclasses.replace(scenario_run("circle", "2S-B", duration=1.0), log_period=0.001)
    run = dataclasses.replace(run, reference=lambda t, f=run.reference: f(t))   # the scalar calls of a step
    per_step = simulate(dataclasses.replace(run, observer=DelayedEstimate(TrueState(), delay)),
                        CBackend("derived", host_build))
    whole = WholeRunBackend("derived", host_build).whole_run(run, delay)
    for group in GROUPS + ("diagnostics",):
        np.testing.assert_array_equal(getattr(whole, group), getattr(per_step, group), err_msg=group)
    assert (whole.failure, whole.failed_at) == (per_step.failure, per_step.failed_at)
    on_time = WholeRunBackend("derived", host_build).whole_run(run)
    assert not np.array_equal(on_time.torques, whole.torques)   # the delay is seen: the check can fail
