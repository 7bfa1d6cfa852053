"""A second certificate of the LQR set, independent of the SOS one: branch and bound on
D(z) = V(F(z)) - V(z) with the generated interval flavour.

F is the map the simulator iterates over one control period (`twip.verify.region_of_attraction.
period_map`): the generated ``control_lqr_direct`` at rest, its torques held, `substeps` RK4 steps of
the generated ``xdot`` (the RK4 formula of `twip.simulation.loop.closed_loop.rk4`, exact real
arithmetic on its double coefficients). The position error e_xv is the law's own integrator (its
controller-state slot, updated by the law: e_xv + dt e_v, bounded at +-2 m), not the plant's x_v: the
law reads it from its state and F's first component is the law's update of it. The plant's DC motor
gives the command wherever |b nu| <= T_s + L (`model.actuator_lemma`): every box checks that.
V = z' P z, the P of the sampled certificate. The claim: D(z) < 0 on {r_in <= V <= c}, and on
{V <= r_in} too, so {V <= c} is invariant and every run from it converges to rest.

- The annulus is covered by boxes in y = T^-1 z (T' P T ~ I, so V ~ |y|^2). On a box with centre y_c
  (z_c = T y_c) the mean-value form bounds D from above:
      D(y) = D(y_c) + 2 d' (J' P F_c - T' P z_c) + d' (J' P J - T' P T) d,   d = y - y_c,
  J an enclosure of dF/dy over the box (the `gradients.Gradients` runtime on the generated code; where
  the law's saturation is not decided on the box, the hull of its pieces' gradients, valid for the
  continuous, piecewise-affine torque), F_c and D(y_c) enclosures at the centre. Boxes outside the
  annulus are dropped (exactly, in interval arithmetic); a box whose bound is not < 0 is split.
- The ball {V <= r_in} lies where no torque is at its limit; there F(0) = 0, so F(z) = J_bar z with
  J_bar in the enclosure [J] of dF/dz over the ball's box, and D(z) = z'(J_bar' P J_bar - P) z < 0 when
  ||P^(1/2) J P^(-1/2)||_2 < 1 for every J in [J]: checked in exact rationals (LDL') on the interval
  matrix's centre with its radius (Frobenius) as the margin.

Not covered: the exact flow (this is the RK4 map; the SOS certificate is the exact flow's), float
rounding of the simulator itself, float32, sensors, the saturation_time criterion.
"""

from __future__ import annotations

import math
import time
from fractions import Fraction

import numpy as np

from ...params.names import ControllerState, State
from .gradients import Gradients, Seeded

FORWARD = ("x_v", "v", "theta", "theta_dot")
#: The level of the shipped certificate and the ball about rest (V <= R_IN) proven by the norm bound.
LEVEL, R_IN = 10.0, 0.01
#: Boxes per batch, boxes at most, and the initial grid's half-width count per axis.
BATCH, MAX_BOXES, GRID = 2048, 400_000, 2


