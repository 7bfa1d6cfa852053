"""Runs beyond the paper's own, each probing one of its statements (derived model).

- `pid_runs`: the PID of Table 6 in every form of ``controller.pid_form`` and at other derivative
  filters N, on the three trajectories with both outer loops, and without its two velocity
  derivative terms (kd_omega = kd_v = 0: the derivative on theta only); `tuned_pid` picks the PID
  baseline among them by a stated procedure (`PID_PROCEDURE`) and `pid_baseline_rule` judges 2S-B
  against it;
- `sample_rate_runs`: the printed 2-RASMC (its v loop alone, both loops) and the sign-fixed printed
  form at two control rates, with the torque limit and without;
- `robustness_runs`: model error the controllers do not know of: the body mass stepping while the
  vehicle accelerates and turns, the mass wrong from t = 0, l and J_theta wrong, and the paper's
  printed model as the controllers' model on the derived plant; for the inner loops of Figs. 6-8
  (2-SMC, 2-RASMC = Table 3 = case 2, case 1) and the LQR inner loop at the inner study's v_d,
  omega_d, and for S-B, 2S-B, L-B (and S-D, 2S-D) on the circle. Every robustness run has its
  twin (`paper_runs.twin`);
- `former_pid_runs`: the PID runs again as the previous session measured them (no torque limit,
  rates by difference, the raw hexagon, |theta| > 90 deg the only failure), to say what the new
  defaults changed.

Durations are this module's constants capped by the scenario file's, so a shortened scenario file
shortens these runs too.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..params.control import PID_FORMS
from ..params.names import PARAMETER_NAMES, Gain, Parameter, State, controller_function
from ..simulation.loop.failure import NO_LIMITS
from ..simulation.scenarios.scenario_runs import trajectory_run
from ..simulation.scenarios.trajectories import hexagon_lap_length
from .paper_runs import inner_run, study_run, twin, v_loop_only

#: Derivative filters N [1/s] of the filtered PID tried beside the configured one.
N_SWEEP = (0.1, 0.25, 1.0, 1.5, 2.0, 10.0, 100.0)
#: Control rates of the sample-rate study [Hz] (each run as long as the inner study's).
SAMPLE_RATES = (1000.0, 10000.0)
#: Robustness runs: inner-loop runs and circle runs last at most this long [s].
ROBUST_INNER_DURATION = 10.0
ROBUST_CIRCLE_DURATION = 15.0
#: The early mass step comes at this time [s] (at most a fifth into the run): the vehicle is still
#: accelerating from rest and turning onto its path.
EARLY_STEP = 2.0
#: l and J_theta of the plant are the nominal ones times 1 +- this.
GEOMETRY_ERROR = 0.3
#: The forms of the 2-RASMC printed law compared across rates: label -> (rasmc_form, v loop alone).
RATE_VARIANTS = {"printed v loop only": ("printed", True), "printed": ("printed", False),
                 "printed_signed": ("printed_signed", False)}
#: The inner loops of Figs. 6-8 in the robustness runs: label -> (generated function, Table 2 case or None for Table 3).
INNER_LOOPS = {"2-SMC": ("control_stw_direct", None), "2-RASMC": ("control_rasmc_direct", None),
               "case1": ("control_rasmc_direct", "case1"), "LQR": ("control_lqr_direct", None)}
#: The combinations compared on the circle: the SMC and the 2-RASMC inner loop with each outer loop, and L-B.
CIRCLE_COMBINATIONS = ("S-B", "2S-B", "S-D", "2S-D", "L-B")
#: How the PID baseline is chosen (`tuned_pid`), as the report states it.
PID_PROCEDURE = ("the candidates are the filtered derivative N s / (s + N) at every N of the sweep and the configured "
                 "one, and kd_omega = kd_v = 0 (the derivative on theta only: Table 6's kd_theta theta_dot kept); "
                 "the baseline is the candidate whose worst CFI over the three trajectories with both outer loops "
                 "is largest, among those that stay up on all six runs")
#: The label of the PID without its velocity derivatives.
NO_KD = "no kd"



def pid_key(form: str, trajectory: str, combination: str, control, n_filter: float | None = None) -> str:
    """The key of a PID run: the paper's own run when form (and N) are the configured ones."""
    n = control.gains["pid"]["n_filter"]
    if form == control.pid_form and (form != "filtered" or n_filter in (None, n)):
        return f"{trajectory}/{combination}"
    name = form if n_filter is None else f"filtered N={n_filter:g}"
    return f"pid/{name}/{trajectory}/{combination}"


