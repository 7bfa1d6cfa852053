"""The derivation's exact simplification (derivation/trig.py) and its unevaluated rebuilding
(derivation/unevaluated.py), on small cases whose answers are known."""

from __future__ import annotations

import pickle
import random

import pytest
import sympy as sp
from sympy.polys.rings import ring

from twip.derivation import trig
from twip.derivation.trig import TrigField, inverse_trig, reduce_trig, reduce_trig_matrix, vanishes
from twip.derivation.unevaluated import dumps, substitute

a, b, x, y = sp.symbols("a b x y", real=True)


def _random_polynomial(gens, rng, degree=2):
    terms = rng.randint(1, 3)
    return sum(sp.Rational(rng.randint(-4, 4), rng.randint(1, 3))
               * sp.Mul(*(g ** rng.randint(0, degree) for g in gens)) for _ in range(terms))


def test_factor_list_is_sympys():
    """The linear-factor shortcut gives factor_list's coefficient and factors, multiplicities too."""
    R, *gens = ring("x, y, z, w", sp.QQ)
    rng = random.Random(3)
    for _ in range(100):
        poly = R.one
        for _ in range(rng.randint(1, 3)):
            poly *= R(_random_polynomial([g.as_expr() for g in gens], rng, degree=1)) ** rng.randint(1, 2)
        if poly.is_ground:
            continue
        expected, found = poly.factor_list(), trig._factor_list(poly)
        assert found[0] == expected[0] and sorted(map(str, found[1])) == sorted(map(str, expected[1])), poly


def test_reduction_uses_the_circle_and_nothing_else():
    assert reduce_trig(sp.sin(a) ** 2 + sp.cos(a) ** 2) == 1
    assert reduce_trig(sp.cos(a) ** 2, factor=False) == 1 - sp.sin(a) ** 2
    assert reduce_trig(sp.sin(2 * a)) == 2 * sp.sin(a) * sp.cos(a)
    assert reduce_trig((x**2 - y**2) / (x - y)) == x + y
    assert vanishes(sp.Matrix([sp.sin(2 * a) - 2 * sp.sin(a) * sp.cos(a), sp.cos(a + b) - sp.cos(a) * sp.cos(b)
                               + sp.sin(a) * sp.sin(b)]))
    assert not vanishes(sp.sin(a) ** 2 - 1)
    with pytest.raises(ZeroDivisionError):
        reduce_trig(x / (sp.sin(a) ** 2 + sp.cos(a) ** 2 - 1))
    with pytest.raises(ValueError, match="inexact"):
        reduce_trig(0.5 * x)


def test_reduced_expressions_keep_their_values():
    rng = random.Random(5)
    s, c = sp.sin(a), sp.cos(a)
    for _ in range(20):
        expr = _random_polynomial([s, c, x], rng) / (2 + _random_polynomial([s, x], rng) ** 2)
        reduced = reduce_trig(expr)
        for point in ({a: 0.3, x: -1.7}, {a: 2.9, x: 0.4}):
            assert float(reduced.subs(point)) == pytest.approx(float(expr.subs(point)), rel=1e-12, abs=1e-12)


def test_inverse_of_a_rotation_is_its_transpose():
    R = sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, x]])
    assert inverse_trig(R) == reduce_trig_matrix(sp.Matrix([[sp.cos(a), sp.sin(a), 0],
                                                            [-sp.sin(a), sp.cos(a), 0], [0, 0, 1 / x]]))


def test_derivatives_are_sympys():
    expr = x * sp.sin(a) ** 2 * sp.cos(b) + sp.cos(a) * x**2 / (1 + sp.sin(b) ** 2)
    field = TrigField([expr, y])
    element, rate = field.elements
    for symbol in (a, b, x, y):
        assert vanishes(field.simplified(field.derivative(element, symbol)) - sp.diff(expr, symbol))
    along = field.time_derivative(element, {a: rate, x: field.element(sp.Integer(3))})
    assert vanishes(field.simplified(along) - (sp.diff(expr, a) * y + 3 * sp.diff(expr, x)))


def test_substitute_rebuilds_functions_as_they_stand():
    stand_in = sp.Dummy("s", real=True)
    built = substitute(sp.Abs(stand_in) + x, {stand_in: y - x})
    assert built == sp.Abs(y - x, evaluate=False) + x
    assert built.subs({x: 2, y: -1}) == 5


def test_unevaluated_pickles_load_as_stored():
    expr = sp.Abs(-(x - y), evaluate=False) * sp.sign(x) + sp.sqrt(sp.Abs(y, evaluate=False))
    assert sp.Abs(-(x - y)) != sp.Abs(-(x - y), evaluate=False)   # SymPy would rebuild it otherwise
    loaded = pickle.loads(dumps({"e": sp.Matrix([expr, 2 * x])}))["e"]
    assert loaded == sp.Matrix([expr, 2 * x]) and sp.srepr(loaded[0]) == sp.srepr(expr)


def test_every_module_of_the_derivation_is_in_a_stage_hash():
    """A module the derivation runs but no stage hashes would leave a stale cache current after an
    edit: every module of derivation/ but the package face and the cache itself is a source."""
    from twip.derivation import cache

    modules = {path.name for path in cache._PACKAGE_DIR.glob("*.py")} - {"__init__.py", "cache.py"}
    assert modules == {path.name for path in cache.source_files()}
