"""Parameter sweeps on any :class:`concurrent.futures.Executor` (local pool or dask).

``sweep(analysis, grid)`` evaluates ``analysis(**point)`` for every point of ``grid`` and returns a
tidy DataFrame, one row per point. Points get deterministic seeds derived from their own values,
so a point's result does not depend on the grid order, the executor or a resume. A point that
raises records its error in its row and the sweep goes on. With ``out``, every finished point is
appended to a journal (one JSON line, flushed and fsynced) so an interrupted sweep resumes without
redoing finished points; the final table is written atomically.

Every journal line records where it came from (dosctl version, the analysis's name and a hash of
its source, the base seed, the grid's hash). A journal written by another version, analysis or
base seed is never reused silently: :class:`~dosctl.errors.JournalMismatchError`, or
``resume=False`` to start afresh. The workers of the local process pool end when the sweeping
process dies (``PR_SET_PDEATHSIG`` on Linux, a watchdog thread elsewhere).
"""

from __future__ import annotations

import hashlib
import inspect
import itertools
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor, Future, as_completed
from contextlib import nullcontext
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError, JournalMismatchError, OutputError
from ._io import output_lock, remove_stale_temporaries, write_probe, write_text_atomic

if TYPE_CHECKING:
    from concurrent.futures import ProcessPoolExecutor

    import pandas as pd

# numpy, pandas, tqdm and ProcessPoolExecutor (multiprocessing) are imported where they are
# used: ``import dosctl`` imports this module (``dosctl.sweep`` is the function) and should not
# pay for them.

__all__ = ["RESERVED", "point_seed", "process_pool", "sweep", "sweep_points"]

Point = dict[str, Any]

#: Column names sweep writes itself: a grid may not use them (a grid column ``seed`` is the
#: exception: it is that point's own seed and is kept as given), and an analysis may not
#: return them or a grid column's name.
RESERVED = ("seed", "error", "_key", "_origin")


def sweep_points(grid: Mapping[str, Sequence[Any]] | Iterable[Mapping[str, Any]]) -> list[Point]:
    """Expand ``grid`` into a list of points.

    A mapping of name -> values is a Cartesian product (in the mapping's order); an iterable of
    mappings (or a DataFrame) is taken as the explicit list of points.
    """
    import pandas as pd

    if isinstance(grid, pd.DataFrame):
        points = [{str(k): _plain(v) for k, v in row.items()} for _, row in grid.iterrows()]
    elif isinstance(grid, Mapping):
        names = list(grid)
        for name in names:
            vals = grid[name]
            if isinstance(vals, (str, bytes)) or not isinstance(vals, Iterable):
                raise InputError(
                    f"grid[{name!r}] must be a sequence of values; found {type(vals).__name__}"
                )
        values = [list(grid[k]) for k in names]
        points = [dict(zip(names, combo, strict=True)) for combo in itertools.product(*values)]
    else:
        points = [dict(p) for p in grid]
        if not all(isinstance(p, dict) for p in points):
            raise InputError(
                "grid must be a mapping of name -> values or an iterable of mappings"
            )
    return _check_names(points)


def _check_names(points: list[Point]) -> list[Point]:
    """Reject grid columns named like sweep's own columns (``seed`` is the user's own)."""
    for p in points:
        bad = sorted(set(p) & (set(RESERVED) - {"seed"}))
        if bad:
            raise InputError(
                f"grid must not have columns named {bad}: sweep reserves {list(RESERVED)} "
                "(a 'seed' column is kept as the point's own seed)"
            )
    return points


def _plain(v: Any) -> Any:
    """Convert numpy scalars to Python scalars so points serialise to JSON."""
    import numpy as np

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
            out = (
                {str(k): _plain(v) for k, v in result.items()}
                if isinstance(result, Mapping)
                else {"result": _plain(result)}
            )
            clash = sorted(set(out) & (set(point) | set(RESERVED)))
            if clash:
                raise InputError(
                    f"analysis returned columns {clash}, which are grid columns or reserved "
                    f"names of sweep ({', '.join(RESERVED)}); rename them"
                )
            row.update(out)
        except Exception as exc:  # a failing point must not stop the sweep
            row["error"] = f"{type(exc).__name__}: {exc}"
        rows.append(row)
    return rows


def _watch_parent(parent: int) -> None:  # pragma: no cover - runs in a worker
    while True:
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(0.5)


