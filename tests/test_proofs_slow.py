"""The slow tier of the proofs: the whole shipped certificate re-checked (PROVEN), a small one solved
and re-checked, and the re-check in its own process importing no SDP solver."""

from __future__ import annotations

import subprocess
import sys

import pytest

from twip.verify.proofs import check, report

pytestmark = pytest.mark.slow


def test_the_shipped_certificate_is_proven():
    r = check.check(report.LQR_REGION)
    assert r.ok and not r.partial, r.problems


def test_a_small_certificate_is_solved_and_rechecked():
    pytest.importorskip("cvxpy")
    from twip.verify.proofs import certify
    data, _ = certify.certificate(certify.Config(c_lo=150.0, c_hi=200.0, tol=50.0, c_ref=200.0),
                                  say=lambda *_: None)
    r = check.check(data, exact=True)
    assert r.ok, r.problems


def test_the_recheck_imports_no_solver():
    code = ("import sys; from twip.verify.proofs import check, report; r = check.check(report.LQR_REGION, only=[0]); "
            "bad = [m for m in ('cvxpy', 'clarabel', 'scs') if m in sys.modules]; "
            "print(r.ok, bad); sys.exit(0 if r.ok and not bad else 1)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
