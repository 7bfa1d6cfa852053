"""C header and source for one model, flavour and precision, from the shared instruction lists.

The API is plain arrays, no heap and no hidden state: ``void twip_derived_xdot(const double
x[8], const double u[2], double xdot[8])``. Every symbol and macro carries the file's prefix.
"""

from __future__ import annotations

from string import Template

from . import instructions as ins
from .languages import Language
from .registry import BuiltFunction, Port, port_constants, ports_of
from .template_files import load_template


def _macro_name(prefix: str, *parts: str) -> str:
    return "_".join([prefix.upper(), *(p.upper() for p in parts)])


def _size_macro(prefix: str, port: Port) -> str:
    return _macro_name(prefix, port_constants(port)[0][0])


def _macros(prefix: str, functions: list[BuiltFunction]) -> str:
    lines = []
    for port in ports_of(functions):
        lines.append(f"/* {port.name}: {port.description} */")
        lines += [f"#define {_macro_name(prefix, name)} {value}" for name, value in port_constants(port)]
    return "\n".join(lines)


def _signature(prefix: str, built: BuiltFunction, language: Language) -> str:
    args = [f"const {language.real} {p.name}[{_size_macro(prefix, p)}]" for p in built.inputs]
    args += [f"{language.real} {p.name}[{_size_macro(prefix, p)}]" for p, _ in built.spec.outputs]
    return f"void {prefix}_{built.spec.name}({', '.join(args)})"


def _doc(prefix: str, built: BuiltFunction) -> str:
    lines = ["/**", f" * @brief {built.spec.summary}"]
    for port in built.inputs:
        lines.append(f" * @param[in]  {port.name} {port.description}: {', '.join(port.slots)}")
    for port, _ in built.spec.outputs:
        shown = ", ".join(port.slots) if port.size <= 9 else f"{port.slots[0]} ... {port.slots[-1]}"
        lines.append(f" * @param[out] {port.name} {port.description}: {shown}")
    lines.append(" */")
    return "\n".join(lines)


def _sincos_pairs(program: list[ins.Instruction]) -> list[int | None]:
    """For each step, the number of its sin/cos pair (a sin and a cos of the same value, which the
    firmware's `Language` computes in one call), or None. Work registers are reused, so a value is a
    register and the count of writes to it before the step."""
    writes: dict[int, int] = {}
    keys: list[tuple[int, int] | None] = []
    kinds: dict[tuple[int, int], set[str]] = {}
    for step in program:
        key = None
        if step.kind in ("sin", "cos"):
            key = (step.args[0], writes.get(step.args[0], 0))
            kinds.setdefault(key, set()).add(step.kind)
        keys.append(key)
        if step.kind != "output":
            writes[step.target] = writes.get(step.target, 0) + 1
    paired = [key for key, seen in kinds.items() if seen == {"sin", "cos"}]
    return [paired.index(key) if key in paired else None for key in keys]


def _selects(program: list[ins.Instruction]) -> tuple[dict[int, tuple[int, int, int]], set[int]]:
    """CasADi's if_else(c, a, b) is if_else_zero(c, a) + if_else_zero(not c, b): four operations,
    which C writes as one ``c != 0 ? a : b`` (NaN in c selects a in both). Returns the add steps so
    written (step -> registers of c, a, b) and the steps they replace. A pattern is rewritten only
    when its two if_else_zero values have no other use and c, a, b still hold their values at the
    add (work registers are reused: a value is a register and its count of writes); ``not c`` goes
    when every one of its uses did."""
    writes: dict[int, int] = {}
    reads: list[tuple[tuple[int, int], ...]] = []
    defined: dict[tuple[int, int], int] = {}
    uses: dict[tuple[int, int], int] = {}
    for index, step in enumerate(program):
        registers = () if step.kind in ("input", "const") else step.args
        values = tuple((r, writes.get(r, 0)) for r in registers)
        reads.append(values)
        for value in values:
            uses[value] = uses.get(value, 0) + 1
        if step.kind != "output":
            writes[step.target] = writes.get(step.target, 0) + 1
            defined[(step.target, writes[step.target])] = index

    def producer(value, kind, single=True):
        index = defined.get(value)
        if index is None or program[index].kind != kind or (single and uses[value] != 1):
            return None
        return index

    selects, replaced, negations = {}, set(), {}
    for index, step in enumerate(program):
        if step.kind != "add":
            continue
        branches = [producer(value, "if_else_zero") for value in reads[index]]
        if None in branches:
            continue
        for first, second in (branches, branches[::-1]):
            negation = producer(reads[second][0], "not", single=False)
            if negation is None or reads[negation][0] != reads[first][0]:
                continue
            c, a, b = reads[first][0], reads[first][1], reads[second][1]
            if any(_writes_before(program, index, r) != version for r, version in (c, a, b)):
                continue
            selects[index] = (c[0], a[0], b[0])
            replaced |= {first, second}
            negations[negation] = negations.get(negation, 0) + 1
            break
    # a negation goes when every one of its uses went
    replaced |= {n for n, count in negations.items() if count == uses[_reads_target(program, n)]}
    return selects, replaced


