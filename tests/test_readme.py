"""Every example of README.md runs, as written, in a copy of the checkout.

The blocks are read from the README itself (no hand-kept copy): each ```python block runs in a
fresh interpreter, each line of a ```sh block in bash. Two adjustments, both through the
environment so that the command text stays the README's: ``PYTHON`` names this interpreter
(make would otherwise build a .venv in the copy), and ``SCENARIOS`` names a shortened scenario
file so that ``make paper`` takes seconds. ``make test`` is the command running this test; it
is checked to be what ``.ci/run`` calls instead of being run again.
"""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from tests.readme import README, TEST_COMMAND, blocks, commands
from tests.support import ROOT, run_cli, user_environment

#: What a failed run's `log.failure` starts with (`twip.simulation.evaluation.outcome.failure_kind`).
FAILURE_KINDS = r"fall:|speed runaway|saturation held|non-finite"

pytestmark = [pytest.mark.cc,  # make, and the C backend of `make paper`
              pytest.mark.xdist_group("readme")]  # one worker builds the README checkout


def test_the_readme_has_examples():
    assert len(blocks("python")) >= 3 and TEST_COMMAND in commands() and "make" in commands()


@pytest.mark.parametrize("command", [c for c in commands() if c != TEST_COMMAND])
def test_shell_command_runs(readme_checkout, command):
    _, results = readme_checkout
    result = results[command]
    assert result.returncode == 0, f"{command}:\n{result.stdout[-2000:]}\n{result.stderr[-2000:]}"


def test_main_job_prints_the_summary(readme_checkout):
    _, results = readme_checkout
    assert "generated/: current for these inputs" in results["make"].stdout


def test_the_test_command_is_what_ci_runs():
    assert re.search(rf"^\s*{TEST_COMMAND}\s*$", (ROOT / ".ci" / "run").read_text(), flags=re.M)


@pytest.mark.parametrize("index", range(len(blocks("python"))))
def test_python_block_runs(readme_checkout, index):
    copy, _ = readme_checkout
    block = blocks("python")[index]
    result = subprocess.run([sys.executable, "-c", block], cwd=copy, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    if 'or "stayed up"' in block:   # an example that says whether its run failed: every one stays up
        assert "stayed up" in result.stdout and not re.search(FAILURE_KINDS, result.stdout), result.stdout


def test_every_make_target_named_exists(readme_checkout):
    copy, _ = readme_checkout
    section = README.split("## Make targets")[1].split("\n## ")[0]
    targets = set(re.findall(r"`make ([a-z-]+)`", section))
    assert {"generate", "test", "paper", "bench", "clean"} <= targets
    for target in sorted(targets):
        result = subprocess.run(["make", "-n", f"PYTHON={sys.executable}", target], cwd=copy,
                                capture_output=True, text=True, env=user_environment())
        assert result.returncode == 0, (target, result.stderr)


def test_every_command_line_option_shown_exists():
    rows = re.findall(r"^\| `twip ([a-z-]+)([^`]*)` \|", README, flags=re.M)
    assert {command for command, _ in rows} == {"derive", "generate", "check", "paper-diff", "summary", "paper",
                                                "lqr", "verify", "campaign", "experiment"}
    for command, options in rows:
        text = run_cli(command, "--help").stdout
        for option in re.findall(r"--[a-z-]+", options):
            assert option in text, (command, option)


def test_the_c_prototype_shown_is_the_generated_one(committed_generated):
    (block,) = blocks("c")
    header = (committed_generated / "derived" / "twip_derived_param.h").read_text()
    macros = dict(re.findall(r"#define TWIP_DERIVED_PARAM_(\w+) (\d+)", header))
    sizes = {f"TWIP_DERIVED_PARAM_{name}": value for name, value in macros.items()}
    declared = re.sub(r"TWIP_DERIVED_PARAM_\w+", lambda m: sizes.get(m.group(0), m.group(0)), " ".join(header.split()))
    assert " ".join(block.split()) in declared


def test_the_timings_table_is_the_benchmarks_and_can_be_replaced():
    """The README's timings come from bench/timings.py: its markers are there, and the script
    replaces exactly what lies between them (a README without them is refused)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("timings", ROOT / "bench" / "timings.py")
    timings = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(timings)
    assert README.count(timings.BEGIN) == 1 and README.count(timings.END) == 1
    block = timings.table([("`make`", 12.3, 0), ("`make paper`", 61.0, 2)], "header")
    replaced = timings.replace_table(README, block)
    assert "| `make` | 12 |" in replaced and "| `make paper` | 61 (failed, exit 2) |" in replaced
    assert replaced.split(timings.BEGIN)[0] == README.split(timings.BEGIN)[0]
    assert replaced.split(timings.END)[1] == README.split(timings.END)[1]
    with pytest.raises(ValueError, match="timings"):
        timings.replace_table("no markers", block)
