"""The one-period map of the held-input plant as local polynomials in theta, with rigorous bounds.

Over a control period [t_k, t_k + h] the controller holds u = sat(-K z(t_k)) (zero-order hold).
With u constant the exact flow is, by Taylor's theorem in time (Lagrange remainder, per component),

    Phi_x = x + h v  + sum_{k=2..K} h^k/k! L^(k-2) a_v  + h^(K+1)/(K+1)! L^(K-1) a_v |_(xi_x)
    Phi_v = v        + sum_{k=1..K} h^k/k! L^(k-1) a_v  + h^(K+1)/(K+1)! L^K a_v     |_(xi_v)
    Phi_t = th + h w + sum_{k=2..K} h^k/k! L^(k-2) a_th + ...
    Phi_w = w        + sum_{k=1..K} h^k/k! L^(k-1) a_th + ...

(`lie.increments`); each L^j a is a polynomial in (w, u) whose coefficients are functions of theta,
F(sin, cos, 1/den). On a cell lo <= theta <= hi every coefficient F of w^a u^b is replaced by a
polynomial p(theta) (least squares; of the parity of F on a cell symmetric about 0, where q = 0 or
1 is its order of vanishing), and the error is bounded rigorously:

    |F(theta) - p(theta)| <= eps |theta|^q   on the cell   (arb Taylor forms, `rigorous`).

So Phi_i = Psi_i(x, v, theta, w, u) + r_i with Psi_i polynomial and

    |r_i| <= sum of error monomials  eps |theta|^q |w|^a |u|^b          (the approximations)
             + h^(K+1)/(K+1)! sum M |theta_xi|^pi |w_xi|^a |u|^b         (the time remainder),

M = sup |coefficient of L^K a| on the tube. theta_xi, w_xi (somewhere in the period) are bounded by
the start state: with Th = sup |theta_tau| and Om = sup |w_tau| over the period,
Th <= |theta| + h Om and Om <= |w| + h (A1 Th + B w_T Om + G |u|) (|a_th| <= A1 |theta| + B w^2 +
G |u| on the tube), a linear system solved for Om and Th; the tube's a-priori bounds (|theta| <=
theta_T, |w| <= w_T) are verified to be implied (a continuity argument). Everything holds for start
states with |theta| <= theta_A, |w| <= omega_A and |u| <= u0; a "sat" cell has u = u0 substituted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from math import factorial

import flint
import numpy as np

from . import rigorous as rg
from .lie import Lie, increments
from .model import RING, ForwardModel

COMPONENTS = ("x", "v", "t", "w")


@dataclass
class Term:
    """p(theta) w^a u^b in D Phi_comp, with |D F - p| <= eps |theta|^q on |theta| <= theta_A."""

    comp: str
    a: int
    b: int
    coeffs: list          # Fractions, index = power of theta
    q: int
    eps: Fraction

    def to_json(self):
        """This object as JSON-able data (exact values as strings)."""
        return {"comp": self.comp, "a": self.a, "b": self.b, "coeffs": [str(c) for c in self.coeffs],
                "q": self.q, "eps": str(self.eps)}

    @classmethod
    def from_json(cls, d):
        """The object of `to_json`'s data."""
        return cls(d["comp"], d["a"], d["b"], [Fraction(c) for c in d["coeffs"]], d["q"], Fraction(d["eps"]))


@dataclass
class ErrorMonomial:
    """coef |theta|^i |w|^j |u|^k."""

    comp: str
    coef: Fraction
    i: int
    j: int
    k: int

    def to_json(self):
        """This object as JSON-able data (exact values as strings)."""
        return [self.comp, str(self.coef), self.i, self.j, self.k]

    @classmethod
    def from_json(cls, d):
        """The object of `to_json`'s data."""
        return cls(d[0], Fraction(d[1]), d[2], d[3], d[4])


