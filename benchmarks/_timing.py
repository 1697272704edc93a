"""Timing helpers shared by the benchmarks."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np


def best_time(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    """Best wall time of ``repeats`` calls of ``fn`` (``time.perf_counter``) and the last result."""
    best, out = float("inf"), None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def run_interleaved(
    calls: Mapping[str, Callable[[], tuple[float, dict[str, Any]]]],
    repeats: int,
    time_limit: float,
    agree_rtol: float,
    *,
    clock: Callable[[], float] = time.perf_counter,
    once: frozenset[str] = frozenset(),
) -> dict[str, Any]:
    """Median time of each solver over ``repeats`` interleaved rounds, with values and notes.

    ``calls`` maps a solver's name (``"dosctl"`` first) to a call returning ``(value, info)``;
    a peer in ``once`` runs in the first round only. ``clock`` is the timer of the reported
    times (``time.perf_counter`` wall, or ``time.process_time`` CPU); a peer whose wall time
    reached the limit is flagged ``<peer>_stopped_at_limit`` and held only to not beat
    dosctl's value (its best point is not an optimum).
    """
    from dosctl.errors import SolverError

    from ._peers import PeerMissing, PeerRefused

    times: dict[str, list[float]] = {k: [] for k in calls}
    walls: dict[str, float] = {}
    values: dict[str, float] = {}
    notes: dict[str, str] = {}
    info: dict[str, dict[str, Any]] = {}
    for rnd in range(repeats):
        for name, fn in calls.items():
            if name in notes or (rnd > 0 and name in once):
                continue
            t0, w0 = clock(), time.perf_counter()
            try:
                val, inf = fn()
            except PeerRefused as exc:
                notes[name] = f"refused: {exc}"
                continue
            except (PeerMissing, SolverError) as exc:
                notes[name] = f"failed: {exc}"
                continue
            except Exception as exc:  # a peer's own error (SCIP: "error in LP solver!")
                if name == "dosctl":
                    raise
                notes[name] = f"failed: {type(exc).__name__}: {exc}"
                continue
            times[name].append(clock() - t0)
            walls[name] = max(walls.get(name, 0.0), time.perf_counter() - w0)
            values[name], info[name] = val, inf
    out: dict[str, Any] = {}
    for name in calls:
        if times[name]:
            out[f"{name}_s"] = float(np.median(times[name]))
            out[f"{name}_value"] = values[name]
        if name in notes:
            out[f"{name}_note"] = notes[name]
    ours = info.get("dosctl", {})
    out["certified"] = bool(ours.get("certified", False))
    out["nodes"] = int(ours.get("nodes", 0))
    out["method"] = ours.get("method", "")
    ref = values.get("dosctl", math.nan)
    slack = agree_rtol * max(1.0, abs(ref))
    stopped = {k for k in values if k != "dosctl" and walls[k] >= 0.99 * time_limit}
    for k in stopped:
        out[f"{k}_stopped_at_limit"] = True
    out["agree"] = all(
        abs(ref - v) <= agree_rtol * max(1.0, abs(ref), abs(v)) if k not in stopped
        else v <= ref + slack
        for k, v in values.items() if k != "dosctl"
    )
    # a peer value above dosctl's certified bound would be a wrong certificate; a peer below
    # dosctl's value by more than the tolerance is the peer's own gap (Xpress stops early)
    out["none_better"] = all(v <= ref + slack for k, v in values.items() if k != "dosctl")
    for name in calls:
        if name != "dosctl" and f"{name}_s" in out and "dosctl_s" in out:
            out[f"ratio_{name}"] = out[f"{name}_s"] / max(out["dosctl_s"], 1e-9)
    return out
