"""The independent check of an SOS certificate file: no SDP solver, no floating-point decision.

What it verifies (any failure makes the verdict FAIL):

1. The file is for the current settings and code: parameters, LQR gains and weights, the actuator
   (drive limit, motor line), the plant's motor, the control period, the failure criteria (exact
   rationals of the files' decimals) and the derivation's code hashes equal those of today's files.
   Otherwise the certificate is stale and the message names the command that regenerates it.
2. The model: from twip's symbolic f, g (`model.forward_model`, exact), theta_ddot and v_dot are
   N(s, c, w, u) / den(s) with N odd in (s, w, u) and den even in s, so the held-input flow is
   odd: Phi(-z, -u) = -Phi(z, u). With V even and the law odd this carries the certificate of the
   lin cells at theta >= 0 and of the pieces above the demand's range to theta < 0 and below it.
3. V = z' P z with P symmetric positive definite (exact LDL'); the level c > 0; the set {V <= c}
   inside the validity box: c (P^-1)_tt <= theta_A^2, c (P^-1)_ww <= omega_A^2 (exact); inside the
   fall angle and the speed limit (so no failure criterion but the saturation time can end a run
   from it); and the shaft speed on it within (T_s + L) / b, where the two clips of the actuator are
   one and the command is on the motor's line (`model.actuator_lemma`).
4. The cells cover {V <= c}: the lin cells [0, theta_max] (with one symmetric cell about 0), the
   limit and line cells [-theta_max, theta_max], theta_max^2 = c (P^-1)_tt; every cell's level >= c.
5. Per cell, the flow approximation: every stored error bound eps of every approximant is at least
   a rigorous (arb) bound recomputed here from the model (`flow.FlowCache.check_cell`), and the
   time remainder's error monomials at least the recomputed ones; the approximants have the parity
   they claim.
6. Per cell, the S-procedure identity target / scale - sum_l nu_l g_l - sigma_0 = 0 holds exactly
   (fmpq_mpoly), target rebuilt here from V, the approximants, the error bound and the gains; every
   Gram matrix is positive definite (LDL' in arb balls, or exact rational LDL' with exact=True).

The conclusion, when all hold: V(Phi(z, u(z))) <= (1 - eps_d) V(z) for every z with V(z) <= c,
Phi the exact one-period map of the sampled loop at rest with the torque held over the period;
{V <= c} is invariant and V -> 0.
"""

from __future__ import annotations

import gzip
import json
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import flint

from .exact import arb_positive_definite, gram_poly, min_pivot, to_fmpq
from .flow import FlowCache
from .model import RING, Inputs, actuator_lemma, current_inputs, forward_model
from .problem import PIECES, U_FREE, Polys, Setup

FORMAT = "twip-sos-roa/2"
#: What regenerates a stale or failing certificate.
REGENERATE = "make proofs (twip's `python -m twip.verify.proofs certify`; needs cvxpy and clarabel)"


@dataclass
class Result:
    """The verdict of one check of a certificate."""

    ok: bool
    problems: list = field(default_factory=list)
    level: float = 0.0
    tilt_at_rest: float = 0.0
    seconds: float = 0.0
    cells: int = 0
    stale: bool = False
    partial: bool = False

    def summary(self) -> str:
        """One line: the verdict and its numbers."""
        if self.ok and self.partial:
            return f"the checked cells hold (a partial check of {self.cells} cells: not a proof of the level)"
        if self.ok:
            return (f"PROVEN: V(z(k+1)) <= (1 - eps) V(z(k)) on V <= {self.level:.6g} ({self.cells} cells), "
                    f"theta(0) up to {self.tilt_at_rest:.4f} rad at rest; re-checked in {self.seconds:.1f} s")
        more = f" (+{len(self.problems) - 5} more)" if len(self.problems) > 5 else ""
        return "FAIL: " + "; ".join(self.problems[:5]) + more


def load(source) -> dict:
    """A certificate from a path (``.json`` or ``.json.gz``) or an already loaded dict."""
    if isinstance(source, dict):
        return source
    path = Path(source)
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", encoding="utf-8") as stream:
        return json.load(stream)


def _odd_even(fm) -> list:
    """Problems with the sign symmetry of the model (empty when N_th, N_v are odd and den even)."""
    out = []
    s, c, q, w, u = RING.gens()
    flip = lambda p: p.compose(-s, c, q, -w, -u)   # noqa: E731
    for name, N in (("N_th", fm.N_th), ("N_v", fm.N_v)):
        if flip(N) != -N:
            out.append(f"{name} is not odd in (sin theta, theta_dot, u)")
    if fm.den.compose(-s, c, q, w, u) != fm.den:
        out.append("den is not even in sin theta")
    return out


