"""Every benchmark, each as ratios against a baseline timed in the same run."""

from __future__ import annotations

import importlib.util

import pandas as pd

__all__ = ["run_benchmarks"]


def run_benchmarks(*, quick: bool = False) -> dict[str, pd.DataFrame]:
    """Run the benchmarks and return one table per benchmark.

    Parameters
    ----------
    quick : bool
        Smaller instances and fewer repeats (for a smoke run).

    Returns
    -------
    dict of DataFrame
        ``nonstationary solver`` (ours vs exhaustive enumeration vs SCIP on identical
        instances, optimum checked equal; SCIP only with the ``bench`` extra),
        ``monte carlo`` (vectorised vs per-realisation loop; exact moments vs Monte Carlo) and
        ``sweep`` (points per second with 1 and 2 workers).
    """
    from .bench_attack import bench_nonstationary
    from .bench_closedloop import bench_simulation

    has_scip = importlib.util.find_spec("pyscipopt") is not None
    tables = {
        "nonstationary solver": bench_nonstationary(
            horizons=(10, 20) if quick else (10, 20, 40),
            directions=2 if quick else 6,
            repeats=1 if quick else 3,
            scip=has_scip,
        ),
        "monte carlo": bench_simulation(
            realizations=200 if quick else 1000, repeats=1 if quick else 3
        ),
    }
    try:
        from .bench_sweep import bench_sweep
    except ImportError:  # pragma: no cover - the sweep benchmark ships with the studies
        return tables
    tables["sweep"] = bench_sweep(points=100 if quick else 1000, verbose=False)
    return tables
