"""The paper study: `make paper` end to end on shortened scenarios, each verdict rule against inputs
where its claim is false, below the noise floor or within the practical margin, a verdict that flips
under an unstated gain made undetermined, and the batch's independence of its workers."""

from __future__ import annotations

import csv
import dataclasses
import pickle
import re

import numpy as np
import pytest

from tests.support import short_scenarios
from twip.params import load_params
from twip.params.control import load_control
from twip.params.names import Diagnostic, State
from twip.params.scenarios import load_scenarios
from twip.simulation import NumpyBackend, RunLog, simulate
from twip.simulation.batch import BatchRun, RunResult, run_batch
from twip.simulation.evaluation.outcome import SIGNAL_KPIS, SIGNALS, Outcome
from twip.simulation.loop.closed_loop import Saturation
from twip.simulation.scenarios.scenario_runs import trajectory_run
from twip.simulation.scenarios.trajectories import TrajectoryReference, reference
from twip.study import verdicts
from twip.study.alternatives import Alternative
from twip.study.paper_report import TABLE_7_COLUMNS
from twip.study.paper_runs import COMBINATIONS, TRAJECTORIES, inner_run
from twip.study.paper_study import final_verdicts, run_paper_study
from twip.study.probe_runs import pid_baseline_rule, robustness_rules
from twip.study.verdicts import (
    BOTH_FAIL,
    NO_DIFFERENCE,
    NO_PRACTICAL,
    NOT_SUPPORTED,
    STATUSES,
    SUPPORTED,
    TRADE_OFF,
    UNDETERMINED,
    UNTESTABLE,
)

#: Sample period of the synthetic logs [s]: the resolution of a settling time in the rules.
LOG_PERIOD = 0.01
#: Control period of the synthetic outcomes [s]: the resolution of a failure time.
CONTROL_PERIOD = 1e-3
#: Samples of the synthetic logs: 12 s, past the latest window start of the robustness rules (10 s).
SAMPLES = 1200


# --- the README's `make paper` on shortened scenarios ---------------------------------------------

@pytest.fixture(scope="module")
def study(readme_checkout):
    """The outputs of the README's `make paper`, on the shortened scenarios of `readme_checkout`
    (every run half a second or less)."""
    copy, results = readme_checkout
    assert results["make paper"].returncode == 0, results["make paper"].stderr
    return copy / "build" / "paper"


