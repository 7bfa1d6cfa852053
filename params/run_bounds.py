"""The size of a run and of a command's runs, bounded: control periods, RK4 steps and logged rows.

A run's size joins values of two files: its duration (a scenario or experiment file), the control
rate (a control file), the RK4 steps per period and the log period (a scenario file). Each value has
its own range (`twip.params.ranges`); here the products are bounded, so that no run a settings
file admits takes longer than minutes in C or more memory than its log, and no command's runs
together more than a few GB. A run is measured as `twip.simulation.simulate` runs it:
``round(duration / dt)`` control periods, each of ``substeps`` RK4 steps, a logged row every
``max(1, round(log_period / dt))`` periods.

`check_run` refuses one run in one line naming the key of its duration (or log period);
`check_plan` refuses a command whose runs together exceed the totals; `size_problem` is the same
test as text, for the simulator's own guard (`twip.simulation.simulate` raises ValueError with it).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass

from .settings_table import SettingsTable, shown_value
from .toml_files import ParamsError

#: Control periods of one run: 1e8, a day at 1 kHz (8.6e7) or an hour at 20 kHz (7.2e7). The whole
#: run in C takes under 1 us a period (under 2 min); a run stepped from Python (an observer, the
#: c-step and numpy backends) about 120 us (3 h).
MAX_PERIODS = 100_000_000
#: RK4 steps of the plant in one run (periods x substeps): 1e9, about 10 min of the whole run in C.
MAX_RK4_STEPS = 1_000_000_000
#: Logged rows of one run: 1e6, 450 MB of a log's 56 doubles a row (twice that while the per-step
#: loop collects it): a day logged every 0.1 s, or 1000 s at the shipped 0.01 s. The whole run's
#: memory is its log's plus a fixed chunk of reference rows (`twip.simulation.loop.whole_run`).
MAX_LOG_ROWS = 1_000_000
#: Logged rows of every run of one command together: 1e7, 4.5 GB. The paper's study keeps the logs of
#: its ~500 runs until its figures and verdicts are done (1.6e6 rows with the shipped files); the
#: experiment keeps every replica's.
MAX_PLAN_ROWS = 10_000_000
#: RK4 steps of every run of one command together: 1e10, about 2 h of whole runs in C on one core
#: (the paper's study with the shipped files: 4.2e7).
MAX_PLAN_RK4_STEPS = 10_000_000_000

#: Bytes of one logged row (time, 8 states, 7 reference values, 2 torques, 16 diagnostics, 22
#: controller states, doubles): for the messages' memory estimates.
ROW_BYTES = 8 * (1 + 8 + 7 + 2 + 16 + 22)


def count_text(count: float) -> str:
    """A count as messages write it: 3 digits, ``1e8`` rather than ``1e+08``."""
    return re.sub(r"e\+0*", "e", f"{count:.3g}")


@dataclass(frozen=True)
class RunSize:
    """The size of one run, as `twip.simulation.simulate` runs it.

    Attributes
    ----------
    periods : int
        Control periods, ``round(duration / dt)``.
    rk4_steps : int
        ``periods * substeps``.
    rows : int
        Logged rows, one every ``max(1, round(log_period / dt))`` periods.
    """

    periods: int
    rk4_steps: int
    rows: int


def run_size(duration: float, dt: float, substeps: int, log_period: float) -> RunSize:
    """The size of a run of `duration` [s] at control period `dt` [s] with `substeps` RK4 steps per
    period, logged every `log_period` [s]; each argument finite and > 0.

    Parameters
    ----------
    duration, dt : float
    substeps : int
    log_period : float

    Returns
    -------
    RunSize
    """
    periods = int(round(duration / dt))
    every = max(1, int(round(log_period / dt)))
    return RunSize(periods, periods * int(substeps), -(-periods // every))


def size_problem(size: RunSize) -> tuple[str, str] | None:
    """What `size` exceeds: (the bound, as ``at most 1e+08 control periods in a run``, and the size,
    as ``8.64e+09 periods``); None when it is within every bound."""
    if size.periods < 1:
        return "at least one control period in a run", f"{size.periods} periods"   # the periods' bound
    for count, bound, unit in ((size.periods, MAX_PERIODS, "control periods"), (size.rk4_steps, MAX_RK4_STEPS,
                               "RK4 steps"), (size.rows, MAX_LOG_ROWS, "logged rows")):
        if count > bound:
            return f"at most {count_text(bound)} {unit} in a run", f"{count_text(count)} {unit.split()[-1]}"
    return None


def check_run(table: SettingsTable, name: str, duration: float, rate_hz: float, substeps: int,
              log_period: float, rate_from: str, what: str = "") -> RunSize:
    """The size of the run whose duration is key `name` of `table`; a one-line `ParamsError` naming
    that key when the run is shorter than one control period or beyond `MAX_PERIODS`,
    `MAX_RK4_STEPS` or `MAX_LOG_ROWS`.

    Parameters
    ----------
    table : SettingsTable
        The table of the duration's key.
    name : str
        The duration's key.
    duration : float
        [s].
    rate_hz : float
        The control rate [Hz].
    substeps : int
        RK4 steps per control period.
    log_period : float
        [s].
    rate_from : str
        Where the rate comes from, for the message (``controller.rate_hz = 1000 of control.toml``).
    what : str
        Which runs these are, for the message ("(twip verify logs every period)"); "" for none.

    Returns
    -------
    RunSize
    """
    dt = 1.0 / rate_hz
    size = run_size(duration, dt, substeps, log_period)
    got = shown_value(table.values.get(name, duration))
    note = f" {what}" if what else ""
    if size.periods < 1:
        raise table.error(name, f"expected at least one control period, {dt:g} s ({rate_from}){note}, got {got}")
    if size.periods > MAX_PERIODS:
        raise table.error(name, f"expected at most {count_text(MAX_PERIODS)} control periods in a run (duration x "
                                f"{rate_from}){note}, got {got} ({count_text(size.periods)} periods)")
    if size.rk4_steps > MAX_RK4_STEPS:
        raise table.error(name, f"expected at most {count_text(MAX_RK4_STEPS)} RK4 steps in a run (duration x "
                                f"{rate_from} x {substeps} substeps){note}, got {got} "
                                f"({count_text(size.rk4_steps)} steps)")
    if size.rows > MAX_LOG_ROWS:
        raise table.error(name, f"expected at most {count_text(MAX_LOG_ROWS)} logged rows in a run (duration / log "
                                f"period {log_period:g} s){note}, got {got} ({count_text(size.rows)} rows)")
    return size


def check_log_period(table: SettingsTable, name: str, log_period: float, rate_hz: float, shortest: float,
                     rate_from: str, shortest_from: str) -> None:
    """A one-line `ParamsError` for key `name` unless the log period lies between the control period
    and the shortest run's duration (`shortest`, of key `shortest_from`)."""
    dt = 1.0 / rate_hz
    if not dt <= log_period <= shortest:
        raise table.error(name, f"expected a number in [{dt:g}, {shortest:g}] s (from the control period, "
                                f"{rate_from}, to the shortest run, {shortest_from}), got "
                                f"{shown_value(table.values.get(name, log_period))}")


