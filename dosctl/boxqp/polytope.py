r"""Certified global maximisation of a quadratic over a polytope (a box with linear rows).

The problem is

.. math:: \max f(a) = a^\top H a + c^\top a \quad \text{s.t.} \quad lo \le a \le hi,\quad
          A_{ub}\, a \le b_{ub},\quad A_{eq}\, a = b_{eq},

with ``H`` symmetric of any inertia.  It is the non-stationary attack of Section VI under the
running-mean and horizon-mean readings of the detection constraint
(:func:`dosctl.nonstationary_attack`): the box alone is the per-step reading, solved by
:func:`~dosctl.boxqp.maximize_box_qp`.

Method
------
The box is mapped to the unit cube, :math:`a = lo + (hi - lo) \circ z`, and searched by a
best-first spatial branch-and-bound (bisection near the relaxation point).  Unlike the box,
a polytope has vertices inside the cube, so no coordinate is binary: the box solver's vertex
form (:math:`z_i^2 = z_i`) does not hold here and is not used.

**Bound (solver-independent).**  Each node is bounded by a lifted LP (RLT): variables ``z``
and :math:`W_{ij} \approx z_i z_j`, the four McCormick inequalities of every ``W_ij`` on the
node box, the rows, and (as cutting planes) the products of every row's slack with every
bound slack, :math:`(b_r - A_r z)(z_i - l_i) \ge 0`, :math:`(b_r - A_r z)(u_i - z_i) \ge 0`.
All are valid for ``W = z z'`` on the polytope, so for *any* row multipliers ``mu >= 0``,
:math:`f \le \mu^\top r + \max_{\text{cols}} (\text{cost} - R^\top \mu)^\top (z, W)`,
the maximum of an affine function over the column bounds (each ``W_ij`` in the interval of
``z_i z_j`` on the box), in closed form.  HiGHS's duals only propose ``mu``; the bound is our
arithmetic with a rounding allowance.  Tangent cuts of the semidefinite condition
:math:`W - z z^\top \succeq 0` at the LP point (:math:`v^\top W v \ge 2 (v^\top \hat z)
(v^\top z) - (v^\top \hat z)^2` for its negative eigenvectors ``v``, valid for ``W = z z'``)
are added with the product rows; they close the gap at interior optima (concave directions).
So are the triangle facets of the boolean quadric polytope, valid for ``(z, z z')`` on a box
(Burer and Letchford, 2009), written on the node's box.  HiGHS's duals are only as exact as
its dual tolerance, and a reduced cost off by ``1e-7`` on each of a thousand lifted columns
loosens the validated bound by up to ``1e-4``: where the LP's optimum would prune the node but
the validated bound does not, the LP is re-solved from its basis with tighter duals.
On the attack problems the root usually closes the gap.  If that LP fails, the node falls
back to the separable bound below.  The smallest products (whose over-estimation on the node
box sums to a tenth of the pruning tolerance: most of a TCP-like attack QP's, which decay
along the horizon) are first left unlifted, each replaced by its McCormick face nearest the
incumbent, a linear over-estimator; where that smaller LP does not prune the node, the
products are lifted in the same LP model (their rows and costs added, warm-started) and the
cut rounds go on.

**Fallback bound.**  On a node box ``[l, u]`` every product ``2 Q_ij z_i z_j`` is
over-estimated by a convex combination (multiplier :math:`\lambda_{ij} \in [0, 1]`) of the two
faces of its McCormick envelope, a convex square ``Q_ii z_i^2`` (``Q_ii > 0``) by its secant
:math:`Q_{ii}((l_i + u_i) z_i - l_i u_i)`, and a concave square is kept exact.  The linear rows
are dualised with multipliers :math:`y \ge 0` (``y`` free for equality rows), which adds
:math:`-y^\top (A z - b)`, non-negative on the polytope.  The result is separable, so

.. math:: U(\lambda, y) = \max_{l \le z \le u} \Big[F_\lambda(z) - y^\top (A z - b)\Big]

is a sum of one-dimensional maxima in closed form (:mod:`~dosctl.boxqp.lagrangian`) and an
upper bound on ``f`` over the node's part of the polytope for **every** such ``(lambda, y)``.
The McCormick LP over the node box and the rows (HiGHS, via highspy) only *proposes* the
multipliers (its row duals); the bound is evaluated by our own arithmetic, with a rounding
allowance, and neither the LP's objective nor its status is ever used as a bound.  A node the
LP declares infeasible is pruned only when the duals of a phase-one LP prove it empty
(:math:`\min_{box} y^\top (A z - b) > 0`, by our arithmetic); otherwise it keeps its box bound.
Before each LP, interval propagation on the rows (bound tightening, with an outward allowance)
shrinks the node box.

**Incumbents** are points of the polytope: the LP's primal point of every node, improved by
Frank-Wolfe ascent over the whole polytope (a linear program per step, exact line search on
the quadratic), then by an exact stationary point on the active face and by SLSQP (scipy),
each accepted only if it satisfies the rows and does not lower the value; every incumbent is
checked against the rows (violation at most :data:`FEAS_TOL` relative) and clipped to the
box.  The returned point is the best checked one.

**Certificate.**  ``certified`` is True only when ``upper_bound - value <= tol * max(1,
|value|)``; a run cut short by ``max_nodes`` or ``time_limit`` (HiGHS is given the time left,
so one long LP cannot overrun it) returns the largest open bound, valid, with ``certified``
False unless the gap happens to be closed.

**Low-rank search, and the race.**  When ``Q`` has few positive eigenvalues (at most half the
variables: the attack QPs' convex part has about the plant's state dimension), or no negative
one (the TCP-like attack QPs: the node problems are then LPs), a second search branches on the
convex directions alone (:mod:`~dosctl.boxqp.polytope_lowrank`: secants, concave node QPs,
a dual bound by our arithmetic).  The lifted LP's root is solved first if its LP is small
(:data:`LIFTED_CELLS`); if it does not close the gap, the two searches race
(:func:`_race`): each is resumed in turn with a node budget that doubles every round (in the
ratio of their measured node times, so the race is about even in time yet takes the same path
on every machine), they share the incumbent, and the bound is the smaller of the two, each
valid for the whole polytope.  Neither wins everywhere.  A low-rank search whose node QPs keep
failing leaves the race.  Problems with few convex directions are solved in increments
(the presolve below, whatever the number of rows): a reading's rows on the attack's box.

**Presolve, and the other basis.**  Rows that are differences chaining the variables (the
cumulative form of a reading) are turned back into a box when that leaves at most a quarter of
the rows (:mod:`~dosctl.boxqp.polytope_presolve`); the point is mapped back and re-evaluated.
When the rows chain the variables but the problem stays in its own basis and the root does
not close the gap, the increment basis's root is solved too and the search goes on in the
basis whose root left the smaller gap (which basis has the tighter lifted LP depends on the
instance, not on the row counts alone).
Without rows the problem is a box QP and is handed to :func:`~dosctl.boxqp.maximize_box_qp`.

Over 500 lines for one reason: the normalisation, the incumbent heuristics and the search
are one solver.  The node bounds (lifted LP and the separable fallback), their LPs and
interval propagation are in :mod:`dosctl.boxqp.polytope_bounds`.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray, as_float, as_int, as_matrix, as_vector
from ..errors import DimensionError, InputError, SolverError
from ._problem import _objective, _validate
from .branch_and_bound import _halves, _Node, _open_bound
from .polytope_bounds import (
    FEAS_TOL,
    _bound,
    _empty_certificate,
    _lp,
    _mccormick_lp,
    _new_highs,
    _relax,
    _rlt_lp,
    _run,
    _tighten,
)
from .polytope_lowrank import LowRank
from .polytope_presolve import ROW_FRACTION, IncrementForm, increment_form
from .result import BoxQPResult
from .solve import _single_thread_blas, maximize_box_qp

__all__ = ["FEAS_TOL", "maximize_polytope_qp", "polytope_rows"]

#: Whether nodes are bounded by the lifted (RLT) LP (else the McCormick-Lagrangian one).
RLT = True
#: Fraction of the pruning tolerance the lifted LP may lose by leaving its smallest products
#: unlifted (:func:`~dosctl.boxqp.polytope_bounds._rlt_lp`'s ``slack``; 0: all lifted).
UNLIFTED_SLACK = 0.1
#: Nodes of the lifted-LP search before a problem with fewer convex directions than variables
#: switches to the low-rank search (:mod:`~dosctl.boxqp.polytope_lowrank`): the root only.
LIFTED_FIRST = 1
#: Above this ``(rows + n) n`` the lifted LP's root is skipped for the low-rank search (measured
#: on the benchmark's polytope family: a 78-variable root LP took over 20 s where the low-rank
#: search certified in 0.8 s; up to about 56 variables with few rows the root is cheap).
LIFTED_CELLS = 8000
#: The race of the two searches (:func:`_race`), by nodes so that the same problem takes the
#: same path on any machine: round ``j`` gives the lifted search ``2^j`` nodes and the
#: low-rank search ``ceil(RACE_RATIO (n / 20)^3) 2^j``, the measured ratio of their node
#: times on the benchmark's polytope family (within about 5x from 20 to 75 variables).
RACE_RATIO = 10.0
#: Frank-Wolfe steps of one local ascent.
FW_ITERS = 40


# ============================================================================ input checks
def polytope_rows(
    n: int, A_ub: Any, b_ub: Any, A_eq: Any, b_eq: Any
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Check the linear rows; return ``(A_ub, b_ub, A_eq, b_eq)`` as arrays (possibly empty).

    Raises
    ------
    DimensionError, NonFiniteError, InputError
        A matrix without ``n`` columns, a right-hand side of the wrong length, a matrix
        given without its right-hand side (or the reverse), NaN or inf entries.
    """
    out: list[FloatArray] = []
    for an, bn, A, b in (("A_ub", "b_ub", A_ub, b_ub), ("A_eq", "b_eq", A_eq, b_eq)):
        if (A is None) != (b is None):
            given, missing = (an, bn) if b is None else (bn, an)
            raise InputError(f"{given} was given without {missing}; pass both or neither")
        if A is None:
            out += [np.zeros((0, n)), np.zeros(0)]
            continue
        Am = as_matrix(an, A)
        if Am.size == 0:
            Am = Am.reshape(0, n)
        if Am.shape[1] != n:
            raise DimensionError(
                f"{an} must have {n} columns (one per variable); found {Am.shape[1]}"
            )
        bv = as_vector(bn, b, Am.shape[0]) if Am.shape[0] else np.zeros(0)
        out += [Am, bv]
    return out[0], out[1], out[2], out[3]


