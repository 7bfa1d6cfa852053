"""Exact simplification of rational functions in symbols and the sine and cosine of symbols.

The derivation's expressions are rational functions, with rational coefficients, of the parameters,
the velocities and sin(a), cos(a) of the angles a. With sin(a), cos(a) replaced by two symbols s_a,
c_a, each is one fraction of polynomials, and two such fractions are equal wherever
s_a**2 + c_a**2 = 1 exactly when the numerator of their difference, reduced modulo the polynomials
s_a**2 + c_a**2 - 1, is the zero polynomial. In the lexicographic order with each c_a before its
s_a, the leading terms c_a**2 of those polynomials are coprime, so they are a Groebner basis: the
remainder on division by them is unique, of degree at most 1 in each c_a (every cos(a)**2 becomes
1 - sin(a)**2), and it vanishes on the circles, for all values of the other symbols, only when it is
the zero polynomial.

`TrigField` holds the fraction field for a set of expressions; `reduce_trig` (one expression) and
`reduce_trig_matrix` (all entries of a matrix in one field) return each expression as one fraction,
its numerator and denominator reduced that way and their common factors cancelled, the numerator
and the denominator factored. That replaces `sympy.trigsimp` and `sympy.simplify` where the
derivation only needs these identities, and is exact: no step but the reduction modulo
sin**2 + cos**2 - 1 and polynomial arithmetic. `vanishes` decides whether an expression is
identically zero, the same way. The field also differentiates (`TrigField.derivative`: d/da of
an angle through its sine and cosine, c_a d/ds_a - s_a d/dc_a), inverts (`inverse_trig`) and
multiplies matrices (`TrigField.domain_matrix`), which is much cheaper than SymPy's expression
trees: each step converts its inputs once and its results once. The order of every generator is
`sympy.default_sort_key`, so the result does not depend on hashing.
"""

from __future__ import annotations

from collections.abc import Iterable

import sympy as sp


def _trig_of_symbols(expr: sp.Expr) -> sp.Expr:
    """`expr` with sin and cos only of symbols: `expand_trig` where an argument is not one."""
    if any(not f.args[0].is_Symbol for f in expr.atoms(sp.sin, sp.cos)):
        expr = sp.expand_trig(expr)
    return expr


