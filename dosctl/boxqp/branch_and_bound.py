"""Best-first branch-and-bound on the normalised problem."""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray
from ._problem import _fval, _Normalised
from .bounds import _optimise_shift, _propagate, _qp_bound, _reduce, _shift_for
from .enumeration import _enumerate_vertices
from .lagrangian import _mccormick_dual_bound
from .local_search import _local_search
from .shor import _optimise_rlt, _RLTObjective

#: Free binary coordinates at which a branch-and-bound node is finished by enumeration.
ENUM_LEAF_MAX = 12
#: Subgradient steps of the root's Shor-RLT bound (:mod:`~dosctl.boxqp.shor`).
RLT_ITERS = 150
#: Nodes after which the Shor-RLT multipliers are computed.
RLT_AFTER_NODES = 10
#: The LP after the Shor-RLT bound: first trials, required pruning rate, resampling period.
LP_TRIAL = 10
LP_WIN_RATE = 0.25
LP_RESAMPLE = 8


@dataclass(order=True)
class _Node:
    key: float
    seq: int
    lw: FloatArray = field(compare=False)
    up: FloatArray = field(compare=False)
    bound: float = field(compare=False)


class _Solver:
    """Best-first branch-and-bound on the normalised problem over ``[0, 1]^n``."""

    def __init__(
        self,
        prob: _Normalised,
        tol: float,
        max_nodes: int,
        time_limit: float | None,
        t0: float,
    ) -> None:
        self.Q = prob.Q
        self.q = prob.q
        self.k0 = prob.k0
        self.vertex = prob.vertex
        self.n = prob.q.shape[0]
        self.tol = tol
        self.max_nodes = max_nodes
        self.deadline = None if time_limit is None else t0 + time_limit
        self.best_z: NDArray[np.floating[Any]] = np.zeros(self.n)
        self.best_val = -math.inf
        self.nodes = 0
        self.pruned_max = -math.inf
        self.d_root = np.zeros(self.n)
        self.seq = 0
        self._shift_ready = False
        #: whether best_z is the output of a local search on the whole box
        self._best_is_local = False
        #: the objective with the root's Shor-RLT multipliers folded in (None: not computed)
        self.rlt: _RLTObjective | None = None
        self._root_data: tuple[Any, ...] | None = None
        self.lp_tries = 0
        self.d_plain = self.d_root
        self.lp_wins = 0

    # -- helpers -----------------------------------------------------------------------------
    def _atol(self) -> float:
        return 0.5 * self.tol * max(1.0, abs(self.best_val + self.k0))

    def _offer(self, z: FloatArray) -> None:
        zz, val = _local_search(self.Q, self.q, self.vertex, z)
        if val > self.best_val:
            self.best_val = val
            self.best_z = zz
            self._best_is_local = True

    def _root_shift(self) -> None:
        self._shift_ready = True
        if self.n == 0:
            return
        lam = float(np.linalg.eigvalsh(self.Q).max())
        d = np.full(self.n, lam)
        d[~self.vertex] = np.maximum(d[~self.vertex], 0.0)
        self.d_root = d

    # -- node processing ---------------------------------------------------------------------
    def _evaluate(
        self, lw: FloatArray, up: FloatArray, root: bool
    ) -> tuple[float, FloatArray | None, FloatArray, FloatArray]:
        """Bound a node: returns (bound, relaxation point or None if exact, lw, up)."""
        lw, up = _propagate(self.Q, self.q, self.vertex, lw, up)
        F, QFF, qF, const = _reduce(self.Q, self.q, lw, up)
        vF = self.vertex[F]
        if F.shape[0] == 0:
            val = _fval(self.Q, self.q, lw)
            if val > self.best_val:
                self.best_val, self.best_z = val, lw.copy()
                self._best_is_local = False
            return val, None, lw, up
        if np.all(vF) and F.shape[0] <= ENUM_LEAF_MAX:
            zF, v = _enumerate_vertices(QFF, qF)
            z = lw.copy()
            z[F] = zF
            val = v + const
            if val > self.best_val:
                self.best_val, self.best_z = val, z
                self._best_is_local = False
            return val, None, lw, up
        lF, uF = lw[F], up[F]
        # the incumbent moved into the node and improved there: the point the cheap dual
        # multipliers are made complementary to
        if self._best_is_local and F.shape[0] == self.n:
            # nothing fixed and the incumbent is the local search's output: already optimal
            # for 1- and 2-flips on this box
            zloc, vloc = self.best_z, self.best_val
        else:
            zloc, vloc = _local_search(QFF, qF, vF, np.clip(self.best_z[F], lF, uF))
        if vloc + const > self.best_val:
            self.best_val = vloc + const
            self.best_z = lw.copy()
            self.best_z[F] = zloc
            self._best_is_local = False
        zloc = np.clip(zloc, lF, uF)
        target = self.best_val + self._atol() - const
        # vertex-only nodes: the LPs first (usually exact); with spatial coordinates the
        # concave QP first (the McCormick tangents of the squares are weak there)
        bl, zl = _mccormick_dual_bound(QFF, qF, lF, uF, vF, zloc, target, lp=bool(np.all(vF)))
        bound = bl + const
        zrel = lw.copy()
        zrel[F] = zl
        if bound <= self.best_val + self._atol():
            return bound, zrel, lw, up
        # concave relaxation (diagonal shift): one eigenvalue problem and one convex QP
        if not self._shift_ready:
            self._root_shift()
        if self.rlt is None:
            d = _shift_for(QFF, self.d_root[F], vF)
            bq, zq = _qp_bound(QFF, qF, lF, uF, d)
        else:  # the root's Shor-RLT multipliers folded in (valid on every sub-box)
            _, QrFF, qrF, constr = _reduce(self.rlt.Q, self.rlt.q, lw, up)
            d = _shift_for(QrFF, self.d_root[F], vF)
            bq, zq = _qp_bound(QrFF, qrF, lF, uF, d)
            bq += constr + self.rlt.k - const
            if bq + const > self.best_val + self._atol():
                # the root's bound-factor products do not shrink with the node box; the plain
                # shift on the node box does (its error is of the order of the width squared)
                d0 = _shift_for(QFF, self.d_plain[F], vF)
                b0, z0 = _qp_bound(QFF, qF, lF, uF, d0)
                if b0 < bq:
                    bq, zq = b0, z0
        zq_full = lw.copy()
        zq_full[F] = zq
        self._offer(zq_full)
        if bq + const < bound:
            bound, zrel = bq + const, zq_full
        if bound <= self.best_val + self._atol():
            return bound, zrel, lw, up
        # McCormick-Lagrangian bound with its LPs; after the Shor-RLT bound only while it
        # keeps pruning nodes that bound left open (and on every LP_RESAMPLE-th node)
        if self.rlt is not None and not self._lp_pays():
            return bound, zrel, lw, up
        target = self.best_val + self._atol() - const
        bl, zl = _mccormick_dual_bound(QFF, qF, lF, uF, vF, zloc, target)
        if bl + const < bound:
            bound = bl + const
            zrel = lw.copy()
            zrel[F] = zl
            self._offer(zrel)
        if self.rlt is not None:
            self.lp_tries += 1
            self.lp_wins += bound <= self.best_val + self._atol()
        if root and bound > self.best_val + self._atol():
            d_opt, b_opt = _optimise_shift(QFF, qF, vF, lF, uF, d, iters=12)
            self.d_root[F] = d_opt
            bound = min(bound, b_opt + const)
            if np.all(lF == 0.0) and np.all(uF == 1.0):
                # the root's free problem, for the Shor-RLT bound if the search runs long
                self._root_data = (F, QFF, qF, vF, const)
        return bound, zrel, lw, up

    def _lp_pays(self) -> bool:
        """Whether the McCormick LP has pruned often enough after the Shor-RLT bound."""
        return (
            self.lp_tries < LP_TRIAL
            or self.lp_wins >= LP_WIN_RATE * self.lp_tries
            or self.nodes % LP_RESAMPLE == 0
        )

    def _root_rlt(self) -> None:
        """Shor-RLT multipliers of the root box (:mod:`~dosctl.boxqp.shor`), kept for the nodes.

        Computed once, when the search reaches :data:`RLT_AFTER_NODES` nodes (problems closed
        sooner never pay for it); every node evaluated afterwards uses them.
        """
        data, self._root_data = self._root_data, None
        if data is None:
            return
        F, QFF, qF, vF, const = data
        target = self.best_val + self._atol() - const
        obj, d, _ = _optimise_rlt(QFF, qF, vF, self.d_root[F], RLT_ITERS, target,
                                  lower=self.best_val - const, deadline=self.deadline)
        Qr, qr = self.Q.copy(), self.q.copy()
        Qr[np.ix_(F, F)] = obj.Q
        qr[F] += obj.q - qF
        self.rlt = _RLTObjective(Qr, qr, obj.k)
        self.d_plain = self.d_root.copy()
        self.d_root[F] = d

    def _branch_index(self, lw: FloatArray, up: FloatArray, z: FloatArray) -> int:
        free = up > lw
        rowmass = np.abs(self.q) + 2.0 * np.abs(self.Q).sum(axis=1)
        frac = np.minimum(z - lw, up - z)
        score_v = np.where(free & self.vertex, (frac + 1e-9) * rowmass, -1.0)
        width = up - lw
        curv = -np.diag(self.Q) + np.abs(self.Q).sum(axis=1)
        score_s = np.where(free & ~self.vertex, 0.25 * width * width * curv + 1e-12, -1.0)
        score = np.maximum(score_v, score_s)
        return int(np.argmax(score))

    def _push(self, lw: FloatArray, up: FloatArray, bound: float) -> None:
        self.seq += 1
        heapq.heappush(self.heap, _Node(-bound, self.seq, lw, up, bound))

    def run(self) -> tuple[float, bool]:
        """Run the search; return (upper bound on max f - k0, whether it finished)."""
        self.heap: list[_Node] = []
        starts = [np.zeros(self.n), np.ones(self.n)]
        if not np.all(self.vertex):  # on vertex coordinates 0.5 rounds to the zero start
            starts.append(np.full(self.n, 0.5))
        for z0 in starts:
            self._offer(z0)
        self._push(np.zeros(self.n), np.ones(self.n), math.inf)
        finished = True
        while self.heap:
            node = self.heap[0]
            if node.bound <= self.best_val + self._atol():
                # every remaining node is within tolerance of the incumbent
                self.pruned_max = max(self.pruned_max, node.bound)
                self.heap.clear()
                break
            if self.nodes >= self.max_nodes or (
                self.deadline is not None and time.perf_counter() > self.deadline
            ):
                finished = False
                break
            heapq.heappop(self.heap)
            if self.nodes == RLT_AFTER_NODES:
                self._root_rlt()
            self.nodes += 1
            bound, zrel, lw, up = self._evaluate(node.lw, node.up, root=self.nodes == 1)
            bound = min(bound, node.bound)
            if zrel is None or bound <= self.best_val + self._atol():
                self.pruned_max = max(self.pruned_max, bound)
                continue
            i = self._branch_index(lw, up, zrel)
            if self.vertex[i]:
                for val in (0.0, 1.0):
                    lc, uc = lw.copy(), up.copy()
                    lc[i] = uc[i] = val
                    self._push(lc, uc, bound)
            else:
                mid = 0.5 * (lw[i] + up[i])
                lc, uc = lw.copy(), up.copy()
                uc[i] = mid
                self._push(lc, uc, bound)
                lc, uc = lw.copy(), up.copy()
                lc[i] = mid
                self._push(lc, uc, bound)
        upper = max(self.best_val, self.pruned_max)
        if self.heap:
            upper = max(upper, max(nd.bound for nd in self.heap))
        return upper, finished