# ============================================================================ normalisation
@dataclass
class _Poly:
    """``f(lo + w z) = z'Qz + q'z + k0`` on the free coordinates; rows ``G z <= g``."""

    Q: FloatArray
    q: FloatArray
    k0: float
    G: FloatArray
    g: FloatArray
    free: NDArray[np.intp]
    width: FloatArray
    mag: float


def _normalise_poly(
    H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray, A: FloatArray, b: FloatArray
) -> _Poly:
    """Unit-cube form, rows scaled to a largest coefficient of 1 (fixed coordinates folded)."""
    w_all = hi - lo
    free = np.flatnonzero(w_all > 0.0)
    w = w_all[free]
    g_lo = 2.0 * H @ lo + c
    Q = w[:, None] * H[np.ix_(free, free)] * w[None, :]
    q = w * g_lo[free]
    k0 = _objective(H, c, lo)
    G = A[:, free] * w[None, :]
    g = b - A @ lo
    scale = np.max(np.abs(G), axis=1) if G.shape[1] else np.zeros(G.shape[0])
    const_rows = scale == 0.0
    if np.any(const_rows & (g < -FEAS_TOL * (1.0 + np.abs(b)))):
        i = int(np.flatnonzero(const_rows & (g < -FEAS_TOL * (1.0 + np.abs(b))))[0])
        raise InputError(
            f"the polytope is empty: row {i} of the linear constraints cannot hold on the box "
            f"(it involves only fixed coordinates and is violated by {-g[i]:.6g})"
        )
    keep = ~const_rows
    G = G[keep] / scale[keep, None]
    g = g[keep] / scale[keep]
    amax = max(1.0, float(np.max(np.abs(np.r_[lo, hi])))) if lo.size else 1.0
    mag = float(np.abs(H).sum()) * amax**2 + float(np.abs(c).sum()) * amax
    return _Poly(Q=Q, q=q, k0=k0, G=G, g=g, free=free, width=w, mag=mag)


