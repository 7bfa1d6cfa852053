"""`load_plant`: the generated dynamics of a model with the values of a parameter file."""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np

from ..codegen.flavours import python_module
from ..params import PhysicalParams, load_params
from ..params.names import check_model_name


class Plant:
    """Generated TWIP dynamics evaluated with one set of parameter values.

    Uses the ``param`` flavour of the generated NumPy code, so any parameter file's values are
    honoured without regenerating; `p` can be changed between calls (a mass step mid-run).

    Attributes
    ----------
    model : str
        ``"derived"`` or ``"paper"``.
    params : PhysicalParams
        Where the values came from.
    p : ndarray, shape (9,)
        Parameter vector in the order of ``twip.params.PARAMETER_NAMES``.
    state_names, input_names : tuple of str
        Slot order of `xdot`'s arguments.
    """

    def __init__(self, model: str, params: PhysicalParams) -> None:
        self.model = model
        self.params = params
        self._code = importlib.import_module(python_module(model, "param"))
        self.p = np.array(params.vector(), dtype=float)
        self.state_names = self._code.STATE
        self.input_names = self._code.INPUTS

    def xdot(self, state, torques) -> np.ndarray:
        """State derivative for the state (x, y, delta, omega, x_v, v, theta, theta_dot) and
        torques (tau_l, tau_r); trailing axes broadcast as a batch."""
        return self._code.xdot(state, torques, self.p)

    def fg(self, state) -> tuple[np.ndarray, np.ndarray]:
        """f = (f1, f2, f3) and g = (g1, g2, g3) of eqs. (4)-(6)."""
        return self._code.fg(state, self.p)

    def mass_matrix(self, state) -> np.ndarray:
        """M_bar of eq. (3) as a 3x3 array."""
        return self._code.mass_matrix(state, self.p).reshape(3, 3)

    def linearization(self, state, torques) -> tuple[np.ndarray, np.ndarray]:
        """A = dF/dx (8x8) and B = dF/du (8x2) at (state, torques)."""
        A, B = self._code.linearization(state, torques, self.p)
        return A.reshape(8, 8), B.reshape(8, 2)

    def __repr__(self):
        return f"Plant(model={self.model!r}, params={str(self.params.path)!r})"


def load_plant(params: str | Path | None = None, model: str = "derived") -> Plant:
    """The generated plant of `model` with the values of the parameter file `params`.

    Parameters
    ----------
    params : str or Path, optional
        A TOML parameter file; default the shipped ``params/twip.toml``.
    model : {"derived", "paper"}
        The model derived from first principles (default) or the paper's printed one.

    Returns
    -------
    Plant

    Raises
    ------
    twip.params.ParamsError
        If the parameter file is invalid.
    ValueError
        If `model` is not a known variant.

    Examples
    --------
    >>> plant = load_plant()
    >>> plant.xdot([0, 0, 0, 0, 0, 0, 0.1, 0], [0, 0]).shape
    (8,)
    """
    return Plant(check_model_name(model), load_params(params))
