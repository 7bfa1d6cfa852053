"""A first-order runtime for the interval flavour: each value carries an enclosure of its gradient.

The generated interval functions (`twip.codegen.emit_interval`) take a runtime; this one evaluates
the same instruction list on pairs (value, gradient), both intervals with outward rounding (the
flavour's own `Intervals` does every operation), by the chain rule (forward mode). Over a box B the
gradient's enclosure holds every gradient in B, so f(y) - f(x) lies in G (y - x) for x, y in B (the
mean-value form), wherever f is continuously differentiable on B. Where it need not be — a sign(),
a comparison or an if_else whose condition the box does not decide — the gradient is the whole
line (a discontinuity may lie in the box); continuous kinks (fabs, fmin, fmax) give the hull of
their sides' gradients, which the mean-value form allows for a continuous piecewise-smooth f.
"""

from __future__ import annotations

import numpy as np


class Seeded:
    """An input box with gradients: slot seeds[k] has gradient e_k and the others 0 (`seeds`), or
    every slot the gradient enclosure `grad` = (lo, hi) of shape (size, n, ...) (`grad`)."""

    def __init__(self, lo, hi, seeds=(), n: int | None = None, offset: int = 0, grad=None):
        self.lo, self.hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        self.seeds = list(seeds)
        self.n = len(self.seeds) if n is None else n
        self.offset = offset
        self.grad = grad


