"""The estimators of twip.derivation.estimators and the observers of twip.simulation.sensing.observers.

Each estimator is exact on noiseless data where its model holds, within statistical bounds on seeded
noise, and finite on bad input.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import sympy as sp

from twip.derivation import estimators as E
from twip.params.sensors import load_sensors
from twip.simulation.sensing.observers import (
    NIS_GATE_99,
    OBSERVER_NAMES,
    SensorObserver,
    estimator_function,
    make_observer,
    uwb_error_statistics,
)
from twip.simulation.sensing.sensor_models import UwbRanging, body_rates, specific_force

#: Closed forms and converged Gauss-Newton on exact ranges of ~10 m in double precision: rounding of
#: squares of ~100 m^2 (1e-14 relative) divided by the anchors' ~12 m spacing.
EXACT_POSITION_TOL = 1e-9
#: Filters stepped 1000 times on exact data in double precision: accumulated rounding.
EXACT_FILTER_TOL = 1e-11
#: A standard deviation from N samples: about 5 standard errors, 5 / sqrt(2 N), plus 10 % for the
#: nonlinearity the Cramer-Rao bound of the linearised range model leaves out at sigma_r / range ~ 0.5 %.
N_CRLB = 300
CRLB_FACTOR = 1 + 5 / math.sqrt(2 * N_CRLB) + 0.1
DT = 1e-3


@pytest.fixture(scope="module")
def sensor_settings():
    return load_sensors()


@pytest.fixture(scope="module")
def anchors(sensor_settings):
    return np.array(sensor_settings.uwb.anchors)


def circle_motion(t: float, v: float = 0.5, w: float = 0.5, theta0: float = 0.02, amplitude: float = 0.01,
                  rate: float = 3.0):
    """A state and its derivative on a circle at constant v, omega, with a sinusoidal tilt."""
    d = w * t
    theta = theta0 + amplitude * math.sin(rate * t)
    theta_dot = amplitude * rate * math.cos(rate * t)
    x = np.array([v / w * math.sin(d), v / w * (1 - math.cos(d)), d, w, v * t, v, theta, theta_dot])
    xdot = np.array([v * math.cos(d), v * math.sin(d), w, 0.0, v, 0.0, theta_dot,
                     -amplitude * rate**2 * math.sin(rate * t)])
    return x, xdot


def _tag(params, sensor_settings):
    return (sensor_settings.uwb.tag_height, params.values["r"])


# ---------------------------------------------------------------------------------------------------------
# The estimators as expressions

@pytest.mark.parametrize("name", list(E.ESTIMATORS))
def test_estimators_are_generable(name):
    """Every free symbol an input slot, and only arithmetic, sqrt, Abs, trig and atan2 (no Piecewise,
    Max, Min): what SympyToCasadi converts and float32 C keeps."""
    estimator = E.ESTIMATORS[name]()
    assert estimator.check() is estimator
    allowed = (sp.Add, sp.Mul, sp.Pow, sp.Symbol, sp.Number, sp.sin, sp.cos, sp.atan2, sp.Abs, sp.sign,
                   sp.NumberSymbol)
    exprs = [e for _, e in estimator.steps] + [e for port in estimator.outputs for e in port.expr]
    for expr in exprs:
        for node in sp.preorder_traversal(expr):
            assert isinstance(node, allowed), f"{name}: {type(node).__name__}"


@pytest.mark.parametrize("name", list(E.ESTIMATORS))
def test_estimators_finite_on_zero_inputs(name):
    """All inputs zero (no valid range, no sample, P = 0) except the positive settings: finite outputs."""
    estimator = E.ESTIMATORS[name]()
    inputs = [np.array([1.0 if s.is_positive else 0.0 for s in port.symbols]) for port in estimator.inputs]
    for port in estimator.inputs:   # anchors: a triangle; the layout distances nonzero
        if port.name in ("anchors", "layout"):
            inputs[estimator.inputs.index(port)] = np.arange(1.0, len(port.symbols) + 1) ** 2 % 7 + 1
    for out in estimator_function(name)(*inputs):
        assert np.all(np.isfinite(out))


# ---------------------------------------------------------------------------------------------------------
# Eq. (42): the layout it implies

def test_eq42_implies_the_layout():
    finding = E.eq42_layout()
    X_2, Y_1 = E.X_2, E.Y_1
    assert finding.anchors == {"A0": (0, 0), "A1": (0, Y_1), "A2": (X_2, Y_1)}
    z0, z1, z2, z_t = sp.symbols("z0 z1 z2 z_t", real=True)
    # the heights are all that is left: nothing when A0, A1, A2 share one height
    assert sp.simplify(finding.residual_x.subs(z2, z1)) == 0
    assert sp.simplify(finding.residual_y.subs(z0, z1)) == 0
    assert sp.simplify(finding.residual_x - (z1 - z2) * (z1 + z2 - 2 * z_t) / (2 * X_2)) == 0


@pytest.mark.parametrize("mutation", ["x_sign", "y_sign", "x_square"])
def test_mutated_eq42_is_caught_by_the_layout_proof(mutation):
    """A wrong sign in (42) is not exact on its layout: the proof either finds another layout or none."""
    dis0, dis1, dis2 = E.RANGES[:3]
    X, Y = E.eq42_printed(dis0, dis1, dis2)
    if mutation == "x_sign":
        X = (dis1**2 - dis2**2 - E.X_2**2) / (2 * E.X_2)
    elif mutation == "y_sign":
        Y = (dis0**2 + dis1**2 + E.Y_1**2) / (2 * E.Y_1)
    else:
        X = (dis2**2 - dis1**2 + E.X_2**2) / (2 * E.X_2)
    finding = E.eq42_layout(X, Y)
    assert finding.anchors != {"A0": (0, 0), "A1": (0, E.Y_1), "A2": (E.X_2, E.Y_1)}
    # and on the printed layout it misses the tag
    x, y = sp.symbols("x y", real=True)
    ranges = {E.RANGES[0]: sp.sqrt(x**2 + y**2), E.RANGES[1]: sp.sqrt(x**2 + (y - E.Y_1)**2),
              E.RANGES[2]: sp.sqrt((x - E.X_2)**2 + (y - E.Y_1)**2)}
    assert sp.simplify(X.subs(ranges) - x) != 0 or sp.simplify(Y.subs(ranges) - y) != 0


def test_eq42_findings_lines():
    lines = E.eq42_findings()
    text = "\n".join(lines)
    assert "A0 = (0, 0), A1 = (0, Y_1), A2 = (X_2, Y_1)" in text and "the same expression." in text
    assert all("\n" not in line for line in lines)


# ---------------------------------------------------------------------------------------------------------
# UWB, exact on noiseless ranges

def test_printed_is_exact_on_its_layout_at_one_height():
    rng = np.random.default_rng(0)
    X_2, Y_1, z = 8.0, 6.0, 2.2
    layout = np.array([[0, 0, z], [0, Y_1, z], [X_2, Y_1, z]])
    for _ in range(20):
        tag = np.array([*rng.uniform(-1, 9, 2), 0.2])
        d = np.linalg.norm(layout - tag, axis=1)
        (position,) = estimator_function("uwb_printed")(d, (X_2, Y_1))
        np.testing.assert_allclose(position, tag[:2], atol=EXACT_POSITION_TOL)


def test_printed_height_bias_is_the_finding(params, sensor_settings, anchors):
    """(42) on 3-D ranges from anchors at different heights is off by the residual of `eq42_layout`."""
    uwb = UwbRanging(sensor_settings.uwb, params.values["r"], np.random.default_rng(0))
    x = np.zeros(8)
    x[:2] = (1.3, -0.4)
    d = uwb.true_ranges(x)
    X_2, Y_1 = anchors[2, 0] - anchors[0, 0], anchors[1, 1] - anchors[0, 1]
    (position,) = estimator_function("uwb_printed")(d[:3], (X_2, Y_1))
    finding = E.eq42_layout()
    z_t = params.values["r"] + sensor_settings.uwb.tag_height
    heights = dict(zip(sp.symbols("z0 z1 z2 z_t", real=True), (*anchors[:3, 2], z_t)))
    bias = [float(finding.residual_x.subs(heights | {E.X_2: X_2})),
            float(finding.residual_y.subs(heights | {E.Y_1: Y_1}))]
    np.testing.assert_allclose(anchors[0, :2] + position - x[:2], bias, atol=EXACT_POSITION_TOL)
    assert abs(bias[0]) > 0.02   # the shipped heights (+-0.1 m) bias (42) by centimetres


@pytest.mark.parametrize("theta", [0.0, 0.15])
def test_closed_form_and_gauss_newton_exact(params, sensor_settings, anchors, theta):
    """Height and lever arm compensated: exact at any tilt; Gauss-Newton from 0.3 m off."""
    uwb = UwbRanging(sensor_settings.uwb, params.values["r"], np.random.default_rng(0))
    rng = np.random.default_rng(1)
    tag = _tag(params, sensor_settings)
    for _ in range(10):
        x = np.zeros(8)
        x[:3] = (*rng.uniform(-5, 5, 2), rng.uniform(-3, 3))
        x[6] = theta
        d = uwb.true_ranges(x)
        closed, fix = estimator_function("uwb_closed_form")(d[:3], np.ones(3), anchors.ravel()[:9], tag,
                                                             (theta, x[2]), (0.0, 0.0))
        np.testing.assert_allclose(closed, x[:2], atol=EXACT_POSITION_TOL)
        assert fix[0] == 1
        start = x[:2] + (0.3, -0.2)
        fitted, n, _ = estimator_function("uwb_gauss_newton")(d, np.ones(4), anchors.ravel(), tag, (theta, x[2]), start,
                                                               NO_GATE)
        np.testing.assert_allclose(fitted, x[:2], atol=EXACT_POSITION_TOL)
        # three ranges suffice: a dropped one (garbage value, flag 0) is left out
        fitted, n, _ = estimator_function("uwb_gauss_newton")(np.r_[d[:3], 0.0], (1, 1, 1, 0), anchors.ravel(), tag,
                                                               (theta, x[2]), start, NO_GATE)
        np.testing.assert_allclose(fitted, x[:2], atol=EXACT_POSITION_TOL)
        assert n[0] == 3


def test_uwb_holds_without_ranges(params, sensor_settings, anchors):
    tag = _tag(params, sensor_settings)
    previous = (0.7, -0.2)
    closed, fix = estimator_function("uwb_closed_form")((0.0, 5.0, 5.0), (0, 1, 1), anchors.ravel()[:9], tag,
                                                         (0.0, 0.0), previous)
    np.testing.assert_array_equal(closed, previous)
    assert fix[0] == 0
    fitted, _, _ = estimator_function("uwb_gauss_newton")(np.zeros(4), np.zeros(4), anchors.ravel(), tag, (0.0, 0.0),
                                                           previous, GATE)
    np.testing.assert_array_equal(fitted, previous)


# ---------------------------------------------------------------------------------------------------------
# UWB under noise

def test_gauss_newton_meets_the_cramer_rao_bound(params, sensor_settings, anchors):
    """Error std per axis within CRLB_FACTOR of sigma_r sqrt(diag((J^T J)^-1)) at two positions."""
    s = dataclasses.replace(sensor_settings.uwb, outlier_probability=0.0, dropout_probability=0.0)
    uwb = UwbRanging(s, params.values["r"], np.random.default_rng(7))
    tag = _tag(params, sensor_settings)
    for position in ((0.0, 0.0), (3.5, -2.0)):
        x = np.zeros(8)
        x[:2] = position
        point = np.array([*position, params.values["r"] + s.tag_height])
        J = (point - anchors)[:, :2] / np.linalg.norm(point - anchors, axis=1)[:, None]
        bound = s.range_noise * np.sqrt(np.diag(np.linalg.inv(J.T @ J)))
        errors = []
        for _ in range(N_CRLB):
            uwb._rate.next = 0.0
            d = uwb.measure(0.0, x)[0]
            fitted, _, _ = estimator_function("uwb_gauss_newton")(d, np.ones(4), anchors.ravel(), tag, (0.0, 0.0),
                                                                   position, NO_GATE)
            errors.append(fitted - position)
        std = np.std(errors, axis=0, ddof=1)
        assert np.all(std < CRLB_FACTOR * bound) and np.all(std > bound / CRLB_FACTOR), (std, bound)


@pytest.fixture(scope="module")
def uwb_statistics(sensor_settings, params):
    return uwb_error_statistics(sensor_settings, params, n=300, seed=0)


def test_least_squares_beats_three_ranges(uwb_statistics):
    """Four ranges by least squares against the three-range closed form, same noise: smaller RMS."""
    assert uwb_statistics["gauss_newton"]["rms"] < 0.8 * uwb_statistics["closed_form"]["rms"]


def test_closed_form_is_unbiased_and_printed_is_not(uwb_statistics, sensor_settings, params, anchors):
    """The compensated forms' mean error is within 5 standard errors of 0; (42) keeps its height bias."""
    n = 300
    for method in ("closed_form", "gauss_newton"):
        stats = uwb_statistics[method]
        assert abs(stats["bias_x"]) < 5 * stats["std_x"] / math.sqrt(n)
        assert abs(stats["bias_y"]) < 5 * stats["std_y"] / math.sqrt(n)
    z_t = params.values["r"] + sensor_settings.uwb.tag_height
    (z0, z1, z2) = anchors[:3, 2]
    expected = (z1 - z2) * (z1 + z2 - 2 * z_t) / (2 * (anchors[2, 0] - anchors[0, 0]))
    stats = uwb_statistics["printed"]
    assert abs(stats["bias_x"] - expected) < 5 * stats["std_x"] / math.sqrt(n)