def _to_original(pb: _Poly, lo: FloatArray, hi: FloatArray, z: FloatArray) -> FloatArray:
    x = lo.copy()
    x[pb.free] = lo[pb.free] + pb.width * np.clip(z, 0.0, 1.0)
    return np.clip(x, lo, hi)


def _violation(G: FloatArray, g: FloatArray, z: FloatArray) -> float:
    """Largest violation of the scaled rows ``G z <= g`` (relative to ``1 + |g|``)."""
    if G.shape[0] == 0:
        return 0.0
    return float(np.max((G @ z - g) / (1.0 + np.abs(g))))


# ============================================================================ incumbents
class _Ascent:
    """Frank-Wolfe ascent over the whole polytope ``{0 <= z <= 1, G z <= g}``."""

    def __init__(self, Q: FloatArray, q: FloatArray, G: FloatArray, g: FloatArray) -> None:
        self.Q, self.q, self.G, self.g = Q, q, G, g
        self.h = _new_highs()
        n = q.shape[0]
        self.lo, self.hi = np.zeros(n), np.ones(n)
        self._passed = False
        self._cols = np.arange(n, dtype=np.int32)

    def vertex(self, grad: FloatArray) -> FloatArray | None:
        """The LP vertex maximising ``grad'z`` over the polytope (one model, costs changed)."""
        if not self._passed:
            out = _lp(grad, self.lo, self.hi, self.G, self.g, self.h)
            self._passed = out is not None
        else:
            cost = np.asarray(grad, dtype=float)
            self.h.changeColsCost(cost.shape[0], self._cols, cost)
            out = _run(self.h, cost.shape[0])
            if out is None:  # start afresh from a new model
                out = _lp(grad, self.lo, self.hi, self.G, self.g, self.h)
        return None if out is None else np.clip(out[0], 0.0, 1.0)

    def run(self, z: FloatArray, iters: int = FW_ITERS) -> tuple[FloatArray, bool]:
        """Frank-Wolfe ascent from ``z``, polished; (point, whether it stopped stationary).

        Stationary: no vertex of the polytope gives an ascent direction at the last iterate
        (a first-order stationary point); otherwise the iterations ran out or an LP failed.
        """
        Q, q = self.Q, self.q
        scale = 1.0 + float(np.abs(q).max(initial=0.0)) + float(np.abs(Q).max(initial=0.0))
        stationary = False
        for _ in range(iters):
            grad = 2.0 * Q @ z + q
            v = self.vertex(grad)
            if v is None:
                break
            d = v - z
            slope = float(grad @ d)
            if slope <= 1e-12 * scale:
                stationary = True
                break
            curv = float(d @ Q @ d)
            t = 1.0 if curv >= 0.0 else min(1.0, -slope / (2.0 * curv))
            z = np.clip(z + t * d, 0.0, 1.0)
        zp = self.polish(z)
        if not stationary and zp is not z:
            # the face's exact stationary point may be one of the whole polytope: one LP
            stationary = self.stationary(zp, scale)
        return zp, stationary

    def stationary(self, z: FloatArray, scale: float) -> bool:
        """True if no vertex of the polytope is an ascent direction at ``z`` (one LP)."""
        grad = 2.0 * self.Q @ z + self.q
        v = self.vertex(grad)
        return v is not None and float(grad @ (v - z)) <= 1e-12 * scale

    def polish(self, z: FloatArray) -> FloatArray:
        """Exact stationary point on the face of ``z`` (its active rows and bounds), if better.

        Solves the KKT system of the face by least squares; the candidate replaces ``z`` only
        if it satisfies every row and bound and its value is not lower.
        """
        Q, q, G, g = self.Q, self.q, self.G, self.g
        act_lo = z <= 1e-9
        act_hi = z >= 1.0 - 1e-9
        act_r = (G @ z - g) >= -1e-9 * (1.0 + np.abs(g)) if G.shape[0] else np.zeros(0, bool)
        # the coordinates at a bound are fixed there (their multipliers are free), so the
        # face's KKT system reduces to the free block and the active rows
        B = act_lo | act_hi
        F = np.flatnonzero(~B)
        cand = np.where(act_hi, 1.0, 0.0)
        if F.shape[0]:
            zB = cand[B]
            GR = G[act_r]
            GRF = GR[:, F]
            e = GRF.shape[0]
            K = np.block([[2.0 * Q[np.ix_(F, F)], -GRF.T], [GRF, np.zeros((e, e))]])
            rhs = np.r_[-q[F] - 2.0 * Q[np.ix_(F, np.flatnonzero(B))] @ zB,
                        g[act_r] - GR[:, B] @ zB]
            sol, *_ = np.linalg.lstsq(K, rhs, rcond=None)
            cand[F] = sol[:F.shape[0]]
        if not np.all(np.isfinite(cand)) or np.any(cand < -1e-12) or np.any(cand > 1 + 1e-12):
            return z
        cand = np.clip(cand, 0.0, 1.0)
        if _violation(G, g, cand) > 0.1 * FEAS_TOL:
            return z
        if float(cand @ Q @ cand + q @ cand) >= float(z @ Q @ z + q @ z):
            return cand
        return z

    def slsqp(self, z: FloatArray) -> FloatArray:
        """SLSQP (scipy) from ``z``; its point replaces ``z`` only if feasible and better."""
        import warnings

        from scipy.optimize import minimize

        Q, q, G, g = self.Q, self.q, self.G, self.g
        cons = [{"type": "ineq", "fun": lambda v: g - G @ v, "jac": lambda v: -G}]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                res = minimize(lambda v: -(v @ Q @ v + q @ v), z,
                               jac=lambda v: -(2.0 * Q @ v + q), bounds=[(0.0, 1.0)] * z.shape[0],
                               constraints=cons, method="SLSQP",
                               options={"maxiter": 200, "ftol": 1e-14})
            except (ValueError, np.linalg.LinAlgError):  # pragma: no cover - scipy failure
                return z
        cand = np.clip(np.asarray(res.x, dtype=float), 0.0, 1.0)
        if not np.all(np.isfinite(cand)) or _violation(G, g, cand) > 0.1 * FEAS_TOL:
            return z
        cand = self.polish(cand)
        if float(cand @ Q @ cand + q @ cand) > float(z @ Q @ z + q @ z):
            return cand
        return z


