"""The paper's model exactly as printed: eqs. (2)-(6) with its alpha, P, Q, beta.

Kept as a variant so that the paper's results can be reproduced and compared; the derivation in
`derived_model` is the default everywhere. Where the two disagree, `twip paper-diff` reports it
term by term. Nothing here is corrected.
"""

from __future__ import annotations

import sympy as sp

from .model import Model
from .state_space import plant_rhs
from .symbols import J_W, M_W, D, J_delta, J_theta, g, l, m, omega, r, theta, theta_dot

_s, _c, _s2 = sp.sin(theta), sp.cos(theta), sp.sin(2 * theta)
_delta_dot = omega  # the paper writes delta_dot; omega = delta_dot by (32)

P = m * l**2 + J_theta                           # below (3)
Q = 2 * M_W + 2 * J_W / r**2 + m                 # below (3)
alpha = D**2 * (2 * M_W + J_W / r**2) + J_delta  # below (3)
beta = P * Q - m**2 * l**2 * _c**2               # below (3)


def build() -> Model:
    """The printed model; cheap, but cached like the derived one for a uniform pipeline."""
    M_bar = sp.Matrix([  # (3)
        [alpha + m * l**2 * _s**2, 0, 0],
        [0, Q * r, m * l * r * _c],
        [0, m * l * r * _c, P],
    ])
    V_bar = sp.Matrix([  # (3)
        [-m * l**2 * _s2 * theta_dot, 0, 0],
        [0, 0, -m * l * r * _s * theta_dot],
        [-sp.Rational(1, 2) * m * l**2 * _s2 * _delta_dot, 0, 0],
    ])
    G_bar = sp.Matrix([0, 0, -m * g * l * _s])  # (3)
    B_bar = sp.Matrix([[-D / r, D / r], [r / 2, r / 2], [-1, -1]])  # (3)
    H = sp.Matrix([[-D / (2 * r), 1 / r, 0], [D / (2 * r), 1 / r, 0], [0, 0, 1]])  # (2)
    f = sp.Matrix([
        -m * l**2 * _s2 * theta_dot * _delta_dot / (alpha + m * l**2 * _s**2),  # (4)
        (-m**2 * g * l**2 * _s2 - m**2 * l**3 * _s2 * _c * _delta_dot**2
         + 2 * P * m * l * _s * theta_dot**2) / (2 * beta),  # (5)
        (-m**2 * l**2 * _s2 * theta_dot**2 + Q * m * l**2 * _s2 * _delta_dot**2
         + 2 * Q * m * g * l * _s) / (2 * beta),  # (6)
    ])
    gains = sp.Matrix([
        D / (r * (alpha + m * l**2 * _s**2)),   # (4)
        (P + m * l * r * _c) / (beta * r),      # (5)
        -(Q * r + m * l * _c) / (beta * r),     # (6)
    ])
    return Model("paper", {
        "M_bar": M_bar, "V_bar": V_bar, "G_bar": G_bar, "B_bar": B_bar, "H": H,
        "alpha": sp.Matrix([alpha]), "P": sp.Matrix([P]), "Q": sp.Matrix([Q]),
        "beta": sp.Matrix([beta]), "f": f, "g": gains, "xdot": plant_rhs(f, gains),
    })
