"""Cost per step of the firmware's controllers on the emulated Cortex-M4F, and PIL against SIL.

Run after ``make firmware``: ``python bench/firmware.py --out build/bench-firmware.md``. For each
controller, the instructions per step (min, median, max over a closed loop, counted by
`twip.simulation.mcu.pil`) and the estimated cycles (`twip.simulation.mcu.cycles`) of the float32 build (the
firmware's laws), of a float64 build of the same laws (generated/<model>/firmware/ in C double,
soft double on this core), of the same float32 laws with their statements in CasADi's order (the
firmware's are depth first, `twip.codegen.schedule`) and of a naive float32 build without common
subexpressions (SymPy ``ccode`` of each output of the host's laws); each law's code size and the
firmware's flash, RAM and stack (``build/firmware/report.txt``). Then 2S-B and S-B on the circle and
the hexagon in closed loop on PIL, SIL float32 and the double code: the largest differences, the
float32 noise floor and the KPIs. Last the vehicle's loop (twip_loop_step): its fuzz of 10^6 frames
under ASan and UBSan, and its cycles per 1 kHz period and CPU load on an STM32F405 at 168 MHz for
each estimator set (``--loop-only``: that section alone).
"""

from __future__ import annotations

import argparse
import importlib
import subprocess
import time
from pathlib import Path

import numpy as np
import sympy as sp
from sympy.codegen.ast import float32, real

from twip.codegen.banner import GENERATOR
from twip.codegen.emit_firmware import firmware_sources
from twip.codegen.flavours import c_prefix, python_module
from twip.codegen.languages import C_DOUBLE, C_FLOAT32_FIRMWARE
from twip.derivation import load_model
from twip.params import load_params
from twip.params.control import load_control
from twip.params.names import (
    BASELINES,
    CONTROLLER_STATE_NAMES,
    GAIN_NAMES,
    REFERENCE_NAMES,
    STATE_NAMES,
    TABLE_5,
    State,
    controller_function,
)
from twip.simulation import CBackend, NumpyBackend, Run, scenario_run, simulate
from twip.simulation.evaluation.kpi import body_position_errors, cfi_pct
from twip.simulation.loop.backends import generated_module
from twip.simulation.mcu.pil import PilBackend, Target
from twip.simulation.scenarios.scenario_runs import constant_reference

ROOT = Path(__file__).resolve().parent.parent
MODEL = "derived"


def direct_run(name: str, duration: float) -> Run:
    """The inner-loop controllers: omega_d, v_d given directly (the README's example)."""
    x0 = np.zeros(len(State))
    x0[State.theta] = 0.1
    return Run(name, constant_reference(0.5, 0.5), x0, duration, load_control().vector(GAIN_NAMES),
               np.array(load_params().vector()))


def controller_run(name: str, duration: float) -> Run:
    if name.endswith("_direct"):
        return direct_run(name, duration)
    combination = {controller_function(c): c for c in TABLE_5 | BASELINES}[name]
    return scenario_run("circle", combination, duration=duration)


#: A naive law's C text beyond this many characters is not compiled: without common subexpressions
#: the laws with motor lines and bounded integrators print to tens of MB (2S-B: about 75 MB), which
#: gcc compiles in hours and 10 GB; the table gives the text's size instead.
NAIVE_MAX_CHARS = 2_000_000


