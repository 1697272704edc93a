"""Reference solves of the box QP with SCIP (pyscipopt), for benchmarks and cross-checks.

pyscipopt is optional: install it with ``uv sync --extra bench``.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from dosctl._validate import FloatArray
from dosctl.boxqp._problem import _validate
from dosctl.errors import SolverError

__all__ = ["solve_box_qp_scip"]

_INSTALL = "pyscipopt is not installed; install the benchmark extra with `uv sync --extra bench`"


def _import_scip() -> Any:
    try:
        import pyscipopt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise SolverError(_INSTALL) from exc
    return pyscipopt


def solve_box_qp_scip(
    H: Any,
    c: Any,
    lo: Any,
    hi: Any,
    *,
    vertex: bool | None = None,
    time_limit: float = 60,
    rows: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, float, dict[str, float]]:
    """Maximise ``a'Ha + c'a`` over ``lo <= a <= hi`` with SCIP, modelled as a user would.

    Parameters
    ----------
    H, c, lo, hi : array_like
        The problem, as for :func:`dosctl.boxqp.maximize_box_qp` (``H`` is symmetrised).
    vertex : bool, optional
        Whether an optimum is known to be at a vertex.  True models ``a = lo + (hi - lo) z``
        with binary ``z``; False uses continuous ``a``.  None (default) decides from the
        diagonal: binary iff every ``H_ii >= 0``.
    time_limit : float, optional
        SCIP's time limit in seconds.
    rows : (A_ub, b_ub), optional
        Linear rows ``A_ub a <= b_ub`` (a polytope QP; the model is then continuous).

    Returns
    -------
    x : numpy.ndarray
        SCIP's best point.
    value : float
        ``f(x)`` recomputed from ``H`` and ``c``.
    time : dict
        ``{"scip": SCIP's own solving time, "wall": wall time of model building and solve,
        "nodes": number of nodes, "gap": SCIP's final relative gap}``.

    Raises
    ------
    SolverError
        If pyscipopt is missing or SCIP returns no solution.

    Notes
    -----
    The quadratic objective is written with an auxiliary variable ``t`` and the quadratic
    constraint ``t <= f(a)``, maximising ``t`` (SCIP takes nonlinear objectives this way).
    """
    scip = _import_scip()
    Hs, cv, lov, hiv = _validate(H, c, lo, hi)
    n = cv.shape[0]
    if rows is not None:
        vertex = False
    if vertex is None:
        vertex = bool(np.all(np.diag(Hs) >= 0.0))
    t0 = time.perf_counter()
    model = scip.Model()
    model.hideOutput()
    model.setParam("limits/time", float(time_limit))
    if vertex:
        z = [model.addVar(vtype="B", name=f"z{i}") for i in range(n)]
        a = [lov[i] + (hiv[i] - lov[i]) * z[i] for i in range(n)]
    else:
        a = [
            model.addVar(vtype="C", lb=float(lov[i]), ub=float(hiv[i]), name=f"a{i}")
            for i in range(n)
        ]
    t = model.addVar(vtype="C", lb=None, ub=None, name="t")
    iu, ju = np.triu_indices(n)
    terms = []
    for i, j in zip(iu.tolist(), ju.tolist(), strict=True):
        coef = float(Hs[i, j]) * (1.0 if i == j else 2.0)
        if coef != 0.0:
            terms.append(coef * a[i] * a[j])
    terms.extend(float(cv[i]) * a[i] for i in range(n) if cv[i] != 0.0)
    model.addCons(t <= scip.quicksum(terms), name="objective")
    if rows is not None:
        Ar, br = np.asarray(rows[0], dtype=float), np.asarray(rows[1], dtype=float)
        for r in range(Ar.shape[0]):
            nz = np.flatnonzero(Ar[r])
            model.addCons(scip.quicksum(float(Ar[r, j]) * a[j] for j in nz) <= float(br[r]))
    model.setObjective(t, "maximize")
    model.optimize()
    wall = time.perf_counter() - t0
    if model.getNSols() == 0:
        raise SolverError(f"SCIP found no solution (status {model.getStatus()})")
    sol = model.getBestSol()
    if vertex:
        zv = np.array([round(model.getSolVal(sol, v)) for v in z], dtype=float)
        x = lov + (hiv - lov) * zv
    else:
        x = np.clip(np.array([model.getSolVal(sol, v) for v in a], dtype=float), lov, hiv)
    value = float(x @ Hs @ x + cv @ x)
    info = {
        "scip": float(model.getSolvingTime()),
        "wall": wall,
        "nodes": float(model.getNNodes()),
        "gap": float(model.getGap()),
    }
    return x, value, info
