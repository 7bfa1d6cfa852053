"""The cycle estimate of twip.simulation.mcu.cycles: the TRM's issue cycles per instruction, pipelined
loads and stores, taken branches, and on the firmware's ELF."""

from __future__ import annotations

import pytest

from twip.simulation.mcu.cycles import BRANCH_REFILL, CycleCounter, Instruction, decode


@pytest.mark.parametrize("mnemonic, operands, cycles", [
    ("vadd.f32", "s0, s1, s2", 1), ("vmul.f32", "s0, s1, s2", 1), ("vmulle.f32", "s0, s1, s2", 1),
    ("vfma.f32", "s0, s1, s2", 3), ("vfms.f32", "s0, s1, s2", 3), ("vdiv.f32", "s0, s1, s2", 14),
    ("vsqrt.f32", "s0, s1", 14), ("vldr", "s15, [r3, #4]", 2), ("vstr", "s15, [sp, #8]", 2),
    ("ldr.w", "r3, [r0, #8]", 2), ("push", "{r4, r5, r6, lr}", 5), ("vpush", "{s16-s31}", 17),
    ("pop", "{r4, pc}", 3), ("bmi.w", "8a4c <x>", 1), ("sdiv", "r0, r1, r2", 7), ("movs", "r0, #1", 1),
])
def test_issue_cycles_of_the_trm(mnemonic, operands, cycles):
    assert decode(mnemonic, operands).cycles == cycles


def test_branches_and_memory_are_flagged():
    assert decode("b.n", "100 <x>").branch and decode("bl", "200 <f>").branch and decode("pop", "{r4, pc}").branch
    assert not decode("vadd.f32", "s0, s0, s1").branch
    assert decode("vldr", "s0, [r0]").memory and not decode("vmov.f32", "s0, s1").memory


def _counter():
    """Two blocks: a load pair and a branch at 0x100, an FMA and a load at 0x108 / 0x200."""
    table = {0x100: Instruction(2, True, False), 0x102: Instruction(2, True, False), 0x104: Instruction(1, False, True),
             0x108: Instruction(3, False, False), 0x200: Instruction(2, True, False)}
    return CycleCounter(table)


def test_neighbouring_loads_pipeline_and_taken_branches_refill():
    counter = _counter()
    counter.block(0x100, 6)                  # ldr, ldr (pipelined: 2 + 1), branch 1
    assert counter.cycles == 4
    counter.block(0x108, 2)                  # not where the last block ended: taken, + refill
    assert counter.cycles == 4 + 3 + BRANCH_REFILL
    fall_through = _counter()
    fall_through.block(0x100, 6)
    fall_through.block(0x106, 4)             # straight on: no refill
    assert fall_through.cycles == 4 + 3
    assert fall_through.fetched == 10


def test_a_wrong_cost_is_caught():
    """The wrong input: a table that prices VDIV like VMUL gives another estimate."""
    assert decode("vdiv.f32", "s0, s1, s2").cycles != decode("vmul.f32", "s0, s1, s2").cycles
    counter = _counter()
    counter.block(0x100, 6)
    assert counter.cycles != 2 + 2 + 1      # the pipelined second load is one cycle, not two
