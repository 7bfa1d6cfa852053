"""A run's outcome in one flat record: how it ended, how it met its limits, and its KPIs.

`run_outcome` summarises a `RunLog` of a `Run` for a campaign to tabulate (one row per run,
`Outcome.row`):

- how it ended: the failure reason and time of `twip.simulation.loop.failure` (None while it did not fail),
  in short as `Outcome.status` ("ok", "fall at 0.31 s");
- the actuator limits: the share of control periods at a torque limit, the longest stretch and the
  number of stretches (`RunLog.saturation`);
- traction: the peak friction coefficient the rolling constraint needs (`twip.simulation.evaluation.traction`),
  flagged when above the contact's mu ([limits] friction_coefficient of ``scenarios.toml``), and
  whether a wheel lifts off. The state rates the contact forces need are the plant's xdot (the
  backend's, with the plant's parameters of that instant: a mass step or a mismatch counts) at the
  logged rows and their logged torques;
- the wheel speed relative to the body, flagged above [limits] wheel_speed_limit;
- the KPIs of `twip.simulation.evaluation.kpi` for theta, e_delta, e_v, e_omega and the position errors in
  both frames: e_x, e_y (body frame, (33), the logged x_e, y_e) and e_x_world, e_y_world
  (x_r - x, y_r - y); for each overshoot, peak excursion, settling time over the run, initial
  settling time, peak |e| and RMS; and the CFI (41), the same in either frame. For a failed run they
  are of the logged part, up to the failure.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..loop.closed_loop import Run, RunLog
from .kpi import (
    cfi_pct,
    initial_settling_time,
    overshoot_pct,
    peak_abs,
    peak_excursion_pct,
    rms,
    settling_time,
    world_position_errors,
)
from .traction import ContactForces, contact_forces, traction_summary, wheel_speeds

#: Error signals with KPIs: name -> how to get it from a log. e_x, e_y are the body-frame errors of (33).
SIGNALS: Mapping[str, Callable[[RunLog], np.ndarray]] = {
    "theta": lambda log: log.column("theta"),
    "e_delta": lambda log: log.column("delta_e"),
    "e_x": lambda log: log.column("x_e"),
    "e_y": lambda log: log.column("y_e"),
    "e_x_world": lambda log: world_position_errors(log.column("x_r"), log.column("y_r"),
                                                   log.column("x"), log.column("y"))[0],
    "e_y_world": lambda log: world_position_errors(log.column("x_r"), log.column("y_r"),
                                                   log.column("x"), log.column("y"))[1],
    "e_v": lambda log: log.column("e_v"),
    "e_omega": lambda log: log.column("e_omega"),
}
#: KPIs of every signal: name -> function of (time, signal); None means not settled.
SIGNAL_KPIS: Mapping[str, Callable[[np.ndarray, np.ndarray], float | None]] = {
    "overshoot_pct": overshoot_pct,
    "peak_excursion_pct": peak_excursion_pct,
    "settling_s": settling_time,
    "initial_settling_s": initial_settling_time,
    "peak_abs": lambda time, e: peak_abs(e),
    "rms": lambda time, e: rms(e),
}


@dataclass(frozen=True)
class Limits:
    """What a run is flagged for exceeding ([limits] of ``scenarios.toml``).

    Attributes
    ----------
    friction_coefficient : float
        mu of the wheel-floor contact.
    wheel_speed_limit : float
        Wheel speed relative to the body [rad/s].
    """

    friction_coefficient: float = math.inf
    wheel_speed_limit: float = math.inf

    @classmethod
    def from_scenarios(cls, scenarios) -> Limits:
        """The [limits] of a `twip.params.scenarios.Scenarios`."""
        return cls(scenarios.limits.friction_coefficient, scenarios.limits.wheel_speed_limit)


@dataclass(frozen=True)
class Outcome:
    """The summary of one run (see the module docstring).

    Attributes
    ----------
    failure : str or None
        Why it failed (`twip.simulation.loop.failure.failure_reason`); None when it did not.
    failed_at : float or None
        When [s].
    duration : float
        Simulated time up to the end or the failure [s].
    saturation_fraction, saturation_longest, saturation_episodes
        `RunLog.saturation`: share of periods at a torque limit, longest stretch [s], stretches.
    peak_friction : float
        Largest required friction coefficient over both wheels (inf on lift-off; NaN when not computed).
    peak_friction_time : float
        Its time [s].
    lift_off : bool
        A wheel's normal force reached zero.
    peak_wheel_speed : float
        Largest |wheel speed relative to the body| [rad/s].
    limits : Limits
        What the flags compare with.
    control_period : float
        The controller's period [s]: the resolution of `failed_at`.
    kpis : dict
        (signal, kpi) -> value for the signals of `SIGNALS` and the KPIs of `SIGNAL_KPIS`, and
        ("position", "cfi_pct"); None: not settled; NaN: undefined (no initial deviation).
    """

    failure: str | None
    failed_at: float | None
    duration: float
    saturation_fraction: float
    saturation_longest: float
    saturation_episodes: int
    peak_friction: float
    peak_friction_time: float
    lift_off: bool
    peak_wheel_speed: float
    limits: Limits = Limits()
    control_period: float = math.nan
    kpis: Mapping[tuple[str, str], float | None] = field(default_factory=dict)

    @property
    def failed(self) -> bool:
        return self.failed_at is not None

    @property
    def friction_exceeded(self) -> bool:
        """The run needs more friction than the contact's mu (or lifts a wheel)."""
        return bool(self.lift_off or self.peak_friction > self.limits.friction_coefficient)

    @property
    def wheel_speed_exceeded(self) -> bool:
        return bool(self.peak_wheel_speed > self.limits.wheel_speed_limit)

    @property
    def status(self) -> str:
        """``"ok"``, or the failure's kind and time, e.g. ``"fall at 0.31 s"``."""
        if not self.failed:
            return "ok"
        return f"{failure_kind(self.failure)} at {self.failed_at:.3g} s"

    def kpi(self, signal: str, name: str) -> float | None:
        """One KPI; KeyError naming the known ones otherwise."""
        try:
            return self.kpis[(signal, name)]
        except KeyError:
            raise KeyError(f"no KPI ({signal!r}, {name!r}); signals {', '.join(SIGNALS)}, "
                           f"KPIs {', '.join(SIGNAL_KPIS)}, or ('position', 'cfi_pct')") from None

    def row(self) -> dict[str, object]:
        """One flat record: every field and flag, the KPIs as ``<signal>.<kpi>``."""
        out = {"status": self.status, "failure": self.failure or "", "failed_at": self.failed_at,
               "duration": self.duration, "saturation_fraction": self.saturation_fraction,
               "saturation_longest": self.saturation_longest, "saturation_episodes": self.saturation_episodes,
               "peak_friction": self.peak_friction, "peak_friction_time": self.peak_friction_time,
               "lift_off": self.lift_off, "friction_exceeded": self.friction_exceeded,
               "peak_wheel_speed": self.peak_wheel_speed, "wheel_speed_exceeded": self.wheel_speed_exceeded,
               "control_period": self.control_period}
        return out | {f"{signal}.{kpi}": value for (signal, kpi), value in self.kpis.items()}


