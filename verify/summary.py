"""The main job's one-screen summary: is generated/ current, does its C agree with its Python, and
what does the linearized plant look like at the upright equilibrium.

Every C file of generated/ is compiled on the host with the warnings of `host_c` and evaluated
once at `SAMPLE_STATE`; the reference is the generated NumPy code (``param`` flavour) with the
parameter file's values. The upright linearization uses python-control.
"""

from __future__ import annotations

from pathlib import Path

import control
import numpy as np

from ..codegen.generate import DEFAULT_OUT_DIR, all_groups, stale_files
from ..codegen.languages import C_FLOAT32, NUMPY
from ..params import PhysicalParams
from ..params.control import ControlSettings
from ..params.names import MODEL_NAMES, State
from ..simulation.plant import load_plant
from .host_c import build_and_load
from .staleness import baked_value_mismatches
from .tolerances import DOUBLE_RTOL, FLOAT32_RTOL, relative_error

#: A moving, turning, tilted state and a small torque pair: every term of xdot is nonzero here.
SAMPLE_STATE = np.array([0.1, 0.2, 0.3, 0.5, 0.1, 0.4, 0.1, 0.2])
SAMPLE_TORQUES = np.array([0.01, 0.02])
#: Upright at rest, no torque: the equilibrium the balance loop holds.
UPRIGHT_STATE = np.zeros(8)
UPRIGHT_TORQUES = np.zeros(2)

#: State slots of the inner loop's subsystems (7)-(9): omega, v, theta, theta_dot.
VELOCITY_SUBSYSTEM = (State.omega, State.v, State.theta, State.theta_dot)


def c_agreement(params: PhysicalParams, build_dir: Path, out_dir: Path = DEFAULT_OUT_DIR):
    """(file, relative error of xdot at SAMPLE_STATE, tolerance) for every generated C file;
    the tolerances are those of `tolerances`. A file that is missing (or whose header is) is not
    compiled: its error is None."""
    rows = []
    for group in all_groups(flavours=("baked", "param")):   # the firmware's files hold no xdot
        reference = load_plant(params.path, group.model).xdot(SAMPLE_STATE, SAMPLE_TORQUES)
        for rel, language in group.files().items():
            if language is NUMPY or not rel.endswith(".c"):
                continue
            tolerance = FLOAT32_RTOL if language is C_FLOAT32 else DOUBLE_RTOL
            source = out_dir / rel
            if not (source.is_file() and source.with_suffix(".h").is_file()):
                rows.append((rel, None, tolerance))
                continue
            library = build_and_load(source, build_dir)
            extra = (params.vector(),) if library.with_params else ()
            (value,) = library.call("xdot", SAMPLE_STATE, SAMPLE_TORQUES, *extra)
            rows.append((rel, relative_error(value, reference), tolerance))
    return rows


def upright_linearization(params: PhysicalParams, model: str) -> control.StateSpace:
    """xdot = A x + B u about UPRIGHT_STATE, all states measured."""
    A, B = load_plant(params.path, model).linearization(UPRIGHT_STATE, UPRIGHT_TORQUES)
    return control.ss(A, B, np.eye(8), np.zeros((8, 2)))


def _poles_text(poles: np.ndarray) -> str:
    nonzero = sorted((p for p in poles if abs(p) > 1e-9), key=lambda p: (p.real, p.imag))
    zeros = len(poles) - len(nonzero)
    parts = [f"{p.real:+.4g}" if abs(p.imag) < 1e-12 else f"{p.real:+.4g}{p.imag:+.4g}j" for p in nonzero]
    return ", ".join(parts + ([f"0 (x{zeros})"] if zeros else []))


def main_job_summary(params: PhysicalParams, build_dir: Path, out_dir: Path = DEFAULT_OUT_DIR,
                     control_settings: ControlSettings | None = None) -> tuple[str, bool]:
    """The summary `make` prints (one screen), and whether it passed: generated/ is current for
    these parameter values and every C file agreed with the NumPy code within tolerance; with
    `control_settings`, whether its [lqr] gains are the design for this vehicle (said, not failed:
    ``make`` rewrites them before the summary)."""
    lines = [f"twip: parameters {params.path} (values sha256 {params.values_sha256[:12]}...)", ""]
    stale = [f"{group.model}/{group.flavour}" for group in all_groups()
             if stale_files(group, params, out_dir)]
    mismatches = baked_value_mismatches(params, out_dir)
    lines.append(f"generated/: {'STALE: ' + ', '.join(stale) if stale else 'current for these inputs'}")
    lines += [f"  {line}" for line in mismatches]
    if control_settings is not None:
        from .lqr import DESIGN_RTOL, stale_gains

        _, gap = stale_gains(params, control_settings)
        lines.append(f"[lqr] gains of {control_settings.path.name}: " + (
            "the design for these parameters and weights" if gap <= DESIGN_RTOL else
            f"STALE (relative gap {gap:.2g}): run `twip lqr --write` (make does)"))
    lines += ["", "generated C (host gcc, -Wall -Wextra -Werror) against generated NumPy, xdot at",
              f"x = {SAMPLE_STATE.tolist()}, u = {SAMPLE_TORQUES.tolist()}:"]
    failures = 0
    for rel, error, tolerance in c_agreement(params, build_dir, out_dir):
        ok = error is not None and error <= tolerance
        failures += not ok
        measured = "missing (it or its header)" if error is None else f"relative error {error:.1e} (<= {tolerance:.0e})"
        lines.append(f"  {'ok  ' if ok else 'FAIL'} {rel:38s} {measured}")
    lines += ["", "upright equilibrium (x = 0, u = 0), poles of the linearization (python-control):"]
    for model in MODEL_NAMES:
        system = upright_linearization(params, model)
        rank = np.linalg.matrix_rank(control.ctrb(system.A, system.B))
        velocity = list(VELOCITY_SUBSYSTEM)
        sub_rank = np.linalg.matrix_rank(control.ctrb(system.A[np.ix_(velocity, velocity)],
                                                      system.B[velocity, :]))
        unstable = max(p.real for p in system.poles())
        lines.append(f"  {model:8s} {_poles_text(system.poles())}")
        lines.append(f"  {'':8s} largest real part {unstable:.4g} 1/s; controllability rank {rank}/8, "
                     f"of (omega, v, theta, theta_dot) {sub_rank}/4")
    lines += ["  (at rest y, and x against x_v, are reached only by turning, which a linearization",
              "   does not see; the inner loop's subsystems (7)-(9) are the 4-state block)"]
    if failures:
        lines.append(f"\n{failures} generated C file(s) disagree with the NumPy code beyond tolerance")
    if stale:
        lines.append(f"\ngenerated/ is stale for {params.path}: run `make generate` (or `twip generate`)")
    return "\n".join(lines) + "\n", failures == 0 and not stale
