"""A campaign's runs: deterministic draws, and each run keyed by a hash of its inputs.

Sample i draws from ``numpy.random.SeedSequence(seed).spawn(count)[i]``; within it, each input
(``p.m``, ``x0.theta``, ``k.sliding.k_1``, ``mass_step.mass``) has a stream of its own, the child's
seed extended by a CRC-32 of the input's name. So a draw depends on the seed, the sample's index
and the input's name only: not on the number of workers or the chunking, not on which other inputs
are spread, and not on the count (a campaign of more samples keeps the first ones; a grid draw,
which spaces its points over the count, is the exception). Every combination and trajectory of a
sample gets the same draws (common random numbers: the combinations are compared on the same
vehicles).

A normal draw whose value falls outside its input's domain (a parameter <= 0, a gain < 0) is drawn
again from the same stream.

`RunSpec.key` hashes everything a run's result depends on: the plant's and the controller's
parameters, the gains, the initial state, the trajectory, the controller, the duration, the
simulation and failure settings, the flags' limits, and the code version (`code_version`: the
bytes of the generated code and of the simulation and summary sources, and the engine's name).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import sys
import zlib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..params import ParamsError
from ..params.names import GAIN_NAMES, PARAMETER_NAMES, STATE_NAMES, Parameter, controller_function
from ..params.scenarios import Trajectory
from ..simulation.evaluation import kpi, outcome, traction
from ..simulation.evaluation.outcome import Limits
from ..simulation.loop.closed_loop import Run
from ..simulation.scenarios import scenario_runs, trajectories
from ..simulation.scenarios.scenario_runs import simulation_settings
from ..simulation.scenarios.trajectories import reference
from .spec import POSITIVE, Campaign, Domain, Spread, _gain_domain

#: Redraws of a normal draw outside its domain before giving up (the file's check that the mean
#: lies inside makes each draw land inside with probability >= 1/2).
MAX_REDRAWS = 200
#: Hex digits of a run's key (80 bits).
KEY_DIGITS = 20
#: Modules besides the engine's (`Engine.sources`) whose code a result depends on: the references,
#: the run's summary and this sampling.
_MODULES = (outcome, kpi, traction, trajectories, scenario_runs, sys.modules[__name__])


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign, as plain data (picklable; the worker builds its `Run`).

    Attributes
    ----------
    key : str
        Hash of every input (see the module docstring).
    sample : int
        Index of the sample.
    combination, trajectory : str
        Table 5 combination (or baseline) and trajectory name.
    inputs : dict of str to float
        The row's input columns: ``p.<name>``, ``x0.<slot>``, ``k.<section>.<key>``,
        ``mass_step.time``, ``mass_step.mass``, ``run_duration``.
    path : Trajectory
        The trajectory itself.
    controller : str
        Generated function name.
    duration : float
    gains, nominal_parameters, plant_parameters, initial_state : tuple of float
    mass_step : (time, mass) or None
    settings : dict
        `twip.simulation.scenarios.scenario_runs.simulation_settings` (substeps, log period, failure, motor).
    limits : Limits
        The outcome's flags.
    model : str
        Whose generated code runs.
    """

    key: str
    sample: int
    combination: str
    trajectory: str
    inputs: dict
    path: Trajectory
    controller: str
    duration: float
    gains: tuple[float, ...]
    nominal_parameters: tuple[float, ...]
    plant_parameters: tuple[float, ...]
    initial_state: tuple[float, ...]
    mass_step: tuple[float, float] | None
    settings: dict
    limits: Limits
    model: str

    def run(self) -> Run:
        """The `Run` to simulate."""
        return Run(self.controller, reference(self.path), np.array(self.initial_state), self.duration,
                   np.array(self.gains), np.array(self.nominal_parameters), mass_step=self.mass_step,
                   plant_parameters=np.array(self.plant_parameters), **self.settings)


def code_version(sources: Iterable[Path]) -> str:
    """sha256 of the named files' bytes and of the modules of `_MODULES`, each with its name (hex)."""
    digest = hashlib.sha256()
    extra = [Path(module.__file__) for module in _MODULES]
    for path in sorted({Path(p).resolve() for p in (*sources, *extra)}):
        digest.update(f"{path.parent.name}/{path.name}\0".encode())
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def _stream(sample: np.random.SeedSequence, name: str) -> np.random.Generator:
    """The generator of input `name` in a sample: the sample's seed extended by CRC-32(name)."""
    child = np.random.SeedSequence(sample.entropy, spawn_key=(*sample.spawn_key, zlib.crc32(name.encode())))
    return np.random.default_rng(child)


def _value(campaign: Campaign, name: str, spread: Spread, sample: np.random.SeedSequence, index: int,
           nominal: float, domain: Domain) -> float:
    rng = _stream(sample, name)
    for _ in range(MAX_REDRAWS):
        value = spread.value(nominal, spread.draw(rng, index, campaign.count))
        if domain.holds(value):
            return value
        if spread.distribution != "normal":
            break
    raise ParamsError(f"{campaign.path}: key '{_file_key(name)}': expected values {domain.text()}, got {value:g} "
                      f"in sample {index} (nominal {nominal:g})")


def _file_key(column: str) -> str:
    """The campaign file's key of a row column: p.m -> parameters.m, k.pid.kp_v -> gains.pid.kp_v."""
    prefix, _, rest = column.partition(".")
    return {"p": "parameters.", "k": "gains.", "x0": "initial."}.get(prefix, f"{prefix}.") + rest


