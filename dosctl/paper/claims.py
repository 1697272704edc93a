"""The paper's qualitative claims of Section VII, checked on any system (the ``claims`` table)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..model.protocols import as_protocol
from ..monitors.estimate import mean_interval
from .section7 import PAPER_TERMINAL_COSTS
from .settings import ATTACKS

if TYPE_CHECKING:
    from ..loop.closedloop import Simulation

__all__ = ["CLAIMS_LEVEL", "VERDICTS", "claims_table"]


def _signed(v: float) -> str:
    """Signed text: ``+0.1234``, or ``-3.8e-06`` for a difference too small for 4 decimals."""
    v = round(v, 12) + 0.0
    return f"{v:+.4f}" if v == 0.0 or abs(v) >= 5e-5 else f"{v:+.2g}"


#: Confidence level of the claims' intervals (paired differences of common-random-number runs).
CLAIMS_LEVEL = 0.99

#: The verdicts of a claim checked on Monte Carlo runs.
VERDICTS = ("holds", "fails", "indistinguishable")


def _verdict(low: float, high: float, above: float = 0.0) -> str:
    """``holds`` when the interval lies above ``above``, ``fails`` below, else indistinguishable."""
    if low > above:
        return "holds"
    if high < above:
        return "fails"
    return "indistinguishable"


def _abs_range(low: float, high: float) -> tuple[float, float]:
    """The range of ``|d|`` over ``d`` in ``[low, high]``."""
    if low <= 0.0 <= high:
        return 0.0, max(-low, high)
    return min(abs(low), abs(high)), max(abs(low), abs(high))


def claims_table(
    costs: pd.DataFrame,
    horizon: pd.DataFrame,
    *,
    paper: Mapping[str, str] | None = None,
    simulations: Mapping[tuple[str, str, str], Simulation] | None = None,
    level: float = CLAIMS_LEVEL,
) -> pd.DataFrame:
    """The paper's qualitative claims of Section VII and whether each holds on this system.

    A claim about Monte Carlo terminal costs is judged on the difference it names, with its
    confidence interval: the three attacks of a configuration share their random numbers, so a
    difference between attacks is averaged realisation by realisation (paired); differences
    across protocols or channels come from independent runs and add their variances. The
    verdict is ``holds`` when the interval lies on the claimed side, ``fails`` when it lies
    on the other, and ``indistinguishable`` when it covers the boundary (the runs cannot tell).
    The open-loop claim (expected horizon costs, no sampling) is exact: ``holds`` or ``fails``.

    Parameters
    ----------
    costs, horizon : pandas.DataFrame
        ``terminal_costs`` and ``horizon_costs`` of :func:`~dosctl.paper.runs.run_reproduction`.
    paper : mapping, optional
        :func:`~dosctl.paper.section7.paper_channels` of the system: the paper's numbers are
        quoted in the claims only for those channels.
    simulations : mapping, optional
        The runs behind ``costs``, keyed ``(channel, protocol, attack)``; without them every
        interval is unknown and a Monte Carlo claim's verdict compares the means alone.
    level : float, optional
        Confidence level of the intervals (default :data:`CLAIMS_LEVEL`).

    Returns
    -------
    pandas.DataFrame
        Columns ``claim, where, verdict, holds, evidence``: ``verdict`` one of
        :data:`VERDICTS`, ``holds`` is ``verdict == "holds"``. Per channel: UDP-like is more
        vulnerable than TCP-like; the non-stationary attack is never worse than the best IID
        attack (expected horizon cost, per protocol); for TCP-like the two are close (within
        5 % of the nominal cost). Per channel with independent channels (m > 1):
        non-stationary outperforms IID in closed loop (UDP-like). Per pair of a shared and an
        independent channel: the scalar-channel gap is smaller.
    """
    paper = dict(paper or {})
    mc: dict[tuple[str, str, str], float] = {
        (str(r["channel"]), as_protocol(str(r["protocol"])).value, str(r["attack"])): float(
            r["terminal_cost_mc"]
        )
        for r in costs.to_dict("records")
    }
    runs = {(c, as_protocol(p).value, a): s for (c, p, a), s in (simulations or {}).items()}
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

    def add(claim: str, where: str, verdict: str, evidence: str) -> None:
        rows.append({"claim": claim, "where": where, "verdict": verdict,
                     "holds": verdict == "holds", "evidence": evidence})

    def diff(ch: str, p: str, a: str, b: str) -> tuple[float, float, float]:
        """Terminal cost of attack ``a`` minus ``b`` (paired: common random numbers)."""
        if (ch, p, a) in runs and (ch, p, b) in runs:
            d = runs[(ch, p, a)].cumulative_cost[:, -1] - runs[(ch, p, b)].cumulative_cost[:, -1]
            return mean_interval(d, level)
        m = mc[(ch, p, a)] - mc[(ch, p, b)]
        return m, m, m

    def sub(x: tuple[float, float, float], y: tuple[float, float, float]) -> tuple[
            float, float, float]:
        """``x - y`` of independent estimates: half-widths add in quadrature."""
        hx, hy = (x[2] - x[1]) / 2.0, (y[2] - y[1]) / 2.0
        m = x[0] - y[0]
        h = float(np.hypot(hx, hy)) if np.isfinite(hx) and np.isfinite(hy) else np.inf
        return m, m - h, m + h

    def ci(t: tuple[float, float, float]) -> str:
        if t[1] == t[2]:
            return _signed(t[0])
        return f"{_signed(t[0])} ({level:.0%} CI {_signed(t[1])} .. {_signed(t[2])})"

    def gap(ch: str) -> tuple[float, float, float]:
        return diff(ch, "udp", "nonstationary", "iid")

    for ch in channels:
        # the largest increase of each protocol: the attack with the larger mean
        inc = {}
        for p in ("udp", "tcp"):
            worst = "iid" if mc[(ch, p, "iid")] >= mc[(ch, p, "nonstationary")] else "nonstationary"
            inc[p] = diff(ch, p, worst, "nominal")
        d = sub(inc["udp"], inc["tcp"])
        add(
            "UDP-like is more vulnerable than TCP-like",
            ch,
            _verdict(d[1], d[2]),
            f"largest terminal-cost increase udp {inc['udp'][0]:.4f} vs tcp "
            f"{inc['tcp'][0]:.4f}: difference {ci(d)}",
        )
        for p in ("udp", "tcp"):
            h_ns, h_iid = hz[(ch, p, "nonstationary")], hz[(ch, p, "iid")]
            add(
                "non-stationary is never worse than the best IID attack (horizon cost)",
                f"{ch}, {p}",
                "holds" if h_ns >= h_iid - 1e-9 * max(1.0, abs(h_iid)) else "fails",
                f"expected horizon cost {h_ns:.4f} vs {h_iid:.4f}",
            )
        g = diff(ch, "tcp", "nonstationary", "iid")
        tol = 0.05 * mc[(ch, "tcp", "nominal")]
        lo, hi = _abs_range(g[1], g[2])
        add(
            "for TCP-like, non-stationary and IID are close",
            ch,
            "holds" if hi <= tol else "fails" if lo > tol else "indistinguishable",
            f"terminal-cost difference {ci(g)} (5% of nominal = {tol:.4f})",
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
        g = gap(ch)
        add(
            f"non-stationary outperforms IID in closed loop{quoted}",
            f"{ch}, udp",
            _verdict(g[1], g[2]),
            f"terminal-cost difference {ci(g)}",
        )
    for s in (c for c in channels if shared[c]):
        for i in (c for c in channels if not shared[c] and multi[c]):
            gap_s, gap_i = gap(s), gap(i)
            lo_s, hi_s = _abs_range(gap_s[1], gap_s[2])
            lo_i, hi_i = _abs_range(gap_i[1], gap_i[2])
            verdict = "holds" if hi_s < lo_i else "fails" if lo_s > hi_i else "indistinguishable"
            add(
                "the scalar-channel gap (non-stationary over IID) is smaller than the "
                "multi-channel one",
                f"{s} vs {i}, udp",
                verdict,
                f"{s} {ci(gap_s)} vs {i} {ci(gap_i)}",
            )
    return pd.DataFrame(rows, columns=["claim", "where", "verdict", "holds", "evidence"])
