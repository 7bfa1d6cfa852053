"""Numeric tolerances of every check of generated code against its references, with the reason
for each size; the tests and the main job's summary both use these (norm-wise relative)."""

from __future__ import annotations

import numpy as np

#: Generated double C against generated NumPy, CasADi and lambdify: all evaluate the same formulas
#: in IEEE double; the only differences are libm rounding and operation order (lambdify's SymPy
#: printing differs from the CSE'd graph), a few ulp amplified by at most ~1e2 in the divisions by
#: beta = P Q - (m l cos theta)^2. 1e-12 leaves two orders of margin over the largest seen (~1e-14).
DOUBLE_RTOL = 1e-12
#: Generated float32 C against double references: float32's unit roundoff is 6e-8; the deepest
#: outputs (the Jacobians) chain ~300 operations, with ~10x cancellation in beta, so errors stay
#: within ~1e-6; 1e-5 holds 10x margin.
FLOAT32_RTOL = 1e-5
#: Two derivations (Lagrange-d'Alembert and Kane) in double: closed forms of the same dynamics, so
#: only rounding separates them; 1e-9 is loose on purpose, since the check is about
#: the physics, not the arithmetic.
DERIVATION_RTOL = 1e-9


def relative_error(value, reference) -> float:
    """‖value - reference‖ / ‖reference‖ (the absolute error where the reference is zero)."""
    value, reference = np.asarray(value, dtype=float).ravel(), np.asarray(reference, dtype=float).ravel()
    scale = np.linalg.norm(reference)
    gap = np.linalg.norm(value - reference)
    return float(gap / scale) if scale else float(gap)