def naive_source(names) -> tuple[str, dict[str, int]]:
    """float32 C of each controller's outputs u and c_next, one SymPy ``ccode`` expression per
    output, no common subexpressions, the baked parameter values substituted; and each law's text
    size in characters. Laws beyond `NAIVE_MAX_CHARS` are left out of the text."""
    model = load_model(MODEL)
    baked = importlib.import_module(python_module(MODEL, "baked"))
    slots = {}
    for array, slot_names in (("x", STATE_NAMES), ("r", REFERENCE_NAMES), ("c", CONTROLLER_STATE_NAMES),
                              ("k", GAIN_NAMES)):
        slots |= {name: sp.Symbol(f"{array}[{i}]") for i, name in enumerate(slot_names)}
    slots |= {name: sp.Float(value) for name, value in baked.PARAMETER_VALUES.items()}
    lines, sizes = ["#include <math.h>", f'#include "twip_{MODEL}_f32.h"', ""], {}
    for name in names:
        law = []
        for output in ("u", "c_next"):
            matrix = model[f"{name}:{output}"]
            # pi (the heading integrator's bound) as a float literal: -std=c99 has no M_PI
            substitution = {s: slots[s.name] for s in matrix.free_symbols} | {sp.pi: sp.Float(sp.pi, 9)}
            for i, expression in enumerate(matrix):
                text = sp.ccode(expression.xreplace(substitution), standard="C99", type_aliases={real: float32})
                law.append(f"  {output}[{i}] = {text};")
        sizes[name] = sum(len(line) for line in law)
        if sizes[name] > NAIVE_MAX_CHARS:
            continue
        lines.append(f"void twip_naive_f32_{name}(const float *x, const float *r, const float *c, const float *k, "
                     "float *u, float *c_next, float *diag);")
        lines.append(f"void twip_naive_f32_{name}(const float *x, const float *r, const float *c, const float *k, "
                     "float *u, float *c_next, float *diag)\n{\n  (void)diag;")
        lines += law + ["}\n"]
    return "\n".join(lines), sizes


def firmware_flags() -> dict[str, str]:
    """The firmware's compiler, flags and libraries (``make firmware-flags``)."""
    printed = subprocess.run(["make", "-s", "-C", str(ROOT), "firmware-flags"], check=True, capture_output=True,
                             text=True).stdout
    return dict(line.split("=", 1) for line in printed.splitlines())


def _link_pil(flags: dict[str, str], build: Path, law_objects: list[Path], include: Path, header: str,
              macro: str, defines: tuple[str, ...], symbols: list[str], name: str) -> Path:
    """pil.c for the laws of `header` (macro prefix `macro`), linked with `law_objects` like twip-pil.elf,
    keeping `symbols`."""
    pil = build / "pil.o"
    subprocess.run([flags["CC"], *flags["CFLAGS"].split(), f"-I{include}", f'-DTWIP_PIL_HEADER="{header}"',
                    f"-DTWIP_PIL_MACRO={macro}", *defines, "-c", str(ROOT / flags["PIL_SOURCE"]), "-o", str(pil)],
                   check=True, cwd=ROOT)
    elf = build / name
    undefined = [f"-Wl,--undefined={symbol}" for symbol in symbols]
    subprocess.run([flags["CC"], *flags["LDFLAGS"].split(), *undefined, "-o", str(elf), str(ROOT / flags["STARTUP"]),
                    *map(str, law_objects), str(pil), *flags["LDLIBS"].split()], check=True, cwd=ROOT)
    return elf


def build_double(names, build: Path) -> Path:
    """The firmware's laws in C double (soft double on this core), linked like twip-pil.elf."""
    flags = firmware_flags()
    build.mkdir(parents=True, exist_ok=True)
    prefix = c_prefix(MODEL, "firmware", single=False)
    banner = f"/* {GENERATOR}: the firmware's laws in C double, for bench/firmware.py only. */"
    objects = []
    for name, text in firmware_sources(MODEL, load_params(), C_DOUBLE, banner).items():
        (build / name).write_text(text)
        if name.endswith(".c"):
            objects.append(build / f"{Path(name).stem}.o")
            subprocess.run([flags["CC"], *flags["CFLAGS"].split(), f"-I{build}", "-c", str(build / name), "-o",
                            str(objects[-1])], check=True, cwd=ROOT)
    return _link_pil(flags, build, objects, build, f"{prefix}.h", prefix.upper(),
                     ("-DTWIP_PIL_REAL=double", "-DTWIP_PIL_NO_DIAG"), [f"{prefix}_{name}" for name in names],
                     "twip-pil-fw64.elf")


