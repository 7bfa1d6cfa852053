"""Which of the paper's conclusions the runs support: each claim with the rule that judges it.

A `Rule` names the runs it reads and judges them through a *view*, a function from a run's key
(within its model: ``circle/2S-B``) to its `RunResult`, so that the same rule can be judged on the
default runs or on the reruns under another setting (`study.alternatives`). Nothing here is tuned:
each verdict is computed by the rule stated beside it.

Every comparison between two runs states its effect size beside a noise floor measured in the same
study: the spread of the same measure between each run and its twin (the same run with a change that
should not matter, `paper_runs.twin`), and at least the measure's resolution (a settling time or a
failure time is known to one logged sample or one control period). A difference within the floor is
*no measurable difference*.

Statuses: `SUPPORTED`, `NOT_SUPPORTED`, `NO_DIFFERENCE` (a comparison the runs cannot decide), and
`NOT_COMPUTED` (a setting under which some run the rule needs was not rerun).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .paper_runs import COMBINATIONS, TRAJECTORIES

SUPPORTED = "supported"
NOT_SUPPORTED = "not supported"
NO_DIFFERENCE = "no measurable difference"
NOT_COMPUTED = "not computed"

#: An equality claim (Fig. 5) also holds for a measurable gap below this share of the signal's peak.
SAME_TOLERANCE = 0.05
#: A claim over several comparisons (backstepping settles faster) holds when it wins at least this
#: share of the comparisons that differ measurably.
MAJORITY = 0.75


@dataclass(frozen=True)
class KpiOptions:
    """How the KPIs that verdicts compare are taken.

    Attributes
    ----------
    frame : {"body", "world"}
        Position errors of (33) (the logged x_e, y_e) or x_r - x, y_r - y.
    settling : {"settling_s", "initial_settling_s"}
        The last exit from the band over the whole run, or the end of the initial transient.
    """

    frame: str = "body"
    settling: str = "settling_s"

    def signal(self, name: str) -> str:
        """The outcome's signal for a Table 7 signal name in this frame."""
        return f"{name}_world" if self.frame == "world" and name in ("e_x", "e_y") else name


DEFAULT_KPIS = KpiOptions()


@dataclass(frozen=True)
class Verdict:
    """A claim, its status and the numbers behind it (effect sizes and noise floors)."""

    claim: str
    status: str
    evidence: str
    details: tuple[str, ...] = ()


@dataclass(frozen=True)
class Rule:
    """One claim of the paper and how the runs judge it.

    Attributes
    ----------
    name : str
        Short identifier.
    claim : str
    keys : tuple of str
        The runs it needs (keys within the model); their twins are read when present.
    judge : callable
        ``judge(view, options) -> (status, evidence, details)``.
    pairs : tuple
        A robustness rule's comparisons: (claimed, other, claimed's nominal, other's nominal) keys.
    """

    name: str
    claim: str
    keys: tuple[str, ...]
    judge: Callable = field(repr=False)
    pairs: tuple = ()

    def verdict(self, view: Callable, options: KpiOptions = DEFAULT_KPIS) -> Verdict:
        """The rule judged on the runs `view` gives, as a `Verdict`."""
        status, evidence, details = self.judge(view, options)
        return Verdict(self.claim, status, evidence, tuple(details))


def twin_key(key: str) -> str:
    """The key of a run's twin."""
    return f"twin/{key}"


def _twin(view, key):
    try:
        return view(twin_key(key))
    except KeyError:
        return None


def _number(value) -> float:
    """A KPI for comparisons: None (not settled) and NaN count as +inf."""
    return math.inf if value is None or (isinstance(value, float) and math.isnan(value)) else float(value)


def _log_period(result) -> float:
    time = result.log.time
    return float(time[1] - time[0]) if len(time) > 1 else 0.0


#: Relative rounding of two quantised values one resolution apart (failure times n dt, settling
#: times on the log's samples): their difference may come out a few ulps above the resolution itself.
ROUNDING = 1e-9


def compare(a: float, b: float, floor: float) -> int:
    """+1 when a is smaller than b by more than `floor`, -1 when larger, 0 within it (or both infinite).

    A difference equal to the floor (two failures one control period apart, at one period's
    resolution) is within it, whatever its rounding (`ROUNDING`)."""
    if math.isinf(a) and math.isinf(b):
        return 0
    if math.isinf(a) or math.isinf(b):
        return 1 if math.isinf(b) else -1
    floor = floor + ROUNDING * max(abs(a), abs(b), floor)
    return 1 if b - a > floor else -1 if a - b > floor else 0


