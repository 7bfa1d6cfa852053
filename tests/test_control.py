"""The control laws: generated code against the SymPy laws, the stability algebra, the trajectories,
and closed-loop behaviour (including a deliberately broken law that must fail the same check)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from tests.support import (
    DOUBLE_RTOL,
    SEEDS,
    CasadiBackend,
    numpy_function,
    random_controller_inputs,
    random_point,
    relative_error,
)
from twip.derivation import Model, control_laws
from twip.derivation.control_symbols import CONTROLLER_STATE, GAINS, REFERENCE
from twip.derivation.symbols import PARAMETERS, STATE
from twip.params.control import load_control
from twip.params.names import ControllerState, Diagnostic, Gain
from twip.params.scenarios import load_scenarios
from twip.simulation import CBackend, NumpyBackend, simulate, trajectory_run
from twip.simulation.loop.whole_run import WholeRunBackend
from twip.simulation.scenarios.trajectories import curve, hexagon_reference, smooth_reference, t
from twip.verify import lyapunov

#: A backward difference over the control period is divided by dt = 1e-3, which multiplies the
#: rounding of its two terms by 1e3: generated code against lambdify agrees to ~1e-13 there.
CONTROLLER_RTOL = 1e3 * DOUBLE_RTOL


def _random_controller_inputs(seed):
    state, _ = random_point(seed)
    return (state, *random_controller_inputs(seed))


#: Laws whose generated code is compared with SymPy's own evaluation (lambdify): every inner law and
#: outer law appears. (Every law of every model is pinned to its equation in test_law_equations.py;
#: the five of both models take 2 s.)
LAMBDIFIED = ("p_d", "s_d", "2s_b", "stw_direct", "l_b")


@pytest.fixture(scope="module")
def sympy_laws(models):
    args = (sp.Matrix(STATE), sp.Matrix(REFERENCE), sp.Matrix(CONTROLLER_STATE), sp.Matrix(GAINS),
            sp.Matrix(PARAMETERS))
    # one lambdify per law, its three parts together: their common subexpressions found once
    parts = ("u", "c_next", "log")
    return {(model, name): numpy_function(args, [models[model][f"control_{name}:{part}"] for part in parts])
            for model in models for name in LAMBDIFIED}


@pytest.mark.parametrize("name", LAMBDIFIED)
@pytest.mark.parametrize("seed", SEEDS)
def test_generated_controllers_equal_the_sympy_laws(model_name, name, seed, sympy_laws, params):
    state, r, c, k = _random_controller_inputs(seed)
    p = np.array(params.vector())
    generated = NumpyBackend(model_name).controller(f"control_{name}")(state, r, c, k, p)
    exact = sympy_laws[(model_name, name)](state, r, c, k, p)
    for part, ours, value in zip(("u", "c_next", "log"), generated, exact):
        assert relative_error(ours, np.ravel(value)) <= CONTROLLER_RTOL, part


def test_first_step_initialises_the_integrators(params):
    """With c = 0 (started = 0) the inner-loop references start at the measured heading and
    position and every difference term is zero."""
    code = NumpyBackend("derived")
    state, r, _, k = _random_controller_inputs(0)
    _, c_next, diag = code.controller("control_2s_b")(state, r, np.zeros(len(CONTROLLER_STATE)), k,
                                                     np.array(params.vector()))
    v_d, omega_d = diag[Diagnostic.v_d], diag[Diagnostic.omega_d]
    dt = k[Gain.dt]
    # e_delta = delta - delta_d and e_xv = x_v - x_vd start at 0 (delta_d(0) = delta, x_vd(0) = x_v)
    assert c_next[ControllerState.e_delta] == pytest.approx(dt * (state[3] - omega_d), rel=1e-12, abs=1e-15)
    assert c_next[ControllerState.e_xv] == pytest.approx(dt * (state[5] - v_d), rel=1e-12, abs=1e-15)
    assert c_next[ControllerState.started] == 1.0
    # sigma starts at zero (z_aux(0) = -z(0)), eq. (24)
    assert diag[Diagnostic.sigma_1] == pytest.approx(0.0, abs=1e-12)
    assert diag[Diagnostic.sigma_2] == pytest.approx(0.0, abs=1e-12)


def test_theorem_5_algebra():
    """V_dot of (38) under (37) is (40) exactly when omega = omega_d (the ideal inner loop)."""
    residual = lyapunov.backstepping_residual() - lyapunov.backstepping_inner_loop_term()
    assert sp.simplify(residual) == 0


def test_dmlf_lyapunov_rate_is_negative_semidefinite():
    V_dot, expected = lyapunov.dmlf_lyapunov_rate()
    assert sp.simplify(V_dot - expected) == 0


def test_super_twisting_gain_conditions_of_table_3():
    """Theorems 1 and 2: Table 3's gains admit disturbance-rate bounds L of about 7 and 11."""
    assert lyapunov.super_twisting_lipschitz_bound(5, 12) == pytest.approx(math.sqrt(595 / 12))
    assert lyapunov.super_twisting_lipschitz_bound(10, 15) == pytest.approx(math.sqrt(3800 / 32))
    assert lyapunov.super_twisting_lipschitz_bound(5, 1) == 0.0
    assert math.isnan(lyapunov.super_twisting_lipschitz_bound(2, 12))


