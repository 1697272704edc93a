"""Optional peer solvers for the box QP (Gurobi, Xpress), modelled as a user would.

Each peer maximises ``a'Ha + c'a`` over ``lo <= a <= hi`` single-threaded at a relative gap of
``1e-6`` (dosctl's certificate tolerance) and returns its point, the objective recomputed by
our own arithmetic, and its own solving time.  A missing package raises :class:`PeerMissing`
with the install command; a licence refusal (Gurobi's pip licence: at most 200 variables)
raises :class:`PeerRefused`.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np

from dosctl._validate import FloatArray
from dosctl.boxqp._problem import _validate
from dosctl.errors import SolverError

__all__ = ["INSTALL", "PeerMissing", "PeerRefused", "solve_box_qp_gurobi", "solve_box_qp_xpress"]

#: How to install each optional peer.
INSTALL = {
    "scip": "uv sync --extra bench",
    "gurobi": "uv sync --extra gurobi",
    "xpress": "uv sync --extra xpress",
}

#: Relative optimality gap asked of every peer (dosctl certifies to the same tolerance).
PEER_GAP = 1e-6


class PeerMissing(SolverError):
    """The peer's Python package is not installed."""


class PeerRefused(SolverError):
    """The peer refused the instance (licence size limit)."""


def _prepare(
    H: Any, c: Any, lo: Any, hi: Any, vertex: bool | None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, bool]:
    Hs, cv, lov, hiv = _validate(H, c, lo, hi)
    if vertex is None:
        vertex = bool(np.all(np.diag(Hs) >= 0.0))
    return Hs, cv, lov, hiv, vertex


def _point(z: FloatArray, lov: FloatArray, hiv: FloatArray, vertex: bool) -> FloatArray:
    if vertex:
        return lov + (hiv - lov) * np.round(np.clip(z, 0.0, 1.0))
    return np.clip(z, lov, hiv)


def solve_box_qp_gurobi(
    H: Any, c: Any, lo: Any, hi: Any, *, vertex: bool | None = None, time_limit: float = 60.0,
    rows: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, float, dict[str, float]]:
    """Maximise the box QP with Gurobi (``NonConvex=2``, ``Threads=1``, ``MIPGap=1e-6``).

    Parameters
    ----------
    H, c, lo, hi : array_like
        The problem, as for :func:`dosctl.boxqp.maximize_box_qp`.
    vertex : bool, optional
        Binary model ``a = lo + (hi - lo) z`` (True) or continuous ``a`` (False); None decides
        from the diagonal (binary iff every ``H_ii >= 0``).
    time_limit : float, optional
        Gurobi's time limit in seconds.
    rows : (A_ub, b_ub), optional
        Linear rows ``A_ub a <= b_ub`` (a polytope QP; the model is then continuous).

    Returns
    -------
    x, value, info
        Gurobi's point (clipped / rounded into the box), ``f(x)`` by our arithmetic, and
        ``{"time": Gurobi's Runtime, "wall": build and solve, "nodes": ..., "gap": ...}``.

    Raises
    ------
    PeerMissing, PeerRefused, SolverError
        No gurobipy; a model over the licence's size; no solution.
    """
    try:
        import gurobipy as gp
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise PeerMissing(f"gurobipy is not installed; `{INSTALL['gurobi']}`") from exc
    Hs, cv, lov, hiv, vertex = _prepare(H, c, lo, hi, False if rows is not None else vertex)
    n = cv.shape[0]
    t0 = time.perf_counter()
    env = gp.Env(empty=True)
    env.setParam("OutputFlag", 0)
    env.start()
    try:
        model = gp.Model(env=env)
        model.Params.Threads = 1
        model.Params.NonConvex = 2
        model.Params.MIPGap = PEER_GAP
        model.Params.TimeLimit = float(time_limit)
        if vertex:
            z = model.addMVar(n, vtype=gp.GRB.BINARY)
            w = hiv - lov
            Hz = w[:, None] * Hs * w[None, :]
            cz = w * (2.0 * Hs @ lov + cv)
            model.setObjective(z @ Hz @ z + cz @ z + float(lov @ Hs @ lov + cv @ lov),
                               gp.GRB.MAXIMIZE)
        else:
            z = model.addMVar(n, lb=lov, ub=hiv)
            model.setObjective(z @ Hs @ z + cv @ z, gp.GRB.MAXIMIZE)
            if rows is not None:
                model.addConstr(np.asarray(rows[0], dtype=float) @ z
                                <= np.asarray(rows[1], dtype=float))
        try:
            model.optimize()
        except gp.GurobiError as exc:
            if "size-limited" in str(exc) or "too large" in str(exc):
                raise PeerRefused(f"Gurobi refused n = {n}: {exc}") from exc
            raise SolverError(f"Gurobi failed: {exc}") from exc
        if model.SolCount == 0:
            raise SolverError(f"Gurobi found no solution (status {model.Status})")
        zv = np.asarray(z.X, dtype=float)
        info = {
            "time": float(model.Runtime),
            "wall": time.perf_counter() - t0,
            "nodes": float(model.NodeCount),
            "gap": float(model.MIPGap),
        }
        model.dispose()
    finally:
        env.dispose()
    x = _point(zv, lov, hiv, vertex) if vertex else np.clip(zv, lov, hiv)
    return x, float(x @ Hs @ x + cv @ x), info


