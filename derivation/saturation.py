"""Saturation of an actuator command, as SymPy functions that never evaluate.

SymPy's own Min and Max compare their arguments when they are built (and again whenever an
expression holding them is rebuilt, e.g. by ``subs`` or unpickling); on the laws' expressions, of
thousands of nodes, that takes minutes. These two functions are opaque to SymPy and become
``if_else(u > limit, limit, if_else(u < -limit, -limit, u))`` and ``|u| > limit`` in CasADi
(codegen.sympy_to_casadi) and ``numpy.clip`` and ``|u| > limit`` in `sympy.lambdify`. A NaN
command stays NaN (``fmin``/``fmax`` would turn it into a limit), so that the runtime's guard sees it.
"""

from __future__ import annotations

import numpy as np
import sympy as sp


class saturate(sp.Function):
    """saturate(u, limit) = min(max(u, -limit), limit), for limit >= 0 (inf: no limit)."""

    nargs = 2
    _imp_ = staticmethod(lambda u, limit: np.clip(u, -limit, limit))

    def _eval_is_real(self):   # real for a real u: |saturate(...)| and sign() of it stay real expressions
        return self.args[0].is_real

    def _ccode(self, printer):   # SymPy's own C printer (the naive baseline of bench/firmware.py)
        u, limit = (printer._print(a) for a in self.args)
        return f"(({u}) > ({limit}) ? ({limit}) : (({u}) < -({limit}) ? -({limit}) : ({u})))"


class saturated(sp.Function):
    """saturated(u, limit) = 1 when |u| > limit, else 0."""

    nargs = 2
    _imp_ = staticmethod(lambda u, limit: (np.abs(u) > limit) * 1.0)

    def _eval_is_real(self):
        return True

    def _ccode(self, printer):
        u, limit = (printer._print(a) for a in self.args)
        return f"(({u}) > ({limit}) || ({u}) < -({limit}))"
