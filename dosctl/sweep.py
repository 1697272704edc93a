"""Parameter sweeps on any :class:`concurrent.futures.Executor` (local pool or dask).

``sweep(analysis, grid)`` evaluates ``analysis(**point)`` for every point of ``grid`` and returns a
tidy DataFrame, one row per point. Points get deterministic seeds derived from their own values,
so a point's result does not depend on the grid order, the executor or a resume. A point that
raises records its error in its row and the sweep goes on. With ``out``, every finished point is
appended to a journal (one JSON line, flushed and fsynced) so an interrupted sweep resumes without
redoing finished points; the final table is written atomically.
"""

from __future__ import annotations

import hashlib
import inspect
import itertools
import json
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from ._io import write_text_atomic
from .errors import InputError

__all__ = ["point_seed", "sweep", "sweep_points"]

Point = dict[str, Any]


def sweep_points(grid: Mapping[str, Sequence[Any]] | Iterable[Mapping[str, Any]]) -> list[Point]:
    """Expand ``grid`` into a list of points.

    A mapping of name -> values is a Cartesian product (in the mapping's order); an iterable of
    mappings (or a DataFrame) is taken as the explicit list of points.
    """
    if isinstance(grid, pd.DataFrame):
        return [{str(k): _plain(v) for k, v in row.items()} for _, row in grid.iterrows()]
    if isinstance(grid, Mapping):
        names = list(grid)
        for name in names:
            vals = grid[name]
            if isinstance(vals, (str, bytes)) or not isinstance(vals, Iterable):
                raise InputError(
                    f"grid[{name!r}] must be a sequence of values; found {type(vals).__name__}"
                )
        values = [list(grid[k]) for k in names]
        return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*values)]
    points = [dict(p) for p in grid]
    if not all(isinstance(p, dict) for p in points):
        raise InputError("grid must be a mapping of name -> values or an iterable of mappings")
    return points


