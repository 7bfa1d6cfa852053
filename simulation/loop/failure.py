"""What counts as a failed run: the body's fall, a speed runaway, saturation held too long, a non-finite state.

The fall angle comes from the body's geometry ([failure] of ``params/scenarios.toml``): the bumper tip,
at height ``bumper_height`` above the floor and ``bumper_offset`` ahead of the axle when upright, turns
with the tilt about the axle (at height r) and touches the floor at `fall_angle`. The vehicle is taken
to have the same bumper behind, so the fall is |theta| beyond that angle.

`failure_reason` is the per-period check: it is called once per control period from Python, so it
takes plain floats and does no array work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def fall_angle(bumper_height: float, bumper_offset: float, wheel_radius: float) -> float:
    """The smallest tilt at which the bumper tip touches the floor [rad].

    With the axle at height r, the tip is at (b, h - r) from the axle upright (b = `bumper_offset`
    forward, h = `bumper_height`). Tilting forward by theta (the centre of mass moving forward, as in
    ``derivation/twip_mechanics.py``) turns it to (b cos theta + (h - r) sin theta,
    -b sin theta + (h - r) cos theta), so its height above the floor is
    r - b sin theta + (h - r) cos theta. With rho = hypot(b, h - r) and phi = atan2(h - r, b) that is
    r - rho sin(theta - phi), which first reaches 0 at

        theta_fall = phi + asin(r / rho).

    Parameters
    ----------
    bumper_height : float
        h [m], >= 0.
    bumper_offset : float
        b [m], > 0.
    wheel_radius : float
        r [m], > 0.

    Returns
    -------
    float
        theta_fall in [0, pi) [rad]; 0 when the tip is on the floor upright (h = 0).

    Raises
    ------
    ValueError
        For a negative height, an offset or radius that is not positive, or a tip within r of the axle
        (rho <= r), which never reaches the floor.
    """
    if not (bumper_height >= 0 and bumper_offset > 0 and wheel_radius > 0):
        raise ValueError(f"fall_angle: expected bumper_height >= 0, bumper_offset > 0, wheel_radius > 0, got "
                         f"{bumper_height!r}, {bumper_offset!r}, {wheel_radius!r}")
    up = bumper_height - wheel_radius
    rho = math.hypot(bumper_offset, up)
    if rho <= wheel_radius:
        raise ValueError(f"fall_angle: the bumper tip is {rho:g} m from the axle, within the wheel radius "
                         f"{wheel_radius:g} m, and never touches the floor")
    return math.atan2(up, bumper_offset) + math.asin(wheel_radius / rho)


@dataclass(frozen=True)
class FailureCriteria:
    """The limits beyond which a run has failed.

    Attributes
    ----------
    fall_angle : float
        |theta| beyond it is a fall [rad].
    speed_limit : float
        |v| beyond it is a speed runaway [m/s].
    saturation_time : float
        A wheel torque held at its limit for longer than this fails the run [s].
    """

    fall_angle: float
    speed_limit: float
    saturation_time: float

    @classmethod
    def from_scenarios(cls, scenarios, wheel_radius: float) -> FailureCriteria:
        """The criteria of a scenario file's [failure] section for a vehicle of wheel radius r.

        Parameters
        ----------
        scenarios : twip.params.scenarios.Scenarios
            Its `failure` settings are used.
        wheel_radius : float
            r [m] (``params/twip.toml``).

        Returns
        -------
        FailureCriteria

        Raises
        ------
        ValueError
            When the bumper never touches the floor (see `fall_angle`).
        """
        failure = scenarios.failure
        return cls(fall_angle(failure.bumper_height, failure.bumper_offset, wheel_radius),
                   failure.speed_limit, failure.saturation_time)



#: Failure criteria of a run that names none: only a non-finite state or |theta| > pi/2 (the study's
#: former criterion, too).
NO_LIMITS = FailureCriteria(math.pi / 2, math.inf, math.inf)

def failure_reason(criteria: FailureCriteria, theta: float, v: float, finite: bool,
                   saturated_for: float) -> str | None:
    """Why the run has failed at this period, or None while it has not.

    Checked in this order: a non-finite state, the fall, the speed runaway, the saturation held.

    Parameters
    ----------
    criteria : FailureCriteria
    theta : float
        Tilt [rad].
    v : float
        Forward speed [m/s].
    finite : bool
        Whether every state value is finite.
    saturated_for : float
        How long a wheel torque has been held at its limit without a break [s] (0 when not at it).

    Returns
    -------
    str or None
        ``"non-finite state"``, ``"fall: |theta| > X deg"``, ``"speed runaway: |v| > X m/s"`` or
        ``"saturation held > X s"``.
    """
    if not finite:
        return failure_text(criteria, "non-finite")
    if abs(theta) > criteria.fall_angle:
        return failure_text(criteria, "fall")
    if abs(v) > criteria.speed_limit:
        return failure_text(criteria, "speed")
    if saturated_for > criteria.saturation_time:
        return failure_text(criteria, "saturation")
    return None


#: The kinds of failure, in the order `failure_reason` checks them.
FAILURE_KINDS = ("non-finite", "fall", "speed", "saturation")


def failure_text(criteria: FailureCriteria, kind: str) -> str:
    """The reason `failure_reason` gives for a failure of `kind` (one of `FAILURE_KINDS`)."""
    return {"non-finite": "non-finite state",
            "fall": f"fall: |theta| > {math.degrees(criteria.fall_angle):.1f} deg",
            "speed": f"speed runaway: |v| > {criteria.speed_limit:g} m/s",
            "saturation": f"saturation held > {criteria.saturation_time:g} s"}[kind]
