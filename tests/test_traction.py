"""Contact forces of the rolling constraint: hand-computed cases, an independent Newton-Euler by
finite differences of momenta, and consistency with the generated plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

import twip
from tests.support import SEEDS, random_point
from twip.params import load_params
from twip.params.names import STATE_NAMES
from twip.simulation.evaluation.traction import (
    ContactForces,
    contact_forces,
    required_friction,
    traction_summary,
    wheel_speeds,
)

#: Closed-form forces: products and sums of O(10) values, so 1e-12 N is their rounding with margin.
EXACT = 1e-12
#: Forces from the generated (double) plant's xdot against hand formulas: 1e-10 N on forces of
#: O(10) N is some 1e3 roundings of the plant's few hundred operations.
PLANT_ATOL = 1e-10
#: The finite-difference Newton-Euler: central second differences with step FD_STEP have truncation
#: FD_STEP^2 / 12 |q''''| ~ 1e-7 m/s^2 for these motions (rates ~2 rad/s) and rounding
#: eps |q| / FD_STEP^2 ~ 1e-11; on masses of 2 kg, 1e-5 N holds with margin.
FD_STEP, FD_ATOL = 1e-3, 1e-5

P = load_params()
V = P.values
M = V["m"] + 2 * V["M_W"]   # total mass [kg]
_I = {name: STATE_NAMES.index(name) for name in STATE_NAMES}


def _state(omega=0.0, v=0.0, theta=0.0, theta_dot=0.0):
    x = np.zeros(len(STATE_NAMES))
    x[[_I["omega"], _I["v"], _I["theta"], _I["theta_dot"]]] = omega, v, theta, theta_dot
    return x


def _rates(omega_dot=0.0, v_dot=0.0, theta_ddot=0.0):
    xd = np.zeros(len(STATE_NAMES))
    xd[[_I["omega"], _I["v"], _I["theta_dot"]]] = omega_dot, v_dot, theta_ddot
    return xd


def test_at_rest_each_wheel_carries_half_the_weight_and_needs_no_friction():
    forces = contact_forces(_state(), np.zeros(2), _rates(), P)
    assert forces.normal[0] == pytest.approx([M * V["g"] / 2] * 2, abs=EXACT)
    assert np.all(forces.longitudinal == 0) and np.all(forces.lateral == 0)
    assert required_friction(forces)[0].tolist() == [0.0, 0.0]


def _steady_lean(a):
    """Tilt and total torque of a constant acceleration a at constant tilt, from the body's pitch balance
    about the axle, -tau + m g l sin(theta) = m l a cos(theta), and the wheels' F = tau / r - 2 J_W a / r^2 = M a:
    m l (g sin(theta) - a cos(theta)) = (M r + 2 J_W / r) a."""
    m, g, l, r, J_W = V["m"], V["g"], V["l"], V["r"], V["J_W"]
    need = (M * r + 2 * J_W / r) * a
    theta = math.atan2(a, g) + math.asin(need / (m * l * math.hypot(g, a)))
    return theta, m * l * (g * math.sin(theta) - a * math.cos(theta))


@pytest.mark.parametrize("a", [0.5, 2.0, -1.0])
def test_a_steady_lean_at_constant_acceleration_needs_mu_a_over_g(a):
    """Hand computation: each wheel pushes M a / 2 forward and carries M g / 2, so mu = a / g; and the
    generated plant agrees that this tilt and torque give v_dot = a and theta_ddot = 0."""
    theta, torque = _steady_lean(a)
    state, torques = _state(v=0.7, theta=theta), np.array([torque / 2, torque / 2])
    xdot = twip.load_plant().xdot(state, torques)
    assert xdot[_I["v"]] == pytest.approx(a, abs=1e-12) and xdot[_I["theta_dot"]] == pytest.approx(0, abs=1e-12)
    forces = contact_forces(state, torques, _rates(v_dot=a), P)
    assert forces.longitudinal[0] == pytest.approx([M * a / 2] * 2, abs=EXACT)
    assert forces.normal[0] == pytest.approx([M * V["g"] / 2] * 2, abs=EXACT)
    assert required_friction(forces)[0] == pytest.approx([abs(a) / V["g"]] * 2, rel=1e-12)


def test_a_steady_left_turn_loads_the_outer_right_wheel():
    """Upright, v = 0.5 m/s, omega = 0.5 rad/s. Hand computation of the roll balance: the body's
    centripetal force m v omega at height r + l, the wheels' 2 M_W v omega at height r, and the wheels'
    spin momentum 2 J_W v / r turned at omega, over the track D:
    (2 * 0.14 + 2 * 0.03 * 0.04 + 2 * 3.17e-5 / 0.04) * 0.25 / 0.17 = 0.41763 N from left to right."""
    v, omega = 0.5, 0.5
    transfer = (V["m"] * (V["r"] + V["l"]) + 2 * V["M_W"] * V["r"] + 2 * V["J_W"] / V["r"]) * v * omega / V["D"]
    assert transfer == pytest.approx(0.41763, abs=5e-6)
    forces = contact_forces(_state(omega=omega, v=v), np.zeros(2), _rates(), P)
    half = M * V["g"] / 2
    assert forces.normal[0] == pytest.approx([half - transfer, half + transfer], abs=EXACT)
    centripetal = M * v * omega          # 0.515 N to the left, shared as the normal forces
    assert forces.lateral[0].sum() == pytest.approx(centripetal, abs=EXACT)
    assert forces.lateral[0] / forces.normal[0] == pytest.approx([centripetal / (2 * half)] * 2, rel=1e-12)


def test_a_turn_too_fast_lifts_the_inner_wheel_off():
    """v = 3 m/s, omega = 10 rad/s: the transfer (about 50 N) exceeds half the weight (10.1 N)."""
    forces = contact_forces(_state(omega=10.0, v=3.0), np.zeros(2), _rates(), P)
    assert forces.normal[0, 0] < 0 < forces.normal[0, 1]
    mu = required_friction(forces)[0]
    assert mu[0] == math.inf and math.isfinite(mu[1])
    assert forces.lateral[0, 0] == 0.0   # a wheel off the floor carries no lateral force
    summary = traction_summary([0.0], forces)
    assert summary.lift_off and summary.peak_friction == math.inf and summary.peak_wheel == "left"


# --- an independent Newton-Euler: momenta of the three bodies differentiated numerically ----------

def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


# A motion that tilts, turns and accelerates at once (delta, theta, v as functions of time).
def _delta(t):
    return 0.3 + 0.8 * t + 0.4 * math.sin(1.3 * t)


def _theta(t):
    return 0.1 + 0.3 * math.sin(2.0 * t)


def _speed(t):
    return 0.5 + 0.6 * math.sin(1.7 * t)


def _derivative(f, t, h=FD_STEP):
    return (f(t + h) - f(t - h)) / (2 * h)


def _second(f, t, h=FD_STEP):
    return (f(t + h) - 2 * f(t) + f(t - h)) / h**2


def _numeric_normal_forces(t):
    """N_l, N_r from the total vertical force and the roll moment about the contact line's midpoint O,
    Sum (r_k - O) x m_k a_k + Sum dH_k / dt = Sum M_O of the external forces, all in world axes."""
    g, m, r, l, M_W, J_W, J_theta, J_delta, D = (V[k] for k in ("g", "m", "r", "l", "M_W", "J_W", "J_theta",
                                                              "J_delta", "D"))
    e1 = np.array([math.cos(_delta(t)), math.sin(_delta(t)), 0.0])

    def axle_velocity(s):
        return _speed(s) * np.array([math.cos(_delta(s)), math.sin(_delta(s)), 0.0])

    a_P = _derivative(axle_velocity, t)
    offsets = {   # position of each body's centre relative to the axle centre P, world axes
        "body": lambda s: _rot_z(_delta(s)) @ _rot_y(_theta(s)) @ np.array([0, 0, l]),
        "left": lambda s: _rot_z(_delta(s)) @ np.array([0, D / 2, 0]),
        "right": lambda s: _rot_z(_delta(s)) @ np.array([0, -D / 2, 0]),
    }
    masses = {"body": m, "left": M_W, "right": M_W}

    def body_momentum(s):
        R = _rot_z(_delta(s)) @ _rot_y(_theta(s))
        spin = _derivative(lambda u: _rot_z(_delta(u)) @ _rot_y(_theta(u)), s) @ R.T   # skew(Omega)
        Omega = np.array([spin[2, 1], spin[0, 2], spin[1, 0]])
        return R @ np.diag([J_delta, J_theta, J_delta]) @ R.T @ Omega

    def wheel_momentum(side):
        sign = 1 if side == "left" else -1

        def momentum(s):   # diag(0, J_W, 0) in wheel axes: J_W times the spin rate about the axle
            axle = _rot_z(_delta(s)) @ np.array([0, 1.0, 0])
            spin_rate = (_speed(s) - sign * _derivative(_delta, s) * D / 2) / r
            return J_W * spin_rate * axle
        return momentum

    O = -r * np.array([0, 0, 1.0])   # relative to P
    moment, vertical = np.zeros(3), 0.0
    for name, offset in offsets.items():
        a = a_P + _second(offset, t)
        moment += np.cross(offset(t) - O, masses[name] * a)
        moment -= np.cross(offset(t) - O, masses[name] * np.array([0, 0, -g]))   # gravity is external
        vertical += masses[name] * a[2]
    moment += _derivative(body_momentum, t) + _derivative(wheel_momentum("left"), t) \
        + _derivative(wheel_momentum("right"), t)
    total = vertical + (m + 2 * M_W) * g
    difference = 2 * moment @ e1 / D      # (D / 2) (N_l - N_r) is the floor's roll moment about O
    return np.array([(total + difference) / 2, (total - difference) / 2])


@pytest.mark.parametrize("t", [0.0, 0.7, 1.9, 3.3])
def test_normal_forces_match_newton_euler_by_finite_differences(t):
    state = _state(omega=_derivative(_delta, t), v=_speed(t), theta=_theta(t), theta_dot=_derivative(_theta, t))
    rates = _rates(omega_dot=_second(_delta, t), v_dot=_derivative(_speed, t), theta_ddot=_second(_theta, t))
    forces = contact_forces(state, np.zeros(2), rates, P)
    expected = _numeric_normal_forces(t)
    assert forces.normal[0] == pytest.approx(expected, abs=FD_ATOL)
    assert abs(forces.normal[0, 0] - forces.normal[0, 1]) > 0.1   # a case with a real load transfer


# --- consistency with the generated plant ---------------------------------------------------------

@pytest.mark.parametrize("seed", SEEDS)
def test_friction_forces_are_the_plant_s_forward_and_yaw_balances(seed):
    """F_l + F_r = total mass x the centre of mass's forward acceleration (m a_G1 + 2 M_W v_dot), and
    (D / 2) (F_r - F_l) = the yaw moment about the axle, m l sin(theta) a_G2 + (J_delta + M_W D^2 / 2) omega_dot,
    at the plant's own xdot for a random state and torques."""
    state, torques = random_point(seed)
    xdot = twip.load_plant().xdot(state, torques)
    forces = contact_forces(state, torques, xdot, P)
    m, l, M_W, J_delta, D = V["m"], V["l"], V["M_W"], V["J_delta"], V["D"]
    omega, v, theta, theta_dot = state[[_I["omega"], _I["v"], _I["theta"], _I["theta_dot"]]]
    omega_dot, v_dot, theta_ddot = xdot[[_I["omega"], _I["v"], _I["theta_dot"]]]
    s, c = math.sin(theta), math.cos(theta)
    a_G1 = v_dot + l * c * theta_ddot - l * s * (theta_dot**2 + omega**2)
    a_G2 = v * omega + 2 * l * c * theta_dot * omega + l * s * omega_dot
    F_l, F_r = forces.longitudinal[0]
    assert F_l + F_r == pytest.approx(m * a_G1 + 2 * M_W * v_dot, abs=PLANT_ATOL)
    assert D / 2 * (F_r - F_l) == pytest.approx(m * l * s * a_G2 + (J_delta + M_W * D**2 / 2) * omega_dot,
                                                abs=PLANT_ATOL)


