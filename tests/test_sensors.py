"""The [sensors] settings and the sensor models: validation, kinematics against SymPy, noise statistics."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import sympy as sp

from twip.params import ParamsError
from twip.params.scenarios import DEFAULT_SCENARIOS_PATH
from twip.params.sensors import load_sensors
from twip.simulation.sensing.sensor_models import (
    Encoders,
    Imu,
    Sensors,
    UwbRanging,
    body_rates,
    mast_point,
    specific_force,
    wheel_angles,
)

#: Kinematics in double precision against SymPy at the same point: rounding only.
KINEMATICS_TOL = 1e-12
#: Relative error allowed on a standard deviation estimated from N samples: about 5 standard errors,
#: 5 / sqrt(2 N), for the N of each test.
N_SAMPLES = 2000
STD_REL_TOL = 5 / math.sqrt(2 * N_SAMPLES)


@pytest.fixture(scope="module")
def sensors_settings():
    return load_sensors()


def _write(tmp_path, old: str, new: str):
    text = DEFAULT_SCENARIOS_PATH.read_text()
    assert old in text
    path = tmp_path / "scenarios.toml"
    path.write_text(text.replace(old, new))
    return path


# ---------------------------------------------------------------------------------------------------------
# Settings

def test_shipped_sensors_load_in_si(sensors_settings):
    s = sensors_settings
    assert len(s.uwb.anchors) == 4 and all(len(a) == 3 for a in s.uwb.anchors)
    assert s.imu.gyro_noise_density == pytest.approx(0.005 * math.pi / 180)   # deg/s/sqrt(Hz) -> rad/s/sqrt(Hz)
    assert s.imu.accel_noise_density == pytest.approx(400e-6 * 9.80665)        # ug/sqrt(Hz) -> m/s^2/sqrt(Hz)
    assert s.encoders.counts_per_revolution == 64 * 18.75   # the 18.75:1 gearmotor's 64 CPR encoder


@pytest.mark.parametrize("old, new, message", [
    ("range_noise = 0.05 ", "", "key 'sensors.uwb.range_noise': missing; expected a number in [0, 100] m"),
    ("range_noise = 0.05 ", "range_noise = -0.05 ", "key 'sensors.uwb.range_noise': expected a number in [0, 100] m"),
    ("gyro_noise_density = 0.005", "gyro_noise_density = -1.0", "key 'sensors.imu.gyro_noise_density': expected"),
    ("[6.0, -6.0, 2.0]]", "[6.0, -6.0]]", "key 'sensors.uwb.anchors': expected 4 anchors [[x, y, z], ...]"),
    ("[[-6.0, -6.0, 2.0], ", "[", "key 'sensors.uwb.anchors': expected 4 anchors"),
    ("[[-6.0, -6.0, 2.0], [-6.0, 6.0, 2.1], [6.0, 6.0, 1.9], [6.0, -6.0, 2.0]]",
     "[[0.0, 0.0, 2.0], [1.0, 1.0, 2.1], [2.0, 2.0, 1.9], [3.0, 3.0, 2.0]]",
     "key 'sensors.uwb.anchors': expected anchors not all on one line"),
    ("dropout_probability = 0.01", "dropout_probability = 1.0",
     "key 'sensors.uwb.dropout_probability': expected a probability"),
    ("counts_per_revolution = 1200", "counts_per_revolution = 12.5", "key 'sensors.encoders.counts_per_revolution'"),
    ("[sensors.encoders]", "[sensors.encoders]\nextra = 1", "key 'sensors.encoders.extra': unknown"),
])
def test_bad_sensor_settings_give_one_line(tmp_path, old, new, message):
    path = _write(tmp_path, old, new)
    with pytest.raises(ParamsError) as error:
        load_sensors(path)
    text = str(error.value)
    assert "\n" not in text and text.startswith(str(path)) and message in text


def test_missing_sensors_section(tmp_path):
    path = tmp_path / "scenarios.toml"
    path.write_text("[simulation]\nsubsteps = 1\n")
    with pytest.raises(ParamsError, match="key 'sensors': missing"):
        load_sensors(path)


# ---------------------------------------------------------------------------------------------------------
# Kinematics against SymPy

@pytest.fixture(scope="module")
def sympy_kinematics():
    """Mast-point acceleration and body rates by SymPy, differentiating the position of twip_mechanics."""
    t = sp.Symbol("t")
    fns = {n: sp.Function(n)(t) for n in ("x", "y", "delta", "theta", "v", "omega")}
    h, g, r = sp.symbols("h g r")
    x, y, d, th = fns["x"], fns["y"], fns["delta"], fns["theta"]
    Rz = sp.Matrix([[sp.cos(d), -sp.sin(d), 0], [sp.sin(d), sp.cos(d), 0], [0, 0, 1]])
    Ry = sp.Matrix([[sp.cos(th), 0, sp.sin(th)], [0, 1, 0], [-sp.sin(th), 0, sp.cos(th)]])
    Rb = Rz * Ry
    point = sp.Matrix([x, y, r]) + Rb * sp.Matrix([0, 0, h])
    rates = {x.diff(t): fns["v"] * sp.cos(d), y.diff(t): fns["v"] * sp.sin(d), d.diff(t): fns["omega"]}

    def ddt(e):
        return e.diff(t).subs(rates)

    accel = point.applyfunc(ddt).applyfunc(ddt)
    force = Rb.T * (accel + sp.Matrix([0, 0, g]))
    W = Rb.T * Rb.applyfunc(ddt)
    omega_body = sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])
    s = sp.symbols("x y delta omega v theta theta_dot v_dot omega_dot theta_ddot")
    plain = {fns["v"].diff(t): s[7], fns["omega"].diff(t): s[8], th.diff(t, 2): s[9], th.diff(t): s[6]}
    plain |= {fns["x"]: s[0], fns["y"]: s[1], d: s[2], fns["omega"]: s[3], fns["v"]: s[4], th: s[5]}
    force = force.subs(plain)
    omega_body = omega_body.subs(plain)
    return sp.lambdify((s, h, g), force, "numpy"), sp.lambdify((s,), omega_body, "numpy")


def test_specific_force_and_body_rates_match_sympy(sympy_kinematics):
    force, rates = sympy_kinematics
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.uniform(-1, 1, 8)
        xdot = rng.uniform(-2, 2, 8)
        values = (x[0], x[1], x[2], x[3], x[5], x[6], x[7], xdot[5], xdot[3], xdot[7])
        np.testing.assert_allclose(specific_force(x, xdot, 0.07, 9.8), np.ravel(force(values, 0.07, 9.8)),
                                   atol=KINEMATICS_TOL)
        np.testing.assert_allclose(body_rates(x), np.ravel(rates(values)), atol=KINEMATICS_TOL)


def test_specific_force_at_rest_is_tilted_gravity():
    x = np.zeros(8)
    x[6] = 0.2
    np.testing.assert_allclose(specific_force(x, np.zeros(8), 0.1, 9.8),
                               9.8 * np.array([-math.sin(0.2), 0.0, math.cos(0.2)]), atol=KINEMATICS_TOL)


def test_wheel_angles_follow_rolling(params):
    """d/dt (phi + theta) = (v -+ omega D / 2) / r: rolling without slip (32), theta_l,r absolute."""
    r, D = params.values["r"], params.values["D"]
    x = np.array([0.0, 0.0, 0.3, 0.7, 1.2, 0.5, 0.1, -0.4])
    h = 1e-6
    xdot = np.array([0, 0, x[3], 0, x[5], 0, x[7], 0])
    rate = (wheel_angles(x + h * xdot, r, D) - wheel_angles(x - h * xdot, r, D)) / (2 * h) + x[7]
    np.testing.assert_allclose(rate, [(x[5] - x[3] * D / 2) / r, (x[5] + x[3] * D / 2) / r], rtol=1e-8)


# ---------------------------------------------------------------------------------------------------------
# Sensor models

def test_uwb_rate_noise_outliers_dropouts(sensors_settings, params):
    s = dataclasses.replace(sensors_settings.uwb, outlier_probability=0.2, dropout_probability=0.1)
    uwb = UwbRanging(s, params.values["r"], np.random.default_rng(0))
    x = np.zeros(8)
    new = [uwb.measure(k * 1e-3, x)[1] for k in range(1000)]
    assert sum(new) == 10 and new[0] and new[100] and not new[50]    # 10 Hz at 1 kHz calls
    clean = UwbRanging(dataclasses.replace(s, outlier_probability=0.0, dropout_probability=0.0),
                       params.values["r"], np.random.default_rng(1))
    tag = mast_point(x, s.tag_height, params.values["r"])
    np.testing.assert_allclose(clean.true_ranges(x), np.linalg.norm(np.array(s.anchors) - tag, axis=1))
    samples = []
    for _ in range(N_SAMPLES // 4):
        clean._rate.next = 0.0
        samples.append(clean.measure(0.0, x)[0] - clean.true_ranges(x))
    assert np.std(samples) == pytest.approx(s.range_noise, rel=STD_REL_TOL)
    rows = []
    for _ in range(N_SAMPLES // 4):
        uwb._rate.next = 0.0
        rows.append(uwb.measure(0.0, x)[0] - uwb.true_ranges(x))
    rows = np.array(rows)
    dropped = np.isnan(rows).mean()
    assert abs(dropped - 0.1) < 5 * math.sqrt(0.1 * 0.9 / rows.size)
    errors = rows[~np.isnan(rows)]
    # outliers only lengthen: mean error 0.2 * bias, within 5 standard errors (std of the mixture ~0.19 m)
    assert np.mean(errors) == pytest.approx(0.2 * s.outlier_bias, abs=5 * 0.19 / math.sqrt(errors.size))


def test_sensors_are_seeded(sensors_settings, params):
    x, xdot = np.full(8, 0.1), np.zeros(8)
    a, b, c = (Sensors(sensors_settings, params, seed) for seed in (5, 5, 6))
    ra, rb, rc = (s.read(0.0, x, xdot) for s in (a, b, c))
    np.testing.assert_array_equal(ra.gyro, rb.gyro)
    assert not np.array_equal(ra.gyro, rc.gyro)
    a.reset()
    np.testing.assert_array_equal(a.read(0.0, x, xdot).accel, ra.accel)


def test_imu_noise_and_bias(sensors_settings, params):
    s = dataclasses.replace(sensors_settings.imu, gyro_bias_random_walk=0.0)
    imu = Imu(s, params.values["g"], np.random.default_rng(2))
    x, xdot = np.zeros(8), np.zeros(8)
    x[7], x[3] = 0.3, 0.5
    rows = [imu.measure(k / s.sample_rate, x, xdot) for k in range(N_SAMPLES)]
    gyro = np.array([row[0] for row in rows])
    accel = np.array([row[1] for row in rows])
    std = s.gyro_noise_density * math.sqrt(s.sample_rate / 2)
    np.testing.assert_allclose(gyro.std(axis=0), std, rtol=STD_REL_TOL)
    np.testing.assert_allclose(gyro.mean(axis=0), body_rates(x) + imu.gyro_bias, atol=5 * std / math.sqrt(N_SAMPLES))
    np.testing.assert_allclose(accel.std(axis=0), s.accel_noise_density * math.sqrt(s.sample_rate / 2),
                               rtol=STD_REL_TOL)
    held = imu.measure((N_SAMPLES - 0.5) / s.sample_rate, x, xdot)   # between samples: the last one again
    assert not held[2]
    np.testing.assert_array_equal(held[0], rows[-1][0])


def test_gyro_bias_random_walk_grows(sensors_settings, params):
    s = dataclasses.replace(sensors_settings.imu, gyro_bias=0.0, gyro_noise_density=0.0,
                            gyro_bias_random_walk=0.01)
    ends = []
    for seed in range(40):
        imu = Imu(s, params.values["g"], np.random.default_rng(seed))
        for k in range(100):
            imu.measure(k / s.sample_rate, np.zeros(8), np.zeros(8))
        ends.append(imu.gyro_bias)
    expected = 0.01 * math.sqrt(100 / s.sample_rate)   # random walk std after 0.1 s
    assert np.std(ends) == pytest.approx(expected, rel=5 / math.sqrt(2 * 120))


def test_encoders_quantise_relative_wheel_angles(sensors_settings, params):
    r, D = params.values["r"], params.values["D"]
    enc = Encoders(sensors_settings.encoders, r, D)
    x = np.array([0.0, 0.0, 0.2, 0.0, 0.37, 0.0, 0.05, 0.0])
    counts = enc.measure(x)
    per_count = 2 * math.pi / sensors_settings.encoders.counts_per_revolution
    phi = wheel_angles(x, r, D)
    assert np.all((counts * per_count <= phi) & (phi < (counts + 1) * per_count))
