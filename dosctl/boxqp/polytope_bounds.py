r"""Node bounds of the polytope QP solver (:func:`dosctl.boxqp.maximize_polytope_qp`).

Split from :mod:`dosctl.boxqp.polytope`: the HiGHS helpers, the lifted (RLT) LP bound with
its semidefinite tangent cuts, the separable McCormick-Lagrangian fallback bound, the
emptiness certificate and interval propagation.  Every bound is evaluated by our own
arithmetic from multipliers HiGHS only proposes (the method and why it is valid are in the
docstring of :mod:`dosctl.boxqp.polytope`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray
from .envelope import _Pairs, _pairs, _scatter
from .lagrangian import _pass_lp, _phi, _quiet_highs

__all__: list[str] = []

_EPS = float(np.finfo(float).eps)
#: Largest violation of a (row-scaled) linear row accepted for a returned point.
FEAS_TOL = 1e-9
#: Largest number of cutting-plane rounds of RLT products per node LP.
RLT_ROUNDS = 3
#: A cut round that closes less than this fraction of the gap between the node's bound and
#: the pruning threshold ends the rounds (on a 58-variable, 76-row running-mean instance the
#: three rounds closed 62 %, 7 % and 2 % of it in 3.6, 5.2 and 6.3 s, none pruning the root).
TAILING_OFF = 0.2
#: Largest number of negative eigenvectors of ``W - z z'`` cut per round (the most negative
#: ones): each is a dense row over every lifted column, and a few of them make the LP's
#: factorisation dense (a 40-variable root: 54 such rows, 1.3 s for its next LP).
PSD_MAX = 3


# ============================================================================ HiGHS helpers
def _lp(
    cost: FloatArray,
    col_lo: FloatArray,
    col_hi: FloatArray,
    rows: FloatArray,
    row_hi: FloatArray,
    h: Any,
) -> tuple[FloatArray, FloatArray] | None:
    """``max cost'x`` s.t. ``rows x <= row_hi``, column bounds; (x, |row duals|) or None."""
    return _lp_sparse(cost, col_lo, col_hi, _Colwise(np.asarray(rows, dtype=float)), row_hi, h)


class _Colwise:
    """The column-wise (CSC) arrays of a dense matrix, built by numpy.

    ``_lp``'s matrices are small and dense: scipy's constructor costs more than HiGHS's solve.
    """

    def __init__(self, M: FloatArray) -> None:
        self.shape = M.shape
        Mt = M.T
        nz = Mt != 0.0
        self.indptr = np.r_[0, np.cumsum(nz.sum(axis=1))]
        self.indices = np.nonzero(nz)[1]
        self.data = Mt[nz]


def _new_highs() -> Any:
    h = _quiet_highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", 1)
    h.setOptionValue("presolve", "off")
    # LP points become incumbents: keep HiGHS's row violations below FEAS_TOL
    h.setOptionValue("primal_feasibility_tolerance", 1e-10)
    h.setOptionValue("dual_feasibility_tolerance", DUAL_TOL)
    return h


def _tighter_duals(h: Any, ncol: int) -> tuple[FloatArray, FloatArray] | None:
    """Re-solve the model held by ``h`` from its basis with :data:`TIGHT_DUAL_TOL`.

    The bounds are evaluated from the duals: a reduced cost off by HiGHS's default ``1e-7``
    on each of a lifted LP's thousand columns loosens the bound by up to ``1e-4`` (a
    48-variable running-mean instance: the validated root bound ``1.2e-5`` above the LP's
    optimum, ``1e-9`` with the tight tolerance, which certifies it at the root).
    """
    h.setOptionValue("dual_feasibility_tolerance", TIGHT_DUAL_TOL)
    try:
        return _run(h, ncol)
    finally:
        h.setOptionValue("dual_feasibility_tolerance", DUAL_TOL)


# ============================================================================ the bound
@dataclass
class _Relax:
    """Separable over-estimator data of one node (McCormick pairs, secants, exact squares)."""

    pr: _Pairs
    sec_const: float
    pos: NDArray[np.bool_]


def _relax(Q: FloatArray, q: FloatArray, lw: FloatArray, up: FloatArray) -> _Relax:
    d = np.diag(Q)
    pos = d > 0.0
    Qm = Q.copy()
    Qm[np.diag_indices_from(Qm)] = np.where(pos, 0.0, d)
    qs = q + np.where(pos, d * (lw + up), 0.0)
    pr = _pairs(Qm, qs, lw, up, np.zeros(q.shape[0], dtype=bool))
    sec = -float(np.sum(np.where(pos, d * lw * up, 0.0)))
    pr.mag += float(np.sum(np.abs(np.where(pos, d, 0.0))))
    return _Relax(pr=pr, sec_const=sec, pos=pos)


