"""Issue 21 on a system of one's own: ``sweep --system``, the preflight of ``defend`` and
``sweep`` (a config that cannot run fails in seconds naming ``channels.NAME``), and every long
command saying what it does first and showing its progress off a terminal."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dosctl.cli import main
from tests.test_reproduce_any_system import THREE_STATE


@pytest.fixture
def own(tmp_path: Path) -> Path:
    path = tmp_path / "my_plant.toml"
    path.write_text(THREE_STATE)
    return path


def test_sweep_detection_on_an_own_system_matches_the_direct_attack(
    own: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # issue 21: sweep had no --system
    from dosctl.attacks.detection_aware import detection_aware_attack
    from dosctl.infra.config import load_system

    out = tmp_path / "det.csv"
    assert main(["sweep", "detection", "--system", str(own), "--workers", "1",
                 "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("dosctl sweep: the detection study on ")  # said first
    assert str(own) in lines[0] and "36 points" in lines[0]
    df = pd.read_csv(out)
    assert df["error"].isna().all()
    assert set(df["channel"]) == {"wifi", "radio_pair"}
    # each row is the detection-aware attack on the file's design and region, computed here
    cfg = load_system(own)
    for _, row in df.sample(4, random_state=0).iterrows():
        design = cfg.designs[row["channel"]]
        res = detection_aware_attack(design, row["protocol"], design.plant.x_mean,
                                     cfg.region(row["channel"]), budget=row["budget"],
                                     steps=50, burn_in=10, relative=True)
        assert row["cost_increase"] == pytest.approx(res.cost_increase, rel=1e-9, abs=1e-12)


def test_regime_and_memory_points_take_the_files_plant(own: Path) -> None:
    from dosctl import Channel, MPCDesign, iid_attack
    from dosctl.infra.config import load_system
    from dosctl.monitors.detection import DetectionRegion
    from dosctl.studies.memory import memory_gain_grid, memory_gain_point
    from dosctl.studies.regimes import regime_grid, regime_point

    cfg = load_system(own)
    base = cfg.plants["wifi"]  # the first channel entry's plant
    n, m = base.n, base.m
    row = regime_point(2.0, 4, 0.6, 0.1, "udp", system=str(own))
    design = MPCDesign(base.with_channel(Channel.shared(0.6)), 4, np.eye(n), 2.0 * np.eye(n),
                       np.eye(m))
    att = iid_attack(design, "udp", base.x_mean, DetectionRegion(0.6, 0.1))
    assert row["cost_increase"] == pytest.approx(att.cost_increase, rel=1e-9)
    assert row["alpha"] == pytest.approx(float(att.delivery), abs=1e-12)
    # the default is still the paper plant: its file given explicitly gives the same row
    paper = Path(__file__).resolve().parents[1] / "data" / "paper_test_system.toml"
    assert regime_point(2.0, 4, 0.6, 0.1, "tcp") == regime_point(2.0, 4, 0.6, 0.1, "tcp",
                                                                  system=str(paper))
    mem = memory_gain_point("udp", "independent", 0.7, 0.1, horizon=3, delivery2=0.3,
                            system=str(own))
    assert mem["case"] == "independent, mu2 = 0.3" and np.isfinite(mem["gain"])
    assert mem["gain"] >= -1e-7 * max(1.0, abs(mem["iid_cost"]))  # memory never loses
    assert {p.get("system") for p in memory_gain_grid(system=str(own))} == {str(own)}
    assert regime_grid(system=str(own))["system"] == [str(own)]
    assert "system" not in regime_grid()  # the paper's grid and its journals are unchanged


def test_sweep_system_errors(own: Path, tmp_path: Path,
                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "random", "--system", str(own)]) == 2
    assert "--system applies to the regime, memory and detection studies" in (
        capsys.readouterr().err)
    bad = tmp_path / "bad.toml"
    bad.write_text(THREE_STATE.replace("epsilon = 0.1\n", "epsilon = -0.1\n", 1))
    t0 = time.perf_counter()
    assert main(["sweep", "memory", "--system", str(bad), "--workers", "1"]) == 2
    assert time.perf_counter() - t0 < 30
    err = capsys.readouterr().err
    assert "channels.wifi" in err and "epsilon" in err


def test_sweep_detection_preflight_names_the_channel(
    own: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # every monitor and attack problem is built before the first point runs
    import dosctl.monitors
    import dosctl.studies.detection as detection
    from dosctl.errors import InputError

    real = dosctl.monitors.RunningMeanMonitor
    ran: list[object] = []

    def monitor(region: object, **kw: object) -> object:
        if not region.shared:  # type: ignore[attr-defined]
            raise InputError("no test on this region")
        return real(region, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(detection, "RunningMeanMonitor", monitor)
    monkeypatch.setattr(detection, "detection_aware_attack", lambda *a, **k: ran.append(a))
    assert main(["sweep", "detection", "--system", str(own), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "channels.radio_pair cannot run dosctl sweep detection: no test on this region" in err
    assert ran == []


def test_defend_preflight_fails_in_seconds_naming_the_channel(
    own: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    # issue 21: a config that cannot run (a scaled monitor on a channel that always delivers)
    # computed every other point first, then reported a warning; now it fails before any work
    import dosctl.studies.defender as defender

    bad = tmp_path / "always.toml"
    bad.write_text(THREE_STATE.replace("delivery = [0.8, 0.6]", "delivery = [1.0, 0.6]"))
    calibrated: list[object] = []
    monkeypatch.setattr(defender, "calibrate", lambda *a, **k: calibrated.append(a))
    t0 = time.perf_counter()
    assert main(["defend", str(bad), "--workers", "1", "--families", "iid"]) == 2
    assert time.perf_counter() - t0 < 30
    err = capsys.readouterr().err
    assert "channels.radio_pair cannot run dosctl defend" in err
    assert "running_mean(burn_in=10) scaled under udp" in err
    assert "scaled monitors need nominal deliveries strictly inside (0, 1)" in err
    assert calibrated == []


def test_defend_says_what_it_runs_first_and_a_line_per_stage(
    own: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # issue 21 (progress everywhere): off a terminal defend printed nothing until its end
    assert main(["defend", str(own), "--workers", "1", "--families", "iid", "--channel", "wifi",
                 "--protocol", "tcp", "--steps", "12"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("dosctl defend: three-state plant with two inputs: 5 points")
    stages = [ln for ln in lines if ln.startswith("sweep: ")]
    assert stages and stages[-1].startswith("sweep: 5/5 points done")
    assert lines.index(stages[0]) < next(i for i, ln in enumerate(lines)
                                         if ln.startswith("recommended monitor"))


def test_sweep_resumed_counts_its_journal(tmp_path: Path) -> None:
    from dosctl.infra.sweep import sweep
    from tests.sweep_analyses import fails_on_two

    out = tmp_path / "s.csv"
    lines: list[str] = []
    sweep(fails_on_two, {"a": [1, 3, 4]}, executor="serial", out=out, log=lines.append)
    assert lines[-1].startswith("sweep: 3/3 points done")
    lines.clear()
    sweep(fails_on_two, {"a": [1, 3, 4, 5]}, executor="serial", out=out, log=lines.append)
    assert lines == [lines[0]] and lines[0].startswith("sweep: 4/4 points done")


def test_simulate_and_analyse_say_what_they_run_first(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import dosctl.analyse
    import dosctl.loop.closedloop

    said: list[str] = []

    def stop(*a: object, **k: object) -> None:
        said.extend(capsys.readouterr().out.splitlines())
        raise KeyboardInterrupt

    monkeypatch.setattr(dosctl.loop.closedloop, "simulate", stop)
    assert main(["simulate", "--channel", "shared", "--attack", "iid"]) == 130
    assert said == ["channel shared, protocol udp, attack iid"]
    said.clear()
    monkeypatch.setattr(dosctl.analyse, "analyse_system", stop)
    assert main(["analyse"]) == 130
    assert said and said[0].startswith("dosctl analyse: ")


def test_analyse_shows_a_line_per_configuration_off_a_terminal(
    own: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["analyse", str(own)]) == 0
    lines = capsys.readouterr().out.splitlines()
    stages = [ln for ln in lines if ln.startswith("analyse: ")]
    assert [s.split(" configurations")[0] for s in stages] == [
        f"analyse: {k}/4" for k in range(1, 5)]  # 2 channel entries x 2 protocols
    assert lines.index(stages[-1]) < lines.index("gates:")