@pytest.mark.parametrize("kind, shape", [("circle", {"radius": 1.0, "v_r": 0.5}),
                                         ("trifolium", {"rho": 5.0, "w": 0.05})])
def test_smooth_references_are_the_curve_s_derivatives(kind, shape):
    """v_r, delta_r, omega_r against central differences of the curve (step 1e-4 s: truncation
    ~1e-8, rounding ~1e-12, so 1e-6 relative holds with margin)."""
    ref = smooth_reference(kind, shape)
    position = sp.lambdify(t, curve(kind, shape), "numpy")
    h = 1e-4
    for time in np.linspace(0.3, 60.0, 17):
        (x0, y0), (x1, y1) = position(time - h), position(time + h)
        vx, vy = (x1 - x0) / (2 * h), (y1 - y0) / (2 * h)
        x_r, y_r, delta_r, v_r, omega_r = ref(time)[:5]
        assert (x_r, y_r) == pytest.approx(position(time), rel=1e-12, abs=1e-12)
        assert v_r == pytest.approx(math.hypot(vx, vy), rel=1e-6)
        assert math.remainder(delta_r - math.atan2(vy, vx), 2 * math.pi) == pytest.approx(0, abs=1e-6)
        delta_before, delta_after = ref(time - h)[2], ref(time + h)[2]
        assert omega_r == pytest.approx(math.remainder(delta_after - delta_before, 2 * math.pi) / (2 * h),
                                        rel=1e-5, abs=1e-7)


def test_hexagon_reference():
    ref = hexagon_reference(4.0, 0.5)
    assert ref(0.0)[:2] == pytest.approx([4.0, 0.0])
    assert ref(8.0)[:2] == pytest.approx([2.0, 4.0 * math.sin(math.pi / 3)])
    assert ref(48.0)[:2] == pytest.approx([4.0, 0.0])   # one lap
    assert ref(4.0)[2] == pytest.approx(2 * math.pi / 3) and ref(12.0)[2] == pytest.approx(math.pi)
    assert ref(30.0)[3:5] == pytest.approx([0.5, 0.0])


# --- closed loop --------------------------------------------------------------------------------

#: Bounds for 2S-B on the circle, from our own run (derived model, shipped files, 1 kHz, 20 s): the
#: peak tilt was 0.66 rad (the first swing while the vehicle turns towards the circle) and the
#: position error over the last 5 s stayed below 1e-4 m (9.9e-5). The bounds leave margin for small
#: edits of gains or parameters: tilt below 1.0 rad (50 %), final position error below 1e-3 m (10x).
PEAK_TILT_BOUND = 1.0
FINAL_POSITION_ERROR_BOUND = 1e-3
CIRCLE_SECONDS = 20.0
#: The per-step comparisons (NumPy against C): long enough for the sliding modes' sign() to switch
#: thousands of times, short enough to step from Python in the fast tier.
STEPPED_SECONDS = 3.0


