"""Call compiled generated C from Python through ctypes, checking every call.

Used by the tests and the main job's summary; the simulator has its own fast, unchecked binding
(`twip.simulation.loop.backends`). Outputs are allocated with a tail of sentinel values that must
survive each call, which catches writes past the end of an output array.
"""

from __future__ import annotations

import ctypes
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..codegen import SPECS
from ..codegen.flavours import parse_c_prefix
from ..codegen.registry import PARAMETER_PORT
from ..simulation.loop.host_build import compile_shared

#: Double-precision libm functions that must not appear in a float32 object.
DOUBLE_LIBM = frozenset({"sin", "cos", "sincos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh",
                         "tanh", "exp", "log", "sqrt", "pow", "fabs", "fmin", "fmax"})

_TAIL = 4
_SENTINEL = -1.2345e30


def undefined_symbols(library: Path) -> set[str]:
    """Names the library imports (``nm -D --undefined-only``), without version suffixes."""
    result = subprocess.run(["nm", "-D", "--undefined-only", str(library)],
                            capture_output=True, text=True, check=True)
    return {line.split()[-1].split("@")[0] for line in result.stdout.splitlines() if line.strip()}


@dataclass
class HostLibrary:
    """ctypes view of one compiled generated file.

    Parameters
    ----------
    library : Path
    prefix : str
        Symbol prefix, e.g. ``twip_derived_f32``.
    single : bool
        float32 (True) or double.
    with_params : bool
        The ``param`` flavour: every function takes the parameter vector last.
    """

    library: Path
    prefix: str
    single: bool
    with_params: bool

    def __post_init__(self):
        self._dll = ctypes.CDLL(str(self.library))
        self.dtype = np.float32 if self.single else np.float64
        self._specs = {spec.name: spec for spec in SPECS}

    def call(self, name: str, *inputs) -> tuple[np.ndarray, ...]:
        """Call ``<prefix>_<name>`` with 1-D inputs; returns its outputs as float64 arrays."""
        spec = self._specs[name]
        ports = spec.inputs + ((PARAMETER_PORT,) if self.with_params else ())
        if len(inputs) != len(ports):
            raise TypeError(f"{name}: expected {len(ports)} inputs ({', '.join(p.name for p in ports)})")
        c_real = ctypes.c_float if self.single else ctypes.c_double
        arrays = []
        for port, value in zip(ports, inputs):
            array = np.ascontiguousarray(value, dtype=self.dtype)
            if array.shape != (port.size,):
                raise ValueError(f"{name}: input {port.name} must have shape ({port.size},)")
            arrays.append(array)
        outputs = [np.full(port.size + _TAIL, _SENTINEL, dtype=self.dtype) for port, _ in spec.outputs]
        function = getattr(self._dll, f"{self.prefix}_{name}")
        function.restype = None
        function(*[a.ctypes.data_as(ctypes.POINTER(c_real)) for a in arrays + outputs])
        for (port, _), out in zip(spec.outputs, outputs):
            if not np.all(out[port.size:] == self.dtype(_SENTINEL)):
                raise AssertionError(f"{self.prefix}_{name} wrote past the end of {port.name}")
        return tuple(out[:port.size].astype(np.float64) for (port, _), out in zip(spec.outputs, outputs))


def build_and_load(source: Path, out_dir: Path) -> HostLibrary:
    """Compile a generated C file of generated/ and load it (precision and flavour from its name)."""
    _, flavour, single = parse_c_prefix(Path(source).stem)
    library = compile_shared(source, out_dir, single)
    return HostLibrary(library, Path(source).stem, single, with_params=flavour == "param")
