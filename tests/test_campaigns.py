"""Campaigns: one-line errors for bad files, deterministic draws, the same table on one worker or two,
resumption, the Wilson interval by hand, a failing run's reason in its row, the report and the CLI.

Runs are 0.2 s long (200 control periods) so that the module takes seconds; one test starts a
LocalCluster of two workers (module-scoped fixture), every other runs in process
(``scheduler="synchronous"``).
"""

from __future__ import annotations

import io
import logging
import math

import pytest

from tests.support import write_params
from twip.campaigns import SYNCHRONOUS, SimulationEngine, load_campaign, run_campaign, wilson_interval
from twip.campaigns.campaign_report import spearman
from twip.campaigns.sampling import sample_runs
from twip.campaigns.table import read_rows, same_rows
from twip.cli import main
from twip.params import ParamsError

#: Simulated time of every test run [s]: enough for the controllers to act, short enough for a fast suite.
SHORT = 0.2
#: Wilson bounds worked by hand (4 decimals) for 8 of 10 at z = 1.96: p = 0.8, z^2 / n = 0.38415,
#: centre = (0.8 + 0.192073) / 1.384146 = 0.716740, half = 1.96 / 1.384146 * sqrt(0.016 + 0.009604) = 0.226579.
WILSON_8_OF_10 = (0.4902, 0.9433)
#: 0 of 10: the lower bound is 0 and the upper z^2 / (n + z^2) = 3.841459 / 13.841459.
WILSON_0_OF_10 = (0.0, 0.2775)
#: Hand values are given to 4 decimals.
HAND_DIGITS = 4

TINY = f"""
[campaign]
seed = 7
count = 3
combinations = ["2S-B", "L-B"]
trajectories = ["circle"]
duration = {SHORT}
chunk = 2

[parameters]
all = {{ distribution = "uniform", low = -30, high = 30, unit = "%" }}
g = "nominal"

[initial]
theta = {{ distribution = "uniform", low = -0.15, high = 0.15, unit = "value" }}
"""


