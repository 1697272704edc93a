"""Node bounds: gradient-sign propagation, the diagonal-shift QP bound and the McCormick LP."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import linprog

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
    Q: FloatArray, q: FloatArray, vertex: BoolArray, lw: FloatArray, up: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Fix coordinates whose partial derivative has one sign over the box ``[lw, up]``.

    If ``df/dz_i > 0`` everywhere on the box some maximiser has ``z_i = u_i`` (and ``z_i = l_i``
    if it is negative); for vertex coordinates ``f`` is linear in ``z_i`` (vertex form), for
    spatial ones the own square term is included in the range.
    """
    lw = lw.copy()
    up = up.copy()
    Qp = np.maximum(Q, 0.0)
    Qn = np.minimum(Q, 0.0)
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


def _lp_bound(
    QFF: FloatArray,
    qF: FloatArray,
    lF: FloatArray,
    uF: FloatArray,
    vertexF: BoolArray,
    budget: float = 0.0,
) -> tuple[float, FloatArray] | None:
    """McCormick LP bound for ``max z'Qz + q'z`` over ``[lF, uF]`` (vertex form).

    Products whose McCormick variable could change the bound by at most ``budget`` in total
    (smallest ``|coef| * range`` first) are not modelled: each is replaced by its maximum over
    the box, a constant, which keeps the bound valid and smaller LPs fast.

    Returns ``(safe bound, z of the LP solution)`` or None if HiGHS fails.
    """
    n = qF.shape[0]
    scale = max(1.0, float(np.max(np.abs(QFF))) if n else 1.0, float(np.max(np.abs(qF))))
    Qs = QFF / scale
    qs = qF / scale
    iu, ju = np.triu_indices(n, 1)
    coef = 2.0 * Qs[iu, ju]
    keep = coef != 0.0
    iu, ju, coef = iu[keep], ju[keep], coef[keep]
    dropped_const = 0.0
    if budget > 0.0 and coef.shape[0]:
        pr = np.stack(
            [lF[iu] * lF[ju], lF[iu] * uF[ju], uF[iu] * lF[ju], uF[iu] * uF[ju]]
        ) * coef[None, :]
        loss = pr.max(axis=0) - pr.min(axis=0)
        order = np.argsort(loss, kind="stable")
        ndrop = int(np.searchsorted(np.cumsum(loss[order]), budget / scale, side="right"))
        if ndrop:
            drop = order[:ndrop]
            dropped_const = float(pr.max(axis=0)[drop].sum())
            kept = np.ones(coef.shape[0], dtype=bool)
            kept[drop] = False
            iu, ju, coef = iu[kept], ju[kept], coef[kept]
    diag_idx = np.flatnonzero((np.diag(Qs) < 0.0) & ~vertexF)
    dcoef = np.diag(Qs)[diag_idx]
    npair = coef.shape[0]
    nsq = diag_idx.shape[0]
    nvar = n + npair + nsq
    li, ui, lj, uj = lF[iu], uF[iu], lF[ju], uF[ju]
    rows: list[NDArray[np.intp]] = []
    cols: list[NDArray[np.intp]] = []
    vals: list[FloatArray] = []
    rhs: list[FloatArray] = []
    nrow = 0

    def add(ci: NDArray[np.intp], cj: NDArray[np.intp], cw: NDArray[np.intp],
            ai: FloatArray, aj: FloatArray, aw: float, b: FloatArray) -> None:
        nonlocal nrow
        k = b.shape[0]
        r = nrow + np.arange(k)
        rows.extend([r, r, r])
        cols.extend([ci, cj, cw])
        vals.extend([ai, aj, np.full(k, aw)])
        rhs.append(b)
        nrow += k

    pos = coef > 0.0
    wcol = n + np.arange(npair)
    P_ = np.flatnonzero(pos)
    N_ = np.flatnonzero(~pos)
    # upper envelope (positive coefficient): w <= uj zi + li zj - li uj ; w <= lj zi + ui zj - ui lj
    add(iu[P_], ju[P_], wcol[P_], -uj[P_], -li[P_], 1.0, -li[P_] * uj[P_])
    add(iu[P_], ju[P_], wcol[P_], -lj[P_], -ui[P_], 1.0, -ui[P_] * lj[P_])
    # lower envelope (negative coefficient): w >= lj zi + li zj - li lj ; w >= uj zi + ui zj - ui uj
    add(iu[N_], ju[N_], wcol[N_], lj[N_], li[N_], -1.0, li[N_] * lj[N_])
    add(iu[N_], ju[N_], wcol[N_], uj[N_], ui[N_], -1.0, ui[N_] * uj[N_])
    # concave squares: s >= 2 t z - t^2 for t in {lw, mid, up}
    scol = n + npair + np.arange(nsq)
    for frac in (0.0, 0.5, 1.0):
        t = lF[diag_idx] + frac * (uF[diag_idx] - lF[diag_idx])
        k = nsq
        r = nrow + np.arange(k)
        rows.extend([r, r])
        cols.extend([diag_idx, scol])
        vals.extend([2.0 * t, -np.ones(k)])
        rhs.append(t * t)
        nrow += k
    prods = np.stack([li * lj, li * uj, ui * lj, ui * uj])
    ls, us = lF[diag_idx], uF[diag_idx]
    sq_lo = np.where((ls <= 0.0) & (us >= 0.0), 0.0, np.minimum(ls * ls, us * us))
    lb = np.concatenate([lF, prods.min(axis=0), sq_lo])
    ub = np.concatenate([uF, prods.max(axis=0), np.maximum(ls * ls, us * us)])
    cobj = np.concatenate([qs, coef, dcoef])
    if nrow:
        A = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(nrow, nvar),
        )
        b = np.concatenate(rhs)
    else:
        A = sp.csr_matrix((0, nvar))
        b = np.zeros(0)
    res = linprog(
        -cobj,
        A_ub=A if nrow else None,
        b_ub=b if nrow else None,
        bounds=np.column_stack([lb, ub]),
        method="highs",
        options={"dual_feasibility_tolerance": 1e-10, "primal_feasibility_tolerance": 1e-10},
    )
    if res.status != 0 or res.x is None:
        return None
    if nrow:
        y = np.maximum(-np.asarray(res.ineqlin.marginals, dtype=float), 0.0)
        r = cobj - A.T @ y
        safe = float(b @ y) + float(np.sum(np.maximum(r * lb, r * ub)))
    else:
        safe = float(np.sum(np.maximum(cobj * lb, cobj * ub)))
    return (safe + dropped_const) * scale, np.clip(np.asarray(res.x[:n], dtype=float), lF, uF)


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
