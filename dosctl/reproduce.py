"""``dosctl reproduce``: the paper's numerical section (Section VII) on the embedded system."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pandas as pd

from ._io import write_text_atomic
from .config import load_system

__all__ = ["nominal_cost_table", "reproduce"]


def nominal_cost_table(system: str | Path | None = None) -> pd.DataFrame:
    """Expected horizon cost at the initial state, nominal channel, per channel and protocol."""
    cfg = load_system(system)
    rows = []
    for name, design in cfg.designs.items():
        for protocol in ("udp", "tcp"):
            rows.append(
                {
                    "channel": name,
                    "protocol": protocol.upper() + "-like",
                    "paper model": design.expected_cost(protocol),
                    "exact expectation": design.exact_expected_cost(protocol),
                }
            )
    return pd.DataFrame(rows)


def reproduce(
    out: str | Path = "dosctl-output",
    system: str | Path | None = None,
    realizations: int | None = None,
    echo: Callable[[str], None] = print,
) -> dict[str, pd.DataFrame]:
    """Run the reproduction, print the tables through ``echo``, write CSV files to ``out``."""
    cfg = load_system(system)
    echo(f"dosctl reproduce: {cfg.name} ({cfg.path})")
    tables = {"nominal_horizon_cost": nominal_cost_table(system)}
    outdir = Path(out)
    for key, df in tables.items():
        echo(f"\n{key}:\n{df.to_string(index=False, float_format=lambda v: f'{v:.4f}')}")
        write_text_atomic(outdir / f"{key}.csv", df.to_csv(index=False))
    echo(f"\nwrote {len(tables)} file(s) to {outdir}/")
    return tables
