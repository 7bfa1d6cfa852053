"""The polynomial inequality of each cell, exactly (fmpq_mpoly).

The closed loop samples z_k, holds u_k = clip(sigma, lo(nu), hi(nu)) (sigma = -K z_k, nu the shaft
speed v / r - theta_dot, hi(nu) = min(2 L, 2 T_s - 2 b nu), lo(nu) = -hi(-nu): `model`) and the plant
flows for h. The claim is

    V(Phi(z, u(z))) <= (1 - eps_d) V(z)   for every z with V(z) <= c,

with Phi the exact one-period map of the held-input flow. u is affine on each of the pieces

    "lin"    lo(nu) <= sigma <= hi(nu):                  u = sigma = -K z
    "limit"  sigma >= 2 L, b nu <= T_s - L:              u = 2 L               (the drive's limit)
    "line"   sigma >= 2 T_s - 2 b nu, b nu >= T_s - L:   u = 2 T_s - 2 b nu    (the motor's line)

and their images under z -> -z (the vector field is odd in (z, u), which the check verifies
exactly, so Phi(-z, -u) = -Phi(z, u); V is even; the law is odd: u(-z) = -u(z)). Each piece is cut by
theta into cells (`flow`).

In a cell Phi_i = Psi_i + r_i with Psi_i polynomial and |r_i| <= rho_i (error monomials). With
S = sqrt((1 - eps_d) V), R >= ||r||_P and 0 < beta < 1: if

    target := (1 - beta)(1 - eps_d) V - Psi' P Psi - Rhat^2 / beta >= 0,   Rhat^2 >= R^2,

then R^2 <= beta (1 - beta) S^2 < S^2, ||Psi||_P <= S - R (as (S - R)^2 >= S^2 - 2 S R >= (1 - beta)
S^2 - R^2 / beta by 2 S R <= beta S^2 + R^2 / beta), so V(Phi) = ||Psi + r||_P^2 <= (||Psi||_P + R)^2
<= S^2. Rhat^2: r' P r <= sum_i kappa_i rho_i^2 (kappa_i = sum_k |P_ik|), rho_i split into groups
of error monomials by order (0, 1, >= 2), rho_i^2 <= n_groups sum_G rho_iG^2, and rho_iG^2 <=
(sum_j t_j mbar_j)(sum_j t_j m_j^2 / mbar_j) (Cauchy-Schwarz, any mbar_j > 0), m_j^2 = theta^(2i)
w^(2j) u^(2k) a polynomial.

The variables are scaled: "limit" in (X, Y, T, W) with x = sx X, v = sv Y, theta = st T, w = sw W;
"lin" in (U, Y, T, W) with u = u0 U and x eliminated through u = -K z (x = -(u + K_v v + K_t theta +
K_w w) / K_x); "line" in (X, N, T, W) with the shaft speed nu = sn N a variable and v eliminated (v = r (w + nu),
u = 2 T_s - 2 b nu). Error monomials whose square lies outside Newt(target) are lowered
with the box |theta| <= the cell's, |w| <= omega_A, |u| <= u0 = 2 L (which hold on {V <= c}: the check
verifies the box, and |u| <= 2 L wherever |b nu| <= T_s + L), by a stored map (`Setup.capping`), so
that the SOS can dominate them.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import flint
import numpy as np

from .flow import COMPONENTS, FlowApprox

PIECES = ("lin", "limit", "line")
VARS = {"lin": ("U", "Y", "T", "W"), "limit": ("X", "Y", "T", "W"), "line": ("X", "N", "T", "W")}
#: The pieces whose held torque is a variable of the flow approximation (u free); "limit" holds u = u0.
U_FREE = ("lin", "line")


def fq(x) -> flint.fmpq:
    """`x` as a python-flint rational."""
    x = Fraction(x)
    return flint.fmpq(x.numerator, x.denominator)


def ring(piece: str):
    """The polynomial ring of a piece's variables."""
    return flint.fmpq_mpoly_ctx.get(VARS[piece], "lex")