# ============================================================================ branch and bound
class _PolySolver:
    def __init__(
        self, pb: _Poly, tol: float, max_nodes: int, deadline: float | None,
        offset: float = 0.0,
    ) -> None:
        self.pb = pb
        #: the constant the tolerance is relative to, with the objective (``offset``)
        self.offset = offset
        self.Q, self.q, self.G, self.g = pb.Q, pb.q, pb.G, pb.g
        self.n = pb.q.shape[0]
        self.tol = tol
        self.max_nodes = max_nodes
        self.deadline = deadline
        self.best_val = -math.inf
        self.best_z: FloatArray | None = None
        self.nodes = 0
        self.pruned_max = -math.inf
        self.h = _new_highs()
        self.ascent = _Ascent(self.Q, self.q, self.G, self.g)
        self.seq = 0
        self.heap: list[_Node] | None = None

    def _atol(self) -> float:
        return 0.5 * self.tol * max(1.0, abs(self.best_val + self.pb.k0 + self.offset))

    def offer(self, z: FloatArray, ascend: bool) -> None:
        z = np.clip(z, 0.0, 1.0)
        stationary = True
        if ascend:
            z, stationary = self.ascent.run(z)
        if _violation(self.G, self.g, z) > FEAS_TOL:
            return
        val = float(z @ self.Q @ z + self.q @ z)
        if val > self.best_val and not stationary:
            # SLSQP only where the ascent stopped short of a stationary point: from one it
            # has no first-order move, and it cost a third of the solve time of the polytope
            # family (a 56-variable root: 100 of 220 ms) without changing one incumbent's
            # certificate or node count there
            z = self.ascent.slsqp(z)
            val = float(z @ self.Q @ z + self.q @ z)
        if val > self.best_val:
            self.best_val, self.best_z = val, z.copy()

    def evaluate(
        self, lw: FloatArray, up: FloatArray
    ) -> tuple[float, FloatArray | None, FloatArray | None, FloatArray, FloatArray]:
        """(bound, relaxation point, branching scores, lw, up) of a node; -inf if empty."""
        lw, up, ok = _tighten(self.G, self.g, lw, up)
        if not ok:
            return -math.inf, None, None, lw, up
        if self.deadline is not None:
            # one lifted LP can take longer than the whole limit (84 variables: minutes): HiGHS
            # stops at the deadline, and a stopped LP only leaves the node its fallback bound.
            # HiGHS compares its time_limit with the run time its instance has accumulated
            # over all its solves, not with this solve's: the limit is that plus the time left
            left = max(1e-3, self.deadline - time.perf_counter())
            self.h.setOptionValue("time_limit", float(self.h.getRunTime()) + left)
        if RLT:
            stop = self.best_val + self._atol() if self.best_z is not None else -math.inf
            # first with the smallest products unlifted (within a tenth of the pruning
            # tolerance): a smaller LP; where that does not prune the node, _rlt_lp lifts
            # them all in the same model
            slack = UNLIFTED_SLACK * self._atol() if self.best_z is not None else 0.0
            lifted = _rlt_lp(self.Q, self.q, self.G, self.g, lw, up, self.h, stop,
                             slack=slack, z_ref=self.best_z, refresh=self._refresh)
            if lifted is not None:
                b, z, score, _ = lifted
                stop = self.best_val + self._atol()
                # a node the bound already prunes needs no ascent from its point
                self._offer_relaxed(z, search=b > stop)
                return b, z, score, lw, up
        # the McCormick-Lagrangian LP: the fallback when the lifted LP fails
        rx = _relax(self.Q, self.q, lw, up)
        out = _mccormick_lp(rx, self.Q, self.G, self.g, lw, up, self.h)
        if out is None:
            if _empty_certificate(self.G, self.g, lw, up, self.h):
                return -math.inf, None, None, lw, up
            lam = np.full(rx.pr.iu.shape[0], 0.5)
            b, zb = _bound(rx, lam, np.zeros(self.G.shape[0]), self.G, self.g, lw, up)
            return b, zb, up - lw, lw, up
        z, lam, y, gap = out
        b, _ = _bound(rx, lam, y, self.G, self.g, lw, up)
        self._offer_relaxed(z)
        return b, z, gap, lw, up

    def _refresh(self, z: FloatArray) -> float:
        """Offer an LP point (checked, no ascent); the pruning threshold after it."""
        self._offer_relaxed(z, search=False)
        return self.best_val + self._atol()

    def _offer_relaxed(self, z: FloatArray, search: bool = True) -> None:
        """Offer a relaxation point; ascend from it when it improves (or every 16th node).

        ``search=False``: the point is only checked and kept if better, without an ascent.
        """
        improve = self.best_z is None or float(z @ self.Q @ z + self.q @ z) > self.best_val
        self.offer(z, ascend=search and (improve or self.nodes % 16 == 1))

    def _push(self, lw: FloatArray, up: FloatArray, bound: float) -> None:
        self.seq += 1
        assert self.heap is not None
        heapq.heappush(self.heap, _Node(-bound, self.seq, lw, up, bound))

    def run(self, node_limit: int | None = None) -> tuple[float, bool]:
        """Best-first search, resumed where it stopped; (upper bound, finished).

        It stops after ``node_limit`` nodes in all (both searches count) or at the deadline,
        and goes on from there when called again.
        """
        limit = self.max_nodes if node_limit is None else node_limit
        if self.heap is None:
            # (the caller has offered the starting points: the LP vertex of the linear part,
            # ascended)
            self.heap = []
            self._push(np.zeros(self.n), np.ones(self.n), math.inf)
        finished = True
        while self.heap:
            node = self.heap[0]
            if self.best_z is not None and node.bound <= self.best_val + self._atol():
                self.pruned_max = max(self.pruned_max, node.bound)
                self.heap.clear()
                break
            if self.nodes >= limit or (
                self.deadline is not None and time.perf_counter() > self.deadline
            ):
                finished = False
                break
            heapq.heappop(self.heap)
            self.nodes += 1
            bound, z, score, lw, up = self.evaluate(node.lw, node.up)
            bound = min(bound, node.bound)
            if z is None or score is None:
                continue  # proved empty
            if self.best_z is not None and bound <= self.best_val + self._atol():
                self.pruned_max = max(self.pruned_max, bound)
                continue
            width = up - lw
            sc = np.where(width > 1e-10, score * width + 1e-15 * width, -1.0)
            i = int(np.argmax(sc))
            if sc[i] < 0.0:
                # every coordinate is (numerically) fixed: the bound is the node's value
                self.pruned_max = max(self.pruned_max, bound)
                continue
            split = float(np.clip(z[i], lw[i] + 0.25 * width[i], up[i] - 0.25 * width[i]))
            for child in _halves(lw, up, i, split):
                self._push(*child, bound)
        return _open_bound(self.best_val, self.pruned_max, self.heap), finished


