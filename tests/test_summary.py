"""The main job's summary: it passes on the committed tree and fails where C and Python disagree."""

from __future__ import annotations

import numpy as np
import pytest

from tests.support import write_params
from twip.params import load_params
from twip.verify.summary import main_job_summary, upright_linearization

pytestmark = pytest.mark.cc


def test_summary_of_the_committed_tree(params, host_build, committed_generated):
    text, agreed = main_job_summary(params, host_build, committed_generated)
    assert agreed
    assert "generated/: current for these inputs" in text
    assert text.count("  ok   ") == 8 and "FAIL" not in text
    assert len(text.splitlines()) <= 25  # one screen


def test_summary_fails_for_values_the_baked_code_does_not_hold(params, tmp_path, host_build,
                                                               committed_generated):
    heavier = load_params(write_params(tmp_path / "twip.toml", m=1.5 * params.values["m"]))
    text, agreed = main_job_summary(heavier, host_build, committed_generated)
    assert not agreed
    assert "STALE: derived/baked, derived/firmware, paper/baked, paper/firmware" in text
    assert text.count("FAIL") == 4  # the baked double and float32 files of both models
    assert f"m = {params.values['m']!r} there, {heavier.values['m']!r} in twip.toml" in text
    assert "run `make generate`" in text
    assert len(text.splitlines()) <= 30  # still about one screen


def test_upright_pole_is_the_inverted_pendulum(params):
    """The unstable pole of the balance subsystem: sqrt(m g l Q / beta) at theta = 0, with
    Q = 2 M_W + 2 J_W / r^2 + m and beta = P Q - (m l)^2 (eqs. (5)-(6) linearized)."""
    v = params.values
    P = v["J_theta"] + v["m"] * v["l"] ** 2
    Q = 2 * v["M_W"] + 2 * v["J_W"] / v["r"] ** 2 + v["m"]
    beta = P * Q - (v["m"] * v["l"]) ** 2
    expected = np.sqrt(v["m"] * v["g"] * v["l"] * Q / beta)
    poles = upright_linearization(params, "derived").poles()
    assert max(poles.real) == pytest.approx(expected, rel=1e-12)  # double, closed form vs eig
