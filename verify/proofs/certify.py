"""Make the SOS certificate: cells, SDPs, the search for the largest level, exact rounding, JSON.

The claim certified (see `problem`): for every z with V(z) = z' P z <= c,

    V(Phi(z, u(z))) <= (1 - eps_d) V(z),

Phi the exact one-period map of the held-input plant, u(z) the law's torque with the drive's limit
and the motor's line (`model`). The set {V <= c} is split by theta into cells and by the actuator
into the pieces "lin", "limit" and "line" (the negative sides by symmetry): "lin" cells cover theta
in [0, theta_max] with a symmetric cell about 0 (the cells at theta < 0 are the images of these under
z -> -z, which maps the lin piece to itself), "limit" and "line" cells cover [-theta_max, theta_max].
Each cell has its own local polynomial approximation of the flow (`flow.FlowCache.cell`) and its own
SOS programme (`sos`); the level is common.

This module needs the SDP solver (cvxpy + Clarabel); the check (`check`) does not.
"""

from __future__ import annotations

import gzip
import json
import math
import time
from dataclasses import asdict, dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from . import lyapunov, sos
from .flow import FlowCache
from .model import current_inputs, forward_model
from .problem import Polys, Setup, choose_weights

FORMAT = "twip-sos-roa/2"

#: Degrees of the local approximants p(theta) of the coefficient of w^a u^b (absent: dropped into the
#: error bound); found by measuring the approximation error against the exact flow per cell.
POLICY = {
    "lin": {(0, 0): 3, (1, 0): 2, (0, 1): 2, (2, 0): 2, (1, 1): 1, (0, 2): 1, (3, 0): 1,
            (2, 1): 0, (1, 2): 0, (0, 3): 0, (4, 0): 0},
    "limit": {(0, 0): 3, (1, 0): 2, (2, 0): 2, (3, 0): 1, (4, 0): 0},
}
POLICY["line"] = POLICY["lin"]       # u free there too (u = 2 T_s - 2 b nu, substituted in the target)
#: The pieces and the held torque of their flow approximation: None (free, |u| <= u0) or u0.
PIECES = ("lin", "limit", "line")
#: Re-solves, each 0.5 lower, of a cell whose rounded certificate is not exact at the level.
ROUNDING_RETRIES = 20


@dataclass
class Config:
    K: int = 5                                  # Taylor order in h of the held-input flow
    theta_A: Fraction = Fraction(1, 4)          # validity box of the error bounds: |theta| <= theta_A
    omega_A: Fraction = Fraction(18)            # |w| <= omega_A
    width: dict = field(default_factory=lambda: {"lin": Fraction(1, 40), "limit": Fraction(1, 20),
                                                 "line": Fraction(1, 40)})
    eps_d: Fraction = Fraction(1, 10**5)        # V(Phi) <= (1 - eps_d) V
    beta: Fraction = Fraction(1, 10**4)
    degree: int = 12                            # degree cap of the targets
    n_tail: int = 16                            # subintervals of the remainder's sup bounds
    n_cell: int = 4                             # subintervals of each cell's approximation bounds
    c_lo: float = 300.0
    c_hi: float = 520.0
    tol: float = 1.0                            # bisection stops when hi - lo <= tol
    c_ref: float = 450.0                        # level of the samples that choose the weights mbar
    # the set's reach at c_hi in each state: x, v, theta, theta_dot
    scales: dict = field(default_factory=lambda: {"sx": Fraction(13, 100), "sv": Fraction(19, 10),
                                                  "st": Fraction(23, 100), "sw": Fraction(17), "sn": Fraction(60)})

    def to_json(self):
        """This object as JSON-able data (exact values as strings)."""
        d = asdict(self)
        return {k: ({kk: str(vv) for kk, vv in v.items()} if isinstance(v, dict) else
                    str(v) if isinstance(v, Fraction) else v) for k, v in d.items()}


