"""Node bounds: gradient-sign propagation and the diagonal-shift (alphaBB) QP bound."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray
from ._problem import BoolArray
from .concave import _concave_max


def _reduce(
    Q: FloatArray, q: FloatArray, lw: FloatArray, up: FloatArray
) -> tuple[NDArray[np.intp], FloatArray, FloatArray, float]:
    """Substitute the fixed coordinates (``lw == up``): free index set, ``Q_FF``, ``q_F``, const."""
    F = np.flatnonzero(up > lw)
    X = np.flatnonzero(up <= lw)
    zX = lw[X]
    qF = q[F] + 2.0 * Q[np.ix_(F, X)] @ zX
    const = float(zX @ Q[np.ix_(X, X)] @ zX + q[X] @ zX)
    return F, Q[np.ix_(F, F)], qF, const


def _propagate(
    Q: FloatArray, q: FloatArray, vertex: BoolArray, lw: FloatArray, up: FloatArray,
    signed: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Fix coordinates whose partial derivative has one sign over the box ``[lw, up]``.

    If ``df/dz_i > 0`` everywhere on the box some maximiser has ``z_i = u_i`` (and ``z_i = l_i``
    if it is negative); for vertex coordinates ``f`` is linear in ``z_i`` (vertex form), for
    spatial ones the own square term is included in the range.  ``signed`` is
    ``(max(Q, 0), min(Q, 0))`` when the caller has it.
    """
    lw = lw.copy()
    up = up.copy()
    if signed is None:
        signed = (np.maximum(Q, 0.0), np.minimum(Q, 0.0))
    Qp, Qn = signed
    for _ in range(50):
        free = up > lw
        if not np.any(free):
            break
        gmin = q + 2.0 * (Qp @ lw + Qn @ up)
        gmax = q + 2.0 * (Qp @ up + Qn @ lw)
        rise = free & (gmin > 0.0)
        drop = free & (gmax < 0.0) & ~rise
        if not (np.any(rise) or np.any(drop)):
            break
        lw[rise] = up[rise]
        up[drop] = lw[drop]
        # vertex coordinates stay binary
        lw[vertex] = np.round(lw[vertex])
        up[vertex] = np.round(up[vertex])
    return lw, up


def _propagation_tree(
    Q: FloatArray,
    q: FloatArray,
    vertex: BoolArray,
    lw: FloatArray,
    up: FloatArray,
    budget: int,
) -> tuple[float, FloatArray, bool]:
    """Exact maximum of a vertex-only node by a depth-first tree of propagation alone.

    Each node of the tree is propagated (:func:`_propagate`: some maximiser of the node lies in
    the propagated box) and split on the free coordinate with the largest coupling
    ``sum_j |Q_ij|``; a node whose coordinates are all fixed is a leaf with its exact value,
    and a node whose termwise bound (:func:`_corner_bound`) is not above the best leaf is
    dropped.
    When propagation decides most coordinates (the TCP-like attack QPs, where one or two fixed
    coordinates fix all others) the tree has a handful of nodes, and the largest leaf is the
    maximum: no bound is needed.  Returns ``(best leaf value, its point, finished)``;
    ``finished`` is False when ``budget`` nodes did not suffice (the best leaf is then only an
    incumbent).
    """
    signed = (np.maximum(Q, 0.0), np.minimum(Q, 0.0))
    coupling = np.abs(Q).sum(axis=1)
    # rounding allowance of the corner bound below
    allow = 1e-12 * (float(np.abs(Q).sum()) + float(np.abs(q).sum()) + 1.0)
    best, zbest = -np.inf, lw.copy()
    stack = [(lw, up)]
    for _ in range(budget):
        if not stack:
            return best, zbest, True
        lo_, hi_ = _propagate(Q, q, vertex, *stack.pop(), signed=signed)
        free = hi_ > lo_
        if not np.any(free):
            val = float(lo_ @ Q @ lo_ + q @ lo_)
            if val > best:
                best, zbest = val, lo_
            continue
        if _corner_bound(Q, q, lo_, hi_) + allow <= best:
            continue  # no vertex of this node beats the best leaf
        i = int(np.argmax(np.where(free, coupling, -1.0)))
        for v in (0.0, 1.0):
            lc, uc = lo_.copy(), hi_.copy()
            lc[i] = uc[i] = v
            stack.append((lc, uc))
    return best, zbest, not stack


