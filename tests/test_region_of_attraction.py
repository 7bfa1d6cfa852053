"""The region of attraction of `twip verify` (verify/region_of_attraction.py): the samples' runs
(whole runs in C) end as `simulate`'s per-step loop ends them, the sampled Lyapunov estimate of the
LQR inner loop (no counterexample found by a random and a local search) is not empty and lies inside
the sampled converging set, a counterexample the local search finds lowers it, wrong settings fail the check
naming the controller, and one seed gives one result. Short runs and few samples, so that the
module takes a few seconds; `make verify` runs the real counts."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.support import control_with
from twip.params import load_params
from twip.params.control import load_control
from twip.params.scenarios import load_scenarios
from twip.simulation import NumpyBackend, simulate
from twip.simulation.loop.whole_run import WholeRunBackend
from twip.verify import region_of_attraction as roa
from twip.verify.verify_runs import VerifyInputs

#: Samples per family: enough that some fall inside the Lyapunov estimate's slice (10 of the 64 of the LQR
#: here), few enough for a test.
SAMPLES = 32
#: Inner-loop runs of the containment test [s]: the samples of this seed inside the estimate's slice
#: are within `roa.TOLERANCES` by 1.5 s (the slowest near-rest sample, at 0.7 rad, needs 2.5 s, so
#: the sampled tilt estimate is lower than the report's, still above the configured 0.1 rad).
SECONDS = 1.5
#: Certificate points (directions, radii, validation): a tenth of the report's. Coarser radii give a
#: slightly larger c (858 against 815), still inside the sampled set, as the test checks.
DENSITY = (200, 20, 2000)
#: The whole runs in C against `simulate` on the generated NumPy code: the same operations, but
#: NumPy's and libm's transcendental functions may round an ulp apart, which 200 periods of these
#: smooth loops (no sign()) keep far below 1e-9.
BATCH_ATOL = 1e-9


@pytest.fixture(scope="module")
def inputs():
    return VerifyInputs(load_params(), load_control(), load_scenarios())


@pytest.fixture(scope="module")
def build_dir(host_build):
    return host_build


@pytest.fixture(scope="module")
def check(build_dir):
    def run(inputs, **overrides):
        settings = dict(samples=SAMPLES, workers=1, controllers=(roa.CERTIFIED,), durations={"inner": SECONDS},
                        certificate_samples=DENSITY, build_dir=build_dir)
        return roa.region_check(inputs, **(settings | overrides))
    return run


@pytest.fixture(scope="module")
def shipped(inputs, check):
    return check(inputs)


@pytest.mark.parametrize("controller, family, motor", [
    ("control_l_b", "offsets", "torque"), ("control_lqr_direct", "wide", "dc"), ("control_2s_b", "offsets", "torque")])
def test_the_batch_is_simulate(inputs, controller, family, motor, build_dir):
    """Every sample of a batch ends where `simulate` ends it: same failure time and reason, and for
    the smooth laws the same state. 2S-B's sign() may turn an ulp into a switch, so there only the
    outcome is compared."""
    scenarios = dataclasses.replace(inputs.scenarios, motor=motor)
    settings = dataclasses.replace(inputs, scenarios=scenarios)
    chosen = next(f for f in roa.families(0.7297) if f.name == family)
    run = roa._template(settings, chosen, controller, {"inner": 0.2, "full": 0.2})
    whole = WholeRunBackend("derived", build_dir)
    samples = np.array([[0.1, 0.0, 0.0, 0.0, 0.0], [-0.3, 0.8, 0.1, -0.1, 0.2],       # running on
                        [0.7, 15.0, 0.0, 0.0, 0.0], [0.4, -12.0, 0.2, 0.2, 0.4]])    # a fall within 2 ms, ...
    x0 = roa.initial_states(run, samples)
    batch = roa.simulate_samples(run, x0, whole)
    assert any(batch.failure) and not all(batch.failure)
    dt = inputs.control.dt
    for i, state in enumerate(x0):
        log = simulate(dataclasses.replace(run, initial_state=state, duration=run.duration + dt, log_period=dt),
                       NumpyBackend("derived"))
        if batch.failure[i] is None:
            assert not log.failed
            if controller != "control_2s_b":
                np.testing.assert_allclose(batch.final_state[i], log.state[-1], rtol=0, atol=BATCH_ATOL)
        else:
            assert (batch.failure[i], batch.failed_at[i]) == (log.failure, pytest.approx(log.failed_at, abs=dt / 2))


def test_shipped_files_pass_and_the_lyapunov_estimate_lies_inside_the_sampled_one(shipped):
    cert = shipped.numbers["certificate"]
    assert shipped.passed, shipped.summary
    assert cert["c"] > 0 and cert["reason"] is None
    assert cert["tilt_at_rest"] > load_scenarios().initial_theta
    assert cert["validation_failures"] == 0 and cert["saturated_periods_bound"] * load_control().dt <= 1.0
    assert cert["samples_inside"] >= 5, "too few samples in the estimate's slice for the test to mean anything"
    # at this coarse density the local search finds points near the rays' level where V rises (V ~ 450-480
    # of 482) and lowers c below them: what the random search alone would have missed
    assert cert["local_points"] > 0 and cert["c"] < cert["caps"]["V decrease"]
    assert cert["samples_inside_not_converged"] == 0
    near = shipped.numbers["families"]["near rest"][roa.CERTIFIED]["estimates"][-1]
    assert cert["tilt_at_rest"] <= near["tilt"]


def test_an_initial_tilt_far_outside_fails(inputs, shipped, check):
    """theta(0) = 1.2 rad (beyond the 0.73 rad fall angle): outside both sets, named."""
    bad = dataclasses.replace(inputs, scenarios=dataclasses.replace(inputs.scenarios, initial_theta=1.2))
    result = check(bad)
    assert not result.passed
    assert "control_lqr_direct: theta(0) = 1.2 outside the sampled converging set" in result.summary
    assert "outside the sampled Lyapunov estimate" in result.summary
    assert result.numbers["certificate"]["c"] == shipped.numbers["certificate"]["c"]   # the set did not change


def test_a_flipped_balance_gain_fails(tmp_path, inputs, check):
    """k_theta of [lqr] with its sign flipped: the tilt is fed back the wrong way, the linearized loop
    is unstable (no Lyapunov estimate) and every sampled run falls."""
    k_theta = inputs.control.gains["lqr"]["k_theta"]
    bad = VerifyInputs(inputs.params, load_control(control_with(tmp_path, k_theta=-k_theta)), inputs.scenarios)
    result = check(bad, durations={"inner": 0.5})
    assert not result.passed
    assert "control_lqr_direct: no Lyapunov estimate (the linearized period map is unstable" in result.summary
    assert "control_lqr_direct: theta(0) = 0.1 outside the sampled converging set" in result.summary
    assert result.numbers["families"]["near rest"][roa.CERTIFIED]["outcomes"].get("converged", 0) == 0


def test_the_same_seed_gives_the_same_result(inputs, build_dir):
    def once(seed):
        regions = roa.sampled_regions(inputs, 8, seed, workers=1, controllers=(roa.CERTIFIED,),
                                      durations={"inner": 0.2}, build_dir=build_dir)
        return regions, roa.certificate(inputs, seed, 100, 10, 500)

    (first, c1), (again, c2), (other, _) = once(3), once(3), once(4)
    for key in first:
        assert np.array_equal(first[key].samples, again[key].samples) and first[key].labels == again[key].labels
        assert first[key].estimates == again[key].estimates
        assert not np.array_equal(first[key].samples, other[key].samples)
    assert (c1.c, c1.saturated_periods) == (c2.c, c2.saturated_periods) and np.array_equal(c1.P, c2.P)


def test_the_first_samples_of_a_larger_draw_are_the_smaller_draw():
    """The estimates at n = N/4, N/2 are those of a run with N/4, N/2 samples."""
    box = roa.Box(0.7, 1.0, 0.3, 0.5)
    assert np.array_equal(box.sample(np.random.default_rng(5), 40)[:10], box.sample(np.random.default_rng(5), 10))


def test_wilson_interval_and_bound_estimate():
    # Wilson 95 % for 0 of 10 is [0, 0.2775] and for 10 of 10 [0.7225, 1] (z^2 / (n + z^2)).
    assert roa.wilson(0, 10) == (0.0, pytest.approx(0.27753, abs=1e-5))
    assert roa.wilson(10, 10) == (pytest.approx(0.72247, abs=1e-5), pytest.approx(1.0, abs=1e-12))
    values = np.array([0.05, -0.2, 0.3, -0.1, 0.5])
    assert roa.bound_estimate(values, np.array([True, True, False, True, True]), 0.7) == (0.2, 0.3)
    assert roa.bound_estimate(values, np.ones(5, bool), 0.7) == (0.5, 0.7)
    assert roa.bound_estimate(values, np.zeros(5, bool), 0.7) == (0.0, 0.05)


def test_bad_arguments_are_refused(inputs):
    with pytest.raises(ValueError, match="samples must be an integer >= 1"):
        roa.sampled_regions(inputs, 0)
    with pytest.raises(ValueError, match="unknown controllers"):
        roa.sampled_regions(inputs, 4, controllers=("control_p_d",))


def test_the_local_search_lowers_the_level_below_a_counterexample():
    """A period map under which V rises at one point inside the set (a pocket the rays can miss): the
    local search, started next to it, climbs into it and lowers c below its V; with no pocket, c
    stays."""
    P, L = np.eye(4), np.eye(4)
    pocket = np.array([0.0, 0.0, 0.5, 0.0])

    def evaluate(z):   # V falls by 10 % everywhere but within 0.1 of the pocket, where it rises
        v = np.einsum("im,im->m", z, z)
        near = np.linalg.norm(z - pocket[:, None], axis=0) < 0.1
        return v, np.where(near, -0.01 * v, 0.1 * v), np.zeros(len(v), bool), 0.0

    rng = np.random.default_rng(3)
    start = pocket[:, None] + np.array([[0.0, 0.0, 0.13, 0.0]]).T   # 0.13 from the pocket, outside it
    V, drop, _, _ = evaluate(start)
    c, evaluated, failures = roa._local_search(evaluate, P, L, start, V, drop, 1.0, rng)
    assert failures > 0 and c < 1.0 and evaluated > 0
    flat = lambda z: (np.einsum("im,im->m", z, z), 0.1 * np.einsum("im,im->m", z, z), None, 0.0)  # noqa: E731
    assert roa._local_search(flat, P, L, start, V, 0.1 * V, 1.0, rng)[0] == 1.0
