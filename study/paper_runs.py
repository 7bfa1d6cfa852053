"""The simulations of the paper's study (sections 4.1.4 and 5), defined from the scenario file.

`paper_runs` lists the runs of one model variant that the paper describes: the inner-loop study
(Table 2 cases, Figs. 5-8, and the printed 2-RASMC) and the six combinations of Table 5 on the three
trajectories (Figs. 10-12, A2-A3), with the LQR baseline's two (L-D, L-B) beside them in Table 7.
`twin` gives a run's twin, the same run with a change that should not matter (the noise floor of
every comparison is the spread between a run and its twin).

Keys name a run within its model (``fig5/case1``, ``circle/2S-B``, ``twin/fig7/2-SMC``);
`study_run` prefixes the model (``derived/circle/2S-B``). The logs of the paper's runs are saved at
``<model>/runs/<key>.npz`` (the others' outcomes are in the study's runs.csv: saving every log would
cost a tenth of the batch).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..params import PhysicalParams
from ..params.control import ControlSettings
from ..params.names import BASELINES, TABLE_5, Gain, controller_function
from ..params.scenarios import Scenarios
from ..simulation import Run
from ..simulation.batch import BatchRun
from ..simulation.scenarios.scenario_runs import constant_reference, initial_state, simulation_settings, trajectory_run

TRAJECTORIES = ("circle", "trifolium", "hexagon")
#: The paper's combinations (Table 5), and with them the LQR baseline's (beyond the paper).
PAPER_COMBINATIONS = tuple(TABLE_5)
COMBINATIONS = PAPER_COMBINATIONS + tuple(BASELINES)


def study_run(model: str, key: str, run: Run, backend: str | None = None, label: str = "",
              save: bool = False) -> BatchRun:
    """A run of `model`'s study: batch key ``<model>/<key>``; with `save` its log goes to
    ``<model>/runs/<key>.npz``; `backend` defaults to the model itself (its plant and its controllers)."""
    return BatchRun(f"{model}/{key}", run, backend or model, label or key.rsplit("/", 1)[-1],
                    f"{model}/runs/{key}" if save else "")


def model_key(study: BatchRun) -> tuple[str, str]:
    """(model, key within the model) of a batch key."""
    model, key = study.key.split("/", 1)
    return model, key


def inner_run(controller: str, gains: np.ndarray, params: PhysicalParams, scenarios: Scenarios,
              duration: float | None = None, mass_step=None) -> Run:
    """A run of the inner-loop study (4.1.4): constant v_d, omega_d from rest at theta(0)."""
    return Run(controller, constant_reference(scenarios.inner_v_d, scenarios.inner_omega_d),
               initial_state(scenarios), scenarios.inner_duration if duration is None else duration, gains,
               np.array(params.vector()), mass_step=mass_step, **simulation_settings(scenarios, params))


def v_loop_only(control: ControlSettings) -> dict:
    """Table 3 with the omega loop held at tau_omega = 0: k_1 = k_2 = 0, and r_hat1 frozen at 0 by a
    huge gamma_1 (the v loop alone, which isolates the sign of psi = alpha g_2 + g_3)."""
    return dict(control.gains["sliding"], k_1=0.0, k_2=0.0, gamma_1=1e300)


def _inner_study(model, params, control, scenarios):
    step_time, masses = scenarios.mass_step_time, scenarios.masses_after_step

    def run(controller, sliding=None, mass=None, form=None):
        settings = control if form is None else control.with_form(form)
        return inner_run(controller, settings.vector(sliding=sliding), params, scenarios,
                         mass_step=None if mass is None else (step_time, mass))

    cases = scenarios.cases
    out = [study_run(model, f"fig5/{case}", run("control_rasmc_direct", cases[case])) for case in cases]
    out += [study_run(model, f"fig6/{case}", run("control_rasmc_direct", cases[case], masses["fig6"]))
            for case in ("case1", "case2") if case in cases]
    for fig in ("fig7", "fig8"):
        out.append(study_run(model, f"{fig}/2-SMC", run("control_stw_direct", None, masses[fig])))
        out.append(study_run(model, f"{fig}/2-RASMC", run("control_rasmc_direct", None, masses[fig])))
    # the compared runs of Figs. 6-8 without the step: what the step adds is measured against them
    out.append(study_run(model, "nominal/2-SMC", run("control_stw_direct")))
    out.append(study_run(model, "nominal/2-RASMC", run("control_rasmc_direct")))
    out += [study_run(model, f"nominal/{case}", run("control_rasmc_direct", cases[case]))
            for case in ("case1", "case2") if case in cases]
    # 2-RASMC exactly as printed (tau = tau_nom + tau_com, eq. (21)), Table 3 gains, no uncertainty
    out.append(study_run(model, "printed/2-RASMC", run("control_rasmc_direct", form="printed"),
                         label="2-RASMC as printed"))
    out.append(study_run(model, "printed/2-RASMC v loop only",
                         run("control_rasmc_direct", v_loop_only(control), form="printed"),
                         label="2-RASMC as printed, tau_omega = 0"))
    return out


def _trajectory_runs(model, params, control, scenarios):
    k = control.vector()
    return [study_run(model, f"{name}/{combination}",
                      trajectory_run(trajectory, controller_function(combination), k, params, scenarios))
            for name, trajectory in scenarios.trajectories.items() for combination in COMBINATIONS]


def paper_runs(model: str, params: PhysicalParams, control: ControlSettings, scenarios: Scenarios) -> list[BatchRun]:
    """Every run of the paper's study for one model, each saving its log."""
    runs = _inner_study(model, params, control, scenarios) + _trajectory_runs(model, params, control, scenarios)
    return [dataclasses.replace(study, path=f"{model}/runs/{model_key(study)[1]}") for study in runs]


def twin(study: BatchRun) -> BatchRun:
    """The run with a change that should not matter, keyed ``<model>/twin/<key>``: a mass step half a
    control period later (the plant takes it at the next control instant, one period later), else
    the plant integrated in twice as many RK4 steps."""
    run = study.run
    if run.mass_step is not None:
        dt = float(run.gains[_gain_index("dt")])
        changed = dataclasses.replace(run, mass_step=(run.mass_step[0] + dt / 2, run.mass_step[1]))
    else:
        changed = dataclasses.replace(run, substeps=2 * run.substeps)
    model, key = model_key(study)
    return study_run(model, f"twin/{key}", changed, study.model, study.label)


def _gain_index(name: str) -> int:

    return Gain[name]
