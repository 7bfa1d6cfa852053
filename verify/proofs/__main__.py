"""``python -m twip.verify.proofs certify|check``: make the certificates (the SDP solver and the
branch and bound: what ``make proofs`` runs) or re-check them (no solver)."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from fractions import Fraction

from ...atomic import write_text
from . import report


def certify(say=print) -> int:
    """Make certificates/lqr_region.json.gz and certificates/theorems12.json for the shipped settings."""
    import clarabel
    import cvxpy
    import numpy as np

    from . import bnb, falsify, lyapunov, theorems12
    from . import certify as sos_certify
    began = time.perf_counter()
    say("proofs: SOS certificate of the LQR inner loop's region of attraction")
    data, rep = sos_certify.certificate(sos_certify.Config(), say=say)
    P = np.array([[float(Fraction(x)) for x in r] for r in data["P"]])
    say("proofs: falsification (trajectory search on the simulation's map)")
    t0 = time.perf_counter()
    c_f, _, _ = falsify.search(falsify.generated_map(), P, n_dirs=20000, starts=3)
    data["made"] = {"solver": f"cvxpy {cvxpy.__version__} + Clarabel {clarabel.__version__}",
                    "solve_seconds": rep["times"]["solve"], "solves": rep["solves"],
                    "prepare_seconds": rep["times"]["model"] + rep["times"]["flow_shared"] + rep["times"]["cells"],
                    "exact_seconds": rep["times"]["exact"], "falsified": c_f if math.isfinite(c_f) else None,
                    "falsify_seconds": time.perf_counter() - t0}
    sos_certify.write(data, report.LQR_REGION)
    say(f"proofs: wrote {report.LQR_REGION} (level {rep['level']:.4f}, falsified {c_f:.4f})")
    say("proofs: Theorems 1-2 over the operating box (interval branch and bound)")
    result = theorems12.theorems12(lyapunov.verify_inputs(), say=say)
    write_text(report.THEOREMS12, json.dumps(result, indent=1, default=float) + "\n")
    say(f"proofs: wrote {report.THEOREMS12}")
    say(f"proofs: the branch-and-bound certificate at c = {bnb.LEVEL:g} (the simulator's map)")
    inputs = lyapunov.verify_inputs()
    box = bnb.certify(inputs, P, bnb.LEVEL, bnb.R_IN, say=say)
    box |= {"inputs_sha256": data["inputs_sha256"], "P": data["P"]}
    write_text(report.BNB_REGION, json.dumps(box, indent=1, default=float) + "\n")
    say(f"proofs: wrote {report.BNB_REGION} ({'PROVEN' if box['proven'] else 'not proven'}); "
        f"{time.perf_counter() - began:.0f} s in all")
    return 0


def check(say=print) -> int:
    """Re-check the shipped certificates; 1 when one fails."""
    from .lyapunov import verify_inputs
    failed = 0
    for c in report.proofs_checks(verify_inputs()):
        say(f"{c.name}: {c.summary}" if c.summary.startswith("FAIL") else
            f"{c.name}: {'re-checked' if c.passed else 'FAIL'}: {c.summary}")
        failed += not c.passed
    return 1 if failed else 0


def main(argv=None) -> int:
    """The command line: ``certify [--if-stale]`` or ``check``; the exit status."""
    parser = argparse.ArgumentParser(prog="python -m twip.verify.proofs", description=__doc__)
    parser.add_argument("command", choices=("certify", "check"))
    parser.add_argument("--if-stale", action="store_true",
                        help="certify only when a certificate is missing or made for other inputs")
    args = parser.parse_args(argv)
    if args.command == "certify" and args.if_stale and not stale():
        print("proofs: the certificates are for the current inputs (up to date)")
        return 0
    return certify() if args.command == "certify" else check()


def stale() -> bool:
    """Whether a certificate is missing or records other inputs than the current ones."""
    from . import theorems12
    from .check import load
    from .lyapunov import verify_inputs
    from .model import current_inputs
    if not (report.LQR_REGION.exists() and report.THEOREMS12.exists() and report.BNB_REGION.exists()):
        return True
    inputs = verify_inputs()
    digest = current_inputs(inputs.params, inputs.control, inputs.scenarios).sha256()
    if load(report.LQR_REGION).get("inputs_sha256") != digest:
        return True
    if json.loads(report.BNB_REGION.read_text()).get("inputs_sha256") != digest:
        return True
    return json.loads(report.THEOREMS12.read_text()).get("inputs") != theorems12.inputs_record(inputs)


if __name__ == "__main__":
    sys.exit(main())
