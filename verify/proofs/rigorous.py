"""Rigorous bounds of functions of theta with interval arithmetic (python-flint's arb).

A coefficient function is an element of Q[s, c, q] (`model.RING` with w = u = 0), the function
theta -> F(sin theta, cos theta, 1/den(sin theta)). `CoefFun` evaluates it and its theta-derivatives
in arb (exactly represented derivatives, `lie.Lie.d_theta`), on points and intervals.

`sup_ratio` bounds sup |e(theta)| / theta^q over 0 < theta <= T for e = D F - p (D, p polynomials in
theta with e^(j)(0) = 0 for j < q), by a third-order Taylor form on each of n subintervals and, on
the one at 0, |e(theta)| <= theta^q / q! sup |e^(q)| (Taylor's theorem): every enclosure is an arb
ball, so the bound is rigorous (its rounding included).
"""

from __future__ import annotations

from fractions import Fraction
from math import comb, factorial

import flint
from flint import arb

from .lie import Lie
from .model import RING

#: Working precision of the interval evaluations [bits].
PREC = 128


def arb_of(x) -> arb:
    """Arb of."""
    x = Fraction(x)
    return arb(flint.fmpq(x.numerator, x.denominator))


class PolyTheta:
    """A polynomial in theta with rational coefficients: coeffs[k] theta^k."""

    def __init__(self, coeffs):
        self.coeffs = [Fraction(c) for c in coeffs]
        self._q = [flint.fmpq(c.numerator, c.denominator) for c in self.coeffs]
        self._deriv = {}

    def derivative(self, j: int = 1) -> PolyTheta:
        """The j-th derivative."""
        if j not in self._deriv:
            c = self.coeffs
            for _ in range(j):
                c = [k * c[k] for k in range(1, len(c))] or [Fraction(0)]
            self._deriv[j] = PolyTheta(c)
        return self._deriv[j]

    def at(self, t):
        """The value at t (exact or a ball)."""
        if isinstance(t, arb):
            out = arb(0)
            for k in reversed(range(len(self._q))):
                out = out * t + self._q[k]
            return out
        out = Fraction(0)
        for k in reversed(range(len(self.coeffs))):
            out = out * t + self.coeffs[k]
        return out

    def floats(self, t):
        """Values at float points (exploration only)."""
        import numpy as np
        out = np.zeros_like(np.asarray(t, dtype=float))
        for k in reversed(range(len(self.coeffs))):
            out = out * t + float(self.coeffs[k])
        return out


