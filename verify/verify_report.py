"""`twip verify`: every check, one report (build/verify/report.md, report.json, plots).

The checks, in report order: the model (paper-diff), the linearization with python-control, the
LQR baseline's design, the motors' envelope, the discrete inner loop, Theorems 1-2, the
hierarchical surface, Theorems 3-4, Theorem 5, DMLF, and the region of attraction (beyond the
paper). Each check says what it can detect (`twip.verify.check.KINDS`): a conclusion a run or a
model can contradict, a theorem's hypothesis, or an implementation check (the code against its own
equations). The report's head gives the sha256 of the parameter, gain and scenario files (and the
parameter values' hash, what generated code depends on).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..figures import save, subplots
from ..simulation.batch import make_backend
from . import (
    adaptive,
    backstepping,
    hierarchical,
    inner_loop,
    iosys,
    lqr,
    motor_envelope,
    region_of_attraction,
    sensor_runs,
    super_twisting,
)
from .check import KINDS, Check
from .proofs.report import proofs_checks
from .verify_runs import VerifyInputs, simulate_all


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def model_check(inputs: VerifyInputs) -> Check:
    """The paper-diff as a section: informative (the differences are findings, not failures),
    failing only if the printed eq. (3) and the derivation could not be compared."""
    from .paper_diff import compare, report

    rows = compare(inputs.params)
    differing = [r.term for r in rows if not r.agrees]
    return Check("model", "The model: the paper's printed equations against the derivation", True,
                 f"{len(rows) - len(differing)} of {len(rows)} printed terms agree; differ: {', '.join(differing)}",
                 ["The full term-by-term report (`twip paper-diff`) follows, one heading level down.", ""]
                 + ["#" + line if line.startswith("#") else line for line in report(inputs.params, rows).splitlines()],
                 {"terms": len(rows), "differing": differing}, kind="finding")


def static_checks(inputs: VerifyInputs) -> list[Check]:
    """Every check that needs no simulation (a second or two)."""
    return [iosys.linearization_check(inputs.params.vector()), lqr.lqr_check(inputs.params, inputs.control),
            super_twisting.gain_check(inputs), hierarchical.zero_dynamics_check(inputs),
            hierarchical.psi_check(inputs), backstepping.theorem5_symbolic_check(),
            backstepping.dmlf_gain_check(inputs), backstepping.dmlf_symbolic_check()]


def run_checks(inputs: VerifyInputs, runs) -> list[Check]:
    """Every check along the runs of `simulate_all`."""
    return [motor_envelope.envelope_check(inputs, runs), super_twisting.runs_check(inputs, runs),
            adaptive.adaptive_check(inputs, runs), adaptive.implementation_check(inputs, runs),
            backstepping.theorem5_runs_check(inputs, runs), backstepping.dmlf_runs_check(inputs, runs)]


_ORDER = ("model", "linearization", "lqr-baseline", "motor-envelope", "sensor-runs", "inner-loop-discrete",
          "super-twisting-gains", "super-twisting-runs", "hierarchical-zero-dynamics", "hierarchical-psi",
          "theorem-3-4-runs", "adaptive-implementation", "theorem-5-algebra", "theorem-5-runs", "dmlf-gains",
          "dmlf-algebra", "dmlf-runs", "region-of-attraction", "proofs-lqr-region", "proofs-lqr-region-bnb",
          "proofs-theorems-1-2")


def _plot_runs(runs, out: Path, inputs: VerifyInputs) -> list[str]:
    names = []
    fig, axes = subplots(2, 1, figsize=(9, 6), sharex=False)
    for name, vrun in runs.items():
        if vrun.spec.controller == "control_2s_b":
            a = backstepping.backstepping_along(vrun.log, inputs)
            axes[0].plot(a["time"], a["V"], label=name)
            axes[1].plot(vrun.log.time, np.abs(vrun.log.column("e_v")), label=name)
    axes[0].set_ylabel("V of (38)")
    axes[1].set_ylabel("|e_v| [m/s]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.set_xlim(0, 3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, out / "theorem5_V.png", dpi=110)
    names.append("theorem5_V.png")
    return names


def _markdown(inputs: VerifyInputs, checks: list[Check], duration: float | None = None) -> str:
    failed = [c.name for c in checks if not c.passed]
    other = [f"{c.name} ({c.verdict})" for c in checks if c.passed and not c.holds]
    capped = ([f"**The runs are capped at --duration {duration:g} s**: a run checks only what it reached by then, "
               "so a PASS of a run check holds for that long, not for the scenario's whole run.", ""]
              if duration is not None else [])
    lines = ["# twip verify: the paper's stability conditions for this vehicle", "",
             "Generated by `twip verify`; do not edit.", "",
             f"- parameters `{inputs.params.path}`: file sha256 `{file_sha256(inputs.params.path)}`, "
             f"values sha256 `{inputs.params.values_sha256}`",
             f"- gains `{inputs.control.path}`: sha256 `{file_sha256(inputs.control.path)}` "
             f"(rasmc_form {inputs.control.rasmc_form}, {inputs.control.rate_hz:g} Hz)",
             f"- scenarios `{inputs.scenarios.path}`: sha256 `{file_sha256(inputs.scenarios.path)}`", "",
             f"**{len(checks) - len(failed) - len(other)} of {len(checks)} checks pass**"
             + (f"; FAIL: {', '.join(failed)}" if failed else "")
             + (f"; re-checked, and not a pass: {', '.join(other)}" if other else "") + ".", "", *capped,
             "What a check can detect: " + "; ".join(f"*{k}*: {v}" for k, v in KINDS.items()) + ". A PASS of the "
             "run checks says the vehicle as specified stayed up in every run under its motor and limits, and "
             "`sensor-runs` the same with its own sensors and estimators; a model-error probe that fell is "
             "named, with when it left the theorem's hypothesis.", "",
             "| check | kind | verdict | summary |", "|---|---|---|---|"]
    lines += [f"| [{c.name}](#{c.name}) | {c.kind} | {c.verdict} | {c.summary} |" for c in checks]
    for c in checks:
        lines += ["", f"## {c.title} <a id=\"{c.name}\"></a>", "",
                  f"**{c.verdict}** (`{c.name}`, {KINDS[c.kind]}): {c.summary}", ""]
        lines += c.lines + [f"\n![{plot}]({plot})" for plot in c.plots]
    return "\n".join(lines) + "\n"


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return None if not np.isfinite(value) else float(value)
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value


def verify(inputs: VerifyInputs, out: Path, backend: str = "c", build_dir: Path | None = None,
           duration: float | None = None, say: Callable[[str], None] = print,
           roa_samples: int = region_of_attraction.SAMPLES) -> list[Check]:
    """Run every check, write `out`/report.md, report.json and the plots; returns the checks.
    `roa_samples`: samples per family and controller of the region of attraction (its runs are
    the generated NumPy code in batches whatever `backend`, and `duration` does not cap them)."""
    out = Path(out)
    say("verify: static checks (model, python-control linearization, discrete inner loop, gains, surfaces)")
    checks = [model_check(inputs)] + static_checks(inputs)
    runs = simulate_all(inputs, backend, build_dir, duration, report=say)
    say("verify: checks along the runs")
    checks += run_checks(inputs, runs)
    say(f"verify: the vehicle's runs with its sensors ({sensor_runs.ESTIMATORS}, {len(sensor_runs.SEEDS)} seeds, "
        "the vehicle's loop in C)")
    checks.append(sensor_runs.sensor_runs_check(inputs, runs, build_dir))
    say("verify: the discrete inner loops (linearized, and their ultimate sets)")
    checks.append(inner_loop.inner_loop_check(
        inputs, backend=make_backend(backend, "derived", Path(build_dir or region_of_attraction.BUILD_DIR))))
    say(f"verify: region of attraction ({roa_samples} samples per family and controller)")
    checks.append(region_of_attraction.region_check(inputs, out, roa_samples, say=say,
                                                    build_dir=Path(build_dir or region_of_attraction.BUILD_DIR)))
    say("verify: proofs (the shipped certificates re-checked, no solver)")
    checks += proofs_checks(inputs, checks[-1].numbers.get("certificate", {}).get("c"))
    by_name = {c.name: c for c in checks}
    checks = [by_name[n] for n in _ORDER if n in by_name]
    hierarchical.plot_map(inputs, out / "hierarchical_map.png")
    by_name["hierarchical-zero-dynamics"].plots.append("hierarchical_map.png")
    by_name["theorem-5-runs"].plots += _plot_runs(runs, out, inputs)
    write_text(out / "report.md", _markdown(inputs, checks, duration))
    payload = {"inputs": {"params": str(inputs.params.path), "params_sha256": file_sha256(inputs.params.path),
                          "params_values_sha256": inputs.params.values_sha256,
                          "control": str(inputs.control.path), "control_sha256": file_sha256(inputs.control.path),
                          "scenarios": str(inputs.scenarios.path),
                          "scenarios_sha256": file_sha256(inputs.scenarios.path)},
               "checks": [{"name": c.name, "title": c.title, "verdict": c.verdict, "summary": c.summary,
                           "kind": c.kind, "numbers": _jsonable(c.numbers)} for c in checks]}
    write_text(out / "report.json", json.dumps(payload, indent=1) + "\n")
    return checks
