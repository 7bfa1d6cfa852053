"""What counts as a failed run: the bumper's fall angle, and each reason of the per-period check."""

from __future__ import annotations

import dataclasses
import math

import pytest

from twip.params import load_params
from twip.params.scenarios import load_scenarios
from twip.simulation.loop.failure import FailureCriteria, failure_reason, fall_angle

#: The fall angle is closed-form (atan2 + asin); 1e-12 rad leaves room for their rounding only.
ANGLE_TOL = 1e-12

R = 0.04   # wheel radius of params/twip.toml [m]


def _bumper_height_above_floor(theta, height, offset, radius):
    """The tip's height above the floor after tilting by theta, from the rotation written out again."""
    up = height - radius
    return radius + (-offset * math.sin(theta) + up * math.cos(theta))


def test_bumper_at_axle_height_touches_at_sin_angle_r_over_offset():
    assert fall_angle(R, 0.10, R) == pytest.approx(math.asin(R / 0.10), abs=ANGLE_TOL)


def test_bumper_on_the_floor_has_fallen_already():
    assert fall_angle(0.0, 0.10, R) == pytest.approx(0.0, abs=ANGLE_TOL)


@pytest.mark.parametrize("height, offset", [(0.02, 0.10), (0.04, 0.10), (0.10, 0.05), (0.30, 0.08), (0.01, 0.2)])
def test_the_tip_is_on_the_floor_at_the_fall_angle_and_above_it_before(height, offset):
    angle = fall_angle(height, offset, R)
    assert _bumper_height_above_floor(angle, height, offset, R) == pytest.approx(0.0, abs=ANGLE_TOL)
    for fraction in (0.0, 0.25, 0.5, 0.9, 0.999):
        assert _bumper_height_above_floor(fraction * angle, height, offset, R) > 0


def test_the_shipped_bumper_falls_at_41_8_degrees():
    scenarios = load_scenarios()
    criteria = FailureCriteria.from_scenarios(scenarios, load_params().values["r"])
    # atan2(0, 0.06) + asin(0.04 / 0.06), the value the file's comment states
    assert math.degrees(criteria.fall_angle) == pytest.approx(41.81, abs=0.005)
    assert (criteria.speed_limit, criteria.saturation_time) == (3.0, 1.0)


@pytest.mark.parametrize("height, offset, radius, expected", [
    (0.04, 0.03, 0.04, "the bumper tip is 0.03 m from the axle, within the wheel radius"),
    (0.02, 0.01, 0.04, "never touches the floor"),
    (-0.01, 0.10, 0.04, "expected bumper_height >= 0, bumper_offset > 0, wheel_radius > 0"),
    (0.02, 0.0, 0.04, "expected bumper_height >= 0"),
    (0.02, 0.10, 0.0, "expected bumper_height >= 0"),
    (math.nan, 0.10, 0.04, "expected bumper_height >= 0"),
])
def test_an_impossible_bumper_is_refused(height, offset, radius, expected):
    with pytest.raises(ValueError, match=expected):
        fall_angle(height, offset, radius)


CRITERIA = FailureCriteria(fall_angle=math.radians(20.0), speed_limit=3.0, saturation_time=1.0)


@pytest.mark.parametrize("theta, v, finite, saturated_for, expected", [
    (0.1, 0.5, True, 0.0, None),
    (-0.34, -2.9, True, 1.0, None),                  # all within: the limits themselves do not fail
    (0.1, 0.5, False, 0.0, "non-finite state"),
    (0.35, 0.5, True, 0.0, "fall: |theta| > 20.0 deg"),
    (-0.35, 0.5, True, 0.0, "fall: |theta| > 20.0 deg"),
    (0.1, 3.01, True, 0.0, "speed runaway: |v| > 3 m/s"),
    (0.1, -3.01, True, 0.0, "speed runaway: |v| > 3 m/s"),
    (0.1, 0.5, True, 1.001, "saturation held > 1 s"),
    (2.0, 5.0, False, 9.0, "non-finite state"),      # the first reason in the documented order
    (2.0, 5.0, True, 9.0, "fall: |theta| > 20.0 deg"),
    (0.0, 5.0, True, 9.0, "speed runaway: |v| > 3 m/s"),
])
def test_each_reason(theta, v, finite, saturated_for, expected):
    assert failure_reason(CRITERIA, theta, v, finite, saturated_for) == expected


def test_a_scenario_file_whose_bumper_never_touches_is_refused():
    scenarios = load_scenarios()
    inside = dataclasses.replace(scenarios, failure=dataclasses.replace(scenarios.failure, bumper_height=0.04,
                                                                         bumper_offset=0.03))
    with pytest.raises(ValueError, match="within the wheel radius 0.04 m, and never touches the floor"):
        FailureCriteria.from_scenarios(inside, R)
