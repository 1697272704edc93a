"""Module-level analyses for sweep tests (picklable for process and dask executors)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def noisy_sum(a: float, b: float, seed: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    return {"total": a + b, "draw": float(rng.normal())}


def fails_on_two(a: float) -> dict[str, float]:
    if a == 2:
        raise ValueError("two is not allowed")
    return {"square": a * a}


def counted(a: int, log: str) -> dict[str, int]:
    with Path(log).open("a") as fh:
        fh.write(f"{a} {os.getpid()}\n")
    return {"double": 2 * a}
