"""Concave (convex-minimisation) box QPs with a safe bound: projected Newton, proxqp as fallback.

The node relaxations are concave box QPs ``max z'Pz + p'z`` with ``P`` negative semidefinite and
often nearly singular (the diagonal shift of an attack QP leaves ``P`` with eigenvalues from
``0`` to ``-2 lambda_max``).  :func:`_projected_newton` (Bertsekas' projected Newton method with
an epsilon-binding set and an Armijo search along the projection arc) solves them in a few
Newton steps; proxqp, the one place it is called, is used only if that leaves a Frank-Wolfe gap
above :data:`FALLBACK_GAP`.  Either way the returned bound is the Frank-Wolfe bound at the point,
valid however inaccurate the point is.
"""

from __future__ import annotations

import warnings

import numpy as np

from .._validate import FloatArray
from ..errors import SolverError

#: Relative Frank-Wolfe gap of the projected Newton point above which proxqp is tried as well.
FALLBACK_GAP = 1e-7
#: Iteration limit of the projected Newton method (it usually stops after 2-8).
NEWTON_ITERS = 50


def _projected_newton(
    P: FloatArray, p: FloatArray, lw: FloatArray, up: FloatArray
) -> tuple[FloatArray, bool]:
    """Approximate maximiser of the concave ``z'Pz + p'z`` over ``[lw, up]`` and convergence flag.

    Minimises ``0.5 z'Gz + g'z`` (``G = -2P``, ``g = -p``) by projected Newton steps: the
    coordinates at (within ``eps`` of) a bound with the gradient pushing outwards form the
    binding set, moved by the gradient; the others by a Newton step on their block (regularised
    by ``1e-11 max|G|``, so flat directions go to the bounds); an Armijo search along the
    projection arc, and a projected gradient step of length ``1 / ||G||_inf`` where that fails.
    Stops when the Frank-Wolfe gap is below ``1e-13 (1 + |f|)`` (converged) or no step decreases
    the objective any more (rounding).  Only the point is used: the bound is computed from it.
    """
    G = -2.0 * P
    g = -p
    mu = 1e-11 * max(1.0, float(np.abs(G).max()))
    lip = max(float(np.abs(G).sum(axis=1).max()), 1e-300)
    wmax = float((up - lw).max())
    z = 0.5 * (lw + up)
    gr = G @ z + g
    f = 0.5 * float(z @ (gr + g))
    for _ in range(NEWTON_ITERS):
        fw = float(np.sum(np.maximum(gr * (z - lw), gr * (z - up))))
        if fw <= 1e-13 * (1.0 + abs(f)):
            return z, True
        eps = min(1e-3 * wmax, float(np.abs(np.clip(z - gr, lw, up) - z).max()))
        bind = ((z <= lw + eps) & (gr > 0.0)) | ((z >= up - eps) & (gr < 0.0))
        F = np.flatnonzero(~bind)
        d = -gr
        if F.size:
            GFF = G[np.ix_(F, F)]
            GFF.flat[:: F.size + 1] += mu
            try:
                d[F] = -np.linalg.solve(GFF, gr[F])
            except np.linalg.LinAlgError:
                pass
        t = 1.0
        for _ in range(30):
            zn = np.clip(z + t * d, lw, up)
            grn = G @ zn + g
            fn = 0.5 * float(zn @ (grn + g))
            if fn <= f + 1e-4 * float(gr @ (zn - z)):
                break
            t *= 0.25
        if not fn < f:
            zn = np.clip(z - gr / lip, lw, up)
            grn = G @ zn + g
            fn = 0.5 * float(zn @ (grn + g))
            if not fn < f:
                return z, False
        z, gr, f = zn, grn, fn
    return z, False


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
    """Bound and maximiser of the concave QP ``max z'Pz + p'z`` over ``[lw, up]``.

    The caller guarantees ``P`` is negative semidefinite up to rounding; the point comes from
    :func:`_projected_newton` (polished on its face, proxqp where still loose) and the returned
    bound is the Frank-Wolfe bound at it plus the curvature correction, valid however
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
    if n == 0:
        return 0.0, np.zeros(0)
    z, ok = _projected_newton(P, p, lw, up)
    bound = _fw_bound(P, p, lw, up, z, curv)
    if ok:
        return bound, z
    # stopped by rounding: the exact stationary point of its face, then proxqp if still loose
    zp = _polish_face(P, p, lw, up, z)
    bp = _fw_bound(P, p, lw, up, zp, curv)
    if bp < bound:
        bound, z = bp, zp
    if bound - float(z @ P @ z + p @ z) <= FALLBACK_GAP * (1.0 + abs(bound)):
        return bound, z
    zq = _proxqp(P, p, lw, up)
    bq = _fw_bound(P, p, lw, up, zq, curv)
    return (bq, zq) if bq < bound else (bound, z)


def _proxqp(P: FloatArray, p: FloatArray, lw: FloatArray, up: FloatArray) -> FloatArray:
    """The maximiser of the concave QP by proxqp (the box's centre if it fails)."""
    import qpsolvers  # imported where used: it loads every installed QP backend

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
    return np.clip(np.asarray(z, dtype=float), lw, up)


def _polish_face(
    P: FloatArray, p: FloatArray, lw: FloatArray, up: FloatArray, z: FloatArray
) -> FloatArray:
    """Exact stationary point on the face that ``z`` lies on, if it is better and inside.

    Coordinates within ``1e-7`` of the width from a bound are put on it; the free block's
    stationarity condition ``2 P_FF z_F = -(p_F + 2 P_FB z_B)`` is solved by least squares.
    The polished point is returned only if it lies in the box and its objective is not lower,
    so polishing can never make an incumbent worse (bounds never depend on it).
    """
    width = np.maximum(up - lw, 1e-300)
    at_lo = z <= lw + 1e-7 * width
    at_hi = (z >= up - 1e-7 * width) & ~at_lo
    free = ~(at_lo | at_hi)
    cand = np.where(at_lo, lw, np.where(at_hi, up, z)).astype(float)
    if np.any(free):
        rhs = -(p[free] + 2.0 * P[np.ix_(free, ~free)] @ cand[~free])
        sol, *_ = np.linalg.lstsq(2.0 * P[np.ix_(free, free)], rhs, rcond=None)
        if not np.all(np.isfinite(sol)):
            return z
        cand[free] = sol
    cand = np.clip(cand, lw, up)
    if float(cand @ P @ cand + p @ cand) >= float(z @ P @ z + p @ z):
        return cand
    return z


def kkt_violation(
    H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray, p: FloatArray
) -> float:
    """Largest violation of the KKT conditions of ``max p'Hp + c'p`` on the box, relative.

    A check of a point, independent of the solver that produced it (zero at a KKT point).
    """
    grad = 2.0 * H @ p + c
    width = np.maximum(hi - lo, 1e-300)
    at_lo = p <= lo + 1e-9 * width
    at_hi = p >= hi - 1e-9 * width
    viol = np.where(at_lo & at_hi, 0.0, np.abs(grad))
    viol = np.where(at_lo & ~at_hi, np.maximum(grad, 0.0), viol)
    viol = np.where(at_hi & ~at_lo, np.maximum(-grad, 0.0), viol)
    scale = 1.0 + float(np.abs(c).max()) + float(np.abs(H).max()) * float(np.abs(p).max() + 1)
    return float(viol.max() / scale) if viol.size else 0.0
