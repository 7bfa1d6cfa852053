"""The firmware's statement order (twip.codegen.schedule.depth_first) on small graphs."""

from __future__ import annotations

from twip.codegen.schedule import depth_first


def _valid(order, operands):
    position = {statement: i for i, statement in enumerate(order)}
    return sorted(order) == sorted(operands) and all(
        position[o] < position[s] for s, ops in operands.items() for o in ops)


def test_each_output_follows_its_tree_larger_operand_first():
    # 0..2 leaves; 3 = f(0, 1); 4 = g(3, 2): operand 3 (three statements) before leaf 2;
    # 5 = h(2): a second output, computed after the first; 6 = store of 4, 7 = store of 5
    operands = {0: [], 1: [], 2: [], 3: [0, 1], 4: [2, 3], 5: [2], 6: [4], 7: [5]}
    order = depth_first(operands, [6, 7])
    assert _valid(order, operands)
    assert order == [0, 1, 3, 2, 4, 6, 5, 7]


def test_a_shared_value_is_computed_once_before_its_first_reader():
    operands = {0: [], 1: [0], 2: [0, 1], 3: [2], 4: [1], 5: [4]}
    order = depth_first(operands, [3, 5])
    assert _valid(order, operands) and order.index(1) < order.index(2) < order.index(3) < order.index(4)


def test_the_order_differs_from_the_numbering_where_a_later_tree_is_larger():
    """The wrong input for a no-op: CasADi's numbering computes the small leaf 0 first; depth first
    computes the larger tree (1, 2, 3) first, so the test can tell the two apart."""
    operands = {0: [], 1: [], 2: [1], 3: [2], 4: [0, 3], 5: [4]}
    order = depth_first(operands, [5])
    assert _valid(order, operands) and order[:3] == [1, 2, 3] and order != sorted(operands)


def test_statements_no_output_reads_are_kept_at_the_end():
    operands = {0: [], 1: [0], 2: [0], 3: [1]}
    assert depth_first(operands, [3]) == [0, 1, 3, 2]
