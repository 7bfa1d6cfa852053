"""Theorems 1-2's hypothesis over a box: the rate of the lumped disturbance, bounded by branch and
bound on the interval flavour of the generated plant.

The super-twisting laws (12), (17) cancel the nominal model: tau = (-phi + u_stw) / g with the
controller's parameters p_n. On a plant with parameters p the surfaces obey s_dot = u_stw + d with

    d_1 = omega_dot(x, tau; p) - omega_dot(x, tau; p_n)                                (the omega loop)
    d_2 = alpha (v_dot(x, tau; p) - v_dot(x, tau; p_n)) + theta_ddot(x, tau; p) - theta_ddot(x, tau; p_n)

(the f and g terms the law does not cancel: the mass error). Between two samples the torques are
held, so d_dot = (A_row(x, tau; p) - A_row(x, tau; p_n)) . xdot(x, tau; p) with A = dF/dx of the
generated ``linearization``; A(p) - A(p_n) lies in dA/dm([m_n, m]) (m - m_n) (mean value in the body
mass, the gradient from `gradients.Gradients`), so the bound vanishes with the mass error. The box:
(theta, theta_dot, v, omega) and both wheel torques within the drive's limit, the plant's mass in a
range about the nominal one. Theorems 1-2 need |d_dot| <= L with L admitted by the gains
(`twip.verify.lyapunov.super_twisting_lipschitz_bound`). PROVEN: the branch and bound's upper bound
of |d_dot| over every sub-box is <= L. REFUTED: at one point (and mass) the enclosure's lower bound
of |d_dot| is > L. The largest mass error for which it is proven over the state box is found by
bisection.

Not covered: the jumps of d at the samples ((B(p) - B(p_n)) times the torque's step, a rate only
in the sense of the discrete law), the zero-order hold itself (the theorems are continuous-time),
the sensors, float32.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ...params.names import Parameter, State
from ..lyapunov import super_twisting_lipschitz_bound
from .gradients import Gradients, Seeded

#: The stated operating box: half-widths of theta [rad], theta_dot [rad/s], v [m/s], omega [rad/s]
#: (v the outer loops' v_d limit; a turn of the circle's 0.5 rad/s with margin).
OPERATING_BOX = {"theta": 0.2, "theta_dot": 2.0, "v": 1.1, "omega": 1.0}
#: The plant's body mass range [kg] of the check (the verify runs' mass step is 2 -> 3 kg).
MASS_RANGE = (2.0, 3.0)
#: Branch and bound: sub-boxes at most, per batch.
MAX_BOXES, BATCH = 40_000, 4096
#: The mass errors [kg] tried, largest first, for the largest one proven over the box.
MASS_ERRORS = (0.3, 0.1, 0.03, 0.01, 0.003, 0.001)
VARIABLES = ("theta", "theta_dot", "v", "omega", "tau_l", "tau_r")
LOOPS = {"s_1": ("k_1", "k_2"), "S": ("k_3", "k_4")}


@dataclass
class Outcome:
    """The verdict of one loop over one box."""

    loop: str
    L: float
    verdict: str                 # "PROVEN", "REFUTED" or "UNDECIDED"
    bound: float                 # the largest upper bound of |d_dot| over the proven sub-boxes
    boxes: int
    counterexample: dict | None = None
    seconds: float = 0.0
    notes: list = field(default_factory=list)


def _rates(I, x_lo, x_hi, u_lo, u_hi, p_plant, p_nom, alpha):
    """Enclosures (lo, hi) of d_dot of both loops for a batch of boxes (columns)."""
    m = int(Parameter.m)
    n = x_lo.shape[1]
    rt = Gradients(I.RUNTIME, 1)
    p_lo = np.repeat(p_plant[0][:, None], n, axis=1)
    p_hi = np.repeat(p_plant[1][:, None], n, axis=1)
    lo_m, hi_m = min(p_plant[0][m], p_nom[m]), max(p_plant[1][m], p_nom[m])
    p_lo[m], p_hi[m] = lo_m, hi_m
    (A, dA), _ = I.linearization((x_lo, x_hi), (u_lo, u_hi), Seeded(p_lo, p_hi, [m]), rt=rt)
    plant = (np.repeat(p_plant[0][:, None], n, 1), np.repeat(p_plant[1][:, None], n, 1))
    xdot = I.xdot((x_lo, x_hi), (u_lo, u_hi), plant)
    iv = I.RUNTIME
    dm = (np.full(n, p_plant[0][m] - p_nom[m]), np.full(n, p_plant[1][m] - p_nom[m]))
    dm = (np.nextafter(dm[0], -np.inf), np.nextafter(dm[1], np.inf))

    def row_rate(row):
        """Row rate."""
        total = iv.const(0.0)
        for j in range(8):
            k = row * 8 + j
            diff = iv.mul((dA[0][k, 0], dA[1][k, 0]), dm)
            total = iv.add(total, iv.mul(diff, (xdot[0][j], xdot[1][j])))
        return total
    d1 = row_rate(int(State.omega))
    d2 = iv.add(iv.mul(iv.const(alpha), row_rate(int(State.v))), row_rate(int(State.theta_dot)))
    return {"s_1": d1, "S": d2}


def _columns(boxes: np.ndarray):
    """Boxes (n, 6, 2) of VARIABLES -> x (lo, hi), u (lo, hi) arrays of the generated ports."""
    n = len(boxes)
    x_lo, x_hi = np.zeros((8, n)), np.zeros((8, n))
    for k, name in enumerate(VARIABLES[:4]):
        x_lo[State[name]], x_hi[State[name]] = boxes[:, k, 0], boxes[:, k, 1]
    return x_lo, x_hi, boxes[:, 4:, 0].T.copy(), boxes[:, 4:, 1].T.copy()


def branch_and_bound(I, box: np.ndarray, p_plant, p_nom, alpha: float, L: dict, max_boxes: int = MAX_BOXES,
                     loops=tuple(LOOPS)) -> dict:
    """Per loop of `loops`: its `Outcome` over `box` (6, 2) for the plant parameters' box `p_plant`."""
    out = {}
    for loop in loops:
        began = time.perf_counter()
        queue = [box.copy()]
        widths = box[:, 1] - box[:, 0]
        worst, used, counter = 0.0, 0, None
        while queue and used < max_boxes and counter is None:
            batch = np.array(queue[:BATCH])
            queue = queue[BATCH:]
            used += len(batch)
            lo, hi = _rates(I, *_columns(batch), p_plant, p_nom, alpha)[loop]
            upper = np.maximum(np.abs(lo), np.abs(hi))
            done = upper <= L[loop]
            worst = max(worst, float(upper[done].max()) if done.any() else 0.0)
            open_boxes = batch[~done]
            if len(open_boxes):
                centres = open_boxes.mean(axis=2)
                points = np.stack([centres, centres], axis=2)
                high_mass = (p_plant[1].copy(), p_plant[1].copy())
                plo, phi = _rates(I, *_columns(points), high_mass, p_nom, alpha)[loop]
                least = np.where(plo * phi > 0, np.minimum(np.abs(plo), np.abs(phi)), 0.0)
                if (least > L[loop]).any():
                    j = int(np.argmax(least))
                    counter = {"point": dict(zip(VARIABLES, centres[j].tolist())),
                               "mass": float(p_plant[1][int(Parameter.m)]), "rate_at_least": float(least[j])}
                    break
            for b in open_boxes:
                k = int(np.argmax((b[:, 1] - b[:, 0]) / np.where(widths > 0, widths, 1.0)))
                mid = 0.5 * (b[k, 0] + b[k, 1])
                left, right = b.copy(), b.copy()
                left[k, 1], right[k, 0] = mid, mid
                queue += [left, right]
        verdict = "REFUTED" if counter else ("PROVEN" if not queue else "UNDECIDED")
        out[loop] = Outcome(loop, L[loop], verdict, worst, used, counter, time.perf_counter() - began)
    return out


