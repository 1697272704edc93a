"""Benchmark of issue 22: dosctl against Gurobi, Xpress and SCIP on new instance families.

The families are those of :mod:`benchmarks.families` (problems the solver was not tuned for).

Protocol
--------
The instances are drawn from a base seed chosen at run time (``numpy.random.SeedSequence``
entropy, recorded in the table's ``seed`` column, so any row can be rebuilt) unless one is
given.  Every solver runs single-threaded on identical data, interleaved (one repeat of each
solver in turn, ``repeats`` rounds after one untimed warm-up call of ours), and the median
**CPU time** (``time.process_time``: the machine is shared, wall time is noisy) is kept;
Xpress and SCIP, references that are slow on some families, are timed in the first round
only (one solve, not a median), and SCIP is left out of the dense family.
dosctl solves box families with :func:`dosctl.boxqp.maximize_box_qp` and polytope readings
in the cumulative form :func:`dosctl.nonstationary_attack` uses; the peers get the original
variables with the reading's rows (how a user would write the problem).  Optimum values must
agree to ``1e-6`` relative (a peer stopped by the time limit only must not beat dosctl).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from dosctl.boxqp import maximize_box_qp

from ._peers import solve_box_qp_gurobi, solve_box_qp_xpress
from ._timing import run_interleaved
from .bench_attack import AGREE_RTOL, peer_status
from .families import FAMILIES, Instance

__all__ = ["FAMILY_COUNTS", "bench_families", "summarise_families"]

#: Instances per family in the benchmark group (fewer than issue 22's table: one run of the
#: group has to fit in minutes on two shared cores; the seeds are new at every run).  The
#: polytope family, the widest spread, has twice the others' share.
FAMILY_COUNTS = {"random_attack": 16, "polytope": 24, "paper_horizon_mean": 2, "dense": 4,
                 "small": 6}
#: Peers timed in the first round only: references, slow on some families (Xpress took 7.5 s
#: on a 126-variable attack QP Gurobi certified in 0.02 s; SCIP is slow on the polytopes).
ONCE = frozenset({"scip", "xpress"})
#: Peers left out of a family (SCIP is slow on dense box QPs, as in ``solver_dense``).
SKIP = {"dense": frozenset({"scip"})}

#: Required geometric mean of Gurobi / dosctl per family (polytope: 2) and worst ratio.
TARGET_GEOMEAN = {"polytope": 2.0}
TARGET_MIN_RATIO = 1.0 / 3.0

Solver = Callable[[Instance, float], tuple[float, dict[str, Any]]]


def _ours(inst: Instance, time_limit: float) -> tuple[float, dict[str, Any]]:
    if "L" in inst:
        from dosctl.attacks.nonstationary import _solve_cumulative

        res = _solve_cumulative(inst["H"], inst["c"], inst["L"], inst["U"], tol=1e-6,
                                max_nodes=100_000, time_limit=time_limit)
    else:
        res = maximize_box_qp(inst["H"], inst["c"], inst["lo"], inst["hi"],
                              time_limit=time_limit)
    return res.value, {"certified": res.certified, "nodes": res.nodes, "method": res.method}


def _rows(inst: Instance) -> tuple[Any, Any] | None:
    return (inst["A_ub"], inst["b_ub"]) if "A_ub" in inst else None


def _gurobi(inst: Instance, time_limit: float) -> tuple[float, dict[str, Any]]:
    _, val, info = solve_box_qp_gurobi(inst["H"], inst["c"], inst["lo"], inst["hi"],
                                       time_limit=time_limit, rows=_rows(inst))
    return val, {"nodes": info["nodes"]}


def _xpress(inst: Instance, time_limit: float) -> tuple[float, dict[str, Any]]:
    _, val, info = solve_box_qp_xpress(inst["H"], inst["c"], inst["lo"], inst["hi"],
                                       time_limit=time_limit, rows=_rows(inst))
    return val, {"nodes": info["nodes"]}


def _scip(inst: Instance, time_limit: float) -> tuple[float, dict[str, Any]]:
    from ._scip import solve_box_qp_scip

    _, val, info = solve_box_qp_scip(inst["H"], inst["c"], inst["lo"], inst["hi"],
                                     time_limit=time_limit, rows=_rows(inst))
    return val, {"nodes": info["nodes"]}


PEERS: dict[str, Solver] = {"gurobi": _gurobi, "xpress": _xpress, "scip": _scip}


def run_instance(inst: Instance, peers: Sequence[str], repeats: int,
                 time_limit: float) -> dict[str, Any]:
    """Median CPU time of dosctl and each peer over ``repeats`` interleaved rounds."""
    solvers: dict[str, Solver] = {"dosctl": _ours}
    solvers.update({p: PEERS[p] for p in peers})
    _ours(inst, time_limit)  # warm-up
    calls = {name: (lambda fn=fn: fn(inst, time_limit)) for name, fn in solvers.items()}
    return run_interleaved(calls, repeats, time_limit, AGREE_RTOL, clock=time.process_time,
                           once=ONCE)


def bench_families(
    families: Sequence[str] | None = None,
    *,
    counts: dict[str, int] | None = None,
    seed: int | None = None,
    peers: Sequence[str] | None = None,
    repeats: int = 3,
    time_limit: float = 60.0,
    verbose: bool = False,
) -> pd.DataFrame:
    """Time dosctl against the installed peers on freshly drawn instances of each family.

    Parameters
    ----------
    families : sequence of str, optional
        Names of :data:`benchmarks.families.FAMILIES` (default: all).
    counts : dict, optional
        Instances per family (default: the family's count).
    seed : int, optional
        Base seed (default: drawn at run time); instance ``k`` of family ``f`` is drawn from
        ``default_rng([seed, index of f, k])``.
    peers : sequence of str, optional
        Peers to compare (default: every installed one).
    repeats : int
        Interleaved rounds; the median CPU time is kept.
    time_limit : float
        Per-solve time limit in seconds.
    verbose : bool
        Print one line per instance.

    Returns
    -------
    pandas.DataFrame
        One row per instance: ``family``, ``seed``, ``index``, the family's spec columns,
        ``variables``, ``rows``, ``<solver>_s`` (median CPU seconds), ``ratio_<peer>``,
        ``certified``, ``agree`` (every peer within ``1e-6`` of dosctl, or below it when stopped
        by the time limit), ``none_better`` (no peer above dosctl's value by more than the
        tolerance: dosctl's certificate never contradicted), ``nodes``, ``method`` and notes.
    """
    names = list(FAMILIES) if families is None else list(families)
    base = int(np.random.SeedSequence().entropy) % (2**63) if seed is None else int(seed)  # type: ignore[arg-type]
    status = peer_status(tuple(PEERS) if peers is None else peers)
    use = [p for p, msg in status.items() if msg is None]
    rows = []
    for fam in names:
        gen, default = FAMILIES[fam]
        count = default if counts is None else counts.get(fam, default)
        fi = list(FAMILIES).index(fam)
        for k in range(count):
            inst = gen(np.random.default_rng([base, fi, k]))
            row: dict[str, Any] = {"family": fam, "seed": base, "index": k}
            row.update(inst["spec"])
            row["variables"] = int(inst["c"].shape[0])
            row["rows"] = int(inst["A_ub"].shape[0]) if "A_ub" in inst else 0
            row.update(run_instance(inst, [p for p in use if p not in SKIP.get(fam, ())],
                                    repeats, time_limit))
            if verbose:
                print({k2: (round(v, 4) if isinstance(v, float) else v)
                       for k2, v in row.items() if not k2.endswith("_value")}, flush=True)
            rows.append(row)
    return pd.DataFrame(rows)


def summarise_families(df: pd.DataFrame) -> pd.DataFrame:
    """Per family: min / median / geomean of every ``ratio_*`` column, and the targets."""
    ratio_cols = [c for c in df.columns if c.startswith("ratio_")]
    out = []
    for fam, g in df.groupby("family", sort=False):
        row: dict[str, Any] = {"family": fam, "instances": len(g),
                               "certified": int(g["certified"].sum()),
                               "agree": bool(g["agree"].all()),
                               "none_better": bool(g["none_better"].all()),
                               "dosctl_median_s": float(g["dosctl_s"].median())}
        for col in ratio_cols:
            v = g[col].dropna()
            if len(v):
                row[f"{col}_min"] = float(v.min())
                row[f"{col}_median"] = float(v.median())
                row[f"{col}_geomean"] = float(np.exp(np.log(v).mean()))
        if "ratio_gurobi_geomean" in row:
            row["target_met"] = bool(
                row["ratio_gurobi_geomean"] >= TARGET_GEOMEAN.get(str(fam), 1.0)
                and row["ratio_gurobi_min"] >= TARGET_MIN_RATIO
            )
        out.append(row)
    return pd.DataFrame(out)


if __name__ == "__main__":  # pragma: no cover - manual runs
    import sys

    fams = sys.argv[1:] or None
    df = bench_families(fams, repeats=1, verbose=True)
    print(summarise_families(df).to_string())