class CoefFun:
    """theta -> F(sin, cos, 1/den) for F in Q[s, c, q], with its derivatives (cached)."""

    def __init__(self, F, lie: Lie):
        for mono in F.to_dict():
            if int(mono[3]) or int(mono[4]):
                raise ValueError("a coefficient function has no w or u")
        self.lie = lie
        self._derivs = [F]
        self._terms_cache = {}
        self.den = PolyTheta(lie.fm.den_coeffs())   # den as a polynomial in s

    def derivative_poly(self, j: int):
        """The j-th theta-derivative as a ring element."""
        while len(self._derivs) <= j:
            self._derivs.append(self.lie.d_theta(self._derivs[-1]))
        return self._derivs[j]

    def terms(self, j: int):
        """[((i, jc, k), fmpq)] of F^(j) = sum cf s^i c^jc q^k."""
        if j not in self._terms_cache:
            self._terms_cache[j] = [((int(m[0]), int(m[1]), int(m[2])), cf)
                                    for m, cf in self.derivative_poly(j).to_dict().items()]
        return self._terms_cache[j]

    def scq(self, t: arb):
        """(sin t, cos t, 1/den(sin t)) as balls."""
        s, c = t.sin(), t.cos()
        return s, c, 1 / self.den.at(s)

    def compiled(self, j: int):
        """F^(j) = sum_k q^k (A_k(s) + c B_k(s)) as [(k, A_k, B_k)] of arb_poly (c-degree <= 1 after
        `lie.reduce`), for evaluation by Horner's rule in ball arithmetic."""
        key = ("compiled", j)
        if key not in self._terms_cache:
            groups = {}
            for (i, jc, k), cf in self.terms(j):
                if jc > 1:
                    raise ValueError("c-degree above 1: reduce first")
                A, B = groups.setdefault(k, ({}, {}))
                (A if jc == 0 else B)[i] = cf
            out = []
            for k, (A, B) in sorted(groups.items()):
                def poly(d):
                    """Poly."""
                    if not d:
                        return None
                    return flint.arb_poly([arb(d.get(i, 0)) for i in range(max(d) + 1)])
                out.append((k, poly(A), poly(B)))
            self._terms_cache[key] = out
        return self._terms_cache[key]

    def eval_arb(self, j: int, t: arb, scq=None) -> arb:
        """F^(j)(t) enclosed, t an arb ball."""
        s, c, q = scq or self.scq(t)
        out = arb(0)
        for k, A, B in self.compiled(j):
            val = (A(s) if A is not None else arb(0)) + (c * B(s) if B is not None else arb(0))
            out += val * q ** k if k else val
        return out

    def at_zero(self, j: int) -> Fraction:
        """F^(j)(0) exactly (s = 0, c = 1, q = 1/den(0))."""
        q0 = 1 / self.den.coeffs[0]
        out = Fraction(0)
        for (i, _jc, k), cf in self.terms(j):
            if i == 0:
                out += Fraction(int(cf.p), int(cf.q)) * q0 ** k
        return out

    def floats(self, j: int, t):
        """Values at float points (exploration only)."""
        import numpy as np
        t = np.asarray(t, dtype=float)
        s, c = np.sin(t), np.cos(t)
        q = 1 / self.den.floats(s)
        out = np.zeros_like(t)
        for (i, jc, k), cf in self.terms(j):
            out = out + float(Fraction(int(cf.p), int(cf.q))) * s**i * c**jc * q**k
        return out


def _ev(terms, s, c, q):
    ps, pc, pq = {0: arb(1)}, {0: arb(1)}, {0: arb(1)}

    def pw(cache, x, n):
        """Pw."""
        if n not in cache:
            cache[n] = x ** n
        return cache[n]
    out = arb(0)
    for (i, j, k), cf in terms:
        out += cf * (pw(ps, s, i) * pw(pc, c, j) * pw(pq, q, k))
    return out


class Weighted:
    """psi = D(theta) F(theta) and its derivatives (Leibniz), D a `PolyTheta`."""

    def __init__(self, D: PolyTheta, F: CoefFun):
        self.D, self.F = D, F
        self._Dd = {}

    def Dd(self, l):
        """The l-th derivative of D."""
        if l not in self._Dd:
            self._Dd[l] = self.D.derivative(l)
        return self._Dd[l]

    def eval_many(self, js, t: arb) -> list:
        """The derivatives js at the ball t, enclosed."""
        scq = self.F.scq(t)
        Fv = {}
        out = []
        for j in js:
            total = arb(0)
            for l in range(j + 1):
                dl = self.Dd(l)
                if all(c == 0 for c in dl.coeffs):
                    continue
                if j - l not in Fv:
                    Fv[j - l] = self.F.eval_arb(j - l, t, scq)
                total += comb(j, l) * dl.at(t) * Fv[j - l]
            out.append(total)
        return out

    def eval_arb(self, j: int, t: arb) -> arb:
        """The j-th derivative at the ball t, enclosed."""
        return self.eval_many([j], t)[0]

    def at_zero(self, j: int) -> Fraction:
        """The j-th derivative at 0, exactly."""
        return sum((comb(j, l) * self.Dd(l).coeffs[0] * self.F.at_zero(j - l) for l in range(j + 1)),
                   Fraction(0))

    def floats(self, j: int, t):
        """Values at float points (exploration only)."""
        return sum(comb(j, l) * self.Dd(l).floats(t) * self.F.floats(j - l, t) for l in range(j + 1))