def _bound(
    rx: _Relax,
    lam: FloatArray,
    y: FloatArray,
    G: FloatArray,
    g: FloatArray,
    lw: FloatArray,
    up: FloatArray,
) -> tuple[float, FloatArray]:
    """``U(lam, y)``: a valid bound over ``{lw <= z <= up, G z <= g}`` for any lam, y >= 0."""
    pr = rx.pr
    lam = np.clip(lam, 0.0, 1.0)
    y = np.maximum(y, 0.0)
    n = pr.rho.shape[0]
    r = pr.rho + _scatter(pr.iu, pr.ju, lam * pr.dai, lam * pr.daj, n) - G.T @ y
    vals, z = _phi(r, pr.d, lw, up)
    total = float(vals.sum()) + pr.const + float(np.sum(lam * pr.db)) + float(y @ g)
    total += rx.sec_const
    ymag = float(np.abs(y) @ (np.abs(G).sum(axis=1) + np.abs(g))) if y.size else 0.0
    return total + 8.0 * _EPS * (n + G.shape[0] + 4) * (pr.mag + ymag), z


def _mccormick_lp(
    rx: _Relax,
    Q: FloatArray,
    G: FloatArray,
    g: FloatArray,
    lw: FloatArray,
    up: FloatArray,
    h: Any,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None:
    """The McCormick LP over the node; returns (z, lam, y, per-coordinate gap) or None."""
    pr = rx.pr
    n = lw.shape[0]
    P = pr.iu.shape[0]
    S = np.flatnonzero(pr.d < 0.0)
    fr = (0.0, 0.25, 0.5, 0.75, 1.0)
    ns = S.shape[0]
    ncol = n + P + ns
    # rows: pair faces (2P), tangents (len(fr) ns), polytope rows
    nrow = 2 * P + len(fr) * ns + G.shape[0]
    R = np.zeros((nrow, ncol))
    rhs = np.zeros(nrow)
    pidx = np.arange(P)
    a1i, a1j, b1 = pr.a2i + pr.dai, pr.a2j + pr.daj, pr.b2 + pr.db
    # face 1: t_p - a1i z_i - a1j z_j <= b1 ; face 2 likewise
    R[pidx, n + pidx] = 1.0
    R[pidx, pr.iu] -= a1i
    R[pidx, pr.ju] -= a1j
    rhs[:P] = b1
    R[P + pidx, n + pidx] = 1.0
    R[P + pidx, pr.iu] -= pr.a2i
    R[P + pidx, pr.ju] -= pr.a2j
    rhs[P:2 * P] = pr.b2
    row = 2 * P
    for k, i in enumerate(S):
        for f in fr:
            tau = lw[i] + f * (up[i] - lw[i])
            # s_i <= d_i (2 tau z_i - tau^2)
            R[row, n + P + k] = 1.0
            R[row, i] = -2.0 * pr.d[i] * tau
            rhs[row] = -pr.d[i] * tau * tau
            row += 1
    R[row:, :n] = G
    rhs[row:] = g
    cost = np.r_[pr.rho - _scatter(pr.iu, pr.ju, pr.a2i, pr.a2j, n), np.ones(P + ns)]
    col_lo = np.r_[lw, np.full(P + ns, -np.inf)]
    col_hi = np.r_[up, np.full(P + ns, np.inf)]
    out = _lp(cost, col_lo, col_hi, R, rhs, h)
    if out is None:
        return None
    x, dual = out
    z = np.clip(x[:n], lw, up)
    mu1, mu2 = dual[:P], dual[P:2 * P]
    tot = mu1 + mu2
    lam = np.asarray(np.where(tot > 0.0, mu1 / np.where(tot > 0.0, tot, 1.0), 0.5), dtype=float)
    y = dual[row:]
    # over-estimation gap at the LP point, per coordinate (for branching)
    t = x[n:n + P]
    gp = np.maximum(t - 2.0 * Q[pr.iu, pr.ju] * z[pr.iu] * z[pr.ju], 0.0)
    gap = _scatter(pr.iu, pr.ju, gp, gp, n)
    dq = np.diag(Q)
    gap += np.where(rx.pos, dq * ((lw + up) * z - lw * up - z * z), 0.0)
    return z, lam, y, gap


def _rlt_lp(
    Q: FloatArray,
    q: FloatArray,
    G: FloatArray,
    g: FloatArray,
    lw: FloatArray,
    up: FloatArray,
    h: Any,
    stop: float = -math.inf,
    slack: float = 0.0,
    z_ref: FloatArray | None = None,
    refresh: Callable[[FloatArray], float] | None = None,
) -> tuple[float, FloatArray, FloatArray, bool] | None:
    r"""Lifted LP (McCormick + RLT products of rows with bounds), with a self-validated bound.

    Variables ``z`` and ``W_ij ~ z_i z_j`` (``i <= j``).  Rows: the four McCormick inequalities
    of every ``W_ij``, the rows ``G z <= g``, and the products of each row's slack with each
    bound slack, :math:`(g_r - G_r z)(z_i - l_i) \ge 0` and :math:`(g_r - G_r z)(u_i - z_i)
    \ge 0`, linearised; the products are added as cutting planes (those violated at the LP
    point, HiGHS warm-started) until none is violated by more than ``1e-9``, at most
    :data:`RLT_ROUNDS` rounds.  The first round with violated products adds only them; the
    semidefinite tangent rows (at most :data:`PSD_MAX`) and the triangle rows join from the
    next round (or at once when no product is violated), and a products-only round does not
    end the rounds by tailing off.  Every row is valid for ``W = z z'`` on the node's polytope, so
    for any multipliers ``mu >= 0`` of the rows
    ``f(z) <= mu'rhs + max_{cols in bounds} (cost - R'mu)'(z, W)``, evaluated here in closed
    form (each ``W_ij`` ranges over the interval of ``z_i z_j`` on the box).  The validated
    bound is evaluated after every LP solve and the cut loop stops as soon as it is at most
    ``stop`` (the incumbent plus the pruning tolerance: the node is then pruned, and more cuts
    could only lower a bound that already suffices).  Returns ``(bound, z, branching score,
    whether products were left unlifted)`` or None if the LP failed.

    ``slack`` (absolute, ``>= 0``) lets the smallest products go unlifted: a product
    ``2 Q_ij z_i z_j`` whose largest over-estimation on the box, ``2 |Q_ij| w_i w_j``, is
    among the smallest summing to at most ``slack`` is replaced by the McCormick face that is
    exact (or nearest) at ``z_ref`` (the incumbent; the box's centre if None): a linear
    over-estimator of it on the box, so the bound stays valid and is at most ``slack`` looser.
    Its ``W_ij`` keeps its column (the semidefinite and triangle cuts use it) but loses its
    cost and McCormick rows, and the products of rows with bounds are cut only where every
    pair they need is lifted; a round whose violated products all need unlifted pairs ends
    the rounds.  Where the node is then not pruned, every product is lifted in the same
    HiGHS model (the left-out McCormick rows added, the costs restored, the faces' linear
    terms removed) and the rounds go on from its basis; should that LP fail, the smaller
    LP's bound is returned (the last element True).
    On the attack QPs of a TCP-like protocol most products are tiny (a 60-variable
    running-mean instance: 436 of 1,830 products above ``1e-9`` of the largest), and the LP
    is that much smaller.

    ``refresh`` (the caller's incumbent): called with each LP point (clipped to the box, a
    point of the polytope up to HiGHS's row tolerance), it offers it as an incumbent and
    returns the pruning threshold after it; the rounds and the tighter duals then aim at the
    larger of ``stop`` and that threshold (with a poor incumbent at the root, ``stop`` alone
    ends the rounds by tailing off before the LP has found the optimum).
    """
    import scipy.sparse as sp

    n = lw.shape[0]
    iu, ju = np.triu_indices(n)
    P = iu.shape[0]
    widx = n + np.arange(P)
    li, ui, lj, uj = lw[iu], up[iu], lw[ju], up[ju]
    prods = np.stack([li * lj, li * uj, ui * lj, ui * uj])
    wl, wu = prods.min(axis=0), prods.max(axis=0)
    same = iu == ju
    wl = np.where(same, np.where((li <= 0.0) & (ui >= 0.0), 0.0, wl), wl)
    m = G.shape[0]
    q0 = q
    q, const, keep = _unlifted(Q, q, lw, up, iu, ju, slack, z_ref)
    # the products of a row with a bound whose pairs are all lifted (the unlifted W_ij are
    # free in their bounds: cuts on them would only chase those columns)
    usable = np.ones((m, n), dtype=bool)
    if not keep.all():
        unlifted = np.zeros((n, n))
        unlifted[iu[~keep], ju[~keep]] = 1.0
        unlifted = np.maximum(unlifted, unlifted.T)
        usable = ((G != 0.0).astype(float) @ unlifted) == 0.0
    cost = np.r_[q, np.where(keep, np.where(same, np.diag(Q)[iu], 2.0 * Q[iu, ju]), 0.0)]
    cw = cost[n:]
    # McCormick: -W + lj zi + li zj <= li lj ; -W + uj zi + ui zj <= ui uj  (W from below)
    #            W - uj zi - li zj <= -li uj ; W - lj zi - ui zj <= -ui lj  (W from above)
    # While only the rows G z <= g bind z, a W_ij of positive cost meets only the two rows from
    # above and one of negative cost only the two from below (each W_ij is in no other row):
    # the first LP has those, half the rows and the same optimum; the other halves join the
    # first cut round, whose rows bind W in both directions.
    first_rows = _mccormick_rows(np.flatnonzero(keep & (cw > 0.0)),
                                 np.flatnonzero(keep & (cw < 0.0)), widx, iu, ju, li, ui, lj,
                                 uj, 0)
    rest = _mccormick_rows(np.flatnonzero(keep & (cw < 0.0)), np.flatnonzero(keep & (cw > 0.0)),
                           widx, iu, ju, li, ui, lj, uj, 0)
    rows_i, rows_j, vals, rhs, nrow = first_rows
    if m:
        gr, gc = np.nonzero(G)
        rows_i.append(nrow + gr)
        rows_j.append(gc)
        vals.append(G[gr, gc])
        rhs.append(g.copy())
        nrow += m
    ncol = n + P
    R = _csr(rows_i, rows_j, vals, nrow, ncol)
    b = np.concatenate(rhs)
    R_rest: Any = None
    if rest[4]:
        R_rest, b_rest = _csr(*rest[:3], rest[4], ncol), np.concatenate(rest[3])
    stop -= const

    def threshold(x: FloatArray) -> float:
        # the LP point is a point of the polytope (its rows hold to HiGHS's 1e-10): offered
        # as an incumbent, it may raise the pruning threshold (a poor incumbent at the root
        # would otherwise stop the cut rounds, or the tighter duals, too early)
        if refresh is None:
            return stop
        return max(stop, refresh(np.clip(x[:n], lw, up)) - const)

    col_lo = np.r_[lw, wl]
    col_hi = np.r_[up, wu]
    out = _lp_sparse(cost, col_lo, col_hi, R.tocsc(), b, h)
    if out is None:
        return None
    blocks = [R]
    rhs_all = [b]
    thr_x = threshold(out[0])
    out, val0 = _validated(h, ncol, out, blocks, rhs_all, cost, col_lo, col_hi, thr_x)
    if val0 is None:  # pragma: no cover - HiGHS returned a short dual
        return None
    val: float = val0
    x = out[0]

    def result() -> tuple[float, FloatArray, FloatArray, bool]:
        # the bound with the unlifted faces' constant, the point, the branching scores
        zr = np.clip(x[:n], lw, up)
        err = np.abs(cost[n:]) * np.abs(x[n:] - zr[iu] * zr[ju])
        return (val + const + 8.0 * _EPS * (P + 4) * abs(const), zr,
                _scatter(iu, ju, err, err, n), not keep.all())

    pos: Any = None
    Gs: Any = None
    products_done = False
    fallback = None
    for _attempt in range(2):
        if val <= thr_x:
            break
        if pos is None and m:  # the cut rounds' index data, only where they run
            pos = np.zeros((n, n), dtype=np.intp)
            pos[iu, ju] = widx
            pos[ju, iu] = widx
            Gs = sp.csr_matrix(G)
        prev = math.inf
        deferred = failed = False
        for _ in range(RLT_ROUNDS if m else 0):
            if val <= thr_x:
                break
            if math.isfinite(thr_x) and not deferred and (
                    prev - val < TAILING_OFF * (prev - thr_x)):
                # the last round closed too little of the gap to the incumbent: more rounds
                # of ever larger LPs would not prune the node either; branch instead
                break
            prev = val
            z = x[:n]
            Wf = np.empty((n, n))
            Wf[iu, ju] = x[n:]
            Wf[ju, iu] = x[n:]
            GW = G @ Wf
            Gz = G @ z
            # violation of the linearised products at (z, W), rows (r, i)
            v_lo = -g[:, None] * z[None, :] + GW - lw[None, :] * Gz[:, None] + g[:, None] * lw
            v_up = g[:, None] * z[None, :] - GW + up[None, :] * Gz[:, None] - g[:, None] * up
            thr = 1e-9 * (1.0 + np.abs(g))[:, None]
            viol_lo, viol_up = v_lo > thr, v_up > thr
            sel_lo = np.argwhere(viol_lo & usable)
            sel_up = np.argwhere(viol_up & usable)
            skipped = int(np.count_nonzero(viol_lo) + np.count_nonzero(viol_up)) - (
                sel_lo.shape[0] + sel_up.shape[0])
            if skipped and sel_lo.shape[0] + sel_up.shape[0] == 0:
                # every violated product needs unlifted pairs: lift them (below)
                break
            psd = tri = None
            # the products of rows with bounds first: sparse rows that alone close most roots
            # (a 56-variable one: 0.19 s to 0.08 s with the semidefinite and triangle rows
            # left for a round where they are needed); the dense semidefinite rows then
            deferred = not products_done and sel_lo.shape[0] + sel_up.shape[0] > 0
            if not deferred:
                psd = _psd_cuts(Wf, z, iu, ju, ncol, n)
                tri = _triangle_cuts(z, Wf, lw, up, pos, ncol, TRIANGLES_PER_VAR * n)
            products_done = True
            if sel_lo.shape[0] + sel_up.shape[0] == 0 and psd is None and tri is None:
                break
            new_rows = []
            new_rhs = []
            if R_rest is not None:  # the McCormick halves the first LP left out
                new_rows.append(R_rest)
                new_rhs.append(b_rest)
                R_rest = None
            for cut in (psd, tri):
                if cut is not None:
                    new_rows.append(cut[0])
                    new_rhs.append(cut[1])
            for sel, lower in ((sel_lo, True), (sel_up, False)):
                if sel.shape[0] == 0:
                    continue
                rsel, ii = sel[:, 0], sel[:, 1]
                k = rsel.shape[0]
                bnd = (lw if lower else up)[ii]
                sg = 1.0 if lower else -1.0
                # lower: -g_r z_i + sum_j G_rj W_ij - l_i sum_j G_rj z_j <= -g_r l_i
                # upper:  g_r z_i - sum_j G_rj W_ij + u_i sum_j G_rj z_j <= g_r u_i
                Gsel = Gs[rsel]
                coo = Gsel.tocoo()
                ri_, cj_ = coo.row, coo.col
                ii_ = ii[ri_]
                data = np.r_[-sg * g[rsel], sg * coo.data, -sg * bnd[ri_] * coo.data]
                rows_ = np.r_[np.arange(k), ri_, ri_]
                cols_ = np.r_[ii, pos[ii_, cj_], cj_]
                new_rows.append(sp.csr_matrix((data, (rows_, cols_)), shape=(k, ncol)))
                new_rhs.append(-sg * g[rsel] * bnd)
            Rn = sp.vstack(new_rows).tocsr()
            Rn.sum_duplicates()
            bn = np.concatenate(new_rhs)
            _add_rows(h, Rn, bn)
            blocks.append(Rn)
            rhs_all.append(bn)
            out_r = _run(h, ncol)
            if out_r is None:
                failed = True
                break
            thr_x = max(thr_x, threshold(out_r[0]))
            out_r, val_r = _validated(h, ncol, out_r, blocks, rhs_all, cost, col_lo, col_hi,
                                      thr_x)
            if val_r is None:  # pragma: no cover - HiGHS returned a short dual
                failed = True
                break
            out, val, x = out_r, val_r, out_r[0]
        if failed:
            if not _attempt:
                return None
            break  # after lifting: the last validated LP's bound holds
        if keep.all() or val <= thr_x:
            break
        # products were left unlifted and the node is not pruned: lift them in this model
        # (their McCormick rows, their costs, the faces' linear terms out) and go on from its
        # basis; lifting changes the bound by at most the slack, so this LP would not prune
        # alone either, and the warm start saves solving it from scratch
        fallback = result()
        miss = np.flatnonzero(~keep)
        mi, mj, mv, mb, mn = _mccormick_rows(miss, miss, widx, iu, ju, li, ui, lj, uj, 0)
        Rm, bm = _csr(mi, mj, mv, mn, ncol), np.concatenate(mb)
        cost = np.r_[q0, np.where(same, np.diag(Q)[iu], 2.0 * Q[iu, ju])]
        h.changeColsCost(ncol, np.arange(ncol, dtype=np.int32), cost)
        _add_rows(h, Rm, bm)
        blocks.append(Rm)
        rhs_all.append(bm)
        stop += const
        thr_x += const
        const = 0.0
        keep = np.ones(P, dtype=bool)
        usable = np.ones((m, n), dtype=bool)
        out_l = _run(h, ncol)
        if out_l is None:
            break
        thr_x = max(thr_x, threshold(out_l[0]))
        out_l, val_l = _validated(h, ncol, out_l, blocks, rhs_all, cost, col_lo, col_hi, thr_x)
        if val_l is None:  # pragma: no cover - HiGHS returned a short dual
            break
        out, val, x = out_l, val_l, out_l[0]
        fallback = None
    # should the lifted LP have failed, the smaller LP's result still holds
    return fallback if fallback is not None else result()


def _csr(rows: list[Any], cols: list[Any], vals: list[Any], nrow: int, ncol: int) -> Any:
    """A CSR matrix from lists of triplet arrays (duplicates summed)."""
    import scipy.sparse as sp

    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(nrow, ncol))


