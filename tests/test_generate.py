"""generated/ is committed, current, deterministic, and only what a change makes stale is rewritten."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.support import write_params
from twip.cli import main
from twip.codegen.generate import Group, _render, all_groups, generate
from twip.params import load_params
from twip.verify.staleness import stale_generated_files

BAKED = {rel for g in all_groups() if g.flavour in ("baked", "firmware") for rel in g.files()}
PARAM = {rel for g in all_groups() if g.flavour == "param" for rel in g.files()}


@pytest.mark.slow   # renders every group (the end-to-end tier)
def test_committed_generated_is_current(params, committed_generated):
    """The CI staleness test: a fresh generation into a temporary folder equals generated/."""
    stale = stale_generated_files(params, committed_generated)
    assert not stale, "stale generated files (run `make generate` and commit): " + ", ".join(stale)


@pytest.mark.slow   # a full regeneration in another interpreter
@pytest.mark.parametrize("hash_seed", ["4242"])
def test_generation_is_independent_of_hash_seed(hash_seed):
    """Byte-identical output whatever the interpreter's string-hash seed (set and dict order):
    `twip check` passes on the committed tree under a fixed seed other than the one generated/ was
    written with (every other subprocess of the suite, make's included, runs with a random one)."""
    env = dict(os.environ, PYTHONHASHSEED=hash_seed)
    result = subprocess.run([sys.executable, "-m", "twip", "check"], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr
    assert "every generated file is what the current inputs give" in result.stdout


def test_rendering_twice_gives_the_same_bytes(params):
    """Two renderings from scratch (not the process's kept one)."""
    group = Group("derived", "baked")
    assert _render(group, params) == _render(group, params)


@pytest.mark.slow   # a full regeneration: the failing case of test_committed_generated_is_current
def test_staleness_names_the_stale_file(params, generated_copy, capsys):
    edited = generated_copy / "derived" / "twip_derived_f32.c"
    edited.write_text(edited.read_text().replace("sinf(", "sin(", 1))
    (generated_copy / "paper" / "param.py").unlink()
    assert stale_generated_files(params, generated_copy) == ["derived/twip_derived_f32.c", "paper/param.py"]
    # the command in this process (its rendering is the one above; the hash-seed test runs it in a new one)
    assert main(["check", "--out", str(generated_copy)]) == 1
    assert f"stale: {edited}" in capsys.readouterr().err


@pytest.mark.slow   # regenerates the baked groups
def test_changing_m_regenerates_the_baked_files_only(params, tmp_path, generated_copy):
    mass = 1.5 * params.values["m"]
    heavier = load_params(write_params(tmp_path / "twip.toml", m=mass))
    before = {rel: (generated_copy / rel).read_bytes() for rel in BAKED | PARAM}
    lines = []
    written = generate(heavier, generated_copy, report=lines.append)
    assert set(written) == BAKED
    assert all((generated_copy / rel).read_bytes() == before[rel] for rel in PARAM)
    assert all((generated_copy / rel).read_bytes() != before[rel] for rel in BAKED)
    assert sorted(" ".join(line.split("(")[0].split()) for line in lines) == [
        "regenerated derived/baked", "regenerated derived/firmware", "regenerated paper/baked",
        "regenerated paper/firmware", "up to date derived/interval", "up to date derived/param",
        "up to date paper/interval", "up to date paper/param"]
    assert f"'m': {mass!r}" in (generated_copy / "derived" / "baked.py").read_text()
    # and then the staleness test passes again, for the new values
    assert stale_generated_files(heavier, generated_copy) == []


def test_second_run_writes_nothing_and_touches_current_files(params, generated_copy):
    old = 1_000_000_000
    for path in generated_copy.rglob("*"):
        os.utime(path, (old, old))
    lines = []
    assert generate(params, generated_copy, report=lines.append) == []
    assert all(line.startswith("up to date") for line in lines) and len(lines) == len(all_groups())
    for rel in BAKED | PARAM:
        assert (generated_copy / rel).stat().st_mtime > old  # newer than its prerequisites for make


def test_generated_files_carry_the_banner(committed_generated, params):
    for rel in BAKED | PARAM:
        head = "\n".join((committed_generated / rel).read_text().splitlines()[:10])
        assert "DO NOT EDIT" in head
        assert "dynamics derivation: sha256 " in head and "control laws: sha256 " in head and "inputs: " in head
        assert "sympy 1.14.0" in head and "casadi 3.8.2" in head
        if rel in BAKED:
            assert "parameter values (baked in): " + ", ".join(
                f"{name} = {value!r}" for name, value in params.values.items()) in head


def test_formatting_of_the_parameter_file_changes_nothing(params, tmp_path, generated_copy):
    """A comment, another file name and an integer for a whole-number float are the same values:
    no generated file is rewritten, and none is stale."""
    text = params.path.read_text().replace("m = 2.0 ", "m = 2 ") if params.values["m"] == 2.0 else \
        params.path.read_text()
    restyled = tmp_path / "my_vehicle.toml"
    restyled.write_text("# my vehicle, same values\n" + text + "\n# the end\n")
    same = load_params(restyled)
    assert same.sha256 != params.sha256 and same.values_sha256 == params.values_sha256
    assert generate(same, generated_copy, report=lambda line: None) == []
    assert stale_generated_files(same, generated_copy) == []


def test_other_values_are_named_with_the_command_that_fixes_them(params, tmp_path, generated_copy):
    from twip.verify.staleness import baked_value_mismatches

    heavier = load_params(write_params(tmp_path / "heavy.toml", m=1.5 * params.values["m"]))
    assert baked_value_mismatches(params, generated_copy) == []
    generate(heavier, generated_copy, models=("derived",), flavours=("baked",), report=lambda line: None)
    (line,) = baked_value_mismatches(params, generated_copy)
    assert f"m = {heavier.values['m']!r} there, {params.values['m']!r} in {params.path.name}" in line
    assert f"run `twip generate --params {params.path} --out {generated_copy}`" in line