def _corner_bound(Q: FloatArray, q: FloatArray, lw: FloatArray, up: FloatArray) -> float:
    """Termwise upper bound of ``z'Qz + q'z`` over a box inside ``[0, 1]^n``.

    On a non-negative box ``z_i z_j`` ranges over ``[l_i l_j, u_i u_j]``, so each product
    is at most ``Q_ij u_i u_j`` (``Q_ij > 0``) or ``Q_ij l_i l_j``, and each linear term at
    its better bound; exact once every coordinate is fixed.
    """
    M = np.where(Q > 0.0, Q * np.outer(up, up), Q * np.outer(lw, lw))
    return float(M.sum()) + float(np.sum(np.maximum(q * lw, q * up)))


def _shift_for(
    QFF: FloatArray, d_root: FloatArray, vertexF: BoolArray
) -> FloatArray:
    """Diagonal shift ``d`` making ``QFF - diag(d)`` negative semidefinite on a node.

    Starts from the root shift restricted to the free coordinates (valid: a principal
    submatrix of a negative semidefinite matrix is negative semidefinite), lowers it by the
    slack ``lambda_max`` and keeps ``d >= 0`` on spatial coordinates (raising a spatial entry
    keeps the matrix negative semidefinite).
    """
    d = d_root.copy()
    if d.shape[0] == 0:
        return d
    lam = float(np.linalg.eigvalsh(QFF - np.diag(d)).max())
    d = d + lam
    d[~vertexF] = np.maximum(d[~vertexF], 0.0)
    return d


def _qp_bound(
    QFF: FloatArray,
    qF: FloatArray,
    lF: FloatArray,
    uF: FloatArray,
    d: FloatArray,
) -> tuple[float, FloatArray]:
    """Diagonal-shift (alphaBB) bound for the free block of a node (without the constant)."""
    P = QFF - np.diag(d)
    p = qF + d * (lF + uF)
    const = -float(np.sum(d * lF * uF))
    b, z = _concave_max(P, p, lF, uF)
    return b + const, z


def _optimise_shift(
    Q: FloatArray,
    q: FloatArray,
    vertex: BoolArray,
    lw: FloatArray,
    up: FloatArray,
    d0: FloatArray,
    iters: int,
) -> tuple[FloatArray, float]:
    """A few descent steps on the root bound over diagonal shifts ``d = v + lambda_max 1``.

    ``phi(v) = max_box g_{v + lambda_max(Q - diag v) 1}`` is convex in ``v``; its gradient is
    ``w - sum(w) x*x`` with ``w = z(1-z)`` at the relaxation's maximiser and ``x`` the top
    eigenvector.  Only improvements are accepted, so the returned shift is never worse.
    """

    def phi(v: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        ev, vecs = np.linalg.eigh(Q - np.diag(v))
        d = v + ev[-1]
        d[~vertex] = np.maximum(d[~vertex], 0.0)
        b, z = _qp_bound(Q, q, lw, up, d)
        w = (z - lw) * (up - z)
        x = vecs[:, -1]
        return b, d, w - w.sum() * x * x

    best, d_best, grad = phi(d0.copy())
    v = d_best.copy()
    step = 1.0
    for _ in range(iters):
        gn = float(np.linalg.norm(grad))
        if gn == 0.0:
            break
        cand = v - step * grad / gn
        b, d, g = phi(cand)
        if b < best:
            best, d_best, v, grad = b, d, cand, g
            step *= 1.5
        else:
            step *= 0.4
    return d_best, best
