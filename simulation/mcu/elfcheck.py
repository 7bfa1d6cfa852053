"""Checks and figures of a firmware ELF: double-precision symbols, flash and RAM, worst stack depth.

- ``symbols ELF...``: exit 1 naming every soft-double helper (``__aeabi_d*``, ``__aeabi_f2d``,
  libgcc's ``__*df*``) and every double libm function (``sin``, ``__ieee754_atan2``, ...) it holds.
- ``stack ELF --su-dir D --function NAME...``: the worst stack depth of each function over its call
  graph, libm included. A function's own frame is the compiler's ``-fstack-usage`` figure when one of
  the ``.su`` files under D has it, else the sum of every stack decrement in its disassembly
  (``push``, ``vpush``, ``sub sp``, ``str ..., [sp, #-n]!``), an upper bound for the prebuilt libm
  and libc. Calls are ``bl``/``blx`` to a symbol and branches to another function's start (tail calls,
  counted as calls: an upper bound). The depth is unbounded (None) for a dynamic stack adjustment, a
  recursion, or an indirect call that ``--indirect CALLER=REGEX`` does not resolve to the functions it
  may call.
- ``report``: both, with ``size``, for ``make firmware``.
"""

from __future__ import annotations

import argparse
import functools
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from elftools.elf.elffile import ELFFile

_DOUBLE_LIBM = {
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh",
    "exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "pow", "sqrt", "cbrt", "hypot", "fabs", "floor",
    "ceil", "round", "trunc", "fmod", "remainder", "copysign", "fmin", "fmax", "fma", "frexp", "ldexp", "modf",
    "scalbn", "nextafter", "erf", "erfc", "tgamma", "lgamma", "sincos",
}
_DOUBLE_PATTERNS = (
    re.compile(r"__aeabi_(d\w*|[a-z0-9]+2d)"),        # run-time ABI: __aeabi_dmul, __aeabi_f2d, __aeabi_i2d
    re.compile(r"__[a-z]+df[a-z]*\d?"),               # libgcc: __adddf3, __extendsfdf2, __truncdfsf2
    re.compile(r"__(ieee754|kernel|math)_\w*[^f]"),   # libm internals of a double function
)
#: Bytes an exception entry pushes with an active floating-point context (26 words, aligned to 8).
EXCEPTION_FRAME = 104


def elf_symbols(path: Path) -> dict[str, tuple[int, int, str]]:
    """name -> (address, size, type) of every named symbol."""
    with open(path, "rb") as stream:
        table = ELFFile(stream).get_section_by_name(".symtab")
        return {s.name: (s["st_value"], s["st_size"], s["st_info"]["type"]) for s in table.iter_symbols() if s.name}


def double_symbols(path: Path) -> list[str]:
    """The soft-double helpers and double libm functions of an ELF, sorted."""
    found = []
    for name, (_, _, kind) in elf_symbols(path).items():
        if kind not in ("STT_FUNC", "STT_NOTYPE"):
            continue
        if name in _DOUBLE_LIBM or any(p.fullmatch(name) for p in _DOUBLE_PATTERNS):
            found.append(name)
    return sorted(found)


_FUNCTION = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_TARGET = re.compile(r"([0-9a-f]+) <([^>+]+)>$")
_INSTRUCTION = re.compile(r"^\s*[0-9a-f]+:\s+(\S+)\s*(.*)$")
_REGISTERS = re.compile(r"\{([^}]*)\}")


def _register_count(text: str) -> tuple[int, int]:
    """(count, bytes per register) of a register list such as {r4-r7, lr} or {d8-d9}."""
    count, width = 0, 4
    for item in _REGISTERS.search(text).group(1).split(","):
        item = item.strip()
        if item[0] == "d":
            width = 8
        if "-" in item:
            low, high = (int(re.sub(r"\D", "", part)) for part in item.split("-"))
            count += high - low + 1
        else:
            count += 1
    return count, width


@dataclass
class Function:
    frame: int = 0
    dynamic: bool = False
    calls: set[str] = field(default_factory=set)
    indirect: bool = False
    frame_source: str = "disassembly"