def spread(value: Callable, result, twin) -> float:
    """|value(result) - value(twin)|; 0 without a twin, inf when exactly one is infinite."""
    if twin is None:
        return 0.0
    a, b = value(result), value(twin)
    if math.isinf(a) and math.isinf(b):
        return 0.0
    return abs(a - b)


def _fmt(value: float, unit: str = "") -> str:
    if math.isinf(value):
        return "not settled" if unit == " s" else "inf"
    return f"{value:.3g}{unit}"


# --- PID on the trajectories (section 5, Appendix A) ---------------------------------------------

def _judge_pid(view, options):
    runs = {(t, c): view(f"{t}/{c}").outcome for t in TRAJECTORIES for c in ("P-D", "P-B")}
    fails = all(runs[(t, c)].failed for t in ("trifolium", "hexagon") for c in ("P-D", "P-B"))
    tracks = not any(runs[("circle", c)].failed for c in ("P-D", "P-B"))
    evidence = "; ".join(f"{t}: " + ", ".join(f"{c} {runs[(t, c)].status}" for c in ("P-D", "P-B"))
                         for t in TRAJECTORIES)
    return (SUPPORTED if fails and tracks else NOT_SUPPORTED,
            evidence + " (a failure is a criterion met, not a measurement: no noise floor)", ())


PID_RULE = Rule("pid", "P-D and P-B diverge on the trifolium and the hexagon but track the circle (5, Appendix A)",
                tuple(f"{t}/{c}" for t in TRAJECTORIES for c in ("P-D", "P-B")), _judge_pid)


# --- Backstepping against DMLF (5, Table 7) ------------------------------------------------------

def _settling(result, signal, options) -> float:
    return _number(result.outcome.kpi(options.signal(signal), options.settling))


def _judge_backstepping(view, options):
    faster = slower = same = 0
    details = []
    for t in TRAJECTORIES:
        for inner in ("S", "2S"):
            b_key, d_key = f"{t}/{inner}-B", f"{t}/{inner}-D"
            b, d = view(b_key), view(d_key)
            for signal in ("e_x", "e_y", "e_delta"):
                if b.outcome.failed and d.outcome.failed:
                    continue
                tb, td = (math.inf if r.outcome.failed else _settling(r, signal, options) for r in (b, d))
                if math.isinf(tb) and math.isinf(td):
                    continue
                def settling(r, signal=signal):
                    return _settling(r, signal, options)
                floor = max(spread(settling, b, _twin(view, b_key)), spread(settling, d, _twin(view, d_key)),
                            _log_period(b))
                side = compare(tb, td, floor)
                faster, slower, same = faster + (side > 0), slower + (side < 0), same + (side == 0)
                details.append(f"{t} {signal}: {inner}-B {_fmt(tb, ' s')} vs {inner}-D {_fmt(td, ' s')} "
                               f"(floor {_fmt(floor, ' s')})")
    decided = faster + slower
    if decided == 0:
        status = NO_DIFFERENCE
    else:
        status = SUPPORTED if faster >= MAJORITY * decided else NOT_SUPPORTED
    evidence = (f"backstepping faster in {faster}, slower in {slower}, no measurable difference in {same} of "
                f"{faster + slower + same} settling-time comparisons ({options.settling}, {options.frame} frame; "
                f"S and 2S inner loops, three trajectories; rule: faster in at least {MAJORITY:.0%} of those "
                "that differ by more than the floor, the twins' spread or one logged sample)")
    return status, evidence, details


BACKSTEPPING_RULE = Rule(
    "backstepping", "Backstepping settles e_x, e_y, e_delta faster than DMLF (5, Table 7)",
    tuple(f"{t}/{i}-{o}" for t in TRAJECTORIES for i in ("S", "2S") for o in ("B", "D")), _judge_backstepping)


# --- 2S-B the best (Table 7) ---------------------------------------------------------------------

