"""Exhaustive enumeration of vertices and faces: the exact reference for small problems."""

from __future__ import annotations

import itertools
import math
import time
from typing import Any

import numpy as np

from .._validate import FloatArray
from ..errors import InputError
from ._problem import BoolArray, _normalise, _objective, _to_original, _validate
from .result import BoxQPResult

__all__ = ["ENUM_FACES_MAX", "ENUM_POINTS_MAX", "enumerate_box_qp", "enumerate_faces"]

#: Largest number of points (vertices times face patterns) :func:`enumerate_box_qp` accepts.
ENUM_POINTS_MAX = 1 << 25
#: Largest number of spatial face patterns (``3 ** s``) :func:`enumerate_box_qp` accepts.
ENUM_FACES_MAX = 3**14


def _bit_patterns(k: int) -> FloatArray:
    """All ``2**k`` binary vectors of length ``k`` as rows (row ``p`` is ``p`` in binary)."""
    p = np.arange(1 << k, dtype=np.int64)
    return ((p[:, None] >> np.arange(k, dtype=np.int64)[None, :]) & 1).astype(float)


def _enumerate_vertices(Q: FloatArray, q: FloatArray) -> tuple[FloatArray, float]:
    """Maximise ``z'Qz + q'z`` over ``{0,1}^n`` (diagonal of Q counts as linear)."""
    n = q.shape[0]
    if n == 0:
        return np.zeros(0), 0.0
    q0 = q + np.diag(Q)
    Q0 = Q - np.diag(np.diag(Q))
    k = min(n, 14)
    h = n - k
    ZL = _bit_patterns(k)
    QLL = Q0[:k, :k]
    base = np.einsum("pi,pi->p", ZL @ QLL, ZL) + ZL @ q0[:k]
    if h == 0:
        p = int(np.argmax(base))
        return ZL[p].copy(), float(base[p])
    QLH = Q0[:k, k:]
    QHH = Q0[k:, k:]
    batch = max(1, (1 << 21) // (1 << k))
    best_val = -math.inf
    best_z = np.zeros(n)
    for start in range(0, 1 << h, batch):
        stop = min(1 << h, start + batch)
        idx = np.arange(start, stop, dtype=np.int64)
        ZH = ((idx[:, None] >> np.arange(h, dtype=np.int64)[None, :]) & 1).astype(float)
        high = np.einsum("bi,bi->b", ZH @ QHH, ZH) + ZH @ q0[k:]
        vals = base[:, None] + ZL @ (2.0 * QLH @ ZH.T) + high[None, :]
        flat = int(np.argmax(vals))
        pl, pb = divmod(flat, vals.shape[1])
        if vals[pl, pb] > best_val:
            best_val = float(vals[pl, pb])
            best_z = np.concatenate([ZL[pl], ZH[pb]])
    return best_z, best_val


def _enumerate_faces(
    Q: FloatArray, q: FloatArray, vertex: BoolArray
) -> tuple[FloatArray, float]:
    """Maximise ``z'Qz + q'z`` over ``[0,1]^n`` by enumerating the faces that can hold a maximum.

    Vertex coordinates take 0 or 1; each spatial coordinate is 0, 1 or free.  On a face with
    free set ``F`` a maximiser in the relative interior is stationary with ``Q_FF`` negative
    semidefinite; if ``Q_FF`` is singular the same value is reached on a smaller face, so only
    negative definite faces are solved.  Every candidate is a feasible point, so the result is
    never above the true maximum.
    """
    n = q.shape[0]
    S = np.flatnonzero(~vertex)
    best_val = -math.inf
    best_z = np.zeros(n)
    scale = max(1.0, float(np.max(np.abs(Q)))) if Q.size else 1.0
    # one pass per free set F of spatial coordinates; every other coordinate at 0 or 1
    for mask in range(1 << S.shape[0]):
        F = S[[(mask >> k) & 1 == 1 for k in range(S.shape[0])]]
        X = np.setdiff1d(np.arange(n), F)
        Z = np.zeros((1 << X.shape[0], n))
        Z[:, X] = _bit_patterns(X.shape[0])
        if F.shape[0] > 0:
            QFF = Q[np.ix_(F, F)]
            if float(np.linalg.eigvalsh(QFF).max()) >= -1e-12 * scale:
                continue
            rhs = q[F][None, :] + 2.0 * Z[:, X] @ Q[np.ix_(X, F)]
            zF = np.linalg.solve(-2.0 * QFF, rhs.T).T
            inside = np.all((zF >= -1e-12) & (zF <= 1.0 + 1e-12), axis=1)
            if not np.any(inside):
                continue
            Z = Z[inside]
            Z[:, F] = np.clip(zF[inside], 0.0, 1.0)
        vals = np.einsum("pi,pi->p", Z @ Q, Z) + Z @ q
        p = int(np.argmax(vals))
        if vals[p] > best_val:
            best_val = float(vals[p])
            best_z = Z[p].copy()
    return best_z, best_val


def _enumeration_size(vertex: BoolArray) -> tuple[int, int]:
    s = int(np.count_nonzero(~vertex))
    v = int(vertex.shape[0]) - s
    return v, s


def enumerate_box_qp(H: Any, c: Any, lo: Any, hi: Any) -> BoxQPResult:
    """Exact maximum of ``a'Ha + c'a`` over ``lo <= a <= hi`` by exhaustive enumeration.

    If every ``H_ii >= 0`` an optimum is at a vertex (``f`` is convex in each coordinate
    separately) and all ``2**n`` vertices are evaluated, vectorised in chunks (practical up to
    ``n`` of about 24).  Coordinates with ``H_ii < 0`` are enumerated as faces: each is at
    ``lo``, at ``hi`` or free, and the free sub-block's stationary point is kept when it lies in
    the box and the sub-block Hessian is negative definite.  For small problems only.

    Parameters
    ----------
    H : array_like, shape (n, n)
        Quadratic term (symmetrised).
    c : array_like, shape (n,)
        Linear term.
    lo, hi : array_like, shape (n,)
        Box bounds, ``lo <= hi``.

    Returns
    -------
    BoxQPResult
        ``method="enumeration"``, ``gap = 0``, ``certified = True``.

    Raises
    ------
    DimensionError, NonFiniteError, InputError
        Bad shapes, NaN/inf entries, ``lo > hi``, or a problem too large to enumerate.
    """
    t0 = time.perf_counter()
    Hs, cv, lov, hiv = _validate(H, c, lo, hi)
    prob = _normalise(Hs, cv, lov, hiv)
    v, s = _enumeration_size(prob.vertex)
    points = (1 << v) * 3**s
    if points > ENUM_POINTS_MAX or 3**s > ENUM_FACES_MAX:
        raise InputError(
            f"H is too large to enumerate: {v} vertex and {s} spatial coordinates give "
            f"2^{v} * 3^{s} = {points:.3g} points (limit {ENUM_POINTS_MAX:.3g}, at most "
            f"{round(math.log(ENUM_FACES_MAX, 3))} spatial); use maximize_box_qp"
        )
    if s == 0:
        z, _ = _enumerate_vertices(prob.Q, prob.q)
    else:
        z, _ = _enumerate_faces(prob.Q, prob.q, prob.vertex)
    x = _to_original(prob, lov, hiv, z)
    val = _objective(Hs, cv, x)
    return BoxQPResult(
        x=x,
        value=val,
        upper_bound=val,
        gap=0.0,
        certified=True,
        nodes=1,
        solve_time=time.perf_counter() - t0,
        method="enumeration",
    )


def enumerate_faces(
    H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray
) -> tuple[FloatArray, float, int]:
    """Global max of ``p'Hp + c'p`` on ``[lo, hi]`` by exact face enumeration (3**m faces).

    The small-problem primitive of the independent-channel IID attack (``m`` up to about 8);
    returns the maximiser, its value and the number of feasible candidate points.

    On every face (each coordinate at lo, at hi, or free) the stationarity condition of the
    free block, ``2 H_ff p_f = -(c_f + 2 H_fb p_b)``, is solved; feasible stationary points
    and all vertices are candidates. The maximum of a quadratic over a box is a stationary
    point of the relative interior of some face, so the best candidate is a global maximiser.
    A singular free block is solved in the least-squares sense and kept only if consistent;
    its stationary set is then an affine set on which the objective is constant, and the set
    meets a lower-dimensional face where the same value is found.
    """
    m = c.shape[0]
    best_p = lo.copy()
    best_v = -np.inf
    count = 0
    scale = 1.0 + float(np.abs(H).max() if H.size else 0.0) + float(np.abs(c).max())
    for states in itertools.product((0, 1, 2), repeat=m):
        s = np.array(states)
        free = s == 2
        p = np.where(s == 0, lo, hi).astype(float)
        if free.any():
            Hff = H[np.ix_(free, free)]
            rhs = -(c[free] + 2.0 * H[np.ix_(free, ~free)] @ p[~free])
            sol, *_ = np.linalg.lstsq(2.0 * Hff, rhs, rcond=None)
            if np.linalg.norm(2.0 * Hff @ sol - rhs) > 1e-9 * scale * (1.0 + np.linalg.norm(rhs)):
                continue
            tol = 1e-12 * (1.0 + np.abs(hi[free] - lo[free]))
            if np.any(sol < lo[free] - tol) or np.any(sol > hi[free] + tol):
                continue
            p[free] = np.clip(sol, lo[free], hi[free])
        count += 1
        v = float(p @ H @ p + c @ p)
        if v > best_v:
            best_v, best_p = v, p
    return best_p, best_v, count
