"""Exact rational helpers shared by the certificate writer and the independent check.

No floating point is used here: Gram matrices are matrices of `fractions.Fraction` (or strings of
them), polynomials are python-flint fmpq_mpoly.
"""

from __future__ import annotations

from fractions import Fraction

import flint


def to_fmpq(x) -> flint.fmpq:
    """`x` as a python-flint rational."""
    x = Fraction(x)
    return flint.fmpq(x.numerator, x.denominator)


def gram_poly(R, M, basis):
    """b' M b in the ring R (M symmetric, exact)."""
    acc = {}
    n = len(basis)
    for i in range(n):
        bi = basis[i]
        for j in range(n):
            v = M[i][j]
            if not v:
                continue
            mono = tuple(a + b for a, b in zip(bi, basis[j]))
            acc[mono] = acc.get(mono, Fraction(0)) + Fraction(v)
    return R.from_dict({m: to_fmpq(v) for m, v in acc.items() if v})


def min_pivot(M) -> Fraction | None:
    """The smallest pivot of the exact LDL' factorisation of the symmetric rational matrix M, or None
    when M is not symmetric or not positive definite (a pivot <= 0). Only the lower triangle of the
    Schur complements is updated: A[i][j] -= A[i][k] A[j][k] / A[k][k] for k < j <= i."""
    n = len(M)
    A = [[to_fmpq(M[i][j]) for j in range(n)] for i in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            if A[i][j] != A[j][i]:
                return None
    best = None
    for k in range(n):
        piv = A[k][k]
        if not piv > 0:
            return None
        best = piv if best is None or piv < best else best
        col = [A[i][k] for i in range(n)]
        for i in range(k + 1, n):
            if col[i] == 0:
                continue
            f = col[i] / piv
            Ai = A[i]
            for j in range(k + 1, i + 1):
                if col[j] != 0:
                    Ai[j] -= f * col[j]
    return Fraction(int(best.p), int(best.q)) if best is not None else Fraction(1)


def ldl_positive_definite(M) -> bool:
    """Whether the symmetric rational matrix M is positive definite (exact LDL', `min_pivot`)."""
    return min_pivot(M) is not None


def arb_positive_definite(M, prec: int = 512) -> tuple[bool, float]:
    """Whether the symmetric rational matrix M is positive definite, by LDL' in ball arithmetic
    (python-flint arb at `prec` bits): each entry is enclosed in a ball, the elimination keeps
    enclosures, so a pivot ball that lies in (0, inf) proves that pivot, the ratio of two leading
    principal minors of the exact M, positive. Returns (proved, smallest pivot midpoint). A False
    is not a disproof (a ball may straddle 0); `min_pivot` decides exactly then."""
    from flint import arb, ctx
    n = len(M)
    old = ctx.prec
    ctx.prec = prec
    try:
        for i in range(n):
            for j in range(i + 1, n):
                if Fraction(M[i][j]) != Fraction(M[j][i]):
                    return False, float("nan")
        A = [[arb(to_fmpq(M[i][j])) for j in range(i + 1)] for i in range(n)]   # lower triangle
        smallest = float("inf")
        for k in range(n):
            piv = A[k][k]
            if not piv > 0:
                return False, float(piv.mid())
            smallest = min(smallest, float(piv.mid()))
            col = [A[i][k] for i in range(k + 1, n)]
            for a, i in enumerate(range(k + 1, n)):
                f = col[a] / piv
                Ai = A[i]
                for b, j in enumerate(range(k + 1, i + 1)):
                    Ai[j] -= f * col[b]
        return True, smallest
    finally:
        ctx.prec = old
