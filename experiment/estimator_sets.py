"""The estimator sets of the experiment: one `twip.simulation.loop.closed_loop.Observer` per set and seed.

``"true"`` is the controller fed the true state (`twip.simulation.sensing.observers.TrueObserver`), which needs
no sensor model. Every other set is `twip.simulation.sensing.observers.make_observer`'s, configured by the
[sensors] tables of the scenario file (`twip.params.sensors`), its estimator steps evaluated where the
backend says: the generated C on the host (`CBackend.estimators`), the emulated MCU
(`PilBackend.estimators`), or SymPy's lambdified steps for the NumPy backend.
"""

from __future__ import annotations

import numpy as np

from ..params import PhysicalParams
from ..params.sensors import SensorSettings
from ..simulation.loop.backends import Backend
from ..simulation.loop.closed_loop import Observer
from ..simulation.sensing import observers as estimation

#: The set without sensors.
TRUE_STATE = "true"


def noise_seeds(seed: int, count: int) -> tuple[int, ...]:
    """`count` independent integer seeds from the root `seed` (``numpy.random.SeedSequence(seed).spawn``)."""
    return tuple(int(child.generate_state(1)[0]) for child in np.random.SeedSequence(seed).spawn(count))


def make_observer(name: str, sensors: SensorSettings | None, params: PhysicalParams, dt: float, seed: int,
                  backend: Backend | None = None) -> Observer:
    """The observer of estimator set `name` for one run.

    Parameters
    ----------
    name : str
        ``"true"``, or a set of `twip.simulation.sensing.observers.make_observer`.
    sensors : twip.params.sensors.SensorSettings or None
        The [sensors] tables of the scenario file (`ExperimentSettings.sensors`; None when only the true
        state runs).
    params : PhysicalParams
        The vehicle the estimators assume.
    dt : float
        The control period [s] (the rate the observer is called at).
    seed : int
        The sensors' noise seed.
    backend : Backend, optional
        Whose ``estimators()`` evaluate the steps, when it has them (the generated C, the MCU).

    Returns
    -------
    Observer
    """
    functions = backend.estimators() if name != TRUE_STATE and hasattr(backend, "estimators") else None
    return estimation.make_observer(name, sensors, params, dt, seed, functions)
