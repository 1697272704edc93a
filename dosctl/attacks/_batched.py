r"""The receding per-step non-stationary attacker for many realisations at once (Section VI).

In closed loop the attacker re-solves the Section VI box QP at every step of every
realisation (:class:`~dosctl.attacks.policy.NonStationaryPolicy`).  On a two-state plant an
angle grid answers most calls; on any other plant every state direction is new and one
certified solve (:func:`dosctl.boxqp.maximize_box_qp`) costs milliseconds, almost all of it
overhead: on the attack problems the solver's root bound closes the gap at once.  Here the
``R`` problems of one step are solved together, with the solver's own root certificate:

1. **The quadratics of all realisations** (label ``eq11``/``eq:31``): ``H`` and ``c`` are linear
   in ``x x'`` through ``y = L x`` (``L = G^{-1} F``, the operator's law) and ``F x``:
   UDP-like ``H = (\Delta^\Gamma - I \circ \Delta^\Gamma) \circ y y'``,
   ``c = -2 y \circ F x + y^2 \circ (\psi + diag \Delta^\Gamma)``; TCP-like
   ``H = \Delta^\Gamma \circ y y'``, ``c = -2 y \circ F x + y^2 \circ \psi``
   (:meth:`dosctl.MPCDesign.attack_quadratic` for one state; a shared channel sums the blocks).
2. **An incumbent vertex per realisation**: first the vertex coordinates whose slope has one
   sign over the box are fixed (the solver's propagation), then the best of the previous
   step's schedule of that realisation shifted by one step (the warm start), the recent
   optimal schedules of all realisations and the two constant extremes, then single flips
   while one improves.
3. **A certificate**: the McCormick-Lagrangian bound of the solver
   (:mod:`dosctl.boxqp.lagrangian`, :mod:`dosctl.boxqp.repair`), multipliers complementary to
   the incumbent and greedily repaired, evaluated on all realisations as one block-diagonal
   problem; the bound is valid for any multipliers, so each realisation's bound is an upper
   bound on its maximum whatever the repair achieved.
4. **The rest**: a realisation whose bound does not close within the tolerance (relative to
   the cost reported, as in :func:`~dosctl.attacks.nonstationary.nonstationary_attack`) is
   solved on its own by the certified solver, exactly as before.  Every decision is then
   certified or counted as not.

Only the per-step reading (a box) is batched; the history readings are polytopes
(:mod:`~dosctl.attacks.readings`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray
from ..boxqp import maximize_box_qp
from ..boxqp.envelope import _envelope_terms, _Pairs, _scatter
from ..boxqp.lagrangian import _complementary, _phi
from ..boxqp.repair import _repair_multipliers
from ..boxqp.solve import _single_thread_blas
from ..model.design import MPCDesign
from ..model.protocols import Protocol
from .readings import _step_bounds

__all__ = ["BatchedDecisions", "RecedingBatch", "StepQuadratics", "solve_step"]

_EPS = float(np.finfo(float).eps)
#: Largest number of recent optimal schedules kept as candidate incumbents.
POOL_SIZE = 64
#: Rounds of the greedy multiplier repair (:func:`dosctl.boxqp.repair._repair_multipliers`).
REPAIR_ROUNDS = 8


class StepQuadratics:
    """The attack quadratics ``a'Ha + c'a + const`` of many states at once (Section VI).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol
        Its protocol.
    """

    def __init__(self, design: MPCDesign, protocol: Protocol) -> None:
        d = design
        self.shared = bool(d.plant.shared_channel)
        self.N, self.m = d.horizon, d.plant.m
        self.L = d._law_matrix(protocol)
        self.F = np.asarray(d.F, dtype=float)
        DG = np.asarray(d.Delta_Gamma, dtype=float)
        psi = np.diag(d.Psi)
        if protocol is Protocol.UDP:
            self.W = DG - np.diag(np.diag(DG))
            self.w_lin = psi + np.diag(DG)
        else:
            self.W = DG
            self.w_lin = psi
        self.Qc = d.Q + d.Delta_Phi
        self.kappa = float(np.trace(d.Delta_Lambda @ d.Sigma_Xi))

    def __call__(self, X: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(H, c, const)`` for states ``X`` ``(R, n)``: ``(R, v, v)``, ``(R, v)``, ``(R,)``.

        ``v = N m`` (independent channels) or ``N`` (shared: one variable per step).
        """
        Y = X @ self.L.T
        H = self.W[None] * (Y[:, :, None] * Y[:, None, :])
        c = -2.0 * Y * (X @ self.F.T) + Y * Y * self.w_lin[None]
        if self.shared:
            R = X.shape[0]
            H = H.reshape(R, self.N, self.m, self.N, self.m).sum(axis=(2, 4))
            c = c.reshape(R, self.N, self.m).sum(axis=2)
        const = np.sum((X @ self.Qc) * X, axis=1) + self.kappa
        return H, c, const