@dataclass
class Setup:
    """Everything the target polynomial of one piece is made of (all exact)."""

    piece: str
    P: list              # 4x4 Fractions
    K: list              # gains (k_e_xv, k_e_v, k_theta, k_theta_dot)
    u0: Fraction
    h: Fraction
    scales: dict         # sx, sv, st, sw
    approx: FlowApprox
    eps_d: Fraction      # V(Phi) <= (1 - eps_d) V
    beta: Fraction       # the split 2 S R <= beta S^2 + R^2 / beta (0 < beta < 1)
    mbar: dict           # (comp, i, j, k) -> Fraction > 0: the scale of the error monomial
    degree: int          # degree cap of the target (even)
    capping: list | None = None   # [(comp, i, j, k, i2, j2, k2)]: each error monomial lowered by the box
    actuator: dict | None = None  # T_s, L, b, r: the motor line, the drive's limit, its slope, the wheel radius

    def to_json(self):
        """This object as JSON-able data (exact values as strings)."""
        return {"piece": self.piece, "P": [[str(x) for x in row] for row in self.P], "K": [str(k) for k in self.K],
                "u0": str(self.u0), "h": str(self.h), "scales": {k: str(v) for k, v in self.scales.items()},
                "approx": self.approx.to_json(), "eps_d": str(self.eps_d),
                "beta": str(self.beta),
                "mbar": [[c, i, j, k, str(v)] for (c, i, j, k), v in sorted(self.mbar.items())],
                "degree": self.degree,
                "capping": None if self.capping is None else [list(c) for c in self.capping],
                "actuator": {k: str(v) for k, v in (self.actuator or {}).items()}}

    @classmethod
    def from_json(cls, d):
        """The object of `to_json`'s data."""
        return cls(d["piece"], [[Fraction(x) for x in row] for row in d["P"]], [Fraction(k) for k in d["K"]],
                   Fraction(d["u0"]), Fraction(d["h"]), {k: Fraction(v) for k, v in d["scales"].items()},
                   FlowApprox.from_json(d["approx"]), Fraction(d["eps_d"]),
                   Fraction(d["beta"]),
                   {(c, i, j, k): Fraction(v) for c, i, j, k, v in d["mbar"]}, d["degree"],
                   None if d.get("capping") is None else [tuple(c) for c in d["capping"]],
                   {k: Fraction(v) for k, v in d.get("actuator", {}).items()})


