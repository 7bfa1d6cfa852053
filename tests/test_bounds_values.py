"""Bounded work for every value a settings file admits: an absurd value is refused in one line that
names its range, and values that are each physical but together make a run (or a command's runs)
too long or its log too large are refused in one line naming the key that sets the size. Sizes are
counted (control periods, RK4 steps, logged rows), never timed."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tests.support import run_cli, short_scenarios
from twip.params import DEFAULT_PARAMS_PATH, ParamsError, load_params
from twip.params.control import DEFAULT_CONTROL_PATH, load_control
from twip.params.experiment import DEFAULT_EXPERIMENT_PATH
from twip.params.ranges import PARAMETERS
from twip.params.run_bounds import MAX_LOG_ROWS, MAX_PERIODS, MAX_RK4_STEPS, run_size
from twip.params.scenarios import DEFAULT_SCENARIOS_PATH, load_scenarios
from twip.simulation import NumpyBackend, scenario_run, simulate
from twip.simulation.loop.whole_run import WholeRunBackend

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


# --- physical values whose product is not: the size of one run, and of a command's runs --------------------

#: (file, line, replacement, command, key, expected). Each value is within its own range.
TOO_LARGE_TOGETHER = [
    # a day of the circle logged every 10 ms: 8.64e6 rows of 448 B
    (SCENARIOS, "duration = 30.0", "duration = 86400.0", "paper", "trajectory.circle.duration",
     f"at most {MAX_LOG_ROWS:.0e}".replace("e+0", "e") + " logged rows in a run"),
    # twip verify logs every control period: 30 s at 100 kHz is 3e6 rows
    (CONTROL, "rate_hz = 1000.0", "rate_hz = 100000.0", "verify", "trajectory.circle.duration",
     "logged rows in a run"),
    # 1000 RK4 steps a period: the study's twins (twice the steps) at its 10 kHz probe rate
    (SCENARIOS, "substeps = 1 ", "substeps = 1000 ", "paper", "simulation.substeps", "RK4 steps in a run"),
    # a log row every period over the study's ~1100 runs: 3.5e7 rows, 16 GB
    (SCENARIOS, "log_period = 0.01 ", "log_period = 0.001 ", "paper", "simulation.log_period",
     "logged rows over the"),
    # a log period longer than the shortest run
    (SCENARIOS, "log_period = 0.01 ", "log_period = 100.0 ", "paper", "simulation.log_period",
     "a number in [0.001, 20] s"),
    # a 1 Hz loop logged every 10 ms: the log period is below the control period
    (CONTROL, "rate_hz = 1000.0", "rate_hz = 1.0", "verify", "simulation.log_period", "a number in [1, 20] s"),
    # the true state's replicas run with up to `replicas` times the RK4 steps: 100 x 1000 steps a period
    (EXPERIMENT, "replicas = 3", "replicas = 100", "experiment", "trajectory.duration", "RK4 steps in a run"),
]


@pytest.mark.parametrize("source, old, new, command, key, expected", TOO_LARGE_TOGETHER,
                         ids=[f"{row[3]}-{row[2].strip()}" for row in TOO_LARGE_TOGETHER])
def test_physical_values_too_large_together_are_one_line(tmp_path, source, old, new, command, key, expected):
    out = tmp_path / "out"
    if source == EXPERIMENT:   # with 1000 RK4 steps a period in its scenario file
        scenarios = _edited(tmp_path, SCENARIOS, "substeps = 1 ", "substeps = 1000 ", "scenarios_1000.toml")
        path = _experiment(tmp_path, old, new)
        path.write_text(path.read_text().replace(f'"{SCENARIOS.as_posix()}"', f'"{scenarios.as_posix()}"', 1))
        result, blamed = run_cli(command, "--experiment", str(path), "--out", str(out)), path
    elif source == CONTROL:
        path = _edited(tmp_path, source, old, new)
        result, blamed = run_cli(command, "--control", str(path), "--out", str(out)), SCENARIOS
    else:
        path = _edited(tmp_path, source, old, new)
        result, blamed = run_cli(command, "--scenarios", str(path), "--out", str(out)), path
    _refused(result, blamed, key, expected, out)


def test_a_run_shorter_than_one_control_period_is_refused(tmp_path):
    """It gave an empty log and no message."""
    path = _edited(tmp_path, short_scenarios(tmp_path / "short.toml"), "duration = 0.6", "duration = 0.0004",
                   "tiny.toml")
    out = tmp_path / "out"
    result = run_cli("paper", "--scenarios", str(path), "--out", str(out))
    _refused(result, path, "inner_study.duration", "at least one control period, 0.001 s", out)


@pytest.mark.parametrize("duration, expected", [(0.0004, "at least one control period"),
                                                (1e300, "at most 1e8 control periods")])
@pytest.mark.parametrize("kind", ["whole run", "per step"])
def test_the_simulator_refuses_a_run_it_cannot_do(host_build, kind, duration, expected):
    """Its own guard, for runs built in code: a ValueError saying why, before any step (no empty log;
    no reference table of 1e302 rows, no loop of 1e303 steps)."""
    run = dataclasses.replace(scenario_run("circle", "2S-B"), duration=duration)
    backend = WholeRunBackend("derived", host_build) if kind == "whole run" else NumpyBackend("derived")
    with pytest.raises(ValueError, match=expected):
        (backend.whole_run if kind == "whole run" else lambda r: simulate(r, backend))(run)


def test_the_shipped_files_are_well_within_every_bound():
    """The sizes the bounds are stated against: the shipped study's longest run is 6.3e4 periods."""
    control, scenarios = load_control(), load_scenarios()
    for trajectory in scenarios.trajectories.values():
        size = run_size(trajectory.duration, control.dt, scenarios.substeps, scenarios.log_period)
        assert size.periods <= MAX_PERIODS / 1000 and size.rk4_steps <= MAX_RK4_STEPS / 1000
        assert size.rows <= MAX_LOG_ROWS / 100