def cells(config: Config, theta_max: Fraction) -> list:
    """(piece, (lo, hi)) of every cell: lin from a symmetric cell about 0 up to theta_max, limit and
    line symmetric about 0 out to +-theta_max (each cut at theta_A)."""
    out = []
    for piece in PIECES:
        w = config.width[piece]
        out.append((piece, (-w / 2, w / 2)))
        k = 0
        while w / 2 + k * w < theta_max:
            lo, hi = w / 2 + k * w, min(w / 2 + (k + 1) * w, config.theta_A)
            out.append((piece, (lo, hi)))
            if piece != "lin":
                out.append((piece, (-hi, -lo)))
            k += 1
    return out


def actuator(inputs) -> dict:
    """The actuator values a cell's polynomials need: T_s, L, b and the wheel radius r (exact)."""
    return {"T_s": inputs.stall_torque, "L": inputs.torque_limit, "b": inputs.damping, "r": inputs.params["r"]}


def _policy(piece):
    table = POLICY[piece]
    return lambda comp, a, b, par, md: table.get((a, b), -1)


@dataclass
class Cell:
    piece: str
    interval: tuple
    setup: Setup
    pol: Polys
    sdp: object
    best_c: float = -1.0
    best_values: dict | None = None
    solves: int = 0
    seconds: float = 0.0