def with_n_filter(control, n_filter: float):
    """A copy of `control` with the PID's derivative filter coefficient N = `n_filter`."""
    return dataclasses.replace(control, gains={**control.gains, "pid": {**control.gains["pid"], "n_filter": n_filter}})


def pid_variants(control) -> list[tuple[str, str, float | None]]:
    """(label, form, N or None) of every PID variant the study runs: each form (the filtered one at
    the configured N), then the filtered form at each N of `N_SWEEP`."""
    n = control.gains["pid"]["n_filter"]
    out = [(form if form != "filtered" else f"filtered, N = {n:g}", form, None) for form in PID_FORMS]
    return out + [(f"filtered, N = {value:g}", "filtered", value) for value in N_SWEEP if value != n]


def _pid_settings(control, form, n_filter):
    settings = control.with_pid_form(form)
    return settings if n_filter is None else with_n_filter(settings, n_filter)


def _no_kd(control):
    k = control.vector()
    k[[Gain.kd_omega, Gain.kd_v]] = 0.0
    return k


def pid_runs(model, params, control, scenarios):
    """Every PID form (and N) not configured, on every trajectory with P-D and P-B, and P-D without
    its two derivative terms (kd_omega = kd_v = 0) on every trajectory."""
    out = []
    for _, form, n_filter in pid_variants(control):
        settings = _pid_settings(control, form, n_filter)
        for name, trajectory in scenarios.trajectories.items():
            for combination in ("P-D", "P-B"):
                key = pid_key(form, name, combination, control, n_filter)
                if key.startswith("pid/"):
                    out.append(study_run(model, key, trajectory_run(
                        trajectory, controller_function(combination), settings.vector(), params, scenarios)))
    for name, trajectory in scenarios.trajectories.items():
        for combination in ("P-D", "P-B"):
            out.append(study_run(model, f"pid/{NO_KD}/{name}/{combination}", trajectory_run(
                trajectory, controller_function(combination), _no_kd(control), params, scenarios),
                label=f"{combination}, kd_omega = kd_v = 0"))
    return out


def pid_candidates(control) -> dict[str, object]:
    """label -> key_of(trajectory, combination) of every candidate of `PID_PROCEDURE`."""
    out = {}
    for label, form, n_filter in pid_variants(control):
        if form == "filtered":
            out[label] = lambda t, c, form=form, n_filter=n_filter: pid_key(form, t, c, control, n_filter)
    out[NO_KD] = lambda t, c: f"pid/{NO_KD}/{t}/{c}"
    return out


def tuned_pid(view, control) -> tuple[str | None, object, list[tuple[str, bool, float]]]:
    """(label, key_of, table) of the PID baseline by `PID_PROCEDURE`; table rows (label, stays up on
    all six runs, worst CFI); (None, None, table) when no candidate stays up."""
    table = []
    for label, key_of in pid_candidates(control).items():
        results = [view(key_of(t, c)) for t in ("circle", "trifolium", "hexagon") for c in ("P-D", "P-B")]
        up = not any(r.outcome.failed for r in results)
        worst = min(float(r.outcome.kpi("position", "cfi_pct")) if not r.outcome.failed else -np.inf for r in results)
        table.append((label, up, worst))
    standing = [row for row in table if row[1]]
    if not standing:
        return None, None, table
    best = max(standing, key=lambda row: row[2])[0]
    return best, pid_candidates(control)[best], table