def disassemble(path: Path, objdump: str) -> dict[str, Function]:
    """Frames and calls of every function, read from ``objdump -d``."""
    text = subprocess.run([objdump, "-d", "--no-show-raw-insn", str(path)], check=True, capture_output=True,
                          text=True).stdout
    functions: dict[str, Function] = {}
    starts: dict[int, str] = {}   # address -> the function that starts there
    current = None
    for line in text.splitlines():
        match = _FUNCTION.match(line)
        if match:
            starts.setdefault(int(match.group(1), 16), match.group(2))
            current = functions.setdefault(match.group(2), Function())
            continue
        match = _INSTRUCTION.match(line)
        if current is None or not match:
            continue
        op, args = match.group(1), match.group(2).split(";")[0].split("@")[0].strip()
        base = op.split(".")[0]
        if base in ("push", "vpush") or (base in ("stmdb", "vstmdb") and args.startswith("sp!")):
            count, width = _register_count(args)
            current.frame += count * width
        elif base in ("sub", "subw") and re.match(r"sp, (sp, )?#", args):
            current.frame += int(re.search(r"#(\d+)", args).group(1))
        elif base in ("sub", "subw") and args.startswith("sp,"):
            current.dynamic = True
        elif base == "str" and re.search(r"\[sp, #-(\d+)\]!", args):
            current.frame += int(re.search(r"\[sp, #-(\d+)\]!", args).group(1))
        elif base in ("bl", "blx") and _TARGET.search(args):
            current.calls.add(_TARGET.search(args).groups())
        elif base in ("blx", "bx") and args and args != "lr":
            current.indirect = True
        elif base.startswith("b") and _TARGET.search(args):
            address, _ = _TARGET.search(args).groups()
            current.calls.add((address, None))   # a tail call if it goes to a function start
    for name, function in functions.items():
        # objdump may label a target with another symbol of the same address (e.g. an absolute
        # linker symbol such as _stack_size): name it by the function that starts there; a branch
        # elsewhere stays within its function
        targets = {starts.get(int(address, 16), label) for address, label in function.calls}
        function.calls = targets - {None, name}
    return functions


def stack_usage(su_dir: Path) -> dict[str, int]:
    """Function -> bytes of every ``-fstack-usage`` file under `su_dir` (the largest if repeated)."""
    frames: dict[str, int] = {}
    for path in Path(su_dir).rglob("*.su"):
        for line in path.read_text().splitlines():
            location, size, _ = line.split("\t")
            name = location.rsplit(":", 1)[-1]
            frames[name] = max(frames.get(name, 0), int(size))
    return frames


def call_graph(path: Path, objdump: str, su_dir: Path | None, indirect: dict[str, str]) -> dict[str, Function]:
    """The functions of an ELF with their frames (``-fstack-usage`` where larger) and calls, indirect calls resolved
    by `indirect`."""
    functions = disassemble(path, objdump)
    for name, size in (stack_usage(su_dir) if su_dir else {}).items():
        if name in functions:
            functions[name].frame, functions[name].frame_source = max(size, functions[name].frame), "-fstack-usage"
    for caller, pattern in indirect.items():
        if caller in functions and functions[caller].indirect:
            functions[caller].calls |= {name for name in functions if re.fullmatch(pattern, name)}
            functions[caller].indirect = False
    return functions


def worst_depth(functions: dict[str, Function], name: str) -> tuple[int | None, list[str]]:
    """(bytes, the deepest chain of calls) from `name`; None when it cannot be bounded."""

    @functools.cache
    def depth(function: str, visiting: frozenset) -> tuple[int | None, tuple[str, ...]]:
        node = functions.get(function)
        if node is None or node.dynamic or node.indirect or function in visiting:
            return None, (function,)
        worst, chain = 0, ()
        for callee in sorted(node.calls):
            size, sub = depth(callee, visiting | {function})
            if size is None:
                return None, (function, *sub)
            if size > worst:
                worst, chain = size, sub
        return node.frame + worst, (function, *chain)

    size, chain = depth(name, frozenset())
    return size, list(chain)


def size_lines(size: str, elfs: list[Path]) -> list[str]:
    """Flash and RAM of each ELF, from arm-none-eabi-size."""
    lines = ["flash = text + data, RAM = data + bss (bss holds the 8 KB stack reserved by sections.ld)"]
    for elf in elfs:
        out = subprocess.run([size, str(elf)], check=True, capture_output=True, text=True).stdout.splitlines()
        text, data, bss = (int(v) for v in out[1].split()[:3])
        lines.append(f"  {elf}: flash {text + data} B, RAM {data + bss} B (text {text}, data {data}, bss {bss})")
    return lines