@dataclass
class FlowApprox:
    """The polynomial one-period map and its error bound (see the module docstring)."""

    K: int
    theta_A: Fraction
    omega_A: Fraction
    D: list                                  # coefficients of D(theta)
    u_fixed: Fraction | None = None          # None: u free (|u| <= u0); else the held u substituted
    interval: tuple | None = None            # (lo, hi) of theta where the terms' bounds hold; None: +-theta_A
    terms: list = field(default_factory=list)
    tail: list = field(default_factory=list)  # ErrorMonomials of the time remainder
    tube: dict = field(default_factory=dict)  # the a-priori bounds and constants (for the record)

    @property
    def lo_hi(self):
        """The cell's theta interval."""
        return self.interval if self.interval is not None else (-self.theta_A, self.theta_A)

    @property
    def symmetric(self) -> bool:
        """Whether the cell is symmetric about theta = 0."""
        lo, hi = self.lo_hi
        return lo == -hi

    def errors(self) -> list:
        """Every error monomial: the approximations' and the remainder's."""
        out = [ErrorMonomial(t.comp, t.eps, t.q, t.a, t.b) for t in self.terms if t.eps > 0]
        return out + list(self.tail)

    def to_json(self):
        """This object as JSON-able data (exact values as strings)."""
        return {"K": self.K, "theta_A": str(self.theta_A), "omega_A": str(self.omega_A),
                "D": [str(c) for c in self.D], "u_fixed": None if self.u_fixed is None else str(self.u_fixed),
                "interval": [str(x) for x in self.lo_hi],
                "terms": [t.to_json() for t in self.terms],
                "tail": [e.to_json() for e in self.tail],
                "tube": {k: str(v) for k, v in self.tube.items()}}

    @classmethod
    def from_json(cls, d):
        """The object of `to_json`'s data."""
        return cls(d["K"], Fraction(d["theta_A"]), Fraction(d["omega_A"]), [Fraction(c) for c in d["D"]],
                   None if d["u_fixed"] is None else Fraction(d["u_fixed"]),
                   tuple(Fraction(x) for x in d["interval"]),
                   [Term.from_json(t) for t in d["terms"]], [ErrorMonomial.from_json(e) for e in d["tail"]],
                   {k: Fraction(v) for k, v in d["tube"].items()})


# --- the coefficient functions ---------------------------------------------------------------
def split_wu(F) -> dict:
    """F in Q[s, c, q, w, u] -> {(a, b): coefficient function in Q[s, c, q]} with F = sum coef w^a u^b."""
    groups = {}
    for mono, cf in F.to_dict().items():
        i, j, k, a, b = (int(e) for e in mono)
        groups.setdefault((a, b), {})[(i, j, k, 0, 0)] = cf
    return {ab: RING.from_dict(d) for ab, d in groups.items()}


def parity(F, strict: bool = True):
    """0 (even) or 1 (odd) in theta: the parity of the s exponents (c, q are even); None when mixed
    (allowed unless `strict`); 0 for the zero function."""
    ps = {int(m[0]) % 2 for m in F.to_dict()}
    if len(ps) > 1:
        if strict:
            raise ArithmeticError("a coefficient function of mixed parity in theta")
        return None
    return ps.pop() if ps else 0


def coefficient_functions(fm: ForwardModel, K: int, u_fixed=None):
    """{(comp, a, b): F} of the order-K Taylor polynomials of the increments, and the remainder's
    {(comp): (k, {(a, b): F})}. With `u_fixed` the held u is substituted: keys (comp, a, 0) with
    F_a = sum_b F_ab u_fixed^b (the remainder's are kept per b)."""
    inc, top = increments(fm, K)
    funcs = {}
    for comp in COMPONENTS:
        for (a, b), F in split_wu(inc[comp]).items():
            if u_fixed is None:
                funcs[(comp, a, b)] = F
            else:
                uf = Fraction(u_fixed)
                term = F * flint.fmpq(uf.numerator, uf.denominator) ** b
                funcs[(comp, a, 0)] = funcs[(comp, a, 0)] + term if (comp, a, 0) in funcs else term
    rem = {comp: (k, split_wu(G)) for comp, (k, G) in top.items()}
    return funcs, rem


