"""C header and source for one model, flavour and precision, from the shared instruction lists.

The API is plain arrays, no heap and no hidden state: ``void twip_derived_xdot(const double
x[8], const double u[2], double xdot[8])``. Every symbol and macro carries the file's prefix.
"""

from __future__ import annotations

from string import Template

from . import instructions as ins
from .languages import Language
from .registry import BuiltFunction, Port, port_constants, ports_of
from .schedule import depth_first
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


#: What a step of a firmware law depends on: constants only, the gains (and constants), or the
#: measured state, the reference or the controller state.
_CONST, _GAIN, _STATE = 0, 1, 2


def gain_hoisting(built: BuiltFunction, gains_input: int, language: Language) -> tuple[list[int], dict[int, int]]:
    """Which steps of a firmware law depend on the gains alone, and which of those the state-dependent
    part reads (so that ``<law>_gains`` computes them once, when the gains are set, and the step loads
    them from its ``g``).

    Returns
    -------
    categories : list of int
        Per step: `_CONST`, `_GAIN` or `_STATE` (an output is `_STATE`: it belongs to the step).
    hoisted : dict of int to int
        Step index -> its slot in ``g``, for every `_GAIN` step whose value a `_STATE` step reads (a
        select's reads are its condition and branches, as `_selects` writes it).
    """
    program = built.program
    selects, replaced = _selects(program) if language.firmware else ({}, set())
    writes: dict[int, int] = {}
    category_of: dict[tuple[int, int], int] = {}
    categories: list[int] = []
    reads: list[tuple[tuple[int, int], ...]] = []
    for index, step in enumerate(program):
        if step.kind == "input":
            values, category = (), (_GAIN if step.args[0] == gains_input else _STATE)
        elif step.kind == "const":
            values, category = (), _CONST
        else:
            registers = selects[index] if index in selects else step.args
            values = tuple((r, writes.get(r, 0)) for r in registers)
            category = max((category_of[v] for v in values), default=_CONST)
            if step.kind == "output":
                category = _STATE
        categories.append(category)
        reads.append(values)
        if step.kind != "output":
            writes[step.target] = writes.get(step.target, 0) + 1
            category_of[(step.target, writes[step.target])] = category
    definer: dict[tuple[int, int], int] = {}
    writes = {}
    for index, step in enumerate(program):
        if step.kind != "output":
            writes[step.target] = writes.get(step.target, 0) + 1
            definer[(step.target, writes[step.target])] = index
    hoisted: dict[int, int] = {}
    for index, values in enumerate(reads):
        if categories[index] != _STATE or index in replaced:
            continue
        for value in values:
            source = definer[value]
            if categories[source] == _GAIN and source not in hoisted:
                hoisted[source] = len(hoisted)
    return categories, dict(sorted(hoisted.items()))


def _inline_conditions(program: list[ins.Instruction], selects: dict[int, tuple[int, int, int]],
                       replaced: set[int], allowed=lambda producer: True
                       ) -> tuple[dict[int, tuple[str, tuple[int, ...]]], set[int]]:
    """For each select (`_selects`, which replace the steps `replaced`) whose condition is a comparison
    (lt, le; `allowed` of its step) of registers that still hold their values at the select: that
    comparison, so that the select branches on it instead of testing its 0/1 value (a comparison, its
    0.0/1.0, then a second comparison with 0; GCC had already folded most: 8 instructions of 2S-B).

    Returns
    -------
    conditions : dict
        Select step -> (the comparison as C, the registers the select then reads).
    dead : set of int
        Comparison steps whose every use is such a select (not emitted).
    """
    writes: dict[int, int] = {}
    versions: list[dict[int, int]] = []
    definer: dict[tuple[int, int], int] = {}
    uses: dict[int, int] = {}
    for index, step in enumerate(program):
        versions.append(dict(writes))
        registers = () if step.kind in ("input", "const") else (selects[index] if index in selects else step.args)
        for r in registers if index not in replaced else ():
            source = definer.get((r, writes.get(r, 0)))
            if source is not None:
                uses[source] = uses.get(source, 0) + 1
        if step.kind != "output":
            writes[step.target] = writes.get(step.target, 0) + 1
            definer[(step.target, writes[step.target])] = index
    conditions, inlined = {}, {}
    for index, (c, a, b) in selects.items():
        producer = definer.get((c, versions[index].get(c, 0)))
        if producer is None or program[producer].kind not in ("lt", "le") or not allowed(producer):
            continue
        left, right = program[producer].args
        if any(versions[index].get(r, 0) != versions[producer].get(r, 0) for r in (left, right)):
            continue
        relation = "<" if program[producer].kind == "lt" else "<="
        conditions[index] = (f"w{left} {relation} w{right}", (left, right, a, b))
        inlined[producer] = inlined.get(producer, 0) + 1
    return conditions, {p for p, n in inlined.items() if n == uses.get(p, 0)}


