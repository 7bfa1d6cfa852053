"""The whole run's memory follows its log, not its duration x control rate: the reference goes to C
a chunk of periods at a time, the loop's state kept in C between chunks, with the same log bit for bit
as one chunk and as the per-step simulator. Sizes are counted (reference rows asked for), never timed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twip.params.names import Gain
from twip.simulation import CBackend, scenario_run, simulate
from twip.simulation.loop import whole_run
from twip.simulation.loop.whole_run import WholeRunBackend, first_period_at

GROUPS = ("time", "state", "reference", "torques", "diagnostics", "controller_state")


@pytest.fixture(scope="module")
def backends(host_build):
    return {single: (CBackend("derived", host_build, single=single),
                     WholeRunBackend("derived", host_build, single=single)) for single in (False, True)}


class CountingReference:
    """A trajectory's reference that counts the rows each ``table`` call asks for."""

    def __init__(self, reference, scalar: bool = False):
        self.reference, self.calls = reference, []
        if not scalar:
            self.table = self._table

    def __call__(self, t):
        return self.reference(t)

    def _table(self, times):
        self.calls.append(len(times))
        return np.array([self.reference(t) for t in times])


def _same(a, b):
    for group in GROUPS:
        np.testing.assert_array_equal(getattr(a, group), getattr(b, group), err_msg=group)
    assert (a.failure, a.failed_at, a.saturation) == (b.failure, b.failed_at, b.saturation)
    np.testing.assert_array_equal(a.final_state, b.final_state)


#: Runs whose chunk boundaries fall on a log row, between log rows, on the mass step and inside a failure.
CASES = {
    "nominal": {},
    "mass step on a chunk boundary": {"mass_step": (0.21, 5.0)},
    "log rows across chunks": {"log_period": 0.003, "substeps": 2},
    "fails mid-chunk": {"torque_limit": 0.05},
}


@pytest.mark.parametrize("single", [False, True], ids=["double", "float32"])
@pytest.mark.parametrize("case", list(CASES))
def test_chunks_give_the_log_of_one_chunk_and_of_the_per_step_loop(backends, monkeypatch, single, case):
    per_step, whole = backends[single]
    changes = dict(CASES[case])
    run = scenario_run("circle", "2S-B", duration=0.6)
    if "torque_limit" in changes:
        gains = run.gains.copy()
        gains[Gain.torque_limit] = changes.pop("torque_limit")
        changes["gains"] = gains
    run = dataclasses.replace(run, reference=CountingReference(run.reference, scalar=True), **changes)
    monkeypatch.setattr(whole_run, "CHUNK_PERIODS", 10 ** 9)
    one = whole.whole_run(run)
    monkeypatch.setattr(whole_run, "CHUNK_PERIODS", 70)   # 0.21 s: the mass step's period starts a chunk
    chunked = whole.whole_run(run)
    _same(chunked, one)
    _same(chunked, simulate(run, per_step))
    assert case != "fails mid-chunk" or (chunked.failed and chunked.failed_at * 1000 % 70 != 0)


def test_the_reference_held_at_once_is_one_chunk_whatever_the_duration(backends, monkeypatch):
    """A run of 25 chunks asks for the reference 25 times, a chunk each; its log has one row per log
    period. (One call for the whole run held duration x rate rows: 3600 s at 20 kHz, 7.4 GB.)"""
    _, whole = backends[False]
    monkeypatch.setattr(whole_run, "CHUNK_PERIODS", 64)
    run = scenario_run("circle", "2S-B", duration=1.6)
    reference = CountingReference(run.reference)
    log = whole.whole_run(dataclasses.replace(run, reference=reference, log_period=0.1))
    assert not log.failed and len(log.time) == 16
    assert max(reference.calls) == 64 and sum(reference.calls) == 1600 and len(reference.calls) == 25


@pytest.mark.parametrize("dt", [1e-3, 1e-4, 1 / 3000, 0.1])
def test_the_mass_step_starts_at_the_per_step_loop_s_period(dt):
    """The first n with n dt >= time, as the per-step loop's ``t >= time``, found without an array of
    every instant."""
    n_steps = 5000
    instants = np.arange(n_steps) * dt
    for time in [0.0, -1.0, dt, 3 * dt, 0.3, 0.7, 1.1, 10 * dt + 1e-18, (n_steps - 1) * dt, n_steps * dt, 1e9,
                 float("nan"), float("inf")]:
        after = np.flatnonzero(instants >= time)
        assert first_period_at(time, dt, n_steps) == (int(after[0]) if after.size else -1), time
