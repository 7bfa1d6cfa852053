"""Falsification: the smallest level at which a trajectory search finds V not falling over a period.

c_f = inf { V(z) : V(F(z)) >= V(z) }, F the one-period map of the saturated 1 kHz loop at rest.
Two maps: the simulation's (the generated controller and one RK4 step of the generated plant per
period, `twip.verify.region_of_attraction.period_map`) and the exact held-input flow (fine RK4
substeps of the same model, `exact_map`). The search: the first radius along each of many random
rays (uniform in the P-metric) where V stops falling, then local minimisation of that radius over
the direction (Nelder-Mead on the unit sphere) from the best rays. Any point it returns is a
counterexample (evaluated, not proven); the minimum it reports bounds the true c_f from above.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize


def generated_map(inputs=None):
    """z (4, m) -> z one period later under the simulation (generated controller + RK4 plant)."""
    from ...params.names import State
    from .. import region_of_attraction as roa
    from .lyapunov import verify_inputs
    F = roa.period_map(inputs or verify_inputs(), roa.CERTIFIED)
    forward = [State[n] for n in roa.FORWARD_STATES]
    return lambda z: F(z)[0][forward]


def exact_map(fm, substeps: int = 16):
    """z (4, m) -> the held-input flow over one period (u the law's torque with the drive's limit and
    the motor's line), by `substeps` RK4 steps of the exact model (`model.ForwardModel.rhs_float`):
    error ~ (h/substeps)^5."""
    from .problem import law_float
    f = fm.rhs_float()
    inputs = fm.inputs
    actuator = {"T_s": inputs.stall_torque, "L": inputs.torque_limit, "b": inputs.damping, "r": inputs.params["r"]}
    h = float(inputs.dt)

    def rhs(y, u):
        """Rhs."""
        av, at = f(y[2], y[3], u)
        return np.array([y[1], av, y[3], at])

    def F(z):
        """F."""
        y = np.array(z, dtype=float)
        u = law_float(y.T, inputs.K, actuator)[2]
        dt = h / substeps
        for _ in range(substeps):
            k1 = rhs(y, u)
            k2 = rhs(y + dt / 2 * k1, u)
            k3 = rhs(y + dt / 2 * k2, u)
            k4 = rhs(y + dt * k3, u)
            y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return y
    return F


def first_crossing(F, P, dirs, levels):
    """Per direction (columns of dirs, V(dir) = 1): the first level of `levels` at which V(F(z)) >=
    V(z) along the ray (inf when none), and the one before it."""
    m = dirs.shape[1]
    first = np.full(m, np.inf)
    before = np.zeros(m)
    for c in levels:
        z = dirs * math.sqrt(c)
        z1 = F(z)
        drop = np.einsum("im,ij,jm->m", z, P, z) - np.einsum("im,ij,jm->m", z1, P, z1)
        hit = ~(drop > 0) & ~np.isfinite(first)
        first[hit] = c
        before[~np.isfinite(first)] = c
    return first, before


def crossing_level(F, P, d, lo, hi, iters: int = 40) -> float:
    """Bisection for the level along direction d (V(d) = 1) where V stops falling, in [lo, hi]."""
    d = d.reshape(4, 1)

    def bad(c):
        """Bad."""
        z = d * math.sqrt(c)
        z1 = np.asarray(F(z), dtype=float).reshape(4, -1)
        return not ((z.T @ P @ z).item() - (z1.T @ P @ z1).item() > 0)
    if not bad(hi):
        return math.inf
    for _ in range(iters):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if bad(mid) else (mid, hi)
    return hi


def search(F, P, n_dirs: int = 100000, levels=None, starts: int = 8, seed: int = 1, say=None):
    """The smallest level found where V does not fall, and the point. Returns (c_f, z_f, log)."""
    P = np.asarray(P, dtype=float)
    rng = np.random.default_rng(seed)
    L = np.linalg.cholesky(P)
    levels = np.arange(380.0, 560.0, 1.0) if levels is None else np.asarray(levels)
    w = rng.standard_normal((4, n_dirs))
    w /= np.linalg.norm(w, axis=0, keepdims=True)
    dirs = np.linalg.solve(L.T, w)
    first, before = first_crossing(F, P, dirs, levels)
    order = np.argsort(first)[:starts]
    best = (math.inf, None)
    log = {"rays": n_dirs, "ray_min": float(first[order[0]])}

    def to_dir(x):
        """To dir."""
        v = np.linalg.solve(L.T, x / np.linalg.norm(x))
        return v

    for k in order:
        if not np.isfinite(first[k]):
            continue
        x0 = L.T @ dirs[:, k]
        lo0, hi0 = float(before[k]) - 20, float(first[k]) + 20

        def obj(x, lo0=lo0, hi0=hi0):
            """Obj."""
            c = crossing_level(F, P, to_dir(x), lo0, hi0, iters=30)
            return c if np.isfinite(c) else hi0 + 100
        r = minimize(obj, x0, method="Nelder-Mead", options={"xatol": 1e-7, "fatol": 1e-4, "maxiter": 400})
        c = crossing_level(F, P, to_dir(r.x), lo0, hi0, iters=60)
        if say:
            say(f"    start {k}: ray level {first[k]:.2f} -> local minimum {c:.4f}")
        if c < best[0]:
            best = (c, to_dir(r.x) * math.sqrt(c))
    log["best"] = best[0]
    return best[0], best[1], log
