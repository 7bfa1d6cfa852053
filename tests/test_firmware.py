"""The firmware (firmware/, issue 9): it builds warning-free, carries no double precision, boots on
QEMU's mps2-an386 and gives the torques of the host build of the same code, and its controller
runtime survives a fuzzer under ASan and UBSan."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from tests.firmware_build import ROOT, build_firmware, make
from twip.params.names import Gain, State
from twip.simulation.loop.backends import generated_module
from twip.simulation.loop.host_build import compile_shared
from twip.simulation.mcu.elfcheck import summary

pytestmark = [pytest.mark.cc, pytest.mark.xdist_group("firmware")]

#: Fuzzed steps: the issue's 10^6 (about 1 s under the sanitizers).
FUZZ_STEPS = 1_000_000
#: Tolerance of QEMU against the host build, as a multiple of the float32 noise floor (the largest
#: |tau_f32 - tau_f64| of the host on the same inputs). Both builds round in float32, with different
#: libm (newlib, glibc) and so different last bits; each is within the floor of the double result,
#: so by the triangle inequality they are within twice the floor of each other.
NOISE_FLOOR_MULTIPLE = 2.0


@pytest.fixture(scope="module")
def firmware(tmp_path_factory):
    return build_firmware(tmp_path_factory)


def elfcheck(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "twip.simulation.mcu.elfcheck", *map(str, args)],
                          capture_output=True, text=True)


def test_report_gives_flash_ram_and_bounded_stack_of_every_law(firmware):
    report = (firmware / "report.txt").read_text()
    assert re.search(r"twip-example.elf: flash \d+ B, RAM \d+ B", report)
    for law in ("p_d", "p_b", "s_d", "s_b", "2s_d", "2s_b", "stw_direct", "rasmc_direct"):
        line = next(line for line in report.splitlines() if f"twip_derived_fw_control_{law}:" in line)
        assert re.search(r": \d+ B", line) and re.search(r"(sin|cos|atan2|tanh)f", line), line   # reaches libm
    # the whole loop too, bounded, and at least as deep as the controller it calls (its laws resolved)
    depth = {name: int(b) for name, b in re.findall(r"^  (twip_loop_step|twip_ctrl_step): (\d+) B", report, re.M)}
    assert depth["twip_loop_step"] > depth["twip_ctrl_step"] > 0, depth
    assert "unbounded" not in report
    assert "twip_loop_step" in summary(report)   # and in the short table make firmware prints


def test_an_edit_of_the_targets_flags_rebuilds_the_objects(firmware):
    """make -q: the session's build is up to date, and with the target's settings file (its flags)
    taken as edited (-W), the library and the PIL ELF are not: their objects compile again."""
    for target in ("libtwip_derived_fw.a", "twip-pil.elf"):
        assert make(firmware, "-q", str(firmware / target)).returncode == 0, target
        assert make(firmware, "-q", "-W", "firmware/targets/cortex-m4f.mk", str(firmware / target)).returncode == 1


def test_no_double_precision_in_the_firmware(firmware):
    result = elfcheck("symbols", firmware / "mps2-an386" / "twip-example.elf", firmware / "twip-pil.elf")
    assert result.returncode == 0, result.stderr


@pytest.mark.slow   # a second firmware build, in double
def test_a_double_build_is_named(firmware):
    """The wrong input: the float64 laws on this core pull in soft-double helpers and double libm."""
    result = make(firmware, f"{firmware}/twip-pil-f64.elf")
    assert result.returncode == 0, result.stderr
    result = elfcheck("symbols", firmware / "twip-pil-f64.elf")
    assert result.returncode == 1
    assert "__aeabi_dmul" in result.stderr and re.search(r"\bsin\b", result.stderr)


def test_a_double_promotion_breaks_the_build(firmware, tmp_path):
    """The warning flags are errors on the target: one float promoted to double fails."""
    flags = dict(line.split("=", 1) for line in make(firmware, "firmware-flags").stdout.splitlines())
    source = tmp_path / "promote.c"
    source.write_text("float half(float x);\nfloat half(float x) { return x * 0.5; }\n")
    result = subprocess.run([flags["CC"], *flags["CFLAGS"].split(), "-c", str(source), "-o", str(tmp_path / "p.o")],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode != 0 and "double-promotion" in result.stderr


def read_torques(text: str) -> tuple[np.ndarray, np.ndarray]:
    """(torques (n, 2) float32, faults (n,)) from the example's lines 'period tau_l tau_r faults' (hex)."""
    rows = [line.split()[:4] for line in text.splitlines() if re.match(r"[0-9a-f]{8}( [0-9a-f]{8}){3}( |$)", line)]
    words = np.array([[int(word, 16) for word in row] for row in rows], dtype=np.uint32)
    assert (words[:, 0] == np.arange(len(words))).all()
    return words[:, 1:3].copy().view(np.float32), words[:, 3]


