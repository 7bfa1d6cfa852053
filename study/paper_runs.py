"""The simulations of the paper's study (sections 4.1.4 and 5), defined from the scenario file.

`study_runs` lists every run of one model variant: the inner-loop study (Table 2 cases, Figs.
5-8) and the six combinations of Table 5 on the three trajectories (Figs. 10-12, A2-A3).
`run_all` simulates them with a progress line per run and saves each log.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twip.derivation.names import TABLE_5, controller_function
from twip.params import PhysicalParams
from twip.params.settings import ControlSettings, Scenarios
from twip.simulation import Run, RunLog, simulate
from twip.simulation.scenario import constant_reference, initial_state, simulation_settings, trajectory_run


@dataclass(frozen=True)
class StudyRun:
    """One run of the study: `key` names it (and its log file), `group` the figure it feeds."""

    key: str
    group: str
    label: str
    run: Run


def _inner_study(names, params, control, scenarios, cases_form):
    p = np.array(params.vector())
    x0 = initial_state(scenarios)
    r = constant_reference(scenarios.inner_v_d, scenarios.inner_omega_d)
    step_time, masses = scenarios.mass_step_time, scenarios.masses_after_step

    def run(controller, sliding, mass=None, form=None):
        settings = control if form is None else control.with_form(form)
        return Run(controller, r, x0, scenarios.inner_duration, settings.vector(names, sliding), p,
                   mass_step=None if mass is None else (step_time, mass), **simulation_settings(scenarios, params))

    cases = scenarios.cases
    out = [StudyRun(f"fig5/{case}", "fig5", case, run("control_rasmc_direct", cases[case], form=cases_form))
           for case in cases]
    out += [StudyRun(f"fig6/{case}", "fig6", case,
                     run("control_rasmc_direct", cases[case], masses["fig6"], form=cases_form))
            for case in ("case1", "case2") if case in cases]
    for fig in ("fig7", "fig8"):
        out.append(StudyRun(f"{fig}/2-SMC", fig, "2-SMC", run("control_stw_direct", None, masses[fig])))
        out.append(StudyRun(f"{fig}/2-RASMC", fig, "2-RASMC", run("control_rasmc_direct", None, masses[fig])))
    # 2-RASMC exactly as printed (tau = tau_nom + tau_com, eq. (21)), Table 3 gains, no uncertainty
    out.append(StudyRun("printed/2-RASMC", "printed", "2-RASMC as printed",
                        run("control_rasmc_direct", None, form="printed")))
    # ... with the omega loop held at tau_omega = 0 (k_1 = k_2 = 0, and r_hat1 frozen at 0 by a
    # huge gamma_1): the v loop alone, which isolates the sign of psi = alpha g_2 + g_3
    v_loop_only = dict(control.gains["sliding"], k_1=0.0, k_2=0.0, gamma_1=1e300)
    out.append(StudyRun("printed/2-RASMC v loop only", "printed", "2-RASMC as printed, tau_omega = 0",
                        run("control_rasmc_direct", v_loop_only, form="printed")))
    return out


def _trajectory_runs(names, params, control, scenarios):
    k = control.vector(names)
    # Table 6 without its two derivative terms on the velocity errors (see the report's notes)
    k_no_d = k.copy()
    k_no_d[[names.index("kd_omega"), names.index("kd_v")]] = 0.0
    out = []
    for name, trajectory in scenarios.trajectories.items():
        for combination in TABLE_5:
            out.append(StudyRun(f"{name}/{combination}", name, combination,
                                trajectory_run(trajectory, controller_function(combination), k, params, scenarios)))
        if name == "circle":
            out.append(StudyRun("pid-without-d/circle", "pid-without-d", "P-D, kd_omega = kd_v = 0",
                                trajectory_run(trajectory, "control_p_d", k_no_d, params, scenarios)))
    return out


def study_runs(names: tuple[str, ...], params: PhysicalParams, control: ControlSettings,
               scenarios: Scenarios) -> list[StudyRun]:
    """Every run of the study for one model; `names` are the generated module's GAINS."""
    return (_inner_study(names, params, control, scenarios, control.rasmc_form)
            + _trajectory_runs(names, params, control, scenarios))


def run_all(runs: list[StudyRun], backend, log_dir: Path, progress=sys.stderr) -> dict[str, RunLog]:
    """Simulate `runs`, saving each log as ``<log_dir>/<key>.npz``; one progress line per run."""
    logs = {}
    for index, study in enumerate(runs, start=1):
        start = time.perf_counter()
        log = simulate(study.run, backend)
        log.save(Path(log_dir) / f"{study.key}.npz")
        logs[study.key] = log
        outcome = f"diverged at {log.failed_at:.3f} s" if log.failed else "ok"
        if progress is not None:
            print(f"[{index:3d}/{len(runs)}] {backend.model:7s} {study.key:24s} {outcome:22s} "
                  f"{time.perf_counter() - start:5.1f} s", file=progress, flush=True)
    return logs
