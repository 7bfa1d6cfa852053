"""Controller gains and settings: ``control.toml``, validated.

Each bad entry is a `ParamsError` with one line, ``<file>: key '<dotted.key>': <expected>, got <value>``,
as for the physical parameters (`twip.params.settings_table.SettingsTable` builds every message).

`ControlSettings.vector` turns the settings into the generated controller's gain input ``k``
through `GAIN_SOURCES`, the one map from a gain slot (`twip.params.names.Gain`) to the file key it
comes from. The [controller], [actuator] and [adaptation] sections hold settings (numbers and
choices); every other section holds gains (numbers).
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from . import ranges
from .names import GAIN_NAMES
from .settings_table import Range, SettingsTable, is_number
from .toml_files import read_toml

DEFAULT_CONTROL_PATH = Path(__file__).with_name("control.toml")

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
SLIDING_KEYS = ("c_1", "c_2", "c_3", "alpha", "k_1", "k_2", "k_3", "k_4", "gamma_1", "gamma_2")
_CONTROLLER_KEYS = ("rate_hz", "rasmc_form", "pid_form", "reference_rates")
_ACTUATOR_KEYS = ("torque_limit", "stall_torque", "no_load_speed", "v_d_limit", "anti_windup")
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
POSITIVE_GAINS = {"gamma_1", "gamma_2", "r_v", "r_omega"}   # gains that must be > 0; others >= 0 ...
_SIGNED = set(LQR_GAIN_KEYS)                            # ... but these, of either sign


def gain_domain(key: str) -> tuple[float | None, bool]:
    """(minimum, strict) of a gain key of control.toml, as `SettingsTable.number` takes them: any
    sign for the LQR gains (minimum None), > 0 for a few, >= 0 for the rest (`gain_range` adds the
    upper ends)."""
    return (None if key in _SIGNED else 0.0), key in POSITIVE_GAINS


def gain_range(key: str) -> Range:
    """The range of a gain key of control.toml (`twip.params.ranges`): the LQR weights by Bryson's
    rule, the LQR gains of either sign, gamma_1 and gamma_2 > 0, every other gain in [0, 1e6].

    Parameters
    ----------
    key : str
        A key of a gain section (``k_1``, ``q_theta``).

    Returns
    -------
    Range
    """
    if key in ("r_v", "r_omega"):
        return ranges.LQR_INPUT_WEIGHT
    if key in LQR_WEIGHT_KEYS:
        return ranges.LQR_WEIGHT
    if key in _SIGNED:
        return ranges.SIGNED_GAIN
    return ranges.POSITIVE_GAIN if key in POSITIVE_GAINS else ranges.GAIN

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
    """Where one slot of the gain vector comes from: key `key` of section `section`, through `convert`;
    or, for a slot that several keys of the section make, `from_section` of the whole section."""

    section: str
    key: str
    convert: Callable[[object], float] = float
    from_section: Callable[[Mapping[str, object]], float] | None = None


def motor_damping(actuator: Mapping[str, object]) -> float:
    """The back-EMF slope of the motor's torque-speed line, stall_torque / no_load_speed [N m s/rad]:
    the torque the motor loses per rad/s of shaft speed; 0 without a motor (stall_torque 0)."""
    stall, no_load = float(actuator["stall_torque"]), float(actuator["no_load_speed"])
    return stall / no_load if stall > 0 and no_load > 0 else 0.0


#: Slots whose name or value differs from their key in the file. Every other key of a gain section
#: is the slot of the same name; a key named by an alias here has no slot of its own name.
_GAIN_ALIASES = {
    "alpha_s": GainSource("sliding", "alpha"),   # the paper's alpha of S = alpha s_2 + s_3 (15)
    "dt": GainSource("controller", "rate_hz", lambda rate: 1.0 / rate),
    "rasmc_model_based": GainSource("controller", "rasmc_form", lambda form: float(form == "model_based")),
    "rasmc_signed": GainSource("controller", "rasmc_form", lambda form: float(form == "printed_signed")),
    "rates_analytic": GainSource("controller", "reference_rates", lambda form: float(form == "analytic")),
    "torque_limit": GainSource("actuator", "torque_limit", torque_bound),   # 0 (none) -> inf
    # The motor's torque-speed line the laws saturate to: stall torque (0: none -> inf) and its slope.
    "motor_stall_torque": GainSource("actuator", "stall_torque", torque_bound),
    "motor_damping": GainSource("actuator", "no_load_speed", from_section=motor_damping),
    "v_d_limit": GainSource("actuator", "v_d_limit", torque_bound),           # |v_d| [m/s]; 0 (none) -> inf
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
    stall_torque, no_load_speed : float
        The DC gearmotor the laws saturate to: the torque a wheel can get at shaft speed w is within
        stall_torque (+-1 - w / no_load_speed) [N m, rad/s]; stall_torque 0: none (an ideal torque
        source within `torque_limit`).
    v_d_limit : float
        |v_d| of the outer loops at most this [m/s] (0: none): what the motor can deliver.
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
    stall_torque: float = 0.0
    no_load_speed: float = 0.0
    v_d_limit: float = 0.0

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

    def with_actuator(self, torque_limit: float | None = None, anti_windup: str | None = None,
                      stall_torque: float | None = None, no_load_speed: float | None = None,
                      v_d_limit: float | None = None) -> ControlSettings:
        """A copy with other actuator settings; None keeps the current one.

        Parameters
        ----------
        torque_limit : float, optional
            Per-wheel limit [N m], a finite number >= 0; 0 is none.
        anti_windup : str, optional
            One of `ANTI_WINDUP_FORMS`.
        stall_torque, no_load_speed : float, optional
            The motor's line the laws saturate to [N m, rad/s], finite numbers >= 0; stall_torque 0:
            no motor line.
        v_d_limit : float, optional
            |v_d| limit [m/s], a finite number >= 0; 0 is none.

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
            if not (is_number(torque_limit) and math.isfinite(torque_limit) and torque_limit >= 0):
                raise ValueError(f"torque_limit {torque_limit!r}: expected a finite number >= 0 (0 = no limit)")
            changes["torque_limit"] = float(torque_limit)
        for name, value in (("stall_torque", stall_torque), ("no_load_speed", no_load_speed),
                            ("v_d_limit", v_d_limit)):
            if value is not None:
                if not (is_number(value) and math.isfinite(value) and value >= 0):
                    raise ValueError(f"{name} {value!r}: expected a finite number >= 0 (0 = none)")
                changes[name] = float(value)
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
                if not (is_number(value) and math.isfinite(value) and value >= 0):
                    raise ValueError(f"{name} {value!r}: expected a finite number >= 0")
                changes[name] = float(value)
        return dataclasses.replace(self, **changes)

    def vector(self, names: tuple[str, ...] = GAIN_NAMES, sliding: dict | None = None) -> np.ndarray:
        """The controller's gain input ``k``, one value per slot of `names`, through `GAIN_SOURCES`.

        Parameters
        ----------
        names : tuple of str
            Slot names; default every slot of `twip.params.names.Gain`, in its order (the generated
            controllers' ``k``).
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
                    "actuator": {"torque_limit": self.torque_limit, "stall_torque": self.stall_torque,
                                 "no_load_speed": self.no_load_speed, "v_d_limit": self.v_d_limit,
                                 "anti_windup": self.anti_windup},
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
            value = source.from_section(section) if source.from_section else source.convert(section[source.key])
            values.append(value)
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
    rate = controller.within("rate_hz", ranges.RATE)
    form = controller.choice("rasmc_form", RASMC_FORMS)
    pid_form = controller.choice("pid_form", PID_FORMS)
    reference_rates = controller.choice("reference_rates", REFERENCE_RATES)
    actuator = top.table("actuator", _ACTUATOR_KEYS)
    torque_limit = actuator.within("torque_limit", ranges.TORQUE_LIMIT)
    stall_torque = actuator.within("stall_torque", ranges.STALL_TORQUE)
    no_load_speed = actuator.within("no_load_speed", ranges.NO_LOAD_SPEED)
    if stall_torque > 0 and no_load_speed == 0:
        raise actuator.error("no_load_speed", f"expected a number > 0 with stall_torque {stall_torque:g} "
                                              "(0 only without a motor line), got 0")
    v_d_limit = actuator.within("v_d_limit", ranges.V_D_LIMIT)
    anti_windup = actuator.choice("anti_windup", ANTI_WINDUP_FORMS)
    adaptation = top.table("adaptation", _ADAPTATION_KEYS)
    remedy = adaptation.choice("remedy", ADAPTATION_REMEDIES)
    dead_zone, leakage = adaptation.within("dead_zone", ranges.DEAD_ZONE), adaptation.within("leakage", ranges.LEAKAGE)
    gains = {}
    for section, keys in _CONTROL_SECTIONS.items():
        if section not in _SETTING_SECTIONS:
            table = top.table(section, keys)
            gains[section] = {key: table.within(key, gain_range(key)) for key in keys}
    return ControlSettings(path, rate, form, gains, pid_form, reference_rates, torque_limit, anti_windup,
                           remedy, dead_zone, leakage, stall_torque, no_load_speed, v_d_limit)


def with_section_values(text: str, section: str, values: Mapping[str, float]) -> str:
    """The text of a settings file with the keys of `values` in table ``[section]`` set to them: each
    key's line is rewritten in place (its trailing comment kept), every other line stays as it was.

    Parameters
    ----------
    text : str
        The file's text.
    section : str
        A top-level table (``lqr``).
    values : mapping of str to float
        Key -> value (written with ``repr``, which reads back exactly).

    Returns
    -------
    str

    Raises
    ------
    ValueError
        When the table, or a key in it, is not in the text.
    """
    lines = text.splitlines(keepends=True)
    header = re.compile(r"^\s*\[([^\]]+)\]\s*(#.*)?$")
    inside, found = False, set()
    for index, line in enumerate(lines):
        match = header.match(line.rstrip("\n"))
        if match:
            inside = match.group(1).strip() == section
            continue
        if not inside:
            continue
        entry = re.match(r"^(\s*)([A-Za-z0-9_-]+)(\s*=\s*)([^#\n]*?)(\s*#.*)?(\n?)$", line)
        if entry and entry.group(2) in values:
            key = entry.group(2)
            indent, equals, comment, end = entry.group(1), entry.group(3), entry.group(5) or "", entry.group(6)
            lines[index] = f"{indent}{key}{equals}{float(values[key])!r}{comment}{end}"
            found.add(key)
    missing = sorted(set(values) - found)
    if missing:
        raise ValueError(f"[{section}]: no line for {', '.join(missing)} to rewrite")
    return "".join(lines)
