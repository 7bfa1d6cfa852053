"""Which of the paper's conclusions the runs support: each claim with the rule that judges it.

A `Rule` names the runs it reads and judges them through a *view*, a function from a run's key
(within its model: ``circle/2S-B``) to its `RunResult`, so that the same rule can be judged on the
default runs or on the reruns under another setting (`study.alternatives`). Nothing here is tuned:
each verdict is computed by the rule stated beside it.

Every comparison between two runs states three numbers: its *effect* (the difference), the *noise
floor* (the spread of the same measure between each run and its twin, the same run with a change
that should not matter, `paper_runs.twin`, and at least the measure's resolution: one logged sample,
one control period) and a *practical margin* stated in physical units (`MARGINS`: 0.1 s of a
settling time, 0.1 deg of a tilt, 1 mm of a position, 1 mm/s of a speed, 1 percentage point of the
CFI, or 5 % of the larger value compared, whichever is larger). The floor says how reproducible the
runs are (a CFI floor of 1e-9 is numerics, not a tolerance); the margin says what difference a user
of the vehicle would notice. A difference within the floor is *no measurable difference*; above the
floor but within the margin, *no practical difference*; only beyond both does it count.

Statuses: `SUPPORTED`, `NOT_SUPPORTED`, `NO_DIFFERENCE` (within the floor), `NO_PRACTICAL` (within
the margin), `BOTH_FAIL` (both runs compared fell: not comparable, not a ranking), `UNTESTABLE`
(the scenario as specified does not excite what the claim is about: the model error adds less than
the margin to either run), `UNDETERMINED` (the verdict flips under an unstated gain or a model
option, `undetermined`), `NOT_COMPUTED` (a setting under which some run the rule needs was not
rerun).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .paper_runs import PAPER_COMBINATIONS, TRAJECTORIES

SUPPORTED = "supported"
NOT_SUPPORTED = "not supported"
NO_DIFFERENCE = "no measurable difference"
NO_PRACTICAL = "no practical difference"
BOTH_FAIL = "both fail"
UNTESTABLE = "untestable as specified"
UNDETERMINED = "undetermined"
NOT_COMPUTED = "not computed"
STATUSES = (SUPPORTED, NOT_SUPPORTED, NO_DIFFERENCE, NO_PRACTICAL, BOTH_FAIL, UNTESTABLE, UNDETERMINED)
#: What a failed run shows in every comparison and table.
FELL = "fell: not comparable"

#: An equality claim (Fig. 5) also holds for a measurable gap below this share of the signal's peak.
SAME_TOLERANCE = 0.05
#: A claim over several comparisons (backstepping settles faster) holds when it wins at least this
#: share of the comparisons that differ by more than floor and margin.
MAJORITY = 0.75
#: Relative part of every practical margin: 5 % of the larger of the two values compared.
RELATIVE_MARGIN = 0.05


@dataclass(frozen=True)
class Margin:
    """A practical margin: the larger of `absolute` (in the measure's unit) and `relative` of the
    larger |value| compared."""

    absolute: float
    unit: str
    relative: float = RELATIVE_MARGIN

    def of(self, a: float, b: float) -> float:
        """The margin for comparing a with b."""
        scale = max((abs(v) for v in (a, b) if math.isfinite(v)), default=0.0)
        return max(self.absolute, self.relative * scale)

    def text(self) -> str:
        """The margin as the report states it."""
        relative = f" or {self.relative:.0%} of the larger value" if self.relative else ""
        return f"{self.absolute:g} {self.unit}{relative}"


#: The practical margins of the measures the rules compare (module docstring).
MARGINS = {
    "settling": Margin(0.1, "s"),
    "tilt": Margin(math.radians(0.1), "rad (0.1 deg)"),
    "cfi": Margin(1.0, "percentage point", 0.0),
    "rms e_v": Margin(1e-3, "m/s"),
    "rms theta": Margin(math.radians(0.1), "rad (0.1 deg)"),
    "rms position error": Margin(1e-3, "m"),
}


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
    """A claim, its status and the numbers behind it (effect sizes, noise floors, margins)."""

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


def undetermined(verdict: Verdict, flips: list[tuple[str, str]]) -> Verdict:
    """`verdict` as UNDETERMINED when `flips` ((setting, status under it), the unstated gains and
    model options it flips under) is not empty; else `verdict` itself."""
    if not flips:
        return verdict
    shown = "; ".join(f"{setting}: {status}" for setting, status in flips)
    return Verdict(verdict.claim, UNDETERMINED,
                   f"{verdict.status} with the shipped settings ({verdict.evidence}); but it flips under {shown} "
                   "(choices the paper does not state: see 'What the paper's conclusions depend on')",
                   verdict.details)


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


def difference(a: float, b: float, floor: float, margin: float = 0.0) -> tuple[int, str]:
    """(side, why): side +1 when a is smaller than b beyond both `floor` and `margin`, -1 when larger,
    0 otherwise; why is "" for a decided side, NO_DIFFERENCE (within the floor) or NO_PRACTICAL
    (within the margin). Two infinities are the same; one infinity loses. A difference equal to the
    floor (two failures one control period apart) is within it, whatever its rounding (`ROUNDING`)."""
    if math.isinf(a) and math.isinf(b):
        return 0, NO_DIFFERENCE
    if math.isinf(a) or math.isinf(b):
        return (1 if math.isinf(b) else -1), ""
    floor = floor + ROUNDING * max(abs(a), abs(b), floor)
    gap = b - a
    if abs(gap) <= floor:
        return 0, NO_DIFFERENCE
    if abs(gap) <= margin:
        return 0, NO_PRACTICAL
    return (1 if gap > 0 else -1), ""


def compare(a: float, b: float, floor: float, margin: float = 0.0) -> int:
    """The side of `difference`."""
    return difference(a, b, floor, margin)[0]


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


def _undecided(counts: dict) -> str:
    """The status of a set of comparisons none of which decided: a practical tie over a numerical one,
    then untestable, then both fell."""
    for status in (NO_PRACTICAL, NO_DIFFERENCE, UNTESTABLE, BOTH_FAIL):
        if counts.get(status):
            return status
    return NO_DIFFERENCE


# --- PID on the trajectories (section 5, Appendix A) ---------------------------------------------

def _judge_pid(view, options):
    runs = {(t, c): view(f"{t}/{c}").outcome for t in TRAJECTORIES for c in ("P-D", "P-B")}
    fails = all(runs[(t, c)].failed for t in ("trifolium", "hexagon") for c in ("P-D", "P-B"))
    tracks = not any(runs[("circle", c)].failed for c in ("P-D", "P-B"))
    evidence = "; ".join(f"{t}: " + ", ".join(f"{c} {runs[(t, c)].status}" for c in ("P-D", "P-B"))
                         for t in TRAJECTORIES)
    return (SUPPORTED if fails and tracks else NOT_SUPPORTED,
            evidence + " (effect: a failure criterion met or not; no noise floor or margin applies)", ())


PID_RULE = Rule("pid", "P-D and P-B diverge on the trifolium and the hexagon but track the circle (5, Appendix A)",
                tuple(f"{t}/{c}" for t in TRAJECTORIES for c in ("P-D", "P-B")), _judge_pid)


# --- Backstepping against DMLF (5, Table 7) ------------------------------------------------------

def _settling(result, signal, options) -> float:
    return _number(result.outcome.kpi(options.signal(signal), options.settling))


#: Outcome signal -> the log's column (body frame) for the persistent-error test.
_COLUMNS = {"e_x": "x_e", "e_y": "y_e", "e_delta": "delta_e", "theta": "theta"}


def _signal(result, signal, options):
    log = result.log
    if options.frame == "world" and signal in ("e_x", "e_y"):
        e_x, e_y = log.column("x_r") - log.column("x"), log.column("y_r") - log.column("y")
        return e_x if signal == "e_x" else e_y
    return log.column(_COLUMNS[signal])


def persistent_error(result, signal: str, options: KpiOptions = DEFAULT_KPIS) -> tuple[float, float]:
    """(band, swing): the settling band (2 % of |e(0) - e_f|) and the largest |e - e_f| over the run's
    second half. A swing above the band says the "settling time" is when a persistent tracking error
    last exceeded a band narrower than it, not the end of a transient."""
    e = np.asarray(_signal(result, signal, options), dtype=float)
    if e.size < 4:
        return math.nan, math.nan
    final = float(np.median(e[-max(1, int(round(0.05 * len(e)))):]))
    return 0.02 * abs(e[0] - final), float(np.abs(e[len(e) // 2:] - final).max())


def _what_settling_measures(result, signal, options) -> str:
    band, swing = persistent_error(result, signal, options)
    if not (math.isfinite(band) and math.isfinite(swing)):
        return ""
    if swing > band:
        return f"persistent error: the second half swings {swing:.2g} against a band of {band:.2g}"
    return "transient"


def _judge_backstepping(view, options):
    counts = {"faster": 0, "slower": 0, NO_DIFFERENCE: 0, NO_PRACTICAL: 0, BOTH_FAIL: 0}
    details = []
    margin = MARGINS["settling"]
    for t in TRAJECTORIES:
        for inner in ("S", "2S"):
            b_key, d_key = f"{t}/{inner}-B", f"{t}/{inner}-D"
            b, d = view(b_key), view(d_key)
            for signal in ("e_x", "e_y", "e_delta"):
                if b.outcome.failed and d.outcome.failed:
                    counts[BOTH_FAIL] += 1
                    details.append(f"{t} {signal}: {inner}-B {b.outcome.status}, {inner}-D {d.outcome.status}: "
                                   f"both {FELL}")
                    continue
                tb, td = (math.inf if r.outcome.failed else _settling(r, signal, options) for r in (b, d))
                if math.isinf(tb) and math.isinf(td):
                    counts[NO_DIFFERENCE] += 1
                    details.append(f"{t} {signal}: neither settles")
                    continue

                def settling(r, signal=signal):
                    return _settling(r, signal, options)
                floor = max(spread(settling, b, _twin(view, b_key)), spread(settling, d, _twin(view, d_key)),
                            _log_period(b))
                room = margin.of(tb, td)
                side, why = difference(tb, td, floor, room)
                counts["faster" if side > 0 else "slower" if side < 0 else why] += 1
                shown = ["fell" if r.outcome.failed else _fmt(v, " s") for r, v in ((b, tb), (d, td))]
                kinds = [_what_settling_measures(r, signal, options) for r in (b, d) if not r.outcome.failed]
                measure = "; ".join(dict.fromkeys(k for k in kinds if k))
                details.append(f"{t} {signal}: {inner}-B {shown[0]} vs {inner}-D {shown[1]} (effect "
                               f"{_fmt(abs(td - tb)) if math.isfinite(td - tb) else 'one fell'}, floor "
                               f"{_fmt(floor, ' s')}, margin {_fmt(room, ' s')}): "
                               + {1: "backstepping faster", -1: "DMLF faster", 0: why}[side]
                               + (f" [{measure}]" if measure else ""))
    decided = counts["faster"] + counts["slower"]
    if decided == 0:
        status = _undecided(counts)
    else:
        status = SUPPORTED if counts["faster"] >= MAJORITY * decided else NOT_SUPPORTED
    total = sum(counts.values())
    evidence = (f"backstepping faster in {counts['faster']}, slower in {counts['slower']}, no practical difference in "
                f"{counts[NO_PRACTICAL]}, no measurable difference in {counts[NO_DIFFERENCE]}, both fell in "
                f"{counts[BOTH_FAIL]} of {total} settling-time comparisons ({options.settling}, {options.frame} "
                f"frame; S and 2S inner loops, three trajectories; floor: the twins' spread or one logged sample; "
                f"margin: {margin.text()}; rule: faster in at least {MAJORITY:.0%} of those beyond both). "
                "A settling time marked 'persistent error' is the last exit from a 2 % band narrower than the "
                "tracking error the run keeps (the trifolium's 63 s): it measures that error, not the transient")
    return status, evidence, details


BACKSTEPPING_RULE = Rule(
    "backstepping", "Backstepping settles e_x, e_y, e_delta faster than DMLF (5, Table 7)",
    tuple(f"{t}/{i}-{o}" for t in TRAJECTORIES for i in ("S", "2S") for o in ("B", "D")), _judge_backstepping)


# --- 2S-B the best (Table 7), and against the baselines ------------------------------------------

def _cfi(result) -> float:
    return _number(result.outcome.kpi("position", "cfi_pct"))


def _standing_rivals(view, t, rivals):
    return [c for c in rivals if not view(f"{t}/{c}").outcome.failed]


def _best_cfi(view, rivals, ours="2S-B", key_of=lambda t, c: f"{t}/{c}"):
    """Per trajectory: +1 ours best beyond floor and margin, -1 beaten, 0 neither (why: within the
    floor or the margin); with details. `key_of(trajectory, combination)` names a rival's run."""
    sides, whys, details = {}, [], []
    margin = MARGINS["cfi"]
    for t in TRAJECTORIES:
        mine = view(f"{t}/{ours}")
        if mine.outcome.failed:
            sides[t] = -1
            details.append(f"{t}: {ours} {mine.outcome.status}")
            continue
        standing = [c for c in rivals if not view(key_of(t, c)).outcome.failed]
        fallen = [c for c in rivals if c not in standing]
        if not standing:
            sides[t] = 1
            details.append(f"{t}: {ours} {_fmt(_cfi(mine))}; every rival fell ({', '.join(fallen)}: {FELL})")
            continue
        rival = max(standing, key=lambda c: _cfi(view(key_of(t, c))))
        theirs = view(key_of(t, rival))
        floor = max(spread(_cfi, mine, _twin(view, f"{t}/{ours}")), spread(_cfi, theirs, _twin(view, key_of(t, rival))))
        room = margin.of(_cfi(mine), _cfi(theirs))
        side, why = difference(-_cfi(mine), -_cfi(theirs), floor, room)
        sides[t] = side
        whys += [why] if why else []
        details.append(f"{t}: {ours} {_fmt(_cfi(mine))} against the best other, {rival} {_fmt(_cfi(theirs))} "
                       f"(effect {abs(_cfi(mine) - _cfi(theirs)):.3g}, floor {floor:.2g}, margin {room:g}): "
                       + {1: f"{ours} best", -1: f"{rival} better", 0: why}[side]
                       + (f"; {', '.join(fallen)}: {FELL}" if fallen else ""))
    return sides, whys, details


def _status_all(sides: dict, whys=()) -> str:
    if any(side < 0 for side in sides.values()):
        return NOT_SUPPORTED
    if all(side > 0 for side in sides.values()):
        return SUPPORTED
    return _undecided({why: 1 for why in whys}) if whys else NO_PRACTICAL


def _cfi_judge(rivals, ours="2S-B", key_of=lambda t, c: f"{t}/{c}"):
    def judge(view, options):
        sides, whys, details = _best_cfi(view, rivals, ours, key_of)
        return (_status_all(sides, whys), "; ".join(details) + f" (CFI (41) in %, the same in either frame; margin "
                f"{MARGINS['cfi'].text()})", ())
    return judge


def _tilt_pair(result, options) -> tuple[float, float]:
    """(settling time, peak |theta|) of a run; inf for a failed run."""
    if result.outcome.failed:
        return math.inf, math.inf
    return _number(result.outcome.kpi("theta", options.settling)), _number(result.outcome.kpi("theta", "peak_abs"))


def _tilt_against(view, t, ours, rival, options) -> tuple[int, str, str]:
    """+1 ours better (in one of settling and peak beyond floor and margin, worse in neither), -1 the
    rival better, 0 a trade-off or no practical difference; with the comparison's text and its word."""
    a, b = view(f"{t}/{ours}"), view(f"{t}/{rival}")
    (sa, pa), (sb, pb) = _tilt_pair(a, options), _tilt_pair(b, options)

    def floor_of(index):
        return max(spread(lambda r: _tilt_pair(r, options)[index], a, _twin(view, f"{t}/{ours}")),
                   spread(lambda r: _tilt_pair(r, options)[index], b, _twin(view, f"{t}/{rival}")),
                   _log_period(a) if index == 0 else 0.0)

    s_side, s_why = difference(sa, sb, floor_of(0), MARGINS["settling"].of(sa, sb))
    p_side, p_why = difference(pa, pb, floor_of(1), MARGINS["tilt"].of(pa, pb))
    sides = (s_side, p_side)
    if max(sides) > 0 and min(sides) >= 0:
        side, word = 1, f"{ours} better"
    elif min(sides) < 0 and max(sides) <= 0:
        side, word = -1, f"{rival} better"
    elif max(sides) > 0 and min(sides) < 0:
        side, word = 0, TRADE_OFF
    else:
        side, word = 0, s_why if s_why == p_why else NO_PRACTICAL
    text = (f"{rival}: settling {_fmt(sb, ' s')} vs {_fmt(sa, ' s')}, peak {math.degrees(pb):.3g} vs "
            f"{math.degrees(pa):.3g} deg: {word}")
    return side, text, word


#: Two runs of which one settles sooner and the other peaks lower.
TRADE_OFF = "a trade-off (one settles sooner, the other peaks lower): not a ranking"


def _tilt_judge(rivals, ours="2S-B"):
    """The tilt claim: per trajectory ours against every standing rival (`_tilt_against`). Supported
    when ours is better than each on every trajectory; not supported when a rival is better, or when
    it is only a trade-off (then ours is not shown the best either); else no practical (measurable)
    difference."""
    def judge(view, options):
        sides, whys, details = {}, [], []
        for t in TRAJECTORIES:
            mine = view(f"{t}/{ours}")
            if mine.outcome.failed:
                sides[t] = -1
                details.append(f"{t}: {ours} {mine.outcome.status}")
                continue
            standing = _standing_rivals(view, t, rivals)
            found = [_tilt_against(view, t, ours, rival, options) for rival in standing]
            side = -1 if any(s < 0 for s, _, _ in found) else 1 if all(s > 0 for s, _, _ in found) else 0
            sides[t] = side
            whys += [word for s, _, word in found if s == 0]
            fallen = [c for c in rivals if c not in standing]
            details.append(f"{t}: {ours} settles in {_fmt(_tilt_pair(mine, options)[0], ' s')} with a peak of "
                           f"{math.degrees(_tilt_pair(mine, options)[1]):.3g} deg; against "
                           + "; ".join(text for _, text, _ in found)
                           + (f"; {', '.join(fallen)}: {FELL}" if fallen else ""))
        if any(s < 0 for s in sides.values()) or TRADE_OFF in whys:
            status = NOT_SUPPORTED
        elif all(s > 0 for s in sides.values()):
            status = SUPPORTED
        else:
            status = _undecided({why: 1 for why in whys})
        return (status, " | ".join(details) + f" (theta {options.settling}, not settled = inf, paired "
                f"with the peak |theta|: a faster settling with a higher peak is a trade-off, not a win; margins "
                f"{MARGINS['settling'].text()}, {MARGINS['tilt'].text()})", ())
    return judge


_PAPER_RUNS = tuple(f"{t}/{c}" for t in TRAJECTORIES for c in PAPER_COMBINATIONS)
_OTHERS = tuple(c for c in PAPER_COMBINATIONS if c != "2S-B")
CFI_RULE = Rule("cfi", "2S-B has the best CFI on all three trajectories (Table 7)", _PAPER_RUNS, _cfi_judge(_OTHERS))
TILT_RULE = Rule("tilt", "2S-B has the shortest tilt settling time on all three trajectories (Table 7)",
                 _PAPER_RUNS, _tilt_judge(_OTHERS))
#: The fair baselines beside the paper's combinations: the LQR inner loop with each outer loop.
LQR_BASELINES = ("L-B", "L-D")
_LQR_RUNS = tuple(f"{t}/{c}" for t in TRAJECTORIES for c in ("2S-B",) + LQR_BASELINES)
LQR_CFI_RULE = Rule("lqr-cfi", "2S-B has a better CFI than the LQR baseline (L-B, L-D) on all three trajectories "
                    "(beyond the paper: its 'most effective' claim against a fair baseline)", _LQR_RUNS,
                    _cfi_judge(LQR_BASELINES))
LQR_TILT_RULE = Rule("lqr-tilt", "2S-B settles the tilt better than the LQR baseline (L-B, L-D), settling time "
                     "paired with the peak (beyond the paper)", _LQR_RUNS, _tilt_judge(LQR_BASELINES))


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

    A run that holds beats one that fails. When both fail it is `BOTH_FAIL`: not comparable, not a
    ranking by failure time (the times are given). When neither fails, each RMS measure from `start`
    is compared: with `nominal` (the two controllers' runs without the model error, key of `claimed`'s
    then `other`'s), what the error adds to it (the run's measure less the nominal run's, so that a
    controller that merely chatters less everywhere does not count as more robust), else the measure
    itself. Each floor is the twins' spread of the measure (of either run's twin that exists); each
    margin is `MARGINS`' of the measure, taken on the larger of the two runs' measures. When the error
    adds less than the margin to both runs in every measure the scenario is `UNTESTABLE` (it does not
    excite what the claim is about). Otherwise the claim holds when `claimed` is better beyond floor
    and margin in at least one measure and worse beyond them in none, fails when it is worse in any,
    and is no practical (or no measurable) difference when every measure is within them.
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
        return BOTH_FAIL, (f"both fail: {names[0]} {a.outcome.status}, {names[1]} {b.outcome.status} ({FELL}; the "
                           "failure times are not a ranking)")
    ma, mb = robustness_measures(a, start, position), robustness_measures(b, start, position)
    ta = robustness_measures(a_twin, start, position) if a_twin is not None and not a_twin.outcome.failed else ma
    tb = robustness_measures(b_twin, start, position) if b_twin is not None and not b_twin.outcome.failed else mb
    base = None
    if nominal is not None:
        na, nb = view(nominal[0]), view(nominal[1])
        if not (na.outcome.failed or nb.outcome.failed):
            base = robustness_measures(na, start, position), robustness_measures(nb, start, position)
    sides, whys, parts, quiet = [], [], [], []
    for name in ma:
        floor = max(abs(ma[name] - ta[name]), abs(mb[name] - tb[name]))
        room = MARGINS[name].of(ma[name], mb[name])
        if base is None:
            da, db, scale = ma[name], mb[name], mb[name]
            shown = f"{names[0]} {ma[name]:.3g} vs {names[1]} {mb[name]:.3g}"
        else:
            da, db, scale = ma[name] - base[0][name], mb[name] - base[1][name], base[1][name]
            shown = (f"{names[0]} {ma[name]:.3g} (nominal {base[0][name]:.3g}, {da:+.2g}) vs {names[1]} "
                     f"{mb[name]:.3g} (nominal {base[1][name]:.3g}, {db:+.2g})")
            quiet.append(abs(da) <= room and abs(db) <= room)
        side, why = difference(da, db, floor, room)
        sides.append(side)
        whys.append(why)
        scale = scale if scale > 0 else 1.0
        parts.append(f"{name} {shown}: effect {db - da:+.2g} ({_percent((db - da) / scale)}), floor {floor:.2g}, "
                     f"margin {room:.2g}")
    what = "what the error adds to the RMS" if base is not None else "RMS"
    evidence = f"{what} from {start:g} s: " + "; ".join(parts)
    if quiet and all(quiet):
        return UNTESTABLE, (evidence + ". The model error adds less than the practical margin to either run in every "
                            "measure: the scenario does not excite what the claim is about")
    if any(side < 0 for side in sides):
        status = NOT_SUPPORTED
    elif any(side > 0 for side in sides):
        status = SUPPORTED
    else:
        status = NO_PRACTICAL if NO_PRACTICAL in whys else NO_DIFFERENCE
    return status, evidence