def canned_inputs(firmware):
    """The example's gains, torque limit, measurements and references, read from twip_app_data.c."""
    text = (firmware / "twip_app_data.c").read_text()

    def numbers(name):
        body = re.search(rf"{name}\[[^=]*= \{{(.*?)\}};", text, re.S).group(1)
        words = re.findall(r"-?(?:NAN|INFINITY|[0-9.e+-]+)f?", body)
        return np.array([float(w.rstrip("f").replace("INFINITY", "inf").replace("NAN", "nan")) for w in words])

    limit = float(re.search(r"twip_app_torque_limit = ([0-9.e+-]+)f", text).group(1))
    return numbers("twip_app_gains"), limit, numbers("twip_app_measurements").reshape(-1, 8), \
        numbers("twip_app_references").reshape(-1, len(generated_module("derived").REFERENCE))


def replay(library, single, gains, limit, measurements, references, code):
    """The runtime's rules (guard, law, saturation) around a host build of the law: the firmware's
    float32 law (no diagnostics), or the host's double law."""
    import ctypes
    real, dtype = (ctypes.c_float, np.float32) if single else (ctypes.c_double, np.float64)
    function = getattr(ctypes.CDLL(str(library)), "twip_derived_fw_control_2s_b" if single else
                       "twip_derived_control_2s_b")
    c = np.zeros(len(code.CONTROLLER_STATE), dtype)
    out = []
    for x, r in zip(measurements, references):
        if not (np.isfinite(x).all() and np.isfinite(r).all()) or abs(x[6]) > np.pi / 2:
            out.append([0.0, 0.0])
            continue
        args = [np.asarray(a, dtype) for a in (x, r, c, gains)]
        u, c_next, diag = np.zeros(2, dtype), np.zeros_like(c), np.zeros(len(code.DIAGNOSTICS), dtype)
        outputs = (u, c_next) if single else (u, c_next, diag)
        pointers = [a.ctypes.data_as(ctypes.POINTER(real)) for a in (*args, *outputs)]
        function(*pointers)
        c = c_next
        out.append(np.clip(u, -limit, limit))
    return np.array(out, dtype=float)


def test_example_boots_on_qemu_and_matches_the_host_build(firmware, tmp_path, host_build):
    console = tmp_path / "console.txt"
    qemu = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
                           "-chardev", f"file,id=out,path={console}",
                           "-semihosting-config", "enable=on,target=native,chardev=out",
                           "-kernel", str(firmware / "mps2-an386" / "twip-example.elf")],
                          capture_output=True, text=True, stdin=subprocess.DEVNULL)
    assert qemu.returncode == 0, qemu.stderr
    text = console.read_text()
    assert text.startswith("twip: period") and text.endswith("twip: done\n")
    host = subprocess.run([str(firmware / "host" / "twip-example")], capture_output=True, text=True, check=True)
    target_tau, target_faults = read_torques(text)
    host_tau, host_faults = read_torques(host.stdout)
    assert len(target_tau) == len(host_tau) == 60
    np.testing.assert_array_equal(target_faults, host_faults)
    assert set(target_faults[20:23]) == {1, 2, 4}   # the canned NaN tilt, fallen tilt, infinite reference

    code = generated_module("derived")
    gains, limit, measurements, references = canned_inputs(firmware)
    generated = ROOT / "generated" / "derived"
    firmware_law = generated / "firmware" / "twip_derived_fw_control_2s_b.c"
    f32 = replay(compile_shared(firmware_law, host_build, True, include_dirs=(firmware_law.parent,),
                                depends=(firmware_law.parent / "twip_derived_fw.h",)), True, gains, limit,
                 measurements, references, code)
    f64 = replay(compile_shared(generated / "twip_derived.c", host_build, False), False, gains, limit,
                 measurements, references, code)
    np.testing.assert_array_equal(f32.astype(np.float32), host_tau)   # the replay is the host build
    floor = np.abs(f32 - f64).max()
    assert 0 < floor < 0.01 * limit
    difference = np.abs(target_tau.astype(float) - host_tau).max()
    assert difference <= NOISE_FLOOR_MULTIPLE * floor, (difference, floor)


def test_fuzzed_step_never_gives_a_non_finite_torque(firmware):
    result = subprocess.run([str(firmware / "host" / "twip-fuzz"), str(FUZZ_STEPS)], capture_output=True, text=True)
    assert result.returncode == 0 and result.stderr == "", result.stderr
    ran, guarded = (int(v) for v in re.search(r"(\d+) through the law, (\d+) stopped", result.stdout).groups())
    assert ran > FUZZ_STEPS // 2 and guarded > FUZZ_STEPS // 10   # both paths are exercised


