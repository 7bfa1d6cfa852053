"""`twip verify`'s ``sensor-runs`` check: the vehicle's runs through its own sensors and estimators (the
vehicle's loop in C). On the shipped sensor settings the vehicle as specified falls within a second of
every verify run, where on the true state it stays up: the check fails and says so. The same run with a
tilt filter that trusts the accelerometer less (accel_angle_std 0.5 rad instead of 0.05) stays up, and
the check passes: it can go either way on one input."""

from __future__ import annotations

import dataclasses

import pytest

from twip.params import load_params
from twip.params.control import load_control
from twip.params.scenarios import load_scenarios
from twip.verify.sensor_runs import SEEDS, sensor_runs_check
from twip.verify.verify_runs import VerifyInputs, run_specs, simulate_all

pytestmark = [pytest.mark.cc]

#: [s]: the shipped set falls on 2S-D/circle at 0.36 s; with accel_angle_std = 0.5 rad it stays up for
#: the circle's whole 30 s (measured on the three seeds), so 2 s separates the two by far.
SECONDS = 2.0
#: A tilt Kalman filter whose accelerometer angle covers the body accelerations of the start (a few
#: m/s^2 over g): the tilt estimate no longer follows the accelerometer as the body lunges. The check's
#: own what-if (ACCEL_TRUST_FACTOR = 10 times the shipped 0.05 rad).
TRUSTING_LESS = 0.5


def _inputs(accel_angle_std=None):
    scenarios = load_scenarios()
    if accel_angle_std is not None:
        fusion = dataclasses.replace(scenarios.sensors.fusion, accel_angle_std=accel_angle_std)
        scenarios = dataclasses.replace(scenarios, sensors=dataclasses.replace(scenarios.sensors, fusion=fusion))
    return VerifyInputs(load_params(), load_control(), scenarios)


@pytest.fixture(scope="module")
def circle(host_build):
    """2S-D on the circle, on the true state (verify's run), with the shipped settings."""
    spec = next(spec for spec in run_specs() if spec.name == "2S-D/circle")
    return simulate_all(_inputs(), "c", host_build, SECONDS, specs=[spec])


def test_the_vehicle_falls_with_its_sensors_where_the_true_state_stays_up(circle, host_build):
    assert not circle["2S-D/circle"].log.failed
    check = sensor_runs_check(_inputs(), circle, host_build)
    assert not check.passed and check.kind == "conclusion"
    assert check.summary.startswith(f"with its sensors (kalman): 2S-D/circle fell on {len(SEEDS)} of {len(SEEDS)}")
    assert "on the true state it stays up" in check.summary
    rows = check.numbers["runs"]["2S-D/circle"]
    assert all(row["failed_at"] < 1.0 for row in rows)
    # the evidence: the tilt estimate is off by more than 5 deg before the fall ...
    assert all(row["tilt_error"] > 0.09 for row in rows)
    # ... and the what-if beside the verdict, the filter trusting the accelerometer less, stays up
    assert check.numbers["trusting_less"]["accel_angle_std"] == pytest.approx(TRUSTING_LESS, rel=1e-12)
    assert all(row["failed_at"] is None for row in check.numbers["trusting_less"]["runs"]["2S-D/circle"])
    assert f"| 2S-D/circle | {len(SEEDS)} of {len(SEEDS)} | - |" in "\n".join(check.lines)


def test_the_same_run_passes_with_a_tilt_filter_that_trusts_the_accelerometer_less(circle, host_build):
    check = sensor_runs_check(_inputs(TRUSTING_LESS), circle, host_build)
    assert check.passed, check.summary
    # the runs' length is in the verdict: a run capped by --duration before its fall is not a pass unsaid
    assert check.summary == (f"every run of the vehicle stayed up with its sensors (kalman, {len(SEEDS)} runs of "
                             f"{SECONDS:g} s)")
    assert all(row["failed_at"] is None for row in check.numbers["runs"]["2S-D/circle"])


def test_probes_are_not_the_vehicle(host_build):
    """A model-error probe (a wrong body mass) is not run through the sensors: it is not the vehicle; with
    only probes there is nothing to judge, and that is not a pass."""
    spec = next(spec for spec in run_specs() if spec.name == "stw/mass-wrong")
    runs = simulate_all(_inputs(), "c", host_build, 0.05, specs=[spec])
    check = sensor_runs_check(_inputs(), runs, host_build)
    assert not check.passed and check.numbers["runs"] == {} and "only probes" in check.summary
