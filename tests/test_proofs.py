"""The proofs' re-checks on the shipped certificates (certificates/): the SOS certificate's cells hold
and a corrupted one fails (a changed Gram entry, a raised level, a changed P, other parameters or
gains); the Theorems 1-2 result is for these inputs and its counterexample holds. The fast tier checks
a few cells; the whole certificate is checked in `make verify` and in test_proofs_slow.py."""

from __future__ import annotations

import copy
import dataclasses
import json
from fractions import Fraction

import pytest

from twip.verify.proofs import check, report
from twip.verify.proofs.lyapunov import verify_inputs
from twip.verify.proofs.model import current_inputs

pytestmark = pytest.mark.skipif(not report.LQR_REGION.exists(), reason="no shipped certificate")


@pytest.fixture(scope="module")
def shipped():
    return check.load(report.LQR_REGION)


@pytest.fixture(scope="module")
def inputs():
    return current_inputs()


def _lin_cell(data) -> int:
    return next(i for i, c in enumerate(data["cells"]) if c["piece"] == "lin" and Fraction(c["interval"][0]) > 0)


def test_a_shipped_cell_holds(shipped, inputs):
    r = check.check(copy.deepcopy(shipped), inputs=inputs, only=[_lin_cell(shipped)])
    assert r.ok and r.partial, r.problems
    assert r.level > 400 and "partial" in r.summary()


def test_a_changed_gram_entry_fails(shipped, inputs):
    bad = copy.deepcopy(shipped)
    i = _lin_cell(bad)
    M = bad["cells"][i]["grams"]["sigma0"][0]
    M[0][0] = str(Fraction(M[0][0]) * (1 + Fraction(1, 10**6)))
    r = check.check(bad, inputs=inputs, only=[i])
    assert not r.ok and any("identity" in p for p in r.problems)


def test_an_understated_error_bound_fails(shipped, inputs):
    bad = copy.deepcopy(shipped)
    i = _lin_cell(bad)
    term = max(bad["cells"][i]["setup"]["approx"]["terms"], key=lambda t: Fraction(t["eps"]))
    term["eps"] = str(Fraction(term["eps"]) / 2)
    r = check.check(bad, inputs=inputs, only=[i])
    assert not r.ok and any("rigorous bound" in p for p in r.problems)


def test_a_raised_level_fails(shipped, inputs):
    bad = copy.deepcopy(shipped)
    bad["level"] = str(Fraction(bad["level"]) + 1)
    r = check.check(bad, inputs=inputs, only=[])
    assert not r.ok and any("level" in p for p in r.problems)
    assert any("make proofs" in p for p in r.problems)


def test_a_changed_P_fails(shipped, inputs):
    bad = copy.deepcopy(shipped)
    bad["P"][2][2] = str(Fraction(bad["P"][2][2]) * (1 + Fraction(1, 10**4)))
    r = check.check(bad, inputs=inputs, only=[])
    assert not r.ok


def test_other_parameters_make_it_stale(shipped, inputs):
    heavy = dataclasses.replace(inputs, params={**inputs.params, "m": Fraction(3)})
    r = check.check(copy.deepcopy(shipped), inputs=heavy)
    assert not r.ok and r.stale and any("params.m" in p for p in r.problems)
    assert any("make proofs" in p for p in r.problems)


def test_other_gains_make_it_stale(shipped, inputs):
    other = dataclasses.replace(inputs, gains={**inputs.gains, "k_theta": inputs.gains["k_theta"] * Fraction(11, 10)})
    r = check.check(copy.deepcopy(shipped), inputs=other)
    assert not r.ok and any("k_theta" in p for p in r.problems)


def test_another_torque_limit_makes_it_stale(shipped, inputs):
    other = dataclasses.replace(inputs, torque_limit=Fraction(1))
    assert not check.check(copy.deepcopy(shipped), inputs=other).ok


def test_edited_recorded_inputs_fail(shipped, inputs):
    bad = copy.deepcopy(shipped)
    bad["inputs"]["params"]["m"] = "3"
    assert not check.check(bad, inputs=inputs, only=[]).ok


def test_theorems12_counterexamples_hold_and_a_moved_one_fails():
    from twip.verify.proofs.theorems12 import recheck
    if not report.THEOREMS12.exists():
        pytest.skip("no shipped Theorems 1-2 result")
    data = json.loads(report.THEOREMS12.read_text())
    refuted = [k for k, v in data["loops"].items() if v["verdict"] == "REFUTED"]
    if not refuted:
        pytest.skip("no counterexample shipped")
    quick = copy.deepcopy(data)
    quick["largest_mass_error"] = {k: 0.0 for k in quick["largest_mass_error"]}   # the B&B is the slow tier's
    problems, _ = recheck(verify_inputs(), quick)
    assert not problems
    moved = copy.deepcopy(quick)
    ce = moved["loops"][refuted[0]]["counterexample"]
    ce["point"] = {k: 0.0 for k in ce["point"]}      # at rest the rate is 0
    problems, _ = recheck(verify_inputs(), moved)
    assert problems


