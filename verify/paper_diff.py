"""Term by term: where the paper's printed model agrees with the derivation, and where not.

Each printed term (alpha, P, Q, beta; the entries of M_bar, V_bar z, G_bar, B_bar of eq. (3); H of
eq. (2); f1..f3 and g1..g3 of eqs. (4)-(6)) is compared with the derived one: the symbolic
difference printed - derived, and its size at a typical state with Table 1 values. For the rows of
eq. (3), which any nonzero factor may scale without changing the dynamics, the report also says
whether a printed row is the derived row times one factor. Finally it derives f and g from the
paper's own printed eq. (3) and compares them with its printed eqs. (4)-(6).

Every verdict is exact, and cheap, without `sympy.simplify`: every term is a rational function of
the parameters, the velocities and sin, cos of the angles. With sin(a), cos(a) replaced by two
symbols s, c, a difference is one fraction of polynomials with rational coefficients, and it is zero
exactly when its numerator, reduced modulo s**2 + c**2 - 1, is the zero polynomial (the remainder has
degree at most 1 in c, and such a polynomial vanishes on the whole circle, for all values of the
other symbols, only when it is zero); a denominator that vanishes on the circle is an error. A
differing term is shown in that same form, its numerator and denominator factored.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import sympy as sp
from sympy.polys.matrices import DomainMatrix

from ..atomic import write_text
from ..derivation import load_dynamics
from ..derivation.estimators import eq42_findings
from ..derivation.model import Model
from ..derivation.state_space import TORQUE_SPLIT
from ..derivation.symbols import PARAMETERS, delta, omega, theta, theta_dot, v
from ..params import PhysicalParams

#: The typical state at which differences are sized: upright-ish, moving and turning.
TYPICAL_STATE = {theta: 0.1, theta_dot: 0.5, omega: 0.5, v: 0.5, delta: 0.0}

_Z = sp.Matrix([omega, v, theta_dot])


@dataclass(frozen=True)
class TermComparison:
    """One printed term against the derived one."""

    term: str
    equation: str
    printed: sp.Expr
    derived: sp.Expr
    difference: sp.Expr     # printed - derived: exactly 0 where they agree, else in readable form
    printed_value: float
    derived_value: float

    @property
    def agrees(self) -> bool:
        return self.difference == 0

    @property
    def relative_size(self) -> float:
        """|printed - derived| / |derived| at the typical state (inf where derived is zero)."""
        gap = abs(self.printed_value - self.derived_value)
        if gap == 0:
            return 0.0
        return gap / abs(self.derived_value) if self.derived_value else float("inf")


@dataclass(frozen=True)
class _Field:
    """Rational functions with rational coefficients of symbols and s_a = sin(a), c_a = cos(a)."""

    domain: sp.polys.domains.FractionField
    circles: tuple      # s_a**2 + c_a**2 - 1, as polynomials of the domain's ring
    trig: dict          # s_a -> sin(a), c_a -> cos(a)

    def reduce(self, element) -> tuple:
        """(numerator, denominator) of `element`, both reduced modulo the circles: the numerator
        is zero exactly when the element is zero wherever s_a**2 + c_a**2 = 1."""
        numerator, denominator = (p.rem(list(self.circles)) if self.circles else p
                                  for p in (element.numer, element.denom))
        if denominator.is_zero:
            raise ZeroDivisionError(f"{element} has a denominator that vanishes identically")
        return numerator, denominator


def _field(*exprs: sp.Expr) -> tuple[_Field, list]:
    """A `_Field` holding every one of `exprs`, and their elements in it.

    Raises
    ------
    ValueError
        If an expression has a Float, sin or cos of anything but a symbol, or any other function.
    """
    exprs = [sp.expand_trig(sp.sympify(e)) for e in exprs]
    floats = set().union(*(e.atoms(sp.Float) for e in exprs))
    if floats:
        raise ValueError(f"inexact coefficients {sorted(map(str, floats))}: the exact comparison needs rationals")
    angles = sorted({f.args[0] for e in exprs for f in e.atoms(sp.sin, sp.cos)}, key=sp.default_sort_key)
    if any(not a.is_Symbol for a in angles):
        raise ValueError(f"sin or cos of {[a for a in angles if not a.is_Symbol]}: only of a symbol is supported")
    pairs = [(sp.Dummy(f"s_{a}"), sp.Dummy(f"c_{a}")) for a in angles]
    to_symbols = {f(a): x for a, (s, c) in zip(angles, pairs) for f, x in ((sp.sin, s), (sp.cos, c))}
    exprs = [e.xreplace(to_symbols) for e in exprs]
    others = sorted(set().union(*(e.free_symbols for e in exprs)) - set(to_symbols.values()), key=sp.default_sort_key)
    # lex order with each c_a before its s_a: the leading terms c_a**2 of the circles are coprime,
    # so the circles are a Groebner basis and the remainder on division by them is unique
    gens = [x for s, c in pairs for x in (c, s)] + others or [sp.Dummy("constant")]
    domain = sp.QQ.frac_field(*gens)
    ring = domain.field.ring
    field = _Field(domain, tuple(ring(c**2 + s**2 - 1) for s, c in pairs), {x: f for f, x in to_symbols.items()})
    return field, [domain.from_sympy(e) for e in exprs]


def vanishes(expr: sp.Expr) -> bool:
    """Whether `expr` is identically zero (exact: see the module docstring).

    Raises
    ------
    ValueError
        If `expr` is not a rational function with rational coefficients of symbols and sin, cos of
        symbols.
    """
    field, (element,) = _field(expr)
    return field.reduce(element)[0].is_zero


def _mostly_negative(poly) -> bool:
    return 2 * sum(1 for c in poly.coeffs() if c < 0) > len(poly.coeffs())


def _factored(poly) -> sp.Expr:
    """`poly` factored, each factor signed so that most of its terms are positive."""
    coefficient, factors = poly.factor_list()
    result = poly.ring.domain.to_sympy(coefficient)
    for base, power in factors:
        if _mostly_negative(base):
            base, result = -base, result * (-1) ** power
        result *= base.as_expr() ** power
    return result


def _readable(field: _Field, numerator, denominator) -> sp.Expr:
    _, numerator, denominator = numerator.cofactors(denominator)
    if _mostly_negative(denominator):
        numerator, denominator = -numerator, -denominator
    return (_factored(numerator) / _factored(denominator)).xreplace(field.trig)


def _as_expr(field: _Field, numerator, denominator) -> sp.Expr:
    return (numerator.as_expr() / denominator.as_expr()).xreplace(field.trig)


@lru_cache(maxsize=512)
def readable(expr: sp.Expr) -> sp.Expr:
    """`expr` in a short form: one fraction, reduced with sin^2 + cos^2 = 1, common factors
    cancelled, numerator and denominator factored (no `sympy.simplify`: seconds per term here)."""
    field, (element,) = _field(expr)
    return _readable(field, *field.reduce(element))


def _value(expr: sp.Expr, params: PhysicalParams) -> float:
    values = dict(zip(PARAMETERS, params.vector())) | TYPICAL_STATE
    return float(sp.N(expr.subs(values)))


def _values(matrix: sp.Matrix, params: PhysicalParams) -> np.ndarray:
    return np.array([[_value(e, params) for e in matrix.row(i)] for i in range(matrix.rows)])


def _models(models: Mapping[str, Model] | None) -> Mapping[str, Model]:
    return models if models is not None else {name: load_dynamics(name) for name in ("paper", "derived")}


def _terms(paper, derived):
    yield "alpha", "below (3)", paper["alpha"][0], derived["alpha"][0]
    yield "P", "below (3)", paper["P"][0], derived["P"][0]
    yield "Q", "below (3)", paper["Q"][0], derived["Q"][0]
    yield "beta", "below (3)", paper["beta"][0], derived["beta"][0]
    for i in range(3):
        for j in range(3):
            yield f"H[{i}][{j}]", "(2)", paper["H"][i, j], derived["H"][i, j]
    for i in range(3):
        for j in range(3):
            yield f"M_bar[{i}][{j}]", "(3)", paper["M_bar"][i, j], derived["M_bar"][i, j]
    paper_c, derived_c = paper["V_bar"] * _Z, derived["V_bar"] * _Z
    for i in range(3):
        yield f"(V_bar z)[{i}]", "(3)", paper_c[i], derived_c[i]
    for i in range(3):
        yield f"G_bar[{i}]", "(3)", paper["G_bar"][i], derived["G_bar"][i]
    for i in range(3):
        for j in range(2):
            yield f"B_bar[{i}][{j}]", "(3)", paper["B_bar"][i, j], derived["B_bar"][i, j]
    for i in range(3):
        yield f"f{i + 1}", f"({i + 4})", paper["f"][i], derived["f"][i]
    for i in range(3):
        yield f"g{i + 1}", f"({i + 4})", paper["g"][i], derived["g"][i]


def compare_term(term: str, equation: str, printed: sp.Expr, derived: sp.Expr,
                 params: PhysicalParams) -> TermComparison:
    """One printed term against the derived one, sized with `params` at `TYPICAL_STATE`."""
    field, (element,) = _field(printed - derived)
    numerator, denominator = field.reduce(element)
    difference = sp.Integer(0) if numerator.is_zero else _readable(field, numerator, denominator)
    return TermComparison(term, equation, printed, derived, difference,
                          _value(printed, params), _value(derived, params))


def compare(params: PhysicalParams, models: Mapping[str, Model] | None = None) -> list[TermComparison]:
    """Every printed term against the derivation.

    Parameters
    ----------
    params : PhysicalParams
        The values the terms are sized with.
    models : mapping of str to Model, optional
        ``"paper"`` and ``"derived"``; loaded from the derivation's cache when not given.
    """
    models = _models(models)
    return [compare_term(*term, params) for term in _terms(models["paper"], models["derived"])]


def _row_parts(model, i):
    return {"M_bar": list(model["M_bar"].row(i)), "V_bar z": [(model["V_bar"] * _Z)[i]],
            "G_bar": [model["G_bar"][i]], "B_bar": list(model["B_bar"].row(i))}


def row_scaling(models: Mapping[str, Model] | None = None) -> list[tuple[int, sp.Expr, dict[str, bool | None]]]:
    """For each row i of eq. (3): k = printed M_bar[i][i] / derived M_bar[i][i], and for each part
    of the row (M_bar, V_bar z, G_bar, B_bar) whether printed = k * derived holds (None where the
    part is zero in both, so that it says nothing about k)."""
    models = _models(models)
    paper, derived = models["paper"], models["derived"]
    result = []
    for i in range(3):
        k = readable(paper["M_bar"][i, i] / derived["M_bar"][i, i])
        parts = {}
        for (name, printed), ours in zip(_row_parts(paper, i).items(), _row_parts(derived, i).values()):
            nonzero = [(a, b) for j, (a, b) in enumerate(zip(printed, ours))
                       if not (a == 0 and b == 0) and not (name == "M_bar" and j == i)]  # [i][i] defines k
            parts[name] = all(vanishes(a - k * b) for a, b in nonzero) if nonzero else None
        result.append((i, k, parts))
    return result


#: Where f1..f3, g1..g3 are in the solution of M_bar [f, g_omega, g_v] = [-(V_bar z + G_bar), B_bar TORQUE_SPLIT].
_IMPLIED_SLOTS = ((0, 0), (1, 0), (2, 0), (0, 1), (1, 2), (2, 2))


def paper_self_consistency(params: PhysicalParams, models: Mapping[str, Model] | None = None
                           ) -> list[tuple[str, sp.Expr, float, float]]:
    """f and g implied by the paper's printed eq. (3) against its printed eqs. (4)-(6).

    Solves M_bar z_ddot = -(V_bar z + G_bar) + B_bar u for z_ddot exactly, with rational-function
    arithmetic (as `derived_model.affine_form` does with `sympy.simplify` of every entry, which takes
    minutes on the printed model), and numerically at the typical state for the values.

    Returns
    -------
    list of (term, implied - printed, implied value, printed value)
        The difference is exactly 0 where they agree, else a nonzero rational function of sin, cos
        (neither factored nor simplified: the report shows the values only).

    Raises
    ------
    ArithmeticError
        If tau_omega reaches v or theta, or tau_v reaches omega: eqs. (4)-(6) would not hold.
    """
    paper = _models(models)["paper"]
    mass = paper["M_bar"]
    # three right-hand sides: the drift, and the inputs' columns for tau_omega and tau_v
    right = (-(paper["V_bar"] * _Z + paper["G_bar"])).row_join(paper["B_bar"] * TORQUE_SPLIT)
    printed = list(paper["f"]) + list(paper["g"])
    field, elements = _field(*mass, *right, *printed)

    def matrix(entries):  # 3 x 3, row by row
        return DomainMatrix([entries[0:3], entries[3:6], entries[6:9]], (3, 3), field.domain)

    exact = matrix(elements[0:9]).lu_solve(matrix(elements[9:18])).to_list()
    numeric = np.linalg.solve(_values(mass, params), _values(right, params))
    for row, col in ((0, 2), (1, 1), (2, 1)):  # tau_v into omega_dot, tau_omega into v_dot and theta_ddot
        numerator, denominator = field.reduce(exact[row][col])
        if not numerator.is_zero:
            raise ArithmeticError(f"input gain [{row}, {col - 1}] = {_as_expr(field, numerator, denominator)} "
                                  "should vanish")
    out = []
    for name, (row, col), theirs, element in zip(("f1", "f2", "f3", "g1", "g2", "g3"), _IMPLIED_SLOTS,
                                                  printed, elements[18:]):
        difference = _as_expr(field, *field.reduce(exact[row][col] - element))
        out.append((name, difference, float(numeric[row, col]), _value(theirs, params)))
    return out


def _code(expr) -> str:
    return f"`{sp.sstr(expr)}`"


def report(params: PhysicalParams, rows: list[TermComparison] | None = None,
           scaling: list | None = None, consistency: list | None = None,
           models: Mapping[str, Model] | None = None) -> str:
    """The paper-diff report as Markdown.

    Parameters
    ----------
    params : PhysicalParams
    rows, scaling, consistency : list, optional
        The results of `compare`, `row_scaling` and `paper_self_consistency`; computed when not given.
    models : mapping of str to Model, optional
        As for `compare`.
    """
    if rows is None or scaling is None or consistency is None:
        models = _models(models)
    rows = compare(params, models) if rows is None else rows
    scaling = row_scaling(models) if scaling is None else scaling
    consistency = paper_self_consistency(params, models) if consistency is None else consistency
    differing = [r.term for r in rows if not r.agrees]
    state = ", ".join(f"{k} = {v}" for k, v in TYPICAL_STATE.items())
    lines = [
        "# The paper's printed model against the derivation",
        "",
        "Generated by `twip paper-diff`; do not edit. `printed - derived` is decided exactly (sin and cos",
        "as two symbols s, c with s**2 + c**2 = 1) and shown factored;",
        f"sizes are at the typical state {state} with the values of `{params.path.name}`",
        f"(sha256 {params.sha256[:12]}...).",
        "",
        f"**{len(rows) - len(differing)} of {len(rows)} printed terms agree; {len(differing)} differ:** "
        + ", ".join(differing) + ".",
        "",
        "| term | eq. | verdict | printed - derived | printed value | derived value | relative size |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        verdict = "agrees" if r.agrees else "**differs**"
        diff = "0" if r.agrees else _code(r.difference)
        lines.append(f"| {r.term} | {r.equation} | {verdict} | {diff} | {r.printed_value:.6g} | "
                     f"{r.derived_value:.6g} | {r.relative_size:.3g} |")
    lines += ["", "## Rows of eq. (3) up to a factor", "",
              "A row of eq. (3) may be multiplied by any nonzero factor without changing the dynamics.", ""]
    for i, k, parts in scaling:
        same = [name for name, ok in parts.items() if ok]
        other = [name for name, ok in parts.items() if ok is False]
        empty = [name for name, ok in parts.items() if ok is None]
        line = f"- row {i}: k = printed M_bar[{i}][{i}] / derived = {_code(k)}"
        if same:
            line += f"; printed = k * derived holds in {', '.join(same)}"
        if other:
            line += f"; **{', '.join(other)} differ beyond that factor**"
        if empty:
            line += f" ({', '.join(empty)}: zero in both or only the diagonal, no test of k)"
        lines.append(line + ".")
    lines += ["", "## The paper's eq. (3) against its own eqs. (4)-(6)", "",
              "f and g solved from the printed M_bar, V_bar z, G_bar, B_bar, against the printed f and g "
              "(values at the typical state):", ""]
    for name, diff, implied, printed in consistency:
        equation = int(name[1:]) + 3  # f1, g1 in (4), ...
        lines.append(f"- {name}: " + ("consistent" if diff == 0 else
                     f"**inconsistent**: (3) gives {implied:.6g}, ({equation}) prints {printed:.6g}"))
    lines += ["", "## Derived terms in full", ""]
    for r in rows:
        if not r.agrees:
            lines.append(f"- {r.term}: printed {_code(r.printed)}; derived {_code(readable(r.derived))}")
    lines += [""] + eq42_findings()   # section 6: the UWB position, proven in derivation/estimators.py
    return "\n".join(lines) + "\n"


def write_report(params: PhysicalParams, path: Path) -> Path:
    """Write `report(params)` to `path` atomically; returns `path`."""
    return write_text(path, report(params))