@dataclass(frozen=True)
class BatchedDecisions:
    """The certified optima of one step's problems, solved together.

    Attributes
    ----------
    schedules : numpy.ndarray, shape (R, v)
        The incumbent of each realisation (original variables).
    values : numpy.ndarray, shape (R,)
        Its attack term ``a'Ha + c'a``.
    upper : numpy.ndarray, shape (R,)
        A valid upper bound on each realisation's maximum.
    certified : numpy.ndarray of bool, shape (R,)
        ``upper - values <= tol * max(1, |values + const|)``.
    solved : numpy.ndarray of bool, shape (R,)
        The realisations the batch did not certify, solved one by one by
        :func:`dosctl.boxqp.maximize_box_qp`.
    """

    schedules: FloatArray
    values: FloatArray
    upper: FloatArray
    certified: NDArray[np.bool_]
    solved: NDArray[np.bool_]


def _matvec(Q: FloatArray, Z: FloatArray) -> FloatArray:
    """``Q_r z_r`` per realisation, ``(R, v)``.

    A stacked matmul: einsum's loop is 2-8x slower on these shapes.
    """
    return (Q @ Z[:, :, None])[:, :, 0]


def _values(Q: FloatArray, q: FloatArray, Z: FloatArray) -> FloatArray:
    """``z'Qz + q'z`` per realisation for ``Z`` of shape (R, v)."""
    return np.sum((_matvec(Q, Z) + q) * Z, axis=1)


def _propagate(Q: FloatArray, q: FloatArray, vertex: NDArray[np.bool_]) -> tuple[FloatArray,
                                                                                  FloatArray]:
    """Fix vertex coordinates whose slope has one sign on the whole box, per realisation.

    In vertex form ``f`` is linear in a vertex coordinate ``z_i`` with slope
    ``q_i + 2 sum_j Q_ij z_j``; where its smallest value over the current box is ``>= 0`` some
    maximiser has ``z_i = 1`` (``<= 0`` largest: ``z_i = 0``), so the box shrinks to it
    without losing the maximum (the solver's propagation, :mod:`dosctl.boxqp.bounds`, on
    every realisation at once).  Returns the boxes ``(lw, up)``, ``(R, v)``.
    """
    R, v = q.shape
    lw, up = np.zeros((R, v)), np.ones((R, v))
    Qo = Q.copy()
    idx = np.arange(v)
    Qo[:, idx, idx] = 0.0
    Qp, Qn = np.maximum(Qo, 0.0), np.minimum(Qo, 0.0)
    for _ in range(v):
        free = lw < up
        smin = q + 2.0 * (_matvec(Qp, lw) + _matvec(Qn, up))
        smax = q + 2.0 * (_matvec(Qp, up) + _matvec(Qn, lw))
        one = free & vertex & (smin >= 0.0)
        zero = free & vertex & (smax <= 0.0) & ~one
        if not (np.any(one) or np.any(zero)):
            break
        lw[one] = 1.0
        up[zero] = 0.0
    return lw, up