def pid_baseline_rule(control):
    """"2S-B has a better CFI than the PID baseline tuned by `PID_PROCEDURE`" (beyond the paper)."""
    from .verdicts import NOT_SUPPORTED, Rule, _best_cfi, _status_all

    keys = tuple(dict.fromkeys([key_of(t, c) for key_of in pid_candidates(control).values()
                                for t in ("circle", "trifolium", "hexagon") for c in ("P-D", "P-B")]
                               + [f"{t}/2S-B" for t in ("circle", "trifolium", "hexagon")]))

    def judge(view, options):
        label, key_of, table = tuned_pid(view, control)
        shown = "; ".join(f"{name}: {'worst CFI ' + format(worst, '.3g') if up else 'falls'}"
                          for name, up, worst in table)
        if label is None:
            return NOT_SUPPORTED, f"no PID candidate stays up ({shown})", ()
        sides, whys, details = _best_cfi(view, ("P-D", "P-B"), key_of=key_of)
        return (_status_all(sides, whys), f"the PID baseline is '{label}' ({PID_PROCEDURE}; candidates: {shown}). "
                + "; ".join(details), ())

    return Rule("pid-baseline", "2S-B has a better CFI than a PID baseline tuned for performance on all three "
                "trajectories (beyond the paper: Table 6's PID with its derivative handicapped is no fair rival)",
                keys, judge)


def former_pid_key(label: str, trajectory: str, combination: str) -> str:
    """The key of a PID run as the previous session measured it."""
    return f"pid-former/{label}/{trajectory}/{combination}"


def raw_hexagon(scenarios):
    """The scenario file's hexagon with its corners not rounded (corner_radius 0, heading jumps of
    pi/3), for one lap at the same speed; None when the file has no rounded hexagon."""
    hexagon = scenarios.trajectories.get("hexagon")
    if hexagon is None or hexagon.shape.get("corner_radius", 0) <= 0:
        return None
    circumradius, corner = hexagon.shape["circumradius"], hexagon.shape["corner_radius"]
    return dataclasses.replace(hexagon, shape=dict(hexagon.shape, corner_radius=0.0),
                               duration=hexagon.duration * hexagon_lap_length(circumradius)
                               / hexagon_lap_length(circumradius, corner))


def former_pid_runs(model, params, control, scenarios):
    """The runs of `pid_runs` (and the configured form's) as the previous session measured them: no
    torque limit, v_d_dot and omega_d_dot by difference, the raw hexagon, and |theta| > 90 deg as the
    only failure (`NO_LIMITS`)."""

    before = control.with_actuator(torque_limit=0.0).with_reference_rates("difference")
    trajectories = dict(scenarios.trajectories)
    if raw_hexagon(scenarios) is not None:
        trajectories["hexagon"] = raw_hexagon(scenarios)
    out = []

    def add(key, function, gains, trajectory):
        run = trajectory_run(trajectory, function, gains, params, scenarios)
        out.append(study_run(model, key, dataclasses.replace(run, failure=NO_LIMITS)))

    for label, form, n_filter in pid_variants(control):
        gains = _pid_settings(before, form, n_filter).vector()
        for name, trajectory in trajectories.items():
            for combination in ("P-D", "P-B"):
                add(former_pid_key(label, name, combination), controller_function(combination), gains, trajectory)
    for name, trajectory in trajectories.items():
        add(former_pid_key("no kd", name, "P-D"), "control_p_d", _no_kd(before), trajectory)
    return out


def rate_key(variant: str, rate_hz: float, torque_limit: float) -> str:
    """The key of a sample-rate probe run."""
    limit = "no limit" if torque_limit == 0 else f"limit {torque_limit:g} N m"
    return f"rate/{variant}/{rate_hz:g} Hz/{limit}"