def check_scenario_runs(scenarios, control, log_period: float | None = None, cap: float | None = None,
                        what: str = "") -> list[RunSize]:
    """The sizes of the runs of a scenario file (each trajectory's, the inner study's) at the control
    rate of a control file; a one-line `ParamsError` naming the scenario file's key when one is out
    of `check_run`'s bounds or its log period is not between the control period and the shortest run.

    Parameters
    ----------
    scenarios : twip.params.scenarios.Scenarios
    control : twip.params.control.ControlSettings
    log_period : float, optional
        The runs' log period [s] when a command sets its own (``twip verify`` logs every period);
        default the scenario file's, which is then checked too.
    cap : float, optional
        The longest run [s] a command makes (``twip verify --duration``); default none.
    what : str
        Which runs these are, for the messages; "" for none.

    Returns
    -------
    list of RunSize
        One per trajectory, then the inner study's.
    """
    rate = control.rate_hz
    rate_from = f"controller.rate_hz = {rate:g} of {control.path.name}"
    durations = {f"trajectory.{name}": t.duration for name, t in scenarios.trajectories.items()}
    durations["inner_study"] = scenarios.inner_duration
    if cap is not None:
        durations = {key: min(value, cap) for key, value in durations.items()}
    own = log_period is None
    log_period = scenarios.log_period if own else log_period
    sizes = [check_run(SettingsTable(scenarios.path, {"duration": value}, key), "duration", value, rate,
                       scenarios.substeps, log_period, rate_from, what) for key, value in durations.items()]
    if own:
        shortest = min(durations, key=durations.get)
        check_log_period(SettingsTable(scenarios.path, {"log_period": log_period}, "simulation"), "log_period",
                         log_period, rate, durations[shortest], rate_from, f"{shortest}.duration")
    return sizes


#: A key of a settings file a message names: its table (path, values, dotted prefix) and name.
Key = tuple[SettingsTable, str]


def check_plan(runs: Iterable[tuple[str, RunSize]], keys: dict[str, Key], what: str) -> None:
    """A one-line `ParamsError` when the runs of a command exceed a bound: one of them `size_problem`'s,
    or together `MAX_PLAN_ROWS` or `MAX_PLAN_RK4_STEPS`.

    Parameters
    ----------
    runs : iterable of (str, RunSize)
        Every run of the command: its name (for the message) and size.
    keys : dict of str to (SettingsTable, str)
        The key each kind of excess is reported at: ``"periods"`` (a run's control periods),
        ``"rk4_steps"`` (RK4 steps, a run's or all of them) and ``"rows"`` (logged rows, a run's or
        all of them).
    what : str
        The command's runs, for the message ("the paper's study").
    """
    runs = list(runs)

    def error(kind: str, text: str) -> ParamsError:
        table, name = keys[kind]
        return table.error(name, f"{text}, got {shown_value(table.values.get(name))}")

    for label, size in runs:
        problem = size_problem(size)
        if problem is not None:
            bound, count = problem
            kind = next(kind for kind, word in (("periods", "periods"), ("rk4_steps", "steps"), ("rows", "rows"))
                        if count.endswith(word))
            raise error(kind, f"expected {bound} (the run {label} of {what} would have {count})")
    rows, steps = sum(s.rows for _, s in runs), sum(s.rk4_steps for _, s in runs)
    if rows > MAX_PLAN_ROWS:
        raise error("rows", f"expected at most {count_text(MAX_PLAN_ROWS)} logged rows over the {len(runs)} runs of "
                            f"{what} (about {MAX_PLAN_ROWS * ROW_BYTES / 1e9:.1f} GB; these would log "
                            f"{count_text(rows)})")
    if steps > MAX_PLAN_RK4_STEPS:
        raise error("rk4_steps", f"expected at most {count_text(MAX_PLAN_RK4_STEPS)} RK4 steps over the {len(runs)} "
                                 f"runs of {what} (about 2 h in C; these would take {count_text(steps)})")


__all__ = ["MAX_LOG_ROWS", "MAX_PERIODS", "MAX_PLAN_ROWS", "MAX_PLAN_RK4_STEPS", "MAX_RK4_STEPS", "ParamsError",
           "RunSize", "check_log_period", "check_plan", "check_run", "check_scenario_runs", "count_text", "run_size",
           "size_problem"]