def failure_kind(reason: str | None) -> str:
    """The kind of a failure reason: ``"fall: |theta| > 41.8 deg"`` -> ``"fall"``; "" for None."""
    if not reason:
        return ""
    return reason.split(":")[0].split(" > ")[0].strip()


def plant_parameters(run: Run, time: np.ndarray) -> np.ndarray:
    """The plant's parameter vector at each of `time` [s]: (n, 9) (`Run.plant_parameters_at`)."""
    return run.plant_parameters_at(np.asarray(time, dtype=float).reshape(-1))


def state_rates(xdot: Callable, log: RunLog, parameters: np.ndarray) -> np.ndarray:
    """xdot(x, u, p) at every logged row: (n, 8)."""
    return np.array([xdot(x, u, p) for x, u, p in zip(log.state, log.torques, parameters)], dtype=float)


def _contact_forces(log: RunLog, rates: np.ndarray, parameters: np.ndarray) -> ContactForces:
    """`contact_forces` of every logged row with the plant's parameters of that row (a mass step
    splits the rows in two stretches of constant parameters)."""
    changes = np.flatnonzero(np.any(np.diff(parameters, axis=0) != 0, axis=1)) + 1
    pieces = [contact_forces(log.state[rows], log.torques[rows], rates[rows], parameters[rows[0]])
              for rows in np.split(np.arange(len(log.time)), changes)]
    return ContactForces(*(np.concatenate([getattr(piece, name) for piece in pieces])
                           for name in ("normal", "longitudinal", "lateral")))


def _kpis(log: RunLog) -> dict[tuple[str, str], float | None]:
    out = {}
    for signal, get in SIGNALS.items():
        e = np.asarray(get(log), dtype=float)
        for name, kpi in SIGNAL_KPIS.items():
            out[(signal, name)] = kpi(log.time, e) if e.size else math.nan
    position = cfi_pct(log.time, log.column("x_e"), log.column("y_e")) if log.time.size else math.nan
    out[("position", "cfi_pct")] = position
    return out


def run_outcome(run: Run, log: RunLog, xdot: Callable | None = None, limits: Limits = Limits()) -> Outcome:
    """The `Outcome` of `log`, a simulation of `run`.

    Parameters
    ----------
    run : Run
        What was simulated (the plant's parameters and mass step are taken from it).
    log : RunLog
    xdot : callable, optional
        The plant's right-hand side ``xdot(x, u, p)`` (``backend.xdot`` of the backend that ran it),
        for the contact forces; without it the traction entries are NaN and no lift-off is seen.
    limits : Limits, optional
        The flags' thresholds (default: none).

    Returns
    -------
    Outcome
    """
    parameters = plant_parameters(run, log.time)
    if xdot is not None and len(log.time):
        forces = _contact_forces(log, state_rates(xdot, log, parameters), parameters)
        traction = traction_summary(log.time, forces)
        peak, peak_time, lift_off = traction.peak_friction, traction.peak_time, traction.lift_off
    else:
        peak, peak_time, lift_off = math.nan, math.nan, False
    speed = float(np.abs(wheel_speeds(log.state, parameters[0])).max()) if len(log.time) else math.nan
    duration = log.failed_at if log.failed else run.duration
    return Outcome(failure=log.failure, failed_at=log.failed_at, duration=float(duration),
                   saturation_fraction=log.saturation.fraction, saturation_longest=log.saturation.longest,
                   saturation_episodes=log.saturation.episodes, peak_friction=peak, peak_friction_time=peak_time,
                   lift_off=lift_off, peak_wheel_speed=speed, limits=limits,
                   control_period=run.dt, kpis=_kpis(log))