def interval_module(model: str = "derived"):
    """The generated interval module of `model` (``generated/<model>/interval.py``)."""
    import importlib

    from ...codegen.flavours import python_module
    return importlib.import_module(python_module(model, "interval"))


def operating_box(torque_limit: float, scale: float = 1.0) -> np.ndarray:
    """(6, 2): the stated operating box (times `scale`) and both torques within the drive's limit."""
    half = [OPERATING_BOX[k] * scale for k in VARIABLES[:4]] + [torque_limit, torque_limit]
    return np.array([[-h, h] for h in half])


def theorems12(inputs, mass_range=MASS_RANGE, max_boxes: int = MAX_BOXES, budget: int = 2 * BATCH,
               say=None) -> dict:
    """The hypothesis of Theorems 1-2 over the operating box for the plant masses `mass_range`, and
    the largest mass error (about the nominal mass) for which it is proven. Returns a dict of numbers."""
    I = interval_module()
    began = time.perf_counter()
    sliding = inputs.control.gains["sliding"]
    L = {loop: super_twisting_lipschitz_bound(sliding[a], sliding[b]) for loop, (a, b) in LOOPS.items()}
    p_nom = np.array(inputs.params.vector(), dtype=float)
    m = int(Parameter.m)
    box = operating_box(inputs.control.torque_bound)

    def plant(lo_m, hi_m):
        """Plant."""
        lo, hi = p_nom.copy(), p_nom.copy()
        lo[m], hi[m] = lo_m, hi_m
        return lo, hi
    stated = branch_and_bound(I, box, plant(*mass_range), p_nom, sliding["alpha"], L, max_boxes)
    if say:
        say("verify: proofs: Theorems 1-2 over the box: " + ", ".join(f"{k} {v.verdict}" for k, v in stated.items()))
    # the largest mass error proven, of MASS_ERRORS (the plant's mass within m_n +- delta)
    errors = {}
    for loop in LOOPS:
        errors[loop] = 0.0
        if stated[loop].verdict == "PROVEN":
            errors[loop] = max(abs(mass_range[0] - p_nom[m]), abs(mass_range[1] - p_nom[m]))
            continue
        for delta in MASS_ERRORS:
            res = branch_and_bound(I, box, plant(p_nom[m] - delta, p_nom[m] + delta), p_nom, sliding["alpha"], L,
                                   budget, (loop,))
            if res[loop].verdict == "PROVEN":
                errors[loop] = delta
                break
        if say:
            say(f"verify: proofs: Theorems 1-2, {loop}: proven for mass errors up to {errors[loop]:g} kg")
    return {"inputs": inputs_record(inputs), "budget": budget,
            "box": {k: OPERATING_BOX[k] for k in VARIABLES[:4]} | {"torque_limit": inputs.control.torque_bound},
            "mass_range": list(mass_range), "nominal_mass": float(p_nom[m]), "L": L,
            "loops": {k: vars(v) for k, v in stated.items()}, "largest_mass_error": errors,
            "seconds": time.perf_counter() - began}