def build_casadi_order(names, build: Path) -> Path:
    """The firmware's float32 laws with their statements in CasADi's order (the firmware's are depth
    first, twip.codegen.schedule), compiled and linked like twip-pil.elf: the baseline of the order."""
    flags = firmware_flags()
    build.mkdir(parents=True, exist_ok=True)
    prefix = c_prefix(MODEL, "firmware", single=True)
    banner = f"/* {GENERATOR}: the firmware's laws in CasADi's order, for bench/firmware.py only. */"
    objects = []
    for name, text in firmware_sources(MODEL, load_params(), C_FLOAT32_FIRMWARE, banner, depth_first=False).items():
        (build / name).write_text(text)
        if name.endswith(".c") and "_control_" in name:
            objects.append(build / f"{Path(name).stem}.o")
            subprocess.run([flags["CC"], *flags["CFLAGS"].split(), f"-I{build}", "-c", str(build / name), "-o",
                            str(objects[-1])], check=True, cwd=ROOT)
    return _link_pil(flags, build, objects, build, f"{prefix}.h", prefix.upper(), ("-DTWIP_PIL_NO_DIAG",),
                     [f"{prefix}_{name}{part}" for name in names for part in ("", "_gains", "_step")],
                     "twip-pil-casadi-order.elf")


def build_naive(names, build: Path) -> tuple[Path, dict[str, int]]:
    """The naive laws, linked like twip-pil.elf (make firmware-flags gives the flags), and each law's
    text size (`naive_source`: the laws beyond `NAIVE_MAX_CHARS` are not in the ELF)."""
    flags = firmware_flags()
    build.mkdir(parents=True, exist_ok=True)
    source = build / "twip_naive_f32.c"
    text, sizes = naive_source(names)
    source.write_text(text)
    names = [name for name in names if sizes[name] <= NAIVE_MAX_CHARS]
    include = ROOT / "generated" / MODEL
    # SymPy prints sign() as (e > 0) - (e < 0), an int: the naive text is not held to -Wconversion
    relaxed = [f for f in flags["CFLAGS"].split() if f not in ("-Werror", "-fstack-usage", "-Wconversion")]
    subprocess.run([flags["CC"], *relaxed, f"-I{include}", "-c", str(source), "-o", str(build / "naive.o")],
                   check=True, cwd=ROOT)
    return _link_pil(flags, build, [build / "naive.o"], include, f"twip_{MODEL}_f32.h", f"TWIP_{MODEL.upper()}_F32",
                     (), [f"twip_naive_f32_{name}" for name in names], "twip-naive.elf"), sizes


def counts(elf: Path, prefix: str, name: str, duration: float, parts: bool = True):
    """Instructions per step, (cycles, flash bound) per step, the run's log and its wall time [s]; `parts`
    False: the whole law every period (its gains part too), as before the laws came in two parts."""
    backend = PilBackend(MODEL, elf, prefix=prefix, cycles=True, parts=parts)
    start = time.perf_counter()
    log = simulate(controller_run(name, duration), backend)
    seconds = time.perf_counter() - start
    return np.array(backend.instructions[name]), np.array(backend.cycles[name]), log, seconds


def code_size(elf: Path, symbol: str) -> int:
    return Target(elf).symbols.get(symbol, (0, 0))[1]