def _add_rows(h: Any, R: Any, b: FloatArray) -> None:
    """Append the rows ``R x <= b`` (CSR) to the model held by ``h``."""
    import highspy

    h.addRows(R.shape[0], np.full(R.shape[0], -highspy.kHighsInf), b, R.nnz,
              R.indptr[:-1].astype(np.int32), R.indices.astype(np.int32), R.data)


def _mccormick_rows(
    above: NDArray[np.intp], below: NDArray[np.intp], widx: NDArray[np.intp],
    iu: NDArray[np.intp], ju: NDArray[np.intp], li: FloatArray, ui: FloatArray, lj: FloatArray,
    uj: FloatArray, nrow: int,
) -> tuple[list[Any], list[Any], list[Any], list[Any], int]:
    """Triplets of McCormick rows: ``W_p`` from above for ``above``, from below for ``below``.

    Rows are numbered from ``nrow``; returns (rows, columns, values, rhs, row count).
    """
    rows_i: list[Any] = []
    rows_j: list[Any] = []
    vals: list[Any] = []
    rhs: list[Any] = []
    for pr, sgn, ci, cj, rr in (
        (below, -1.0, lj, li, li * lj),
        (below, -1.0, uj, ui, ui * uj),
        (above, 1.0, -uj, -li, -li * uj),
        (above, 1.0, -lj, -ui, -ui * lj),
    ):
        r = nrow + np.arange(pr.shape[0])
        rows_i += [r, r, r]
        rows_j += [widx[pr], iu[pr], ju[pr]]
        vals += [np.full(pr.shape[0], sgn), ci[pr], cj[pr]]
        rhs.append(rr[pr])
        nrow += pr.shape[0]
    return rows_i, rows_j, vals, rhs, nrow