def test_fuzzer_catches_the_bare_law(firmware):
    """The wrong input: without the runtime's guard, NaN measurements give NaN torques."""
    result = subprocess.run([str(firmware / "host" / "twip-fuzz"), "20000", "--raw"], capture_output=True, text=True)
    assert result.returncode == 1 and "nan" in result.stderr


#: Frames of the loop's fuzz in the fast tier: 24 blocks of 10^4 (every law with every estimator set
#: once, each with its bad bursts and a recovery), about 1.5 s under the sanitizers. The issue's 10^6
#: run in bench/firmware.py.
LOOP_FUZZ_FRAMES = 240_000
LOOP_FUZZ_SUMMARY = re.compile(r"(\d+) frames, (\d+) flagged, (\d+) bad duties, (\d+) bad frames unflagged, "
                               r"(\d+) of (\d+) recoveries failed")


def loop_fuzz(binary, frames=LOOP_FUZZ_FRAMES):
    """(return code, stderr, the summary's counts by name) of a run of twip-fuzz-loop."""
    result = subprocess.run([str(binary), str(frames)], capture_output=True, text=True)
    names = ("frames", "flagged", "bad_duties", "unflagged", "not_recovered", "recoveries")
    found = LOOP_FUZZ_SUMMARY.search(result.stdout)
    assert found, result.stdout + result.stderr
    return result.returncode, result.stderr, dict(zip(names, map(int, found.groups())))


def test_fuzzed_loop_gives_bounded_duties_flags_bad_frames_and_recovers(firmware):
    code, stderr, counts = loop_fuzz(firmware / "host" / "twip-fuzz-loop")
    assert code == 0 and stderr == "", stderr
    assert counts["frames"] == LOOP_FUZZ_FRAMES and counts["flagged"] > LOOP_FUZZ_FRAMES // 100
    assert counts["recoveries"] >= 24   # one at least per law and estimator set


#: Mutations of firmware/src/twip_loop.c the loop's fuzz must catch: (original, replacement) pairs,
#: each original found exactly once, and the count of the summary that must become non-zero.
LOOP_MUTATIONS = {
    # the gyro's hold, the estimate's hold and the duty's guard gone: a NaN gyro reaches the motors
    "nan_duty": ([("    if (ok) {\n", "    if (1) {\n"), ("if (!isfinite(x_hat[i])) {", "if (0) {"),
                  ("if ((command.faults & TWIP_CTRL_FAULTS) || !isfinite(duty))", "if (0)")], "bad_duties"),
    # the duty's clamp gone: tau / T_s + w / w_0 beyond +-1
    "unclamped": ([("duty = duty > 1.0f ? 1.0f : (duty < -1.0f ? -1.0f : duty);", "")], "bad_duties"),
    # a bad range left out without its flag
    "range_unflagged": ([("faults |= TWIP_LOOP_RANGE_BAD;", ";")], "unflagged"),
}


@pytest.mark.parametrize("mutation", list(LOOP_MUTATIONS))
def test_loop_fuzz_catches_a_mutated_loop(firmware, tmp_path, mutation):
    """The wrong input: the fuzz of a loop with a guard or a flag taken out fails, naming what it saw."""
    source = (ROOT / "firmware" / "src" / "twip_loop.c").read_text()
    replacements, count = LOOP_MUTATIONS[mutation]
    for original, replacement in replacements:
        assert source.count(original) == 1, original
        source = source.replace(original, replacement)
    mutated = tmp_path / "twip_loop.c"
    mutated.write_text(source)
    build = tmp_path / "build"
    # the session's sanitized law objects, their times kept: make recompiles only the mutated loop
    shutil.copytree(firmware / "host" / "obj-san", build / "host" / "obj-san")
    result = make(build, f"{build}/host/twip-fuzz-loop", FW_BUILD=str(build), FW_FUZZ_LOOP_SOURCE=str(mutated))
    assert result.returncode == 0, result.stderr
    code, stderr, counts = loop_fuzz(build / "host" / "twip-fuzz-loop", 50_000)
    assert code == 1 and counts[count] > 0, (counts, stderr)
    if mutation == "nan_duty":
        assert "nan" in stderr