def _best_of(view, value: Callable, larger_is_better: bool, resolution: Callable):
    """Per trajectory: +1 2S-B measurably best, -1 measurably beaten, 0 tied at the top; with details."""
    sides, details = {}, []
    sign = -1.0 if larger_is_better else 1.0   # compare() wants smaller-is-better
    for t in TRAJECTORIES:
        scores = {}
        for c in COMBINATIONS:
            result = view(f"{t}/{c}")
            scores[c] = math.inf if result.outcome.failed else sign * value(result)
        others = {c: v for c, v in scores.items() if c != "2S-B"}
        standing = [c for c in others if not view(f"{t}/{c}").outcome.failed] or list(others)
        rival = min(standing, key=others.get)   # the best other; among equals the first that did not fail
        ours, theirs = view(f"{t}/2S-B"), view(f"{t}/{rival}")
        floor = max(spread(lambda r: sign * value(r), ours, _twin(view, f"{t}/2S-B")),
                    spread(lambda r: sign * value(r), theirs, _twin(view, f"{t}/{rival}")), resolution(ours))
        if math.isinf(scores["2S-B"]) and math.isinf(scores[rival]):
            side = 0
        else:
            side = compare(scores["2S-B"], scores[rival], floor)
        sides[t] = side
        shown = {c: ("failed" if view(f"{t}/{c}").outcome.failed else _fmt(sign * v)) for c, v in scores.items()}
        details.append(f"{t}: 2S-B {shown['2S-B']} against the best other, {rival} {shown[rival]} "
                       f"(floor {_fmt(floor)}): " + {1: "2S-B best", -1: f"{rival} better", 0: NO_DIFFERENCE}[side])
    return sides, details


def _status_all(sides: dict) -> str:
    if any(side < 0 for side in sides.values()):
        return NOT_SUPPORTED
    if all(side > 0 for side in sides.values()):
        return SUPPORTED
    return NO_DIFFERENCE


def _judge_cfi(view, options):
    sides, details = _best_of(view, lambda r: _number(r.outcome.kpi("position", "cfi_pct")), True, lambda r: 0.0)
    return _status_all(sides), "; ".join(details) + " (CFI in %, the same in either frame)", ()


def _judge_tilt(view, options):
    sides, details = _best_of(view, lambda r: _number(r.outcome.kpi("theta", options.settling)), False,
                              _log_period)
    return _status_all(sides), "; ".join(details) + f" (theta {options.settling} in s; not settled = inf)", ()


_ALL_TRAJECTORY_RUNS = tuple(f"{t}/{c}" for t in TRAJECTORIES for c in COMBINATIONS)
CFI_RULE = Rule("cfi", "2S-B has the best CFI on all three trajectories (Table 7)", _ALL_TRAJECTORY_RUNS, _judge_cfi)
TILT_RULE = Rule("tilt", "2S-B has the shortest tilt settling time on all three trajectories (Table 7)",
                 _ALL_TRAJECTORY_RUNS, _judge_tilt)


# --- Robustness: one run more robust than another ------------------------------------------------

def robustness_measures(result, start: float, position: bool = False) -> dict[str, float]:
    """RMS of e_v and theta (and of the world-frame position error) from `start` to the end; or, for a
    failed run, its failure time alone."""
    if result.outcome.failed:
        return {"failed_at": float(result.outcome.failed_at)}
    log = result.log
    after = log.time >= start
    out = {"rms e_v": float(np.sqrt(np.mean(log.column("e_v")[after] ** 2))),
           "rms theta": float(np.sqrt(np.mean(log.column("theta")[after] ** 2)))}
    if position:
        d = np.hypot(log.column("x_r") - log.column("x"), log.column("y_r") - log.column("y"))[after]
        out["rms position error"] = float(np.sqrt(np.mean(d ** 2)))
    return out


def _percent(value: float) -> str:
    """A relative size in %, to two significant digits (0.0031 %, 12 %)."""
    return f"{value * 100:+.2g}%"


