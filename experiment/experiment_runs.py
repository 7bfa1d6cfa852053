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

import numpy as np

from ..params.control import ControlSettings
from ..params.experiment import ExperimentSettings
from ..params.names import State
from ..simulation import Run, RunLog, simulate
from ..simulation.loop.backends import Backend
from ..simulation.scenarios.scenario_runs import trajectory_run
from .estimator_sets import TRUE_STATE, make_observer, noise_seeds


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
    run = trajectory_run(settings.trajectory, settings.controller, control.vector(),
                         settings.params, scenarios, duration)
    x0 = np.array(run.initial_state)
    x0[State.v], x0[State.omega] = settings.initial_v, settings.initial_omega
    observer = make_observer(estimator, settings.sensors, settings.params, control.dt, seed, backend)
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


@dataclass
class AdaptationRun:
    """The long run of one r_hat remedy; `twin` marks the first remedy's rerun with another noise seed
    (the noise floor of the remedies' differences)."""

    remedy: str
    seed: int
    log: RunLog
    seconds: float
    twin: bool = False


@dataclass(frozen=True)
class Job:
    """One closed-loop run of the experiment, which a worker process runs on its own backend.

    Attributes
    ----------
    kind : {"set", "adaptation", "pil"}
        A replica of an estimator set; a long r_hat run; a set's first replica on the emulated MCU.
    estimator : str
    seed : int
    substeps : int or None
        RK4 steps per period (None: the scenario file's).
    remedy : str or None
        The r_hat remedy of an "adaptation" job.
    twin : bool
        An "adaptation" job's rerun with another seed.
    """

    kind: str
    estimator: str
    seed: int
    substeps: int | None = None
    remedy: str | None = None
    twin: bool = False

    def label(self) -> str:
        """The job as its progress line names it."""
        if self.kind == "adaptation":
            return f"r_hat, remedy {self.remedy}" + (" (twin, another noise seed)" if self.twin else "")
        return f"{self.estimator}" + (" on the emulated MCU" if self.kind == "pil" else f", seed {self.seed}")


def set_jobs(settings: ExperimentSettings, estimator: str) -> list[Job]:
    """The replicas of one estimator set (see the module docstring)."""
    base = settings.scenarios.substeps
    return [Job("set", estimator, seed, base * (i + 1) if estimator == TRUE_STATE else base)
            for i, seed in enumerate(noise_seeds(settings.seed, settings.replicas))]


def adaptation_jobs(settings: ExperimentSettings) -> list[Job]:
    """One long run per remedy with the first noise seed (the same noise for every remedy), then the
    first remedy's twin with the second."""
    first, second = noise_seeds(settings.seed, 2)
    return ([Job("adaptation", settings.adaptation_estimator, first, remedy=r) for r in settings.remedies]
            + [Job("adaptation", settings.adaptation_estimator, second, remedy=settings.remedies[0], twin=True)])


def pil_jobs(settings: ExperimentSettings) -> list[Job]:
    """Each set's first replica again, with controller and estimators on the emulated MCU."""
    return [Job("pil", job.estimator, job.seed, job.substeps) for name in settings.estimators
            for job in set_jobs(settings, name)[:1]]


def run_job(settings: ExperimentSettings, backend: Backend, job: Job) -> Replica | AdaptationRun:
    """Simulate `job` on `backend` (a `PilBackend` for a "pil" job)."""
    control = settings.control.with_adaptation(job.remedy) if job.kind == "adaptation" else None
    duration = settings.adaptation_duration if job.kind == "adaptation" else None
    run = experiment_run(settings, backend, job.estimator, job.seed, duration, control, job.substeps)
    start = time.perf_counter()
    log = simulate(run, backend)
    seconds = time.perf_counter() - start
    if job.kind == "adaptation":
        return AdaptationRun(job.remedy, job.seed, log, seconds, job.twin)
    return Replica(log, job.seed, run.substeps, seconds)