class Polys:
    """The exact polynomials of a `Setup` in its ring.

    Attributes
    ----------
    main : (1 - beta)(1 - eps_d) D^2 V - Psi' P Psi (the target without the error bound)
    E : the error bound Rhat^2 / beta (error monomials lowered into Newt(main), `error_monomials`)
    target : main - E
    gs : {name: (g0, g1)}: the constraints g0 + c g1 >= 0 on {V <= c} n piece n cell: "V" (c - V),
        "piece", "theta" (the cell), "w" (c Sigma_ww - w^2 with Sigma = P^-1, Cauchy-Schwarz).
    """

    def __init__(self, s: Setup, with_E: bool = True):
        self.s = s
        self.R = ring(s.piece)
        A, Y, T, W = self.R.gens()
        sc = s.scales
        one = self.R.from_dict({(0, 0, 0, 0): 1})
        self.one = one
        act = s.actuator
        T_s, L, b, r = (fq(act[k]) for k in ("T_s", "L", "b", "r"))
        th, w = fq(sc["st"]) * T, fq(sc["sw"]) * W
        Kx, Kv, Kt, Kw = (fq(k) for k in s.K)
        if s.piece == "lin":            # (U, Y, T, W): x from u = sigma = -K z
            v = fq(sc["sv"]) * Y
            u = fq(s.u0) * A
            x = -(u + Kv * v + Kt * th + Kw * w) / Kx
        elif s.piece == "line":         # (X, N, T, W): the shaft speed nu = sn N a variable, v = r (w + nu)
            x = fq(sc["sx"]) * A
            nu = fq(sc["sn"]) * Y
            v = r * (w + nu)
            u = 2 * T_s * one - 2 * b * nu
        else:                           # limit: (X, Y, T, W), u = 2 L
            x = fq(sc["sx"]) * A
            v = fq(sc["sv"]) * Y
            u = fq(s.u0) * one
        self.z = [x, v, th, w]
        self.u, self.theta, self.w = u, th, w
        self.nu = v / r - w             # the motors' shaft speed
        P = [[fq(p) for p in row] for row in s.P]
        self.V = sum((P[i][j] * self.z[i] * self.z[j] for i in range(4) for j in range(4)), 0 * one)
        self.sigma = -(Kx * x + Kv * v + Kt * th + Kw * w)
        self.D = self._theta_poly(s.approx.D)
        lo, hi = s.approx.lo_hi
        Sigma = flint.fmpq_mat(4, 4, [P[i][j] for i in range(4) for j in range(4)]).inv()
        self.Sigma_ww = Sigma[3, 3]
        if s.piece == "lin":     # |sigma| <= 2 L and |sigma + 2 b nu| <= 2 T_s (on the motor's line)
            g_piece, g_line = one - A * A, 4 * T_s * T_s * one - (u + 2 * b * self.nu) ** 2
        elif s.piece == "line":  # sigma >= u (= hi(nu)); T_s - L <= b nu (u <= 2 L), b nu <= T_s + L on the set
            g_piece, g_line = self.sigma - u, (b * self.nu - (T_s - L)) * ((T_s + L) * one - b * self.nu)
        else:                    # sigma >= 2 L and b nu <= T_s - L
            g_piece, g_line = self.sigma - 2 * L, (T_s - L) * one - b * self.nu
        self.gs = {"V": (-self.V, one), "piece": (g_piece, None), "line": (g_line, None),
                   "theta": ((th - fq(lo)) * (fq(hi) - th), None),
                   "w": (-w * w, self.Sigma_ww * one)}
        h = fq(s.h)
        lin = {"x": x + h * v, "v": v, "t": th + h * w, "w": w}
        self.Psi = {}
        for comp in COMPONENTS:
            acc = self.D * lin[comp]
            for t in s.approx.terms:
                if t.comp == comp:
                    ub = u ** t.b if s.approx.u_fixed is None else one
                    acc += self._theta_poly(t.coeffs) * w ** t.a * ub
            self.Psi[comp] = acc
        Psi = [self.Psi[c] for c in COMPONENTS]
        self.PPsi = [sum((P[i][k] * Psi[k] for k in range(4)), 0 * one) for i in range(4)]
        self.PsiPPsi = sum((Psi[i] * self.PPsi[i] for i in range(4)), 0 * one)
        self.main = self.D * self.D * fq((1 - s.beta) * (1 - s.eps_d)) * self.V - self.PsiPPsi
        if with_E:
            self.E = self._error_polynomial()
            self.target = self.main - self.E

    def _theta_poly(self, coeffs):
        out = 0 * self.one
        for k, c in enumerate(coeffs):
            if c:
                out += fq(c) * self.theta ** k
        return out

    def square_exponent(self, i, j, k):
        """The ring exponent of (theta^i w^j u^k)^2."""
        if self.s.piece == "lin":
            return (2 * k, 0, 2 * i, 2 * j)
        return (0, 0, 2 * i, 2 * j)     # limit: u is constant; line: |u| is lowered to u0 (`capping_map`)

    def capping_map(self):
        """[(comp, i, j, k, i2, j2, k2)]: each error monomial |theta|^i |w|^j |u|^k lowered to
        exponents (i2, j2, k2) until its square lies in Newt(main) and within the degree cap (the
        writer's choice, by linear programmes; the check only re-applies the stored map)."""
        s = self.s
        if s.capping is not None:
            return list(s.capping)
        from .newton import Hull
        hull = Hull([tuple(int(e) for e in m) for m in self.main.to_dict()] + [(0, 0, 0, 0)])
        cap = s.degree // 2
        out = []
        for e in s.approx.errors():
            ex = {"i": e.i, "j": e.j, "k": 0 if s.piece == "line" else e.k}   # line: u is not a monomial
            while sum(ex.values()) > cap or not hull.contains(self.square_exponent(ex["i"], ex["j"], ex["k"])):
                key = max((k for k in ("j", "k", "i") if ex[k]), key=lambda k: ex[k], default=None)
                if key is None:
                    break
                ex[key] -= 1
            out.append((e.comp, e.i, e.j, e.k, ex["i"], ex["j"], ex["k"]))
        return out

    def box(self):
        """The bounds used to lower error monomials: |theta| <= the cell's, |w| <= omega_A, |u| <= u0
        (each holds on {V <= c} n cell, the box by the check's containment test)."""
        s = self.s
        lo, hi = s.approx.lo_hi
        return max(abs(lo), abs(hi)), s.approx.omega_A, s.u0

    def error_monomials(self):
        """comp -> [(t, i, j, k)]: t |theta|^i |w|^j |u|^k after the capping map (merged)."""
        s = self.s
        bt, bw, bu = self.box()
        errs = s.approx.errors()
        cmap = self.capping_map()
        if len(cmap) != len(errs) or any((e.comp, e.i, e.j, e.k) != tuple(m[:4]) for e, m in zip(errs, cmap)):
            raise ValueError("the capping map does not match the error monomials")
        out = {c: [] for c in COMPONENTS}
        for e, (_, i, j, k, i2, j2, k2) in zip(errs, cmap):
            if not (0 <= i2 <= i and 0 <= j2 <= j and 0 <= k2 <= k):
                raise ValueError("the capping map raises an exponent")
            if s.approx.u_fixed is not None and k:
                raise ValueError("a saturated piece's error monomials carry no |u|")
            coef = e.coef * bt ** (i - i2) * bw ** (j - j2) * bu ** (k - k2)
            out[e.comp].append((coef, i2, j2, k2))
        merged = {}
        for comp, lst in out.items():
            acc = {}
            for coef, i, j, k in lst:
                acc[(i, j, k)] = acc.get((i, j, k), Fraction(0)) + coef
            merged[comp] = [(v, *key) for key, v in sorted(acc.items()) if v]
        return merged

    def monomial_square(self, i, j, k):
        """m^2 = theta^(2i) w^(2j) u^(2k) in the ring."""
        return self.theta ** (2 * i) * self.w ** (2 * j) * self.u ** (2 * k)

    def _error_polynomial(self):
        """Rhat^2 / beta with Rhat^2 >= r' P r: r' P r <= sum_i kappa_i rho_i^2 (kappa_i = sum_k |P_ik|),
        rho_i = sum over the groups G (error monomials of order 0, 1, and >= 2) of rho_iG,
        rho_i^2 <= n_G sum_G rho_iG^2 (n_G groups present), and
        rho_iG^2 <= (sum_j t_j mbar_j)(sum_j t_j m_j^2 / mbar_j) (Cauchy-Schwarz, any mbar_j > 0)."""
        s = self.s
        R2 = 0 * self.one
        for i, (comp, lst) in enumerate(self.error_monomials().items()):
            if not lst:
                continue
            kappa = sum(abs(p) for p in s.P[i])
            groups = {}
            for t, a, b, k in lst:
                groups.setdefault(min(a + b + k, 2), []).append((t, a, b, k))
            n_groups = len(groups)
            for grp in groups.values():
                tot = sum(t * s.mbar[(comp, a, b, k)] for t, a, b, k in grp)
                for t, a, b, k in grp:
                    mb = s.mbar[(comp, a, b, k)]
                    if mb <= 0:
                        raise ValueError("mbar must be positive")
                    R2 += fq(n_groups * kappa * tot * t / mb) * self.monomial_square(a, b, k)
        self.R2 = R2
        return R2 * fq(1 / s.beta)


