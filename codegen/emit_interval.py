"""A NumPy module evaluating each function in interval arithmetic, from the same instruction lists.

Each generated function takes boxes, a pair (lo, hi) of arrays per input (or one array: degenerate
boxes), and returns a pair (lo, hi) per output that contains the function's value at every point of
the boxes: the instruction list of the ``param`` flavour, every operation evaluated by a runtime
with outward rounding (`RUNTIME`, the ``Intervals`` class of ``templates/interval_runtime.py.in``,
written into the module so that it imports nothing of twip). A function's ``rt`` argument swaps the
runtime: any object with the same operations (a first-order, gradient-carrying one in
``twip.verify.proofs``; a ball-arithmetic reference in the tests).
"""

from __future__ import annotations

from string import Template

from .languages import Language
from .registry import BuiltFunction, port_constants, ports_of
from .template_files import load_template

#: The target of the interval flavour's one file (a NumPy module; its banner names it).
INTERVAL = Language("NumPy interval", "", numpy=True)
#: The runtime's method for an operation whose name is not an identifier of its own.
_METHOD = {"not": "not_"}


def _function(built: BuiltFunction) -> str:
    program = built.program
    names = [p.name for p in built.inputs]
    outputs = [p for p, _ in built.spec.outputs]
    doc = [f'    """{built.spec.summary} Interval enclosure over boxes.', "", "    Parameters", "    ----------"]
    for port in built.inputs:
        doc += [f"    {port.name} : (lo, hi) of array_like, shape ({port.size}, ...), or one array",
                f"        {port.description}: {', '.join(port.slots)}"]
    doc += ["    rt : runtime, optional", "        Default `RUNTIME` (outward-rounded intervals).",
            "", "    Returns", "    -------"]
    for port in outputs:
        doc += [f"    {port.name} : (lo, hi) of ndarray, shape ({port.size}, ...)", f"        {port.description}"]
    doc.append('    """')
    lines = [f"def {built.spec.name}({', '.join(names)}, rt=None):", *doc, "    rt = RUNTIME if rt is None else rt"]
    for port in built.inputs:
        lines.append(f"    {port.name} = rt.port({port.name}, {port.size}, {port.name!r})")
    slots = {port.name: [None] * port.size for port in outputs}
    for step in program:
        if step.kind == "input":
            lines.append(f"    w{step.target} = {names[step.args[0]]}[{step.args[1]}]")
        elif step.kind == "const":
            lines.append(f"    w{step.target} = rt.const({float(step.constant)!r})")
        elif step.kind == "output":
            port = outputs[step.target[0]]
            slots[port.name][step.target[1]] = step.args[0]
            lines.append(f"    o_{port.name}_{step.target[1]} = w{step.args[0]}")
        else:
            method = _METHOD.get(step.kind, step.kind)
            lines.append(f"    w{step.target} = rt.{method}({', '.join(f'w{a}' for a in step.args)})")
    for port in outputs:
        lines.append(f"    {port.name}_out = rt.pack([{', '.join(f'o_{port.name}_{i}' for i in range(port.size))}])")
    lines.append(f"    return {', '.join(f'{p.name}_out' for p in outputs)}")
    return "\n".join(lines)


def emit_interval(functions: list[BuiltFunction], banner: str, docstring: str, constants: dict) -> str:
    """Module text: the runtime, `constants` and the ports' index constants (as `emit_python`),
    and one interval function per built function."""
    constant_lines = [f"{name} = {value!r}" for name, value in constants.items()]
    for port in ports_of(functions):
        constant_lines.append(f"# {port.name}: {port.description}")
        constant_lines += [f"{name} = {value}" for name, value in port_constants(port)]
    body = "\n\n\n".join(_function(b) for b in functions)
    return Template(load_template("interval.py.in")).substitute(
        banner=banner, docstring=docstring, runtime=load_template("interval_runtime.py.in").rstrip(),
        constants="\n".join(constant_lines), functions=body)