def robustness_rule(name: str, claim: str, pairs: dict[str, tuple], position: bool = False,
                    note: Callable | None = None) -> Rule:
    """A claim "X is more robust than Y" over several scenarios: `pairs` maps a scenario to (X's key,
    Y's key, start of the measured window [s]), and optionally the keys of X's and Y's runs without
    the error (`compare_robustness`). Supported when it holds in at least one scenario and fails in
    none; not supported when it fails in any; otherwise the scenarios' common status (no practical
    difference before untestable before both fail). `note(view)`, if given, adds a sentence to the
    evidence (why a scenario is untestable)."""

    def judge(view, options):
        statuses, details = [], []
        for scenario, (claimed, other, start, *nominal) in pairs.items():
            status, evidence = compare_robustness(view, claimed, other, start, position,
                                                  tuple(nominal) if nominal else None)
            statuses.append(status)
            details.append(f"{scenario}: **{status}**: {evidence}")
        counts = {s: statuses.count(s) for s in (SUPPORTED, NOT_SUPPORTED, NO_DIFFERENCE, NO_PRACTICAL, BOTH_FAIL,
                                                 UNTESTABLE)}
        if counts[NOT_SUPPORTED]:
            status = NOT_SUPPORTED
        elif counts[SUPPORTED]:
            status = SUPPORTED
        else:
            status = _undecided(counts)
        evidence = (f"holds in {counts[SUPPORTED]}, fails in {counts[NOT_SUPPORTED]}, no practical difference in "
                    f"{counts[NO_PRACTICAL]}, no measurable difference in {counts[NO_DIFFERENCE]}, untestable in "
                    f"{counts[UNTESTABLE]}, both fail in {counts[BOTH_FAIL]} of {len(statuses)} scenario(s); margins "
                    + ", ".join(f"{k} {m.text()}" for k, m in MARGINS.items() if k.startswith("rms")))
        if note is not None:
            evidence += ". " + note(view)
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
            parts.append(f"{first} {a.outcome.status}, {second} {b.outcome.status} ({FELL})")
            continue
        gap = _gap(a, b)
        twin = _twin(view, f"fig5/{first}")
        floor = _gap(a, twin) if twin is not None and not twin.outcome.failed else 0.0
        ok = ok and gap <= max(floor, SAME_TOLERANCE)
        word = NO_DIFFERENCE if gap <= floor else f"within {SAME_TOLERANCE:.0%}" if gap <= SAME_TOLERANCE else "differ"
        parts.append(f"{first}-{second} {gap:.3g} (floor {floor:.2g}: {word})")
    evidence = ("effect: max |e_v difference| / max |e_v|: " + "; ".join(parts)
                + f" (rule: the same when below the floor or the practical margin, {SAME_TOLERANCE:.0%} of the peak)")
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
            f"{evidence}; peak wheel torque {torque:.3g} N m (a failure criterion met or not: no noise floor or "
            "margin applies)", ())


