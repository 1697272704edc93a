r"""A Shor-RLT bound in Lagrangian form, optimised by a first-order method, checked by us.

On the root box :math:`[0, 1]^n` (normalised problem, vertex form) every product of bound
factors is non-negative: for each pair ``i < j``

.. math:: z_i z_j,\quad (1 - z_i)(1 - z_j),\quad z_i (1 - z_j),\quad (1 - z_i) z_j \ \ge 0,

so for multipliers :math:`\mu \ge 0` (four per pair) and a diagonal ``d`` (``d_i >= 0`` on
spatial coordinates, any sign on vertex coordinates, where :math:`z_i (1 - z_i) = 0`)

.. math:: L_{\mu, d}(z) = f(z) + \sum_p \mu_p g_p(z) + \sum_i d_i z_i (1 - z_i) \ \ge\ f(z)

on every point the branch-and-bound has to cover, in the root box and in every node box inside
it.  When the quadratic part of :math:`L` is negative semidefinite its maximum over a node box
is a concave QP, bounded by :func:`~dosctl.boxqp.bounds._qp_bound` (Frank-Wolfe bound at the
QP solver's point plus a curvature allowance, valid however inexact the solve).  Minimising
that root bound over :math:`(\mu, d)` is the Lagrangian dual of the Shor semidefinite
relaxation with the RLT (McCormick) constraints, a much tighter bound than either alone on
dense problems.  :func:`_optimise_rlt` takes projected subgradient steps on it (only
improvements kept), so the multipliers come from our own iteration and the bound from our own
arithmetic; the nodes then reuse ``mu`` (valid on every sub-box) with their own diagonal shift.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray
from ._problem import BoolArray
from .bounds import _qp_bound

#: Steps without improvement after which the Polyak step is halved.
STALL = 8


@dataclass
class _RLTObjective:
    """``L_mu(z) - sum d_i z_i (1 - z_i) = z' Q z + q' z + k`` (the root multipliers folded in).

    ``mu`` (shape ``(4, pairs)``, clipped at 0) and its pairs ``iu < ju`` are kept so that the
    nodes can re-anchor the products on their own box (:func:`_node_linear`).
    """

    Q: FloatArray
    q: FloatArray
    k: float
    mu: FloatArray
    iu: NDArray[np.intp]
    ju: NDArray[np.intp]


def _fold_quadratic(
    Q: FloatArray, iu: NDArray[np.intp], ju: NDArray[np.intp], mu: FloatArray
) -> FloatArray:
    """``Q`` plus the quadratic part of ``sum_p mu_p g_p`` (the same on every box)."""
    nu = 0.5 * (mu[0] + mu[1] - mu[2] - mu[3])  # symmetric entry added at (i, j) and (j, i)
    Qm = Q.copy()
    Qm[iu, ju] += nu
    Qm[ju, iu] += nu
    return Qm


def _node_linear(
    q: FloatArray,
    iu: NDArray[np.intp],
    ju: NDArray[np.intp],
    mu: FloatArray,
    lw: FloatArray,
    up: FloatArray,
) -> tuple[FloatArray, float]:
    """Linear term and constant of ``f + sum_p mu_p g_p`` with the bound factors of a box.

    On ``[lw, up]`` the four products of a pair are ``(z_i - l_i)(z_j - l_j)``,
    ``(u_i - z_i)(u_j - z_j)``, ``(z_i - l_i)(u_j - z_j)`` and ``(u_i - z_i)(z_j - l_j)``
    (on the root box ``[0, 1]^n``: the module's four).  They have the root's quadratic parts,
    so a node keeps the root's folded matrix and its shift, and they are non-negative on the
    node box and pointwise no larger there than the root's products (each difference is a sum
    of products of the node's non-negative bound distances): the node bound is never weaker
    than with the root's products and shrinks with the box.
    """
    n = q.shape[0]
    li, lj, ui, uj = lw[iu], lw[ju], up[iu], up[ju]
    wi = -mu[0] * lj - mu[1] * uj + mu[2] * uj + mu[3] * lj
    wj = -mu[0] * li - mu[1] * ui + mu[2] * li + mu[3] * ui
    qn = q + np.bincount(iu, weights=wi, minlength=n) + np.bincount(ju, weights=wj, minlength=n)
    k = float(np.sum(mu[0] * li * lj + mu[1] * ui * uj - mu[2] * li * uj - mu[3] * ui * lj))
    return qn, k


def _products(
    z: FloatArray,
    iu: NDArray[np.intp],
    ju: NDArray[np.intp],
    lw: FloatArray,
    up: FloatArray,
) -> FloatArray:
    """The four bound-factor products of every pair at ``z`` on ``[lw, up]``: ``(4, pairs)``."""
    zi, zj = z[iu], z[ju]
    li, lj, ui, uj = lw[iu], lw[ju], up[iu], up[ju]
    return np.stack([(zi - li) * (zj - lj), (ui - zi) * (uj - zj), (zi - li) * (uj - zj),
                     (ui - zi) * (zj - lj)])


def _rlt_objective(
    Q: FloatArray,
    q: FloatArray,
    iu: NDArray[np.intp],
    ju: NDArray[np.intp],
    mu: FloatArray,
) -> _RLTObjective:
    """Fold the multipliers ``mu`` (shape ``(4, pairs)``, clipped at 0) into the objective."""
    m = np.maximum(mu, 0.0)
    n = q.shape[0]
    qm, k = _node_linear(q, iu, ju, m, np.zeros(n), np.ones(n))
    return _RLTObjective(_fold_quadratic(Q, iu, ju, m), qm, k, m, iu, ju)


def _rlt_bound(
    obj: _RLTObjective, vertex: BoolArray, v: FloatArray
) -> tuple[float, FloatArray, FloatArray, FloatArray]:
    """Root bound for the shift ``d = v + lambda_max(Q_mu - diag v)``; (bound, z, d, top vector)."""
    ev, vecs = np.linalg.eigh(obj.Q - np.diag(v))
    d = v + ev[-1]
    d[~vertex] = np.maximum(d[~vertex], 0.0)
    n = obj.q.shape[0]
    b, z = _qp_bound(obj.Q, obj.q, np.zeros(n), np.ones(n), d)
    return b + obj.k, z, d, vecs[:, -1]


def _optimise_rlt(
    Q: FloatArray,
    q: FloatArray,
    vertex: BoolArray,
    d0: FloatArray,
    iters: int,
    target: float = -np.inf,
    lower: float = -np.inf,
    deadline: float | None = None,
) -> tuple[_RLTObjective, FloatArray, float]:
    """Projected subgradient descent on the Shor-RLT root bound over ``(mu, v)``.

    Parameters
    ----------
    Q, q, vertex : numpy.ndarray
        The normalised problem on ``[0, 1]^n`` (vertex form).
    d0 : numpy.ndarray
        A starting diagonal shift (the root's).
    iters : int
        Subgradient steps.
    target : float
        Stop once the bound is at most this.
    lower : float
        A value the maximum reaches (the incumbent's), for Polyak's step size.
    deadline : float, optional
        ``time.perf_counter()`` value after which no further step is taken.

    Returns
    -------
    (_RLTObjective, numpy.ndarray, float)
        The objective with the best multipliers folded in, its diagonal shift and its root
        bound (a valid bound on the maximum of ``z'Qz + q'z`` over the feasible set).
    """
    n = q.shape[0]
    iu, ju = np.triu_indices(n, 1)
    mu = np.zeros((4, iu.shape[0]))
    v = d0.copy()
    obj = _rlt_objective(Q, q, iu, ju, mu)
    best, z, d, x = _rlt_bound(obj, vertex, v)
    best_obj, best_d = obj, d

    def grad(z: FloatArray, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        w = z * (1.0 - z)
        W = float(w.sum())
        gv = w - W * x * x
        xx = W * x[iu] * x[ju]
        zi, zj = z[iu], z[ju]
        gm = np.stack([zi * zj + xx, (1 - zi) * (1 - zj) + xx, zi * (1 - zj) - xx,
                       (1 - zi) * zj - xx])
        return gv, gm

    gv, gm = grad(z, x)
    cur = best
    gamma, stall = 1.0, 0
    for _ in range(iters):
        if best <= target or (deadline is not None and time.perf_counter() > deadline):
            break
        # projected subgradient: no push below zero for multipliers already at zero
        gm_p = np.where((mu <= 0.0) & (gm > 0.0), 0.0, gm)
        g2 = float(np.sum(gv * gv) + np.sum(gm_p * gm_p))
        if g2 == 0.0:
            break
        # Polyak step towards the incumbent (a lower estimate of the dual optimum)
        step = gamma * (cur - lower) / g2 if np.isfinite(lower) else gamma / np.sqrt(g2)
        mu = np.maximum(mu - step * gm_p, 0.0)
        v = v - step * gv
        obj = _rlt_objective(Q, q, iu, ju, mu)
        cur, z, d, x = _rlt_bound(obj, vertex, v)
        gv, gm = grad(z, x)
        if cur < best:
            best, best_obj, best_d = cur, obj, d
            stall = 0
        else:
            stall += 1
            if stall >= STALL:
                gamma *= 0.5
                stall = 0
    return best_obj, best_d, best
