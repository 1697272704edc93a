"""``dosctl defend``: end to end on a small grid, its outputs, and how it passes its flags."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from dosctl.cli import main
from dosctl.studies.defender import CLI_MONITORS, recommend_monitor


def test_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["defend", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "usage: dosctl defend" in out and "--false-alarm" in out


def test_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "defend"
    argv = ["defend", "--false-alarm", "0.02", "--steps", "15", "--families", "iid",
            "--channel", "shared", "--protocol", "udp", "--workers", "1", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    df = pd.read_csv(out / "frontier.csv")
    assert len(df) == len(CLI_MONITORS) and df["error"].isna().all()
    assert (df["false_alarm_achieved"] <= 0.02 + 1e-15).all()
    assert set(df["searched"]) == {"iid"}
    assert (out / "frontier.png").stat().st_size > 0
    rec = recommend_monitor(df.assign(error=None))
    assert rec["recommended"].iloc[0] in text
    assert "attack families searched: iid" in text
    assert f"{len(df)} points" in text
    assert not list(out.glob("*.tmp*"))  # written atomically: no temporaries left


def test_flags_reach_the_grid(monkeypatch: pytest.MonkeyPatch,
                              capsys: pytest.CaptureFixture[str]) -> None:
    import dosctl.studies.defender as defender

    seen: dict[str, object] = {}

    def fake(executor: object = None, grid: object = None, **kw: object) -> pd.DataFrame:
        seen["executor"], seen["grid"], seen["seed"] = executor, grid, kw.get("seed")
        rows = [dict(p, label=defender.monitor_label(p["monitor"], p["parameter"], p["scaled"]),
                     threshold=0.1, false_alarm_achieved=0.001, calibration="exact",
                     cost_increase=float(i), relative_increase=0.0, worst_family="iid",
                     status="local", boundary_caught=0.5, nominal_cost=1.0, error=None)
                for i, p in enumerate(grid)]  # type: ignore[arg-type]
        rows[1].update(label=None, error="InputError: boom")  # a failed point is reported
        return pd.DataFrame(rows)

    monkeypatch.setattr(defender, "defender_study", fake)
    assert main(["defend", "--false-alarm", "0.01,0.05", "--steps", "30", "--budget", "0.2",
                 "--families", "schedule,iid", "--seed", "7", "--workers", "1"]) == 0
    grid = seen["grid"]
    assert isinstance(grid, list)
    assert {p["false_alarm"] for p in grid} == {0.01, 0.05}
    assert {p["steps"] for p in grid} == {30} and {p["budget"] for p in grid} == {0.2}
    assert {p["families"] for p in grid} == {"schedule,iid"}
    assert {p["channel"] for p in grid} == {"shared", "independent"}
    assert seen["executor"] == "serial" and seen["seed"] == 7
    cap = capsys.readouterr()
    assert "running_mean(burn_in=10)" in cap.out
    assert "warning: shared udp running_mean(burn_in=20) at false alarm 0.01: InputError: boom" \
        in cap.err
