"""The receding non-stationary attacker in closed loop, and the import time of dosctl.

* :func:`bench_receding`: a random 4-state, 2-input plant (independent channels, horizon
  ``N = 20``, so ``Nm = 40`` attack variables), where the 2-state angle cache of
  :class:`~dosctl.attacks.NonStationaryPolicy` does not apply and almost every state
  direction is new: the receding non-stationary attacker re-solves its certified box QP at
  every step of every realisation.  Reported: per-solve median and maximum time, the number of
  solves, and the total simulation time against the same run under the IID attacker.
* :func:`bench_import`: wall time of ``import dosctl`` in a fresh interpreter (median of
  ``repeats``), of ``import dosctl`` with a first use of a public name (the lazy import's
  deferred cost), and of ``import scipy.stats`` alone.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["bench_import", "bench_receding"]


def _timed(fn: Callable[..., Any], times: list[float], uncertified: list[int]) -> Any:
    """``fn`` wrapped to append its wall time to ``times`` and count uncertified results."""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        times.append(time.perf_counter() - t0)
        if getattr(out, "certified", True) is False:
            uncertified[0] += 1
        return out

    return wrapper


def bench_receding(
    realizations: int = 1000, steps: int = 50, *, seed: int = 3, horizon: int = 20
) -> pd.DataFrame:
    """Closed-loop run of the receding non-stationary attacker against the IID attacker.

    Parameters
    ----------
    realizations, steps : int
        Monte Carlo size (default 1000 x 50).
    seed : int
        Seed of :func:`dosctl.studies.random_plant` (4 states, 2 inputs, independent).
    horizon : int
        MPC horizon ``N``.

    Returns
    -------
    pandas.DataFrame
        One row per attacker: ``attacker``, ``solves``, ``solve_median_s``, ``solve_max_s``,
        ``uncertified`` (solves without a certificate: never expected), ``total_s``,
        ``ratio_vs_iid`` (total time over the IID run's) and ``mean_cost``.
    """
    from dosctl.attacks.policy import IIDPolicy, NonStationaryPolicy
    from dosctl.loop.closedloop import simulate
    from dosctl.studies import random_plant

    design, region, _, _ = random_plant(4, 2, seed, False, horizon=horizon)
    x0 = np.ones(design.plant.n)
    rows: list[dict[str, Any]] = []
    totals: dict[str, float] = {}
    for name in ("iid", "nonstationary"):
        policy: Any
        if name == "iid":
            policy = IIDPolicy(design, "udp", region)
        else:
            policy = NonStationaryPolicy(design, "udp", region)
        times: list[float] = []
        uncertified: list[int] = [0]
        from dosctl.attacks import iid as iid_mod
        from dosctl.attacks import nonstationary as ns_mod

        # every solve goes through the module function (behind the policies' direction caches)
        mod, fname = (iid_mod, "iid_attack") if name == "iid" else (ns_mod, "_nonstationary_attack")
        orig = getattr(mod, fname)
        setattr(mod, fname, _timed(orig, times, uncertified))
        t0 = time.perf_counter()
        try:
            sim = simulate(design, "udp", policy.closed_loop, x0=x0, steps=steps,
                           realizations=realizations, seed=0)
        finally:
            setattr(mod, fname, orig)
        if not times:
            raise RuntimeError(f"the {name} attacker made no timed solve: the benchmark's hook "
                               "no longer sits on the policy's solve path")
        totals[name] = time.perf_counter() - t0
        cost = sim.cumulative_cost[:, -1]
        rows.append(
            {
                "attacker": name,
                "realizations": realizations,
                "steps": steps,
                "solves": len(times),
                "solve_median_s": float(np.median(times)) if times else float("nan"),
                "solve_max_s": float(np.max(times)) if times else float("nan"),
                "uncertified": uncertified[0],
                "total_s": totals[name],
                "mean_cost": float(np.mean(cost)),
            }
        )
    for r in rows:
        r["ratio_vs_iid"] = r["total_s"] / totals["iid"]
    return pd.DataFrame(rows)


def bench_import(repeats: int = 5) -> pd.DataFrame:
    """Median wall time of ``import dosctl``, of its first use and of ``import scipy.stats``.

    Each measurement runs in fresh processes.  ``import dosctl`` is lazy (PEP 562): it imports
    the error classes and :func:`dosctl.sweep` only, and a public name imports its module on
    first access; the row ``dosctl + first use`` (``import dosctl; dosctl.NetworkedPlant``,
    which imports python-control) shows the cost paid then.

    Parameters
    ----------
    repeats : int
        Fresh interpreters per measurement.

    Returns
    -------
    pandas.DataFrame
        Rows ``dosctl``, ``dosctl + first use`` and ``scipy.stats`` (column ``import``) with
        ``median_s``, ``min_s`` and whether ``scipy.stats`` was loaded by the statement
        (``loads_scipy_stats``).
    """
    code = (
        "import time, sys; t = time.perf_counter(); {stmt}; "
        "print(time.perf_counter() - t, 'scipy.stats' in sys.modules)"
    )
    cases = (
        ("dosctl", "import dosctl"),
        ("dosctl + first use", "import dosctl; dosctl.NetworkedPlant"),
        ("scipy.stats", "import scipy.stats"),
    )
    rows = []
    for label, stmt in cases:
        ts, loads = [], False
        for _ in range(repeats):
            out = subprocess.run([sys.executable, "-c", code.format(stmt=stmt)], check=True,
                                 capture_output=True, text=True).stdout.split()
            ts.append(float(out[0]))
            loads = out[1] == "True"
        rows.append({"import": label, "median_s": float(np.median(ts)), "min_s": float(min(ts)),
                     "loads_scipy_stats": loads})
    return pd.DataFrame(rows)