def _incumbents(Q: FloatArray, q: FloatArray, cands: FloatArray,
                warm: FloatArray | None, lw: FloatArray, up: FloatArray) -> FloatArray:
    """Best vertex per realisation among the candidates, improved by single flips.

    Candidates are projected on each realisation's box ``[lw, up]`` (0/1 entries); flips
    move free coordinates only.
    """
    fixed = lw == up
    # candidates common to all realisations (K, v), projected: values (R, K)
    C = np.where(fixed[:, None, :], lw[:, None, :], cands[None])
    vals = np.sum((C @ Q + q[:, None, :]) * C, axis=2)
    R, v = q.shape
    rows = np.arange(R)
    Z = C[rows, np.argmax(vals, axis=1)].copy()
    if warm is not None:
        Wp = np.where(fixed, lw, warm)
        better = _values(Q, q, Wp) > _values(Q, q, Z)
        Z[better] = Wp[better]
    diag = np.diagonal(Q, axis1=1, axis2=2)
    for _ in range(2 * v + 2):
        # change of z'Qz + q'z when coordinate i flips (vertex form, z_i in {0, 1})
        g = q + 2.0 * _matvec(Q, Z) - 2.0 * diag * Z
        gain = np.where(fixed, -np.inf, (1.0 - 2.0 * Z) * (g + diag))
        best = np.argmax(gain, axis=1)
        move = gain[rows, best] > 1e-12 * (1.0 + np.abs(q).sum(axis=1))
        if not np.any(move):
            break
        Z[rows[move], best[move]] = 1.0 - Z[rows[move], best[move]]
    return Z


def _block_pairs(Q: FloatArray, q: FloatArray, vertex: NDArray[np.bool_], lw: FloatArray,
                 up: FloatArray) -> _Pairs:
    """The McCormick envelope data of ``R`` problems on their boxes as one problem.

    Realisation ``r``'s coordinate ``i`` is coordinate ``r v + i``; its pairs stay within its
    block (the faces of :func:`dosctl.boxqp.envelope._pairs` on the box ``[lw, up]``).
    """
    R, v = q.shape
    iu0, ju0 = np.triu_indices(v, 1)
    b = (2.0 * Q[:, iu0, ju0]).ravel()  # (R P,)
    off = (np.arange(R) * v)[:, None]
    iu = (iu0[None] + off).ravel()
    ju = (ju0[None] + off).ravel()
    lwf, upf = lw.ravel(), up.ravel()
    a1i, a1j, b1, a2i, a2j, b2 = _envelope_terms(b, lwf[iu], upf[iu], lwf[ju], upf[ju])
    n = R * v
    d = np.where(vertex, 0.0, np.minimum(np.diagonal(Q, axis1=1, axis2=2), 0.0)).ravel()
    rho = q.ravel() + _scatter(iu, ju, a2i, a2j, n)
    return _Pairs(iu, ju, a2i, a2j, b2, a1i - a2i, a1j - a2j, b1 - b2, d, rho,
                  float(b2.sum()), 0.0)


def _bound(Qv: FloatArray, qv: FloatArray, vertex: NDArray[np.bool_], lw: FloatArray,
           up: FloatArray, Z: FloatArray, mag: FloatArray, *, repair: bool) -> FloatArray:
    """The McCormick-Lagrangian bound of each realisation (vertex form, normalised).

    Valid for any multipliers: complementary to the incumbents ``Z``, greedily repaired if
    ``repair``.
    """
    R, v = qv.shape
    pr = _block_pairs(Qv, qv, vertex, lw, up)
    zf = Z.ravel()
    lwf, upf = lw.ravel(), up.ravel()
    scale = 1e-12 * max(1.0, float(mag.max(initial=0.0)))
    lam, deg = _complementary(pr, zf, scale)
    if repair:
        # the repair reads every coordinate as a vertex one: a spatial coordinate's concave
        # term is replaced by its tangent at the incumbent for the repair only (the bound
        # keeps the concave term, never larger than the tangent for the same multipliers)
        lin = replace(pr, rho=pr.rho + 2.0 * pr.d * zf, d=np.zeros_like(pr.d))
        lam = _repair_multipliers(lin, lam, deg, lwf, upf, zf, scale, rounds=REPAIR_ROUNDS)
    lam = np.clip(lam, 0.0, 1.0)
    r = pr.rho + _scatter(pr.iu, pr.ju, lam * pr.dai, lam * pr.daj, R * v)
    phi, _ = _phi(r, pr.d, lwf, upf)
    P = v * (v - 1) // 2
    return np.asarray(phi.reshape(R, v).sum(axis=1)
                      + (pr.b2 + lam * pr.db).reshape(R, P).sum(axis=1)
                      + 8.0 * _EPS * (v + 4) * mag, dtype=float)


