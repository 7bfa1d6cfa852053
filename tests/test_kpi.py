"""KPI functions on synthetic signals whose overshoot, settling time and CFI are known."""

from __future__ import annotations

import numpy as np
import pytest

from twip.simulation.kpi import cfi_pct, overshoot_pct, settling_time

#: Sample period of the synthetic signals; settling times are exact to one sample.
DT = 1e-3


def _ramp_signal():
    """1 -> -0.2 linearly over [0, 1], -0.2 -> 0 over [1, 2], then 0 until 10 s."""
    time = np.arange(0.0, 10.0 + DT / 2, DT)
    e = np.interp(time, [0.0, 1.0, 2.0, 10.0], [1.0, -0.2, 0.0, 0.0])
    return time, e


def test_overshoot_of_a_known_undershoot():
    time, e = _ramp_signal()
    assert overshoot_pct(time, e) == pytest.approx(20.0, abs=1e-9)
    assert overshoot_pct(time, -e) == pytest.approx(20.0, abs=1e-9)  # sign-symmetric
    assert overshoot_pct(time, np.interp(time, [0, 2, 10], [1, 0, 0])) == 0.0  # never crosses


def test_settling_time_is_the_last_exit_from_the_2_percent_band():
    time, e = _ramp_signal()
    # |e| = 0.2 (2 - t) on [1, 2] leaves the band |e| <= 0.02 for the last time at t = 1.9
    assert settling_time(time, e) == pytest.approx(1.9, abs=2 * DT)


def test_settling_is_relative_to_the_final_value():
    time, e = _ramp_signal()
    assert settling_time(time, e + 0.3) == pytest.approx(1.9, abs=2 * DT)
    assert overshoot_pct(time, e + 0.3) == pytest.approx(20.0, abs=1e-9)


def test_a_persistent_oscillation_has_not_settled():
    time = np.arange(0.0, 10.0, DT)
    assert settling_time(time, np.cos(2 * np.pi * time)) is None


def test_cfi_of_known_distance_profiles():
    time = np.arange(0.0, 10.0 + DT / 2, DT)
    # a distance falling linearly from its maximum to its minimum: mean of d* = 1/2
    assert cfi_pct(time, 1.0 - time / 10.0, np.zeros_like(time)) == pytest.approx(50.0, abs=0.6)
    # at its maximum only at t = 0, then at its minimum: d* = 0 at all but one of 201 samples
    step = np.where(time == 0.0, 1.0, 0.0)
    assert cfi_pct(time, step, step) == pytest.approx(100.0 * (1 - 1 / 201), abs=1e-9)
    # exact tracking throughout is 100 % by convention (no spread to normalise)
    assert cfi_pct(time, np.zeros_like(time), np.zeros_like(time)) == 100.0