def _unlifted(
    Q: FloatArray, q: FloatArray, lw: FloatArray, up: FloatArray, iu: NDArray[np.intp],
    ju: NDArray[np.intp], slack: float, z_ref: FloatArray | None,
) -> tuple[FloatArray, float, NDArray[np.bool_]]:
    """``_rlt_lp``'s products left unlifted within ``slack``: (linear term, constant, kept).

    Each left-out product's McCormick face (nearest at ``z_ref``) is folded into the linear
    term and the constant; ``kept`` marks the lifted pairs (every square is kept).
    """
    P = iu.shape[0]
    keep = np.ones(P, dtype=bool)
    if not slack > 0.0:
        return q, 0.0, keep
    w = up - lw
    qq = 2.0 * Q[iu, ju]
    mag = np.where(iu == ju, math.inf, np.abs(qq) * w[iu] * w[ju])
    order = np.argsort(mag, kind="stable")
    k = int(np.searchsorted(np.cumsum(mag[order]), slack, side="right"))
    if k == 0:
        return q, 0.0, keep
    d = order[:k]
    keep[d] = False
    i, j, c = iu[d], ju[d], qq[d]
    li, ui, lj, uj = lw[i], up[i], lw[j], up[j]
    zr = 0.5 * (lw + up) if z_ref is None else np.clip(z_ref, lw, up)
    zi, zj = zr[i], zr[j]
    # c z_i z_j <= c (a z_i + b z_j - e): for c > 0 an over-, for c < 0 an under-estimator
    # of z_i z_j; of its two faces, the one whose error at z_ref is smaller
    over = c > 0.0
    first = np.where(over, (zi - li) * (uj - zj) <= (ui - zi) * (zj - lj),
                     (zi - li) * (zj - lj) <= (ui - zi) * (uj - zj))
    a = np.where(over, np.where(first, uj, lj), np.where(first, lj, uj))
    b = np.where(first, li, ui)
    e = a * b
    qn = q.copy()
    np.add.at(qn, i, c * a)
    np.add.at(qn, j, c * b)
    return qn, -float(np.sum(c * e)), keep


