r"""Certified global maximisation of a box-constrained quadratic.

The problem is

.. math:: \max_{lo \le a \le hi} f(a) = a^\top H a + c^\top a,

with ``H`` symmetric and of any inertia.  :func:`maximize_box_qp` returns the best point it
found together with a *valid* upper bound on the maximum; ``certified`` is True only when the
two agree to ``tol * max(1, |value|)``.  :func:`enumerate_box_qp` is an exact, exhaustive
reference for small problems.

Method
------
The box is mapped to the unit cube, :math:`a = lo + (hi - lo) \circ z`.  A coordinate with
``H_ii >= 0`` is a *vertex coordinate*: ``f`` is convex along it, so some maximiser has it at
a bound and it can be treated as binary; there :math:`z_i^2 = z_i` lets its diagonal entry move
into the linear term (the "vertex form", exact on vertices).  The other coordinates are
*spatial* (``H_ii < 0``) and are branched on by bisection.

Each node of a best-first branch-and-bound is bounded by the smaller of two relaxations:

* **concave relaxation (alphaBB / diagonal shift).**  For a diagonal ``d`` (any sign on vertex
  coordinates, ``d_i >= 0`` on spatial ones)
  :math:`g_d(z) = f(z) + \sum_i d_i (z_i - l_i)(u_i - z_i)` is ``>= f`` where it matters and is
  concave once :math:`Q - \mathrm{diag}(d) \preceq 0`, checked by eigenvalues before the QP
  is handed to proxqp (proxqp given a nonconvex QP reports success at a stationary point, so it
  never sees one).  ``d`` starts as the minimal uniform shift and is improved at the root by a
  few descent steps on the convex function :math:`v \mapsto \max g_{v + \lambda_{\max}(Q -
  \mathrm{diag}(v))}` when the cheaper bounds do not certify.
* **McCormick linear relaxation.**  Each product ``z_i z_j`` is replaced by a variable inside
  its McCormick envelope over the node box, each concave square by its tangents; the LP is
  solved by HiGHS (``scipy.optimize.linprog``).  For the attack problems of dosctl this bound
  is usually exact at the root.

**Validity of the bounds under inexact solves.**  Neither solver's objective is trusted.

* For the concave QP, any point ``z`` of the box gives the Frank-Wolfe bound
  :math:`\max_{box} g \le g(z) + \sum_i \max(\nabla_i (u_i - z_i), \nabla_i (l_i - z_i))`, valid
  by concavity whatever the accuracy of ``z``; if the computed largest eigenvalue ``e`` of the
  quadratic part is not negative (rounding), ``max(e, 0) * sum((u - l)**2)`` is added, which
  covers the missing curvature.
* For the LP, the multipliers ``y >= 0`` returned by HiGHS are used in the weak-duality bound
  :math:`b^\top y + \sum_j \max(r_j lb_j, r_j ub_j)`, ``r = c - A^\top y``, valid for any
  ``y >= 0`` because every LP variable is boxed (a dual infeasibility only loosens the bound).

Incumbents come from rounding relaxation solutions followed by 1-flip / 2-flip local search on
vertex coordinates and exact coordinate ascent on spatial ones.  Gradient-sign propagation
fixes coordinates whose partial derivative has one sign over a node's box.  Problems with a
negative semidefinite ``H`` are solved by one convex QP (method ``"concave-qp"``); small ones
by vectorised enumeration (method ``"enumeration"``).  Everything is deterministic.
"""

from __future__ import annotations

import heapq
import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
import qpsolvers
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import linprog

from ._validate import FloatArray, as_int, as_matrix, as_vector
from .errors import DimensionError, InputError, SolverError

__all__ = ["BoxQPResult", "enumerate_box_qp", "maximize_box_qp"]

BoolArray = NDArray[np.bool_]

