"""Newton polytopes: which monomials an SOS decomposition of a polynomial can use.

If p = sum_k q_k^2 then every monomial of every q_k lies in (1/2) Newt(p) (Reznick), so the Gram
basis of an SOS polynomial of support S is the set of lattice points m with 2 m in conv(S). The
membership tests are small linear programmes (scipy's HiGHS). Used by the certificate writer
only; the check takes the bases from the certificate file.
"""

from __future__ import annotations

from itertools import product

import numpy as np
from scipy.optimize import linprog


class Hull:
    """conv(S) of a finite set of exponent vectors, with a membership test: the facet inequalities
    of qhull's hull (full-dimensional S), else a linear programme per point."""

    def __init__(self, support):
        self.S = np.array(sorted(set(tuple(int(e) for e in m) for m in support)), dtype=float)
        self._cache = {}
        self._members = set(map(tuple, self.S.astype(int)))
        self._facets = None
        try:
            from scipy.spatial import ConvexHull
            self._facets = ConvexHull(self.S).equations      # a . x + b <= 0 inside
        except Exception:   # noqa: BLE001 - degenerate (lower-dimensional) support: use the LP
            self._facets = None

    def contains(self, point) -> bool:
        """Whether the lattice point lies in the hull."""
        key = tuple(int(e) for e in point)
        if key in self._cache:
            return self._cache[key]
        if key in self._members:
            self._cache[key] = True
            return True
        if self._facets is not None:
            x = np.array(key, dtype=float)
            ok = bool(np.all(self._facets[:, :-1] @ x + self._facets[:, -1] <= 1e-9))
            self._cache[key] = ok
            return ok
        n = len(self.S)
        A_eq = np.vstack([self.S.T, np.ones((1, n))])
        b_eq = np.append(np.array(key, dtype=float), 1.0)
        res = linprog(np.zeros(n), A_eq=A_eq, b_eq=b_eq, bounds=[(0, None)] * n, method="highs")
        ok = res.status == 0
        self._cache[key] = ok
        return ok


def half_lattice(hull: Hull, nvars: int, maxdeg: int, allow=lambda e: True) -> list:
    """Lattice points m (total degree <= maxdeg, allow(m)) with 2 m in the hull, by degree."""
    out = []
    for e in product(range(maxdeg + 1), repeat=nvars):
        if sum(e) <= maxdeg and allow(e) and hull.contains(tuple(2 * x for x in e)):
            out.append(e)
    return sorted(out, key=lambda e: (sum(e), e))
