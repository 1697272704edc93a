"""The jammer's study, config table and CLI spec (dosctl.studies.jamming, dosctl.infra.attack_spec).

The study's numbers are checked against direct computation: the IID attack's exact closed-loop
cost, the equal-loss count by its definition (expected lost packets of both attackers), and
the jammer's certified optimum against the best block.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import dosctl
from dosctl import ConfigError
from dosctl.cli import main
from dosctl.infra.attack_spec import JammingSpec, jamming_spec, parse_jamming
from dosctl.infra.config import load_system, template
from dosctl.studies import iid_equivalent_count, jamming_point, jamming_study, summarise_jamming


# ============================================================================== study
def test_equal_expected_losses() -> None:
    T, mu, a = 50, 0.7, 0.6
    n = iid_equivalent_count(mu, a, T)
    assert T * (1 - a) == pytest.approx(n + (T - n) * (1 - mu), rel=1e-12)
    assert iid_equivalent_count(0.0, 0.0, T) == 0.0
    assert iid_equivalent_count(0.7, 0.8, T) == 0.0


def test_point_on_the_paper_system_against_direct_computation() -> None:
    row = jamming_point("shared", "udp", 3, 20)
    d = dosctl.load_system().designs["shared"]
    res = dosctl.jamming_schedule(d, "udp", 3, 20)
    assert row["cost"] == pytest.approx(res.expected_cost, rel=1e-12)
    assert row["certified"] and row["block_optimal"] and row["runs"] == 1
    iid = dosctl.iid_attack(d, "udp", d.plant.x_mean, dosctl.load_system().region("shared"))
    assert row["iid_cost"] == pytest.approx(
        dosctl.expected_closed_loop_cost(d, "udp", iid.delivery, steps=20).terminal_cost,
        rel=1e-12)
    n_eq = row["iid_count"]
    assert row["jam_floor_cost"] == pytest.approx(
        dosctl.jamming_schedule(d, "udp", math.floor(n_eq), 20).expected_cost, rel=1e-12)
    # concentrated losses hurt more than the IID attack's spread ones on this loop
    assert row["jam_floor_cost"] > row["iid_cost"]


def test_point_finds_the_counterexample_on_a_random_plant() -> None:
    row = jamming_point("random-independent", "udp", 3, 8, plant_seed=6)
    assert row["certified"] and not row["block_optimal"]
    assert row["runs"] == 3 and row["block_loss"] > 0.5


def test_study_runs_and_summarises() -> None:
    df = jamming_study("serial", {"system": ["shared"], "protocol": ["tcp"], "count": [0, 2],
                                  "steps": [12]})
    assert df["error"].isna().all()
    assert df.loc[df["count"] == 0, "increase"].abs().max() < 1e-12
    s = summarise_jamming(df)
    assert s["points"].tolist() == [2] and s["block_optimal"].tolist() == [1.0]


def test_bad_system_is_an_input_error() -> None:
    with pytest.raises(dosctl.InputError, match="system must be"):
        jamming_point("paper", "udp", 1, 5)


# ====================================================================== config and CLI
def test_spec_parses_strictly() -> None:
    assert parse_jamming("jamming") is None
    assert parse_jamming("jamming(count=5)") == JammingSpec(5)
    assert parse_jamming(" jamming(count=3, window=10, per_input=true) ") == JammingSpec(
        3, 10, True)
    assert JammingSpec(3, 10, True).label == "jamming(count=3, window=10, per_input=true)"
    for text, pattern in [
        ("jamming(cnt=5)", "unknown key '--attack jamming.cnt'"),
        ("jamming(count=5.5)", "jamming.count must be an integer >= 0"),
        ("jamming(count=-1)", "jamming.count must be an integer >= 0"),
        ("jamming(count=2, window=0)", "jamming.window must be an integer >= 1"),
        ("jamming(count=2, per_input=1)", "jamming.per_input must be true or false"),
        ("jamming(window=3)", "missing key '--attack jamming.count'"),
        ("jamming(count=2, count=3)", "twice"),
        ("jamming(5)", "key=value"),
        ("jammingX", "--attack must be jamming"),
    ]:
        with pytest.raises(ConfigError, match=pattern.replace("(", r"\(").replace(")", r"\)")):
            parse_jamming(text)
    with pytest.raises(ConfigError, match="jamming.per_input"):
        jamming_spec({"count": 1, "per_input": "yes"}, where="jamming")


def _system_with(tmp_path: Path, table: str) -> Path:
    p = tmp_path / "sys.toml"
    p.write_text(template() + "\n[jamming]\n" + table + "\n", encoding="utf-8")
    return p


def test_config_table_is_read_and_strict(tmp_path: Path) -> None:
    assert load_system().jamming is None
    cfg = load_system(_system_with(tmp_path, "count = 4\nwindow = 6\nper_input = true"))
    assert cfg.jamming == JammingSpec(4, 6, True)
    for body, pattern in [("count = 4\nwindw = 6", "unknown key 'jamming.windw'"),
                          ("count = 4.0", "jamming.count must be an integer"),
                          ("count = 4\nper_input = 0", "jamming.per_input must be true or false"),
                          ("window = 6", "missing key 'count' in \\[jamming\\]")]:
        with pytest.raises(ConfigError, match=pattern):
            load_system(_system_with(tmp_path, body))


def test_cli_simulate_runs_the_certified_schedule(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run.csv"
    code = main(["simulate", "--channel", "shared", "--attack", "jamming(count=3)", "--steps",
                 "12", "--realizations", "50", "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    d = dosctl.load_system().designs["shared"]
    res = dosctl.jamming_schedule(d, "udp", 3, 12)
    assert f"exact cost {res.expected_cost:.4f} (certified" in text
    assert "jammed steps [0, 1, 2]" in text
    # the file's [jamming] table
    sys_file = _system_with(tmp_path, "count = 2")
    assert main(["simulate", "--system", str(sys_file), "--channel", "shared", "--attack",
                 "jamming", "--steps", "10", "--realizations", "20"]) == 0
    assert "jamming(count=2)" in capsys.readouterr().out


def test_cli_rejects_a_bad_spec_and_a_missing_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--attack", "jamming(cnt=3)"]) == 2
    assert "unknown key '--attack jamming.cnt'" in capsys.readouterr().err
    assert main(["simulate", "--channel", "shared", "--attack", "jamming"]) != 0
    assert "[jamming] table" in capsys.readouterr().err


def test_analyse_adds_the_jamming_table(tmp_path: Path) -> None:
    from dosctl.analyse import analyse_system

    cfg = load_system(_system_with(tmp_path, "count = 2"))
    cfg = type(cfg)(**{**cfg.__dict__, "steps": 10})
    tables = analyse_system(cfg)
    jam = tables["jamming"]
    assert len(jam) == 4 and jam["certified"].all()
    d = cfg.designs["shared"]
    res = dosctl.jamming_schedule(d, "tcp", 2, 10, x0=d.plant.x_mean)
    row = jam[(jam["channel"] == "shared") & (jam["protocol"] == "tcp")].iloc[0]
    assert row["jammed cost"] == pytest.approx(res.expected_cost, rel=1e-12)
    assert "jamming" not in analyse_system(load_system())
    assert np.isfinite(jam["nominal cost"]).all()
