"""The public driver :func:`maximize_box_qp`: fast paths, then branch and bound."""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from .._validate import FloatArray, as_float, as_int
from ..errors import InputError
from ._problem import _normalise, _Normalised, _objective, _to_original, _validate
from .branch_and_bound import _Solver
from .concave import _concave_max, _fw_bound, _polish_face
from .enumeration import _enumerate_vertices, _enumeration_size
from .local_search import _local_search
from .result import BoxQPResult

__all__ = ["maximize_box_qp"]

#: Largest number of vertex coordinates solved by plain enumeration inside the solver (from 14
#: on the root of the branch-and-bound usually closes first: 2^14 vertices cost ~3 ms).
ENUM_VERTEX_MAX = 13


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
    offset: float = 0.0,
) -> BoxQPResult:
    x = _to_original(prob, lov, hiv, z)
    val = _objective(Hs, cv, x)
    # the bound was computed on the normalised problem; allow for the rounding of the change
    # of variables (relative 1e-13 of the terms involved)
    amax = max(1.0, float(np.max(np.abs(np.r_[lov, hiv])))) if lov.size else 1.0
    mag = float(np.abs(Hs).sum()) * amax**2 + float(np.abs(cv).sum()) * amax
    upper = max(upper_norm + prob.k0 + 1e-13 * mag, val) if math.isfinite(upper_norm) else math.inf
    gap = upper - val
    certified = bool(gap <= tol * max(1.0, abs(val + offset)))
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
    offset: float = 0.0,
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
        ``upper_bound - value <= tol * max(1, |value + offset|)``.
    max_nodes : int, optional
        Node limit of the branch-and-bound.
    time_limit : float, optional
        Wall-time limit in seconds (None: no limit).  When a limit stops the search the best
        point and a valid (open) bound are returned with ``certified=False``.
    method : str, optional
        ``"auto"`` (enumeration for small vertex problems, one convex QP for concave ones,
        branch and bound otherwise) or ``"branch-and-bound"`` to force the search.
    offset : float, optional
        A constant the caller adds to ``f`` (an attack's cost is its attack term plus a
        constant): the tolerance is relative to ``f + offset``, so that ``certified`` speaks
        of the number the caller reports.  It changes nothing else (``value`` and
        ``upper_bound`` are of ``f``).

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
    with _single_thread_blas():
        return _maximize(H, c, lo, hi, tol=tol, max_nodes=max_nodes, time_limit=time_limit,
                         method=method, offset=offset)


@contextlib.contextmanager
def _single_thread_blas() -> Iterator[None]:
    """Context limiting BLAS to one thread (restored on exit); inside one, a no-op.

    The solver's linear algebra is on small matrices, where BLAS threads only contend for the
    cores (on a loaded machine even a 1-D dot product slows down with them); the peers are
    compared single-threaded too.  Setting and restoring the limit costs about 0.1 ms, as much
    as a small solve: a caller that solves many problems (a closed loop's step) enters it once,
    and the solves inside do not enter it again.
    """
    global _CONTROLLER, _DEPTH
    if _DEPTH:
        yield
        return
    if _CONTROLLER is None:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    with _CONTROLLER.limit(limits=1, user_api="blas"):
        _DEPTH += 1
        try:
            yield
        finally:
            _DEPTH -= 1


_CONTROLLER: Any = None
#: How many :func:`_single_thread_blas` contexts are open (only the outermost sets the limit).
_DEPTH = 0


def _maximize(
    H: Any,
    c: Any,
    lo: Any,
    hi: Any,
    *,
    tol: float,
    max_nodes: int,
    time_limit: float | None,
    method: str,
    offset: float,
) -> BoxQPResult:
    """:func:`maximize_box_qp` without the thread limit."""
    t0 = time.perf_counter()
    Hs, cv, lov, hiv = _validate(H, c, lo, hi)
    # the same checks as maximize_polytope_qp's
    tol_f = as_float("tol", tol, minimum=0.0)
    max_nodes = as_int("max_nodes", max_nodes, minimum=1)
    if time_limit is not None:
        time_limit = as_float("time_limit", time_limit, minimum=0.0, strict_minimum=True)
    offset = as_float("offset", offset)
    if method not in ("auto", "branch-and-bound"):
        raise InputError(f"method must be 'auto' or 'branch-and-bound'; found {method!r}")
    auto = method == "auto"
    prob = _normalise(Hs, cv, lov, hiv)
    n = prob.q.shape[0]
    v, s = _enumeration_size(prob.vertex)
    if n == 0:
        return _finish(Hs, cv, lov, hiv, prob, np.zeros(0), 0.0, tol=tol_f, nodes=1, t0=t0,
                       method="enumeration", offset=offset)
    if auto and s == 0 and v <= ENUM_VERTEX_MAX:
        z, val = _enumerate_vertices(prob.Q, prob.q)
        return _finish(Hs, cv, lov, hiv, prob, z, val, tol=tol_f, nodes=1, t0=t0,
                       method="enumeration", offset=offset)
    # concave problem: the (vertex-form) quadratic is negative semidefinite
    qmax = max(1.0, float(np.max(np.abs(prob.Q))))
    # a negative semidefinite matrix with a zero diagonal entry has a zero row: a vertex
    # coordinate (zero diagonal in vertex form) with any coupling rules concavity out cheaply
    coupled = np.any(np.abs(prob.Q[prob.vertex]) > 1e-12 * qmax) if v > 0 else False
    lam = math.inf if coupled else float(np.linalg.eigvalsh(prob.Q).max())
    if auto and lam <= 1e-12 * qmax:
        lw, up = np.zeros(n), np.ones(n)
        ub, z = _concave_max(prob.Q, prob.q, lw, up)
        # an exact solve on proxqp's face sharpens both the point and the Frank-Wolfe bound
        z = _polish_face(prob.Q, prob.q, lw, up, z)
        ub = min(ub, _fw_bound(prob.Q, prob.q, lw, up, z, max(lam, 0.0) + 1e-14 * n * qmax))
        z, _ = _local_search(prob.Q, prob.q, prob.vertex, z) if v > 0 else (z, 0.0)
        res = _finish(Hs, cv, lov, hiv, prob, z, ub, tol=tol_f, nodes=1, t0=t0,
                      method="concave-qp", offset=offset)
        if res.certified:
            return res
    solver = _Solver(prob, tol_f, max_nodes, time_limit, t0, offset=offset)
    upper, _finished = solver.run()
    return _finish(Hs, cv, lov, hiv, prob, solver.best_z, upper, tol=tol_f,
                   nodes=solver.nodes, t0=t0, method="branch-and-bound", offset=offset)
