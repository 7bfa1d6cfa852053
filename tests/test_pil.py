"""Processor in the loop (twip.simulation.mcu.pil): the float32 firmware on an emulated Cortex-M4F
closes the loop on the host's double plant and matches the host float32 build (SIL)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.firmware_build import build_firmware
from twip.simulation import CBackend, NumpyBackend, scenario_run, simulate
from twip.simulation.mcu.pil import PilBackend, PilError

pytestmark = [pytest.mark.cc, pytest.mark.xdist_group("firmware")]

#: Simulated time of the CI run [s]: 300 control periods, through the initial transient.
DURATION = 0.3
#: PIL and SIL are two float32 roundings of the same laws (newlib against glibc, constants folded
#: in double (baked) against computed in float32 (param)). Each differs from the double run by about
#: the float32 noise floor |SIL32 - SIL64| measured on the same run, so by the triangle inequality
#: they differ from each other by at most twice that floor, per signal.
NOISE_FLOOR_MULTIPLE = 2.0
#: Added to each signal's floor: a signal that float32 leaves untouched (floor 0) may still differ by
#: a few ulps of its size in float32 (x, y ~ 1 m: ulp 1.2e-7).
ABSOLUTE_FLOOR = 1e-6


@pytest.fixture(scope="module")
def firmware(tmp_path_factory):
    return build_firmware(tmp_path_factory)


@pytest.fixture(scope="module")
def runs(firmware, host_build):
    """2S-B on the circle: the double reference, SIL float32 and PIL, with PIL's instruction counts."""
    run = scenario_run("circle", "2S-B", duration=DURATION)
    pil = PilBackend("derived", firmware / "twip-pil.elf")
    return {"f64": simulate(run, NumpyBackend("derived")),
            "sil": simulate(run, CBackend("derived", host_build, single=True)),
            "pil": simulate(run, pil)}, pil.instructions["control_2s_b"], run


def disagreement(pil, sil, f64) -> list[str]:
    """The signals where PIL and SIL differ beyond the tolerance, with the numbers."""
    failures = []
    for group in ("torques", "state"):
        a, b, c = (getattr(log, group) for log in (pil, sil, f64))
        if a.shape != b.shape:
            return [f"{group}: {a.shape} rows against {b.shape}"]
        difference = np.abs(a - b).max(axis=0)
        tolerance = NOISE_FLOOR_MULTIPLE * np.abs(b - c).max(axis=0) + ABSOLUTE_FLOOR
        for name, d, t in zip(pil.names[group], difference, tolerance):
            if not d <= t:
                failures.append(f"{name}: |PIL - SIL| = {d:.3g} > {t:.3g}")
    return failures


def test_pil_matches_sil_within_the_float32_noise_floor(runs):
    logs, counts, _ = runs
    assert not logs["pil"].failed
    assert disagreement(logs["pil"], logs["sil"], logs["f64"]) == []
    # the noise floor is real, and small against the signals: float32 is fit for this loop
    floor = np.abs(logs["sil"].torques - logs["f64"].torques).max()
    assert 0 < floor < 0.05 * np.abs(logs["f64"].torques).max()
    assert len(counts) == round(DURATION * 1000) and min(counts) > 0


class _Mutated:
    """A backend whose torques are off by 0.5 % (the wrong input of the comparison)."""

    def __init__(self, backend):
        self.model, self.code, self.xdot, self._backend = backend.model, backend.code, backend.xdot, backend
        self.dc_motor = backend.dc_motor

    def controller(self, name):
        step = self._backend.controller(name)

        def mutated(*args):
            u, c, d = step(*args)
            return u * 1.005, c, d

        return mutated


def test_a_mutated_torque_breaks_the_agreement(runs, firmware):
    logs, _, run = runs
    mutated = simulate(run, _Mutated(PilBackend("derived", firmware / "twip-pil.elf")))
    assert disagreement(mutated, logs["sil"], logs["f64"]) != []


def test_pil_refuses_a_nominal_model_that_is_not_baked(firmware):
    run = scenario_run("circle", "2S-B", duration=0.002)
    run.nominal_parameters = run.nominal_parameters * 1.1
    with pytest.raises(ValueError, match="baked model"):
        simulate(run, PilBackend("derived", firmware / "twip-pil.elf"))


