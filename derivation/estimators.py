"""The state estimators of section 6 (Fig. 13, eq. (42)) and beyond, as SymPy expressions: one discrete step each.

Every estimator is an `Estimator`: a name, a summary, its input ports (SymPy symbols with slot names)
and its output ports (SymPy matrices). The expressions use only arithmetic, sqrt, Abs, sign (the gates'
0/1 of a test), sin, cos and atan2, no Piecewise and no branching on values: an input that may be
missing comes with a 0/1 flag that multiplies its correction, and a fixed number of iterations is
unrolled. So the host (`sympy.lambdify`) and the generated C compute the same thing. A flag of 0
removes an input's effect but not a NaN: the caller passes finite numbers (the loop,
firmware/src/twip_loop.c, and twip.simulation.sensing.observers replace a non-finite reading by 0
and clear its flag).

Geometry (as derivation/twip_mechanics.py): world Z up; the axle midpoint at (x, y, r); the body frame is
R_z(delta) R_y(theta), its Z axis along the mast, X forward, Y the axle. A point at height h above the
axle along the body's Z axis is at (x + h sin(theta) cos(delta), y + h sin(theta) sin(delta),
r + h cos(theta)).

UWB (eq. (42)). The printed closed form, `uwb_printed`, is exact for exactly one layout of A0, A1, A2
(`eq42_layout` proves it): A0 = (0, 0), A1 = (0, Y_1), A2 = (X_2, Y_1), all three at the tag's height or
at one common height (then the heights cancel in the differences of squared ranges). `uwb_closed_form`
is derived here (`three_anchor_solution`) for any three anchors not on one line, from the horizontal
ranges h_i^2 = max(d_i^2 - dz_i^2, 0); for the paper's layout it is (42) with h_i for dis_i. It also
takes the tag's lever arm off (the tag is on the tilting mast). `uwb_gauss_newton` fits the axle
position to all valid ranges of the four anchors by a fixed number of Gauss-Newton steps from the
previous estimate, with the 3-D range model (heights known), so no horizontal range is formed.

Tilt (Fig. 13). The accelerometer's angle is theta_acc = atan2(-f_x, f_z) of the body-frame specific
force f (twip.simulation.sensing.sensor_models derives f): f = R_y(theta)^T (a + g e_z) gives
theta_acc = theta - atan2(a_1, g + a_3), with a_1, a_3 the IMU's forward and vertical acceleration, so
it is exact only when the IMU does not accelerate (error about a_1 / g rad). `tilt_complementary` is the
complementary filter, `tilt_kalman` a 2-state Kalman filter for (theta, gyro bias).

Odometry. The encoders measure the wheel angles relative to the body, phi_i = theta_i - theta (theta_i
absolute, as in eq. (1)); rolling gives v = r (theta_l_dot + theta_r_dot) / 2, omega =
r (theta_r_dot - theta_l_dot) / D, so v needs theta_dot (the gyro) and omega does not.

`ekf` is an extended Kalman filter for (x, y, delta, v) with P (4 x 4, symmetric, 10 slots) in its state.

Outlier gating (a non-line-of-sight range is longer by tenths of a metre, 2 % of them): a chi-square test
on each range's normalised innovation squared, NIS = nu^2 / S with nu the innovation and S its variance,
against the gate `nis_gate` (the 1-degree-of-freedom chi-square quantile: 6.63 for 99 %), the validation
gate of Bar-Shalom, Li and Kirubarajan, Estimation with Applications to Tracking and Navigation (Wiley
2001), sec. 5.4 (NIS) and Bar-Shalom and Fortmann, Tracking and Data Association (1988), sec. 2.3 (the
gate). The EKF applies it to each range update, S = H P H^T + var_range. Gauss-Newton has no prediction
of its own: it tests the residuals of its fit over all valid ranges (S = var_range) and, as the largest
normalised residual test of least-squares state estimation does (Abur and Exposito, Power System State
Estimation, Marcel Dekker 2004, ch. 5), rejects one range at most: the one left out by the most
consistent three (of the four fits that each leave one range out, the one with the smallest sum of
squared residuals), when its deleted residual against their fit is positive (NLOS makes a range longer,
never shorter) and fails the test; then it fits again without it. (In the fit of all four a long range's
error spreads into the others' residuals: a 1.4 m one made a good range's residual the largest, and
the largest deleted residual alone picked a good range when the three with the long one fit badly.) Only
when all four ranges are valid, so that three remain (with two the fit has no redundancy and a wrong
rejection costs metres). A rejected
range is left out as a dropout is; `nis_gate` = inf gates nothing (the filters as they were).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import NamedTuple

import sympy as sp

from .symbols import D, r

#: Gauss-Newton steps of `uwb_gauss_newton`. From a previous estimate within about a metre, each step
#: squares the relative error of a noiseless fit; three leave it below 1e-12 m on the shipped layout.
GAUSS_NEWTON_ITERATIONS = 3
#: Levenberg damping added to the Gauss-Newton normal matrix (its entries are sums of squared direction
#: cosines, order 1): it keeps the 2 x 2 solve finite with fewer than two valid ranges and costs a
#: contraction of 1e-3 per step at the solution, which is a fixed point of the damped step too.
GAUSS_NEWTON_DAMPING = sp.Rational(1, 1000)
#: Gauss-Newton steps of the second fit of `uwb_gauss_newton`, without the ranges the first fit's
#: residuals rejected; from the first fit's solution, two reach it as three do from the previous fix.
GAUSS_NEWTON_REFIT_ITERATIONS = 2
#: Yaw-rate variance [rad^2/s^2] the EKF assumes when neither the gyro nor the encoders gave a rate.
YAW_RATE_HOLD_VARIANCE = sp.Integer(1)


class InputPort(NamedTuple):
    """An input array: its name, the SymPy symbols its slots hold and the slots' names."""

    name: str
    symbols: tuple[sp.Symbol, ...]
    slots: tuple[str, ...]


