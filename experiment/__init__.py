"""Section 6 of the paper, the indoor experiment, in simulation (`twip experiment`, `make experiment`).

2S-B with the section 6 gains on the circle of radius 1 m, the controller fed by each estimator set
instead of the true state, the actuator limits on; Fig. 15's panels and the figures section 6 reports
beside ours, with the noise floor; r_hat of (27)/(31) over a long noisy run under each remedy.

The pieces: `load_experiment` (``params/experiment.toml``), `twip.experiment.experiment_runs` (the runs),
`twip.experiment.metrics` (the figures and their frame), `twip.experiment.figures` (Fig. 15),
`twip.experiment.experiment_report`, and `run_experiment`, the whole of it.

Examples
--------
>>> from twip.experiment import load_experiment, run_experiment
>>> run_experiment(load_experiment(), "build/experiment", short=True)   # doctest: +SKIP
"""

from ..params.experiment import ExperimentSettings, load_experiment


def __getattr__(name: str):
    """`run_experiment` is imported at first use (it imports matplotlib and the simulator), so that reading
    an experiment file stays quick."""
    if name == "run_experiment":
        from .experiment_runner import run_experiment

        return run_experiment
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ExperimentSettings", "load_experiment", "run_experiment"]