def sample_rate_runs(model, params, control, scenarios):
    """`RATE_VARIANTS` at each of `SAMPLE_RATES`, with the configured torque limit and without."""
    duration = scenarios.inner_duration
    out = []
    for variant, (form, alone) in RATE_VARIANTS.items():
        for rate in SAMPLE_RATES:
            for limit in dict.fromkeys((control.torque_limit, 0.0)):
                settings = dataclasses.replace(control.with_form(form).with_actuator(torque_limit=limit), rate_hz=rate)
                gains = settings.vector(sliding=v_loop_only(control) if alone else None)
                out.append(study_run(model, rate_key(variant, rate, limit),
                                     inner_run("control_rasmc_direct", gains, params, scenarios, duration)))
    return out


def _scaled(params, **factors) -> np.ndarray:
    p = np.array(params.vector(), dtype=float)
    for name, factor in factors.items():
        p[PARAMETER_NAMES.index(name)] *= factor
    return p


def _with_mass(params, mass: float) -> np.ndarray:
    p = np.array(params.vector(), dtype=float)
    p[Parameter.m] = mass
    return p


def robustness_scenarios(params, scenarios, duration: float, late_step: bool) -> dict[str, dict]:
    """Scenario label -> changes of the `Run` (and ``backend`` for the paper model's controllers).

    The early step takes Fig. 8's mass on the inner loops and Fig. 7's on the circle (where Fig. 8's
    makes every inner loop fall); the late step (circle only) Fig. 8's at the inner study's step time.
    """
    masses = scenarios.masses_after_step
    early = min(EARLY_STEP, duration / 5)
    out = {}
    if late_step:
        out[f"{masses['fig7']:g} kg from {early:g} s"] = dict(mass_step=(early, masses["fig7"]))
        late = min(scenarios.mass_step_time, 0.7 * duration)
        out[f"{masses['fig8']:g} kg from {late:g} s"] = dict(mass_step=(late, masses["fig8"]))
    else:
        out[f"{masses['fig8']:g} kg from {early:g} s"] = dict(mass_step=(early, masses["fig8"]))
    for mass in dict.fromkeys((masses["fig7"], masses["fig8"])):
        out[f"{mass:g} kg from 0 s"] = dict(plant_parameters=_with_mass(params, mass))
    for sign, word in ((1, "+"), (-1, "-")):
        factor = 1 + sign * GEOMETRY_ERROR
        out[f"l, J_theta {word}{GEOMETRY_ERROR * 100:g} %"] = dict(
            plant_parameters=_scaled(params, l=factor, J_theta=factor))
    out["paper model in the controller"] = dict(backend="paper-on-derived")
    return out


#: The robustness runs without model error, which every comparison measures against.
NOMINAL = "nominal"


def robustness_runs(model, params, control, scenarios):
    """The inner loops and the circle without model error (`NOMINAL`) and under every scenario of
    `robustness_scenarios`, with twins of the latter."""
    out = []
    duration = min(ROBUST_INNER_DURATION, scenarios.inner_duration)
    inner = {NOMINAL: {}} | robustness_scenarios(params, scenarios, duration, late_step=False)
    for label, changes in inner.items():
        changes = dict(changes)
        backend = changes.pop("backend", None)
        for loop, (function, case) in INNER_LOOPS.items():
            gains = control.vector(sliding=scenarios.cases[case] if case else None)
            run = dataclasses.replace(inner_run(function, gains, params, scenarios, duration), **changes)
            out.append(study_run(model, f"robust/inner/{label}/{loop}", run, backend))
    circle = scenarios.trajectories["circle"]
    duration = min(ROBUST_CIRCLE_DURATION, circle.duration)
    for label, changes in ({NOMINAL: {}} | robustness_scenarios(params, scenarios, duration, late_step=True)).items():
        changes = dict(changes)
        backend = changes.pop("backend", None)
        for combination in CIRCLE_COMBINATIONS:
            run = dataclasses.replace(trajectory_run(circle, controller_function(combination), control.vector(),
                                                     params, scenarios, duration), **changes)
            out.append(study_run(model, f"robust/circle/{label}/{combination}", run, backend))
    return out + [twin(study) for study in out if f"/{NOMINAL}/" not in study.key]


