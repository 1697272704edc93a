"""`dosctl reproduce --readings-realizations`: the history-keeping receding attacker's rows."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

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


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass


def test_memory_rows_take_the_judging_monitors_burn_in() -> None:
    """One burn-in rule for every row: the monitor's, not the reproduction's default.

    With a monitor of burn-in 2 (the reproduction's is :data:`DETECTION_BURN_IN`), the
    running-mean row states 2 and its open-loop optimum is the attack planned against burn-in
    2, and the alarm-budget row's catch probability is that monitor's exact one.
    """
    from dosctl.attacks.named import iid_delivery
    from dosctl.attacks.nonstationary import nonstationary_attack
    from dosctl.model.protocols import Protocol
    from dosctl.monitors.detection import alarm_probability
    from dosctl.paper.memory_table import _memory_rows

    cfg = load_system()
    design, region = cfg.designs["shared"], cfg.region("shared")
    assert DETECTION_BURN_IN != 2
    monitor = RunningMeanMonitor(region, burn_in=2)
    x0 = design.plant.x_mean
    iid = iid_delivery(design, "udp", region, x0)
    sim = simulate(design, "udp", iid, steps=STEPS, realizations=R, seed=1, monitor=monitor,
                   progress=False)
    keep: dict[str, object] = {}
    rows = _memory_rows(design, Protocol.UDP, region, monitor,
                        {"channel": "shared", "protocol": "udp", "seed": 1, "steps": STEPS,
                         "realizations": R},
                        {"iid": sim, "nonstationary": sim}, iid_catch=0.0, iid_exact=0.0,
                        paper_key=None, bar=_NoBar(), keep=keep, iid_means=iid)
    by = {r["reading"]: r for r in rows}
    assert by["running-mean"]["burn_in"] == 2
    assert by["horizon-mean"]["burn_in"] == 0
    ns = nonstationary_attack(design, "udp", x0, region, constraint="running-mean", burn_in=2)
    assert by["running-mean"]["horizon_cost"] == pytest.approx(ns.expected_cost, rel=1e-9)
    att: Any = keep["budgeted"]
    exact = float(alarm_probability(att.schedule, region, STEPS, burn_in=2)[-1])
    assert by["alarm-budget"]["catch_probability"] == pytest.approx(exact, abs=1e-12)
