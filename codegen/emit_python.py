"""A NumPy module for one model and flavour, from the same instruction lists as the C code.

Functions accept arrays whose first axis is the slot; any trailing axes broadcast, so one call can
evaluate a batch of states (Monte Carlo, grids). Importable without a C compiler.
"""

from __future__ import annotations

from string import Template

from .languages import NUMPY
from .registry import BuiltFunction, port_constants, ports_of
from .template_files import load_template


def _function(built: BuiltFunction) -> str:
    program = built.program
    names = [p.name for p in built.inputs]
    outputs = [p for p, _ in built.spec.outputs]
    doc = [f'    """{built.spec.summary}', "", "    Parameters", "    ----------"]
    for port in built.inputs:
        doc += [f"    {port.name} : array_like, shape ({port.size}, ...)",
                f"        {port.description}: {', '.join(port.slots)}"]
    doc += ["", "    Returns", "    -------"]
    for port in outputs:
        doc += [f"    {port.name} : ndarray, shape ({port.size}, ...)", f"        {port.description}"]
    doc.append('    """')
    lines = [f"def {built.spec.name}({', '.join(names)}):", *doc]
    for port in built.inputs:
        lines.append(f"    {port.name} = np.asarray({port.name}, dtype=float)")
        lines.append(f"    _check({port.name}, {port.size}, {port.name!r})")
    batch = ", ".join(f"{n}.shape[1:]" for n in names)
    lines.append(f"    _batch = np.broadcast_shapes({batch})")
    for port in outputs:
        lines.append(f"    {port.name}_out = np.empty(({port.size},) + _batch)")
    for step in program:
        if step.kind == "input":
            lines.append(f"    w{step.target} = {names[step.args[0]]}[{step.args[1]}]")
        elif step.kind == "const":
            lines.append(f"    w{step.target} = {NUMPY.literal(step.constant)}")
        elif step.kind == "output":
            lines.append(f"    {outputs[step.target[0]].name}_out[{step.target[1]}] = w{step.args[0]}")
        else:
            expr = NUMPY.expression(step.kind, tuple(f"w{a}" for a in step.args))
            lines.append(f"    w{step.target} = {expr}")
    returned = ", ".join(f"{p.name}_out" for p in outputs)
    lines.append(f"    return {returned}")
    return "\n".join(lines)


_CHECK = '''def _check(array, size, name):
    if array.ndim == 0 or array.shape[0] != size:
        raise ValueError(f"{name}: expected shape ({size}, ...), got {array.shape}")'''


def emit_python(functions: list[BuiltFunction], banner: str, docstring: str, constants: dict) -> str:
    """Module text; `constants` become module-level names (slot names, baked values), followed by
    the index constants of every port, as the C header's macros without the file's prefix
    (``x[X_THETA]``, ``k[K_LAMBDA_3]``)."""
    constant_lines = [f"{name} = {value!r}" for name, value in constants.items()]
    for port in ports_of(functions):
        constant_lines.append(f"# {port.name}: {port.description}")
        constant_lines += [f"{name} = {value}" for name, value in port_constants(port)]
    body = "\n\n\n".join([_CHECK] + [_function(b) for b in functions])
    return Template(load_template("model.py.in")).substitute(
        banner=banner, docstring=docstring, constants="\n".join(constant_lines), functions=body)