# --- fitting -------------------------------------------------------------------------------------
def _decimal(x: float, digits: int = 16) -> Fraction:
    return Fraction(f"{x:.{digits}g}")


def fit_term(fun: rg.Weighted, par, degree: int, theta_A, lo=None) -> tuple[list, int]:
    """p of parity `par` and degree <= `degree` fitting fun by least squares of (fun - p) / theta^par
    on Chebyshev points of (0, theta_A]. Returns (coeffs, q) with q = par: fun - p vanishes to order
    par at 0 by parity alone. degree < par: p = 0. par None (mixed parity): every power, fitted on
    [-theta_A, theta_A], q = 0."""
    if par is None:
        if degree < 0:
            return [Fraction(0)], 0
        a, b = (-float(theta_A), float(theta_A)) if lo is None else (float(lo), float(theta_A))
        th = (a + b) / 2 + np.cos(np.linspace(0, np.pi, 800)) * (b - a) / 2
        y = fun.floats(0, th)
        A = np.column_stack([th**k for k in range(degree + 1)])
        sol = np.linalg.lstsq(A, y, rcond=None)[0]
        return [_decimal(c) for c in sol], 0
    if degree < par:
        return [Fraction(0)], par
    coeffs = [Fraction(0)] * (degree + 1)
    free = list(range(par, degree + 1, 2))
    th = np.cos(np.linspace(0, np.pi / 2, 400)) * float(theta_A)    # (0, theta_A]
    th = th[th > 1e-6]
    y = fun.floats(0, th)
    wgt = 1 / th**par
    A = np.column_stack([th**k for k in free])
    sol = np.linalg.lstsq(A * wgt[:, None], y * wgt, rcond=None)[0]
    for k, c in zip(free, sol):
        coeffs[k] = _decimal(c)
    return coeffs, par


def _term_bound(W, p, q, par, lo, hi, n):
    """The rigorous sup of |W - p| / |theta|^q on [lo, hi] (parity: on [0, hi] when symmetric)."""
    if par is not None and lo == -hi:
        return rg.sup_ratio(W, p, q, hi, n)
    if lo == -hi:
        return rg.sup_ratio(W, p, 0, hi, n, symmetric=True)
    return rg.sup_ratio(W, p, 0, hi, n, lo=lo)


# --- the time remainder ------------------------------------------------------------------------
def _sup(F, lie, q, T, n):
    """sup_{|theta| <= T} |F(theta)| / |theta|^q (F of parity q, q in {0, 1}), rigorous upper Fraction."""
    one = rg.PolyTheta([1])
    return rg.upper_fraction(rg.sup_abs(rg.Weighted(one, rg.CoefFun(F, lie)), q, T, n))