def _race(solver: _PolySolver, low: LowRank, max_nodes: int, deadline: float | None,
          lifted_bound: float) -> tuple[float, bool]:
    """Run the lifted-LP and the low-rank searches in turn; (upper bound, low-rank's).

    Neither search wins on every problem (a 21-variable horizon-mean instance: the lifted LP
    certifies in 9 nodes where the low-rank search does not in 10,000; a 78-variable one: the
    reverse), so each is resumed in turn with a node budget that doubles every round, the
    low-rank search's :data:`RACE_RATIO` ``(n / 20)^3`` times the lifted one's (their measured
    node times), low-rank first.  By nodes, not by the clock, so that the same problem takes
    the same path on every machine.  They share the incumbent, and the bound is the smaller of
    the two, each valid for the whole polytope.  A low-rank search whose node QPs keep failing
    leaves the race, and the lifted search then runs to the end.
    """
    ratio = max(1, math.ceil(RACE_RATIO * (solver.n / 20.0) ** 3))
    bounds = {"lifted": lifted_bound, "low": math.inf}
    active = ["low", "lifted"]
    rnd = 0
    while True:
        for name in list(active):
            if len(active) == 1:
                budget = max_nodes  # the one left runs to the end
            else:
                budget = (ratio if name == "low" else 1) * 2**rnd
            limit = min(max_nodes, solver.nodes + budget)
            if name == "low":
                out = low.search(solver, limit, deadline)
                if out is None:  # its node QPs kept failing
                    active.remove("low")
                    bounds["low"] = math.inf
                    continue
                b, fin = out
            else:
                b, fin = solver.run(limit)
            bounds[name] = b
            best = min(bounds, key=lambda k: bounds[k])
            done = fin or bounds[best] <= solver.best_val + solver._atol()
            if done or solver.nodes >= max_nodes or (
                deadline is not None and time.perf_counter() > deadline
            ):
                pick = name if fin else best
                return bounds[pick], pick == "low"
        rnd += 1