def prepare(config: Config, say=print):
    """Inputs, model, P, caches, and every cell's SDP. Returns (context dict, cells, timings)."""
    times = {}
    t0 = time.perf_counter()
    inputs = current_inputs()
    fm = forward_model(inputs)
    P = lyapunov.rational(lyapunov.sampled_P())
    Pf = np.array([[float(x) for x in r] for r in P])
    Sig = np.linalg.inv(Pf)
    theta_max = Fraction(math.sqrt(config.c_hi * Sig[2, 2])).limit_denominator(10**6) + Fraction(1, 10**6)
    if theta_max > config.theta_A or math.sqrt(config.c_hi * Sig[3, 3]) > float(config.omega_A):
        raise ValueError("c_hi reaches beyond the validity box")
    times["model"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    free = FlowCache(fm, config.K, config.theta_A, config.omega_A, None, config.n_tail)
    caches = {"lin": free, "line": free,
              "limit": FlowCache(fm, config.K, config.theta_A, config.omega_A, inputs.u0, config.n_tail)}
    times["flow_shared"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = []
    for piece, iv in cells(config, theta_max):
        approx = caches[piece].cell(iv, _policy(piece), config.n_cell)
        setup = Setup(piece, P, inputs.K, inputs.u0, inputs.dt, config.scales, approx, config.eps_d, config.beta,
                      {}, config.degree, actuator=actuator(inputs))
        setup = choose_weights(setup, config.c_ref)
        pol = Polys(setup)
        out.append(Cell(piece, iv, setup, pol, sos.build_sdp(pol)))
    times["cells"] = time.perf_counter() - t0
    say(f"  {len(out)} cells prepared: model {times['model']:.1f} s, shared flow bounds {times['flow_shared']:.1f} s, "
        f"cells (fits, bounds, polynomials, SDPs) {times['cells']:.1f} s")
    return {"inputs": inputs, "fm": fm, "P": P, "theta_max": theta_max}, out, times


def search(cells_: list, config: Config, say=print):
    """The largest common level: bisection on c in [c_lo, c_hi]; a cell solved feasible at c is not
    solved again for any c' <= c (monotonicity); cells that failed last are tried first."""
    order = list(range(len(cells_)))
    log = []

    def all_feasible(c):
        """All feasible."""
        for i in list(order):
            cell = cells_[i]
            if cell.best_c >= c:
                continue
            ok, r = sos.feasible(cell.sdp, c)
            cell.solves += 1
            cell.seconds += r["seconds"]
            log.append({"c": c, "cell": i, **r, "feasible": ok})
            if ok:
                cell.best_c, cell.best_values = c, cell.sdp.values()
            else:
                order.remove(i)
                order.insert(0, i)
                lo, hi = (float(x) for x in cell.interval)
                say(f"    c = {c:8.2f}: cell {i} ({cell.piece} {lo:+.4f}..{hi:+.4f}) infeasible (t = {r['t']:.2g})")
                return False
        say(f"    c = {c:8.2f}: every cell feasible")
        return True
    t0 = time.perf_counter()
    lo, hi = config.c_lo, config.c_hi
    if not all_feasible(lo):
        return 0.0, log, time.perf_counter() - t0
    if all_feasible(hi):
        return hi, log, time.perf_counter() - t0
    while hi - lo > config.tol:
        mid = (lo + hi) / 2
        if all_feasible(mid):
            lo = mid
        else:
            hi = mid
    return lo, log, time.perf_counter() - t0


def certificate(config: Config | None = None, say=print) -> tuple[dict, dict]:
    """Solve and round. Returns (certificate as a JSON-able dict, report dict)."""
    config = config or Config()
    ctx, cells_, times = prepare(config, say)
    c, log, times["solve"] = search(cells_, config, say)
    say(f"  level {c:.2f} after {len(log)} SDP solves in {times['solve']:.1f} s")
    if c <= 0:
        raise RuntimeError("no level certified")
    level = Fraction(c).limit_denominator(1000)
    if level > Fraction(c):
        level -= Fraction(1, 1000)
    t0 = time.perf_counter()
    entries = []
    for i, cell in enumerate(cells_):
        cert = sos.exact_certificate(cell.sdp, Fraction(cell.best_c), cell.best_values)
        lowered = level
        for _ in range(ROUNDING_RETRIES):     # re-solve lower until the rounded identity is exact
            if cert is not None:
                break
            ok, r = sos.feasible(cell.sdp, float(lowered))
            cert = sos.exact_certificate(cell.sdp, lowered, cell.sdp.values()) if ok else None
            if cert is None:
                lowered -= Fraction(1, 2)
        if cert is None:
            raise RuntimeError(f"cell {i}: the rounded certificate is not exact")
        if cert["c"] < level:
            say(f"  cell {i}: exact only at {float(cert['c']):.2f}; the level drops to it")
            level = cert["c"]
        entries.append({"piece": cell.piece, "interval": [str(x) for x in cell.interval],
                        "setup": cell.setup.to_json(), "c": str(cert["c"]), "scale": str(cert["scale"]),
                        "bases": {k: [[list(m) for m in blk] for blk in v] for k, v in cert["bases"].items()},
                        "grams": {k: [[[str(x) for x in row] for row in M] for M in v]
                                  for k, v in cert["grams"].items()}})
    times["exact"] = time.perf_counter() - t0
    say(f"  exact rational certificates of {len(entries)} cells in {times['exact']:.1f} s")
    data = {"format": FORMAT,
            "banner": "Generated by twip.verify.proofs.certify (cvxpy + Clarabel, rounded to exact rationals). "
                      "DO NOT EDIT: `twip verify` re-checks it; regenerate with `make proofs`.",
            "inputs_sha256": ctx["inputs"].sha256(), "inputs": ctx["inputs"].to_json(),
            "P": [[str(x) for x in r] for r in ctx["P"]],
            "level": str(level), "config": config.to_json(), "cells": entries}
    report = {"level": float(level), "times": times, "solves": len(log),
              "cells": [{"piece": cl.piece, "interval": [float(x) for x in cl.interval], "best_c": cl.best_c,
                         "solves": cl.solves, "seconds": cl.seconds,
                         "basis": [len(b) for b in cl.sdp.bases["sigma0"]]} for cl in cells_]}
    return data, report


def write(data: dict, path) -> None:
    """Write a certificate: gzip-compressed JSON for a ``.gz`` path (mtime 0, so the bytes depend on
    the content only), plain JSON otherwise; atomically."""
    from ...atomic import atomic_path
    text = json.dumps(data, separators=(",", ":"), sort_keys=True)
    with atomic_path(Path(path)) as tmp:
        if str(path).endswith(".gz"):
            with open(tmp, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0, filename="") as fh:
                fh.write(text.encode())
        else:
            Path(tmp).write_text(text)