class PeriodMap:
    """F and its Jacobian over boxes of y (z = T y), with the generated interval code."""

    def __init__(self, inputs, P: np.ndarray):
        from ...simulation.scenarios.scenario_runs import simulation_settings
        from .theorems12 import interval_module
        self.I = interval_module()
        self.iv = self.I.RUNTIME
        self.k = np.asarray(inputs.gains(), dtype=float)
        self.p = np.asarray(inputs.params.vector(), dtype=float)
        settings = simulation_settings(inputs.scenarios, inputs.params)
        self.substeps = int(settings["substeps"])
        self.h = float(inputs.control.dt) / self.substeps
        self.P = np.asarray(P, dtype=float)
        self.forward = [int(State[n]) for n in FORWARD]
        lqr = inputs.control.gains["lqr"]
        self.K = np.array([lqr[k] for k in ("k_e_xv", "k_e_v", "k_theta", "k_theta_dot")])
        # y: the coordinates that make P and the decrease's Q + K'RK both diagonal (T'PT ~ I), so that
        # the second-order term of D is nearly diagonal and negative (its Gershgorin bound <= 0)
        from scipy.linalg import eigh
        Q = np.diag([lqr[q] for q in ("q_e_xv", "q_e_v", "q_theta", "q_theta_dot")])
        Q = Q + lqr["r_v"] * np.outer(self.K, self.K)
        self.T = eigh(Q, self.P)[1]
        control = inputs.control
        self.b = control.stall_torque / control.no_load_speed
        self.bound_nu = (control.stall_torque + control.torque_limit) / self.b
        self.r = float(inputs.params.values["r"])

    # -- interval linear algebra ------------------------------------------------------------------
    def _matvec(self, M, lo, hi):
        """Enclosure of M y over the boxes [lo, hi] (M a float matrix, taken as exact)."""
        out_lo = np.zeros((M.shape[0],) + lo.shape[1:])
        out_hi = np.zeros_like(out_lo)
        for i in range(M.shape[0]):
            acc = (np.zeros(lo.shape[1:]), np.zeros(lo.shape[1:]))
            for j in range(M.shape[1]):
                acc = self.iv.add(acc, self.iv.mul(self.iv.const(M[i, j]), (lo[j], hi[j])))
            out_lo[i], out_hi[i] = acc
        return out_lo, out_hi

    def _state(self, zlo, zhi):
        n = zlo.shape[1]
        xlo, xhi = np.zeros((8, n)), np.zeros((8, n))
        xlo[self.forward], xhi[self.forward] = zlo, zhi
        return xlo, xhi

    def _ports(self, n, e_xv=None, grad=None):
        """The law's reference (rest), controller state (started; e_xv, the integrator the law reads
        its position error from: the points or the interval (lo, hi) `e_xv`, with the gradient rows
        `grad` (4, n) when given), gains and parameters."""
        r = np.zeros((7, n))
        c = np.zeros((22, n))
        c[ControllerState.started] = 1.0
        if e_xv is not None and grad is None:
            c[ControllerState.e_xv] = e_xv
        elif grad is not None:
            lo, hi = c.copy(), c.copy()
            lo[ControllerState.e_xv], hi[ControllerState.e_xv] = e_xv
            cg = np.zeros((22,) + grad.shape)
            cg[ControllerState.e_xv] = grad
            c = Seeded(lo, hi, grad=(cg, cg.copy()))
        return r, c, np.repeat(self.k[:, None], n, 1), np.repeat(self.p[:, None], n, 1)

    def _piece_hull(self, n):
        """(lo, hi) (2, 4, n): the hull of the law's pieces' gradients per wheel w.r.t. y."""
        lin = -(self.K @ self.T) / 2.0
        nu = np.zeros(4)
        nu[1], nu[3] = 1.0 / self.r, -1.0
        line = -self.b * (nu @ self.T)
        rows = np.vstack([np.zeros(4), lin, line])
        lo, hi = rows.min(0), rows.max(0)
        lo, hi = lo - 1e-12 * (1 + np.abs(lo)), hi + 1e-12 * (1 + np.abs(hi))
        return (np.broadcast_to(lo[None, :, None], (2, 4, n)).copy(),
                np.broadcast_to(hi[None, :, None], (2, 4, n)).copy())

    def on_line(self, zlo, zhi):
        """Whether the actuator lemma's |b nu| <= T_s + L holds on each box."""
        nu = self._matvec(np.array([[0.0, 1.0 / self.r, 0.0, -1.0]]), zlo, zhi)
        return (nu[0][0] >= -self.bound_nu) & (nu[1][0] <= self.bound_nu)

    def centre(self, z):
        """Enclosure (lo, hi) (4, n) of F at the points z (4, n)."""
        n = z.shape[1]
        x = self._state(z, z)
        u, c_next = self.I.control_lqr_direct(x, *self._ports(n, e_xv=z[0]))[:2]
        p = np.repeat(self.p[:, None], n, 1)
        for _ in range(self.substeps):
            x = self._rk4_plain(x, u, p)
        lo, hi = x[0][self.forward], x[1][self.forward]
        lo[0], hi[0] = c_next[0][ControllerState.e_xv], c_next[1][ControllerState.e_xv]   # the law's e_xv
        return lo, hi

    def _rk4_plain(self, x, u, p):
        iv, h = self.iv, self.h
        k1 = self.I.xdot(x, u, p)
        k2 = self.I.xdot(iv.add(x, iv.mul(iv.const(0.5 * h), k1)), u, p)
        k3 = self.I.xdot(iv.add(x, iv.mul(iv.const(0.5 * h), k2)), u, p)
        k4 = self.I.xdot(iv.add(x, iv.mul(iv.const(h), k3)), u, p)
        total = iv.add(iv.add(k1, iv.mul(iv.const(2.0), k2)), iv.add(iv.mul(iv.const(2.0), k3), k4))
        return iv.add(x, iv.mul(iv.const(h / 6.0), total))

    def jacobian(self, ylo, yhi):
        """(F over the boxes (lo, hi) (4, n), dF/dy (lo, hi) (4, 4, n), lemma ok (n,))."""
        n = ylo.shape[1]
        zlo, zhi = self._matvec(self.T, ylo, yhi)
        x = self._state(zlo, zhi)
        grad = np.zeros((8, 4, n))
        grad[self.forward] = np.repeat(self.T[:, :, None], n, 2)
        rt = Gradients(self.iv, 4)
        ports = self._ports(n, e_xv=(zlo[0], zhi[0]), grad=np.repeat(self.T[0][:, None], n, 1))
        (u_v, u_g), (c_v, c_g), _ = self.I.control_lqr_direct(Seeded(*x, grad=(grad, grad.copy())), *ports, rt=rt)
        bad = ~(np.isfinite(u_g[0]) & np.isfinite(u_g[1])).all(axis=(0, 1))
        if bad.any():
            hull = self._piece_hull(n)
            u_g = (np.where(bad, hull[0], u_g[0]), np.where(bad, hull[1], u_g[1]))
        p = np.repeat(self.p[:, None], n, 1)
        xv, xg = x, (grad, grad.copy())
        for _ in range(self.substeps):
            xv, xg = self._rk4_grad(rt, (xv, xg), (u_v, u_g), p)
        f, e = self.forward, ControllerState.e_xv
        values, grads = (xv[0][f], xv[1][f]), (xg[0][f], xg[1][f])
        for bound in (0, 1):   # the first component: the law's e_xv, not the plant's x_v
            values[bound][0], grads[bound][0] = c_v[bound][e], c_g[bound][e]
        return values, grads, self.on_line(zlo, zhi)

    def _rk4_grad(self, rt, x, u, p):
        iv, h = self.iv, self.h

        def f(state):
            """F."""
            return self.I.xdot(Seeded(*state[0], grad=state[1]), Seeded(*u[0], grad=u[1]), p, rt=rt)

        def axpy(a, k, state):   # state + a k, values and gradients
            """Axpy."""
            return (iv.add(state[0], iv.mul(iv.const(a), k[0])), iv.add(state[1], iv.mul(iv.const(a), k[1])))
        k1 = f(x)
        k2 = f(axpy(0.5 * h, k1, x))
        k3 = f(axpy(0.5 * h, k2, x))
        k4 = f(axpy(h, k3, x))
        total = axpy(2.0, k3, axpy(2.0, k2, k1))
        total = (iv.add(total[0], k4[0]), iv.add(total[1], k4[1]))
        return axpy(h / 6.0, total, x)