def _check_feasible(pb: _Poly, ascent: _Ascent, h: Any) -> FloatArray:
    """A point of the normalised polytope, or :class:`InputError` if it is empty.

    The point is the ascent's LP vertex for the linear part (its model is the one the search
    starts from, so the check costs no LP of its own); ``h`` diagnoses an empty polytope.
    """
    n = pb.q.shape[0]
    out = ascent.vertex(pb.q)
    if out is not None and _violation(pb.G, pb.g, out) <= FEAS_TOL:
        return out
    m = pb.G.shape[0]
    R = np.hstack([pb.G, -np.eye(m)])
    ph = _lp(np.r_[np.zeros(n), -np.ones(m)], np.r_[np.zeros(n), np.zeros(m)],
             np.r_[np.ones(n), np.full(m, np.inf)], R, pb.g, h)
    least = "unknown" if ph is None else f"{float(np.sum(ph[0][n:])):.6g}"
    raise InputError(
        "the polytope {lo <= a <= hi, A_ub a <= b_ub, A_eq a = b_eq} is empty: no point "
        f"satisfies the linear rows within the box (smallest total violation of the scaled "
        f"rows: {least})"
    )


def _solve_increments(
    Hs: FloatArray, cv: FloatArray, lov: FloatArray, hiv: FloatArray, inc: IncrementForm, *,
    tol: float, max_nodes: int, time_limit: float | None, t0: float, offset: float
) -> BoxQPResult:
    """Solve in the increment basis (:mod:`~dosctl.boxqp.polytope_presolve`), map back."""
    now = time.perf_counter()
    left = None if time_limit is None else max(1e-3, time_limit - (now - t0))
    # the increment form is built from validated arrays: no second validation
    res = _maximize(inc.H, inc.c, inc.lo, inc.hi, inc.A, inc.b, tol_f=tol, max_nodes=max_nodes,
                    time_limit=left, offset=offset, t0=now, presolve=False)
    x = np.clip(inc.T @ res.x, lov, hiv)
    val = _objective(Hs, cv, x)
    upper = max(res.upper_bound + inc.allowance, val)
    return BoxQPResult(x=x, value=val, upper_bound=upper, gap=upper - val,
                       certified=bool(upper - val <= tol * max(1.0, abs(val + offset))),
                       nodes=res.nodes, solve_time=time.perf_counter() - t0,
                       method=res.method, tol=tol)


