"""Code generation: SymPy -> CasADi -> C (double, float32) and NumPy, from one expression graph."""

from .generate import DEFAULT_OUT_DIR, Group, all_groups, generate, render, stale_files
from .registry import FLAVOURS, SPECS
from .sympy_to_casadi import CodegenError

__all__ = ["CodegenError", "DEFAULT_OUT_DIR", "FLAVOURS", "Group", "SPECS", "all_groups",
           "generate", "render", "stale_files"]
