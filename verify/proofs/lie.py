"""Lie derivatives of the held-input flow in the model ring Q[s, c, q, w, u] (`model.RING`).

With u held over a control period the (theta, w) subsystem is autonomous: theta' = w,
w' = a_th(theta, w, u); x and v are integrals of it. For a function F(s, c, q, w, u) of the
state along it, dF/dt = L F with

    L F = w dF/dtheta + a_th dF/dw,
    dF/dtheta = c dF/ds - s dF/dc - q^2 den'(theta) dF/dq,   den'(theta) = c d den/ds,

since s' = c theta', c' = -s theta', q = 1/den. Everything stays exact (fmpq_mpoly). `reduce`
writes an element with c of degree <= 1 (c^2 = 1 - s^2), which is the same function of theta.
"""

from __future__ import annotations

from fractions import Fraction

import flint

from .model import RING, ForwardModel

S, C, Q, W, U = RING.gens()


def reduce(F):
    """F with every c^k (k >= 2) replaced by c^(k mod 2) (1 - s^2)^(k // 2): the same function."""
    out = {}
    one_minus = {0: RING.from_dict({(0, 0, 0, 0, 0): 1})}
    for mono, coef in F.to_dict().items():
        i, j, k, a, b = (int(e) for e in mono)
        if j < 2:
            out[(i, j, k, a, b)] = out.get((i, j, k, a, b), 0) + coef
            continue
        half = j // 2
        if half not in one_minus:
            one_minus[half] = (1 - S * S) ** half
        for m2, c2 in one_minus[half].to_dict().items():
            key = (i + int(m2[0]), j % 2, k, a, b)
            out[key] = out.get(key, 0) + coef * c2
    return RING.from_dict({m: c for m, c in out.items() if c != 0})


class Lie:
    """L and d/dtheta for one `ForwardModel`."""

    def __init__(self, fm: ForwardModel):
        self.fm = fm
        self.dden_dtheta = reduce(C * fm.den.derivative(0) - S * fm.den.derivative(1))
        self.a_th = fm.a_th

    def d_theta(self, F):
        """D theta."""
        out = C * F.derivative(0) - S * F.derivative(1) - Q * Q * self.dden_dtheta * F.derivative(2)
        return reduce(out)

    def L(self, F):
        """L."""
        return reduce(W * self.d_theta(F) + self.a_th * F.derivative(3))

    def series(self, F, order: int) -> list:
        """[F, L F, ..., L^order F]."""
        out = [reduce(F)]
        for _ in range(order):
            out.append(self.L(out[-1]))
        return out


def increments(fm: ForwardModel, K: int):
    """The Taylor polynomials of order K in h of the one-period increments, and the order-(K+1)
    derivatives that bound their remainders.

    Returns
    -------
    inc : dict
        'x', 'v', 't', 'w' -> RING element: Phi_x - (x + h v), Phi_v - v, Phi_t - (theta + h w),
        Phi_w - w, truncated after h^K.
    top : dict
        The same keys -> (k, L-derivative G) such that the remainder is h^k / k! G at some time of the
        period (Lagrange form): k = K + 1.
    """
    h = Fraction(fm.inputs.dt)
    lie = Lie(fm)
    th = lie.series(fm.a_th, K)     # L^j a_th, j = 0..K
    av = lie.series(fm.a_v, K)
    fact = [1]
    for k in range(1, K + 2):
        fact.append(fact[-1] * k)

    def coef(k):
        """Coef."""
        x = h ** k / fact[k]
        return flint.fmpq(x.numerator, x.denominator)

    zero = RING.from_dict({})
    inc = {"w": zero, "v": zero, "t": zero, "x": zero}
    for k in range(1, K + 1):           # w, v: h^k/k! L^(k-1) a
        inc["w"] += coef(k) * th[k - 1]
        inc["v"] += coef(k) * av[k - 1]
    for k in range(2, K + 1):           # theta, x: h^k/k! L^(k-2) a
        inc["t"] += coef(k) * th[k - 2]
        inc["x"] += coef(k) * av[k - 2]
    top = {"w": (K + 1, th[K]), "v": (K + 1, av[K]), "t": (K + 1, th[K - 1]), "x": (K + 1, av[K - 1])}
    return inc, top
