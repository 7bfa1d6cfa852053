"""`twip verify`'s checks that need no simulation: each passes on the shipped files and fails,
naming itself, on a wrong input written into a copy of the settings file a user edits."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.support import control_with, run_cli
from twip.params import ParamsError, load_params
from twip.params.control import load_control
from twip.params.scenarios import load_scenarios
from twip.simulation.loop.backends import generated_module
from twip.verify import backstepping, hierarchical, inner_loop, iosys, super_twisting
from twip.verify.verify_runs import VerifyInputs


def _inputs(control=None):
    return VerifyInputs(load_params(), load_control(control), load_scenarios())


@pytest.fixture(scope="module")
def shipped():
    return _inputs()


def test_linearization_matches_the_exact_jacobian(params):
    check = iosys.linearization_check(params.vector())
    assert check.passed, check.summary
    assert check.numbers["worst_relative_difference"] <= iosys.LINEARIZE_RTOL


def test_controller_iosys_steps_like_the_generated_function(shipped, params):
    code = generated_module("derived")
    system = iosys.controller_iosys("derived", "control_2s_b", shipped.gains(), params.vector())
    x, r = np.full(8, 0.05), np.array([0.1, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0])
    c = np.zeros(len(code.CONTROLLER_STATE))
    u, c_next, _ = code.control_2s_b(x, r, c, shipped.gains(), np.array(params.vector()))
    inputs = np.concatenate([x, r])
    assert np.allclose(system._rhs(0, c, inputs), c_next, rtol=0, atol=0)
    assert np.allclose(system.output(0, c, inputs), u, rtol=0, atol=0)
    assert system.dt == pytest.approx(1e-3)


def test_discrete_inner_loop_passes_the_shipped_laws_and_flags_the_printed_pid(shipped, tmp_path):
    """The shipped (filtered) PID and the sliding modes keep the discrete inner loop inside the unit
    circle; the PID's derivative as printed (a backward difference of the error) puts a mode at
    |z| ~ kd_omega g_1 = 234 and fails, naming both PID combinations."""
    check = inner_loop.inner_loop_check(shipped)
    assert check.passed and check.name == "inner-loop-discrete", check.summary
    for name in ("control_p_d", "control_p_b", "control_s_b", "control_2s_b", "control_stw_direct",
                 "control_rasmc_direct"):
        assert check.numbers[name]["spectral_radius"] <= 1 + inner_loop.UNIT_CIRCLE_MARGIN, name
    printed = inner_loop.inner_loop_check(_inputs(control_with(tmp_path, pid_form='"error_difference"')))
    assert not printed.passed
    assert "control_p_d" in printed.summary and "control_p_b" in printed.summary
    g_1 = 781.31  # g_1 at upright for Table 1: |z| ~ kd_omega g_1 = 234
    assert printed.numbers["control_p_d"]["spectral_radius"] == pytest.approx(0.3 * g_1, rel=0.01)


def test_the_discrete_loops_ultimate_sets(shipped, host_build):
    """The conclusion inner-loop-discrete tests for every loop, the sliding modes included (whose
    eigenvalues say only a necessary condition): back within the ultimate bound from theta(0) at
    rest. It passes on the shipped files and fails on a drive too weak to balance (0.01 N m per wheel:
    the loops fall)."""
    from twip.simulation.batch import make_backend

    backend = make_backend("c", "derived", host_build)
    check = inner_loop.inner_loop_check(shipped, backend=backend)
    assert check.passed, check.summary
    assert check.numbers["control_2s_b"]["switching_left_out"]
    assert not check.numbers["control_l_b"]["switching_left_out"]
    assert check.numbers["control_2s_b"]["ultimate"]["theta"] < inner_loop.ULTIMATE_BOUNDS["theta"]
    weak = VerifyInputs(load_params(), load_control().with_actuator(torque_limit=0.01), load_scenarios())
    fallen = inner_loop.inner_loop_check(weak, loops=("control_2s_b", "control_lqr_direct"), backend=backend)
    assert not fallen.passed
    assert "control_2s_b fails at" in fallen.summary and "control_lqr_direct fails at" in fallen.summary


def test_shipped_surfaces_review_figures(shipped):
    """The review's figures: zero dynamics -3.18 +- 6.01j and -0.42 (it said 6.02j: 6.0146),
    psi(0) ~ -482 changing sign at alpha ~ 9.16."""
    zero = hierarchical.zero_dynamics_check(shipped)
    assert zero.passed
    eig = sorted((complex(a, b) for a, b in zero.numbers["eigenvalues"]), key=lambda z: (z.real, z.imag))
    assert eig[0] == pytest.approx(complex(-3.1835, -6.0146), abs=1e-3)
    assert eig[2] == pytest.approx(-0.4233, abs=1e-3)
    psi = hierarchical.psi_check(shipped)
    assert psi.passed, psi.summary
    assert psi.numbers["psi_upright"] == pytest.approx(-482.38, abs=0.01)
    assert psi.numbers["crossing_alpha"] == pytest.approx(9.1608, abs=1e-3)


def test_shipped_gains_pass(shipped):
    for check in (super_twisting.gain_check(shipped), backstepping.dmlf_gain_check(shipped)):
        assert check.passed, check.summary


@pytest.mark.parametrize("changes, name", [
    ({"k_1": 2.0}, "super-twisting-gains"),            # k1 <= 2
    ({"k_2": 2.0}, "super-twisting-gains"),            # below the bound even for L = 0
    ({"k_3": 1.5}, "super-twisting-gains"),
    ({"alpha": 10.0}, "hierarchical-psi"),             # past the sign change of psi
    ({"alpha": 10.0}, "hierarchical-zero-dynamics"),
    ({"alpha": 9.0}, "hierarchical-psi"),              # psi(0) < 0 but changes sign at 0.3 rad
    ({"c_3": 0.1}, "hierarchical-zero-dynamics"),      # an unstable (c_2, c_3)
    ({"c_2": 3.0, "c_3": 1.0}, "hierarchical-zero-dynamics"),
    ({"k_delta": 0.0}, "dmlf-gains"),
    ({"k_y": 0.0}, "dmlf-gains"),
    ({"rasmc_form": '"printed"'}, "hierarchical-psi"),  # needs psi > 0; this vehicle's is < 0
])
def test_wrong_settings_fail_naming_the_check(tmp_path, changes, name):
    inputs = _inputs(control_with(tmp_path, **changes))
    checks = {c.name: c for c in (super_twisting.gain_check(inputs), hierarchical.psi_check(inputs),
                                  hierarchical.zero_dynamics_check(inputs), backstepping.dmlf_gain_check(inputs))}
    assert not checks[name].passed, checks[name].summary


def test_a_negative_dmlf_gain_is_refused_by_the_file_and_fails_the_check(tmp_path):
    """The gain file refuses negative gains (one line naming the key); built in code, the check fails."""
    with pytest.raises(ParamsError, match=r"key 'dmlf.k_x'"):
        load_control(control_with(tmp_path, k_x=-1.0))
    control = load_control()
    gains = {**control.gains, "dmlf": {**control.gains["dmlf"], "k_x": -1.0}}
    inputs = VerifyInputs(load_params(), dataclasses.replace(control, gains=gains), load_scenarios())
    assert not backstepping.dmlf_gain_check(inputs).passed


def test_cli_bad_gain_file_exits_2_with_one_line(tmp_path):
    bad = control_with(tmp_path, k_1='"five"')
    out = tmp_path / "out"
    result = run_cli("verify", "--control", str(bad), "--out", str(out))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "sliding.k_1" in result.stderr
    assert not out.exists()


def test_a_closed_loop_built_with_python_control_is_the_simulator():
    """controller_iosys and the RK4 plant joined by control.interconnect, simulated by
    control.input_output_response, give simulate's states bit for bit (the same generated NumPy
    code and RK4 in the same order) over 0.3 s of 2S-B on the circle (the wheels get the commanded
    torques here: the python-control plant has no DC motor model)."""
    import control

    from twip.simulation import NumpyBackend, scenario_run, simulate

    run = dataclasses.replace(scenario_run("circle", "2S-B", duration=0.3), log_period=1e-3, motor=None)
    system = iosys.closed_loop_iosys("derived", "control_2s_b", run.gains, run.nominal_parameters)
    times = np.arange(300) * 1e-3
    response = control.input_output_response(system, times, np.array([run.reference(t) for t in times]).T,
                                             np.concatenate([run.initial_state, np.zeros(system.nstates - 8)]))
    log = simulate(run, NumpyBackend("derived"))
    np.testing.assert_array_equal(response.outputs.T, log.state)
    assert system.dt == pytest.approx(1e-3) and system.ninputs == 7