def maximize_polytope_qp(
    H: Any,
    c: Any,
    lo: Any,
    hi: Any,
    A_ub: Any = None,
    b_ub: Any = None,
    A_eq: Any = None,
    b_eq: Any = None,
    *,
    tol: float = 1e-6,
    max_nodes: int = 100_000,
    time_limit: float | None = None,
    offset: float = 0.0,
) -> BoxQPResult:
    r"""Globally maximise ``a'Ha + c'a`` over a polytope with a certificate.

    The feasible set is ``{lo <= a <= hi, A_ub a <= b_ub, A_eq a = b_eq}``; the method and
    why the bound is valid whatever the LP solver returns are in the module docstring.  This
    is the optimisation behind the running-mean and horizon-mean readings of Section VI's
    detection constraint (:func:`dosctl.nonstationary_attack`).

    Parameters
    ----------
    H : array_like, shape (n, n)
        Quadratic term, any inertia; it is symmetrised.
    c : array_like, shape (n,)
        Linear term.
    lo, hi : array_like, shape (n,)
        Box bounds with ``lo <= hi``.
    A_ub, b_ub : array_like, shape (k, n) and (k,), optional
        Inequality rows ``A_ub a <= b_ub``.
    A_eq, b_eq : array_like, shape (e, n) and (e,), optional
        Equality rows ``A_eq a = b_eq``.
    tol : float, optional
        Relative optimality tolerance of the certificate: ``certified`` means
        ``upper_bound - value <= tol * max(1, |value + offset|)``.
    max_nodes : int, optional
        Node limit of the branch-and-bound.
    time_limit : float, optional
        Wall-time limit in seconds (None: no limit).
    offset : float, optional
        A constant the caller adds to the objective (an attack's cost is its attack term plus
        a constant): the tolerance is relative to the objective plus ``offset``, as for
        :func:`~dosctl.boxqp.maximize_box_qp`; ``value`` and ``upper_bound`` are of
        ``a'Ha + c'a``.

    Returns
    -------
    BoxQPResult
        The best point found (inside the box, rows satisfied to :data:`FEAS_TOL` relative),
        its value, a valid upper bound, ``certified``; ``method`` is
        ``"polytope-branch-and-bound"`` (or the box solver's method when there are no rows).

    Raises
    ------
    DimensionError, NonFiniteError, InputError
        Bad shapes, NaN/inf entries, ``lo > hi``, bad options, or an empty polytope (the
        message gives the least total violation of the rows).
    """
    t0 = time.perf_counter()
    Hs, cv, lov, hiv = _validate(H, c, lo, hi)
    n = cv.shape[0]
    Au, bu, Ae, be = polytope_rows(n, A_ub, b_ub, A_eq, b_eq)
    tol_f = as_float("tol", tol, minimum=0.0)
    max_nodes = as_int("max_nodes", max_nodes, minimum=1)
    if time_limit is not None:
        time_limit = as_float("time_limit", time_limit, minimum=0.0, strict_minimum=True)
    offset = as_float("offset", offset)
    A = np.vstack([Au, Ae, -Ae])
    b = np.r_[bu, be, -be]
    # one BLAS thread for the whole solve, the change of basis included: on matrices of a few
    # dozen rows a second thread only adds CPU time (docs/benchmarks.md: OpenBLAS's worker)
    with _single_thread_blas():
        return _maximize(Hs, cv, lov, hiv, A, b, tol_f=tol_f, max_nodes=max_nodes,
                         time_limit=time_limit, offset=offset, t0=t0)


