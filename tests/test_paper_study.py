"""`make paper` end to end on shortened scenarios: every output exists and has the agreed shape."""

from __future__ import annotations

import csv
import re

import pytest

from twip.study.paper_report import TABLE_7_COLUMNS

pytestmark = [pytest.mark.cc,  # the README's `make paper` runs the study on the generated C
              pytest.mark.xdist_group("readme")]  # one worker builds the README checkout


@pytest.fixture(scope="module")
def study(readme_checkout):
    """The outputs of the README's `make paper`, on the shortened scenarios of `readme_checkout`:
    64 runs of half a second and 18 figures."""
    copy, results = readme_checkout
    assert results["make paper"].returncode == 0, results["make paper"].stderr
    return copy / "build" / "paper"


def test_outputs_exist(study):
    for name in ("report.md", "table7.csv", "table7.md"):
        assert (study / name).stat().st_size > 0
    for model in ("derived", "paper"):
        for fig in ("fig5", "fig6", "fig7", "fig8", "fig10", "fig11", "fig12", "figA2", "figA3"):
            assert (study / model / f"{fig}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (study / model / "runs" / "circle" / "2S-B.npz").exists()


def test_table_7_csv(study):
    with open(study / "table7.csv", newline="") as stream:
        reader = csv.DictReader(stream)
        assert tuple(reader.fieldnames) == TABLE_7_COLUMNS
        rows = list(reader)
    assert len(rows) == 2 * 3 * 6 * 9
    cell = {(r["model"], r["trajectory"], r["combination"], r["signal"], r["kpi"]): r for r in rows}
    assert cell[("derived", "circle", "2S-B", "theta", "settling_s")]["paper"] == "1.55"
    assert cell[("paper", "trifolium", "P-D", "position", "cfi_pct")]["paper"] == ""
    # the Table 6 PID diverges within milliseconds (see the note on its derivative terms)
    assert all(r["ours"] == "diverged" for r in rows if r["combination"].startswith("P-"))
    assert all(r["ours"] != "diverged" for r in rows if r["combination"] == "2S-B" and r["trajectory"] == "circle")
    assert {r["signal"] for r in rows} == {"theta", "e_x", "e_y", "e_delta", "position"}


def test_report_gives_a_verdict_per_claim_and_model(study):
    text = (study / "report.md").read_text()
    assert "### model `derived`" in text and "### model `paper`" in text
    verdicts = [line for line in text.splitlines() if line.startswith("- **")]
    assert len(verdicts) == 2 * 9
    assert all("supported**" in line for line in verdicts)


def test_report_isolates_why_the_printed_2_rasmc_diverges(study):
    """The printed law's v loop has a negative input gain psi; the run with tau_omega = 0 shows
    the v loop alone diverging (the shortened run lasts 0.6 s; with Table 1 and Table 3, psi is
    -482 and the divergence takes 12 ms)."""
    text = (study / "report.md").read_text()
    assert re.search(r"psi = alpha g2 \+ g3 = [\d.]+ x [\d.]+ \+ \(-[\d.]+\) = -\d+ at upright", text)
    assert re.search(r"With tau_omega held at 0 the v loop alone: diverged at 0\.0\d\d s", text)
