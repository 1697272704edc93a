"""A config with a Gilbert-Elliott channel through dosctl analyse, simulate, reproduce, defend.

Each command runs end to end on a small random plant (tiny steps and realisations), and its
numbers are checked against the library functions called directly: the exact moments on the
chain, an IID design built independently at the chain's mean, the monitors' exact alarm
probabilities and calibrations.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dosctl import (
    Channel,
    GilbertElliott,
    MPCDesign,
    NetworkedPlant,
    alarm_probability,
    calibrate,
    expected_closed_loop_cost,
    load_system,
    markov_attack,
    simulate,
    spectral_radius,
)
from dosctl.cli import main
from dosctl.infra.config import _toml_value
from dosctl.model.random_systems import draw_plant
from dosctl.monitors import RunningMeanMonitor

STEPS, REALIZATIONS, SEED = 6, 200, 3
CHAIN = {"model": "gilbert-elliott", "good_to_bad": 0.2, "bad_to_good": 0.5,
         "delivery_good": 0.95, "delivery_bad": 0.1, "epsilon": 0.15}


def _write(tmp_path: Path, channels: dict[str, dict[str, Any]], seed: int = 11,
           steps: int = STEPS, name: str = "bursty.toml") -> Path:
    """A config of a random 2-state, 2-input plant with the given channel entries."""
    plant = draw_plant(np.random.default_rng(seed), 2, 2, x_cov=True)
    A, B = np.round(plant.A, 6), np.round(plant.B, 6)
    W = np.round(plant.noise_cov, 8)
    lines = ['name = "random bursty"', "[plant]", f"A = {_toml_value(A.tolist())}",
             f"B = {_toml_value(B.tolist())}", f"noise_cov = {_toml_value(W.tolist())}",
             f"x_mean = {_toml_value(np.round(plant.x_mean, 6).tolist())}",
             "[design]", "horizon = 3", "Q = [[1.0, 0.0], [0.0, 1.0]]",
             "Omega = [[1.0, 0.0], [0.0, 1.0]]", "Psi = [[1.0, 0.0], [0.0, 1.0]]"]
    for chan, entry in channels.items():
        lines.append(f"[channels.{chan}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in entry.items()]
    lines += ["[simulation]", f"steps = {steps}", f"realizations = {REALIZATIONS}",
              f"seed = {SEED}"]
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def _iid_design(design: MPCDesign) -> MPCDesign:
    """The same operator on an IID channel of the chain's mean, built from scratch."""
    plant, ch = design.plant, design.plant.channel
    iid = (Channel.shared(float(ch.mean[0]), inputs=plant.m) if ch.is_shared
           else Channel.independent(ch.mean))
    twin = NetworkedPlant(plant.sys, iid, plant.noise_cov, x_mean=plant.x_mean,
                          x_cov=plant.x_cov)
    return MPCDesign(twin, design.horizon, design.Q, design.Omega, design.Psi)