PRINTED_RULE = Rule("printed", "2-RASMC as printed (tau = tau_nom + tau_com, no division by g) balances the "
                    "vehicle (4.1.3)", ("printed/2-RASMC",), _judge_printed)


def paper_rules(step_time: float, steady_note: Callable | None = None) -> list[Rule]:
    """The paper's claims judged on its own runs (for each model variant), then the LQR baseline's
    rules (beyond the paper). `steady_note(view)` explains why Figs. 6-8's step is untestable."""
    rules = [PID_RULE, BACKSTEPPING_RULE, CFI_RULE, TILT_RULE]
    for fig in ("fig7", "fig8"):
        rules.append(robustness_rule(
            fig, f"2-RASMC is more robust than 2-SMC to the body-mass step of Fig. {fig[3:]}",
            {f"step at {step_time:g} s": (f"{fig}/2-RASMC", f"{fig}/2-SMC", step_time, "nominal/2-RASMC",
                                          "nominal/2-SMC")}, note=steady_note))
    rules.append(robustness_rule("fig6", "Case 2 (gamma = 1/8, 1/3) is more robust than case 1 (gamma = 3) (Fig. 6)",
                                 {f"step at {step_time:g} s": ("fig6/case2", "fig6/case1", step_time, "nominal/case2",
                                                               "nominal/case1")}, note=steady_note))
    return rules + [SAME_RULE, PRINTED_RULE, LQR_CFI_RULE, LQR_TILT_RULE]
