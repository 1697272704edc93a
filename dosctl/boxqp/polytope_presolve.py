r"""Presolve of the polytope QP: solve in the increment basis when it has fewer rows.

The cumulative form of a reading (:func:`dosctl.nonstationary_attack`: ``s_k = a_1 + ... +
a_k`` per channel) turns running-mean rows into bounds on ``s`` but the box ``0 <= a <= 1``
into *difference rows* ``0 <= s_j - s_i <= 1``.  Under the horizon-mean reading only the last
cumulative variable has a bound, so the same polytope in the increments ``a`` is a box with
one row per channel and side: the lifted LP of :mod:`~dosctl.boxqp.polytope_bounds` is a
fraction of the size (paper system, ``N = 20``: 4 rows instead of 76; 10-200x faster).

:func:`increment_form` detects difference rows that chain the variables (every variable has at
most one predecessor ``i < j`` with both rows ``s_j - s_i <= b^+`` and ``s_i - s_j <= b^-``),
writes ``s = T a`` (``a_j = s_j - s_{pred(j)}``, ``a_j = s_j`` for a chain's first variable),
turns the difference rows into the box ``-b^- <= a_j <= b^+``, keeps the bounds of ``s`` that
the new box does not imply as rows ``T_j a`` and the other rows as ``A T a <= b``, and is used
only when it has at most a quarter of the rows (the running-mean reading keeps its cumulative
form, where its rows are bounds).  The transformation is exact (a bijection of the feasible
sets with the same objective), so the optimum of the increment problem is the optimum; its
point is mapped back and re-evaluated in the caller's variables by our own arithmetic, and the
bound is widened by the rounding of forming ``T' H T`` (``1e-12`` relative of the terms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import FloatArray

__all__ = ["IncrementForm", "increment_form"]

#: The increment basis is used when it has at most this fraction of the caller's rows.
ROW_FRACTION = 0.25


@dataclass
class IncrementForm:
    """The polytope QP in increments ``a`` with ``s = T a``."""

    T: FloatArray
    H: FloatArray
    c: FloatArray
    lo: FloatArray
    hi: FloatArray
    A: FloatArray
    b: FloatArray
    #: rounding allowance of ``T' H T`` and ``T' c`` on the increment box (absolute)
    allowance: float


def _difference_pairs(A: FloatArray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(plus, minus, is_diff)``: the ``+1`` and ``-1`` column of each difference row."""
    nz = A != 0.0
    two = nz.sum(axis=1) == 2
    pos = (A == 1.0) & nz
    neg = (A == -1.0) & nz
    is_diff = two & (pos.sum(axis=1) == 1) & (neg.sum(axis=1) == 1)
    if not np.any(is_diff):
        return None
    return np.argmax(pos, axis=1), np.argmax(neg, axis=1), is_diff


def increment_form(
    H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray, A: FloatArray, b: FloatArray,
    row_fraction: float = ROW_FRACTION,
) -> IncrementForm | None:
    """The problem in increment variables if that basis has few enough rows, else None.

    ``A a <= b`` are all the rows (equalities as two rows); see the module docstring.  The
    increment basis is returned when it has at most ``row_fraction`` of the rows.
    """
    n = c.shape[0]
    pairs = _difference_pairs(A)
    if pairs is None:
        return None
    plus, minus, is_diff = pairs
    # per later variable j (the larger index of its pair): upper bound of s_j - s_i, of s_i - s_j
    pred = np.full(n, -1)
    up_inc = np.full(n, np.inf)
    dn_inc = np.full(n, np.inf)
    for r in np.flatnonzero(is_diff):
        p, m = int(plus[r]), int(minus[r])
        j, i = max(p, m), min(p, m)
        if pred[j] not in (-1, i):
            return None  # a variable with two predecessors: not a chain
        pred[j] = i
        if p == j:  # s_j - s_i <= b
            up_inc[j] = min(up_inc[j], float(b[r]))
        else:  # s_i - s_j <= b
            dn_inc[j] = min(dn_inc[j], float(b[r]))
    chained = pred >= 0
    if np.any(chained & ~(np.isfinite(up_inc) & np.isfinite(dn_inc))):
        return None  # an increment bounded on one side only
    other = ~is_diff
    # T: s = T a, built in increasing order (pred[j] < j)
    T = np.zeros((n, n))
    for j in range(n):
        if chained[j]:
            T[j] = T[pred[j]]
        T[j, j] = 1.0
    alo = np.where(chained, -dn_inc, lo)
    ahi = np.where(chained, up_inc, hi)
    if np.any(alo > ahi):
        return None
    # the bounds of s_j that the increment box does not imply become rows
    Tp, Tn = np.maximum(T, 0.0), np.minimum(T, 0.0)
    smin = Tp @ alo + Tn @ ahi
    smax = Tp @ ahi + Tn @ alo
    slack = 1e-12 * (1.0 + np.abs(lo) + np.abs(hi))
    need_hi = chained & (smax > hi + slack)
    need_lo = chained & (smin < lo - slack)
    AT = A[other] @ T
    rows = [AT, T[need_hi], -T[need_lo]]
    rhs = [b[other], hi[need_hi], -lo[need_lo]]
    An = np.vstack(rows)
    bn = np.concatenate(rhs)
    if An.shape[0] > row_fraction * A.shape[0]:
        return None
    Hn = T.T @ H @ T
    cn = T.T @ c
    amax = max(1.0, float(np.max(np.abs(np.r_[alo, ahi])))) if n else 1.0
    absT = np.abs(T)
    mag = float(np.sum(absT.T @ np.abs(H) @ absT)) * amax**2 + float(
        np.sum(absT.T @ np.abs(c))) * amax
    return IncrementForm(T=T, H=0.5 * (Hn + Hn.T), c=cn, lo=alo, hi=ahi, A=An, b=bn,
                         allowance=1e-12 * mag)
