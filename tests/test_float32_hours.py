"""Float32 that holds for hours: the float32 controller in the whole run (plant in double) on the circle,
its error in the last minute against minutes 1-2.

A run started "as if after hours" begins where the circle is after `HOURS`: the heading 2 pi n further
(n whole turns of omega_r T), the travelled distance x_v = v_r T, the reference's heading as far on.
Laws whose controller state held two growing positions (delta_d, x_vd) in float32 lost the increments
of 5e-4 per period to rounding there (measured before the fix: 160 mm RMS in minute 1-2 at 2.3 h for
2S-B, 166 mm for L-B; and within an hour from the start 2S-B fell and S-D reached 52 mm); with the errors
integrated directly the run is the same wherever it starts. The hour itself is in the slow tier.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twip.params.names import BASELINES, TABLE_5, Reference, State
from twip.simulation import scenario_run
from twip.simulation.loop.whole_run import WholeRunBackend, reference_table

pytestmark = pytest.mark.cc

#: Where a run "as if after hours" starts [h]: 2.3 h, where the issue measured 123 mm.
HOURS = 2.3
#: The target of the issue: the last minute within twice minutes 1-2, plus this [m].
ALLOWANCE = 1e-3


class _Shifted:
    """A reference whose heading is `turns` whole turns further (the circle after hours)."""

    def __init__(self, reference, turns: int):
        self.reference, self.turns = reference, turns

    def __call__(self, t):
        r = np.array(self.reference(t), dtype=float)
        r[Reference.delta_r] += 2 * np.pi * self.turns
        return r

    def table(self, times):
        table = reference_table(self.reference, times)
        table[:, Reference.delta_r] += 2 * np.pi * self.turns
        return table


def circle_after(combination: str, duration: float, hours: float):
    """The circle run of `combination`, started as if after `hours`."""
    run = scenario_run("circle", combination, duration=duration)
    r0 = run.reference(0.0)
    elapsed = hours * 3600.0
    turns = int(round(r0[Reference.omega_r] * elapsed / (2 * np.pi)))
    x0 = np.array(run.initial_state, dtype=float)
    x0[State.delta] += 2 * np.pi * turns
    x0[State.x_v] += r0[Reference.v_r] * elapsed
    return dataclasses.replace(run, initial_state=x0, reference=_Shifted(run.reference, turns))


def rms_error(log, start: float, stop: float) -> float:
    """RMS of the distance to the reference point over [start, stop) [m]."""
    window = (log.time >= start) & (log.time < stop)
    e = np.hypot(*(log.reference[window, :2] - log.state[window, :2]).T)
    return float(np.sqrt(np.mean(e**2)))


@pytest.fixture(scope="module")
def float32_runs(host_build):
    return WholeRunBackend("derived", host_build, single=True)


@pytest.mark.parametrize("combination", [*TABLE_5, *BASELINES])
def test_float32_error_does_not_grow_after_hours(float32_runs, combination):
    duration = 125.0
    fresh = float32_runs.whole_run(circle_after(combination, duration, 0.0))
    late = float32_runs.whole_run(circle_after(combination, duration, HOURS))
    assert not fresh.failed and not late.failed
    baseline = rms_error(fresh, 60.0, 120.0)
    for log in (fresh, late):
        assert rms_error(log, duration - 60.0, duration) <= 2 * baseline + ALLOWANCE
        assert rms_error(log, 60.0, 120.0) <= 2 * baseline + ALLOWANCE


@pytest.mark.slow
@pytest.mark.parametrize("combination", [*TABLE_5, *BASELINES])
def test_float32_hour_on_the_circle(float32_runs, combination):
    """The issue's measurement: an hour of circling, the last minute against minutes 1-2."""
    log = float32_runs.whole_run(circle_after(combination, 3600.0, 0.0))
    assert not log.failed
    assert rms_error(log, 3540.0, 3600.0) <= 2 * rms_error(log, 60.0, 120.0) + ALLOWANCE