# ---------------------------------------------------------------------------------------------------------
# Tilt

def _imu(x, xdot, height, g=9.8, gyro_bias=0.0):
    gyro = body_rates(x) + gyro_bias
    accel = specific_force(x, xdot, height, g)
    return gyro[1], accel[0], accel[2], 1.0


def test_complementary_exact_without_body_acceleration():
    """IMU at the axle, constant tilt rate, no translation: theta_acc and the gyro's Euler step are exact."""
    tau = 0.3
    step = estimator_function("tilt_complementary")
    x, xdot = np.zeros(8), np.zeros(8)
    x[7] = 0.2
    theta = 0.0
    for k in range(1000):
        x[6] = 0.2 * (k + 1) * DT
        (theta,), _ = step((theta,), _imu(x, xdot, 0.0), (tau, DT))
        theta = theta[0] if np.ndim(theta) else theta
    assert abs(theta - x[6]) < EXACT_FILTER_TOL


def test_complementary_steady_errors():
    """A gyro bias b leaves tau b; a body acceleration a leaves atan(a / g) (the accelerometer's error)."""
    tau, b, a, g = 0.3, 0.01, 0.5, 9.8
    step = estimator_function("tilt_complementary")
    x, xdot = np.zeros(8), np.zeros(8)
    xdot[5] = a
    theta_bias = theta_accel = 0.0
    for _ in range(5000):   # 16 tau
        (theta_bias,), _ = step((theta_bias,), _imu(np.zeros(8), np.zeros(8), 0.0, g, b), (tau, DT))
        (theta_accel,), _ = step((theta_accel,), _imu(x, xdot, 0.0, g), (tau, DT))
    a_ = tau / (tau + DT)
    assert theta_bias == pytest.approx(a_ * DT * b / (1 - a_), rel=1e-6)   # = tau b
    assert theta_accel == pytest.approx(-math.atan(a / g), rel=1e-6)