#: Largest number of vertex coordinates solved by plain enumeration inside the solver.
ENUM_VERTEX_MAX = 16
#: Free binary coordinates at which a branch-and-bound node is finished by enumeration.
ENUM_LEAF_MAX = 12
#: Largest number of points (vertices times face patterns) :func:`enumerate_box_qp` accepts.
ENUM_POINTS_MAX = 1 << 25
#: Largest number of spatial face patterns (``3 ** s``) :func:`enumerate_box_qp` accepts.
ENUM_FACES_MAX = 3**14


@dataclass(frozen=True)
class BoxQPResult:
    """Result of a box-constrained quadratic maximisation.

    Attributes
    ----------
    x : numpy.ndarray
        Best point found, inside ``[lo, hi]``.
    value : float
        ``f(x) = x' H x + c' x``, recomputed from ``H`` and ``c``.
    upper_bound : float
        A valid upper bound on the maximum of ``f`` over the box (``>= value``).
    gap : float
        ``upper_bound - value`` (``>= 0``).
    certified : bool
        True only when ``gap <= tol * max(1, |value|)``.
    nodes : int
        Branch-and-bound nodes processed (1 for enumeration and the concave QP).
    solve_time : float
        Wall time in seconds.
    method : str
        ``"enumeration"``, ``"concave-qp"`` or ``"branch-and-bound"``.
    tol : float
        Relative tolerance of the certificate.
    """

    x: FloatArray
    value: float
    upper_bound: float
    gap: float
    certified: bool
    nodes: int
    solve_time: float
    method: str
    tol: float = field(default=1e-6, repr=False)

    def to_pandas(self) -> pd.DataFrame:
        """Return the result as a one-row :class:`pandas.DataFrame` (``x`` as a tuple)."""
        return pd.DataFrame(
            [
                {
                    "n": int(self.x.shape[0]),
                    "value": self.value,
                    "upper_bound": self.upper_bound,
                    "gap": self.gap,
                    "certified": self.certified,
                    "nodes": self.nodes,
                    "solve_time": self.solve_time,
                    "method": self.method,
                    "x": tuple(float(v) for v in self.x),
                }
            ]
        )


# ----------------------------------------------------------------------------------------------
# input handling and the normalised problem
# ----------------------------------------------------------------------------------------------