def _plain(v: Any) -> Any:
    """Convert numpy scalars to Python scalars so points serialise to JSON."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def _key(point: Mapping[str, Any]) -> str:
    return json.dumps({k: _plain(v) for k, v in sorted(point.items())}, sort_keys=True, default=str)


def point_seed(point: Mapping[str, Any], base_seed: int = 0) -> int:
    """Deterministic 63-bit seed of a point: a hash of its values and ``base_seed``."""
    digest = hashlib.sha256(f"{base_seed}|{_key(point)}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def _accepts_seed(fn: Callable[..., Any]) -> bool:
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return "seed" in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


def _run_chunk(
    analysis: Callable[..., Any], chunk: list[tuple[str, Point, int]], pass_seed: bool
) -> list[dict[str, Any]]:
    """Evaluate a chunk of points in a worker; errors are caught per point."""
    rows = []
    for key, point, seed in chunk:
        row: dict[str, Any] = {"_key": key, **point, "seed": seed, "error": None}
        try:
            kwargs = dict(point, seed=seed) if pass_seed else dict(point)
            result = analysis(**kwargs)
            if isinstance(result, Mapping):
                row.update({str(k): _plain(v) for k, v in result.items()})
            else:
                row["result"] = _plain(result)
        except Exception as exc:  # a failing point must not stop the sweep
            row["error"] = f"{type(exc).__name__}: {exc}"
        rows.append(row)
    return rows


def _read_journal(path: Path) -> dict[str, dict[str, Any]]:
    done: dict[str, dict[str, Any]] = {}
    if not path.is_file():
        return done
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut by an interruption: that point is redone
        if isinstance(row, dict) and "_key" in row:
            done[row["_key"]] = row
    return done


def sweep(
    analysis: Callable[..., Any],
    grid: Mapping[str, Sequence[Any]] | Iterable[Mapping[str, Any]],
    *,
    executor: Executor | str | None = None,
    progress: bool | None = True,
    out: str | Path | None = None,
    seed: int = 0,
    chunksize: int | None = None,
) -> pd.DataFrame:
    """Evaluate ``analysis`` on every point of ``grid``; return one tidy row per point.

    Parameters
    ----------
    analysis : callable
        ``analysis(**point)`` (plus ``seed=`` if it takes one) returning a mapping of result
        columns (or one value, stored as ``result``). Must be picklable (a module-level function)
        for process or dask executors.
    grid : mapping or iterable of mappings
        See :func:`sweep_points`.
    executor : Executor, "serial" or None
        Any :class:`concurrent.futures.Executor` (a dask ``Client.get_executor()`` works
        unchanged); ``None``: a local process pool over the available cores (closed at the
        end); ``"serial"``: in this process.
    progress : bool or None
        Show a tqdm bar (only on a terminal; ``False`` or ``None``: never).
    out : path, optional
        CSV file for the final table. Finished points are journalled to ``<out>.journal.jsonl``
        as they finish; a rerun with the same ``out`` skips them.
    seed : int
        Base seed mixed into every point's seed (:func:`point_seed`). A grid column named
        ``seed`` overrides it: that point gets exactly the seed it names.
    chunksize : int, optional
        Points per task (default: about 8 tasks per worker).

    Returns
    -------
    pandas.DataFrame
        Point columns, ``seed``, result columns and ``error`` (None where the point succeeded),
        in grid order.
    """
    points = sweep_points(grid)
    keys = [_key(p) for p in points]
    if len(set(keys)) != len(keys):
        raise InputError("grid has repeated points; every point must be distinct")
    out_path = Path(out) if out is not None else None
    journal = out_path.with_name(out_path.name + ".journal.jsonl") if out_path else None
    done = _read_journal(journal) if journal else {}
    # a grid column named "seed" is the user's own seed for that point and is kept as given
    todo = [
        (k, p, int(p["seed"]) if "seed" in p else point_seed(p, seed))
        for k, p in zip(keys, points, strict=True)
        if k not in done
    ]
    pass_seed = _accepts_seed(analysis)

    own_pool = executor is None
    pool: Executor | None
    if executor == "serial":
        pool = None
    elif executor is None:
        pool = ProcessPoolExecutor(max_workers=max(1, min(os.cpu_count() or 1, len(todo) or 1)))
    elif isinstance(executor, Executor):
        pool = executor
    else:
        raise InputError(
            f"executor must be a concurrent.futures.Executor, 'serial' or None; found {executor!r}"
        )
    workers = getattr(pool, "_max_workers", os.cpu_count() or 1) if pool else 1
    size = chunksize or max(1, math.ceil(len(todo) / (8 * max(1, int(workers)))))
    chunks = [todo[i : i + size] for i in range(0, len(todo), size)]

    # disable=None: tqdm shows the bar only on a terminal
    bar = tqdm(
        total=len(points),
        initial=len(done),
        disable=None if progress else True,
        desc="sweep",
        unit="pt",
    )
    fh = journal.open("a", encoding="utf-8") if journal else None
    if fh is not None and journal is not None and journal.stat().st_size:
        with journal.open("rb") as tail:
            tail.seek(-1, os.SEEK_END)
            if tail.read(1) != b"\n":
                fh.write("\n")  # end a line cut by an interruption before appending
    try:

        def record(rows: list[dict[str, Any]]) -> None:
            for row in rows:
                done[row["_key"]] = row
                if fh is not None:
                    fh.write(json.dumps(row, default=str) + "\n")
            if fh is not None:
                fh.flush()
                os.fsync(fh.fileno())
            bar.update(len(rows))

        if pool is None:
            for chunk in chunks:
                record(_run_chunk(analysis, chunk, pass_seed))
        else:
            futures: list[Future[list[dict[str, Any]]]] = [
                pool.submit(_run_chunk, analysis, chunk, pass_seed) for chunk in chunks
            ]
            for fut in as_completed(futures):
                record(fut.result())
    finally:
        bar.close()
        if fh is not None:
            fh.close()
        if own_pool and pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    df = pd.DataFrame([done[k] for k in keys]).drop(columns="_key")
    if out_path is not None:
        write_text_atomic(out_path, df.to_csv(index=False))
    return df
