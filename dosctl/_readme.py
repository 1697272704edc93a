"""Regenerate the generated blocks of README.md from runs of the code.

Blocks are delimited by ``<!-- generated:NAME -->`` and ``<!-- /generated:NAME -->``. Run from
the repository root::

    uv run python -m dosctl._readme

The test suite checks that the blocks equal what the code produces now.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from pathlib import Path

import pandas as pd

__all__ = ["BLOCKS", "errata_block", "render", "terminal_cost_block"]


def _md(df: pd.DataFrame, digits: int = 4) -> str:
    """A pipe table with fixed precision (no dependency on tabulate)."""
    cols = [str(c) for c in df.columns]

    def cell(v: object) -> str:
        if isinstance(v, float):
            return "—" if v != v else f"{v:.{digits}f}"
        return str(v).replace("|", "\\|")

    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines)


def terminal_cost_block(costs: pd.DataFrame | None = None) -> str:
    """Paper vs ours: the terminal-cost table of ``dosctl reproduce``."""
    if costs is None:
        from .reproduce import run_reproduction

        costs = run_reproduction().terminal_costs
    view = costs.rename(columns={"ours (MC)": "ours (Monte Carlo)", "exact": "ours (exact)"})
    view = view[["channel", "protocol", "attack", "paper", "ours (Monte Carlo)",
                 "99% CI low", "99% CI high", "ours (exact)"]]
    return _md(view)


def errata_block() -> str:
    """The errata found in the paper's closed forms (``dosctl.errata()``), one line each."""
    from .errata import errata

    df = errata()
    df = df[df["status"] == "erratum"]
    rows = pd.DataFrame({
        "label": df["label"],
        "corrected": df["corrected"],
        "witness (live)": df["witness"],
    })
    return _md(rows)


BLOCKS: dict[str, Callable[[], str]] = {
    "terminal-costs": terminal_cost_block,
    "errata": errata_block,
}


def render(text: str, blocks: dict[str, str]) -> str:
    """Replace each generated block of ``text`` by ``blocks[name]``."""
    for name, body in blocks.items():
        tag = re.escape(name)
        pattern = re.compile(
            rf"(<!-- generated:{tag} -->\n)(?:.*?\n)?(<!-- /generated:{tag} -->)", re.S
        )
        if not pattern.search(text):
            raise KeyError(f"README has no generated block {name!r}")
        def fill(m: re.Match[str], body: str = body) -> str:
            return m.group(1) + body + "\n" + m.group(2)

        text = pattern.sub(fill, text)
    return text


def main() -> None:
    """Rewrite README.md in the current folder (atomically)."""
    from ._io import write_text_atomic

    path = Path("README.md")
    text = render(path.read_text(encoding="utf-8"), {k: f() for k, f in BLOCKS.items()})
    write_text_atomic(path, text)
    print(f"updated {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