def _canonical(value):
    """JSON-ready, floats as their repr (exact), for hashing."""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (int, str, bool)) or value is None:
        return value
    if isinstance(value, np.ndarray):
        return [_canonical(v) for v in value.tolist()]
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if dataclasses.is_dataclass(value):
        return {"type": type(value).__name__, **_canonical(dataclasses.asdict(value))}
    if isinstance(value, (np.floating, np.integer)):
        return _canonical(value.item())
    raise TypeError(f"cannot hash a {type(value).__name__}")


def run_key(fields: dict) -> str:
    """The first `KEY_DIGITS` hex digits of sha256 of the canonical JSON of `fields`."""
    text = json.dumps(_canonical(fields), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_DIGITS]


def sample_runs(campaign: Campaign, engine_name: str, version: str) -> list[RunSpec]:
    """Every run of `campaign`: for each trajectory, each combination, each sample (in that order).

    Parameters
    ----------
    campaign : Campaign
    engine_name : str
        Part of each key (`twip.campaigns.engines.Engine.name`).
    version : str
        `code_version` of the engine's sources: part of each key.

    Returns
    -------
    list of RunSpec

    Raises
    ------
    ParamsError
        When a drawn value falls outside its domain (a uniform range that the file's check could not
        see: an offset from a value that differs between samples).
    """
    gain_names = GAIN_NAMES
    nominal = np.array(campaign.params.vector(), dtype=float)
    mass_index = Parameter.m
    base_settings = simulation_settings(campaign.scenarios, campaign.params)
    limits = Limits.from_scenarios(campaign.scenarios)
    samples = []
    for index, seed in enumerate(np.random.SeedSequence(campaign.seed).spawn(campaign.count)):
        plant = nominal.copy()
        inputs = {}
        for name, spread in campaign.parameters.items():
            i = PARAMETER_NAMES.index(name)
            plant[i] = _value(campaign, f"p.{name}", spread, seed, index, nominal[i], POSITIVE)
        gains = {section: dict(values) for section, values in campaign.control.gains.items()}
        torque_limit = campaign.control.torque_limit
        for (section, key), spread in campaign.gains.items():
            old = torque_limit if section == "actuator" else gains[section][key]
            new = _value(campaign, f"k.{section}.{key}", spread, seed, index, old, _gain_domain(section, key))
            if section == "actuator":
                torque_limit = new
            else:
                gains[section][key] = new
            inputs[f"k.{section}.{key}"] = new
        control = dataclasses.replace(campaign.control, gains=gains).with_actuator(torque_limit=torque_limit)
        step = None
        if campaign.mass_step is not None:
            spreads = campaign.mass_step
            step = (_value(campaign, "mass_step.time", spreads["time"], seed, index,
                           campaign.scenarios.mass_step_time, Domain(0.0)),
                    _value(campaign, "mass_step.mass", spreads["mass"], seed, index, plant[mass_index], POSITIVE))
        draws = {slot: spread.draw(_stream(seed, f"x0.{slot}"), index, campaign.count)
                 for slot, spread in campaign.initial.items()}
        samples.append((index, plant, inputs, tuple(control.vector(gain_names).tolist()), step, draws))

    runs = []
    for trajectory in campaign.trajectories:
        path = campaign.scenarios.trajectories[trajectory]
        duration = path.duration if campaign.duration is None else campaign.duration
        for combination in campaign.combinations:
            controller = controller_function(combination)
            for index, plant, gain_inputs, gains, step, draws in samples:
                x0 = _initial_state(campaign, path, draws)
                inputs = {f"p.{name}": float(value) for name, value in zip(PARAMETER_NAMES, plant)}
                inputs |= {f"x0.{slot}": float(value) for slot, value in zip(STATE_NAMES, x0)}
                inputs |= gain_inputs
                if step is not None:
                    inputs |= {"mass_step.time": step[0], "mass_step.mass": step[1]}
                inputs["run_duration"] = float(duration)
                fields = dict(model=campaign.model, controller=controller, trajectory=path, duration=duration,
                              gains=gains, nominal=nominal.tolist(), plant=plant.tolist(), x0=x0, step=step,
                              settings=base_settings, limits=limits, engine=engine_name, version=version)
                runs.append(RunSpec(run_key(fields), index, combination, trajectory, inputs, path, controller,
                                    float(duration), gains, tuple(nominal.tolist()), tuple(plant.tolist()), x0,
                                    step, base_settings, limits, campaign.model))
    return runs


def _initial_state(campaign: Campaign, path: Trajectory, draws: dict[str, float]) -> tuple[float, ...]:
    """Rest at the start pose tilted by the scenario file's theta(0), with the drawn initial inputs."""
    x0 = dict.fromkeys(STATE_NAMES, 0.0)
    x0.update(zip(("x", "y", "delta"), path.start))
    x0["theta"] = campaign.scenarios.initial_theta
    for slot, draw in draws.items():
        x0[slot] = campaign.initial[slot].value(x0[slot], draw)
        if not math.isfinite(x0[slot]):
            raise ParamsError(f"{campaign.path}: key 'initial.{slot}': expected finite values, got {x0[slot]!r}")
    return tuple(float(x0[slot]) for slot in STATE_NAMES)
