r"""The McCormick bound in its Lagrangian (dual) form: small LPs, self-validated bounds.

Each product term :math:`b\,z_i z_j` (``b = 2 Q_ij``, ``i < j``) of the normalised objective
is over-estimated on the node box by either face of its McCormick envelope, two affine
functions :math:`E^1_{ij}(z), E^2_{ij}(z) \ge b z_i z_j`.  For any multipliers
:math:`\lambda \in [0, 1]^{pairs}` the function

.. math:: F_\lambda(z) = q^\top z + \sum_i d_i z_i^2
          + \sum_{i<j} \big(E^2_{ij}(z) + \lambda_{ij} (E^1_{ij} - E^2_{ij})(z)\big)
          \ \ge\ f(z) \quad \text{on the box}

is separable (``d_i < 0`` only on spatial coordinates), so its maximum over the box is a sum
of one-dimensional maxima :math:`\phi_i(r_i(\lambda)) + \mathrm{const}(\lambda)`, computed in
closed form.  That number is a **valid upper bound for every** :math:`\lambda \in [0,1]`,
whatever solver produced :math:`\lambda`: the certificate is our own arithmetic.  Minimising
it over :math:`\lambda` is the dual of the McCormick LP (with the squares exact rather than by
tangents, so never weaker); :func:`_lagrangian_lp` finds a good :math:`\lambda` with one small
HiGHS LP (``n`` free columns, one per pair, two or three rows per coordinate) instead of the
primal McCormick LP with two rows and one column per pair.
"""

from __future__ import annotations

import os
import sys
import threading
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray
from ._problem import BoolArray
from .envelope import _Pairs, _pairs, _scatter
from .repair import _repair_multipliers

_EPS = float(np.finfo(float).eps)
#: Free multipliers above which HiGHS's first-order LP solver (PDLP) is tried before simplex.
PDLP_MIN_PAIRS = 8000


def _phi(r: FloatArray, d: FloatArray, lw: FloatArray, up: FloatArray) -> tuple[FloatArray,
                                                                              FloatArray]:
    """``max_{z in [lw, up]} r z + d z^2`` per coordinate (``d <= 0``) and the maximiser."""
    with np.errstate(divide="ignore", invalid="ignore"):
        zs = np.where(d < 0.0, np.clip(-r / (2.0 * np.where(d < 0.0, d, -1.0)), lw, up), 0.0)
    zv = np.where(r * up >= r * lw, up, lw)
    z = np.where(d < 0.0, zs, zv)
    return r * z + d * z * z, z


def _lagrangian_value(
    pr: _Pairs, lam: FloatArray, lw: FloatArray, up: FloatArray
) -> tuple[float, FloatArray]:
    """Valid upper bound ``max_box F_lambda`` for any ``lam`` (clipped to [0, 1]) and its z."""
    lam = np.clip(lam, 0.0, 1.0)
    n = pr.rho.shape[0]
    r = pr.rho + _scatter(pr.iu, pr.ju, lam * pr.dai, lam * pr.daj, n)
    vals, z = _phi(r, pr.d, lw, up)
    total = float(vals.sum()) + pr.const + float(np.sum(lam * pr.db))
    # rounding of the sums above: a few ulps of every term involved
    return total + 8.0 * _EPS * (n + 4) * pr.mag, z


_LOCAL = threading.local()
_BANNER_LOCK = threading.Lock()
_BANNER_DONE = False


def _quiet_highs() -> Any:
    """A new ``highspy.Highs``; the first one of the process is built with stdout silenced.

    HiGHS prints its copyright banner from C++ (file descriptor 1, before any option can be set)
    when the first instance of a process is built: that line would land in the user's terminal
    and in notebook outputs.
    """
    global _BANNER_DONE
    import highspy

    with _BANNER_LOCK:
        if _BANNER_DONE:
            return highspy.Highs()
        sys.stdout.flush()
        saved = os.dup(1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 1)
            h = highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            os.close(devnull)
        _BANNER_DONE = True
        return h


