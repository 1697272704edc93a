"""`dosctl reproduce` end to end: files, tables, Monte Carlo vs exact, README freshness."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dosctl.cli import main
from tools.readme import errata_block, findings_block, render, terminal_cost_block

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def outdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rep") / "out"
    assert main(["reproduce", "--out", str(out)]) == 0
    return out


def test_files_written_atomically(outdir: Path) -> None:
    names = sorted(p.name for p in outdir.iterdir())
    for stem in ("terminal_costs", "horizon_costs", "detection", "claims"):
        assert f"{stem}.csv" in names
    assert sum(n.endswith(".png") for n in names) == 4
    assert not [n for n in names if n.endswith(".tmp") or n.startswith(".")]


def test_terminal_costs_table(outdir: Path) -> None:
    df = pd.read_csv(outdir / "terminal_costs.csv")
    assert len(df) == 12 and df["paper_terminal_cost"].notna().all()
    fixed = df[df.attack != "nonstationary"]
    # Monte Carlo agrees with the exact moment recursion within its 99% interval
    assert ((fixed["terminal_cost_exact"] >= fixed["terminal_cost_ci99_low"])
            & (fixed["terminal_cost_exact"] <= fixed["terminal_cost_ci99_high"])).all()
    # every attack raises the cost over nominal, in both protocols and channels
    piv = df.pivot_table(index=["channel", "protocol"], columns="attack", values="terminal_cost_mc")
    assert (piv["iid"] > piv["nominal"]).all() and (piv["nonstationary"] > piv["nominal"]).all()


def test_horizon_costs_and_claims(outdir: Path) -> None:
    hz = pd.read_csv(outdir / "horizon_costs.csv")
    assert hz["ns_certified"].all()
    assert (hz["horizon_cost_nonstationary"] >= hz["horizon_cost_iid"] - 1e-9).all()
    assert (hz["horizon_cost_iid"] >= hz["horizon_cost_nominal"]).all()
    claims = pd.read_csv(outdir / "claims.csv")
    never_worse = claims[claims.claim.str.startswith("non-stationary is never worse")]
    assert len(never_worse) == 4 and never_worse.holds.all()


def test_detection_table(outdir: Path) -> None:
    det = pd.read_csv(outdir / "detection.csv")
    exact = det.dropna(subset=["alarm_probability_exact"])
    # Monte Carlo alarm rate within 4 standard errors of the exact probability (1000 runs)
    p = exact["alarm_probability_exact"].to_numpy()
    se = np.sqrt(p * (1 - p) / 1000)
    assert np.all(np.abs(exact["alarm_rate_mc"].to_numpy() - p) <= 4 * se + 1e-12)


def test_readme_blocks_are_current(outdir: Path) -> None:
    costs = pd.read_csv(outdir / "terminal_costs.csv")
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    fresh = render(readme, {"terminal-costs": terminal_cost_block(costs),
                            "errata": errata_block(), "findings": findings_block()})
    assert fresh == readme, "README is stale: run `uv run python tools/readme.py`"
