r"""Low-rank branch and bound of the polytope QP: branch only where the objective is convex.

Used by :func:`dosctl.boxqp.maximize_polytope_qp` on the normalised problem
``max z'Qz + q'z`` over ``{0 <= z <= 1, G z <= g}`` when ``Q`` has few positive eigenvalues
(the attack QPs of Section VI under the running-mean and horizon-mean readings: the positive
part of the attack quadratic has rank at most about the plant's state dimension, while the
variables are ``N m``).

Method
------
Write ``Q = V D V' - P`` with ``V`` the eigenvectors of the eigenvalues above
``-TAU max|eig|`` (``D`` their eigenvalues) and ``P`` positive semidefinite, null on the span
of ``V``.  With ``y = V'z`` the only nonconcave part of the objective is ``sum_i D_i y_i^2``,
``r`` terms.  The search is a best-first spatial branch and bound over boxes ``[l, u]`` of
``y``: on a node each ``D_i y_i^2`` is over-estimated by its secant ``D_i ((l_i + u_i) y_i -
l_i u_i)`` (a tangent at the midpoint when ``D_i <= 0``), which leaves a concave QP over the
polytope and the rows ``l <= V'z <= u``, a convex QP that HiGHS's QP solver (via highspy)
solves; its point is an incumbent candidate and its multipliers are only *proposed*.  (proxqp,
tried first, declares some of these feasible node QPs primal infeasible, and its
closest-feasible mode can run for minutes on one node.)

**Bound (solver-independent).**  With ``P_d = P + d I`` (``d`` tiny) and ``z'z <= 1'z`` on the
cube, the relaxed objective is at most ``-z'P_d z + (w + d 1)'z + kappa``; dualising every
row and bound with multipliers ``mu, rho, sigma >= 0`` and ``delta = beta - alpha`` (the rows
on ``y``) gives, for any such multipliers,

.. math:: U = \kappa + \mu^\top g + \alpha^\top u - \beta^\top l + \rho^\top 1
          + \tfrac14\, r^\top P_d^{-1} r,\qquad
          r = w + d\,1 - G^\top\mu - \rho + \sigma + V\delta .

``delta`` is not taken from the solver but chosen so that ``V'r = 0`` (where ``P_d`` is only
``d``), and ``P_d^{-1}`` is applied through the eigen-decomposition computed once.  The bound
is our arithmetic with a rounding allowance; the solver's objective or status is never used.
A node whose QP fails keeps the bound of its parent's multipliers (valid for it too) and is
split; a node is pruned as empty only by the phase-one certificate of
:func:`~dosctl.boxqp.polytope_bounds._empty_certificate`.

The secant's error at the relaxation point is ``D_i (y_i - l_i)(u_i - y_i)``; the node is
split on the ``y_i`` of largest error, at the relaxation point (kept in the middle half).
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .._validate import FloatArray
from .branch_and_bound import _halves, _Node, _open_bound
from .polytope_bounds import FEAS_TOL, _empty_certificate, _lp, _new_highs

__all__: list[str] = []

_EPS = float(np.finfo(float).eps)
#: Eigenvalues above ``-TAU * max|eig|`` are branched on (or bounded by a tangent).
TAU = 1e-9
#: Largest number of positive eigenvalues for which the low-rank search is used (and at most
#: half the variables).
MAX_RANK = 32
#: A split keeps at least this fraction of the width on either side of the relaxation point.
SPLIT = 0.1
#: The search gives up when more than this share of its node QPs failed, after FAIL_AFTER.
FAIL_SHARE = 0.5
FAIL_AFTER = 64
#: Iterations of HiGHS's QP solver per node (a few times the variables suffice).
QP_ITERATIONS = 2000


def _few(lam: FloatArray) -> bool:
    """The rule of :meth:`LowRank.few` on the eigenvalues ``lam`` of ``Q``.

    1 to :data:`MAX_RANK` convex directions, at most half the variables.
    """
    scale = max(float(np.max(np.abs(lam))), 1e-300)
    pos = int(np.sum(lam > TAU * scale))
    return 0 < pos <= min(MAX_RANK, lam.shape[0] // 2)


def _applies(lam: FloatArray) -> bool:
    """The rule of :meth:`LowRank.of` on the eigenvalues ``lam`` of ``Q``.

    Few convex directions (:func:`_few`), or convex directions and no concave one at all: then
    the node problem is a linear programme, cheap at any rank.
    """
    scale = max(float(np.max(np.abs(lam))), 1e-300)
    convex = bool(np.any(lam > TAU * scale)) and bool(np.all(lam > -TAU * scale))
    return convex or _few(lam)


class _Incumbents(Protocol):
    """What the low-rank search needs of the polytope solver: its incumbent handling."""

    best_val: float
    best_z: FloatArray | None
    nodes: int
    h: Any

    def offer(self, z: FloatArray, ascend: bool) -> None: ...
    def _atol(self) -> float: ...


@dataclass
class _Relaxed:
    """A node's relaxation: its point and proposed multipliers (rows, ``z <= 1``, ``z >= 0``)."""

    z: FloatArray
    mu: FloatArray
    rho: FloatArray
    sigma: FloatArray
    #: multipliers of the rows ``V'z <= u`` then ``-V'z <= -l``
    ydual: FloatArray