def _reads_target(program: list[ins.Instruction], index: int) -> tuple[int, int]:
    """The value (register, count of writes) step `index` defines."""
    register = program[index].target
    return register, 1 + _writes_before(program, index, register)


def _writes_before(program: list[ins.Instruction], index: int, register: int) -> int:
    """How many steps before `index` write `register`."""
    return sum(1 for step in program[:index] if step.kind != "output" and step.target == register)


def _body(prefix: str, built: BuiltFunction, language: Language) -> str:
    program = built.program
    pairs = _sincos_pairs(program) if language.firmware else [None] * len(program)
    n_pairs = 1 + max((p for p in pairs if p is not None), default=-1)
    selects, replaced = _selects(program) if language.firmware else ({}, set())
    registers = sorted({step.target for index, step in enumerate(program)
                        if step.kind != "output" and index not in replaced})
    lines = []
    if registers:
        lines.append(f"  {language.real} " + ", ".join(f"w{i}" for i in registers) + ";")
    if n_pairs:
        lines.append(f"  {language.real} " + ", ".join(f"s{i}, c{i}" for i in range(n_pairs)) + ";")
    computed: set[int] = set()
    used = ins.used_inputs(program)
    for index, port in enumerate(built.inputs):
        if index not in used:
            lines.append(f"  (void){port.name};")
    outputs = [p for p, _ in built.spec.outputs]
    for index, (step, pair) in enumerate(zip(program, pairs)):
        if index in replaced:
            continue
        if index in selects:
            c, a, b = selects[index]
            lines.append(f"  w{step.target} = (w{c} != {language.literal(0.0)} ? w{a} : w{b});")
        elif pair is not None:
            if pair not in computed:
                computed.add(pair)
                lines.append(f"  {prefix}_sincosf(w{step.args[0]}, &s{pair}, &c{pair});")
            lines.append(f"  w{step.target} = {step.kind[0]}{pair};")
        elif step.kind == "tanh" and language.firmware:
            lines.append(f"  w{step.target} = {prefix}_tanhf(w{step.args[0]});")
        elif step.kind == "input":
            lines.append(f"  w{step.target} = {built.inputs[step.args[0]].name}[{step.args[1]}];")
        elif step.kind == "const":
            lines.append(f"  w{step.target} = {language.literal(step.constant)};")
        elif step.kind == "output":
            lines.append(f"  {outputs[step.target[0]].name}[{step.target[1]}] = w{step.args[0]};")
        else:
            expr = language.expression(step.kind, tuple(f"w{a}" for a in step.args))
            lines.append(f"  w{step.target} = {expr};")
    return "\n".join(lines)


def emit_c(prefix: str, functions: list[BuiltFunction], language: Language, banner: str) -> tuple[str, str]:
    """Header and source text for `functions`, all symbols prefixed with `prefix`.

    Returns
    -------
    header, source : str
    """
    guard = _macro_name(prefix, "H")
    prototypes = "\n\n".join(f"{_doc(prefix, b)}\n{_signature(prefix, b, language)};" for b in functions)
    header = Template(load_template("model.h.in")).substitute(
        banner=banner, guard=guard, macros=_macros(prefix, functions), prototypes=prototypes)
    bodies = "\n\n".join(
        f"{_signature(prefix, b, language)}\n{{\n{_body(prefix, b, language)}\n}}" for b in functions)
    source = Template(load_template("model.c.in")).substitute(
        banner=banner, header=f"{prefix}.h", functions=bodies)
    return header, source


def emit_firmware(prefix: str, functions: list[BuiltFunction], language: Language, banner: str,
                  form_slots: tuple[tuple[int, float], ...]) -> dict[str, str]:
    """The firmware's files: ``<prefix>.h`` (sizes, the fixed form slots, every prototype and the
    sincosf the laws call) and one ``<prefix>_<function>.c`` per function, so that a build links
    what it uses.

    Parameters
    ----------
    prefix : str
        Of every symbol and file (``twip_derived_fw``).
    functions : list of BuiltFunction
        The firmware's laws and estimators.
    language : Language
        The firmware's float32 (`languages.C_FLOAT32_FIRMWARE`).
    banner : str
        The C banner every file starts with.
    form_slots : tuple of (int, float)
        Gain slots the functions fix, and their values (`twip.codegen.emit_firmware.form_slots`).
    """
    macro = prefix.upper()
    prototypes = "\n\n".join(f"{_doc(prefix, b)}\n{_signature(prefix, b, language)};" for b in functions)
    files = {f"{prefix}.h": Template(load_template("firmware.h.in")).substitute(
        banner=banner, guard=_macro_name(prefix, "H"), macros=_macros(prefix, functions), macro=macro,
        n_forms=len(form_slots), slots=", ".join(str(slot) for slot, _ in form_slots),
        values=", ".join(language.literal(value) for _, value in form_slots), prototypes=prototypes,
        prefix=prefix)}
    for b in functions:
        files[f"{prefix}_{b.spec.name}.c"] = Template(load_template("model.c.in")).substitute(
            banner=banner, header=f"{prefix}.h",
            functions=f"{_signature(prefix, b, language)}\n{{\n{_body(prefix, b, language)}\n}}")
    return files
