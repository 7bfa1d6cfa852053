"""Symbolic derivation of the TWIP model (SymPy): M, V, G, B of eq. (1), M_bar ... of eq. (3),
f and g of eqs. (4)-(6), the plant right-hand side and the control laws, with parameters kept
symbolic.

Importing the package is cheap: SymPy is imported with the first use of `load_model` and friends
(`twip.params.names` holds the conventions the rest of the pipeline needs without SymPy).
"""

from __future__ import annotations

import importlib

from ..params.names import MODEL_NAMES

_LAZY = {"Model": "model", "ensure_current": "cache", "load_dynamics": "cache", "load_model": "cache",
         "dynamics_hash": "cache", "laws_hash": "cache"}

__all__ = ["MODEL_NAMES", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