class LowRank:
    """The split ``Q = V D V' - P`` of a normalised polytope QP and its search."""

    def __init__(
        self, Q: FloatArray, q: FloatArray, G: FloatArray, g: FloatArray,
        eig: tuple[FloatArray, FloatArray] | None = None,
    ) -> None:
        lam, vec = np.linalg.eigh(Q) if eig is None else eig
        scale = max(float(np.max(np.abs(lam))), 1e-300)
        keep = lam > -TAU * scale
        self.Q, self.q, self.G, self.g = Q, q, G, g
        self.n = q.shape[0]
        self.V = vec[:, keep]
        self.D = lam[keep]
        self.W = vec[:, ~keep]
        # P = -W diag(lam) W' has eigenvalues >= TAU * scale on its range
        # (above HiGHS's small-value threshold after the scaling below, so its Hessian stays
        # definite; it loosens the bound by at most delta n / 4)
        self.delta = 1e-8 * scale
        self.Pd = -lam[~keep] + self.delta
        n = q.shape[0]
        # the node QP is handed to HiGHS divided by the scale (HiGHS drops tiny entries)
        self.scale = scale
        self.P2 = 2.0 * ((self.W * (self.Pd - self.delta)) @ self.W.T + self.delta * np.eye(n))
        self.P2 /= scale
        self.Gy = np.vstack([G, self.V.T, -self.V.T])
        self._h: Any = None
        self._cols = np.arange(n, dtype=np.int32)
        # the state of the search between calls (:meth:`search` resumes)
        self._heap: list[_Node] | None = None
        self._duals: dict[int, tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = {}
        self._pruned = -math.inf
        self._seq = 0
        self._failed = self._done = 0
        # |z'(Q - V D V' + P) z| <= ||residual||_F z'z <= ||residual||_F n on the cube
        resid = Q - (self.V * self.D) @ self.V.T - (self.W * lam[~keep]) @ self.W.T
        self.split_error = float(np.linalg.norm(resid)) * self.n + 8.0 * _EPS * scale * self.n

    @staticmethod
    def few(Q: FloatArray) -> bool:
        """Whether ``Q`` has 1 to :data:`MAX_RANK` positive eigenvalues, at most half of n.

        Such a problem is solved in increments (:func:`dosctl.boxqp.maximize_polytope_qp`),
        where this search is fastest; a convex ``Q`` of higher rank (the search applies too)
        keeps the basis the lifted LP prefers.
        """
        return _few(np.linalg.eigvalsh(Q))

    @classmethod
    def of(cls, Q: FloatArray, q: FloatArray, G: FloatArray, g: FloatArray) -> LowRank | None:
        """The split of a problem to which the search applies (:func:`_applies`), else None."""
        lam, vec = np.linalg.eigh(Q)
        return cls(Q, q, G, g, (lam, vec)) if _applies(lam) else None

    # ------------------------------------------------------------------ the node problem
    def _linear(self, lw: FloatArray, u: FloatArray) -> tuple[FloatArray, float]:
        """Slopes and constants of the over-estimators of ``D_i y_i^2`` on ``[lw, u]``."""
        D = self.D
        mid = 0.5 * (lw + u)
        s = np.where(D > 0.0, D * (lw + u), 2.0 * D * mid)
        t = np.where(D > 0.0, -D * lw * u, -D * mid * mid)
        return s, float(t.sum())

    def bound(
        self, lw: FloatArray, u: FloatArray, mu: FloatArray, rho: FloatArray, sigma: FloatArray,
        ydual: FloatArray,
    ) -> float:
        """The dual bound ``U`` of the module docstring for the proposed multipliers."""
        if self.W.shape[1] == 0:
            return self._linear_bound(lw, u, mu, ydual)
        mu, rho, sigma = np.maximum(mu, 0.0), np.maximum(rho, 0.0), np.maximum(sigma, 0.0)
        s, kappa = self._linear(lw, u)
        base = self.q + self.V @ s + self.delta - self.G.T @ mu - rho + sigma
        d = -(self.V.T @ base)
        r = base + self.V @ d
        alpha, beta = np.maximum(-d, 0.0), np.maximum(d, 0.0)
        rv = self.V.T @ r
        rw = self.W.T @ r
        quad = 0.25 * (float(np.sum(rw * rw / self.Pd)) + float(rv @ rv) / self.delta)
        lin = kappa + float(mu @ self.g) + float(alpha @ u) - float(beta @ lw) + float(rho.sum())
        # rounding: W'r is off by at most e_j = 4 (n + 4) eps (|W|'|r|)_j, which moves
        # rw_j^2 / Pd_j by at most (2 |rw_j| e_j + e_j^2) / Pd_j
        e = 4.0 * (self.n + 4) * _EPS * (np.abs(self.W).T @ np.abs(r))
        quad_err = 0.25 * float(np.sum((2.0 * np.abs(rw) * e + e * e) / self.Pd))
        terms = (abs(kappa) + float(np.abs(mu) @ np.abs(self.g)) + float(alpha @ np.abs(u))
                 + float(beta @ np.abs(lw)) + float(rho.sum()) + quad)
        return lin + quad + quad_err + 64.0 * _EPS * (self.n + 8) * terms + self.split_error

    def _linear_bound(
        self, lw: FloatArray, u: FloatArray, mu: FloatArray, ydual: FloatArray
    ) -> float:
        """The bound of a node without concave part: the box kept, no regularisation.

        ``f <= kappa + w'z`` on the node; with ``mu, alpha, beta >= 0`` for the rows, ``V'z <=
        u`` and ``-V'z <= -l``, ``f <= kappa + mu'g + alpha'u - beta'l + sum_j max(r_j, 0)``
        with ``r = w - G'mu - V (alpha - beta)``, the maximum of ``r'z`` over the cube.
        """
        mu, yd = np.maximum(mu, 0.0), np.maximum(ydual, 0.0)
        r_ = self.V.shape[1]
        alpha, beta = yd[:r_], yd[r_:]
        s, kappa = self._linear(lw, u)
        r = self.q + self.V @ s - self.G.T @ mu - self.V @ (alpha - beta)
        box = float(np.maximum(r, 0.0).sum())
        lin = kappa + float(mu @ self.g) + float(alpha @ u) - float(beta @ lw)
        # rounding: r_j is off by at most 4 (n + r + 4) eps times the sum of its terms' sizes
        r_err = 4.0 * (self.n + r_ + 4) * _EPS * (
            np.abs(self.q) + np.abs(self.V) @ np.abs(s) + np.abs(self.G.T) @ mu
            + np.abs(self.V) @ (alpha + beta))
        terms = (abs(kappa) + float(mu @ np.abs(self.g)) + float(alpha @ np.abs(u))
                 + float(beta @ np.abs(lw)) + box)
        return (lin + box + float(r_err.sum()) + 64.0 * _EPS * (self.n + 8) * terms
                + self.split_error)

    def _model(self) -> Any:
        """A HiGHS model of the node QP (costs and the rows on ``y`` change per node)."""
        import highspy
        import scipy.sparse as sp

        n, rows = self.n, self.Gy.shape[0]
        h = _new_highs()
        # an active-set QP can cycle on a degenerate node: cap it (the node then keeps its
        # parent's bound)
        h.setOptionValue("qp_iteration_limit", QP_ITERATIONS)
        # only its multipliers are used (its point is checked against FEAS_TOL on its own):
        # the LP helpers' 1e-10 makes it call a QP optimal at a 3e-9 violation a solve error
        h.setOptionValue("primal_feasibility_tolerance", 1e-7)
        lp = highspy.HighsLp()
        lp.num_col_, lp.num_row_ = n, rows
        lp.col_cost_ = np.zeros(n)
        lp.col_lower_, lp.col_upper_ = np.zeros(n), np.ones(n)
        lp.row_lower_ = np.full(rows, -highspy.kHighsInf)
        lp.row_upper_ = np.r_[self.g, np.zeros(rows - self.g.shape[0])]
        R = sp.csc_matrix(self.Gy)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = R.indptr.astype(np.int32)
        lp.a_matrix_.index_ = R.indices.astype(np.int32)
        lp.a_matrix_.value_ = R.data.astype(float)
        if self.W.shape[1] == 0:
            # no concave direction: the node problem is a linear programme (HiGHS's QP
            # solver on the tiny d I alone is degenerate and fails on many nodes)
            h.passModel(lp)
            return h
        hess = highspy.HighsHessian()
        Hl = sp.csc_matrix(np.tril(self.P2))
        hess.dim_ = n
        hess.format_ = highspy.HessianFormat.kTriangular
        hess.start_ = Hl.indptr.astype(np.int32)
        hess.index_ = Hl.indices.astype(np.int32)
        hess.value_ = Hl.data.astype(float)
        model = highspy.HighsModel()
        model.lp_, model.hessian_ = lp, hess
        h.passModel(model)
        return h

    def relax(self, lw: FloatArray, u: FloatArray) -> _Relaxed | None:
        """The node's concave QP (HiGHS's QP solver): its point and proposed multipliers."""
        import highspy

        if self._h is None:
            self._h = self._model()
        h = self._h
        s, _ = self._linear(lw, u)
        n, k = self.n, self.G.shape[0]
        # the relaxed objective -z'(P + d I)z + (w + d 1)'z, minimised (w'z without a
        # concave part)
        w = self.q + self.V @ s + (self.delta if self.W.shape[1] else 0.0)
        h.changeColsCost(n, self._cols, -w / self.scale)
        r = self.V.shape[1]
        idx = np.arange(k, k + 2 * r, dtype=np.int32)
        h.changeRowsBounds(2 * r, idx, np.full(2 * r, -highspy.kHighsInf), np.r_[u, -lw])
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return None
        sol = h.getSolution()
        z = np.asarray(sol.col_value, dtype=float)
        rd = np.asarray(sol.row_dual, dtype=float)
        cd = np.asarray(sol.col_dual, dtype=float)
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(rd)) and np.all(np.isfinite(cd))):
            return None
        rd, cd = rd * self.scale, cd * self.scale
        return _Relaxed(z, np.abs(rd[:k]), np.maximum(-cd, 0.0), np.maximum(cd, 0.0),
                        np.abs(rd[k:]))

    def empty(self, lw: FloatArray, u: FloatArray, h: Any) -> bool:
        """True only if the phase-one LP's duals prove the node's polytope empty."""
        return _empty_certificate(self.Gy, np.r_[self.g, u, -lw], np.zeros(self.n),
                                  np.ones(self.n), h)

    def y_range(self, h: Any) -> tuple[FloatArray, FloatArray]:
        """Bounds of ``y = V'z`` over the polytope (LPs), the cube's where an LP fails."""
        V = self.V
        lo = np.minimum(V, 0.0).sum(axis=0)
        hi = np.maximum(V, 0.0).sum(axis=0)
        zl, zu = np.zeros(self.n), np.ones(self.n)
        for i in range(V.shape[1]):
            if self.D[i] <= 0.0:
                continue
            top = _lp(V[:, i], zl, zu, self.G, self.g, h)
            bot = _lp(-V[:, i], zl, zu, self.G, self.g, h)
            allow = 1e-9 * (1.0 + float(np.abs(V[:, i]).sum()))
            if top is not None:
                hi[i] = min(hi[i], float(V[:, i] @ top[0]) + allow)
            if bot is not None:
                lo[i] = max(lo[i], float(V[:, i] @ bot[0]) - allow)
        return lo, np.maximum(hi, lo)

    # ------------------------------------------------------------------ the search
    def search(
        self, inc: _Incumbents, max_nodes: int, deadline: float | None
    ) -> tuple[float, bool] | None:
        """Best-first search, resumed where it stopped; (upper bound, finished).

        The bound is in the normalised objective.  It stops after ``max_nodes`` nodes in all
        (``inc.nodes``) or at ``deadline`` and goes on from there when called again.  None if
        the node QPs fail too often (more than :data:`FAIL_SHARE` of the nodes, after
        :data:`FAIL_AFTER`): on such a problem (equality rows, thin nodes the emptiness
        certificate cannot prune) the caller's lifted-LP search is used instead.
        """
        if self._heap is None:
            l0, u0 = self.y_range(inc.h)
            self._heap = [_Node(-math.inf, 0, l0, u0, math.inf)]
        heap = self._heap
        # the multipliers of a node's parent bound it too (any multipliers >= 0 are valid)
        duals = self._duals
        finished = True
        while heap:
            node = heap[0]
            if inc.best_z is not None and node.bound <= inc.best_val + inc._atol():
                self._pruned = max(self._pruned, node.bound)
                heap.clear()
                break
            if inc.nodes >= max_nodes or (deadline is not None and time.perf_counter() > deadline):
                finished = False
                break
            heapq.heappop(heap)
            inc.nodes += 1
            lw, u = node.lw, node.up
            parent = duals.pop(node.seq, None)
            rx = self.relax(lw, u)
            self._done += 1
            if rx is None:
                self._failed += 1
                if self._done >= FAIL_AFTER and self._failed > FAIL_SHARE * self._done:
                    return None
                if self.empty(lw, u, inc.h):
                    continue
                # any multipliers bound it: its parent's, or none at all (the root)
                zero = (np.zeros(self.G.shape[0]), np.zeros(self.n), np.zeros(self.n),
                        np.zeros(2 * self.V.shape[1]))
                bound = min(node.bound, self.bound(lw, u, *(zero if parent is None else parent)))
                err = (u - lw) ** 2 * np.maximum(self.D, 0.0)
                y = 0.5 * (lw + u)
                mult = parent
            else:
                z = rx.z
                mult = (rx.mu, rx.rho, rx.sigma, rx.ydual)
                bound = min(node.bound, self.bound(lw, u, *mult))
                zc = np.clip(z, 0.0, 1.0)
                # only a point of the polytope is offered (the ascent starts from it)
                if self.G.shape[0] == 0 or float(np.max(
                        (self.G @ zc - self.g) / (1.0 + np.abs(self.g)))) <= FEAS_TOL:
                    val = float(zc @ self.Q @ zc + self.q @ zc)
                    inc.offer(zc, ascend=inc.best_z is None or val > inc.best_val)
                y = np.clip(self.V.T @ z, lw, u)
                err = np.maximum(self.D, 0.0) * (y - lw) * (u - y)
            if inc.best_z is not None and bound <= inc.best_val + inc._atol():
                self._pruned = max(self._pruned, bound)
                continue
            i = int(np.argmax(err))
            width = u[i] - lw[i]
            if err[i] <= 0.0 or width <= 1e-12 * (1.0 + abs(u[i])):
                self._pruned = max(self._pruned, bound)
                continue
            at = float(np.clip(y[i], lw[i] + SPLIT * width, u[i] - SPLIT * width))
            for c_lw, c_up in _halves(lw, u, i, at):
                self._seq += 1
                heapq.heappush(heap, _Node(-bound, self._seq, c_lw, c_up, bound))
                if mult is not None:
                    duals[self._seq] = mult
        return _open_bound(inc.best_val, self._pruned, heap), finished
