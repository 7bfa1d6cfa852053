"""The ``sensor-runs`` check: the vehicle as specified, fed by its own sensors.

The other run checks read runs on the true state: the law sees x itself. A vehicle sees its UWB
ranges, its IMU and its encoders through its estimators. This check runs every verify run of the
vehicle as specified (`RunSpec.probe` false, the same `Run`, the same duration cap) as the vehicle's
loop in one C call (`twip.simulation.loop.loop_run.LoopRunner.whole_run`: the sensor models of
``[sensors]`` on `SEEDS` noise draws, the firmware's estimators and law in float32, the
torque-to-duty map, the plant's DC motor) with the estimator set `ESTIMATORS`, and fails when a run
falls. With it, a PASS of `twip verify` says the vehicle stays up under its motor, its limits and its
sensors.

Per run and seed it reports how the run ended, the peak |theta|, the largest tilt-estimate error
|theta_hat - theta| up to the end, the first period a wheel was held at a limit (the duty at +-1,
the motor's line or the torque limit: TWIP_CTRL_SATURATED), and how the same run ended on the true
state: what a user needs to tell a controller that cannot make the manoeuvre from one whose
estimate lost the tilt.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..params.names import State
from ..simulation.batch import DEFAULT_BUILD_DIR
from ..simulation.loop.loop_run import LoopRunner
from ..simulation.sensing.sensor_models import noise_seeds
from .check import Check

#: The vehicle's estimator set (`twip.simulation.loop.loop_run`): the firmware's tilt Kalman filter and
#: EKF of UWB and encoders, the set that stays up in `twip experiment`, where the paper's own sets
#: (complementary filter and raw fixes, least squares) fall on the circle already.
ESTIMATORS = "kalman"
#: The sensors' noise draws: three seeds from one root (`noise_seeds`, as the experiment's), so that a
#: fall is not one unlucky draw.
SEEDS = noise_seeds(2026, 3)
#: The what-if beside the verdict: the tilt Kalman filter's accelerometer angle std (``accel_angle_std``
#: of [sensors.fusion], an assumed value) this many times larger, so that a fall caused by the filter
#: following the accelerometer through the body's lunge is told from one the motor or the law causes.
ACCEL_TRUST_FACTOR = 10.0


def sensor_run(runner: LoopRunner, vrun, inputs, seed: int, sensors=None) -> dict:
    """One run of `vrun` (a `VerifyRun`) through the vehicle's loop with the sensors of `seed` (the
    settings `sensors`, default the scenario file's): how it ended and the numbers of its row."""
    sensors = inputs.scenarios.sensors if sensors is None else sensors
    log = runner.whole_run(vrun.run, ESTIMATORS, sensors, inputs.params, seed).log
    theta = log.state[:, State.theta]
    error = np.abs(log.estimate[:, State.theta] - theta)
    limited = np.flatnonzero(log.column("saturated") > 0)   # the fault flags' TWIP_CTRL_SATURATED
    return {"seed": seed, "failed_at": log.failed_at, "failure": log.failure,
            "peak_theta": float(np.abs(theta).max()) if len(theta) else 0.0,
            "tilt_error": float(error.max()) if len(error) else 0.0,
            "duty_limit_at": float(log.time[limited[0]]) if len(limited) else None}


