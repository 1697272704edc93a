"""Progress of long work: a tqdm bar on a terminal, a line per stage in a log.

A bar redraws itself in place, which a terminal shows and a log file or a pipe turns into
noise, so tqdm stays quiet off a terminal (``disable=None``). A run that takes minutes should
still say how far it is in a log: :func:`progress_bar` gives the bar on a terminal and, given
a ``log`` (``print`` or the caller's ``echo``), one line per finished stage elsewhere.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

__all__ = ["StageLog", "progress_bar"]


class StageLog:
    """The off-terminal stand-in of a tqdm bar: one line per :meth:`update`.

    Parameters
    ----------
    total : int
        Number of stages.
    desc : str
        What runs (the first word of each line).
    unit : str
        What a stage is (``"run"``, ``"point"``).
    log : callable
        Where each line goes.
    initial : int, optional
        Stages already done (a resumed sweep's journalled points).
    """

    def __init__(
        self, total: int, desc: str, unit: str, log: Callable[[str], None], initial: int = 0
    ) -> None:
        self.total, self.desc, self.unit, self.log = total, desc, unit, log
        self.n = initial
        self._t0 = time.perf_counter()

    def update(self, n: int = 1) -> None:
        """Record ``n`` finished stages and say so."""
        self.n += n
        elapsed = time.perf_counter() - self._t0
        self.log(f"{self.desc}: {self.n}/{self.total} {self.unit}s done ({elapsed:.1f} s)")

    def close(self) -> None:
        """Nothing to close (the bar's interface)."""


def progress_bar(
    total: int,
    desc: str,
    unit: str,
    progress: bool | None,
    log: Callable[[str], None] | None = None,
    initial: int = 0,
) -> Any:
    """A tqdm bar on a terminal; off a terminal a :class:`StageLog` when ``log`` is given.

    Parameters
    ----------
    total : int
        Number of stages.
    desc, unit : str
        The bar's label and unit.
    progress : bool or None
        ``True``/``False`` force the bar on or off; ``None``: the bar on a terminal, else
        the stage lines (if ``log``), else nothing.
    log : callable, optional
        Where the stage lines go off a terminal.
    initial : int, optional
        Stages already done when it starts (default 0).

    Returns
    -------
    tqdm or StageLog
        An object with ``update(n)`` and ``close()``.
    """
    from tqdm import tqdm

    if progress is None and log is not None and not sys.stderr.isatty():
        return StageLog(total, desc, unit, log, initial)
    return tqdm(total=total, desc=desc, unit=unit, leave=False, initial=initial,
                disable=None if progress is None or progress else True)