class TrigField:
    """The rational functions with rational coefficients of the symbols of `exprs` and
    s_a = sin(a), c_a = cos(a) of the angles a of `exprs`.

    Raises
    ------
    ValueError
        If an expression has a Float, sin or cos of anything but a symbol (after `expand_trig`),
        or any other function.
    """

    def __init__(self, exprs: Iterable[sp.Expr]):
        exprs = [_trig_of_symbols(sp.sympify(e)) for e in exprs]
        floats = set().union(*(e.atoms(sp.Float) for e in exprs))
        if floats:
            raise ValueError(f"inexact coefficients {sorted(map(str, floats))}: exact reduction needs rationals")
        trig = set().union(*(e.atoms(sp.sin, sp.cos) for e in exprs))
        angles = sorted({f.args[0] for f in trig}, key=sp.default_sort_key)
        if any(not a.is_Symbol for a in angles):
            raise ValueError(f"sin or cos of {[a for a in angles if not a.is_Symbol]}: only of a symbol is supported")
        functions = set().union(*(e.atoms(sp.Function) for e in exprs)) - trig
        if functions:
            raise ValueError(f"functions {sorted(map(str, functions))}: only sin and cos are supported")
        pairs = [(sp.Dummy(f"s_{a}"), sp.Dummy(f"c_{a}")) for a in angles]
        self._to_symbols = {f(a): x for a, (s, c) in zip(angles, pairs) for f, x in ((sp.sin, s), (sp.cos, c))}
        self._to_trig = {x: f for f, x in self._to_symbols.items()}
        exprs = [e.xreplace(self._to_symbols) for e in exprs]
        others = sorted(set().union(*(e.free_symbols for e in exprs)) - set(self._to_trig), key=sp.default_sort_key)
        gens = [x for s, c in pairs for x in (c, s)] + others or [sp.Dummy("constant")]
        self.domain = sp.QQ.frac_field(*gens)
        self.ring = self.domain.field.ring
        self._circles = [self.ring(c**2 + s**2 - 1) for s, c in pairs]
        self._gens = dict(zip(gens, self.ring.gens))
        g = self._gens
        self._derivatives = {x: [(g[x], self.ring.one)] for x in others}
        for a, (s, c) in zip(angles, pairs):   # d/da = cos(a) d/ds_a - sin(a) d/dc_a
            self._derivatives[a] = [(g[s], g[c]), (g[c], -g[s])]
        self._factored = {}
        self.elements = [self._element(e) for e in exprs]

    def element(self, expr: sp.Expr):
        """`expr` (of the field's symbols and sines and cosines) as an element of the field."""
        return self._element(sp.sympify(expr).xreplace(self._to_symbols))

    def _element(self, expr: sp.Expr):
        numerator, denominator = self._fraction(expr, {})
        return self.domain.field.new(numerator, denominator)

    def _fraction(self, expr: sp.Expr, done: dict) -> tuple:
        """(numerator, denominator) of `expr` (in the field's generators) as polynomials, not
        necessarily coprime: one cancellation at the end instead of one per operation."""
        if expr in done:
            return done[expr]
        ring = self.ring
        if expr.is_Rational:
            result = ring(self.ring.domain.from_sympy(expr)), ring.one
        elif expr in self._gens:
            result = self._gens[expr], ring.one
        elif expr.is_Add or expr.is_Mul:
            parts = [self._fraction(a, done) for a in expr.args]
            numerator, denominator = parts[0]
            for n, d in parts[1:]:
                if expr.is_Mul:
                    numerator, denominator = numerator * n, denominator * d
                elif d == denominator:
                    numerator = numerator + n
                else:
                    numerator, denominator = numerator * d + n * denominator, denominator * d
            result = numerator, denominator
        elif expr.is_Pow and expr.exp.is_Integer:
            n, d = self._fraction(expr.base, done)
            power = int(expr.exp)
            result = (n**power, d**power) if power >= 0 else (d**-power, n**-power)
        else:
            raise ValueError(f"{expr}: not a rational function of the field's generators")
        done[expr] = result
        return result

    def reduce(self, element) -> tuple:
        """(numerator, denominator) of `element`, both reduced modulo the circles and without
        common factors: the numerator is zero exactly when the element is zero wherever
        s_a**2 + c_a**2 = 1.

        Raises
        ------
        ZeroDivisionError
            If the denominator vanishes on the circles.
        """
        numerator, denominator = (p.rem(self._circles) if self._circles else p
                                  for p in (element.numer, element.denom))
        if denominator.is_zero:
            raise ZeroDivisionError("a denominator vanishes identically where sin**2 + cos**2 = 1")
        _, numerator, denominator = numerator.cofactors(denominator)
        if denominator.LC < 0:
            numerator, denominator = -numerator, -denominator
        return numerator, denominator

    def vanishes(self, element) -> bool:
        """Whether `element` is zero wherever s_a**2 + c_a**2 = 1."""
        return (element.numer.rem(self._circles) if self._circles else element.numer).is_zero

    def to_expr(self, numerator, denominator=None, factor: bool = True) -> sp.Expr:
        """numerator / denominator as a SymPy expression in sin and cos; each factored unless not
        `factor` (then expanded)."""
        if denominator is None:
            denominator = self.ring.one
        if factor:
            (n, *above), (d, *below) = self._factors(numerator), self._factors(denominator)
            expr = sp.Mul(n / d, *above, *(sp.Pow(b, -1) for b in below))
        else:
            expr = numerator.as_expr() / denominator.as_expr()
        return expr.xreplace(self._to_trig)

    def _factors(self, poly) -> list[sp.Expr]:
        """`_factors` of `poly`, each polynomial factored once (entries share denominators)."""
        if poly not in self._factored:
            self._factored[poly] = _factors(poly)
        return self._factored[poly]

    def simplified(self, element, factor: bool = True) -> sp.Expr:
        """`element` reduced and as a SymPy expression (see `reduce`, `to_expr`)."""
        return self.to_expr(*self.reduce(element), factor=factor)

    def _polynomial_derivative(self, poly, symbol: sp.Symbol):
        """d `poly` / d `symbol` of a polynomial of the field's ring (see `derivative`)."""
        return sum((poly.diff(x) * factor for x, factor in self._derivatives.get(symbol, ())), self.ring.zero)

    def derivative(self, element, symbol: sp.Symbol):
        """d `element` / d `symbol`, for a symbol of the field or an angle of its sines and
        cosines (the chain rule through s_a and c_a); zero for any other symbol."""
        numerator, denominator = element.numer, element.denom
        d = self._polynomial_derivative
        if denominator.is_ground:
            return self.domain.field.new(d(numerator, symbol), denominator)
        return self.domain.field.new(d(numerator, symbol) * denominator - numerator * d(denominator, symbol),
                                     denominator**2)

    def time_derivative(self, element, rates: dict):
        """d/dt `element` by the chain rule: `rates` maps each coordinate (a symbol or an angle)
        to its rate, an element of the field."""
        if element.denom.is_ground and all(rate.denom.is_ground for rate in rates.values()):
            # a polynomial: summed in the ring, one division at the end
            numerator = sum((self._polynomial_derivative(element.numer, q) * rate.numer.quo_ground(rate.denom.LC)
                             for q, rate in rates.items()), self.ring.zero)
            return self.domain.field.new(numerator, element.denom)
        return sum((self.derivative(element, q) * rate for q, rate in rates.items()), self.domain.zero)

    def domain_matrix(self, matrix: sp.MatrixBase):
        """`matrix` (of the field's symbols) as a `DomainMatrix` over the field."""
        from sympy.polys.matrices import DomainMatrix

        rows = [[self.element(matrix[i, j]) for j in range(matrix.cols)] for i in range(matrix.rows)]
        return DomainMatrix(rows, matrix.shape, self.domain)

    def inverse(self, matrix):
        """The inverse of a square `DomainMatrix` over the field.

        Raises
        ------
        ZeroDivisionError
            If its determinant vanishes where s_a**2 + c_a**2 = 1.
        """
        if self.vanishes(matrix.det()):
            raise ZeroDivisionError("the matrix is singular where sin**2 + cos**2 = 1")
        return matrix.inv()

    def simplified_matrix(self, matrix, factor: bool = True) -> sp.Matrix:
        """`simplified` of every entry of a `DomainMatrix` over the field, as a SymPy matrix."""
        rows, cols = matrix.shape
        entries = matrix.to_list()
        return sp.Matrix(rows, cols, [self.simplified(e, factor=factor) for row in entries for e in row])


