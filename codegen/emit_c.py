"""C header and source for one model, flavour and precision, from the shared instruction lists.

The API is plain arrays, no heap and no hidden state: ``void twip_derived_xdot(const double
x[8], const double u[2], double xdot[8])``. Every symbol and macro carries the file's prefix.
"""

from __future__ import annotations

from string import Template

from . import instructions as ins
from .languages import Language
from .registry import BuiltFunction, Port
from .template_files import load_template


def _macro_name(prefix: str, *parts: str) -> str:
    return "_".join([prefix.upper(), *(p.upper() for p in parts)])


def _size_macro(prefix: str, port: Port) -> str:
    return {"x": _macro_name(prefix, "NX"), "u": _macro_name(prefix, "NU"),
            "p": _macro_name(prefix, "NP")}.get(port.name, _macro_name(prefix, port.name, "LEN"))


def _ports(functions: list[BuiltFunction]) -> list[Port]:
    seen: dict[str, Port] = {}
    for built in functions:
        for port in built.inputs + tuple(p for p, _ in built.spec.outputs):
            seen.setdefault(port.name, port)
    return list(seen.values())


def _macros(prefix: str, functions: list[BuiltFunction]) -> str:
    lines = []
    for port in _ports(functions):
        lines.append(f"/* {port.name}: {port.description} */")
        lines.append(f"#define {_size_macro(prefix, port)} {port.size}")
        if all(slot.isidentifier() for slot in port.slots):
            for index, slot in enumerate(port.slots):
                lines.append(f"#define {_macro_name(prefix, port.name, slot)} {index}")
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


def _body(built: BuiltFunction, language: Language) -> str:
    program = ins.instructions(built.function)
    n = ins.n_registers(program)
    lines = []
    if n:
        lines.append(f"  {language.real} " + ", ".join(f"w{i}" for i in range(n)) + ";")
    used = ins.used_inputs(program)
    for index, port in enumerate(built.inputs):
        if index not in used:
            lines.append(f"  (void){port.name};")
    outputs = [p for p, _ in built.spec.outputs]
    for step in program:
        if step.kind == "input":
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
        f"{_signature(prefix, b, language)}\n{{\n{_body(b, language)}\n}}" for b in functions)
    source = Template(load_template("model.c.in")).substitute(
        banner=banner, header=f"{prefix}.h", functions=bodies)
    return header, source
