"""Term by term: where the paper's printed model agrees with the derivation, and where not.

Each printed term (alpha, P, Q, beta; the entries of M_bar, V_bar z, G_bar, B_bar of eq. (3); H of
eq. (2); f1..f3 and g1..g3 of eqs. (4)-(6)) is compared with the derived one: the symbolic
difference printed - derived, and its size at a typical state with Table 1 values. For the rows of
eq. (3), which any nonzero factor may scale without changing the dynamics, the report also says
whether a printed row is the derived row times one factor. Finally it derives f and g from the
paper's own printed eq. (3) and compares them with its printed eqs. (4)-(6).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from twip.derivation import load_model
from twip.derivation.derived_model import affine_form
from twip.derivation.files import write_atomically
from twip.derivation.lagrange_dalembert import ReducedDynamics
from twip.derivation.symbols import PARAMETERS, delta, omega, theta, theta_dot, v
from twip.params import PhysicalParams

#: The typical state at which differences are sized: upright-ish, moving and turning.
TYPICAL_STATE = {theta: 0.1, theta_dot: 0.5, omega: 0.5, v: 0.5, delta: 0.0}


@dataclass(frozen=True)
class TermComparison:
    """One printed term against the derived one."""

    term: str
    equation: str
    printed: sp.Expr
    derived: sp.Expr
    difference: sp.Expr     # printed - derived, simplified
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


def _simplify(expr: sp.Expr) -> sp.Expr:
    return sp.simplify(sp.expand_trig(sp.together(expr)))


def _value(expr: sp.Expr, params: PhysicalParams) -> float:
    values = dict(zip(PARAMETERS, params.vector())) | TYPICAL_STATE
    return float(sp.N(expr.subs(values)))


def _terms(paper, derived):
    z = sp.Matrix([omega, v, theta_dot])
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
    paper_c, derived_c = paper["V_bar"] * z, derived["V_bar"] * z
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


def compare(params: PhysicalParams) -> list[TermComparison]:
    """Every printed term against the derivation."""
    paper, derived = load_model("paper"), load_model("derived")
    rows = []
    for term, equation, printed, ours in _terms(paper, derived):
        rows.append(TermComparison(term, equation, printed, ours, _simplify(printed - ours),
                                   _value(printed, params), _value(ours, params)))
    return rows


def _row_parts(model, i):
    z = sp.Matrix([omega, v, theta_dot])
    return {"M_bar": list(model["M_bar"].row(i)), "V_bar z": [(model["V_bar"] * z)[i]],
            "G_bar": [model["G_bar"][i]], "B_bar": list(model["B_bar"].row(i))}


def row_scaling() -> list[tuple[int, sp.Expr, dict[str, bool | None]]]:
    """For each row i of eq. (3): k = printed M_bar[i][i] / derived M_bar[i][i], and for each part
    of the row (M_bar, V_bar z, G_bar, B_bar) whether printed = k * derived holds (None where the
    part is zero in both, so that it says nothing about k)."""
    paper, derived = load_model("paper"), load_model("derived")
    result = []
    for i in range(3):
        k = _simplify(paper["M_bar"][i, i] / derived["M_bar"][i, i])
        parts = {}
        for (name, printed), ours in zip(_row_parts(paper, i).items(), _row_parts(derived, i).values()):
            nonzero = [(a, b) for a, b in zip(printed, ours) if not (a == 0 and b == 0)]
            if name == "M_bar":  # the diagonal entry defines k; only the others test it
                nonzero = [(a, b) for j, (a, b) in enumerate(zip(printed, ours))
                           if j != i and not (a == 0 and b == 0)]
            parts[name] = all(_simplify(a - k * b) == 0 for a, b in nonzero) if nonzero else None
        result.append((i, k, parts))
    return result


def paper_self_consistency(params: PhysicalParams) -> list[tuple[str, sp.Expr, float, float]]:
    """f and g implied by the paper's printed eq. (3) against its printed eqs. (4)-(6).

    Returns (term, implied - printed, implied value, printed value) at the typical state.
    """
    paper = load_model("paper")
    z = sp.Matrix([omega, v, theta_dot])
    implied = ReducedDynamics(paper["M_bar"], paper["V_bar"] * z, paper["G_bar"], paper["B_bar"], sp.eye(3))
    f, g = affine_form(implied)
    out = []
    for name, mine, printed in [("f", f, paper["f"]), ("g", g, paper["g"])]:
        for i in range(3):
            out.append((f"{name}{i + 1}", _simplify(mine[i] - printed[i]),
                        _value(mine[i], params), _value(printed[i], params)))
    return out


def _code(expr) -> str:
    return f"`{sp.sstr(expr)}`"


def report(params: PhysicalParams, rows: list[TermComparison] | None = None) -> str:
    """The paper-diff report as Markdown (`rows` from `compare`, computed when not given)."""
    rows = compare(params) if rows is None else rows
    differing = [r.term for r in rows if not r.agrees]
    state = ", ".join(f"{k} = {v}" for k, v in TYPICAL_STATE.items())
    lines = [
        "# The paper's printed model against the derivation",
        "",
        "Generated by `twip paper-diff`; do not edit. `printed - derived` is simplified symbolically;",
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
    for i, k, parts in row_scaling():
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
    for name, diff, implied, printed in paper_self_consistency(params):
        lines.append(f"- {name}: " + ("consistent" if diff == 0 else
                     f"**inconsistent**: (3) gives {implied:.6g}, ({name[1:] and int(name[1:]) + 3}) prints {printed:.6g}"))
    lines += ["", "## Derived terms in full", ""]
    for r in rows:
        if not r.agrees:
            lines.append(f"- {r.term}: printed {_code(r.printed)}; derived {_code(_simplify(r.derived))}")
    return "\n".join(lines) + "\n"


def write_report(params: PhysicalParams, path: Path) -> Path:
    write_atomically(path, report(params))
    return path
