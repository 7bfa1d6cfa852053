"""Closed-loop simulation of the generated controllers on the generated plant.

The pieces: `Run` (what to simulate), a `Backend` (whose generated code runs: `NumpyBackend`, or
`CBackend` for the generated C compiled on the host), `simulate` (the loop) and its `RunLog`;
`scenario_run` builds a run of the paper's study from the settings files. References are in
`trajectories`, key performance indicators in `kpi`.

Examples
--------
>>> from twip.simulation import NumpyBackend, scenario_run, simulate
>>> log = simulate(scenario_run("circle", "2S-B", duration=0.1), NumpyBackend("derived"))
>>> log.column("theta").shape
(10,)
"""

from .loop.backends import Backend, CBackend, NumpyBackend
from .loop.closed_loop import Run, RunLog, simulate
from .scenarios.scenario_runs import scenario_run, trajectory_run

__all__ = ["Backend", "CBackend", "NumpyBackend", "Run", "RunLog", "scenario_run", "simulate",
           "trajectory_run"]
