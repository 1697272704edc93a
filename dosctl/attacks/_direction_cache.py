"""Cache of per-direction attack results.

The optimal attacks depend on the state only through ``x x'`` (the law ``u = -G^{-1} F x`` is
linear in ``x``, so the objective is ``x' M(a) x``): on its direction up
to sign. Policies used in closed-loop runs cache their answers by the unit direction with a
canonical sign (first nonzero entry positive), rounded to a number of decimals, in an LRU table.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

import numpy as np

from .._validate import FloatArray


class DirectionCache:
    """LRU cache keyed by the canonical unit direction of a state.

    Parameters
    ----------
    size : int
        Largest number of cached directions.
    decimals : int
        Rounding of the unit direction used as key.
    """

    def __init__(self, size: int, decimals: int) -> None:
        self.size = size
        self.decimals = decimals
        self._table: OrderedDict[tuple[float, ...], FloatArray] = OrderedDict()
        self.hits = 0
        self.misses = 0

    @staticmethod
    def unit(x: FloatArray) -> FloatArray | None:
        """Canonical unit direction of ``x`` (``x`` and ``-x`` give the same); None at 0."""
        norm = float(np.linalg.norm(x))
        if norm == 0.0:
            return None
        u = x / norm
        nz = np.flatnonzero(np.abs(u) > 1e-12)
        return -u if nz.size and u[nz[0]] < 0 else u

    def lookup(self, u: FloatArray, compute: Callable[[FloatArray], FloatArray]) -> FloatArray:
        """A copy of the cached value for direction ``u``, computing and storing it on a miss."""
        key = tuple(float(v) + 0.0 for v in np.round(u, self.decimals))
        hit = self._table.get(key)
        if hit is not None:
            self.hits += 1
            self._table.move_to_end(key)
            return hit.copy()
        self.misses += 1
        value = np.asarray(compute(u), dtype=float).copy()
        self._table[key] = value
        while len(self._table) > self.size:
            self._table.popitem(last=False)
        return value.copy()

    def __len__(self) -> int:
        return len(self._table)
