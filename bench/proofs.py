"""make bench, stage 5: the time of each proof. The shipped SOS certificate's re-check (no solver) against
its recorded solve; a small SOS certificate solved and re-checked in this run (the ratio of the two);
Theorems 1-2's re-check; the branch-and-bound certificate run again; the interval flavour against the
NumPy flavour on the same 10,000 states (the ratio)."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("build/bench-proofs.md"))
    args = parser.parse_args(argv)
    from twip.atomic import write_text
    from twip.generated.derived import interval, param
    from twip.params import load_params
    from twip.verify.proofs import certify, check, report
    from twip.verify.proofs.lyapunov import verify_inputs
    from twip.verify.proofs.theorems12 import recheck
    rows = []
    t0 = time.perf_counter()
    full = check.check(report.LQR_REGION)
    rows.append(("SOS certificate re-check (shipped, every cell, no solver)", time.perf_counter() - t0,
                 f"{full.summary()}"))
    made = check.load(report.LQR_REGION).get("made", {})
    if made:
        rows.append(("SOS solve of the shipped certificate (recorded by make proofs)", made["solve_seconds"],
                     f"{made['solves']} SDP solves, {made['solver']}; re-check / solve = "
                     f"{rows[0][1] / made['solve_seconds']:.2f}"))
    t0 = time.perf_counter()
    data, rep = certify.certificate(certify.Config(c_lo=150.0, c_hi=200.0, tol=50.0, c_ref=200.0),
                                    say=lambda *_: None)
    solve = time.perf_counter() - t0
    t0 = time.perf_counter()
    small = check.check(data)
    recheck_s = time.perf_counter() - t0
    rows.append(("small SOS certificate (c <= 200): prepare + solve + round, this run", solve,
                 f"{rep['solves']} SDP solves"))
    rows.append(("small SOS certificate: re-check, this run", recheck_s,
                 f"{'PROVEN' if small.ok else 'FAIL'}; re-check / solve = {recheck_s / solve:.2f}"))
    t0 = time.perf_counter()
    problems, _ = recheck(verify_inputs(), json.loads(report.THEOREMS12.read_text()))
    rows.append(("Theorems 1-2: re-check (counterexamples, the proven mass error's branch and bound)",
                 time.perf_counter() - t0, "ok" if not problems else "; ".join(problems)))
    t0 = time.perf_counter()
    again = report.bnb_check(verify_inputs())
    rows.append(("branch-and-bound certificate of the LQR set, run again (its own check)", time.perf_counter() - t0,
                 again.summary))
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.2, 0.2, (8, 10000))
    u = rng.uniform(-0.8, 0.8, (2, 10000))
    p = np.array(load_params().vector())
    t0 = time.perf_counter()
    param.xdot(x, u, p)
    point = time.perf_counter() - t0
    t0 = time.perf_counter()
    interval.xdot((x, x + 1e-3), (u, u), p)
    boxed = time.perf_counter() - t0
    rows.append(("xdot on 10,000 boxes, interval flavour", boxed, f"{boxed / point:.1f} x the NumPy flavour "
                 f"on 10,000 points ({point * 1e3:.1f} ms)"))
    lines = ["# make bench: the proofs", "", "| what | seconds | note |", "|---|---|---|"]
    lines += [f"| {what} | {seconds:.2f} | {note} |" for what, seconds, note in rows]
    write_text(args.out, "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