class OutputPort(NamedTuple):
    """An output array: its name, a column `sympy.Matrix` and the slots' names."""

    name: str
    expr: sp.Matrix
    slots: tuple[str, ...]


@dataclass(frozen=True)
class Estimator:
    """One generated estimator step.

    Attributes
    ----------
    name : str
        Function name (``twip_<model>_<name>`` once generated).
    summary : str
        One paragraph, with equation numbers.
    inputs : tuple of InputPort
    outputs : tuple of OutputPort
        In terms of the inputs and the symbols of `steps`.
    steps : tuple of (sympy.Symbol, sympy.Expr)
        Intermediate values, evaluated in order before the outputs, each of the inputs and earlier steps:
        an unrolled iteration's or a sequential update's results. Substituted into each other they would
        make a tree exponentially large (a DAG in memory, but every SymPy tree walk would take minutes),
        so code generation maps each symbol to its converted expression in turn (for `SympyToCasadi`:
        add ``symbol -> convert(expr)`` to the mapping, step by step) and `lambdify` assigns them as its
        common subexpressions.
    """

    name: str
    summary: str
    inputs: tuple[InputPort, ...]
    outputs: tuple[OutputPort, ...]
    steps: tuple[tuple[sp.Symbol, sp.Expr], ...] = ()

    @property
    def arguments(self) -> tuple[sp.Symbol, ...]:
        """Every input symbol, port by port."""
        return tuple(s for port in self.inputs for s in port.symbols)

    def check(self) -> Estimator:
        """Self, once every free symbol of the outputs is an input slot and the slot counts match."""
        known = set(self.arguments)
        names = [str(symbol) for symbol in known] + [str(symbol) for symbol, _ in self.steps]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: two inputs or steps share a name")
        for port in self.inputs:
            if len(port.symbols) != len(port.slots):
                raise ValueError(f"{self.name}: input {port.name}: {len(port.symbols)} symbols, "
                                 f"{len(port.slots)} slots")
        for symbol, expr in self.steps:
            unknown = expr.free_symbols - known
            if unknown:
                names = ", ".join(sorted(map(str, unknown)))
                raise ValueError(f"{self.name}: step {symbol}: {names} not defined before")
            known.add(symbol)
        for port in self.outputs:
            if port.expr.shape != (len(port.slots), 1):
                raise ValueError(f"{self.name}: output {port.name}: shape {port.expr.shape}, {len(port.slots)} slots")
            unknown = port.expr.free_symbols - known
            if unknown:
                names = ", ".join(sorted(map(str, unknown)))
                raise ValueError(f"{self.name}: output {port.name}: {names} is missing from the inputs")
        return self


def _symbols(names: str) -> tuple[sp.Symbol, ...]:
    return tuple(sp.symbols(names, real=True))


def _port(name: str, symbols: tuple[sp.Symbol, ...]) -> InputPort:
    return InputPort(name, symbols, tuple(str(s) for s in symbols))


class _Steps:
    """Records intermediate values as fresh symbols: ``steps.define("x_1", expr)`` returns the symbol."""

    def __init__(self):
        self.items: list[tuple[sp.Symbol, sp.Expr]] = []

    def define(self, name: str, expr: sp.Expr) -> sp.Symbol:
        symbol = sp.Symbol(name, real=True)
        self.items.append((symbol, expr))
        return symbol

    def matrix(self, name: str, values) -> sp.Matrix:
        return sp.Matrix([self.define(f"{name}_{i}", value) for i, value in enumerate(values)])


def _at_least(value: sp.Expr) -> sp.Expr:
    """1 when value > 0, 0 when value < 0 (1/2 at 0), without Piecewise: (1 + sign(value)) / 2."""
    return (1 + sp.sign(value)) / 2


def _max0(value: sp.Expr) -> sp.Expr:
    """max(value, 0) without Piecewise or Max: (value + |value|) / 2."""
    return (value + sp.Abs(value)) / 2


# Inputs shared by the UWB estimators.
RANGES = _symbols("dis0 dis1 dis2 dis3")                     # measured 3-D ranges A_i -> tag [m]
RANGE_VALID = _symbols("valid0 valid1 valid2 valid3")        # 1: new and finite; 0: left out
ANCHORS = tuple(sp.Symbol(f"A{i}_{axis}", real=True) for i in range(4) for axis in "xyz")
X_2, Y_1 = sp.symbols("X_2 Y_1", real=True)                  # eq. (42)'s layout distances [m]
h_tag = sp.Symbol("h_tag", real=True)                        # tag above the axle along the body's Z axis [m]
theta_hat, delta_hat = sp.symbols("theta_hat delta_hat", real=True)   # attitude for the tag's lever arm
x_prev, y_prev = sp.symbols("x_prev y_prev", real=True)      # previous axle position estimate [m]
HSQ = _symbols("hsq0 hsq1 hsq2")                             # squared horizontal ranges of A0-A2 [m^2]


