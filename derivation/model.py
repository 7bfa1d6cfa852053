"""A model variant: named symbolic matrices in the paper's notation."""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

#: Matrices every variant provides, with their shapes.
COMMON_EXPRESSIONS = {
    "M_bar": (3, 3), "V_bar": (3, 3), "G_bar": (3, 1), "B_bar": (3, 2), "H": (3, 3),
    "alpha": (1, 1), "P": (1, 1), "Q": (1, 1), "beta": (1, 1),
    "f": (3, 1), "g": (3, 1), "xdot": (8, 1),
}


@dataclass(frozen=True)
class Model:
    """Symbolic model of one variant.

    Attributes
    ----------
    name : str
        ``"derived"`` (from first principles) or ``"paper"`` (the paper's printed equations).
    expressions : dict of str to sympy.Matrix
        At least the keys of `COMMON_EXPRESSIONS`: M_bar, V_bar, G_bar, B_bar of eq. (3) in
        z = [omega, v, theta_dot]; H of eq. (2); alpha, P, Q, beta; f = [f1, f2, f3] and
        g = [g1, g2, g3] of eqs. (4)-(6); the plant right-hand side xdot.
    """

    name: str
    expressions: dict[str, sp.Matrix] = field(default_factory=dict)

    def __post_init__(self):
        for key, shape in COMMON_EXPRESSIONS.items():
            if key not in self.expressions:
                raise KeyError(f"model '{self.name}' lacks expression '{key}'")
            if self.expressions[key].shape != shape:
                raise ValueError(
                    f"model '{self.name}': '{key}' has shape {self.expressions[key].shape}, expected {shape}"
                )

    def __repr__(self) -> str:
        # Not the dataclass's: printing every expression takes minutes (in a REPL, or in a failing
        # test's traceback, which shows its arguments).
        return f"Model({self.name!r}, {len(self.expressions)} expressions)"

    def __getitem__(self, key: str) -> sp.Matrix:
        return self.expressions[key]