def _runtime(firmware):
    """init(torque_limit, gains, saturation_periods) -> status and step(x) -> (tau, faults) through
    twip_ctrl_init and twip_ctrl_step of the PIL ELF (the config struct written field by field)."""
    from twip.simulation.mcu.pil import Target
    target = Target(firmware / "twip-pil.elf")
    address = target.address

    def init(torque_limit, gains, saturation_periods=0):
        target.write("twip_pil_k", np.float32(gains))
        header = np.array([address("twip_derived_fw_control_2s_b_law"), address("twip_pil_k")], np.uint32)
        limits = np.array([torque_limit] + [1e4] * 8, np.float32)
        limits[1 + State.theta] = np.pi / 2
        tail = np.array([saturation_periods], np.uint32)
        target.write("twip_pil_config", np.concatenate([header.view(np.uint8), limits.view(np.uint8),
                                                        tail.view(np.uint8)]))
        target.call("twip_ctrl_init", address("twip_pil_ctrl"), address("twip_pil_config"))
        return int(np.int32(np.uint32(target.result)))

    def step(x, r=(1.0, 0.0, 1.5, 0.5, 0.5, 0.0, 0.0)):
        target.write("twip_pil_measurement", np.float32(x))
        target.write("twip_pil_reference", np.float32(r))
        target.call("twip_ctrl_step", *(address(f"twip_pil_{n}") for n in ("ctrl", "measurement", "reference",
                                                                           "command")))
        command = target.read("twip_pil_command", np.uint32, 3)
        return command[:2].copy().view(np.float32), int(command[2])

    return init, step


#: twip_ctrl_status_t (firmware/include/twip_ctrl.h).
STATUS = {"ok": 0, "null": -1, "gain_nonfinite": -2, "form": -3, "torque_limit": -4, "measurement_limit": -5}


def test_init_says_which_check_refused_the_gains(firmware):
    init, _ = _runtime(firmware)
    gains = np.float32(canned_inputs(firmware)[0])
    assert init(1.0, gains) == STATUS["ok"]
    assert init(0.0, gains) == STATUS["torque_limit"] and init(np.nan, gains) == STATUS["torque_limit"]
    for slot, value, status in ((Gain.rasmc_model_based, 0.0, "form"),   # a form the firmware does not compute
                                (Gain.anti_windup, 0.0, "form"),         # the anti-windup off: refused
                                (Gain.k_1, np.nan, "gain_nonfinite")):
        wrong = gains.copy()
        wrong[slot] = value
        assert init(1.0, wrong) == STATUS[status], slot.name


def test_nan_measurement_sets_the_fault_flag_on_the_target(firmware):
    """Through twip_ctrl_init and twip_ctrl_step on the emulated core: a finite measurement runs the
    law; a NaN tilt (the wrong input) gives zero torque and the flag."""
    init, step = _runtime(firmware)
    assert init(1.0, canned_inputs(firmware)[0]) == 0
    x = np.zeros(8)
    x[State.theta] = 0.1
    tau, faults = step(x)
    assert faults & 0x2F == 0 and np.all(tau != 0) and np.all(np.abs(tau) <= 1.0)
    x[State.theta] = np.nan
    tau, faults = step(x)
    assert faults == 0x01 and np.all(tau == 0)


def test_a_torque_held_at_its_limit_is_a_fault_and_the_state_recovers(firmware):
    """A stuck tilt of 0.5 rad holds both torques at a small limit: after saturation_periods periods the
    runtime raises TWIP_CTRL_SATURATION_HELD (zero torque, state reset); a good measurement afterwards
    runs the law again. An integrator held at its bound is flagged TWIP_CTRL_STATE_AT_BOUND."""
    init, step = _runtime(firmware)
    assert init(0.05, canned_inputs(firmware)[0], saturation_periods=20) == 0
    stuck = np.zeros(8)
    stuck[State.theta] = 0.5
    flags = [step(stuck)[1] for _ in range(25)]
    assert all(f & 0x10 for f in flags[:20]) and not any(f & 0x20 for f in flags[:20])
    assert flags[20] & 0x20 and not flags[21] & 0x20        # held: a fault once, then counted afresh
    upright = np.zeros(8)
    tau, faults = step(upright)
    assert faults & 0x2F == 0 and np.all(np.isfinite(tau))
    # 30 m behind the reference with a stuck (zero) speed: v_d is held at v_d_limit, e_xv integrates
    # e_v = -1.1 m/s and reaches its bound of 2 m within 2 s
    assert init(1.0, canned_inputs(firmware)[0]) == 0
    flags = [step(upright, r=(30.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0))[1] for _ in range(2000)]
    assert not any(f & 0x40 for f in flags[:1000]) and all(f & 0x40 for f in flags[-100:])


def test_example_prints_torques_in_decimal_with_fault_names(firmware):
    host = subprocess.run([str(firmware / "host" / "twip-example")], capture_output=True, text=True, check=True)
    lines = [line for line in host.stdout.splitlines() if re.match(r"[0-9a-f]{8} ", line)]
    tau, faults = read_torques(host.stdout)
    for line, (left, right), flags in zip(lines, tau, faults):
        words = line.split()
        assert float(words[4]) == pytest.approx(left, abs=5e-7) and float(words[5]) == pytest.approx(right, abs=5e-7)
        assert (words[6] == "none") == (flags == 0)
    assert "measurement-nonfinite" in host.stdout and "measurement-range" in host.stdout