class Gradients:
    """The runtime: values (v, g), v = (lo, hi), g = (glo, ghi) of shape (n, ...) or None (zero)."""

    def __init__(self, intervals, n: int):
        self.iv = intervals
        self.n = n

    # -- ports --------------------------------------------------------------------------------------
    def port(self, value, size, name):
        """An input port's slots as runtime values."""
        if isinstance(value, Seeded) and value.grad is not None:
            slots = self.iv.port((value.lo, value.hi), size, name)
            return [(v, (value.grad[0][i], value.grad[1][i])) for i, v in enumerate(slots)]
        if isinstance(value, Seeded):
            slots = self.iv.port((value.lo, value.hi), size, name)
            out = []
            for i, v in enumerate(slots):
                if i in value.seeds:
                    shape = (self.n,) + np.shape(v[0])
                    g = np.zeros(shape)
                    g[value.offset + value.seeds.index(i)] = 1.0
                    out.append((v, (g, g.copy())))
                else:
                    out.append((v, None))
            return out
        return [(v, None) for v in self.iv.port(value, size, name)]

    def pack(self, values):
        """(value (lo, hi) of shape (size, ...), gradient (lo, hi) of shape (size, n, ...))."""
        v = self.iv.pack([a[0] for a in values])
        shape = v[0].shape[1:]
        glo, ghi = np.zeros((len(values), self.n) + shape), np.zeros((len(values), self.n) + shape)
        for i, (_, g) in enumerate(values):
            if g is not None:
                glo[i], ghi[i] = g
        return v, (glo, ghi)

    # -- helpers ---------------------------------------------------------------------------------
    def _scale(self, g, factor):
        """factor * g (factor an interval of the batch shape), None-safe."""
        if g is None:
            return None
        return self.iv.mul(g, (factor[0][None], factor[1][None]) if np.ndim(factor[0]) else factor)

    def _plus(self, g, h):
        if g is None:
            return h
        if h is None:
            return g
        return self.iv.add(g, h)

    @staticmethod
    def _hull(g, h):
        if g is None and h is None:
            return None
        if g is None:
            g = (np.zeros_like(h[0]), np.zeros_like(h[1]))
        if h is None:
            h = (np.zeros_like(g[0]), np.zeros_like(g[1]))
        return np.minimum(g[0], h[0]), np.maximum(g[1], h[1])

    def _invalid_where(self, g, undecided, shape_of):
        """The whole line where `undecided` (a discontinuity may lie in the box)."""
        if not np.any(undecided):
            return g
        if g is None:
            g = (np.zeros((self.n,) + np.shape(shape_of)), np.zeros((self.n,) + np.shape(shape_of)))
        return np.where(undecided, -np.inf, g[0]), np.where(undecided, np.inf, g[1])

    def _unary(self, a, value, derivative):
        return value, self._scale(a[1], derivative)

    # -- the operations ----------------------------------------------------------------------------
    def const(self, value):
        """The const operation on (value, gradient) pairs."""
        return self.iv.const(value), None

    def assign(self, a):
        """The assign operation on (value, gradient) pairs."""
        return a

    def add(self, a, b):
        """The add operation on (value, gradient) pairs."""
        return self.iv.add(a[0], b[0]), self._plus(a[1], b[1])

    def sub(self, a, b):
        """The sub operation on (value, gradient) pairs."""
        gb = None if b[1] is None else self.iv.neg(b[1])
        return self.iv.sub(a[0], b[0]), self._plus(a[1], gb)

    def neg(self, a):
        """The neg operation on (value, gradient) pairs."""
        return self.iv.neg(a[0]), None if a[1] is None else self.iv.neg(a[1])

    def twice(self, a):
        """The twice operation on (value, gradient) pairs."""
        return self.iv.twice(a[0]), None if a[1] is None else self.iv.twice(a[1])

    def mul(self, a, b):
        """The mul operation on (value, gradient) pairs."""
        return self.iv.mul(a[0], b[0]), self._plus(self._scale(a[1], b[0]), self._scale(b[1], a[0]))

    def div(self, a, b):
        """The div operation on (value, gradient) pairs."""
        v = self.iv.div(a[0], b[0])
        num = self._plus(a[1], None if b[1] is None else self.iv.neg(self._scale(b[1], v)))
        inv = self.iv.div(self.iv.const(1.0), b[0])
        return v, self._scale(num, inv)

    def inv(self, a):
        """The inv operation on (value, gradient) pairs."""
        return self.div(self.const(1.0), a)

    def sq(self, a):
        """The sq operation on (value, gradient) pairs."""
        return self.iv.sq(a[0]), self._scale(a[1], self.iv.twice(a[0]))

    def sqrt(self, a):
        """The sqrt operation on (value, gradient) pairs."""
        v = self.iv.sqrt(a[0])
        return v, self._scale(a[1], self.iv.div(self.iv.const(0.5), v))

    def sin(self, a):
        """The sin operation on (value, gradient) pairs."""
        return self._unary(a, self.iv.sin(a[0]), self.iv.cos(a[0]))

    def cos(self, a):
        """The cos operation on (value, gradient) pairs."""
        return self._unary(a, self.iv.cos(a[0]), self.iv.neg(self.iv.sin(a[0])))

    def tan(self, a):
        """The tan operation on (value, gradient) pairs."""
        v = self.iv.tan(a[0])
        return self._unary(a, v, self.iv.add(self.iv.const(1.0), self.iv.sq(v)))

    def tanh(self, a):
        """The tanh operation on (value, gradient) pairs."""
        v = self.iv.tanh(a[0])
        return self._unary(a, v, self.iv.sub(self.iv.const(1.0), self.iv.sq(v)))

    def exp(self, a):
        """The exp operation on (value, gradient) pairs."""
        v = self.iv.exp(a[0])
        return self._unary(a, v, v)

    def log(self, a):
        """The log operation on (value, gradient) pairs."""
        return self._unary(a, self.iv.log(a[0]), self.iv.div(self.iv.const(1.0), a[0]))

    def atan(self, a):
        """The atan operation on (value, gradient) pairs."""
        d = self.iv.div(self.iv.const(1.0), self.iv.add(self.iv.const(1.0), self.iv.sq(a[0])))
        return self._unary(a, self.iv.atan(a[0]), d)

    def sinh(self, a):
        """The sinh operation on (value, gradient) pairs."""
        return self._unary(a, self.iv.sinh(a[0]), self.iv.cosh(a[0]))

    def cosh(self, a):
        """The cosh operation on (value, gradient) pairs."""
        return self._unary(a, self.iv.cosh(a[0]), self.iv.sinh(a[0]))

    def asin(self, a):
        """The asin operation on (value, gradient) pairs."""
        d = self.iv.div(self.iv.const(1.0), self.iv.sqrt(self.iv.sub(self.iv.const(1.0), self.iv.sq(a[0]))))
        return self._unary(a, self.iv.asin(a[0]), d)

    def acos(self, a):
        """The acos operation on (value, gradient) pairs."""
        d = self.iv.div(self.iv.const(-1.0), self.iv.sqrt(self.iv.sub(self.iv.const(1.0), self.iv.sq(a[0]))))
        return self._unary(a, self.iv.acos(a[0]), d)

    def atan2(self, y, x):
        """The atan2 operation on (value, gradient) pairs."""
        r2 = self.iv.add(self.iv.sq(x[0]), self.iv.sq(y[0]))
        gy = self._scale(y[1], self.iv.div(x[0], r2))
        gx = self._scale(x[1], self.iv.neg(self.iv.div(y[0], r2)))
        v = self.iv.atan2(y[0], x[0])
        cut = (y[0][0] <= 0) & (y[0][1] >= 0) & (x[0][0] <= 0)     # a jump of 2 pi may lie in the box
        return v, self._invalid_where(self._plus(gy, gx), cut, v[0])

    def pow(self, a, b):
        """The pow operation on (value, gradient) pairs."""
        k = np.ravel(b[0][0])
        if b[1] is None and np.all(b[0][0] == b[0][1]) and k.size and np.all(k == k[0]) \
                and float(k[0]).is_integer():
            n = int(k[0])
            d = self.iv.mul(self.iv.const(float(n)), self.iv.pow(a[0], self.iv.const(float(n - 1))))
            return self.iv.pow(a[0], b[0]), self._scale(a[1], d)
        v = self.iv.pow(a[0], b[0])       # a^b = exp(b log a)
        ga = self._scale(a[1], self.iv.mul(b[0], self.iv.pow(a[0], self.iv.sub(b[0], self.iv.const(1.0)))))
        gb = self._scale(b[1], self.iv.mul(v, self.iv.log(a[0])))
        return v, self._plus(ga, gb)

    constpow = pow

    def fabs(self, a):
        """The fabs operation on (value, gradient) pairs."""
        lo, hi = a[0]
        v = self.iv.fabs(a[0])
        if a[1] is None:
            return v, None
        neg = self.iv.neg(a[1])
        g = (np.where(lo >= 0, a[1][0], np.where(hi <= 0, neg[0], np.minimum(a[1][0], neg[0]))),
             np.where(lo >= 0, a[1][1], np.where(hi <= 0, neg[1], np.maximum(a[1][1], neg[1]))))
        return v, g

    def _minmax(self, a, b, v, first):
        if a[1] is None and b[1] is None:
            return v, None
        ga, gb = self._hull(a[1], None) if a[1] is not None else None, b[1]
        both = self._hull(a[1], b[1])
        pick_a = first(a[0], b[0])
        pick_b = first(b[0], a[0])
        za = ga if ga is not None else (np.zeros_like(both[0]), np.zeros_like(both[1]))
        zb = gb if gb is not None else (np.zeros_like(both[0]), np.zeros_like(both[1]))
        return v, (np.where(pick_a, za[0], np.where(pick_b, zb[0], both[0])),
                   np.where(pick_a, za[1], np.where(pick_b, zb[1], both[1])))

    def fmin(self, a, b):
        """The fmin operation on (value, gradient) pairs."""
        return self._minmax(a, b, self.iv.fmin(a[0], b[0]), lambda p, q: p[1] <= q[0])

    def fmax(self, a, b):
        """The fmax operation on (value, gradient) pairs."""
        return self._minmax(a, b, self.iv.fmax(a[0], b[0]), lambda p, q: p[0] >= q[1])

    def sign(self, a):
        """The sign operation on (value, gradient) pairs."""
        v = self.iv.sign(a[0])
        undecided = (a[0][0] <= 0) & (a[0][1] >= 0)
        return v, self._invalid_where(None, undecided, v[0])

    def _comparison(self, v):
        undecided = v[0] != v[1]
        return v, self._invalid_where(None, undecided, v[0])

    def lt(self, a, b):
        """The lt operation on (value, gradient) pairs."""
        return self._comparison(self.iv.lt(a[0], b[0]))

    def le(self, a, b):
        """The le operation on (value, gradient) pairs."""
        return self._comparison(self.iv.le(a[0], b[0]))

    def not_(self, a):
        """The not_ operation on (value, gradient) pairs."""
        return self._comparison(self.iv.not_(a[0]))

    def if_else_zero(self, c, b):
        """The if_else_zero operation on (value, gradient) pairs."""
        v = self.iv.if_else_zero(c[0], b[0])
        true = (c[0][0] > 0) | (c[0][1] < 0)
        false = (c[0][0] == 0) & (c[0][1] == 0)
        g = b[1]
        if g is not None:
            g = (np.where(false, 0.0, g[0]), np.where(false, 0.0, g[1]))
        return v, self._invalid_where(g, ~true & ~false, v[0])
