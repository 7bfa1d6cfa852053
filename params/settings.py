"""Controller gains (``control.toml``) and closed-loop scenarios (``scenarios.toml``), validated.

Each bad entry is a `ParamsError` with one line naming the file, the key (``section.key``) and
what was expected, as for the physical parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from .loader import ParamsError, read_toml

DEFAULT_CONTROL_PATH = Path(__file__).with_name("control.toml")
DEFAULT_SCENARIOS_PATH = Path(__file__).with_name("scenarios.toml")

RASMC_FORMS = ("printed", "model_based")
TRAJECTORY_KINDS = {"circle": ("radius", "v_r"), "trifolium": ("rho", "w"), "hexagon": ("circumradius", "v_r")}
SLIDING_KEYS = ("c_1", "c_2", "c_3", "alpha", "k_1", "k_2", "k_3", "k_4", "gamma_1", "gamma_2")
_CONTROL_SECTIONS = {
    "controller": ("rate_hz", "rasmc_form"),
    "sliding": SLIDING_KEYS,
    "smc": ("eps_1", "eta_1", "eps_2", "eta_2"),
    "pid": ("kp_omega", "ki_omega", "kd_omega", "kp_v", "ki_v", "kd_v", "kp_theta", "ki_theta", "kd_theta"),
    "backstepping": ("lambda_1", "lambda_2", "lambda_3", "lambda_4"),
    "dmlf": ("k_x", "k_y", "k_delta"),
}
_POSITIVE = {"rate_hz", "gamma_1", "gamma_2"}


def _table(path, table, key, expected_keys) -> dict:
    """table[key] as a dict holding exactly `expected_keys` (plus subtables when given as None)."""
    value = table.get(key)
    if not isinstance(value, dict):
        raise ParamsError(f"{path}: key '{key}': missing; expected a table with {', '.join(expected_keys)}")
    for name in value:
        if name not in expected_keys:
            raise ParamsError(f"{path}: key '{key}.{name}': unknown; expected only {', '.join(expected_keys)}")
    for name in expected_keys:
        if name not in value:
            raise ParamsError(f"{path}: key '{key}.{name}': missing")
    return value


def _number(path, key, value, minimum=0.0, strict=False) -> float:
    bound = f"{'>' if strict else '>='} {minimum:g}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamsError(f"{path}: key '{key}': expected a number {bound}, got {type(value).__name__} {value!r}")
    if not math.isfinite(value) or value < minimum or (strict and value == minimum):
        raise ParamsError(f"{path}: key '{key}': expected a finite number {bound}, got {value!r}")
    return float(value)


def _choice(path, key, value, choices) -> str:
    if value not in choices:
        raise ParamsError(f"{path}: key '{key}': expected one of {', '.join(choices)}, got {value!r}")
    return value


@dataclass(frozen=True)
class ControlSettings:
    """Gains by section and name, as in the file; `path` for messages and reports."""

    path: Path
    rate_hz: float
    rasmc_form: str
    gains: dict[str, dict[str, float]]

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz


def load_control(path: str | Path | None = None) -> ControlSettings:
    """Read and validate a controller-gain file (default the shipped ``params/control.toml``)."""
    path = Path(path) if path is not None else DEFAULT_CONTROL_PATH
    _, raw = read_toml(path, "controller-gain file")
    for name in raw:
        if name not in _CONTROL_SECTIONS:
            raise ParamsError(f"{path}: key '{name}': unknown section; expected {', '.join(_CONTROL_SECTIONS)}")
    gains = {}
    for section, keys in _CONTROL_SECTIONS.items():
        table = _table(path, raw, section, keys)
        if section == "controller":
            rate = _number(path, "controller.rate_hz", table["rate_hz"], strict=True)
            form = _choice(path, "controller.rasmc_form", table["rasmc_form"], RASMC_FORMS)
            continue
        gains[section] = {k: _number(path, f"{section}.{k}", table[k], strict=k in _POSITIVE) for k in keys}
    return ControlSettings(path, rate, form, gains)


@dataclass(frozen=True)
class Trajectory:
    name: str
    kind: str
    shape: dict[str, float]        # radius and v_r, rho and w, or circumradius and v_r
    start: tuple[float, float, float]
    duration: float


@dataclass(frozen=True)
class Scenarios:
    path: Path
    substeps: int
    torque_limit: float
    log_period: float
    theta_limit: float
    initial_theta: float
    trajectories: dict[str, Trajectory]
    inner_v_d: float
    inner_omega_d: float
    inner_duration: float
    mass_step_time: float
    masses_after_step: dict[str, float]   # figure -> body mass after the step
    cases: dict[str, dict[str, float]]


def load_scenarios(path: str | Path | None = None) -> Scenarios:
    """Read and validate a scenario file (default the shipped ``params/scenarios.toml``)."""
    path = Path(path) if path is not None else DEFAULT_SCENARIOS_PATH
    _, raw = read_toml(path, "scenario file")
    for name in raw:
        if name not in ("simulation", "trajectory", "inner_study"):
            raise ParamsError(f"{path}: key '{name}': unknown section; expected simulation, trajectory, inner_study")
    sim = _table(path, raw, "simulation", ("substeps", "torque_limit", "log_period", "theta_limit", "initial_theta"))
    substeps = sim["substeps"]
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ParamsError(f"{path}: key 'simulation.substeps': expected an integer >= 1, got {substeps!r}")
    trajectories = {}
    table = raw.get("trajectory")
    if not isinstance(table, dict) or not table:
        raise ParamsError(f"{path}: key 'trajectory': missing; expected tables trajectory.<name>")
    for name, entry in table.items():
        kind = _choice(path, f"trajectory.{name}.kind", entry.get("kind") if isinstance(entry, dict) else None,
                       tuple(TRAJECTORY_KINDS))
        shape_keys = TRAJECTORY_KINDS[kind]
        entry = _table(path, table, name, ("kind", *shape_keys, "start", "duration"))
        start = entry["start"]
        if not (isinstance(start, list) and len(start) == 3):
            raise ParamsError(f"{path}: key 'trajectory.{name}.start': expected [x, y, delta], got {start!r}")
        trajectories[name] = Trajectory(
            name, kind, {k: _number(path, f"trajectory.{name}.{k}", entry[k], strict=True) for k in shape_keys},
            tuple(_number(path, f"trajectory.{name}.start", s, minimum=-math.inf) for s in start),
            _number(path, f"trajectory.{name}.duration", entry["duration"], strict=True))
    steps = ("mass_after_step_fig6", "mass_after_step_fig7", "mass_after_step_fig8")
    inner = _table(path, raw, "inner_study", ("v_d", "omega_d", "duration", "mass_step_time", *steps, "cases"))
    cases = {}
    for case, values in inner["cases"].items():
        checked = _table(path, inner["cases"], case, SLIDING_KEYS)
        cases[case] = {k: _number(path, f"inner_study.cases.{case}.{k}", checked[k],
                                  strict=k in _POSITIVE) for k in SLIDING_KEYS}
    return Scenarios(
        path=path, substeps=substeps,
        torque_limit=_number(path, "simulation.torque_limit", sim["torque_limit"]),
        log_period=_number(path, "simulation.log_period", sim["log_period"], strict=True),
        theta_limit=_number(path, "simulation.theta_limit", sim["theta_limit"], strict=True),
        initial_theta=_number(path, "simulation.initial_theta", sim["initial_theta"], minimum=-math.inf),
        trajectories=trajectories,
        inner_v_d=_number(path, "inner_study.v_d", inner["v_d"], minimum=-math.inf),
        inner_omega_d=_number(path, "inner_study.omega_d", inner["omega_d"], minimum=-math.inf),
        inner_duration=_number(path, "inner_study.duration", inner["duration"], strict=True),
        mass_step_time=_number(path, "inner_study.mass_step_time", inner["mass_step_time"]),
        masses_after_step={key.removeprefix("mass_after_step_"): _number(path, f"inner_study.{key}", inner[key],
                                                                          strict=True) for key in steps},
        cases=cases,
    )
