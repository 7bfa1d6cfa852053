"""The experiment's closed-loop runs: the section 6 circle with 2S-B, the controller fed by an estimator set.

Each run is `twip.simulation.simulate` of one `twip.simulation.Run` with an observer: the per-step
loop, on the generated C (`CBackend`, compiled on the host) or the generated NumPy code; the true state
without latency runs without one (the same run, in one C call). A set runs `replicas` times: with the
noise seeds of `noise_seeds`, or for the true state (no noise) with 1 and 2 RK4 steps per period, so
that the spread of every figure over a set's runs is its noise floor. Beside the sets:

- what the ``paper`` and ``paper_smoothed`` sets' falls depend on (`SENSITIVITY`): the paper's set
  with less UWB noise, none, and none at a faster ranging rate, the smoothed one without NLOS and
  without any UWB error, each seed, for `SENSITIVITY_DURATION`;
- latency (`LATENCY_STUDY`): combinations on the true state with the torques one and five control
  periods late, logged every period, for `LATENCY_DURATION`;
- r_hat over the long run per remedy, with the noisy estimator set and on the true state.

A replica keeps the UWB fixes its sensors gave (`metrics.recorded_fixes`), what the paper's vehicle
recorded.

Where the vehicle's loop runs a set (`LOOP_SETS`: every set with sensors, without a latency), a run of it
is that loop in one C call (`twip.simulation.loop.loop_run.LoopRunner.whole_run`: the firmware's C from the
sensor frame to the duties, the sensor models and the plant in C, on the Python sensor models' own noise
draws), given a `LoopRunner`; without one (``--backend c-step``, ``numpy``), with a latency or on the
emulated MCU, the Python observers step it (`twip.simulation.sensing.observers`, the reference the
loop was checked against: tests/test_loop_fall.py). Either way a replica is the same set, seed and run; the
loop's duty map takes the shaft speed from the encoders, the Python runs' drive the true one.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..params.control import ControlSettings
from ..params.experiment import ExperimentSettings
from ..params.names import State, controller_function
from ..simulation import Run, RunLog, simulate
from ..simulation.loop.backends import Backend
from ..simulation.scenarios.scenario_runs import trajectory_run
from ..simulation.sensing.sensor_models import noise_seeds
from .estimator_sets import PAPER_SMOOTHED, POSITION_CROSSOVER_HZ, TRUE_STATE, make_observer
from .metrics import fixes_of_ranges, recorded_fixes

#: The sets the vehicle's loop runs (twip.simulation.loop.loop_run.ESTIMATOR_SETS, and ``paper_smoothed``: the
#: paper's with the loop's position blend at `POSITION_CROSSOVER_HZ`).
LOOP_SETS = ("paper", PAPER_SMOOTHED, "least_squares", "kalman")

#: What the ``paper`` and ``paper_smoothed`` sets' falls depend on: label -> (set, range noise [m] or None
#: for the configured, NLOS outliers and dropouts kept, ranging rate [Hz] or None for the configured).
#: The paper's set with less noise, then none, at the configured rate; then none at 100 Hz, where each fix is
#: held for 10 ms instead of 100 ms; the smoothed set without NLOS, then without any UWB error.
SENSITIVITY = {"range noise 2 cm, no NLOS or dropouts": ("paper", 0.02, False, None),
               "no range noise, NLOS or dropouts": ("paper", 0.0, False, None),
               "no range noise, NLOS or dropouts, fixes at 100 Hz": ("paper", 0.0, False, 100.0),
               "smoothed, no NLOS or dropouts": ("paper_smoothed", None, False, None),
               "smoothed, no range noise, NLOS or dropouts": ("paper_smoothed", 0.0, False, None)}
#: Those runs last at most this long [s]: the raw set falls within 3 s.
SENSITIVITY_DURATION = 10.0
#: The latency study: combinations on the true state, each with these computation delays [control periods].
LATENCY_STUDY = (("2S-B", "L-B", "P-D"), (0, 1, 5))
#: Those runs last at most this long [s].
LATENCY_DURATION = 10.0
#: The emulated MCU's runs (each set's first replica again) last at most this long [s]: the emulator steps
#: the loop at about 2.3 s of wall time per simulated second, so the circle's 30 s would take 70 s a set;
#: the report compares them with the host's first as many seconds. 2.5 s holds the paper sets' falls
#: (1.1-2.0 s) and 25 UWB fixes.
PIL_DURATION = 2.5


def experiment_run(settings: ExperimentSettings, backend: Backend, estimator: str, seed: int,
                   duration: float | None = None, control: ControlSettings | None = None,
                   substeps: int | None = None, sensors=None, latency: tuple | None = None,
                   combination: str | None = None) -> Run:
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
    sensors : twip.params.sensors.SensorSettings, optional
        Default ``settings.sensors`` (the sensitivity runs pass others).
    latency : (float, float, int), optional
        UWB, IMU latency [s] and computation delay [periods]; default the file's ``[latency]``.
    combination : str, optional
        Default the file's.
    """
    control = settings.control if control is None else control
    latency = (settings.latency_uwb, settings.latency_imu, settings.latency_computation) if latency is None else latency
    scenarios = dataclasses.replace(settings.scenarios, initial_theta=settings.initial_theta)
    controller = settings.controller if combination is None else controller_function(combination)
    run = trajectory_run(settings.trajectory, controller, control.vector(), settings.params, scenarios, duration)
    x0 = np.array(run.initial_state)
    x0[State.v], x0[State.omega] = settings.initial_v, settings.initial_omega
    observer = None
    if estimator != TRUE_STATE or any(latency):
        observer = make_observer(estimator, settings.sensors if sensors is None else sensors, settings.params,
                                 control.dt, seed, backend, latency)
    return dataclasses.replace(run, initial_state=x0, observer=observer,
                               substeps=run.substeps if substeps is None else substeps)


