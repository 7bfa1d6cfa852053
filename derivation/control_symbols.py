"""SymPy symbols of the control laws: reference, controller state, gains, in the paper's names.

Each tuple follows the slot order of `twip.params.names` (`Reference`, `ControllerState`, `Gain`):
the generated controller's array arguments ``r`` (reference), ``c`` (controller state, passed in
and out) and ``k`` (gains). The names' meanings are written there, once.
"""

import sympy as sp

from ..params.names import (  # noqa: F401  (re-exported beside the symbols)
    CONTROLLER_STATE_NAMES,
    DIAGNOSTIC_NAMES,
    GAIN_NAMES,
    REFERENCE_NAMES,
)

REFERENCE = tuple(sp.Symbol(name, real=True) for name in REFERENCE_NAMES)
x_r, y_r, delta_r, v_r, omega_r, v_r_dot, omega_r_dot = REFERENCE

CONTROLLER_STATE = tuple(sp.Symbol(name, real=True) for name in CONTROLLER_STATE_NAMES)

GAINS = tuple(sp.Symbol(name, real=True) for name in GAIN_NAMES)
