"""The heading error of (33) without trigonometric calls of its own.

The outer laws use delta_e = wrap(delta_r - delta), wrapped to (-pi, pi], through cos(delta_e),
sin(delta_e), cos(delta_e / 2) and sin(delta_e / 2). Evaluated as written, that is an atan2 and four
more sin/cos calls per step on the MCU (each with its own argument reduction), on top of the sin
and cos of delta and delta_r that the pose error and the reference's rates need anyway. The laws
are therefore built with `wrap_angle`, a function SymPy leaves alone (its derivative is 1, which
the chain rule of the analytic rates uses), and `resolve_angles` then rewrites, exactly:

- cos(delta_e) = cos(u), sin(delta_e) = sin(u) for u = delta_r - delta, expanded into the sin and
  cos of delta_r and delta (the wrap changes u by multiples of 2 pi);
- cos(delta_e / 2) and sin(delta_e / 2) by the half-angle formulas of `half_cos`, `half_sin`, one
  square root of 1 + |cos| that is never small, so both are well conditioned (no 1 - cos
  cancellation, no division by a small number) over the whole circle;
- delta_e itself (a diagnostic) = atan2(sin u, cos u), from the same products.
"""

from __future__ import annotations

import numpy as np
import sympy as sp


class wrap_angle(sp.Function):
    """wrap_angle(u): u wrapped to (-pi, pi], i.e. atan2(sin u, cos u)."""

    nargs = 1
    _imp_ = staticmethod(lambda u: np.arctan2(np.sin(u), np.cos(u)))

    def fdiff(self, argindex=1):
        return sp.S.One   # d/du wrap(u) = 1 wherever it is differentiable


def _half_cos(s, c):
    h = np.sqrt((1 + np.abs(c)) / 2)
    return np.where(c >= 0, h, np.abs(s) / (2 * h))


def _half_sin(s, c):
    h = np.sqrt((1 + np.abs(c)) / 2)
    return np.where(c >= 0, s / (2 * h), np.where(s < 0, -h, h))


class half_cos(sp.Function):
    """cos(w / 2) for w in (-pi, pi] given s = sin w, c = cos w. With h = sqrt((1 + |c|) / 2), never
    below 1/sqrt(2): h where c >= 0, else |s| / (2 h) (sin(w / 2) = +-h there)."""

    nargs = 2
    _imp_ = staticmethod(_half_cos)

    def _ccode(self, printer):   # SymPy's own C printer (the naive baseline of bench/firmware.py)
        s, c = self.args
        h = sp.sqrt((1 + sp.Abs(c)) / 2)
        return f"(({printer._print(c)}) >= 0 ? {printer._print(h)} : {printer._print(sp.Abs(s) / (2 * h))})"


class half_sin(sp.Function):
    """sin(w / 2) for w in (-pi, pi] given s = sin w, c = cos w: s / (2 h) where c >= 0, else
    sign(s) h, the sign +1 at s = 0 (w = pi); h as in `half_cos`."""

    nargs = 2
    _imp_ = staticmethod(_half_sin)

    def _ccode(self, printer):
        s, c = self.args
        h = sp.sqrt((1 + sp.Abs(c)) / 2)
        shown = printer._print(h)
        return (f"(({printer._print(c)}) >= 0 ? {printer._print(s / (2 * h))} : "
                f"(({printer._print(s)}) < 0 ? -{shown} : {shown}))")


def _atoms(expr, *types) -> set:
    """The subexpressions of `expr` (an expression or a matrix) of `types`, as `atoms` gives them
    but visiting each distinct subexpression once: the laws share their terms, and their trees
    are far larger than the graphs."""
    stack = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
    seen, found = set(), set()
    while stack:
        node = stack.pop()
        if node in seen:
            continue
        seen.add(node)
        if isinstance(node, types):
            found.add(node)
        stack.extend(node.args)
    return found


def resolve_angles(expr):
    """`expr` (an expression or a matrix) with every trigonometric function of a `wrap_angle`
    and every `wrap_angle` itself rewritten as the module docstring says."""
    if not _atoms(expr, wrap_angle):
        return expr
    mapping = {}
    for function in _atoms(expr, sp.sin, sp.cos):
        wrapped = function.args[0].atoms(wrap_angle)
        if not wrapped:
            continue
        (angle,) = wrapped
        half = sp.simplify(function.args[0] / angle)
        if half not in (1, sp.Rational(1, 2)):
            raise ValueError(f"{function}: only w and w / 2 of a wrapped angle w are rewritten")
        s, c = (sp.expand_trig(f(angle.args[0])) for f in (sp.sin, sp.cos))
        if half == 1:
            mapping[function] = s if isinstance(function, sp.sin) else c
        else:
            mapping[function] = half_sin(s, c) if isinstance(function, sp.sin) else half_cos(s, c)
    resolved = expr.xreplace(mapping)
    for angle in _atoms(resolved, wrap_angle):
        mapping[angle] = sp.atan2(*(sp.expand_trig(f(angle.args[0])) for f in (sp.sin, sp.cos)))
    return resolved.xreplace({a: m for a, m in mapping.items() if isinstance(a, wrap_angle)})