def _clamps(program: list[ins.Instruction], selects: dict[int, tuple[int, int, int]], replaced: set[int],
            conditions: dict[int, tuple[str, tuple[int, ...]]], language: Language
            ) -> dict[int, tuple[int, int | None, int, int]]:
    """The laws' bounds: a select ``hi < x ? hi : a`` whose ``a`` is a select ``x < lo ? lo : x`` that
    nothing else reads (both with inlined conditions, `_inline_conditions`), which the firmware writes
    as one call of the header's clampf (or clamp_symf when lo is -hi: a negation of hi's register, or
    constants of opposite float32 values), with the same value for every input.

    Returns
    -------
    dict
        Outer select step -> (x, lo or None when symmetric, hi, the inner select step it replaces).
    """
    definer: dict[int, int] = {}
    reads: dict[int, int] = {}
    for index, step in enumerate(program):
        if index not in replaced and step.kind not in ("input", "const"):
            for register in set(conditions[index][1] if index in conditions else selects.get(index, step.args)):
                reads[register] = reads.get(register, 0) + 1
        if step.kind != "output":
            definer[step.target] = index

    clamps = {}
    for index, (condition, registers) in conditions.items():
        hi, x, a, inner = registers
        if not (condition == f"w{hi} < w{x}" and a == hi):
            continue
        if inner not in definer or definer[inner] not in conditions or reads.get(inner) != 1:
            continue
        inner_step = definer[inner]
        x2, lo, lo2, x3 = conditions[inner_step][1]
        if not (conditions[inner_step][0] == f"w{x2} < w{lo}" and x2 == x and lo2 == lo and x3 == x):
            continue
        lo_step, hi_step = program[definer[lo]], program[definer[hi]]
        symmetric = ((lo_step.kind == "neg" and lo_step.args[0] == hi)
                     or (lo_step.kind == hi_step.kind == "const"
                         and language.literal(lo_step.constant) == language.literal(-hi_step.constant)))
        clamps[index] = (x, None if symmetric else lo, hi, inner_step)
    return clamps


def _needed(program, categories, hoisted, selects, replaced, part, conditions=None) -> set[int]:
    """The steps a part of a law (`_body`) must emit: backwards from its roots (the outputs of the whole
    law and of the step, the hoisted values of the gains part) through the values each step reads as
    written (so a bound's negation that clamp_symf no longer reads goes); in the step a hoisted value
    is a load from g and reads nothing."""
    writes: dict[int, int] = {}
    reads, definer = [], {}
    conditions = conditions or {}
    for index, step in enumerate(program):
        if step.kind in ("input", "const"):
            registers = ()
        elif index in conditions:
            registers = conditions[index][1]
        else:
            registers = selects[index] if index in selects else step.args
        reads.append([(r, writes.get(r, 0)) for r in registers])
        if step.kind != "output":
            writes[step.target] = writes.get(step.target, 0) + 1
            definer[(step.target, writes[step.target])] = index
    if part in ("all", "step"):
        wanted = [i for i, step in enumerate(program) if step.kind == "output"]
    else:
        wanted = list(hoisted)
    needed: set[int] = set()
    while wanted:
        index = wanted.pop()
        if index in needed or index in replaced:
            continue
        needed.add(index)
        if part == "step" and index in hoisted:
            continue
        if part == "step" and categories[index] == _GAIN:
            raise AssertionError("a value of the gains alone that is not hoisted")   # gain_hoisting's invariant
        wanted += [definer[value] for value in reads[index]]
    return needed


