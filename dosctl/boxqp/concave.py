"""The one place proxqp is called: concave (convex-minimisation) box QPs, with a safe bound."""

from __future__ import annotations

import warnings

import numpy as np

from .._validate import FloatArray
from ..errors import SolverError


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
    z = np.clip(np.asarray(z, dtype=float), lw, up)
    return _fw_bound(P, p, lw, up, z, curv), z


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