def remainder_bounds(fm, lie, rem, theta_A, omega_A, Dp, n):
    """Error monomials of the Lagrange remainders (module docstring) and the tube constants.

    On the period, with Th = sup |theta_tau| and Om = sup |w_tau| (tau in [0, h]):
    Th <= |theta| + h Om and Om <= |w| + h (A1 Th + B w_T Om + G |u|), where |a_th| <= A1 |theta| +
    B w^2 + G |u| (A1 = sup |alpha / theta|, B = sup |beta|, G = sup |gamma| on |theta| <= theta_T) and
    |w| <= w_T on the tube; so Om <= kappa (|w| + h A1 |theta| + h G |u|) with
    kappa = 1 / (1 - h B w_T - h^2 A1), and Th <= |theta| + h Om.
    """
    h, u0 = Fraction(fm.inputs.dt), Fraction(fm.inputs.u0)
    a_parts = split_wu(fm.a_th)
    if set(a_parts) - {(0, 0), (2, 0), (0, 1)}:
        raise ArithmeticError(f"theta_ddot has monomials {sorted(a_parts)}; expected 1, w^2, u")
    theta_T, w_T = theta_A * Fraction(11, 10), omega_A * Fraction(3, 2)
    for _ in range(20):
        A1 = _sup(a_parts[(0, 0)], lie, 1, theta_T, n)
        B = _sup(a_parts[(2, 0)], lie, 1, theta_T, n) * theta_T if (2, 0) in a_parts else Fraction(0)
        G = _sup(a_parts[(0, 1)], lie, 0, theta_T, n)
        slack = 1 - h * B * w_T - h * h * A1
        if slack <= 0:
            raise ArithmeticError("the period is too long for the tube bound")
        kappa = 1 / slack
        # Om's and Th's coefficients of |w|, |theta|, |u|
        om = (kappa, kappa * h * A1, kappa * h * G)
        th = (h * om[0], 1 + h * om[1], h * om[2])
        w_need = om[0] * omega_A + om[1] * theta_A + om[2] * u0
        th_need = th[0] * omega_A + th[1] * theta_A + th[2] * u0
        if w_need < w_T and th_need < theta_T:
            break
        w_T, theta_T = max(w_T, w_need * Fraction(11, 10)), max(theta_T, th_need * Fraction(11, 10))
    else:
        raise ArithmeticError("the tube bounds of the remainder do not close")
    Dmax = rg.upper_fraction(rg.sup_abs(rg.Weighted(Dp, rg.CoefFun(RING.from_dict({(0, 0, 0, 0, 0): 1}), lie)),
                                        0, theta_A, n))
    tail = []
    for comp, (k, parts) in rem.items():
        pref = Dmax * h**k / factorial(k)
        for (a, b), F in parts.items():
            par = parity(F)
            M = _sup(F, lie, par, theta_T, n)
            # |theta_xi|^par |w_xi|^a <= (th . (|w|, |theta|, |u|))^par (om . (|w|, |theta|, |u|))^a
            poly = {(0, 0, 0): pref * M}
            for factor, times in ((th, par), (om, a)):
                for _ in range(times):
                    nxt = {}
                    for (i, j, kk), cf in poly.items():
                        for (di, dj, dk), f in (((0, 1, 0), factor[0]), ((1, 0, 0), factor[1]), ((0, 0, 1), factor[2])):
                            key = (i + di, j + dj, kk + dk)
                            nxt[key] = nxt.get(key, Fraction(0)) + cf * f
                    poly = nxt
            for (i, j, kk), coef in poly.items():
                if coef:
                    tail.append(ErrorMonomial(comp, rg._round_up(coef), i, j, kk + b))
    tube = {"theta_T": theta_T, "w_T": w_T, "A1": A1, "B": B, "G": G, "kappa": kappa, "D_max": Dmax}
    return _merge(tail), tube


def _merge(errs):
    acc = {}
    for e in errs:
        key = (e.comp, e.i, e.j, e.k)
        acc[key] = acc.get(key, Fraction(0)) + e.coef
    return [ErrorMonomial(c, v, i, j, k) for (c, i, j, k), v in sorted(acc.items())]