def test_tilt_kalman_exact_and_learns_the_bias(sensor_settings):
    step = estimator_function("tilt_kalman")
    k = (DT, 1e-6, 1e-8, 0.05**2)
    x, xdot = np.zeros(8), np.zeros(8)
    x[7] = 0.2
    state = np.array([0.0, 0.0, 1e-4, 0.0, 1e-4])
    for i in range(1000):
        x[6] = 0.2 * (i + 1) * DT
        state, theta_dot = step(state, _imu(x, xdot, 0.0), k)
    assert abs(state[0] - x[6]) < EXACT_FILTER_TOL and abs(state[1]) < EXACT_FILTER_TOL
    assert abs(theta_dot[0] - 0.2) < EXACT_FILTER_TOL
    # a constant bias at rest: the filter's bias converges to it (within 5 % after 5 s, with a bias
    # process noise that lets it move at that pace)
    b = 0.02
    state = np.array([0.0, 0.0, 1e-4, 0.0, 1e-4])
    for _ in range(5000):
        state, _ = step(state, _imu(np.zeros(8), np.zeros(8), 0.0, gyro_bias=b), (DT, 1e-6, 1e-6, 0.05**2))
    assert state[1] == pytest.approx(b, rel=0.05)
    assert np.all(np.isfinite(state)) and state[2] > 0 and state[4] > 0