def _validated(
    h: Any, ncol: int, out: tuple[FloatArray, FloatArray], blocks: list[Any],
    rhs_all: list[FloatArray], cost: FloatArray, col_lo: FloatArray, col_hi: FloatArray,
    stop: float,
) -> tuple[tuple[FloatArray, FloatArray], float | None]:
    """The lifted LP's solution and validated bound, its duals tightened where that pays.

    When the LP's optimum prunes the node (at most ``stop``) but the validated bound does not,
    being above it by more than :data:`DUAL_SLACK` relative, the LP is re-solved with tighter
    duals (:func:`_tighter_duals`) and the smaller of the two validated bounds kept.
    """
    val = _rlt_bound(blocks, rhs_all, out[1], cost, col_lo, col_hi)
    if val is None or val <= stop:
        return out, val
    obj = float(h.getInfo().objective_function_value)
    if obj > stop or val - obj <= DUAL_SLACK * (1.0 + abs(obj)):
        # tighter duals cannot prune a node whose LP optimum is above the incumbent
        return out, val
    again = _tighter_duals(h, ncol)
    if again is not None:
        v2 = _rlt_bound(blocks, rhs_all, again[1], cost, col_lo, col_hi)
        if v2 is not None and v2 < val:
            return again, v2
    return out, val