# --- shared per piece kind: the coefficient functions, their derivatives and the remainder -------
class FlowCache:
    """What every cell of one piece kind shares: the Taylor coefficient functions (with their cached
    theta-derivatives) and the remainder's error monomials (valid on the whole box)."""

    def __init__(self, fm: ForwardModel, K: int, theta_A, omega_A, u_fixed=None, n_intervals: int = 16):
        self.fm, self.K = fm, K
        self.theta_A, self.omega_A = Fraction(theta_A), Fraction(omega_A)
        self.u_fixed = None if u_fixed is None else Fraction(u_fixed)
        self.lie = Lie(fm)
        self.funcs, self.rem = coefficient_functions(fm, K, self.u_fixed)
        self.coef = {key: rg.CoefFun(F, self.lie) for key, F in self.funcs.items()}
        self.parity = {key: parity(F, strict=False) for key, F in self.funcs.items()}
        self.one = rg.PolyTheta([1])
        tail, self.tube = remainder_bounds(fm, self.lie, self.rem, self.theta_A, self.omega_A, self.one, n_intervals)
        if self.u_fixed is not None:
            tail = _merge([ErrorMonomial(e.comp, e.coef * abs(self.u_fixed) ** e.k, e.i, e.j, 0) for e in tail])
        self.tail = tail

    def cell(self, interval, policy, n_intervals: int = 4, say=None) -> FlowApprox:
        """The `FlowApprox` (D = 1) of the cell theta in [lo, hi]: local fits and their bounds."""
        lo, hi = (Fraction(x) for x in interval)
        if not -self.theta_A <= lo < hi <= self.theta_A:
            raise ValueError("interval outside [-theta_A, theta_A]")
        out = FlowApprox(self.K, self.theta_A, self.omega_A, [Fraction(1)], self.u_fixed, (lo, hi))
        for (comp, a, b), _F in sorted(self.funcs.items()):
            par = self.parity[(comp, a, b)] if (lo == -hi and self.u_fixed is None) else None
            if lo == -hi and self.u_fixed is None and par is None:
                raise ArithmeticError("a symmetric cell needs coefficient functions of one parity")
            W = rg.Weighted(self.one, self.coef[(comp, a, b)])
            deg = policy(comp, a, b, par, 0)
            coeffs, q = fit_term(W, par, deg, hi, None if lo == -hi else lo)
            eps = rg.upper_fraction(_term_bound(W, rg.PolyTheta(coeffs), q, par, lo, hi, n_intervals))
            out.terms.append(Term(comp, a, b, coeffs, q, eps))
        out.tail, out.tube = list(self.tail), dict(self.tube)
        return out

    def check_cell(self, approx: FlowApprox, n_intervals: int = 4) -> list:
        """Problems of a stored cell approximation (empty: every bound holds for this model)."""
        problems = []
        if approx.D != [Fraction(1)]:
            problems.append("D must be 1 for a cell")
        lo, hi = approx.lo_hi
        if not -self.theta_A <= lo < hi <= self.theta_A or approx.theta_A != self.theta_A \
                or approx.omega_A != self.omega_A or approx.K != self.K or approx.u_fixed != self.u_fixed:
            return problems + ["the cell's box, order or held torque differ from the check's"]
        stored = {(t.comp, t.a, t.b): t for t in approx.terms}
        if set(stored) != set(self.funcs):
            return problems + [f"terms {sorted(set(stored) ^ set(self.funcs))} differ from the Taylor polynomial's"]
        for key in self.funcs:
            t = stored[key]
            par = self.parity[key] if (lo == -hi and self.u_fixed is None) else None
            W = rg.Weighted(self.one, self.coef[key])
            p = rg.PolyTheta(t.coeffs)
            if par is not None and (t.q < par or any(c != 0 for k, c in enumerate(t.coeffs) if k % 2 != par)):
                problems.append(f"{key}: p has the wrong parity")
                continue
            if par is None and t.q:
                problems.append(f"{key}: q must be 0 without parity")
                continue
            if any(W.at_zero(j) != p.derivative(j).coeffs[0] for j in range(t.q)):
                problems.append(f"{key}: F - p does not vanish to order {t.q} at 0")
                continue
            bound = _term_bound(W, p, t.q, par, lo, hi, n_intervals)
            if not bound.abs_upper() <= rg.arb_of(t.eps):
                problems.append(f"{key}: stored eps {float(t.eps):.3g} below the rigorous bound "
                                f"{float(rg.upper_fraction(bound)):.3g}")
        have = {(e.comp, e.i, e.j, e.k): e.coef for e in approx.tail}
        for e in self.tail:
            if have.get((e.comp, e.i, e.j, e.k), Fraction(0)) < e.coef:
                problems.append(f"remainder monomial {e.comp} |theta|^{e.i} |w|^{e.j} |u|^{e.k} below its bound")
        return problems