def solve_step(
    H: FloatArray,
    c: FloatArray,
    const: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    *,
    tol: float,
    pool: FloatArray,
    warm: FloatArray | None = None,
    max_nodes: int = 100_000,
) -> BatchedDecisions:
    """Maximise ``a'H_r a + c_r'a`` over ``lo <= a <= hi`` for every ``r`` at once, certified.

    Parameters
    ----------
    H, c, const : numpy.ndarray
        ``(R, v, v)``, ``(R, v)``, ``(R,)`` (:class:`StepQuadratics`).
    lo, hi : numpy.ndarray, shape (v,)
        The box (common to all realisations).
    tol : float
        Relative tolerance, relative to the cost ``value + const``.
    pool : numpy.ndarray, shape (K, v)
        Candidate vertices in unit-cube coordinates (``0``: ``lo``, ``1``: ``hi``).
    warm : numpy.ndarray, shape (R, v), optional
        One more candidate per realisation (unit-cube coordinates).
    max_nodes : int, optional
        Node limit of the one-by-one solves.

    Returns
    -------
    BatchedDecisions
    """
    R, v = c.shape
    w = hi - lo
    # a = lo + w z: z'Qz + q'z + k0 (the solver's normalisation, all realisations at once)
    Q = H * (w[:, None] * w[None, :])[None]
    g_lo = 2.0 * (H @ lo) + c
    q = w[None] * g_lo
    k0 = (H @ lo) @ lo + c @ lo
    dg = np.diagonal(Q, axis1=1, axis2=2).copy()
    vertex = dg >= 0.0
    dq = np.where(vertex, dg, 0.0)
    Qv = Q.copy()
    idx = np.arange(v)
    Qv[:, idx, idx] -= dq
    qv = q + dq
    lw, up = _propagate(Qv, qv, vertex)
    Z = _incumbents(Qv, qv, pool, warm, lw, up)
    mag = (np.abs(Qv).sum(axis=(1, 2)) + np.abs(qv).sum(axis=1))
    a = lo[None] + w[None] * Z
    val = _values(H, c, a)
    # rounding of the change of variables (the solver's 1e-13 of the terms involved)
    amax = max(1.0, float(np.max(np.abs(np.r_[lo, hi])))) if v else 1.0
    omag = np.abs(H).sum(axis=(1, 2)) * amax**2 + np.abs(c).sum(axis=1) * amax
    allowed = tol * np.maximum(1.0, np.abs(val + const))
    upper = np.full(R, np.inf)
    # the complementary multipliers on all realisations, the repair on those still open
    rest = np.arange(R)
    for repair in (False, True):
        if rest.size == 0:
            break
        bound = _bound(Qv[rest], qv[rest], vertex[rest], lw[rest], up[rest], Z[rest],
                       mag[rest], repair=repair)
        upper[rest] = np.minimum(upper[rest], np.maximum(bound + k0[rest] + 1e-13 * omag[rest],
                                                         val[rest]))
        rest = rest[upper[rest] - val[rest] > allowed[rest]]
    certified = upper - val <= allowed
    solved = ~certified
    # where the repair did not close: the certified solver, one realisation at a time, its
    # tolerance relative to the cost (the attack term plus const)
    with _single_thread_blas():  # entered once for the step's solves
        for j in np.flatnonzero(solved):
            res = maximize_box_qp(H[j], c[j], lo, hi, tol=tol, max_nodes=max_nodes,
                                  offset=float(const[j]))
            if res.value > val[j]:
                a[j], val[j] = res.x, res.value
            upper[j] = max(min(upper[j], float(res.upper_bound)), float(val[j]))
    allowed = tol * np.maximum(1.0, np.abs(val + const))
    certified = upper - val <= allowed
    return BatchedDecisions(schedules=a, values=val, upper=upper, certified=certified,
                            solved=solved)


