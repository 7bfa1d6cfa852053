"""twip: from the TWIP vehicle's Lagrangian to verified generated C and Python.

The checkout is the package: each stage of the pipeline is a folder, imported by its path
(``twip.simulation.loop.backends`` is ``simulation/loop/backends.py``). Public API: `load_plant`
(`twip.simulation.plant`); the console script is ``twip`` (`twip.cli`).
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: Imported at first use, so that ``import twip.params`` does not load NumPy and the generated code.
_LAZY = {"Plant": ".simulation.plant", "load_plant": ".simulation.plant"}

__all__ = ["Plant", "__version__", "load_plant"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
