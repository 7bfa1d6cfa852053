"""The campaign file (TOML): what a Monte Carlo campaign samples, validated with one-line errors.

A campaign draws `Campaign.count` samples; each sample is one vehicle (the plant's physical
parameters), one initial state, one set of gains and one mass step, and runs with every combination
on every trajectory of the file. Every sampled input is a `Spread`. The shipped examples
(``campaigns/examples/*.toml``) document each key in their comments.

Bad entries raise `ParamsError` with the one line of the other settings files,
``<file>: key '<dotted.key>': <expected>, got <value>``, through `twip.params.settings_table.SettingsTable`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..params import ParamsError, PhysicalParams, load_params, ranges
from ..params.control import GAIN_SECTIONS, LQR_GAIN_KEYS, ControlSettings, gain_domain, load_control
from ..params.names import BASELINES, PARAMETER_NAMES, STATE_NAMES, TABLE_5
from ..params.run_bounds import check_run, count_text
from ..params.scenarios import Scenarios, load_scenarios
from ..params.settings_table import SettingsTable, shown_value
from ..params.toml_files import read_toml

#: How a sampled input is drawn: uniform in [low, high]; normal(mean, sigma); evenly spaced over
#: [low, high] in sample order (sample i of n at low + i (high - low) / (n - 1)).
DISTRIBUTIONS = ("uniform", "normal", "grid")
#: How a draw X becomes a value: nominal (1 + X / 100); nominal + X; X itself.
UNITS = ("%", "offset", "value")
#: The string that keeps an input at its nominal value (to leave one out of ``parameters.all``).
NOMINAL = "nominal"
#: Every combination a campaign may run: Table 5 and the LQR baselines.
COMBINATIONS = (*TABLE_5, *BASELINES)
#: Gain sections of control.toml a campaign may override or spread: every key that fills a gain
#: slot (not the LQR weights: the LQR gains are numbers of the file), and the actuator's torque limit.
GAIN_KEYS: dict[str, tuple[str, ...]] = {
    **GAIN_SECTIONS,
    "lqr": LQR_GAIN_KEYS,
    "actuator": ("torque_limit",),
}
#: Runs per task when the file does not say: enough for this many tasks per worker, at most
#: `MAX_DEFAULT_CHUNK` runs each (a task costs the scheduler and the client about 10 ms).
TASKS_PER_WORKER = 10
MAX_DEFAULT_CHUNK = 50
#: Runs of one campaign (count x combinations x trajectories): 1e6, a result table of about 1 GB (one
#: row of some 120 numbers a run) and about 3 days of 1 s runs on one core.
MAX_RUNS = 1_000_000

_SECTIONS = ("campaign", "settings", "parameters", "initial", "gains", "mass_step")
_CAMPAIGN_KEYS = ("name", "seed", "count", "combinations", "trajectories", "duration", "model", "chunk")
_SETTINGS_KEYS = ("params", "control", "scenarios")
_SPREAD_KEYS = {"uniform": ("low", "high"), "normal": ("mean", "sigma"), "grid": ("low", "high")}
_MASS_STEP_KEYS = ("time", "mass")
#: Initial-state slots whose nominal is the trajectory's start pose.
_POSE = ("x", "y", "delta")


@dataclass(frozen=True)
class Domain:
    """Where a sampled value must lie: above `lower` (strictly when `strict`), or anywhere (None)."""

    lower: float | None = None
    strict: bool = False

    def holds(self, value: float) -> bool:
        """Whether `value` is finite and within the domain."""
        if not math.isfinite(value):
            return False
        if self.lower is None:
            return True
        return value > self.lower if self.strict else value >= self.lower

    def text(self) -> str:
        """The domain as an error message says it: ``finite``, ``> 0`` or ``>= 0``."""
        return "finite" if self.lower is None else f"{'>' if self.strict else '>='} {self.lower:g}"


ANY = Domain()
POSITIVE = Domain(0.0, strict=True)
NON_NEGATIVE = Domain(0.0)


@dataclass(frozen=True)
class Spread:
    """How one input is set in each sample.

    Attributes
    ----------
    distribution : str
        ``"fixed"`` (the value `low`), ``"nominal"``, or one of `DISTRIBUTIONS`.
    unit : str
        One of `UNITS`: how a draw X becomes the value (``"value"`` for fixed).
    low, high : float
        Bounds of a uniform or grid draw; `low` is the value of a fixed one.
    mean, sigma : float
        Of a normal draw.
    """

    distribution: str
    unit: str = "value"
    low: float = math.nan
    high: float = math.nan
    mean: float = 0.0
    sigma: float = 0.0

    @property
    def sampled(self) -> bool:
        """It differs between samples."""
        return self.distribution in DISTRIBUTIONS

    def value(self, nominal: float, draw: float) -> float:
        """The value of a draw X for this nominal value."""
        if self.distribution == NOMINAL:
            return float(nominal)
        if self.unit == "%":
            return float(nominal) * (1.0 + draw / 100.0)
        if self.unit == "offset":
            return float(nominal) + draw
        return float(draw)

    def draw(self, rng, index: int, count: int) -> float:
        """One draw X: from `rng` (a `numpy.random.Generator`), or the grid point of sample `index`."""
        if self.distribution == "uniform":
            return float(rng.uniform(self.low, self.high))
        if self.distribution == "normal":
            return float(rng.normal(self.mean, self.sigma))
        if self.distribution == "grid":
            return self.low if count == 1 else self.low + index * (self.high - self.low) / (count - 1)
        return self.low

    def ends(self) -> tuple[float, ...]:
        """The draws whose values must lie in the domain for every value to (uniform, grid: the
        bounds; normal: the mean, and draws beyond the domain are drawn again)."""
        if self.distribution == "normal":
            return (self.mean,)
        if self.distribution in ("uniform", "grid"):
            return (self.low, self.high)
        return (self.low,)


@dataclass(frozen=True)
class Campaign:
    """The validated contents of a campaign file.

    Attributes
    ----------
    path : Path
        The file.
    name : str
        Title of the report (default the file's stem).
    seed : int
        `numpy.random.SeedSequence` entropy; sample i draws from its i-th spawned child.
    count : int
        Samples; each runs with every combination on every trajectory.
    combinations : tuple of str
        Of `COMBINATIONS`.
    trajectories : tuple of str
        Trajectories of the scenario file.
    duration : float or None
        Simulated time of every run [s]; None: each trajectory's.
    model : str
        The generated code's model (its plant and controllers).
    chunk : int or None
        Runs per task; None: `default_chunk`.
    params, control, scenarios
        The settings files' contents.
    parameters : dict of str to Spread
        The plant's physical parameters (`PARAMETER_NAMES` order; the controller's model keeps the
        parameter file's values).
    initial : dict of str to Spread
        Initial state by slot: x, y, delta about the trajectory's start pose; theta about the
        scenario file's initial_theta; the rest about 0.
    gains : dict of (section, key) to Spread
        Gains of the controller-gain file (and ``actuator.torque_limit``).
    mass_step : dict of str to Spread, or None
        ``time`` (about the scenario file's inner_study.mass_step_time) and ``mass`` (about the
        sample's plant mass) of a step of the plant's body mass.
    """

    path: Path
    name: str
    seed: int
    count: int
    combinations: tuple[str, ...]
    trajectories: tuple[str, ...]
    duration: float | None
    model: str
    chunk: int | None
    params: PhysicalParams
    control: ControlSettings
    scenarios: Scenarios
    parameters: dict[str, Spread] = field(default_factory=dict)
    initial: dict[str, Spread] = field(default_factory=dict)
    gains: dict[tuple[str, str], Spread] = field(default_factory=dict)
    mass_step: dict[str, Spread] | None = None

    @property
    def runs(self) -> int:
        """Runs in all: count x combinations x trajectories."""
        return self.count * len(self.combinations) * len(self.trajectories)

    def sampled(self, distribution: str | None = None) -> list[str]:
        """The row columns of the inputs that differ between samples (`twip.campaigns.sampling`);
        with `distribution`, those of that distribution only."""
        spreads = [(f"p.{name}", spread) for name, spread in self.parameters.items()]
        spreads += [(f"x0.{name}", spread) for name, spread in self.initial.items()]
        spreads += [(f"k.{section}.{key}", spread) for (section, key), spread in self.gains.items()]
        spreads += [(f"mass_step.{name}", spread) for name, spread in (self.mass_step or {}).items()]
        return [name for name, spread in spreads
                if spread.sampled and distribution in (None, spread.distribution)]

    def default_chunk(self, workers: int) -> int:
        """`chunk`, or runs per task for about 10 tasks per worker (progress as it goes, little left over at the
        end), at most `MAX_DEFAULT_CHUNK`."""
        if self.chunk is not None:
            return self.chunk
        return max(1, min(MAX_DEFAULT_CHUNK, math.ceil(self.runs / (TASKS_PER_WORKER * max(1, workers)))))


def _names(table: SettingsTable, name: str, known: tuple[str, ...], what: str) -> tuple[str, ...]:
    """A non-empty list of names of `known` (a repeated one counts once)."""
    expected = f"a non-empty list of {what} ({', '.join(known)})"
    values = table.get(name, expected)
    if not (isinstance(values, list) and values and all(isinstance(v, str) for v in values)):
        raise table.error(name, f"expected {expected}, got {shown_value(values)}")
    for value in values:
        if value not in known:
            raise table.error(name, f"expected {expected}, got {shown_value(value)}")
    return tuple(dict.fromkeys(values))


def _spread(table: SettingsTable, name: str, label: str, nominal: float | None, domain: Domain) -> Spread:
    """One input: a number (fixed), ``"nominal"``, or a table of a distribution.

    `nominal` is None when it differs between runs (the pose of each trajectory, the plant mass of
    each sample); the bounds are then checked against `domain` when they are values, or percentages
    of a positive nominal (the mass) when the domain is positive. `twip.campaigns.sampling` checks
    every value again when it draws.
    """
    value = table.values[name]
    expected = (f"a number, \"{NOMINAL}\", or a table with distribution ({', '.join(DISTRIBUTIONS)}), "
                f"unit ({', '.join(UNITS)}) and its bounds")
    if isinstance(value, str) and value == NOMINAL:
        return Spread(NOMINAL)
    if isinstance(value, dict):
        entry = table.table(name)
        distribution = entry.choice("distribution", DISTRIBUTIONS)
        keys = _SPREAD_KEYS[distribution]
        entry.only(("distribution", "unit", *keys))
        unit = entry.choice("unit", UNITS)
        if distribution == "normal":
            if "mean" not in entry.values and unit == "value":
                raise entry.error("mean", "missing; expected a number (the mean of a normal draw in unit "
                                          "\"value\"; in \"%\" and \"offset\" it defaults to 0)")
            mean = entry.number("mean", minimum=None) if "mean" in entry.values else 0.0
            spread = Spread(distribution, unit, mean=mean, sigma=entry.number("sigma", strict=True))
        else:
            low, high = entry.number("low", minimum=None), entry.number("high", minimum=None)
            if high < low:
                raise entry.error("high", f"expected a number >= low = {low:g}, "
                                          f"got {shown_value(entry.values['high'])}")
            spread = Spread(distribution, unit, low=low, high=high)
        checked = entry
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        spread = Spread("fixed", low=table.number(name, minimum=None))
        checked = None
    else:
        raise table.error(name, f"expected {expected}, got {shown_value(value)}")
    if nominal is None and not (spread.unit == "value" or (spread.unit == "%" and domain == POSITIVE)):
        return spread
    keys = {"uniform": ("low", "high"), "grid": ("low", "high"), "normal": ("mean",)}.get(spread.distribution)
    for key, draw in zip(keys or (None,), spread.ends()):
        result = spread.value(1.0 if nominal is None else nominal, draw)
        if not domain.holds(result):
            where = (checked, key) if checked is not None and key in checked.values else (table, name)
            shown = where[0].values[where[1]] if where[1] in where[0].values else value
            would = f"{result:g}" if nominal is not None or spread.unit == "value" else f"{result:g} times its nominal"
            raise where[0].error(where[1], f"expected a number for which {label} is {domain.text()} "
                                           f"(it would be {would}), got {shown_value(shown)}")
    return spread


def _gain_domain(section: str, key: str) -> Domain:
    """control.toml's rule for a gain: any sign for the LQR gains, > 0 for a few, >= 0 for the rest."""
    minimum, strict = gain_domain(key)
    if minimum is None:
        return ANY
    return POSITIVE if strict else NON_NEGATIVE


def _nominal_gain(control: ControlSettings, section: str, key: str) -> float:
    return control.torque_limit if section == "actuator" else control.gains[section][key]


def _settings_path(settings: SettingsTable | None, key: str, base: Path) -> Path | None:
    if settings is None or key not in settings.values:
        return None
    value = settings.values[key]
    if not isinstance(value, str) or not value:
        raise settings.error(key, f"expected a path (relative to the campaign file), got {shown_value(value)}")
    path = Path(value)
    return path if path.is_absolute() else base / path


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file, and the settings files it names.

    Parameters
    ----------
    path : str or Path
        TOML file (see ``campaigns/examples/*.toml`` for every key).

    Returns
    -------
    Campaign

    Raises
    ------
    ParamsError
        One line naming the file and the dotted key, on any missing, unknown or invalid entry (or
        the settings file's own line for an invalid settings file).
    """
    path = Path(path)
    _, raw = read_toml(path, "campaign file")
    top = SettingsTable(path, raw).only(_SECTIONS, unknown="unknown section")
    settings = top.table("settings", _SETTINGS_KEYS) if "settings" in top.values else None
    base = path.parent
    params = load_params(_settings_path(settings, "params", base))
    control = load_control(_settings_path(settings, "control", base))
    scenarios = load_scenarios(_settings_path(settings, "scenarios", base))

    head = top.table("campaign", _CAMPAIGN_KEYS)
    name = head.values.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise head.error("name", f"expected a non-empty string, got {shown_value(name)}")
    seed = head.integer("seed", minimum=0)
    count = head.integer("count", minimum=1)
    combinations = _names(head, "combinations", COMBINATIONS, "combinations")
    trajectories = _names(head, "trajectories", tuple(scenarios.trajectories),
                          f"trajectories of {scenarios.path}")
    runs = count * len(combinations) * len(trajectories)
    if runs > MAX_RUNS:
        raise head.error("count", f"expected at most {count_text(MAX_RUNS)} runs in all (count x "
                                  f"{len(combinations)} combinations x {len(trajectories)} trajectories), got "
                                  f"{shown_value(count)} ({count_text(runs)} runs)")
    duration = head.within("duration", ranges.DURATION) if "duration" in head.values else None
    rate_from = f"controller.rate_hz = {control.rate_hz:g} of {control.path.name}"
    for trajectory in trajectories:
        run_duration = scenarios.trajectories[trajectory].duration if duration is None else duration
        check_run(head if duration is not None else SettingsTable(scenarios.path, {"duration": run_duration},
                                                                  f"trajectory.{trajectory}"),
                  "duration", run_duration, control.rate_hz, scenarios.substeps, scenarios.log_period, rate_from)
    model = head.choice("model", ("derived", "paper")) if "model" in head.values else "derived"
    chunk = head.integer("chunk", minimum=1) if "chunk" in head.values else None

    parameters = {}
    if "parameters" in top.values:
        table = top.table("parameters").only(("all", *PARAMETER_NAMES))
        every = _spread(table, "all", "every parameter", None, ANY) if "all" in table.values else None
        for parameter in PARAMETER_NAMES:
            nominal = params.values[parameter]
            if parameter in table.values:
                parameters[parameter] = _spread(table, parameter, parameter, nominal, POSITIVE)
            elif every is not None:
                parameters[parameter] = _spread(table, "all", parameter, nominal, POSITIVE)
    initial = {}
    if "initial" in top.values:
        table = top.table("initial").only(STATE_NAMES)
        for slot in STATE_NAMES:
            if slot in table.values:
                nominal = None if slot in _POSE else (scenarios.initial_theta if slot == "theta" else 0.0)
                initial[slot] = _spread(table, slot, f"{slot}(0)", nominal, ANY)
    gains = {}
    if "gains" in top.values:
        table = top.table("gains").only(GAIN_KEYS, unknown="unknown gain section")
        for section, keys in GAIN_KEYS.items():
            if section in table.values:
                entries = table.table(section).only(keys)
                for key in keys:
                    if key in entries.values:
                        gains[(section, key)] = _spread(entries, key, f"{section}.{key}",
                                                        _nominal_gain(control, section, key),
                                                        _gain_domain(section, key))
    mass_step = None
    if "mass_step" in top.values:
        table = top.table("mass_step", _MASS_STEP_KEYS)
        for key in _MASS_STEP_KEYS:
            table.get(key, "a number or a table of a distribution")
        mass_step = {"time": _spread(table, "time", "the step time", scenarios.mass_step_time, NON_NEGATIVE),
                     "mass": _spread(table, "mass", "the mass after the step", None, POSITIVE)}
    return Campaign(path=path, name=name, seed=seed, count=count, combinations=combinations,
                    trajectories=trajectories, duration=duration, model=model, chunk=chunk, params=params,
                    control=control, scenarios=scenarios, parameters=parameters, initial=initial, gains=gains,
                    mass_step=mass_step)


__all__ = ["COMBINATIONS", "DISTRIBUTIONS", "GAIN_KEYS", "NOMINAL", "UNITS", "Campaign", "Domain", "ParamsError",
           "Spread", "load_campaign"]