def inputs_record(inputs) -> dict:
    """What a Theorems 1-2 result is for: the parameter values, the sliding gains, the torque limit."""
    return {"params_sha256": inputs.params.values_sha256, "sliding": dict(inputs.control.gains["sliding"]),
            "torque_limit": inputs.control.torque_bound}


def recheck(inputs, data: dict) -> tuple[list[str], list[str]]:
    """(problems, report lines) of a stored result: made for the current inputs; each counterexample
    re-evaluated (an interval enclosure at its point must exceed L); each PROVEN mass error re-proven
    by the same branch and bound (deterministic)."""
    problems = []
    if data.get("inputs") != inputs_record(inputs):
        return [f"stale: made for other inputs; regenerate with {REGENERATE}"], []
    I = interval_module()
    p_nom = np.array(inputs.params.vector(), dtype=float)
    m = int(Parameter.m)
    alpha = inputs.control.gains["sliding"]["alpha"]
    lines = ["| loop | L admitted by the gains | over the box, plant mass " + f"{data['mass_range']} kg | "
             "largest mass error proven |", "|---|---|---|---|"]
    for loop, v in data["loops"].items():
        L = v["L"]
        if v["verdict"] == "REFUTED":
            ce = v["counterexample"]
            point = np.array([[ce["point"][k], ce["point"][k]] for k in VARIABLES])[None]
            p = p_nom.copy()
            p[m] = ce["mass"]
            lo, hi = _rates(I, *_columns(point), (p, p), p_nom, alpha)[loop]
            least = min(abs(lo[0]), abs(hi[0])) if lo[0] * hi[0] > 0 else 0.0
            if not least > L:
                problems.append(f"{loop}: the counterexample does not hold (|d_dot| >= {least:.4g}, L = {L:.4g})")
            text = (f"REFUTED: |d_dot| >= {least:.4g} > L at theta = {ce['point']['theta']:.3g}, theta_dot = "
                    f"{ce['point']['theta_dot']:.3g}, v = {ce['point']['v']:.3g}, omega = {ce['point']['omega']:.3g}, "
                    f"tau = ({ce['point']['tau_l']:.3g}, {ce['point']['tau_r']:.3g}), m = {ce['mass']:g} kg")
        elif v["verdict"] == "PROVEN":
            text = f"PROVEN: sup |d_dot| <= {v['bound']:.4g} <= L ({v['boxes']} boxes)"
        else:   # the bound is over the sub-boxes it proved; the rest is open
            text = (f"{v['verdict']} after {v['boxes']} boxes: sup |d_dot| <= {v['bound']:.4g} on the sub-boxes "
                    "proven, the rest neither proven nor refuted")
        delta = data["largest_mass_error"][loop]
        if delta > 0:
            box = operating_box(inputs.control.torque_bound)
            lo_p, hi_p = p_nom.copy(), p_nom.copy()
            lo_p[m], hi_p[m] = p_nom[m] - delta, p_nom[m] + delta
            res = branch_and_bound(I, box, (lo_p, hi_p), p_nom, alpha, {k: x["L"] for k, x in data["loops"].items()},
                                   data.get("budget", 2 * BATCH), (loop,))
            if res[loop].verdict != "PROVEN":
                problems.append(f"{loop}: the mass error {delta:.3g} kg is not proven again ({res[loop].verdict})")
        lines.append(f"| {loop} | {L:.4g} | {text} | +-{delta:.3g} kg |")
    box = data["box"]
    lines += ["", "The box: " + ", ".join(f"|{k}| <= {v:g}" for k, v in box.items() if k != "torque_limit")
              + f", |tau_l|, |tau_r| <= {box['torque_limit']:g} N m. d_dot = (A_row(x, tau; p) - A_row(x, tau; p_n)) "
              "xdot(x, tau; p) between samples (torque held), enclosed with the generated interval flavour "
              "(`twip.verify.proofs.theorems12`). PROVEN needs sup |d_dot| <= L on every sub-box; REFUTED is a "
              "point whose enclosure lies above L (a proof that the hypothesis fails there)."]
    return problems, lines


REGENERATE = "make proofs"
