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
from ._problem import BoolArray, _fval, _Normalised
from .bounds import (
    _optimise_shift,
    _propagate,
    _propagation_tree,
    _qp_bound,
    _reduce,
    _shift_for,
)
from .enumeration import _enumerate_vertices
from .lagrangian import _mccormick_dual_bound
from .local_search import _local_search
from .shor import _fold_quadratic, _node_linear, _optimise_rlt, _products, _RLTObjective

#: Free binary coordinates at which a branch-and-bound node is finished by enumeration.
ENUM_LEAF_MAX = 12
#: Nodes of the root's propagation tree (:func:`~dosctl.boxqp.bounds._propagation_tree`),
#: tried on vertex-only problems when the cheap McCormick bound leaves the root open.
PROPAGATION_TREE_NODES = 64
#: Subgradient steps of the root's Shor-RLT bound (:mod:`~dosctl.boxqp.shor`).
RLT_ITERS = 150
#: Nodes after which the Shor-RLT multipliers are computed.
RLT_AFTER_NODES = 10
#: The LP after the Shor-RLT bound: first trials, required pruning rate, resampling period.
LP_TRIAL = 10
LP_WIN_RATE = 0.25
LP_RESAMPLE = 8
#: Nodes during which every node runs the incumbent's local search; afterwards it runs on the
#: nodes 1, 2, 4, 8, ... after the last improvement of the incumbent.
LOCAL_SEARCH_NODES = 64
#: A product whose value at the relaxation point is below this fraction of its largest value
#: on the node counts as complementary (its multiplier is kept by the complementary bound).
COMPLEMENTARY_TOL = 1e-6


def _with_block(lw: FloatArray, F: NDArray[np.intp], zF: FloatArray) -> FloatArray:
    """The point ``lw`` with its free block ``F`` replaced by ``zF``."""
    z = lw.copy()
    z[F] = zF
    return z


def _halves(lw: FloatArray, up: FloatArray, i: int, at: float) -> tuple[
        tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]:
    """The two children of ``[lw, up]`` split at coordinate ``i`` at ``at``, lower half first."""
    lower_up, upper_lw = up.copy(), lw.copy()
    lower_up[i] = upper_lw[i] = at
    return (lw.copy(), lower_up), (upper_lw, up.copy())


