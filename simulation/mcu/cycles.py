"""An estimate of Cortex-M4F cycles for the code the emulator runs (QEMU and unicorn count no cycles).

Each instruction of the ELF (from ``arm-none-eabi-objdump -d``) gets the issue cycles of the
Cortex-M4 Technical Reference Manual (ARM DDI 0439B, table 3-1 "Cortex-M4 instruction set summary"
and table 7-1 "FPU instruction set"): one for data processing, multiply, VADD/VSUB/VMUL/VNMUL,
VABS/VNEG/VMOV/VCMP/VMRS/VCVT; two for a single load or store (LDR, STR, VLDR, VSTR), one when it
follows another load or store (the TRM's pipelining of neighbouring single loads and stores); 1 + N
for LDM/STM/PUSH/POP and their FPU forms with N registers; three for the fused and chained
multiply-adds (VFMA, VFMS, VFNMA, VFNMS, VMLA, VMLS); 14 for VDIV and VSQRT; 2 to 12 for
SDIV/UDIV, taken as 7; a branch 1, plus a pipeline refill P = 2 (the TRM's 1 to 3) when it is
taken, which the emulator shows as the next block not starting where the last one ended.

The estimate assumes zero wait states (code in single-cycle memory). From an STM32F405's flash at
168 MHz (five wait states, 128-bit lines) sequential code arrives at most 16 bytes per 6 cycles
when the ART accelerator's cache misses; `CycleCounter.flash_bound` gives that bound as well.
"""

from __future__ import annotations

import bisect
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

#: Pipeline refill of a taken branch [cycles] (TRM: 1 to 3).
BRANCH_REFILL = 2
#: A 128-bit flash line every 6 cycles at five wait states (STM32F405 reference manual RM0090, 3.5.1).
FLASH_BYTES_PER_LINE, FLASH_CYCLES_PER_LINE = 16, 6

_LINE = re.compile(r"^\s*([0-9a-f]+):\s+(?:[0-9a-f]{4}(?: [0-9a-f]{4})?\s+)?([a-z][a-z0-9.]*)\s*(.*)$")
_SINGLE = {"vadd", "vsub", "vmul", "vnmul", "vabs", "vneg", "vmov", "vcmp", "vcmpe", "vmrs", "vmsr", "vcvt",
           "vcvtr"}
