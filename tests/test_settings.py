"""Controller-gain and scenario files: shipped contents, and one clear line for bad input."""

from __future__ import annotations

import subprocess
import sys

import pytest

from twip.params import ParamsError
from twip.params.settings import (
    DEFAULT_CONTROL_PATH, DEFAULT_SCENARIOS_PATH, load_control, load_scenarios,
)


def test_shipped_control_file_holds_the_paper_s_tables():
    control = load_control()
    assert control.dt == pytest.approx(1e-3)
    assert control.gains["sliding"] == {"c_1": 5.0, "c_2": 0.4, "c_3": 4.0, "alpha": 4.0, "k_1": 5.0, "k_2": 12.0,
                                        "k_3": 10.0, "k_4": 15.0, "gamma_1": 0.125, "gamma_2": pytest.approx(1 / 3)}
    assert control.gains["backstepping"] == {"lambda_1": 1.0, "lambda_2": 1.0, "lambda_3": 20.0, "lambda_4": 5.0}
    assert control.gains["pid"]["kp_theta"] == 3.0 and control.gains["pid"]["kd_v"] == 1.5


def test_shipped_scenarios():
    scenarios = load_scenarios()
    assert set(scenarios.trajectories) == {"circle", "trifolium", "hexagon"}
    assert scenarios.trajectories["trifolium"].duration == pytest.approx(3.141592653589793 / 0.05)
    assert scenarios.trajectories["hexagon"].duration == pytest.approx(6 * 4.0 / 0.5)
    assert set(scenarios.cases) == {f"case{i}" for i in range(1, 7)}


def _edited(tmp_path, source, old, new):
    path = tmp_path / source.name
    text = source.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, expected", [
    ('kind = "hexagon"', 'kind = "octagon"', "key 'trajectory.hexagon.kind': expected one of circle, trifolium, hexagon"),
    ("radius = 1.0", 'radius = "one"', "key 'trajectory.circle.radius': expected a number > 0, got str"),
    ("substeps = 1 ", "substeps = 0 ", "key 'simulation.substeps': expected an integer >= 1, got 0"),
    ("duration = 30.0", "duration = -30.0", "key 'trajectory.circle.duration': expected a finite number > 0"),
    ("log_period = 0.01", "log_period = nan", "key 'simulation.log_period': expected a finite number > 0"),
    ("start = [1.3, -0.3, 2.0943951023931953]", "start = [1.3, -0.3]", "key 'trajectory.circle.start': expected [x, y, delta]"),
])
def test_bad_scenario_entries(tmp_path, old, new, expected):
    path = _edited(tmp_path, DEFAULT_SCENARIOS_PATH, old, new)
    with pytest.raises(ParamsError) as caught:
        load_scenarios(path)
    assert str(caught.value).startswith(f"{path}: ") and expected in str(caught.value)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("old, new, expected", [
    ('rasmc_form = "model_based"', 'rasmc_form = "adaptive"', "key 'controller.rasmc_form': expected one of printed, model_based"),
    ("gamma_1 = 0.125", "gamma_1 = 0.0", "key 'sliding.gamma_1': expected a finite number > 0, got 0.0"),
    ("k_x = 1.0", "k_x = -1.0", "key 'dmlf.k_x': expected a finite number >= 0"),
    ("lambda_4 = 5.0\n", "", "key 'backstepping.lambda_4': missing"),
])
def test_bad_control_entries(tmp_path, old, new, expected):
    path = _edited(tmp_path, DEFAULT_CONTROL_PATH, old, new)
    with pytest.raises(ParamsError) as caught:
        load_control(path)
    assert str(caught.value).startswith(f"{path}: ") and expected in str(caught.value)


def test_paper_command_exits_2_on_a_bad_scenario_and_writes_nothing(tmp_path):
    path = _edited(tmp_path, DEFAULT_SCENARIOS_PATH, 'kind = "circle"', 'kind = "ellipse"')
    out = tmp_path / "paper"
    result = subprocess.run([sys.executable, "-m", "twip", "paper", "--scenarios", str(path), "--out", str(out)],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "trajectory.circle.kind" in result.stderr
    assert not out.exists()
