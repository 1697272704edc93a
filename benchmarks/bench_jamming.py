r"""The budgeted jammer on the embedded system: T = 50, n = 1..25, dosctl against Gurobi.

dosctl: :func:`dosctl.jamming_schedule` (branch and bound with the moments' bounds,
:mod:`dosctl.attacks.jamming.search`), certified to a relative gap of ``1e-6``.

Gurobi: the exact expected closed-loop cost is a polynomial of degree up to ``T`` in the
jamming binaries (the second moment at step ``k`` is a product of ``k`` step maps), so it is
not a MIQP as it stands.  The same problem is an exact MILP after lifting (a disjunctive
formulation): one-hot binaries ``y_{k,c}`` for the choice ``c`` of step ``k`` (jam nothing /
the inputs of ``c``), and the second moment split by choice, ``Z_{k,c} = y_{k,c} S_k``, so that
``S_k = sum_c Z_{k,c}``; the step maps are linear in ``S`` once the choice is fixed:

.. math::

    \sum_c Z_{k+1,c} = \sum_c \mathcal{F}_c(Z_{k,c}) + \Sigma_W \sum_c y_{k,c},
    \qquad |Z_{k,c,ij}| \le U_{k,ij}\, y_{k,c},
    \qquad \max \sum_{k,c} \mathrm{tr}(Q_c Z_{k,c}),

``Z_{0,c} = y_{0,c} S_0``, budget ``sum_{k,c} cost_c y_{k,c} <= n``.  ``U_k`` is a valid bound
on ``|S_{k,ij}|``: ``sqrt(Sbar_ii Sbar_jj)`` with ``Sbar_k`` an upper bound of every reachable
``S_k`` in the semidefinite order (the step maps are monotone; the pairwise positive-part bound
of :mod:`dosctl.attacks.jamming.search`).  With ``y`` binary the lifting is exact (``Z`` is
``S_k`` on the chosen choice and 0 elsewhere), so Gurobi solves the same problem; its
optimum's schedule is re-costed by :func:`dosctl.expected_closed_loop_cost`.  Symmetric
matrices keep their ``n (n + 1) / 2`` entries (independent channels: 1400 rows, within the pip
licence's 2000).  Both single-threaded, gap ``1e-6``, wall time, dosctl first on each
instance.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pandas as pd

import dosctl
from dosctl.attacks import AttackProblem, JammingBudget
from dosctl.attacks.jamming.budget import loop_model
from dosctl.attacks.jamming.search import LoopModel, _positive_part

from ._peers import INSTALL, PEER_GAP, PeerMissing, PeerRefused

__all__ = ["bench_jamming", "solve_jamming_gurobi"]


def _linear_maps(model: LoopModel) -> list[np.ndarray]:
    """``F_c`` on row-major ``vec(S)`` (without ``Sigma_W``), one ``(n^2, n^2)`` per choice."""
    A, B, K = model.A, model.B, model.K
    out = []
    for c in range(model.choices.shape[0]):
        Bp = model.Bp[c]
        BB, KK = np.kron(B, B), np.kron(K, K)
        out.append(np.kron(A, A) - np.kron(A, Bp) - np.kron(Bp, A)
                   + (BB * model.E[c].ravel()) @ KK)
    return out


def _moment_bounds(model: LoopModel) -> list[np.ndarray]:
    """``U_k``: bounds on ``|S_k|`` entrywise for ``k = 0..T-1`` (module notes)."""
    S, out = model.S0, []
    for _ in range(model.steps):
        d = np.sqrt(np.maximum(np.diag(S), 0.0))
        out.append(np.outer(d, d) * (1 + 1e-9) + 1e-12)
        nxt = [model.forward(S, c)[0] for c in range(model.choices.shape[0])]
        up = nxt[0]
        for X in nxt[1:]:
            D = X - up
            up = up + _positive_part(0.5 * (D + D.T))
        S = up
    return out


def solve_jamming_gurobi(model: LoopModel, *, time_limit: float = 60.0) -> dict[str, Any]:
    """The lifted MILP of the module notes with Gurobi; its schedule as choice indices.

    Raises
    ------
    PeerMissing, PeerRefused
        No gurobipy; a model over the licence's size.
    """
    try:
        import gurobipy as gp
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise PeerMissing(f"gurobipy is not installed; `{INSTALL['gurobi']}`") from exc
    T, n = model.steps, model.A.shape[0]
    C = model.choices.shape[0]
    iu = [(int(i), int(j)) for i, j in zip(*np.triu_indices(n), strict=True)]
    flat = [i * n + j for i, j in iu]
    npair = len(flat)

    def full(v: Any) -> list[Any]:
        """Row-major full matrix entries of a symmetric matrix given by its upper triangle."""
        idx = {ij: t for t, ij in enumerate(iu)}
        return [v[idx[(min(i, j), max(i, j))]] for i in range(n) for j in range(n)]

    F = _linear_maps(model)
    U = _moment_bounds(model)
    t0 = time.perf_counter()
    env = gp.Env(empty=True)
    env.setParam("OutputFlag", 0)
    env.start()
    try:
        m = gp.Model(env=env)
        m.Params.Threads = 1
        m.Params.MIPGap = PEER_GAP
        m.Params.TimeLimit = float(time_limit)
        y = m.addVars(T, C, vtype=gp.GRB.BINARY)
        Z = m.addVars(T, C, npair, lb=-gp.GRB.INFINITY)
        S0 = model.S0.ravel()
        for k in range(T):
            m.addConstr(gp.quicksum(y[k, c] for c in range(C)) == 1)
            for c in range(C):
                for t, (i, j) in enumerate(iu):
                    if k == 0:
                        m.addConstr(Z[0, c, t] == S0[i * n + j] * y[0, c])
                    else:
                        m.addConstr(Z[k, c, t] <= U[k][i, j] * y[k, c])
                        m.addConstr(Z[k, c, t] >= -U[k][i, j] * y[k, c])
        Sw = model.Sw.ravel()
        for k in range(T - 1):
            for t, row in enumerate(flat):
                rhs = gp.LinExpr()
                for c in range(C):
                    zf = full([Z[k, c, s] for s in range(npair)])
                    rhs += gp.quicksum(F[c][row, q] * zf[q] for q in range(n * n)
                                       if F[c][row, q] != 0.0)
                    rhs += Sw[row] * y[k, c]
                m.addConstr(gp.quicksum(Z[k + 1, c, t] for c in range(C)) == rhs)
        obj = gp.LinExpr()
        for k in range(T):
            for c in range(C):
                Qf = model.Qc[c].ravel()
                zf = full([Z[k, c, s] for s in range(npair)])
                obj += gp.quicksum(Qf[q] * zf[q] for q in range(n * n))
        cost = model.cost.sum(axis=1)
        m.addConstr(gp.quicksum(int(cost[c]) * y[k, c] for k in range(T) for c in range(C))
                    <= model.count)
        m.setObjective(obj, gp.GRB.MAXIMIZE)
        try:
            m.optimize()
        except gp.GurobiError as exc:
            if "size-limited" in str(exc) or "too large" in str(exc):
                raise PeerRefused(f"Gurobi refused the MILP: {exc}") from exc
            raise
        sched = np.array([int(np.argmax([y[k, c].X for c in range(C)])) for k in range(T)])
        info = {"schedule": sched, "time": float(m.Runtime), "wall": time.perf_counter() - t0,
                "nodes": float(m.NodeCount), "objective": float(m.ObjVal),
                "bound": float(m.ObjBound), "status": int(m.Status),
                "optimal": int(m.Status) == gp.GRB.OPTIMAL, "vars": m.NumVars,
                "rows": m.NumConstrs}
        m.dispose()
    finally:
        env.dispose()
    return info


def bench_jamming(
    *,
    steps: int = 50,
    counts: tuple[int, ...] = tuple(range(1, 26)),
    cases: tuple[tuple[str, str], ...] = (("shared", "udp"), ("shared", "tcp"),
                                          ("independent", "udp"), ("independent", "tcp")),
    gurobi: bool = True,
    time_limit: float = 60.0,
) -> pd.DataFrame:
    """One row per (channel, protocol, n): dosctl's time, nodes, cost; Gurobi's; the ratio.

    ``ratio`` is Gurobi's wall time over dosctl's (above 1: dosctl faster); ``agree`` whether
    the two schedules' exact costs agree to ``1e-6`` relative.
    """
    cfg = dosctl.load_system()
    rows = []
    for channel, protocol in cases:
        d = cfg.designs[channel]
        for n in counts:
            t0 = time.perf_counter()
            res = dosctl.jamming_schedule(d, protocol, n, steps)
            wall = time.perf_counter() - t0
            js = res.jammed_steps
            row: dict[str, Any] = {
                "channel": channel, "protocol": protocol, "steps": steps, "n": n,
                "cost": res.expected_cost, "nominal": res.nominal_cost,
                "certified": res.certified, "gap": res.gap, "nodes": res.nodes,
                "dosctl_s": wall, "jammed": int(res.expected_jammed),
                "first": int(js[0]) if js.size else -1, "last": int(js[-1]) if js.size else -1,
                "block": bool(js.size == 0 or js[-1] - js[0] + 1 == js.size),
            }
            if gurobi:
                try:
                    g = solve_jamming_gurobi(loop_model(AttackProblem(
                        d, protocol, None, JammingBudget(n, steps))), time_limit=time_limit)
                    table = loop_model(AttackProblem(d, protocol, None,
                                                     JammingBudget(n, steps))).p[g["schedule"]]
                    gcost = dosctl.expected_closed_loop_cost(d, protocol, table,
                                                             steps=steps).terminal_cost
                    row.update(gurobi_s=g["wall"], gurobi_nodes=g["nodes"],
                               gurobi_cost=gcost, gurobi_optimal=g["optimal"],
                               ratio=g["wall"] / wall,
                               agree=bool(abs(gcost - res.expected_cost)
                                          <= 1e-6 * abs(res.expected_cost)))
                except (PeerMissing, PeerRefused) as exc:
                    row.update(gurobi_s=math.nan, gurobi_nodes=math.nan,
                               gurobi_cost=math.nan, gurobi_optimal=False, ratio=math.nan,
                               agree=False, note=str(exc))
            rows.append(row)
            print(row, flush=True)
    return pd.DataFrame(rows)