def compare_robustness(view, claimed: str, other: str, start: float, position: bool = False,
                       nominal: tuple[str, str] | None = None) -> tuple[str, str]:
    """(status, evidence) of "run `claimed` is more robust than run `other`".

    A run that holds beats one that fails. When both fail, the later failure wins by more than the
    floor (the twins' spread of the failure time, at least one control period). When neither fails,
    each RMS measure from `start` is compared: with `nominal` (the two controllers' runs without the
    model error, key of `claimed`'s then `other`'s), what the error adds to it (the run's measure less
    the nominal run's, so that a controller that merely chatters less everywhere does not count as
    more robust), else the measure itself. Each floor is the twins' spread of the measure (of either
    run's twin that exists). The claim holds when `claimed` is measurably better in at least one
    measure and measurably worse in none, fails when it is measurably worse in any, and is no
    measurable difference when every measure is within its floor.
    """
    a, b = view(claimed), view(other)
    a_twin, b_twin = _twin(view, claimed), _twin(view, other)
    names = (claimed.rsplit("/", 1)[-1], other.rsplit("/", 1)[-1])
    if a.outcome.failed != b.outcome.failed:
        held = names[1] if a.outcome.failed else names[0]
        fell = names[0] if a.outcome.failed else names[1]
        status = NOT_SUPPORTED if a.outcome.failed else SUPPORTED
        lost = a if a.outcome.failed else b
        return status, f"{fell} {lost.outcome.status}, {held} holds"
    if a.outcome.failed:
        period = a.outcome.control_period if math.isfinite(a.outcome.control_period) else 0.0
        floor = max(spread(lambda r: float(r.outcome.failed_at), a, a_twin),
                    spread(lambda r: float(r.outcome.failed_at), b, b_twin), period)
        side = -compare(a.outcome.failed_at, b.outcome.failed_at, floor)   # later is better
        status = {1: SUPPORTED, -1: NOT_SUPPORTED, 0: NO_DIFFERENCE}[side]
        return status, (f"both fail: {names[0]} {a.outcome.status}, {names[1]} {b.outcome.status} "
                        f"(effect {a.outcome.failed_at - b.outcome.failed_at:+.3g} s, floor {floor:.2g} s)")
    ma, mb = robustness_measures(a, start, position), robustness_measures(b, start, position)
    ta = robustness_measures(a_twin, start, position) if a_twin is not None and not a_twin.outcome.failed else ma
    tb = robustness_measures(b_twin, start, position) if b_twin is not None and not b_twin.outcome.failed else mb
    base = None
    if nominal is not None:
        na, nb = view(nominal[0]), view(nominal[1])
        if not (na.outcome.failed or nb.outcome.failed):
            base = robustness_measures(na, start, position), robustness_measures(nb, start, position)
    sides, parts = [], []
    for name in ma:
        floor = max(abs(ma[name] - ta[name]), abs(mb[name] - tb[name]))
        if base is None:
            da, db, scale = ma[name], mb[name], mb[name]
            shown = f"{names[0]} {ma[name]:.3g} vs {names[1]} {mb[name]:.3g}"
        else:
            da, db, scale = ma[name] - base[0][name], mb[name] - base[1][name], base[1][name]
            shown = (f"{names[0]} {ma[name]:.3g} (nominal {base[0][name]:.3g}, {da:+.2g}) vs {names[1]} "
                     f"{mb[name]:.3g} (nominal {base[1][name]:.3g}, {db:+.2g})")
        side = compare(da, db, floor)
        sides.append(side)
        scale = scale if scale > 0 else 1.0
        parts.append(f"{name} {shown}: effect {_percent((db - da) / scale)}, floor {_percent(floor / scale)[1:]}")
    if all(side == 0 for side in sides):
        status = NO_DIFFERENCE
    elif any(side < 0 for side in sides):
        status = NOT_SUPPORTED
    else:
        status = SUPPORTED
    what = "what the error adds to the RMS" if base is not None else "RMS"
    return status, f"{what} from {start:g} s: " + "; ".join(parts)


def robustness_rule(name: str, claim: str, pairs: dict[str, tuple], position: bool = False) -> Rule:
    """A claim "X is more robust than Y" over several scenarios: `pairs` maps a scenario to (X's key,
    Y's key, start of the measured window [s]), and optionally the keys of X's and Y's runs without
    the error (`compare_robustness`). Supported when it holds in at least one scenario and fails in
    none; not supported when it fails in any; no measurable difference when no scenario tells them
    apart."""

    def judge(view, options):
        statuses, details = [], []
        for scenario, (claimed, other, start, *nominal) in pairs.items():
            status, evidence = compare_robustness(view, claimed, other, start, position,
                                                  tuple(nominal) if nominal else None)
            statuses.append(status)
            details.append(f"{scenario}: **{status}**: {evidence}")
        counts = {s: statuses.count(s) for s in (SUPPORTED, NOT_SUPPORTED, NO_DIFFERENCE)}
        if counts[NOT_SUPPORTED]:
            status = NOT_SUPPORTED
        elif counts[SUPPORTED]:
            status = SUPPORTED
        else:
            status = NO_DIFFERENCE
        evidence = (f"holds in {counts[SUPPORTED]}, fails in {counts[NOT_SUPPORTED]}, no measurable difference in "
                    f"{counts[NO_DIFFERENCE]} of {len(statuses)} scenario(s)")
        return status, evidence, details

    keys = tuple(dict.fromkeys(key for claimed, other, _, *nominal in pairs.values()
                               for key in (claimed, other, *nominal)))
    return Rule(name, claim, keys, judge, tuple((c, o, *n) for c, o, _, *n in pairs.values()))


