"""Slow module-level analyses for the kill tests (picklable for the process pool)."""

from __future__ import annotations

import os
import time
from pathlib import Path


def slow_pid(a: int, pids: str) -> dict[str, int]:
    """Record this worker's pid in the folder ``pids``, then sleep long enough to be killed."""
    Path(pids, str(os.getpid())).touch()
    time.sleep(60)
    return {"pid": os.getpid()}