def _rlt_bound(
    blocks: list[Any], rhs_all: list[FloatArray], mu: FloatArray, cost: FloatArray,
    col_lo: FloatArray, col_hi: FloatArray,
) -> float | None:
    """The lifted LP's bound by our arithmetic for row multipliers ``mu`` (None: short dual).

    ``f <= mu'rhs + max over the column bounds of (cost - R'mu)'(z, W)``, plus a rounding
    allowance; valid for any ``mu >= 0`` (HiGHS only proposes it).
    """
    ncol = cost.shape[0]
    nrow = sum(B.shape[0] for B in blocks)
    if mu.shape[0] != nrow:
        return None
    amax = max(1.0, float(np.max(np.abs(np.r_[col_lo, col_hi]))))
    # block by block, in numpy (scipy's stacking and transposes cost more than the sums)
    red = cost.copy()
    val = 0.0
    mag = float(np.abs(cost).sum()) * amax
    off = 0
    for B, rb in zip(blocks, rhs_all, strict=True):
        k = B.shape[0]
        mk = mu[off:off + k]
        off += k
        rows = np.repeat(np.arange(k), np.diff(B.indptr))
        red -= np.bincount(B.indices, weights=B.data * mk[rows], minlength=ncol)
        val += float(mk @ rb)
        absrow = np.bincount(rows, weights=np.abs(B.data), minlength=k)
        mag += float(mk @ (absrow * amax + np.abs(rb)))
    val += float(np.sum(np.maximum(red * col_lo, red * col_hi)))
    return val + 8.0 * _EPS * (ncol + nrow + 4) * mag