# --- Fig. 5: cases that differ only in gamma --------------------------------------------------

def _gap(a, b) -> float:
    ea, eb = a.log.column("e_v"), b.log.column("e_v")
    n = min(len(ea), len(eb))
    scale = max(float(np.abs(ea).max()), 1e-12)
    return float(np.abs(ea[:n] - eb[:n]).max() / scale)


def _judge_same(view, options):
    parts, ok = [], True
    for first, second in (("case1", "case2"), ("case3", "case4"), ("case5", "case6")):
        a, b = view(f"fig5/{first}"), view(f"fig5/{second}")
        if a.outcome.failed or b.outcome.failed:
            ok = False
            parts.append(f"{first} {a.outcome.status}, {second} {b.outcome.status}")
            continue
        gap = _gap(a, b)
        twin = _twin(view, f"fig5/{first}")
        floor = _gap(a, twin) if twin is not None and not twin.outcome.failed else 0.0
        ok = ok and gap <= max(floor, SAME_TOLERANCE)
        word = NO_DIFFERENCE if gap <= floor else f"within {SAME_TOLERANCE:.0%}" if gap <= SAME_TOLERANCE else "differ"
        parts.append(f"{first}-{second} {gap:.3g} (floor {floor:.2g}: {word})")
    evidence = ("max |e_v difference| / max |e_v|: " + "; ".join(parts)
                + f" (rule: below the floor, or below {SAME_TOLERANCE:g})")
    return SUPPORTED if ok else NOT_SUPPORTED, evidence, ()


SAME_RULE = Rule("fig5", "Without uncertainty, cases differing only in gamma perform the same (Fig. 5)",
                 tuple(f"fig5/case{i}" for i in range(1, 7)), _judge_same)


# --- the printed 2-RASMC ---------------------------------------------------------------------

def _judge_printed(view, options):
    result = view("printed/2-RASMC")
    if result.outcome.failed:
        evidence = f"{result.outcome.status} ({result.outcome.failure})"
    else:
        evidence = f"holds; final |theta| {abs(result.log.column('theta')[-1]):.3g} rad"
    torque = float(np.abs(result.log.torques).max())
    return (NOT_SUPPORTED if result.outcome.failed else SUPPORTED,
            f"{evidence}; peak wheel torque {torque:.3g} N m (a failure is a criterion met: no noise floor)", ())


PRINTED_RULE = Rule("printed", "2-RASMC as printed (tau = tau_nom + tau_com, no division by g) balances the "
                    "vehicle (4.1.3)", ("printed/2-RASMC",), _judge_printed)


def paper_rules(step_time: float) -> list[Rule]:
    """The paper's claims judged on its own runs (for each model variant)."""
    rules = [PID_RULE, BACKSTEPPING_RULE, CFI_RULE, TILT_RULE]
    for fig in ("fig7", "fig8"):
        rules.append(robustness_rule(
            fig, f"2-RASMC is more robust than 2-SMC to the body-mass step of Fig. {fig[3:]}",
            {f"step at {step_time:g} s": (f"{fig}/2-RASMC", f"{fig}/2-SMC", step_time, "nominal/2-RASMC",
                                          "nominal/2-SMC")}))
    rules.append(robustness_rule("fig6", "Case 2 (gamma = 1/8, 1/3) is more robust than case 1 (gamma = 3) (Fig. 6)",
                                 {f"step at {step_time:g} s": ("fig6/case2", "fig6/case1", step_time, "nominal/case2",
                                                               "nominal/case1")}))
    return rules + [SAME_RULE, PRINTED_RULE]
