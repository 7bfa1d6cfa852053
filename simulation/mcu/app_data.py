"""Write the example firmware's data, ``twip_app_data.c``: gains, limits, canned measurements.

The measurements and references are the first periods of a closed loop of the study (the
generated NumPy code of the plant and the double controller, ``scenario_run``), one row per
control period, with three rows replaced to exercise the controller's input guard (a NaN tilt, a
tilt beyond the limit, an infinite reference). The torque limit is the study's, ``[actuator]
torque_limit`` of ``params/control.toml`` (a motor's stall torque).

Usage: ``python -m twip.simulation.mcu.app_data --model derived --controller control_2s_b --periods 60 --out F``
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ...atomic import atomic_path
from ...params import load_params
from ...params.control import load_control
from ...params.names import GAIN_NAMES, REFERENCE_NAMES, STATE_NAMES, Gain
from ...params.scenarios import load_scenarios
from .. import NumpyBackend, simulate, trajectory_run

#: |x_i| beyond which a measurement is out of range: positions and heading (m, rad) are bounded
#: only by float32's usefulness, the rates by what the vehicle can do, the tilt by the study's
#: divergence limit (pi/2: fallen).
MEASUREMENT_LIMIT = {"x": 1.0e4, "y": 1.0e4, "delta": 1.0e4, "omega": 50.0, "x_v": 1.0e4, "v": 10.0,
                     "theta": math.pi / 2, "theta_dot": 50.0}
#: Rows replaced to exercise the guard: (period, "x" or "r", slot name, value).
FAULT_ROWS = ((20, "x", "theta", "NAN"), (21, "x", "theta", "2.0f"), (22, "r", "v_r", "INFINITY"))


def c_float(value) -> str:
    """A float32 literal that reads back as exactly `value` rounded to float32."""
    if isinstance(value, str):
        return value
    text = f"{float(np.float32(value)):.9g}"
    if "e" not in text and "." not in text and "n" not in text:
        text += ".0"
    return text + "f"


def c_rows(rows) -> str:
    """Rows of numbers as the lines of a C array initialiser."""
    return ",\n".join("  {" + ", ".join(c_float(v) for v in row) + "}" for row in rows)


def app_data(model: str, controller: str, periods: int) -> str:
    """The text of ``twip_app_data.c``: the gains, limits and the first `periods` periods of `controller` on the
    circle."""
    control = load_control()
    if not math.isfinite(control.torque_bound):
        raise ValueError(f"{control.path}: key 'actuator.torque_limit': expected a limit > 0 for the firmware, got 0")
    gains = control.vector(GAIN_NAMES)
    dt = float(gains[Gain.dt])
    scenarios = load_scenarios()
    run = trajectory_run(scenarios.trajectories["circle"], controller, gains, load_params(), scenarios, periods * dt)
    run.log_period = dt
    log = simulate(run, NumpyBackend(model))
    if len(log.time) != periods:
        raise RuntimeError(f"the closed loop ran {len(log.time)} of {periods} periods")
    x, r = log.state.astype(object), log.reference.astype(object)
    for period, group, name, value in FAULT_ROWS:
        if period < periods:
            target, names = (x, STATE_NAMES) if group == "x" else (r, REFERENCE_NAMES)
            target[period, names.index(name)] = value
    limits = [MEASUREMENT_LIMIT[name] for name in STATE_NAMES]
    return "\n".join([
        f"/* Example firmware data: model {model}, {controller}, {periods} periods of the circle at "
        f"{1 / dt:g} Hz.",
        " * Written by twip.simulation.mcu.app_data (make firmware); do not edit. */",
        "#include <math.h>",
        "#include <stdint.h>",
        "",
        '#include "twip_ctrl.h"',
        "",
        f"const uint32_t twip_app_periods = {periods}u;",
        f"const float twip_app_rate_hz = {c_float(1 / dt)};",
        f"const float twip_app_torque_limit = {c_float(control.torque_bound)};",
        "const float twip_app_gains[TWIP_CTRL_NK] = {" + ", ".join(c_float(v) for v in gains) + "};",
        "const float twip_app_measurement_limit[TWIP_CTRL_NX] = {" + ", ".join(c_float(v) for v in limits) + "};",
        f"const float twip_app_measurements[{periods}][TWIP_CTRL_NX] = {{\n{c_rows(x)}\n}};",
        f"const float twip_app_references[{periods}][TWIP_CTRL_NR] = {{\n{c_rows(r)}\n}};",
        "",
    ])


def main(argv=None) -> None:
    """The command line: write the example firmware's data file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="derived")
    parser.add_argument("--controller", default="control_2s_b")
    parser.add_argument("--periods", type=int, default=60)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out) as temporary:
        Path(temporary).write_text(app_data(args.model, args.controller, args.periods))


if __name__ == "__main__":
    main()