def _die_with_parent(parent: int) -> None:  # pragma: no cover - runs in a worker
    """Pool initializer: end this worker when the process that started the pool dies.

    On Linux the kernel sends SIGTERM on the parent's death (``prctl(PR_SET_PDEATHSIG)``);
    elsewhere a daemon thread polls :func:`os.getppid`. A parent that died before the call is
    caught by comparing ``os.getppid()`` with ``parent``.  A forked worker inherits the
    parent's handlers (``dosctl reproduce`` turns SIGTERM into an exception): here SIGTERM
    ends the worker and SIGINT (Ctrl-C reaches the whole process group) is left to the parent,
    which stops the pool (:func:`stop_pool`).
    """
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    armed = False
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            armed = libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent:
        os._exit(1)
    if not armed:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A local process pool of ``workers`` processes that end when this process dies.

    Parameters
    ----------
    workers : int
        Number of worker processes (>= 1).
    """
    from concurrent.futures import ProcessPoolExecutor

    from .._validate import as_int

    return ProcessPoolExecutor(
        max_workers=as_int("workers", workers, minimum=1),
        initializer=_die_with_parent,
        initargs=(os.getpid(),),
    )


def stop_pool(pool: Executor) -> None:
    """End a local pool now: queued tasks cancelled, running workers terminated.

    ``shutdown(wait=True)`` (what leaving a ``with`` block does) waits for every task already
    running, so an interrupted ``dosctl reproduce`` went on for half a minute after SIGTERM.
    The workers are ended through the pool's process table (``_processes``, not public API).
    """
    workers = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in workers:
        if proc.is_alive():
            proc.terminate()
    for proc in workers:
        proc.join(timeout=5)
        if proc.is_alive():  # pragma: no cover - a worker that ignored SIGTERM
            proc.kill()
            proc.join(timeout=5)


def _analysis_identity(analysis: Callable[..., Any]) -> tuple[str, str]:
    """``(name, source hash)`` of an analysis; the hash is of its source text where available."""
    fn = inspect.unwrap(analysis)
    name = f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', type(fn).__name__)}"
    try:
        text = inspect.getsource(fn)
    except (OSError, TypeError):
        text = repr(analysis)
    return name, hashlib.sha256(text.encode()).hexdigest()[:16]


def _origin(analysis: Callable[..., Any], keys: list[str], seed: int) -> dict[str, Any]:
    """Where a journal line comes from: stored in every line, checked on resume."""
    from .._version import __version__

    name, code = _analysis_identity(analysis)
    grid = hashlib.sha256("\n".join(keys).encode()).hexdigest()[:16]
    return {"dosctl": __version__, "analysis": name, "code": code, "seed": seed, "grid": grid}


#: Fields of a journal line's origin that must match for it to be reused (the grid may differ:
#: a point's row depends only on the point, its seed, the analysis and the code version).
_CHECKED = ("dosctl", "analysis", "code", "seed")


def _read_journal(
    path: Path, origin: dict[str, Any] | None = None
) -> dict[str, dict[str, Any]]:
    done: dict[str, dict[str, Any]] = {}
    if not path.is_file():
        return done
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut by an interruption: that point is redone
        if not (isinstance(row, dict) and "_key" in row):
            continue
        if origin is not None:
            found = row.get("_origin")
            if not isinstance(found, dict):
                raise JournalMismatchError(
                    f"out: the journal {path} has a line without an origin (an older journal "
                    "format); expected lines of "
                    f"{origin['analysis']} (dosctl {origin['dosctl']}). Pass resume=False to "
                    "start afresh (the journal is replaced) or choose another out"
                )
            bad = [k for k in _CHECKED if found.get(k) != origin[k]]
            if bad:
                diff = "; ".join(
                    f"{k}: expected {origin[k]!r}, found {found.get(k)!r}" for k in bad
                )
                raise JournalMismatchError(
                    f"out: the journal {path} was written by another sweep ({diff}). Pass "
                    "resume=False to start afresh (the journal is replaced) or choose another out"
                )
        done[row["_key"]] = row
    return done


def _check_out(out_path: Path) -> None:
    """Fail before any work if ``out`` cannot be written."""
    if out_path.is_dir():
        raise OutputError(f"out must be a CSV file path; found the existing folder {out_path}")
    parent = out_path.parent
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"out must be in a folder; found {parent} is a file")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"out must be in a writable folder; cannot create {parent} ({exc.strerror})"
        ) from None
    problem = write_probe(parent)
    if problem is not None:
        raise OutputError(
            f"out must be in a writable folder; found {parent} is not writable ({problem})"
        )


def sweep(
    analysis: Callable[..., Any],
    grid: Mapping[str, Sequence[Any]] | Iterable[Mapping[str, Any]],
    *,
    executor: Executor | str | None = None,
    progress: bool | None = True,
    out: str | Path | None = None,
    seed: int = 0,
    chunksize: int | None = None,
    resume: bool = True,
    log: Callable[[str], None] | None = None,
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
        Show progress: a tqdm bar on a terminal, and off a terminal a line per finished chunk
        of points through ``log`` when given (``False`` or ``None``: never).
    out : path, optional
        CSV file for the final table. Finished points are journalled to ``<out>.journal.jsonl``
        as they finish; a rerun with the same ``out`` skips them. Checked before any work: an
        existing folder or an unwritable place raises :class:`~dosctl.errors.OutputError`.
        Stale temporaries of killed runs beside ``out`` are removed.
    seed : int
        Base seed mixed into every point's seed (:func:`point_seed`). A grid column named
        ``seed`` overrides it: that point gets exactly the seed it names.
    chunksize : int, optional
        Points per task (default: about 8 tasks per worker).
    resume : bool
        Reuse the journal of an earlier run with the same ``out`` (default). Its lines must come
        from the same dosctl version, analysis (name and source) and ``seed``, else
        :class:`~dosctl.errors.JournalMismatchError`; the grid may differ (points in both grids
        are reused). ``False``: ignore and replace the journal.
    log : callable, optional
        Where the progress lines go off a terminal (``dosctl sweep`` and ``dosctl defend`` pass
        their output; :mod:`dosctl.infra.progress`).

    Returns
    -------
    pandas.DataFrame
        Point columns, ``seed``, result columns and ``error`` (None where the point succeeded),
        in grid order.

    Raises
    ------
    InputError
        On a bad grid or executor.
    OutputError
        If ``out`` cannot be written (before any point is evaluated).
    JournalMismatchError
        If the journal at ``out`` comes from another sweep and ``resume`` is true.
    """
    from .._validate import as_bool, as_int

    points = sweep_points(grid)
    keys = [_key(p) for p in points]
    if len(set(keys)) != len(keys):
        raise InputError("grid has repeated points; every point must be distinct")
    out_path = Path(out) if out is not None else None
    journal = out_path.with_name(out_path.name + ".journal.jsonl") if out_path else None
    resume = as_bool("resume", resume)
    seed = as_int("seed", seed, minimum=0)  # a base seed: recorded in the journal
    origin = _origin(analysis, keys, seed)
    if out_path is not None:
        _check_out(out_path)
    # a second sweep into the same out is refused while this one runs (last writer would win)
    with output_lock(out_path) if out_path is not None else nullcontext():
        return _run(analysis, points, keys, out_path, journal, origin, resume, seed, executor,
                    chunksize, progress, log)


