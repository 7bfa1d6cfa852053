"""The closed-loop runs the proof checks measure along, built from the three settings files.

The inner-loop runs (section 4.1.4: omega_d, v_d of ``[inner_study]`` given directly, theta(0) of
``[simulation]``) on the vehicle as specified, and as *probes* with the model errors of the
robustness study: the body mass stepping mid-run, the plant's mass wrong from t = 0, and the paper's
printed model as the controller's nominal model on the derived plant. The trajectory runs are 2S-B
and 2S-D on the circle and the hexagon. Every run is logged at every control period (the checks
differentiate the logs).

A run of the vehicle as specified (`RunSpec.probe` false) that falls fails every check that reads
it: a PASS says the vehicle stays up under its motor and limits (`twip.verify.sensor_runs` runs the
same runs through its sensors). A probe puts another vehicle on the motors (a heavier body, a wrong
model); its fall fails a check unless that check measured the run leaving the theorem's hypothesis
before it fell, and then the check says so (`fall_finding`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..params import PhysicalParams
from ..params.control import ControlSettings
from ..params.names import GAIN_NAMES, Gain, controller_function
from ..params.scenarios import Scenarios
from ..simulation import Run, RunLog, simulate
from ..simulation.batch import DEFAULT_BUILD_DIR, make_backend
from ..simulation.scenarios.scenario_runs import constant_reference, initial_state, simulation_settings, trajectory_run


@dataclass(frozen=True)
class VerifyInputs:
    """The three settings files a user edits, validated."""

    params: PhysicalParams
    control: ControlSettings
    scenarios: Scenarios

    def gains(self, model: str = "derived") -> np.ndarray:
        """The gain vector k of the control file (`model` names the slots; every model has the same)."""
        return self.control.vector(GAIN_NAMES)

    def gain(self, name: str, model: str = "derived") -> float:
        """One gain of `gains` by its slot name."""
        return float(self.gains(model)[Gain[name]])


@dataclass(frozen=True)
class RunSpec:
    """What one verification run is."""

    name: str                 # e.g. "stw/mass-step"
    controller: str           # generated function, e.g. "control_stw_direct"
    nominal_model: str        # the model the controller is derived from ("derived" or "paper")
    trajectory: str | None    # a trajectory of the scenario file, or None for the inner-loop study
    plant_mass: str           # "nominal", "step" or "wrong"
    description: str
    probe: bool = False       # a model-error probe, not the vehicle as specified


@dataclass
class VerifyRun:
    """A run, its log, and the models and parameters the checks need to interpret it."""

    spec: RunSpec
    run: Run
    log: RunLog
    nominal: np.ndarray            # the controller's parameter vector
    plant_model: str = "derived"

    def plant_parameters(self, time: np.ndarray) -> np.ndarray:
        """(n, 9): the plant's parameters at each logged time (the mass step applied)."""
        return self.run.plant_parameters_at(time)


def backends(kind: str, build_dir: Path | None) -> dict[str, object]:
    """Backend per nominal model (``derived``, ``paper`` on the derived plant), of the `BACKENDS` name
    `kind`."""
    build_dir = DEFAULT_BUILD_DIR if build_dir is None else build_dir
    return {"derived": make_backend(kind, "derived", build_dir),
            "paper": make_backend(kind, "paper-on-derived", build_dir)}


INNER_CONTROLLERS = {"stw": "control_stw_direct", "rasmc": "control_rasmc_direct"}
_MASS_CASES = {
    "nominal": ("nominal", "the vehicle as specified: nominal model and plant"),
    "mass-step": ("step", "nominal model; the plant's body mass steps up mid-run"),
    "mass-wrong": ("wrong", "nominal model 2 kg; the plant's body mass is wrong from t = 0"),
    "paper-nominal": ("nominal", "the paper's printed model as the controller's nominal model, derived plant"),
}


def run_specs() -> list[RunSpec]:
    """Every run of the report, in order."""
    specs = []
    for loop, function in INNER_CONTROLLERS.items():
        for case, (mass, text) in _MASS_CASES.items():
            specs.append(RunSpec(f"{loop}/{case}", function, "paper" if case == "paper-nominal" else "derived",
                                 None, mass, text, probe=case != "nominal"))
    for combination in ("2S-B", "2S-D"):
        for trajectory in ("circle", "hexagon"):
            specs.append(RunSpec(f"{combination}/{trajectory}", controller_function(combination), "derived",
                                 trajectory, "nominal",
                                 f"{combination} along the {trajectory}, shipped models"))
    return specs


