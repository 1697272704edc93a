"""One description of a study (point function, default grid, summary) and one way to run it.

A :class:`Study` names a point function (module level, so picklable for process and dask
executors; plain values in, one flat ``dict`` of plain values out: one tidy row), the factory
of its default grid and, optionally, the reduction of its table to a small summary.
:func:`run_study` evaluates it with :func:`dosctl.sweep`; a study is also callable with
the same arguments, which is how :data:`dosctl.studies.regime_study` and its siblings are used.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from ..errors import InputError
from ..infra.sweep import sweep

__all__ = ["Grid", "Study", "run_study"]

#: A grid of :func:`dosctl.sweep`: axis name -> values (Cartesian product) or points.
Grid = Mapping[str, Sequence[Any]] | Iterable[Mapping[str, Any]]


@dataclass(frozen=True)
class Study:
    """A parameter study: what to evaluate, where by default, and how to summarise it.

    Parameters
    ----------
    name : str
        Short name (as used by ``dosctl sweep NAME``).
    point : callable
        The point function ``point(**grid_point) -> dict`` (module level: picklable).
    grid : callable
        Factory of the default grid (no arguments).
    summary : callable, optional
        Reduction of the study's table to a small summary table.
    """

    name: str
    point: Callable[..., dict[str, Any]]
    grid: Callable[[], Grid]
    summary: Callable[[pd.DataFrame], pd.DataFrame] | None = None

    def __call__(
        self,
        executor: Executor | str | None = None,
        grid: Grid | None = None,
        *,
        progress: bool | None = False,
        out: str | Path | None = None,
        seed: int = 0,
        log: Callable[[str], None] | None = None,
    ) -> pd.DataFrame:
        """Run the study: :func:`run_study` with this study.

        Parameters
        ----------
        executor : Executor, "serial" or None
            As for :func:`dosctl.sweep` (``None``: a local process pool).
        grid : mapping or iterable of mappings, optional
            Points (default: the study's own grid).
        progress : bool or None, optional
            Progress bar (default off).
        out : path, optional
            CSV output with a resumable journal (see :func:`dosctl.sweep`).
        seed : int, optional
            Base seed of the sweep.
        log : callable, optional
            Where the progress lines go off a terminal (see :func:`dosctl.sweep`).

        Returns
        -------
        pandas.DataFrame
            One row per point: the point, ``seed``, ``error`` and the point function's columns.
        """
        return run_study(self, executor, grid, progress=progress, out=out, seed=seed, log=log)

    def summarise(self, df: pd.DataFrame) -> pd.DataFrame:
        """The study's summary of its table ``df``.

        Parameters
        ----------
        df : pandas.DataFrame
            A table returned by the study.

        Raises
        ------
        InputError
            If the study has no summary.
        """
        if self.summary is None:
            raise InputError(f"study {self.name!r} has no summary")
        return self.summary(df)


def run_study(
    study: Study,
    executor: Executor | str | None = None,
    grid: Grid | None = None,
    *,
    progress: bool | None = False,
    out: str | Path | None = None,
    seed: int = 0,
    log: Callable[[str], None] | None = None,
) -> pd.DataFrame:
    """Evaluate ``study.point`` over ``grid`` (default ``study.grid()``) with the sweep.

    Parameters
    ----------
    study : Study
        The study.
    executor : Executor, "serial" or None
        As for :func:`dosctl.sweep` (``None``: a local process pool).
    grid : mapping or iterable of mappings, optional
        Points (default: the study's own grid).
    progress : bool or None, optional
        Progress bar (default off).
    out : path, optional
        CSV output with a resumable journal (see :func:`dosctl.sweep`).
    seed : int, optional
        Base seed of the sweep.
    log : callable, optional
        Where the progress lines go off a terminal (see :func:`dosctl.sweep`).

    Returns
    -------
    pandas.DataFrame
        One row per point: the point, ``seed``, ``error`` and the point function's columns.
    """
    points = study.grid() if grid is None else grid
    return sweep(study.point, points, executor=executor, progress=progress, out=out, seed=seed,
                 log=log)