def test_pil_names_a_missing_controller(firmware):
    with pytest.raises(PilError, match="no symbol 'twip_derived_fw_control_none'"):
        PilBackend("derived", firmware / "twip-pil.elf").controller("control_none")


def test_pil_refuses_gains_of_a_form_the_firmware_does_not_compute(firmware):
    """The firmware's laws are the model-based 2-RASMC: a run with the printed form is refused."""
    from twip.params.control import load_control
    from twip.simulation.loop.backends import generated_module
    run = scenario_run("circle", "2S-B", duration=0.002)
    run.gains = load_control().with_form("printed").vector(generated_module("derived").GAINS)
    with pytest.raises(ValueError, match="compute rasmc_model_based = 1"):
        simulate(run, PilBackend("derived", firmware / "twip-pil.elf"))


def test_cycle_estimate_of_the_firmware_step(firmware):
    """Every step costs more cycles than instructions (loads, FMA and divisions take more than one)
    and fewer than three per instruction on this straight-line code; the flash bound is no lower."""
    run = scenario_run("circle", "2S-B", duration=0.02)
    pil = PilBackend("derived", firmware / "twip-pil.elf", cycles=True)
    simulate(run, pil)
    counts, cycles = np.array(pil.instructions["control_2s_b"]), np.array(pil.cycles["control_2s_b"])
    assert len(cycles) == len(counts) == 20
    assert np.all(cycles[:, 0] > counts) and np.all(cycles[:, 0] < 3 * counts)
    assert np.all(cycles[:, 1] >= cycles[:, 0])


#: Issue 18's target for the 2S-B step: at most 600 instructions, median over the circle. The count is
#: deterministic (an emulator), so the bound is exact; a lap of the circle (30 s, as in bench/firmware.py),
#: because the count follows the heading's quadrant in sincosf: over 0.3 s of the start it is 607.
STEP_TARGET, TARGET_DURATION = 600, 30.0


@pytest.mark.slow   # 30,000 steps on the emulator: about a minute
def test_the_2s_b_step_meets_its_instruction_target_on_the_circle(firmware):
    run = scenario_run("circle", "2S-B", duration=TARGET_DURATION)
    pil = PilBackend("derived", firmware / "twip-pil.elf")
    log = simulate(run, pil)
    counts = np.array(pil.instructions["control_2s_b"])
    assert not log.failed and len(counts) == round(TARGET_DURATION * 1000)
    assert np.median(counts) <= STEP_TARGET, f"median {np.median(counts):.0f} instructions per step"


#: The estimators on the target keep their state in float32 (covariances, filter states): against
#: the host's double steps the estimates differ by float32 rounding accumulated over the run, about
#: 1e-6 in 0.2 s; 1e-4 (m, rad, m/s) leaves a factor of 100.
ESTIMATE_ATOL = 1e-4


@pytest.mark.parametrize("observer", ["paper", "kalman"])
def test_estimators_on_the_target_match_the_host(firmware, observer):
    from twip.params import load_params
    from twip.params.sensors import load_sensors
    from twip.simulation.mcu.pil import PilEstimators
    from twip.simulation.sensing.observers import make_observer
    log = simulate(scenario_run("circle", "2S-B", duration=0.2), NumpyBackend("derived"))
    on_target = PilEstimators(PilBackend("derived", firmware / "twip-pil.elf").target)
    sensors, params = load_sensors(), load_params()
    host, target = (make_observer(observer, sensors, params, 0.01, seed=3, functions=f) for f in (None, on_target))
    differences, shifted = [], []
    wider = dataclasses.replace(params, values=params.values | {"r": 0.041})
    wrong = make_observer(observer, sensors, wider, 0.01, seed=3, functions=on_target)
    for estimator in (host, target, wrong):
        estimator.reset(log.state[0])
    for t, x in zip(log.time, log.state):
        a, b, c = (o.estimate(float(t), x, np.zeros(8)) for o in (host, target, wrong))
        differences.append(np.abs(a - b))
        shifted.append(np.abs(a - c))
    assert 0 < np.max(differences) <= ESTIMATE_ATOL           # float32 on the target, within the bound
    assert np.max(shifted) > ESTIMATE_ATOL                    # the wrong input: a 1 mm larger wheel is seen
    assert min(len(v) for v in on_target.instructions.values()) > 0