def solve_box_qp_xpress(
    H: Any, c: Any, lo: Any, hi: Any, *, vertex: bool | None = None, time_limit: float = 60.0,
    rows: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, float, dict[str, float]]:
    """Maximise the box QP with FICO Xpress (global nonconvex solve, one thread, gap 1e-6).

    Parameters
    ----------
    H, c, lo, hi : array_like
        The problem, as for :func:`dosctl.boxqp.maximize_box_qp`.
    vertex : bool, optional
        Binary or continuous model, as for :func:`solve_box_qp_gurobi`.
    time_limit : float, optional
        Time limit in seconds.
    rows : (A_ub, b_ub), optional
        Linear rows, as for :func:`solve_box_qp_gurobi`.

    Returns
    -------
    x, value, info
        As for :func:`solve_box_qp_gurobi`.

    Raises
    ------
    PeerMissing, PeerRefused, SolverError
        No xpress package; a model over the community licence; no solution.
    """
    try:
        import xpress as xp
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise PeerMissing(f"xpress is not installed; `{INSTALL['xpress']}`") from exc
    Hs, cv, lov, hiv, vertex = _prepare(H, c, lo, hi, False if rows is not None else vertex)
    n = cv.shape[0]
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the community-licence notice
        p = xp.problem()
    p.setControl({"outputlog": 0, "threads": 1, "miprelstop": PEER_GAP, "timelimit":
                  float(time_limit)})
    try:
        p.setControl("nlpsolver", 2)  # global solver (ignored by older versions)
    except Exception:  # pragma: no cover - control names differ across versions
        pass
    Q: FloatArray = Hs
    q: FloatArray = cv
    const = 0.0
    if vertex:
        w = hiv - lov
        Q = np.asarray(w[:, None] * Hs * w[None, :], dtype=float)
        q = np.asarray(w * (2.0 * Hs @ lov + cv), dtype=float)
        const = float(lov @ Hs @ lov + cv @ lov)
        xs = [p.addVariable(vartype=xp.binary) for _ in range(n)]
    else:
        xs = [p.addVariable(lb=float(lov[i]), ub=float(hiv[i])) for i in range(n)]
    iu, ju = np.triu_indices(n)
    terms = [float(q[i]) * xs[i] for i in range(n) if q[i] != 0.0]
    for i, j in zip(iu.tolist(), ju.tolist(), strict=True):
        coef = float(Q[i, j]) * (1.0 if i == j else 2.0)
        if coef != 0.0:
            terms.append(coef * xs[i] * xs[j])
    p.setObjective(xp.Sum(terms) + const, sense=xp.maximize)  # type: ignore[attr-defined]
    if rows is not None:
        Ar, br = np.asarray(rows[0], dtype=float), np.asarray(rows[1], dtype=float)
        for r in range(Ar.shape[0]):
            nz = np.flatnonzero(Ar[r])
            p.addConstraint(xp.Sum(float(Ar[r, j]) * xs[j] for j in nz)
                            <= float(br[r]))
    try:
        p.optimize()
    except Exception as exc:
        msg = str(exc)
        if "licen" in msg.lower() or "too large" in msg.lower():
            raise PeerRefused(f"Xpress refused n = {n}: {msg}") from exc
        raise SolverError(f"Xpress failed: {msg}") from exc
    wall = time.perf_counter() - t0
    try:
        zv = np.asarray(p.getSolution(xs), dtype=float)
    except Exception as exc:
        raise SolverError(f"Xpress found no solution: {exc}") from exc
    attrs = p.attributes
    info = {
        "time": float(getattr(attrs, "time", wall)),
        "wall": wall,
        "nodes": float(getattr(attrs, "nodes", 0)),
        "gap": float("nan"),
    }
    x = _point(zv, lov, hiv, vertex)
    return x, float(x @ Hs @ x + cv @ x), info