def _validate(
    H: Any, c: Any, lo: Any, hi: Any
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Check and convert the arguments; ``H`` is returned symmetrised."""
    Hm = as_matrix("H", H)
    n = Hm.shape[0]
    if Hm.shape != (n, n):
        raise DimensionError(f"H must be square; found {Hm.shape[0]}x{Hm.shape[1]}")
    cv = as_vector("c", c, n)
    lov = as_vector("lo", lo, n)
    hiv = as_vector("hi", hi, n)
    if np.any(lov > hiv):
        i = int(np.argmax(lov > hiv))
        raise InputError(
            f"lo must not exceed hi; found lo[{i}] = {lov[i]:.6g} > hi[{i}] = {hiv[i]:.6g}"
        )
    return 0.5 * (Hm + Hm.T), cv, lov, hiv


def _objective(H: FloatArray, c: FloatArray, x: FloatArray) -> float:
    return float(x @ H @ x + c @ x)


@dataclass
class _Normalised:
    """``f(lo + w z) = z' Q z + q' z + k0`` on the free coordinates, in vertex form."""

    Q: FloatArray
    q: FloatArray
    k0: float
    vertex: BoolArray
    free: NDArray[np.intp]
    width: FloatArray


def _normalise(H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray) -> _Normalised:
    w_all = hi - lo
    free = np.flatnonzero(w_all > 0.0)
    # coordinates with lo == hi are constants: fold them into q and k0
    g_lo = 2.0 * H @ lo + c
    w = w_all[free]
    Q = w[:, None] * H[np.ix_(free, free)] * w[None, :]
    q = w * g_lo[free]
    k0 = _objective(H, c, lo)
    vertex = np.diag(Q) >= 0.0
    dq = np.where(vertex, np.diag(Q), 0.0)
    Q = Q - np.diag(dq)
    q = q + dq
    return _Normalised(Q=Q, q=q, k0=k0, vertex=vertex, free=free, width=w)


def _to_original(prob: _Normalised, lo: FloatArray, hi: FloatArray, z: FloatArray) -> FloatArray:
    x = lo.copy()
    x[prob.free] = lo[prob.free] + prob.width * np.clip(z, 0.0, 1.0)
    return np.clip(x, lo, hi)


def _fval(Q: FloatArray, q: FloatArray, z: FloatArray) -> float:
    return float(z @ Q @ z + q @ z)


# ----------------------------------------------------------------------------------------------
# exhaustive enumeration
# ----------------------------------------------------------------------------------------------


def _bit_patterns(k: int) -> FloatArray:
    """All ``2**k`` binary vectors of length ``k`` as rows (row ``p`` is ``p`` in binary)."""
    p = np.arange(1 << k, dtype=np.int64)
    return ((p[:, None] >> np.arange(k, dtype=np.int64)[None, :]) & 1).astype(float)


def _enumerate_vertices(Q: FloatArray, q: FloatArray) -> tuple[FloatArray, float]:
    """Maximise ``z'Qz + q'z`` over ``{0,1}^n`` (diagonal of Q counts as linear)."""
    n = q.shape[0]
    if n == 0:
        return np.zeros(0), 0.0
    q0 = q + np.diag(Q)
    Q0 = Q - np.diag(np.diag(Q))
    k = min(n, 14)
    h = n - k
    ZL = _bit_patterns(k)
    QLL = Q0[:k, :k]
    base = np.einsum("pi,pi->p", ZL @ QLL, ZL) + ZL @ q0[:k]
    if h == 0:
        p = int(np.argmax(base))
        return ZL[p].copy(), float(base[p])
    QLH = Q0[:k, k:]
    QHH = Q0[k:, k:]
    batch = max(1, (1 << 21) // (1 << k))
    best_val = -math.inf
    best_z = np.zeros(n)
    for start in range(0, 1 << h, batch):
        stop = min(1 << h, start + batch)
        idx = np.arange(start, stop, dtype=np.int64)
        ZH = ((idx[:, None] >> np.arange(h, dtype=np.int64)[None, :]) & 1).astype(float)
        high = np.einsum("bi,bi->b", ZH @ QHH, ZH) + ZH @ q0[k:]
        vals = base[:, None] + ZL @ (2.0 * QLH @ ZH.T) + high[None, :]
        flat = int(np.argmax(vals))
        pl, pb = divmod(flat, vals.shape[1])
        if vals[pl, pb] > best_val:
            best_val = float(vals[pl, pb])
            best_z = np.concatenate([ZL[pl], ZH[pb]])
    return best_z, best_val


def _enumerate_faces(
    Q: FloatArray, q: FloatArray, vertex: BoolArray
) -> tuple[FloatArray, float]:
    """Maximise ``z'Qz + q'z`` over ``[0,1]^n`` by enumerating the faces that can hold a maximum.

    Vertex coordinates take 0 or 1; each spatial coordinate is 0, 1 or free.  On a face with
    free set ``F`` a maximiser in the relative interior is stationary with ``Q_FF`` negative
    semidefinite; if ``Q_FF`` is singular the same value is reached on a smaller face, so only
    negative definite faces are solved.  Every candidate is a feasible point, so the result is
    never above the true maximum.
    """
    n = q.shape[0]
    S = np.flatnonzero(~vertex)
    best_val = -math.inf
    best_z = np.zeros(n)
    scale = max(1.0, float(np.max(np.abs(Q)))) if Q.size else 1.0
    # one pass per free set F of spatial coordinates; every other coordinate at 0 or 1
    for mask in range(1 << S.shape[0]):
        F = S[[(mask >> k) & 1 == 1 for k in range(S.shape[0])]]
        X = np.setdiff1d(np.arange(n), F)
        Z = np.zeros((1 << X.shape[0], n))
        Z[:, X] = _bit_patterns(X.shape[0])
        if F.shape[0] > 0:
            QFF = Q[np.ix_(F, F)]
            if float(np.linalg.eigvalsh(QFF).max()) >= -1e-12 * scale:
                continue
            rhs = q[F][None, :] + 2.0 * Z[:, X] @ Q[np.ix_(X, F)]
            zF = np.linalg.solve(-2.0 * QFF, rhs.T).T
            inside = np.all((zF >= -1e-12) & (zF <= 1.0 + 1e-12), axis=1)
            if not np.any(inside):
                continue
            Z = Z[inside]
            Z[:, F] = np.clip(zF[inside], 0.0, 1.0)
        vals = np.einsum("pi,pi->p", Z @ Q, Z) + Z @ q
        p = int(np.argmax(vals))
        if vals[p] > best_val:
            best_val = float(vals[p])
            best_z = Z[p].copy()
    return best_z, best_val


def _enumeration_size(vertex: BoolArray) -> tuple[int, int]:
    s = int(np.count_nonzero(~vertex))
    v = int(vertex.shape[0]) - s
    return v, s


def enumerate_box_qp(H: Any, c: Any, lo: Any, hi: Any) -> BoxQPResult:
    """Exact maximum of ``a'Ha + c'a`` over ``lo <= a <= hi`` by exhaustive enumeration.

    If every ``H_ii >= 0`` an optimum is at a vertex (``f`` is convex in each coordinate
    separately) and all ``2**n`` vertices are evaluated, vectorised in chunks (practical up to
    ``n`` of about 24).  Coordinates with ``H_ii < 0`` are enumerated as faces: each is at
    ``lo``, at ``hi`` or free, and the free sub-block's stationary point is kept when it lies in
    the box and the sub-block Hessian is negative definite.  For small problems only.

    Parameters
    ----------
    H : array_like, shape (n, n)
        Quadratic term (symmetrised).
    c : array_like, shape (n,)
        Linear term.
    lo, hi : array_like, shape (n,)
        Box bounds, ``lo <= hi``.

    Returns
    -------
    BoxQPResult
        ``method="enumeration"``, ``gap = 0``, ``certified = True``.

    Raises
    ------
    DimensionError, NonFiniteError, InputError
        Bad shapes, NaN/inf entries, ``lo > hi``, or a problem too large to enumerate.
    """
    t0 = time.perf_counter()
    Hs, cv, lov, hiv = _validate(H, c, lo, hi)
    prob = _normalise(Hs, cv, lov, hiv)
    v, s = _enumeration_size(prob.vertex)
    points = (1 << v) * 3**s
    if points > ENUM_POINTS_MAX or 3**s > ENUM_FACES_MAX:
        raise InputError(
            f"H is too large to enumerate: {v} vertex and {s} spatial coordinates give "
            f"2^{v} * 3^{s} = {points:.3g} points (limit {ENUM_POINTS_MAX:.3g}, at most "
            f"{round(math.log(ENUM_FACES_MAX, 3))} spatial); use maximize_box_qp"
        )
    if s == 0:
        z, _ = _enumerate_vertices(prob.Q, prob.q)
    else:
        z, _ = _enumerate_faces(prob.Q, prob.q, prob.vertex)
    x = _to_original(prob, lov, hiv, z)
    val = _objective(Hs, cv, x)
    return BoxQPResult(
        x=x,
        value=val,
        upper_bound=val,
        gap=0.0,
        certified=True,
        nodes=1,
        solve_time=time.perf_counter() - t0,
        method="enumeration",
    )


# ----------------------------------------------------------------------------------------------
# local search (incumbents)
# ----------------------------------------------------------------------------------------------


def _local_search(
    Q: FloatArray, q: FloatArray, vertex: BoolArray, z0: FloatArray, max_rounds: int = 200
) -> tuple[FloatArray, float]:
    """Improve ``z0`` (vertex coordinates rounded) by 1-flip, 2-flip and coordinate ascent.

    Works on the normalised problem over ``[0, 1]^n`` in vertex form (zero diagonal on vertex
    coordinates, so a flip of ``z_i`` changes ``f`` by ``delta_i * grad_i``).
    """
    z = np.clip(z0.astype(float), 0.0, 1.0)
    z[vertex] = np.round(z[vertex])
    n = z.shape[0]
    if n == 0:
        return z, 0.0
    V = np.flatnonzero(vertex)
    S = np.flatnonzero(~vertex)
    g = 2.0 * Q @ z + q
    scale = max(1.0, float(np.max(np.abs(q))), float(np.max(np.abs(Q))))
    eps = 1e-13 * scale
    QVV = Q[np.ix_(V, V)]
    for _ in range(max_rounds):
        improved = False
        # 1-flip hill climbing on vertex coordinates (steepest first)
        for _inner in range(4 * n + 10):
            if V.shape[0] == 0:
                break
            delta = 1.0 - 2.0 * z[V]
            gain = delta * g[V]
            j = int(np.argmax(gain))
            if gain[j] <= eps:
                break
            i = V[j]
            z[i] += delta[j]
            g += 2.0 * Q[:, i] * delta[j]
            improved = True
        # exact coordinate ascent on spatial coordinates
        for i in S:
            b = g[i] - 2.0 * Q[i, i] * z[i]  # derivative without the own square term
            t = float(np.clip(-b / (2.0 * Q[i, i]), 0.0, 1.0))
            old = z[i]
            gain_t = Q[i, i] * (t * t - old * old) + b * (t - old)
            if gain_t > eps:
                z[i] = t
                g += 2.0 * Q[:, i] * (t - old)
                improved = True
        if not improved and V.shape[0] >= 2:
            # best 2-flip
            delta = 1.0 - 2.0 * z[V]
            gain = delta * g[V]
            G2 = gain[:, None] + gain[None, :] + 2.0 * QVV * np.outer(delta, delta)
            np.fill_diagonal(G2, -np.inf)
            flat = int(np.argmax(G2))
            a, b2 = divmod(flat, V.shape[0])
            if G2[a, b2] > eps:
                for j in (a, b2):
                    i = V[j]
                    z[i] += delta[j]
                    g += 2.0 * Q[:, i] * delta[j]
                improved = True
        if not improved:
            break
    return z, _fval(Q, q, z)


# ----------------------------------------------------------------------------------------------
# bounds
# ----------------------------------------------------------------------------------------------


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


def _fw_bound(
    P: FloatArray, p: FloatArray, lw: FloatArray, up: FloatArray, z: FloatArray, curv: float
) -> float:
    """Valid upper bound on ``max z'Pz + p'z`` over ``[lw, up]`` from any point ``z`` of the box.

    ``curv`` is an upper bound on the largest eigenvalue of ``P`` (``<= 0`` when concave).
    """
    z = np.clip(z, lw, up)
    g = 2.0 * P @ z + p
    val = float(z @ P @ z + p @ z)
    fw = float(np.sum(np.maximum(g * (up - z), g * (lw - z))))
    extra = max(curv, 0.0) * float(np.sum((up - lw) ** 2))
    return val + fw + extra


def _concave_max(
    P: FloatArray, p: FloatArray, lw: FloatArray, up: FloatArray
) -> tuple[float, FloatArray]:
    """Bound and maximiser of the concave QP ``max z'Pz + p'z`` over ``[lw, up]`` via proxqp.

    The caller guarantees ``P`` is negative semidefinite up to rounding; the returned bound
    is the Frank-Wolfe bound at proxqp's point plus the curvature correction, valid however
    inaccurate the solve was.
    """
    n = p.shape[0]
    eig = float(np.linalg.eigvalsh(P).max()) if n else 0.0
    curv = eig + 1e-14 * n * max(1.0, float(np.max(np.abs(P))) if n else 1.0)
    if eig > 1e-9 * max(1.0, float(np.max(np.abs(P)))):
        raise SolverError(
            f"internal: the relaxation handed to proxqp is not concave (largest eigenvalue "
            f"{eig:.3g}); refusing to call a convex solver on a nonconvex problem"
        )
    z: FloatArray | None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            z = qpsolvers.solve_qp(
                -2.0 * P, -p, lb=lw, ub=up, solver="proxqp", eps_abs=1e-10, eps_rel=0.0
            )
        except Exception:  # any solver failure only loosens the bound
            z = None
    if z is None or not np.all(np.isfinite(z)):
        z = 0.5 * (lw + up)
    z = np.clip(np.asarray(z, dtype=float), lw, up)
    return _fw_bound(P, p, lw, up, z, curv), z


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


# ----------------------------------------------------------------------------------------------
# branch and bound
# ----------------------------------------------------------------------------------------------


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

    # -- helpers -----------------------------------------------------------------------------
    def _atol(self) -> float:
        return 0.5 * self.tol * max(1.0, abs(self.best_val + self.k0))

    def _offer(self, z: FloatArray) -> None:
        zz, val = _local_search(self.Q, self.q, self.vertex, z)
        if val > self.best_val:
            self.best_val = val
            self.best_z = zz

    def _root_shift(self) -> None:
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
            return val, None, lw, up
        if np.all(vF) and F.shape[0] <= ENUM_LEAF_MAX:
            zF, v = _enumerate_vertices(QFF, qF)
            z = lw.copy()
            z[F] = zF
            val = v + const
            if val > self.best_val:
                self.best_val, self.best_z = val, z
            return val, None, lw, up
        lF, uF = lw[F], up[F]
        # concave relaxation
        d = _shift_for(QFF, self.d_root[F], vF)
        bq, zq = _qp_bound(QFF, qF, lF, uF, d)
        bound = bq + const
        zrel = lw.copy()
        zrel[F] = zq
        if root:
            self._offer(zrel)
        if bound <= self.best_val + self._atol():
            return bound, zrel, lw, up
        lp = _lp_bound(QFF, qF, lF, uF, vF, budget=0.1 * self._atol())
        if lp is not None:
            bl, zl = lp
            if bl + const < bound:
                bound = bl + const
                zrel = lw.copy()
                zrel[F] = zl
        self._offer(zrel)
        if root and bound > self.best_val + self._atol():
            d_opt, b_opt = _optimise_shift(QFF, qF, vF, lF, uF, d, iters=12)
            self.d_root[F] = d_opt
            bound = min(bound, b_opt + const)
        return bound, zrel, lw, up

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
        self._root_shift()
        for z0 in (np.zeros(self.n), np.ones(self.n), np.full(self.n, 0.5)):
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


# ----------------------------------------------------------------------------------------------
# public driver
# ----------------------------------------------------------------------------------------------


def _finish(
    Hs: FloatArray,
    cv: FloatArray,
    lov: FloatArray,
    hiv: FloatArray,
    prob: _Normalised,
    z: FloatArray,
    upper_norm: float,
    *,
    tol: float,
    nodes: int,
    t0: float,
    method: str,
) -> BoxQPResult:
    x = _to_original(prob, lov, hiv, z)
    val = _objective(Hs, cv, x)
    # the bound was computed on the normalised problem; allow for the rounding of the change
    # of variables (relative 1e-13 of the terms involved)
    amax = max(1.0, float(np.max(np.abs(np.r_[lov, hiv])))) if lov.size else 1.0
    mag = float(np.abs(Hs).sum()) * amax**2 + float(np.abs(cv).sum()) * amax
    upper = max(upper_norm + prob.k0 + 1e-13 * mag, val) if math.isfinite(upper_norm) else math.inf
    gap = upper - val
    certified = bool(gap <= tol * max(1.0, abs(val)))
    return BoxQPResult(
        x=x,
        value=val,
        upper_bound=upper,
        gap=gap,
        certified=certified,
        nodes=nodes,
        solve_time=time.perf_counter() - t0,
        method=method,
        tol=tol,
    )


def maximize_box_qp(
    H: Any,
    c: Any,
    lo: Any,
    hi: Any,
    *,
    tol: float = 1e-6,
    max_nodes: int = 100_000,
    time_limit: float | None = None,
    method: str = "auto",
) -> BoxQPResult:
    """Globally maximise ``f(a) = a'Ha + c'a`` over ``lo <= a <= hi`` with a certificate.

    Parameters
    ----------
    H : array_like, shape (n, n)
        Quadratic term, any inertia; it is symmetrised.
    c : array_like, shape (n,)
        Linear term.
    lo, hi : array_like, shape (n,)
        Box bounds with ``lo <= hi`` (equal bounds fix a coordinate).
    tol : float, optional
        Relative optimality tolerance: ``certified`` means
        ``upper_bound - value <= tol * max(1, |value|)``.
    max_nodes : int, optional
        Node limit of the branch-and-bound.
    time_limit : float, optional
        Wall-time limit in seconds (None: no limit).  When a limit stops the search the best
        point and a valid (open) bound are returned with ``certified=False``.
    method : str, optional
        ``"auto"`` (enumeration for small vertex problems, one convex QP for concave ones,
        branch and bound otherwise) or ``"branch-and-bound"`` to force the search.

    Returns
    -------
    BoxQPResult
        The best point, its value, a valid upper bound and the certificate flag.

    Raises
    ------
    DimensionError, NonFiniteError, InputError
        Bad shapes, NaN/inf entries, ``lo > hi`` or bad options.
    SolverError
        If an internal consistency check fails.

    Notes
    -----
    See the module docstring for the relaxations, why the bounds stay valid when the QP and LP
    solvers are inexact, and the incumbent heuristics.
    """
    t0 = time.perf_counter()
    Hs, cv, lov, hiv = _validate(H, c, lo, hi)
    tol_f = float(tol)
    if not (math.isfinite(tol_f) and tol_f >= 0.0):
        raise InputError(f"tol must be a finite number >= 0; found {tol!r}")
    max_nodes = as_int("max_nodes", max_nodes, minimum=1)
    if time_limit is not None and not (float(time_limit) > 0.0):
        raise InputError(f"time_limit must be > 0 seconds or None; found {time_limit!r}")
    if method not in ("auto", "branch-and-bound"):
        raise InputError(f"method must be 'auto' or 'branch-and-bound'; found {method!r}")
    auto = method == "auto"
    prob = _normalise(Hs, cv, lov, hiv)
    n = prob.q.shape[0]
    v, s = _enumeration_size(prob.vertex)
    if n == 0:
        return _finish(Hs, cv, lov, hiv, prob, np.zeros(0), 0.0, tol=tol_f, nodes=1, t0=t0,
                       method="enumeration")
    if auto and s == 0 and v <= ENUM_VERTEX_MAX:
        z, val = _enumerate_vertices(prob.Q, prob.q)
        return _finish(Hs, cv, lov, hiv, prob, z, val, tol=tol_f, nodes=1, t0=t0,
                       method="enumeration")
    # concave problem: the (vertex-form) quadratic is negative semidefinite
    lam = float(np.linalg.eigvalsh(prob.Q).max())
    if auto and lam <= 1e-12 * max(1.0, float(np.max(np.abs(prob.Q)))):
        ub, z = _concave_max(prob.Q, prob.q, np.zeros(n), np.ones(n))
        z, _ = _local_search(prob.Q, prob.q, prob.vertex, z) if v > 0 else (z, 0.0)
        res = _finish(Hs, cv, lov, hiv, prob, z, ub, tol=tol_f, nodes=1, t0=t0,
                      method="concave-qp")
        if res.certified:
            return res
    solver = _Solver(prob, tol_f, max_nodes, None if time_limit is None else float(time_limit),
                     t0)
    upper, _finished = solver.run()
    return _finish(Hs, cv, lov, hiv, prob, solver.best_z, upper, tol=tol_f,
                   nodes=solver.nodes, t0=t0, method="branch-and-bound")