def test_a_run_s_summary():
    """Three samples: at rest, a steady turn, a hard lean; the peak and the smallest normal force are
    the lean's and the turn's inner wheel's."""
    theta, torque = _steady_lean(2.0)
    state = np.stack([_state(), _state(omega=0.5, v=0.5), _state(v=0.7, theta=theta)])
    torques = np.array([[0.0, 0.0], [0.0, 0.0], [torque / 2, torque / 2]])
    rates = np.stack([_rates(), _rates(), _rates(v_dot=2.0)])
    forces = contact_forces(state, torques, rates, P)
    summary = traction_summary([0.0, 0.5, 1.0], forces)
    assert summary.peak_friction == pytest.approx(2.0 / V["g"], rel=1e-12) and summary.peak_time == 1.0
    assert summary.min_normal == pytest.approx(forces.normal[1, 0], abs=EXACT) and summary.min_normal_time == 0.5
    assert not summary.lift_off


def test_nan_samples_are_skipped_by_the_summary():
    forces = contact_forces(np.stack([_state(omega=0.5, v=0.5), np.full(8, np.nan)]), np.zeros((2, 2)),
                            np.zeros((2, 8)), P)
    assert np.all(np.isnan(required_friction(forces)[1]))
    summary = traction_summary([0.0, 0.01], forces)
    assert summary.peak_time == 0.0 and math.isfinite(summary.peak_friction)


