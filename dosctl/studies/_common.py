"""Small helpers shared by the study modules: the paper system, argument checks, ratios."""

from __future__ import annotations

import functools
import math
from typing import Any

import pandas as pd

from ..config import SystemConfig, load_system
from ..errors import InputError


@functools.lru_cache(maxsize=1)
def paper_system() -> SystemConfig:
    """The embedded paper system (:func:`dosctl.load_system`), loaded once per process."""
    return load_system()


def positive(name: str, value: Any) -> float:
    """``value`` as a positive finite float, or :class:`InputError` naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a positive number; found {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise InputError(f"{name} must be a positive finite number; found {v!r}")
    return v


def probability(name: str, value: Any) -> float:
    """``value`` as a float in ``[0, 1]``, or :class:`InputError` naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a probability in [0, 1]; found {value!r}") from None
    if not 0.0 <= v <= 1.0:
        raise InputError(f"{name} must be a probability in [0, 1]; found {v!r}")
    return v


def relative_gain(gain: float, base: float) -> float:
    """``gain / |base|`` (NaN when ``base`` is 0)."""
    return gain / abs(base) if base != 0.0 else math.nan


def ok_rows(df: pd.DataFrame) -> pd.DataFrame:
    """Rows without an error."""
    if "error" not in df:
        return df
    return df[df["error"].isna()]