def _covers(intervals, lo_ok, hi_ok) -> bool:
    """Whether the closed intervals, sorted, are contiguous from a first lo with lo_ok(lo) to a
    reach with hi_ok(reach) (exact)."""
    ivs = sorted(intervals)
    if not ivs or not lo_ok(ivs[0][0]):
        return False
    reach = ivs[0][1]
    for lo, hi in ivs[1:]:
        if lo > reach:
            return False
        reach = max(reach, hi)
    return hi_ok(reach)


def _quadratic_form(Sig, k) -> Fraction:
    """k' Sig k exactly (Sig an fmpq_mat, k a list of Fractions)."""
    total = Fraction(0)
    for i in range(4):
        for j in range(4):
            if k[i] and k[j]:
                total += k[i] * k[j] * Fraction(int(Sig[i, j].p), int(Sig[i, j].q))
    return total


_FLOW_CACHES: dict = {}


def check(source, inputs: Inputs | None = None, exact: bool = False, say=None, only=None) -> Result:
    """Check a certificate (a path or the loaded dict) against the current settings (or `inputs`).

    `only` (cell indices) checks items 1-4 and those cells alone: a partial check, never PROVEN (the
    fast tests' shortcut; `twip verify` checks every cell)."""
    began = time.perf_counter()
    data = load(source)
    res = Result(False)

    def fail(msg):
        """Fail."""
        res.problems.append(msg)
        if say:
            say("  FAIL " + msg)

    def done():
        """Done."""
        res.seconds = time.perf_counter() - began
        return res

    if data.get("format") != FORMAT:
        fail(f"not a {FORMAT} certificate (format {data.get('format')!r}); regenerate with {REGENERATE}")
        return done()
    cert_inputs = Inputs.from_json(data["inputs"])
    current = inputs or current_inputs()
    diffs = cert_inputs.differences(current)
    if diffs:
        res.stale = True
        for d in diffs:
            fail("stale: made for other inputs: " + d)
        fail(f"regenerate with {REGENERATE}")
        return done()
    if data.get("inputs_sha256") != current.sha256():
        fail(f"the recorded inputs digest differs from the inputs' (a corrupted banner); regenerate with {REGENERATE}")
    fm = forward_model(current)
    for p in _odd_even(fm):
        fail(p)
    P = [[Fraction(x) for x in row] for row in data["P"]]
    if any(P[i][j] != P[j][i] for i in range(4) for j in range(4)) or min_pivot(P) is None:
        fail("P is not symmetric positive definite")
        return done()
    level = Fraction(data["level"])
    cfg = data["config"]
    K, theta_A, omega_A = int(cfg["K"]), Fraction(cfg["theta_A"]), Fraction(cfg["omega_A"])
    eps_d, beta = Fraction(cfg["eps_d"]), Fraction(cfg["beta"])
    n_tail, n_cell = int(cfg["n_tail"]), int(cfg["n_cell"])
    if not level > 0 or not eps_d > 0 or not 0 < beta < 1:
        fail("level, eps_d or beta out of range")
        return done()
    Sig = flint.fmpq_mat(4, 4, [to_fmpq(P[i][j]) for i in range(4) for j in range(4)]).inv()
    s_vv, s_tt, s_ww = (Fraction(int(Sig[k, k].p), int(Sig[k, k].q)) for k in (1, 2, 3))
    if not (level * s_tt <= theta_A**2 and level * s_ww <= omega_A**2):
        fail("the level set reaches beyond the validity box of the error bounds")
    fall, speed = current.failure.get("fall_angle"), current.failure.get("speed_limit")
    if fall is None or not level * s_tt < fall**2:
        fail("the level set reaches the fall angle")
    if speed is None or not level * s_vv < speed**2:
        fail("the level set reaches the speed limit")
    r = current.params["r"]
    nu_sq = level * _quadratic_form(Sig, [Fraction(0), 1 / r, Fraction(0), Fraction(-1)])
    for p in actuator_lemma(current, nu_sq):
        fail(p)
    theta_sq = level * s_tt
    cells = data["cells"]
    hi_ok = lambda t: t >= 0 and (t >= theta_A or t * t >= theta_sq)            # noqa: E731
    lo_ok = lambda t: t <= 0 and (t <= -theta_A or t * t >= theta_sq)           # noqa: E731
    for piece in PIECES:
        ivs = [tuple(Fraction(x) for x in c["interval"]) for c in cells if c["piece"] == piece]
        if piece == "lin":
            if not any(lo == -hi for lo, hi in ivs):
                fail("no symmetric lin cell about theta = 0")
            if not _covers(ivs, lambda t: t <= 0, hi_ok):
                fail("the lin cells do not cover theta in [0, theta_max]")
        elif not _covers(ivs, lo_ok, hi_ok):
            fail(f"the {piece} cells do not cover theta in [-theta_max, theta_max]")
    act = {"T_s": current.stall_torque, "L": current.torque_limit, "b": current.damping, "r": r}
    for i, cell in enumerate(cells):     # every cell, even in a partial check: its level and its V
        if Fraction(cell["c"]) < level:
            fail(f"cell {i}: its level {cell['c']} is below the certificate's {level}")
        if [[Fraction(x) for x in row] for row in cell["setup"]["P"]] != P:
            fail(f"cell {i}: its P is not the certificate's")
    caches = {}
    for i, cell in enumerate(cells):
        if only is not None and i not in only:
            continue
        tag = f"cell {i} ({cell['piece']} {cell['interval'][0]}..{cell['interval'][1]})"
        setup = Setup.from_json(cell["setup"])
        piece = cell["piece"]
        ap = setup.approx
        bad = []
        if setup.piece != piece or piece not in PIECES:
            bad.append("piece")
        if setup.P != P or setup.K != current.K or setup.u0 != current.u0 or setup.h != current.dt:
            bad.append("P, gains, torque bound or period")
        if setup.actuator != act:
            bad.append("the actuator")
        if setup.eps_d != eps_d or setup.beta != beta:
            bad.append("eps_d or beta")
        if set(setup.scales) != {"sx", "sv", "st", "sw", "sn"} or any(v <= 0 for v in setup.scales.values()):
            bad.append("the variable scales (each must be > 0)")
        if ap.K != K or ap.theta_A != theta_A or ap.omega_A != omega_A:
            bad.append("the approximation's order or box")
        if ap.u_fixed != (None if piece in U_FREE else current.u0):
            bad.append("the held torque of the approximation")
        if tuple(ap.lo_hi) != tuple(Fraction(x) for x in cell["interval"]):
            bad.append("the approximation's interval")
        c_cell = Fraction(cell["c"])
        if c_cell < level:
            bad.append(f"its level {c_cell} < {level}")
        if bad:
            fail(f"{tag}: inconsistent " + ", ".join(bad))
            continue
        kind = "free" if piece in U_FREE else "limit"
        if kind not in caches:
            key = (current.sha256(), kind, K, theta_A, omega_A, n_tail)
            if key not in _FLOW_CACHES:    # the remainder bounds, recomputed once per process and inputs
                _FLOW_CACHES[key] = FlowCache(fm, K, theta_A, omega_A, None if kind == "free" else current.u0, n_tail)
            caches[kind] = _FLOW_CACHES[key]
        for p in caches[kind].check_cell(ap, n_cell):
            fail(f"{tag}: {p}")
        pol = Polys(setup)
        bases = {k: [[tuple(m) for m in blk] for blk in v] for k, v in cell["bases"].items()}
        grams = {k: [[[Fraction(x) for x in row] for row in M] for M in v] for k, v in cell["grams"].items()}
        if set(bases) != {"sigma0", *pol.gs} or set(grams) != set(bases) \
                or any(len(grams[k]) != len(bases[k]) for k in bases):
            fail(f"{tag}: the multipliers do not match the constraints")
            continue
        lhs = pol.target * to_fmpq(1 / Fraction(cell["scale"]))
        cq = to_fmpq(c_cell)
        shapes_ok = True
        for name, (g0, g1) in pol.gs.items():
            gl = g0 + cq * g1 if g1 is not None else g0
            for M, blk in zip(grams[name], bases[name]):
                if len(M) != len(blk) or any(len(row) != len(blk) for row in M):
                    shapes_ok = False
                    break
                lhs -= gram_poly(pol.R, M, blk) * gl
        for M, blk in zip(grams["sigma0"], bases["sigma0"]):
            if len(M) != len(blk) or any(len(row) != len(blk) for row in M):
                shapes_ok = False
                break
            lhs -= gram_poly(pol.R, M, blk)
        if not shapes_ok:
            fail(f"{tag}: a Gram matrix does not match its basis")
            continue
        if not lhs.is_zero():
            fail(f"{tag}: the SOS identity does not hold ({len(lhs.to_dict())} monomials left)")
        for name, blocks in grams.items():
            for M in blocks:
                ok = (min_pivot(M) is not None) if exact else arb_positive_definite(M)[0]
                if not ok:
                    fail(f"{tag}: a Gram matrix of {name} is not positive definite")
    res.cells = len(cells)
    res.level = float(level)
    res.tilt_at_rest = math.sqrt(float(level / P[2][2]))
    res.ok = not res.problems
    res.partial = only is not None
    if not res.ok and not res.stale:
        res.problems.append(f"regenerate with {REGENERATE}")
    return done()
