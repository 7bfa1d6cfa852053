"""Benchmark of regeneration (a report, not a test): what a user waits for after an edit.

Three cases, each the median of several runs, each run the same `twip` commands `make` runs:

- full: derivation from an empty cache, then code generation of every group into an empty folder;
- parameter-only: after a change of the body mass m, regeneration of the baked groups (the cache
  and the run-time-parameter groups current);
- no-op make: `make` in the checkout with everything current.

Targets: parameter-only <= 0.2 x full; no-op make under 1 s. Ratios are against the
full run measured in the same invocation. Nothing here writes to generated/ of the checkout.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from twip.atomic import write_text
from twip.codegen.flavours import FLAVOURS
from twip.params.names import MODEL_NAMES

ROOT = Path(__file__).resolve().parent.parent


def _timed(commands, env) -> float:
    start = time.perf_counter()
    for command in commands:
        subprocess.run(command, check=True, env=env, cwd=ROOT, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def _generate(python, params, out, flavours):
    return [[python, "-m", "twip", "generate", "--params", str(params), "--out", str(out),
             "--model", model, "--flavour", flavour] for model in MODEL_NAMES for flavour in flavours]


def full_run(python: str, work: Path) -> float:
    cache, out = work / "cache", work / "generated"
    shutil.rmtree(cache, ignore_errors=True)
    shutil.rmtree(out, ignore_errors=True)
    env = dict(os.environ, TWIP_CACHE_DIR=str(cache))
    commands = [[python, "-m", "twip", "derive"]] + _generate(python, ROOT / "params/twip.toml", out, FLAVOURS)
    return _timed(commands, env)


def parameter_only_run(python: str, work: Path, mass: float) -> float:
    """Regenerate after m changed; `work` holds the cache and generated/ of a full run."""
    params = work / "twip.toml"
    text = (ROOT / "params/twip.toml").read_text()
    params.write_text("\n".join(f"m = {mass}" if line.startswith("m ") else line
                                for line in text.splitlines()) + "\n")
    env = dict(os.environ, TWIP_CACHE_DIR=str(work / "cache"))
    return _timed(_generate(python, params, work / "generated", ("baked",)), env)


def noop_make_run(make: str, python: str) -> float:
    return _timed([[make, "--no-print-directory", "-C", str(ROOT), f"PYTHON={python}"]], dict(os.environ))


def _repeated(what: str, runs: int, run) -> list[float]:
    """`runs` timings of `run(k)`, with a progress line per run on stderr."""
    times = []
    for k in range(runs):
        times.append(run(k))
        print(f"bench: {what} {k + 1}/{runs}: {times[-1]:.2f} s", file=sys.stderr, flush=True)
    return times


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--python", default=sys.executable)
    parser.add_argument("--make", default="make")
    parser.add_argument("--runs", type=int, default=3, help="runs of the full case (others: 2x)")
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "bench.md")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="twip-bench-") as tmp:
        work = Path(tmp)
        full = _repeated("full derivation + codegen", args.runs, lambda k: full_run(args.python, work))
        # alternate the mass so that every run finds the baked groups stale
        param = _repeated("parameter-only regeneration", 2 * args.runs,
                          lambda k: parameter_only_run(args.python, work, 2.5 + (k % 2)))
    noop_make_run(args.make, args.python)  # bring the checkout's build/ up to date first
    noop = _repeated("no-op make", 2 * args.runs, lambda k: noop_make_run(args.make, args.python))

    t_full, t_param, t_noop = (statistics.median(s) for s in (full, param, noop))
    rows = [
        ("full: derivation (empty cache) + codegen", t_full, len(full), 1.0, "baseline"),
        ("parameter-only (m changed)", t_param, len(param), t_param / t_full, "<= 0.2 x full"),
        ("no-op make", t_noop, len(noop), t_noop / t_full, "< 1 s"),
    ]
    met = {"<= 0.2 x full": t_param / t_full <= 0.2, "< 1 s": t_noop < 1.0, "baseline": True}
    lines = ["# Regeneration benchmark", "",
             f"Python {sys.version.split()[0]}, {os.cpu_count()} CPUs; medians of the runs given.", "",
             "| case | median [s] | runs | ratio to full | target | met |", "|---|---|---|---|---|---|"]
    lines += [f"| {name} | {t:.3f} | {n} | {ratio:.4f} | {target} | {'yes' if met[target] else '**no**'} |"
              for name, t, n, ratio, target in rows]
    text = "\n".join(lines) + "\n"
    write_text(args.out, text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