def _mostly_negative(poly) -> bool:
    """Whether more than half of the coefficients of `poly` are negative, or half and its
    leading one."""
    negative = sum(1 for c in poly.coeffs() if c < 0)
    return 2 * negative > len(poly) or (2 * negative == len(poly) and poly.LC < 0)


def _factor_list(poly) -> tuple:
    """``poly.factor_list()`` (rational c and the irreducible factors, each with coprime integer
    coefficients and a positive leading one, with their multiplicities), found faster where a
    factor is of degree 1 in some generator x: such a polynomial a x + b, primitive, is
    irreducible, so it is gcd(a, b) times an irreducible factor, and only gcd(a, b), of fewer
    generators, is factored on. Monomial factors are taken out first; the rest goes to
    `factor_list`."""
    ring = poly.ring
    coefficient, poly = _primitive(poly)
    powers = [min(m[i] for m in poly.itermonoms()) for i in range(ring.ngens)]
    factors = {}
    if any(powers):
        poly = poly.quo_term((tuple(powers), ring.domain.one))
        factors = {gen: power for gen, power in zip(ring.gens, powers) if power}
    while not poly.is_ground:
        linear = next((gen for gen in ring.gens if poly.degree(gen) == 1), None)
        if linear is None:
            rest, more = poly.factor_list()
            coefficient *= rest
            for factor, power in more:
                factors[factor] = factors.get(factor, 0) + power
            poly = ring.one
        else:
            content = _primitive(poly.coeff_wrt(linear, 1).gcd(poly.coeff_wrt(linear, 0)))[1]
            scale, factor = _primitive(poly.exquo(content))
            coefficient *= scale
            factors[factor] = factors.get(factor, 0) + 1
            poly = content
    return coefficient * poly.LC, list(factors.items())


