"""`twip paper` end to end on shortened scenarios: every output exists and has the agreed shape."""

from __future__ import annotations

import csv

import pytest

from twip.params import load_params
from twip.params.settings import DEFAULT_SCENARIOS_PATH, load_control, load_scenarios
from twip.study.paper_report import TABLE_7_COLUMNS
from twip.study.paper_study import run_paper_study

pytestmark = pytest.mark.slow  # 64 short simulations and 18 figures

SHORT = {"duration = 30.0": "duration = 0.5", "duration = 62.83185307179586": "duration = 0.5",
         "duration = 48.0": "duration = 0.5", "duration = 20.0": "duration = 0.6",
         "mass_step_time = 10.0": "mass_step_time = 0.3"}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("paper")
    text = DEFAULT_SCENARIOS_PATH.read_text()
    for old, new in SHORT.items():
        assert old in text
        text = text.replace(old, new)
    scenarios_path = folder / "scenarios.toml"
    scenarios_path.write_text(text)
    out = folder / "out"
    run_paper_study(load_params(), load_control(), load_scenarios(scenarios_path), out, backend="numpy",
                    progress=None)
    return out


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
    assert all(r["ours"] != "diverged" for r in rows if r["combination"] == "2S-B")
    assert {r["signal"] for r in rows} == {"theta", "e_x", "e_y", "e_delta", "position"}


def test_report_gives_a_verdict_per_claim_and_model(study):
    text = (study / "report.md").read_text()
    assert "### model `derived`" in text and "### model `paper`" in text
    verdicts = [line for line in text.splitlines() if line.startswith("- **")]
    assert len(verdicts) == 2 * 9
    assert all("supported**" in line for line in verdicts)
