"""Benchmark of the non-stationary attack solver against enumeration and SCIP.

On the paper test system (``A = [[1.03, 0.005], [0.35, 0.5]]``, ``B = I``, independent
channels with delivery ``(0.7, 0.01)``, ``epsilon = 0.1``; the CHOSEN weights of
``data/paper_test_system.toml``) and for each horizon, protocol and state direction, the same
box QP (:meth:`dosctl.MPCDesign.attack_quadratic` over the detection region) is solved by

* :func:`dosctl.boxqp.maximize_box_qp` (ours, certified),
* exhaustive enumeration :func:`dosctl.boxqp.enumerate_box_qp` where ``N m <= 20``,
* SCIP through :func:`dosctl._scip.solve_box_qp_scip` (binary model; needs ``uv sync --extra
  bench``).

Times are per instance, the best of ``repeats`` runs, then the median over the directions.
Run ``python -m dosctl.bench_attack`` to print the table.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
from typing import Any

import numpy as np
import pandas as pd

from dosctl._validate import as_int
from dosctl.attacks.nonstationary import step_bounds
from dosctl.boxqp import enumerate_box_qp, maximize_box_qp
from dosctl.design import MPCDesign
from dosctl.detection import DetectionRegion
from dosctl.protocols import as_protocol

from ._timing import best_time

__all__ = ["ENUM_MAX_VARIABLES", "TARGET_SCIP_RATIO", "bench_nonstationary", "paper_design"]

#: Speed-up over SCIP's solving time asked for at ``N m = 40`` and ``80``.
TARGET_SCIP_RATIO = 2.0
#: Enumeration is run only up to this many binary variables.
ENUM_MAX_VARIABLES = 20
#: Relative agreement required between the optimum values.
AGREE_RTOL = 1e-6


def paper_design(horizon: int) -> tuple[MPCDesign, DetectionRegion]:
    """The paper system with independent channels at the given horizon, and its region."""
    from dosctl.config import load_system

    cfg = load_system()
    base = cfg.designs["independent"]
    n, m = base.plant.n, base.plant.m
    design = MPCDesign(base.plant, horizon, base.Q, base.Omega[:n, :n], base.Psi[:m, :m])
    return design, cfg.region("independent")


def _agree(a: float, b: float) -> bool:
    return abs(a - b) <= AGREE_RTOL * max(1.0, abs(a), abs(b))


def bench_nonstationary(
    horizons: Sequence[int] = (10, 20, 40),
    protocols: Sequence[str] = ("udp", "tcp"),
    directions: int = 6,
    seed: int = 0,
    *,
    repeats: int = 3,
    scip: bool = True,
) -> pd.DataFrame:
    """Time ours vs enumeration vs SCIP on identical non-stationary attack instances.

    Parameters
    ----------
    horizons : sequence of int
        Horizons N (``N m`` binary variables with ``m = 2``).
    protocols : sequence of str
        ``"udp"`` and/or ``"tcp"``.
    directions : int
        Number of state directions ``(cos t, sin t)``, ``t = k pi / directions`` (the attack
        depends on the direction up to sign only).
    seed : int
        Offsets the directions by a seeded random angle when nonzero (0: the regular grid).
    repeats : int, optional
        Runs per instance and solver; the best is kept.
    scip : bool, optional
        Whether to run SCIP (pyscipopt must be installed).

    Returns
    -------
    pandas.DataFrame
        One row per (horizon, protocol): median times in seconds of ours (``ours_s``),
        enumeration (``enum_s``, NaN where skipped), SCIP's solving time (``scip_s``) and
        wall time (``scip_wall_s``); ``ratio_scip_ours = scip_s / ours_s``; ``certified``
        (all directions), ``agree`` (values within relative 1e-6 of SCIP and enumeration),
        ``max_rel_diff``, ``max_nodes`` and ``target_met`` (ratio >= 2 where ``N m`` is 40
        or 80).
    """
    directions = as_int("directions", directions, minimum=1)
    repeats = as_int("repeats", repeats, minimum=1)
    offset = 0.0 if seed == 0 else float(np.random.default_rng(seed).uniform(0, np.pi))
    angles = offset + np.arange(directions) * np.pi / directions
    rows: list[dict[str, Any]] = []
    for N in horizons:
        design, region = paper_design(int(N))
        lo_s, hi_s = step_bounds(design, region)
        lo, hi = np.tile(lo_s, int(N)), np.tile(hi_s, int(N))
        nvar = lo.shape[0]
        for proto in protocols:
            p = as_protocol(proto)
            t_ours, t_enum, t_scip, t_wall = [], [], [], []
            cert, agree, diffs, nodes = True, True, [0.0], [0]
            for th in angles:
                x = np.array([np.cos(th), np.sin(th)])
                q = design.attack_quadratic(p, x)
                t, res = best_time(partial(maximize_box_qp, q.H, q.c, lo, hi), repeats)
                t_ours.append(t)
                cert &= res.certified
                nodes.append(res.nodes)
                if nvar <= ENUM_MAX_VARIABLES:
                    te, ref = best_time(partial(enumerate_box_qp, q.H, q.c, lo, hi), 1)
                    t_enum.append(te)
                    agree &= _agree(res.value, ref.value)
                    diffs.append(abs(res.value - ref.value) / max(1.0, abs(ref.value)))
                if scip:
                    from ._scip import solve_box_qp_scip

                    best_s, best_w, val_s = np.inf, np.inf, np.nan
                    for _ in range(repeats):
                        _, val_s, info = solve_box_qp_scip(q.H, q.c, lo, hi, vertex=True)
                        best_s = min(best_s, info["scip"])
                        best_w = min(best_w, info["wall"])
                    t_scip.append(best_s)
                    t_wall.append(best_w)
                    agree &= _agree(res.value, val_s)
                    diffs.append(abs(res.value - val_s) / max(1.0, abs(val_s)))
            ours = float(np.median(t_ours))
            scip_s = float(np.median(t_scip)) if t_scip else np.nan
            ratio = scip_s / ours if t_scip else np.nan
            rows.append(
                {
                    "horizon": int(N),
                    "Nm": nvar,
                    "protocol": p.value,
                    "directions": directions,
                    "ours_s": ours,
                    "ours_max_s": float(np.max(t_ours)),
                    "enum_s": float(np.median(t_enum)) if t_enum else np.nan,
                    "scip_s": scip_s,
                    "scip_wall_s": float(np.median(t_wall)) if t_wall else np.nan,
                    "ratio_scip_ours": ratio,
                    "certified": bool(cert),
                    "agree": bool(agree),
                    "max_rel_diff": float(np.max(diffs)),
                    "max_nodes": int(np.max(nodes)),
                    "target_met": bool(ratio >= TARGET_SCIP_RATIO)
                    if nvar in (40, 80) and t_scip
                    else None,
                }
            )
    return pd.DataFrame(rows)


def main() -> None:
    """Print the benchmark table."""
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(bench_nonstationary())


if __name__ == "__main__":
    main()