def _primitive(poly) -> tuple:
    """(c, p) with `poly` = c p, p of coprime integer coefficients and a positive leading one."""
    coefficient, poly = poly.primitive()
    return (-coefficient, -poly) if poly.LC < 0 else (coefficient, poly)


def _factors(poly) -> list[sp.Expr]:
    """[c, f_1**k_1, ...] with `poly` = c f_1**k_1 ...: c rational, the f_i irreducible over the
    rationals and each signed so that most of its terms are positive."""
    if poly.is_ground:
        return [poly.ring.domain.to_sympy(poly.LC) if poly else sp.S.Zero]
    coefficient, factors = _factor_list(poly)
    result = [poly.ring.domain.to_sympy(coefficient)]
    for base, power in factors:
        if _mostly_negative(base):
            base, result[0] = -base, result[0] * (-1) ** power
        result.append(base.as_expr() ** power)
    return result


def reduce_trig(expr: sp.Expr, factor: bool = True) -> sp.Expr:
    """`expr` as one fraction reduced modulo sin**2 + cos**2 - 1 (see the module docstring)."""
    field = TrigField([expr])
    return field.simplified(field.elements[0], factor=factor)


def reduce_trig_matrix(matrix: sp.MatrixBase, factor: bool = True) -> sp.Matrix:
    """`reduce_trig` of every entry of `matrix`, in one field."""
    field = TrigField(list(matrix))
    entries = [field.simplified(e, factor=factor) for e in field.elements]
    return sp.Matrix(matrix.rows, matrix.cols, entries)


def vanishes(expr) -> bool:
    """Whether `expr` (an expression or a matrix) is identically zero wherever sin**2 + cos**2 = 1."""
    exprs = list(expr) if isinstance(expr, sp.MatrixBase) else [expr]
    field = TrigField(exprs)
    return all(field.vanishes(e) for e in field.elements)


def time_derivative_trig(matrix: sp.MatrixBase, rates: dict, factor: bool = False) -> sp.Matrix:
    """d/dt of every entry of `matrix` by the chain rule, `rates` mapping each coordinate to its
    rate, each entry reduced as by `reduce_trig` (expanded unless `factor`)."""
    field = TrigField([*matrix, *rates.values()])
    in_field = {q: field.element(rate) for q, rate in rates.items()}
    entries = [field.simplified(field.time_derivative(e, in_field), factor=factor)
               for e in field.elements[:len(matrix)]]
    return sp.Matrix(matrix.rows, matrix.cols, entries)


def inverse_trig(matrix: sp.MatrixBase, factor: bool = True) -> sp.Matrix:
    """The inverse of the square `matrix`, by Gauss-Jordan elimination in its `TrigField`, each
    entry reduced as by `reduce_trig`.

    Raises
    ------
    ZeroDivisionError
        If `matrix` is singular (its determinant vanishes where sin**2 + cos**2 = 1).
    """
    field = TrigField(list(matrix))
    return field.simplified_matrix(field.inverse(field.domain_matrix(matrix)), factor=factor)
