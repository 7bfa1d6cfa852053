"""Symbolic derivation of the TWIP model (SymPy): M, V, G, B of eq. (1), M_bar ... of eq. (3),
f and g of eqs. (4)-(6) and the plant right-hand side, with parameters kept symbolic."""

from .cache import ensure_current, load_model, source_hash
from .model import MODEL_NAMES, Model

__all__ = ["MODEL_NAMES", "Model", "ensure_current", "load_model", "source_hash"]