def comparison(build: Path, duration: float, host: Path) -> list[str]:
    lines = ["", f"## PIL against SIL float32 ({duration:g} s closed loops, plant in double on the host)", "",
             "Differences are the largest over the run; the floor is |SIL32 - SIL64| on the same run; "
             "the CI test's tolerance is 2 x floor (+1e-6) per signal.", "",
             "| trajectory | combination | max dtau PIL-SIL32 | floor dtau | max dpos PIL-SIL32 [m] | floor dpos | "
             "worst ratio to the tolerance | CFI PIL / SIL32 / SIL64 [%] | diverged |",
             "|---|---|---|---|---|---|---|---|---|"]
    pil, sil, f64 = (PilBackend(MODEL, build / "twip-pil.elf"), CBackend(MODEL, host, single=True),
                     NumpyBackend(MODEL))
    for trajectory in ("circle", "hexagon"):
        for combination in ("2S-B", "S-B"):
            run = scenario_run(trajectory, combination, duration=duration)
            logs = [simulate(run, backend) for backend in (pil, sil, f64)]
            n = min(len(log.time) for log in logs)
            tau = [log.torques[:n] for log in logs]
            pos = [log.state[:n, :2] for log in logs]
            d_tau, f_tau = np.abs(tau[0] - tau[1]).max(), np.abs(tau[1] - tau[2]).max()
            d_pos, f_pos = np.abs(pos[0] - pos[1]).max(), np.abs(pos[1] - pos[2]).max()
            ratios = []
            for group in ("torques", "state"):
                a, b, c = (getattr(log, group)[:n] for log in logs)
                ratios.append((np.abs(a - b).max(axis=0) / (2 * np.abs(b - c).max(axis=0) + 1e-6)).max())
            cfi = []
            for log in logs:   # body-frame errors from the logged state (the firmware's laws log no diagnostics)
                e = body_position_errors(log.column("x_r"), log.column("y_r"), log.column("x"), log.column("y"),
                                         log.column("delta"))
                cfi.append(cfi_pct(log.time[:n], e[0][:n], e[1][:n]))
            lines.append(f"| {trajectory} | {combination} | {d_tau:.2e} | {f_tau:.2e} | {d_pos:.2e} | {f_pos:.2e} | "
                         f"{max(ratios):.2f} | {cfi[0]:.2f} / {cfi[1]:.2f} / {cfi[2]:.2f} | "
                         f"{' / '.join(str(log.failed_at) for log in logs)} |")
    return lines


#: Instructions per 2S-B step, median on the circle (issue 18 section 3).
STEP_TARGET = 600
#: The STM32F405 the load is stated for: 168 MHz, a 1 kHz period (twip.simulation.mcu.cycles).
CLOCK_HZ, RATE_HZ = 168e6, 1000.0
#: The issue's fuzz of the loop: 10^6 frames (tests/test_firmware.py runs 2.4e5).
LOOP_FUZZ_FRAMES = 1_000_000


