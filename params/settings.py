"""Controller gains (``control.toml``) and closed-loop scenarios (``scenarios.toml``), validated.

Each bad entry is a `ParamsError` with one line, ``<file>: key '<dotted.key>': <expected>, got <value>``,
as for the physical parameters. Every message is built by `SettingsTable`, which carries the file path and
the dotted key of the table being read.

`ControlSettings.vector` turns the settings into the generated controller's gain input ``k``
through `GAIN_SOURCES`, the one map from a gain slot to the file key it comes from. The [controller]
and [actuator] sections of ``control.toml`` hold settings (numbers and choices); every other section
holds gains (numbers).

``scenarios.toml`` gives, beside the trajectories and studies, what counts as a failed run ([failure],
`FailureSettings`), the limits a run is flagged for exceeding ([limits], `LimitSettings`) and the
motor model of the plant ([plant], `DcMotorSettings`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from .physical import ParamsError, read_toml, toml_key

DEFAULT_CONTROL_PATH = Path(__file__).with_name("control.toml")
DEFAULT_SCENARIOS_PATH = Path(__file__).with_name("scenarios.toml")

#: The 2-RASMC as printed (21), (30); the printed law times the sign of its loop's nominal input gain
#: (g_1 for the omega loop, psi for the v loop); the model-based equivalent control with (24)-(27).
RASMC_FORMS = ("printed", "printed_signed", "model_based")
#: How the PID estimates the derivative of a velocity error (see derivation/control_laws._pid).
PID_FORMS = ("error_difference", "on_measurement", "filtered", "implicit")
#: How the inner loop gets v_d_dot and omega_d_dot: by the chain rule from the reference's analytic
#: rates, or by a backward difference of the outer loop's outputs.
REFERENCE_RATES = ("analytic", "difference")
#: Anti-windup of the laws' integrators while a wheel torque is at its limit: frozen, or none.
ANTI_WINDUP_FORMS = ("conditional", "none")
#: What keeps the 2-RASMC's r_hat (27) from drifting under noise: nothing (as printed), a dead zone
#: on |sigma|, or sigma-modification (leakage); see derivation/control_laws.py.
ADAPTATION_REMEDIES = ("none", "dead_zone", "leakage")
#: The plant's motor: the commanded torque itself (within the limit), or a voltage-limited DC motor.
MOTOR_MODELS = ("torque", "dc")
TRAJECTORY_KINDS = {"circle": ("radius", "v_r"), "trifolium": ("rho", "w"),
                    "hexagon": ("circumradius", "v_r", "corner_radius")}
_NON_NEGATIVE_SHAPE_KEYS = {"corner_radius"}   # shape keys that may be 0; every other one is > 0
SLIDING_KEYS = ("c_1", "c_2", "c_3", "alpha", "k_1", "k_2", "k_3", "k_4", "gamma_1", "gamma_2")
_CONTROLLER_KEYS = ("rate_hz", "rasmc_form", "pid_form", "reference_rates")
_ACTUATOR_KEYS = ("torque_limit", "anti_windup")
_ADAPTATION_KEYS = ("remedy", "dead_zone", "leakage")
#: The LQR baseline's weights (Q diagonal, R) and the gains twip.verify.lqr designs from them.
LQR_WEIGHT_KEYS = ("q_e_xv", "q_e_v", "q_theta", "q_theta_dot", "r_v", "q_e_delta", "q_e_omega", "r_omega")
LQR_GAIN_KEYS = ("k_e_xv", "k_e_v", "k_theta", "k_theta_dot", "k_e_delta", "k_e_omega")
_SETTING_SECTIONS = ("controller", "actuator", "adaptation")   # sections of settings; every other one holds gains
_CONTROL_SECTIONS = {
    "controller": _CONTROLLER_KEYS,
    "actuator": _ACTUATOR_KEYS,
    "adaptation": _ADAPTATION_KEYS,
    "sliding": SLIDING_KEYS,
    "smc": ("eps_1", "eta_1", "eps_2", "eta_2"),
    "pid": ("kp_omega", "ki_omega", "kd_omega", "kp_v", "ki_v", "kd_v", "kp_theta", "ki_theta", "kd_theta",
            "n_filter"),
    "backstepping": ("lambda_1", "lambda_2", "lambda_3", "lambda_4"),
    "dmlf": ("k_x", "k_y", "k_delta"),
    "lqr": (*LQR_WEIGHT_KEYS, *LQR_GAIN_KEYS),
}
#: The sections of control.toml that hold gains (every one but the settings sections), with their keys.
GAIN_SECTIONS = {section: keys for section, keys in _CONTROL_SECTIONS.items() if section not in _SETTING_SECTIONS}
_POSITIVE = {"gamma_1", "gamma_2", "r_v", "r_omega"}   # gains that must be > 0; others >= 0 ...
_SIGNED = set(LQR_GAIN_KEYS)                            # ... but these, of either sign


def gain_domain(key: str) -> tuple[float | None, bool]:
    """(minimum, strict) of a gain key of control.toml, as `SettingsTable.number` takes them: any
    sign for the LQR gains (minimum None), > 0 for a few, >= 0 for the rest."""
    return (None if key in _SIGNED else 0.0), key in _POSITIVE

# [sensors] is read by twip.params.sensors.load_sensors, not here.
_SCENARIO_SECTIONS = ("simulation", "failure", "limits", "plant", "trajectory", "inner_study", "sensors")
_SIMULATION_KEYS = ("substeps", "log_period", "initial_theta")
_FAILURE_KEYS = ("bumper_height", "bumper_offset", "speed_limit", "saturation_time")
_LIMITS_KEYS = ("friction_coefficient", "wheel_speed_limit")
_PLANT_KEYS = ("motor", "dc_motor")
_DC_MOTOR_KEYS = ("supply_voltage", "stall_torque", "stall_current", "no_load_speed")
_MASS_STEP_KEYS = ("mass_after_step_fig6", "mass_after_step_fig7", "mass_after_step_fig8")
_INNER_STUDY_KEYS = ("v_d", "omega_d", "duration", "mass_step_time", *_MASS_STEP_KEYS, "cases")

_SHOWN_LENGTH = 60   # longest value text in a message; longer ones are cut


def shown_value(value) -> str:
    """`value` as an error message shows it: its repr, cut to `_SHOWN_LENGTH` characters."""
    text = repr(value)
    return text if len(text) <= _SHOWN_LENGTH else text[:_SHOWN_LENGTH - 3] + "..."


def _typed(value) -> str:
    return f"{type(value).__name__} {shown_value(value)}"


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _as_float(value: int | float) -> float:
    """float(value); an integer too large for a float is infinite."""
    try:
        return float(value)
    except OverflowError:
        return math.inf


class SettingsTable:
    """One table of a settings file, read with its file path and dotted key at hand.

    Every reader raises `ParamsError` with one line naming the file and the full dotted key, so
    that each kind of message is written once, here.
    """

    def __init__(self, path: Path, values: dict, key: str = ""):
        self.path = path
        self.values = values
        self.key = key

    def dotted(self, name: str) -> str:
        part = toml_key(name)
        return f"{self.key}.{part}" if self.key else part

    def error(self, name: str, text: str) -> ParamsError:
        return ParamsError(f"{self.path}: key '{self.dotted(name)}': {text}")

    def only(self, names: Iterable[str], unknown: str = "unknown") -> SettingsTable:
        """Self, once no key is outside `names`."""
        names = tuple(names)
        for name in self.values:
            if name not in names:
                raise self.error(name, f"{unknown}; expected only {', '.join(names)}")
        return self

    def get(self, name: str, expected: str):
        if name not in self.values:
            raise self.error(name, f"missing; expected {expected}")
        return self.values[name]

    def number(self, name: str, minimum: float | None = 0.0, strict: bool = False) -> float:
        """A finite number >= `minimum` (> when `strict`; any finite one when `minimum` is None)."""
        bound = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
        value = self.get(name, f"a number{bound}")
        if not _is_number(value):
            raise self.error(name, f"expected a number{bound}, got {_typed(value)}")
        number = _as_float(value)
        if not math.isfinite(number) or (minimum is not None and (number < minimum or (strict and number == minimum))):
            raise self.error(name, f"expected a finite number{bound}, got {shown_value(value)}")
        return number

    def integer(self, name: str, minimum: int = 1) -> int:
        value = self.get(name, f"an integer >= {minimum}")
        if not isinstance(value, int) or isinstance(value, bool):
            raise self.error(name, f"expected an integer >= {minimum}, got {_typed(value)}")
        if value < minimum:
            raise self.error(name, f"expected an integer >= {minimum}, got {shown_value(value)}")
        return value

    def choice(self, name: str, choices: tuple[str, ...]) -> str:
        expected = f"one of {', '.join(choices)}"
        value = self.get(name, expected)
        if not isinstance(value, str):
            raise self.error(name, f"expected {expected}, got {_typed(value)}")
        if value not in choices:
            raise self.error(name, f"expected {expected}, got {shown_value(value)}")
        return value

    def table(self, name: str, expected_keys: tuple[str, ...] | None = None, what: str | None = None) -> SettingsTable:
        """The subtable `name`; with `expected_keys`, one with no other key (each key is checked when read)."""
        if what is None:
            what = "a table" + (f" with {', '.join(expected_keys)}" if expected_keys else "")
        value = self.get(name, what)
        if not isinstance(value, dict):
            raise self.error(name, f"expected {what}, got {_typed(value)}")
        table = SettingsTable(self.path, value, self.dotted(name))
        return table if expected_keys is None else table.only(expected_keys)

    def pose(self, name: str) -> tuple[float, float, float]:
        expected = "[x, y, delta] of finite numbers"
        value = self.get(name, expected)
        if not (isinstance(value, list) and len(value) == 3
                and all(_is_number(v) and math.isfinite(_as_float(v)) for v in value)):
            raise self.error(name, f"expected {expected}, got {_typed(value)}")
        return tuple(float(v) for v in value)


def torque_bound(torque_limit: float) -> float:
    """The per-wheel bound |tau_i| <= bound of a ``torque_limit`` setting: the value, or inf for 0 (none).

    Parameters
    ----------
    torque_limit : float
        ``actuator.torque_limit`` [N m], >= 0.

    Returns
    -------
    float
    """
    return math.inf if torque_limit == 0 else float(torque_limit)


class GainSource(NamedTuple):
    """Where one slot of the gain vector comes from: key `key` of section `section`, through `convert`."""

    section: str
    key: str
    convert: Callable[[object], float] = float


#: Slots whose name or value differs from their key in the file. Every other key of a gain section
#: is the slot of the same name; a key named by an alias here has no slot of its own name.
_GAIN_ALIASES = {
    "alpha_s": GainSource("sliding", "alpha"),   # the paper's alpha of S = alpha s_2 + s_3 (15)
    "dt": GainSource("controller", "rate_hz", lambda rate: 1.0 / rate),
    "rasmc_model_based": GainSource("controller", "rasmc_form", lambda form: float(form == "model_based")),
    "rasmc_signed": GainSource("controller", "rasmc_form", lambda form: float(form == "printed_signed")),
    "rates_analytic": GainSource("controller", "reference_rates", lambda form: float(form == "analytic")),
    "torque_limit": GainSource("actuator", "torque_limit", torque_bound),   # 0 (none) -> inf
    "anti_windup": GainSource("actuator", "anti_windup", lambda form: float(form == "conditional")),
    # The remedy's own value; the other's slot is 0 (`ControlSettings.vector` zeroes the unselected one).
    "r_hat_dead_zone": GainSource("adaptation", "dead_zone"),
    "r_hat_leakage": GainSource("adaptation", "leakage"),
    "pid_on_measurement": GainSource("controller", "pid_form", lambda form: float(form == "on_measurement")),
    "pid_filtered": GainSource("controller", "pid_form", lambda form: float(form == "filtered")),
    "pid_implicit": GainSource("controller", "pid_form", lambda form: float(form == "implicit")),
    **{f"lqr_{key}": GainSource("lqr", key) for key in LQR_GAIN_KEYS},
}


def _gain_sources(sections: Mapping[str, tuple[str, ...]], aliases: Mapping[str, GainSource]
                  ) -> dict[str, GainSource]:
    """Slot name -> `GainSource` for every key of `sections`; ValueError when two would share a slot."""
    for slot, source in aliases.items():
        if source.key not in sections.get(source.section, ()):
            raise ValueError(f"gain slot '{slot}': alias of {source.section}.{source.key}, which is not in the schema")
    aliased = {(source.section, source.key) for source in aliases.values()}
    sources: dict[str, GainSource] = {}
    for section, keys in sections.items():
        for key in keys:
            if (section, key) in aliased:
                continue
            if key in sources:
                raise ValueError(f"gain slot '{key}': a key of both [{sources[key].section}] and [{section}]; "
                                 f"give one of them an alias")
            sources[key] = GainSource(section, key)
    for slot, source in aliases.items():
        if slot in sources:
            raise ValueError(f"gain slot '{slot}': alias of {source.section}.{source.key} and a key of "
                             f"[{sources[slot].section}]")
        sources[slot] = source
    return sources


#: Every slot the controller-gain file can fill: slot name -> (section, key, conversion).
GAIN_SOURCES: Mapping[str, GainSource] = MappingProxyType(_gain_sources(_CONTROL_SECTIONS, _GAIN_ALIASES))


def _check_choice(name: str, value, choices: tuple[str, ...]) -> None:
    """ValueError naming `name` unless `value` is one of `choices` (for the ``with_`` helpers)."""
    if value not in choices:
        raise ValueError(f"{name} {value!r}: expected one of {', '.join(choices)}")


@dataclass(frozen=True)
class ControlSettings:
    """Controller settings and gains by section and name, as in the file.

    Attributes
    ----------
    path : Path
        The file they were read from, for messages and reports.
    rate_hz : float
        Control rate [Hz].
    rasmc_form : str
        One of `RASMC_FORMS`.
    gains : dict of str to dict of str to float
        Section (``sliding``, ``smc``, ``pid``, ``backstepping``, ``dmlf``) -> key -> value.
    pid_form : str
        One of `PID_FORMS`.
    reference_rates : str
        One of `REFERENCE_RATES`: how the inner loop gets v_d_dot and omega_d_dot.
    torque_limit : float
        Per-wheel motor torque limit [N m], >= 0; 0 is none. The default (none) is only for settings
        built by hand: the shipped file sets a motor's limit.
    anti_windup : str
        One of `ANTI_WINDUP_FORMS`: what the laws' integrators do while a wheel torque is at its limit.
    adaptation : str
        One of `ADAPTATION_REMEDIES`: what bounds the 2-RASMC's r_hat under noise.
    dead_zone : float
        |sigma| below which r_hat does not grow, for the ``dead_zone`` remedy.
    leakage : float
        sigma-modification rate [1/s], for the ``leakage`` remedy.
    """

    path: Path
    rate_hz: float
    rasmc_form: str
    gains: dict[str, dict[str, float]]
    pid_form: str = PID_FORMS[0]
    reference_rates: str = REFERENCE_RATES[0]
    torque_limit: float = 0.0
    anti_windup: str = ANTI_WINDUP_FORMS[0]
    adaptation: str = ADAPTATION_REMEDIES[0]
    dead_zone: float = 0.0
    leakage: float = 0.0

    @property
    def dt(self) -> float:
        """Control period [s], ``1 / rate_hz``."""
        return 1.0 / self.rate_hz

    @property
    def torque_bound(self) -> float:
        """The per-wheel bound on |tau_l|, |tau_r| [N m]: `torque_limit`, or inf when it is 0."""
        return torque_bound(self.torque_limit)

    def with_form(self, form: str) -> ControlSettings:
        """A copy with another 2-RASMC form.

        Parameters
        ----------
        form : str
            One of `RASMC_FORMS`.

        Returns
        -------
        ControlSettings

        Raises
        ------
        ValueError
            When `form` is not one of `RASMC_FORMS`.
        """
        _check_choice("rasmc_form", form, RASMC_FORMS)
        return dataclasses.replace(self, rasmc_form=form)

    def with_pid_form(self, form: str) -> ControlSettings:
        """A copy with another PID form (one of `PID_FORMS`; ValueError otherwise)."""
        _check_choice("pid_form", form, PID_FORMS)
        return dataclasses.replace(self, pid_form=form)

    def with_reference_rates(self, form: str) -> ControlSettings:
        """A copy with another source of v_d_dot, omega_d_dot (one of `REFERENCE_RATES`; ValueError otherwise)."""
        _check_choice("reference_rates", form, REFERENCE_RATES)
        return dataclasses.replace(self, reference_rates=form)

    def with_actuator(self, torque_limit: float | None = None, anti_windup: str | None = None) -> ControlSettings:
        """A copy with another torque limit, anti-windup, or both; None keeps the current one.

        Parameters
        ----------
        torque_limit : float, optional
            Per-wheel limit [N m], a finite number >= 0; 0 is none.
        anti_windup : str, optional
            One of `ANTI_WINDUP_FORMS`.

        Returns
        -------
        ControlSettings

        Raises
        ------
        ValueError
            When `torque_limit` is not a finite number >= 0 or `anti_windup` not one of `ANTI_WINDUP_FORMS`.
        """
        changes = {}
        if torque_limit is not None:
            if not (_is_number(torque_limit) and math.isfinite(torque_limit) and torque_limit >= 0):
                raise ValueError(f"torque_limit {torque_limit!r}: expected a finite number >= 0 (0 = no limit)")
            changes["torque_limit"] = float(torque_limit)
        if anti_windup is not None:
            _check_choice("anti_windup", anti_windup, ANTI_WINDUP_FORMS)
            changes["anti_windup"] = anti_windup
        return dataclasses.replace(self, **changes)

    def with_adaptation(self, remedy: str, dead_zone: float | None = None,
                        leakage: float | None = None) -> ControlSettings:
        """A copy with another r_hat remedy (one of `ADAPTATION_REMEDIES`), and optionally its values
        (finite numbers >= 0; None keeps the current one); ValueError otherwise."""
        _check_choice("adaptation remedy", remedy, ADAPTATION_REMEDIES)
        changes = {"adaptation": remedy}
        for name, value in (("dead_zone", dead_zone), ("leakage", leakage)):
            if value is not None:
                if not (_is_number(value) and math.isfinite(value) and value >= 0):
                    raise ValueError(f"{name} {value!r}: expected a finite number >= 0")
                changes[name] = float(value)
        return dataclasses.replace(self, **changes)

    def vector(self, names: tuple[str, ...], sliding: dict | None = None) -> np.ndarray:
        """The controller's gain input ``k``, one value per slot of `names`, through `GAIN_SOURCES`.

        Parameters
        ----------
        names : tuple of str
            Slot names in the order of the generated code's ``GAIN_NAMES``.
        sliding : dict of str to float, optional
            Replaces the [sliding] section (a case of Table 2 in ``scenarios.toml``); it must hold
            exactly `SLIDING_KEYS`.

        Returns
        -------
        numpy.ndarray
            Float values, ``len(names)`` of them.

        Raises
        ------
        ValueError
            When a slot of `names` has no source, or `sliding` does not hold exactly `SLIDING_KEYS`.
        """
        sections = {"controller": {"rate_hz": self.rate_hz, "rasmc_form": self.rasmc_form,
                                   "pid_form": self.pid_form, "reference_rates": self.reference_rates},
                    "actuator": {"torque_limit": self.torque_limit, "anti_windup": self.anti_windup},
                    "adaptation": {"remedy": self.adaptation,
                                   "dead_zone": self.dead_zone if self.adaptation == "dead_zone" else 0.0,
                                   "leakage": self.leakage if self.adaptation == "leakage" else 0.0},
                    **self.gains}
        if sliding is not None:
            if set(sliding) != set(SLIDING_KEYS):
                raise ValueError(f"sliding: expected the keys {', '.join(SLIDING_KEYS)}, got {', '.join(sliding)}")
            sections["sliding"] = sliding
        values = []
        for name in names:
            source = GAIN_SOURCES.get(name)
            if source is None:
                raise ValueError(f"gain slot '{name}': no source in the controller-gain file; "
                                 f"expected one of {', '.join(GAIN_SOURCES)}")
            section = sections.get(source.section, {})
            if source.key not in section:
                raise ValueError(f"gain slot '{name}': these settings hold no {source.section}.{source.key}")
            values.append(source.convert(section[source.key]))
        return np.array(values, dtype=float)


def load_control(path: str | Path | None = None) -> ControlSettings:
    """Read and validate a controller-gain file.

    Parameters
    ----------
    path : str or Path, optional
        TOML file; default the shipped ``params/control.toml``.

    Returns
    -------
    ControlSettings

    Raises
    ------
    ParamsError
        One line naming the file and the dotted key, on any missing, unknown or invalid entry.
    """
    path = Path(path) if path is not None else DEFAULT_CONTROL_PATH
    _, raw = read_toml(path, "controller-gain file")
    top = SettingsTable(path, raw).only(_CONTROL_SECTIONS, unknown="unknown section")
    controller = top.table("controller", _CONTROLLER_KEYS)
    rate = controller.number("rate_hz", strict=True)
    form = controller.choice("rasmc_form", RASMC_FORMS)
    pid_form = controller.choice("pid_form", PID_FORMS)
    reference_rates = controller.choice("reference_rates", REFERENCE_RATES)
    actuator = top.table("actuator", _ACTUATOR_KEYS)
    torque_limit = actuator.number("torque_limit")
    anti_windup = actuator.choice("anti_windup", ANTI_WINDUP_FORMS)
    adaptation = top.table("adaptation", _ADAPTATION_KEYS)
    remedy = adaptation.choice("remedy", ADAPTATION_REMEDIES)
    dead_zone, leakage = adaptation.number("dead_zone"), adaptation.number("leakage")
    gains = {}
    for section, keys in _CONTROL_SECTIONS.items():
        if section not in _SETTING_SECTIONS:
            table = top.table(section, keys)
            gains[section] = {key: table.number(key, *gain_domain(key)) for key in keys}
    return ControlSettings(path, rate, form, gains, pid_form, reference_rates, torque_limit, anti_windup,
                           remedy, dead_zone, leakage)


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
    shape = {key: entry.number(key, strict=key not in _NON_NEGATIVE_SHAPE_KEYS) for key in shape_keys}
    if kind == "hexagon":
        largest = largest_corner_radius(shape["circumradius"])
        if not shape["corner_radius"] < largest:
            raise entry.error("corner_radius", f"expected a number < circumradius sqrt(3) / 2 = {largest:g} "
                                               f"(the arcs' tangent points must stay on the edges), "
                                               f"got {shown_value(entry.values['corner_radius'])}")
    return Trajectory(name, kind, shape, entry.pose("start"), entry.number("duration", strict=True))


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
    substeps = simulation.integer("substeps", minimum=1)
    log_period = simulation.number("log_period", strict=True)
    initial_theta = simulation.number("initial_theta", minimum=None)

    table = top.table("failure", _FAILURE_KEYS)
    failure = FailureSettings(
        bumper_height=table.number("bumper_height", strict=True),
        bumper_offset=table.number("bumper_offset", strict=True),
        speed_limit=table.number("speed_limit", strict=True),
        saturation_time=table.number("saturation_time"),
    )
    table = top.table("limits", _LIMITS_KEYS)
    limits = LimitSettings(friction_coefficient=table.number("friction_coefficient", strict=True),
                           wheel_speed_limit=table.number("wheel_speed_limit", strict=True))
    plant = top.table("plant", _PLANT_KEYS)
    motor = plant.choice("motor", MOTOR_MODELS)
    table = plant.table("dc_motor", _DC_MOTOR_KEYS)
    dc_motor = DcMotorSettings(**{key: table.number(key, strict=True) for key in _DC_MOTOR_KEYS})

    table = top.table("trajectory", what="tables trajectory.<name>")
    if not table.values:
        raise top.error("trajectory", "expected tables trajectory.<name>, got an empty table")
    trajectories = {name: _trajectory(table, name) for name in table.values}

    inner = top.table("inner_study", _INNER_STUDY_KEYS)
    v_d = inner.number("v_d", minimum=None)
    omega_d = inner.number("omega_d", minimum=None)
    duration = inner.number("duration", strict=True)
    mass_step_time = inner.number("mass_step_time")
    masses = {key.removeprefix("mass_after_step_"): inner.number(key, strict=True) for key in _MASS_STEP_KEYS}
    table = inner.table("cases", what="tables inner_study.cases.<case>")
    cases = {}
    for case in table.values:
        sliding = table.table(case, SLIDING_KEYS)
        cases[case] = {key: sliding.number(key, strict=key in _POSITIVE) for key in SLIDING_KEYS}

    return Scenarios(
        path=path, substeps=substeps, log_period=log_period, initial_theta=initial_theta,
        failure=failure, limits=limits, motor=motor, dc_motor=dc_motor, trajectories=trajectories,
        inner_v_d=v_d, inner_omega_d=omega_d, inner_duration=duration,
        mass_step_time=mass_step_time, masses_after_step=masses, cases=cases,
    )