def robustness_rules(params, scenarios) -> list:
    """The claims of Figs. 6-8 judged on the robustness runs: 2-RASMC against 2-SMC, case 2 against
    case 1 (inner loops), and 2S-B against S-B (2S-D against S-D) on the circle (the claim carried to
    a trajectory). The measured window starts at the mass step (at 0 for a plant wrong from the
    start); what each scenario adds to it over the same controller's nominal run is compared."""
    from .verdicts import robustness_rule

    def pairs(group, scenarios_, claimed, other):
        return {label: (f"robust/{group}/{label}/{claimed}", f"robust/{group}/{label}/{other}",
                        changes["mass_step"][0] if "mass_step" in changes else 0.0,
                        f"robust/{group}/{NOMINAL}/{claimed}", f"robust/{group}/{NOMINAL}/{other}")
                for label, changes in scenarios_.items()}

    inner = robustness_scenarios(params, scenarios, min(ROBUST_INNER_DURATION, scenarios.inner_duration), False)
    circle = robustness_scenarios(params, scenarios, min(ROBUST_CIRCLE_DURATION,
                                                         scenarios.trajectories["circle"].duration), True)
    return [
        robustness_rule("robust-2rasmc", "2-RASMC is more robust than 2-SMC to model error (Figs. 7, 8; "
                        "inner loops at v_d, omega_d of 4.1.4)", pairs("inner", inner, "2-RASMC", "2-SMC")),
        robustness_rule("robust-2rasmc-lqr", "2-RASMC is more robust than the LQR inner loop to model error (beyond "
                        "the paper: the claim against a fair baseline)", pairs("inner", inner, "2-RASMC", "LQR")),
        robustness_rule("robust-circle-lqr", "2S-B keeps the circle better than L-B under model error (beyond the "
                        "paper)", pairs("circle", circle, "2S-B", "L-B"), position=True),
        robustness_rule("robust-case2", "Case 2 is more robust than case 1 to model error (Fig. 6)",
                        pairs("inner", inner, "2-RASMC", "case1")),
        robustness_rule("robust-circle", "2S-B keeps the circle better than S-B under model error (Figs. 6-8's "
                        "claim carried to a trajectory)", pairs("circle", circle, "2S-B", "S-B"), position=True),
        robustness_rule("robust-circle-dmlf", "2S-D keeps the circle better than S-D under model error (the same "
                        "with the DMLF outer loop)", pairs("circle", circle, "2S-D", "S-D"), position=True),
    ]


def steady_step_note(params, step_time: float):
    """A function of a view: why Figs. 6-8's mass step is untestable as specified. It reads the state
    of Fig. 7's 2-RASMC run just before the step and gives the model's f and g there for the nominal
    body mass and each mass after a step (`twip.simulation.loop.backends.generated_module`)."""
    from ..simulation.loop.backends import generated_module

    def note(view):
        try:
            result = view("fig7/2-RASMC")
        except KeyError:
            return ""
        log = result.log
        if result.outcome.failed or not len(log.time) or log.time[-1] < step_time:
            return ""
        row = max(0, int(np.searchsorted(log.time, step_time)) - 1)
        x = log.state[row]
        code = generated_module("derived")
        parts = []
        for mass in dict.fromkeys((float(params.values["m"]), 3.0, 5.0)):
            f, g = code.fg(x, _with_mass(params, mass))
            parts.append(f"m = {mass:g} kg: |f| = {float(np.abs(f).max()):.2g}, g = "
                         + ", ".join(f"{v:.4g}" for v in g))
        return (f"Figs. 6-8 step the mass at {step_time:g} s, on a steady state (|theta| {abs(x[State.theta]):.1g} "
                f"rad, e_v {log.column('e_v')[row]:.1g} m/s): there " + "; ".join(parts)
                + ". f stays near zero and g changes by a few %, so the RMS values compared after the step are "
                "the laws' chattering: "
                "untestable as specified; robustness is judged on steps during manoeuvres and a wrong mass from "
                "t = 0 (section 'Robustness to model error')")
    return note
