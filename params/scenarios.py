"""Closed-loop scenarios: ``scenarios.toml``, validated.

Beside the trajectories and studies, what counts as a failed run ([failure], `FailureSettings`),
the limits a run is flagged for exceeding ([limits], `LimitSettings`) and the motor model of the
plant ([plant], `DcMotorSettings`). Each bad entry is one line naming the file and the dotted key
(`twip.params.settings_table.SettingsTable`); every number has its physical range
(`twip.params.ranges`); what joins this file's values with a control file's (a run's control
periods, its log) is checked by the commands (`twip.params.run_bounds`). The ``[sensors]`` tables
are validated with the rest of the file, by `twip.params.sensors` (`Scenarios.sensors`), so that
every command reading the file refuses a bad sensor value, whether or not it simulates the sensors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from . import ranges
from .control import SLIDING_KEYS, gain_range
from .sensors import DEFAULT_SCENARIOS_PATH, SensorSettings, sensor_settings
from .settings_table import SettingsTable, shown_value
from .toml_files import read_toml

#: The plant's motor: the commanded torque itself (within the limit), or a voltage-limited DC motor.
MOTOR_MODELS = ("torque", "dc")
TRAJECTORY_KINDS = {"circle": ("radius", "v_r"), "trifolium": ("rho", "w"),
                    "hexagon": ("circumradius", "v_r", "corner_radius")}
#: The range of each shape key (`twip.params.ranges`): sizes and speeds > 0; a corner radius may be 0.
_SHAPE_RANGES = {"radius": ranges.LENGTH, "rho": ranges.LENGTH, "circumradius": ranges.LENGTH,
                 "corner_radius": ranges.CORNER, "v_r": ranges.SPEED, "w": ranges.ANGULAR_RATE}
_SCENARIO_SECTIONS = ("simulation", "failure", "limits", "plant", "trajectory", "inner_study", "sensors")
_SIMULATION_KEYS = ("substeps", "log_period", "initial_theta")
_FAILURE_KEYS = ("bumper_height", "bumper_offset", "speed_limit", "saturation_time")
_LIMITS_KEYS = ("friction_coefficient", "wheel_speed_limit")
_PLANT_KEYS = ("motor", "dc_motor")
_DC_MOTOR_KEYS = ("supply_voltage", "stall_torque", "stall_current", "no_load_speed")
_MASS_STEP_KEYS = ("mass_after_step_fig6", "mass_after_step_fig7", "mass_after_step_fig8")
_INNER_STUDY_KEYS = ("v_d", "omega_d", "duration", "mass_step_time", *_MASS_STEP_KEYS, "cases")
@dataclass(frozen=True)
class Trajectory:
    """One reference trajectory of ``scenarios.toml`` (a table ``trajectory.<name>``)."""

    name: str
    kind: str                      # one of TRAJECTORY_KINDS
    shape: dict[str, float]        # radius and v_r; rho and w; or circumradius, v_r and corner_radius
    start: tuple[float, float, float]
    duration: float


@dataclass(frozen=True)
class FailureSettings:
    """What counts as a failed run ([failure] of ``scenarios.toml``).

    Attributes
    ----------
    bumper_height : float
        Height above the floor of the body's bumper tip when upright [m].
    bumper_offset : float
        Horizontal distance of the bumper tip from the axle when upright [m]; the body falls when the
        bumper touches the floor (`twip.simulation.loop.failure.fall_angle`).
    speed_limit : float
        |v| beyond it is a speed runaway [m/s].
    saturation_time : float
        A wheel torque held at the limit for longer than this fails the run [s].
    """

    bumper_height: float
    bumper_offset: float
    speed_limit: float
    saturation_time: float


@dataclass(frozen=True)
class LimitSettings:
    """Limits a run is flagged for exceeding, without failing ([limits] of ``scenarios.toml``).

    Attributes
    ----------
    friction_coefficient : float
        mu of the wheel-floor contact; a run whose required friction exceeds it is flagged.
    wheel_speed_limit : float
        Wheel speed relative to the body (the motor shaft's) beyond which a run is flagged [rad/s].
    """

    friction_coefficient: float
    wheel_speed_limit: float


@dataclass(frozen=True)
class DcMotorSettings:
    """Datasheet values of the DC gearmotor at each wheel ([plant.dc_motor] of ``scenarios.toml``).

    Attributes
    ----------
    supply_voltage : float
        Voltage the datasheet values are given at, the drive's supply [V].
    stall_torque : float
        Output-shaft torque at zero speed and full voltage [N m].
    stall_current : float
        Current at stall [A].
    no_load_speed : float
        Output-shaft speed at full voltage and no load [rad/s].
    """

    supply_voltage: float
    stall_torque: float
    stall_current: float
    no_load_speed: float

    @property
    def resistance(self) -> float:
        """Armature resistance [Ohm], supply_voltage / stall_current."""
        return self.supply_voltage / self.stall_current

    @property
    def torque_constant(self) -> float:
        """Torque per ampere at the output shaft [N m / A], stall_torque / stall_current (gearbox losses in)."""
        return self.stall_torque / self.stall_current

    @property
    def back_emf_constant(self) -> float:
        """Back-EMF per output-shaft speed [V s / rad], supply_voltage / no_load_speed."""
        return self.supply_voltage / self.no_load_speed


@dataclass(frozen=True)
class Scenarios:
    """The validated contents of ``scenarios.toml``; see the file for each key's meaning.

    Attributes
    ----------
    path : Path
        The file they were read from.
    substeps, log_period, initial_theta
        [simulation]: RK4 steps per control period, logged sample period [s], theta(0) [rad].
    failure : FailureSettings
        [failure]: what counts as a failed run.
    limits : LimitSettings
        [limits]: what a run is flagged for.
    motor : str
        [plant] motor, one of `MOTOR_MODELS`.
    dc_motor : DcMotorSettings
        [plant.dc_motor], used when `motor` is ``"dc"``.
    trajectories : dict of str to Trajectory
        [trajectory.<name>].
    inner_v_d, inner_omega_d, inner_duration, mass_step_time, masses_after_step, cases
        [inner_study]; `masses_after_step` maps a figure (``fig6``...) to the body mass after the step.
    sensors : twip.params.sensors.SensorSettings or None
        [sensors], validated with the rest of the file (None only for settings built by hand).
    """

    path: Path
    substeps: int
    log_period: float
    initial_theta: float
    failure: FailureSettings
    limits: LimitSettings
    motor: str
    dc_motor: DcMotorSettings
    trajectories: dict[str, Trajectory]
    inner_v_d: float
    inner_omega_d: float
    inner_duration: float
    mass_step_time: float
    masses_after_step: dict[str, float]   # figure -> body mass after the step
    cases: dict[str, dict[str, float]]
    sensors: SensorSettings | None = None   # [sensors]; None only for settings built by hand


def largest_corner_radius(circumradius: float) -> float:
    """The largest corner radius of a rounded regular hexagon: its inradius, circumradius sqrt(3) / 2.

    An arc of radius rho tangent to two edges that meet at the interior angle 2 pi / 3 touches each
    at rho tan(pi / 6) = rho / sqrt(3) from the vertex; the two arcs of an edge (of length
    circumradius) stay on it while 2 rho / sqrt(3) <= circumradius. At equality the edges vanish and
    the path is the inscribed circle.

    Parameters
    ----------
    circumradius : float
        [m].

    Returns
    -------
    float
        [m].
    """
    return circumradius * math.sqrt(3.0) / 2.0


def _trajectory(trajectories: SettingsTable, name: str) -> Trajectory:
    entry = trajectories.table(name, what="a table with kind, the kind's shape keys, start, duration")
    kind = entry.choice("kind", tuple(TRAJECTORY_KINDS))
    shape_keys = TRAJECTORY_KINDS[kind]
    entry.only(("kind", *shape_keys, "start", "duration"))
    shape = {key: entry.within(key, _SHAPE_RANGES[key]) for key in shape_keys}
    if kind == "hexagon":
        largest = largest_corner_radius(shape["circumradius"])
        if not shape["corner_radius"] < largest:
            raise entry.error("corner_radius", f"expected a number < circumradius sqrt(3) / 2 = {largest:g} "
                                               f"(the arcs' tangent points must stay on the edges), "
                                               f"got {shown_value(entry.values['corner_radius'])}")
    start = entry.pose("start", ranges.POSITION, ranges.HEADING)
    return Trajectory(name, kind, shape, start, entry.within("duration", ranges.DURATION))


def load_scenarios(path: str | Path | None = None) -> Scenarios:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or Path, optional
        TOML file; default the shipped ``params/scenarios.toml``.

    Returns
    -------
    Scenarios

    Raises
    ------
    ParamsError
        One line naming the file and the dotted key, on any missing, unknown or invalid entry.
    """
    path = Path(path) if path is not None else DEFAULT_SCENARIOS_PATH
    _, raw = read_toml(path, "scenario file")
    top = SettingsTable(path, raw).only(_SCENARIO_SECTIONS, unknown="unknown section")

    simulation = top.table("simulation", _SIMULATION_KEYS)
    substeps = simulation.integer("substeps", minimum=1, maximum=ranges.MAX_SUBSTEPS,
                                  why="1 ms RK4 steps at a 1 Hz control rate")
    log_period = simulation.within("log_period", ranges.LOG_PERIOD)
    initial_theta = simulation.within("initial_theta", ranges.TILT)

    table = top.table("failure", _FAILURE_KEYS)
    failure = FailureSettings(
        bumper_height=table.within("bumper_height", ranges.BUMPER),
        bumper_offset=table.within("bumper_offset", ranges.BUMPER),
        speed_limit=table.within("speed_limit", ranges.SPEED),
        saturation_time=table.within("saturation_time", ranges.TIME),
    )
    table = top.table("limits", _LIMITS_KEYS)
    limits = LimitSettings(friction_coefficient=table.within("friction_coefficient", ranges.FRICTION),
                           wheel_speed_limit=table.within("wheel_speed_limit", ranges.WHEEL_SPEED))
    plant = top.table("plant", _PLANT_KEYS)
    motor = plant.choice("motor", MOTOR_MODELS)
    table = plant.table("dc_motor", _DC_MOTOR_KEYS)
    dc_motor = DcMotorSettings(**{key: table.within(key, ranges.DC_MOTOR[key]) for key in _DC_MOTOR_KEYS})

    table = top.table("trajectory", what="tables trajectory.<name>")
    if not table.values:
        raise top.error("trajectory", "expected tables trajectory.<name>, got an empty table")
    trajectories = {name: _trajectory(table, name) for name in table.values}

    inner = top.table("inner_study", _INNER_STUDY_KEYS)
    v_d = inner.within("v_d", ranges.SIGNED_SPEED)
    omega_d = inner.within("omega_d", ranges.SIGNED_YAW_RATE)
    duration = inner.within("duration", ranges.DURATION)
    mass_step_time = inner.within("mass_step_time", ranges.TIME)
    masses = {key.removeprefix("mass_after_step_"): inner.within(key, ranges.BODY_MASS) for key in _MASS_STEP_KEYS}
    table = inner.table("cases", what="tables inner_study.cases.<case>")
    cases = {}
    for case in table.values:
        sliding = table.table(case, SLIDING_KEYS)
        cases[case] = {key: sliding.within(key, gain_range(key)) for key in SLIDING_KEYS}
    sensors = sensor_settings(top)

    return Scenarios(
        path=path, substeps=substeps, log_period=log_period, initial_theta=initial_theta,
        failure=failure, limits=limits, motor=motor, dc_motor=dc_motor, trajectories=trajectories,
        inner_v_d=v_d, inner_omega_d=omega_d, inner_duration=duration,
        mass_step_time=mass_step_time, masses_after_step=masses, cases=cases, sensors=sensors,
    )