def stack_lines(elf: Path, objdump: str, su_dir: Path | None, patterns: list[str], indirect: dict[str, str]):
    """The worst stack depth of each function matching `patterns`, with its deepest call chain."""
    functions = call_graph(elf, objdump, su_dir, indirect)
    lines = [f"worst stack depth in {elf} (own frame + deepest callee chain):"]
    names = sorted(n for n in functions if any(re.fullmatch(p, n) for p in patterns))
    for name in names:
        size, chain = worst_depth(functions, name)
        shown = " -> ".join(f"{f} {functions[f].frame}" if f in functions else f for f in chain)
        lines.append(f"  {name}: {'unbounded' if size is None else f'{size} B'}  [{shown}]")
    return lines


def summary(report: str) -> str:
    """The short table ``make firmware`` prints from a report (`main`'s ``report``): flash and RAM of
    each ELF, whether any holds double precision, and the worst stack depth of each function of the
    last ELF (the PIL ELF: every law's step and every estimator), three to a line."""
    sizes = re.findall(r"^  (\S+): flash (\d+) B, RAM (\d+) B", report, re.M)
    doubles = [line for line in report.splitlines() if line.startswith("double-precision") and
               not line.endswith(": none")]
    blocks = report.split("worst stack depth in ")
    last = blocks[-1] if len(blocks) > 1 else ""
    stacks = re.findall(r"^  (\S+): (\d+ B|unbounded)", last, re.M)
    names = {name for name, _ in stacks}
    # what runs every period: a law's step (not its gains part, run at init, nor its descriptor, data),
    # and not the whole law when its two parts are there
    stacks = [(name, depth) for name, depth in stacks if not name.endswith(("_law", "_gains"))
              and f"{name}_step" not in names]
    prefix = "twip_derived_fw_" if all(n.startswith("twip_derived_fw_") for n, _ in stacks if "fw_" in n) else ""
    width = max((len(name.removeprefix(prefix)) for name, _ in stacks), default=0)
    lines = [f"{'ELF':<44} {'flash':>8} {'RAM':>8}"]
    lines += [f"{elf:<44} {flash:>6} B {ram:>6} B" for elf, flash, ram in sizes]
    lines.append("double precision: " + ("; ".join(doubles) if doubles else "none"))
    if stacks:
        lines.append(f"worst stack depth (own frame + callees) in {last.split(' ', 1)[0]}:")
        cells = [f"  {name.removeprefix(prefix):<{width}} {depth:>9}" for name, depth in stacks]
        lines += ["".join(cells[i:i + 3]) for i in range(0, len(cells), 3)]
    return "\n".join(lines) + "\n"


def _indirect(values: list[str]) -> dict[str, str]:
    return dict(value.split("=", 1) for value in values)


def main(argv=None) -> int:
    """The command line: ``symbols``, ``stack`` or ``report`` of the ELFs given, or ``summary`` of a report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    symbols = commands.add_parser("symbols")
    symbols.add_argument("elf", nargs="+", type=Path)
    short = commands.add_parser("summary", help="the short table of a report")
    short.add_argument("report", type=Path)
    for name in ("stack", "report"):
        command = commands.add_parser(name)
        command.add_argument("elf", nargs="+", type=Path)
        command.add_argument("--objdump", default="arm-none-eabi-objdump")
        command.add_argument("--su-dir", type=Path)
        command.add_argument("--steps", action="append", default=[], help="regex of the functions to report")
        command.add_argument("--indirect", action="append", default=[], help="CALLER=REGEX of its callees")
        if name == "report":
            command.add_argument("--size", default="arm-none-eabi-size")
            command.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)

    if args.command == "summary":
        sys.stdout.write(summary(args.report.read_text()))
        return 0
    if args.command == "symbols":
        status = 0
        for elf in args.elf:
            found = double_symbols(elf)
            if found:
                print(f"{elf}: double precision: {', '.join(found)}", file=sys.stderr)
                status = 1
        return status

    lines = []
    if args.command == "report":
        lines += size_lines(args.size, args.elf)
        for elf in args.elf:
            found = double_symbols(elf)
            lines.append(f"double-precision symbols in {elf}: {', '.join(found) if found else 'none'}")
    patterns = args.steps + ["twip_ctrl_step", "main", "SysTick_Handler"]
    for elf in args.elf:
        lines += stack_lines(elf, args.objdump, args.su_dir, patterns, _indirect(args.indirect))
    lines.append(f"an interrupt adds {EXCEPTION_FRAME} B (exception frame with FP context) plus its handler")
    text = "\n".join(lines) + "\n"
    if args.command == "report":
        args.out.write_text(text)
        if any(double_symbols(elf) for elf in args.elf):
            sys.stderr.write(text)
            return 1
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
