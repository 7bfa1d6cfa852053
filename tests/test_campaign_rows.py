"""Every chunk's result is checked before it is written: a worker that returns rows of the wrong type, out of
range, inconsistent, of a run that was not asked for, or not a ChunkResult at all has its chunk rejected
(reported with the run key), nothing of it written, and the campaign ends with one line.

The worker is tampered with as a rogue client of an open cluster did it (a patched task function), here in
process (``scheduler="synchronous"``): the task's real result, then a change.
"""

from __future__ import annotations

import dataclasses
import io
import math

import pytest

import twip.campaigns.campaign_runner as runner
from tests.support import run_cli
from twip.campaigns import SYNCHRONOUS, SimulationEngine, load_campaign, run_campaign
from twip.campaigns.errors import CampaignError
from twip.campaigns.rows import RowError, check_row
from twip.campaigns.sampling import sample_runs
from twip.campaigns.shards import SHARDS
from twip.campaigns.table import read_rows

#: theta(0) of the two samples: upright enough to succeed, and beyond the fall angle (fails at once).
CAMPAIGN = """
[campaign]
seed = 3
count = 2
combinations = ["2S-B"]
trajectories = ["circle"]
duration = 0.05
chunk = 2
[initial]
theta = { distribution = "grid", low = 0.1, high = 1.0, unit = "value" }
"""

pytestmark = pytest.mark.cc


@pytest.fixture
def campaign(tmp_path):
    (tmp_path / "campaign.toml").write_text(CAMPAIGN)
    return load_campaign(tmp_path / "campaign.toml")


def _failed(rows):
    return next(row for row in rows if row["failed"])


def _claims_success(rows):
    _failed(rows)["failed"] = False   # the failure's reason, time and status are still there


def _another_run(rows):
    rows[0]["run"] = "0123456789abcdef0123"


def _saturation_above_one(rows):
    rows[0]["saturation_fraction"] = 1.5


def _text_for_a_boolean(rows):
    rows[0]["lift_off"] = "no"


def _nan_duration(rows):
    rows[0]["duration"] = math.nan


def _changed_input(rows):
    rows[0]["p.m"] *= 2


def _unknown_reason(rows):
    _failed(rows)["failure"] = "gremlins"


def _extra_column(rows):
    rows[0]["payload"] = "x" * 100


def _negative_time(rows):
    rows[0]["theta.settling_s"] = -1.0


def _row_missing(rows):
    rows.pop()


@pytest.mark.parametrize("change, problem", [
    (_claims_success, "failure = 'fall: |theta| > "),
    (_another_run, "run = '0123456789abcdef0123': expected "),
    (_saturation_above_one, "saturation_fraction = 1.5: expected a finite number in [0, 1]"),
    (_text_for_a_boolean, "lift_off = 'no': expected a boolean"),
    (_nan_duration, "duration = nan: expected a finite number in [0, "),
    (_changed_input, "p.m = "),
    (_unknown_reason, "failure = 'gremlins': expected one of "),
    (_extra_column, "unknown column 'payload'"),
    (_negative_time, "theta.settling_s = -1.0: expected"),
    (_row_missing, "expected a list of 2 rows (one per run asked for), got 1"),
])
def test_a_chunk_whose_rows_fail_their_checks_is_rejected_and_not_written(campaign, host_build, tmp_path,
                                                                          monkeypatch, change, problem):
    real = runner.run_chunk

    def tampered(engine, specs, logs=False):
        result = real(engine, specs, logs)
        change(result.rows)
        return result

    monkeypatch.setattr(runner, "run_chunk", tampered)
    stream, out = io.StringIO(), tmp_path / "out"
    with pytest.raises(CampaignError) as error:
        run_campaign(campaign, out, SimulationEngine("c", host_build), scheduler=SYNCHRONOUS, progress=stream)
    assert problem in str(error.value) and "it was not written (nor runs.parquet)" in str(error.value)
    said = [line for line in stream.getvalue().splitlines() if "rejected, not written" in line]
    assert len(said) == 1 and problem in said[0]
    keys = [spec.key for spec in sample_runs(campaign, "whole-run-c", runner.code_version(
        SimulationEngine("c", host_build).sources(campaign.model)))]
    if change is not _row_missing:
        assert any(f"run {key}: " in said[0] for key in keys)   # the run is named
    assert not list((out / SHARDS).glob("*.parquet")) and not (out / "runs.parquet").exists()


def test_a_result_that_is_not_a_chunk_result_is_rejected_through_the_cli(campaign, host_build, tmp_path,
                                                                         monkeypatch):
    monkeypatch.setattr(runner, "run_chunk", lambda engine, specs, logs=False: {"rows": []})
    out = tmp_path / "out"
    result = run_cli("campaign", str(campaign.path), "--scheduler", SYNCHRONOUS, "--out", str(out),
                     "--build-dir", str(host_build))
    assert result.returncode == 1 and result.stdout == ""
    errors = [line for line in result.stderr.splitlines() if line.startswith("twip: error:")]
    assert errors == [result.stderr.splitlines()[-1]] and "expected a ChunkResult, got a dict" in errors[0]
    assert not (out / "runs.parquet").exists()


def test_the_rows_of_a_real_campaign_pass_with_and_without_their_specs(campaign, host_build, tmp_path):
    result = run_campaign(campaign, tmp_path / "out", SimulationEngine("c", host_build), scheduler=SYNCHRONOUS,
                          progress=None)
    rows = read_rows(result.path)
    assert any(row["failed"] for row in rows) and not all(row["failed"] for row in rows)
    specs = {spec.key: spec for spec in sample_runs(campaign, result.engine, result.version)}
    for row in rows:
        check_row(row)
        check_row(row, specs[row["run"]])
    wrong = dataclasses.replace(specs[rows[0]["run"]], sample=7)
    with pytest.raises(RowError, match=r"sample = 0: expected 7, the run's that was asked for"):
        check_row(rows[0], wrong)
