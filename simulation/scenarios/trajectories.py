"""Reference trajectories of section 5: circle, trifolium (both symbolic, differentiated exactly)
and hexagon (straight edges, with corners rounded by circular arcs or, at corner radius 0, raw).

`reference(trajectory)` returns a function of time giving (x_r, y_r, delta_r, v_r, omega_r, v_r_dot,
omega_r_dot), the slot order of the controller's reference input (``REFERENCE_NAMES`` of
``derivation/control_symbols.py``). For the smooth curves v_r = |p_dot|, delta_r = atan2(y_dot, x_dot),
omega_r = (x_dot y_ddot - y_dot x_ddot) / v_r^2, and v_r_dot, omega_r_dot their time derivatives, all
from SymPy derivatives of the curve. The hexagon is driven at constant v_r (v_r_dot = 0), with
omega_r = v_r / corner_radius on the arcs and 0 on the edges; omega_r steps at the ends of an arc,
where its derivative is an impulse that no sample can hold, so omega_r_dot = 0 everywhere.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import sympy as sp

from ...params.scenarios import largest_corner_radius

t = sp.Symbol("t", real=True)

#: Heading change at each corner of a regular hexagon [rad].
_TURN = math.pi / 3


def curve(kind: str, shape: dict[str, float]) -> tuple[sp.Expr, sp.Expr]:
    """x_r(t), y_r(t) of a smooth trajectory."""
    if kind == "circle":
        radius, speed = shape["radius"], shape["v_r"]
        rate = speed / radius
        return radius * sp.cos(rate * t), radius * sp.sin(rate * t)
    if kind == "trifolium":
        rho, w = shape["rho"], shape["w"]
        return rho * sp.cos(3 * w * t) * sp.cos(w * t), rho * sp.cos(3 * w * t) * sp.sin(w * t)
    raise ValueError(f"trajectory kind '{kind}': expected circle or trifolium for a smooth curve")


@functools.lru_cache(maxsize=16)
def _smooth_evaluator(kind: str, shape: tuple[tuple[str, float], ...]):
    """The lambdified 7 reference values of a smooth curve; cached, as every run of a study builds
    the same few (the SymPy work takes a few tenths of a second)."""
    x_r, y_r = curve(kind, dict(shape))
    xd, yd = sp.diff(x_r, t), sp.diff(y_r, t)
    xdd, ydd = sp.diff(xd, t), sp.diff(yd, t)
    speed = sp.sqrt(xd**2 + yd**2)
    turn = (xd * ydd - yd * xdd) / (xd**2 + yd**2)
    return sp.lambdify(t, [x_r, y_r, sp.atan2(yd, xd), speed, turn, sp.diff(speed, t), sp.diff(turn, t)],
                       "numpy", cse=True)


def smooth_reference(kind: str, shape: dict[str, float]):
    """Reference function of a circle or trifolium; delta_r in (-pi, pi] (the controllers wrap
    the heading error, so no unwrapping is needed).

    Parameters
    ----------
    kind : {"circle", "trifolium"}
    shape : dict of str to float
        radius and v_r, or rho and w.

    Returns
    -------
    callable
        time -> ndarray of the 7 reference values (module docstring).
    """
    evaluate = _smooth_evaluator(kind, tuple(sorted(shape.items())))

    def reference(time: float) -> np.ndarray:
        return np.array([float(value) for value in evaluate(time)])

    def table(times: np.ndarray) -> np.ndarray:
        """The reference at every time of `times`, one row each (NumPy's vectorised functions may
        differ from the scalar call in the last bit)."""
        times = np.asarray(times, dtype=float)
        return np.column_stack([np.broadcast_to(np.asarray(value, dtype=float), times.shape)
                                for value in evaluate(times)])

    reference.table = table
    return reference


def hexagon_lap_length(circumradius: float, corner_radius: float = 0.0) -> float:
    """Length of one lap of the (rounded) hexagon [m].

    Each of the six edges (of length circumradius) loses corner_radius tan(pi/6) at both ends to the
    arcs, and the six arcs of pi/3 add up to a full circle: 6 circumradius - corner_radius (4 sqrt(3) - 2 pi).

    Parameters
    ----------
    circumradius : float
        [m].
    corner_radius : float, optional
        [m]; 0 (the default) is the raw hexagon.

    Returns
    -------
    float
    """
    return 6.0 * circumradius - corner_radius * (4.0 * math.sqrt(3.0) - 2.0 * math.pi)


def hexagon_reference(circumradius: float, speed: float, corner_radius: float = 0.0):
    """Regular hexagon centred at the origin with a vertex at (circumradius, 0), counter-clockwise
    at constant speed.

    At corner_radius 0 the path starts at that vertex, the heading jumps by pi/3 at each vertex and
    omega_r = 0 throughout. Above 0 each corner is a circular arc tangent to both of its edges, and the
    path starts where the arc of the first vertex ends; delta_r rises by pi/3 along each arc, so it is
    continuous within a lap (it runs from 2 pi/3 to 8 pi/3 and steps back by 2 pi at the lap's end).

    Parameters
    ----------
    circumradius : float
        Distance of the vertices from the centre, also the edge length [m].
    speed : float
        v_r [m/s].
    corner_radius : float, optional
        Radius of the arcs [m], 0 <= corner_radius < circumradius sqrt(3) / 2.

    Returns
    -------
    callable
        time -> ndarray of the 7 reference values (module docstring); it repeats after
        ``hexagon_lap_length(circumradius, corner_radius) / speed``.

    Raises
    ------
    ValueError
        For a corner radius outside that range.
    """
    largest = largest_corner_radius(circumradius)
    if not 0.0 <= corner_radius < largest:
        raise ValueError(f"corner_radius {corner_radius!r}: expected 0 <= corner_radius < circumradius sqrt(3) / 2 "
                         f"= {largest:g}")
    vertices = [(circumradius * math.cos(k * _TURN), circumradius * math.sin(k * _TURN)) for k in range(7)]
    headings = [2 * math.pi / 3 + k * _TURN for k in range(7)]   # of edge k, from vertex k to k + 1
    tangent = corner_radius * math.tan(_TURN / 2)                # vertex to the arc's tangent points
    edge_time = (circumradius - 2 * tangent) / speed
    arc_time = corner_radius * _TURN / speed
    corner_time = edge_time + arc_time
    turn_rate = speed / corner_radius if corner_radius > 0 else 0.0

    def reference(time: float) -> np.ndarray:
        rest = time % (6 * corner_time)
        edge = min(int(rest // corner_time), 5)
        along = rest - edge * corner_time
        (x0, y0), (x1, y1) = vertices[edge], vertices[edge + 1]
        heading = headings[edge]
        if along <= edge_time:   # on the straight part of edge `edge`
            distance = tangent + speed * along
            return np.array([x0 + distance * math.cos(heading), y0 + distance * math.sin(heading),
                             heading, speed, 0.0, 0.0, 0.0])
        # on the arc round vertex edge + 1, centred a corner radius left of where the edge ends
        turned = min((along - edge_time) * turn_rate, _TURN)
        x_end, y_end = x1 - tangent * math.cos(heading), y1 - tangent * math.sin(heading)
        x_c, y_c = x_end - corner_radius * math.sin(heading), y_end + corner_radius * math.cos(heading)
        now = heading + turned
        return np.array([x_c + corner_radius * math.sin(now), y_c - corner_radius * math.cos(now),
                         now, speed, turn_rate, 0.0, 0.0])

    corners = np.array(vertices)
    edge_headings = np.array(headings)

    def table(times: np.ndarray) -> np.ndarray:
        """`reference` at every time of `times`, one row each (the same arithmetic on arrays)."""
        rest = np.asarray(times, dtype=float) % (6 * corner_time)
        edge = np.minimum((rest // corner_time).astype(int), 5)
        along = rest - edge * corner_time
        (x0, y0), (x1, y1), heading = corners[edge].T, corners[edge + 1].T, edge_headings[edge]
        straight = along <= edge_time
        distance = tangent + speed * along
        turned = np.minimum((along - edge_time) * turn_rate, _TURN)
        x_c = x1 - tangent * np.cos(heading) - corner_radius * np.sin(heading)
        y_c = y1 - tangent * np.sin(heading) + corner_radius * np.cos(heading)
        now = heading + turned
        out = np.zeros((len(rest), 7))
        out[:, 0] = np.where(straight, x0 + distance * np.cos(heading), x_c + corner_radius * np.sin(now))
        out[:, 1] = np.where(straight, y0 + distance * np.sin(heading), y_c - corner_radius * np.cos(now))
        out[:, 2] = np.where(straight, heading, now)
        out[:, 3] = speed
        out[:, 4] = np.where(straight, 0.0, turn_rate)
        return out

    reference.table = table
    return reference


def reference(trajectory):
    """Reference function of a `twip.params.scenarios.Trajectory` (see the module docstring)."""
    if trajectory.kind == "hexagon":
        return hexagon_reference(trajectory.shape["circumradius"], trajectory.shape["v_r"],
                                 trajectory.shape.get("corner_radius", 0.0))
    return smooth_reference(trajectory.kind, trajectory.shape)


class TrajectoryReference:
    """`reference` of a trajectory, picklable (rebuilt from the trajectory, so that runs can go to
    worker processes), with its vectorised `table` (the whole-run backend samples it)."""

    def __init__(self, trajectory):
        self.trajectory = trajectory
        self._evaluate = reference(trajectory)
        if hasattr(self._evaluate, "table"):
            self.table = self._evaluate.table

    def __getstate__(self):
        return {"trajectory": self.trajectory}

    def __setstate__(self, state):
        self.__init__(state["trajectory"])

    def __call__(self, t: float) -> np.ndarray:
        return self._evaluate(t)
