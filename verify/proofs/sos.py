"""The SOS programme of one cell, its bisection on the level c, and rounding to an exact certificate.

For a cell (`problem.Polys`: target and constraints g_l = g0_l + c g1_l >= 0) and a level c, find
SOS polynomials with

    target - sum_l nu_l (g0_l + c g1_l) = sigma_0,

so that target >= 0 wherever every g_l >= 0 (the S-procedure). Each SOS polynomial is b' Q b, Q
PSD, b a list of monomials: sigma_0's are the lattice points of (1/2) Newt(target) (`newton`),
restricted to (x, v)-degree <= 1 (the target is quadratic in (x, v)); each multiplier's are the
monomials m / y of sigma_0's basis that contain the constraint's variable y (theta for the cell,
w for the |w| bound, U for |u| <= u0), so that nu_l g_l stays inside the polytope and can cancel
its negative vertex terms; the level constraint and sigma >= u0 get constants. Coefficients of
both sides must agree (a linear equation per monomial). The SDP maximises t with Q_0 - t I PSD (a
margin for the rounding), by Clarabel through cvxpy; c is a cvxpy Parameter so each bisection
step re-solves the compiled problem. Feasibility is monotone in c: a certificate at c is one at
every c' < c (add nu_V (c - c') to sigma_0).

`exact_certificate` rounds the multipliers' Gram matrices to rationals (eigenvalues clipped to a
small positive floor, so they stay positive definite), computes the residual of the identity
exactly and puts it into Q_0 (each residual monomial onto one product of two of its basis
monomials), then proves every Gram matrix positive definite (LDL' in ball arithmetic,
`exact.arb_positive_definite`). The certificate holds exactly or is refused.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import scipy.sparse as sps

from .exact import arb_positive_definite, gram_poly, to_fmpq
from .newton import half_lattice
from .problem import Polys

ZERO = (0, 0, 0, 0)


def _split(mons, symmetric):
    mons = sorted(set(mons), key=lambda e: (sum(e), e))
    if not symmetric:
        return [mons]
    return [m for m in ([e for e in mons if sum(e) % 2 == 0], [e for e in mons if sum(e) % 2 == 1]) if m]


#: Extra richness of the multipliers: the level and piece multipliers are SOS with these (T, W)
#: monomials (sigma_0's basis then also gets the (x, v)-linear monomials times them).
RICH = [(0, 0, 1, 0), (0, 0, 0, 1)]


def bases(pol: Polys, rich=None) -> dict:
    """{'sigma0': blocks, 'V': ..., 'piece': ..., 'theta': ..., 'w': ...} of monomial lists (blocks by
    the parity of the degree when the cell is symmetric under z -> -z)."""
    s = pol.s
    d = s.degree // 2
    if s.piece == "lin":                              # (U, Y, T, W): quadratic in v
        allow = lambda e: e[1] <= 1                   # noqa: E731 - v-degree <= 1
        free = lambda e: e[1] == 0                    # noqa: E731
    elif s.piece == "line":                           # (X, N, T, W): quadratic in x
        allow = lambda e: e[0] <= 1                   # noqa: E731 - x-degree <= 1
        free = lambda e: e[0] == 0                    # noqa: E731
    else:                                             # limit, (X, Y, T, W): quadratic in (x, v)
        allow = lambda e: e[0] + e[1] <= 1            # noqa: E731 - (x, v)-degree <= 1
        free = lambda e: e[0] == 0 and e[1] == 0      # noqa: E731
    from .newton import Hull
    rich = RICH if rich is None else rich
    support = [tuple(int(e) for e in m) for m in pol.target.to_dict()]
    origin = ZERO not in support          # the cell holds the origin: target(0) = 0, no constants anywhere
    hull = Hull(support + ([] if origin else [ZERO]))
    b0 = [m for m in half_lattice(hull, 4, d, allow) if not (origin and m == ZERO)]
    quadratic = {"lin": [(0, 1, 0, 0)], "line": [(1, 0, 0, 0)], "limit": [(1, 0, 0, 0), (0, 1, 0, 0)]}[s.piece]
    extra = [tuple(a + b for a, b in zip(m, r)) for m in quadratic for r in rich]
    torque = {"lin": (1, 0, 0, 0), "line": (0, 1, 0, 0)}.get(s.piece)
    if torque is not None:    # u is a variable there: its (T, W)-multiples too
        extra += [tuple(a + b for a, b in zip(torque, r)) for r in rich]
    b0 = sorted(set(b0) | set(extra), key=lambda e: (sum(e), e))
    symmetric = s.piece == "lin" and s.approx.symmetric

    def divided(var):
        """Divided."""
        out = set() if origin else {ZERO}
        for m in b0:
            if free(m) and m[var] >= 1:
                out.add(tuple(e - (1 if k == var else 0) for k, e in enumerate(m)))
        out.discard(ZERO) if origin else None
        return out
    low = ([] if origin else [ZERO]) + list(rich)
    out = {"sigma0": _split(b0, symmetric), "V": _split(low, symmetric), "theta": _split(divided(2), symmetric),
           "w": _split(divided(3), symmetric)}
    out["piece"] = _split(divided(0) | set(low), symmetric) if s.piece == "lin" else _split(low, symmetric)
    out["line"] = _split(divided(1) | set(low), symmetric) if s.piece == "line" else _split(low, symmetric)
    return out


@dataclass
class SDP:
    """The cvxpy problem of one cell."""

    pol: Polys
    bases: dict
    scale: Fraction
    problem: object = None
    c: object = None
    t: object = None
    grams: dict = field(default_factory=dict)

    def solve(self, c: float, solver: str = "CLARABEL", verbose=False):
        """Solve the SDP at level `c`; status, margin t, seconds."""
        self.c.value = c
        began = time.perf_counter()
        try:
            self.problem.solve(solver=solver, verbose=verbose)
        except Exception as exc:   # noqa: BLE001 - a failed solve is an infeasible step
            return {"status": f"error: {exc}", "t": -np.inf, "seconds": time.perf_counter() - began}
        t = self.t.value if self.t.value is not None else -np.inf
        return {"status": self.problem.status, "t": float(t), "seconds": time.perf_counter() - began}

    def values(self) -> dict:
        """The Gram matrices of the last solve (floats)."""
        return {name: [np.array(Q.value) for Q in blocks] for name, blocks in self.grams.items()}


def _float_terms(p):
    return [(tuple(int(e) for e in m), float(Fraction(int(c.p), int(c.q)))) for m, c in p.to_dict().items()]


def _coeff_map(index, basis, g_terms, n_rows):
    """Sparse M with M @ vec(Q) = coefficients of g (b' Q b) (vec column-major)."""
    n = len(basis)
    rows, cols, vals = [], [], []
    for i, bi in enumerate(basis):
        for j, bj in enumerate(basis):
            for gm, gc in g_terms:
                rows.append(index[tuple(a + b + c for a, b, c in zip(bi, bj, gm))])
                cols.append(i + j * n)
                vals.append(gc)
    return sps.csr_matrix((vals, (rows, cols)), shape=(n_rows, n * n))


def build_sdp(pol: Polys, margin_cap: float = 1.0) -> SDP:
    """Build sdp."""
    import cvxpy as cp
    B = bases(pol)
    target = pol.target
    tmax = max(abs(float(Fraction(int(c.p), int(c.q)))) for c in target.to_dict().values())
    scale = Fraction(2) ** int(np.ceil(np.log2(tmax)))           # target / scale has |coef| <= 1
    g = {name: (_float_terms(g0), _float_terms(g1) if g1 is not None else None) for name, (g0, g1) in pol.gs.items()}
    mons = set(tuple(int(e) for e in m) for m in target.to_dict())
    for blk in B["sigma0"]:
        for bi in blk:
            for bj in blk:
                mons.add(tuple(a + b for a, b in zip(bi, bj)))
    for name, (g0, g1) in g.items():
        for blk in B[name]:
            for bi in blk:
                for bj in blk:
                    for gm, _ in g0 + (g1 or []):
                        mons.add(tuple(a + b + c for a, b, c in zip(bi, bj, gm)))
    mons = sorted(mons, key=lambda e: (sum(e), e))
    index = {m: k for k, m in enumerate(mons)}
    rhs = np.zeros(len(mons))
    for m, cf in _float_terms(target):
        rhs[index[m]] = cf / float(scale)
    c = cp.Parameter(nonneg=True, value=1.0)
    t = cp.Variable()
    grams = {name: [] for name in B}
    cons, expr = [], 0
    for blk in B["sigma0"]:
        Q = cp.Variable((len(blk), len(blk)), symmetric=True)
        grams["sigma0"].append(Q)
        cons.append(Q - t * np.eye(len(blk)) >> 0)
        expr = expr + _coeff_map(index, blk, [(ZERO, 1.0)], len(mons)) @ cp.vec(Q, order="F")
    for name, (g0, g1) in g.items():
        for blk in B[name]:
            Q = cp.Variable((len(blk), len(blk)), symmetric=True)
            grams[name].append(Q)
            cons.append(Q >> 0)
            vq = cp.vec(Q, order="F")
            expr = expr + _coeff_map(index, blk, g0, len(mons)) @ vq
            if g1 is not None:
                expr = expr + c * (_coeff_map(index, blk, g1, len(mons)) @ vq)
    cons += [expr == rhs, t <= margin_cap]
    prob = cp.Problem(cp.Maximize(t), cons)
    return SDP(pol, B, scale, prob, c, t, grams)


def feasible(sdp: SDP, c: float, t_min: float = 1e-9):
    """Feasible."""
    r = sdp.solve(c)
    ok = r["status"] in ("optimal", "optimal_inaccurate") and r["t"] > t_min
    return ok, r


# --- rounding to an exact certificate -------------------------------------------------------------
def _round_matrix(Q: np.ndarray, floor_rel: float = 1e-9, bits: int = 52) -> list:
    """Q (symmetric) with eigenvalues clipped below at floor_rel * max, on a 2^-bits grid relative
    to its largest entry: a rational (positive definite unless floor_rel = 0) matrix."""
    Q = (Q + Q.T) / 2
    if floor_rel > 0:
        w, U = np.linalg.eigh(Q)
        top = max(float(np.abs(w).max()), 1e-300)
        w = np.maximum(w, floor_rel * top)
        Q = (U * w) @ U.T
        Q = (Q + Q.T) / 2
    big = float(np.abs(Q).max()) or 1.0
    grid = 2.0 ** (np.floor(np.log2(big)) - bits)
    n = len(Q)
    return [[Fraction(int(round(Q[min(i, j), max(i, j)] / grid))) * Fraction(grid) for j in range(n)] for i in range(n)]


def identity_residual(pol: Polys, B: dict, grams: dict, scale: Fraction, c: Fraction):
    """target / scale - sum_l nu_l (g0_l + c g1_l) - sigma_0, exactly."""
    R = pol.R
    lhs = pol.target * to_fmpq(1 / Fraction(scale))
    cq = to_fmpq(c)
    for name, (g0, g1) in pol.gs.items():
        gl = g0 + cq * g1 if g1 is not None else g0
        for M, blk in zip(grams[name], B[name]):
            lhs -= gram_poly(R, M, blk) * gl
    for M, blk in zip(grams["sigma0"], B["sigma0"]):
        lhs -= gram_poly(R, M, blk)
    return lhs


def exact_certificate(sdp: SDP, c: Fraction, values: dict) -> dict | None:
    """Rational Gram matrices making the identity exact and every Gram matrix positive definite,
    or None. Returns {'scale', 'c', 'grams': {name: [matrix of Fraction]}, 'bases'}."""
    pol, B = sdp.pol, sdp.bases
    grams = {}
    for name in values:
        if name == "sigma0":
            continue
        grams[name] = [_round_matrix(Q) for Q in values[name]]
        for M in grams[name]:
            if not arb_positive_definite(M)[0]:
                return None
    grams["sigma0"] = [_round_matrix(Q, floor_rel=0.0) for Q in values["sigma0"]]
    lhs = identity_residual(pol, B, grams, sdp.scale, c)
    where = {}
    for k, blk in enumerate(B["sigma0"]):
        for i, bi in enumerate(blk):
            for j in range(i, len(blk)):
                mono = tuple(a + b for a, b in zip(bi, blk[j]))
                if mono not in where or (i == j and where[mono][1] != where[mono][2]):
                    where[mono] = (k, i, j)
    s0 = grams["sigma0"]
    for mono, cf in lhs.to_dict().items():
        mono = tuple(int(e) for e in mono)
        if mono not in where:
            return None
        k, i, j = where[mono]
        r = Fraction(int(cf.p), int(cf.q))
        if i == j:
            s0[k][i][i] += r
        else:
            s0[k][i][j] += r / 2
            s0[k][j][i] += r / 2
    for M in s0:
        if not arb_positive_definite(M)[0]:
            return None
    return {"scale": sdp.scale, "c": Fraction(c), "grams": grams, "bases": B}
