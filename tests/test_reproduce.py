"""`dosctl reproduce` end to end: files, tables, Monte Carlo vs exact, README freshness."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dosctl.cli import main
from tools.readme import (
    benchmark_block,
    bursty_block,
    errata_block,
    findings_block,
    memory_block,
    render,
    terminal_cost_block,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def outdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rep") / "out"
    assert main(["reproduce", "--out", str(out)]) == 0
    return out


def test_files_written_atomically(outdir: Path) -> None:
    names = sorted(p.name for p in outdir.iterdir())
    for stem in ("terminal_costs", "horizon_costs", "detection", "claims", "memory"):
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
    memory = pd.read_csv(outdir / "memory.csv")
    fresh = render(readme, {"terminal-costs": terminal_cost_block(costs),
                            "errata": errata_block(), "findings": findings_block(),
                            "memory": memory_block(memory), "benchmark": benchmark_block(),
                            "bursty": bursty_block()})
    assert fresh == readme, "README is stale: run `uv run python tools/readme.py`"


def test_memory_table(outdir: Path) -> None:
    from dosctl.paper.reproduce import PAPER_TERMINAL_COSTS, READINGS, READINGS_REALIZATIONS

    mem = pd.read_csv(outdir / "memory.csv")
    costs = pd.read_csv(outdir / "terminal_costs.csv").set_index(["channel", "protocol", "attack"])
    det = pd.read_csv(outdir / "detection.csv").set_index(["channel", "protocol", "attack"])
    hz = pd.read_csv(outdir / "horizon_costs.csv").set_index(["channel", "protocol"])
    assert len(mem) == 4 * len(READINGS)
    assert set(mem["reading"]) == set(READINGS)
    for r in mem.itertuples():
        iid = costs.loc[(r.channel, r.protocol, "iid")]
        if r.reading in ("per-step", "alarm-budget"):
            # the gain is over the IID run of the terminal-cost table (same seed, same measure)
            assert r.iid_terminal_cost_mc == pytest.approx(iid["terminal_cost_mc"], rel=1e-12)
        else:  # over the IID run of the same R' realisations and seed
            assert r.gain_over_iid == pytest.approx(r.terminal_cost_mc - r.iid_terminal_cost_mc,
                                                    rel=1e-9, abs=1e-12)
        assert r.iid_catch_probability == pytest.approx(
            det.loc[(r.channel, r.protocol, "iid"), "alarm_probability_exact"], rel=1e-12)
        key = "independent" if r.channel == "independent" else "shared"
        assert r.paper_terminal_cost == PAPER_TERMINAL_COSTS[(key, r.protocol, "nonstationary")]
        assert r.paper_iid_terminal_cost == PAPER_TERMINAL_COSTS[(key, r.protocol, "iid")]
        if r.reading != "alarm-budget":
            # the open-loop optimum of every reading is never below the best constant schedule,
            # and the readings are nested: per-step inside running-mean inside ... the box
            assert r.horizon_cost >= r.iid_horizon_cost - 1e-9
        if r.reading in ("per-step", "alarm-budget"):
            assert r.gain_over_iid == pytest.approx(r.terminal_cost_mc - r.iid_terminal_cost_mc,
                                                    rel=1e-9, abs=1e-12)
            assert r.catch_ci99_low <= r.catch_probability <= r.catch_ci99_high
        else:
            # the history-keeping receding attacker in closed loop, in the default reproduce
            assert r.status == "receding with history"
            assert r.realizations == READINGS_REALIZATIONS
            assert r.terminal_cost_ci99_low <= r.terminal_cost_mc <= r.terminal_cost_ci99_high
            assert r.catch_ci99_low <= r.catch_probability <= r.catch_ci99_high
            assert r.decisions >= 1 and r.uncertified_decisions == 0
        if r.reading == "per-step":
            ns = costs.loc[(r.channel, r.protocol, "nonstationary")]
            assert r.terminal_cost_mc == pytest.approx(ns["terminal_cost_mc"], rel=1e-12)
            assert r.catch_probability == pytest.approx(
                det.loc[(r.channel, r.protocol, "nonstationary"), "alarm_rate_mc"], abs=1e-12)
            assert r.horizon_cost == pytest.approx(
                hz.loc[(r.channel, r.protocol), "horizon_cost_nonstationary"], rel=1e-9)
            assert r.catch_method == "monte carlo"
    budget = mem[mem.reading == "alarm-budget"]
    assert (budget["catch_method"] == "exact").all()
    # the budgeted attack never exceeds its budget: the IID attack's detection probability
    assert np.allclose(budget["budget"], budget["iid_catch_probability"], atol=1e-9)
    assert (budget["catch_probability"] <= budget["budget"] + 1e-9).all()
    # ... and by Monte Carlo: the run's alarm rate within 4 standard errors of the exact one
    p = budget["catch_probability"].to_numpy()
    se = np.sqrt(p * (1 - p) / budget["realizations"].to_numpy())
    assert np.all(np.abs(budget["catch_rate_mc"].to_numpy() - p) <= 4 * se + 1e-12)
    # its schedule is fixed in advance: Monte Carlo within 4 standard errors of the exact cost
    # (the 99% half-width is 2.576 of them; four rows share their noise with the IID runs)
    se_cost = (budget["terminal_cost_ci99_high"] - budget["terminal_cost_ci99_low"]) / (2 * 2.576)
    assert (np.abs(budget["terminal_cost_mc"] - budget["terminal_cost_exact"])
            <= 4 * se_cost).all()
    # the per-step reading's rows: nested feasible sets give ordered open-loop optima
    for _, g in mem[mem.reading != "alarm-budget"].groupby(["channel", "protocol"]):
        h = g.set_index("reading")["horizon_cost"]
        assert h["per-step"] <= h["horizon-mean"] + 1e-9
