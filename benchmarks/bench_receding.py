"""The receding non-stationary attacker in closed loop, and the import time of dosctl.

* :func:`bench_receding`: the receding non-stationary attacker of ``dosctl reproduce`` (the
  per-step reading, re-solved from the current state at every step of every realisation) on
  the paper's two-state system and on a four-state, two-input plant
  (``tests/fixtures/four_state_two_input.toml``: the paper's channels and region), in one run.
  The paper's plant answers most decisions from its 720-angle grid
  (:func:`dosctl.attacks.named.nonstationary_closed_loop_policy`); the four-state plant, where
  no grid applies, solves every step's decisions for all realisations at once
  (:mod:`dosctl.attacks._batched`), the rest one by one.  Reported per channel and protocol:
  CPU and wall time of the run, per decision, the decisions certified in a batch, solved one
  by one, answered from the grid and not certified, and the same run under the IID attack
  (a fixed mean, no decisions) as the baseline; per plant a total row with its ratio to the
  paper plant's.
* :func:`bench_import`: wall time of ``import dosctl`` in a fresh interpreter (median of
  ``repeats``), of ``import dosctl`` with a first use of a public name (the lazy import's
  deferred cost), and of ``import scipy.stats`` alone.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["FOUR_STATE", "bench_history", "bench_import", "bench_receding"]

#: The four-state, two-input plant of the benchmark (and of the tests).
FOUR_STATE = (Path(__file__).resolve().parents[1] / "tests" / "fixtures"
              / "four_state_two_input.toml")


def bench_receding(realizations: int = 1000, steps: int = 50, *, seed: int = 0) -> pd.DataFrame:
    """The receding non-stationary attacker on the paper's plant and a four-state plant.

    Parameters
    ----------
    realizations, steps : int
        Monte Carlo size of every run (default 1000 x 50, as ``dosctl reproduce``).
    seed : int
        Seed of the runs.

    Returns
    -------
    pandas.DataFrame
        One row per plant, channel and protocol, then one ``total`` row per plant:
        ``plant, n, m, channel, protocol, realizations, steps, decisions`` (``R x steps``),
        ``batched`` (certified in a batch), ``solved_one_by_one``, ``from_grid`` (the paper
        plant's angle grid), ``uncertified``, ``cpu_s`` and ``wall_s`` (the run, the grid's
        precomputation included), ``cpu_per_decision_ms``, ``iid_cpu_s`` (the same run under
        the IID attack), ``mean_cost`` and, on the total rows, ``ratio_vs_paper`` (CPU time
        over the paper plant's).
    """
    from dosctl.attacks.named import iid_delivery, nonstationary_closed_loop_policy
    from dosctl.infra.config import load_system
    from dosctl.loop.closedloop import simulate
    from dosctl.monitors import RunningMeanMonitor
    from dosctl.paper.settings import DETECTION_BURN_IN, PROTOCOLS

    rows: list[dict[str, Any]] = []
    for plant, path in (("paper", None), ("four-state", FOUR_STATE)):
        cfg = load_system(path)
        for channel, design in cfg.designs.items():
            region = cfg.region(channel)
            monitor = RunningMeanMonitor(region, burn_in=DETECTION_BURN_IN)
            for protocol in PROTOCOLS:
                c0, w0 = time.process_time(), time.perf_counter()
                closed = nonstationary_closed_loop_policy(design, protocol, region)
                sim = simulate(design, protocol, closed, steps=steps, realizations=realizations,
                               seed=seed, monitor=monitor, progress=False)
                cpu, wall = time.process_time() - c0, time.perf_counter() - w0
                pol: Any = getattr(closed, "__self__", None)
                c1 = time.process_time()
                simulate(design, protocol, iid_delivery(design, protocol, region),
                         steps=steps, realizations=realizations, seed=seed, monitor=monitor,
                         progress=False)
                iid_cpu = time.process_time() - c1
                R = realizations * steps
                rows.append({
                    "plant": plant, "n": design.plant.n, "m": design.plant.m,
                    "channel": channel, "protocol": protocol.value,
                    "realizations": realizations, "steps": steps, "decisions": R,
                    "batched": pol.batched, "solved_one_by_one": pol.misses,
                    "from_grid": pol.hits, "uncertified": pol.uncertified,
                    "cpu_s": cpu, "wall_s": wall, "cpu_per_decision_ms": 1e3 * cpu / R,
                    "iid_cpu_s": iid_cpu, "mean_cost": sim.terminal_cost,
                })
    df = pd.DataFrame(rows)
    totals = []
    for label, g in df.groupby("plant", sort=False):
        tot: dict[str, Any] = {"plant": str(label), "n": int(g["n"].iloc[0]),
                               "m": int(g["m"].iloc[0]), "channel": "total",
                               "protocol": "all", "realizations": realizations, "steps": steps}
        for col in ("decisions", "batched", "solved_one_by_one", "from_grid", "uncertified",
                    "cpu_s", "wall_s", "iid_cpu_s"):
            tot[col] = g[col].sum()
        tot["cpu_per_decision_ms"] = 1e3 * tot["cpu_s"] / tot["decisions"]
        tot["mean_cost"] = np.nan
        totals.append(tot)
    out = pd.concat([df, pd.DataFrame(totals)], ignore_index=True)
    paper_cpu = float(out.loc[(out["plant"] == "paper") & (out["channel"] == "total"),
                              "cpu_s"].iloc[0])
    out["ratio_vs_paper"] = np.where(out["channel"] == "total", out["cpu_s"] / paper_cpu,
                                     np.nan)
    return out


def bench_history(realizations: int = 10, steps: int = 50, *, seed: int = 0) -> pd.DataFrame:
    """The history-keeping receding attacker of the memory table, paper plant and four-state.

    The ``running-mean`` and ``horizon-mean`` readings of ``dosctl reproduce``'s memory table
    in closed loop (:func:`dosctl.paper.memory_table.history_closed_loop`: a certified polytope
    QP per realisation and step, tolerance ``READINGS_TOL``), each channel and protocol, on the
    paper's plant and on the four-state plant of :func:`bench_receding`, in one run and in
    this process (no pool).

    Returns
    -------
    pandas.DataFrame
        One row per plant, channel, protocol and reading, then one ``total`` row per plant:
        ``plant, n, m, channel, protocol, reading, realizations, steps, decisions`` (windows
        solved), ``relaxed``, ``uncertified``, ``cpu_s``, ``wall_s``, ``cpu_per_decision_ms``
        and, on the total rows, ``ratio_vs_paper`` (CPU time over the paper plant's).
    """
    from dosctl.infra.config import load_system
    from dosctl.monitors import RunningMeanMonitor
    from dosctl.paper.memory_table import history_closed_loop
    from dosctl.paper.settings import DETECTION_BURN_IN, HISTORY_READINGS, PROTOCOLS

    rows: list[dict[str, Any]] = []
    for plant, path in (("paper", None), ("four-state", FOUR_STATE)):
        cfg = load_system(path)
        for channel, design in cfg.designs.items():
            monitor = RunningMeanMonitor(cfg.region(channel), burn_in=DETECTION_BURN_IN)
            for protocol in PROTOCOLS:
                for reading in HISTORY_READINGS:
                    c0, w0 = time.process_time(), time.perf_counter()
                    _, counts = history_closed_loop(design, protocol, monitor, reading, steps,
                                                    realizations, seed)
                    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
                    rows.append({
                        "plant": plant, "n": design.plant.n, "m": design.plant.m,
                        "channel": channel, "protocol": protocol.value, "reading": reading,
                        "realizations": realizations, "steps": steps,
                        "decisions": counts["decisions"], "relaxed": counts["relaxed_decisions"],
                        "uncertified": counts["uncertified_decisions"], "cpu_s": cpu,
                        "wall_s": wall, "cpu_per_decision_ms": 1e3 * cpu / counts["decisions"],
                    })
    df = pd.DataFrame(rows)
    totals = []
    for label, g in df.groupby("plant", sort=False):
        tot: dict[str, Any] = {"plant": str(label), "n": int(g["n"].iloc[0]),
                               "m": int(g["m"].iloc[0]), "channel": "total", "protocol": "all",
                               "reading": "all", "realizations": realizations, "steps": steps}
        for col in ("decisions", "relaxed", "uncertified", "cpu_s", "wall_s"):
            tot[col] = g[col].sum()
        tot["cpu_per_decision_ms"] = 1e3 * tot["cpu_s"] / tot["decisions"]
        totals.append(tot)
    out = pd.concat([df, pd.DataFrame(totals)], ignore_index=True)
    paper_cpu = float(out.loc[(out["plant"] == "paper") & (out["channel"] == "total"),
                              "cpu_s"].iloc[0])
    out["ratio_vs_paper"] = np.where(out["channel"] == "total", out["cpu_s"] / paper_cpu,
                                     np.nan)
    return out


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