def test_analyse_bursty_rows_are_the_library_numbers(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, {"iid": {"delivery": 0.7, "epsilon": 0.1}, "b": CHAIN})
    assert main(["analyse", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [r["channel"] for r in doc["gates"]] == ["iid", "iid"]
    assert [r["channel"] for r in doc["attacks"]] == ["iid", "iid"]
    assert {r["channel"] for r in doc["not_analysed"]} == {"b"}
    assert any("attacks" in r["left out"] for r in doc["not_analysed"])
    cfg = load_system(path)
    design, region, chain = cfg.designs["b"], cfg.region("b"), cfg.chain("b")
    twin = _iid_design(design)
    xs = design.plant.x_mean
    # (--json writes 10 significant digits)
    rows = {r["protocol"]: r for r in doc["bursty"]}
    assert set(rows) == {"udp", "tcp"}
    for proto, row in rows.items():
        exact = expected_closed_loop_cost(design, proto, x0=xs, steps=STEPS).terminal_cost
        assert row["exact cost"] == pytest.approx(exact, rel=1e-8)
        assert row["mc ci99 low"] <= exact <= row["mc ci99 high"]
        sim = simulate(design, proto, "nominal", x0=xs, steps=STEPS,
                       realizations=REALIZATIONS, seed=SEED)
        assert row["mc cost"] == pytest.approx(sim.terminal_cost, rel=1e-8)
        # the same-mean IID comparison equals an IID design built independently
        iid_cost = expected_closed_loop_cost(twin, proto, x0=xs, steps=STEPS).terminal_cost
        assert row["exact cost (IID, same mean)"] == pytest.approx(iid_cost, rel=1e-8)
        assert row["burstiness cost increase %"] == pytest.approx(
            100 * (exact / iid_cost - 1), rel=1e-6, abs=1e-9)
        rho = spectral_radius(design, proto)
        assert row["spectral radius (chain)"] == pytest.approx(rho, rel=1e-8)
        assert row["stability margin (chain)"] == pytest.approx(1 - rho, rel=1e-8)
        assert row["stable (chain)"] == (rho < 1)
        assert row["spectral radius (IID, same mean)"] == pytest.approx(
            spectral_radius(twin, proto), rel=1e-8)
        assert row["spectral radius (delivery 1)"] == pytest.approx(
            spectral_radius(twin, proto, 1.0), rel=1e-8)
        # at the critical recovery the augmented operator's radius is one
        rc = row["critical bad_to_good"]
        assert 0 < rc < 1
        at_rc = GilbertElliott(CHAIN["good_to_bad"], rc, CHAIN["delivery_good"],
                               CHAIN["delivery_bad"])
        assert spectral_radius(design, proto, at_rc) == pytest.approx(1.0, abs=1e-6)
        # the paper's monitor: exact on the chain, and the IID programme at the chain's mean
        mon = RunningMeanMonitor(region, burn_in=10)
        assert row["false alarm (chain)"] == pytest.approx(
            float(mon.alarm_probability(chain, STEPS).values[-1]), abs=1e-9)
        assert row["false alarm (IID, same mean)"] == pytest.approx(
            float(alarm_probability(float(chain.mean[0]), region, STEPS, burn_in=10)[-1]),
            abs=1e-9)
        # the worst Markov attack: never below the nominal chain (inside its region), below its
        # bound, and the library's own certified optimum
        atk = markov_attack(design, proto, steps=STEPS, x=xs, region=region)
        assert atk.certified and row["markov attack certified"]
        assert exact * (1 - 1e-9) <= row["markov attack cost"] <= row["markov attack upper bound"]
        assert row["markov attack cost"] == pytest.approx(atk.expected_cost, rel=1e-3)


def test_simulate_draws_the_chain_and_refuses_iid_attacks_early(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    entry = {**CHAIN, "good_to_bad": [0.2, 0.1], "epsilon": [0.15, 0.2]}
    path = _write(tmp_path, {"b": entry})
    argv = ["simulate", "--system", str(path), "--protocol", "tcp", "--monitor",
            "running_mean(burn_in=2)", "--false-alarm", "0.05"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    cfg = load_system(path)
    design, chain = cfg.designs["b"], cfg.chain("b")
    sim = simulate(design, "tcp", "nominal", steps=STEPS, realizations=REALIZATIONS, seed=SEED)
    assert f"terminal cost {sim.terminal_cost:.4f}" in out
    exact = expected_closed_loop_cost(design, "tcp", steps=STEPS).terminal_cost
    assert f"exact terminal cost {exact:.4f}" in out
    cal = calibrate(lambda h: RunningMeanMonitor(cfg.region("b"), h, burn_in=2), 0.05, STEPS,
                    seed=SEED, chain=chain)
    assert f"threshold {cal.threshold:.6g} calibrated" in out and "under the nominal" in out

    import dosctl.loop.closedloop

    def boom(*args: object, **kwargs: object) -> None:
        raise AssertionError("simulate ran before the attack was checked")

    monkeypatch.setattr(dosctl.loop.closedloop, "simulate", boom)
    for attack, what in [("iid", "sets IID delivery means"),
                         ("0.5,0.5", "a fixed delivery"),
                         ("jamming(count=1)", "does not compose with a chain")]:
        assert main(["simulate", "--system", str(path), "--attack", attack]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("dosctl simulate: error: --attack ")
        assert "'b' is a Gilbert-Elliott channel" in err[0] and what in err[0]


def test_reproduce_computes_the_nominal_run_and_states_what_it_left_out(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    entry = {**CHAIN, "good_to_bad": [0.2, 0.1], "delivery_bad": [0.1, 0.0]}
    path = _write(tmp_path, {"b": entry}, steps=12)
    out = tmp_path / "out"
    assert main(["reproduce", "--system", str(path), "--out", str(out),
                 "--readings-realizations", "0"]) == 0
    text = capsys.readouterr().out
    said = text.index("channels.b is a Gilbert-Elliott channel")
    assert said < text.index("Terminal cost") and "Left out:" in text
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete"
    assert [m["channel"] for m in manifest["left_out"]] == ["b"]
    assert "horizon_costs" in manifest["left_out"][0]["left_out"]
    assert "the Markov attack" not in " ".join(manifest["left_out"][0]["left_out"])
    # the manifest records the chain: its entry loads back as the same channel
    rec = manifest["system"]["channels"]["b"]
    back = load_system(_write(tmp_path, {"b": rec}, steps=12, name="back.toml"))
    cfg = load_system(path)
    assert back.plants["b"].channel == cfg.plants["b"].channel
    import pandas as pd

    costs = pd.read_csv(out / "terminal_costs.csv")
    det = pd.read_csv(out / "detection.csv")
    assert list(costs["attack"]) == ["nominal", "markov"] * 2
    assert pd.read_csv(out / "claims.csv").empty
    # the nominal rows here; the Markov rows as on a shared chain (the test below)
    costs, det = costs[costs["attack"] == "nominal"], det[det["attack"] == "nominal"]
    design, chain = cfg.designs["b"], cfg.chain("b")
    mon = RunningMeanMonitor(cfg.region("b"), burn_in=10)
    for row, drow in zip(costs.itertuples(), det.itertuples(), strict=True):
        exact = expected_closed_loop_cost(design, row.protocol, steps=12).terminal_cost
        assert row.terminal_cost_exact == pytest.approx(exact, rel=1e-9)
        sim = simulate(design, row.protocol, "nominal", steps=12, realizations=REALIZATIONS,
                       seed=int(row.seed), monitor=mon)
        assert row.terminal_cost_mc == pytest.approx(sim.terminal_cost, rel=1e-9)
        assert row.terminal_cost_ci99_low <= exact <= row.terminal_cost_ci99_high
        assert drow.alarm_probability_exact == pytest.approx(
            float(mon.alarm_probability(chain, 12).values[-1]), abs=1e-12)
        assert drow.alarm_rate_mc == pytest.approx(sim.alarms.rate, abs=1e-12)
    assert sorted(p.name for p in out.glob("*.png")) == [
        "trajectories_b_tcp.png", "trajectories_b_udp.png"]


@pytest.mark.parametrize("shared", [True, False])
def test_reproduce_runs_the_worst_markov_attack_on_the_chain(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], shared: bool) -> None:
    """The attacker acts on the chain: the worst stationary Markov attack in the region, its
    exact cost and alarm on the attacker's chain, its Monte Carlo on it."""
    import pandas as pd

    from dosctl.attacks.markov import markov_attack

    entry = CHAIN if shared else {**CHAIN, "good_to_bad": [0.2, 0.1], "epsilon": [0.15, 0.2]}
    path = _write(tmp_path, {"b": entry}, steps=12)
    out = tmp_path / "out"
    assert main(["reproduce", "--system", str(path), "--out", str(out), "--workers", "1",
                 "--readings-realizations", "0"]) == 0
    text = capsys.readouterr().out
    assert "worst stationary Markov attack" in text.split("Left out:")[0]
    manifest = json.loads((out / "manifest.json").read_text())
    assert "the Markov attack" not in " ".join(manifest["left_out"][0]["left_out"])
    costs = pd.read_csv(out / "terminal_costs.csv")
    det = pd.read_csv(out / "detection.csv")
    assert list(costs["attack"]) == ["nominal", "markov"] * 2
    cfg = load_system(path)
    design, region = cfg.designs["b"], cfg.region("b")
    mon = RunningMeanMonitor(region, burn_in=10)
    for row, drow in zip(costs.itertuples(), det.itertuples(), strict=True):
        if row.attack == "nominal":
            continue
        att = markov_attack(design, row.protocol, steps=12, region=region)
        assert att.certified
        assert row.terminal_cost_exact == pytest.approx(att.expected_cost, rel=1e-12)
        nominal = costs[(costs.protocol == row.protocol) & (costs.attack == "nominal")]
        # the nominal chain is one of the family's (its mean is the region's centre)
        assert row.terminal_cost_exact >= float(nominal["terminal_cost_exact"].iloc[0]) - 1e-9
        sim = simulate(design, row.protocol, att.chain, steps=12, realizations=REALIZATIONS,
                       seed=int(row.seed), monitor=mon)
        assert row.terminal_cost_mc == pytest.approx(sim.terminal_cost, rel=1e-12)
        assert row.terminal_cost_ci99_low <= att.expected_cost <= row.terminal_cost_ci99_high
        assert drow.attack == "markov"
        assert drow.alarm_probability_exact == pytest.approx(
            float(mon.alarm_probability(att.chain, 12).values[-1]), abs=1e-12)
        assert drow.alarm_rate_mc == pytest.approx(sim.alarms.rate, abs=1e-12)


def test_defend_calibrates_under_the_chain_and_searches_the_markov_attack(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, {"b": CHAIN}, steps=10)
    out = tmp_path / "dfd"
    assert main(["defend", str(path), "--steps", "10", "--families", "iid", "--protocol",
                 "udp", "--out", str(out), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert text.index("channels.b is a Gilbert-Elliott channel") < text.index("sweep:")
    assert "the attacker sets the chain" in text and "frontier.png" in text
    assert "attack families markov (Gilbert-Elliott entries)" in text
    assert "attack families searched: markov" in text
    import pandas as pd

    df = pd.read_csv(out / "frontier.csv")
    assert set(df["protocol"]) == {"udp"} and (df["worst_family"] == "markov").all()
    cfg = load_system(path)
    chain, region, design = cfg.chain("b"), cfg.region("b"), cfg.designs["b"]
    rm = df[df["monitor"] == "running_mean"]
    assert len(rm) == 2
    for row in rm.itertuples():  # exact calibrations: no seed enters
        def member(h: float, b: int = int(row.parameter)) -> RunningMeanMonitor:
            return RunningMeanMonitor(region, h, burn_in=b)

        cal = calibrate(member, 0.01, 10, chain=chain)
        assert row.threshold == pytest.approx(cal.threshold, abs=1e-9)
        iid = calibrate(member, 0.01, 10)
        assert row.iid_threshold == pytest.approx(iid.threshold, abs=1e-9)
        assert row.iid_false_alarm_on_chain == pytest.approx(
            float(iid.monitor.alarm_probability(chain, 10).values[-1]), abs=1e-12)
        # the worst Markov attack against the calibrated monitor, at the same budget
        att = markov_attack(design, str(row.protocol), steps=10, monitor=cal.monitor,
                            probability=0.1)
        assert row.attack_budget == 0.1 and row.attack_alarm_probability <= 0.1
        assert row.status == ("certified" if att.certified else "local")
        tol = 1e-6 * att.expected_cost
        assert row.expected_cost == pytest.approx(att.expected_cost, abs=tol)
        assert row.increase_markov == pytest.approx(att.cost_increase, abs=tol)
        assert row.upper_markov + row.nominal_cost >= att.expected_cost - tol
        assert row.nominal_cost == pytest.approx(
            expected_closed_loop_cost(design, str(row.protocol), steps=10).terminal_cost,
            rel=1e-12)
        # the chain it reports is the attack's: its exact cost is the row's
        got = GilbertElliott(float(row.attack_good_to_bad), float(row.attack_bad_to_good),
                             CHAIN["delivery_good"], CHAIN["delivery_bad"])
        assert expected_closed_loop_cost(design, str(row.protocol), got,
                                         steps=10).terminal_cost == pytest.approx(
            row.expected_cost, rel=1e-5)


def test_defender_grid_mixes_entries_and_ranks_each_within_its_entry(
        tmp_path: Path) -> None:
    from dosctl.studies.defender import (
        chain_rows,
        check_defender_grid,
        defence_game_table,
        defender_grid,
        defender_study,
        frontier_table,
        recommend_monitor,
    )

    path = _write(tmp_path, {"iid": {"delivery": [0.8, 0.6], "epsilon": 0.15}, "b": CHAIN},
                  steps=8)
    grid = defender_grid(system=path, monitors=[("running_mean", 2.0), ("window", 3.0)],
                         steps=8, families=("iid",), scaled=False)
    assert [(p["channel"], p["protocol"]) for p in grid] == [
        ("iid", "udp")] * 2 + [("iid", "tcp")] * 2 + [("b", "udp")] * 2 + [("b", "tcp")] * 2
    check_defender_grid(grid)
    df = defender_study(executor="serial", grid=grid)
    assert df["error"].isna().all(), df["error"].tolist()
    assert set(chain_rows(df)["channel"]) == {"b"}
    assert set(df.loc[df["channel"] == "iid", "worst_family"]) == {"iid"}
    assert set(df.loc[df["channel"] == "b", "worst_family"]) == {"markov"}
    rec = recommend_monitor(df)
    assert set(rec["channel"]) == {"iid", "b"}
    for r in rec.itertuples():  # each entry's own rows, the least worst case found
        g = df[(df["channel"] == r.channel) & (df["protocol"] == r.protocol)]
        assert r.cost_increase == g["cost_increase"].min()
    assert set(frontier_table(df)["channel"]) == {"iid", "b"}
    # the randomised defence plays schedules of deliveries: the IID entry only
    assert set(defence_game_table(df)["channel"]) == {"iid"}
