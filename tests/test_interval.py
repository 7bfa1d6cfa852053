"""The interval flavour (generated/<model>/interval.py): every function's enclosure over a box holds
its value at every sampled point of the box, for many boxes, against the NumPy flavour; at single
points it holds the exact real value (python-flint's arb balls at 128 bits, evaluated from the same
generated code with a ball runtime); and a runtime with a deliberate error (no outward rounding, a
sin enclosure from its ends only) is caught by those same tests."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from twip.generated.derived import interval as I
from twip.generated.derived import param as P
from twip.params import load_params
from twip.params.control import load_control
from twip.params.names import GAIN_NAMES, ControllerState

flint = pytest.importorskip("flint")

#: Boxes per function and points per box of the containment test.
BOXES, POINTS = 60, 6
#: Points per function of the exact (arb) containment test.
EXACT_POINTS = 4
#: Relative half-widths of the boxes, log-uniform in this decade range of each slot's domain.
WIDTH_DECADES = (-7.0, -1.0)

_STATE = {"x": 2.0, "y": 2.0, "delta": 3.0, "omega": 2.0, "x_v": 1.0, "v": 1.5, "theta": 0.5, "theta_dot": 5.0}
FUNCTIONS = [name for name in dir(P) if not name.startswith("_") and inspect.isfunction(getattr(P, name))]


def _centre_and_range(port: str, size: int, rng: np.random.Generator, n: int):
    """(centre (size, n), range (size,)): a plausible domain per port of the generated functions."""
    if port == "x":
        half = np.array(list(_STATE.values()))
        return rng.uniform(-1, 1, (size, n)) * half[:, None], half
    if port == "p":
        p = np.array(load_params().vector())
        return p[:, None] * rng.uniform(0.9, 1.1, (size, n)), 0.1 * p
    if port == "motor":
        m = np.array([0.834, 55.5])
        return m[:, None] * rng.uniform(0.95, 1.05, (size, n)), 0.05 * m
    if port == "k":
        k = np.array(load_control().vector(GAIN_NAMES), dtype=float)
        return np.repeat(k[:, None], n, axis=1), np.zeros(size)
    if port == "c":
        c = rng.uniform(-0.5, 0.5, (size, n))
        c[ControllerState.started] = 1.0
        half = np.full(size, 0.5)
        half[ControllerState.started] = 0.0
        return c, half
    half = np.ones(size)
    return rng.uniform(-1, 1, (size, n)), half


def _boxes(name: str, rng: np.random.Generator, n: int):
    """Per input port: (lo, hi) of n boxes."""
    fn = getattr(P, name)
    ports = list(inspect.signature(fn).parameters)
    sizes = _port_sizes(name)
    out = []
    for port, size in zip(ports, sizes):
        centre, half = _centre_and_range(port, size, rng, n)
        width = half[:, None] * 10.0 ** rng.uniform(*WIDTH_DECADES, (size, n))
        out.append((centre - width, centre + width))
    return out


def _port_sizes(name: str) -> list[int]:
    """The sizes of a function's inputs, from the generated module's docstring-free constants."""
    doc = getattr(P, name).__doc__
    sizes = []
    for line in doc.splitlines():
        line = line.strip()
        if " : array_like, shape (" in line:
            sizes.append(int(line.split("shape (")[1].split(",")[0]))
    return sizes


@pytest.mark.parametrize("name", FUNCTIONS)
def test_every_sampled_point_lies_in_its_box_enclosure(name):
    rng = np.random.default_rng(sum(map(ord, name)))
    boxes = _boxes(name, rng, BOXES)
    enclosures = getattr(I, name)(*boxes)
    if isinstance(enclosures[0], np.ndarray):   # one output: a (lo, hi) pair
        enclosures = (enclosures,)
    checked = 0
    for k in range(POINTS + 2):
        if k == 0:
            points = [lo for lo, _ in boxes]
        elif k == 1:
            points = [hi for _, hi in boxes]
        else:
            points = [lo + rng.uniform(0, 1, lo.shape) * (hi - lo) for lo, hi in boxes]
        values = getattr(P, name)(*points)
        if not isinstance(values, tuple):
            values = (values,)
        for (lo, hi), value in zip(enclosures, values):
            finite = np.isfinite(value)
            inside = (lo <= value) & (value <= hi)
            bad = finite & ~inside
            assert not bad.any(), (f"{name}: {int(bad.sum())} values outside their enclosure, e.g. "
                                   f"{value[bad][:3]} not in [{lo[bad][:3]}, {hi[bad][:3]}]")
            checked += int(finite.sum())
    assert checked > 0


class Balls:
    """The exact reference: the generated interval code run on arb balls (128 bits) at single
    points, each undecided comparison as the hull of its outcomes."""

    def __init__(self):
        self.prec = 128

    def port(self, value, size, name):
        return [flint.arb(float(v)) for v in np.ravel(np.asarray(value, dtype=float))[:size]]

    def pack(self, values):
        return values

    def const(self, v):
        return flint.arb(float(v))

    def assign(self, a):
        return a

    add = staticmethod(lambda a, b: a + b)
    sub = staticmethod(lambda a, b: a - b)
    mul = staticmethod(lambda a, b: a * b)
    div = staticmethod(lambda a, b: a / b)
    neg = staticmethod(lambda a: -a)
    twice = staticmethod(lambda a: a + a)
    inv = staticmethod(lambda a: 1 / a)
    sq = staticmethod(lambda a: a * a)
    sqrt = staticmethod(lambda a: a.sqrt())
    sin = staticmethod(lambda a: a.sin())
    cos = staticmethod(lambda a: a.cos())
    tan = staticmethod(lambda a: a.tan())
    tanh = staticmethod(lambda a: a.tanh())
    exp = staticmethod(lambda a: a.exp())
    log = staticmethod(lambda a: a.log())
    atan = staticmethod(lambda a: a.atan())
    fabs = staticmethod(lambda a: abs(a))
    atan2 = staticmethod(lambda y, x: flint.arb.atan2(y, x))
    fmin = staticmethod(lambda a, b: a if a <= b else (b if b <= a else a.union(b)))
    fmax = staticmethod(lambda a, b: a if a >= b else (b if b >= a else a.union(b)))

    @staticmethod
    def pow(a, b):
        return a ** b

    constpow = pow

    @staticmethod
    def _bool(true, false):
        return flint.arb(1) if true else (flint.arb(0) if false else flint.arb(0.5, 0.5))

    def sign(self, a):
        return flint.arb(1) if a > 0 else (flint.arb(-1) if a < 0 else (flint.arb(0) if a == 0 else flint.arb(0, 1)))

    def lt(self, a, b):
        return self._bool(a < b, a >= b)

    def le(self, a, b):
        return self._bool(a <= b, a > b)

    def not_(self, a):
        return self._bool(a == 0, a != 0)

    def if_else_zero(self, c, b):
        if c != 0:
            return b
        if c == 0:
            return flint.arb(0)
        return b.union(flint.arb(0))


def _exact_failures(name: str, runtime, points: int = EXACT_POINTS) -> list[str]:
    """Points at which the interval flavour's enclosure of a degenerate box (the point itself) does
    not hold the exact value."""
    rng = np.random.default_rng(1000 + sum(map(ord, name)))
    boxes = _boxes(name, rng, points)
    centres = [lo for lo, _ in boxes]
    old = flint.ctx.prec
    flint.ctx.prec = 128
    try:
        enclosures = getattr(I, name)(*centres, rt=runtime)
        if isinstance(enclosures[0], np.ndarray):
            enclosures = (enclosures,)
        failures = []
        for j in range(points):
            exact = getattr(I, name)(*[c[:, j] for c in centres], rt=Balls())
            if not isinstance(exact, tuple):
                exact = (exact,)
            for out, ((lo, hi), balls) in enumerate(zip(enclosures, exact)):
                for i, ball in enumerate(balls):
                    if not ball.is_finite():
                        continue
                    low, high = flint.arb(float(lo[i, j])), flint.arb(float(hi[i, j]))
                    if not (low <= ball and ball <= high):
                        failures.append(f"{name} output {out}[{i}] at point {j}: {ball} not in [{lo[i, j]!r}, "
                                        f"{hi[i, j]!r}]")
        return failures
    finally:
        flint.ctx.prec = old


@pytest.mark.parametrize("name", ["xdot", "fg", "linearization", "dc_motor", "control_lqr_direct",
                                  "control_2s_b", "tilt_kalman"])
def test_enclosures_hold_the_exact_value(name):
    assert not _exact_failures(name, I.RUNTIME)


class NoOutwardRounding(I.Intervals):
    """A deliberate error: results rounded to nearest, not outward."""

    @staticmethod
    def _out(lo, hi):
        return lo, hi

    def _libm(self, lo, hi):
        return lo, hi


class EndsOnlySin(I.Intervals):
    """A deliberate error: sin over an interval from its ends only (misses an inner maximum)."""

    def sin(self, a):
        lo, hi = np.sin(a[0]), np.sin(a[1])
        return self._libm(np.minimum(lo, hi), np.maximum(lo, hi))


def test_missing_outward_rounding_is_caught():
    assert _exact_failures("xdot", NoOutwardRounding(), points=8)


def test_a_wrong_sin_enclosure_is_caught(monkeypatch):
    theta = np.array([[math.pi / 2 - 0.3], [1.0], [-2.0]])
    box = (theta[:, 0] - 0.0, theta[:, 0] + 0.6)
    good = I.RUNTIME.sin(box)
    bad = EndsOnlySin().sin(box)
    assert good[1][0] == 1.0 and bad[1][0] < 1.0          # sin reaches 1 at pi / 2 inside the box
    monkeypatch.setattr(I, "RUNTIME", EndsOnlySin())
    rng = np.random.default_rng(5)
    lo = np.zeros((8, 200))
    lo[6] = rng.uniform(-3.0, 3.0, 200)
    hi = lo.copy()
    hi[6] += 1.0
    u = np.zeros((2, 200))
    p = np.array(load_params().vector())
    enc_lo, enc_hi = I.fg((lo, hi), p)[0]
    points = [lo + rng.uniform(0, 1, lo.shape) * (hi - lo) for _ in range(20)]
    outside = sum(int(np.sum((P.fg(x, p)[0] < enc_lo) | (P.fg(x, p)[0] > enc_hi))) for x in points)
    assert outside > 0
    assert u.shape == (2, 200)


def test_division_by_an_interval_holding_zero_is_the_whole_line():
    lo, hi = I.RUNTIME.div((np.array([1.0]), np.array([2.0])), (np.array([-1.0]), np.array([1.0])))
    assert lo[0] == -np.inf and hi[0] == np.inf


def test_an_undecided_condition_gives_the_hull():
    c = I.RUNTIME.lt((np.array([0.0]), np.array([2.0])), (np.array([1.0]), np.array([1.0])))
    assert c[0][0] == 0.0 and c[1][0] == 1.0
    lo, hi = I.RUNTIME.if_else_zero(c, (np.array([3.0]), np.array([4.0])))
    assert lo[0] == 0.0 and hi[0] == 4.0


@pytest.mark.parametrize("width", [0.5, 3.0, 7.0, 40.0])
def test_sin_and_cos_over_wide_intervals(width):
    rng = np.random.default_rng(int(width * 10))
    lo = rng.uniform(-20, 20, 500)
    hi = lo + width * rng.uniform(0, 1, 500)
    for fn, ref in ((I.RUNTIME.sin, np.sin), (I.RUNTIME.cos, np.cos)):
        enc_lo, enc_hi = fn((lo, hi))
        t = lo[None, :] + np.linspace(0, 1, 2001)[:, None] * (hi - lo)[None, :]
        values = ref(t)
        assert np.all(values >= enc_lo) and np.all(values <= enc_hi)
        assert np.all(enc_hi - enc_lo <= values.max(0) - values.min(0) + 1e-4)   # and tight (grid spacing)