# ---------------------------------------------------------------------------------------------------------
# Odometry and the EKF, exact on noiseless data

def test_encoder_odometry_exact_without_quantisation(params):
    """Counts as real numbers (no quantisation), constant v, omega and theta_dot: exact."""
    r, D = params.values["r"], params.values["D"]
    cpr = 1920.0
    v, w, theta_dot = 0.5, 0.4, 0.1

    def counts(t):
        theta = 0.05 + theta_dot * t
        phi = np.array([(v * t - w * t * D / 2) / r - theta, (v * t + w * t * D / 2) / r - theta])
        return phi * cpr / (2 * math.pi)

    origin = (*counts(0.0), 0.05, 1.0, 0.2)
    t = 0.3
    (odometry,) = estimator_function("encoder_odometry")((*counts(t), *counts(t - DT)), origin, (v, w),
                                                          (0.05 + theta_dot * t, theta_dot), (cpr, DT, 0.01), (r, D))
    np.testing.assert_allclose(odometry, [1.0 + v * t, 0.2 + w * t, v, w, v, w], atol=EXACT_FILTER_TOL)


@pytest.mark.parametrize("w", [0.0, 0.5])
def test_ekf_exact_on_noiseless_data(params, sensor_settings, anchors, w):
    """Straight line (w = 0) or circle, exact ranges at 10 Hz, exact gyro and encoder speeds: the
    mid-period heading integrates the circle to O(dt^3) per step, 1e-13 m, so both stay at rounding."""
    step = estimator_function("ekf")
    tag = _tag(params, sensor_settings)
    uwb = UwbRanging(sensor_settings.uwb, params.values["r"], np.random.default_rng(0))
    x0, _ = circle_motion(0.0, w=max(w, 1e-9), amplitude=0.0)
    if w == 0.0:
        x0[:3] = (0.5, -0.3, 0.4)
    P = np.diag([1e-4] * 4)
    state = np.array([x0[0], x0[1], x0[2], x0[5], *(P[i, j] for i in range(4) for j in range(i, 4))])
    k = (DT, 1e-4, 0.04, 1e-6, 0.2, 1e-3, 0.05**2, 0.01**2, NIS_GATE_99)
    x = x0.copy()
    for i in range(1, 1001):
        t = i * DT
        if w == 0.0:
            x = x0.copy()
            x[:2] += 0.5 * t * np.array([math.cos(x0[2]), math.sin(x0[2])])
        else:
            x, _ = circle_motion(t, w=w, amplitude=0.0)
        new = i % 100 == 0
        d = uwb.true_ranges(x) if new else np.zeros(4)
        gyro = body_rates(x)
        state, omega, _ = step(state, d, np.full(4, float(new)), anchors.ravel(), tag, (x[6],), (gyro[0], gyro[2], 1.0),
                            (x[5], x[3], x[2], 1.0), k)   # the odometry's heading: exact here
    np.testing.assert_allclose(state[:4], [x[0], x[1], x[2], x[5]], atol=1e-9)
    assert omega[0] == pytest.approx(x[3], abs=EXACT_FILTER_TOL)
    P = state[4:]
    assert np.all(np.isfinite(P)) and min(P[0], P[4], P[7], P[9]) > 0