def _booleans(program: list[ins.Instruction], selects: dict[int, tuple[int, int, int]], replaced: set[int],
              conditions: dict[int, tuple[str, tuple[int, ...]]], language: Language
              ) -> dict[int, tuple[str, tuple[int, ...], set[int]]]:
    """The laws' 0/1 values as C conditions: a comparison (lt, le), 1 - b and b * b' of such values b, b'
    (the anti-windup's product of 1 - |torque| > limit over four limits, and 1 - (1 - that)). Each is
    exact on {0, 1} (a NaN compares false, as before), so a value that only one such value reads goes
    into its reader's condition (``!``, ``&&``) instead of a float multiply or subtract; the others are
    written ``(condition ? 1.0f : 0.0f)``.

    Returns
    -------
    dict
        Step written -> (its condition, the registers the condition reads, the steps it took in).
    """
    definer: dict[int, int] = {}
    uses: dict[int, int] = {}
    for index, step in enumerate(program):
        if index not in replaced and step.kind not in ("input", "const"):
            for register in conditions[index][1] if index in conditions else selects.get(index, step.args):
                uses[register] = uses.get(register, 0) + 1
        if step.kind != "output":
            definer[step.target] = index
    one = language.literal(1.0)
    flags: dict[int, tuple[str, tuple[int, ...]]] = {}   # register -> (condition, registers it reads)
    reader: dict[int, int] = {}
    for index, step in enumerate(program):
        if index in replaced or index in conditions or index in selects:
            continue
        if step.kind in ("lt", "le"):
            a, b = step.args
            flags[step.target] = (f"w{a} {'<' if step.kind == 'lt' else '<='} w{b}", (a, b))
        elif step.kind == "sub" and step.args[1] in flags:
            first = program[definer[step.args[0]]]
            if first.kind == "const" and language.literal(first.constant) == one:
                flags[step.target] = ("!({})", (step.args[1],))
        elif step.kind == "mul" and step.args[0] in flags and step.args[1] in flags and step.args[0] != step.args[1]:
            flags[step.target] = ("({}) && ({})", step.args)
        else:
            continue
        for register in flags[step.target][1] if step.kind not in ("lt", "le") else ():
            reader[register] = step.target

    def inlined(register):   # a 0/1 value read once, by another 0/1 value
        return register in flags and uses.get(register) == 1 and register in reader

    def expand(register) -> tuple[str, tuple[int, ...], set[int]]:
        text, operands = flags[register]
        index = definer[register]
        if program[index].kind in ("lt", "le"):
            return text, operands, set()
        parts, registers, taken = [], (), set()
        for operand in operands:
            if inlined(operand):
                sub_text, sub_registers, sub_taken = expand(operand)
                parts.append(sub_text)
                registers += sub_registers
                taken |= sub_taken | {definer[operand]}
            else:
                parts.append(f"w{operand} != {language.literal(0.0)}")
                registers += (operand,)
        return text.format(*parts), registers, taken

    result = {}
    for register in flags:
        if not inlined(register) and program[definer[register]].kind not in ("lt", "le"):
            result[definer[register]] = expand(register)
    return result


def _in_place(built: BuiltFunction) -> tuple[dict[int, int], dict[int, list[int]]]:
    """What a step that may update its controller state in place (c_next the same array as c, as
    twip_ctrl_step calls it) must respect: the outputs ``c_next[j] = c[j]`` (slots of other laws' states,
    which the step then leaves alone), and for every other output of c_next[j] the reads of c[j] that
    must come before it.

    Returns
    -------
    unchanged : dict of int to int
        Output step -> j, for each ``c_next[j] = c[j]``.
    earlier : dict of int to list of int
        Output step of c_next[j] -> the steps that read c[j].
    """
    program = built.program
    names = [port.name for port in built.inputs]
    outputs = [port.name for port, _ in built.spec.outputs]
    if "c" not in names or "c_next" not in outputs:
        return {}, {}
    c, c_next = names.index("c"), outputs.index("c_next")
    reads: dict[int, list[int]] = {}
    element_of: dict[int, int] = {}
    for index, step in enumerate(program):
        if step.kind == "input" and step.args[0] == c:
            reads.setdefault(step.args[1], []).append(index)
            element_of[step.target] = step.args[1]
    unchanged, earlier = {}, {}
    for index, step in enumerate(program):
        if step.kind == "output" and step.target[0] == c_next:
            j = step.target[1]
            if element_of.get(step.args[0]) == j:
                unchanged[index] = j
            else:
                earlier[index] = reads.get(j, [])
    return unchanged, earlier


