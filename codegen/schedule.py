"""The order the firmware's C evaluates a law's statements in: each output's tree depth first, larger
subtree first.

CasADi lists a Function's operations in the order its graph was built, so a value is often computed
long before its use and held across hundreds of others: on the Cortex-M4F's 32 single registers the
2S-B step then spilled 29 values to the stack and reloaded them 42 times (71 of its 764 instructions),
and GCC's -O2 does not move statements that far (nor did -fsched-pressure, -O3, -frename-registers or
the other flags tried). `depth_first` lists the same statements so that each output is computed
just before it is written, and among the operands of a statement the one whose tree holds more
statements is computed first: Sethi and Ullman's order for a tree, where the larger subtree's
registers are free again before the smaller one's are taken. On a graph with shared values the
statement count stands in for the registers a tree needs (it measured better than Ershov numbers on
2S-B: 697 against 725 instructions).

The statements, their operands and so every rounding stay the same: only their order changes (GCC
contracts a product into a fused multiply-add by data flow, not by order; tests/test_firmware_laws.py
compares the target's results bit for bit with CasADi's order).
"""

from __future__ import annotations


def depth_first(operands: dict[int, list[int]], roots: list[int]) -> list[int]:
    """The statements of `operands` in depth-first order.

    Parameters
    ----------
    operands : dict of int to list of int
        Statement -> the statements whose values it reads; statement numbers ascend in an order that
        computes every operand before its reader (CasADi's).
    roots : list of int
        The statements nothing reads (the outputs' stores), in the order they are written.

    Returns
    -------
    list of int
        Every statement of `operands` once: the roots in their order, each preceded by the statements
        it needs that no earlier root needed, a statement's operand with the most statements in its
        tree first (ties: the lower number first). Statements no root needs follow in number order.
    """
    size: dict[int, int] = {}
    for statement in sorted(operands):   # operands are numbered before their readers: one pass
        size[statement] = 1 + sum(size[operand] for operand in set(operands[statement]))
    order: list[int] = []
    done: set[int] = set()
    for root in roots:
        stack = [(root, False)]
        while stack:   # an explicit stack: a law's trees are deeper than Python's recursion limit
            statement, expanded = stack.pop()
            if statement in done:
                continue
            if expanded:
                done.add(statement)
                order.append(statement)
                continue
            stack.append((statement, True))
            # pushed smallest first, so that the largest tree is popped, and computed, first
            for operand in sorted(set(operands[statement]), key=lambda o: (size[o], -o)):
                if operand not in done:
                    stack.append((operand, False))
    return order + [statement for statement in sorted(operands) if statement not in done]