def build_run(spec: RunSpec, inputs: VerifyInputs, duration: float | None = None) -> Run:
    """The `Run` of `spec`; `duration` caps the settings' duration (a mass step then falls at
    the smaller of its configured time and half the run)."""
    scenarios, params = inputs.scenarios, inputs.params
    gains = inputs.gains(spec.nominal_model)
    nominal = np.array(params.vector())
    if spec.trajectory is None:
        length = scenarios.inner_duration if duration is None else min(duration, scenarios.inner_duration)
        ref = constant_reference(scenarios.inner_v_d, scenarios.inner_omega_d)
        x0 = initial_state(scenarios)
    else:
        trajectory = scenarios.trajectories[spec.trajectory]
        length = trajectory.duration if duration is None else min(duration, trajectory.duration)
        run = trajectory_run(trajectory, spec.controller, gains, params, scenarios, length)
        return dataclasses.replace(run, log_period=inputs.control.dt)
    mass_step = None
    if spec.plant_mass == "step":
        mass_step = (min(scenarios.mass_step_time, length / 2), scenarios.masses_after_step["fig8"])
    elif spec.plant_mass == "wrong":
        mass_step = (0.0, scenarios.masses_after_step["fig7"])
    settings = simulation_settings(scenarios, params) | {"log_period": inputs.control.dt}
    return Run(spec.controller, ref, x0, length, gains, nominal, mass_step=mass_step, **settings)


def simulate_all(inputs: VerifyInputs, backend: str = "c", build_dir: Path | None = None,
                 duration: float | None = None, specs: list[RunSpec] | None = None,
                 report: Callable[[str], None] | None = None) -> dict[str, VerifyRun]:
    """Simulate every run of `specs` (default `run_specs()`); `report` gets a progress line per run."""
    by_model = backends(backend, build_dir)
    runs = {}
    specs = run_specs() if specs is None else specs
    for i, spec in enumerate(specs, 1):
        run = build_run(spec, inputs, duration)
        log = simulate(run, by_model[spec.nominal_model])
        runs[spec.name] = VerifyRun(spec, run, log, np.array(run.nominal_parameters))
        if report:
            report(f"verify: run {i}/{len(specs)} {spec.name} ({run.duration:g} s): {run_line(spec, log)}")
    return runs


def run_line(spec: RunSpec, log: RunLog) -> str:
    """How a run ended, for the progress line: a fall of the vehicle as specified is a failure; a
    probe's fall is what its checks judge (they say whether the run had left the hypothesis)."""
    if not log.failed:
        return "stayed up"
    if spec.probe:
        return (f"fell at {log.failed_at:.3f} s ({log.failure}): a model-error probe; whether the fall is "
                "expected (the run left the theorem's hypothesis first) is in the checks that read it")
    return f"FELL at {log.failed_at:.3f} s ({log.failure}): the vehicle as specified does not stay up"


def fall_finding(vrun: VerifyRun, left_at: float | None, why: str = "") -> tuple[str | None, str | None]:
    """(problem, note) of a run's fall for a check: (None, None) when it stayed up; a note when it is
    a probe that left the check's hypothesis at `left_at` (<= its fall; `why` says how), else a
    problem (the vehicle as specified fell, or the hypothesis held up to the fall)."""
    log = vrun.log
    if not log.failed:
        return None, None
    name = vrun.spec.name
    if vrun.spec.probe and left_at is not None and left_at <= log.failed_at:
        return None, (f"{name} fell at {log.failed_at:.3g} s after leaving the hypothesis at {left_at:.3g} s"
                      + (f" ({why})" if why else "") + ": expected, no contradiction")
    if vrun.spec.probe:
        return f"{name} fell at {log.failed_at:.3g} s within the hypothesis: contradicts the theorem", None
    return f"{name} fell at {log.failed_at:.3g} s: the vehicle as specified does not stay up", None