def loop_lines(build: Path, duration: float, host: Path, fuzz_frames: int) -> list[str]:
    """The vehicle's loop (twip_loop_step, firmware/src/twip_loop.c): its fuzz on the host, and its cost
    per period on the emulated M4F for each estimator set on the experiment's run (its circle, start and
    sensors), sensors and plant here."""
    from twip.params.experiment import load_experiment
    from twip.simulation.loop.loop_run import ESTIMATOR_SETS, LoopRunner, LoopSettings, experiment_loop_run
    from twip.simulation.mcu.pil import PilLoop

    start = time.perf_counter()
    fuzz = subprocess.run([str(build / "host" / "twip-fuzz-loop"), str(fuzz_frames)], capture_output=True, text=True)
    seconds = time.perf_counter() - start
    lines = ["", "## The loop from a sensor frame to duties (twip_loop_step)", "",
             f"Fuzz (host, ASan + UBSan): `{fuzz.stdout.strip()}` in {seconds:.1f} s, exit {fuzz.returncode}"
             f"{' (FAILED: ' + fuzz.stderr.strip().splitlines()[0] + ')' if fuzz.returncode else ''}.", "",
             f"On the emulated Cortex-M4F, the experiment's run (params/experiment.toml) for up to {duration:g} s "
             "(seed 3), per 1 kHz period: "
             "cycles at zero wait states and the flash bound of an STM32F405 at five wait states without ART "
             f"cache hits (twip.simulation.mcu.cycles); the load is the flash bound over the "
             f"{CLOCK_HZ / RATE_HZ:,.0f} cycles of a period at {CLOCK_HZ / 1e6:g} MHz.", "",
             "| estimators | periods (failure) | instructions min / median / max | cycles median / max | "
             "flash bound median / max | load median / worst [%] | max dduty PIL - host |",
             "|---|---|---|---|---|---|---|"]
    experiment = load_experiment()
    sensors, params = experiment.sensors, experiment.params
    runner = LoopRunner(MODEL, host)
    for estimators in ESTIMATOR_SETS:
        print(f"bench firmware: the loop with {estimators} on PIL", flush=True)
        run = experiment_loop_run(experiment, estimators, 3, duration=duration)
        settings = LoopSettings.of_run(run, estimators, sensors, params)
        loop = PilLoop(Target(build / "twip-pil.elf", cycles=True), settings)
        on_target = runner.per_step(run, estimators, sensors, params, 3, settings, loop=loop)
        on_host = runner.per_step(run, estimators, sensors, params, 3, settings)
        n = min(len(on_target.duty), len(on_host.duty))
        instructions, cycles = np.array(loop.instructions), np.array(loop.cycles)
        load = cycles[:, 1] / (CLOCK_HZ / RATE_HZ) * 100
        text = str(on_target.log.failure).replace("|", "\\|")   # a table cell
        failure = f" (at {on_target.log.failed_at:.3f} s: {text})" if on_target.log.failed else ""
        lines.append(f"| {estimators} | {len(instructions)}{failure} | "
                     f"{instructions.min()} / {np.median(instructions):.0f} / {instructions.max()} | "
                     f"{np.median(cycles[:, 0]):.0f} / {cycles[:, 0].max()} | {np.median(cycles[:, 1]):.0f} / "
                     f"{cycles[:, 1].max()} | {np.median(load):.2f} / {load.max():.2f} | "
                     f"{np.abs(on_target.duty[:n] - on_host.duty[:n]).max():.2e} |")
    return lines


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", type=Path, default=ROOT / "build" / "firmware")
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time of each cost run [s]")
    parser.add_argument("--target-duration", type=float, default=30.0,
                        help="simulated time of the 2S-B circle run the 600-instruction target is judged on [s]")
    parser.add_argument("--compare-duration", type=float, default=10.0, help="of each PIL/SIL comparison [s]")
    parser.add_argument("--loop-duration", type=float, default=5.0,
                        help="simulated time of each run of the loop on PIL [s]")
    parser.add_argument("--fuzz-frames", type=int, default=LOOP_FUZZ_FRAMES, help="frames of the loop's fuzz")
    parser.add_argument("--loop-only", action="store_true", help="only the loop's section (fuzz, cost per period)")
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "bench-firmware.md")
    args = parser.parse_args(argv)
    if args.loop_only:
        lines = ["# The firmware's loop (emulated Cortex-M4F, unicorn)"]
        lines += loop_lines(args.build, args.loop_duration, ROOT / "build" / "host", args.fuzz_frames)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(lines) + "\n")
        print("\n".join(lines[1:]))
        print(f"wrote {args.out}")
        return
    names = tuple(generated_module(MODEL).CONTROLLERS)
    firmware, fw_prefix = args.build / "twip-pil.elf", f"{c_prefix(MODEL, 'firmware', True)}_"
    double = build_double(names, args.build / "fw64")
    double_prefix = f"{c_prefix(MODEL, 'firmware', False)}_"
    naive, naive_chars = build_naive(names, args.build / "naive")
    casadi_order = build_casadi_order(names, args.build / "casadi-order")
    lines = ["# Firmware cost per step (emulated Cortex-M4F, unicorn)", "",
             f"Closed loops of {args.duration:g} s at 1 kHz (circle; the direct inner-loop laws at "
             "v_d = omega_d = 0.5). Instructions are counted; cycles are estimated from the Cortex-M4 TRM's "
             "issue cycles at zero wait states (twip.simulation.mcu.cycles: FMA 3, VDIV and VSQRT 14, loads and "
             "stores 2 or 1 when pipelined, taken branches +2), and bounded for an STM32F405's flash at 5 wait "
             "states without ART cache hits; at 168 MHz a 1 kHz period is 168,000 cycles.", "",
             "The f32 step is the state's part of a law in two parts (the gains' part runs once, when the gains "
             "are set: its instructions beside), called in place as twip_ctrl_step calls it; 'whole' runs both "
             "every period, as one law did before the split. 'CasADi order' is the same f32 step with its "
             "statements in CasADi's order instead of depth first (twip.codegen.schedule), built in this run.",
             "",
             "| controller | f32 instructions min / median / max | f32 gains part | f32 whole median | "
             "f32 cycles median (flash bound) | CasADi order median (cycles) | CasADi order / f32 | "
             "f64 median | f64 / f32 | f64 cycles | naive f32 median | naive / f32 | code f32 / f64 / naive [B] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in names:
        print(f"bench firmware: {name}", flush=True)
        f32, c32, _, _ = counts(firmware, fw_prefix, name, args.duration)
        whole, _, _, _ = counts(firmware, fw_prefix, name, args.duration, parts=False)
        gains_part = PilBackend(MODEL, firmware, prefix=fw_prefix)
        simulate(controller_run(name, 0.002), gains_part)
        gains_counts = gains_part.gains_instructions.get(name, [])
        gains = gains_counts[0] if gains_counts else "-"
        f64, c64, _, _ = counts(double, double_prefix, name, args.duration)
        ordered, c_ordered, _, _ = counts(casadi_order, fw_prefix, name, args.duration)
        m32, m64 = np.median(f32), np.median(f64)
        if naive_chars[name] <= NAIVE_MAX_CHARS:
            slow, _, _, _ = counts(naive, "twip_naive_f32_", name, args.duration)
            mn = np.median(slow)
            naive_cells = f"{mn:.0f} | {mn / m32:.1f}", code_size(naive, f"twip_naive_f32_{name}")
        else:
            naive_cells = f"not built: {naive_chars[name] / 1e6:.0f} MB of C | -", "-"
        sizes = (code_size(firmware, f"{fw_prefix}{name}"), code_size(double, f"{double_prefix}{name}"))
        lines.append(f"| {name} | {f32.min()} / {m32:.0f} / {f32.max()} | "
                     f"{gains} | {np.median(whole):.0f} | {np.median(c32[:, 0]):.0f} "
                     f"({np.median(c32[:, 1]):.0f}) | {np.median(ordered):.0f} ({np.median(c_ordered[:, 0]):.0f}) | "
                     f"{np.median(ordered) / m32:.2f} | {m64:.0f} | {m64 / m32:.1f} | {np.median(c64[:, 0]):.0f} | "
                     f"{naive_cells[0]} | {sizes[0]} / {sizes[1]} / {naive_cells[1]} |")
    print(f"bench firmware: control_2s_b over {args.target_duration:g} s of the circle", flush=True)
    f32, c32, log, seconds = counts(firmware, fw_prefix, "control_2s_b", args.target_duration)
    f64, _, _, _ = counts(double, double_prefix, "control_2s_b", args.duration)
    lines += ["", f"## The target: 2S-B over {args.target_duration:g} s of the circle", "",
              f"float32: min / median / max {f32.min()} / {np.median(f32):.0f} / {f32.max()} instructions per step "
              f"(target, issue 18: median <= {STEP_TARGET}; {'met' if np.median(f32) <= STEP_TARGET else 'NOT met'}), "
              f"{np.median(c32[:, 0]):.0f} cycles estimated ({np.median(c32[:, 0]) / 168e3 * 100:.2f} % of a 1 kHz "
              f"period at 168 MHz); float64 / float32 = {np.median(f64) / np.median(f32):.1f} (target >= 20); "
              f"{len(f32)} steps, {'failed: ' + log.failure if log.failed else 'the run did not fail'}, "
              f"{seconds:.1f} s of emulation."]
    lines += ["", "## Flash, RAM, stack (make firmware)", "", "```", (args.build / "report.txt").read_text().rstrip(),
              "```"]
    print("bench firmware: PIL against SIL", flush=True)
    lines += comparison(args.build, args.compare_duration, ROOT / "build" / "host")
    lines += loop_lines(args.build, args.loop_duration, ROOT / "build" / "host", args.fuzz_frames)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
