"""The estimator sets of the experiment: one `twip.simulation.closed_loop.Observer` per set and seed.

``"true"`` is the controller fed the true state (`twip.simulation.closed_loop.TrueState`), which needs
no sensor model. Every other set is `twip.simulation.estimation.make_observer`'s, configured by the
[sensors] tables of the scenario file (`twip.params.sensors`); while those modules are absent (they
are written beside this one), asking for a set other than ``"true"`` raises `EstimatorsUnavailable`
naming what is missing, and the experiment runs the sets it can.
"""

from __future__ import annotations

import importlib

import numpy as np

from twip.params import PhysicalParams
from twip.simulation.closed_loop import Observer, TrueState

#: The set without sensors.
TRUE_STATE = "true"


class EstimatorsUnavailable(RuntimeError):
    """The sensor and estimator modules an estimator set needs are not installed (yet)."""


def noise_seeds(seed: int, count: int) -> tuple[int, ...]:
    """`count` independent integer seeds from the root `seed` (``numpy.random.SeedSequence(seed).spawn``)."""
    return tuple(int(child.generate_state(1)[0]) for child in np.random.SeedSequence(seed).spawn(count))


def make_observer(name: str, sensors, params: PhysicalParams, dt: float, seed: int) -> Observer:
    """The observer of estimator set `name` for one run.

    Parameters
    ----------
    name : str
        ``"true"``, or a set of `twip.simulation.estimation.make_observer`.
    sensors : twip.params.sensors.SensorSettings or None
        The [sensors] tables of the scenario file (`ExperimentSettings.sensors`); None when that module is
        absent.
    params : PhysicalParams
        The vehicle the estimators assume.
    dt : float
        The control period [s] (the rate the observer is called at).
    seed : int
        The sensors' noise seed.

    Returns
    -------
    Observer

    Raises
    ------
    EstimatorsUnavailable
        For a set other than ``"true"`` while the sensor or estimator module is missing.
    """
    if name == TRUE_STATE:
        return TrueState()
    if sensors is None:
        raise EstimatorsUnavailable(f"twip.params.sensors is not there; only the '{TRUE_STATE}' set can run")
    try:
        estimation = importlib.import_module("twip.simulation.estimation")
    except ModuleNotFoundError as exc:
        raise EstimatorsUnavailable(f"twip.simulation.estimation is not there ({exc}); only the "
                                    f"'{TRUE_STATE}' set can run") from None
    return estimation.make_observer(name, sensors, params, dt, seed)
