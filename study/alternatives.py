"""The choices the paper leaves unstated, each with an alternative, and the reruns that judge it.

An `Alternative` says where the result of each run under it is: a rerun (``alt/<name>/<key>``, a
run of `probe_runs`, ...), the default run itself where the choice cannot change it (a run that
never reached the torque limit is the same without one; a run that did not fail is the same under a
laxer failure criterion; a constant reference has the same rates either way), or nowhere (the rule
that needs it is *not computed* under that alternative). Only the runs a verdict needs are rerun:

- an ideal actuator (the wheels get the law's torque: no motor line, no torque limit, in the law and
  in the plant), and the former failure criterion (|theta| > 90 deg only): follow-ups of the runs
  that reached a limit, or failed (`follow_ups`);
- the gains the paper does not print (`GAIN_ALTERNATIVES`: the DMLF law's k_x, k_y, k_delta, halved
  and doubled one at a time and the review's set; the SMC's eta and eps): the Table 5 runs (and their
  twins) of the combinations they enter (`gain_reruns`);
- reference rates by backward difference: every trajectory run of Table 5 and of the circle's
  robustness runs;
- the raw hexagon (corner_radius 0, heading jumps of pi/3): the hexagon's runs;
- the PID form: the PID runs of `probe_runs.pid_runs`;
- the control rate: the paper's runs and their twins at the other rate of `probe_runs.SAMPLE_RATES`
  (`rate_reruns`; not the robustness runs, some of which step from Python);
- the KPI frame and the settling definition: the same runs, other KPIs (`verdicts.KpiOptions`).

Rules judged under an alternative read the twins rerun under it (the follow-ups and the circle's
robustness runs), else the default runs' twins, for their noise floors. An alternative is
*determining* (`Alternative.determining`) when it is a choice the paper leaves open or a model
option: a verdict that flips under one is undetermined (`verdicts.undetermined`). The former failure
criterion is not (it is the previous session's, kept to say what the defaults changed).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..params.control import PID_FORMS
from ..params.names import Gain, controller_function
from ..simulation.loop.failure import NO_LIMITS
from ..simulation.scenarios.scenario_runs import trajectory_run
from .paper_runs import COMBINATIONS, TRAJECTORIES, model_key, study_run
from .probe_runs import SAMPLE_RATES, pid_key, raw_hexagon
from .verdicts import DEFAULT_KPIS, KpiOptions

#: The former failure criterion: |theta| beyond 90 degrees, nothing else (but a non-finite state).
FORMER_FAILURE = NO_LIMITS
NO_LIMIT, FORMER_FALL, RATES, RAW_HEXAGON = "ideal actuator", "fall at 90 deg", "rates by difference", "raw hexagon"
#: The gains the paper does not print, each set otherwise: name -> (combinations whose runs it
#: changes: a prefix of the combination's name or a suffix, {gain slot: value}). DMLF (shipped k_x 1,
#: k_y 4, k_delta 4, chosen for a critically damped lateral error at v_r = 0.5 m/s): each halved and
#: doubled, and the set the review found to flip the backstepping verdict (k_x 0.5, k_y 1, k_delta 2).
#: SMC (shipped eta = the super-twisting proportional gains, eps 0.5): eta halved and doubled in both
#: loops, eps 0.1 and 2.
GAIN_ALTERNATIVES = {
    "DMLF k_x 0.5": ("-D", {"k_x": 0.5}), "DMLF k_x 2": ("-D", {"k_x": 2.0}),
    "DMLF k_y 2": ("-D", {"k_y": 2.0}), "DMLF k_y 8": ("-D", {"k_y": 8.0}),
    "DMLF k_delta 2": ("-D", {"k_delta": 2.0}), "DMLF k_delta 8": ("-D", {"k_delta": 8.0}),
    "DMLF k_x 0.5, k_y 1, k_delta 2": ("-D", {"k_x": 0.5, "k_y": 1.0, "k_delta": 2.0}),
    "SMC eta x 0.5": ("S-", {"eta_1": 2.5, "eta_2": 5.0}), "SMC eta x 2": ("S-", {"eta_1": 10.0, "eta_2": 20.0}),
    "SMC eps 0.1": ("S-", {"eps_1": 0.1, "eps_2": 0.1}), "SMC eps 2": ("S-", {"eps_1": 2.0, "eps_2": 2.0}),
}
#: Probes that get no follow-ups (the alternatives judge the claims' runs: the paper's, the robustness
#: runs and their twins); but a failed sample-rate probe is rerun under the former criterion (the
#: review measured with it).
_PROBES = ("pid/", "pid-former/", "rate/")


@dataclass(frozen=True)
class Alternative:
    """One unstated choice set otherwise.

    Attributes
    ----------
    choice : str
        What is chosen (``"torque limit"``).
    default, value : str
        The default setting and this alternative.
    key_of : callable
        ``key_of(key, available) -> key or None``: where a run's result is under this alternative
        (`available` holds the keys of the model's results); None when it was not rerun.
    options : KpiOptions
        The KPIs verdicts read.
    determining : bool
        A choice the paper leaves open or a model option: a verdict that flips under it is
        undetermined.
    """

    choice: str
    default: str
    value: str
    key_of: Callable[[str, set], str | None]
    options: KpiOptions = DEFAULT_KPIS
    determining: bool = True


def _trajectory(key: str) -> str | None:
    head = key.split("/", 1)[0]
    return head if head in TRAJECTORIES else None


def _rerun_or_same(prefix: str):
    """The rerun if there is one, else the run itself (it cannot differ: see the module docstring)."""
    return lambda key, available: f"{prefix}/{key}" if f"{prefix}/{key}" in available else key


def _trajectory_reruns(prefix: str, trajectories: tuple[str, ...], circle_probes: bool = False):
    """Reruns of the Table 5 runs on `trajectories` (and, with `circle_probes`, of the circle's
    robustness runs and their twins); the other trajectories', the inner study's and the inner
    robustness runs are the same (and the circle's, when the circle is not among `trajectories`); the
    Table 5 runs' twins are the default ones; anything else (the PID and sample-rate probes) is not
    computed."""
    def key_of(key, available):
        if key.startswith(("robust/circle/", "twin/robust/circle/")):
            if circle_probes:
                return f"{prefix}/{key}"
            return None if "circle" in trajectories else key   # the circle's runs: unchanged by another shape
        trajectory = _trajectory(key)
        if trajectory in trajectories:
            return f"{prefix}/{key}"
        if trajectory is not None or key.startswith(("twin/", "fig", "printed/", "nominal/", "robust/inner/")):
            return key
        return None
    return key_of


def alternatives(control, scenarios) -> list[Alternative]:
    """Every alternative the study judges the rules under (the model variant is the other model)."""
    n = control.gains["pid"]["n_filter"]
    configured = control.pid_form + (f", N = {n:g}" if control.pid_form == "filtered" else "")
    out = []
    for form in PID_FORMS:
        if form == control.pid_form:
            continue

        def pid(key, available, form=form):
            trajectory, _, combination = key.partition("/")
            if trajectory in TRAJECTORIES and combination in ("P-D", "P-B"):
                return pid_key(form, trajectory, combination, control)
            return key
        out.append(Alternative("PID form", configured, form, pid))
    other_rate = other_control_rate(control)
    if other_rate is not None:
        prefix = f"alt/{other_rate:g} Hz"

        def rate(key, available):   # the paper's runs and their twins, rerun; not the probes
            return f"{prefix}/{key}" if f"{prefix}/{key}" in available else None
        out.append(Alternative("control rate", f"{control.rate_hz:g} Hz", f"{other_rate:g} Hz", rate))
    limit = f"{control.torque_limit:g} N m per wheel" if control.torque_limit else "no drive limit"
    motor = (f"the DC gearmotor's line ({scenarios.dc_motor.stall_torque:g} N m, {scenarios.dc_motor.no_load_speed:g} "
             f"rad/s) and {limit}" if scenarios.motor == "dc" else limit)
    out.append(Alternative("actuator", motor, "ideal torque sources, no limit (the paper's plant)",
                           _rerun_or_same(f"alt/{NO_LIMIT}")))
    out.append(Alternative("failure criterion", "the bumper's fall angle, speed runaway, held saturation",
                           "|theta| > 90 deg only (the former one)", _rerun_or_same(f"alt/{FORMER_FALL}"),
                           determining=False))
    for name, (combinations, changes) in GAIN_ALTERNATIVES.items():
        section = "dmlf" if name.startswith("DMLF") else "smc"
        shipped = ", ".join(f"{key} {control.gains[section][key]:g}" for key in changes)
        out.append(Alternative(f"{section.upper()} gains (not printed)", shipped, name.split(" ", 1)[1],
                               _gain_key_of(f"alt/{name}", combinations)))
    out.append(Alternative("reference rates", control.reference_rates, "difference",
                           _trajectory_reruns(f"alt/{RATES}", TRAJECTORIES, circle_probes=True)))
    hexagon = scenarios.trajectories.get("hexagon")
    if raw_hexagon(scenarios) is not None:
        out.append(Alternative("hexagon shape", f"corners rounded, radius {hexagon.shape['corner_radius']:g} m",
                               "raw (heading jumps of pi/3)", _trajectory_reruns(f"alt/{RAW_HEXAGON}", ("hexagon",))))
    same = lambda key, available: key   # noqa: E731
    out.append(Alternative("KPI frame", "body frame (33)", "world frame (x_r - x, y_r - y)", same,
                           KpiOptions(frame="world")))
    out.append(Alternative("settling time", "last exit from the 2 % band over the run",
                           "end of the initial transient (band held 1 s)", same,
                           KpiOptions(settling="initial_settling_s")))
    return out


def _changed_by(combinations: str, key: str) -> bool:
    """Whether the run `key` has a combination the gains of `combinations` enter (``"-D"``: a
    suffix; ``"S-"``: a prefix)."""
    combination = key.rsplit("/", 1)[-1]
    return combination.endswith(combinations) if combinations.startswith("-") else combination.startswith(combinations)


def _gain_key_of(prefix: str, combinations: str):
    """The rerun where there is one; a run the gains do not enter is the same; a run they enter that
    was not rerun (the PID and robustness probes) is not computed."""
    def key_of(key, available):
        if f"{prefix}/{key}" in available:
            return f"{prefix}/{key}"
        return None if _changed_by(combinations, key) else key
    return key_of


def gain_reruns(studies) -> list:
    """The Table 5 runs and their twins among `studies` under each of `GAIN_ALTERNATIVES`, those of
    the combinations the gains enter, keyed ``<model>/alt/<name>/<key>``."""
    out = []
    for name, (combinations, changes) in GAIN_ALTERNATIVES.items():
        for study in studies:
            model, key = model_key(study)
            bare = key.removeprefix("twin/")
            if _trajectory(bare) is None or not _changed_by(combinations, bare):
                continue
            gains = np.array(study.run.gains, dtype=float)
            for slot, value in changes.items():
                gains[Gain[slot]] = value
            out.append(study_run(model, f"alt/{name}/{key}", dataclasses.replace(study.run, gains=gains),
                                 study.model, study.label))
    return out


def other_control_rate(control) -> float | None:
    """The control rate of `probe_runs.SAMPLE_RATES` other than the configured one [Hz]."""
    return next((rate for rate in SAMPLE_RATES if rate != control.rate_hz), None)


def rate_reruns(studies, control) -> list:
    """`studies` (the paper's runs and their twins) at `other_control_rate`, keyed
    ``<model>/alt/<rate> Hz/<key>``: only the period changes (no other gain depends on the rate)."""
    rate = other_control_rate(control)
    if rate is None:
        return []
    out = []
    for study in studies:
        model, key = model_key(study)
        gains = np.array(study.run.gains, dtype=float)
        gains[Gain.dt] = 1.0 / rate
        out.append(study_run(model, f"alt/{rate:g} Hz/{key}", dataclasses.replace(study.run, gains=gains),
                             study.model, study.label))
    return out


def alternative_runs(model, params, control, scenarios):
    """The reruns that do not depend on a result: every Table 5 run (and the circle's robustness
    runs) with the reference rates by the other source, and the hexagon's runs on the raw hexagon."""
    from .probe_runs import robustness_runs

    out = []
    rates = control.with_reference_rates("difference" if control.reference_rates == "analytic" else "analytic")
    for name in TRAJECTORIES:
        trajectory = scenarios.trajectories[name]
        for combination in COMBINATIONS:
            out.append(study_run(model, f"alt/{RATES}/{name}/{combination}", trajectory_run(
                trajectory, controller_function(combination), rates.vector(), params, scenarios)))
    for study in robustness_runs(model, params, rates, scenarios):
        key = model_key(study)[1]
        if key.startswith(("robust/circle/", "twin/robust/circle/")):
            out.append(dataclasses.replace(study, key=f"{model}/alt/{RATES}/{key}"))
    raw = raw_hexagon(scenarios)
    if raw is not None:
        for combination in COMBINATIONS:
            out.append(study_run(model, f"alt/{RAW_HEXAGON}/hexagon/{combination}", trajectory_run(
                raw, controller_function(combination), control.vector(), params, scenarios)))
    return out


def ideal_actuator(run):
    """`run` with the wheels getting the law's torques: no torque limit and no motor line in the law,
    ideal torque sources in the plant."""
    gains = np.array(run.gains, dtype=float)
    gains[Gain.torque_limit] = gains[Gain.motor_stall_torque] = math.inf
    gains[Gain.motor_damping] = 0.0
    return dataclasses.replace(run, gains=gains, motor=None)


def follow_ups(study, result) -> list:
    """The reruns a run's result calls for (derived model: the claims' runs and their twins): with an
    ideal actuator (`ideal_actuator`) if it reached a limit, and under the former failure criterion
    if it failed (for the sample-rate probes too)."""
    model, key = model_key(study)
    probe = key.startswith(_PROBES)
    if model != "derived" or key.startswith("alt/") or (probe and not key.startswith("rate/")):
        return []
    out = []
    if result.outcome.saturation_episodes > 0 and not probe:
        out.append(study_run(model, f"alt/{NO_LIMIT}/{key}", ideal_actuator(study.run), study.model, study.label))
    if result.outcome.failed:
        out.append(study_run(model, f"alt/{FORMER_FALL}/{key}",
                             dataclasses.replace(study.run, failure=FORMER_FAILURE), study.model, study.label))
    return out
