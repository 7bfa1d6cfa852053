"""What a result row must be before it is written: each field's type and range, and its run one that was asked for.

A chunk's result comes back from a worker (through dask's pickling) and is written as a shard that
later campaigns resume from, so `check_result` checks it first: a `ChunkResult` with one row per run
of the chunk, in its order; each row's run key, sample, combination, trajectory and inputs those of
the `RunSpec` that was sent; and every outcome field of its kind (`check_row`):

- booleans: ``failed``, ``lift_off``, ``friction_exceeded``, ``wheel_speed_exceeded``;
- ``failure`` one of the reasons of `twip.simulation.loop.failure` ("" when the run did not fail),
  ``failed_at`` None exactly when it did not, ``status`` the one `Outcome.status` gives for them;
- times finite and in [0, duration + one control period], ``duration`` the failure time or the run's;
- ``saturation_fraction`` in [0, 1]; counts whole numbers >= 0;
- peaks, RMS values and percentages >= 0 (NaN where undefined, inf where the state diverged), the
  CFI in [0, 100]; settling times None when not settled;
- the flags those the limits give for the peaks; no column missing, none unknown.

A worker that returns a wrong but consistent outcome is not caught here: only workers given the
cluster's credentials can connect (see the README's Campaigns section), and they are trusted.
`check_row` without a spec is what a shard read back must pass (types and ranges only).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

import numpy as np

from ..params.names import PARAMETER_NAMES, STATE_NAMES
from ..simulation.evaluation.outcome import SIGNAL_KPIS, SIGNALS, failure_kind
from ..simulation.loop.closed_loop import RunLog
from ..simulation.loop.failure import FAILURE_KINDS, FailureCriteria, failure_text
from .engines import ChunkResult
from .sampling import KEY_DIGITS, RunSpec
from .spec import COMBINATIONS

#: The columns every row has besides its inputs and KPIs, in `result_row`'s order.
IDENTITY = ("run", "sample", "combination", "trajectory")
OUTCOME = ("failed", "status", "failure", "failed_at", "duration", "saturation_fraction", "saturation_longest",
           "saturation_episodes", "peak_friction", "peak_friction_time", "lift_off", "friction_exceeded",
           "peak_wheel_speed", "wheel_speed_exceeded", "control_period")
#: KPI column -> what its values may be (besides NaN: undefined, e.g. no initial deviation).
KPI_COLUMNS = {**{f"{signal}.{kpi}": kpi for signal in SIGNALS for kpi in SIGNAL_KPIS}, "position.cfi_pct": "cfi_pct"}
#: Input columns every row has; ``k.<section>.<key>`` and ``mass_step.*`` only when the campaign spreads them.
INPUTS = (*(f"p.{name}" for name in PARAMETER_NAMES), *(f"x0.{slot}" for slot in STATE_NAMES), "run_duration")
OPTIONAL_INPUT_PREFIXES = ("k.", "mass_step.")
#: The kinds of failure `failure_kind` gives for the reasons of `twip.simulation.loop.failure`.
FAILURE_KIND_NAMES = frozenset(failure_kind(failure_text(FailureCriteria(1.0, 1.0, 1.0), kind))
                               for kind in FAILURE_KINDS)
_KEY = re.compile(f"[0-9a-f]{{{KEY_DIGITS}}}")


class RowError(ValueError):
    """A result that fails a check; the message names the run and the field."""


def check_result(result: object, specs: list[RunSpec], logs: bool) -> None:
    """Check a chunk's result against the chunk that was sent (see the module docstring).

    Parameters
    ----------
    result : object
        What the task returned.
    specs : list of RunSpec
        The chunk, in its order.
    logs : bool
        Whether the logs were asked for (then one `RunLog` per run).

    Raises
    ------
    RowError
        Naming the run and the field at the first check that fails.
    """
    if not isinstance(result, ChunkResult):
        raise RowError(f"expected a ChunkResult, got a {type(result).__name__}")
    if not isinstance(result.rows, list) or len(result.rows) != len(specs):
        count = len(result.rows) if isinstance(result.rows, list) else type(result.rows).__name__
        raise RowError(f"expected a list of {len(specs)} rows (one per run asked for), got {count}")
    for row, spec in zip(result.rows, specs):
        check_row(row, spec)
    keys = [spec.key for spec in specs]
    if logs and not (isinstance(result.logs, dict) and sorted(result.logs) == sorted(keys)
                     and all(isinstance(log, RunLog) for log in result.logs.values())):
        raise RowError(f"expected a RunLog for each of the {len(keys)} runs asked for, got {_shown(result.logs)}")
    if not logs and result.logs is not None:
        raise RowError(f"expected no logs (none were asked for), got {_shown(result.logs)}")
    if not (_real(result.seconds) and math.isfinite(result.seconds) and result.seconds >= 0):
        raise RowError(f"seconds = {_shown(result.seconds)}: expected a finite number >= 0")
    if not isinstance(result.worker, str):
        raise RowError(f"worker = {_shown(result.worker)}: expected a string")


def check_row(row: object, spec: RunSpec | None = None) -> None:
    """Check one row's fields; with `spec`, also that it is that run's (key, sample, inputs, failure reasons).

    Raises
    ------
    RowError
    """
    if not (isinstance(row, Mapping) and all(isinstance(name, str) for name in row)):
        raise RowError(f"expected a row of named fields, got {_shown(row)}")
    run = spec.key if spec is not None else row.get("run")
    check = _Checker(row, run if isinstance(run, str) else repr(run))
    check.kind("run", str, "a string")
    check.that("run", _KEY.fullmatch(row["run"]) is not None, f"{KEY_DIGITS} hex digits")
    check.kind("sample", int, "a whole number >= 0")
    check.that("sample", row["sample"] >= 0, "a whole number >= 0")
    check.kind("combination", str, "a string")
    check.that("combination", row["combination"] in COMBINATIONS, f"one of {', '.join(COMBINATIONS)}")
    check.kind("trajectory", str, "a string")
    inputs = list(spec.inputs) if spec is not None else [
        *INPUTS, *(name for name in row if name.startswith(OPTIONAL_INPUT_PREFIXES))]
    if spec is not None:
        for name in IDENTITY:
            asked = spec.key if name == "run" else getattr(spec, name)
            check.that(name, row[name] == asked, f"{asked!r}, the run's that was asked for")
    for name in inputs:
        check.number(name, finite=True)
        if spec is not None:
            check.that(name, row[name] == spec.inputs[name], f"{spec.inputs[name]!r}, the input that was sent")
    duration, period = row["run_duration"], check.number("control_period", finite=True, low=0.0, strict=True)
    check.that("run_duration", duration > 0, "a number > 0")
    horizon = duration + period   # a time may end one control period past the last
    for name in ("failed", "lift_off", "friction_exceeded", "wheel_speed_exceeded"):
        check.kind(name, (bool, np.bool_), "a boolean")
    failed = bool(row["failed"])
    check.kind("failure", str, "a string")
    failure, failed_at = row["failure"], check.value("failed_at")
    if failed:
        reasons = ([failure_text(spec.settings["failure"], kind) for kind in FAILURE_KINDS] if spec is not None
                   else None)
        check.that("failure", failure in reasons if reasons is not None else failure_kind(failure) in
                   FAILURE_KIND_NAMES, f"one of {'; '.join(reasons or sorted(FAILURE_KIND_NAMES))}")
        check.number("failed_at", finite=True, low=0.0, high=horizon)
        status = f"{failure_kind(failure)} at {failed_at:.3g} s"
    else:
        check.that("failure", failure == "", "'' (the run did not fail)")
        check.that("failed_at", failed_at is None, "None (the run did not fail)")
        status = "ok"
    check.kind("status", str, "a string")
    check.that("status", row["status"] == status, repr(status))
    check.number("duration", finite=True, low=0.0, high=horizon)
    check.that("duration", row["duration"] == (failed_at if failed else duration),
               "the failure time" if failed else "run_duration (the run did not fail)")
    check.number("saturation_fraction", finite=True, low=0.0, high=1.0)
    check.number("saturation_longest", finite=True, low=0.0, high=horizon)
    episodes = check.number("saturation_episodes", finite=True, low=0.0)
    check.that("saturation_episodes", float(episodes).is_integer(), "a whole number >= 0")
    peak = check.number("peak_friction", nan=True, low=0.0)
    check.number("peak_friction_time", nan=True, finite=True, low=0.0, high=horizon)
    speed = check.number("peak_wheel_speed", nan=True, low=0.0)
    if spec is not None:
        exceeded = bool(row["lift_off"] or peak > spec.limits.friction_coefficient)
        check.that("friction_exceeded", bool(row["friction_exceeded"]) == exceeded,
                   f"{exceeded} (lift_off, or peak_friction > mu {spec.limits.friction_coefficient:g})")
        exceeded = bool(speed > spec.limits.wheel_speed_limit)
        check.that("wheel_speed_exceeded", bool(row["wheel_speed_exceeded"]) == exceeded,
                   f"{exceeded} (peak_wheel_speed > {spec.limits.wheel_speed_limit:g})")
    for name, kpi in KPI_COLUMNS.items():
        if kpi in ("settling_s", "initial_settling_s"):
            if row.get(name, 0.0) is not None:
                check.number(name, nan=True, finite=True, low=0.0, high=horizon)
        elif kpi == "cfi_pct":
            check.number(name, nan=True, finite=True, low=0.0, high=100.0)
        else:
            check.number(name, nan=True, low=0.0)
    check.number("peak_torque", nan=True, low=0.0)
    known = {*IDENTITY, *inputs, *OUTCOME, *KPI_COLUMNS, "peak_torque"}
    unknown = [name for name in row if name not in known]
    if unknown:
        raise RowError(f"run {check.run}: unknown column {unknown[0]!r}")


class _Checker:
    """The checks of one row; each raises `RowError` naming the run, the field and what was expected."""

    def __init__(self, row: Mapping, run: str):
        self.row, self.run = row, run

    def value(self, name: str):
        if name not in self.row:
            raise RowError(f"run {self.run}: no column {name!r}")
        return self.row[name]

    def fail(self, name: str, expected: str):
        raise RowError(f"run {self.run}: {name} = {_shown(self.row[name])}: expected {expected}")

    def that(self, name: str, holds: bool, expected: str) -> None:
        if not holds:
            self.fail(name, expected)

    def kind(self, name: str, kind, expected: str) -> None:
        value = self.value(name)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            self.fail(name, expected)

    def number(self, name: str, *, finite: bool = False, nan: bool = False, low: float | None = None,
               high: float | None = None, strict: bool = False) -> float:
        """A real number (not a boolean) within [low, high] (low excluded when `strict`); NaN only with
        `nan`; +-inf not with `finite`."""
        value = self.value(name)
        expected = "a finite number" if finite else "a number"
        if low is not None and high is not None:
            expected += f" in {'(' if strict else '['}{low:g}, {high:g}]"
        elif low is not None:
            expected += f" {'>' if strict else '>='} {low:g}"
        expected += " (or NaN)" if nan else ""
        if not _real(value):
            self.fail(name, expected)
        value = float(value)
        if math.isnan(value):
            self.that(name, nan, expected)
            return value
        inside = (not finite or math.isfinite(value)) and (low is None or (value > low if strict else value >= low))
        self.that(name, inside and (high is None or value <= high), expected)
        return value


def _real(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _shown(value) -> str:
    """A value for a one-line message: its repr, cut at 60 characters."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."
