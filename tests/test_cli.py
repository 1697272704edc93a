"""The dosctl command: help, one-line errors without tracebacks, JSON output."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dosctl.cli import main


@pytest.mark.parametrize("cmd", ["reproduce", "analyse", "simulate", "sweep"])
def test_help(cmd: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([cmd, "--help"])
    assert exc.value.code == 0
    assert "usage: dosctl" in capsys.readouterr().out


def test_benchmarks_help() -> None:
    # the benchmarks left the wheel (and the CLI) for benchmarks/ at the repository root
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-m", "benchmarks", "--help"], cwd=root,
                         capture_output=True, text=True, check=True)
    assert "usage: python -m benchmarks" in out.stdout


def test_bad_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nA = [[1.0, 2.0]]\nB = [[1.0]]\nnoise_cov = [[1.0]]\n"
                   "[design]\nhorizon = 3\nQ = [[1.0]]\nOmega = [[1.0]]\nPsi = [[1.0]]\n"
                   "[channels.one]\ndelivery = 0.5\nepsilon = 0.1\n")
    assert main(["analyse", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dosctl analyse: error: ")
    assert "Traceback" not in err[0] and "A must be a square" in err[0]
    assert main(["analyse", str(tmp_path / "missing.toml")]) == 2
    assert "config file not found" in capsys.readouterr().err


def test_bad_values(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--attack", "1.5", "--realizations", "10"]) == 2
    assert "attack must lie in [0, 1]" in capsys.readouterr().err
    assert main(["simulate", "--attack", "lots", "--realizations", "10"]) == 2
    assert "--attack must be nominal, iid, nonstationary" in capsys.readouterr().err
    assert main(["simulate", "--channel", "wifi", "--realizations", "10"]) == 2
    assert "--channel must be one of shared, independent" in capsys.readouterr().err
    assert main(["analyse", "data/paper_test_system.toml", "--state", "a,b"]) == 2
    assert "--state must be comma-separated" in capsys.readouterr().err


def test_analyse_json(capsys: pytest.CaptureFixture[str]) -> None:
    root = Path(__file__).resolve().parents[1]
    assert main(["analyse", str(root / "data" / "paper_test_system.toml"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"gates", "attacks"} <= set(doc)
    assert all(row["certified"] for row in doc["attacks"])
    assert all(row["nonstationary cost"] >= row["iid cost"] - 1e-9 for row in doc["attacks"])


def test_simulate_writes_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run.csv"
    assert main(["simulate", "--attack", "iid", "--realizations", "20", "--steps", "5",
                 "--out", str(out)]) == 0
    assert out.is_file() and "terminal cost" in capsys.readouterr().out


def _one_error_line(capsys: pytest.CaptureFixture[str], command: str) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"dosctl {command}: error: ") and "Traceback" not in err
    return lines[0]


def test_template_prints_a_loadable_file(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    from dosctl import load_system

    assert main(["template"]) == 0
    out = tmp_path / "mine.toml"
    out.write_text(capsys.readouterr().out)
    cfg = load_system(out)
    assert cfg.channels == ["shared", "independent"]


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["simulate", "--steps", "0"], "--steps"),
        (["simulate", "--realizations", "0"], "--realizations"),
        (["simulate", "--seed", "-1"], "--seed"),
        (["sweep", "regime", "--workers", "0"], "--workers"),
        (["sweep", "regime", "--workers", "-4"], "--workers"),
        (["reproduce", "--realizations", "0"], "--realizations"),
        (["reproduce", "--readings-realizations", "-1"], "--readings-realizations"),
    ],
)
def test_zero_and_negative_flags_are_errors(argv: list[str], flag: str,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    line = _one_error_line(capsys, argv[0])
    assert f"{flag} must be an integer >=" in line and f"found {argv[-1]}" in line


def test_simulate_uses_the_file_seed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from dosctl.infra.config import default_system_path

    mine = tmp_path / "seeded.toml"
    mine.write_text(default_system_path().read_text().replace("seed = 0 ", "seed = 7 "))
    base = ["simulate", "--realizations", "20", "--steps", "5"]
    assert main([*base, "--system", str(mine)]) == 0
    from_file = capsys.readouterr().out
    assert main([*base, "--seed", "7"]) == 0
    assert capsys.readouterr().out == from_file
    assert "seed 7" in from_file
    assert main(base) == 0
    assert "seed 0" in capsys.readouterr().out


def test_simulate_out_is_checked_before_computing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import dosctl.loop.closedloop

    def boom(*args: object, **kwargs: object) -> None:
        raise AssertionError("simulate ran before --out was checked")

    monkeypatch.setattr(dosctl.loop.closedloop, "simulate", boom)
    for out, fact in [(tmp_path, "an existing directory"),
                      (tmp_path / "no" / "run.csv", "does not exist")]:
        assert main(["simulate", "--out", str(out)]) == 2
        line = _one_error_line(capsys, "simulate")
        assert "--out" in line and fact in line


@pytest.mark.parametrize(("workers", "kind"), [(None, "default"), ("1", "serial"), ("3", 3)])
def test_sweep_workers(workers: str | None, kind: object, monkeypatch: pytest.MonkeyPatch,
                       capsys: pytest.CaptureFixture[str]) -> None:
    import pandas as pd

    import dosctl.studies

    seen: list[object] = []

    def fake(executor: object = None, out: object = None, progress: object = None,
             **kw: object) -> object:
        seen.append(getattr(executor, "_max_workers", "default" if executor is None else executor))
        return pd.DataFrame({"x": [1]})

    fake.grid = lambda: [{"x": 1}]  # type: ignore[attr-defined]  # a Study's default grid

    monkeypatch.setattr(dosctl.studies, "regime_study", fake)
    monkeypatch.setattr("dosctl.cli._cores", lambda: 8)  # --workers 3 is not capped
    argv = ["sweep", "regime"] + ([] if workers is None else ["--workers", workers])
    assert main(argv) == 0
    assert seen == [kind]


def test_workers_capped_at_the_cores_with_a_warning(monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    # issue 21: --workers 1000 started 1000 processes on 2 cores
    import pandas as pd

    import dosctl.studies

    seen: list[object] = []

    def fake(executor: object = None, out: object = None, progress: object = None,
             **kw: object) -> object:
        seen.append(getattr(executor, "_max_workers", executor))
        return pd.DataFrame({"x": [1]})

    fake.grid = lambda: [{"x": 1}]  # type: ignore[attr-defined]  # a Study's default grid

    monkeypatch.setattr(dosctl.studies, "regime_study", fake)
    monkeypatch.setattr("dosctl.cli._cores", lambda: 2)
    assert main(["sweep", "regime", "--workers", "1000"]) == 0
    assert seen == [2]
    assert "dosctl sweep: warning: --workers 1000 capped at the 2 available cores" in (
        capsys.readouterr().err)


def test_analyse_without_a_file_uses_the_embedded_system(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import dosctl.analyse

    seen: list[object] = []

    def fake(cfg: object, x: object = None, **kw: object) -> dict[str, object]:
        seen.append(cfg)
        return {}

    monkeypatch.setattr(dosctl.analyse, "analyse_system", fake)
    assert main(["analyse"]) == 0
    from dosctl.infra.config import SystemConfig, default_system_path

    assert isinstance(seen[0], SystemConfig) and seen[0].path == default_system_path()


UNSTABLE = """name = "unstable at full delivery"
[plant]
A = [[1.5]]
B = [[1.0]]
noise_cov = [[0.01]]
x_mean = [1.0]
[design]
horizon = 3
Q = [[1.0]]
Omega = [[1.0]]
Psi = [[1000.0]]
[channels.one]
delivery = 0.7
epsilon = 0.1
"""


def test_analyse_reports_an_unstable_design(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "unstable.toml"
    p.write_text(UNSTABLE)
    assert main(["analyse", str(p), "--json"]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert len(doc["gates"]) == 2 and len(doc["attacks"]) == 2
    assert all(row["critical delivery"] is None for row in doc["gates"])
    assert not any(row["stable (delivery 1)"] for row in doc["gates"])
    assert len(doc["warnings"]) == 2 and "even at delivery 1" in doc["warnings"][0]
    warn = cap.err.strip().splitlines()
    assert len(warn) == 2 and all(w.startswith("dosctl analyse: warning: ") for w in warn)
    assert main(["analyse", str(p)]) == 0
    out = capsys.readouterr().out
    assert "gates:" in out and "attacks:" in out


def test_analyse_state_length(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["analyse", "--state", "1,2,3"]) == 2
    line = _one_error_line(capsys, "analyse")
    assert "--state must have n = 2 numbers" in line and "found 3" in line


def test_no_help_cites_repository_files() -> None:
    import argparse

    parser = main.__globals__["build_parser"]()
    texts = [parser.format_help()]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            texts += [p.format_help() for p in action.choices.values()]
    for text in texts:
        assert "NOTES" not in text and "paper_test_system.toml" not in text
    assert any("dosctl template" in t for t in texts)
    # help text on every flag of every command
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                for a in sub._actions:
                    assert a.help, (name, a.dest)


def test_channel_default(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from dosctl.infra.config import default_system_path

    text = default_system_path().read_text()
    two = tmp_path / "two.toml"
    two.write_text(text.replace("[channels.independent]", "[channels.wired]"))
    assert main(["simulate", "--system", str(two), "--realizations", "5", "--steps", "2"]) == 2
    err = capsys.readouterr().err
    assert "--channel is required" in err and "shared, wired" in err
    start = text.index("\n[channels.independent]")
    one = tmp_path / "one.toml"
    one.write_text(text[:start] + text[text.index("\n[simulation]"):])
    assert main(["simulate", "--system", str(one), "--realizations", "5", "--steps", "2"]) == 0


@pytest.mark.slow
def test_sweep_and_defend_on_a_dask_cluster_match_the_local_run(tmp_path: Path) -> None:
    # issue 21: a cluster from the CLI, with the same results as the local pool
    import pandas as pd

    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert main(["sweep", "detection", "--dask", address,
                     "--out", str(tmp_path / "dask.csv")]) == 0
        defend = ["defend", "--channel", "shared", "--protocol", "udp", "--families", "iid"]
        assert main([*defend, "--dask", address, "--out", str(tmp_path / "dd")]) == 0
    assert main(["sweep", "detection", "--workers", "1", "--out", str(tmp_path / "local.csv")]) == 0
    assert main([*defend, "--workers", "1", "--out", str(tmp_path / "dl")]) == 0
    a, b = pd.read_csv(tmp_path / "dask.csv"), pd.read_csv(tmp_path / "local.csv")
    pd.testing.assert_frame_equal(a, b)
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "dd" / "frontier.csv"),
                                  pd.read_csv(tmp_path / "dl" / "frontier.csv"))


def test_dask_flag_errors(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "regime", "--dask", "tcp://127.0.0.1:9", "--workers", "2"]) == 2
    assert "--dask and --workers exclude each other" in capsys.readouterr().err


@pytest.mark.slow  # the client waits out its 10 s connection timeout
def test_dask_unreachable_scheduler(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "regime", "--dask", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "--dask must be the address of a running dask scheduler" in err
    assert "tcp://127.0.0.1:9" in err


def test_simulate_names_what_it_ran_and_a_defaulted_channel(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # issue 21: with channels shared and independent, simulate picked independent silently and
    # its output named no channel, protocol or attack
    assert main(["simulate", "--realizations", "10", "--steps", "5", "--attack", "0.6"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("channel independent (the default among the config's entries "
                            "shared, independent; choose one with --channel)")
    assert first.endswith("protocol udp, attack delivery 0.6")
    assert main(["simulate", "--channel", "shared", "--protocol", "tcp", "--realizations", "10",
                 "--steps", "5", "--attack", "iid"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == "channel shared, protocol tcp, attack iid"


def test_simulate_attack_takes_one_mean_per_input(capsys: pytest.CaptureFixture[str]) -> None:
    # issue 21: simulate --attack could not give per-channel means
    argv = ["simulate", "--channel", "independent", "--steps", "5", "--realizations", "10"]
    assert main([*argv, "--attack", "0.6,0.0"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == "channel independent, protocol udp, attack delivery 0.6, 0"
    from dosctl import load_system, simulate

    d = load_system().designs["independent"]
    sim = simulate(d, "udp", [0.6, 0.0], steps=5, realizations=10, seed=0)
    assert f"terminal cost {sim.terminal_cost:.4f}" in out
    assert main([*argv, "--attack", "0.6,1.5"]) == 2
    assert "--attack must lie in [0, 1]; found 1.5" in capsys.readouterr().err


def test_reproduce_help_states_the_default_readings_realizations(
        capsys: pytest.CaptureFixture[str]) -> None:
    from dosctl.paper.settings import READINGS_REALIZATIONS

    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"(default: {READINGS_REALIZATIONS}, dosctl.paper.settings.READINGS_REALIZATIONS" in text