def _run(
    analysis: Callable[..., Any],
    points: list[Point],
    keys: list[str],
    out_path: Path | None,
    journal: Path | None,
    origin: dict[str, Any],
    resume: bool,
    seed: int,
    executor: Executor | str | None,
    chunksize: int | None,
    progress: bool | None,
    log: Callable[[str], None] | None = None,
) -> pd.DataFrame:
    """The sweep itself, once the arguments are checked and ``out`` is held."""
    import pandas as pd

    from .progress import progress_bar

    if out_path is not None and journal is not None:
        remove_stale_temporaries(out_path.parent)
        if not resume:
            journal.unlink(missing_ok=True)
    done = _read_journal(journal, origin) if journal else {}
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
        pool = process_pool(max(1, min(os.cpu_count() or 1, len(todo) or 1)))
    elif isinstance(executor, Executor):
        pool = executor
    else:
        raise InputError(
            f"executor must be a concurrent.futures.Executor, 'serial' or None; found {executor!r}"
        )
    workers = getattr(pool, "_max_workers", os.cpu_count() or 1) if pool else 1
    size = chunksize or max(1, math.ceil(len(todo) / (8 * max(1, int(workers)))))
    chunks = [todo[i : i + size] for i in range(0, len(todo), size)]

    # a bar only on a terminal; off a terminal a line per finished chunk through ``log``
    bar = progress_bar(len(points), "sweep", "point", None if progress else False,
                       log if progress else None, initial=len(done))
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
                    fh.write(json.dumps({**row, "_origin": origin}, default=str) + "\n")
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
    except BaseException:
        if own_pool and pool is not None:
            stop_pool(pool)  # an interrupted sweep ends now, not after its running chunks
        raise
    else:
        if own_pool and pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    finally:
        bar.close()
        if fh is not None:
            fh.close()

    df = pd.DataFrame([done[k] for k in keys]).drop(columns=["_key", "_origin"], errors="ignore")
    if out_path is not None:
        write_text_atomic(out_path, df.to_csv(index=False))
    return df
