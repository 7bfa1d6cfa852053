"""Code generation: SymPy -> CasADi -> C (double, float32) and NumPy, from one expression graph.

Importing the package is cheap: CasADi and SymPy are imported with the first use of the generator
(`twip.codegen.flavours` holds the file-name conventions without either).
"""

from __future__ import annotations

import importlib

from .flavours import FLAVOURS

# `generate` (the function) is imported from `twip.codegen.generate`, the module of the same name.
_LAZY = {"DEFAULT_OUT_DIR": "generate", "Group": "generate", "all_groups": "generate", "render": "generate",
         "stale_files": "generate", "SPECS": "registry", "CodegenError": "sympy_to_casadi"}

__all__ = ["FLAVOURS", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
