"""The whole run in one C call against the per-step simulator: the same logs on every scenario of
the paper's study, in double and float32, with the limits, the motors, a mass step and a wrong plant."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twip.params import load_params
from twip.params.names import TABLE_5, Gain
from twip.params.scenarios import load_scenarios
from twip.simulation import CBackend, scenario_run, simulate
from twip.simulation.loop.whole_run import WholeRunBackend, reference_table

#: Simulated time of each compared run [s]: long enough for the initial transient, the saturation
#: and the falls of the study's runs (most happen within 0.2 s), short enough for the suite.
SECONDS = 1.0
GROUPS = ("time", "state", "reference", "torques", "diagnostics", "controller_state")


@pytest.fixture(scope="module")
def backends(host_build):
    return {single: (CBackend("derived", host_build, single=single),
                     WholeRunBackend("derived", host_build, single=single))
            for single in (False, True)}


def _scalar(reference):
    """The same reference without its vectorised table: sampled by the same scalar calls as the
    per-step simulator makes, so that both loops see bit-identical references."""
    return lambda t: reference(t)


def _assert_same(per_step, whole):
    """Bit-identical logs: both loops run the same generated C on the same doubles in the same order
    (RK4 written in the same operation order, ISO C without FMA contraction), so any difference
    is a difference of the loops."""
    for group in GROUPS:
        np.testing.assert_array_equal(getattr(whole, group), getattr(per_step, group), err_msg=group)
    assert (whole.failure, whole.failed_at, whole.saturation) == (per_step.failure, per_step.failed_at,
                                                                  per_step.saturation)
    np.testing.assert_array_equal(whole.final_state, per_step.final_state)


@pytest.mark.parametrize("single", [False, True], ids=["double", "float32"])
@pytest.mark.parametrize("trajectory", ["circle", "trifolium", "hexagon"])
@pytest.mark.parametrize("combination", list(TABLE_5))
def test_every_scenario_gives_the_per_step_log(backends, single, trajectory, combination):
    per_step, whole = backends[single]
    run = scenario_run(trajectory, combination, duration=SECONDS)
    run = dataclasses.replace(run, reference=_scalar(run.reference))
    _assert_same(simulate(run, per_step), whole.whole_run(run))


@pytest.mark.parametrize("case", ["mass step", "wrong plant", "dc motors", "substeps", "torque limit binding"])
def test_schedules_limits_and_motors_give_the_per_step_log(backends, case):
    per_step, whole = backends[False]
    run = scenario_run("circle", "2S-B", duration=SECONDS)
    run = dataclasses.replace(run, reference=_scalar(run.reference))
    p = np.array(load_params().vector())
    dc = load_scenarios().dc_motor
    if case == "mass step":
        run = dataclasses.replace(run, mass_step=(0.4, 5.0))
    elif case == "wrong plant":
        run = dataclasses.replace(run, plant_parameters=p * np.array([1, 1, 1.5, 1, 1.3, 1, 0.7, 1, 1]))
    elif case == "dc motors":
        run = dataclasses.replace(run, motor=(dc.stall_torque, 0.5 * dc.no_load_speed))
    elif case == "substeps":
        run = dataclasses.replace(run, substeps=3, log_period=0.002)
    else:
        gains = run.gains.copy()
        gains[Gain.torque_limit] = 0.05
        run = dataclasses.replace(run, gains=gains)
    per_step_log, whole_log = simulate(run, per_step), whole.whole_run(run)
    _assert_same(per_step_log, whole_log)
    if case == "torque limit binding":
        assert whole_log.saturation.fraction > 0.5 and whole_log.failed


@pytest.mark.parametrize("trajectory", ["circle", "trifolium", "hexagon"])
def test_the_vectorised_reference_is_the_scalar_one(trajectory):
    """Each trajectory's table evaluates the scalar reference's arithmetic on arrays: NumPy's
    vectorised sin/cos may differ from the scalar ones in the last bits (2e-15 relative; the
    hexagon's, measured, not at all), over two laps of the hexagon's corners."""
    reference = scenario_run(trajectory, "2S-B").reference
    times = np.arange(0, 100, 0.0137)
    table = reference_table(reference, times)
    scalar = np.array([reference(t) for t in times])
    assert np.abs(table - scalar).max() <= 2e-15 * max(1.0, np.abs(scalar).max())


def test_the_shipped_run_with_its_table_stays_within_the_reference_rounding(backends):
    """With the vectorised reference the loops differ only through those last bits; over a 5 s
    sliding-mode run they stay below 1e-11 (measured 1e-14: the switching does not amplify them
    here), far below any physical quantity of the study."""
    per_step, whole = backends[False]
    run = scenario_run("circle", "2S-B", duration=5.0)
    a, b = simulate(run, per_step), whole.whole_run(run)
    assert np.abs(a.state - b.state).max() < 1e-11 and np.abs(a.torques - b.torques).max() < 1e-11


def _compile_in(folder):
    from twip.simulation.loop.host_build import compile_shared

    source = folder / "tiny.c"
    return compile_shared(source, folder / "lib", False).exists()


def test_processes_compiling_the_same_file_at_once_all_get_it(tmp_path):
    """The region of attraction's and the campaigns' worker processes build the same library at the
    same moment: each writes its own temporary file before the rename (one shared name let a
    process rename another's file away)."""
    import multiprocessing

    (tmp_path / "tiny.c").write_text("double twip_tiny(double x) { return 2.0 * x; }\n")
    with multiprocessing.get_context("fork").Pool(4) as pool:
        assert pool.map(_compile_in, [tmp_path] * 8) == [True] * 8
