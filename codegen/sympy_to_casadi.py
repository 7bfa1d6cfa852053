"""SymPy expressions -> CasADi SX, sharing every repeated subexpression.

Each SymPy node is converted once (memoised), so a subexpression used in several outputs becomes one
node of one CasADi graph; CasADi's own common-subexpression elimination then runs over that graph.
"""

from __future__ import annotations

import casadi as ca
import sympy as sp

from ..derivation.angles import half_cos, half_sin
from ..derivation.saturation import saturate, saturated


class CodegenError(ValueError):
    """An expression cannot be generated (unmapped symbol, unsupported function)."""


_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.tanh: ca.tanh, sp.exp: ca.exp,
    sp.log: ca.log, sp.asin: ca.asin, sp.acos: ca.acos, sp.atan: ca.atan, sp.Abs: ca.fabs,
    sp.sign: ca.sign, sp.sinh: ca.sinh, sp.cosh: ca.cosh,
}


class SympyToCasadi:
    """Convert SymPy expressions over a fixed symbol -> SX mapping.

    Parameters
    ----------
    mapping : dict of sympy.Symbol to casadi.SX
        Every free symbol of every converted expression must be a key; anything else is refused
        with its name.
    """

    def __init__(self, mapping: dict[sp.Symbol, ca.SX]):
        self._memo: dict[sp.Basic, ca.SX] = dict(mapping)
        self._symbols = set(mapping)

    def define(self, symbol: sp.Symbol, expr: sp.Expr, context: str) -> None:
        """Map `symbol` to the conversion of `expr` (an intermediate value, e.g. one iteration of an
        unrolled loop), so that later expressions may use it."""
        unmapped = expr.free_symbols - self._symbols
        if unmapped:
            names = ", ".join(sorted(str(s) for s in unmapped))
            raise CodegenError(f"{context}: step {symbol}: {names} is missing from the argument sequences")
        self._memo[symbol] = self._convert(expr)
        self._symbols.add(symbol)

    def matrix(self, expr: sp.MatrixBase, context: str) -> ca.SX:
        """Row-major flattening of `expr` into a dense SX column."""
        unmapped = expr.free_symbols - self._symbols
        if unmapped:
            names = ", ".join(sorted(str(s) for s in unmapped))
            raise CodegenError(f"{context}: {names} is missing from the argument sequences")
        entries = [self._convert(e) for e in expr]  # SymPy iterates row-major
        return ca.densify(ca.vertcat(*entries))

    def _convert(self, expr: sp.Basic) -> ca.SX:
        if expr in self._memo:
            return self._memo[expr]
        result = self._convert_new(expr)
        self._memo[expr] = result
        return result

    def _convert_new(self, expr: sp.Basic) -> ca.SX:
        if expr.is_Number:
            if not expr.is_finite or not expr.is_real:
                raise CodegenError(f"non-finite or complex constant {expr}")
            return ca.SX(float(expr))
        if isinstance(expr, sp.NumberSymbol):   # pi, E
            return ca.SX(float(expr))
        if isinstance(expr, sp.Add):
            return _fold(lambda a, b: a + b, [self._convert(a) for a in expr.args])
        if isinstance(expr, sp.Mul):
            return _fold(lambda a, b: a * b, [self._convert(a) for a in expr.args])
        if isinstance(expr, sp.Pow):
            base, exponent = self._convert(expr.base), expr.exp
            if exponent == sp.Rational(1, 2):
                return ca.sqrt(base)
            if exponent == -1:
                return 1 / base
            if exponent == 2:
                return base**2  # CasADi records this as OP_SQ
            if exponent.is_Integer and exponent < 0:
                return 1 / ca.constpow(base, float(-exponent))
            if exponent.is_Number:
                return ca.constpow(base, float(exponent))
            return ca.power(base, self._convert(exponent))
        if isinstance(expr, saturate):   # exactly +-limit beyond it; NaN stays NaN (fmin/fmax would drop it)
            value, limit = (self._convert(a) for a in expr.args)
            return ca.if_else(value > limit, limit, ca.if_else(value < -limit, -limit, value))
        if isinstance(expr, (half_cos, half_sin)):   # derivation.angles: h = sqrt((1 + |c|) / 2) >= 0.707
            s, c = (self._convert(a) for a in expr.args)
            h = ca.sqrt((1 + ca.fabs(c)) / 2)
            if isinstance(expr, half_cos):
                return ca.if_else(c >= 0, h, ca.fabs(s) / (2 * h))
            return ca.if_else(c >= 0, s / (2 * h), ca.if_else(s < 0, -h, h))
        if isinstance(expr, saturated):
            value, limit = (self._convert(a) for a in expr.args)
            return ca.fabs(value) > limit
        if isinstance(expr, sp.atan2):
            return ca.atan2(self._convert(expr.args[0]), self._convert(expr.args[1]))
        for sympy_function, casadi_function in _UNARY.items():
            if isinstance(expr, sympy_function):
                return casadi_function(self._convert(expr.args[0]))
        raise CodegenError(f"no CasADi equivalent for {type(expr).__name__}: {expr}")


def _fold(operation, terms):
    result = terms[0]
    for term in terms[1:]:
        result = operation(result, term)
    return result