def _depth_first_order(program: list[ins.Instruction], statements: list[int], pairs: list[int | None], selects,
                       conditions, loaded: dict[int, int], stored: dict[int, int],
                       earlier: dict[int, list[int]] | None = None) -> list[int]:
    """The firmware's order of `statements` (steps of `program` that `_body` emits): `depth_first` over
    the values each reads as written (a select its condition's operands and branches, a value `loaded`
    from g nothing), from the outputs' stores and the values `stored` in g."""
    definer: dict[int, int] = {}
    for index, step in enumerate(program):
        if step.kind != "output":
            if step.target in definer:
                raise ValueError(f"step {index} writes w{step.target} again: the firmware's order needs a register "
                                 "per value (a Function with live_variables False)")
            definer[step.target] = index
    operands = {}
    first_of_pair: dict[int, int] = {}
    for index in statements:
        step = program[index]
        pair = pairs[index]
        if pair is not None and index not in loaded:
            if pair in first_of_pair:   # the other of a sin/cos pair reads the pair's one call
                operands[index] = [first_of_pair[pair]]
                continue
            first_of_pair[pair] = index
        if index in loaded or step.kind in ("input", "const"):
            registers = ()
        elif index in conditions:
            registers = conditions[index][1]
        else:
            registers = selects.get(index, step.args)
        operands[index] = [definer[r] for r in registers]
    emitted = set(statements)
    for index, steps in (earlier or {}).items():   # an in-place store after every read of its slot
        if index in emitted:
            operands[index] = operands[index] + [i for i in steps if i in emitted]
    roots = [i for i in statements if program[i].kind == "output" or i in stored]
    return depth_first(operands, roots)


