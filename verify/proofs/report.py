"""The ``proofs`` section of `twip verify`: each shipped certificate re-checked, never re-solved.

Certificates are derived artefacts (`CERTIFICATES`): made by ``make proofs`` (the SDP solver and the
branch and bound) from the settings files and the derivation, committed, and re-checked here. One
made for other inputs (a parameter, a gain, a limit, the period, the law's code) is a FAIL that
names the command that regenerates it.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from ..check import Check
from . import check as sos_check

PROJECT_ROOT = Path(__file__).resolve().parents[2]
#: The committed certificates: the SOS region of attraction and the Theorems 1-2 result. They live
#: in certificates/ rather than generated/: they come from a numerical solver (not byte-reproducible
#: across machines) and are validated by a re-check, where `twip check` compares generated/ byte for byte.
CERTIFICATE_DIR = PROJECT_ROOT / "certificates"
LQR_REGION = CERTIFICATE_DIR / "lqr_region.json.gz"
THEOREMS12 = CERTIFICATE_DIR / "theorems12.json"
BNB_REGION = CERTIFICATE_DIR / "bnb_region.json"

SLIDING_MODES = (
    "The sliding-mode inner loops (2S-B, 2-RASMC) get no SOS certificate: sign(s) and |s|^(1/2) are not "
    "polynomial (nor differentiable) on the surface s = 0 where upright rest lies, and r_hat is a growing "
    "state, so no polynomial V with a polynomial rate exists there to search for. What is proven instead is "
    "Theorems 1-2's hypothesis (or its refutation) over a box, above; with the nominal plant the lumped "
    "disturbance is identically 0 between samples (the law cancels the model exactly), so the hypothesis "
    "holds there with any L. Not proven: an ultimately bounded set or a reaching time of the discrete "
    "(1 kHz, zero-order hold) super-twisting loop, whose chattering band the continuous theorems do not cover.")


def lqr_region_check(inputs, path: Path = LQR_REGION, sampled_c: float | None = None) -> Check:
    """``proofs-lqr-region``: the SOS certificate of the LQR inner loop re-checked (`check.check`)."""
    if not Path(path).exists():
        return Check("proofs-lqr-region", "Proofs: the LQR inner loop's region of attraction (SOS)", False,
                     f"FAIL: no certificate at {path}; make it with {sos_check.REGENERATE}")
    data = sos_check.load(path)
    current = None
    try:
        from .model import current_inputs
        current = current_inputs(inputs.params, inputs.control, inputs.scenarios)
    except ValueError as exc:
        return Check("proofs-lqr-region", "Proofs: the LQR inner loop's region of attraction (SOS)", False,
                     f"FAIL: {exc}")
    result = sos_check.check(data, inputs=current)
    made = data.get("made", {})
    lines = [f"Claim: V(Phi(z, u(z))) <= (1 - {data['config']['eps_d']}) V(z) for every z with V(z) = z' P z <= c, "
             "Phi the exact one-period map of the held-input flow of twip's derived f, g at rest, u(z) the LQR "
             "law with each wheel clipped to the motor's line and the drive's limit (torque held over the 1 ms "
             "period), so {V <= c} is invariant and V -> 0 (`twip.verify.proofs.check`).", "",
             "| estimate | level c of V = z'Pz | theta(0) at rest [rad] |", "|---|---|---|"]
    p33 = float(__import__("fractions").Fraction(data["P"][2][2]))
    rows = [("SOS certificate (proof; re-checked here)", result.level if result.ok else float("nan"))]
    if sampled_c is not None:
        rows.append(("sampled (region-of-attraction section)", sampled_c))
    if made.get("falsified") is not None:
        rows.append(("falsified (trajectory search, RK4 map; V stops falling above)", made["falsified"]))
    for label, c in rows:
        lines.append(f"| {label} | {c:.4g} | {(c / p33) ** 0.5 if c == c else float('nan'):.4g} |")
    lines += ["", f"Verdict: **{'PROVEN' if result.ok else 'FAIL'}** ({result.summary()}).",
              f"Solver: {made.get('solver', 'unknown')}, {made.get('solve_seconds', float('nan')):.0f} s "
              f"({made.get('solves', '?')} SDP solves); re-check (no solver): {result.seconds:.1f} s.", "",
              "Covered: the model (twip's derived f, g at rest, exact rationals), the torque limit and the motor's "
              "line (the plant's DC motor gives the command: checked), the zero-order hold over the exact flow, "
              "the fall angle and the speed limit. Not covered: the behaviour between samples (only the sampled "
              "states are shown to converge; the tube between them is bounded in the proof), float32, sensors and "
              "observers, parameter mismatch, yaw offsets, the saturation_time failure criterion, and the law's "
              "position integrator: the law sums e_xv + dt e_v each period where this map integrates v exactly "
              "(x_v), a difference of dt^2/2 |v_dot| a period (the branch-and-bound certificate below uses the "
              "law's own update)."]
    lines += [f"- {p}" for p in result.problems]
    numbers = {"level": result.level, "tilt_at_rest": result.tilt_at_rest, "cells": result.cells,
               "check_seconds": result.seconds, "problems": result.problems, "made": made, "sampled": sampled_c}
    summary = (f"PROVEN c = {result.level:.6g} (theta(0) <= {result.tilt_at_rest:.4f} rad at rest)"
               + (f", sampled {sampled_c:.4g}" if sampled_c is not None else "")
               + (f", falsified {made['falsified']:.4g}" if made.get("falsified") else "")
               + f"; re-checked in {result.seconds:.0f} s") if result.ok else result.summary()
    return Check("proofs-lqr-region", "Proofs: the LQR inner loop's region of attraction (SOS)", result.ok,
                 summary, lines, numbers)


def theorems12_check(inputs, path: Path = THEOREMS12) -> Check:
    """``proofs-theorems-1-2``: the stored result for the current inputs; each counterexample is
    re-evaluated (one interval enclosure at its point)."""
    from .theorems12 import recheck
    title = "Proofs: Theorems 1-2's hypothesis over a box (interval branch and bound)"
    if not Path(path).exists():
        return Check("proofs-theorems-1-2", title, False, f"FAIL: no result at {path}; make it with make proofs",
                     kind="hypothesis")
    began = time.perf_counter()
    data = json.loads(Path(path).read_text())
    problems, lines = recheck(inputs, data)
    seconds = time.perf_counter() - began
    verdicts = {loop: v["verdict"] for loop, v in data["loops"].items()}
    summary = ("; ".join(problems) if problems else
               ", ".join(f"{loop}: {v}" for loop, v in verdicts.items())
               + f" over the box for plant masses {data['mass_range']} kg; proven for mass errors up to "
               + ", ".join(f"{v:.3g} kg ({k})" for k, v in data["largest_mass_error"].items())
               + f"; re-checked in {seconds:.1f} s")
    found = set(verdicts.values())
    word = "REFUTED" if "REFUTED" in found else "UNDECIDED" if "UNDECIDED" in found else "PROVEN"
    return Check("proofs-theorems-1-2", title, not problems, summary, lines + ["", SLIDING_MODES],
                 data | {"recheck_seconds": seconds}, kind="hypothesis", outcome=f"{word}, re-checked")


def bnb_check(inputs, path: Path = BNB_REGION) -> Check:
    """``proofs-lqr-region-bnb``: the second certificate, its branch and bound run again (it is its
    own check: interval enclosures, no solver) at the stored level for the current inputs."""
    from fractions import Fraction

    import numpy as np

    from . import bnb
    from .model import current_inputs
    title = "Proofs: the LQR set by branch and bound on the simulator's map (a second certificate)"
    if not Path(path).exists():
        return Check("proofs-lqr-region-bnb", title, False, f"FAIL: no certificate at {path}; make it with make proofs")
    data = json.loads(Path(path).read_text())
    if data.get("inputs_sha256") != current_inputs(inputs.params, inputs.control, inputs.scenarios).sha256():
        return Check("proofs-lqr-region-bnb", title, False,
                     "FAIL: stale: made for other inputs; regenerate with make proofs")
    P = np.array([[float(Fraction(x)) for x in row] for row in data["P"]])
    again = bnb.certify(inputs, P, data["level"], data["r_in"])
    ok = bool(again["proven"])
    level, r_in = data["level"], data["r_in"]
    lines = [f"D(z) = V(F(z)) - V(z) < 0 on {{V <= {level:g}}}, F the map the simulator iterates (the "
             "generated controller, its torques held, RK4 of the generated plant), V the same V as above: "
             f"{again['proven_boxes']} boxes of the annulus {r_in:g} <= V <= {level:g} proven by mean-value "
             f"forms on the interval flavour ({again['boxes']} visited), and the ball V <= {r_in:g}: "
             f"{again['ball']}. Run again here in {again['seconds']:.0f} s. Independent of the SOS certificate "
             "(the CasADi instruction lists, not the SymPy polynomials; boxes, not SOS), at a lower level: the "
             "saturated part of the set needs far more boxes. Not covered: the exact flow (this is the RK4 map), "
             "float32, sensors."]
    summary = (f"PROVEN c = {level:g} by {again['proven_boxes']} boxes; re-run in {again['seconds']:.0f} s"
               if ok else f"FAIL: the branch and bound does not close at c = {level:g} "
                          f"({again['open_boxes']} boxes open); regenerate with make proofs")
    return Check("proofs-lqr-region-bnb", title, ok, summary, lines, again)


def proofs_checks(inputs, sampled_c: float | None = None) -> list[Check]:
    """Every check of the ``proofs`` section."""
    return [lqr_region_check(inputs, sampled_c=sampled_c), bnb_check(inputs), theorems12_check(inputs)]