def anchor(i: int) -> tuple[sp.Symbol, sp.Symbol, sp.Symbol]:
    """(A{i}_x, A{i}_y, A{i}_z)."""
    return ANCHORS[3 * i: 3 * i + 3]


def tag_offset(theta: sp.Expr, delta: sp.Expr) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """The tag relative to the axle midpoint's floor point (x, y, 0): (dx, dy, z) of the mast at tilt theta."""
    lever = h_tag * sp.sin(theta)
    return lever * sp.cos(delta), lever * sp.sin(delta), r + h_tag * sp.cos(theta)


# ---------------------------------------------------------------------------------------------------------
# UWB: eq. (42) as printed, the layout it implies, a closed form derived here, Gauss-Newton.

def eq42_printed(dis0: sp.Expr, dis1: sp.Expr, dis2: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """(X, Y) of eq. (42), exactly as printed."""
    X = (dis1**2 - dis2**2 + X_2**2) / (2 * X_2)   # (42)
    Y = (dis0**2 - dis1**2 + Y_1**2) / (2 * Y_1)   # (42)
    return X, Y


@cache
def uwb_printed() -> Estimator:
    """Eq. (42) as printed: the tag's (X, Y) from dis0, dis1, dis2 and the layout distances X_2, Y_1."""
    X, Y = eq42_printed(*RANGES[:3])
    return Estimator(
        "uwb_printed",
        "Eq. (42) as printed: X = (dis1^2 - dis2^2 + X_2^2) / (2 X_2), Y = (dis0^2 - dis1^2 + Y_1^2) / (2 Y_1), "
        "in the frame of A0 with A1 = (0, Y_1), A2 = (X_2, Y_1); no height or lever-arm compensation.",
        (_port("d", RANGES[:3]), _port("layout", (X_2, Y_1))),
        (OutputPort("position", sp.Matrix([X, Y]), ("X", "Y")),),
    ).check()


class LayoutFinding(NamedTuple):
    """What eq. (42) implies about the anchors (`eq42_layout`)."""

    anchors: dict            # A_i -> (x, y) that make (42) exact, solved from its coefficients
    residual_x: sp.Expr      # X - x with those anchors and 3-D ranges: nonzero only by the heights
    residual_y: sp.Expr
    heights_x: list          # solutions z_2(z_1, z_t) of residual_x = 0
    heights_y: list          # solutions z_0(z_1, z_t) of residual_y = 0


@cache
def eq42_layout(X_expr=None, Y_expr=None) -> LayoutFinding:
    """The anchor layout for which an (X, Y) of (dis0, dis1, dis2) is exact, solved symbolically.

    With the tag at (x, y) and anchors A_i = (p_i, q_i) in one horizontal plane, dis_i^2 =
    (x - p_i)^2 + (y - q_i)^2 makes X - x and Y - y polynomials in x, y; (42) is exact for every tag
    position exactly when all their coefficients vanish, which `sympy.solve` turns into the anchors.
    Then, with anchors at heights z_i and the tag at z_t, the residuals that remain are due to the heights.

    Parameters
    ----------
    X_expr, Y_expr : sympy.Expr, optional
        Expressions of the symbols `RANGES` ``dis0``-``dis2``, `X_2`, `Y_1`; default (42) as printed.

    Returns
    -------
    LayoutFinding
        ``anchors`` is empty when no layout makes them exact (e.g. a mutated sign).
    """
    printed = eq42_printed(*RANGES[:3])
    X_expr = printed[0] if X_expr is None else X_expr
    Y_expr = printed[1] if Y_expr is None else Y_expr
    x, y, z_t = sp.symbols("x y z_t", real=True)
    p = sp.symbols("p0:3", real=True)
    q = sp.symbols("q0:3", real=True)
    z = sp.symbols("z0:3", real=True)
    planar = {RANGES[i]: sp.sqrt((x - p[i])**2 + (y - q[i])**2) for i in range(3)}
    equations = []
    for expr, target in ((X_expr, x), (Y_expr, y)):
        numerator = sp.numer(sp.together(sp.expand(expr.subs(planar)) - target))
        equations += sp.Poly(sp.expand(numerator), x, y).coeffs()
    solutions = sp.solve(equations, [*p, *q], dict=True)
    used = [s for s in solutions if all(v.free_symbols <= {X_2, Y_1} for v in s.values())]
    if not used:
        return LayoutFinding({}, sp.nan, sp.nan, [], [])
    layout = used[0]
    anchors = {f"A{i}": (layout.get(p[i], p[i]), layout.get(q[i], q[i])) for i in range(3)}
    spatial = {RANGES[i]: sp.sqrt((x - anchors[f"A{i}"][0])**2 + (y - anchors[f"A{i}"][1])**2 + (z[i] - z_t)**2)
               for i in range(3)}
    residual_x = sp.factor(sp.simplify(X_expr.subs(spatial) - x))
    residual_y = sp.factor(sp.simplify(Y_expr.subs(spatial) - y))
    return LayoutFinding(anchors, residual_x, residual_y, sp.solve(residual_x, z[2]), sp.solve(residual_y, z[0]))


def eq42_findings() -> list[str]:
    """The eq. (42) finding as Markdown lines, for the paper-diff report.

    Returns
    -------
    list of str
    """
    finding = eq42_layout()
    if not finding.anchors:
        return ["## Eq. (42): UWB position", "", "- **no anchor layout makes (42) exact**"]
    layout = ", ".join(f"{name} = ({sp.sstr(px)}, {sp.sstr(py)})" for name, (px, py) in finding.anchors.items())
    closed = three_anchor_solution()
    on_layout = {a: b for a, b in zip(ANCHORS[:2], (0, 0))} | {ANCHORS[3]: 0, ANCHORS[4]: Y_1,
                                                               ANCHORS[6]: X_2, ANCHORS[7]: Y_1}
    squares = {HSQ[i]: RANGES[i]**2 for i in range(3)}
    printed = eq42_printed(*RANGES[:3])
    same = all(sp.simplify(c.subs(on_layout).subs(squares) - e) == 0 for c, e in zip(closed, printed))
    return [
        "## Eq. (42): UWB position", "",
        f"- (42) is exact for every tag position only with {layout} (solved from its coefficients in x and y: "
        "the layout is unique); X_2 is A2's x and Y_1 is A1's y, and the printed signs agree with that layout "
        "(A1 on A0's Y axis, A2 diagonally opposite A0). A3 is not used.",
        f"- with anchors at heights z0, z1, z2 and the tag at z_t: X - x = `{sp.sstr(finding.residual_x)}`, "
        f"Y - y = `{sp.sstr(finding.residual_y)}`; exact when z2 in {sp.sstr(finding.heights_x)} and z0 in "
        f"{sp.sstr(finding.heights_y)}, i.e. when A0, A1, A2 share one height (or mirror the tag's).",
        "- the closed form derived here for three anchors (`uwb_closed_form`) is, on that layout, (42) with "
        "the horizontal ranges sqrt(max(dis_i^2 - dz_i^2, 0)) for dis_i: "
        + ("the same expression." if same else "**not the same expression**."),
    ]


@cache
def three_anchor_solution() -> tuple[sp.Expr, sp.Expr]:
    """(x, y) of the point whose squared horizontal distances from A0, A1, A2 are hsq0, hsq1, hsq2.

    hsq_i = (x - A_i_x)^2 + (y - A_i_y)^2; hsq_0 - hsq_1 and hsq_1 - hsq_2 are linear in x and y, and the
    2 x 2 system is solved here by `sympy.solve`, in A0's frame (b_i = A_i - A0, so that no large
    coordinates cancel), then moved back by A0. Its determinant is twice the signed area of the triangle
    A0 A1 A2: anchors not on one line.
    """
    x, y = sp.symbols("x y", real=True)
    b = [sp.symbols(f"b{i}_x b{i}_y", real=True) for i in range(3)]
    circle = [(x - b[i][0])**2 + (y - b[i][1])**2 - HSQ[i] for i in range(3)]
    linear = [sp.expand(circle[0] - circle[1]), sp.expand(circle[1] - circle[2])]
    solution = sp.solve([e.subs({b[0][0]: 0, b[0][1]: 0}) for e in linear], [x, y], dict=True)[0]
    a0 = anchor(0)
    relative = {b[i][k]: anchor(i)[k] - a0[k] for i in (1, 2) for k in (0, 1)}
    return tuple(a0[k] + sp.factor(solution[var]).subs(relative, simultaneous=True) for k, var in enumerate((x, y)))


@cache
def uwb_closed_form() -> Estimator:
    """The three-anchor closed form derived here, height and lever arm compensated; holds without all three."""
    dx, dy, z_tag = tag_offset(theta_hat, delta_hat)
    hsq = {HSQ[i]: _max0(RANGES[i]**2 - (anchor(i)[2] - z_tag)**2) for i in range(3)}
    X, Y = (e.subs(hsq, simultaneous=True) for e in three_anchor_solution())
    fix = RANGE_VALID[0] * RANGE_VALID[1] * RANGE_VALID[2]
    position = sp.Matrix([fix * (X - dx) + (1 - fix) * x_prev, fix * (Y - dy) + (1 - fix) * y_prev])
    return Estimator(
        "uwb_closed_form",
        "Axle position from the ranges of A0, A1, A2 (any three anchors not on one line): the linear system of "
        "differences of squared horizontal ranges h_i^2 = max(dis_i^2 - dz_i^2, 0), dz_i = A_i_z - z_tag, "
        "z_tag = r + h_tag cos(theta); the tag's lever arm h_tag sin(theta) along the heading taken off. On the "
        "layout of (42) it is (42) with h_i for dis_i; (42) itself is exact only with the three anchors at one "
        "height. Without all three ranges valid the previous position is held (fix = 0).",
        (_port("d", RANGES[:3]), _port("valid", RANGE_VALID[:3]), _port("anchors", ANCHORS[:9]),
         _port("tag", (h_tag, r)), _port("attitude", (theta_hat, delta_hat)), _port("previous", (x_prev, y_prev))),
        (OutputPort("position", position, ("x", "y")), OutputPort("fix", sp.Matrix([fix]), ("fix",))),
    ).check()


def _range_model(steps: _Steps, suffix: str, x: sp.Expr, y: sp.Expr, i: int, dx: sp.Expr, dy: sp.Expr,
                 z_tag: sp.Expr):
    """Predicted range |tag - A_i| and the horizontal components of the unit vector (tag - A_i) / range,
    defined as steps named with `suffix`."""
    ax, ay, az = anchor(i)
    ex, ey, ez = x + dx - ax, y + dy - ay, z_tag - az
    predicted = steps.define(f"range{i}_{suffix}", sp.sqrt(ex**2 + ey**2 + ez**2))
    return predicted, steps.define(f"ux{i}_{suffix}", ex / predicted), steps.define(f"uy{i}_{suffix}", ey / predicted)


@cache
def uwb_gauss_newton() -> Estimator:
    """Least squares over the valid ranges of all four anchors: `GAUSS_NEWTON_ITERATIONS` damped steps."""
    steps = _Steps()
    dx, dy, z_tag = (steps.define(name, e) for name, e in zip(("tag_dx", "tag_dy", "tag_z"),
                                                                tag_offset(theta_hat, delta_hat)))
    mu = GAUSS_NEWTON_DAMPING

    def fit(x, y, weights, label, count):
        for k in (f"{label}{n}" for n in range(1, count + 1)):
            n_xx = n_xy = n_yy = g_x = g_y = sp.S.Zero
            for i in range(4):
                predicted, ux, uy = _range_model(steps, str(k), x, y, i, dx, dy, z_tag)
                w, e = weights[i], RANGES[i] - predicted
                n_xx, n_xy, n_yy = n_xx + w * ux**2, n_xy + w * ux * uy, n_yy + w * uy**2
                g_x, g_y = g_x + w * ux * e, g_y + w * uy * e
            n_xx, n_yy = n_xx + mu, n_yy + mu
            det = n_xx * n_yy - n_xy**2
            x, y = (steps.define(f"x_{k}", x + (n_yy * g_x - n_xy * g_y) / det),
                    steps.define(f"y_{k}", y + (n_xx * g_y - n_xy * g_x) / det))
        return x, y

    x, y = fit(x_prev, y_prev, RANGE_VALID, "", GAUSS_NEWTON_ITERATIONS)
    # the most consistent three (the smallest sum of squared residuals of the four fits that each leave
    # one range out), and the chi-square test of the range they leave out against their fit (module
    # docstring); then the fit again without the range it rejects
    residuals, sums = [], []
    for i in range(4):
        others = [RANGE_VALID[j] if j != i else sp.S.Zero for j in range(4)]
        x_i, y_i = fit(x, y, others, f"loo{i}_", GAUSS_NEWTON_REFIT_ITERATIONS)
        errors = []
        for j in range(4):
            predicted, _, _ = _range_model(steps, f"loo{i}_check", x_i, y_i, j, dx, dy, z_tag)
            errors.append(RANGE_VALID[j] * (RANGES[j] - predicted))
        residuals.append(steps.define(f"residual{i}", errors[i]))
        sums.append(steps.define(f"squares{i}", sum((e**2 for j, e in enumerate(errors) if j != i), sp.S.Zero)))
    # only with all four valid: three left keep one degree of freedom (two alone fix no point well)
    four = _at_least(sum(RANGE_VALID, sp.S.Zero) - sp.Rational(7, 2))
    rejected = []
    for i, e in enumerate(residuals):
        most_consistent = sp.Mul(*(_at_least(other - sums[i]) for j, other in enumerate(sums) if j != i))
        rejected.append(steps.define(f"rejected{i}", four * RANGE_VALID[i] * _at_least(e)
                                     * _at_least(e**2 / var_range - nis_gate) * most_consistent))
    accepted = [RANGE_VALID[i] - rejected[i] for i in range(4)]
    x, y = fit(x, y, accepted, "refit", GAUSS_NEWTON_REFIT_ITERATIONS)
    rejected = sp.Matrix(rejected)
    n_valid = sum(accepted, sp.S.Zero)
    return Estimator(
        "uwb_gauss_newton",
        f"Axle position by {GAUSS_NEWTON_ITERATIONS} Gauss-Newton steps (Levenberg damping {GAUSS_NEWTON_DAMPING}) "
        "from the previous estimate, minimising sum valid_i (dis_i - |A_i - tag|)^2 with the 3-D range model "
        "(tag at the axle plus the mast h_tag tilted by theta along the heading, anchor heights known); then the "
        "chi-square test of each residual, (dis_i - |A_i - tag|)^2 / var_range against nis_gate, and "
        f"{GAUSS_NEWTON_REFIT_ITERATIONS} more steps without the rejected ranges. A range with valid_i = 0 is left "
        "out; with none valid the previous position is held. Outputs the position, the ranges used and the "
        "ranges the test rejected (1 each).",
        (_port("d", RANGES), _port("valid", RANGE_VALID), _port("anchors", ANCHORS),
         _port("tag", (h_tag, r)), _port("attitude", (theta_hat, delta_hat)), _port("previous", (x_prev, y_prev)),
         _port("gate", (var_range, nis_gate))),
        (OutputPort("position", sp.Matrix([x, y]), ("x", "y")), OutputPort("n_valid", sp.Matrix([n_valid]),
                                                                              ("n_valid",)),
         OutputPort("rejected", rejected, tuple(f"rejected{i}" for i in range(4)))),
        tuple(steps.items),
    ).check()


# ---------------------------------------------------------------------------------------------------------
# Tilt: the complementary filter of Fig. 13 and a 2-state Kalman filter.

gyro_x, gyro_y, gyro_z = _symbols("gyro_x gyro_y gyro_z")      # body-frame angular rates [rad/s]
acc_x, acc_z = _symbols("acc_x acc_z")                        # body-frame specific force [m/s^2]
acc_valid, gyro_valid = _symbols("acc_valid gyro_valid")      # 1: a finite new sample
theta_prev, bias_prev = _symbols("theta_prev bias_prev")
P_tilt = _symbols("P_tt P_tb P_bb")                           # (theta, bias) covariance, upper triangle
dt, tau = sp.symbols("dt tau", positive=True)
q_theta, q_bias, r_acc = sp.symbols("q_theta q_bias r_acc", positive=True)


def accel_angle() -> sp.Expr:
    """theta_acc = atan2(-f_x, f_z): exact when the IMU does not accelerate."""
    return sp.atan2(-acc_x, acc_z)


@cache
def tilt_complementary() -> Estimator:
    """theta_k = a (theta_{k-1} + dt gyro_y) + (1 - a) theta_acc, a = tau / (tau + dt) (Fig. 13)."""
    a = tau / (tau + dt)
    a_used = acc_valid * a + (1 - acc_valid)   # no accelerometer sample: gyro only
    theta_acc = accel_angle()
    theta_next = a_used * (theta_prev + dt * gyro_y) + (1 - a_used) * theta_acc
    return Estimator(
        "tilt_complementary",
        "Complementary filter of Fig. 13: theta_k = a (theta_{k-1} + dt gyro_y) + (1 - a) theta_acc with "
        "theta_acc = atan2(-acc_x, acc_z) and a = tau / (tau + dt), tau = 1 / (2 pi f_c) for the crossover f_c; "
        "a = 1 while acc_valid = 0.",
        (_port("state", (theta_prev,)), _port("imu", (gyro_y, acc_x, acc_z, acc_valid)), _port("k", (tau, dt))),
        (OutputPort("theta", sp.Matrix([theta_next]), ("theta",)),
         OutputPort("theta_acc", sp.Matrix([theta_acc]), ("theta_acc",))),
    ).check()


@cache
def tilt_kalman() -> Estimator:
    """Kalman filter for (theta, b): predict with the gyro, update with the accelerometer's angle."""
    P_tt, P_tb, P_bb = P_tilt
    # predict: theta <- theta + dt (gyro_y - b), b <- b; F = [[1, -dt], [0, 1]], Q = diag(q_theta, q_bias) dt
    theta_minus = theta_prev + dt * (gyro_y - bias_prev)
    p_tt = P_tt - 2 * dt * P_tb + dt**2 * P_bb + q_theta * dt
    p_tb = P_tb - dt * P_bb
    p_bb = P_bb + q_bias * dt
    # update with z = theta_acc, H = [1, 0], R = r_acc; skipped when acc_valid = 0
    S = p_tt + r_acc
    innovation = accel_angle() - theta_minus
    k_t, k_b = acc_valid * p_tt / S, acc_valid * p_tb / S
    theta_next, bias_next = theta_minus + k_t * innovation, bias_prev + k_b * innovation
    P_next = (p_tt - k_t * p_tt, p_tb - k_t * p_tb, p_bb - k_b * p_tb)   # P - K S K^T, symmetric
    return Estimator(
        "tilt_kalman",
        "Kalman filter for (theta, gyro bias b): predict theta + dt (gyro_y - b), P <- F P F^T + Q dt with "
        "F = [[1, -dt], [0, 1]], Q = diag(q_theta, q_bias); update with theta_acc = atan2(-acc_x, acc_z), "
        "variance r_acc, unless acc_valid = 0. theta_dot = gyro_y - b.",
        (_port("state", (theta_prev, bias_prev, *P_tilt)), _port("imu", (gyro_y, acc_x, acc_z, acc_valid)),
         _port("k", (dt, q_theta, q_bias, r_acc))),
        (OutputPort("state", sp.Matrix([theta_next, bias_next, *P_next]), ("theta", "bias", *map(str, P_tilt))),
         OutputPort("theta_dot", sp.Matrix([gyro_y - bias_next]), ("theta_dot",))),
    ).check()


# ---------------------------------------------------------------------------------------------------------
# Odometry from the wheel encoders.

counts_l, counts_r, counts_l_prev, counts_r_prev = _symbols("counts_l counts_r counts_l_prev counts_r_prev")
counts_l0, counts_r0, theta_0, x_v0, delta_0 = _symbols("counts_l0 counts_r0 theta_0 x_v0 delta_0")
v_prev, omega_prev = _symbols("v_prev omega_prev")
theta_dot_hat = sp.Symbol("theta_dot_hat", real=True)
cpr, tau_v = sp.symbols("cpr tau_v", positive=True)


@cache
def encoder_odometry() -> Estimator:
    """x_v, delta, v and omega from the encoder counts (relative wheel angles) and the tilt estimate."""
    per_count = 2 * sp.pi / cpr
    phi_l, phi_r = (counts_l - counts_l0) * per_count, (counts_r - counts_r0) * per_count
    dphi_l, dphi_r = (counts_l - counts_l_prev) * per_count, (counts_r - counts_r_prev) * per_count
    x_v = x_v0 + r * ((phi_l + phi_r) / 2 + theta_hat - theta_0)       # wheel angle = phi + theta
    delta = delta_0 + r * (phi_r - phi_l) / D                           # theta cancels
    v_raw = r * ((dphi_l + dphi_r) / (2 * dt) + theta_dot_hat)
    omega_raw = r * (dphi_r - dphi_l) / (D * dt)
    b = dt / (tau_v + dt)                                               # first order, tau_v = 0: raw
    v, omega = v_prev + b * (v_raw - v_prev), omega_prev + b * (omega_raw - omega_prev)
    return Estimator(
        "encoder_odometry",
        "Odometry: the encoders give the wheel angles relative to the body phi = 2 pi counts / cpr, the wheels' "
        "absolute angles are phi + theta; x_v = x_v0 + r ((phi_l + phi_r) / 2 + theta - theta_0), delta = "
        "delta_0 + r (phi_r - phi_l) / D (from the counts at the start); v_raw = r ((dphi_l + dphi_r) / (2 dt) + "
        "theta_dot), omega_raw = r (dphi_r - dphi_l) / (D dt) over the last period, and v, omega their first-order "
        "filters of time constant tau_v.",
        (_port("counts", (counts_l, counts_r, counts_l_prev, counts_r_prev)),
         _port("origin", (counts_l0, counts_r0, theta_0, x_v0, delta_0)),
         _port("state", (v_prev, omega_prev)), _port("tilt", (theta_hat, theta_dot_hat)),
         _port("k", (cpr, dt, tau_v)), _port("p", (r, D))),
        (OutputPort("odometry", sp.Matrix([x_v, delta, v, omega, v_raw, omega_raw]),
                    ("x_v", "delta", "v", "omega", "v_raw", "omega_raw")),),
    ).check()


# ---------------------------------------------------------------------------------------------------------
# EKF for (x, y, delta, v).

EKF_STATE_NAMES = ("x", "y", "delta", "v")
_P_INDEX = tuple((i, j) for i in range(4) for j in range(i, 4))
EKF_COVARIANCE_NAMES = tuple(f"P{i}{j}" for i, j in _P_INDEX)
EKF_STATE = _symbols(" ".join(f"{name}_hat" for name in EKF_STATE_NAMES))
EKF_COVARIANCE = _symbols(" ".join(EKF_COVARIANCE_NAMES))
v_enc, omega_enc, delta_enc, enc_valid = _symbols("v_enc omega_enc delta_enc enc_valid")
var_gyro, var_enc_omega, var_v, var_range, var_heading = sp.symbols(
    "var_gyro var_enc_omega var_v var_range var_heading", positive=True)
nis_gate = sp.Symbol("nis_gate", positive=True)   # chi-square gate of the ranges' NIS (inf: none)
q_xy, q_v = sp.symbols("q_xy q_v", positive=True)


def _covariance_matrix(entries) -> sp.Matrix:
    P = sp.zeros(4, 4)
    for (i, j), value in zip(_P_INDEX, entries):
        P[i, j] = P[j, i] = value
    return P


def _scalar_update(state: sp.Matrix, P: sp.Matrix, H: sp.Matrix, innovation, variance, flag):
    """One scalar Kalman update, applied times `flag` (0 or 1); P - flag (P H^T)(P H^T)^T / S stays symmetric."""
    PH = P * H.T
    S = (H * PH)[0, 0] + variance
    return state + flag * PH * (innovation / S), P - flag * (PH * PH.T) / S


def _gate(steps: _Steps, name: str, P: sp.Matrix, H: sp.Matrix, innovation, variance, flag) -> sp.Symbol:
    """`flag` times the chi-square test of the update's NIS = innovation^2 / (H P H^T + variance) against
    `nis_gate` (1: accepted; the module docstring), as a step."""
    S = steps.define(f"{name}_S", (H * P * H.T)[0, 0] + variance)
    nis = steps.define(f"{name}_nis", innovation**2 / S)
    return steps.define(f"{name}_accepted", flag * (1 + sp.sign(nis_gate - nis)) / 2)


def _stage(steps: _Steps, name: str, state: sp.Matrix, P: sp.Matrix) -> tuple[sp.Matrix, sp.Matrix]:
    """State and P after one stage of the EKF, as step symbols (the upper triangle of P, mirrored)."""
    state = steps.matrix(f"{name}_s", state)
    entries = [steps.define(f"{name}_P{i}{j}", P[i, j]) for i, j in _P_INDEX]
    return state, _covariance_matrix(entries)


def yaw_rate_fusion() -> tuple[sp.Expr, sp.Expr]:
    """(omega, its variance): the inverse-variance mean of the gyro's yaw rate and the encoders' omega.

    The gyro's body Z axis is tilted by theta: with body rates (gyro_x, gyro_z) = (-omega sin(theta),
    omega cos(theta)), omega = gyro_z cos(theta) - gyro_x sin(theta) exactly.
    """
    omega_gyro = gyro_z * sp.cos(theta_hat) - gyro_x * sp.sin(theta_hat)
    w_g, w_e = gyro_valid / var_gyro, enc_valid / var_enc_omega
    neither = (1 - gyro_valid) * (1 - enc_valid)
    omega = (w_g * omega_gyro + w_e * omega_enc) / (w_g + w_e + neither)
    variance = (1 - neither) / (w_g + w_e + neither) + neither * YAW_RATE_HOLD_VARIANCE
    return omega, variance


@cache
def ekf() -> Estimator:
    """EKF step for (x, y, delta, v): predict with the fused yaw rate, update with the encoders' v and
    heading and the ranges."""
    steps = _Steps()
    s = sp.Matrix(EKF_STATE)
    P = _covariance_matrix(EKF_COVARIANCE)
    x, y, delta, v = EKF_STATE
    omega, var_omega = (steps.define(name, e) for name, e in zip(("omega", "var_omega"), yaw_rate_fusion()))
    # predict: kinematics (32) over dt at the mid-period heading; omega is an input with variance var_omega
    heading = delta + dt * omega / 2
    c, sn = steps.define("cos_mid", sp.cos(heading)), steps.define("sin_mid", sp.sin(heading))
    f = sp.Matrix([x + dt * v * c, y + dt * v * sn, delta + dt * omega, v])
    F = sp.Matrix([[1, 0, -dt * v * sn, dt * c], [0, 1, dt * v * c, dt * sn], [0, 0, 1, 0], [0, 0, 0, 1]])
    G = sp.Matrix([-dt**2 * v * sn / 2, dt**2 * v * c / 2, dt, 0])   # df/domega
    Q = sp.diag(q_xy * dt, q_xy * dt, 0, q_v * dt)
    s, P = _stage(steps, "predict", f, F * P * F.T + G * var_omega * G.T + Q)
    # update: encoder speed and heading, then each range (sequential scalar updates). The heading is the
    # odometry's (counts since the start, exact without slip): without it the gyro's bias walk turns the
    # heading away between the ranges' corrections (0.02 -> 0.23 rad RMS over 10 minutes, measured)
    s, P = _stage(steps, "speed", *_scalar_update(s, P, sp.Matrix([[0, 0, 0, 1]]), v_enc - s[3], var_v, enc_valid))
    s, P = _stage(steps, "heading", *_scalar_update(s, P, sp.Matrix([[0, 0, 1, 0]]), delta_enc - s[2], var_heading,
                                                    enc_valid))
    lever = steps.define("lever", h_tag * sp.sin(theta_hat))
    z_tag = steps.define("tag_z", r + h_tag * sp.cos(theta_hat))
    rejected = []
    for i in range(4):
        dx, dy = (steps.define(f"tag_d{axis}{i}", lever * fn(s[2])) for axis, fn in (("x", sp.cos), ("y", sp.sin)))
        predicted, ux, uy = _range_model(steps, "ekf", s[0], s[1], i, dx, dy, z_tag)
        H = sp.Matrix([[ux, uy, -ux * dy + uy * dx, 0]])   # d(range)/d(x, y, delta, v)
        innovation = steps.define(f"range{i}_innovation", RANGES[i] - predicted)
        accepted = _gate(steps, f"range{i}", P, H, innovation, var_range, RANGE_VALID[i])
        rejected.append(RANGE_VALID[i] - accepted)
        s, P = _stage(steps, f"range{i}", *_scalar_update(s, P, H, innovation, var_range, accepted))
    out = sp.Matrix([*s, *(P[i, j] for i, j in _P_INDEX)])
    return Estimator(
        "ekf",
        "EKF for (x, y, delta, v) with P (upper triangle) in its state: predict by the kinematics (32) at the "
        "mid-period heading with omega the inverse-variance mean of the tilt-corrected gyro yaw rate "
        "gyro_z cos(theta) - gyro_x sin(theta) and the encoders' omega (each with its flag), v a random walk; "
        "update with the encoders' v and odometry heading (enc_valid) and then each range (valid_i) as a scalar "
        "update with the 3-D range model of `uwb_gauss_newton`, each behind the chi-square test of its NIS against "
        "nis_gate (a rejected range is left out). Outputs the next state, the fused omega and the ranges the test "
        "rejected (1 each).",
        (_port("state", (*EKF_STATE, *EKF_COVARIANCE)), _port("d", RANGES), _port("valid", RANGE_VALID),
         _port("anchors", ANCHORS), _port("tag", (h_tag, r)), _port("tilt", (theta_hat,)),
         _port("gyro", (gyro_x, gyro_z, gyro_valid)), _port("encoders", (v_enc, omega_enc, delta_enc, enc_valid)),
         _port("k", (dt, q_xy, q_v, var_gyro, var_enc_omega, var_v, var_range, var_heading, nis_gate))),
        (OutputPort("state", out, (*EKF_STATE_NAMES, *EKF_COVARIANCE_NAMES)),
         OutputPort("omega", sp.Matrix([omega]), ("omega",)),
         OutputPort("rejected", sp.Matrix(rejected), tuple(f"rejected{i}" for i in range(4)))),
        tuple(steps.items),
    ).check()


#: Every estimator, by name, as a function that builds it.
ESTIMATORS = {
    "uwb_printed": uwb_printed, "uwb_closed_form": uwb_closed_form, "uwb_gauss_newton": uwb_gauss_newton,
    "tilt_complementary": tilt_complementary, "tilt_kalman": tilt_kalman, "encoder_odometry": encoder_odometry,
    "ekf": ekf,
}


def estimator_expressions() -> dict[str, Estimator]:
    """Every estimator, built: name -> `Estimator`."""
    return {name: build() for name, build in ESTIMATORS.items()}