def _body(prefix: str, built: BuiltFunction, language: Language, part: str = "all",
          hoisting: tuple[list[int], dict[int, int]] | None = None, depth_first: bool = True) -> str:
    """The statements of `built`: all of it (``part`` "all"), or with `hoisting` (`gain_hoisting`) the
    state-dependent ``"step"`` (which loads the hoisted values from ``g``) or the ``"gains"`` part
    (which computes them from ``k`` and stores them in ``g``). The firmware's statements come in
    `twip.codegen.schedule.depth_first` order unless `depth_first` is False (CasADi's: bench/firmware.py
    measures the two)."""
    program = built.program
    categories, hoisted = hoisting if hoisting is not None else ([_STATE] * len(program), {})

    pairs = _sincos_pairs(program) if language.firmware else [None] * len(program)
    selects, replaced = _selects(program) if language.firmware else ({}, set())
    conditions, dead = _inline_conditions(program, selects, replaced, lambda producer: part != "step"
                                          or categories[producer] == _STATE)
    clamps = _clamps(program, selects, replaced, conditions, language) if language.firmware else {}
    for index, (_, _, _, inner) in clamps.items():
        conditions[index] = (None, clamps[index][:3] if clamps[index][1] is not None else
                             (clamps[index][0], clamps[index][2]))
        dead.add(inner)
    booleans = _booleans(program, selects, replaced | dead, conditions, language) if language.firmware else {}
    for index, (text, registers, inlined) in booleans.items():
        conditions[index] = (text, registers)
        dead |= inlined
    unchanged, earlier = _in_place(built) if language.firmware and part == "step" else ({}, {})
    needed = _needed(program, categories, hoisted, selects, replaced | set(unchanged), part, conditions)
    if part == "all":
        needed -= dead
    replaced = replaced | dead

    def emitted(index):
        return index in needed
    registers = sorted({step.target for index, step in enumerate(program)
                        if step.kind != "output" and index not in replaced and emitted(index)})
    lines = []
    if registers:
        lines.append(f"  {language.real} " + ", ".join(f"w{i}" for i in registers) + ";")
    used_pairs = sorted({p for index, p in enumerate(pairs) if p is not None and emitted(index)
                         and not (part == "step" and index in hoisted)})
    if used_pairs:
        lines.append(f"  {language.real} " + ", ".join(f"s{i}, c{i}" for i in used_pairs) + ";")
    computed: set[int] = set()
    if part == "all":
        used = ins.used_inputs(program)
        unused = [port.name for index, port in enumerate(built.inputs) if index not in used]
    elif part == "step":
        used = {step.args[0] for index, step in enumerate(program) if step.kind == "input" and emitted(index)
                and index not in hoisted}
        unused = [port.name for index, port in enumerate(built.inputs) if index not in used and port.name != "k"]
        if not hoisted:
            unused.append("g")
    else:
        unused = [] if any(step.kind == "input" and emitted(i) for i, step in enumerate(program)) else ["k"]
        if not hoisted:
            unused.append("g")
    lines += [f"  (void){name};" for name in unused]
    outputs = [p for p, _ in built.spec.outputs]
    order = range(len(program))
    if language.firmware and depth_first:
        order = _depth_first_order(program, [i for i in order if i not in replaced and emitted(i)], pairs,
                                   selects, conditions, hoisted if part == "step" else {},
                                   hoisted if part == "gains" else {}, earlier)
    elif earlier:   # CasADi's order, with c's reads first so that the step may still run in place
        first = {i for steps in earlier.values() for i in steps}
        order = sorted(order, key=lambda i: i not in first)
    for index in order:
        step, pair = program[index], pairs[index]
        if index in replaced or not emitted(index):
            continue
        if part == "step" and index in hoisted:
            lines.append(f"  w{step.target} = g[{hoisted[index]}];")
            continue
        if index in clamps:
            x, lo, hi, _ = clamps[index]
            if lo is None:
                lines.append(f"  w{step.target} = {prefix}_clamp_symf(w{x}, w{hi});")
            else:
                lines.append(f"  w{step.target} = {prefix}_clampf(w{x}, w{lo}, w{hi});")
        elif index in booleans:
            text = booleans[index][0]
            lines.append(f"  w{step.target} = ({text} ? {language.literal(1.0)} : {language.literal(0.0)});")
        elif index in selects:
            c, a, b = selects[index]
            condition = conditions[index][0] if index in conditions else f"w{c} != {language.literal(0.0)}"
            lines.append(f"  w{step.target} = ({condition} ? w{a} : w{b});")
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
        if part == "gains" and index in hoisted:
            lines.append(f"  g[{hoisted[index]}] = w{step.target};")
    if unchanged:   # in place (twip_ctrl_step) these slots are already c's
        lines.append("  if (c_next != c) {")
        lines += [f"    c_next[{j}] = c[{j}];" for j in unchanged.values()]
        lines.append("  }")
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


