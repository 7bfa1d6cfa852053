"""Wall times of what a user runs, measured on a fresh clone (a report, not a test): the README's
timings table is this script's output, never typed by hand.

Each command runs in a fresh ``git clone`` of the checkout's HEAD, in the order a user would run
them, starting with the clone's own venv (``make .venv/.installed``: pip's cache makes it faster
than on a new machine, and the row says so). First ``make test`` as CI runs it, on the fresh clone
(the derivation and every compile included); then the clone is made fresh again but for its venv
(``git clean -xdf -e .venv``), and the user's commands follow from ``make``. Then the parameter edit
a user makes most: the body mass m 2.0 -> 2.5 in ``params/twip.toml``, and the loop to verified
firmware: ``make`` (the derivation is current; the baked code and the LQR gains are redone),
``make verify`` and ``make firmware``.

Writes ``--out`` (markdown) and, with ``--readme``, replaces the table between the README's markers
``<!-- timings: bench/timings.py -->`` and ``<!-- /timings -->``.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from twip.atomic import write_text

ROOT = Path(__file__).resolve().parent.parent
BEGIN, END = "<!-- timings: bench/timings.py -->", "<!-- /timings -->"

#: (label, shell command), in the order a user runs them on a fresh clone.
#: The suite as CI runs it, on a fresh clone; then the clone is fresh again but for its venv.
SUITE = ("`make test` (the suite as CI runs it on a fresh clone: derivation from an empty cache, every "
         "compile)", "make test")
RESET = "git clean -xdfq -e .venv"
COMMANDS = (
    ("`make` (derivation from an empty cache, generation check, host C, summary)", "make"),
    ("`make test` (the suite after `make`)", "make test"),
    ("`make paper`", "make paper"),
    ("`make verify`", "make verify"),
    ("`make firmware`", "make firmware"),
    ("`make experiment`", "make experiment"),
    ("`make campaign`", "make campaign"),
)
#: The parameter edit, then the loop to verified firmware.
EDIT = ("m = 2.0", "m = 2.5")
EDIT_LOOP = (("`make` after m = 2.0 -> 2.5", "make"), ("`make verify` after it", "make verify"),
             ("`make firmware` after it", "make firmware"))


def timed(command: str, cwd: Path, env: dict, say) -> tuple[float, int]:
    """Wall seconds and exit status of a shell command in `cwd` (its output to a log beside it)."""
    say(f"timings: {command} ...")
    start = time.perf_counter()
    with open(cwd.parent / "timings.log", "a") as log:
        status = subprocess.run(["bash", "-c", command], cwd=cwd, env=env, stdout=log,
                                stderr=subprocess.STDOUT).returncode
    seconds = time.perf_counter() - start
    say(f"timings: {command}: {seconds:.1f} s" + ("" if status == 0 else f" (exit {status})"))
    return seconds, status


def fresh_clone(target: Path) -> Path:
    """A clone of the checkout's HEAD (committed files only, as CI sees them)."""
    subprocess.run(["git", "clone", "--quiet", "--no-hardlinks", str(ROOT), str(target)], check=True)
    return target


def table(rows: list[tuple[str, float, int]], header: str) -> str:
    """The markdown table of `rows` (label, seconds, exit status), between the README's markers."""
    lines = [BEGIN, "", header, "", "| what | wall [s] |", "|---|---|"]
    lines += [f"| {label} | {seconds:.0f}{'' if status == 0 else f' (failed, exit {status})'} |"
              for label, seconds, status in rows]
    return "\n".join(lines + ["", END])


def replace_table(readme: str, block: str) -> str:
    """`readme` with the text between the markers replaced by `block` (ValueError without markers)."""
    pattern = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
    if not pattern.search(readme):
        raise ValueError(f"the README has no {BEGIN} ... {END} section to replace")
    return pattern.sub(lambda _: block, readme, count=1)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "bench-timings.md")
    parser.add_argument("--readme", type=Path, help="rewrite this README's timings table")
    parser.add_argument("--only", nargs="*", help="labels' commands to run (default: all)")
    args = parser.parse_args(argv)

    def say(line):
        print(line, file=sys.stderr, flush=True)

    rows = []
    with tempfile.TemporaryDirectory(prefix="twip-timings-") as tmp:
        clone = fresh_clone(Path(tmp) / "clone")
        env = {key: value for key, value in os.environ.items() if key not in ("TWIP_CACHE_DIR", "PYTHON")}
        rows.append(("`make .venv/.installed` (the venv and its packages, from pip's cache)",
                     *timed("make .venv/.installed", clone, env, say)))
        if args.only is None or SUITE[1] in args.only:
            rows.append((SUITE[0], *timed(SUITE[1], clone, env, say)))
            subprocess.run(["bash", "-c", RESET], cwd=clone, check=True)
        for label, command in COMMANDS:
            if args.only is None or command in args.only:
                rows.append((label, *timed(command, clone, env, say)))
        params = clone / "params" / "twip.toml"
        params.write_text(params.read_text().replace(*EDIT, 1))
        for label, command in EDIT_LOOP:
            rows.append((label, *timed(command, clone, env, say)))
    left_out = [command for _, command in COMMANDS if args.only is not None and command not in args.only]
    header = (f"Measured by `make bench` (`bench/timings.py`) on {os.cpu_count()} CPUs, in a fresh clone of "
              "HEAD, in this order." + (f" Not timed in this run (`--only`): {', '.join(left_out)}."
                                        if left_out else ""))
    block = table(rows, header)
    write_text(args.out, block + "\n")
    if args.readme:
        write_text(args.readme, replace_table(args.readme.read_text(), block))
    print(block)
    return 0 if all(status == 0 for *_, status in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
