"""Cost per step of the firmware's controllers on the emulated Cortex-M4F, and PIL against SIL.

Run after ``make firmware``: ``python bench/firmware.py --out build/bench-firmware.md``. For each
controller, the instructions per step (min, median, max over a closed loop, counted by
`twip.simulation.pil`) of the float32 build (the firmware), the float64 build of the same code
(double in software on this core) and a naive float32 build without common subexpressions (SymPy
``ccode`` of each output of the same laws); each law's code size and the firmware's flash, RAM and
stack (``build/firmware/report.txt``). Then 2S-B and S-B on the circle and the hexagon in closed
loop on PIL, SIL float32 and the double code: the largest differences, the float32 noise floor and
the KPIs.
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

from twip.codegen.naming import python_module
from twip.derivation import load_model
from twip.derivation.names import BASELINES, TABLE_5, controller_function
from twip.params import load_params
from twip.params.settings import load_control
from twip.simulation import CBackend, NumpyBackend, Run, scenario_run, simulate
from twip.simulation.backends import generated_module
from twip.simulation.kpi import cfi_pct
from twip.simulation.pil import PilBackend, Target
from twip.simulation.scenario import constant_reference

ROOT = Path(__file__).resolve().parent.parent
MODEL = "derived"


def direct_run(name: str, duration: float) -> Run:
    """The inner-loop controllers: omega_d, v_d given directly (the README's example)."""
    code = generated_module(MODEL)
    x0 = np.zeros(len(code.STATE))
    x0[code.STATE.index("theta")] = 0.1
    return Run(name, constant_reference(0.5, 0.5), x0, duration, load_control().vector(code.GAINS),
               np.array(load_params().vector()))


def controller_run(name: str, duration: float) -> Run:
    if name.endswith("_direct"):
        return direct_run(name, duration)
    combination = {controller_function(c): c for c in TABLE_5 | BASELINES}[name]
    return scenario_run("circle", combination, duration=duration)


def naive_source(names) -> str:
    """float32 C of each controller's outputs u and c_next, one SymPy ``ccode`` expression per
    output, no common subexpressions, the baked parameter values substituted."""
    model, code = load_model(MODEL), generated_module(MODEL)
    baked = importlib.import_module(python_module(MODEL, "baked"))
    slots = {}
    for array, slot_names in (("x", code.STATE), ("r", code.REFERENCE), ("c", code.CONTROLLER_STATE),
                              ("k", code.GAINS)):
        slots |= {name: sp.Symbol(f"{array}[{i}]") for i, name in enumerate(slot_names)}
    slots |= {name: sp.Float(value) for name, value in baked.PARAMETER_VALUES.items()}
    lines = ["#include <math.h>", f'#include "twip_{MODEL}_f32.h"', ""]
    for name in names:
        lines.append(f"void twip_naive_f32_{name}(const float *x, const float *r, const float *c, const float *k, "
                     "float *u, float *c_next, float *diag);")
        lines.append(f"void twip_naive_f32_{name}(const float *x, const float *r, const float *c, const float *k, "
                     "float *u, float *c_next, float *diag)\n{\n  (void)diag;")
        for output in ("u", "c_next"):
            matrix = model[f"{name}:{output}"]
            substitution = {s: slots[s.name] for s in matrix.free_symbols}
            for i, expression in enumerate(matrix):
                text = sp.ccode(expression.xreplace(substitution), standard="C99", type_aliases={real: float32})
                lines.append(f"  {output}[{i}] = {text};")
        lines.append("}\n")
    return "\n".join(lines)


def build_naive(names, build: Path) -> Path:
    """The naive laws, linked like twip-pil.elf (make firmware-flags gives the flags)."""
    printed = subprocess.run(["make", "-s", "-C", str(ROOT), "firmware-flags"], check=True, capture_output=True,
                             text=True).stdout
    flags = dict(line.split("=", 1) for line in printed.splitlines())
    build.mkdir(parents=True, exist_ok=True)
    source = build / "twip_naive_f32.c"
    source.write_text(naive_source(names))
    cc, cflags = flags["CC"], flags["CFLAGS"].split()
    objects = [build / "naive.o", build / "pil.o"]
    # SymPy prints sign() as (e > 0) - (e < 0), an int: the naive text is not held to -Wconversion
    relaxed = [f for f in cflags if f not in ("-Werror", "-fstack-usage", "-Wconversion")]
    subprocess.run([cc, *relaxed, "-c", str(source), "-o", str(objects[0])], check=True, cwd=ROOT)
    subprocess.run([cc, *cflags, f'-DTWIP_PIL_HEADER="twip_{MODEL}_f32.h"',
                    f"-DTWIP_PIL_MACRO=TWIP_{MODEL.upper()}_F32", "-c", str(ROOT / flags["PIL_SOURCE"]),
                    "-o", str(objects[1])], check=True, cwd=ROOT)
    elf = build / "twip-naive.elf"
    undefined = [f"-Wl,--undefined=twip_naive_f32_{name}" for name in names]
    subprocess.run([cc, *flags["LDFLAGS"].split(), *undefined, "-o", str(elf), str(ROOT / flags["STARTUP"]),
                    *map(str, objects), *flags["LDLIBS"].split()], check=True, cwd=ROOT)
    return elf


def counts(elf: Path, prefix: str, name: str, duration: float):
    backend = PilBackend(MODEL, elf, prefix=prefix)
    start = time.perf_counter()
    log = simulate(controller_run(name, duration), backend)
    seconds = time.perf_counter() - start
    return np.array(backend.instructions[name]), log, seconds


def code_size(elf: Path, symbol: str) -> int:
    return Target(elf).symbols.get(symbol, (0, 0))[1]


def comparison(build: Path, duration: float, host: Path) -> list[str]:
    lines = ["", f"## PIL against SIL float32 ({duration:g} s closed loops, plant in double on the host)", "",
             "Differences are the largest over the run; the floor is |SIL32 - SIL64| on the same run; "
             "the CI test's tolerance is 2 x floor (+1e-6) per signal.", "",
             "| trajectory | combination | max dtau PIL-SIL32 | floor dtau | max dpos PIL-SIL32 [m] | floor dpos | "
             "worst ratio to floor | CFI PIL / SIL32 / SIL64 [%] | diverged |", "|---|---|---|---|---|---|---|---|---|"]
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
                ratios.append((np.abs(a - b).max(axis=0) / (np.abs(b - c).max(axis=0) + 1e-12)).max())
            cfi = []
            for log in logs:
                e = log.column("x_e")[:n], log.column("y_e")[:n]
                cfi.append(cfi_pct(log.time[:n], *e))
            lines.append(f"| {trajectory} | {combination} | {d_tau:.2e} | {f_tau:.2e} | {d_pos:.2e} | {f_pos:.2e} | "
                         f"{max(ratios):.2f} | {cfi[0]:.2f} / {cfi[1]:.2f} / {cfi[2]:.2f} | "
                         f"{' / '.join(str(log.failed_at) for log in logs)} |")
    return lines


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", type=Path, default=ROOT / "build" / "firmware")
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time of each cost run [s]")
    parser.add_argument("--compare-duration", type=float, default=10.0, help="of each PIL/SIL comparison [s]")
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "bench-firmware.md")
    args = parser.parse_args(argv)
    names = tuple(generated_module(MODEL).CONTROLLERS)
    naive = build_naive(names, args.build / "naive")
    lines = ["# Firmware cost per step (emulated Cortex-M4F, unicorn; instructions, not cycles)", "",
             f"Closed loops of {args.duration:g} s at 1 kHz (circle; the direct inner-loop laws at "
             "v_d = omega_d = 0.5).",
             "", "| controller | f32 min / median / max | f64 median | f64 / f32 | naive f32 median | naive / f32 | "
             "code f32 / f64 / naive [B] |", "|---|---|---|---|---|---|---|"]
    for name in names:
        print(f"bench firmware: {name}", flush=True)
        f32, _, _ = counts(args.build / "twip-pil.elf", f"twip_{MODEL}_f32_", name, args.duration)
        f64, _, _ = counts(args.build / "twip-pil-f64.elf", f"twip_{MODEL}_", name, args.duration)
        slow, _, _ = counts(naive, "twip_naive_f32_", name, args.duration)
        sizes = (code_size(args.build / "twip-pil.elf", f"twip_{MODEL}_f32_{name}"),
                 code_size(args.build / "twip-pil-f64.elf", f"twip_{MODEL}_{name}"),
                 code_size(naive, f"twip_naive_f32_{name}"))
        m32, m64, mn = np.median(f32), np.median(f64), np.median(slow)
        lines.append(f"| {name} | {f32.min()} / {m32:.0f} / {f32.max()} | {m64:.0f} | {m64 / m32:.1f} | {mn:.0f} | "
                     f"{mn / m32:.1f} | {sizes[0]} / {sizes[1]} / {sizes[2]} |")
    lines += ["", "## Flash, RAM, stack (make firmware)", "", "```", (args.build / "report.txt").read_text().rstrip(),
              "```"]
    print("bench firmware: PIL against SIL", flush=True)
    lines += comparison(args.build, args.compare_duration, ROOT / "build" / "host")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
