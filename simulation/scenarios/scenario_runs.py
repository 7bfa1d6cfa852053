"""Runs of the paper's scenarios, built from the settings files.

`trajectory_run` is the piece: a controller along a trajectory of a scenario file, from its start
pose with the file's initial tilt and simulation settings. `scenario_run` is the one call: the
paper's names (``"circle"``, ``"2S-B"``) and the shipped (or given) settings files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...params import PhysicalParams, load_params
from ...params.control import load_control
from ...params.names import STATE_NAMES, Reference, State, controller_function
from ...params.scenarios import Scenarios, Trajectory, load_scenarios
from ..loop.closed_loop import Run
from ..loop.failure import FailureCriteria
from .trajectories import TrajectoryReference


def simulation_settings(scenarios: Scenarios, params: PhysicalParams) -> dict:
    """The keyword arguments of `Run` that come from the scenario file: the [simulation] section,
    the failure criteria of [failure] for the vehicle of `params`, and the [plant]'s motors."""
    dc = scenarios.dc_motor
    return dict(substeps=scenarios.substeps, log_period=scenarios.log_period,
                failure=FailureCriteria.from_scenarios(scenarios, params.values["r"]),
                motor=(dc.stall_torque, dc.no_load_speed) if scenarios.motor == "dc" else None)


class ConstantReference:
    """The same reference vector at every instant, picklable (runs can go to worker processes)."""

    def __init__(self, values):
        self.values = np.array(values, dtype=float)

    def __call__(self, t: float) -> np.ndarray:
        return self.values


def constant_reference(v_d: float, omega_d: float) -> ConstantReference:
    """The reference of the inner-loop study (4.1.4): constant v_r = v_d and omega_r = omega_d at the
    origin, so that the "direct" outer law hands them to the inner loop; its rates are zero."""
    values = np.zeros(len(Reference))
    values[Reference.v_r], values[Reference.omega_r] = v_d, omega_d
    return ConstantReference(values)


def initial_state(scenarios: Scenarios, pose=(0.0, 0.0, 0.0)) -> np.ndarray:
    """At rest at `pose` (x, y, delta), tilted by the scenario file's initial theta."""
    x0 = np.zeros(len(STATE_NAMES))
    x0[[STATE_NAMES.index(name) for name in ("x", "y", "delta")]] = pose
    x0[State.theta] = scenarios.initial_theta
    return x0


def trajectory_run(trajectory: Trajectory, controller: str, gains: np.ndarray, params: PhysicalParams,
                   scenarios: Scenarios, duration: float | None = None) -> Run:
    """A run of the generated `controller` along `trajectory` from its start pose.

    Parameters
    ----------
    trajectory : Trajectory
        One of ``scenarios.trajectories``.
    controller : str
        Generated function name, e.g. ``"control_2s_b"``.
    gains : ndarray
        The controller's k (``ControlSettings.vector``).
    params : PhysicalParams
        The controller's nominal model, and the plant's.
    scenarios : Scenarios
        Initial tilt, simulation settings, failure criteria and motors.
    duration : float, optional
        Default the trajectory's.
    """
    return Run(controller, TrajectoryReference(trajectory), initial_state(scenarios, trajectory.start),
               trajectory.duration if duration is None else duration, gains, np.array(params.vector()),
               **simulation_settings(scenarios, params))


def scenario_run(trajectory: str = "circle", combination: str = "2S-B", duration: float | None = None,
                 params: str | Path | None = None, control: str | Path | None = None,
                 scenarios: str | Path | None = None, model: str = "derived") -> Run:
    """A run of the paper's study: a combination of Table 5 (or a baseline) along a trajectory of the
    scenario file.

    Parameters
    ----------
    trajectory : str
        A trajectory of the scenario file: ``"circle"``, ``"trifolium"`` or ``"hexagon"``.
    combination : str
        A combination of Table 5 (``"P-D"``, ``"P-B"``, ``"S-D"``, ``"S-B"``, ``"2S-D"``, ``"2S-B"``) or
        a baseline (``"L-D"``, ``"L-B"``: the LQR inner loop); `twip.params.names.controller_function`.
    duration : float, optional
        Simulated time [s]; default the trajectory's.
    params, control, scenarios : path, optional
        The parameter, gain and scenario files; default the shipped ones.
    model : {"derived", "paper"}
        The model whose generated code defines the gain slots (both have the same).

    Returns
    -------
    Run
        Simulate it with ``simulate(run, NumpyBackend(model))``.

    Raises
    ------
    ValueError
        For an unknown trajectory or combination (the message lists the known ones).
    twip.params.ParamsError
        For an invalid settings file.
    """
    function = controller_function(combination)
    settings = load_scenarios(scenarios)
    if trajectory not in settings.trajectories:
        raise ValueError(f"trajectory '{trajectory}': expected one of {', '.join(settings.trajectories)} "
                         f"(the trajectories of {settings.path})")
    gains = load_control(control).vector()
    return trajectory_run(settings.trajectories[trajectory], function, gains, load_params(params),
                          settings, duration)
