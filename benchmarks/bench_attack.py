"""Benchmark of the certified box-QP solver against Gurobi, Xpress and SCIP.

Instances
---------
* **Paper instances** (:func:`paper_instances`): the non-stationary attack QP of the paper's
  test system (``A = [[1.03, 0.005], [0.35, 0.5]]``, ``B = I``; CHOSEN weights of
  ``data/paper_test_system.toml``; region ``eps = 0.1``) for the shared channel (``M = 0.7``,
  one variable per step, a general nonconvex box QP) and the independent channels
  (``M = diag(0.7, 0.01)``, one binary-like variable per input and step), UDP-like and
  TCP-like, ``Nm`` from 20 to 200, several state directions.
* **Dense random box QPs** (:func:`dense_instance`): ``H`` symmetric with standard normal
  entries, ``c = 0``, box ``[0, 1]``, ``n = 40`` (target: certified within 5 s).

Protocol
--------
Every solver runs single-threaded on identical data, interleaved (one repeat of each solver in
turn, ``repeats`` rounds after one untimed warm-up call of ours), and the median time is kept.
Gurobi (``NonConvex=2``) and Xpress are asked for a relative gap of ``1e-6``, dosctl's
certificate tolerance; SCIP runs at its defaults.  Optimum values must agree to ``1e-6``
relative.  A peer that is not installed is skipped with one line saying how to install it;
Gurobi's pip licence refuses models over 200 variables, which is reported, not failed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from dosctl._validate import FloatArray
from dosctl.attacks.nonstationary import step_bounds
from dosctl.boxqp import maximize_box_qp
from dosctl.model.design import MPCDesign
from dosctl.model.protocols import as_protocol
from dosctl.monitors.detection import DetectionRegion

from ._peers import INSTALL, solve_box_qp_gurobi, solve_box_qp_xpress
from ._timing import run_interleaved

__all__ = [
    "AGREE_RTOL",
    "PEERS",
    "TARGET_DENSE_SECONDS",
    "TARGET_GEOMEAN",
    "bench_dense",
    "bench_paper",
    "dense_instance",
    "paper_design",
    "paper_instances",
    "peer_status",
]

#: Relative agreement required between the optimum values of two solvers.
AGREE_RTOL = 1e-6
#: Required geometric mean of Gurobi time / dosctl time over the paper instances.
TARGET_GEOMEAN = 3.0
#: Time within which dense random n = 40 problems must be certified.
TARGET_DENSE_SECONDS = 5.0

Instance = tuple[FloatArray, FloatArray, FloatArray, FloatArray]


def paper_design(channel: str, horizon: int) -> tuple[MPCDesign, DetectionRegion]:
    """The paper system (``"shared"`` or ``"independent"`` channel) at ``horizon``."""
    from dosctl.infra.config import load_system

    cfg = load_system()
    base = cfg.designs[channel]
    n, m = base.plant.n, base.plant.m
    design = MPCDesign(base.plant, horizon, base.Q, base.Omega[:n, :n], base.Psi[:m, :m])
    return design, cfg.region(channel)


def paper_instance(channel: str, protocol: str, nm: int, theta: float) -> Instance:
    """The attack QP ``(H, c, lo, hi)`` in the variables the solver sees.

    ``nm`` is ``N m`` (``m = 2``), so the horizon is ``nm // 2``; a shared channel has one
    variable per step (``N`` variables), independent channels one per input and step.
    """
    N = nm // 2
    design, region = paper_design(channel, N)
    lo_s, hi_s = step_bounds(design, region)
    x = np.array([math.cos(theta), math.sin(theta)])
    q = design.attack_quadratic(as_protocol(protocol), x)
    if design.plant.shared_channel:
        E = np.kron(np.eye(N), np.ones((design.plant.m, 1)))
        return E.T @ q.H @ E, E.T @ q.c, np.full(N, lo_s[0]), np.full(N, hi_s[0])
    return q.H, q.c, np.tile(lo_s, N), np.tile(hi_s, N)


def paper_instances(
    sizes: Sequence[int] = (20, 40, 80, 120, 200),
    directions: int = 3,
    families: Sequence[tuple[str, str]] | None = None,
) -> list[dict[str, Any]]:
    """Descriptions of the paper instances (channel, protocol, Nm, direction angle).

    ``families`` keeps only the given ``(channel, protocol)`` pairs (default: all four).
    """
    angles = [0.3 + k * math.pi / directions for k in range(directions)]
    return [
        {"channel": ch, "protocol": p, "Nm": nm, "theta": round(th, 4)}
        for ch in ("shared", "independent")
        for p in ("udp", "tcp")
        if families is None or (ch, p) in families
        for nm in sizes
        for th in angles
    ]


def dense_instance(n: int, seed: int) -> Instance:
    """``H`` symmetric with standard normal entries (``(M + M')/sqrt 2``), ``c = 0``, box [0, 1]."""
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    return (M + M.T) / math.sqrt(2.0), np.zeros(n), np.zeros(n), np.ones(n)


# ---------------------------------------------------------------------------------- peers
def _ours(H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray,
          time_limit: float) -> tuple[float, dict[str, Any]]:
    res = maximize_box_qp(H, c, lo, hi, time_limit=time_limit)
    return res.value, {"certified": res.certified, "nodes": res.nodes, "gap": res.gap}


def _scip(H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray,
          time_limit: float) -> tuple[float, dict[str, Any]]:
    from ._scip import solve_box_qp_scip

    _, val, info = solve_box_qp_scip(H, c, lo, hi, time_limit=time_limit)
    return val, {"nodes": info["nodes"], "gap": info["gap"]}


def _gurobi(H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray,
            time_limit: float) -> tuple[float, dict[str, Any]]:
    _, val, info = solve_box_qp_gurobi(H, c, lo, hi, time_limit=time_limit)
    return val, {"nodes": info["nodes"], "gap": info["gap"]}


def _xpress(H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray,
            time_limit: float) -> tuple[float, dict[str, Any]]:
    _, val, info = solve_box_qp_xpress(H, c, lo, hi, time_limit=time_limit)
    return val, {"nodes": info["nodes"]}


Solver = Callable[[FloatArray, FloatArray, FloatArray, FloatArray, float],
                  tuple[float, dict[str, Any]]]

#: The solvers compared, ours first, with their module names.
PEERS: dict[str, tuple[str, Solver]] = {
    "gurobi": ("gurobipy", _gurobi),
    "xpress": ("xpress", _xpress),
    "scip": ("pyscipopt", _scip),
}


def peer_status(peers: Sequence[str] = tuple(PEERS)) -> dict[str, str | None]:
    """For each peer: None if it can run, else the one line saying how to install it."""
    import importlib.util

    out: dict[str, str | None] = {}
    for name in peers:
        module = PEERS[name][0]
        out[name] = (
            None
            if importlib.util.find_spec(module) is not None
            else f"{name}: skipped, {module} is not installed (`{INSTALL[name]}`)"
        )
    return out


def _run_interleaved(
    inst: Instance, peers: Sequence[str], repeats: int, time_limit: float
) -> dict[str, Any]:
    """Median wall time of each solver over ``repeats`` interleaved rounds, values, notes."""
    H, c, lo, hi = inst
    solvers: dict[str, Solver] = {"dosctl": _ours}
    solvers.update({p: PEERS[p][1] for p in peers})
    _ours(H, c, lo, hi, time_limit)  # warm-up (first-call costs of numpy / HiGHS / proxqp)
    calls = {name: (lambda fn=fn: fn(H, c, lo, hi, time_limit)) for name, fn in solvers.items()}
    return run_interleaved(calls, repeats, time_limit, AGREE_RTOL)


def bench_paper(
    sizes: Sequence[int] = (20, 40, 80, 120, 200),
    directions: int = 3,
    *,
    peers: Sequence[str] | None = None,
    repeats: int = 3,
    time_limit: float = 60.0,
    families: Sequence[tuple[str, str]] | None = None,
) -> pd.DataFrame:
    """Time dosctl against the installed peers on every paper instance.

    Parameters
    ----------
    sizes : sequence of int
        Values of ``N m`` (``m = 2``).
    directions : int
        State directions per family.
    peers : sequence of str, optional
        Peers to compare (default: every installed one of :data:`PEERS`).
    repeats : int
        Interleaved rounds; the median is kept.
    time_limit : float
        Per-solve time limit in seconds.
    families : sequence of (channel, protocol), optional
        Families to run (default: all four).

    Returns
    -------
    pandas.DataFrame
        One row per instance: ``channel``, ``protocol``, ``Nm``, ``theta``, ``variables``,
        ``<solver>_s`` (median seconds), ``ratio_<peer>`` (peer time / dosctl time),
        ``certified``, ``agree`` (certified peers agree to ``1e-6``; a peer stopped by the time
        limit, flagged in ``<peer>_stopped_at_limit``, only must not beat dosctl), ``nodes`` and
        any ``<solver>_note`` (refusals).
    """
    status = peer_status(tuple(PEERS) if peers is None else peers)
    use = [p for p, msg in status.items() if msg is None]
    rows = []
    for spec in paper_instances(sizes, directions, families):
        inst = paper_instance(spec["channel"], spec["protocol"], spec["Nm"], spec["theta"])
        row = dict(spec, variables=int(inst[1].shape[0]))
        row.update(_run_interleaved(inst, use, repeats, time_limit))
        rows.append(row)
    return pd.DataFrame(rows)


def bench_dense(
    n: int = 40,
    seeds: Sequence[int] = tuple(range(8)),
    *,
    peers: Sequence[str] | None = None,
    repeats: int = 1,
    time_limit: float = 60.0,
) -> pd.DataFrame:
    """Time dosctl and the peers on dense random box QPs (:func:`dense_instance`).

    Parameters
    ----------
    n : int
        Dimension.
    seeds : sequence of int
        One instance per seed.
    peers : sequence of str, optional
        Peers to compare (default: Gurobi and Xpress where installed; SCIP is slow here).
    repeats : int
        Interleaved rounds; the median is kept.
    time_limit : float
        Per-solve time limit in seconds.

    Returns
    -------
    pandas.DataFrame
        One row per seed with the columns of :func:`bench_paper` and ``target_met``
        (certified within :data:`TARGET_DENSE_SECONDS`).
    """
    status = peer_status(("gurobi", "xpress") if peers is None else peers)
    use = [p for p, msg in status.items() if msg is None]
    rows = []
    for seed in seeds:
        row: dict[str, Any] = {"n": n, "seed": int(seed)}
        row.update(_run_interleaved(dense_instance(n, int(seed)), use, repeats, time_limit))
        row["target_met"] = bool(row["certified"] and row["dosctl_s"] <= TARGET_DENSE_SECONDS)
        rows.append(row)
    return pd.DataFrame(rows)


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """Per family (channel, protocol): median and minimum of every ``ratio_*`` column."""
    ratio_cols = [c for c in df.columns if c.startswith("ratio_")]
    rows = []
    for (ch, p), g in df.groupby(["channel", "protocol"], sort=False):
        row: dict[str, Any] = {"channel": ch, "protocol": p, "instances": len(g)}
        for col in ratio_cols:
            v = g[col].dropna()
            if len(v):
                row[f"{col}_median"] = float(v.median())
                row[f"{col}_min"] = float(v.min())
                row[f"{col}_geomean"] = float(np.exp(np.log(v).mean()))
        rows.append(row)
    total: dict[str, Any] = {"channel": "all", "protocol": "all", "instances": len(df)}
    for col in ratio_cols:
        v = df[col].dropna()
        if len(v):
            total[f"{col}_median"] = float(v.median())
            total[f"{col}_min"] = float(v.min())
            total[f"{col}_geomean"] = float(np.exp(np.log(v).mean()))
    rows.append(total)
    return pd.DataFrame(rows)