def _psd_cuts(
    Wf: FloatArray, z: FloatArray, iu: NDArray[np.intp], ju: NDArray[np.intp], ncol: int,
    n: int,
) -> tuple[Any, FloatArray] | None:
    """Tangent cuts of ``W - z z' >= 0`` at the LP point, for its negative eigenvectors.

    For any ``v``, ``(v'z)^2 <= v'Wv`` holds at ``W = z z'`` and the square is above its tangent
    at ``zh``: ``v'Wv >= 2 (v'zh)(v'z) - (v'zh)^2``, a valid linear row; it cuts off the LP
    point when ``v'(W - zh zh')v < 0``.  Also the tangents of ``z_i^2`` at ``zh_i``.
    """
    import scipy.sparse as sp

    w, V = np.linalg.eigh(Wf - np.outer(z, z))
    neg = np.flatnonzero(w < -1e-9)[:PSD_MAX]  # eigh sorts ascending: most negative first
    vecs = [V[:, k] for k in neg]
    diag_gap = np.diag(Wf) - z * z
    for i in np.flatnonzero(diag_gap < -1e-9):
        e = np.zeros(n)
        e[i] = 1.0
        vecs.append(e)
    if not vecs:
        return None
    Vm = np.array(vecs)  # (k, n)
    k = Vm.shape[0]
    vz = Vm @ z
    coefW = Vm[:, iu] * Vm[:, ju] * np.where(iu == ju, 1.0, 2.0)[None, :]
    # -v'Wv + 2 (v'zh) v'z <= (v'zh)^2
    rows = np.hstack([2.0 * vz[:, None] * Vm, -coefW])
    R = sp.csr_matrix(rows)
    R.eliminate_zeros()
    assert R.shape == (k, ncol)
    return R, vz * vz


#: Largest number of triangle rows added per cut round, per variable of the node.
TRIANGLES_PER_VAR = 4
#: HiGHS's dual feasibility tolerance for the bounds' LPs (its default), and the tighter one
#: a lifted LP is re-solved with when its validated bound is above its optimum by more than
#: DUAL_SLACK relative (:func:`_tighter_duals`).
DUAL_TOL = 1e-7
TIGHT_DUAL_TOL = 1e-10
DUAL_SLACK = 1e-9
#: Triangle rows are separated on nodes with at most this many free coordinates (the check
#: enumerates the triples: 20,000 of them at 50).
TRIANGLE_MAX_N = 90
#: Sign patterns of the four triangle inequalities on ``(x_i, x_j, x_k, X_ij, X_ik, X_jk)``
#: and their right-hand sides.
_TRI_SIGNS = np.array([[1, 1, 1, -1, -1, -1], [-1, 0, 0, 1, 1, -1], [0, -1, 0, 1, -1, 1],
                       [0, 0, -1, -1, 1, 1]], dtype=float)
_TRI_RHS = np.array([1.0, 0.0, 0.0, 0.0])


def _triangle_cuts(
    z: FloatArray, Wf: FloatArray, lw: FloatArray, up: FloatArray, pos: NDArray[np.intp],
    ncol: int, limit: int,
) -> tuple[Any, FloatArray] | None:
    r"""Triangle inequalities violated at the LP point ``(z, W)``, on the node's box.

    On the cube the projection of :math:`\mathrm{conv}\{(x, xx^\top)\}` onto ``x`` and the
    off-diagonal :math:`X_{ij}` is the boolean quadric polytope (Burer and Letchford, 2009), so
    its triangle facets :math:`x_i + x_j + x_k - X_{ij} - X_{ik} - X_{jk} \le 1` and
    :math:`X_{ij} + X_{ik} - X_{jk} \le x_i` hold at every ``W = z z'`` with ``z`` in the node
    box, written in ``x = (z - l)/w``, :math:`X_{ij} = (W_{ij} - l_i z_j - l_j z_i + l_i
    l_j)/(w_i w_j)`: valid linear rows in ``(z, W)``.  Returns the ``limit`` most violated (by
    more than ``1e-7``), each scaled to a largest coefficient of 1, or None.
    """
    import scipy.sparse as sp

    w = up - lw
    act = np.flatnonzero(w > 1e-9 * (1.0 + np.abs(up)))
    na = act.shape[0]
    if na < 3 or na > TRIANGLE_MAX_N:
        return None
    la, wa = lw[act], w[act]
    x = (z[act] - la) / wa
    Wa = Wf[np.ix_(act, act)]
    X = (Wa - np.outer(la, z[act]) - np.outer(z[act], la) + np.outer(la, la)) / np.outer(wa, wa)
    r = np.arange(na)
    ti, tj, tk = np.nonzero((r[:, None, None] < r[None, :, None])
                            & (r[None, :, None] < r[None, None, :]))
    terms = np.stack([x[ti], x[tj], x[tk], X[ti, tj], X[ti, tk], X[tj, tk]], axis=1)  # (T, 6)
    viol = terms @ _TRI_SIGNS.T - _TRI_RHS[None, :]  # (T, 4)
    t_idx, kind = np.nonzero(viol > 1e-7)
    if t_idx.shape[0] == 0:
        return None
    order = np.argsort(-viol[t_idx, kind])[:limit]
    t_idx, kind = t_idx[order], kind[order]
    k = t_idx.shape[0]
    sg = _TRI_SIGNS[kind]  # (k, 6)
    a, b, c = act[ti[t_idx]], act[tj[t_idx]], act[tk[t_idx]]
    rows_: list[NDArray[np.intp]] = []
    cols_: list[NDArray[np.intp]] = []
    vals_: list[FloatArray] = []
    const = np.zeros(k)
    row = np.arange(k)
    for col, v in ((0, a), (1, b), (2, c)):  # x_v = (z_v - l_v) / w_v
        s_ = sg[:, col]
        rows_.append(row)
        cols_.append(v)
        vals_.append(s_ / w[v])
        const -= s_ * lw[v] / w[v]
    for col, (p, q) in ((3, (a, b)), (4, (a, c)), (5, (b, c))):
        s_ = sg[:, col] / (w[p] * w[q])
        rows_ += [row, row, row]
        cols_ += [pos[p, q], q, p]
        vals_ += [s_, -s_ * lw[p], -s_ * lw[q]]
        const += s_ * lw[p] * lw[q]
    R = _csr(rows_, cols_, vals_, k, ncol)
    rhs = _TRI_RHS[kind] - const
    scale = np.maximum(abs(R).max(axis=1).toarray().ravel(), np.abs(rhs))
    scale = np.where(scale > 0.0, scale, 1.0)
    D = sp.diags(1.0 / scale)
    return (D @ R).tocsr(), rhs / scale


