"""Benchmark of the closed-loop tools of :mod:`dosctl.loop.closedloop`.

Two comparisons, measured in the same run on the same problem:

* the vectorised :func:`~dosctl.loop.closedloop.simulate` against the per-realisation reference
  loop :func:`~dosctl.loop.closedloop._simulate_loop` (same random numbers, same result; target
  speed-up ``>= 50x``);
* the exact moment recursion :func:`~dosctl.loop.moments.expected_closed_loop_cost` against
  Monte Carlo for the same expected cumulative ("terminal") cost.

Run ``uv run python -m benchmarks.bench_closedloop`` to print the table.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from dosctl._validate import as_int
from dosctl.loop.closedloop import _simulate_loop, simulate
from dosctl.loop.moments import expected_closed_loop_cost
from dosctl.model.design import MPCDesign
from dosctl.model.protocols import Protocol

from ._timing import best_time

__all__ = ["TARGET_LOOP_RATIO", "bench_simulation"]

#: Required speed-up of the vectorised simulation over the per-realisation loop.
TARGET_LOOP_RATIO = 50.0


def bench_simulation(
    design: MPCDesign | None = None,
    protocol: Protocol | str = "udp",
    *,
    delivery: Any = None,
    steps: int = 50,
    realizations: int = 1000,
    seed: int = 0,
    repeats: int = 3,
) -> pd.DataFrame:
    """Time vectorised vs per-realisation simulation and exact moments vs Monte Carlo.

    Parameters
    ----------
    design : MPCDesign, optional
        Design to simulate; default: the paper test system with independent channels
        (``data/paper_test_system.toml``, Section VII of the paper).
    protocol : Protocol or str, optional
        ``"tcp"`` or ``"udp"`` (default ``"udp"``).
    delivery : optional
        True delivery means (``None``: nominal), as for
        :func:`~dosctl.loop.moments.expected_closed_loop_cost`.
    steps : int, optional
        Run length (default 50, the test system's).
    realizations : int, optional
        Number of realisations (default 1000, the paper's).
    seed : int, optional
        Seed of the simulations.
    repeats : int, optional
        The fast methods are timed ``repeats`` times and the best time kept; the reference loop
        runs once.

    Returns
    -------
    pandas.DataFrame
        One row per method (``simulate``, ``_simulate_loop``, ``expected_closed_loop_cost``)
        with columns ``method``, ``seconds``, ``speedup_vs_loop``, ``terminal_cost``,
        ``ci99_low``, ``ci99_high``, ``realizations``, ``steps``.  ``df.attrs`` holds
        ``loop_ratio`` (loop time / vectorised time), ``target_loop_ratio``,
        ``exact_vs_mc_ratio`` (Monte Carlo time / exact time), ``max_abs_diff`` between the
        vectorised and loop states, and ``exact_within_ci`` (the exact cost lies in the
        Monte Carlo 99% interval).
    """
    if design is None:
        from dosctl.infra.config import load_system

        design = load_system().designs["independent"]
    steps = as_int("steps", steps, minimum=1)
    realizations = as_int("realizations", realizations, minimum=1)
    repeats = as_int("repeats", repeats, minimum=1)
    attack = "nominal" if delivery is None else delivery
    kw: dict[str, Any] = {"steps": steps, "realizations": realizations, "seed": seed}

    t_vec, sim = best_time(
        lambda: simulate(design, protocol, attack, progress=False, **kw), repeats
    )
    t_loop, ref = best_time(lambda: _simulate_loop(design, protocol, attack, **kw), 1)
    t_exact, mom = best_time(
        lambda: expected_closed_loop_cost(design, protocol, delivery, steps=steps), repeats
    )
    lo, hi = sim.terminal_cost_ci(0.99)
    rlo, rhi = ref.terminal_cost_ci(0.99)
    rows = [
        {
            "method": "simulate (vectorised Monte Carlo)",
            "seconds": t_vec,
            "terminal_cost": sim.terminal_cost,
            "ci99_low": lo,
            "ci99_high": hi,
            "realizations": realizations,
        },
        {
            "method": "_simulate_loop (per-realisation Monte Carlo)",
            "seconds": t_loop,
            "terminal_cost": ref.terminal_cost,
            "ci99_low": rlo,
            "ci99_high": rhi,
            "realizations": realizations,
        },
        {
            "method": "expected_closed_loop_cost (exact recursion)",
            "seconds": t_exact,
            "terminal_cost": mom.terminal_cost,
            "ci99_low": np.nan,
            "ci99_high": np.nan,
            "realizations": 0,
        },
    ]
    df = pd.DataFrame(rows)
    df["speedup_vs_loop"] = t_loop / df["seconds"]
    df["steps"] = steps
    df = df[
        [
            "method",
            "seconds",
            "speedup_vs_loop",
            "terminal_cost",
            "ci99_low",
            "ci99_high",
            "realizations",
            "steps",
        ]
    ]
    df.attrs["loop_ratio"] = t_loop / t_vec
    df.attrs["target_loop_ratio"] = TARGET_LOOP_RATIO
    df.attrs["exact_vs_mc_ratio"] = t_vec / t_exact
    df.attrs["max_abs_diff"] = float(np.max(np.abs(sim.states - ref.states)))
    df.attrs["exact_within_ci"] = bool(lo <= mom.terminal_cost <= hi)
    return df


def main() -> None:
    """Print the benchmark table and its summary ratios."""
    df = bench_simulation()
    with pd.option_context("display.width", 140, "display.max_columns", 20):
        print(df.to_string(index=False))
    a = df.attrs
    print(
        f"\nvectorised / loop speed-up: {a['loop_ratio']:.0f}x "
        f"(target >= {a['target_loop_ratio']:.0f}x); exact recursion is "
        f"{a['exact_vs_mc_ratio']:.0f}x faster than Monte Carlo; exact cost within the MC 99% "
        f"CI: {a['exact_within_ci']}; max |vectorised - loop| = {a['max_abs_diff']:.2e}"
    )


if __name__ == "__main__":
    main()
