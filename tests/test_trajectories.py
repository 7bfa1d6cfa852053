"""References: the rounded hexagon's geometry and timing, and the smooth curves' analytic accelerations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twip.derivation.control_symbols import REFERENCE_NAMES
from twip.params.scenarios import load_scenarios
from twip.simulation.scenarios.trajectories import hexagon_lap_length, hexagon_reference, reference, smooth_reference

#: Positions and headings are closed-form (a few trig calls and products); 1e-12 is their rounding
#: at the 4 m scale with margin.
EXACT = 1e-12
#: Central differences with step H: truncation H^2 / 6 |f'''| is below 1e-9 for these curves (their
#: rates vary on a time scale of a second or more) and rounding eps / H about 1e-12, so 1e-6
#: (relative, with 1e-8 absolute for values near 0) holds with margin.
H = 1e-4
DIFFERENCE_RTOL, DIFFERENCE_ATOL = 1e-6, 1e-8

CIRCUMRADIUS, SPEED, CORNER = 4.0, 0.5, 0.5
TANGENT = CORNER / math.sqrt(3.0)                      # vertex to an arc's tangent points, rho tan(pi/6)
EDGE_TIME = (CIRCUMRADIUS - 2 * TANGENT) / SPEED       # straight part of an edge
ARC_TIME = CORNER * (math.pi / 3) / SPEED
LAP = 6 * (EDGE_TIME + ARC_TIME)


def _rounded():
    return hexagon_reference(CIRCUMRADIUS, SPEED, CORNER)


def test_every_reference_has_the_seven_slots_of_the_controller_input():
    assert REFERENCE_NAMES == ("x_r", "y_r", "delta_r", "v_r", "omega_r", "v_r_dot", "omega_r_dot")
    for trajectory in load_scenarios().trajectories.values():
        values = reference(trajectory)(1.234)
        assert values.shape == (len(REFERENCE_NAMES),) and np.all(np.isfinite(values))


def test_the_lap_takes_the_computed_time_and_closes():
    assert hexagon_lap_length(CIRCUMRADIUS, CORNER) / SPEED == pytest.approx(LAP, rel=EXACT)
    assert load_scenarios().trajectories["hexagon"].duration == pytest.approx(LAP, rel=EXACT)
    ref = _rounded()
    assert ref(LAP) == pytest.approx(ref(0.0), abs=EXACT)
    start, end = ref(0.0), ref(LAP - 1e-9)
    assert end[:2] == pytest.approx(start[:2], abs=1e-9)                        # moved 0.5 nm in 1 ns
    assert math.remainder(end[2] - start[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-8)   # 1 rad/s x 1 ns


def test_the_rounded_hexagon_is_continuous_in_position_and_heading():
    """Over a lap at 1 ms: each step moves v_r dt and turns at most v_r / rho dt (the heading steps
    back by 2 pi only at the lap's end, outside the samples)."""
    ref, dt = _rounded(), 1e-3
    samples = np.array([ref(time) for time in np.arange(0.0, LAP, dt)])
    steps = np.hypot(np.diff(samples[:, 0]), np.diff(samples[:, 1]))
    assert steps.max() <= SPEED * dt * (1 + 1e-9) and steps.min() >= SPEED * dt * (1 - 1e-3)  # chords of arcs
    turns = np.diff(samples[:, 2])
    assert turns.min() >= -EXACT and turns.max() <= SPEED / CORNER * dt * (1 + 1e-9)
    assert samples[-1, 2] - samples[0, 2] == pytest.approx(2 * math.pi, abs=SPEED / CORNER * dt)


def test_arcs_and_edges():
    """Edge midpoints lie on the hexagon's edges (at the inradius from the centre) with omega_r = 0;
    arc points lie at rho from their centre, which is 2 rho / sqrt(3) inside the vertex, with
    omega_r = v_r / rho; v_r_dot = omega_r_dot = 0 throughout."""
    ref, inradius = _rounded(), CIRCUMRADIUS * math.sqrt(3.0) / 2
    for corner in range(6):
        begin = corner * (EDGE_TIME + ARC_TIME)
        x, y, delta, v, omega, v_dot, omega_dot = ref(begin + EDGE_TIME / 2)
        normal = (math.pi / 3) * corner + math.pi / 6                            # the edge's outward normal
        assert x * math.cos(normal) + y * math.sin(normal) == pytest.approx(inradius, abs=EXACT)
        assert (v, omega, v_dot, omega_dot) == (SPEED, 0.0, 0.0, 0.0)
        assert delta == pytest.approx(2 * math.pi / 3 + corner * math.pi / 3, abs=EXACT)
        vertex = (math.pi / 3) * (corner + 1)
        centre = (CIRCUMRADIUS - 2 * CORNER / math.sqrt(3.0)) * np.array([math.cos(vertex), math.sin(vertex)])
        for fraction in (0.0, 0.3, 0.7, 1.0):
            x, y, delta, v, omega, v_dot, omega_dot = ref(begin + EDGE_TIME + fraction * ARC_TIME * (1 - 1e-12))
            assert math.hypot(x - centre[0], y - centre[1]) == pytest.approx(CORNER, abs=EXACT)
            if fraction > 0:
                assert (v, omega, v_dot, omega_dot) == (SPEED, pytest.approx(SPEED / CORNER, rel=EXACT), 0.0, 0.0)


def test_heading_and_turn_rate_are_the_path_s_own():
    """Central differences of the position give v_r (cos delta_r, sin delta_r), of the heading omega_r
    (sampled away from the arc ends, where omega_r steps); tolerance of the differences (module top),
    with 1e-5 for the heading's difference (its rounding eps delta / H is ~1e-11, far below)."""
    ref = _rounded()
    for time in np.linspace(0.37, LAP - 0.37, 61):
        along = time % (EDGE_TIME + ARC_TIME)
        if min(abs(along - EDGE_TIME), along, EDGE_TIME + ARC_TIME - along) < 2 * H:
            continue
        before, now, after = ref(time - H), ref(time), ref(time + H)
        velocity = (after[:2] - before[:2]) / (2 * H)
        assert velocity == pytest.approx(now[3] * np.array([math.cos(now[2]), math.sin(now[2])]),
                                         rel=DIFFERENCE_RTOL, abs=DIFFERENCE_ATOL)
        assert (after[2] - before[2]) / (2 * H) == pytest.approx(now[4], rel=1e-5, abs=DIFFERENCE_ATOL)


def test_corner_radius_zero_is_the_raw_hexagon():
    raw = hexagon_reference(CIRCUMRADIUS, SPEED)
    vertices = [(CIRCUMRADIUS * math.cos(k * math.pi / 3), CIRCUMRADIUS * math.sin(k * math.pi / 3)) for k in range(7)]
    edge_time = CIRCUMRADIUS / SPEED
    for time in np.linspace(0.0, 47.9, 37):
        edge = int(time // edge_time)
        fraction = time / edge_time - edge
        (x0, y0), (x1, y1) = vertices[edge], vertices[edge + 1]
        expected = [x0 + fraction * (x1 - x0), y0 + fraction * (y1 - y0), 2 * math.pi / 3 + edge * math.pi / 3,
                    SPEED, 0.0, 0.0, 0.0]
        assert raw(time) == pytest.approx(expected, abs=1e-12)
    assert hexagon_lap_length(CIRCUMRADIUS) / SPEED == 48.0


@pytest.mark.parametrize("corner", [-0.1, CIRCUMRADIUS * math.sqrt(3.0) / 2, 5.0, math.nan])
def test_a_corner_radius_that_does_not_fit_is_refused(corner):
    with pytest.raises(ValueError, match="corner_radius .*: expected 0 <= corner_radius < circumradius sqrt"):
        hexagon_reference(CIRCUMRADIUS, SPEED, corner)


def test_a_corner_radius_just_below_the_inradius_drives_the_inscribed_circle():
    corner = math.nextafter(CIRCUMRADIUS * math.sqrt(3.0) / 2, 0.0)
    ref = hexagon_reference(CIRCUMRADIUS, SPEED, corner)
    for time in np.linspace(0.1, 2 * math.pi * corner / SPEED, 13):   # edges of ~1e-15 s at 0, T/6, ...
        x, y, _, _, omega, _, _ = ref(time)
        assert math.hypot(x, y) == pytest.approx(corner, rel=1e-9) and omega == pytest.approx(SPEED / corner)


@pytest.mark.parametrize("kind, shape", [("circle", {"radius": 1.0, "v_r": 0.5}),
                                         ("trifolium", {"rho": 5.0, "w": 0.05})])
def test_smooth_accelerations_are_the_rates_of_v_r_and_omega_r(kind, shape):
    ref = smooth_reference(kind, shape)
    for time in np.linspace(0.3, 60.0, 23):
        before, now, after = ref(time - H), ref(time), ref(time + H)
        assert now[5] == pytest.approx((after[3] - before[3]) / (2 * H), rel=DIFFERENCE_RTOL, abs=DIFFERENCE_ATOL)
        assert now[6] == pytest.approx((after[4] - before[4]) / (2 * H), rel=DIFFERENCE_RTOL, abs=DIFFERENCE_ATOL)


def test_the_circle_is_driven_at_constant_rates():
    ref = smooth_reference("circle", {"radius": 1.0, "v_r": 0.5})
    for time in (0.0, 1.7, 12.5):
        assert ref(time)[3:] == pytest.approx([0.5, 0.5, 0.0, 0.0], abs=EXACT)


def test_the_trifolium_s_accelerations_are_not_zero():
    """So that the comparison above is not between two zeros: the trifolium's speed and turn rate vary."""
    ref = smooth_reference("trifolium", {"rho": 5.0, "w": 0.05})
    rates = np.array([ref(time)[5:] for time in np.linspace(0.3, 60.0, 23)])
    assert np.abs(rates).max(axis=0).min() > 1e-2