# ---------------------------------------------------------------------------------------------------------
# Outlier gating (the chi-square test of the ranges' NIS)

#: The gate of the tests: the loop's; and none (inf), the filters as they were.
GATE, NO_GATE = (0.05**2, NIS_GATE_99), (0.05**2, np.inf)


def _nlos_ranges(uwb, x, bias, outlier=1):
    uwb._rate.next = 0.0
    d = uwb.true_ranges(x) + 0.05 * uwb.rng.standard_normal(4)
    d[outlier] += bias
    return d


def test_gauss_newton_rejects_a_non_line_of_sight_range(params, sensor_settings, anchors):
    """A range 0.5 m long (NLOS, ten standard deviations): the gate rejects it and the fit of the other
    three lands within noise; without the gate the fit is pulled by decimetres."""
    s = dataclasses.replace(sensor_settings.uwb, outlier_probability=0.0, dropout_probability=0.0)
    uwb = UwbRanging(s, params.values["r"], np.random.default_rng(3))
    tag = _tag(params, sensor_settings)
    gated_errors, plain_errors, rejected_other, rejected_nlos = [], [], 0, 0
    for position in ((0.0, 0.0), (3.5, -2.0), (-2.0, 4.0)):
        x = np.zeros(8)
        x[:2] = position
        for _ in range(20):
            d = _nlos_ranges(uwb, x, 0.5)
            gated, n, rejected = estimator_function("uwb_gauss_newton")(d, np.ones(4), anchors.ravel(), tag,
                                                                         (0.0, 0.0), position, GATE)
            plain, _, none = estimator_function("uwb_gauss_newton")(d, np.ones(4), anchors.ravel(), tag,
                                                                     (0.0, 0.0), position, NO_GATE)
            assert n[0] == 4 - rejected.sum() and rejected.sum() <= 1 and not none.any()
            rejected_other += rejected.sum() - rejected[1]
            rejected_nlos += rejected[1]
            gated_errors.append(np.hypot(*(gated - position)))
            plain_errors.append(np.hypot(*(plain - position)))
    assert np.median(gated_errors) < 0.08 < np.median(plain_errors)
    # of 60: the geometry hides a long range now and then (measured 50; the three without it can fit the
    # long one as well as those with it, with one degree of freedom left), and a good one goes instead
    assert rejected_nlos >= 48 and rejected_nlos + rejected_other <= 60


