"""Bounded work for every value a settings file admits: an absurd value is refused in one line that
names its range."""

from __future__ import annotations

import math

import pytest

from tests.support import run_cli
from twip.params import DEFAULT_PARAMS_PATH, ParamsError, load_params
from twip.params.control import DEFAULT_CONTROL_PATH
from twip.params.experiment import DEFAULT_EXPERIMENT_PATH
from twip.params.ranges import PARAMETERS
from twip.params.scenarios import DEFAULT_SCENARIOS_PATH

PARAMS, CONTROL, SCENARIOS, EXPERIMENT = DEFAULT_PARAMS_PATH, DEFAULT_CONTROL_PATH, DEFAULT_SCENARIOS_PATH, \
    DEFAULT_EXPERIMENT_PATH


def _edited(tmp_path, source, old, new, name=None):
    path = tmp_path / (name or source.name)
    text = source.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
    return path


def _experiment(tmp_path, old, new):
    """The shipped experiment file with absolute paths of the files it names, and one line changed."""
    text = EXPERIMENT.read_text()
    for name in ("twip.toml", "control.toml", "scenarios.toml"):
        text = text.replace(f'"{name}"', f'"{(EXPERIMENT.parent / name).as_posix()}"', 1)
    assert old in text, old
    path = tmp_path / "experiment.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def _refused(result, path, key, expected, out):
    """Exit 2, nothing on stdout, one line on stderr naming `path` and `key` and saying `expected`,
    and nothing written."""
    assert result.returncode == 2, (result.stdout[-2000:], result.stderr[-2000:])
    assert result.stdout == ""
    assert result.stderr.count("\n") == 1, result.stderr[-2000:]
    assert result.stderr.startswith(f"twip: error: {path}: key '{key}': expected "), result.stderr
    assert expected in result.stderr, result.stderr
    assert not out.exists()


# --- the absurd values, each through a command that read it and crashed, hung or grew ----------

#: (file, line, replacement, command, key, text of the range). The old outcome in the comment.
ABSURD = [
    (PARAMS, "m = 2.0", "m = 5e-324", "lqr", "m", "in [0.001, 1000] kg"),          # LinAlgError in verify/lqr.py
    (PARAMS, "m = 2.0", "m = 1e308", "generate", "m", "in [0.001, 1000] kg"),      # CodegenError: constant inf
    (CONTROL, "rate_hz = 1000.0", "rate_hz = 1e12", "paper", "controller.rate_hz", "in [1, 100000] Hz"),   # hang
    (SCENARIOS, "substeps = 1 ", "substeps = 1000000000000 ", "paper", "simulation.substeps",
     "an integer in [1, 1000]"),                                                   # hang
    (CONTROL, "rate_hz = 1000.0", "rate_hz = 1e-9", "paper", "controller.rate_hz", "in [1, 100000] Hz"),   # IndexError
    (CONTROL, "rate_hz = 1000.0", "rate_hz = 1e-9", "verify", "controller.rate_hz", "in [1, 100000] Hz"),  # ValueError
    (CONTROL, "k_1 = 5.0", "k_1 = 1e308", "verify", "sliding.k_1", "in [0, 1e6]"),  # OverflowError in lyapunov.py
    (SCENARIOS, "log_period = 0.01 ", "log_period = 1e-12 ", "paper", "simulation.log_period",
     "in [1e-5, 86400] s"),                                                        # a log row every period: hang
    (SCENARIOS, "duration = 30.0", "duration = 1e300", "paper", "trajectory.circle.duration",
     "in (0, 86400] s"),                                                           # ValueError in whole_run.py
    (EXPERIMENT, "replicas = 3", "replicas = 1000000000", "experiment", "experiment.replicas",
     "an integer in [2, 100]"),                                                    # memory without bound
]


@pytest.mark.parametrize("source, old, new, command, key, expected", ABSURD,
                         ids=[f"{row[3]}-{row[2].strip()}" for row in ABSURD])
def test_an_absurd_value_is_one_line_naming_its_range(tmp_path, source, old, new, command, key, expected):
    path = _experiment(tmp_path, old, new) if source == EXPERIMENT else _edited(tmp_path, source, old, new)
    out = tmp_path / "out"
    option = {PARAMS: "--params", CONTROL: "--control", SCENARIOS: "--scenarios", EXPERIMENT: "--experiment"}[source]
    result = run_cli(command, option, str(path), *(() if command == "lqr" else ("--out", str(out))))
    _refused(result, path, key, expected, out)


@pytest.mark.parametrize("name", list(PARAMETERS))
def test_every_physical_parameter_has_a_range_with_its_reason(tmp_path, name):
    bounds = PARAMETERS[name]
    assert 0 < bounds.low < bounds.high < math.inf and bounds.unit and bounds.why
    text = PARAMS.read_text()
    line = next(line for line in text.splitlines() if line.split("=")[0].strip() == name)
    path = tmp_path / "twip.toml"
    for value in (bounds.low, bounds.high):
        path.write_text(text.replace(line, f"{name} = {value!r}", 1))
        assert load_params(path).values[name] == value
    for value in (bounds.low / 2, bounds.high * 2):
        path.write_text(text.replace(line, f"{name} = {value!r}", 1))
        with pytest.raises(ParamsError) as caught:
            load_params(path)
        assert str(caught.value) == (f"{path}: key '{name}': expected {bounds.text('a positive finite number')}, "
                                     f"got {value!r}")
