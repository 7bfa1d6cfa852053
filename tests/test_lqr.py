"""The LQR baseline: its design with python-control, the check that the file's gains are that
design, and the generated law in closed loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.support import run_cli
from twip.params import DEFAULT_PARAMS_PATH, load_params
from twip.params.control import DEFAULT_CONTROL_PATH, LQR_GAIN_KEYS, load_control
from twip.simulation import CBackend, scenario_run, simulate
from twip.verify.lqr import design, lqr_check


def _with_lqr(control, **changes):
    return dataclasses.replace(control, gains=control.gains | {"lqr": control.gains["lqr"] | changes})


def test_the_shipped_gains_are_the_design_and_stable():
    check = lqr_check(load_params(), load_control())
    assert check.passed, check.summary
    assert check.numbers["largest_relative_gap"] < 1e-9      # pasted with 17 digits
    assert max(check.numbers["spectral_radius"].values()) < 1.0


@pytest.mark.parametrize("changes, expected", [
    ({"k_theta": -9.0}, "not the design"),                   # a stale or hand-edited gain
    ({"q_theta": 10.0}, "not the design"),                   # weights changed, gains not re-designed
    ({"k_theta": 10.0}, "unstable"),                         # the balance gain's sign flipped
])
def test_a_wrong_gain_fails_the_check(changes, expected):
    check = lqr_check(load_params(), _with_lqr(load_control(), **changes))
    assert not check.passed and expected in check.summary


def test_another_vehicle_makes_the_gains_stale():
    """A 50 % heavier body: the shipped gains are no longer the design (and the check says what to paste)."""
    params = load_params()
    heavy = dataclasses.replace(params, values=params.values | {"m": 3.0})
    check = lqr_check(heavy, load_control())
    assert not check.passed and "twip lqr" in check.summary
    assert any("k_theta = " in line for line in check.lines)


def test_design_is_the_discrete_riccati_solution():
    """K = (R + B' P B)^-1 B' P A with P the DARE's solution (scipy), per subsystem: 1e-8 relative
    (both are double Riccati solutions of a well-conditioned problem)."""
    import control
    from scipy.linalg import solve_discrete_are

    from twip.verify.lqr import FORWARD, YAW, _subsystems

    c = load_control()
    gains, eigenvalues = design("derived", load_params().vector(), c.gains["lqr"], c.dt)
    for (A, B, states, r_key), label in zip(_subsystems("derived", load_params().vector()), ("forward", "yaw")):
        d = control.c2d(control.ss(A, B, np.eye(len(A)), 0), c.dt)
        Q, R = np.diag([c.gains["lqr"][q] for _, q, _ in states]), np.array([[c.gains["lqr"][r_key]]])
        P = solve_discrete_are(d.A, d.B, Q, R)
        K = np.linalg.solve(R + d.B.T @ P @ d.B, d.B.T @ P @ d.A)
        assert [gains[k] for _, _, k in states] == pytest.approx(np.ravel(K), rel=1e-8)
        assert np.all(np.abs(eigenvalues[label]) < 1)
    assert set(gains) == set(LQR_GAIN_KEYS) and (FORWARD, YAW)


def test_twip_lqr_prints_the_shipped_section():
    """The printed design is the shipped file's gains, within the check's DESIGN_RTOL (another
    machine's Riccati solver may differ in the last digits, which the file need not follow)."""
    from twip.verify.lqr import DESIGN_RTOL

    out = run_cli("lqr").stdout
    printed = dict(line.split(" = ") for line in out.splitlines() if not line.startswith("#"))
    gains = load_control().gains["lqr"]
    assert set(printed) == set(LQR_GAIN_KEYS)
    for key in LQR_GAIN_KEYS:
        assert float(printed[key]) == pytest.approx(gains[key], rel=DESIGN_RTOL)


def test_lqr_write_redesigns_a_stale_file_in_place(tmp_path):
    """After a parameter change the gains are stale (the check fails); `twip lqr --write` rewrites
    exactly the six gain lines, keeps every comment and other line, and the check passes; a second
    call writes nothing. The body's mass does not enter the yaw subsystem at the upright (its
    inertia there is J_delta plus the wheels'), so J_delta changes too: with m alone the yaw gains
    differed only in their last bits, on some machines not at all."""
    from twip.verify.lqr import lqr_check

    control = tmp_path / "control.toml"
    control.write_text(DEFAULT_CONTROL_PATH.read_text().replace("[lqr]", "[lqr]   # the baseline's section"))
    params = tmp_path / "twip.toml"
    params.write_text(DEFAULT_PARAMS_PATH.read_text().replace("m = 2.0", "m = 2.5", 1)
                      .replace("J_delta = 0.002", "J_delta = 0.0025", 1))
    assert not lqr_check(load_params(params), load_control(control)).passed
    before = control.read_text().splitlines()
    command = ["lqr", "--write", "--params", str(params), "--control", str(control)]
    assert "rewrote" in run_cli(*command).stdout
    after = control.read_text().splitlines()
    changed = [b for b, a in zip(before, after) if b != a]
    assert len(before) == len(after) and [line.split(" = ")[0] for line in changed] == list(LQR_GAIN_KEYS)
    assert "[lqr]   # the baseline's section" in after
    assert lqr_check(load_params(params), load_control(control)).passed
    assert "up to date" in run_cli(*command).stdout


def test_section_rewrite_refuses_a_missing_key():
    from twip.params.control import with_section_values

    with pytest.raises(ValueError, match="k_theta"):
        with_section_values("[lqr]\nk_e_xv = 1.0\n", "lqr", {"k_e_xv": 2.0, "k_theta": 3.0})
    assert with_section_values("[a]\nk = 1 # c\n[lqr]\nk = 1  # kept\n", "lqr", {"k": 2.5}) == \
        "[a]\nk = 1 # c\n[lqr]\nk = 2.5  # kept\n"


def test_lqr_tracks_the_circle(host_build):
    """L-D on the circle, 10 s with the actuator limits on: no failure, the position error below
    1 cm at the end (the rate-limited approach from the start pose takes ~5 s)."""
    log = simulate(scenario_run("circle", "L-D", duration=10.0), CBackend("derived", host_build))
    assert not log.failed
    assert np.hypot(log.column("x_e")[-1], log.column("y_e")[-1]) < 0.01
