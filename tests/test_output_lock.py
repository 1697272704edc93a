"""An output in use by a live dosctl run is refused; a dead run's lock is taken over."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

import dosctl
from dosctl._io import LOCK_SUFFIX, output_lock
from dosctl.errors import OutputError


@pytest.fixture
def other_process() -> Iterator[int]:
    """The pid of a live process that is not this one."""
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        yield proc.pid
    finally:
        proc.kill()
        proc.wait()


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_folder_lock_is_exclusive_and_released(tmp_path: Path, other_process: int) -> None:
    with output_lock(tmp_path) as lock:
        assert lock == tmp_path / LOCK_SUFFIX and lock.read_text().startswith(f"{os.getpid()}\n")
        with pytest.raises(OutputError, match="already in use by this process"):
            with output_lock(tmp_path):
                pass
    assert not lock.exists()
    lock.write_text(f"{other_process}\n2026-01-01T00:00:00Z\n")
    with pytest.raises(OutputError, match=rf"out: .* in use by another dosctl run \(pid "
                       rf"{other_process}, started 2026-01-01T00:00:00Z\)"):
        with output_lock(tmp_path):
            pass
    assert lock.read_text().startswith(str(other_process))  # the live holder's lock is kept


def test_lock_of_a_dead_process_is_taken_over(tmp_path: Path) -> None:
    target = tmp_path / "table.csv"
    lock = tmp_path / f".table.csv{LOCK_SUFFIX}"
    lock.write_text(f"{_dead_pid()}\n2026-01-01T00:00:00Z\n")
    with output_lock(target, name="--out") as held:
        assert held == lock and lock.read_text().startswith(f"{os.getpid()}\n")
    assert not lock.exists()


def _point(x: int) -> dict[str, int]:
    return {"y": 2 * x}


def test_sweep_into_a_busy_out_is_refused_before_work(tmp_path: Path, other_process: int) -> None:
    out = tmp_path / "s.csv"
    (tmp_path / f".s.csv{LOCK_SUFFIX}").write_text(f"{other_process}\n2026-01-01T00:00:00Z\n")
    with pytest.raises(OutputError, match="in use by another dosctl run"):
        dosctl.sweep(_point, {"x": [1, 2]}, executor="serial", out=out, progress=False)
    assert not out.exists() and not (tmp_path / "s.csv.journal.jsonl").exists()
    (tmp_path / f".s.csv{LOCK_SUFFIX}").unlink()
    df = dosctl.sweep(_point, {"x": [1, 2]}, executor="serial", out=out, progress=False)
    assert list(df["y"]) == [2, 4] and out.is_file()
    assert not (tmp_path / f".s.csv{LOCK_SUFFIX}").exists()
