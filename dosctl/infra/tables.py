"""The one table formatter of dosctl: fixed precision text (CLI) and markdown (README, docs)."""

from __future__ import annotations

import pandas as pd

__all__ = ["DIGITS", "format_html", "format_markdown", "format_table"]

#: Decimals shown for floats in every table dosctl prints.
DIGITS = 4


def _cell(value: object, digits: int) -> str:
    if isinstance(value, float):
        return "—" if value != value else f"{value:.{digits}f}"
    return str(value)


def format_table(df: pd.DataFrame, digits: int = DIGITS) -> str:
    """A table as printed by the CLI: no index, floats at ``digits`` decimals.

    Parameters
    ----------
    df : DataFrame
        The table.
    digits : int
        Decimals of float cells.
    """
    return df.to_string(index=False, float_format=lambda v: f"{v:.{digits}f}")


def format_markdown(df: pd.DataFrame, digits: int = DIGITS) -> str:
    """A pipe (markdown) table with fixed precision; NaN shows as an em dash.

    Parameters
    ----------
    df : DataFrame
        The table.
    digits : int
        Decimals of float cells.
    """
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += [
        "| " + " | ".join(_cell(v, digits).replace("|", "\\|") for v in row) + " |"
        for row in df.itertuples(index=False)
    ]
    return "\n".join(lines)


def format_html(df: pd.DataFrame, digits: int = DIGITS) -> str:
    """An HTML table with fixed precision (notebooks and the documentation site).

    Parameters
    ----------
    df : DataFrame
        The table.
    digits : int
        Decimals of float cells.
    """
    return df.to_html(
        index=False, float_format=lambda v: f"{v:.{digits}f}", na_rep="—", border=0,
        classes="dosctl-table",
    )
