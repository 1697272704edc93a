"""Exhaustive search of the product grid of channel means under the alarm budget.

The best feasible point of the grid is exactly the optimum over the grid; the next best local
maxima (in distinct basins) are the refinement's further starting points.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import maximum_filter

from ..._validate import FloatArray
from .horizon import AlarmBudgetProblem
from .polynomial import combine, log_survival

__all__ = ["grid_search"]

_STARTS = 6
_START_SEPARATION = 1


def grid_search(
    prob: AlarmBudgetProblem, limit: float
) -> tuple[FloatArray | None, float, list[FloatArray]]:
    """Best feasible point of the product grid, its cost and further starting points.

    Returns ``(None, -inf, [])`` when no grid point is feasible.  The starting points are
    the best ``_STARTS`` local maxima of the cost over the feasible grid points (3^d
    stencil) more than ``_START_SEPARATION`` cells apart, best first; the first is the
    grid optimum.
    """
    grids = [ch.grid for ch in prob.channels]
    shape = tuple(g.size for g in grids)
    ls = np.zeros(shape)
    J = np.full(shape, prob.const)
    axes = []
    for i, ch in enumerate(prob.channels):
        view = [1] * prob.dim
        view[i] = -1
        ls = ls + log_survival(ch.alarm).reshape(view)
        axes.append(ch.grid.reshape(view))
    for i in range(prob.dim):
        J = J + prob.c[i] * axes[i]
        for j in range(prob.dim):
            J = J + prob.H[i, j] * (axes[i] * axes[j])
    feas = combine(ls) <= limit
    if not np.any(feas):
        return None, -math.inf, []
    Jm = np.where(feas, J, -np.inf)
    idx = np.unravel_index(int(np.argmax(Jm)), shape)
    alpha = np.array([grids[i][idx[i]] for i in range(prob.dim)])
    peaks = np.isfinite(Jm) & (maximum_filter(Jm, size=3, mode="constant", cval=-np.inf) <= Jm)
    flat = np.flatnonzero(peaks)
    order = flat[np.argsort(-Jm.ravel()[flat], kind="stable")]
    starts = [alpha]
    taken = [np.array(idx)]
    for f in order.tolist():
        if len(starts) >= _STARTS:
            break
        pi = np.array(np.unravel_index(f, shape))
        # distinct basins only: peaks of a feasible staircase come in neighbouring cells
        if min(int(np.max(np.abs(pi - t))) for t in taken) <= _START_SEPARATION:
            continue
        taken.append(pi)
        starts.append(np.array([grids[i][pi[i]] for i in range(prob.dim)]))
    return alpha, float(Jm[idx]), starts
