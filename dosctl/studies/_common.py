"""Small helpers shared by the study modules: the paper system, ratios.

Argument checks are :mod:`dosctl._validate`'s, as everywhere in dosctl.
"""

from __future__ import annotations

import functools
import math

import pandas as pd

from ..infra.config import SystemConfig, load_system


@functools.lru_cache(maxsize=1)
def paper_system() -> SystemConfig:
    """The embedded paper system (:func:`dosctl.load_system`), loaded once per process."""
    return load_system()


def relative_gain(gain: float, base: float) -> float:
    """``gain / |base|`` (NaN when ``base`` is 0)."""
    return gain / abs(base) if base != 0.0 else math.nan


def ok_rows(df: pd.DataFrame) -> pd.DataFrame:
    """Rows without an error."""
    if "error" not in df:
        return df
    return df[df["error"].isna()]
