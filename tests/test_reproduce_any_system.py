"""`dosctl reproduce --system` on a system of your own: any channel names, n and m; the output
folder (checked first, manifest, stale temporaries); rows that `dosctl simulate` re-runs."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import dosctl.paper.reproduce as rp
from dosctl.cli import main
from dosctl.errors import InputError, OutputError
from dosctl.infra._io import TEMP_PATTERN, sha256_file
from dosctl.infra.config import load_system

ROOT = Path(__file__).resolve().parents[1]

THREE_STATE = """\
name = "three-state plant with two inputs"

[plant]
A = [[0.9, 0.2, 0.0], [0.0, 1.05, 0.1], [0.05, 0.0, 0.8]]
B = [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]]
dt = 0.1
noise_cov = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]]
x_mean = [1.0, -0.5, 0.5]
x_cov = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]

[design]
horizon = 3
Q = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
Omega = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
Psi = [[1.0, 0.0], [0.0, 1.0]]

[channels.wifi]
delivery = 0.8
epsilon = 0.1

[channels.radio_pair]
delivery = [0.8, 0.6]
epsilon = [0.1, 0.1]

[simulation]
steps = 8
realizations = 500
seed = 3
"""

TIDY = re.compile(r"^[a-z][a-z0-9_]*$")


@pytest.fixture(scope="module")
def three_state(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    root = tmp_path_factory.mktemp("own")
    system = root / "my_plant.toml"
    system.write_text(THREE_STATE)
    out = root / "out"
    mp = pytest.MonkeyPatch()
    try:
        lines: list[str] = []
        mp.setattr("builtins.print", lambda *a, **k: lines.append(" ".join(map(str, a))))
        status = main(["reproduce", "--system", str(system), "--out", str(out),
                       "--realizations", "20"])
    finally:
        mp.undo()
    assert status == 0
    return system, out, "\n".join(lines)


def test_any_channel_names_n_and_m(three_state: tuple[Path, Path, str]) -> None:
    _, out, text = three_state
    costs = pd.read_csv(out / "terminal_costs.csv")
    assert len(costs) == 12
    assert list(dict.fromkeys(costs["channel"])) == ["wifi", "radio_pair"]
    assert set(costs["protocol"]) == {"udp", "tcp"}
    assert (costs["realizations"] == 20).all() and (costs["steps"] == 8).all()
    # not the paper's system: no paper column, no paper numbers anywhere
    assert "paper_terminal_cost" not in costs
    memory = pd.read_csv(out / "memory.csv")
    assert len(memory) == 4 * len(rp.READINGS) and "paper_terminal_cost" not in memory
    assert "not the paper's test system" in text
    claims = pd.read_csv(out / "claims.csv")
    assert not claims["claim"].str.contains("paper:").any()
    assert not claims["evidence"].str.contains("18.217|13.26").any()
    assert "radio_pair, udp" in set(claims["where"])
    assert "wifi vs radio_pair, udp" in set(claims["where"])
    hz = pd.read_csv(out / "horizon_costs.csv")
    assert {"x0_0", "x0_1", "x0_2", "iid_alpha_0", "iid_alpha_1"} <= set(hz.columns)
    assert hz["ns_certified"].all()


def test_columns_are_tidy_and_numbers_are_numbers(three_state: tuple[Path, Path, str]) -> None:
    _, out, _ = three_state
    for name in ("terminal_costs", "horizon_costs", "detection", "claims", "memory"):
        df = pd.read_csv(out / f"{name}.csv")
        bad = [c for c in df.columns if not TIDY.match(c)]
        assert not bad, f"{name}.csv has untidy columns {bad}"
        for col in df.columns:
            if col not in ("channel", "protocol", "attack", "claim", "where", "verdict", "evidence",
                           "reading", "attacker", "status", "catch_method"):
                assert df[col].dtype.kind in "biuf", f"{name}.{col} is {df[col].dtype}"


def test_every_row_reruns_with_dosctl_simulate(
    three_state: tuple[Path, Path, str], capsys: pytest.CaptureFixture[str]
) -> None:
    system, out, _ = three_state
    costs = pd.read_csv(out / "terminal_costs.csv")
    for r in costs[costs.channel == "radio_pair"].itertuples():
        args = ["simulate", "--system", str(system), "--channel", r.channel, "--protocol",
                r.protocol, "--attack", r.attack, "--steps", str(r.steps),
                "--realizations", str(r.realizations), "--seed", str(r.seed)]
        assert main(args) == 0
        printed = capsys.readouterr().out
        assert f"terminal cost {r.terminal_cost_mc:.4f}" in printed, (r, printed)


def test_manifest(three_state: tuple[Path, Path, str]) -> None:
    system, out, _ = three_state
    m = json.loads((out / "manifest.json").read_text())
    assert m["format"] == rp.MANIFEST_FORMAT and m["status"] == "complete"
    assert m["system"]["sha256"] == sha256_file(system) and not m["system"]["paper_system"]
    assert (m["seed"], m["realizations"], m["steps"]) == (3, 20, 8)
    assert m["started_at"] <= m["finished_at"] and re.match(r"^[0-9a-f]{32}$", m["run_id"])
    names = {f["name"] for f in m["files"]}
    figures = {f"trajectories_{c}_{p}.png" for c in ("wifi", "radio_pair") for p in ("udp", "tcp")}
    assert names == {"terminal_costs.csv", "horizon_costs.csv", "detection.csv", "claims.csv",
                     "memory.csv", *figures}
    for f in m["files"]:
        assert sha256_file(out / f["name"]) == f["sha256"]
    assert sorted(p.name for p in out.iterdir()) == sorted([*names, "manifest.json"])


@pytest.fixture(scope="module")
def small_rep(three_state: tuple[Path, Path, str]) -> rp.Reproduction:
    return rp.run_reproduction(three_state[0], realizations=5, steps=3, readings_realizations=0)


def test_figures_for_any_channel_names(small_rep: rp.Reproduction, tmp_path: Path) -> None:
    assert rp._figures(small_rep, tmp_path)


def test_failed_run_says_so_in_the_manifest(
    three_state: tuple[Path, Path, str], small_rep: rp.Reproduction, tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def broken(rep: rp.Reproduction, outdir: Path) -> list[Path]:
        raise RuntimeError("no figures today")

    monkeypatch.setattr(rp, "run_reproduction", lambda *a, **k: small_rep)
    monkeypatch.setattr(rp, "_figures", broken)
    with pytest.raises(RuntimeError, match="no figures today"):
        rp.reproduce(out=tmp_path, system=three_state[0], echo=lambda s: None)
    m = json.loads((tmp_path / "manifest.json").read_text())
    assert m["status"] == "failed" and m["error"] == "RuntimeError: no figures today"
    assert len(m["files"]) == 5 and m["finished_at"] is not None  # the five CSV tables


def test_paper_system_is_recognised_by_content(tmp_path: Path) -> None:
    text = (ROOT / "data" / "paper_test_system.toml").read_text()
    renamed = tmp_path / "whatever.toml"
    renamed.write_text(text.replace("[channels.shared]", "[channels.one]")
                       .replace("[channels.independent]", "[channels.two]")
                       .replace('name = "paper test system (Section VII)"', 'name = "mine"'))
    assert rp.paper_channels(load_system(renamed)) == {"one": "shared", "two": "independent"}
    other = tmp_path / "other.toml"
    other.write_text(text.replace("A = [[1.03, 0.005]", "A = [[1.02, 0.005]"))
    assert rp.paper_channels(load_system(other)) == {}
    assert rp.paper_channels(load_system()) == {"shared": "shared",
                                                 "independent": "independent"}


def test_out_is_checked_before_any_work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    def boom(*args: object, **kwargs: object) -> None:
        raise AssertionError("computed before checking out")

    monkeypatch.setattr(rp, "run_reproduction", boom)
    a_file = tmp_path / "a_file"
    a_file.write_text("keep me")
    with pytest.raises(OutputError, match="out must be a folder; found the existing file"):
        rp.reproduce(out=a_file, echo=lambda s: None)
    assert a_file.read_text() == "keep me"
    with pytest.raises(OutputError, match="out must be a folder dosctl can create"):
        rp.reproduce(out=a_file / "sub", echo=lambda s: None)
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        try:
            with pytest.raises(OutputError, match="out must be a writable folder"):
                rp.reproduce(out=ro, echo=lambda s: None)
        finally:
            ro.chmod(0o755)
    if sys.platform.startswith("linux"):  # unwritable even for root
        with pytest.raises(OutputError, match="out must be a folder dosctl can create"):
            rp.reproduce(out="/proc/dosctl-no-such-folder", echo=lambda s: None)
    assert main(["reproduce", "--out", str(a_file)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("dosctl reproduce: error: out must be a folder") and "\n" not in err
    with pytest.raises(InputError, match="realizations must be an integer >= 1; found 0"):
        rp.reproduce(out=tmp_path / "o", realizations=0, echo=lambda s: None)
    with pytest.raises(InputError, match="steps must be an integer >= 1; found 2.5"):
        rp.reproduce(out=tmp_path / "o", steps=2.5, echo=lambda s: None)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="seed must be an integer >= 0; found True"):
        rp.reproduce(out=tmp_path / "o", seed=True, echo=lambda s: None)
    assert not (tmp_path / "o").exists()  # nothing created for a bad input


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_killed_reproduce_then_rerun(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "dosctl.cli", "reproduce", "--out", str(out)],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    manifest = out / "manifest.json"
    try:
        deadline = time.monotonic() + 60
        while not manifest.is_file() and time.monotonic() < deadline:
            assert proc.poll() is None, "reproduce ended before it could be killed"
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    killed = json.loads(manifest.read_text())
    # the folder says it holds an unfinished run, and whose
    assert killed["status"] == "running" and killed["pid"] == proc.pid
    assert killed["finished_at"] is None and killed["files"] == []
    # a temporary left by a process killed mid-write
    stale = out / f".terminal_costs.csv.dosctl-{_dead_pid()}-0badc0de.tmp"
    stale.write_text("half a table")
    assert main(["reproduce", "--out", str(out), "--realizations", "20",
                 "--readings-realizations", "0"]) == 0
    done = json.loads(manifest.read_text())
    assert done["status"] == "complete" and done["run_id"] != killed["run_id"]
    assert done["realizations"] == 20 and done["system"]["paper_system"]
    assert not [p.name for p in out.iterdir() if TEMP_PATTERN.match(p.name)]
    assert {f["name"] for f in done["files"]} | {"manifest.json"} == {p.name for p in out.iterdir()}


def test_exact_terminal_cost_follows_the_initial_distribution(tmp_path: Path) -> None:
    """With a random initial state (x_cov > 0) the exact terminal cost is that of the Monte
    Carlo's X0 ~ N(x_mean, x_cov), not of a known X0 = x_mean: it lies in the Monte Carlo
    interval (the known-state value lies far below it)."""
    system = tmp_path / "random_start.toml"
    system.write_text(THREE_STATE.replace(
        "x_cov = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]",
        "x_cov = [[4.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 4.0]]"))
    rep = rp.run_reproduction(system=system, realizations=300, progress=False,
                              readings_realizations=0)
    rows = rep.terminal_costs[rep.terminal_costs["attack"] != "nonstationary"]
    assert len(rows) > 0
    for _, r in rows.iterrows():
        assert r["terminal_cost_ci99_low"] <= r["terminal_cost_exact"] <= r[
            "terminal_cost_ci99_high"], (r["channel"], r["protocol"], r["attack"])


def test_per_channel_epsilon_runs_through_every_table(tmp_path: Path) -> None:
    # issue 21: `[channels.X] epsilon = [0.05, 0.1]` crashed after 11 minutes with nothing
    # written ("threshold=None needs a region with one epsilon for all channels")
    system = tmp_path / "per_channel_eps.toml"
    system.write_text(THREE_STATE.replace("epsilon = [0.1, 0.1]", "epsilon = [0.05, 0.15]"))
    rep = rp.run_reproduction(system=system, realizations=40, progress=False,
                              readings_realizations=0)
    mem = rep.memory[rep.memory.channel == "radio_pair"]
    budget = mem[mem.reading == "alarm-budget"]
    assert len(budget) == 2 and budget["catch_probability"].notna().all()
    # the alarm budget is the IID boundary attack's exact catch probability, met by the schedule
    assert (budget["catch_probability"] <= budget["budget"] + 1e-9).all()
    det = rep.detection[rep.detection.channel == "radio_pair"]
    assert det["alarm_probability_exact"].notna().sum() == 4  # nominal and iid, both protocols


def test_a_config_that_cannot_run_fails_before_the_first_run(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # issue 21: every object of the runs is built first, so a config that cannot run fails in
    # seconds naming its channel entry, not after minutes of Monte Carlo
    import dosctl.paper.runs as runs
    from dosctl.errors import ConfigError

    real = runs.RunningMeanMonitor
    ran: list[object] = []

    def monitor(region: object, **kw: object) -> object:
        if not region.shared:  # type: ignore[attr-defined]
            raise InputError("threshold=None needs a region with one epsilon for all channels")
        return real(region, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(runs, "RunningMeanMonitor", monitor)
    monkeypatch.setattr(runs, "simulate", lambda *a, **k: ran.append(a))
    with pytest.raises(ConfigError, match=r"channels\.independent cannot run the reproduction: "
                       r"threshold=None"):
        rp.run_reproduction(realizations=5, progress=False)
    assert ran == []
