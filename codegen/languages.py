"""How each target language spells a literal and each CasADi operation.

The float32 table uses float literals (``1.5f``) and the single-precision libm functions
(``sinf``) throughout, so that the generated float code performs no double arithmetic: CasADi's
own C generator with ``casadi_real=float`` still calls ``sin()`` and prints double literals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .sympy_to_casadi import CodegenError

# operation -> (arity, template); {fn:NAME} is replaced by the language's spelling of libm NAME.
_OPERATIONS = {
    "assign": (1, "{0}"),
    "add": (2, "{0} + {1}"),
    "sub": (2, "{0} - {1}"),
    "mul": (2, "{0} * {1}"),
    "div": (2, "{0} / {1}"),
    "neg": (1, "-{0}"),
    "sq": (1, "{0} * {0}"),
    "twice": (1, "{0} + {0}"),
    "inv": (1, "{one} / {0}"),
    "sqrt": (1, "{fn:sqrt}({0})"),
    "sin": (1, "{fn:sin}({0})"),
    "cos": (1, "{fn:cos}({0})"),
    "tan": (1, "{fn:tan}({0})"),
    "asin": (1, "{fn:asin}({0})"),
    "acos": (1, "{fn:acos}({0})"),
    "atan": (1, "{fn:atan}({0})"),
    "sinh": (1, "{fn:sinh}({0})"),
    "cosh": (1, "{fn:cosh}({0})"),
    "tanh": (1, "{fn:tanh}({0})"),
    "exp": (1, "{fn:exp}({0})"),
    "log": (1, "{fn:log}({0})"),
    "fabs": (1, "{fn:fabs}({0})"),
    "sign": (1, "{sign}"),
    "pow": (2, "{fn:pow}({0}, {1})"),
    "constpow": (2, "{fn:pow}({0}, {1})"),
    "atan2": (2, "{fn:atan2}({0}, {1})"),
    "fmin": (2, "{fn:fmin}({0}, {1})"),
    "fmax": (2, "{fn:fmax}({0}, {1})"),
    "lt": (2, ""),             # 1 when {0} < {1}, else 0 (a real, not a C int)
    "le": (2, ""),             # 1 when {0} <= {1}, else 0
    "not": (1, ""),            # 1 when {0} == 0, else 0
    "if_else_zero": (2, ""),   # {1} when {0} != 0 (NaN too), else 0
}

_NUMPY_NAMES = {"fabs": "np.abs", "pow": "np.power", "asin": "np.arcsin", "acos": "np.arccos",
                "atan": "np.arctan", "atan2": "np.arctan2", "fmin": "np.fmin", "fmax": "np.fmax"}


_FLOAT32_MAX = float(np.finfo(np.float32).max)


@dataclass(frozen=True)
class Language:
    """Spelling of one target: C double, C float32 or NumPy."""

    name: str
    real: str               # C type of a scalar ("" for Python)
    single: bool = False    # float32: float literals and single-precision libm
    numpy: bool = False
    firmware: bool = False  # the firmware's helpers (templates/firmware.h.in): <prefix>_sincosf for sin and
                            # cos of one value in one call, <prefix>_tanhf

    def literal(self, value: float) -> str:
        """Shortest decimal that reads back as the constant in this precision.

        For float32 that is the shortest decimal of float32(value), so the literal is exactly the
        rounded constant (no decimal -> double -> float double rounding).
        """
        if not math.isfinite(value):
            raise CodegenError(f"{self.name}: non-finite constant {value!r} (a product of the parameter file's "
                               f"values beyond the double range: params/ranges.py bounds each value so that none is)")
        if self.single and abs(value) > _FLOAT32_MAX:
            raise CodegenError(f"{self.name}: constant {value!r} beyond the float32 range (+-{_FLOAT32_MAX:.4g}; a "
                               f"product of the parameter file's values)")
        if self.single:
            return str(np.float32(value)) + "f"
        return repr(float(value))

    def function(self, name: str) -> str:
        """This language's spelling of libm function `name` (``sinf``, ``np.sin``)."""
        if self.numpy:
            return _NUMPY_NAMES.get(name, f"np.{name}")
        return name + ("f" if self.single else "")

    def expression(self, operation: str, registers: tuple[str, ...]) -> str:
        """The expression of CasADi `operation` on the named `registers` in this language."""
        if operation not in _OPERATIONS:
            raise CodegenError(f"{self.name}: operation '{operation}' is not supported")
        arity, template = _OPERATIONS[operation]
        args = registers[:arity]
        if operation == "sign":
            a = args[0]
            return f"np.sign({a})" if self.numpy else (
                f"({a} < {self.literal(0.0)} ? {self.literal(-1.0)} : "
                f"({a} > {self.literal(0.0)} ? {self.literal(1.0)} : {a}))"
            )
        one, zero = self.literal(1.0), self.literal(0.0)
        if operation in ("lt", "le"):
            a, b = args
            relation = "<" if operation == "lt" else "<="
            return f"(({a} {relation} {b}) * 1.0)" if self.numpy else f"({a} {relation} {b} ? {one} : {zero})"
        if operation == "not":
            a = args[0]
            return f"(({a} == 0) * 1.0)" if self.numpy else f"({a} == {zero} ? {one} : {zero})"
        if operation == "if_else_zero":
            a, b = args
            return f"np.where({a} != 0, {b}, 0.0)" if self.numpy else f"({a} != {zero} ? {b} : {zero})"
        text = template
        for libm in ("sqrt", "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh",
                     "exp", "log", "fabs", "pow", "atan2", "fmin", "fmax"):
            text = text.replace("{fn:" + libm + "}", self.function(libm))
        return text.replace("{one}", self.literal(1.0)).format(*args)


C_DOUBLE = Language("C double", "double")
C_FLOAT32 = Language("C float32", "float", single=True)
#: The firmware's float32 (templates/firmware.h.in defines its helpers).
C_FLOAT32_FIRMWARE = Language("C float32 firmware", "float", single=True, firmware=True)
NUMPY = Language("NumPy", "", numpy=True)