def _pass_lp(
    h: Any, cost: FloatArray, col_lo: FloatArray, col_hi: FloatArray, row_lo: FloatArray,
    row_hi: FloatArray, start: Any, index: Any, value: Any, maximize: bool = False,
) -> None:
    """Pass an LP with a column-wise matrix to ``h`` (bounds may be +-``kHighsInf``).

    Through highspy's array overload of ``passModel``: filling a ``HighsLp``'s fields
    converts every array element by element (1.0 ms for a 350-column, 1,300-row LP,
    against 0.1 ms here).  The integrality vector is all continuous: an LP.
    """
    import highspy

    ncol, nrow = int(cost.shape[0]), int(row_hi.shape[0])
    sense = highspy.ObjSense.kMaximize if maximize else highspy.ObjSense.kMinimize
    f64 = np.float64
    h.passModel(ncol, nrow, len(value), int(highspy.MatrixFormat.kColwise), int(sense),
                0.0, np.ascontiguousarray(cost, dtype=f64),
                np.ascontiguousarray(col_lo, dtype=f64), np.ascontiguousarray(col_hi, dtype=f64),
                np.ascontiguousarray(row_lo, dtype=f64), np.ascontiguousarray(row_hi, dtype=f64),
                np.ascontiguousarray(start, dtype=np.int32),
                np.ascontiguousarray(index, dtype=np.int32),
                np.ascontiguousarray(value, dtype=f64), np.zeros(ncol, dtype=np.int32))


def _highs() -> Any:
    """One HiGHS instance per thread, kept alive across nodes and calls (quiet, one thread)."""
    h = getattr(_LOCAL, "highs", None)
    if h is None:
        h = _quiet_highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("threads", 1)
        _LOCAL.highs = h
    return h


def _lagrangian_lp(
    pr: _Pairs, lw: FloatArray, up: FloatArray, vertex: BoolArray, solver: str = "simplex"
) -> tuple[FloatArray, FloatArray] | None:
    """Multipliers ``lam`` minimising the (tangent-approximated) dual, and the LP's primal z.

    Solves ``min sum_i s_i + db' lam`` s.t. ``s_i >= t (rho_i + sum_p dA_pi lam_p) + d_i t^2``
    at breakpoints ``t`` of ``[lw_i, up_i]`` (the bounds; the midpoint too on spatial
    coordinates), ``0 <= lam <= 1``, with HiGHS.  Returns None if HiGHS fails; the bound is
    then never taken from here.
    """
    import highspy

    n = pr.rho.shape[0]
    npair = pr.iu.shape[0]
    # breakpoints: rows (i, t)
    ri: list[NDArray[np.intp]] = [np.arange(n), np.arange(n)]
    rt: list[FloatArray] = [lw.copy(), up.copy()]
    S = np.flatnonzero(~vertex & (pr.d < 0.0))
    if S.shape[0]:
        for frac in (0.25, 0.5, 0.75):
            ri.append(S)
            rt.append(lw[S] + frac * (up[S] - lw[S]))
    row_i = np.concatenate(ri)
    row_t = np.concatenate(rt)
    nrow = row_i.shape[0]
    # rows of coordinate i, as a CSR-like grouping
    order = np.argsort(row_i, kind="stable")
    counts = np.bincount(row_i, minlength=n)
    starts = np.r_[0, np.cumsum(counts)]
    rows_of = order  # rows_of[starts[i]:starts[i+1]] are the rows of coordinate i
    # column s_i: +1 in each of its rows
    s_idx = rows_of
    s_val = np.ones(nrow)
    s_start = starts
    # column lam_p: -t * dA_pi in rows of i, -t * dA_pj in rows of j
    ci = counts[pr.iu]
    cj = counts[pr.ju]
    per = ci + cj
    p_start = nrow + np.r_[0, np.cumsum(per)]
    tot = int(per.sum())
    # gather row lists
    rep_i = np.repeat(np.arange(npair), ci)
    off_i = np.arange(int(ci.sum())) - np.repeat(np.r_[0, np.cumsum(ci)][:-1], ci)
    rows_i = rows_of[starts[pr.iu][rep_i] + off_i]
    rep_j = np.repeat(np.arange(npair), cj)
    off_j = np.arange(int(cj.sum())) - np.repeat(np.r_[0, np.cumsum(cj)][:-1], cj)
    rows_j = rows_of[starts[pr.ju][rep_j] + off_j]
    vals_i = -row_t[rows_i] * pr.dai[rep_i]
    vals_j = -row_t[rows_j] * pr.daj[rep_j]
    # interleave per column: first the i rows, then the j rows
    idx = np.empty(tot, dtype=np.int64)
    val = np.empty(tot)
    col_of_i = np.repeat(p_start[:-1] - nrow, ci) + off_i
    col_of_j = np.repeat(p_start[:-1] - nrow + ci, cj) + off_j
    idx[col_of_i] = rows_i
    idx[col_of_j] = rows_j
    val[col_of_i] = vals_i
    val[col_of_j] = vals_j
    h = _highs()
    h.setOptionValue("solver", solver)
    _pass_lp(h, np.r_[np.ones(n), pr.db], np.r_[np.full(n, -highspy.kHighsInf), np.zeros(npair)],
             np.r_[np.full(n, highspy.kHighsInf), np.ones(npair)],
             row_t * pr.rho[row_i] + pr.d[row_i] * row_t * row_t,
             np.full(nrow, highspy.kHighsInf), np.r_[s_start, p_start[1:]], np.r_[s_idx, idx],
             np.r_[s_val, val])
    h.run()
    status = h.getModelStatus()
    if status != highspy.HighsModelStatus.kOptimal and not (
        solver == "pdlp" and status == highspy.HighsModelStatus.kIterationLimit
    ):
        return None
    sol = h.getSolution()
    x = np.asarray(sol.col_value, dtype=float)
    y = np.abs(np.asarray(sol.row_dual, dtype=float))
    wsum = np.bincount(row_i, weights=y, minlength=n)
    zsum = np.bincount(row_i, weights=y * row_t, minlength=n)
    z = np.where(wsum > 0.0, zsum / np.where(wsum > 0.0, wsum, 1.0), 0.5 * (lw + up))
    return x[n:], np.clip(z, lw, up)