def decrease_bound(F: PeriodMap, ylo, yhi):
    """Upper bounds of D over the boxes (the mean-value form of the module docstring), and the lemma.

    The centre is the float point z* = fl(T y_c), y* = T^-1 z*; |y* - y_c| <= cond(T) 4 eps |y_c| (cond(T) =
    cond(P)^(1/2), a few hundred), so the half-widths are widened by 1e-10 (1 + |y_c|), far above that."""
    iv = F.iv
    n = ylo.shape[1]
    yc = 0.5 * (ylo + yhi)
    half = 0.5 * (yhi - ylo) + 1e-10 * (1.0 + np.abs(yc).max(axis=0))
    zs = F.T @ yc                                      # z*, a float point (exact as it is)
    Fc = F.centre(zs)
    _, J, ok = F.jacobian(ylo, yhi)
    Pc = [[iv.const(F.P[i, j]) for j in range(4)] for i in range(4)]
    Tc = [[iv.const(F.T[i, j]) for j in range(4)] for i in range(4)]

    def vec(a, i):
        """Vec."""
        return a[0][i], a[1][i]

    def apply_P(a):               # P a, a an interval vector (4, n)
        """Apply p."""
        out = []
        for i in range(4):
            acc = iv.const(0.0)
            for j in range(4):
                acc = iv.add(acc, iv.mul(Pc[i][j], vec(a, j)))
            out.append(acc)
        return out

    def dot(a, b):                # a' b, lists of intervals
        """Dot."""
        acc = iv.const(0.0)
        for x, y in zip(a, b):
            acc = iv.add(acc, iv.mul(x, y))
        return acc
    zpt = (zs, zs)
    PF, Pz = apply_P(Fc), apply_P(zpt)
    D_c = iv.sub(dot([vec(Fc, i) for i in range(4)], PF), dot([vec(zpt, i) for i in range(4)], Pz))
    columns = [[(J[0][i, k], J[1][i, k]) for i in range(4)] for k in range(4)]
    g = [np.maximum(*(np.abs(e) for e in iv.mul(iv.const(2.0), iv.sub(dot(columns[k], PF),
                                                                     dot([Tc[i][k] for i in range(4)], Pz)))))
         for k in range(4)]
    PJ = [apply_P((np.array([c[0] for c in columns[l]]), np.array([c[1] for c in columns[l]]))) for l in range(4)]
    PT = [apply_P((np.repeat(F.T[:, l][:, None], n, 1), np.repeat(F.T[:, l][:, None], n, 1))) for l in range(4)]
    # D <= D(y*) + sum_k max_{|d_k| <= h_k} (g_k d_k + M_kk d_k^2) + sum_{k != l} |M_kl| h_k h_l,
    # M = J' P J - T' P T (interval; nearly diagonal and negative in these coordinates), |g_k| <= g[k]
    bound = D_c[1]
    for k in range(4):
        for l in range(4):
            m = iv.sub(dot(columns[k], PJ[l]), dot([Tc[i][k] for i in range(4)], PT[l]))
            if k != l:
                size = np.maximum(np.abs(m[0]), np.abs(m[1]))
                bound = iv.add((bound, bound), iv.mul((size, size), iv.mul((half[k], half[k]), (half[l], half[l]))))[1]
                continue
            a, h, gk = m[1], half[k], g[k]
            with np.errstate(divide="ignore", invalid="ignore"):
                vertex = iv.div(iv.mul((gk, gk), (gk, gk)), iv.mul(iv.const(-4.0), (a, a)))[1]
            edge = iv.add(iv.mul((gk, gk), (h, h)), iv.mul((a, a), iv.mul((h, h), (h, h))))[1]
            inside = (a < 0) & (gk <= -2.0 * a * h * (1 - 1e-12))
            bound = iv.add((bound, bound), (np.where(inside, vertex, edge),) * 2)[1]
    return bound, ok


