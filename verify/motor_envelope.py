"""The ``motor-envelope`` check: what each run's controller demands of the motors against their line.

Each verification run's demand, the law's torque per wheel before any limit at the measured shaft
speed (`twip.study.motor_sizing.demand`), against the line of the plant's DC gearmotor
(``scenarios.toml [plant.dc_motor]``) and the drive's torque limit (``control.toml [actuator]``):
the smallest margin, when it is reached, and the first time the demand leaves the line. The laws
clip their torque to the line and the anti-windup holds their integrators there, so a crossing need
not end a run; but it means the controller asked for what the motor cannot give, which its design
(and every theorem) takes as given. The check fails

- when a run of the vehicle as specified crosses the line, naming the margin and the first time;
- when such a run falls (a vehicle that does not stay up under its own motor).

Model-error probes (a heavier body, another model in the controller) put another vehicle on the
motors: their crossings and falls are reported, and judged by the theorem checks. Beside each run,
the motor it would need (`twip.study.motor_sizing.required_motor`): the least no-load speed, the
stall torque at the shipped motor's no-load speed, the line of least power, and the ratios of the
shipped motor's family that cover the demand. With a plant of ideal torque sources (``[plant] motor
= "torque"``) only the torque limit is checked.
"""

from __future__ import annotations

import math

from ..study.motor_sizing import POLOLU_37D_RATIOS, demand, envelope, required_motor
from .check import Check

#: The ratio of the shipped gearmotor (Pololu 37D 12 V, 18.75:1), the reference the family scales.
SHIPPED_RATIO = 18.75


def motor_line(inputs) -> tuple[float, float]:
    """(stall torque, no-load speed) of the plant's motors; (inf, inf) for ideal torque sources."""
    if inputs.scenarios.motor != "dc":
        return math.inf, math.inf
    dc = inputs.scenarios.dc_motor
    return float(dc.stall_torque), float(dc.no_load_speed)


def envelope_check(inputs, runs) -> Check:
    """The ``motor-envelope`` check over `runs` (`twip.verify.verify_runs.simulate_all`)."""
    stall, no_load = motor_line(inputs)
    limit = inputs.control.torque_limit or math.inf
    line = (f"{stall:g} N m stall, {no_load:g} rad/s no-load (`{inputs.scenarios.path.name}` [plant.dc_motor])"
            if math.isfinite(stall) else "ideal torque sources")
    lines = [f"The plant's motors: {line}; the drive's limit {limit:g} N m per wheel. Demand: the law's torque per "
             "wheel before any limit, at the measured shaft speed, every control period.", "",
             "| run | kind | outcome | peak \\|w\\| [rad/s] | peak \\|tau\\| [N m] | least margin [N m] (at t) | "
             "first crossing | share outside | needs: no-load speed > [rad/s] | stall torque at "
             f"{no_load:g} rad/s [N m] | least-power line (w_0, T_s) | 37D ratios that cover it |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    numbers, problems, probes = {}, [], []
    reference = (SHIPPED_RATIO, stall, no_load) if math.isfinite(stall) else None
    for name, vrun in runs.items():
        time, speeds, torques = demand(vrun.log, vrun.run.plant_parameters_at(0.0))
        found = envelope(time, speeds, torques, stall, no_load, limit)
        need = required_motor(speeds, torques, (no_load,) if math.isfinite(no_load) else (), reference)
        log = vrun.log
        outcome = "stayed up" if not log.failed else f"fell at {log.failed_at:.3g} s"
        crossing = "-" if found.first_crossing is None else f"**{found.first_crossing:.3g} s**"
        stall_there = need.stall_at.get(float(no_load), math.nan) if math.isfinite(no_load) else math.nan
        ratios = ", ".join(f"{n:g}" for n in need.ratios) or "none"
        kind = "probe" if vrun.spec.probe else "vehicle"
        lines.append(f"| {name} | {kind} | {outcome} | {found.peak_speed:.3g} | {found.peak_torque:.3g} | "
                     f"{found.margin:+.3g} ({found.margin_at:.3g} s) | {crossing} | "
                     f"{100 * found.share_outside:.2g} % | "
                     f"{need.least_no_load_speed:.3g} | {stall_there:.3g} | {need.least_power[0]:.3g}, "
                     f"{need.least_power[1]:.3g} | {ratios} |")
        numbers[name] = {"margin": found.margin, "margin_at": found.margin_at, "first_crossing": found.first_crossing,
                         "share_outside": found.share_outside, "peak_speed": found.peak_speed,
                         "peak_torque": found.peak_torque, "least_no_load_speed": need.least_no_load_speed,
                         "stall_needed_at_no_load": stall_there, "least_power_line": list(need.least_power),
                         "ratios": list(need.ratios), "ratio_range": need.ratio_range,
                         "failed_at": log.failed_at, "probe": vrun.spec.probe}
        if vrun.spec.probe:
            if found.first_crossing is not None or log.failed:
                probes.append(f"{name} (probe) " + (f"crosses the line at {found.first_crossing:.3g} s (margin "
                                                     f"{found.margin:+.3g} N m)" if found.first_crossing is not None
                                                     else "stays within the line")
                              + (f", falls at {log.failed_at:.3g} s" if log.failed else ""))
            continue
        if found.first_crossing is not None:
            problems.append(f"{name} demands beyond the motor's line from {found.first_crossing:.3g} s (margin "
                            f"{found.margin:+.3g} N m at {found.margin_at:.3g} s)")
        if log.failed:
            problems.append(f"{name} fell at {log.failed_at:.3g} s: the controller cannot run on this motor")
    lines += ["", "A crossing is a demand the line cannot give at that speed (the law clips it and the anti-windup "
              "holds). The needed motor is for this demand: a no-load speed above its peak motoring speed, and at "
              f"each no-load speed the stall torque of `twip.study.motor_sizing`; the ratios are the family of "
              f"the shipped {SHIPPED_RATIO:g}:1 scaled (stall torque x N / {SHIPPED_RATIO:g}, no-load speed x "
              f"{SHIPPED_RATIO:g} / N; efficiency taken as equal). A run that fell demanded what its own motor "
              f"could not give: the requirement is of its logged part. Ratios checked: "
              + ", ".join(f"{n:g}" for n in POLOLU_37D_RATIOS) + "."]
    lines += [f"- {p}: reported, not gating (another vehicle on these motors)" for p in probes]
    lines += [f"- **{p}**" for p in problems]
    vehicle = {k: v for k, v in numbers.items() if not v["probe"]}
    summary = "; ".join(problems) if problems else (
        "every run of the vehicle within the motor's line; least margin "
        + ", ".join(f"{k} {v['margin']:+.3g} N m" for k, v in vehicle.items()))
    return Check("motor-envelope", "The motors: each run's torque-speed demand against their line", not problems,
                 summary, lines, numbers, kind="conclusion")
