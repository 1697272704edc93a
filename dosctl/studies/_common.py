"""Small helpers shared by the study modules: a study's system (the paper's by default), ratios.

Argument checks are :mod:`dosctl._validate`'s, as everywhere in dosctl.
"""

from __future__ import annotations

import functools
import math

import pandas as pd

from ..infra.config import SystemConfig, load_system
from ..model.plant import NetworkedPlant


@functools.lru_cache(maxsize=8)
def study_system(path: str | None = None) -> SystemConfig:
    """The system file at ``path`` (``None``: the embedded paper system), loaded once per process.

    The points of a study get the file's path (a plain string, so they pickle and journal); each
    worker loads it once.
    """
    return load_system(path)


def paper_system() -> SystemConfig:
    """The embedded paper system (:func:`dosctl.load_system`), loaded once per process."""
    return study_system(None)


def base_plant(cfg: SystemConfig) -> NetworkedPlant:
    """The plant of the system's first channel entry (whose channel a study then replaces)."""
    return cfg.plants[cfg.channels[0]]


def relative_gain(gain: float, base: float) -> float:
    """``gain / |base|`` (NaN when ``base`` is 0)."""
    return gain / abs(base) if base != 0.0 else math.nan


def ok_rows(df: pd.DataFrame) -> pd.DataFrame:
    """Rows without an error."""
    if "error" not in df:
        return df
    return df[df["error"].isna()]
