"""The vehicle's loop (firmware/src/twip_loop.c) stays up where the Python observers do (issue 18).

The loop's runs with sensors fell on the experiment's circle where the Python observers' runs stayed up
(kalman: 13 of 21 seeds up for 30 s, first falls at 2.1-4.0 s). Its estimators were not the cause: fed
the same readings they give the Python observer's estimate to float32 rounding
(`test_the_loops_tilt_is_the_python_observers_on_the_same_readings`). The first divergence was the
torque-to-duty map: its back-EMF term used the shaft speed rebuilt from the estimate,
(v_hat -+ omega_hat D / 2) / r - theta_dot_hat, whose v_hat is filtered and about 10 ms late, where the
Python runs' drive gives the commanded torque at the true shaft speed. A late back-EMF term is a torque
error -b tau_lag w_dot, b tau_lag = 0.015 N m s * 0.01 s, five times the wheel's J_W: enough to tip the
circle over. The loop now takes the shaft speed the encoders on the shafts count each period.
"""

from __future__ import annotations

import numpy as np
import pytest

from twip.params.names import State
from twip.simulation.loop.loop_run import LoopSettings, experiment_loop_run
from twip.simulation.sensing.sensor_models import noise_seeds

pytestmark = [pytest.mark.cc]

#: The circle's runs last this long [s]: the old loop fell at 2.71 s on the experiment's first seed and at
#: 4.00 s on seed 3 (the seed `make bench` runs), the Python kalman observer stays up on both for 30 s.
DURATION = 8.0
#: |theta_hat - theta| [rad] of a run that stays up: the Python kalman observer's run reaches 0.021 rad on
#: the experiment's first seed over 30 s (the accelerometer's angle is off by the body's forward
#: acceleration over g), the fixed loop 0.019 rad; the old loop's was 0.14 rad as it fell. 0.03 rad is
#: the Python observer's with half again of margin.
TILT_ERROR = 0.03
#: |theta_hat C - theta_hat Python| [rad] on the same readings: the C runs the estimators in float32,
#: the Python observer in double; measured up to 6e-7 rad over 2 s (float32's 6e-8 relative rounding,
#: accumulated through the filters' states over 2000 periods). 1e-5 rad leaves 15 times that, and is four
#: orders below the 0.09 rad the old loop's tilt was seen off by.
SAME_READINGS_TILT = 1e-5
#: |(x, y) C - Python| [m] of ``paper_smoothed`` on the same readings: float32's rounding of positions of
#: about 1 m is 6e-8 m a period, the blend keeps some 3 s of it (its time constant): measured 2.5e-6 m over 2 s;
#: 1e-4 m leaves margin and is far below the fixes' 5 cm noise.
SAME_READINGS_POSITION = 1e-4
#: Mean |v - v_d| [m/s] and |omega - omega_d| [rad/s] after the first second of a run that stays up, v_d
#: and omega_d from the loop's log (`KEPT_IN_STATE`): measured 0.016-0.025 m/s and 0.030-0.033 rad/s on
#: the two seeds, against the circle's 0.5 m/s and 0.5 rad/s; 0.05 leaves half again, and a v_d taken
#: from another slot, or none, is off by the whole 0.5.
TRACKING_ERROR = 0.05
#: twip_ctrl.h's flags that zero the duty.
CONTROLLER_FAULTS = 0x0F
#: twip_loop.h's cleaning of the IMU (a saturated, stuck or non-finite gyro held, a bad accelerometer sample
#: skipped), which the Python observer does not do: the paper set's gyro saturates (250 deg/s) as it falls.
IMU_CLEANING = 0x0400 | 0x0800 | 0x1000 | 0x2000


def circle_seeds(experiment_settings):
    return (noise_seeds(experiment_settings.seed, 1)[0], 3)


@pytest.mark.parametrize("which", [0, 1])
def test_the_kalman_set_stays_up_on_the_circle(loop_runner, experiment_settings, which):
    seed = circle_seeds(experiment_settings)[which]
    run = experiment_loop_run(experiment_settings, "kalman", seed, duration=DURATION)
    log = loop_runner.whole_run(run, "kalman", experiment_settings.sensors, experiment_settings.params, seed).log
    assert not log.failed, f"seed {seed}: {log.failure} at {log.failed_at} s"
    assert np.abs(log.estimate[:, State.theta] - log.state[:, State.theta]).max() <= TILT_ERROR
    # the outer law's v_d and omega_d are in the log though the firmware's laws output no diagnostics
    after = log.time > 1.0
    assert np.abs(log.column("v") - log.column("v_d"))[after].mean() <= TRACKING_ERROR
    assert np.abs(log.column("omega") - log.column("omega_d"))[after].mean() <= TRACKING_ERROR


