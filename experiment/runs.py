"""The experiment's closed-loop runs: the section 6 circle with 2S-B, the controller fed by an estimator set.

Each run is `twip.simulation.simulate` of one `twip.simulation.Run` with an observer: the per-step
loop, on the generated C (`CBackend`, compiled on the host) or the generated NumPy code. A set runs
`replicas` times: with the noise seeds of `noise_seeds`, or for the true state (no noise) with 1 and
2 RK4 steps per period, so that the spread of every figure over a set's runs is its noise floor.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twip.params.settings import ControlSettings
from twip.simulation import CBackend, NumpyBackend, Run, RunLog, simulate
from twip.simulation.backends import Backend
from twip.simulation.scenario import trajectory_run

from .observers import TRUE_STATE, make_observer, noise_seeds
from .settings import ExperimentSettings

#: The backends `twip experiment --backend` names.
BACKENDS = ("c", "numpy")


def make_backend(name: str, model: str, build_dir: Path) -> Backend:
    """``"c"``: `CBackend` (the generated C compiled in `build_dir`); ``"numpy"``: `NumpyBackend`."""
    if name == "c":
        return CBackend(model, Path(build_dir))
    if name == "numpy":
        return NumpyBackend(model)
    raise ValueError(f"backend '{name}': expected one of {', '.join(BACKENDS)}")


def experiment_run(settings: ExperimentSettings, backend: Backend, estimator: str, seed: int,
                   duration: float | None = None, control: ControlSettings | None = None,
                   substeps: int | None = None) -> Run:
    """One run of the experiment: the circle from the file's start pose and rates, with a fresh observer.

    Parameters
    ----------
    settings : ExperimentSettings
    backend : Backend
        Whose slot names the gain vector follows.
    estimator : str
        The estimator set.
    seed : int
        Its noise seed.
    duration : float, optional
        [s]; default the trajectory's.
    control : ControlSettings, optional
        Default ``settings.control`` (the r_hat runs pass one with another remedy).
    substeps : int, optional
        RK4 steps per control period; default the scenario file's.
    """
    control = settings.control if control is None else control
    scenarios = dataclasses.replace(settings.scenarios, initial_theta=settings.initial_theta)
    run = trajectory_run(settings.trajectory, settings.controller, control.vector(backend.code.GAINS),
                         settings.params, scenarios, duration)
    x0 = np.array(run.initial_state)
    state = backend.code.STATE
    x0[state.index("v")], x0[state.index("omega")] = settings.initial_v, settings.initial_omega
    observer = make_observer(estimator, settings.sensors, settings.params, control.dt, seed)
    return dataclasses.replace(run, initial_state=x0, observer=observer,
                               substeps=run.substeps if substeps is None else substeps)


@dataclass
class Replica:
    """One run of an estimator set: its log, noise seed, RK4 steps per period and wall time [s]."""

    log: RunLog
    seed: int
    substeps: int
    seconds: float


@dataclass
class SetRuns:
    """The runs of one estimator set; ``replicas[0]`` is the one the figures draw."""

    estimator: str
    replicas: list[Replica]

    @property
    def primary(self) -> RunLog:
        return self.replicas[0].log


def run_set(settings: ExperimentSettings, backend: Backend, estimator: str, say=lambda line: None) -> SetRuns:
    """Every replica of one estimator set (see the module docstring)."""
    seeds = noise_seeds(settings.seed, settings.replicas)
    base = settings.scenarios.substeps
    replicas = []
    for i, seed in enumerate(seeds):
        substeps = base * (i + 1) if estimator == TRUE_STATE else base
        run = experiment_run(settings, backend, estimator, seed, substeps=substeps)
        start = time.perf_counter()
        log = simulate(run, backend)
        replicas.append(Replica(log, seed, substeps, time.perf_counter() - start))
        say(f"experiment: {estimator} run {i + 1}/{len(seeds)}: {run.duration:g} s simulated in "
            f"{replicas[-1].seconds:.1f} s" + (f", {log.failure} at {log.failed_at:.3g} s" if log.failed else ""))
    return SetRuns(estimator, replicas)


@dataclass
class AdaptationRun:
    """The long run of one r_hat remedy; `twin` marks the first remedy's rerun with another noise seed
    (the noise floor of the remedies' differences)."""

    remedy: str
    seed: int
    log: RunLog
    seconds: float
    twin: bool = False


def run_adaptation(settings: ExperimentSettings, backend: Backend, say=lambda line: None) -> list[AdaptationRun]:
    """One run of ``settings.adaptation_duration`` per remedy, with ``settings.adaptation_estimator`` and
    the first noise seed (the same noise for every remedy), then the first remedy's twin with the second."""
    first, second = noise_seeds(settings.seed, 2)
    jobs = [(remedy, first, False) for remedy in settings.remedies] + [(settings.remedies[0], second, True)]
    runs = []
    for remedy, seed, twin in jobs:
        control = settings.control.with_adaptation(remedy)
        run = experiment_run(settings, backend, settings.adaptation_estimator, seed,
                             duration=settings.adaptation_duration, control=control)
        start = time.perf_counter()
        log = simulate(run, backend)
        runs.append(AdaptationRun(remedy, seed, log, time.perf_counter() - start, twin))
        say(f"experiment: r_hat, remedy {remedy}{' (twin, another noise seed)' if twin else ''}: "
            f"{run.duration:g} s simulated in {runs[-1].seconds:.1f} s"
            + (f", {log.failure} at {log.failed_at:.3g} s" if log.failed else ""))
    return runs
