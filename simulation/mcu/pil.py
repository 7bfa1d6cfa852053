"""Processor in the loop: the cross-compiled controllers run on an emulated Cortex-M4F (unicorn).

`Target` loads an ELF (pyelftools), runs its own startup code up to ``main`` (which enables the FPU
through CPACR, copies .data and zeroes .bss), then calls functions by symbol with the AAPCS: the
first four arguments in r0-r3, the rest on the stack, the return address a stop point. It counts
the instructions each call executes (per translated block, from the Thumb-2 encoding widths).

`PilBackend` is a `twip.simulation.loop.backends.Backend`: the plant is the host's double code (another
backend's ``xdot``), the controller the target's. Each step writes x, r, c, k at the ELF's
``twip_pil_*`` buffers (``firmware/src/pil.c``), calls the generated step and reads u, c_next and,
when the ELF's laws have them, diag back. The firmware's laws (generated/<model>/firmware/) have no
diagnostics: the step then reports them as NaN but ``saturated``, which it reads off the torques
(the law holds a limited torque at exactly the float32 limit). Their nominal model is compiled in,
so the run's nominal parameters must be the baked values; their forms are fixed
(`twip.codegen.emit_firmware.FIRMWARE_FORMS`), so the run's gains must select those.

Build the ELFs with ``make firmware`` (``build/firmware/twip-pil.elf``, the firmware's float32 laws,
and ``twip-pil-f64.elf``, the host's double laws in software double).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from elftools.elf.constants import SH_FLAGS
from elftools.elf.elffile import ELFFile
from unicorn import UC_ARCH_ARM, UC_HOOK_BLOCK, UC_MODE_MCLASS, UC_MODE_THUMB, Uc, UcError
from unicorn import arm_const as arm

from ...codegen.flavours import python_module
from ...params.names import GAIN_NAMES, PARAMETER_NAMES, ControllerState, Diagnostic, Gain, State, Torque
from ..loop.backends import Backend, NumpyBackend, generated_module
from .cycles import CycleCounter, disassemble

#: Default firmware ELFs of ``make firmware``.
DEFAULT_ELF = Path(__file__).resolve().parents[2] / "build" / "firmware" / "twip-pil.elf"
#: The core emulated (firmware/targets/cortex-m4f.mk, TARGET_UNICORN_CPU).
DEFAULT_CPU = "CORTEX_M4"
#: CPACR value with CP10 and CP11 in full access: the FPU on.
_CPACR_FPU = 0xF << 20
#: Instructions a call may run before the harness calls it a hang.
MAX_INSTRUCTIONS = 10_000_000


class PilError(RuntimeError):
    """The target faulted, hung, or the ELF lacks what the harness needs."""


def _thumb_instructions(code: bytes) -> int:
    """Instructions in a run of Thumb-2 code: a halfword 0b11101/0b11110/0b11111... starts a 32-bit one."""
    count, offset = 0, 0
    while offset + 1 < len(code):
        first = code[offset + 1] >> 3
        offset += 4 if first in (0b11101, 0b11110, 0b11111) else 2
        count += 1
    return count


#: What `PilLoop` reads, writes and calls in the ELF (firmware/src/pil.c).
LOOP_SYMBOLS = ("main", "twip_pil_loop", "twip_pil_loop_reals", "twip_pil_loop_integers", "twip_pil_laws",
                "twip_loop_init_flat", "twip_loop_step", "twip_pil_frame", "twip_pil_reference",
                "twip_pil_loop_output", "twip_pil_loop_c", "twip_pil_loop_rejected")


def loop_elf_problem(elf: Path) -> str | None:
    """Why `elf` cannot run `PilLoop` (not an ELF, no symbol table, a symbol of `LOOP_SYMBOLS` missing:
    another firmware's image), or None."""
    from elftools.common.exceptions import ELFError

    try:
        with open(elf, "rb") as stream:
            table = ELFFile(stream).get_section_by_name(".symtab")
            names = {symbol.name for symbol in table.iter_symbols()} if table is not None else set()
    except (OSError, ELFError) as exc:
        return f"not an ELF image ({exc})"
    if table is None:
        return "an ELF without a symbol table"
    missing = [name for name in LOOP_SYMBOLS if name not in names]
    more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
    return f"not the PIL image: it lacks {', '.join(missing[:3])}{more}" if missing else None


class Target:
    """An ELF on an emulated Cortex-M, booted to ``main``.

    Parameters
    ----------
    elf : Path
    cpu : str
        A unicorn ``UC_CPU_ARM_*`` name, e.g. ``"CORTEX_M4"``.
    cycles : bool
        Also estimate the cycles each call takes (`twip.simulation.mcu.cycles`; needs objdump).
    """

    def __init__(self, elf: Path, cpu: str = DEFAULT_CPU, cycles: bool = False):
        self.elf = Path(elf)
        self.symbols: dict[str, tuple[int, int]] = {}
        self._uc = uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB | UC_MODE_MCLASS)
        uc.ctl_set_cpu_model(getattr(arm, f"UC_CPU_ARM_{cpu}"))
        with open(self.elf, "rb") as stream:
            elf_file = ELFFile(stream)
            regions = set()
            for section in elf_file.iter_sections():
                if section["sh_flags"] & SH_FLAGS.SHF_ALLOC and section["sh_size"]:
                    start, end = section["sh_addr"], section["sh_addr"] + section["sh_size"]
                    regions |= set(range(start >> 16, ((end - 1) >> 16) + 1))
            for segment in elf_file.iter_segments():
                if segment["p_type"] == "PT_LOAD" and segment["p_filesz"]:
                    start = segment["p_paddr"]
                    regions |= set(range(start >> 16, ((start + segment["p_filesz"] - 1) >> 16) + 1))
            for block in sorted(regions):
                uc.mem_map(block << 16, 1 << 16)
            uc.mem_map(0xE000E000, 0x1000)  # system control space, as RAM: CPACR writes land here
            for segment in elf_file.iter_segments():
                if segment["p_type"] == "PT_LOAD" and segment["p_filesz"]:
                    uc.mem_write(segment["p_paddr"], segment.data())
            for symbol in elf_file.get_section_by_name(".symtab").iter_symbols():
                if symbol.name:
                    self.symbols[symbol.name] = (symbol["st_value"], symbol["st_size"])
        self.instructions = 0
        self.counter = CycleCounter(disassemble(self.elf)) if cycles else None
        self.result = 0
        self._block_sizes: dict[tuple[int, int], int] = {}
        uc.hook_add(UC_HOOK_BLOCK, self._count)
        self._stop = self.address("main") & ~1
        # Boot: SP and the reset vector from the vector table, run the startup code to main.
        initial_sp, reset = (int.from_bytes(uc.mem_read(a, 4), "little") for a in (0, 4))
        if reset == 0:
            vectors = self.address("vectors") if "vectors" in self.symbols else 0
            initial_sp, reset = (int.from_bytes(uc.mem_read(vectors + a, 4), "little") for a in (0, 4))
        self._stack_top = initial_sp
        uc.reg_write(arm.UC_ARM_REG_SP, initial_sp)
        # The real MCU's CPACR enables the FPU when the startup code writes it; unicorn's lives in a
        # coprocessor register, so the harness mirrors the write (and checks the code did write it).
        self._run(reset, self._stop)
        cpacr = int.from_bytes(uc.mem_read(0xE000ED88, 4), "little")
        if cpacr & _CPACR_FPU != _CPACR_FPU:
            raise PilError(f"{self.elf}: the startup code did not enable the FPU (CPACR = {cpacr:#x})")
        uc.reg_write(arm.UC_ARM_REG_C1_C0_2, uc.reg_read(arm.UC_ARM_REG_C1_C0_2) | _CPACR_FPU)
        uc.reg_write(arm.UC_ARM_REG_FPEXC, 0x40000000)

    def _count(self, uc, address, size, _):
        key = (address, size)
        count = self._block_sizes.get(key)
        if count is None:
            count = self._block_sizes[key] = _thumb_instructions(bytes(uc.mem_read(address, size)))
        self.instructions += count
        if self.counter is not None:
            self.counter.block(address, size)

    def _run(self, start: int, until: int) -> None:
        try:
            self._uc.emu_start(start | 1, until, count=MAX_INSTRUCTIONS)
        except UcError as error:
            pc = self._uc.reg_read(arm.UC_ARM_REG_PC)
            raise PilError(f"{self.elf}: {error} at pc {pc:#x}") from error
        if self._uc.reg_read(arm.UC_ARM_REG_PC) & ~1 != until:
            raise PilError(f"{self.elf}: no return after {MAX_INSTRUCTIONS} instructions")

    def address(self, name: str) -> int:
        """The address of a symbol; PilError naming it when the ELF has none."""
        if name not in self.symbols:
            raise PilError(f"{self.elf}: no symbol '{name}'")
        return self.symbols[name][0]

    def write(self, name: str, values: np.ndarray) -> None:
        """Write an array at a symbol (at most the symbol's size)."""
        data = np.ascontiguousarray(values).tobytes()
        address, size = self.symbols[name]
        if len(data) > size:
            raise PilError(f"{self.elf}: {len(data)} bytes do not fit in '{name}' ({size} bytes)")
        self._uc.mem_write(address, data)

    def read(self, name: str, dtype, count: int | None = None) -> np.ndarray:
        """The array at a symbol (its whole size unless `count` is given)."""
        address, size = self.symbols[name]
        itemsize = np.dtype(dtype).itemsize
        return np.frombuffer(bytes(self._uc.mem_read(address, (count or size // itemsize) * itemsize)), dtype)

    def read_at(self, address: int, dtype, count: int) -> np.ndarray:
        """`count` values of `dtype` at `address`."""
        itemsize = np.dtype(dtype).itemsize
        return np.frombuffer(bytes(self._uc.mem_read(address, count * itemsize)), dtype)

    def pointer(self, name: str) -> int:
        """The address a pointer at symbol `name` holds."""
        return int(self.read(name, np.uint32, 1)[0])

    def call(self, name: str, *args: int) -> int:
        """Call function `name` with integer (pointer) arguments; returns the instructions it ran
        (its return value, r0, is then in `result`; with a cycle counter, the call's estimated cycles
        and bytes of code executed are in `last_cycles` and `last_fetched`)."""
        uc = self._uc
        sp = self._stack_top - 4 * max(0, len(args) - 4)
        sp &= ~7
        for i, value in enumerate(args[4:]):
            uc.mem_write(sp + 4 * i, int(value).to_bytes(4, "little"))
        for register, value in zip((arm.UC_ARM_REG_R0, arm.UC_ARM_REG_R1, arm.UC_ARM_REG_R2, arm.UC_ARM_REG_R3),
                                   args[:4]):
            uc.reg_write(register, value)
        uc.reg_write(arm.UC_ARM_REG_SP, sp)
        uc.reg_write(arm.UC_ARM_REG_LR, self._stop | 1)
        before = self.instructions
        counter = self.counter
        cycles_before, fetched_before = (counter.cycles, counter.fetched) if counter else (0, 0)
        self._run(self.address(name), self._stop)
        self.result = uc.reg_read(arm.UC_ARM_REG_R0)
        if counter is not None:
            self.last_cycles, self.last_fetched = counter.cycles - cycles_before, counter.fetched - fetched_before
        return self.instructions - before


class PilBackend:
    """A `Backend` whose controller runs on the emulated target and whose plant is the host's.

    Parameters
    ----------
    model : {"derived", "paper"}
    elf : Path
        Built by ``make firmware`` (default ``build/firmware/twip-pil.elf``).
    plant : Backend, optional
        Whose ``xdot`` integrates the plant (default ``NumpyBackend(model)``; the plant is double).
    prefix : str, optional
        Symbol prefix of the laws (default ``twip_<model>_fw_``; ``twip_<model>_`` for the float64 ELF).
    cpu : str
        The emulated core.
    cycles : bool
        Also estimate cycles per step (`twip.simulation.mcu.cycles`).
    parts : bool
        Run a law that comes in two parts (the firmware's) as the runtime does: its gains part when
        the gains change, its step every period with the controller state updated in place (c_next is
        c); False: the whole law every period (the reference).

    Attributes
    ----------
    instructions : dict of str to list of int
        Instructions per step of each controller called, in call order (for a law in two parts, its
        step: the gains part runs once per change of the gains, counted in `gains_instructions`).
    gains_instructions : dict of str to list of int
        Instructions of each call of a law's gains part.
    cycles : dict of str to list of (int, int)
        With `cycles`: estimated cycles at zero wait states and the flash bound of each step.
    """

    def __init__(self, model: str, elf: Path = DEFAULT_ELF, plant: Backend | None = None,
                 prefix: str | None = None, cpu: str = DEFAULT_CPU, cycles: bool = False, parts: bool = True):
        self.model = model
        self.code = generated_module(model)
        plant = plant or NumpyBackend(model)
        self.xdot, self.dc_motor = plant.xdot, plant.dc_motor
        self.target = Target(elf, cpu, cycles)
        self.prefix = f"twip_{model}_fw_" if prefix is None else prefix
        self.parts = parts
        self.diagnostics = "twip_pil_diag" in self.target.symbols
        baked = importlib.import_module(python_module(model, "baked"))
        self._baked = np.array([baked.PARAMETER_VALUES[name] for name in PARAMETER_NAMES])
        size, n = self.target.symbols["twip_pil_x"][1], len(State)
        self.dtype = {4 * n: np.float32, 8 * n: np.float64}.get(size)
        if self.dtype is None:
            raise PilError(f"{elf}: twip_pil_x holds {size} bytes, not {n} floats or doubles")
        self.instructions: dict[str, list[int]] = {}
        self.gains_instructions: dict[str, list[int]] = {}
        self.cycles: dict[str, list[tuple[int, int]]] = {}

    def estimators(self) -> PilEstimators:
        """The estimator steps on this backend's target (`PilEstimators`), for an observer's functions."""
        return PilEstimators(self.target, self.model)

    def controller(self, name: str) -> Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The step of firmware law `name` on the emulated core, as ``(x, r, c, k, p) -> (u, c_next, diag)``."""
        target, dtype = self.target, self.dtype
        function = self.prefix + name
        target.address(function)
        counts = self.instructions.setdefault(name, [])
        cycles = self.cycles.setdefault(name, [])
        # A law in two parts (the firmware's, twip.codegen.emit_c.gain_hoisting): its gains part runs
        # when k changes, as twip_ctrl_init does, and only the step is counted.
        split = self.parts and f"{function}_step" in target.symbols and "twip_pil_g" in target.symbols
        inputs = ("twip_pil_x", "twip_pil_r", "twip_pil_c", "twip_pil_g" if split else "twip_pil_k")
        # ... and with its state updated in place, as twip_ctrl_step calls it (c_next is c: the step then
        # leaves the slots of other laws' states alone)
        outputs = (("twip_pil_u", len(Torque)), ("twip_pil_c" if split else "twip_pil_c_next", len(ControllerState)),
                   ("twip_pil_diag", len(Diagnostic)))[:3 if self.diagnostics else 2]
        addresses = [target.address(symbol) for symbol in inputs + tuple(o for o, _ in outputs)]
        forms = () if self.diagnostics else _firmware_forms(GAIN_NAMES)
        limit_index, saturated_index = Gain.torque_limit, Diagnostic.saturated
        called = f"{function}_step" if split else function
        gains_of: list[bytes] = []
        gains_counts = self.gains_instructions.setdefault(name, [])

        def set_gains(k):
            data = np.asarray(k, dtype=dtype).tobytes()
            if gains_of and gains_of[0] == data:
                return
            gains_of[:] = [data]
            target.write("twip_pil_k", np.asarray(k, dtype=dtype))
            gains_counts.append(target.call(f"{function}_gains", target.address("twip_pil_k"),
                                            target.address("twip_pil_g")))

        def step(x, r, c, k, p):
            if not np.allclose(p, self._baked, rtol=1e-12, atol=0.0):
                raise ValueError(f"the firmware's laws have the baked model {self._baked.tolist()}; "
                                 f"the run's nominal parameters are {np.asarray(p).tolist()}")
            for index, name, value in forms:
                if k[index] != value:
                    raise ValueError(f"the firmware's laws compute {name} = {value:g}; the run's gains hold "
                                     f"{k[index]:g} (twip.codegen.emit_firmware.FIRMWARE_FORMS)")
            if split:
                set_gains(k)
            for symbol, value in zip(inputs[:3] if split else inputs, (x, r, c, k)):
                target.write(symbol, np.asarray(value, dtype=dtype))
            counts.append(target.call(called, *addresses))
            if target.counter is not None:
                cycles.append((target.last_cycles, target.counter.flash_bound(target.last_cycles, target.last_fetched)))
            values = [target.read(symbol, dtype, n).astype(np.float64) for symbol, n in outputs]
            if not self.diagnostics:
                diag = np.full(len(Diagnostic), np.nan)
                diag[saturated_index] = float(np.any(np.abs(values[0]) >= dtype(k[limit_index])))
                values.append(diag)
            return tuple(values)

        return step


class PilLoop:
    """The vehicle's loop, ``twip_loop_step`` of firmware/src/twip_loop.c, on the emulated target: the
    same C and the same flat settings as `twip.simulation.loop.loop_run.HostLoop`, so either runs
    `LoopRunner.per_step` (``loop=``).

    `twip_loop_init_flat` runs once on the target on the settings written at ``twip_pil_loop_reals``
    and ``twip_pil_loop_integers`` (the law from ``twip_pil_laws`` by its index); each step writes the
    frame at ``twip_pil_frame`` and the reference at ``twip_pil_reference``, calls ``twip_loop_step``
    and reads ``twip_pil_loop_output`` and the controller's state back (firmware/src/pil.c).

    Parameters
    ----------
    target : Target
        A ``twip-pil.elf`` (the firmware's float32 build), with ``cycles=True`` for `cycles`.
    settings : twip.simulation.loop.loop_run.LoopSettings

    Attributes
    ----------
    instructions : list of int
        Instructions of each step.
    cycles : list of (int, int)
        With a cycle counter: each step's estimated cycles at zero wait states and the flash bound.
    """

    #: Words of twip_loop_frame_t and twip_loop_output_t (firmware/include/twip_loop.h).
    FRAME_WORDS, OUTPUT_WORDS = 14, 2 * len(Torque) + len(State) + 1

    def __init__(self, target: Target, settings):
        self.target = target
        address = target.address
        target.write("twip_pil_loop_reals", np.asarray(settings.reals, np.float32))
        target.write("twip_pil_loop_integers", np.asarray(settings.integers, np.int32))
        laws = target.read("twip_pil_laws", np.uint32)
        index = int(settings.integers[0])
        if not 0 <= index < len(laws):
            raise ValueError(f"law index {index}: the ELF has {len(laws)} laws")
        self._loop = address("twip_pil_loop")
        target.call("twip_loop_init_flat", self._loop, int(laws[index]), address("twip_pil_loop_reals"),
                    address("twip_pil_loop_integers"))
        status = int(np.uint32(target.result).view(np.int32))
        if status != 0:
            raise ValueError(f"twip_loop_init refused the settings: status {status} (twip_ctrl_status_t)")
        self._c, self._rejected = target.pointer("twip_pil_loop_c"), target.pointer("twip_pil_loop_rejected")
        self._arguments = (self._loop, address("twip_pil_frame"), address("twip_pil_reference"),
                           address("twip_pil_loop_output"))
        self.instructions: list[int] = []
        self.cycles: list[tuple[int, int]] = []

    @property
    def rejected(self) -> int:
        """Ranges the gate left out since the reset (twip_loop_t::rejected)."""
        return int(self.target.read_at(self._rejected, np.uint32, 1)[0])

    def step(self, readings, reference) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """One period of `twip_loop_step` on a `SensorReadings` and a reference (7,): (duty, tau, x_hat,
        c, faults) as `HostLoop.step`."""
        counts = np.asarray(np.asarray(readings.counts, np.int64) & 0xFFFFFFFF, np.uint32)
        return self.step_frame(readings.ranges, readings.uwb_new, readings.gyro, readings.accel, readings.imu_new,
                               counts, reference)

    def step_frame(self, ranges, uwb_new, gyro, accel, imu_new, counts, reference):
        """One period on a frame's fields."""
        target = self.target
        frame = np.zeros(self.FRAME_WORDS, np.uint32)
        floats = frame.view(np.float32)
        floats[0:4] = np.asarray(ranges, np.float32)
        frame[4] = int(bool(uwb_new))
        floats[5:8], floats[8:11] = np.asarray(gyro, np.float32), np.asarray(accel, np.float32)
        frame[11] = int(bool(imu_new))
        frame[12:14] = np.asarray(counts, np.uint32)
        target.write("twip_pil_frame", frame)
        target.write("twip_pil_reference", np.asarray(reference, np.float32))
        self.instructions.append(target.call("twip_loop_step", *self._arguments))
        if target.counter is not None:
            self.cycles.append((target.last_cycles, target.counter.flash_bound(target.last_cycles,
                                                                               target.last_fetched)))
        out = target.read("twip_pil_loop_output", np.uint32, self.OUTPUT_WORDS)
        values = out[:-1].view(np.float32).astype(float)
        nu = len(Torque)
        c = target.read_at(self._c, np.float32, len(ControllerState)).astype(float)
        return values[:nu], values[nu:2 * nu], values[2 * nu:], c, int(out[-1])


def _firmware_forms(gain_names: tuple[str, ...]) -> tuple[tuple[int, str, float], ...]:
    """(slot, name, value) of each gain the firmware's laws fix."""
    from ...codegen.emit_firmware import FIRMWARE_FORMS  # CasADi, only for the firmware's ELFs

    return tuple((gain_names.index(name), name, value) for name, value in FIRMWARE_FORMS.items())


class PilEstimators(Mapping):
    """The estimator steps of twip.derivation.estimators run on the emulated target: a mapping name ->
    callable like `twip.simulation.sensing.observers.estimator_function`, for
    ``make_observer(..., functions=PilEstimators(backend.target))``.

    Each call writes the inputs (in the ELF's float type) one after another into ``twip_pil_scratch``,
    calls ``<prefix><name>`` with pointers to them and to its outputs, and reads the outputs back: the
    estimators' state (the EKF's covariance, the tilt filter's) round-trips through float32 as it
    would live on the MCU.

    Parameters
    ----------
    target : Target
        The controller's target (`PilBackend.target`), so controller and estimators share one core.
    model : {"derived", "paper"}
        Whose generated firmware the ELF holds.
    prefix : str, optional
        Symbol prefix (default the model's firmware, ``twip_<model>_fw_``).

    Attributes
    ----------
    instructions : dict of str to list of int
        Instructions per call of each step.
    """

    def __init__(self, target: Target, model: str = "derived", prefix: str | None = None):
        self.target = target
        self.prefix = f"twip_{model}_fw_" if prefix is None else prefix
        self._ports = {name: (list(sizes_in), list(sizes_out))
                       for name, (sizes_in, sizes_out) in generated_module(model).ESTIMATORS.items()}
        size = target.symbols["twip_pil_scratch"][1]
        self.dtype = np.float32 if size == 4 * 256 else np.float64
        self.instructions: dict[str, list[int]] = {}

    def __getitem__(self, name: str) -> Callable[..., tuple[np.ndarray, ...]]:
        if name not in self._ports:
            raise KeyError(name)
        inputs, outputs = self._ports[name]
        target, dtype = self.target, self.dtype
        function = self.prefix + name
        target.address(function)
        base = target.address("twip_pil_scratch")
        itemsize = np.dtype(dtype).itemsize
        offsets = np.concatenate([[0], np.cumsum(inputs + outputs)])
        if offsets[-1] > 256:
            raise PilError(f"{target.elf}: {name} needs {offsets[-1]} values of scratch, the ELF has 256")
        counts = self.instructions.setdefault(name, [])

        def step(*values):
            if len(values) != len(inputs):
                raise TypeError(f"{name}: {len(inputs)} inputs, got {len(values)}")
            data = np.zeros(offsets[-1], dtype)
            for value, start, n in zip(values, offsets, inputs):
                array = np.asarray(value, dtype=float).reshape(-1)
                if array.size != n:
                    raise ValueError(f"{name}: an input of {n} values got {array.size}")
                data[start:start + n] = array
            target.write("twip_pil_scratch", data)
            counts.append(target.call(function, *(base + itemsize * int(o) for o in offsets[:-1])))
            result = target.read("twip_pil_scratch", dtype, int(offsets[-1])).astype(np.float64)
            return tuple(result[offsets[len(inputs) + i]:offsets[len(inputs) + i + 1]] for i in range(len(outputs)))

        return step

    def __iter__(self):
        return iter(self._ports)

    def __len__(self) -> int:
        return len(self._ports)
