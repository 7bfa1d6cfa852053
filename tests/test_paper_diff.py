"""What the paper prints against what the derivation gives: the disagreements are recorded here,
term by term, so that neither a change of the derivation nor of the printed variant goes unseen."""

from __future__ import annotations

import pytest
import sympy as sp

from twip.derivation.symbols import J_W, M_W, D, l, m, omega, r, theta, v
from twip.derivation.trig import vanishes
from twip.verify import paper_diff

#: The printed terms that differ from the derivation (see build/paper-diff.md for the sizes).
DIFFERING = {
    "alpha", "M_bar[0][0]", "M_bar[1][1]", "M_bar[1][2]", "M_bar[2][1]", "(V_bar z)[0]",
    "(V_bar z)[1]", "B_bar[0][0]", "B_bar[0][1]", "B_bar[1][0]", "B_bar[1][1]", "f1", "f2", "f3", "g1",
}


@pytest.fixture(scope="module")
def rows(table_1_params, models):
    """Sized with Table 1 values: the ratios asserted below are the paper's vehicle's."""
    return {row.term: row for row in paper_diff.compare(table_1_params, models)}


@pytest.fixture(scope="module")
def scaling(models):
    return paper_diff.row_scaling(models)


@pytest.fixture(scope="module")
def consistency(table_1_params, models):
    return paper_diff.paper_self_consistency(table_1_params, models)


def test_differing_terms_are_the_recorded_ones(rows):
    assert len(rows) == 40
    assert {term for term, row in rows.items() if not row.agrees} == DIFFERING


def test_agreeing_terms_agree_numerically_too(rows):
    for term, row in rows.items():
        if row.agrees:
            assert row.relative_size < 1e-12, term


def test_yaw_inertia_counts_each_wheel_at_D_not_D_over_2(rows):
    """The printed alpha = D^2 (2 M_W + J_W / r^2) + J_delta puts each wheel at distance D from the
    yaw axis (as if D were the half-track); with D the distance between the wheels (Table 1) the
    wheel masses contribute 2 M_W (D/2)^2 and the wheel spin J_W D^2 / (2 r^2)."""
    expected = D**2 * (J_W + 3 * M_W * r**2) / (2 * r**2)
    assert sp.simplify(rows["alpha"].difference - expected) == 0
    assert rows["g1"].printed_value / rows["g1"].derived_value == pytest.approx(1.2957, rel=1e-3)


def test_f2_f3_miss_the_centrifugal_terms_of_the_rolling_constraint(rows, models):
    """Writing the Lagrangian in (omega, v, theta_dot) as if they were free coordinates loses the
    omega^2 terms the constraint forces carry: in f2 -P m l sin(theta) omega^2 / beta, in f3
    +m^2 l^2 sin(theta) cos(theta) omega^2 / beta."""
    derived = models["derived"]
    P, beta = derived["P"][0], derived["beta"][0]
    s, c = sp.sin(theta), sp.cos(theta)
    assert vanishes(rows["f2"].difference + P * m * l * s * omega**2 / beta)
    assert vanishes(rows["f3"].difference - m**2 * l**2 * s * c * omega**2 / beta)


def test_f1_misses_the_coupling_of_speed_and_tilt(rows):
    """The derived yaw drift has -m l sin(theta) v omega / M_bar[0][0] (the axle's speed v
    couples with the body's lean); the printed f1 lacks any v, which at the typical state
    makes it about 9 times too small."""
    assert v in rows["f1"].derived.free_symbols and v not in rows["f1"].printed.free_symbols
    assert rows["f1"].printed_value / rows["f1"].derived_value == pytest.approx(0.1075, rel=1e-3)


def test_paper_eq_3_is_inconsistent_with_its_eqs_4_to_6(consistency):
    verdicts = {term: diff == 0 for term, diff, _, _ in consistency}
    assert verdicts == {"f1": False, "f2": False, "f3": False, "g1": True, "g2": False, "g3": False}


def test_row_2_of_eq_3_differs_only_in_its_mass_matrix(scaling):
    row_2 = scaling[2]
    assert row_2[1] == 1
    assert row_2[2] == {"M_bar": False, "V_bar z": True, "G_bar": True, "B_bar": True}


def test_report_names_every_differing_term(table_1_params, rows, scaling, consistency):
    text = paper_diff.report(table_1_params, list(rows.values()), scaling, consistency)
    for term in DIFFERING:
        assert f"| {term} | " in text and "**differs**" in text.split(f"| {term} | ")[1].split("\n")[0]
    assert "15 differ" in text and "do not edit" in text


def test_report_records_the_layout_eq_42_implies(table_1_params, rows, scaling, consistency):
    """Section 6's UWB position: the layout (42) implies, and the error of its anchors' heights."""
    text = paper_diff.report(table_1_params, list(rows.values()), scaling, consistency)
    assert "## Eq. (42): UWB position" in text
    assert "A0 = (0, 0), A1 = (0, Y_1), A2 = (X_2, Y_1)" in text and "the printed signs agree" in text


def test_report_is_deterministic(table_1_params, rows, scaling, consistency):
    results = list(rows.values()), scaling, consistency
    assert paper_diff.report(table_1_params, *results) == paper_diff.report(table_1_params, *results)


def test_a_wrong_printed_term_is_reported_as_differing(table_1_params, rows, scaling, consistency):
    """A change far below any floating-point tolerance is found; a zero in disguise (the identities
    the exact comparison relies on) is not."""
    P = rows["P"].derived
    s, c = sp.sin(theta), sp.cos(theta)

    def printed_as(printed):
        return paper_diff.compare_term("P", "below (3)", printed, P, table_1_params)

    assert printed_as(P + l * m * (s**2 + c**2 - 1) + m * (sp.sin(2 * theta) - 2 * s * c)).agrees
    wrong = printed_as(P * (1 + sp.Rational(1, 10**20) * s**2))
    assert not wrong.agrees and wrong.relative_size < 1e-18
    assert sp.simplify(wrong.difference - P * s**2 / 10**20) == 0
    text = paper_diff.report(table_1_params, [wrong if row.term == "P" else row for row in rows.values()],
                             scaling, consistency)
    assert "**differs**" in text.split("| P | ")[1].split("\n")[0] and "16 differ" in text


def test_vanishes_refuses_what_it_cannot_decide():
    for undecided in (0.5 * m - l, sp.sin(theta / 2) - l, sp.exp(l) - 1):
        with pytest.raises(ValueError):
            paper_diff.vanishes(undecided)
