"""Every bad input of a command is one line on stderr, exit status 2, nothing written: an output path
that cannot be written, a bad option, a [sensors] value whichever command reads the scenario file,
a scenario file without the trajectories a command runs, a vehicle with no LQR design."""

from __future__ import annotations

import pytest

from tests.support import ROOT, run_cli
from twip.params import DEFAULT_PARAMS_PATH
from twip.params.control import DEFAULT_CONTROL_PATH
from twip.params.experiment import DEFAULT_EXPERIMENT_PATH
from twip.params.scenarios import DEFAULT_SCENARIOS_PATH

#: A shipped campaign, for the options checked before it runs.
MASS_CAMPAIGN = ROOT / "campaigns" / "examples" / "mass.toml"


def _one_line(result, *expected):
    assert result.returncode == 2, (result.stdout[-2000:], result.stderr[-2000:])
    assert result.stdout == ""
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("twip: error: "), result.stderr[-2000:]
    for text in expected:
        assert text in result.stderr, result.stderr


def _edited(tmp_path, source, old, new):
    path = tmp_path / source.name
    text = source.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("args, expected", [
    (("paper-diff", "--out", "/dev/null/x.md"), "--out /dev/null/x.md: cannot write there, /dev/null is not a folder"),
    (("summary", "--out", "/dev/null/s.txt"), "/dev/null is not a folder"),
    (("summary", "--build-dir", "/dev/null/host"), "--build-dir /dev/null/host: cannot write there"),
    (("generate", "--out", "/dev/null/generated"), "/dev/null is not a folder"),
    (("paper", "--out", "/dev/null"), "--out /dev/null: expected a folder to write, got a file"),
    (("verify", "--out", "/dev/null/deeper/still"), "/dev/null is not a folder"),
    (("experiment", "--build-dir", "/dev/null/host"), "/dev/null is not a folder"),
    (("paper-diff", "--out", "/"), "--out /: expected a file to write, got a folder"),
    (("campaign", str(MASS_CAMPAIGN), "--out", "/dev/null"), "--out /dev/null: expected a folder to write, got a file"),
    (("campaign", str(MASS_CAMPAIGN), "--out", "/dev/null/sub"), "cannot write there, /dev/null is not a folder"),
    (("campaign", str(MASS_CAMPAIGN), "--build-dir", "/dev/null"), "--build-dir /dev/null: expected a folder to write"),
    (("summary", "--generated", "/dev/null"), "--generated /dev/null: expected a folder of the generated code"),
    (("summary", "--generated", "/nonexistent-twip"),
     "--generated /nonexistent-twip: expected a folder of the generated code (twip generate writes it), got nothing"),
    (("check", "--out", "/dev/null"), "--out /dev/null: expected a folder of generated code to check, got a file"),
])
def test_an_output_that_cannot_be_written_is_one_line(args, expected):
    """paper-diff --out /dev/null/x.md was a FileExistsError traceback, after the symbolic comparison;
    campaign --out FILE a FileExistsError that left a lock behind; summary --generated MISSING a
    FileNotFoundError; check --out FILE a stale line for each of its 64 files."""
    _one_line(run_cli(*args), expected)


@pytest.mark.parametrize("workers", ["0", "-3", "100000"])
def test_experiment_workers_out_of_range(tmp_path, workers):
    """--workers 0 was accepted (a ValueError traceback once the runs began); so many workers that
    each imports NumPy and SciPy would take the machine's memory. --pil-elf is given missing too:
    --workers is refused first."""
    result = run_cli("experiment", "--workers", workers, "--pil-elf", str(tmp_path / "absent.elf"),
                     "--out", str(tmp_path / "out"))
    _one_line(result, "--workers: expected an integer in [1, ", f"got {workers}")
    assert not (tmp_path / "out").exists()


def test_a_missing_pil_elf_is_one_line_on_stderr(tmp_path):
    """It was printed on stdout."""
    elf = tmp_path / "absent.elf"
    _one_line(run_cli("experiment", "--pil-elf", str(elf), "--out", str(tmp_path / "out")),
              f"--pil-elf {elf}: no such file")