def _subset(pr: _Pairs, keep: BoolArray, lam_fixed: FloatArray) -> _Pairs:
    """The pairs in ``keep`` as free multipliers, the others fixed at ``lam_fixed``."""
    n = pr.rho.shape[0]
    fx = ~keep
    lf = lam_fixed[fx]
    rho = (
        pr.rho
        + np.bincount(pr.iu[fx], weights=lf * pr.dai[fx], minlength=n)
        + np.bincount(pr.ju[fx], weights=lf * pr.daj[fx], minlength=n)
    )
    const = pr.const + float(np.sum(lf * pr.db[fx]))
    return _Pairs(pr.iu[keep], pr.ju[keep], pr.a2i[keep], pr.a2j[keep], pr.b2[keep],
                  pr.dai[keep], pr.daj[keep], pr.db[keep], pr.d, rho, const, pr.mag)


def _complementary(pr: _Pairs, z: FloatArray, tol: float) -> tuple[FloatArray, BoolArray]:
    """Multipliers complementary to the point ``z``: the envelope face tight at ``z``.

    Returns ``lam`` (1: face 1, 0: face 2, 0.5 where both are tight within ``tol``) and the mask
    of those degenerate pairs, whose multipliers are still free.
    """
    zi, zj = z[pr.iu], z[pr.ju]
    e2 = pr.a2i * zi + pr.a2j * zj + pr.b2
    e1 = e2 + pr.dai * zi + pr.daj * zj + pr.db
    diff = e1 - e2
    degenerate = np.abs(diff) <= tol
    lam = np.where(degenerate, 0.5, np.where(diff < 0.0, 1.0, 0.0))
    return lam, degenerate


def _violations(
    pr: _Pairs, lam: FloatArray, lw: FloatArray, up: FloatArray, z: FloatArray
) -> FloatArray:
    """Per coordinate: ``phi_i(r_i) - (r_i z_i + d_i z_i^2) >= 0`` (zero where z is optimal)."""
    n = pr.rho.shape[0]
    r = pr.rho + _scatter(pr.iu, pr.ju, lam * pr.dai, lam * pr.daj, n)
    vals, _ = _phi(r, pr.d, lw, up)
    return vals - (r * z + pr.d * z * z)