def _circle_run(params, seconds=CIRCLE_SECONDS):
    scenarios = load_scenarios()
    return trajectory_run(scenarios.trajectories["circle"], "control_2s_b", load_control().vector(),
                          params, scenarios, seconds)


def tracks_the_circle(log) -> tuple[bool, str]:
    """The closed-loop acceptance check: upright throughout, position error small at the end."""
    if log.failed:
        return False, f"diverged at {log.failed_at:.3f} s"
    peak = np.abs(log.column("theta")).max()
    last = log.time > log.time[-1] - 5.0
    error = np.hypot(log.column("x_e"), log.column("y_e"))[last].max()
    ok = bool(peak < PEAK_TILT_BOUND and error < FINAL_POSITION_ERROR_BOUND)
    return ok, f"peak |theta| {peak:.3g} rad, position error over the last 5 s {error:.3g} m"


@pytest.fixture(scope="module")
def circle_log(params, host_build):
    """20 s of 2S-B on the circle as a whole run in C (the per-step loop's log, bit for bit:
    tests/test_whole_run.py)."""
    return simulate(_circle_run(params), WholeRunBackend("derived", host_build))


@pytest.fixture(scope="module")
def numpy_circle_log(params):
    """The first seconds of the same run on the generated NumPy code, stepped from Python."""
    return simulate(_circle_run(params, STEPPED_SECONDS), NumpyBackend("derived"))


@pytest.mark.cc
def test_2s_b_tracks_the_circle(circle_log):
    ok, why = tracks_the_circle(circle_log)
    assert ok, why


def test_a_broken_law_fails_the_same_check(models, params, monkeypatch):
    """Flip the sign of the super-twisting term, -k |s|^(1/2) sign(s) -> +k |s|^(1/2) sign(s),
    in both inner loops of 2S-B: the closed-loop check above must reject it."""
    original = control_laws._super_twisting
    monkeypatch.setattr(control_laws, "_super_twisting", lambda s, k: -original(s, k))
    derived = models["derived"]
    broken = control_laws.control_law(derived["f"], derived["g"], "rasmc", "backstepping")
    expressions = dict(derived.expressions) | {f"control_2s_b:{part}": value for part, value in
                                               {"u": broken["u"], "c_next": broken["c_next"],
                                                "log": broken["log"]}.items()}
    backend = CasadiBackend(Model("derived", expressions), NumpyBackend("derived"))
    ok, why = tracks_the_circle(simulate(_circle_run(params), backend))
    assert not ok, f"the broken law passed: {why}"


@pytest.mark.cc
def test_c_and_numpy_backends_give_the_same_run(params, host_build, numpy_circle_log, circle_log):
    """Both evaluate the same instruction list in IEEE double; over 3 s of closed loop with
    sign() switching, trajectories stay within 1e-9 (seen: bit-identical), and the whole run's
    first 3 s are the same."""
    c_log = simulate(_circle_run(params, STEPPED_SECONDS), CBackend("derived", host_build))
    assert relative_error(c_log.state, numpy_circle_log.state) <= 1e-9
    n = len(numpy_circle_log.time)
    assert relative_error(circle_log.state[:n], numpy_circle_log.state) <= 1e-9


def test_log_round_trips_through_npz(numpy_circle_log, tmp_path):
    path = numpy_circle_log.save(tmp_path / "runs" / "circle.npz")
    data = np.load(path)
    assert list(data["state_names"]) == list(numpy_circle_log.names["state"])
    assert np.array_equal(data["state"], numpy_circle_log.state)
    assert math.isnan(float(data["failed_at"]))
    assert not list(tmp_path.glob("runs/.*"))  # no temporary left behind


@pytest.mark.cc
def test_float32_controller_tracks_the_circle_like_double(params, host_build, circle_log):
    """The MCU's float32 controller code in the loop (plant in double): it passes the same
    acceptance check, and its tilt stays within 1e-3 rad of the double run. (float32 rounding of
    the 1 ms backward differences, ~6e-8 / 1e-3 relative, perturbs the sliding-mode switching;
    seen: 5e-5 rad.)"""
    log = simulate(_circle_run(params), WholeRunBackend("derived", host_build, single=True))
    ok, why = tracks_the_circle(log)
    assert ok, why
    assert np.abs(log.column("theta") - circle_log.column("theta")).max() < 1e-3