@pytest.mark.cc
def test_a_pil_elf_that_is_not_the_pil_image_is_one_line(tmp_path):
    """A file that is no ELF, and an ELF without the PIL harness (here a host program; the example
    firmware is another): an ELFError and a KeyError traceback, after the settings were read."""
    import subprocess

    text = tmp_path / "notes.txt"
    text.write_text("not an image\n")
    _one_line(run_cli("experiment", "--pil-elf", str(text), "--out", str(tmp_path / "out")),
              f"--pil-elf {text}: not an ELF image")
    source, program = tmp_path / "main.c", tmp_path / "main.elf"
    source.write_text("int main(void) { return 0; }\n")
    subprocess.run(["gcc", "-o", str(program), str(source)], check=True)
    _one_line(run_cli("experiment", "--pil-elf", str(program), "--out", str(tmp_path / "out")),
              f"--pil-elf {program}: not the PIL image: it lacks twip_pil_loop, twip_pil_loop_reals, "
              "twip_pil_loop_integers and 8 more; expected build/firmware/twip-pil.elf")
    assert not (tmp_path / "out").exists()


@pytest.mark.cc
def test_a_summary_of_a_generated_folder_with_a_file_missing_fails_naming_it(generated_copy, host_build):
    """A missing generated C file was compiled anyway: a CompileError traceback from gcc."""
    (generated_copy / "derived" / "twip_derived_param.c").unlink()
    result = run_cli("summary", "--generated", str(generated_copy), "--build-dir", str(host_build))
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr[-2000:]
    assert "FAIL derived/twip_derived_param.c           missing (it or its header)" in result.stderr
    assert "generated/: STALE: derived/param" in result.stderr


#: [sensors] values twip experiment refused and twip paper and twip verify (and make paper) took.
BAD_SENSORS = [
    ("[[-6.0, -6.0, 2.0], ", "[[nan, -6.0, 2.0], ", "sensors.uwb.anchors"),
    ("dropout_probability = 0.01", "dropout_probability = 2.0", "sensors.uwb.dropout_probability"),
    ("counts_per_revolution = 1200", "counts_per_revolution = 0", "sensors.encoders.counts_per_revolution"),
]


@pytest.mark.parametrize("command", ["paper", "verify"])
@pytest.mark.parametrize("old, new, key", BAD_SENSORS, ids=[row[2] for row in BAD_SENSORS])
def test_every_command_reading_the_scenario_file_checks_its_sensors(tmp_path, command, old, new, key):
    path = _edited(tmp_path, DEFAULT_SCENARIOS_PATH, old, new)
    result = run_cli(command, "--scenarios", str(path), "--out", str(tmp_path / "out"))
    _one_line(result, f"{path}: key '{key}': expected")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command, missing", [("paper", "trifolium"), ("verify", "hexagon")])
def test_a_trajectory_a_command_runs_must_be_in_the_file(tmp_path, command, missing):
    """It was a KeyError traceback."""
    path = _edited(tmp_path, DEFAULT_SCENARIOS_PATH, f"[trajectory.{missing}]", f"[trajectory.{missing}_other]")
    result = run_cli(command, "--scenarios", str(path), "--out", str(tmp_path / "out"))
    _one_line(result, f"{path}: key 'trajectory': expected tables trajectory.circle", f"{missing}_other")


def test_verify_duration_too_short_for_its_checks(tmp_path):
    """--duration 0.01 was a ValueError traceback (a check's maximum over no sample)."""
    result = run_cli("verify", "--duration", "0.01", "--out", str(tmp_path / "out"))
    _one_line(result, "--duration: expected at least 0.28 s", "got 0.01")


def test_a_vehicle_without_an_lqr_design_is_one_line(tmp_path):
    """Physical values, each within its range, for which the discrete LQR at 1 Hz has no finite
    solution: a LinAlgError traceback."""
    params = _edited(tmp_path, DEFAULT_PARAMS_PATH, "g = 9.8 ", "g = 100.0 ")
    control = _edited(tmp_path, DEFAULT_CONTROL_PATH, "rate_hz = 1000.0 ", "rate_hz = 1.0 ")
    _one_line(run_cli("lqr", "--params", str(params), "--control", str(control)),
              f"{control}: key 'lqr': expected weights for which the vehicle of {params}",
              "has a stabilizing discrete LQR")


def test_the_experiment_checks_every_file_it_names(tmp_path):
    path = tmp_path / "experiment.toml"
    path.write_text(DEFAULT_EXPERIMENT_PATH.read_text().replace('"scenarios.toml"', f'"{tmp_path / "s.toml"}"', 1))
    (tmp_path / "s.toml").write_text(DEFAULT_SCENARIOS_PATH.read_text().replace("dropout_probability = 0.01",
                                                                                 "dropout_probability = 2.0", 1))
    for name in ("twip.toml", "control.toml"):
        (tmp_path / name).write_text((DEFAULT_PARAMS_PATH.parent / name).read_text())
    _one_line(run_cli("experiment", "--experiment", str(path), "--out", str(tmp_path / "out")),
              "s.toml: key 'sensors.uwb.dropout_probability'")