def _annulus(F: PeriodMap, ylo, yhi, r_in: float, c: float):
    """(outside {V <= c}, inside {V < r_in}) of each box, by interval enclosures of V(T y)."""
    iv = F.iv
    z = F._matvec(F.T, ylo, yhi)
    acc = iv.const(0.0)
    for i in range(4):
        for j in range(4):
            acc = iv.add(acc, iv.mul(iv.mul(iv.const(F.P[i, j]), (z[0][i], z[1][i])), (z[0][j], z[1][j])))
    # V(T y) >= |y|^2 (1 - e) for y-boxes too: the nearest point's |y|^2 bounds it more tightly
    near = np.where(ylo > 0, ylo, np.where(yhi < 0, -yhi, 0.0))
    far = np.maximum(np.abs(ylo), np.abs(yhi))
    TPT = F.T.T @ F.P @ F.T
    e = np.abs(TPT - np.eye(4)).sum() + 1e-12
    v_lo = np.maximum(acc[0], (near ** 2).sum(0) * (1 - e))
    v_hi = np.minimum(acc[1], (far ** 2).sum(0) * (1 + e))
    return v_lo > c, v_hi < r_in


def ball_check(F: PeriodMap, r_in: float) -> tuple[bool, str]:
    """D < 0 on {V <= r_in} (module docstring): the law unsaturated on the ball's box, and the norm
    of P^(1/2) J P^(-1/2) below 1 for every J of the enclosure, in exact rationals."""
    from .exact import min_pivot
    rad = math.sqrt(r_in) * (1 + 1e-9)
    ylo, yhi = np.full((4, 1), -rad), np.full((4, 1), rad)
    _, J, ok = F.jacobian(ylo, yhi)
    if not ok[0]:
        return False, "the actuator lemma fails on the ball"
    # the law is linear on the ball: its gradient must be decided (finite) there; J is dF/dy = (dF/dz) T
    Jy = (J[0][:, :, 0], J[1][:, :, 0])
    if not (np.isfinite(Jy[0]).all() and np.isfinite(Jy[1]).all()):
        return False, "the Jacobian is not finite on the ball"
    # In y-coordinates V(F) = F' P F with F = J_bar y and V(y) ~ y' (T'PT) y: need J'PJ < T'PT for all J.
    centre, radius = 0.5 * (Jy[0] + Jy[1]), 0.5 * (Jy[1] - Jy[0])
    S = np.linalg.cholesky(F.P).T               # P = S' S
    # ||S J T^-1 ...||: work with A = S J (z-space rows); need A' A < T' P T = (S T)'(S T)
    A_c = S @ centre
    A_r = np.abs(S) @ radius
    N = S @ F.T
    delta = float(np.sqrt((A_r ** 2).sum()))       # ||A - A_c||_2 <= ||.||_F <= delta
    # sufficient: sigma_max(A_c N^-1) + delta ||N^-1||_2 < 1, checked as M = (1 - m)^2 N'N - A_c'A_c > 0 exactly
    Ninv_norm = float(np.linalg.norm(np.linalg.inv(N), 2)) * (1 + 1e-9)
    m = delta * Ninv_norm
    if not m < 1:
        return False, f"the Jacobian's enclosure is too wide on the ball (margin {m:.3g})"
    fr = lambda x: Fraction(float(x))                                 # noqa: E731 - exact binary values
    NtN = [[sum(fr(N[k, i]) * fr(N[k, j]) for k in range(4)) for j in range(4)] for i in range(4)]
    AtA = [[sum(fr(A_c[k, i]) * fr(A_c[k, j]) for k in range(4)) for j in range(4)] for i in range(4)]
    scale = (1 - Fraction(m) * (1 + Fraction(1, 10**6))) ** 2
    M = [[scale * NtN[i][j] - AtA[i][j] for j in range(4)] for i in range(4)]
    if min_pivot(M) is None:
        return False, "sigma_max of the Jacobian in the P-metric is not below 1 on the ball"
    return True, f"||P^(1/2) J P^(-1/2)|| < 1 on the ball (enclosure margin {m:.3g})"


