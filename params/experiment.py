"""The experiment file (``params/experiment.toml``): section 6 of the paper as settings, validated.

Each bad entry is a `twip.params.ParamsError` of one line, ``<file>: key '<dotted.key>': <expected>,
got <value>``, built by `twip.params.settings_table.SettingsTable` as for the other settings files;
every number has its physical range (`twip.params.ranges`). The files the experiment file names
(vehicle, gains, scenarios) are read and validated with it, and the experiment's runs together are
bounded (`twip.params.run_bounds`): each run's periods, RK4 steps and log, and all of them at once.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from . import ranges
from .control import (
    ADAPTATION_REMEDIES,
    DEFAULT_CONTROL_PATH,
    GAIN_SECTIONS,
    ControlSettings,
    gain_range,
    load_control,
)
from .names import BASELINES, MODEL_NAMES, TABLE_5, controller_function
from .physical import PhysicalParams, load_params
from .run_bounds import RunSize, check_log_period, check_plan, check_run, run_size
from .scenarios import Scenarios, Trajectory, load_scenarios
from .settings_table import SettingsTable, shown_value
from .toml_files import ParamsError, read_toml

#: The shipped experiment file, beside the other settings files of twip.params.
DEFAULT_EXPERIMENT_PATH = DEFAULT_CONTROL_PATH.with_name("experiment.toml")
#: The estimator sets `twip.simulation.sensing.observers.make_observer` knows ("true": no sensors), and
#: `paper_smoothed` (`twip.experiment.estimator_sets`: the paper's set with its fixes blended with odometry).
ESTIMATOR_SETS = ("true", "paper", "least_squares", "kalman", "paper_smoothed")
#: The combinations of Table 5 and the baselines (section 6 ran 2S-B only; the others are accepted).
COMBINATIONS = tuple(TABLE_5 | BASELINES)
#: How far omega_r may be from v_r / radius, relative (the file states both; they must agree).
OMEGA_R_RTOL = 1e-9

_SECTIONS = ("experiment", "trajectory", "gains", "adaptation", "latency")
_EXPERIMENT_KEYS = ("params", "control", "scenarios", "model", "combination", "actuator_limits", "estimators",
                    "seed", "replicas")
_TRAJECTORY_KEYS = ("radius", "v_r", "omega_r", "duration", "start", "initial_v", "initial_omega", "initial_theta")
_ADAPTATION_KEYS = ("duration", "estimator", "remedies")
_LATENCY_KEYS = ("uwb", "imu", "computation")


@dataclass(frozen=True)
class ExperimentSettings:
    """The indoor experiment of section 6, as the experiment file gives it.

    Attributes
    ----------
    path : Path
        The experiment file.
    params : PhysicalParams
        The vehicle (plant and the controller's nominal model).
    control : ControlSettings
        control.toml with the section 6 gains in place (and no torque limit if `actuator_limits` is false).
    scenarios : Scenarios
        Simulation settings, failure criteria and motors of the scenario file.
    sensors : twip.params.sensors.SensorSettings or None
        The scenario file's [sensors] tables, read when an estimator set needs them; None when none does.
    model : str
        One of ``MODEL_NAMES``.
    combination : str
        A combination of Table 5 (section 6: ``"2S-B"``).
    actuator_limits : bool
    estimators : tuple of str
        Estimator sets, each one of `ESTIMATOR_SETS`.
    seed : int
        Root of the noise seeds.
    replicas : int
        Runs per estimator set (other noise seeds), >= 2, for the noise floor.
    trajectory : Trajectory
        The circle (radius, v_r), its start pose and duration.
    omega_r : float
        v_r / radius [rad/s], as stated in the file.
    initial_v, initial_omega, initial_theta : float
        v(0) [m/s], omega(0) [rad/s], theta(0) [rad]; every other rate starts at 0.
    gain_overrides : dict of str to dict of str to float
        The section 6 gains by control.toml section.
    adaptation_duration : float
        The r_hat run's simulated time [s].
    adaptation_estimator : str
        Its estimator set.
    remedies : tuple of str
        Its r_hat remedies, each one of ``ADAPTATION_REMEDIES``.
    latency_uwb, latency_imu : float
        How much later than measured the UWB ranges and the IMU samples reach the estimators [s].
    latency_computation : int
        Control periods between the measurement and the torques it gives (0: the same period).
    """

    path: Path
    params: PhysicalParams
    control: ControlSettings
    scenarios: Scenarios
    sensors: object | None
    model: str
    combination: str
    actuator_limits: bool
    estimators: tuple[str, ...]
    seed: int
    replicas: int
    trajectory: Trajectory
    omega_r: float
    initial_v: float
    initial_omega: float
    initial_theta: float
    gain_overrides: dict[str, dict[str, float]]
    adaptation_duration: float
    adaptation_estimator: str
    remedies: tuple[str, ...]
    latency_uwb: float = 0.0
    latency_imu: float = 0.0
    latency_computation: int = 0

    @property
    def controller(self) -> str:
        """The generated function of `combination`, e.g. ``control_2s_b``."""
        return controller_function(self.combination)

    def shortened(self, duration: float, adaptation_duration: float) -> ExperimentSettings:
        """A copy whose runs last at most `duration` and `adaptation_duration` [s] (``--short``)."""
        trajectory = dataclasses.replace(self.trajectory, duration=min(self.trajectory.duration, duration))
        return dataclasses.replace(self, trajectory=trajectory,
                                   adaptation_duration=min(self.adaptation_duration, adaptation_duration))


def _boolean(table: SettingsTable, name: str) -> bool:
    value = table.get(name, "true or false")
    if not isinstance(value, bool):
        raise table.error(name, f"expected true or false, got {type(value).__name__} {shown_value(value)}")
    return value


def _choices(table: SettingsTable, name: str, choices: tuple[str, ...]) -> tuple[str, ...]:
    """A non-empty list of distinct strings, each one of `choices`."""
    expected = f"a non-empty list of distinct names, each one of {', '.join(choices)}"
    value = table.get(name, expected)
    if (not isinstance(value, list) or not value or not all(isinstance(item, str) and item in choices
                                                            for item in value) or len(set(value)) != len(value)):
        raise table.error(name, f"expected {expected}, got {shown_value(value)}")
    return tuple(value)


def _file(table: SettingsTable, name: str) -> Path:
    """A path relative to the experiment file's folder."""
    value = table.get(name, "a file path (relative to this file)")
    if not isinstance(value, str) or not value:
        raise table.error(name, f"expected a file path (relative to this file), got {shown_value(value)}")
    return (table.path.parent / value).resolve()


def _gain_overrides(gains: SettingsTable) -> dict[str, dict[str, float]]:
    """{section: {key: value}} of the [gains.<section>] tables: sections and keys of control.toml's gains."""
    gains.only(GAIN_SECTIONS, unknown="unknown gain section")
    overrides = {}
    for section in gains.values:
        table = gains.table(section, what=f"a table of {section} gains").only(GAIN_SECTIONS[section])
        overrides[section] = {key: table.within(key, gain_range(key)) for key in table.values}
    return overrides


def _check_runs(top: SettingsTable, circle: SettingsTable, adaptation: SettingsTable, control: ControlSettings,
                scenarios: Scenarios, estimators: tuple[str, ...], replicas: int, remedies: int, duration: float,
                long: float) -> None:
    """A one-line `ParamsError` unless every run of the experiment, and all of them together, are
    within `twip.params.run_bounds`: each estimator set's replicas (the true state's with 1 to
    `replicas` times the scenario file's RK4 steps per period), each set's first replica again on
    the emulated MCU (``--pil-elf``), and one r_hat run per remedy and its twin, of `duration` and
    `long` [s]."""
    rate, base, log_period = control.rate_hz, scenarios.substeps, scenarios.log_period
    rate_from = f"controller.rate_hz = {rate:g} of {control.path.name}"
    most = base * (replicas if "true" in estimators else 1)
    check_run(circle, "duration", duration, rate, most, log_period, rate_from)
    check_run(adaptation, "duration", long, rate, base, log_period, rate_from)
    check_log_period(SettingsTable(scenarios.path, {"log_period": log_period}, "simulation"), "log_period",
                     log_period, rate, min(duration, long), rate_from,
                     f"{top.path.name}'s durations")
    dt = 1.0 / rate
    runs: list[tuple[str, RunSize]] = []
    for estimator in estimators:
        steps = [base * (i + 1) if estimator == "true" else base for i in range(replicas)]
        runs += [(estimator, run_size(duration, dt, n, log_period)) for n in steps + steps[:1]]   # and the MCU's
    runs += [("r_hat", run_size(long, dt, base, log_period))] * (remedies + 1)
    replicas_key = (top.table("experiment"), "replicas")
    check_plan(runs, dict.fromkeys(("periods", "rk4_steps", "rows"), replicas_key), "the experiment")


def load_experiment(path: str | Path | None = None) -> ExperimentSettings:
    """Read and validate an experiment file, and the settings files it names (with the scenario file's
    [sensors] tables when an estimator set needs them).

    Parameters
    ----------
    path : str or Path, optional
        TOML file; default the shipped ``params/experiment.toml``.

    Returns
    -------
    ExperimentSettings

    Raises
    ------
    twip.params.ParamsError
        One line naming the file and the dotted key, on any missing, unknown or invalid entry (of this
        file or of a file it names).
    """
    path = Path(path) if path is not None else DEFAULT_EXPERIMENT_PATH
    _, raw = read_toml(path, "experiment file")
    top = SettingsTable(path, raw).only(_SECTIONS, unknown="unknown section")
    experiment = top.table("experiment", _EXPERIMENT_KEYS)
    files = {name: _file(experiment, name) for name in ("params", "control", "scenarios")}
    model = experiment.choice("model", MODEL_NAMES)
    combination = experiment.choice("combination", COMBINATIONS)
    actuator_limits = _boolean(experiment, "actuator_limits")
    estimators = _choices(experiment, "estimators", ESTIMATOR_SETS)
    seed = experiment.integer("seed", minimum=0, maximum=ranges.MAX_SEED, why="64 bits")
    replicas = experiment.integer("replicas", minimum=2, maximum=ranges.MAX_REPLICAS,
                                  why="a spread's size to a few percent")

    circle = top.table("trajectory", _TRAJECTORY_KEYS)
    radius, v_r = circle.within("radius", ranges.LENGTH), circle.within("v_r", ranges.SPEED)
    omega_r = circle.within("omega_r", ranges.ANGULAR_RATE)
    if not math.isclose(omega_r, v_r / radius, rel_tol=OMEGA_R_RTOL):
        raise circle.error("omega_r", f"expected v_r / radius = {v_r / radius:g} (the circle's), got "
                                      f"{shown_value(omega_r)}")
    duration = circle.within("duration", ranges.DURATION)
    trajectory = Trajectory("circle", "circle", {"radius": radius, "v_r": v_r},
                            circle.pose("start", ranges.POSITION, ranges.HEADING), duration)
    initial_v = circle.within("initial_v", ranges.SIGNED_SPEED)
    initial_omega = circle.within("initial_omega", ranges.SIGNED_YAW_RATE)
    initial_theta = circle.within("initial_theta", ranges.TILT, "a tilt")

    overrides = _gain_overrides(top.table("gains", what="a table of [gains.<section>] tables"))
    adaptation = top.table("adaptation", _ADAPTATION_KEYS)
    adaptation_duration = adaptation.within("duration", ranges.DURATION)
    adaptation_estimator = adaptation.choice("estimator", ESTIMATOR_SETS)
    remedies = _choices(adaptation, "remedies", ADAPTATION_REMEDIES)
    latency = top.table("latency", _LATENCY_KEYS)
    delays = (latency.number("uwb"), latency.number("imu"), latency.integer("computation", minimum=0))

    for name, named in files.items():   # after every key of this file: its own errors come first
        if not named.is_file():
            raise experiment.error(name, f"expected a file path (relative to this file), got "
                                         f"{shown_value(experiment.values[name])}: no file {named}")
    params = load_params(files["params"])
    control = load_control(files["control"])
    scenarios = load_scenarios(files["scenarios"])   # with its [sensors] tables, whether or not a set needs them
    needed = any(name != "true" for name in (*estimators, adaptation_estimator))
    sensors = scenarios.sensors if needed else None
    _check_runs(top, circle, adaptation, control, scenarios, estimators, replicas, len(remedies), duration,
                adaptation_duration)
    gains = {section: {**values, **overrides.get(section, {})} for section, values in control.gains.items()}
    control = dataclasses.replace(control, gains=gains)
    if not actuator_limits:
        control = control.with_actuator(torque_limit=0.0)
    return ExperimentSettings(path, params, control, scenarios, sensors, model, combination,
                              actuator_limits, estimators, seed, replicas, trajectory, omega_r, initial_v,
                              initial_omega, initial_theta,
                              overrides, adaptation_duration, adaptation_estimator, remedies, *delays)


__all__ = ["DEFAULT_EXPERIMENT_PATH", "ESTIMATOR_SETS", "ExperimentSettings", "ParamsError", "load_experiment"]
