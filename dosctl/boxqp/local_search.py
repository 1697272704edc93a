"""Incumbent heuristics: 1-flip / 2-flip search on vertex coordinates, coordinate ascent."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray
from ._problem import BoolArray, _fval


def _block_ascent(
    Q: FloatArray, q: FloatArray, V: NDArray[np.intp], z: FloatArray, g: FloatArray, eps: float,
    rounds: int = 30,
) -> tuple[FloatArray, FloatArray]:
    """Move every vertex coordinate to the bound its partial derivative favours, at once.

    One round sets ``z_V`` to ``[g_V > 0]`` (ties keep their value) and is kept only if ``f``
    rises: a cheap start for the 1-flip search, which otherwise needs one step per flip (on
    the convex TCP-like problems of the paper about half of the coordinates move from a
    bound start).
    """
    if V.shape[0] == 0:
        return z, g
    val = _fval(Q, q, z)
    for _ in range(rounds):
        gv = g[V]
        new = np.where(gv > 0.0, 1.0, np.where(gv < 0.0, 0.0, z[V]))
        if np.array_equal(new, z[V]):
            break
        zc = z.copy()
        zc[V] = new
        vc = _fval(Q, q, zc)
        if not vc > val + eps:
            break
        z, val = zc, vc
        g = 2.0 * Q @ z + q
    return z, g


def _local_search(
    Q: FloatArray, q: FloatArray, vertex: BoolArray, z0: FloatArray, max_rounds: int = 200
) -> tuple[FloatArray, float]:
    """Improve ``z0`` (vertex coordinates rounded) by 1-flip, 2-flip and coordinate ascent.

    Works on the normalised problem over ``[0, 1]^n`` in vertex form (zero diagonal on vertex
    coordinates, so a flip of ``z_i`` changes ``f`` by ``delta_i * grad_i``).
    """
    z = np.clip(z0.astype(float), 0.0, 1.0)
    z[vertex] = np.round(z[vertex])
    n = z.shape[0]
    if n == 0:
        return z, 0.0
    V = np.flatnonzero(vertex)
    S = np.flatnonzero(~vertex)
    g = 2.0 * Q @ z + q
    scale = max(1.0, float(np.max(np.abs(q))), float(np.max(np.abs(Q))))
    eps = 1e-13 * scale
    QVV = Q[np.ix_(V, V)]
    z, g = _block_ascent(Q, q, V, z, g, eps)
    for _ in range(max_rounds):
        improved = False
        # 1-flip hill climbing on vertex coordinates (steepest first)
        for _inner in range(4 * n + 10):
            if V.shape[0] == 0:
                break
            delta = 1.0 - 2.0 * z[V]
            gain = delta * g[V]
            j = int(np.argmax(gain))
            if gain[j] <= eps:
                break
            i = V[j]
            z[i] += delta[j]
            g += 2.0 * Q[:, i] * delta[j]
            improved = True
        # exact coordinate ascent on spatial coordinates
        for i in S:
            b = g[i] - 2.0 * Q[i, i] * z[i]  # derivative without the own square term
            t = min(max(float(-b / (2.0 * Q[i, i])), 0.0), 1.0)
            old = z[i]
            gain_t = Q[i, i] * (t * t - old * old) + b * (t - old)
            if gain_t > eps:
                z[i] = t
                g += 2.0 * Q[:, i] * (t - old)
                improved = True
        if not improved and V.shape[0] >= 2:
            # best 2-flip
            delta = 1.0 - 2.0 * z[V]
            gain = delta * g[V]
            G2 = gain[:, None] + gain[None, :] + 2.0 * QVV * np.outer(delta, delta)
            np.fill_diagonal(G2, -np.inf)
            flat = int(np.argmax(G2))
            a, b2 = divmod(flat, V.shape[0])
            if G2[a, b2] > eps:
                for j in (a, b2):
                    i = V[j]
                    z[i] += delta[j]
                    g += 2.0 * Q[:, i] * delta[j]
                improved = True
        if not improved:
            break
    return z, _fval(Q, q, z)