def _zero_interval(
    d: FloatArray, lw: FloatArray, up: FloatArray, z: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The slopes ``r`` for which ``z_i`` maximises ``r z + d z^2`` on ``[lw_i, up_i]``."""
    w = up - lw
    at_lo = z <= lw + 1e-9 * w
    at_hi = (z >= up - 1e-9 * w) & ~at_lo
    stat = -2.0 * d * z  # stationary slope (0 for vertex coordinates)
    r_lo = np.where(at_lo, -np.inf, np.where(at_hi, -2.0 * d * up, stat))
    r_hi = np.where(at_hi, np.inf, np.where(at_lo, -2.0 * d * lw, stat))
    return r_lo, r_hi


def _mccormick_dual_bound(
    Q: FloatArray,
    q: FloatArray,
    lw: FloatArray,
    up: FloatArray,
    vertex: BoolArray,
    z: FloatArray,
    target: float,
    *,
    lp: bool = True,
) -> tuple[float, FloatArray]:
    """Valid McCormick-Lagrangian bound on ``max z'Qz + q'z`` over ``[lw, up]`` (vertex form).

    Cheapest first, stopping as soon as the bound is ``<= target``: (1) the multipliers
    complementary to the point ``z`` (usually the incumbent), pure arithmetic, then, on
    vertex-only nodes, their greedy repair (:mod:`~dosctl.boxqp.repair`); (2) a small LP
    over the degenerate multipliers next to the coordinates where (1) is not tight; (3) the
    full dual LP (``lp=False`` stops after (1)).  Every candidate is evaluated by
    :func:`_lagrangian_value`, valid for any multipliers, and the smallest is returned with a
    relaxation point for branching.
    """
    pr = _pairs(Q, q, lw, up, vertex)
    scale = 1e-12 * max(1.0, pr.mag)
    lam, deg = _complementary(pr, z, scale)
    best, _ = _lagrangian_value(pr, lam, lw, up)
    zrel = z
    if best <= target or pr.iu.shape[0] == 0:
        return best, zrel
    if np.all(vertex):
        slack_z = target - float(z @ Q @ z + q @ z)
        cand = _repair_multipliers(pr, lam, deg, lw, up, z, scale,
                                   budget=max(0.5 * slack_z, 0.0))
        b, _ = _lagrangian_value(pr, cand, lw, up)
        if b < best:
            best, lam = b, cand
        if best <= target:
            return best, zrel
    if not lp:
        return best, zrel
    # pairs whose multiplier can move the bound by little in total stay fixed (the bound
    # stays valid for any multipliers; fixing them costs at most their summed weight)
    weight = np.abs(pr.dai) + np.abs(pr.daj) + np.abs(pr.db)
    slack = target - float(z @ Q @ z + q @ z)
    for hops in (1, 2):
        bad = _violations(pr, lam, lw, up, z) > scale
        for _ in range(hops - 1):
            near = np.zeros_like(bad)
            near[pr.iu[bad[pr.ju]]] = True
            near[pr.ju[bad[pr.iu]]] = True
            bad |= near
        keep = deg & (bad[pr.iu] | bad[pr.ju])
        if slack > 0.0 and np.any(keep):
            kidx = np.flatnonzero(keep)
            order = kidx[np.argsort(weight[kidx], kind="stable")]
            nfix = int(np.searchsorted(np.cumsum(weight[order]), 0.25 * slack, side="right"))
            keep[order[:nfix]] = False
        if not np.any(keep):
            break
        sub = _subset(pr, keep, lam)
        # a first-order LP solve is enough when it certifies: its multipliers are checked
        for solver in ("pdlp", "simplex") if keep.sum() > PDLP_MIN_PAIRS else ("simplex",):
            out = _lagrangian_lp(sub, lw, up, vertex, solver)
            if out is None:
                continue
            cand = lam.copy()
            cand[keep] = out[0]
            b, _ = _lagrangian_value(pr, cand, lw, up)
            if b < best:
                best, lam, zrel = b, cand, out[1]
            if best <= target:
                return best, zrel
    out = _lagrangian_lp(pr, lw, up, vertex)
    if out is not None:
        b, _ = _lagrangian_value(pr, out[0], lw, up)
        if b < best:
            best, zrel = b, out[1]
    return best, zrel
