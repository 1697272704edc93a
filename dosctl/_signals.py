"""SIGTERM as an interruption, so that a terminated run records that it was interrupted.

By default SIGTERM ends a Python process without running ``finally`` blocks or ``except``
clauses, so a run killed by ``kill PID`` (or a batch scheduler) would leave its manifest saying
``running``. Inside :func:`terminate_as_interrupt`, SIGTERM raises :class:`Interrupted` (a
``KeyboardInterrupt``, like SIGINT), which the run turns into ``"status": "interrupted"``.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = ["Interrupted", "interrupt_reason", "terminate_as_interrupt"]


class Interrupted(KeyboardInterrupt):
    """The run was ended by a signal (SIGTERM); ``signum`` is the signal's number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def interrupt_reason(exc: BaseException) -> str:
    """``"SIGTERM"``, ``"SIGINT"``: the signal that ended the run (for a manifest)."""
    return signal.Signals(exc.signum).name if isinstance(exc, Interrupted) else "SIGINT"


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Interrupted` (restored on exit).

    Outside the main thread (where Python cannot install signal handlers) nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum: int, frame: FrameType | None) -> None:
        raise Interrupted(signum)

    previous = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
