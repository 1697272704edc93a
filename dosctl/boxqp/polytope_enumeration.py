r"""Exact maximum of a quadratic over a small polytope by enumerating its faces (KKT points).

The polytope analogue of :func:`dosctl.boxqp.enumeration.enumerate_faces`: the reference that
:func:`~dosctl.boxqp.maximize_polytope_qp` is tested against.

Why it is exact.  The maximum of a continuous ``f`` over a polytope ``P`` is attained.  Take a
maximiser ``z*`` and the face ``F`` of ``P`` whose relative interior contains it; ``F`` is the
set of points of ``P`` where some rows are active, and its affine hull is ``{z : M z = r}`` for
a linearly independent subset ``M`` of those rows.  In the relative interior ``z*`` is a local
maximum of ``f`` on the affine hull, so it is stationary there: ``2 H z* + c = M' nu``, and the
reduced Hessian ``Z'HZ`` (``Z`` a null-space basis of ``M``) is negative semidefinite.  If it is
definite, ``z*`` is the unique solution of the KKT system of ``(M, r)``.  If it is singular,
``f`` is constant along its null directions from ``z*`` (a quadratic with zero gradient and
zero curvature along a line is constant on it); moving along one stays optimal until a new
row becomes active, on a face of lower dimension.  Repeating, some maximiser is the unique KKT
point of an independent active set (a vertex at worst, where ``M`` is square and invertible).
So the best *feasible* solution over all independent active sets with a nonsingular KKT matrix
is the global maximum, and every candidate is a feasible point, so it is never above it.
Vertex enumeration alone is exact only for a convex ``f``; this covers every inertia.
"""

from __future__ import annotations

import itertools
import math
import time
from typing import Any

import numpy as np

from .._validate import FloatArray
from ..errors import InputError
from ._problem import _objective, _validate
from .polytope import FEAS_TOL, polytope_rows
from .result import BoxQPResult

__all__ = ["ENUM_ACTIVE_SETS_MAX", "enumerate_polytope_qp"]

#: Largest number of active sets :func:`enumerate_polytope_qp` examines.
ENUM_ACTIVE_SETS_MAX = 2_000_000


def _count_sets(n_free: int, rows: int, pairs: int, eq: int) -> int:
    """Active sets of size <= n_free - eq among ``rows`` rows (an upper estimate)."""
    del pairs
    k_max = max(0, n_free - eq)
    return sum(math.comb(rows, k) for k in range(min(k_max, rows) + 1))


def enumerate_polytope_qp(
    H: Any,
    c: Any,
    lo: Any,
    hi: Any,
    A_ub: Any = None,
    b_ub: Any = None,
    A_eq: Any = None,
    b_eq: Any = None,
) -> BoxQPResult:
    r"""Exact maximum of ``a'Ha + c'a`` over ``{lo <= a <= hi, A_ub a <= b_ub, A_eq a = b_eq}``.

    Every linearly independent set of active rows (box bounds and ``A_ub`` rows, the equality
    rows always active; never both bounds of one coordinate) with a nonsingular KKT matrix is
    solved, and the best feasible KKT point is returned (see the module docstring for why this
    is the global maximum for any inertia of ``H``).  For small problems only: the number of
    sets grows like ``binomial(2n + k, n)``.

    Parameters
    ----------
    H : array_like, shape (n, n)
        Quadratic term (symmetrised).
    c : array_like, shape (n,)
        Linear term.
    lo, hi : array_like, shape (n,)
        Box bounds, ``lo <= hi``.
    A_ub, b_ub, A_eq, b_eq : array_like, optional
        Linear rows, as for :func:`~dosctl.boxqp.maximize_polytope_qp`.

    Returns
    -------
    BoxQPResult
        ``method="polytope-enumeration"``, ``gap = 0``, ``certified = True``; ``nodes`` is the
        number of active sets examined.

    Raises
    ------
    DimensionError, NonFiniteError, InputError
        Bad shapes or entries, a problem with more than :data:`ENUM_ACTIVE_SETS_MAX` active
        sets, or an empty polytope.
    """
    t0 = time.perf_counter()
    Hs, cv, lov, hiv = _validate(H, c, lo, hi)
    n = cv.shape[0]
    Au, bu, Ae, be = polytope_rows(n, A_ub, b_ub, A_eq, b_eq)
    # fixed coordinates become equality rows
    fixed = np.flatnonzero(hiv <= lov)
    Ef = np.zeros((fixed.shape[0], n))
    Ef[np.arange(fixed.shape[0]), fixed] = 1.0
    Meq = np.vstack([Ae, Ef])
    req = np.r_[be, lov[fixed]]
    free = np.flatnonzero(hiv > lov)
    # inequality rows: lower bounds, upper bounds of free coordinates, then A_ub
    nf = free.shape[0]
    Gl = np.zeros((nf, n))
    Gl[np.arange(nf), free] = -1.0
    Gu = np.zeros((nf, n))
    Gu[np.arange(nf), free] = 1.0
    G = np.vstack([Gl, Gu, Au])
    h = np.r_[-lov[free], hiv[free], bu]
    total = _count_sets(n, G.shape[0], nf, Meq.shape[0])
    if total > ENUM_ACTIVE_SETS_MAX:
        raise InputError(
            f"the polytope is too large to enumerate: up to {total:.3g} active sets "
            f"(limit {ENUM_ACTIVE_SETS_MAX:.3g}); use maximize_polytope_qp"
        )
    rscale = 1.0 + np.abs(np.r_[h, req])
    scale = 1.0 + float(np.abs(Hs).max(initial=0.0)) + float(np.abs(cv).max(initial=0.0))
    best_val = -math.inf
    best_x: FloatArray | None = None
    examined = 0
    partner = {i: i + nf for i in range(nf)}
    k_max = max(0, n - Meq.shape[0])
    for k in range(min(k_max, G.shape[0]) + 1):
        for S in itertools.combinations(range(G.shape[0]), k):
            if any(partner.get(i, -1) in S for i in S):
                continue
            M = np.vstack([G[list(S)], Meq]) if k else Meq
            r = np.r_[h[list(S)], req] if k else req
            e = M.shape[0]
            if e and np.linalg.matrix_rank(M) < e:
                continue
            examined += 1
            K = np.block([[2.0 * Hs, -M.T], [M, np.zeros((e, e))]]) if e else 2.0 * Hs
            rhs = np.r_[-cv, r]
            try:
                sol = np.linalg.solve(K, rhs)
            except np.linalg.LinAlgError:
                continue
            if np.linalg.norm(K @ sol - rhs) > 1e-9 * scale * (1.0 + np.linalg.norm(rhs)):
                continue
            if np.linalg.cond(K) > 1e12:
                continue
            x = sol[:n]
            if np.any(G @ x - h > FEAS_TOL * rscale[: G.shape[0]]):
                continue
            if Meq.shape[0] and np.any(np.abs(Meq @ x - req) > FEAS_TOL * rscale[G.shape[0]:]):
                continue
            x = np.clip(x, lov, hiv)
            v = _objective(Hs, cv, x)
            if v > best_val:
                best_val, best_x = v, x
    if best_x is None:
        raise InputError(
            "the polytope {lo <= a <= hi, A_ub a <= b_ub, A_eq a = b_eq} is empty: no vertex "
            "or KKT point satisfies the rows"
        )
    return BoxQPResult(
        x=best_x,
        value=best_val,
        upper_bound=best_val,
        gap=0.0,
        certified=True,
        nodes=examined,
        solve_time=time.perf_counter() - t0,
        method="polytope-enumeration",
    )
