"""The `twip` console script: everything make does, without make.

Bad input (an invalid parameter or settings file, an unknown model) prints one line on stderr
naming the file, key and expected value, exits with status 2, and writes nothing.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from . import __version__
from .codegen.flavours import FLAVOURS
from .params.names import BACKENDS, MODEL_NAMES

#: Where `twip generate --params OTHER.toml` writes unless --out says otherwise: generated/ holds
#: the shipped parameter file's values and is committed.
OTHER_PARAMS_OUT = Path("build") / "generated"
#: Where `twip campaign FILE` writes unless --out says otherwise: build/campaigns/<file stem>/.
CAMPAIGNS_OUT = Path("build") / "campaigns"
#: `twip campaign`'s defaults for --connect-timeout and --no-workers-timeout [s]
#: (`twip.campaigns.cluster`'s, repeated here so that the parser does not import dask).
DEFAULT_CONNECT_TIMEOUT = 10.0
DEFAULT_NO_WORKERS_TIMEOUT = 60.0


#: Worker processes a command may start per core this process may use: each imports NumPy, SciPy and the
#: generated code (about 100 MB), and more than a few per core only share the same cores.
MAX_WORKERS_PER_CORE = 4
#: Output options of each command (the campaign's are its own): option, destination, a folder or a file.
OUTPUTS = {
    "generate": (("--out", "out", "folder"),),
    "paper-diff": (("--out", "out", "file"),),
    "summary": (("--out", "out", "file"), ("--build-dir", "build_dir", "folder")),
    "paper": (("--out", "out", "folder"),),
    "verify": (("--out", "out", "folder"), ("--build-dir", "build_dir", "folder")),
    "experiment": (("--out", "out", "folder"), ("--build-dir", "build_dir", "folder")),
    "campaign": (("--out", "out", "folder"), ("--build-dir", "build_dir", "folder")),
}


def _cores() -> int:
    """The cores this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _check_output(option: str, value: str, kind: str) -> None:
    """A one-line `ParamsError` unless `value` can be written as a `kind` ("folder" or "file"): an
    existing one of that kind, or a path whose first existing ancestor is a writable folder."""
    from .params import ParamsError

    path = Path(value)
    if path.exists():
        if (kind == "folder") != path.is_dir():
            what = "a folder" if path.is_dir() else "a file"
            raise ParamsError(f"{option} {value}: expected a {kind} to write, got {what}")
        parent = path if kind == "folder" else path.parent
    else:
        parent = path.parent
        while not parent.exists() and parent != parent.parent:
            parent = parent.parent
    if not parent.is_dir():
        raise ParamsError(f"{option} {value}: cannot write there, {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ParamsError(f"{option} {value}: cannot write there, {parent} is not writable")


def _check_input_folder(option: str, path: Path, what: str) -> None:
    """A one-line `ParamsError` unless `path` is an existing folder (of `what`)."""
    from .params import ParamsError

    if not Path(path).is_dir():
        found = "a file" if Path(path).exists() else "nothing there"
        raise ParamsError(f"{option} {path}: expected a folder of {what}, got {found}")


def _say(line: str):
    print(line, flush=True)


def _derive(args) -> int:
    from .derivation import cache

    for model in dict.fromkeys(args.model or MODEL_NAMES):
        stale = [stage for stage, current in cache.current_stages(model).items() if not current]
        if stale:
            _say(f"deriving    {model}: {', '.join(stale)}")
        start = time.perf_counter()
        cache.ensure_current(model)
        _say(f"{'derived    ' if stale else 'up to date  '}{model} ({time.perf_counter() - start:.1f} s)")
    return 0


def _generate_out(args, params) -> Path:
    from .codegen.generate import DEFAULT_OUT_DIR
    from .params import DEFAULT_PARAMS_PATH

    if args.out:
        return Path(args.out)
    if params.path.resolve() == DEFAULT_PARAMS_PATH.resolve():
        return DEFAULT_OUT_DIR
    out = OTHER_PARAMS_OUT / params.path.stem
    _say(f"twip: {params.path} is not the shipped parameter file: writing to {out}/ "
         "(pass --out generated to replace the committed code)")
    return out


def _generate(args) -> int:
    from .params import load_params

    params = load_params(args.params)  # validate before anything is derived or written
    out = _generate_out(args, params)
    from .codegen.generate import generate

    generate(params, out, models=args.model or MODEL_NAMES, flavours=args.flavour or FLAVOURS, report=_say)
    return 0


def _check(args) -> int:
    from .params import load_params

    params = load_params(args.params)  # validate before the slow imports
    from .codegen.generate import DEFAULT_OUT_DIR
    from .verify.staleness import baked_value_mismatches, stale_generated_files

    committed = Path(args.out) if args.out else DEFAULT_OUT_DIR
    _check_input_folder("--out", committed, "generated code to check")
    for line in baked_value_mismatches(params, committed):
        print(line, file=sys.stderr)
    stale = stale_generated_files(params, committed)
    for rel in stale:
        print(f"stale: {committed / rel}", file=sys.stderr)
    if not stale:
        print(f"{committed}: every generated file is what the current inputs give")
    return 1 if stale else 0


def _paper_diff(args) -> int:
    from .params import load_params

    params = load_params(args.params)  # validate before the slow imports
    from .verify.paper_diff import write_report

    _say("paper-diff: comparing every printed term with the derivation (symbolic)")
    path = write_report(params, Path(args.out))
    _say(f"wrote {path}")
    return 0


def _summary(args) -> int:
    from .params import load_params

    params = load_params(args.params)  # validate before the slow imports
    from .atomic import write_text
    from .codegen.generate import DEFAULT_OUT_DIR
    from .params.control import load_control
    from .verify.summary import main_job_summary

    generated = Path(args.generated) if args.generated else DEFAULT_OUT_DIR
    control = load_control(args.control) if args.control else None
    _check_input_folder("--generated", generated, "the generated code (twip generate writes it)")
    text, agreed = main_job_summary(params, Path(args.build_dir), generated, control)
    if not agreed:
        print(text, end="", file=sys.stderr)
        return 1
    if args.out:
        write_text(Path(args.out), text)
    else:
        print(text, end="")
    return 0


def _require_trajectories(scenarios, names: tuple[str, ...], what: str) -> None:
    """A one-line `ParamsError` unless the scenario file has a trajectory of each of `names`."""
    from .params.settings_table import SettingsTable

    if not set(names) <= set(scenarios.trajectories):
        table = SettingsTable(scenarios.path, {"trajectory": None})
        raise table.error("trajectory", f"expected tables trajectory.{', trajectory.'.join(names)} ({what} runs "
                                        f"each), got {', '.join(scenarios.trajectories)}")


def _scenario_keys(scenarios) -> dict:
    """The keys of the scenario file that messages about a command's runs name (`check_plan`): the
    longest run's duration for a run's control periods, [simulation] substeps for RK4 steps and
    log_period for logged rows."""
    from .params.settings_table import SettingsTable

    simulation = SettingsTable(scenarios.path, {"substeps": scenarios.substeps, "log_period": scenarios.log_period},
                               "simulation")
    durations = {f"trajectory.{name}": t.duration for name, t in scenarios.trajectories.items()}
    durations["inner_study"] = scenarios.inner_duration
    longest = max(durations, key=durations.get)
    return {"periods": (SettingsTable(scenarios.path, {"duration": durations[longest]}, longest), "duration"),
            "rk4_steps": (simulation, "substeps"), "rows": (simulation, "log_period")}


def _paper_plan(params, control, scenarios, models) -> None:
    """A one-line `ParamsError` unless every run of the paper's study (`study_plan`, and the two
    reruns each run of the derived model may call for) and all of them together are within
    `twip.params.run_bounds`."""
    from .params.run_bounds import check_plan, check_scenario_runs, run_size
    from .study.paper_runs import TRAJECTORIES
    from .study.paper_study import study_plan

    _require_trajectories(scenarios, TRAJECTORIES, "the paper's study")
    check_scenario_runs(scenarios, control)
    runs = []
    for study in study_plan(params, control, scenarios, models):
        run = study.run
        size = (study.key, run_size(run.duration, run.dt, run.substeps, run.log_period))
        runs += [size] * (3 if study.key.startswith("derived/") and "/alt/" not in study.key else 1)
    check_plan(runs, _scenario_keys(scenarios), "the paper's study")


def _paper(args) -> int:
    from .params import load_params
    from .params.control import load_control
    from .params.scenarios import load_scenarios

    params, control = load_params(args.params), load_control(args.control)
    scenarios = load_scenarios(args.scenarios)  # all inputs validated before anything runs
    models = args.model or MODEL_NAMES
    _paper_plan(params, control, scenarios, models)
    from .study.paper_study import run_paper_study

    path = run_paper_study(params, control, scenarios, Path(args.out), args.backend, models)
    _say(f"wrote {path}")
    return 0


def _verify_plan(inputs, duration: float | None) -> None:
    """A one-line `ParamsError` unless every run of `twip verify` (its runs logged every control
    period, capped at `duration`; the region of attraction's samples) and all of them together are
    within `twip.params.run_bounds`."""
    from .params import ParamsError
    from .params.run_bounds import check_plan, check_scenario_runs, run_size
    from .params.settings_table import SettingsTable
    from .verify import region_of_attraction as roa
    from .verify import super_twisting
    from .verify.verify_runs import build_run, run_specs

    specs = run_specs()
    used = tuple(dict.fromkeys([s.trajectory for s in specs if s.trajectory is not None] + [roa.TRAJECTORY]))
    _require_trajectories(inputs.scenarios, used, "twip verify")
    check_scenario_runs(inputs.scenarios, inputs.control)
    check_scenario_runs(inputs.scenarios, inputs.control, inputs.control.dt, duration,
                        "(twip verify logs every control period; --duration caps its runs)")
    # The checks leave out the start of each run and a window about its mass step (at half a short
    # run): a run shorter than four such stretches leaves a check nothing to look at.
    dt = inputs.control.dt
    shortest = 4 * (super_twisting.EXCLUDED_AFTER_EVENT + super_twisting.RATE_WINDOW_PERIODS * dt)
    why = (f"at least {shortest:g} s, four times the {super_twisting.EXCLUDED_AFTER_EVENT:g} s and "
           f"{super_twisting.RATE_WINDOW_PERIODS} control periods each check of twip verify leaves out")
    if duration is not None and duration < shortest:
        raise ParamsError(f"--duration: expected {why}, got {duration:g}")
    lengths = {f"trajectory.{name}": inputs.scenarios.trajectories[name].duration for name in used}
    lengths["inner_study"] = inputs.scenarios.inner_duration
    for key, length in lengths.items():
        if length < shortest:
            raise SettingsTable(inputs.scenarios.path, {"duration": length}, key).error(
                "duration", f"expected {why}, got {length:g}")
    runs = [(spec.name, run_size(r.duration, r.dt, r.substeps, r.log_period))
            for spec, r in ((spec, build_run(spec, inputs, duration)) for spec in specs)]
    substeps = inputs.scenarios.substeps
    for family in roa.families(1.0):
        length = roa.DURATIONS[family.loop]
        runs += [(f"region of attraction/{family.name}", run_size(length, dt, substeps, length))] * (
            roa.SAMPLES * len(family.controllers))
    check_plan(runs, _scenario_keys(inputs.scenarios), "twip verify")


def _verify(args) -> int:
    from .params import ParamsError, load_params
    from .params.control import load_control
    from .params.scenarios import load_scenarios

    params, control = load_params(args.params), load_control(args.control)
    scenarios = load_scenarios(args.scenarios)  # all inputs validated before anything runs
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration >= control.dt):
        raise ParamsError(f"--duration: expected a finite number of seconds >= the control period {control.dt:g} s "
                          f"(controller.rate_hz of {control.path.name}), got {args.duration:g}")
    from .verify.verify_runs import VerifyInputs

    inputs = VerifyInputs(params, control, scenarios)
    _verify_plan(inputs, args.duration)
    from .verify.verify_report import verify

    checks = verify(inputs, Path(args.out), args.backend,
                    Path(args.build_dir), args.duration, say=_say)
    failed = [c for c in checks if not c.passed]
    for check in failed:
        print(f"twip verify: FAIL {check.name}: {check.summary}", file=sys.stderr)
    other = [f"{c.name} {c.verdict}" for c in checks if c.passed and not c.holds]
    _say(f"verify: {len(checks) - len(failed) - len(other)} of {len(checks)} checks pass"
         + (f" on runs capped at --duration {args.duration:g} s" if args.duration is not None else "")
         + (f" ({len(other)} re-checked and not a pass: {'; '.join(other)})" if other else "")
         + f"; wrote {Path(args.out) / 'report.md'}")
    return 1 if failed else 0


