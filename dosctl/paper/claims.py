"""The paper's qualitative claims of Section VII, checked on any system (the ``claims`` table)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

from ..protocols import as_protocol
from .section7 import PAPER_TERMINAL_COSTS
from .settings import ATTACKS

__all__ = ["claims_table"]


def _signed(v: float) -> str:
    """Signed text: ``+0.1234``, or ``-3.8e-06`` for a difference too small for 4 decimals."""
    v = round(v, 12) + 0.0
    return f"{v:+.4f}" if v == 0.0 or abs(v) >= 5e-5 else f"{v:+.2g}"


def claims_table(
    costs: pd.DataFrame, horizon: pd.DataFrame, *, paper: Mapping[str, str] | None = None
) -> pd.DataFrame:
    """The paper's qualitative claims of Section VII and whether each holds on this system.

    Parameters
    ----------
    costs, horizon : pandas.DataFrame
        ``terminal_costs`` and ``horizon_costs`` of :func:`~dosctl.paper.runs.run_reproduction`.
    paper : mapping, optional
        :func:`~dosctl.paper.section7.paper_channels` of the system: the paper's numbers are
        quoted in the claims only for those channels.

    Returns
    -------
    pandas.DataFrame
        Columns ``claim, where, holds, evidence``. Per channel: UDP-like is more vulnerable
        than TCP-like; the non-stationary attack is never worse than the best IID attack
        (expected horizon cost, per protocol); for TCP-like the two are close. Per channel with
        independent channels (m > 1): non-stationary outperforms IID in closed loop (UDP-like).
        Per pair of a shared and an independent channel: the scalar-channel gap is smaller.
    """
    paper = dict(paper or {})
    mc: dict[tuple[str, str, str], float] = {
        (str(r["channel"]), as_protocol(str(r["protocol"])).value, str(r["attack"])): float(
            r["terminal_cost_mc"]
        )
        for r in costs.to_dict("records")
    }
    records: list[dict[str, Any]] = [
        {str(k): v for k, v in r.items()} for r in horizon.to_dict("records")
    ]
    hz = {
        (str(r["channel"]), as_protocol(str(r["protocol"])).value, a): float(
            r[f"horizon_cost_{a}"]
        )
        for r in records
        for a in ATTACKS
    }
    alphas = [c for c in horizon.columns if c.startswith("iid_alpha_")]
    shared = {str(r["channel"]): bool(r["shared_channel"]) for _, r in horizon.iterrows()}
    multi = {
        str(r["channel"]): int(r[alphas].notna().sum()) > 1 for _, r in horizon.iterrows()
    }
    channels = list(dict.fromkeys(str(c) for c in horizon["channel"]))
    rows = []

    def add(claim: str, where: str, holds: bool, evidence: str) -> None:
        rows.append({"claim": claim, "where": where, "holds": bool(holds), "evidence": evidence})

    def gap(ch: str) -> float:
        return mc[(ch, "udp", "nonstationary")] - mc[(ch, "udp", "iid")]

    for ch in channels:
        inc = {
            p: max(mc[(ch, p, "iid")], mc[(ch, p, "nonstationary")]) - mc[(ch, p, "nominal")]
            for p in ("udp", "tcp")
        }
        add(
            "UDP-like is more vulnerable than TCP-like",
            ch,
            inc["udp"] > inc["tcp"],
            f"largest terminal-cost increase UDP {inc['udp']:.4f} vs TCP {inc['tcp']:.4f}",
        )
        for p in ("udp", "tcp"):
            h_ns, h_iid = hz[(ch, p, "nonstationary")], hz[(ch, p, "iid")]
            add(
                "non-stationary is never worse than the best IID attack (horizon cost)",
                f"{ch}, {p.upper()}",
                h_ns >= h_iid - 1e-9 * max(1.0, abs(h_iid)),
                f"expected horizon cost {h_ns:.4f} vs {h_iid:.4f}",
            )
        gap_tcp = mc[(ch, "tcp", "nonstationary")] - mc[(ch, "tcp", "iid")]
        add(
            "for TCP-like, non-stationary and IID are close",
            ch,
            abs(gap_tcp) <= 0.05 * mc[(ch, "tcp", "nominal")],
            f"terminal-cost difference {_signed(gap_tcp)} (5% of nominal = "
            f"{0.05 * mc[(ch, 'tcp', 'nominal')]:.4f})",
        )
    for ch in channels:
        if shared[ch] or not multi[ch]:
            continue
        quoted = ""
        if paper.get(ch) == "independent":
            quoted = (
                f" (paper: {PAPER_TERMINAL_COSTS[('independent', 'udp', 'nonstationary')]} vs "
                f"{PAPER_TERMINAL_COSTS[('independent', 'udp', 'iid')]})"
            )
        add(
            f"non-stationary outperforms IID in closed loop{quoted}",
            f"{ch}, UDP",
            gap(ch) > 0,
            f"terminal-cost difference {_signed(gap(ch))}",
        )
    for s in (c for c in channels if shared[c]):
        for i in (c for c in channels if not shared[c] and multi[c]):
            gap_s, gap_i = gap(s), gap(i)
            vacuous = " (both zero: holds vacuously)" if max(abs(gap_s), abs(gap_i)) < 1e-12 else ""
            add(
                "the scalar-channel gap (non-stationary over IID) is smaller than the "
                "multi-channel one",
                f"{s} vs {i}, UDP",
                abs(gap_s) <= abs(gap_i),
                f"{s} {_signed(gap_s)} vs {i} {_signed(gap_i)}{vacuous}",
            )
    return pd.DataFrame(rows, columns=["claim", "where", "holds", "evidence"])