def _open_bound(best: float, pruned_max: float, heap: list[_Node]) -> float:
    """The upper bound of a search: its incumbent, the largest pruned bound, the open nodes."""
    upper = max(best, pruned_max)
    if heap:
        upper = max(upper, max(nd.bound for nd in heap))
    return upper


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
        offset: float = 0.0,
    ) -> None:
        self.Q = prob.Q
        self.q = prob.q
        self.k0 = prob.k0
        #: the constant the tolerance is relative to, with the objective (``offset``)
        self.offset = offset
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
        self._last_improve = 0
        #: where the winning bound of the node just evaluated exceeds f, per coordinate
        self._gap = np.zeros(self.n)
        #: a coordinate's widest possible curvature error per squared width (branching ties)
        self._curv = -np.diag(self.Q) + np.abs(self.Q).sum(axis=1)
        #: ``(max(Q, 0), min(Q, 0))`` of every node's propagation
        self._signed = (np.maximum(self.Q, 0.0), np.minimum(self.Q, 0.0))

    # -- helpers -----------------------------------------------------------------------------
    def _atol(self) -> float:
        return 0.5 * self.tol * max(1.0, abs(self.best_val + self.k0 + self.offset))

    def _search_due(self) -> bool:
        """Whether this node runs the local search (all early nodes, then ever more rarely).

        On the paper's instances and on dense ones the optimum is found within the first few
        dozen nodes; later searches only cost time (a third of it on dense n = 40).  Searching
        at the 1st, 2nd, 4th, ... node after each improvement keeps finding late improvements.
        """
        k = self.nodes - self._last_improve
        return self.nodes <= LOCAL_SEARCH_NODES or (k & (k - 1)) == 0

    def _offer(self, z: FloatArray) -> None:
        if not self._search_due():
            return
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
        self, lw: FloatArray, up: FloatArray, root: bool, propagated: bool = False
    ) -> tuple[float, FloatArray | None, FloatArray, FloatArray]:
        """Bound a node: returns (bound, relaxation point or None if exact, lw, up).

        ``propagated``: the box is already the output of :func:`_propagate` (the root, when
        :meth:`run` propagated it to see whether it enumerates).
        """
        if not propagated:
            lw, up = _propagate(self.Q, self.q, self.vertex, lw, up, signed=self._signed)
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
        elif not self._search_due():
            zloc, vloc = self.best_z[F], -math.inf
        else:
            zloc, vloc = _local_search(QFF, qF, vF, np.clip(self.best_z[F], lF, uF))
        if vloc + const > self.best_val:
            self.best_val = vloc + const
            self.best_z = lw.copy()
            self.best_z[F] = zloc
            self._best_is_local = False
        zloc = np.clip(zloc, lF, uF)
        target = self.best_val + self._atol() - const
        all_vertex = bool(np.all(vF))
        if root and all_vertex:
            # cheapest first: the McCormick bound without LPs, then the propagation tree
            bl, _ = _mccormick_dual_bound(QFF, qF, lF, uF, vF, zloc, target, lp=False)
            if bl + const <= self.best_val + self._atol():
                return bl + const, _with_block(lw, F, zloc), lw, up
            vt, zt, done = _propagation_tree(QFF, qF, vF, lF, uF, PROPAGATION_TREE_NODES)
            if vt + const > self.best_val:
                self.best_val = vt + const
                self.best_z = lw.copy()
                self.best_z[F] = zt
                self._best_is_local = False
            if done:
                return self.best_val, None, lw, up
            target = self.best_val + self._atol() - const
        # vertex-only nodes: the LPs first (usually exact); with spatial coordinates the
        # concave QP first (the McCormick tangents of the squares are weak there)
        bl, zl = _mccormick_dual_bound(QFF, qF, lF, uF, vF, zloc, target, lp=all_vertex)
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
            mu: FloatArray | None = None
        else:
            # the root's Shor-RLT multipliers with the products of the node's box
            qn, kn = _node_linear(self.q, self.rlt.iu, self.rlt.ju, self.rlt.mu, lw, up)
            _, QrFF, qrF, constr = _reduce(self.rlt.Q, qn, lw, up)
            d = _shift_for(QrFF, self.d_root[F], vF)
            bq, zq = _qp_bound(QrFF, qrF, lF, uF, d)
            bq += constr + kn - const
            mu = self.rlt.mu
            if bq + const > self.best_val + self._atol():
                bc, zc, dc, mc = self._complementary_bound(lw, up, F, vF, zq, const)
                if bc < bq:
                    bq, zq, d, mu = bc, zc, dc, mc
        zq_full = lw.copy()
        zq_full[F] = zq
        self._gap_shares(zq_full, lw, up, F, d, mu)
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
        # on vertex-only nodes the first call ran the LPs already (the same bound again)
        bl, zl = (math.inf, zloc) if all_vertex else _mccormick_dual_bound(
            QFF, qF, lF, uF, vF, zloc, target)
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

    def _complementary_bound(
        self,
        lw: FloatArray,
        up: FloatArray,
        F: NDArray[np.intp],
        vF: BoolArray,
        z: FloatArray,
        const: float,
    ) -> tuple[float, FloatArray, FloatArray, FloatArray]:
        """The node bound with only the root multipliers complementary at ``z`` (free block).

        The root's multipliers are optimal at the root's relaxation point, not near a node's
        maximiser, where products such as ``(z_i - l_i)(u_j - z_j)`` of a coordinate at its
        upper bound and one at its lower bound stay positive however the box is split (for
        spatial coordinates, which bisection never fixes): the bound then stalls above the
        optimum (dense n = 40, seed 1: 0.014 for a thousand nodes).  Dropping every multiplier
        whose product is positive at the node's relaxation point ``z`` makes the Lagrangian
        term vanish there; the quadratic part changes, so the shift is computed afresh.  Any
        ``mu >= 0`` gives a valid bound, so the choice only affects tightness.  Returns
        ``(bound without const, maximiser on F, shift on F, multipliers)``.
        """
        assert self.rlt is not None
        iu, ju, mu = self.rlt.iu, self.rlt.ju, self.rlt.mu
        zf = lw.copy()
        zf[F] = z
        g = _products(zf, iu, ju, lw, up)
        width = (up[iu] - lw[iu]) * (up[ju] - lw[ju])
        mc = np.where(g <= COMPLEMENTARY_TOL * width, mu, 0.0)
        qn, kn = _node_linear(self.q, iu, ju, mc, lw, up)
        _, QcFF, qcF, constc = _reduce(_fold_quadratic(self.Q, iu, ju, mc), qn, lw, up)
        d = _shift_for(QcFF, self.d_plain[F], vF)
        b, zc = _qp_bound(QcFF, qcF, lw[F], up[F], d)
        return b + constc + kn - const, zc, d, mc

    def _gap_shares(
        self,
        z: FloatArray,
        lw: FloatArray,
        up: FloatArray,
        F: NDArray[np.intp],
        d: FloatArray,
        mu: FloatArray | None,
    ) -> None:
        """Split the bound's excess over ``f`` at its maximiser ``z`` among the coordinates.

        The shift term ``d_i (z_i - l_i)(u_i - z_i)`` goes to its coordinate and each product
        ``mu_p g_p(z)`` half to each of its pair; the branching takes the largest share
        (the "largest relaxation error" rule of spatial branch and bound), a small multiple of
        the coordinate's widest possible error breaking ties when every share is zero.
        """
        gap = np.zeros(self.n)
        gap[F] = d * (z[F] - lw[F]) * (up[F] - z[F])
        if mu is not None and self.rlt is not None:
            iu, ju = self.rlt.iu, self.rlt.ju
            share = 0.5 * np.sum(mu * _products(z, iu, ju, lw, up), axis=0)
            gap += np.bincount(iu, share, self.n) + np.bincount(ju, share, self.n)
        self._gap = gap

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
        # the pairs in the coordinates of the whole problem; the nodes rebuild the linear term
        # and the constant from the original q with their own box (_node_linear)
        self.rlt = _RLTObjective(Qr, qr, obj.k, obj.mu, F[obj.iu], F[obj.ju])
        self.d_plain = self.d_root.copy()
        self.d_root[F] = d

    def _branch_index(self, lw: FloatArray, up: FloatArray) -> int:
        """The free coordinate with the largest share of the node's relaxation error."""
        free = up > lw
        width = up - lw
        score = self._gap + 1e-9 * width * width * self._curv
        return int(np.argmax(np.where(free, score + 1e-300, -1.0)))

    def _push(self, lw: FloatArray, up: FloatArray, bound: float) -> None:
        self.seq += 1
        heapq.heappush(self.heap, _Node(-bound, self.seq, lw, up, bound))

    def run(self) -> tuple[float, bool]:
        """Run the search; return (upper bound on max f - k0, whether it finished)."""
        self.heap: list[_Node] = []
        lw0: FloatArray = np.zeros(self.n)
        up0: FloatArray = np.ones(self.n)
        # an all-vertex root is propagated here, once (its evaluation does not repeat it); one
        # that propagation leaves small enough to enumerate is solved exactly by that
        # evaluation, so the starts' local searches would be thrown away (most attack QPs of a
        # closed loop's step: 1 ms a call, half of it in those searches)
        root_propagated = bool(np.all(self.vertex))
        if root_propagated:
            lw0, up0 = _propagate(self.Q, self.q, self.vertex, lw0, up0, signed=self._signed)
        if not (root_propagated and int(np.sum(up0 > lw0)) <= ENUM_LEAF_MAX):
            starts = [np.zeros(self.n), np.ones(self.n)]
            if not np.all(self.vertex):  # on vertex coordinates 0.5 rounds to the zero start
                starts.append(np.full(self.n, 0.5))
            for z0 in starts:
                self._offer(z0)
        self._push(lw0, up0, math.inf)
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
            before = self.best_val
            bound, zrel, lw, up = self._evaluate(node.lw, node.up, root=self.nodes == 1,
                                                 propagated=root_propagated and self.nodes == 1)
            if self.best_val > before:
                self._last_improve = self.nodes
            bound = min(bound, node.bound)
            if zrel is None or bound <= self.best_val + self._atol():
                self.pruned_max = max(self.pruned_max, bound)
                continue
            i = self._branch_index(lw, up)
            if self.vertex[i]:
                for val in (0.0, 1.0):
                    lc, uc = lw.copy(), up.copy()
                    lc[i] = uc[i] = val
                    self._push(lc, uc, bound)
            else:
                for child in _halves(lw, up, i, 0.5 * (lw[i] + up[i])):
                    self._push(*child, bound)
        return _open_bound(self.best_val, self.pruned_max, self.heap), finished