# --- PID forms ----------------------------------------------------------------------------------

def _pid_step(form, n_filter=2.0, seed=0):
    """One started P-D step of the derived model with the shipped gains in `form`, its reference
    rates by backward differences and no torque limit, motor line or v_d limit (the forms'
    arithmetic is under test)."""
    from twip.simulation import NumpyBackend

    backend = NumpyBackend("derived")
    control = load_control().with_pid_form(form).with_reference_rates("difference").with_actuator(
        torque_limit=0.0, stall_torque=0.0, v_d_limit=0.0)
    k = control.vector()
    k[Gain.n_filter] = n_filter
    state, r, c, _ = _random_controller_inputs(seed)
    p = np.array(load_params_table_1())
    u, c_next, diag = backend.controller("control_p_d")(state, r, c, k, p)
    return backend, state, r, c, k, p, u, c_next, diag


def load_params_table_1():
    from tests.support import TABLE_1
    from twip.params import PARAMETER_NAMES

    return [TABLE_1[name] for name in PARAMETER_NAMES]


def test_implicit_pid_solves_its_algebraic_loop():
    """tau_omega = -(kp e + ki I + kd e_dot) with e_dot = f1 + g1 tau_omega - omega_d_dot of (7),
    and tau_v likewise with (8): the implicit form's torques satisfy the continuous laws exactly
    (double rounding through divisions by 1 + kd g ~ 1e2: 1e-9 relative)."""
    backend, state, r, c, k, p, u, c_next, diag = _pid_step("implicit")
    code, gain = backend.code, dict(zip(backend.code.GAINS, k))
    f, g = code.fg(state, p)
    cs = dict(zip(code.CONTROLLER_STATE, c))
    d = dict(zip(code.DIAGNOSTICS, diag))
    omega_d_dot = (d["omega_d"] - cs["omega_d_prev"]) / gain["dt"]
    v_d_dot = (d["v_d"] - cs["v_d_prev"]) / gain["dt"]
    tau_omega, tau_v = d["tau_omega"], d["tau_v"]
    e_omega_dot = f[0] + g[0] * tau_omega - omega_d_dot
    e_v_dot = f[1] + g[1] * tau_v - v_d_dot
    theta, theta_dot = state[6], state[7]
    expected_omega = -(gain["kp_omega"] * d["e_omega"] + gain["ki_omega"] * cs["i_omega"]
                       + gain["kd_omega"] * e_omega_dot)
    expected_v = (gain["kp_theta"] * theta + gain["ki_theta"] * cs["i_theta"] + gain["kd_theta"] * theta_dot
                  + gain["kp_v"] * d["e_v"] + gain["ki_v"] * cs["i_v"] + gain["kd_v"] * e_v_dot)
    assert tau_omega == pytest.approx(expected_omega, rel=1e-9)
    assert tau_v == pytest.approx(expected_v, rel=1e-9)


def test_filtered_pid_tends_to_the_error_difference_for_a_fast_filter():
    """With N dt >> 1 the filter D_k = (D_{k-1} + N (e_k - e_{k-1})) / (1 + N dt) is the backward
    difference up to 1/(N dt) (here 1e-9 relative), and it holds its state in d_omega, d_v."""
    *_, u_filtered, c_filtered, _ = _pid_step("filtered", n_filter=1e12)
    *_, u_difference, _, _ = _pid_step("error_difference")
    assert u_filtered == pytest.approx(u_difference, rel=1e-6)
    assert c_filtered[ControllerState.d_omega] != 0.0


def test_pid_forms_differ():
    torques = {form: _pid_step(form)[6] for form in ("error_difference", "on_measurement", "filtered", "implicit")}
    values = list(torques.values())
    assert all(np.abs(a - b).max() > 1e-6 for i, a in enumerate(values) for b in values[i + 1:])
