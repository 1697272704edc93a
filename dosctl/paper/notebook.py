"""Helpers of the notebooks: fixed-precision numbers and tables, and the direct attack term.

Every table a notebook prints goes through :func:`show` (the one table formatter,
:func:`dosctl.infra.tables.format_table`), every number through :func:`num`, so that the outputs
nbval compares are the same text on every machine: rounding noise near zero prints as
``0.0000``, never ``-0.0000``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from .._validate import FloatArray
from ..infra.tables import DIGITS, format_html, format_table
from ..model.design import MPCDesign
from ..model.protocols import Protocol

__all__ = ["direct_term", "num", "show", "table"]


def num(v: Any, digits: int = DIGITS) -> str:
    """``v`` as fixed-decimal text; a value that rounds to zero prints without a sign.

    Parameters
    ----------
    v : float
        The number.
    digits : int, optional
        Decimals (default :data:`dosctl.infra.tables.DIGITS`, 4).
    """
    s = f"{float(v):.{digits}f}"
    return s[1:] if s.startswith("-") and float(s) == 0.0 else s


def _unsigned_zero(v: Any, digits: int) -> Any:
    if isinstance(v, float) and math.isfinite(v) and round(v, digits) == 0.0:
        return 0.0
    return v


def table(
    df: pd.DataFrame, digits: int = DIGITS, na_rep: str | None = None, *, index: bool = False
) -> str:
    """A table as the notebooks print it: :func:`dosctl.infra.tables.format_table` at ``digits``.

    No index unless ``index`` (then it becomes the first column, its header the index name);
    float cells that round to zero lose their sign.

    Parameters
    ----------
    df : pandas.DataFrame
        The table.
    digits : int, optional
        Decimals of float cells (default 4).
    na_rep : str, optional
        Text of missing cells (default: as :func:`~dosctl.infra.tables.format_table` prints them).
    index : bool, optional
        Show the index (row labels) as the first column (default ``False``).
    """
    return format_table(_cells(df, digits, na_rep, index), digits)


def _cells(df: pd.DataFrame, digits: int, na_rep: str | None, index: bool) -> pd.DataFrame:
    if index:
        df = df.reset_index(names=[n if n is not None else "" for n in df.index.names])
    cells = df.apply(lambda col: col.map(lambda v: _unsigned_zero(v, digits)))
    if na_rep is not None:
        cells = cells.astype(object).where(cells.notna(), na_rep)
    return cells


def show(
    df: pd.DataFrame, digits: int = DIGITS, na_rep: str | None = None, *, index: bool = False
) -> None:
    """Show ``df``: in a notebook as an HTML table with :func:`table` as its text form, else print.

    Both forms carry the same fixed-precision cells, so nbval compares the same text on every
    machine and the rendered notebooks (and the documentation site) show HTML tables.

    Parameters
    ----------
    df : pandas.DataFrame
        The table.
    digits : int, optional
        Decimals of float cells (default 4).
    na_rep : str, optional
        Text of missing cells.
    index : bool, optional
        Show the index as the first column.
    """
    cells = _cells(df, digits, na_rep, index)
    text = format_table(cells, digits)
    try:
        from IPython import get_ipython
    except ImportError:  # no IPython: a plain interpreter
        print(text)
        return
    shell = get_ipython()
    if shell is None or getattr(shell, "kernel", None) is None:
        print(text)
        return
    from IPython.display import display

    display({"text/plain": text, "text/html": format_html(cells, digits)}, raw=True)


def direct_term(
    design: MPCDesign, protocol: Protocol | str, x: Any, alpha: FloatArray | float
) -> FloatArray:
    """The attack term from the expected cost itself: ``E[J](alpha) - const`` (no closed form).

    The reference against which the notebooks check ``f`` (label ``eq:f-UDP``) and ``g``
    (label ``eq:g-TCP``): :meth:`dosctl.MPCDesign.expected_cost` at each scalar attack mean,
    minus the constant of :meth:`dosctl.MPCDesign.attack_quadratic`.

    Parameters
    ----------
    design : MPCDesign
        The design.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    x : array_like
        The state ``X_k``.
    alpha : float or array_like
        Scalar attack mean(s).

    Returns
    -------
    ndarray
        One value per mean.
    """
    q = design.attack_quadratic(protocol, x)
    means = np.atleast_1d(alpha)
    return np.array([design.expected_cost(protocol, x, float(a)) for a in means]) - q.const