def sensor_runs_check(inputs, runs, build_dir: Path | None = None) -> Check:
    """The ``sensor-runs`` check over the vehicle's runs of `runs` (`twip.verify.verify_runs.simulate_all`),
    the loop compiled into `build_dir`."""
    runner = LoopRunner("derived", Path(build_dir or DEFAULT_BUILD_DIR))
    vehicle = {name: vrun for name, vrun in runs.items() if not vrun.spec.probe}
    lines = [f"Each run of the vehicle as specified, with its sensors (`{inputs.scenarios.path.name}` [sensors]) "
             f"and the estimator set `{ESTIMATORS}`, as the vehicle's loop in C (float32 estimators and law, the "
             f"duty map, the DC motor), on {len(SEEDS)} noise seeds; beside it the same run on the true state.", "",
             "| run | true state | seed | with the sensors | peak \\|theta\\| [deg] | largest \\|theta_hat - theta\\| "
             "[deg] | first at a limit (duty, motor line, torque) |", "|---|---|---|---|---|---|---|"]
    numbers, falls = {}, []
    for name, vrun in vehicle.items():
        true_state = "stayed up" if not vrun.log.failed else f"fell at {vrun.log.failed_at:.3g} s"
        rows = [sensor_run(runner, vrun, inputs, seed) for seed in SEEDS]
        numbers[name] = rows
        for row in rows:
            ended = "stayed up" if row["failed_at"] is None else f"**fell at {row['failed_at']:.3g} s**"
            limit = "-" if row["duty_limit_at"] is None else f"{row['duty_limit_at']:.3g} s"
            lines.append(f"| {name} | {true_state} | {row['seed']} | {ended} | {math.degrees(row['peak_theta']):.3g} | "
                         f"{math.degrees(row['tilt_error']):.3g} | {limit} |")
        fell = [row["failed_at"] for row in rows if row["failed_at"] is not None]
        if fell:
            falls.append(f"{name} fell on {len(fell)} of {len(rows)} seeds (first at {min(fell):.3g} s"
                         + (", on the true state it stays up)" if not vrun.log.failed else ")"))
    total = sum(len(rows) for rows in numbers.values())
    what_if = {}
    if falls:
        what_if_lines, what_if = _trusting_less(runner, vehicle, inputs, numbers)
        lines += ["", *what_if_lines]
    if falls:
        up = sum(all(row["failed_at"] is None for row in rows) for rows in what_if["runs"].values())
        summary = (f"with its sensors ({ESTIMATORS}): " + "; ".join(falls) + f". What-if, accel_angle_std "
                   f"{what_if['accel_angle_std']:g} rad: {up} of {len(what_if['runs'])} of these stay up on every seed")
    elif not total:
        summary = "no run of the vehicle as specified to judge (only probes)"
    else:
        lengths = sorted({vrun.run.duration for vrun in vehicle.values()})
        span = f"{lengths[0]:.3g} s" if len(lengths) == 1 else f"{lengths[0]:.3g}-{lengths[-1]:.3g} s"
        summary = f"every run of the vehicle stayed up with its sensors ({ESTIMATORS}, {total} runs of {span})"
    return Check("sensor-runs", "The vehicle's runs with its own sensors", total > 0 and not falls, summary, lines,
                 {"estimators": ESTIMATORS, "runs": numbers, "trusting_less": what_if}, kind="conclusion")


def _trusting_less(runner: LoopRunner, vehicle: dict, inputs, numbers: dict) -> tuple[list[str], dict]:
    """The lines and the numbers of the what-if (`ACCEL_TRUST_FACTOR`) for the runs of `numbers` that
    fell. Not part of the verdict: the vehicle is the one specified."""
    fusion = inputs.scenarios.sensors.fusion
    std = fusion.accel_angle_std * ACCEL_TRUST_FACTOR
    sensors = dataclasses.replace(inputs.scenarios.sensors, fusion=dataclasses.replace(fusion, accel_angle_std=std))
    lines = [f"What-if, not the verdict: the same runs with the tilt filter's `accel_angle_std` {ACCEL_TRUST_FACTOR:g} "
             f"times the file's ({fusion.accel_angle_std:g} -> {std:g} rad), so that it follows the accelerometer "
             "less as the body lunges:", "", "| run | stayed up (of the seeds) | falls at [s] | largest \\|theta_hat "
             "- theta\\| [deg] | first at a limit (duty, motor line, torque) |", "|---|---|---|---|---|"]
    what_if = {}
    for name, rows in numbers.items():
        if all(row["failed_at"] is None for row in rows):
            continue
        again = [sensor_run(runner, vehicle[name], inputs, row["seed"], sensors) for row in rows]
        what_if[name] = again
        falls = ", ".join(f"{row['failed_at']:.3g}" for row in again if row["failed_at"] is not None) or "-"
        limits = [row["duty_limit_at"] for row in again if row["duty_limit_at"] is not None]
        lines.append(f"| {name} | {sum(row['failed_at'] is None for row in again)} of {len(again)} | {falls} | "
                     f"{math.degrees(max(row['tilt_error'] for row in again)):.3g} | "
                     f"{f'{min(limits):.3g} s' if limits else '-'} |")
    return lines, {"accel_angle_std": std, "runs": what_if}