def _law_parts(prefix: str, built: BuiltFunction, language: Language, depth_first: bool = True
               ) -> tuple[str, str, str, int]:
    """Prototype text (with docs), definitions and the g length of a control law's two parts (`gain_hoisting`)."""
    names = [port.name for port in built.inputs]
    hoisting = gain_hoisting(built, names.index("k"), language)
    n_g = max(1, len(hoisting[1]))
    name, real = f"{prefix}_{built.spec.name}", language.real
    size = {port.name: _size_macro(prefix, port) for port in built.inputs}
    size |= {port.name: _size_macro(prefix, port) for port, _ in built.spec.outputs}
    g_macro = _macro_name(prefix, built.spec.name, "G_LEN")
    gains = f"void {name}_gains(const {real} k[{size['k']}], {real} g[{g_macro}])"
    step_args = [f"const {real} {n}[{size[n]}]" if n != "k" else f"const {real} g[{g_macro}]" for n in names]
    step_args += [f"{real} {port.name}[{size[port.name]}]" for port, _ in built.spec.outputs]
    step = f"void {name}_step({', '.join(step_args)})"
    docs = (f"#define {g_macro} {n_g} /**< values of the gains alone that {name}_step reads */\n\n"
            f"/**\n * @brief {built.spec.name}, part 1: every value of the gains alone that the step reads, once "
            f"per change of the gains (twip_ctrl_init).\n * @param[in]  k gains\n * @param[out] g the values, "
            f"for {name}_step\n */\n{gains};\n\n"
            f"/**\n * @brief {built.spec.name}, part 2: the step with the gains' values of {name}_gains;\n"
            f" *        {name}_gains then {name}_step is {name}. c_next may be c (twip_ctrl_step updates its state\n"
            f" *        in place): every slot is read before it is written, and the slots the law leaves as\n"
            f" *        they are (other laws' states) are written only when c_next is another array.\n */\n{step};\n\n"
            f"/** Both parts, for twip_ctrl_config_t::law. */\nextern const {prefix}_law_t {name}_law;")
    body = (f"{gains}\n{{\n{_body(prefix, built, language, 'gains', hoisting, depth_first)}\n}}\n\n"
            f"{step}\n{{\n{_body(prefix, built, language, 'step', hoisting, depth_first)}\n}}\n\n"
            f"const {prefix}_law_t {name}_law = {{{name}_gains, {name}_step, {g_macro}}};")
    return docs, body, g_macro, n_g


def emit_firmware(prefix: str, functions: list[BuiltFunction], language: Language, banner: str,
                  form_slots: tuple[tuple[int, float], ...], state_limits: tuple[float, ...],
                  depth_first: bool = True) -> dict[str, str]:
    """The firmware's files: ``<prefix>.h`` (sizes, the fixed form slots, every prototype and the
    sincosf the laws call) and one ``<prefix>_<function>.c`` per function, so that a build links
    what it uses. A control law comes whole (``<prefix>_control_<name>(x, r, c, k, u, c_next)``, the
    reference its tests call) and in two parts (`gain_hoisting`): ``_gains(k, g)``, what depends on
    the gains alone, and ``_step(x, r, c, g, u, c_next)``, the rest; ``<prefix>_control_<name>_law``
    holds both for the runtime.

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
    state_limits : tuple of float
        The bound of each controller-state slot (inf: none; `twip.derivation.control_laws.INTEGRATOR_LIMITS`).
    depth_first : bool
        Statements in `twip.codegen.schedule.depth_first` order (the default; False: CasADi's order, the
        baseline bench/firmware.py measures it against).
    """
    macro = prefix.upper()
    limits = ", ".join("INFINITY" if value == float("inf") else language.literal(value) for value in state_limits)
    laws = {b.spec.name: _law_parts(prefix, b, language, depth_first) for b in functions
            if b.spec.name.startswith("control_")}
    prototypes = "\n\n".join(f"{_doc(prefix, b)}\n{_signature(prefix, b, language)};"
                               + (f"\n\n{laws[b.spec.name][0]}" if b.spec.name in laws else "") for b in functions)
    g_max = max((n for *_, n in laws.values()), default=1)
    files = {f"{prefix}.h": Template(load_template("firmware.h.in")).substitute(
        banner=banner, guard=_macro_name(prefix, "H"), macros=_macros(prefix, functions), macro=macro,
        n_forms=len(form_slots), slots=", ".join(str(slot) for slot, _ in form_slots),
        values=", ".join(language.literal(value) for _, value in form_slots), prototypes=prototypes,
        prefix=prefix, real=language.real, g_max=g_max, limits=limits)}
    for b in functions:
        extra = f"\n\n{laws[b.spec.name][1]}" if b.spec.name in laws else ""
        whole = _body(prefix, b, language, depth_first=depth_first)
        files[f"{prefix}_{b.spec.name}.c"] = Template(load_template("model.c.in")).substitute(
            banner=banner, header=f"{prefix}.h", functions=f"{_signature(prefix, b, language)}\n{{\n{whole}\n}}{extra}")
    return files