@pytest.mark.cc   # the README's `make paper` runs the study on the generated C
@pytest.mark.xdist_group("readme")   # one worker builds the README checkout
class TestMakePaper:
    def test_outputs_exist(self, study):
        for name in ("report.md", "table7.csv", "table7.md", "runs.csv"):
            assert (study / name).stat().st_size > 0
        for model in ("derived", "paper"):
            for fig in ("fig5", "fig6", "fig7", "fig8", "fig10", "fig11", "fig12", "figA2", "figA3"):
                assert (study / model / f"{fig}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
            assert (study / model / "runs" / "circle" / "2S-B.npz").exists()

    def test_table_7_csv(self, study):
        with open(study / "table7.csv", newline="") as stream:
            reader = csv.DictReader(stream)
            assert tuple(reader.fieldnames) == TABLE_7_COLUMNS
            rows = list(reader)
        assert len(rows) == 2 * 3 * 8 * 9   # the paper's six combinations and L-D, L-B
        cell = {(r["model"], r["trajectory"], r["combination"], r["signal"], r["kpi"]): r for r in rows}
        assert cell[("derived", "circle", "2S-B", "theta", "settling_s")]["paper"] == "1.55"
        assert cell[("paper", "trifolium", "P-D", "position", "cfi_pct")]["paper"] == ""
        assert cell[("derived", "circle", "L-B", "theta", "settling_s")]["paper"] == ""   # the paper has no LQR
        # on the vehicle's DC motors no run of these shortened scenarios (0.5 s) fails: every entry is a KPI
        # (a failed run's entries: test_table_7_names_a_failure_in_every_entry)
        assert not any(r["ours"] == "diverged" for r in rows)
        assert all(re.fullmatch(r"-?\d+\.\d\d|not_settled|", r["ours"]) for r in rows)
        assert sum(re.fullmatch(r"-?\d+\.\d\d", r["ours"]) is not None for r in rows) > len(rows) // 2
        # the printed 2-RASMC falls, and runs.csv renders its failure as Table 7 would
        with open(study / "runs.csv", newline="") as stream:
            status = {r["key"]: r["status"] for r in csv.DictReader(stream)}
        failed = [v for v in status.values() if v != "ok"]
        assert "derived/printed/2-RASMC" in status and status["derived/printed/2-RASMC"] != "ok"
        assert all(re.fullmatch(r"(fall|speed runaway|saturation held|non-finite state) at [\d.e-]+ s", v)
                   for v in failed)
        assert {r["signal"] for r in rows} == {"theta", "e_x", "e_y", "e_delta", "position"}

    def test_report_sections_and_verdicts(self, study):
        text = (study / "report.md").read_text()
        for heading in ("## Which of the paper's conclusions our runs support", "### model `derived`",
                        "### model `paper`", "## The PID of Table 6 in four forms",
                        "## The printed 2-RASMC and the control rate", "## The motor each combination needs",
                        "## What the paper's conclusions depend on",
                        "## KPIs in both frames", "## Table 7", "## Limits per run"):
            assert heading in text
        assert re.search(r"^Runs: \d+ on \d+ worker process\(es\), wall time [\d.]+ s\.$", text, re.M)
        verdict_lines = [line for line in text.splitlines() if line.startswith("- **")]
        statuses = {re.match(r"- \*\*(.+?)\*\*", line).group(1) for line in verdict_lines}
        assert statuses <= set(STATUSES)
        assert len([line for line in verdict_lines if "(4.1.3)" in line]) == 2   # one per model
        assert "diverged" not in text and "Practical margins:" in text
        assert "The PID baseline (beyond the paper). Procedure:" in text

    def test_report_isolates_why_the_printed_2_rasmc_fails(self, study):
        """The printed law's v loop has a negative input gain psi; the run with tau_omega = 0 fails
        on its own (with Table 1 and Table 3: psi = -482). On the vehicle's DC motors it falls, and as
        fast as both loops: within the 70 ms the README gives (0.069 s, both models)."""
        text = (study / "report.md").read_text()
        assert re.search(r"psi = alpha g2 \+ g3 = [\d.]+ x [\d.]+ \+ \(-[\d.]+\) = -\d+ at upright", text)
        found = re.findall(r"With tau_omega held at 0 the v loop alone: fall at (0\.0\d+) s \(fall: [^)]*\); both "
                           r"loops: fall at (0\.0\d+) s", text)
        assert len(found) == 2   # one per model
        assert all(float(alone) < 0.07 and float(both) < 0.07 for alone, both in found)

    def test_same_outputs_for_one_or_two_workers(self, study, host_build, tmp_path):
        """The study's outputs but the report's campaign line (runs, workers, wall time) are the
        same for one worker or two; for the derived model (the one with every probe and alternative),
        on scenarios of a few control periods, without figures, with the libraries `make paper`
        compiled."""
        text = short_scenarios(tmp_path / "short.toml").read_text()
        micro = re.sub(r"duration = 0\.\d+", "duration = 0.02", text)
        micro = re.sub(r"mass_step_time = [\d.]+", "mass_step_time = 0.01", micro)
        scenarios = load_scenarios(write(tmp_path / "micro.toml", micro))
        outputs = []
        for workers in (1, 2):
            out = tmp_path / f"workers{workers}"
            out.mkdir()
            (out / "host").symlink_to(host_build, target_is_directory=True)
            run_paper_study(load_params(), load_control(), scenarios, out, models=("derived",), progress=None,
                            workers=workers, figures=False)
            outputs.append({name: (out / name).read_text() for name in ("report.md", "runs.csv", "table7.csv")})
        campaign = re.compile(r"^Runs: .*$", re.M)
        assert campaign.sub("", outputs[0].pop("report.md")) == campaign.sub("", outputs[1].pop("report.md"))
        assert outputs[0] == outputs[1]

    def test_runs_csv_has_a_row_per_run(self, study):
        with open(study / "runs.csv", newline="") as stream:
            rows = list(csv.DictReader(stream))
        keys = [row["key"] for row in rows]
        assert len(keys) == len(set(keys)) and "derived/circle/2S-B" in keys
        assert {"status", "saturation_fraction", "peak_friction", "friction_exceeded", "peak_wheel_speed",
                "e_x_world.rms", "theta.initial_settling_s"} <= set(rows[0])


# --- verdict rules on synthetic results ---------------------------------------------------------

def write(path, text):
    path.write_text(text)
    return path


def _kpis(**values):
    out = {(signal, kpi): 1.0 for signal in SIGNALS for kpi in SIGNAL_KPIS}
    out[("position", "cfi_pct")] = 90.0
    out.update({tuple(key.split("__")): value for key, value in values.items()})
    return out


def _result(e_v=0.0, theta=0.0, failed_at=None, n=SAMPLES, **kpis):
    """A RunResult with constant e_v and theta (arrays allowed), n samples, and the given KPIs
    (``theta__settling_s=2.0``)."""
    code = NumpyBackend("derived").code
    time = np.arange(n) * LOG_PERIOD
    state = np.zeros((n, len(code.STATE)))
    state[:, State.theta] = theta
    diag = np.zeros((n, len(code.DIAGNOSTICS)))
    diag[:, Diagnostic.e_v] = e_v
    names = {"state": code.STATE, "reference": code.REFERENCE, "torques": code.INPUTS,
             "diagnostics": code.DIAGNOSTICS, "controller_state": code.CONTROLLER_STATE}
    failure = None if failed_at is None else "fall: |theta| > 41.8 deg"
    log = RunLog(time, state, np.zeros((n, len(code.REFERENCE))), np.zeros((n, 2)), diag,
                 np.zeros((n, len(code.CONTROLLER_STATE))), names, failed_at, failure, Saturation())
    outcome = Outcome(failure, failed_at, time[-1], 0.0, 0.0, 0, 0.0, 0.0, False, 0.0,
                      control_period=CONTROL_PERIOD, kpis=_kpis(**kpis))
    return RunResult(log, outcome, 0.0)


def _view(results):
    return lambda key: results[key]


def _table_5(**by_run):
    """Every Table 5 run on every trajectory tracking with default KPIs, except as given by key."""
    out = {f"{t}/{c}": _result() for t in TRAJECTORIES for c in COMBINATIONS}
    out.update(by_run)
    return out


def _judge(rule, results, options=verdicts.DEFAULT_KPIS):
    return rule.verdict(_view(results), options).status


def test_table_7_names_a_failure_in_every_entry():
    """A failed run's nine Table 7 entries are its failure's kind and time, never a bare "diverged";
    every other run's are numbers."""
    from twip.study.paper_report import table_7_rows

    rows = table_7_rows({f"derived/{key}": result for key, result in
                         _table_5(**{"hexagon/2S-B": _result(failed_at=0.155)}).items()}, ("derived",))
    failed = [r["ours"] for r in rows if (r["trajectory"], r["combination"]) == ("hexagon", "2S-B")]
    assert failed == ["fall at 0.155 s"] * 9
    assert all(re.fullmatch(r"-?\d+\.\d\d", r["ours"]) for r in rows
               if (r["trajectory"], r["combination"]) != ("hexagon", "2S-B"))


def test_pid_rule():
    fails = {f"{t}/{c}": _result(failed_at=0.1) for t in ("trifolium", "hexagon") for c in ("P-D", "P-B")}
    assert _judge(verdicts.PID_RULE, _table_5(**fails)) == SUPPORTED
    assert _judge(verdicts.PID_RULE, _table_5()) == NOT_SUPPORTED           # the PID tracks everything
    circle_fails = dict(fails, **{"circle/P-D": _result(failed_at=0.2)})
    assert _judge(verdicts.PID_RULE, _table_5(**circle_fails)) == NOT_SUPPORTED


def _settling(backstepping: float, dmlf: float, twin=None):
    runs = {}
    for t in TRAJECTORIES:
        for inner in ("S", "2S"):
            kpis = {f"{s}__settling_s": backstepping for s in ("e_x", "e_y", "e_delta")}
            runs[f"{t}/{inner}-B"] = _result(**kpis)
            runs[f"{t}/{inner}-D"] = _result(**{f"{s}__settling_s": dmlf for s in ("e_x", "e_y", "e_delta")})
            if twin is not None:
                runs[f"twin/{t}/{inner}-B"] = _result(**{f"{s}__settling_s": twin for s in ("e_x", "e_y", "e_delta")})
    return _table_5(**runs)


def test_backstepping_rule():
    rule = verdicts.BACKSTEPPING_RULE
    assert _judge(rule, _settling(2.0, 5.0)) == SUPPORTED
    assert _judge(rule, _settling(5.0, 2.0)) == NOT_SUPPORTED
    # half a logged sample apart: below the KPI's resolution
    assert _judge(rule, _settling(2.0, 2.0 + LOG_PERIOD / 2)) == NO_DIFFERENCE
    # 50 ms apart: five logged samples beyond the floor, but within the 0.1 s practical margin
    assert _judge(rule, _settling(2.0, 2.05)) == NO_PRACTICAL
    # 0.5 s apart, but the twins of the backstepping runs settle 1 s later: below the noise floor
    assert _judge(rule, _settling(2.0, 2.5, twin=3.0)) == NO_DIFFERENCE
    # in the world frame the rule reads the world-frame errors (here: slower)
    world = _settling(2.0, 5.0)
    for key, result in list(world.items()):
        if key.endswith("-B"):
            kpis = {**result.outcome.kpis, **{(f"{s}_world", "settling_s"): 9.0 for s in ("e_x", "e_y")}}
            world[key] = dataclasses.replace(result, outcome=dataclasses.replace(result.outcome, kpis=kpis))
    assert _judge(rule, world, verdicts.KpiOptions(frame="world")) == NOT_SUPPORTED


def _best(kpi: str, ours: float, rival: float, twin=None):
    key = ("position__cfi_pct" if kpi == "cfi" else "theta__settling_s")
    others = 80.0 if kpi == "cfi" else 9.0
    runs = {f"{t}/{c}": _result(**{key: others}) for t in TRAJECTORIES for c in COMBINATIONS}
    for t in TRAJECTORIES:
        runs[f"{t}/2S-B"] = _result(**{key: ours})
        runs[f"{t}/S-B"] = _result(**{key: rival})
        if twin is not None:
            runs[f"twin/{t}/2S-B"] = _result(**{key: twin})
    return runs


def test_cfi_rule():
    rule = verdicts.CFI_RULE
    assert _judge(rule, _best("cfi", 99.0, 97.0)) == SUPPORTED
    assert _judge(rule, _best("cfi", 97.0, 99.0)) == NOT_SUPPORTED            # S-B has the best CFI
    assert _judge(rule, _best("cfi", 98.01, 98.0, twin=98.06)) == NO_DIFFERENCE  # the twin's spread is 0.05
    # 0.5 apart, far above a floor of 0 (CFI floors are ~1e-9: numerics), within the 1-point margin
    assert _judge(rule, _best("cfi", 98.5, 98.0)) == NO_PRACTICAL
    failed = _best("cfi", 99.0, 97.0)
    failed["hexagon/2S-B"] = _result(failed_at=0.15, position__cfi_pct=99.0)
    assert _judge(rule, failed) == NOT_SUPPORTED                                 # a failed 2S-B is not the best
    # the LQR baseline's rule reads L-B and L-D only
    lqr = _best("cfi", 99.0, 97.0)
    lqr.update({f"{t}/L-B": _result(position__cfi_pct=99.5) for t in TRAJECTORIES})
    assert _judge(verdicts.LQR_CFI_RULE, lqr) == NO_PRACTICAL
    lqr.update({f"{t}/L-B": _result(position__cfi_pct=100.5) for t in TRAJECTORIES})
    assert _judge(verdicts.LQR_CFI_RULE, lqr) == NOT_SUPPORTED


def test_tilt_rule():
    """Settling paired with the peak: a rival that settles sooner but peaks higher is a trade-off, not
    a win (P-B settles the circle's tilt in 3.08 s against 2S-B's 3.28 s, at 38 deg against 23 deg)."""
    rule = verdicts.TILT_RULE
    assert _judge(rule, _best("tilt", 1.5, 3.0)) == SUPPORTED
    assert _judge(rule, _best("tilt", 3.0, 1.5)) == NOT_SUPPORTED
    assert _judge(rule, _best("tilt", 1.5, 1.5 + LOG_PERIOD / 2)) == NO_DIFFERENCE
    assert _judge(rule, _best("tilt", 1.5, 2.0, twin=2.5)) == NO_DIFFERENCE
    assert _judge(rule, _best("tilt", None, 3.0)) == NOT_SUPPORTED               # 2S-B never settles
    trade = _best("tilt", 3.28, 9.0)
    trade.update({f"{t}/P-B": _result(theta__settling_s=3.08, theta__peak_abs=0.66) for t in TRAJECTORIES})
    trade.update({f"{t}/2S-B": _result(theta__settling_s=3.28, theta__peak_abs=0.40) for t in TRAJECTORIES})
    verdict = rule.verdict(_view(trade))
    assert verdict.status == NOT_SUPPORTED and TRADE_OFF in verdict.evidence and "P-B better" not in verdict.evidence


def _pair(rule, claimed, other, claimed_twin=None, other_twin=None, nominal=None, other_nominal=None):
    """Results for every comparison of `rule`: the claimed run, the other, their twins as given, and
    the nominal runs (default: no error at all, zero RMS)."""
    runs = {}
    for a, b, *nominals in rule.pairs:
        runs[a], runs[b] = claimed, other
        if claimed_twin is not None:
            runs[f"twin/{a}"] = claimed_twin
        if other_twin is not None:
            runs[f"twin/{b}"] = other_twin
        for key, result in zip(nominals, (nominal, other_nominal)):
            runs[key] = result or _result()
    return runs


@pytest.fixture(scope="module")
def robustness():
    rules = verdicts.paper_rules(1.0)
    return [rule for rule in rules if rule.name in ("fig6", "fig7", "fig8")] + \
        robustness_rules(load_params(), load_scenarios())


def test_robustness_rules(robustness):
    for rule in robustness:
        assert rule.pairs, rule.name
        calm, shaky = _result(e_v=0.01, theta=0.001), _result(e_v=0.02, theta=0.002)
        assert _judge(rule, _pair(rule, calm, shaky)) == SUPPORTED, rule.name
        assert _judge(rule, _pair(rule, shaky, calm)) == NOT_SUPPORTED, rule.name
        # lower by 1 %, but the other run's twin is lower by 5 %: below the noise floor
        near, twin = _result(e_v=0.0099, theta=0.00099), _result(e_v=0.0095, theta=0.00095)
        assert _judge(rule, _pair(rule, near, calm, other_twin=twin)) == NO_DIFFERENCE, rule.name
        assert _judge(rule, _pair(rule, _result(failed_at=0.3), calm)) == NOT_SUPPORTED, rule.name
        assert _judge(rule, _pair(rule, calm, _result(failed_at=0.3))) == SUPPORTED, rule.name
        # both fail: not comparable, not a ranking by the failure times (80 ms apart or half a period)
        assert _judge(rule, _pair(rule, _result(failed_at=0.3 + CONTROL_PERIOD / 2),
                                  _result(failed_at=0.3))) == BOTH_FAIL, rule.name
        assert _judge(rule, _pair(rule, _result(failed_at=0.38), _result(failed_at=0.3))) == BOTH_FAIL, rule.name
        # the error adds nothing to either run (1e-5 m/s to e_v against a 1 mm/s margin): untestable
        quiet = _result(e_v=1.6e-4, theta=1e-5)
        assert _judge(rule, _pair(rule, quiet, _result(e_v=1.7e-4, theta=1.1e-5), nominal=quiet,
                                  other_nominal=_result(e_v=1.6e-4, theta=1e-5))) == UNTESTABLE, rule.name
        # better by 0.5 mm/s in e_v and 0.05 deg in theta: above a floor of 0, within the margins
        assert _judge(rule, _pair(rule, _result(e_v=0.0100, theta=0.0010),
                                  _result(e_v=0.0105, theta=0.0019))) == NO_PRACTICAL, rule.name
        # higher than the other, but no more above its own run without the error than the other is
        # above its: the error adds less, so the claim holds (a controller chattering more everywhere
        # is not thereby less robust)
        assert _judge(rule, _pair(rule, _result(e_v=0.03, theta=0.003), shaky, nominal=_result(e_v=0.025, theta=0.0025),
                                  other_nominal=calm)) == SUPPORTED, rule.name
        assert _judge(rule, _pair(rule, calm, _result(e_v=0.011, theta=0.0011), nominal=_result(e_v=0.0),
                                  other_nominal=_result(e_v=0.0105, theta=0.00105))) == NOT_SUPPORTED, rule.name


def test_same_rule():
    rule = verdicts.SAME_RULE
    wave = np.sin(np.arange(SAMPLES) * 0.1)
    same = {f"fig5/case{i}": _result(e_v=wave) for i in range(1, 7)}
    same["twin/fig5/case1"] = _result(e_v=wave * (1 + 1e-3))
    status = rule.verdict(_view(same)).status
    assert status == SUPPORTED and NO_DIFFERENCE in rule.verdict(_view(same)).evidence
    differ = dict(same, **{"fig5/case4": _result(e_v=wave * 1.2)})       # 20 % apart: not the same
    assert _judge(rule, differ) == NOT_SUPPORTED
    assert _judge(rule, dict(same, **{"fig5/case6": _result(e_v=wave, failed_at=0.5)})) == NOT_SUPPORTED


def test_printed_rule():
    assert _judge(verdicts.PRINTED_RULE, {"printed/2-RASMC": _result(failed_at=0.013)}) == NOT_SUPPORTED
    assert _judge(verdicts.PRINTED_RULE, {"printed/2-RASMC": _result()}) == SUPPORTED


def _pid_candidates_runs(cfi_no_kd=97.5, cfi_filtered=90.3):
    """The PID candidates' runs: every filtered N with CFI `cfi_filtered`, kd = 0 with `cfi_no_kd`, and
    2S-B with 96.8 on every trajectory."""
    from twip.study.probe_runs import pid_candidates

    runs = {}
    for label, key_of in pid_candidates(load_control()).items():
        for t in TRAJECTORIES:
            for c in ("P-D", "P-B"):
                runs[key_of(t, c)] = _result(position__cfi_pct=cfi_no_kd if label == "no kd" else cfi_filtered)
    runs.update({f"{t}/2S-B": _result(position__cfi_pct=96.8) for t in TRAJECTORIES})
    return runs


def test_pid_baseline_rule():
    """The PID baseline is the candidate of the stated procedure (here kd = 0, CFI 97.5 against 90.3 of
    the filtered derivative): 2S-B at 96.8 is within the 1-point margin of it (no practical difference),
    where it beat Table 6's handicapped PID, and beaten by a baseline at 98.5."""
    rule = pid_baseline_rule(load_control())
    verdict = rule.verdict(_view(_pid_candidates_runs()))
    assert verdict.status == NO_PRACTICAL and "the PID baseline is 'no kd'" in verdict.evidence
    assert _judge(rule, _pid_candidates_runs(cfi_no_kd=98.5)) == NOT_SUPPORTED
    assert _judge(rule, _pid_candidates_runs(cfi_no_kd=80.0)) == SUPPORTED   # the filtered one, at 90.3
    falling = _pid_candidates_runs()
    falling["pid/no kd/hexagon/P-B"] = _result(failed_at=0.2)   # kd = 0 falls: not a candidate
    assert "the PID baseline is 'filtered, N = 0.5'" in rule.verdict(_view(falling)).evidence


def test_a_verdict_that_flips_under_an_unstated_gain_is_undetermined():
    """Supported with the shipped DMLF gains and not supported under k_x = 0.5: undetermined, naming the
    setting; a flip under a choice that is not determining (the former failure criterion) leaves it."""
    base = verdicts.Verdict("claim", SUPPORTED, "evidence")
    flipped = verdicts.Verdict("claim", NOT_SUPPORTED, "other evidence")
    gain = Alternative("DMLF gains (not printed)", "k_x 1", "k_x 0.5", lambda key, available: key)
    former = Alternative("failure criterion", "bumper", "90 deg", lambda key, available: key, determining=False)
    final = final_verdicts({"derived": {"rule": base}}, {}, [(gain, {"rule": flipped})])
    assert final["rule"].status == UNDETERMINED and "k_x 0.5: not supported" in final["rule"].evidence
    assert final_verdicts({"derived": {"rule": base}}, {}, [(former, {"rule": flipped})])["rule"] == base
    both = final_verdicts({"derived": {"rule": base}, "paper": {"rule": flipped}}, {}, [])
    assert both["rule"].status == UNDETERMINED and "model variant `paper`" in both["rule"].evidence
    assert set(STATUSES) >= {SUPPORTED, NOT_SUPPORTED, NO_DIFFERENCE, NO_PRACTICAL, BOTH_FAIL, UNTESTABLE,
                             UNDETERMINED}


#: The test above that feeds each rule results where its claim is false.
RULE_TESTS = {"pid": "test_pid_rule", "backstepping": "test_backstepping_rule", "cfi": "test_cfi_rule",
              "tilt": "test_tilt_rule", "fig5": "test_same_rule", "printed": "test_printed_rule",
              "lqr-cfi": "test_cfi_rule", "lqr-tilt": "test_tilt_rule", "pid-baseline": "test_pid_baseline_rule",
              **{name: "test_robustness_rules" for name in ("fig6", "fig7", "fig8", "robust-2rasmc", "robust-case2",
                                                           "robust-circle", "robust-circle-dmlf",
                                                           "robust-2rasmc-lqr", "robust-circle-lqr")}}


def test_every_rule_is_judged_false_somewhere(robustness):
    """Each rule of the report has a test that feeds it results where its claim is false."""
    names = ({rule.name for rule in verdicts.paper_rules(1.0)} | {rule.name for rule in robustness}
             | {pid_baseline_rule(load_control()).name})
    assert names == set(RULE_TESTS)
    assert all(callable(globals()[test]) for test in RULE_TESTS.values())
    assert {rule.name for rule in robustness} <= {name for name, test in RULE_TESTS.items()
                                                   if test == "test_robustness_rules"}


# --- the batch -----------------------------------------------------------------------------------

def _tiny_runs():
    params, control, scenarios = load_params(), load_control(), load_scenarios()
    runs = [BatchRun(f"derived/inner/{case}", inner_run("control_rasmc_direct", control.vector(sliding=sliding),
                                                         params, scenarios, 0.04), "derived")
            for case, sliding in (("case1", scenarios.cases["case1"]), ("case2", None))]
    runs.append(BatchRun("derived/circle/2S-B", trajectory_run(scenarios.trajectories["circle"], "control_2s_b",
                                                               control.vector(), params, scenarios, 0.04),
                         "derived"))
    runs.append(BatchRun("derived/mixed/2S-B", runs[-1].run, "paper-on-derived"))
    return runs


def _follow(study, result):
    """Reruns named after their parent, one per run (as the study's follow-ups)."""
    if study.key.startswith("again/"):
        return []
    return [dataclasses.replace(study, key=f"again/{study.key}", run=dataclasses.replace(study.run, substeps=2))]


def test_batch_is_the_same_for_one_or_two_workers(tmp_path):
    """Logs, outcomes and their order do not depend on the number of workers (the report is made
    from them alone)."""
    runs = _tiny_runs()
    one = run_batch(runs, "numpy", tmp_path, tmp_path, workers=1, progress=None, follow_up=_follow)
    two = run_batch(runs, "numpy", tmp_path, tmp_path, workers=2, progress=None, follow_up=_follow)
    assert list(one) == list(two) == [r.key for r in runs] + [f"again/{r.key}" for r in runs]
    for key in one:
        a, b = one[key], two[key]
        for group in ("time", "state", "reference", "torques", "diagnostics", "controller_state"):
            assert np.array_equal(getattr(a.log, group), getattr(b.log, group)), (key, group)
        assert repr(a.outcome.row()) == repr(b.outcome.row()), key   # repr: NaN entries compare equal


def test_the_progress_says_its_total_can_grow(tmp_path):
    """With follow-ups the total is not known at the start (`make paper`'s went 783 -> 872): the lines
    say "N+" and "ETA >=", a lower bound; without them the total is exact."""
    import io

    runs = _tiny_runs()[:2]
    for follow_up, more, bound in ((_follow, "+", "ETA >= "), (None, "", "ETA ")):
        stream = io.StringIO()
        run_batch(runs, "numpy", tmp_path, tmp_path, workers=1, progress=stream, follow_up=follow_up)
        lines = stream.getvalue().splitlines()
        assert lines[0].startswith(f"[  1/{len(runs)}{more} runs]") and bound in lines[0], lines[0]
        assert ("ETA >= " in lines[0]) == bool(more)


def test_batch_refuses_repeated_keys(tmp_path):
    runs = _tiny_runs()
    with pytest.raises(ValueError, match="unique"):
        run_batch(runs + runs[:1], "numpy", tmp_path, tmp_path, workers=1, progress=None)


# --- what the alternatives take as unchanged ------------------------------------------------------

def _same_logs(a, b):
    return all(np.array_equal(getattr(a, g), getattr(b, g)) for g in ("state", "torques", "controller_state"))


def test_runs_that_never_reach_the_limit_are_the_same_without_it():
    """A run whose torques stay within the limit is the same bit for bit without one (the
    alternative 'torque limit none' reruns only the runs that reached it)."""
    backend = NumpyBackend("derived")
    control, scenarios, params = load_control(), load_scenarios(), load_params()
    run = inner_run("control_rasmc_direct", control.vector(), params, scenarios, 0.1)
    limited = simulate(run, backend)
    assert limited.saturation.episodes == 0
    free = simulate(dataclasses.replace(run, gains=control.with_actuator(torque_limit=0.0).vector()), backend)
    assert _same_logs(limited, free)
    # ... and a constant reference gives the same rates by either rule ('reference rates' reruns
    # only the trajectories)
    rates = simulate(dataclasses.replace(run, gains=control.with_reference_rates("difference").vector()), backend)
    assert _same_logs(limited, rates)


@pytest.mark.parametrize("name", ["circle", "hexagon"])   # a curve with a vectorised table, a path without
def test_trajectory_reference_pickles_as_the_trajectory_s(name):
    """The batch's picklable reference gives the trajectory's values, and its vectorised table
    where the trajectory has one (what the whole-run backend samples)."""
    trajectory = load_scenarios().trajectories[name]
    plain, ours = reference(trajectory), pickle.loads(pickle.dumps(TrajectoryReference(trajectory)))
    times = np.arange(0.0, 0.5, 1e-3)
    assert all(np.array_equal(ours(t), plain(t)) for t in times[::50])
    assert hasattr(ours, "table") == hasattr(plain, "table")
    if hasattr(plain, "table"):
        assert np.array_equal(ours.table(times), plain.table(times))