def test_ekf_gate_rejects_a_long_range_and_passes_good_ones(params, sensor_settings, anchors):
    """The EKF at rest on its position (P small): a range 0.5 m long is rejected and the state does not
    move; the same range within noise is used."""
    step = estimator_function("ekf")
    tag = _tag(params, sensor_settings)
    uwb = UwbRanging(sensor_settings.uwb, params.values["r"], np.random.default_rng(0))
    x = np.zeros(8)
    x[:3] = (0.5, -0.3, 0.4)
    P = np.diag([1e-4] * 4)
    state = np.array([x[0], x[1], x[2], 0.0, *(P[i, j] for i in range(4) for j in range(i, 4))])
    k = (DT, 1e-4, 0.04, 1e-6, 0.2, 1e-3, 0.05**2, 0.01**2, NIS_GATE_99)
    d = uwb.true_ranges(x)
    for bias, expected in ((0.5, 1.0), (0.02, 0.0)):
        ranges = d.copy()
        ranges[2] += bias
        out, _, rejected = step(state, ranges, (0, 0, 1, 0), anchors.ravel(), tag, (0.0,), (0.0, 0.0, 1.0),
                                (0.0, 0.0, x[2], 1.0), k)
        assert rejected[2] == expected and rejected.sum() == expected
        moved = np.hypot(*(out[:2] - state[:2]))
        assert (moved < 1e-6) if expected else (moved > 1e-4)


@pytest.mark.slow
def test_least_squares_observer_is_better_with_the_gate(sensor_settings, params):
    """With 5 % NLOS ranges of +0.5 m on average (the settings': 2 %, +0.3 m), 4 s of the circle: the 95th
    percentile of the least-squares observer's position error with the gate is well below that without
    (measured 0.18 m against 0.46 m; the issue: every NLOS range passed straight through)."""
    uwb = dataclasses.replace(sensor_settings.uwb, outlier_probability=0.05, outlier_bias=0.5)
    settings = dataclasses.replace(sensor_settings, uwb=uwb)
    errors = {}
    for gate in (NIS_GATE_99, np.inf):
        observer = SensorObserver("least_squares", settings, params, DT, seed=9)
        observer._gate = np.array([0.05**2, gate])
        log = _run(observer, steps=4000)
        errors[gate] = float(np.percentile(np.hypot(*log["error"][:, :2].T), 95))
    assert errors[NIS_GATE_99] < 0.6 * errors[np.inf], errors


