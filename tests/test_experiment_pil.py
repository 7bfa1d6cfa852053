"""Section 6 with the controller and the estimators on the emulated MCU: the same noisy run as on the
host, within the float32 noise floor measured beside it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.firmware_build import build_firmware
from twip.experiment import load_experiment
from twip.experiment.experiment_runs import Job, run_job
from twip.simulation import CBackend
from twip.simulation.mcu.pil import PilBackend

pytestmark = [pytest.mark.slow, pytest.mark.cc, pytest.mark.xdist_group("firmware")]

#: Simulated time [s]: three UWB fixes and 300 controller and estimator steps.
DURATION = 0.3
#: As tests/test_pil.py: the MCU's float32 run and the host's float32 run each differ from the host's
#: double run by about the float32 floor |SIL32 - SIL64|, so from each other by at most twice it.
NOISE_FLOOR_MULTIPLE, ABSOLUTE_FLOOR = 2.0, 1e-6


@pytest.fixture(scope="module")
def runs(tmp_path_factory, host_build):
    settings = load_experiment()
    settings = dataclasses.replace(settings, trajectory=dataclasses.replace(settings.trajectory, duration=DURATION))
    job = Job("pil", "kalman", seed=11)
    double, single = CBackend(settings.model, host_build), CBackend(settings.model, host_build, single=True)
    mcu = PilBackend(settings.model, build_firmware(tmp_path_factory) / "twip-pil.elf", plant=double)
    return {name: run_job(settings, backend, job).log for name, backend in
            (("f64", double), ("f32", single), ("mcu", mcu))}


def test_the_mcu_runs_the_host_run_within_the_float32_floor(runs):
    for group in ("state", "torques", "estimate"):
        mcu, f32, f64 = (getattr(runs[name], group) for name in ("mcu", "f32", "f64"))
        assert mcu.shape == f32.shape == f64.shape
        floor = np.abs(f32 - f64).max(axis=0)
        assert floor.max() > 0                                   # float32 is felt: the floor is real
        assert np.all(np.abs(mcu - f32).max(axis=0) <= NOISE_FLOOR_MULTIPLE * floor + ABSOLUTE_FLOOR), group
    assert not runs["mcu"].failed


def test_a_changed_noise_seed_is_beyond_the_floor(runs, host_build):
    """The wrong input: another seed's sensor noise moves the estimate far more than float32 does."""
    settings = load_experiment()
    settings = dataclasses.replace(settings, trajectory=dataclasses.replace(settings.trajectory, duration=DURATION))
    other = run_job(settings, CBackend(settings.model, host_build, single=True), Job("pil", "kalman", seed=12)).log
    floor = np.abs(runs["f32"].estimate - runs["f64"].estimate).max(axis=0)
    assert np.any(np.abs(other.estimate - runs["f32"].estimate).max(axis=0) > NOISE_FLOOR_MULTIPLE * floor + 1e-6)