def _lqr(args) -> int:
    from .params import load_params
    from .params.control import load_control

    params, control = load_params(args.params), load_control(args.control)  # validate before python-control loads
    from .verify.lqr import design_for, toml_section, write_design

    if args.write:
        written = write_design(params, control)
        _say(f"lqr: {'rewrote' if written else 'up to date:'} the [lqr] gains of {control.path} "
             f"(the design for {params.path.name} and its weights)")
        return 0
    gains, eigenvalues = design_for(params, control)
    radius = max(float(abs(z).max()) for z in eigenvalues.values())
    print(f"# [lqr] gains for {params.path.name} and the weights of {control.path.name} "
          f"(discrete LQR at {control.rate_hz:g} Hz; closed-loop spectral radius {radius:.6f})")
    print(toml_section(gains))
    return 0


def _campaign(args) -> int:
    from .campaigns.spec import load_campaign
    from .params import ParamsError

    campaign = load_campaign(args.file)  # validated, with its settings files, before a cluster starts
    if args.workers is not None and args.workers < 1:
        raise ParamsError(f"--workers: expected an integer >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler is not None:
        raise ParamsError(f"--workers: only for the LocalCluster this command starts; the cluster at "
                          f"--scheduler has its own workers, got --workers {args.workers}")
    from .campaigns import SYNCHRONOUS
    from .campaigns.cluster import check_timeout, security_for, tls_security

    tls = {"--tls-ca-file": args.tls_ca_file, "--tls-cert": args.tls_cert, "--tls-key": args.tls_key}
    if any(tls.values()) and not all(tls.values()):
        raise ParamsError(f"{', '.join(tls)}: expected all three (the cluster's CA, this client's certificate and "
                          f"its key), got only {', '.join(option for option, path in tls.items() if path)}")
    if any(tls.values()) and args.scheduler in (None, SYNCHRONOUS):
        raise ParamsError(f"{', '.join(tls)}: only with a --scheduler tls://HOST:PORT (the LocalCluster "
                          "listens on 127.0.0.1 and --scheduler synchronous on nothing)")
    check_timeout("--connect-timeout", args.connect_timeout)
    check_timeout("--no-workers-timeout", args.no_workers_timeout)
    security = None
    if args.scheduler not in (None, SYNCHRONOUS):
        security = security_for(args.scheduler, tls_security(*tls.values()) if all(tls.values()) else None)
    from .campaigns import SimulationEngine, run_campaign
    from .campaigns.errors import CampaignError

    out = Path(args.out) if args.out else CAMPAIGNS_OUT / Path(args.file).stem
    if security is not None or args.scheduler not in (None, SYNCHRONOUS):
        # an unreachable or foreign scheduler is bad input: one line before the campaign says anything
        from .campaigns.cluster import connect
        try:
            with connect(args.scheduler, security, args.connect_timeout):
                pass
        except CampaignError as exc:
            print(f"twip: error: --scheduler: {exc}", file=sys.stderr)
            return 2
    try:
        result = run_campaign(campaign, out, SimulationEngine(args.backend, Path(args.build_dir)),
                              scheduler=args.scheduler, workers=args.workers, logs=args.logs, security=security,
                              connect_timeout=args.connect_timeout, no_workers_timeout=args.no_workers_timeout)
    except CampaignError as exc:
        print(f"twip: error: campaign {campaign.name}: {exc}", file=sys.stderr)
        return 1
    wall = (f"This call: {result.executed} runs in {result.seconds:.1f} s wall on {result.workers} workers, "
            f"{result.resumed} resumed." if result.executed else
            f"This call: nothing to run, all {result.resumed} runs resumed ({result.seconds:.1f} s).")
    from .campaigns import write_report  # matplotlib and scipy.stats: imported once there is a table

    report = write_report(campaign, result.table, out, result.engine, result.version, wall)
    ok = sum(not failed for failed in result.table.column("failed").to_pylist())
    _say(f"campaign {campaign.name}: {ok} of {result.table.num_rows} runs succeeded; {wall[len('This call: '):]} "
         f"Wrote {result.path} and {report}")
    return 0


def _experiment(args) -> int:
    from .params import ParamsError
    from .params.experiment import load_experiment

    settings = load_experiment(args.experiment)  # with the files it names, validated before anything runs
    most = MAX_WORKERS_PER_CORE * _cores()
    if not 1 <= args.workers <= most:
        raise ParamsError(f"--workers: expected an integer in [1, {most}] ({MAX_WORKERS_PER_CORE} per core of "
                          f"this machine), got {args.workers}")
    elf = None if args.pil_elf is None else Path(args.pil_elf)
    if elf is not None and not elf.is_file():
        raise ParamsError(f"--pil-elf {elf}: no such file (make firmware builds build/firmware/twip-pil.elf)")
    if elf is not None:
        from .simulation.mcu.pil import loop_elf_problem

        problem = loop_elf_problem(elf)
        if problem:
            raise ParamsError(f"--pil-elf {elf}: {problem}; expected build/firmware/twip-pil.elf (make firmware)")
    from .experiment.experiment_runner import run_experiment

    path = run_experiment(settings, Path(args.out), args.backend, Path(args.build_dir), args.short, say=_say,
                          pil_elf=elf, workers=args.workers)
    _say(f"wrote {path}")
    return 0


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``twip`` command and its subcommands."""
    top = argparse.ArgumentParser(prog="twip", description=__doc__.splitlines()[0])
    top.add_argument("--version", action="version", version=f"twip {__version__}")
    commands = top.add_subparsers(dest="command", required=True, metavar="COMMAND")
    models = ", ".join(MODEL_NAMES)

    def with_params(p):
        p.add_argument("--params", metavar="PATH",
                       help="parameter file (default: the shipped params/twip.toml)")
        return p

    def with_models(p):
        p.add_argument("--model", action="append", choices=MODEL_NAMES,
                       help=f"model variant; repeat for several, a repeated value counts once (default: {models})")
        return p

    def with_backend(p):
        p.add_argument("--backend", choices=BACKENDS, default="c",
                       help="the generated C with each run in one C call (c; a run with an observer, or with "
                            "another model's controllers, is stepped from Python), the generated C stepped from "
                            "Python (c-step), or the generated NumPy code (numpy, no compiler needed) "
                            "(default: %(default)s)")
        return p

    p = with_models(commands.add_parser("derive", help="run the symbolic derivation unless its cache is current"))
    p.set_defaults(run=_derive)

    p = with_models(with_params(commands.add_parser(
        "generate", help="regenerate the stale generated files (C double, C float32, NumPy; the firmware's C; "
                         "the interval NumPy)")))
    p.add_argument("--flavour", action="append", choices=FLAVOURS,
                   help="baked (values compiled in), param (run-time vector p), firmware (the MCU's float32 "
                        "laws, one file per controller) or interval (the param flavour in interval arithmetic, "
                        "NumPy, for the proofs); repeat for several, a repeated value counts once "
                        f"(default: {', '.join(FLAVOURS)})")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default: generated/ for the shipped parameter file, "
                        f"{OTHER_PARAMS_OUT}/<file stem>/ for any other)")
    p.set_defaults(run=_generate)

    p = with_params(commands.add_parser("check", help="exit 1 if generated/ differs from a fresh generation"))
    p.add_argument("--out", metavar="DIR", help="folder to check (default: generated/)")
    p.set_defaults(run=_check)

    p = with_params(commands.add_parser("paper-diff", help="report where the paper's printed model differs"))
    p.add_argument("--out", metavar="PATH", default="build/paper-diff.md",
                   help="report file (default: %(default)s)")
    p.set_defaults(run=_paper_diff)

    p = with_params(commands.add_parser("summary", help="compile the generated C, compare with Python, summarise"))
    p.add_argument("--build-dir", metavar="DIR", default="build/host",
                   help="where the C is compiled (default: %(default)s)")
    p.add_argument("--generated", metavar="DIR", help="folder of generated code (default: generated/)")
    p.add_argument("--control", metavar="PATH", help="also say whether this control file's [lqr] gains are the "
                   "design for the parameter file (default: not checked)")
    p.add_argument("--out", metavar="PATH", help="write the summary to this file instead of printing it "
                   "(a failing summary is printed on stderr and not written; default: print)")
    p.set_defaults(run=_summary)

    p = with_models(with_params(commands.add_parser(
        "paper", help="simulate the paper's study; Table 7, figures, report")))
    p.add_argument("--control", metavar="PATH", help="controller gains (default: the shipped params/control.toml)")
    p.add_argument("--scenarios", metavar="PATH", help="scenarios (default: the shipped params/scenarios.toml)")
    p.add_argument("--out", metavar="DIR", default="build/paper", help="output folder (default: %(default)s)")
    with_backend(p)
    p.set_defaults(run=_paper)

    p = with_params(commands.add_parser(
        "lqr", help="design the LQR baseline's gains for these files; print the [lqr] lines, or --write them"))
    p.add_argument("--control", metavar="PATH", help="controller gains and LQR weights (default: the shipped "
                   "params/control.toml)")
    p.add_argument("--write", action="store_true",
                   help="rewrite the [lqr] gains of the control file in place when they are not the design "
                        "(comments kept; what make runs after a parameter change) instead of printing them")
    p.set_defaults(run=_lqr)

    p = with_params(commands.add_parser(
        "verify", help="check the paper's stability conditions for these files; report, exit 1 on a FAIL"))
    p.add_argument("--control", metavar="PATH", help="controller gains (default: the shipped params/control.toml)")
    p.add_argument("--scenarios", metavar="PATH", help="scenarios (default: the shipped params/scenarios.toml)")
    p.add_argument("--out", metavar="DIR", default="build/verify", help="output folder (default: %(default)s)")
    with_backend(p)
    p.add_argument("--build-dir", metavar="DIR", default="build/host",
                   help="where the C is compiled (default: %(default)s)")
    p.add_argument("--duration", metavar="SECONDS", type=float,
                   help="cap every run at this many seconds (default: the scenario file's durations)")
    p.set_defaults(run=_verify)

    p = commands.add_parser("campaign", help="run a Monte Carlo campaign file on dask.distributed; table, report")
    p.add_argument("file", metavar="FILE", help="campaign file (TOML; see campaigns/examples/)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="use the dask.distributed cluster of this scheduler: tls://host:8786 with the --tls options "
                        "(mutual TLS: across machines), tcp://host:8786 (no authentication: localhost or a trusted "
                        "network only), or 'synchronous' for this process alone (default: a LocalCluster of this "
                        "machine's cores)")
    p.add_argument("--tls-ca-file", metavar="PEM", help="the cluster's CA certificate (with --tls-cert and --tls-key; "
                   "default for a tls:// scheduler: dask's configuration, distributed.comm.tls.*)")
    p.add_argument("--tls-cert", metavar="PEM", help="this client's certificate, signed by that CA")
    p.add_argument("--tls-key", metavar="PEM", help="this client's private key")
    p.add_argument("--connect-timeout", metavar="SECONDS", type=float, default=DEFAULT_CONNECT_TIMEOUT,
                   help="give up on a scheduler that does not answer within this time (default: %(default)g)")
    p.add_argument("--no-workers-timeout", metavar="SECONDS", type=float, default=DEFAULT_NO_WORKERS_TIMEOUT,
                   help="stop when no worker has been connected to the cluster for this long (every worker died, "
                        "or none was started; default: %(default)g)")
    p.add_argument("--workers", metavar="N", type=int,
                   help="worker processes of the LocalCluster (default: the cores this process may use)")
    p.add_argument("--out", metavar="DIR", help=f"output folder; its finished runs are not run again, and one "
                   f"campaign at a time runs in it (default: {CAMPAIGNS_OUT}/<file stem>)")
    p.add_argument("--logs", action="store_true",
                   help="also keep every run's full log, <out>/logs/<run>.npz (default: the table only)")
    with_backend(p)
    p.add_argument("--build-dir", metavar="DIR", default="build/host",
                   help="where the C is compiled (default: %(default)s)")
    p.set_defaults(run=_campaign)

    p = commands.add_parser("experiment", help="section 6's indoor experiment in simulation: Fig. 15, the "
                            "paper's figures beside ours per estimator set, r_hat under noise; report")
    p.add_argument("--experiment", metavar="PATH",
                   help="experiment file (default: the shipped params/experiment.toml)")
    p.add_argument("--out", metavar="DIR", default="build/experiment", help="output folder (default: %(default)s)")
    p.add_argument("--short", action="store_true",
                   help="cap the circle's runs at 5 s and the r_hat runs at 20 s (a quick look; default: the "
                        "file's durations)")
    with_backend(p)
    p.add_argument("--build-dir", metavar="DIR", default="build/host",
                   help="where the C is compiled (default: %(default)s)")
    p.add_argument("--pil-elf", metavar="ELF",
                   help="also run each set once with controller and estimators on the emulated Cortex-M4F "
                        "(make firmware's build/firmware/twip-pil.elf; default: none)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="processes to spread the runs over (default: %(default)s)")
    p.set_defaults(run=_experiment)
    return top


def main(argv=None) -> int:
    """Run the command of `argv` (default: the process's arguments); its exit status, 2 for bad input."""
    args = parser().parse_args(argv)
    from .params import ParamsError

    try:
        for option, dest, kind in OUTPUTS.get(args.command, ()):
            if getattr(args, dest, None) is not None:
                _check_output(option, getattr(args, dest), kind)
        return args.run(args)
    except ParamsError as exc:
        print(f"twip: error: {exc}", file=sys.stderr)
        return 2
