"""The `twip` console script: everything make does, without make.

Bad input (an invalid parameter file, an unknown model) prints one line on stderr naming the file,
key and expected value, exits with status 2, and writes nothing.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

MODELS = ("derived", "paper")
FLAVOURS = ("baked", "param")


def _derive(args) -> int:
    from twip.derivation import ensure_current

    for model in args.model or MODELS:
        ran = ensure_current(model)
        print(f"{'derived  ' if ran else 'up to date'} {model}")
    return 0


def _generate(args) -> int:
    from twip.codegen import generate
    from twip.codegen.generate import DEFAULT_OUT_DIR
    from twip.params import load_params

    params = load_params(args.params)  # validate before anything is derived or written
    generate(params, Path(args.out) if args.out else DEFAULT_OUT_DIR,
             models=args.model or MODELS, flavours=args.flavour or FLAVOURS)
    return 0


def _check(args) -> int:
    from twip.codegen.generate import DEFAULT_OUT_DIR
    from twip.params import load_params
    from twip.verify.staleness import stale_generated_files

    committed = Path(args.out) if args.out else DEFAULT_OUT_DIR
    stale = stale_generated_files(load_params(args.params), committed)
    for rel in stale:
        print(f"stale: {committed / rel}", file=sys.stderr)
    if not stale:
        print(f"{committed}: every generated file is what the current inputs give")
    return 1 if stale else 0


def _paper_diff(args) -> int:
    from twip.params import load_params
    from twip.verify.paper_diff import write_report

    path = write_report(load_params(args.params), Path(args.out))
    print(f"wrote {path}")
    return 0


def _summary(args) -> int:
    from twip.params import load_params
    from twip.verify.summary import main_job_summary

    text, agreed = main_job_summary(load_params(args.params), Path(args.build_dir))
    if not agreed:
        print(text, end="", file=sys.stderr)
        return 1
    if args.out:
        from twip.derivation.files import write_atomically

        write_atomically(Path(args.out), text)
    else:
        print(text, end="")
    return 0


def _paper(args) -> int:
    from twip.params import load_params
    from twip.params.settings import load_control, load_scenarios
    from twip.verify.paper_study import run_paper_study

    params, control = load_params(args.params), load_control(args.control)
    scenarios = load_scenarios(args.scenarios)  # all inputs validated before anything runs
    path = run_paper_study(params, control, scenarios, Path(args.out), args.backend, args.model or MODELS)
    print(f"wrote {path}")
    return 0


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="twip", description=__doc__.splitlines()[0])
    commands = top.add_subparsers(dest="command", required=True)

    def with_params(p):
        p.add_argument("--params", metavar="PATH", help="parameter file (default: the shipped params/twip.toml)")
        return p

    p = commands.add_parser("derive", help="run the symbolic derivation unless its cache is current")
    p.add_argument("--model", action="append", choices=MODELS)
    p.set_defaults(run=_derive)

    p = with_params(commands.add_parser("generate", help="regenerate stale files of generated/"))
    p.add_argument("--model", action="append", choices=MODELS)
    p.add_argument("--flavour", action="append", choices=FLAVOURS)
    p.add_argument("--out", metavar="DIR", help="output folder (default: generated/ of the checkout)")
    p.set_defaults(run=_generate)

    p = with_params(commands.add_parser("check", help="fail if generated/ differs from a fresh generation"))
    p.add_argument("--out", metavar="DIR", help="folder to check (default: generated/)")
    p.set_defaults(run=_check)

    p = with_params(commands.add_parser("paper-diff", help="report where the paper's printed model differs"))
    p.add_argument("--out", metavar="PATH", default="build/paper-diff.md")
    p.set_defaults(run=_paper_diff)

    p = with_params(commands.add_parser("summary", help="compile the generated C, compare with Python, summarise"))
    p.add_argument("--build-dir", metavar="DIR", default="build/host")
    p.add_argument("--out", metavar="PATH", help="write the summary to this file instead of printing it "
                   "(a failing summary is printed on stderr and not written)")
    p.set_defaults(run=_summary)

    p = with_params(commands.add_parser("paper", help="simulate the paper's study; Table 7, figures, report"))
    p.add_argument("--control", metavar="PATH", help="controller gains (default: params/control.toml)")
    p.add_argument("--scenarios", metavar="PATH", help="scenarios (default: params/scenarios.toml)")
    p.add_argument("--out", metavar="DIR", default="build/paper")
    p.add_argument("--backend", choices=("c", "numpy"), default="c",
                   help="run the generated C (default, needs gcc) or the generated NumPy code")
    p.add_argument("--model", action="append", choices=MODELS)
    p.set_defaults(run=_paper)
    return top


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    from twip.params import ParamsError

    try:
        return args.run(args)
    except ParamsError as exc:
        print(f"twip: error: {exc}", file=sys.stderr)
        return 2
