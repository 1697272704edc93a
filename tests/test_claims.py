"""The claims of Section VII judged on paired differences with their confidence intervals."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest

from dosctl.paper.claims import VERDICTS, _abs_range, _verdict, claims_table

R = 400


@dataclass
class _Run:
    """What claims_table reads of a Simulation: the cumulative cost per realisation."""

    cumulative_cost: np.ndarray


def _tables(shift: dict[tuple[str, str, str], float], noise: float, seed: int = 0) -> tuple[
        pd.DataFrame, pd.DataFrame, dict[tuple[str, str, str], _Run]]:
    rng = np.random.default_rng(seed)
    base = {("sh", p): 10.0 + rng.normal(size=R) for p in ("udp", "tcp")}
    base |= {("ind", p): 12.0 + rng.normal(size=R) for p in ("udp", "tcp")}
    sims, rows = {}, []
    for (ch, p), b in base.items():
        for a in ("nominal", "iid", "nonstationary"):
            c = b + shift.get((ch, p, a), 0.0) + noise * rng.normal(size=R)
            sims[(ch, p, a)] = _Run(c[:, None])
            rows.append({"channel": ch, "protocol": p, "attack": a,
                         "terminal_cost_mc": float(c.mean())})
    horizon = pd.DataFrame([
        {"channel": ch, "protocol": p, "shared_channel": ch == "sh",
         "horizon_cost_nominal": 1.0, "horizon_cost_iid": 2.0, "horizon_cost_nonstationary": 2.0,
         "iid_alpha_0": 0.6, "iid_alpha_1": np.nan if ch == "sh" else 0.6}
        for ch in ("sh", "ind") for p in ("udp", "tcp")
    ])
    return pd.DataFrame(rows), horizon, sims


def _by(df: pd.DataFrame, claim: str, where: str) -> str:
    row = df[df.claim.str.startswith(claim) & (df["where"] == where)]
    assert len(row) == 1
    return str(row["verdict"].iloc[0])


def test_verdicts_follow_the_intervals() -> None:
    assert _verdict(0.1, 0.3) == "holds" and _verdict(-0.3, -0.1) == "fails"
    assert _verdict(-0.1, 0.1) == "indistinguishable"
    assert _abs_range(-1.0, 2.0) == (0.0, 2.0) and _abs_range(-3.0, -1.0) == (1.0, 3.0)


def test_clear_differences_hold_or_fail_and_ties_are_indistinguishable() -> None:
    # udp attacks raise the cost by 1.0, tcp by 0.2: udp is more vulnerable (holds); the
    # independent non-stationary attack gains 0.5 over IID in closed loop (holds) while the
    # shared one gains nothing: the scalar gap is smaller (holds)
    shift = {("sh", "udp", "iid"): 1.0, ("sh", "udp", "nonstationary"): 1.0,
             ("sh", "tcp", "iid"): 0.2, ("sh", "tcp", "nonstationary"): 0.2,
             ("ind", "udp", "iid"): 1.0, ("ind", "udp", "nonstationary"): 1.5,
             ("ind", "tcp", "iid"): 0.2, ("ind", "tcp", "nonstationary"): 0.2}
    costs, horizon, sims = _tables(shift, noise=0.05)
    df = claims_table(costs, horizon, simulations=sims)
    assert set(df["verdict"]) <= set(VERDICTS) and (df["holds"] == (df["verdict"] == "holds")).all()
    assert _by(df, "UDP-like is more vulnerable", "sh") == "holds"
    assert _by(df, "non-stationary outperforms IID", "ind, udp") == "holds"
    assert _by(df, "the scalar-channel gap", "sh vs ind, udp") == "holds"
    assert _by(df, "for TCP-like, non-stationary and IID are close", "ind") == "holds"
    # reversed: tcp raised more than udp, the independent non-stationary attack loses 0.5
    rev = {k: (0.2 if k[1] == "udp" else 1.0) for k in shift}
    rev[("ind", "udp", "nonstationary")] = -0.3
    costs, horizon, sims = _tables(rev, noise=0.05)
    df = claims_table(costs, horizon, simulations=sims)
    assert _by(df, "UDP-like is more vulnerable", "sh") == "fails"
    assert _by(df, "non-stationary outperforms IID", "ind, udp") == "fails"
    # a tie (the paper system's case: both gaps zero) is no evidence either way
    tie = {k: 0.5 for k in shift}
    costs, horizon, sims = _tables(tie, noise=0.05)
    df = claims_table(costs, horizon, simulations=sims)
    assert _by(df, "the scalar-channel gap", "sh vs ind, udp") == "indistinguishable"
    assert _by(df, "non-stationary outperforms IID", "ind, udp") == "indistinguishable"


@pytest.mark.parametrize("seed", range(3))
def test_paired_interval_is_the_monte_carlo_interval_of_the_difference(seed: int) -> None:
    # the reported interval covers the true difference (0.5) and is the paired one: far
    # narrower than the unpaired interval of two unit-variance samples
    shift = {("ind", "udp", "nonstationary"): 0.5}
    costs, horizon, sims = _tables(shift, noise=0.05, seed=seed)
    df = claims_table(costs, horizon, simulations=sims)
    ev = df[df.claim.str.startswith("non-stationary outperforms")]["evidence"].iloc[0]
    lo, hi = (float(v) for v in ev.split("CI ")[1].rstrip(")").split(" .. "))
    assert lo < 0.5 < hi and hi - lo < 0.1 < 2 * 2.576 * np.sqrt(2.0 / R)