def _maximize(
    Hs: FloatArray, cv: FloatArray, lov: FloatArray, hiv: FloatArray, A: FloatArray,
    b: FloatArray, *, tol_f: float, max_nodes: int, time_limit: float | None, offset: float,
    t0: float, presolve: bool = True
) -> BoxQPResult:
    """:func:`maximize_polytope_qp` on validated arguments, rows stacked as ``A a <= b``.

    ``presolve=False``: the problem is already a presolved increment form (it is not
    presolved again, and has no other basis).
    """
    if A.shape[0] == 0:
        return maximize_box_qp(Hs, cv, lov, hiv, tol=tol_f, max_nodes=max_nodes,
                               time_limit=time_limit, offset=offset)
    # the low-rank search is fastest in increments (a reading's rows on the attack's box),
    # the lifted LP in whichever basis has fewer rows
    inc = alt = None
    if presolve:
        inc = increment_form(Hs, cv, lov, hiv, A, b,
                             row_fraction=1.0 if LowRank.few(Hs) else ROW_FRACTION)
    if inc is not None:
        return _solve_increments(Hs, cv, lov, hiv, inc, tol=tol_f, max_nodes=max_nodes,
                                 time_limit=time_limit, t0=t0, offset=offset)
    # the other basis, when the rows chain the variables: its root first where it has fewer
    # rows (a smaller lifted LP; it often closes the gap at once), else after this basis's
    if presolve:
        alt = increment_form(Hs, cv, lov, hiv, A, b, row_fraction=1.0)
    trial = None
    if alt is not None and alt.A.shape[0] < A.shape[0]:
        trial = _solve_increments(Hs, cv, lov, hiv, alt, tol=tol_f, max_nodes=1,
                                  time_limit=time_limit, t0=t0, offset=offset)
        if trial.certified:
            return trial
    low_rank = False
    pb = _normalise_poly(Hs, cv, lov, hiv, A, b)
    deadline = None if time_limit is None else t0 + time_limit
    solver = _PolySolver(pb, tol_f, max_nodes, deadline, offset)
    z0 = _check_feasible(pb, solver.ascent, solver.h)
    # the first incumbents: the LP vertex of the linear part (the emptiness check's point),
    # and the ascent from it
    solver.offer(z0, ascend=False)
    solver.offer(z0, ascend=True)
    if trial is not None:  # the other basis's point, mapped to this one's cube
        solver.offer((trial.x[pb.free] - lov[pb.free]) / pb.width, ascend=False)
    low = LowRank.of(pb.Q, pb.q, pb.G, pb.g)
    # cheap bounds first: the lifted LP's root where its LP is small (it often closes the
    # gap at once), then the low-rank search, whose node QPs stay small
    rows, n_free = pb.G.shape
    first = 0 if (rows + n_free) * n_free > LIFTED_CELLS else LIFTED_FIRST
    upper_norm, finished = solver.run(
        max_nodes if low is None and alt is None else min(max_nodes, first))
    if alt is not None and not finished and 0 < solver.nodes < max_nodes:
        # the root did not close it: the increment basis's root, and the search goes on
        # in the basis whose root left the smaller gap (a TCP-like running-mean instance,
        # 19 variables: 575 nodes here, 1 in increments; others the reverse)
        # (_solve_increments gives it the caller's time_limit less the time since t0)
        if trial is None:
            trial = _solve_increments(Hs, cv, lov, hiv, alt, tol=tol_f, max_nodes=1,
                                      time_limit=time_limit, t0=t0, offset=offset)
        spent = solver.nodes + trial.nodes
        switch = trial.certified or trial.gap < upper_norm - solver.best_val
        if switch and not trial.certified and spent < max_nodes:
            trial = _solve_increments(Hs, cv, lov, hiv, alt, tol=tol_f,
                                      max_nodes=max_nodes - spent, time_limit=time_limit,
                                      t0=t0, offset=offset)
            spent += trial.nodes
        if switch:
            return replace(trial, nodes=spent)
    if not finished and solver.nodes < max_nodes:
        if low is not None:
            # the lifted LP did not close it: race it against the search on the convex
            # directions (each bound holds for the whole polytope)
            upper_norm, low_rank = _race(solver, low, max_nodes, deadline, upper_norm)
        else:
            upper_norm, _ = solver.run(max_nodes)
    if solver.best_z is None:  # pragma: no cover - z0 is always offered
        raise SolverError("internal: no feasible point was kept")
    x = _to_original(pb, lov, hiv, solver.best_z)
    val = _objective(Hs, cv, x)
    upper = upper_norm + pb.k0 + 1e-13 * pb.mag if math.isfinite(upper_norm) else math.inf
    upper = max(upper, val)
    gap = upper - val
    return BoxQPResult(
        x=x,
        value=val,
        upper_bound=upper,
        gap=gap,
        certified=bool(gap <= tol_f * max(1.0, abs(val + offset))),
        nodes=solver.nodes + (0 if trial is None else trial.nodes),
        solve_time=time.perf_counter() - t0,
        method="polytope-low-rank-branch-and-bound" if low_rank else "polytope-branch-and-bound",
        tol=tol_f,
    )