def _lp_sparse(
    cost: FloatArray,
    col_lo: FloatArray,
    col_hi: FloatArray,
    R: Any,
    row_hi: FloatArray,
    h: Any,
) -> tuple[FloatArray, FloatArray] | None:
    """:func:`_lp` for a CSC matrix, scipy's or :class:`_Colwise` (infinite bounds allowed)."""
    import highspy

    nrow, ncol = R.shape
    inf = highspy.kHighsInf
    _pass_lp(h, np.asarray(cost, dtype=float), np.where(np.isfinite(col_lo), col_lo, -inf),
             np.where(np.isfinite(col_hi), col_hi, inf), np.full(nrow, -inf),
             np.asarray(row_hi, dtype=float), R.indptr, R.indices, R.data, maximize=True)
    return _run(h, ncol)


def _run(h: Any, ncol: int) -> tuple[FloatArray, FloatArray] | None:
    """Solve the model held by ``h``: (x, |row duals|), or None unless optimal and finite."""
    import highspy

    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    sol = h.getSolution()
    x = np.asarray(sol.col_value, dtype=float)
    y = np.abs(np.asarray(sol.row_dual, dtype=float))
    if x.shape[0] != ncol or not np.all(np.isfinite(x)) or not np.all(np.isfinite(y)):
        return None
    return x, y


def _empty_certificate(
    G: FloatArray, g: FloatArray, lw: FloatArray, up: FloatArray, h: Any
) -> bool:
    """True only if the phase-one LP's duals prove ``{lw <= z <= up, G z <= g}`` empty."""
    m, n = G.shape
    # max -sum s  s.t. G z - s <= g, s >= 0
    R = np.hstack([G, -np.eye(m)])
    out = _lp(np.r_[np.zeros(n), -np.ones(m)], np.r_[lw, np.zeros(m)],
              np.r_[up, np.full(m, np.inf)], R, g, h)
    if out is None:
        return False
    y = out[1]
    a = G.T @ y
    min_act = float(np.sum(np.minimum(a * lw, a * up))) - float(y @ g)
    allowance = 8.0 * _EPS * (n + m + 4) * float(np.abs(y) @ (np.abs(G).sum(axis=1) + np.abs(g)))
    return min_act > allowance + 1e-12 * float(np.sum(y))


def _tighten(
    G: FloatArray, g: FloatArray, lw: FloatArray, up: FloatArray, rounds: int = 4
) -> tuple[FloatArray, FloatArray, bool]:
    """Interval propagation on ``G z <= g``; returns (lw, up, possibly_nonempty)."""
    lw, up = lw.copy(), up.copy()
    if G.shape[0] == 0:
        return lw, up, True
    pos = G > 0.0
    neg = G < 0.0
    for _ in range(rounds):
        mins = np.where(pos, G * lw[None, :], np.where(neg, G * up[None, :], 0.0))
        total = mins.sum(axis=1)
        slack = g - total
        tolr = 1e-12 * (1.0 + np.abs(g) + np.abs(mins).sum(axis=1))
        if np.any(slack < -(FEAS_TOL * (1.0 + np.abs(g)) + tolr)):
            return lw, up, False
        with np.errstate(divide="ignore", invalid="ignore"):
            cand = (slack[:, None] + mins) / np.where(G != 0.0, G, 1.0)
        allow = (1e-12 + FEAS_TOL) * (1.0 + np.abs(cand))
        new_up = np.min(np.where(pos, cand + allow, np.inf), axis=0)
        new_lw = np.max(np.where(neg, cand - allow, -np.inf), axis=0)
        up2 = np.minimum(up, new_up)
        lw2 = np.maximum(lw, new_lw)
        if np.any(lw2 > up2):
            # crossing by more than the allowance: the node is empty
            return lw, up, False
        changed = np.any(up2 < up - 1e-9) or np.any(lw2 > lw + 1e-9)
        lw, up = lw2, up2
        if not changed:
            break
    return lw, up, True