def test_wheel_speeds_relative_to_the_body():
    r, D = V["r"], V["D"]
    speeds = wheel_speeds(np.stack([_state(v=0.5, theta_dot=0.3), _state(omega=1.0)]), P)
    assert speeds[0] == pytest.approx([0.5 / r - 0.3] * 2, abs=EXACT)
    assert speeds[1] == pytest.approx([-D / 2 / r, D / 2 / r], abs=EXACT)   # turning left: left wheel backwards


def test_parameters_as_a_mapping_or_a_vector_give_the_same_forces():
    args = (_state(omega=0.5, v=0.5, theta=0.1), np.array([0.1, 0.2]), _rates(v_dot=0.3))
    by_file = contact_forces(*args, P)
    for params in (dict(V), P.vector(), np.array(P.vector())):
        other = contact_forces(*args, params)
        assert np.array_equal(other.normal, by_file.normal) and np.array_equal(other.lateral, by_file.lateral)


@pytest.mark.parametrize("state, torques, rates, params, expected", [
    (np.zeros((3, 7)), np.zeros((3, 2)), np.zeros((3, 8)), P, r"state: expected shape \(n, 8\), got \(3, 7\)"),
    (np.zeros((3, 8)), np.zeros((2, 2)), np.zeros((3, 8)), P, r"torques: expected shape \(3, 2\), got \(2, 2\)"),
    (np.zeros((3, 8)), np.zeros((3, 2)), np.zeros(8), P, r"state_rates: expected shape \(3, 8\), got \(8,\)"),
    (np.zeros(8), np.zeros(2), np.zeros(8), {"g": 9.8}, "params: missing M_W, m, r"),
    (np.zeros(8), np.zeros(2), np.zeros(8), [9.8, 0.03], "params: expected PhysicalParams, a mapping or 9 values"),
])
def test_wrong_inputs_are_refused(state, torques, rates, params, expected):
    with pytest.raises(ValueError, match=expected):
        contact_forces(state, torques, rates, params)


def test_a_summary_of_no_samples_or_mismatched_times_is_refused():
    forces = ContactForces(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="time: expected n > 0 sample times"):
        traction_summary([0.0, 0.1, 0.2], forces)
    empty = ContactForces(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)))
    with pytest.raises(ValueError, match="time: expected n > 0 sample times"):
        traction_summary([], empty)
    with pytest.raises(ValueError, match=r"state: expected shape \(n, 8\)"):
        wheel_speeds(np.zeros((2, 3)), P)