class DutyAtTheEstimatesSpeed:
    """The wrong input: the loop with its old duty map, tau / T_s + w_hat / w_0 at the shaft speed rebuilt
    from its estimate, around a `HostLoop`."""

    def __init__(self, loop, motor, r: float, D: float):
        self.loop, self.motor, self.r, self.D = loop, motor, r, D

    @property
    def rejected(self) -> int:
        return self.loop.rejected

    def step(self, readings, reference):
        duty, tau, x_hat, c, faults = self.loop.step(readings, reference)
        if not faults & CONTROLLER_FAULTS:
            half = self.D / 2 * x_hat[State.omega]
            w_hat = np.array([x_hat[State.v] - half, x_hat[State.v] + half]) / self.r - x_hat[State.theta_dot]
            duty = np.clip(tau / self.motor[0] + w_hat / self.motor[1], -1.0, 1.0)
        return duty, tau, x_hat, c, faults


@pytest.mark.slow
def test_the_duty_map_at_the_estimates_speed_falls(loop_runner, experiment_settings):
    """The check above can fail: the old duty map falls on the first seed (at 2.71 s)."""
    seed = circle_seeds(experiment_settings)[0]
    run = experiment_loop_run(experiment_settings, "kalman", seed, duration=DURATION)
    settings = LoopSettings.of_run(run, "kalman", experiment_settings.sensors, experiment_settings.params)
    p = experiment_settings.params.values
    mutated = DutyAtTheEstimatesSpeed(loop_runner.loop(settings), run.motor, p["r"], p["D"])
    log = loop_runner.per_step(run, "kalman", experiment_settings.sensors,
                               experiment_settings.params, seed, settings, loop=mutated).log
    assert log.failed and log.failure.startswith("fall")


class Fed:
    """A `SensorObserver` for `SmoothedPosition` that estimates from the readings it is handed."""

    def __init__(self, observer):
        self.observer, self.readings = observer, None

    def reset(self, x0):
        self.observer.reset(x0)

    def estimate(self, t, x, xdot):
        return self.observer.update(self.readings)


@pytest.mark.slow
@pytest.mark.parametrize("estimators", ["paper", "paper_smoothed", "kalman"])
def test_the_loops_estimate_is_the_python_observers_on_the_same_readings(loop_runner, experiment_settings, estimators):
    """Along the loop's own run, a `SensorObserver` (SymPy's lambdified steps, double; ``paper_smoothed``:
    in `SmoothedPosition`) is handed the readings the loop gets: their tilts (and the smoothed positions)
    agree to float32 rounding up to the loop's first cleaning of the IMU, so the estimators were not why the
    loop fell."""
    from twip.experiment.estimator_sets import POSITION_CROSSOVER_HZ, SmoothedPosition
    from twip.simulation.sensing.observers import SensorObserver

    seed = circle_seeds(experiment_settings)[0]
    base = "paper" if estimators == "paper_smoothed" else estimators
    crossover = POSITION_CROSSOVER_HZ if estimators == "paper_smoothed" else 0.0
    run = experiment_loop_run(experiment_settings, base, seed, duration=2.0)
    settings = LoopSettings.of_run(run, base, experiment_settings.sensors,
                                   experiment_settings.params, position_crossover=crossover)
    fed = Fed(SensorObserver(base, experiment_settings.sensors, experiment_settings.params, run.dt, seed))
    observer = SmoothedPosition(fed, run.dt) if crossover else fed
    observer.reset(np.array(run.initial_state, dtype=float))
    loop = loop_runner.loop(settings)
    differences, periods = [], []

    class Beside:
        rejected = property(lambda self: loop.rejected)

        def step(self, readings, reference):
            out = loop.step(readings, reference)
            fed.readings = readings
            x_hat = observer.estimate(0.0, None, None)
            if not out[4] & IMU_CLEANING and len(differences) == len(periods):
                differences.append((out[2] - x_hat)[[State.theta, State.x, State.y]])
            periods.append(out[4])
            return out

    log = loop_runner.per_step(run, base, experiment_settings.sensors,
                               experiment_settings.params, seed, settings, loop=Beside())
    assert len(periods) == round(run.duration / run.dt) or log.log.failed
    assert len(differences) >= 1000   # a second of the circle at least before any cleaning
    differences = np.abs(differences)
    assert differences[:, 0].max() <= SAME_READINGS_TILT
    if crossover:
        assert differences[:, 1:].max() <= SAME_READINGS_POSITION
