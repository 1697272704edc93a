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
    assert "system file not found" in capsys.readouterr().err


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
