"""Every benchmark, each as ratios against a baseline timed in the same run."""

from __future__ import annotations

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
        ``solver_paper`` (dosctl vs Gurobi, Xpress and SCIP on the paper's attack QPs, one
        row per instance), ``solver_summary`` (ratios per family), ``solver_dense`` (dense
        random n = 40), ``receding`` (the receding non-stationary attacker in closed loop
        against the IID one), ``import`` (``import dosctl`` time), ``monte_carlo``
        (vectorised vs per-realisation loop; exact moments vs Monte Carlo) and ``sweep``
        (points per second with 1 and 2 workers).
    """
    from .bench_attack import bench_dense, bench_paper, summarise
    from .bench_closedloop import bench_simulation
    from .bench_receding import bench_import, bench_receding

    paper = bench_paper(
        sizes=(20, 80, 200) if quick else (20, 40, 80, 120, 200),
        directions=1 if quick else 3,
        repeats=1 if quick else 3,
    )
    tables = {
        "solver_paper": paper,
        "solver_summary": summarise(paper),
        "solver_dense": bench_dense(n=30 if quick else 40, seeds=(0,) if quick else (0, 1, 2),
                                    time_limit=30.0),
        "receding": bench_receding(realizations=20 if quick else 1000,
                                   steps=10 if quick else 50),
        "import": bench_import(repeats=3 if quick else 5),
        "monte_carlo": bench_simulation(
            realizations=200 if quick else 1000, repeats=1 if quick else 3
        ),
    }
    from .bench_sweep import bench_sweep

    tables["sweep"] = bench_sweep(points=100 if quick else 1000, verbose=False)
    return tables
