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
polytope and the rows ``l <= V'z <= u``.  proxqp (via qpsolvers) solves it, the problem being
convex; its point is an incumbent candidate and its multipliers are only *proposed*.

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
A node whose QP fails keeps its parent's bound and is split; a node is pruned as empty only
by the phase-one certificate of :func:`~dosctl.boxqp.polytope_bounds._empty_certificate`.

The secant's error at the relaxation point is ``D_i (y_i - l_i)(u_i - y_i)``; the node is
split on the ``y_i`` of largest error, at the relaxation point (kept in the middle half).
"""

from __future__ import annotations

import heapq
import math
import time
import warnings
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .._validate import FloatArray
from .branch_and_bound import _halves, _Node, _open_bound
from .polytope_bounds import FEAS_TOL, _empty_certificate, _lp

__all__: list[str] = []

_EPS = float(np.finfo(float).eps)
#: Eigenvalues above ``-TAU * max|eig|`` are branched on (or bounded by a tangent).
TAU = 1e-9
#: Largest number of positive eigenvalues for which the low-rank search is used.
MAX_RANK = 6
#: A split keeps at least this fraction of the width on either side of the relaxation point.
SPLIT = 0.1
#: Relative padding of a node whose relaxation proxqp calls infeasible (a retry's box).
GROW = 1e-7
#: proxqp iterations per node QP (about 40 suffice on the attack QPs; a stalled one stops).
MAX_ITER = 300


class _Incumbents(Protocol):
    """What the low-rank search needs of the polytope solver: its incumbent handling."""

    best_val: float
    best_z: FloatArray | None
    nodes: int
    h: Any

    def offer(self, z: FloatArray, ascend: bool) -> None: ...
    def _atol(self) -> float: ...


def _proxqp(prob: Any, closest: bool) -> Any:
    """proxqp on a convex node QP (warnings silenced); None if it raised."""
    from qpsolvers import solve_problem

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return solve_problem(prob, solver="proxqp", eps_abs=1e-10, eps_rel=0.0,
                                 primal_infeasibility_solving=closest, max_iter=MAX_ITER)
        except Exception:  # pragma: no cover - a solver failure keeps the parent bound
            return None


@dataclass
class _Relaxed:
    """A node's relaxation: point and proposed multipliers, or proxqp's infeasibility ray."""

    z: FloatArray | None
    mu: FloatArray | None
    rho: FloatArray | None
    sigma: FloatArray | None
    ray: FloatArray | None


class LowRank:
    """The split ``Q = V D V' - P`` of a normalised polytope QP and its search."""

    def __init__(self, Q: FloatArray, q: FloatArray, G: FloatArray, g: FloatArray) -> None:
        lam, vec = np.linalg.eigh(Q)
        scale = max(float(np.max(np.abs(lam))), 1e-300)
        keep = lam > -TAU * scale
        self.Q, self.q, self.G, self.g = Q, q, G, g
        self.n = q.shape[0]
        self.V = vec[:, keep]
        self.D = lam[keep]
        self.W = vec[:, ~keep]
        # P = -W diag(lam) W' has eigenvalues >= TAU * scale on its range
        self.delta = 1e-12 * scale
        self.Pd = -lam[~keep] + self.delta
        self.rank = int(np.sum(self.D > 0.0))
        n = q.shape[0]
        self.P2 = 2.0 * ((self.W * (self.Pd - self.delta)) @ self.W.T + self.delta * np.eye(n))
        self.Gy = np.vstack([G, self.V.T, -self.V.T])
        # |z'(Q - V D V' + P) z| <= ||residual||_F z'z <= ||residual||_F n on the cube
        resid = Q - (vec[:, keep] * lam[keep]) @ vec[:, keep].T - (vec[:, ~keep] * lam[~keep]) @ vec[:, ~keep].T
        self.split_error = float(np.linalg.norm(resid)) * self.n + 8.0 * _EPS * scale * self.n

    @staticmethod
    def applies(Q: FloatArray) -> bool:
        """Whether ``Q`` has at most :data:`MAX_RANK` positive eigenvalues (and fewer than n)."""
        lam = np.linalg.eigvalsh(Q)
        scale = max(float(np.max(np.abs(lam))), 1e-300)
        pos = int(np.sum(lam > TAU * scale))
        return 0 < pos <= MAX_RANK and pos < Q.shape[0]

    # ------------------------------------------------------------------ the node problem
    def _linear(self, l: FloatArray, u: FloatArray) -> tuple[FloatArray, float]:
        """Slopes and constants of the over-estimators of ``D_i y_i^2`` on ``[l, u]``."""
        D = self.D
        mid = 0.5 * (l + u)
        s = np.where(D > 0.0, D * (l + u), 2.0 * D * mid)
        t = np.where(D > 0.0, -D * l * u, -D * mid * mid)
        return s, float(t.sum())

    def bound(
        self, l: FloatArray, u: FloatArray, mu: FloatArray, rho: FloatArray, sigma: FloatArray
    ) -> float:
        """The dual bound ``U`` of the module docstring for the proposed multipliers."""
        mu, rho, sigma = np.maximum(mu, 0.0), np.maximum(rho, 0.0), np.maximum(sigma, 0.0)
        s, kappa = self._linear(l, u)
        base = self.q + self.V @ s + self.delta - self.G.T @ mu - rho + sigma
        d = -(self.V.T @ base)
        r = base + self.V @ d
        alpha, beta = np.maximum(-d, 0.0), np.maximum(d, 0.0)
        rv = self.V.T @ r
        rw = self.W.T @ r
        quad = 0.25 * (float(np.sum(rw * rw / self.Pd)) + float(rv @ rv) / self.delta)
        lin = kappa + float(mu @ self.g) + float(alpha @ u) - float(beta @ l) + float(rho.sum())
        # rounding: W'r is off by at most e_j = 4 (n + 4) eps (|W|'|r|)_j, which moves
        # rw_j^2 / Pd_j by at most (2 |rw_j| e_j + e_j^2) / Pd_j
        e = 4.0 * (self.n + 4) * _EPS * (np.abs(self.W).T @ np.abs(r))
        quad_err = 0.25 * float(np.sum((2.0 * np.abs(rw) * e + e * e) / self.Pd))
        terms = (abs(kappa) + float(np.abs(mu) @ np.abs(self.g)) + float(alpha @ np.abs(u))
                 + float(beta @ np.abs(l)) + float(rho.sum()) + quad)
        return lin + quad + quad_err + 64.0 * _EPS * (self.n + 8) * terms + self.split_error

    def relax(self, l: FloatArray, u: FloatArray) -> _Relaxed:
        """The node's concave QP by proxqp: its point and multipliers, or its ray."""
        from qpsolvers import Problem

        s, _ = self._linear(l, u)
        n, k = self.n, self.G.shape[0]
        # the relaxed objective -z'(P + d I)z + (w + d 1)'z, minimised by proxqp
        w = self.q + self.V @ s + self.delta
        hs = np.r_[self.g, u, -l]
        prob = Problem(self.P2, -w, self.Gy, hs, lb=np.zeros(n), ub=np.ones(n))
        sol = _proxqp(prob, False)
        if sol is not None and not sol.found:
            # proxqp calls some feasible node QPs primal infeasible (its primal residual is
            # 1e-4 when it stops); solving for the closest feasible point then avoids that,
            # and any multipliers it returns still give a valid bound
            sol = _proxqp(prob, True)
        if sol is None:
            return _Relaxed(None, None, None, None, None)
        zr = None if sol.z is None else np.asarray(sol.z, dtype=float)
        zb = None if sol.z_box is None else np.asarray(sol.z_box, dtype=float)
        if not sol.found or sol.x is None or zr is None or zb is None:
            ok = zr is not None and np.all(np.isfinite(zr))
            return _Relaxed(None, None, None, None, zr if ok else None)
        z = np.asarray(sol.x, dtype=float)
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(zr)) and np.all(np.isfinite(zb))):
            return _Relaxed(None, None, None, None, None)
        return _Relaxed(z, zr[:k], np.maximum(zb, 0.0), np.maximum(-zb, 0.0), None)

    def empty(self, l: FloatArray, u: FloatArray, ray: FloatArray | None, h: Any) -> bool:
        """True only if a Farkas certificate proves the node's polytope empty.

        The certificate is proxqp's infeasibility ray ``y >= 0`` (when it reported one) or the
        phase-one LP's duals: ``min_{0 <= z <= 1} y'(G_y z - h_y) > 0`` by our arithmetic.
        """
        hy = np.r_[self.g, u, -l]
        if ray is not None:
            y = np.maximum(ray, 0.0)
            a = self.Gy.T @ y
            least = float(np.sum(np.minimum(a, 0.0))) - float(y @ hy)
            allow = 16.0 * _EPS * (self.n + y.shape[0] + 4) * float(
                y @ (np.abs(self.Gy).sum(axis=1) + np.abs(hy)))
            if least > allow + 1e-12 * float(np.sum(y)):
                return True
        return _empty_certificate(self.Gy, hy, np.zeros(self.n), np.ones(self.n), h)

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
    ) -> tuple[float, bool]:
        """Best-first search; (upper bound in the normalised objective, finished)."""
        l0, u0 = self.y_range(inc.h)
        heap: list[_Node] = []
        seq = 0
        heapq.heappush(heap, _Node(-math.inf, seq, l0, u0, math.inf))
        # the multipliers of a node's parent bound it too (any multipliers >= 0 are valid)
        duals: dict[int, tuple[FloatArray, FloatArray, FloatArray]] = {}
        pruned = -math.inf
        finished = True
        while heap:
            node = heap[0]
            if inc.best_z is not None and node.bound <= inc.best_val + inc._atol():
                pruned = max(pruned, node.bound)
                heap.clear()
                break
            if inc.nodes >= max_nodes or (deadline is not None and time.perf_counter() > deadline):
                finished = False
                break
            heapq.heappop(heap)
            inc.nodes += 1
            l, u = node.lw, node.up
            parent = duals.pop(node.seq, None)
            rx = self.relax(l, u)
            if rx.z is None or rx.mu is None or rx.rho is None or rx.sigma is None:
                if self.empty(l, u, rx.ray, inc.h):
                    continue
                # a (nearly) flat node proxqp calls infeasible: relax a slightly larger box,
                # whose bound holds for this one too (its secants over-estimate on it)
                pad = GROW * (1.0 + np.abs(l) + np.abs(u)) + 0.5 * (u - l)
                big = self.relax(l - pad, u + pad)
                bound = node.bound
                if parent is not None:
                    bound = min(bound, self.bound(l, u, *parent))
                if big.mu is not None and big.rho is not None and big.sigma is not None:
                    bound = min(bound, self.bound(l - pad, u + pad, big.mu, big.rho, big.sigma))
                err = (u - l) ** 2 * np.maximum(self.D, 0.0)
                y = 0.5 * (l + u)
                mult = parent
            else:
                z = rx.z
                mult = (rx.mu, rx.rho, rx.sigma)
                bound = min(node.bound, self.bound(l, u, *mult))
                zc = np.clip(z, 0.0, 1.0)
                if self.G.shape[0] == 0 or float(np.max(
                        (self.G @ zc - self.g) / (1.0 + np.abs(self.g)))) <= FEAS_TOL:
                    val = float(zc @ self.Q @ zc + self.q @ zc)
                    inc.offer(zc, ascend=inc.best_z is None or val > inc.best_val)
                y = np.clip(self.V.T @ z, l, u)
                err = np.maximum(self.D, 0.0) * (y - l) * (u - y)
            if inc.best_z is not None and bound <= inc.best_val + inc._atol():
                pruned = max(pruned, bound)
                continue
            i = int(np.argmax(err))
            width = u[i] - l[i]
            if err[i] <= 0.0 or width <= 1e-12 * (1.0 + abs(u[i])):
                pruned = max(pruned, bound)
                continue
            at = float(np.clip(y[i], l[i] + SPLIT * width, u[i] - SPLIT * width))
            for lw, up in _halves(l, u, i, at):
                seq += 1
                heapq.heappush(heap, _Node(-bound, seq, lw, up, bound))
                if mult is not None:
                    duals[seq] = mult
        return _open_bound(inc.best_val, pruned, heap), finished
