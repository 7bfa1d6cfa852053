"""Reference trajectories of section 5: circle, trifolium (both symbolic, differentiated exactly)
and hexagon (piecewise linear).

`reference(trajectory)` returns a function of time giving (x_r, y_r, delta_r, v_r, omega_r), the
slot order of the controller's reference input. For the smooth curves v_r = |p_dot|,
delta_r = atan2(y_dot, x_dot) and omega_r = (x_dot y_ddot - y_dot x_ddot) / v_r^2,
all from SymPy derivatives of the curve.
"""

from __future__ import annotations

import math

import numpy as np
import sympy as sp

t = sp.Symbol("t", real=True)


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


def smooth_reference(kind: str, shape: dict[str, float]):
    """Reference function of a circle or trifolium; delta_r in (-pi, pi] (the controllers wrap
    the heading error, so no unwrapping is needed)."""
    x_r, y_r = curve(kind, shape)
    xd, yd = sp.diff(x_r, t), sp.diff(y_r, t)
    xdd, ydd = sp.diff(xd, t), sp.diff(yd, t)
    speed = sp.sqrt(xd**2 + yd**2)
    turn = (xd * ydd - yd * xdd) / (xd**2 + yd**2)
    evaluate = sp.lambdify(t, [x_r, y_r, sp.atan2(yd, xd), speed, turn], "numpy")

    def reference(time: float) -> np.ndarray:
        return np.array([float(value) for value in evaluate(time)])

    return reference


def hexagon_reference(circumradius: float, speed: float):
    """Regular hexagon centred at the origin with a vertex at (circumradius, 0), counter-clockwise
    at constant speed; the heading jumps by pi/3 at each vertex and omega_r = 0 on the edges."""
    vertices = [(circumradius * math.cos(k * math.pi / 3), circumradius * math.sin(k * math.pi / 3))
                for k in range(7)]
    edge_time = circumradius / speed  # edge length equals the circumradius

    def reference(time: float) -> np.ndarray:
        rest = time % (6 * edge_time)
        edge = min(int(rest // edge_time), 5)
        fraction = (rest - edge * edge_time) / edge_time
        (x0, y0), (x1, y1) = vertices[edge], vertices[edge + 1]
        heading = 2 * math.pi / 3 + edge * math.pi / 3
        return np.array([x0 + fraction * (x1 - x0), y0 + fraction * (y1 - y0), heading, speed, 0.0])

    return reference


def reference(trajectory):
    """Reference function of a `twip.params.settings.Trajectory`."""
    if trajectory.kind == "hexagon":
        return hexagon_reference(trajectory.shape["circumradius"], trajectory.shape["v_r"])
    return smooth_reference(trajectory.kind, trajectory.shape)
