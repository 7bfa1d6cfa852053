"""KPI functions on synthetic signals whose overshoot, excursion, settling times, peak, RMS and CFI are known."""

from __future__ import annotations

import numpy as np
import pytest

from twip.simulation.evaluation.kpi import (
    SETTLING_HOLD,
    body_position_errors,
    cfi_pct,
    initial_settling_time,
    overshoot_pct,
    peak_abs,
    peak_excursion_pct,
    rms,
    settling_time,
    world_position_errors,
)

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


#: Piecewise-linear signals sampled at their breakpoints' multiples of DT: their extremes are
#: samples, so peak values are exact to rounding (1e-9 % on percentages of O(100)).
PCT_ATOL = 1e-9


def _first_swing_away():
    """1 -> 1.5 over [0, 1] (away from the final 0, on the side of e(0)), 1.5 -> 0 over [1, 3], then 0."""
    time = np.arange(0.0, 10.0 + DT / 2, DT)
    return time, np.interp(time, [0.0, 1.0, 3.0, 10.0], [1.0, 1.5, 0.0, 0.0])


def test_the_peak_excursion_sees_the_first_swing_the_overshoot_ignores():
    time, e = _first_swing_away()
    assert overshoot_pct(time, e) == 0.0                                 # never crosses the final value
    assert peak_excursion_pct(time, e) == pytest.approx(50.0, abs=PCT_ATOL)
    assert peak_excursion_pct(time, -e) == pytest.approx(50.0, abs=PCT_ATOL)       # sign-symmetric
    assert peak_excursion_pct(time, e + 0.3) == pytest.approx(50.0, abs=PCT_ATOL)  # relative to e_f
    # the undershoot signal starts at its largest deviation: no excursion beyond it, a 20 % overshoot
    time, e = _ramp_signal()
    assert peak_excursion_pct(time, e) == 0.0 and overshoot_pct(time, e) == pytest.approx(20.0, abs=PCT_ATOL)


def test_no_initial_deviation_gives_nan_percentages():
    time = np.arange(0.0, 10.0, DT)
    e = np.where(time < 5.0, np.sin(time), 0.0)   # e(0) = 0 = e_f: no base for a percentage
    assert np.isnan(peak_excursion_pct(time, e)) and np.isnan(overshoot_pct(time, e))


def test_initial_settling_ignores_a_later_disturbance():
    """The ramp enters the 2 % band at 1.9 s for good; a kick at 5-5.5 s moves the whole-run settling
    time to its end, not the initial one."""
    time, e = _ramp_signal()
    kicked = e + np.interp(time, [0.0, 5.0, 5.25, 5.5, 10.0], [0.0, 0.0, 0.5, 0.0, 0.0])
    assert initial_settling_time(time, e) == pytest.approx(1.9, abs=2 * DT)
    assert initial_settling_time(time, kicked) == pytest.approx(1.9, abs=2 * DT)
    # |kick| = 2 (t - 5) > 0.02 from 5.01 s, back within it after 5.49 s
    assert settling_time(time, kicked) == pytest.approx(5.49, abs=2 * DT)


def test_a_stay_shorter_than_the_hold_does_not_count():
    """In the band from 1.9 s to a bump at 2.5-3.0 s (0.6 s < the 1 s hold), then for good from 3.0 s."""
    time, e = _ramp_signal()
    bumped = e + np.interp(time, [0.0, 2.5, 2.5 + DT, 3.0 - DT, 3.0, 10.0], [0.0, 0.0, 0.1, 0.1, 0.0, 0.0])
    assert SETTLING_HOLD == 1.0
    assert initial_settling_time(time, bumped) == pytest.approx(3.0, abs=2 * DT)
    assert initial_settling_time(time, bumped, hold=0.5) == pytest.approx(1.9, abs=2 * DT)


def test_a_band_never_held_long_enough_has_not_settled():
    time = np.arange(0.0, 10.0, DT)
    assert initial_settling_time(time, np.cos(2 * np.pi * time)) is None
    time, e = _ramp_signal()
    assert initial_settling_time(time, e, hold=9.0) is None   # inside from 1.9 s: 8.1 s of record


def test_peak_and_rms_of_known_signals():
    """sin over whole periods sampled uniformly: mean of sin^2 is 1/2 to rounding (1e-12)."""
    time = np.arange(0.0, 10.0, DT)
    e = 0.3 * np.sin(2 * np.pi * time)
    assert peak_abs(e) == pytest.approx(0.3, abs=1e-12) and peak_abs(-e) == pytest.approx(0.3, abs=1e-12)
    assert rms(e) == pytest.approx(0.3 / np.sqrt(2), abs=1e-12)
    assert rms(np.full(7, -2.0)) == 2.0 and peak_abs(np.array([0.1, -0.4, 0.2])) == 0.4


def test_world_and_body_position_errors():
    """Heading pi/2 (north) at (1, 2), reference at (1, 3): 1 m north in the world, 1 m ahead in the
    body frame (33); heading 0 at the origin, reference at (0, 1): the body frame's y_e = 1 (to the left)."""
    x_r, y_r = np.array([1.0, 0.0]), np.array([3.0, 1.0])
    x, y, delta = np.array([1.0, 0.0]), np.array([2.0, 0.0]), np.array([np.pi / 2, 0.0])
    e_x, e_y = world_position_errors(x_r, y_r, x, y)
    assert e_x.tolist() == [0.0, 0.0] and e_y.tolist() == [1.0, 1.0]
    x_e, y_e = body_position_errors(x_r, y_r, x, y, delta)
    assert x_e == pytest.approx([1.0, 0.0], abs=1e-15) and y_e == pytest.approx([0.0, 1.0], abs=1e-15)
    # the distance, and so the CFI (41), is the same in both frames
    assert np.hypot(x_e, y_e) == pytest.approx(np.hypot(e_x, e_y), abs=1e-15)