#: The STM32F405 the loop's load is stated for: 168 MHz, so 168,000 cycles per 1 kHz period.
CYCLES_PER_PERIOD = 168_000


@pytest.mark.parametrize("estimators", ["paper", "least_squares", "kalman"])
def test_the_loop_on_the_target_gives_the_host_loops_duties(firmware, runs, loop_runner, estimators):
    """twip_loop_step on the emulated M4F (PilLoop) against the same C on the host (HostLoop), on the
    same sensors, closing the loop on the same plant: the two float32 roundings agree within the PIL
    tolerance above. Its floor is the controller's torque floor |SIL32 - SIL64| of the `runs` fixture
    (the same circle, 2S-B), for the duties divided by the stall torque (duty = tau / T_s + ...);
    the estimates within ESTIMATE_ATOL; the faults alike."""
    from twip.params import load_params
    from twip.params.sensors import load_sensors
    from twip.simulation.loop.loop_run import LoopSettings
    from twip.simulation.mcu.pil import PilLoop, Target
    logs, _, run = runs
    floor = np.abs(logs["sil"].torques - logs["f64"].torques).max()
    sensors, params = load_sensors(), load_params()
    settings = LoopSettings.of_run(run, estimators, sensors, params)
    host = loop_runner.per_step(run, estimators, sensors, params, 3, settings)
    loop = PilLoop(Target(firmware / "twip-pil.elf", cycles=True), settings)
    pil = loop_runner.per_step(run, estimators, sensors, params, 3, settings, loop=loop)
    assert not host.log.failed and not pil.log.failed and len(pil.duty) == len(host.duty) > 0
    tolerance = NOISE_FLOOR_MULTIPLE * floor + ABSOLUTE_FLOOR
    assert np.abs(pil.log.torques - host.log.torques).max() <= tolerance
    assert np.abs(pil.duty - host.duty).max() <= NOISE_FLOOR_MULTIPLE * floor / run.motor[0] + ABSOLUTE_FLOOR
    assert np.abs(pil.log.estimate - host.log.estimate).max() <= ESTIMATE_ATOL
    np.testing.assert_array_equal(pil.faults, host.faults)
    assert pil.rejected == host.rejected
    # the cycle model (twip.simulation.mcu.cycles): every period costs cycles, and the flash bound at
    # five wait states leaves most of a 1 kHz period at 168 MHz free
    counts, cycles = np.array(loop.instructions), np.array(loop.cycles)
    assert len(counts) == len(cycles) == round(run.duration / run.dt)
    assert np.all(cycles[:, 0] > counts) and np.all(cycles[:, 1] >= cycles[:, 0])
    assert cycles[:, 1].max() < 0.1 * CYCLES_PER_PERIOD


def test_the_loop_comparison_sees_a_wrong_loop(firmware, runs, loop_runner):
    """The wrong input: the loop on the target with a 1 mm larger wheel radius (its odometry and duty
    map) gives duties beyond the tolerance."""
    from twip.params import load_params
    from twip.params.sensors import load_sensors
    from twip.simulation.loop.loop_run import LoopSettings
    from twip.simulation.mcu.pil import PilLoop, Target
    logs, _, run = runs
    floor = np.abs(logs["sil"].torques - logs["f64"].torques).max()
    sensors, params = load_sensors(), load_params()
    settings = LoopSettings.of_run(run, "kalman", sensors, params)
    wider = dataclasses.replace(params, values=params.values | {"r": 0.041})
    wrong = LoopSettings.of_run(run, "kalman", sensors, wider)
    host = loop_runner.per_step(run, "kalman", sensors, params, 3, settings)
    pil = loop_runner.per_step(run, "kalman", sensors, params, 3, settings,
                               loop=PilLoop(Target(firmware / "twip-pil.elf"), wrong))
    assert np.abs(pil.duty - host.duty).max() > NOISE_FLOOR_MULTIPLE * floor / run.motor[0] + ABSOLUTE_FLOOR