def test_a_value_refused_by_a_reader_is_refused_by_every_reader(tmp_path):
    """The range is the file's: load_scenarios refuses what the commands refuse."""
    path = _edited(tmp_path, SCENARIOS, "substeps = 1 ", "substeps = 1001 ")
    with pytest.raises(ParamsError, match=r"simulation\.substeps': expected an integer in \[1, 1000\]"):
        load_scenarios(path)
    assert np.isfinite(load_control().dt)


# --- the generated code's constants, at the ends of the parameter ranges ---------------------------------

def test_a_constant_beyond_the_target_s_range_is_refused_by_name():
    """m = 1e308 gave "non-finite constant inf"; a float32 constant beyond 3.4e38 was written as ``inff``."""
    from twip.codegen.languages import C_DOUBLE, C_FLOAT32
    from twip.codegen.sympy_to_casadi import CodegenError

    assert C_FLOAT32.literal(3e38) == "3e+38f" and C_DOUBLE.literal(1e40) == "1e+40"
    with pytest.raises(CodegenError, match="beyond the float32 range"):
        C_FLOAT32.literal(1e40)
    with pytest.raises(CodegenError, match="non-finite constant inf .a product of the parameter file's values"):
        C_DOUBLE.literal(math.inf)


@pytest.mark.slow   # two generations of the baked flavour
@pytest.mark.parametrize("end", ["low", "high"])
def test_the_baked_constants_at_the_ends_of_the_ranges_are_float32_numbers(tmp_path, end):
    """Every parameter at the same end of its range: the baked code's constants are finite and within
    float32's normal range (measured: 1.2e-21 to 8.8e8)."""
    import re

    from twip.codegen.generate import generate

    path = tmp_path / "twip.toml"
    path.write_text("".join(f"{name} = {getattr(PARAMETERS[name], end)!r}\n" for name in PARAMETERS))
    generate(load_params(path), tmp_path / "generated", models=("derived",), flavours=("baked",), report=lambda _: None)
    body = re.sub(r"/\*.*?\*/", "", (tmp_path / "generated/derived/twip_derived_f32.c").read_text(), flags=re.S)
    literals = [float(text.rstrip("f")) for text in
                re.findall(r"(?<![\w.])(\d+\.\d*(?:e[-+]?\d+)?f|\d+e[-+]?\d+f)(?![\w.])", body)]
    assert literals and "inff" not in body
    assert all(value == 0 or 1e-30 < abs(value) < 1e30 for value in literals)
