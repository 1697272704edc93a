"""Every benchmark, each as ratios against a baseline timed in the same run."""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

__all__ = ["GROUPS", "run_benchmarks"]


#: The benchmark groups ``--only`` selects, with the tables each writes.
GROUPS: dict[str, tuple[str, ...]] = {
    "solver": ("solver_paper", "solver_summary", "solver_dense"),
    "families": ("families", "families_summary"),
    "receding": ("receding", "history"),
    "import": ("import",),
    "monte_carlo": ("monte_carlo",),
    "sweep": ("sweep",),
    "jamming": ("jamming",),
}


def run_benchmarks(
    *,
    quick: bool = False,
    only: Sequence[str] | None = None,
    families: Sequence[tuple[str, str]] | None = None,
) -> dict[str, pd.DataFrame]:
    """Run the benchmarks and return one table per benchmark.

    Parameters
    ----------
    quick : bool
        Smaller instances and fewer repeats (for a smoke run).
    only : sequence of str, optional
        Groups of :data:`GROUPS` to run (default: all).
    families : sequence of (channel, protocol), optional
        Paper families of the solver benchmark (default: all four).

    Returns
    -------
    dict of DataFrame
        ``solver_paper`` (dosctl vs Gurobi, Xpress and SCIP on the paper's attack QPs, one
        row per instance), ``solver_summary`` (ratios per family), ``solver_dense`` (dense
        random n = 40), ``receding`` (the receding non-stationary attacker in closed loop
        on the paper's plant and a four-state plant, against the IID one), ``history`` (the
        memory table's history-keeping receding attacker on the same two plants), ``import``
        (``import dosctl`` time), ``monte_carlo``
        (vectorised vs per-realisation loop; exact moments vs Monte Carlo) and ``sweep``
        (points per second with 1 and 2 workers), ``families`` and ``families_summary``
        (issue 22's instance families, :mod:`benchmarks.bench_families`, one row per instance
        and min / median / geomean per family), ``jamming`` (the budgeted jammer, T = 50,
        n = 1..25 on the embedded system, against Gurobi's lifted MILP,
        :mod:`benchmarks.bench_jamming`); only those of the groups run.
    """
    groups = tuple(GROUPS) if only is None else tuple(only)
    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        raise ValueError(f"unknown benchmark group(s) {unknown}; expected some of {list(GROUPS)}")
    tables: dict[str, pd.DataFrame] = {}
    if "solver" in groups:
        from .bench_attack import bench_dense, bench_paper, summarise

        paper = bench_paper(
            sizes=(20, 80, 200) if quick else (20, 40, 80, 120, 200),
            directions=1 if quick else 3,
            repeats=1 if quick else 3,
            families=families,
        )
        tables["solver_paper"] = paper
        tables["solver_summary"] = summarise(paper)
        tables["solver_dense"] = bench_dense(n=30 if quick else 40,
                                             seeds=(0,) if quick else tuple(range(8)),
                                             time_limit=30.0)
    if "families" in groups:
        from .bench_families import FAMILY_COUNTS, bench_families, summarise_families

        fam = bench_families(counts={k: 1 for k in FAMILY_COUNTS} if quick else FAMILY_COUNTS,
                             repeats=1 if quick else 3, time_limit=10.0,
                             verbose=True)
        tables["families"] = fam
        tables["families_summary"] = summarise_families(fam)
    if "receding" in groups or "import" in groups:
        from .bench_receding import bench_history, bench_import, bench_receding

        if "receding" in groups:
            tables["receding"] = bench_receding(realizations=20 if quick else 1000,
                                                steps=10 if quick else 50)
            tables["history"] = bench_history(realizations=2 if quick else 10,
                                              steps=10 if quick else 50)
        if "import" in groups:
            tables["import"] = bench_import(repeats=3 if quick else 5)
    if "monte_carlo" in groups:
        from .bench_closedloop import bench_simulation

        tables["monte_carlo"] = bench_simulation(
            realizations=200 if quick else 1000, repeats=1 if quick else 3
        )
    if "sweep" in groups:
        from .bench_sweep import bench_sweep

        tables["sweep"] = bench_sweep(points=100 if quick else 1000, verbose=False)
    if "jamming" in groups:
        from .bench_jamming import bench_jamming

        tables["jamming"] = bench_jamming(counts=(1, 5, 25) if quick else tuple(range(1, 26)),
                                          time_limit=5.0 if quick else 20.0)
    return tables