def _write(tmp_path, text: str, name: str = "campaign.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture
def engine(host_build):
    """The generated C, compiled once per session (`host_build`)."""
    return SimulationEngine("c", host_build)


@pytest.fixture(scope="module")
def client():
    """The module's one LocalCluster: 2 worker processes of 1 thread, as `twip campaign` starts it."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR) as cluster, distributed.Client(cluster) as client:
        yield client


@pytest.mark.parametrize("text, key, expected", [
    ('[campaign]\nseed = 1\ncount = 2\ncombinations = ["2S-B"]\ntrajectories = ["circle"]\ncolour = 1\n',
     "campaign.colour", "unknown; expected only name, seed, count"),
    ('[campaign]\nseed = 1\ncount = 2\ncombinations = ["2S-B"]\ntrajectories = ["circle"]\n[noise]\nx = 1\n',
     "noise", "unknown section; expected only campaign, settings"),
    ('[campaign]\nseed = 1\ncount = 2\ncombinations = ["2S-B"]\ntrajectories = ["circle"]\n'
     '[parameters]\nm = { distribution = "gauss", sigma = 1, unit = "%" }\n',
     "parameters.m.distribution", "expected one of uniform, normal, grid, got 'gauss'"),
    ('[campaign]\nseed = 1\ncount = -5\ncombinations = ["2S-B"]\ntrajectories = ["circle"]\n',
     "campaign.count", "expected an integer >= 1, got -5"),
    # the trial's count 1e12 (memory without bound) and a duration beyond a day or a log's rows
    ('[campaign]\nseed = 1\ncount = 1000000000000\ncombinations = ["2S-B"]\ntrajectories = ["circle"]\n',
     "campaign.count", "expected at most 1e6 runs in all (count x 1 combinations x 1 trajectories), got "
     "1000000000000 (1e12 runs)"),
    ('[campaign]\nseed = 1\ncount = 2\ncombinations = ["2S-B"]\ntrajectories = ["circle"]\nduration = 1e300\n',
     "campaign.duration", "expected a number in (0, 86400] s (up to a day), got 1e+300"),
    ('[campaign]\nseed = 1\ncount = 2\ncombinations = ["2S-B"]\ntrajectories = ["circle"]\nduration = 50000.0\n',
     "campaign.duration", "expected at most 1e6 logged rows in a run"),
    ('[campaign]\nseed = 1\ncount = 2\ncombinations = ["2S-B", "3S-X"]\ntrajectories = ["circle"]\n',
     "campaign.combinations", "(P-D, P-B, S-D, S-B, 2S-D, 2S-B, L-D, L-B), got '3S-X'"),
    ('[campaign]\nseed = 1\ncount = 2\ncombinations = ["2S-B"]\ntrajectories = ["ellipse"]\n',
     "campaign.trajectories", "(circle, trifolium, hexagon), got 'ellipse'"),
    ('[campaign]\nseed = 1\ncount = 2\ncombinations = ["2S-B"]\ntrajectories = ["circle"]\n'
     '[parameters]\nall = { distribution = "uniform", low = -130, high = 30, unit = "%" }\n',
     "parameters.all.low", "expected a number for which g is > 0"),
    ('[campaign]\nseed = 1\ncount = 2\ncombinations = ["2S-B"]\ntrajectories = ["circle"]\n'
     '[gains.sliding]\nk_9 = 1.0\n',
     "gains.sliding.k_9", "unknown; expected only c_1"),
])
def test_a_bad_campaign_file_is_one_line_naming_the_key(tmp_path, capsys, text, key, expected):
    path = _write(tmp_path, text)
    with pytest.raises(ParamsError) as error:
        load_campaign(path)
    assert str(error.value).startswith(f"{path}: key '{key}': ")
    assert expected in str(error.value)
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"twip: error: {error.value}\n" and captured.out == ""
    assert not out.exists()


def test_every_key_of_the_schema_loads_and_reaches_the_runs(tmp_path):
    (tmp_path / "settings").mkdir()
    write_params(tmp_path / "settings" / "heavy.toml", m=3.0)
    path = _write(tmp_path, f"""
[campaign]
name = "every key"
seed = 3
count = 4
combinations = ["P-D", "L-B", "P-D"]
trajectories = ["circle", "hexagon"]
duration = {SHORT}
model = "derived"
chunk = 3
[settings]
params = "settings/heavy.toml"
[parameters]
m = {{ distribution = "normal", sigma = 10, unit = "%" }}
D = {{ distribution = "grid", low = 0.15, high = 0.2, unit = "value" }}
[initial]
x = {{ distribution = "uniform", low = -0.1, high = 0.1, unit = "offset" }}
theta = 0.05
[gains.sliding]
k_1 = 6.0
[gains.lqr]
k_theta = {{ distribution = "normal", sigma = 5, unit = "%" }}
[gains.actuator]
torque_limit = {{ distribution = "uniform", low = -20, high = 0, unit = "%" }}
[mass_step]
time = 0.1
mass = {{ distribution = "uniform", low = 0, high = 50, unit = "%" }}
""")
    campaign = load_campaign(path)
    assert campaign.name == "every key" and campaign.combinations == ("P-D", "L-B") and campaign.runs == 16
    assert campaign.params.values["m"] == 3.0
    assert campaign.sampled() == ["p.m", "p.D", "x0.x", "k.lqr.k_theta", "k.actuator.torque_limit", "mass_step.mass"]
    runs = sample_runs(campaign, "test", "v")
    assert len(runs) == 16 and len({run.key for run in runs}) == 16
    hexagon = [run for run in runs if run.trajectory == "hexagon"]
    start_x = campaign.scenarios.trajectories["hexagon"].start[0]
    assert all(abs(run.inputs["x0.x"] - start_x) <= 0.1 and run.inputs["x0.theta"] == 0.05 for run in hexagon)
    assert [run.inputs["p.D"] for run in runs[:4]] == pytest.approx([0.15, 0.15 + 0.05 / 3, 0.15 + 0.1 / 3, 0.2])
    assert all(run.inputs["k.sliding.k_1"] == 6.0 and run.mass_step[0] == 0.1 for run in runs)
    assert all(run.inputs["p.m"] <= run.mass_step[1] <= 1.5 * run.inputs["p.m"] for run in runs)
    assert all(0.834 * 0.8 <= run.inputs["k.actuator.torque_limit"] <= 0.834 for run in runs)


def test_draws_depend_on_seed_sample_and_name_only(tmp_path):
    campaign = load_campaign(_write(tmp_path, TINY))
    runs = sample_runs(campaign, "per-step-c", "v")
    assert [r.key for r in runs] == [r.key for r in sample_runs(campaign, "per-step-c", "v")]
    by_sample = {}
    for run in runs:   # every combination of a sample sees the same vehicle
        by_sample.setdefault(run.sample, set()).add(tuple(run.plant_parameters))
    assert all(len(vehicles) == 1 for vehicles in by_sample.values()) and len(by_sample) == 3
    more = load_campaign(_write(tmp_path, TINY.replace("count = 3", "count = 5"), "more.toml"))
    assert {r.key for r in runs} <= {r.key for r in sample_runs(more, "per-step-c", "v")}
    other = load_campaign(_write(tmp_path, TINY.replace("seed = 7", "seed = 8"), "other.toml"))
    assert not {r.key for r in runs} & {r.key for r in sample_runs(other, "per-step-c", "v")}
    assert not {r.key for r in runs} & {r.key for r in sample_runs(campaign, "per-step-c", "w")}   # code version


@pytest.mark.cc
def test_the_table_is_the_same_in_process_and_on_two_workers(tmp_path, engine, client):
    campaign = load_campaign(_write(tmp_path, TINY))
    alone = run_campaign(campaign, tmp_path / "alone", engine, scheduler=SYNCHRONOUS, progress=None)
    spread = run_campaign(campaign, tmp_path / "two", engine, client=client, progress=None)
    assert alone.workers == 1 and spread.workers == 2 and spread.executed == alone.executed == 6
    assert alone.table.num_rows == 6 and same_rows(alone.table, spread.table)


class _Interrupting(io.StringIO):
    """A progress stream that interrupts the campaign (as Ctrl-C would) at its first finished chunk."""

    def write(self, text):
        if " runs (" in text and "/6" in text:
            raise KeyboardInterrupt
        return super().write(text)


@pytest.mark.cc
def test_an_interrupted_campaign_resumes_without_running_a_finished_run_again(tmp_path, engine):
    campaign = load_campaign(_write(tmp_path, TINY))
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign, out, engine, scheduler=SYNCHRONOUS, progress=_Interrupting())
    assert len(list((out / "shards").glob("*.parquet"))) == 1   # the first chunk of 2 runs
    resumed = run_campaign(campaign, out, engine, scheduler=SYNCHRONOUS, progress=None)
    assert (resumed.resumed, resumed.executed) == (2, 4)
    again = run_campaign(campaign, out, engine, scheduler=SYNCHRONOUS, progress=None)
    assert (again.resumed, again.executed) == (6, 0)
    fresh = run_campaign(campaign, tmp_path / "fresh", engine, scheduler=SYNCHRONOUS, progress=None)
    assert same_rows(resumed.table, fresh.table) and same_rows(again.table, fresh.table)


def test_the_wilson_interval_is_the_hand_computed_one():
    assert tuple(round(b, HAND_DIGITS) for b in wilson_interval(8, 10)) == WILSON_8_OF_10
    assert tuple(round(b, HAND_DIGITS) for b in wilson_interval(0, 10)) == WILSON_0_OF_10
    low, high = wilson_interval(10, 10)
    assert high == 1.0 and round(low, HAND_DIGITS) == round(1 - WILSON_0_OF_10[1], HAND_DIGITS)
    assert all(math.isnan(b) for b in wilson_interval(0, 0))


def test_spearman_is_pearson_on_average_ranks():
    """x = 1..4 against failed = 0, 0, 1, 1 (ranks 1.5, 1.5, 3.5, 3.5): centred, (-1.5, -0.5, 0.5, 1.5) and
    (-1, -1, 1, 1), so rho = 4 / (2 sqrt(5)); t = rho sqrt(2 / (1 - rho^2)) = 2 sqrt(2) on 2 degrees of
    freedom, whose two-sided p is 1 - t / sqrt(2 + t^2) (Student's t with 2 degrees of freedom in closed form)."""
    rho, p = spearman([1.0, 2.0, 3.0, 4.0], [0, 0, 1, 1])
    t = 2 * math.sqrt(2)
    assert round(rho, HAND_DIGITS) == round(4 / (2 * math.sqrt(5)), HAND_DIGITS)
    assert round(p, HAND_DIGITS) == round(1 - t / math.sqrt(2 + t * t), HAND_DIGITS)
    assert all(math.isnan(v) for v in spearman([1.0, 2.0, 3.0], [1, 1, 1]))   # the outcome does not vary


@pytest.mark.cc
def test_twip_campaign_records_a_fall_its_log_and_the_report(tmp_path, host_build, capsys):
    """Through the CLI, in process: a tilt of 1.0 rad (beyond the 41.8 deg fall angle) fails at once and its
    row says why; --logs keeps every run's log; the report's rate and interval are the table's."""
    path = _write(tmp_path, f"""
[campaign]
seed = 1
count = 4
combinations = ["2S-B"]
trajectories = ["circle"]
duration = {SHORT}
[initial]
theta = {{ distribution = "grid", low = 0.1, high = 1.0, unit = "value" }}
""")
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--scheduler", SYNCHRONOUS, "--out", str(out), "--logs",
                 "--build-dir", str(host_build)]) == 0
    captured = capsys.readouterr()
    assert "runs succeeded" in captured.out and "4/4 runs" in captured.err
    rows = read_rows(out / "runs.parquet")
    assert [row["x0.theta"] for row in rows] == pytest.approx([0.1, 0.4, 0.7, 1.0])
    tilted = rows[-1]
    assert tilted["failed"] and tilted["failure"].startswith("fall: |theta| > ")
    assert tilted["status"].startswith("fall at ") and 0 < tilted["failed_at"] <= 0.01
    assert not rows[0]["failed"] and rows[0]["failure"] == "" and rows[0]["failed_at"] is None
    assert sorted(p.stem for p in (out / "logs").glob("*.npz")) == sorted(row["run"] for row in rows)
    report = (out / "report.md").read_text()
    succeeded = sum(not row["failed"] for row in rows)
    low, high = wilson_interval(succeeded, len(rows))
    assert f"| circle | 2S-B | 4 | {succeeded} | {succeeded / 4:.1%} | {low:.1%} – {high:.1%} |" in report
    assert "| `x0.theta` | +" in report   # larger tilts fail more often
    assert all((out / name).stat().st_size > 0 for name in ("success.png", "kpis.png", "drivers.png"))


def test_workers_is_checked_before_anything_runs(tmp_path, capsys):
    path = _write(tmp_path, TINY)
    assert main(["campaign", str(path), "--workers", "0", "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == "twip: error: --workers: expected an integer >= 1, got 0\n"
    assert not (tmp_path / "out").exists()