def sup_ratio(fun, p: PolyTheta, q: int, T, n: int = 64, symmetric: bool = False, lo=None) -> arb:
    """An upper bound of sup_{0 < theta <= T} |fun(theta) - p(theta)| / theta^q, or with
    `symmetric` (q = 0, no parity) of sup_{|theta| <= T} |fun - p|, or with `lo` (q = 0) of
    sup_{lo <= theta <= T} |fun - p|.

    `fun` has eval_arb(j, ball) (its j-th derivative); fun - p must vanish to order q at 0 (the
    caller makes sure; this is not checked here). The bound is returned as an arb upper bound
    (``.abs_upper()`` of the enclosures), valid with all rounding.
    """
    old = flint.ctx.prec
    flint.ctx.prec = PREC
    try:
        T = Fraction(T)
        if lo is not None:
            if q:
                raise ValueError("bounds on an interval are for q = 0")
            L = Fraction(lo)
            edges = [L + (T - L) * k / n for k in range(n + 1)]
        elif symmetric:
            if q:
                raise ValueError("symmetric bounds are for q = 0")
            edges = [T * (2 * k - n) / n for k in range(n + 1)]
        else:
            edges = [T * k / n for k in range(n + 1)]

        pd = {}

        def e(js, t):
            """E."""
            vals = fun.eval_many(js, t)
            for j in js:
                if j not in pd:
                    pd[j] = p.derivative(j)
            return [v - pd[j].at(t) for j, v in zip(js, vals)]

        def taylor(j0, lo, hi):   # enclosure of e^(j0) on [lo, hi] by a Taylor form of order 3
            """Taylor."""
            m = (Fraction(lo) + Fraction(hi)) / 2
            r = (Fraction(hi) - Fraction(lo)) / 2
            M, R = arb_of(m), arb_of(r)
            I = arb(0, R.abs_upper())                  # [-r, r]
            whole = M + I                               # contains [lo, hi]
            e0, e1, e2 = e([j0, j0 + 1, j0 + 2], M)
            (e3,) = e([j0 + 3], whole)
            return e0 + e1 * I + e2 * I * I / 2 + e3 * I * I * I / 6
        worst = arb(0)
        for k in range(n):
            lo, hi = edges[k], edges[k + 1]
            if k == 0 or q == 0:
                bound = taylor(q, lo, hi).abs_upper() / factorial(q) if q else taylor(0, lo, hi).abs_upper()
            else:
                enc = taylor(0, lo, hi)
                bound = enc.abs_upper() / arb_of(lo) ** q
                bound = arb(bound.abs_upper())
            worst = arb(max(worst.abs_upper(), arb(bound).abs_upper()))
        return arb(worst.abs_upper())
    finally:
        flint.ctx.prec = old


def sup_abs(fun, q: int, T, n: int = 64) -> arb:
    """An upper bound of sup_{0 < theta <= T} |fun(theta)| / theta^q (fun vanishing to order q at 0)."""
    return sup_ratio(fun, PolyTheta([0]), q, T, n)


def upper_fraction(x: arb, digits: int = 12) -> Fraction:
    """A rational >= |t| for every point t of the ball x, rounded up to `digits` significant digits."""
    man, exp = x.abs_upper().man_exp()      # abs_upper is an exact dyadic number
    f = Fraction(int(man)) * Fraction(2) ** int(exp)
    return _round_up(f, digits)


def _round_up(f: Fraction, digits: int = 12) -> Fraction:
    """The smallest decimal of `digits` significant digits >= f (f >= 0)."""
    import math
    if f <= 0:
        return Fraction(0)
    e = math.floor(math.log10(f.numerator) - math.log10(f.denominator)) - digits + 1
    scale = Fraction(10) ** e
    return math.ceil(f / scale) * scale


_ = RING  # re-exported for type hints
