"""The `twip` console script: bad input is one line on stderr, exit status 2, nothing written."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.support import run_cli, write_params
from twip.cli import main


def _run(*args):
    return run_cli(*args)


def test_the_console_script_runs_in_its_own_process():
    """`python -m twip` (what make calls) reaches the same entry point; every other test here calls
    it in this process."""
    result = subprocess.run([sys.executable, "-m", "twip", "--version"], capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.strip().startswith("twip ")
    result = subprocess.run([sys.executable, "-m", "twip", "generate", "--model", "nonsense"], capture_output=True,
                            text=True)
    assert result.returncode == 2 and "invalid choice: 'nonsense'" in result.stderr


@pytest.mark.parametrize("command", ["generate", "paper-diff", "summary"])
def test_bad_parameter_file_exits_2_and_writes_nothing(tmp_path, command):
    bad = write_params(tmp_path / "bad.toml", m="-2.0")
    out = tmp_path / "out"
    extra = {"generate": ["--out", str(out)], "paper-diff": ["--out", str(out / "report.md")],
             "summary": ["--build-dir", str(out), "--out", str(out / "summary.txt")]}[command]
    result = _run(command, "--params", str(bad), *extra)
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr.count("\n") == 1
    assert result.stderr.startswith(f"twip: error: {bad}: key 'm': expected a positive finite number")
    assert not out.exists()


def test_generate_into_existing_folder_changes_nothing_on_bad_input(tmp_path, generated_copy):
    before = {p: p.read_bytes() for p in generated_copy.rglob("*") if p.is_file()}
    bad = write_params(tmp_path / "bad.toml", D=None)
    assert main(["generate", "--params", str(bad), "--out", str(generated_copy)]) == 2
    after = {p: p.read_bytes() for p in generated_copy.rglob("*") if p.is_file()}
    assert after == before


def test_unknown_model_is_a_usage_error():
    result = _run("generate", "--model", "nonsense")
    assert result.returncode == 2
    assert "invalid choice: 'nonsense'" in result.stderr


@pytest.mark.slow   # a full generation into another folder
def test_another_parameter_file_generates_into_its_own_folder(tmp_path, committed_generated):
    """Without --out, only the shipped parameter file writes generated/; any other goes to
    build/generated/<stem>/ of the working directory, and says so."""
    before = {p: p.stat().st_mtime_ns for p in committed_generated.rglob("*") if p.is_file()}
    other = write_params(tmp_path / "heavy.toml", m=7.5)
    result = subprocess.run([sys.executable, "-m", "twip", "generate", "--params", str(other), "--model", "paper",
                             "--flavour", "baked"], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "writing to build/generated/heavy/" in result.stdout
    assert "'m': 7.5" in (tmp_path / "build/generated/heavy/paper/baked.py").read_text()
    assert {p: p.stat().st_mtime_ns for p in committed_generated.rglob("*") if p.is_file()} == before


def test_help_gives_every_option_a_default():
    for command in ("derive", "generate", "check", "paper-diff", "summary", "paper", "verify", "experiment"):
        text = _run(command, "--help").stdout
        options = [line.split()[0] for line in text.splitlines() if line.strip().startswith("--")
                   and not line.strip().startswith("--help")]
        assert options, command
        assert text.count("default") >= len(options), (command, text)
