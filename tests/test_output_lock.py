"""An output in use by a live dosctl run is refused; a dead run's lock is taken over."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

import dosctl
from dosctl.errors import OutputError
from dosctl.infra._io import LOCK_SUFFIX, output_lock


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


def _reproduce(out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "dosctl.cli", "reproduce", "--out", str(out),
         "--realizations", "20", "--readings-realizations", "0", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


@pytest.mark.slow  # a whole reproduction in a child process
def test_reproduce_says_what_it_runs_at_once_and_a_sigterm_reads_interrupted(
    tmp_path: Path,
) -> None:
    # issue 21: into a pipe, reproduce printed nothing (not even its header) for minutes, and
    # an interrupted run's manifest said "failed" with "KeyboardInterrupt: "
    import json
    import signal

    out = tmp_path / "run"
    proc = _reproduce(out)
    assert proc.stdout is not None
    first = proc.stdout.readline()  # printed before the first run, through a pipe
    assert first.startswith("dosctl reproduce: ")
    assert json.loads((out / "manifest.json").read_text())["status"] == "running"
    assert (out / LOCK_SUFFIX).is_file()
    import time

    time.sleep(3.0)  # into the runs, on the pool of one worker per core
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    # at once, not after the pool's running tasks (it took 32 s; a forked worker that kept the
    # parent's SIGTERM handler hung the run for good)
    assert time.monotonic() - t0 < 15.0, err
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "interrupted (SIGTERM)" in err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    assert manifest["error"] == "interrupted by SIGTERM"
    assert not (out / LOCK_SUFFIX).exists()


@pytest.mark.slow  # a whole reproduction in a child process
def test_reproduce_into_a_busy_out_is_refused_at_once(tmp_path: Path, other_process: int) -> None:
    out = tmp_path / "busy"
    out.mkdir()
    (out / LOCK_SUFFIX).write_text(f"{other_process}\n2026-01-01T00:00:00Z\n")
    proc = _reproduce(out)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2
    assert f"in use by another dosctl run (pid {other_process}" in err
    assert not (out / "manifest.json").exists()


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs Linux /proc")
def test_out_where_nothing_can_be_created_is_refused_before_work() -> None:
    # issue 21: `simulate --out /proc/x.csv` and `sweep --out /proc/x.csv` computed, then
    # failed naming a temporary file (os.access says /proc is writable for root)
    from dosctl.cli import main

    for argv in (
        ["simulate", "--channel", "shared", "--protocol", "udp", "--steps", "5",
         "--realizations", "2", "--out", "/proc/x.csv"],
        ["sweep", "regime", "--out", "/proc/x.csv"],
    ):
        assert main(argv) == 2
    with pytest.raises(OutputError, match="out must be in a writable folder; found /proc"):
        dosctl.sweep(_point, {"x": [1]}, executor="serial", out="/proc/x.csv", progress=False)
    with pytest.raises(OutputError, match="out must be a writable folder; cannot write in /proc"):
        from dosctl.infra._io import prepare_output_folder

        prepare_output_folder("/proc")


@pytest.mark.slow  # a whole reproduction in a child process
def test_reproduce_reports_each_run_off_a_terminal(tmp_path: Path) -> None:
    # issue 21: off a terminal, reproduce showed no progress for minutes
    proc = _reproduce(tmp_path / "log")
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    lines = [ln for ln in out.splitlines() if ln.startswith("reproduce: ")]
    total = int(lines[0].split("/")[1].split()[0])
    assert [int(ln.split()[1].split("/")[0]) for ln in lines] == list(range(1, total + 1))
    assert out.index(lines[-1]) < out.index("Terminal cost")  # progress first, then the tables


@pytest.mark.slow  # a whole reproduction in a child process
def test_a_reader_that_closes_the_pipe_loses_no_file(tmp_path: Path) -> None:
    """`dosctl reproduce | head -3`: the run went on to BrokenPipeError and wrote nothing.

    It keeps computing and writes every table and figure; only its printing is dropped, and
    nothing is printed about the closed pipe.
    """
    import json

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "dosctl.cli", "reproduce", "--out", str(out), "--workers", "1",
         "--realizations", "10", "--steps", "12", "--readings-realizations", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    assert proc.stdout is not None and proc.stderr is not None
    assert proc.stdout.readline().startswith("dosctl reproduce: ")
    proc.stdout.close()  # the reader goes away, as `head` does
    with proc.stderr:
        err = proc.stderr.read()
    assert proc.wait(timeout=300) == 0, err
    assert "BrokenPipe" not in err and "Traceback" not in err, err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete", manifest.get("error")
    for stem in ("terminal_costs", "horizon_costs", "detection", "claims", "memory"):
        assert (out / f"{stem}.csv").is_file()