class RecedingBatch:
    """The per-step decisions of a :class:`~dosctl.attacks.policy.NonStationaryPolicy`, batched.

    Each step's problems are solved together (:mod:`dosctl.attacks._batched`), on the states'
    unit directions as the per-direction path does, from each realisation's previous schedule
    shifted by one step (when the calls are consecutive steps of one run) and the recent
    optima; the realisations whose certificate does not close are solved one by one by the
    certified solver (counted in the policy's ``misses``, and in ``uncertified`` when that
    does not certify either).
    """

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.certified = 0
        self._quad: StepQuadratics | None = None
        self._warm: FloatArray | None = None
        self._last_k = -2
        self._pool: FloatArray | None = None

    def _box(self) -> tuple[FloatArray, FloatArray, int]:
        """The box of the schedule variables and the number of variables per step."""
        d = self.policy.design
        lo, hi = _step_bounds(self.policy.region)
        per = lo.shape[0]
        return np.tile(lo, d.horizon), np.tile(hi, d.horizon), per

    def decide(self, k: int, X: FloatArray) -> FloatArray:
        """First-step means ``(R, m)`` at step ``k`` for the states ``X`` ``(R, n)``."""
        pol = self.policy
        d = pol.design
        R, m = X.shape[0], d.plant.m
        if self._quad is None:
            self._quad = StepQuadratics(d, pol.protocol)
        lo, hi, per = self._box()
        v = lo.shape[0]
        w = hi - lo
        out = np.broadcast_to(pol._nominal(), (R, m)).copy()
        norms = np.linalg.norm(X, axis=1)
        live = np.flatnonzero(norms > 0.0)
        Z = np.zeros((R, v))
        if live.size:
            U = X[live] / norms[live, None]
            H, c, const = self._quad(U)
            warm = None
            if self._warm is not None and k == self._last_k + 1 and self._warm.shape[0] == R:
                prev = self._warm[live]
                warm = np.concatenate([prev[:, per:], prev[:, v - per:]], axis=1)
            pool = np.vstack([np.zeros(v), np.ones(v)] + ([] if self._pool is None
                                                           else [self._pool]))
            res = solve_step(H, c, const, lo, hi, tol=pol.tol, pool=pool, warm=warm)
            R_live = live.size
            with np.errstate(divide="ignore", invalid="ignore"):
                Zl = np.where(w > 0.0, (res.schedules - lo) / np.where(w > 0.0, w, 1.0), 0.0)
            n_solved = int(res.solved.sum())
            pol._cache.misses += n_solved
            pol.uncertified += int((~res.certified).sum())
            self.certified += R_live - n_solved
            Zl = np.clip(Zl, 0.0, 1.0)
            Z[live] = Zl
            first = lo[:per] + w[:per] * Zl[:, :per]
            out[live] = np.repeat(first, m, axis=1) if per == 1 else first
            # the recent optima (vertices) are the next step's candidates
            snap = np.round(Zl)
            verts = snap[np.all(np.abs(Zl - snap) <= 1e-9, axis=1)]
            if verts.size:
                new = np.unique(verts, axis=0)
                old = np.zeros((0, v)) if self._pool is None else self._pool
                both = np.vstack([new, old])
                _, first_at = np.unique(both, axis=0, return_index=True)
                self._pool = both[np.sort(first_at)][:POOL_SIZE]
        self._warm, self._last_k = Z, k
        return out