def test_a_refutation_that_re_checks_reads_refuted_not_pass(tmp_path):
    """The check passes (its stored result re-checks) but its verdict is the result's word, and the
    report does not count it among the checks that pass; a moved counterexample is a FAIL."""
    from twip.verify.check import Check
    from twip.verify.verify_report import _markdown
    if not report.THEOREMS12.exists():
        pytest.skip("no shipped Theorems 1-2 result")
    data = json.loads(report.THEOREMS12.read_text())
    if "REFUTED" not in {v["verdict"] for v in data["loops"].values()}:
        pytest.skip("no counterexample shipped")
    data["largest_mass_error"] = {k: 0.0 for k in data["largest_mass_error"]}   # the B&B is the slow tier's
    stored = tmp_path / "theorems12.json"
    stored.write_text(json.dumps(data))
    refuted = report.theorems12_check(verify_inputs(), stored)
    assert refuted.passed and not refuted.holds and refuted.verdict == "REFUTED, re-checked"
    holds = Check("model", "a check that holds", True, "fine")
    text = _markdown(verify_inputs(), [holds, refuted])
    assert "**1 of 2 checks pass**; re-checked, and not a pass: proofs-theorems-1-2 (REFUTED, re-checked)" in text
    assert "| hypothesis | REFUTED, re-checked |" in text
    # an undecided loop's bound is over the sub-boxes proven: never a bare "sup |d_dot| <= 0"
    if "UNDECIDED" in {v["verdict"] for v in data["loops"].values()}:
        assert "UNDECIDED after" in text and "on the sub-boxes proven, the rest neither proven nor refuted" in text
    loop = next(k for k, v in data["loops"].items() if v["verdict"] == "REFUTED")
    data["loops"][loop]["counterexample"]["point"] = {k: 0.0 for k in data["loops"][loop]["counterexample"]["point"]}
    stored.write_text(json.dumps(data))
    assert report.theorems12_check(verify_inputs(), stored).verdict == "FAIL"


def test_theorems12_other_gains_are_stale():
    from twip.verify.proofs.theorems12 import recheck
    if not report.THEOREMS12.exists():
        pytest.skip("no shipped Theorems 1-2 result")
    data = json.loads(report.THEOREMS12.read_text())
    data["inputs"]["sliding"]["k_2"] = 99.0
    problems, _ = recheck(verify_inputs(), data)
    assert problems and "stale" in problems[0]


@pytest.fixture(scope="module")
def P(shipped):
    import numpy as np
    return np.array([[float(Fraction(x)) for x in row] for row in shipped["P"]])


def test_the_branch_and_bound_proves_a_small_level(P):
    from twip.verify.proofs import bnb
    r = bnb.certify(verify_inputs(), P, 0.05, 0.01, max_boxes=20_000)
    assert r["proven"] and r["ball_ok"] and r["open_boxes"] == 0


def test_the_branch_and_bound_refuses_a_V_that_does_not_decrease(P):
    import numpy as np

    from twip.verify.proofs import bnb
    wrong = np.diag(np.diag(P))       # not a Lyapunov function of the loop: V rises somewhere near rest
    r = bnb.certify(verify_inputs(), wrong, 0.05, 0.01, max_boxes=5_000)
    assert not r["proven"]


def test_a_stale_branch_and_bound_certificate_fails(monkeypatch, tmp_path):
    if not report.BNB_REGION.exists():
        pytest.skip("no shipped branch-and-bound certificate")
    data = json.loads(report.BNB_REGION.read_text())
    data["inputs_sha256"] = "0" * 64
    path = tmp_path / "bnb.json"
    path.write_text(json.dumps(data))
    c = report.bnb_check(verify_inputs(), path)
    assert not c.passed and "make proofs" in c.summary


def test_the_branch_and_bound_map_is_the_simulators_step(P):
    """F of the branch and bound is one period of the closed loop as the simulator runs it: the
    law's torques and its own update of the position integrator e_xv (not the plant's x_v, which the
    law no longer reads), then RK4. Tolerance: the interval enclosure of a float point is a few ulps
    wide; 1e-12 relative to the states' size (about 0.1) is far above that and far below any model
    difference (the Euler against the exact integral of v differs by dt^2/2 a ~ 1e-7 m)."""
    import numpy as np

    from twip.params.names import ControllerState, Reference, State
    from twip.simulation.loop.backends import generated_module
    from twip.simulation.loop.closed_loop import rk4
    from twip.verify.proofs import bnb

    inputs = verify_inputs()
    F = bnb.PeriodMap(inputs, P)
    code = generated_module("derived")
    z = np.random.default_rng(5).uniform(-0.02, 0.02, (4, 6))
    x = np.zeros((len(State), 6))
    x[F.forward] = z
    c = np.zeros((len(ControllerState), 6))
    c[ControllerState.started], c[ControllerState.e_xv] = 1.0, z[0]
    u, c_next, _ = (np.asarray(a, dtype=float) for a in code.control_lqr_direct(
        x, np.zeros((len(Reference), 6)), c, F.k[:, None].repeat(6, 1), F.p[:, None].repeat(6, 1)))
    for _ in range(F.substeps):
        x = np.asarray(rk4(code.xdot, x, u, F.p[:, None].repeat(6, 1), F.h), dtype=float)
    expected = np.vstack([c_next[ControllerState.e_xv], x[F.forward][1:]])
    lo, hi = F.centre(z)
    assert np.all(lo <= expected + 1e-12) and np.all(expected - 1e-12 <= hi)
    assert not np.allclose(expected[0], x[State.x_v], rtol=0, atol=1e-12)   # the two integrals differ
