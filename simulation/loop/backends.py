"""Where the generated code of a closed loop runs: the `Backend` protocol and its two hosts.

A backend gives the plant's right-hand side ``xdot(x, u, p)`` and each controller step
``control(x, r, c, k, p) -> (u, c_next, diag)``, both of the ``param`` flavour, and the generated
NumPy module as `code` for the slot names. `NumpyBackend` evaluates the generated NumPy code (no
compiler needed); `CBackend` the generated C compiled on the host and called through ctypes, about
2.5 times faster per run (``make bench`` measures it). A processor-in-the-loop harness fits the same
protocol.
"""

from __future__ import annotations

import ctypes
import importlib
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Protocol

import numpy as np

from ...codegen.flavours import c_prefix, python_module
from ...params.names import ControllerState, Diagnostic, Gain, Parameter, Reference, State, Torque, check_model_name
from .host_build import compile_shared

#: Where the generated code is: generated/ of this installation.
GENERATED_DIR = Path(__file__).resolve().parents[2] / "generated"


class Backend(Protocol):
    """What `twip.simulation.simulate` needs of the code it runs."""

    model: str
    code: ModuleType
    """The generated NumPy module (``param`` flavour): STATE, PARAMETERS, GAINS, ... slot names."""

    def xdot(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The plant's right-hand side."""

    def controller(self, name: str) -> Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The step ``(x, r, c, k, p) -> (u, c_next, diag)`` of the generated function `name`."""

    def dc_motor(self, x: np.ndarray, u: np.ndarray, motor: np.ndarray, p: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The torques DC gearmotors give for commanded torques u, and their duties."""


def generated_module(model: str) -> ModuleType:
    """The generated NumPy module of `model` with parameters as a run-time input."""
    return importlib.import_module(python_module(check_model_name(model), "param"))


class NumpyBackend:
    """The generated NumPy code (``param`` flavour) of one model."""

    def __init__(self, model: str):
        self.model = model
        self.code = generated_module(model)
        self.xdot = self.code.xdot
        self.dc_motor = self.code.dc_motor

    def controller(self, name: str) -> Callable:
        """The controller step ``(x, r, c, k, p) -> (u, c_next, diag)`` of generated function `name`."""
        return getattr(self.code, name)


class MixedBackend:
    """The plant of one backend with the controllers of another: the paper's printed model as the
    controller's nominal model, the derived model as the plant. Slot names are the plant's (both
    models have the same)."""

    def __init__(self, plant, controllers):
        self.model = f"{controllers.model}-on-{plant.model}"
        self.code, self.xdot, self.dc_motor = plant.code, plant.xdot, plant.dc_motor
        self._controllers = controllers

    def controller(self, name: str) -> Callable:
        """The controller step of generated function `name`, of the controllers' model."""
        return self._controllers.controller(name)


class _CFunction:
    """A generated C function bound to preallocated buffers of its precision."""

    def __init__(self, function, sizes_in, sizes_out, single=False, always_tuple=False):
        self._always_tuple = always_tuple
        dtype, real = (np.float32, ctypes.c_float) if single else (np.float64, ctypes.c_double)
        self._inputs = [np.zeros(n, dtype=dtype) for n in sizes_in]
        self._outputs = [np.zeros(n, dtype=dtype) for n in sizes_out]
        pointer = ctypes.POINTER(real)
        self._pointers = [a.ctypes.data_as(pointer) for a in self._inputs + self._outputs]
        function.restype = None
        function.argtypes = [pointer] * len(self._pointers)
        self._function = function

    def __call__(self, *args):
        for buffer, value in zip(self._inputs, args):
            buffer[:] = value
        self._function(*self._pointers)
        copies = tuple(out.astype(np.float64) for out in self._outputs)
        return copies if len(copies) > 1 or self._always_tuple else copies[0]


class CBackend:
    """The generated C (``param`` flavour) of one model, compiled on the host.

    The plant is always the double code. The controller is the double code, or with
    ``single=True`` the float32 code an MCU runs: each call rounds its arguments to float32, and
    the controller state it returns is float32-exact.

    Parameters
    ----------
    model : {"derived", "paper"}
    build_dir : Path
        Where the shared libraries are compiled.
    generated : Path
        The folder of generated code (default: generated/ of this installation).
    single : bool
        Run the float32 controller.
    """

    def __init__(self, model: str, build_dir: Path, generated: Path = GENERATED_DIR, single: bool = False):
        self.model = model
        self.code = generated_module(model)  # slot names
        self._single = single
        self._libraries = {}
        for precision in {False, single}:
            prefix = c_prefix(model, "param", precision)
            library = compile_shared(Path(generated) / model / f"{prefix}.c", Path(build_dir), single=precision)
            self._libraries[precision] = (ctypes.CDLL(str(library)), prefix)
        self._sizes = n = {"x": len(State), "u": len(Torque), "p": len(Parameter),
                           "r": len(Reference), "c": len(ControllerState), "k": len(Gain),
                           "d": len(Diagnostic)}
        dll, prefix = self._libraries[False]
        self.xdot = _CFunction(getattr(dll, f"{prefix}_xdot"), (n["x"], n["u"], n["p"]), (n["x"],))
        self.dc_motor = _CFunction(getattr(dll, f"{prefix}_dc_motor"), (n["x"], n["u"], 2, n["p"]),
                                   (n["u"], n["u"]))

    def estimators(self) -> dict[str, Callable[..., tuple[np.ndarray, ...]]]:
        """The generated estimator steps in this backend's controller precision: name -> callable like
        `twip.simulation.sensing.observers.estimator_function` (one array per input port in, a tuple out), for
        ``make_observer(..., functions=backend.estimators())``."""
        dll, prefix = self._libraries[self._single]
        return {name: _CFunction(getattr(dll, f"{prefix}_{name}"), sizes_in, sizes_out, self._single, True)
                for name, (sizes_in, sizes_out) in self.code.ESTIMATORS.items()}

    def controller(self, name: str) -> Callable:
        """The controller step ``(x, r, c, k, p) -> (u, c_next, diag)`` of generated function `name`, in C."""
        n = self._sizes
        dll, prefix = self._libraries[self._single]
        return _CFunction(getattr(dll, f"{prefix}_{name}"), (n["x"], n["r"], n["c"], n["k"], n["p"]),
                          (n["u"], n["c"], n["d"]), self._single)