def certify(inputs, P, c: float, r_in: float, max_boxes: int = MAX_BOXES, say=None) -> dict:
    """The branch and bound at level c (the annulus r_in <= V <= c and the ball V <= r_in)."""
    began = time.perf_counter()
    F = PeriodMap(inputs, P)
    ball_ok, ball_text = ball_check(F, r_in)
    rad = math.sqrt(c) * (1 + 1e-9)
    edges = np.linspace(-rad, rad, 2 * GRID + 1)
    grid = np.array(np.meshgrid(*[np.arange(2 * GRID)] * 4, indexing="ij")).reshape(4, -1)
    queue_lo, queue_hi = edges[grid], edges[grid + 1]
    proven = boxes = dropped = 0
    failed = None
    worst = -np.inf
    while queue_lo.shape[1] and boxes < max_boxes:
        lo, hi = queue_lo[:, :BATCH], queue_hi[:, :BATCH]
        queue_lo, queue_hi = queue_lo[:, BATCH:], queue_hi[:, BATCH:]
        boxes += lo.shape[1]
        out, inner = _annulus(F, lo, hi, r_in, c)
        keep = ~out & ~inner
        dropped += int((~keep).sum())
        lo, hi = lo[:, keep], hi[:, keep]
        if not lo.shape[1]:
            continue
        bound, ok = decrease_bound(F, lo, hi)
        good = (bound < 0) & ok
        proven += int(good.sum())
        if good.any():
            worst = max(worst, float(bound[good].max()))
        split_lo, split_hi = lo[:, ~good], hi[:, ~good]
        if split_lo.shape[1]:
            widths = split_hi - split_lo
            if widths.max() < 1e-6:
                failed = (split_lo[:, 0] + split_hi[:, 0]) / 2
                break
            k = np.argmax(widths, axis=0)
            mid = 0.5 * (split_lo[k, np.arange(split_lo.shape[1])] + split_hi[k, np.arange(split_lo.shape[1])])
            left_hi, right_lo = split_hi.copy(), split_lo.copy()
            left_hi[k, np.arange(len(k))] = mid
            right_lo[k, np.arange(len(k))] = mid
            queue_lo = np.concatenate([queue_lo, split_lo, right_lo], axis=1)
            queue_hi = np.concatenate([queue_hi, left_hi, split_hi], axis=1)
        if say and boxes % (20 * BATCH) < BATCH:
            say(f"  bnb c = {c:g}: {boxes} boxes, {proven} proven, {queue_lo.shape[1]} open")
    complete = not queue_lo.shape[1] and failed is None
    return {"level": c, "r_in": r_in, "proven": bool(complete and ball_ok), "ball": ball_text, "ball_ok": ball_ok,
            "boxes": boxes, "proven_boxes": proven, "dropped_boxes": dropped, "open_boxes": int(queue_lo.shape[1]),
            "worst_bound": worst, "seconds": time.perf_counter() - began,
            "stuck_at": None if failed is None else (F.T @ failed).tolist()}
