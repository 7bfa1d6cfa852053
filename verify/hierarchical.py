"""The hierarchical surface S = alpha s_2 + s_3 (15): its zero dynamics and the sign of psi.

On S = 0 with the equivalent control tau_v = -phi_2 / psi (17), the (x_v, v, theta, theta_dot)
subsystem keeps three states: the zero dynamics. Linearized at upright rest they are
z_dot = Z z on the kernel of the surface's row C = (alpha c_2, alpha, c_3, 1), with
Z = N^+ (A - B C A / (C B)) N (N a basis of ker C), from the generated exact Jacobian.

psi = alpha g_2 + g_3 is the surface's input gain (16). Assumption (20) asks g > 0 and bounded
away from zero; the laws divide by psi (the `model_based` form) or rely on its sign (the
`printed` form). det Z psi = alpha c_2 (a_3 g_2 - a_2 g_3) whatever the sign of psi (a_2, a_3 the
tilt entries of the v and theta_ddot rows), and stable 3-state dynamics need det Z < 0: the sign of
psi that the zero dynamics need is that of -alpha c_2 (a_3 g_2 - a_2 g_3), negative for this
vehicle. psi crosses zero at alpha = -g_3 / g_2, where the equivalent control is singular.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import null_space

from ..figures import save, subplots
from ..params.names import State
from ..simulation.loop.backends import generated_module
from .check import Check, fmt

BLOCK = ("x_v", "v", "theta", "theta_dot")
#: Tilts over which psi must keep its sign and stay away from zero: 1 rad covers the peak tilt of
#: every shipped run except the hexagon's corners (whose pi/3 heading jumps are an artefact of
#: the reference, issue 7); the tilt where psi crosses zero is reported beside it.
PSI_THETA_ENVELOPE = 1.0
#: |psi| below this fraction of |g_3(0)| counts as touching zero (assumption (20)'s Gamma_m): the
#: equivalent control -phi_2 / psi would then need 50 times the torque it needs upright.
PSI_FLOOR_FRACTION = 0.02
#: A zero-dynamics eigenvalue with real part above this is unstable (the eigenvalues come from a
#: 3 x 3 matrix in double: rounding ~1e-12; zero itself is marginal and fails too).
ZERO_DYNAMICS_MAX_REAL = -1e-9


def _block(model: str, p, theta: float = 0.0):
    code = generated_module(model)
    x = np.zeros(len(State))
    x[State.theta] = theta
    A, B = (np.array(a).reshape(len(x), -1) for a in code.linearization(x, np.zeros(2), np.asarray(p, float)))
    index = [State[n] for n in BLOCK]
    b = (B[:, 0] + B[:, 1]) / 2          # d/d tau_v, tau_l = tau_r = tau_v / 2
    return A[np.ix_(index, index)], b[index]


def input_gains(model: str, p, theta) -> tuple[np.ndarray, np.ndarray]:
    """g_2 and g_3 of (5), (6) at tilts `theta` (array), from the generated fg."""
    code = generated_module(model)
    theta = np.atleast_1d(theta)
    x = np.zeros((len(State), len(theta)))
    x[State.theta] = theta
    g = np.array([code.fg(x[:, i], np.asarray(p, float))[1] for i in range(len(theta))])
    return g[:, 1], g[:, 2]


def zero_dynamics(model: str, p, alpha: float, c_2: float, c_3: float) -> np.ndarray:
    """Eigenvalues of the zero dynamics on S = 0, linearized at upright rest."""
    A, b = _block(model, p)
    C = np.array([alpha * c_2, alpha, c_3, 1.0])
    M = A - np.outer(b, C @ A) / (C @ b)
    N = null_space(C[None, :])
    return np.linalg.eigvals(np.linalg.pinv(N) @ M @ N)


def psi_required_sign(model: str, p, alpha: float, c_2: float) -> float:
    """The sign of psi that stable zero dynamics need: -sign(alpha c_2 (a_3 g_2 - a_2 g_3))."""
    A, b = _block(model, p)
    a_2, a_3, g_2, g_3 = A[1, 2], A[3, 2], b[1], b[3]
    return float(-np.sign(alpha * c_2 * (a_3 * g_2 - a_2 * g_3)))


def zero_dynamics_check(inputs, model: str = "derived") -> Check:
    """The ``zero-dynamics`` check: the dynamics on S = 0 are stable for these gains."""
    s = inputs.control.gains["sliding"]
    alpha, c_2, c_3 = s["alpha"], s["c_2"], s["c_3"]
    z = zero_dynamics(model, inputs.params.vector(), alpha, c_2, c_3)
    worst = float(z.real.max())
    shown = ", ".join(fmt(complex(w), 3) for w in sorted(z, key=lambda w: (w.real, w.imag)))
    passed = worst <= ZERO_DYNAMICS_MAX_REAL
    lines = [f"alpha = {alpha:g}, c_2 = {c_2:g}, c_3 = {c_3:g} (`{inputs.control.path.name}` [sliding]); model "
             f"`{model}` at upright rest.", "", f"Zero-dynamics eigenvalues on S = 0: **{shown}** 1/s "
             f"(largest real part {worst:.4g}; FAIL above {ZERO_DYNAMICS_MAX_REAL:g}).",
             "The discrete closed loop of the sliding-mode laws (section inner-loop-discrete) shows the same "
             "modes, sampled at the control period."]
    return Check("hierarchical-zero-dynamics", "Hierarchical surface: zero dynamics on S = 0", passed,
                 f"eigenvalues {shown}", lines,
                 {"alpha": alpha, "c_2": c_2, "c_3": c_3, "eigenvalues": [[float(w.real), float(w.imag)] for w in z]},
                 kind="hypothesis")


def psi_check(inputs, model: str = "derived") -> Check:
    """The ``psi-sign`` check: psi = alpha g_2 + g_3 keeps its sign over the tilt envelope."""
    s = inputs.control.gains["sliding"]
    alpha, c_2 = s["alpha"], s["c_2"]
    p = inputs.params.vector()
    theta = np.linspace(-PSI_THETA_ENVELOPE, PSI_THETA_ENVELOPE, 401)
    g_2, g_3 = input_gains(model, p, theta)
    psi = alpha * g_2 + g_3
    upright = len(theta) // 2
    crossing_alpha = float(-g_3[upright] / g_2[upright])
    need = psi_required_sign(model, p, alpha, c_2)
    floor = PSI_FLOOR_FRACTION * abs(g_3[upright])
    form = inputs.control.rasmc_form
    # the printed form applies tau_nom + tau_com without dividing by psi: it needs psi > 0 as (20) says
    printed_needs = 1.0
    wide = np.linspace(0.0, np.pi / 2, 1571)
    g_2w, g_3w = input_gains(model, p, wide)
    psi_w = alpha * g_2w + g_3w
    flips = np.nonzero(np.sign(psi_w) != np.sign(psi_w[0]))[0]
    crossing_theta = float(wide[flips[0]]) if len(flips) else None
    problems = []
    if not np.all(np.sign(psi) == need):
        problems.append(f"psi does not keep the sign {need:+.0f} the zero dynamics need over |theta| <= "
                        f"{PSI_THETA_ENVELOPE:g} rad")
    if np.abs(psi).min() < floor:
        problems.append(f"|psi| falls to {np.abs(psi).min():.3g} < {floor:.3g} (singular equivalent control)")
    if form == "printed" and need != printed_needs:
        problems.append("the printed form (no division by psi) needs psi > 0, the zero dynamics psi < 0")
    lines = [
        f"alpha = {alpha:g}; psi(0) = {psi[upright]:.4g} (g_2 = {g_2[upright]:.4g}, g_3 = {g_3[upright]:.4g}); over "
        f"|theta| <= {PSI_THETA_ENVELOPE:g} rad psi is in [{psi.min():.4g}, {psi.max():.4g}].",
        f"psi(0) changes sign at alpha = -g_3/g_2 = **{crossing_alpha:.4g}**. At this alpha psi first changes sign "
        f"at |theta| = {f'{crossing_theta:.3g} rad' if crossing_theta is not None else 'no tilt below pi/2'}.",
        f"Sign the zero dynamics need: {need:+.0f}. Assumption (20) as printed (g > 0) is "
        f"{'met' if psi.min() > 0 else 'not met'} by psi; with the `{form}` 2-RASMC form "
        + ("the law divides by psi, so what it needs is a fixed sign and |psi| >= "
           f"{floor:.3g} ({PSI_FLOOR_FRACTION:g} |g_3(0)|)." if form == "model_based"
           else "the law does not divide by psi, so it needs psi > 0."),
    ] + [f"- **{p_}**" for p_ in problems]
    numbers = {"alpha": alpha, "psi_upright": float(psi[upright]), "psi_min": float(psi.min()),
               "psi_max": float(psi.max()), "crossing_alpha": crossing_alpha, "crossing_theta": crossing_theta,
               "required_sign": need, "floor": floor, "rasmc_form": form}
    summary = (f"psi in [{psi.min():.4g}, {psi.max():.4g}] over |theta| <= {PSI_THETA_ENVELOPE:g}, sign needed "
               f"{need:+.0f}; sign change at alpha = {crossing_alpha:.4g}") if not problems else "; ".join(problems)
    return Check("hierarchical-psi", "Hierarchical surface: the sign of psi = alpha g_2 + g_3 (assumption (20))",
                 not problems, summary, lines, numbers, kind="hypothesis")


def stability_map(model: str, p, alphas, c_2s, c_3s) -> np.ndarray:
    """Largest real part of the zero dynamics over the grid (alpha, c_2, c_3)."""
    out = np.empty((len(alphas), len(c_2s), len(c_3s)))
    for i, a in enumerate(alphas):
        for j, c2 in enumerate(c_2s):
            for k, c3 in enumerate(c_3s):
                out[i, j, k] = zero_dynamics(model, p, a, c2, c3).real.max()
    return out


def plot_map(inputs, path, model: str = "derived") -> None:
    """Two slices of the map through the configured point: (alpha, c_3) at its c_2, and (c_2, c_3)
    at its alpha; stable region shaded, psi(0) = 0 drawn, the configured point marked."""

    s = inputs.control.gains["sliding"]
    p = inputs.params.vector()
    alphas, c_2s, c_3s = np.linspace(0.25, 14, 56), np.linspace(0.05, 3, 40), np.linspace(0.1, 12, 48)
    g_2, g_3 = input_gains(model, p, 0.0)
    crossing = float(-g_3[0] / g_2[0])
    fig, axes = subplots(1, 2, figsize=(10, 4))
    slices = ((alphas, c_3s, stability_map(model, p, alphas, [s["c_2"]], c_3s)[:, 0, :], "alpha", s["alpha"]),
              (c_2s, c_3s, stability_map(model, p, [s["alpha"]], c_2s, c_3s)[0], "c_2", s["c_2"]))
    for ax, (xs, ys, worst, label, here) in zip(axes, slices):
        ax.contourf(xs, ys, (worst.T < ZERO_DYNAMICS_MAX_REAL).astype(float), levels=[-0.5, 0.5, 1.5],
                    colors=["#f4cccc", "#d9ead3"])
        ax.plot(here, s["c_3"], "k*", markersize=12, label="configured")
        if label == "alpha":
            ax.axvline(crossing, color="C3", linestyle="--", label=f"psi(0) = 0 (alpha = {crossing:.3g})")
        ax.set_xlabel(label)
        ax.set_ylabel("c_3")
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"zero dynamics at c_2 = {s['c_2']:g} (green: stable)")
    axes[1].set_title(f"zero dynamics at alpha = {s['alpha']:g} (green: stable)")
    fig.tight_layout()
    save(fig, path, dpi=110)