# --- numerical choices (any positive values are valid; these balance the bound) -------------------
_POOL = {}


def law_float(z: np.ndarray, K, actuator: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sigma, nu, u) of rows z (float): the demand, the shaft speed and the held torque tau_v."""
    T_s, L, b, r = (float(actuator[k]) for k in ("T_s", "L", "b", "r"))
    K = np.array([float(k) for k in K])
    sigma = -z @ K
    nu = z[:, 1] / r - z[:, 3]
    hi = np.minimum(2 * L, 2 * T_s - 2 * b * nu)
    lo = np.maximum(-2 * L, -2 * T_s - 2 * b * nu)
    return sigma, nu, np.clip(sigma, lo, hi)


def in_piece(piece: str, z: np.ndarray, K, actuator: dict) -> np.ndarray:
    """Whether each row z lies in `piece` (the upper side; "lin" is symmetric)."""
    T_s, L, b = (float(actuator[k]) for k in ("T_s", "L", "b"))
    sigma, nu, _ = law_float(z, K, actuator)
    if piece == "lin":
        return (np.abs(sigma) <= 2 * L) & (np.abs(sigma + 2 * b * nu) <= 2 * T_s)
    if piece == "limit":
        return (sigma >= 2 * L) & (b * nu <= T_s - L)
    return (sigma >= 2 * T_s - 2 * b * nu) & (b * nu >= T_s - L)


def sample_piece(setup_like: Setup, c: float, n: int = 20000, seed: int = 0) -> np.ndarray:
    """Points z of {V <= c} in the piece and cell (float; at most n), from one pool of 400,000
    points uniform in {V <= c} per (P, c), for the choice of mbar."""
    P = np.array([[float(x) for x in r] for r in setup_like.P])
    key = (P.tobytes(), float(c), seed)
    if key not in _POOL:
        rng = np.random.default_rng(seed)
        L = np.linalg.cholesky(P)
        w = rng.standard_normal((400000, 4))
        w /= np.linalg.norm(w, axis=1, keepdims=True)
        _POOL.clear()
        _POOL[key] = np.linalg.solve(L.T, w.T).T * np.sqrt(c) * rng.uniform(0, 1, (400000, 1)) ** 0.25
    z = _POOL[key]
    keep = in_piece(setup_like.piece, z, setup_like.K, setup_like.actuator)
    lo, hi = (float(x) for x in setup_like.approx.lo_hi)
    keep &= (z[:, 2] >= lo) & (z[:, 2] <= hi)
    return z[keep][:n]


def choose_weights(setup: Setup, c: float) -> Setup:
    """mbar (the largest value of each error monomial) from samples of the piece at level c.
    Returns `setup` with them and the capping map filled in (3 digits)."""
    from .rigorous import _round_up
    z = sample_piece(setup, c)
    if not len(z):   # the piece misses the cell at this level: the box corner (any positive value)
        lo, hi = setup.approx.lo_hi
        z = np.array([[0.0, 0.0, float(max(abs(lo), abs(hi))), float(setup.approx.omega_A)]])
    th, w = np.abs(z[:, 2]), np.abs(z[:, 3])
    u = np.abs(law_float(z, setup.K, setup.actuator)[2])
    pol = Polys(setup, with_E=False)
    setup = Setup(**{**setup.__dict__, "capping": pol.capping_map()})
    pol.s = setup
    mons = pol.error_monomials()
    mbar = {}
    for comp, lst in mons.items():
        for _t, i, j, k in lst:
            m = th**i * w**j * u**k
            mbar[(comp, i, j, k)] = _round_up(Fraction(max(float(m.max()), 1e-30)), 3)
    return Setup(**{**setup.__dict__, "mbar": mbar})
