"""The straight-line program of a CasADi SX Function, in a form the emitters share.

All targets (C double, C float32, NumPy) are printed from this one list, so they evaluate the same
operations in the same order on the same common subexpressions.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .sympy_to_casadi import CodegenError

OP_NAMES = {getattr(ca, name): name[3:].lower() for name in dir(ca) if name.startswith("OP_")}


@dataclass(frozen=True)
class Instruction:
    """One step: ``kind`` is "input", "const", "output" or an operation name ("add", "sin", ...).

    For "input", ``args`` = (input index, element); for "output", ``target`` = (output index,
    element) and ``args`` = (work register,); otherwise ``target`` = work register and ``args`` the
    registers read.
    """

    kind: str
    target: tuple[int, ...] | int | None
    args: tuple[int, ...]
    constant: float | None = None


def instructions(function: ca.Function) -> list[Instruction]:
    """Decode `function`'s instruction list; every output element must be written exactly once."""
    program = []
    written = set()
    for k in range(function.n_instructions()):
        op = function.instruction_id(k)
        inputs = tuple(function.instruction_input(k))
        outputs = tuple(function.instruction_output(k))
        if op == ca.OP_INPUT:
            program.append(Instruction("input", outputs[0], inputs))
        elif op == ca.OP_CONST:
            program.append(Instruction("const", outputs[0], (), float(function.instruction_constant(k))))
        elif op == ca.OP_OUTPUT:
            if outputs in written:
                raise CodegenError(f"{function.name()}: output element {outputs} written twice")
            written.add(outputs)
            program.append(Instruction("output", outputs, inputs[:1]))
        else:
            if op not in OP_NAMES:
                raise CodegenError(f"{function.name()}: unknown CasADi operation code {op}")
            program.append(Instruction(OP_NAMES[op], outputs[0], inputs))
    expected = {(i, j) for i in range(function.n_out()) for j in range(function.nnz_out(i))}
    if written != expected:
        raise CodegenError(f"{function.name()}: output elements {sorted(expected - written)} never written")
    return program


def used_inputs(program: list[Instruction]) -> set[int]:
    """The indices of the inputs `program` reads."""
    return {ins.args[0] for ins in program if ins.kind == "input"}


def n_registers(program: list[Instruction]) -> int:
    """The number of work registers `program` writes."""
    registers = [ins.target for ins in program if ins.kind not in ("output",)]
    return 1 + max(registers, default=-1)
