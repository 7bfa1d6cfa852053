"""Benchmark of the closed loop (a report, not a test).

- Simulated seconds per wall second and microseconds per control step of 2S-B on the circle
  (derived model, shipped files), for the whole run in one C call (double and float32 controller),
  the per-step simulator on the generated C and on the generated NumPy code, against a baseline measured in the
  same run: scipy `solve_ivp` (RK45, rtol 1e-6) over each control period, on SymPy-lambdified
  plant and control law (the same laws, not generated code), with the same zero-order hold.
- Wall time of the whole `twip paper` campaign (both models), run once into a temporary folder.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from twip.atomic import write_text
from twip.derivation import load_model
from twip.derivation.control_symbols import CONTROLLER_STATE, GAIN_NAMES, GAINS, REFERENCE
from twip.derivation.symbols import PARAMETERS, STATE, TORQUES
from twip.simulation import CBackend, NumpyBackend, Run, scenario_run, simulate
from twip.simulation.loop.whole_run import WholeRunBackend

ROOT = Path(__file__).resolve().parent.parent


def baseline(run: Run) -> np.ndarray:
    """The same closed loop with lambdified SymPy expressions and solve_ivp per control period."""
    model = load_model("derived")
    plant = sp.lambdify((sp.Matrix(STATE), sp.Matrix(TORQUES), sp.Matrix(PARAMETERS)), model["xdot"], "numpy", cse=True)
    law_args = (sp.Matrix(STATE), sp.Matrix(REFERENCE), sp.Matrix(CONTROLLER_STATE), sp.Matrix(GAINS),
                sp.Matrix(PARAMETERS))
    law = sp.lambdify(law_args, [model["control_2s_b:u"], model["control_2s_b:c_next"]], "numpy", cse=True)
    dt = run.dt
    x, c, p = np.array(run.initial_state), np.zeros(len(CONTROLLER_STATE)), run.nominal_parameters
    for n in range(int(round(run.duration / dt))):
        u, c = (np.ravel(a) for a in law(x, run.reference(n * dt), c, run.gains, p))
        x = solve_ivp(lambda _, s, u=u: np.ravel(plant(s, u, p)), (n * dt, (n + 1) * dt), x,
                      method="RK45", rtol=1e-6).y[:, -1]
    return x


def _timed(function, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated time of the circle run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "bench-closed-loop.md")
    args = parser.parse_args(argv)

    run = scenario_run("circle", "2S-B", duration=args.seconds)
    with tempfile.TemporaryDirectory(prefix="twip-bench-") as tmp:
        per_step_c, per_step_numpy = CBackend("derived", Path(tmp)), NumpyBackend("derived")
        engines = {"whole run in C (double controller)": WholeRunBackend("derived", Path(tmp)).whole_run,
                   "whole run in C (float32 controller)": WholeRunBackend("derived", Path(tmp), single=True).whole_run,
                   "per-step, generated C (ctypes)": lambda r: simulate(r, per_step_c),
                   "per-step, generated NumPy": lambda r: simulate(r, per_step_numpy)}
        times = {}
        for name, engine in engines.items():
            times[name] = _timed(lambda e=engine: e(run), args.repeats)
            print(f"bench: {name}: {times[name]:.2f} s per run", file=sys.stderr, flush=True)
        times["baseline: lambdify + solve_ivp RK45"] = _timed(lambda: baseline(run), 1)
        print(f"bench: baseline: {times['baseline: lambdify + solve_ivp RK45']:.2f} s; now the whole `twip paper` "
              "campaign (about 80 s)", file=sys.stderr, flush=True)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "twip", "paper", "--out", str(Path(tmp) / "paper")], check=True,
                       cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        campaign = time.perf_counter() - start
    base = times["baseline: lambdify + solve_ivp RK45"]
    lines = ["# Closed-loop benchmark", "",
             f"2S-B on the circle, derived model, {args.seconds:g} s simulated at "
             f"{1 / run.gains[GAIN_NAMES.index('dt')]:g} Hz; medians of {args.repeats} runs (baseline: 1 run).", "",
             "| simulator | wall [s] | simulated s per wall s | us per control step | speed-up over baseline |",
             "|---|---|---|---|---|"]
    steps = args.seconds / run.dt
    lines += [f"| {name} | {t:.3f} | {args.seconds / t:.1f} | {1e6 * t / steps:.2f} | {base / t:.1f}x |"
              for name, t in times.items()]
    lines += ["", f"Whole `twip paper` campaign (both models, C backend): {campaign:.1f} s wall, one run."]
    text = "\n".join(lines) + "\n"
    write_text(args.out, text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