_CHAINED = {"vfma", "vfms", "vfnma", "vfnms", "vmla", "vmls", "vnmla", "vnmls"}
_LONG = {"vdiv": 14, "vsqrt": 14, "sdiv": 7, "udiv": 7}
_LOADS_STORES = re.compile(r"^(ldr|str|vldr|vstr)")
_MULTIPLE = re.compile(r"^(ldm|stm|push|pop|vpush|vpop|vldm|vstm)")
_BRANCHES = re.compile(r"^(b|bl|blx|bx|cbz|cbnz|tbb|tbh)$")
_CONDITIONS = ("eq", "ne", "cs", "cc", "hs", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt", "gt", "le", "al")


@dataclass(frozen=True)
class Instruction:
    """One decoded instruction: its issue cycles, whether it loads or stores one word, whether it
    branches."""

    cycles: int
    memory: bool
    branch: bool


def _base(mnemonic: str) -> str:
    """The mnemonic without size (.w, .n), data type (.f32) and condition suffixes."""
    name = mnemonic.split(".")[0]
    for condition in _CONDITIONS:
        if name.endswith(condition) and name[: -len(condition)] in _BASES:
            return name[: -len(condition)]
    return name


_BASES = _SINGLE | _CHAINED | set(_LONG) | {"b", "bl", "bx", "blx", "ldr", "str", "vldr", "vstr", "mov", "add", "sub",
                                             "cmp", "it", "ite", "itt", "mul", "and", "orr", "lsl", "lsr"}


def _registers(operands: str) -> int:
    """Registers in a register list such as ``{r4, r5, lr}`` or ``{s16-s31}``."""
    inside = operands[operands.find("{") + 1:operands.find("}")]
    count = 0
    for item in filter(None, (part.strip() for part in inside.split(","))):
        if "-" in item:
            low, high = (int(re.sub(r"\D", "", end)) for end in item.split("-"))
            count += high - low + 1
        else:
            count += 1
    return max(count, 1)


def decode(mnemonic: str, operands: str) -> Instruction:
    """The cost of one instruction (see the module docstring)."""
    base = _base(mnemonic)
    if base in _CHAINED:
        return Instruction(3, False, False)
    if base in _LONG:
        return Instruction(_LONG[base], False, False)
    if _MULTIPLE.match(base):
        return Instruction(1 + _registers(operands), False, base in ("pop",) and "pc" in operands)
    if _LOADS_STORES.match(base):
        return Instruction(3 if base.endswith("d") and base[:4] in ("ldrd", "strd") else 2, True,
                           base.startswith("ldr") and operands.startswith("pc"))
    return Instruction(1, False, bool(_BRANCHES.match(base)))


def disassemble(elf: Path, objdump: str = "arm-none-eabi-objdump") -> dict[int, Instruction]:
    """Address -> `Instruction` for every instruction of the ELF's code."""
    text = subprocess.run([objdump, "-d", "--no-show-raw-insn", str(elf)], check=True, capture_output=True,
                          text=True).stdout
    table = {}
    for line in text.splitlines():
        match = _LINE.match(line)
        if match and not match.group(2).startswith("."):
            table[int(match.group(1), 16)] = decode(match.group(2), match.group(3))
    return table


class CycleCounter:
    """Cycles of the blocks the emulator runs, by `disassemble`'s table.

    Attributes
    ----------
    cycles : int
        Estimated core cycles so far (zero wait states).
    fetched : int
        Bytes of code executed so far (for `flash_bound`).
    """

    def __init__(self, table: dict[int, Instruction]):
        self._table = table
        self._addresses = sorted(table)
        self._blocks: dict[tuple[int, int], tuple[int, bool, bool, bool]] = {}
        self._previous_end: int | None = None
        self._previous_branch = self._previous_memory = False
        self.cycles = 0
        self.fetched = 0

    def _block(self, address: int, size: int) -> tuple[int, bool, bool, bool]:
        """(cycles, starts with a load/store, ends with a load/store, ends with a branch)."""
        start = bisect.bisect_left(self._addresses, address)
        stop = bisect.bisect_left(self._addresses, address + size)
        instructions = [self._table[a] for a in self._addresses[start:stop]]
        cycles, previous = 0, False
        for instruction in instructions:
            cycles += instruction.cycles - (1 if instruction.memory and previous and instruction.cycles == 2 else 0)
            previous = instruction.memory
        if not instructions:
            return 0, False, False, False
        return cycles, instructions[0].memory, instructions[-1].memory, instructions[-1].branch

    def block(self, address: int, size: int) -> None:
        """Account for one executed block (the emulator's translated block at `address`)."""
        key = (address, size)
        if key not in self._blocks:
            self._blocks[key] = self._block(address, size)
        cycles, first_memory, last_memory, branch = self._blocks[key]
        if self._previous_branch and address != self._previous_end:
            cycles += BRANCH_REFILL
        if first_memory and self._previous_memory and address == self._previous_end:
            cycles -= 1
        self.cycles += cycles
        self.fetched += size
        self._previous_end, self._previous_branch, self._previous_memory = address + size, branch, last_memory

    def flash_bound(self, cycles: int, fetched: int) -> int:
        """At least `cycles`, and at least the flash line fetches `fetched` bytes of sequential code
        need at five wait states with no ART cache hit."""
        return max(cycles, -(-fetched // FLASH_BYTES_PER_LINE) * FLASH_CYCLES_PER_LINE)