# ---------------------------------------------------------------------------------------------------------
# Observers

OBSERVER_STEPS = 1000   # 1 s: 10 UWB fixes


def _run(observer, steps=OBSERVER_STEPS, **motion):
    x0, _ = circle_motion(0.0, **motion)
    observer.reset(x0)
    for i in range(steps):
        x, xdot = circle_motion(i * DT, **motion)
        x_hat = observer.estimate(i * DT, x, xdot)
        assert x_hat.shape == (8,) and np.all(np.isfinite(x_hat))
    return observer.log.arrays()


@pytest.fixture(scope="module")
def observer_runs(sensor_settings, params):
    return {name: _run(make_observer(name, sensor_settings, params, DT, seed=3)) for name in OBSERVER_NAMES}


#: RMS error bounds per state slot on the circle under the shipped noise: a few times the error each
#: sensor path gives (UWB ~0.06 m per axis and fix for the closed form, ~0.5 m more for an outlier
#: fix among 10; encoder speed quantisation ~0.04 m/s raw; gyro noise).
RMS_BOUNDS = {"x": 0.3, "y": 0.3, "delta": 0.02, "omega": 0.08, "x_v": 0.005, "v": 0.02, "theta": 0.01,
              "theta_dot": 0.01}


def test_true_observer_is_the_state(observer_runs):
    assert np.array_equal(observer_runs["true"]["x_hat"], observer_runs["true"]["x"])


@pytest.mark.parametrize("name", OBSERVER_NAMES[1:])
def test_observer_errors_within_bounds(observer_runs, name):
    error = observer_runs[name]["error"]
    rms = np.sqrt(np.mean(error**2, axis=0))
    for i, (slot, bound) in enumerate(RMS_BOUNDS.items()):
        assert rms[i] < bound, (name, slot, rms)


def test_kalman_position_beats_the_paper(observer_runs):
    def position_rms(name):
        e = observer_runs[name]["error"]
        return float(np.sqrt(np.mean(e[:, 0]**2 + e[:, 1]**2)))
    assert position_rms("kalman") < position_rms("least_squares") < position_rms("paper") * 1.2


def _fault(kind):
    state = {}

    def corrupt(readings):
        if kind == "nan_ranges" and readings.uwb_new:
            readings.ranges = np.full(4, np.nan)
        elif kind == "inf_range" and readings.uwb_new:
            readings.ranges = readings.ranges.copy()
            readings.ranges[1] = np.inf
        elif kind == "stuck_gyro":
            state.setdefault("gyro", readings.gyro.copy())
            readings.gyro = state["gyro"].copy()
        elif kind == "inf_gyro" and readings.t > 0.05:
            readings.gyro = np.array([np.inf, -np.inf, np.nan])
        elif kind == "nan_accel" and readings.t > 0.05:
            readings.accel = np.full(3, np.nan)
        return readings
    return corrupt


@pytest.mark.parametrize("kind", ["nan_ranges", "inf_range", "stuck_gyro", "inf_gyro", "nan_accel"])
@pytest.mark.parametrize("name", OBSERVER_NAMES[1:])
def test_bad_input_keeps_the_estimate_finite(sensor_settings, params, name, kind):
    observer = make_observer(name, sensor_settings, params, DT, seed=4)
    observer.fault = _fault(kind)
    log = _run(observer, steps=250)   # asserts a finite x_hat at every period; UWB at 0, 0.1, 0.2 s
    error = log["error"]
    if kind == "nan_ranges":   # no fix ever: the position is held at x0 (paper's) or dead-reckoned (EKF)
        if name == "kalman":
            assert np.max(np.hypot(error[:, 0], error[:, 1])) < 0.02
        else:
            np.testing.assert_array_equal(log["x_hat"][:, :2], np.repeat(log["x"][:1, :2], len(error), axis=0))
    if kind in ("stuck_gyro", "inf_gyro", "nan_accel"):
        assert np.max(np.abs(error[:, 6])) < 0.1   # the tilt stays bounded
