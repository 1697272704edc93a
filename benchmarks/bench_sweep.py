"""Benchmark of :func:`dosctl.sweep` on study (a), :func:`dosctl.studies.regime_point`.

One run measures the same ``points``-point sweep (default: the 1,000 points of
:func:`dosctl.studies.regime_grid`) three ways:

* serially in this process (``executor="serial"``, one worker);
* on a fresh :class:`~concurrent.futures.ProcessPoolExecutor` with ``workers`` processes,
  pool start-up included (what ``regime_study(executor=None)`` costs a user);
* on the same pool once warm (workers started and ``dosctl`` imported), the sweep alone.

The tables of the three runs are checked to be equal. Target: the 1,000-point study in under
two minutes on two cores. Run ``uv run python -m benchmarks.bench_sweep`` to print the table.

The point function caches, per process, the loaded paper system and one
:class:`~dosctl.MPCDesign` per ``(ratio, horizon, delivery)`` (the grid varies ``epsilon`` and
``protocol`` fastest, so consecutive points share a design); the caches are cleared before the
serial run so that it starts cold like the pool's workers.
"""

from __future__ import annotations

import math
import os
import resource
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
import pandas as pd

from dosctl import studies
from dosctl._validate import as_int
from dosctl.errors import SolverError
from dosctl.infra.sweep import sweep, sweep_points

__all__ = ["TARGET_SECONDS", "bench_grid", "bench_sweep"]

#: Target wall time of the 1,000-point study (a) on two cores, in seconds.
TARGET_SECONDS = 120.0


def bench_grid(points: int = 1000) -> list[dict[str, Any]]:
    """The first ``points`` points of :func:`dosctl.studies.regime_grid` with enough ratios.

    ``ceil(points / 100)`` log-spaced ratios over ``[0.01, 100]`` times the default other axes
    (100 points per ratio); for ``points = 1000`` this is exactly the default grid.
    """
    k = as_int("points", points, minimum=1)
    ratios = [float(v) for v in np.logspace(-2.0, 2.0, max(2, math.ceil(k / 100)))]
    return sweep_points(studies.regime_grid(ratios=ratios))[:k]


def _clear_caches() -> None:
    studies._regime_design.cache_clear()
    studies._paper.cache_clear()


def _warm(_: int) -> int:
    """Worker warm-up task: import and load what the point function needs."""
    studies._paper()
    return 0


def bench_sweep(points: int = 1000, workers: int = 2, *, verbose: bool = True) -> pd.DataFrame:
    """Points per second of study (a) serially and on a process pool, in one run.

    Parameters
    ----------
    points : int, optional
        Number of points (default 1,000: :func:`dosctl.studies.regime_grid`).
    workers : int, optional
        Processes of the pool (default 2).
    verbose : bool, optional
        Print the table and the speed-up ratios.

    Returns
    -------
    pandas.DataFrame
        One row per run: ``run``, ``workers``, ``points``, ``seconds``, ``points_per_second``,
        ``speedup_vs_serial``, ``cpu_seconds`` (CPU time of this process for the serial run,
        of the workers for the pool runs, warm-up included for the warm pool) and
        ``cpu_per_wall`` (about ``workers`` when the machine gives every worker a core; less on
        a loaded machine). ``df.attrs`` holds ``cold_ratio`` and ``warm_ratio`` (serial
        time over pool time), ``target_seconds`` and ``meets_target`` (the cold pool run within
        :data:`TARGET_SECONDS`, scaled to the number of points), ``cpu_count`` and the 1-minute
        ``load_average`` at the end.

    Raises
    ------
    SolverError
        If a run recorded an error row or the runs' tables differ.
    """
    grid = bench_grid(points)
    w = as_int("workers", workers, minimum=1)
    n = len(grid)

    def children_cpu() -> float:
        ru = resource.getrusage(resource.RUSAGE_CHILDREN)
        return float(ru.ru_utime + ru.ru_stime)

    _clear_caches()
    c0, t0 = time.process_time(), time.perf_counter()
    serial = sweep(studies.regime_point, grid, executor="serial", progress=False)
    t_serial, c_serial = time.perf_counter() - t0, time.process_time() - c0

    c0, t0 = children_cpu(), time.perf_counter()
    with ProcessPoolExecutor(max_workers=w) as pool:
        cold = sweep(studies.regime_point, grid, executor=pool, progress=False)
        t_cold = time.perf_counter() - t0
    c_cold = children_cpu() - c0  # the workers are joined (counted) once the pool closes
    c0 = children_cpu()
    with ProcessPoolExecutor(max_workers=w) as pool:
        list(pool.map(_warm, range(4 * w)))  # start the workers and import dosctl
        t0 = time.perf_counter()
        warm = sweep(studies.regime_point, grid, executor=pool, progress=False)
        t_warm = time.perf_counter() - t0
    c_warm = children_cpu() - c0

    for name, df in (("serial", serial), ("pool", cold), ("warm pool", warm)):
        if df["error"].notna().any():
            first = df.loc[df["error"].notna(), "error"].iloc[0]
            raise SolverError(f"the {name} run recorded errors; expected none, found {first!r}")
    for name, df in (("pool", cold), ("warm pool", warm)):
        try:
            pd.testing.assert_frame_equal(serial, df)
        except AssertionError as exc:
            raise SolverError(
                f"the {name} run differs from the serial one; expected equal tables ({exc})"
            ) from None

    rows = [
        ("serial (1 worker, this process)", 1, t_serial, c_serial),
        (f"process pool ({w} workers, start-up included)", w, t_cold, c_cold),
        (f"process pool ({w} workers, warm)", w, t_warm, c_warm),
    ]
    out = pd.DataFrame(
        [
            {
                "run": r,
                "workers": k,
                "points": n,
                "seconds": t,
                "points_per_second": n / t,
                "speedup_vs_serial": t_serial / t,
                "cpu_seconds": c,
                "cpu_per_wall": c / t,
            }
            for r, k, t, c in rows
        ]
    )
    target = TARGET_SECONDS * n / 1000.0
    out.attrs.update(
        cold_ratio=t_serial / t_cold,
        warm_ratio=t_serial / t_warm,
        target_seconds=target,
        meets_target=bool(t_cold <= target),
        cpu_count=os.cpu_count(),
        load_average=os.getloadavg()[0],
    )
    if verbose:
        with pd.option_context("display.width", 140, "display.max_columns", 10):
            print(out.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
        print(
            f"\n{n} points: serial {t_serial:.2f} s, {w} workers {t_cold:.2f} s with start-up "
            f"({out.attrs['cold_ratio']:.2f}x), {t_warm:.2f} s warm "
            f"({out.attrs['warm_ratio']:.2f}x); target {target:.0f} s: "
            f"{'met' if out.attrs['meets_target'] else 'MISSED'}; {os.cpu_count()} CPUs, load "
            f"average {out.attrs['load_average']:.2f} (other work on the machine slows the pool)"
        )
    return out


def main() -> None:
    """Run :func:`bench_sweep` with its defaults and print the table."""
    bench_sweep()


if __name__ == "__main__":
    main()
