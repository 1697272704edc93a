"""`dosctl reproduce --readings-realizations`: the history-keeping receding attacker's rows."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dosctl.attacks.policy import NonStationaryPolicy
from dosctl.cli import main
from dosctl.errors import InputError
from dosctl.infra.config import load_system
from dosctl.loop.closedloop import simulate
from dosctl.monitors import RunningMeanMonitor
from dosctl.paper.reproduce import (
    DETECTION_BURN_IN,
    READINGS_MAX_NODES,
    READINGS_TOL,
    run_reproduction,
)

STEPS, R, RR, SEED = 12, 5, 3, 7


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rep_readings") / "out"
    argv = ["reproduce", "--out", str(out), "--steps", str(STEPS), "--realizations", str(R),
            "--seed", str(SEED), "--readings-realizations", str(RR)]
    assert main(argv) == 0
    return out


def test_manifest_records_readings_realizations(tiny: Path) -> None:
    man = json.loads((tiny / "manifest.json").read_text())
    assert man["status"] == "complete"
    assert man["readings_realizations"] == RR
    assert man["realizations"] == R and man["steps"] == STEPS


def test_history_rows_invariants(tiny: Path) -> None:
    mem = pd.read_csv(tiny / "memory.csv")
    hist = mem[mem.reading.isin(["running-mean", "horizon-mean"])]
    assert len(hist) == 8
    assert (hist["status"] == "receding with history").all()
    assert (hist["realizations"] == RR).all()
    assert (hist["catch_method"] == "monte carlo").all()
    for r in hist.itertuples():
        assert r.terminal_cost_ci99_low <= r.terminal_cost_mc <= r.terminal_cost_ci99_high
        assert 0.0 <= r.catch_ci99_low <= r.catch_probability <= r.catch_ci99_high <= 1.0
        # RR realisations: the catch rate is a multiple of 1/RR
        assert r.catch_probability * RR == pytest.approx(round(r.catch_probability * RR))
        assert r.gain_over_iid == pytest.approx(r.terminal_cost_mc - r.iid_terminal_cost_mc,
                                                rel=1e-12, abs=1e-12)
        assert 1 <= r.decisions <= RR * STEPS
        assert 0 <= r.relaxed_decisions <= r.decisions
        assert 0 <= r.uncertified_decisions <= r.decisions
        assert r.burn_in == (DETECTION_BURN_IN if r.reading == "running-mean" else 0)
    # the other rows keep the main run's realisations
    assert (mem[~mem.reading.isin(["running-mean", "horizon-mean"])]["realizations"] == R).all()


@pytest.mark.parametrize("channel", ["shared", "independent"])
def test_history_row_rerun_independently(tiny: Path, channel: str) -> None:
    """The same seed gives the same numbers: a fresh policy and simulation of one row."""
    cfg = load_system()
    mem = pd.read_csv(tiny / "memory.csv").set_index(["channel", "protocol", "reading"])
    row = mem.loc[(channel, "tcp", "running-mean")]
    design, region = cfg.designs[channel], cfg.region(channel)
    monitor = RunningMeanMonitor(region, burn_in=DETECTION_BURN_IN)
    pol = NonStationaryPolicy(design, "tcp", region, constraint="running-mean",
                              burn_in=DETECTION_BURN_IN, steps=STEPS, tol=READINGS_TOL,
                              max_nodes=READINGS_MAX_NODES)
    sim = simulate(design, "tcp", pol.closed_loop, steps=STEPS, realizations=RR,
                   seed=int(row["seed"]), monitor=monitor, progress=False)
    assert sim.terminal_cost == pytest.approx(row["terminal_cost_mc"], rel=1e-12)
    assert sim.alarms is not None
    assert np.mean(sim.alarms.first_alarm >= 0) == pytest.approx(row["catch_probability"])
    assert pol.relaxed == row["relaxed_decisions"]
    assert pol.uncertified == row["uncertified_decisions"]
    # common random numbers: the gain is over the IID attack run with the same seed and RR
    iid = simulate(design, "tcp", cfg_iid(channel), steps=STEPS, realizations=RR,
                   seed=int(row["seed"]), monitor=monitor, progress=False)
    assert iid.terminal_cost == pytest.approx(row["iid_terminal_cost_mc"], rel=1e-12)


def cfg_iid(channel: str) -> np.ndarray:
    from dosctl.attacks.named import iid_delivery

    cfg = load_system()
    d = cfg.designs[channel]
    return np.asarray(iid_delivery(d, "tcp", cfg.region(channel), d.plant.x_mean))


@pytest.mark.parametrize("bad", [None, -2, 1.5, "3", True])
def test_readings_realizations_checked_at_the_entrance(bad: object, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="readings_realizations"):
        run_reproduction(readings_realizations=bad)  # type: ignore[arg-type]
    from dosctl.paper.reproduce import reproduce

    out = tmp_path / "never"
    with pytest.raises(InputError, match="readings_realizations"):
        reproduce(out=out, readings_realizations=bad, echo=lambda s: None)  # type: ignore[arg-type]
    assert not out.exists()