@dataclass
class Replica:
    """One run of an estimator set: its log, noise seed, RK4 steps per period, wall time [s], and the
    UWB fixes its sensors gave ((n, 3): t, x, y; empty for the true state)."""

    log: RunLog
    seed: int
    substeps: int
    seconds: float
    fixes: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))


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
    (the noise floor of the remedies' differences); `estimator` the set it ran with (the true state:
    no noise at all)."""

    remedy: str
    seed: int
    log: RunLog
    seconds: float
    twin: bool = False
    estimator: str = ""


@dataclass(frozen=True)
class Job:
    """One closed-loop run of the experiment, which a worker process runs on its own backend.

    Attributes
    ----------
    kind : {"set", "adaptation", "pil", "sensitivity", "latency"}
        A replica of an estimator set; a long r_hat run; a set's first replica on the emulated MCU; a
        run of `SENSITIVITY`; a run of `LATENCY_STUDY`.
    estimator : str
    seed : int
    substeps : int or None
        RK4 steps per period (None: the scenario file's).
    remedy : str or None
        The r_hat remedy of an "adaptation" job.
    twin : bool
        An "adaptation" job's rerun with another seed.
    variant : str or None
        A "sensitivity" job's `SENSITIVITY` label; a "latency" job's combination.
    delay : int
        A "latency" job's computation delay [control periods].
    """

    kind: str
    estimator: str
    seed: int
    substeps: int | None = None
    remedy: str | None = None
    twin: bool = False
    variant: str | None = None
    delay: int = 0

    def label(self) -> str:
        """The job as its progress line names it."""
        if self.kind == "adaptation":
            return (f"r_hat, remedy {self.remedy}, set {self.estimator}"
                    + (" (twin, another noise seed)" if self.twin else ""))
        if self.kind == "sensitivity":
            return f"{self.estimator}, {self.variant}, seed {self.seed}"
        if self.kind == "latency":
            return f"{self.variant} on the true state, torques {self.delay} period(s) late"
        return f"{self.estimator}" + (" on the emulated MCU" if self.kind == "pil" else f", seed {self.seed}")


def set_jobs(settings: ExperimentSettings, estimator: str) -> list[Job]:
    """The replicas of one estimator set (see the module docstring)."""
    base = settings.scenarios.substeps
    return [Job("set", estimator, seed, base * (i + 1) if estimator == TRUE_STATE else base)
            for i, seed in enumerate(noise_seeds(settings.seed, settings.replicas))]


def adaptation_jobs(settings: ExperimentSettings) -> list[Job]:
    """One long run per remedy with the first noise seed (the same noise for every remedy), then the
    first remedy's twin with the second; then each remedy on the true state (no noise)."""
    first, second = noise_seeds(settings.seed, 2)
    noisy = settings.adaptation_estimator
    jobs = ([Job("adaptation", noisy, first, remedy=r) for r in settings.remedies]
            + [Job("adaptation", noisy, second, remedy=settings.remedies[0], twin=True)])
    if noisy != TRUE_STATE:
        jobs += [Job("adaptation", TRUE_STATE, 0, remedy=r) for r in settings.remedies]
    return jobs


def sensitivity_jobs(settings: ExperimentSettings) -> list[Job]:
    """Each run of `SENSITIVITY`, with every replica's seed (none without the ``paper`` set)."""
    if "paper" not in settings.estimators or settings.sensors is None:
        return []
    return [Job("sensitivity", estimator, job.seed, job.substeps, variant=label)
            for label, (estimator, *_) in SENSITIVITY.items() for job in set_jobs(settings, estimator)]


def latency_jobs(settings: ExperimentSettings) -> list[Job]:
    """Every combination of `LATENCY_STUDY` at each computation delay, on the true state."""
    combinations, delays = LATENCY_STUDY
    return [Job("latency", TRUE_STATE, 0, variant=c, delay=d) for c in combinations for d in delays]


def pil_jobs(settings: ExperimentSettings) -> list[Job]:
    """Each set's first replica again, with controller and estimators on the emulated MCU."""
    return [Job("pil", job.estimator, job.seed, job.substeps) for name in settings.estimators
            for job in set_jobs(settings, name)[:1]]


def _sensitivity_sensors(settings: ExperimentSettings, label: str):
    _, noise, outliers, rate = SENSITIVITY[label]
    uwb = settings.sensors.uwb
    uwb = dataclasses.replace(uwb, range_noise=uwb.range_noise if noise is None else noise,
                              rate_hz=uwb.rate_hz if rate is None else rate)
    if not outliers:
        uwb = dataclasses.replace(uwb, outlier_probability=0.0, dropout_probability=0.0)
    return dataclasses.replace(settings.sensors, uwb=uwb)


def run_job(settings: ExperimentSettings, backend: Backend, job: Job, loop_runner=None) -> Replica | AdaptationRun:
    """Simulate `job` on `backend` (a `PilBackend` for a "pil" job), or, for a set of `LOOP_SETS` without
    a latency, in one C call of `loop_runner` (a `twip.simulation.loop.loop_run.LoopRunner`) when given."""
    control = settings.control.with_adaptation(job.remedy) if job.kind == "adaptation" else None
    duration, sensors, latency, combination = None, None, None, None
    if job.kind == "adaptation":
        duration = settings.adaptation_duration
        if job.estimator == TRUE_STATE:
            latency = (0.0, 0.0, 0)
    elif job.kind == "sensitivity":
        duration = min(SENSITIVITY_DURATION, settings.trajectory.duration)
        sensors = _sensitivity_sensors(settings, job.variant)
    elif job.kind == "latency":
        duration = min(LATENCY_DURATION, settings.trajectory.duration)
        latency, combination = (0.0, 0.0, job.delay), job.variant
    elif job.kind == "pil":
        duration = min(PIL_DURATION, settings.trajectory.duration)
    if (loop_runner is not None and job.kind != "latency" and job.estimator in LOOP_SETS
            and not any((settings.latency_uwb, settings.latency_imu, settings.latency_computation))):
        target = backend.target if job.kind == "pil" else None
        return _loop_job(settings, loop_runner, job, duration, control, sensors or settings.sensors, target)
    run = experiment_run(settings, backend, job.estimator, job.seed, duration, control, job.substeps, sensors,
                         latency, combination)
    if job.kind == "latency":
        run = dataclasses.replace(run, log_period=run.dt)
    start = time.perf_counter()
    if job.kind == "latency" and hasattr(backend, "whole_run"):   # the true state, torques late: one C call
        log = backend.whole_run(dataclasses.replace(run, observer=None), job.delay)
    else:
        log = simulate(run, backend)
    seconds = time.perf_counter() - start
    if job.kind == "adaptation":
        return AdaptationRun(job.remedy, job.seed, log, seconds, job.twin, job.estimator)
    fixes = (recorded_fixes(run.observer, sensors or settings.sensors, settings.params)
             if run.observer is not None and settings.sensors is not None else np.zeros((0, 3)))
    return Replica(log, job.seed, run.substeps, seconds, fixes)


def _loop_job(settings: ExperimentSettings, runner, job: Job, duration, control, sensors,
              target=None) -> Replica | AdaptationRun:
    """`job` with the vehicle's loop in one C call, its recorded fixes from the range updates the loop got;
    with `target` (a "pil" job: `twip.simulation.mcu.pil.Target`) the loop on the emulated MCU, stepped
    (`LoopRunner.per_step` with a `PilLoop`), no fixes kept."""
    from ..simulation.loop.loop_run import LoopSettings, experiment_loop_run

    base = "paper" if job.estimator == PAPER_SMOOTHED else job.estimator
    crossover = POSITION_CROSSOVER_HZ if job.estimator == PAPER_SMOOTHED else 0.0
    run = experiment_loop_run(settings, base, job.seed, duration, control, job.substeps)
    loop = LoopSettings.of_run(run, base, sensors, settings.params, position_crossover=crossover)
    start = time.perf_counter()
    if target is not None:
        from ..simulation.mcu.pil import PilLoop  # unicorn, only for the MCU's runs
        out = runner.per_step(run, base, sensors, settings.params, job.seed, loop, loop=PilLoop(target, loop))
        return Replica(out.log, job.seed, run.substeps, time.perf_counter() - start)
    out = runner.whole_run(run, base, sensors, settings.params, job.seed, loop)
    seconds = time.perf_counter() - start
    if job.kind == "adaptation":
        return AdaptationRun(job.remedy, job.seed, out.log, seconds, job.twin, job.estimator)
    fixes = (fixes_of_ranges(out.uwb, out.log.estimate[0][[State.x, State.y]], sensors, settings.params)
             if len(out.log.time) else np.zeros((0, 3)))
    return Replica(out.log, job.seed, run.substeps, seconds, fixes)
