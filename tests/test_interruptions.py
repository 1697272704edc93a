"""Interruptions: pool workers die with their parent, stale temporaries, journals, permissions."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dosctl.errors import InputError, JournalMismatchError, OutputError
from dosctl.infra._io import TEMP_PATTERN, remove_stale_temporaries, write_text_atomic
from dosctl.infra.sweep import sweep

from . import sweep_analyses as an

ROOT = Path(__file__).resolve().parents[1]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0); it is dead for our purpose
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _signalled_sweep(tmp_path: Path, sig: signal.Signals) -> tuple[int | None, float, list[int]]:
    """A sweep on its own pool of two 60-second points, sent ``sig`` once both run.

    Returns its exit code, the seconds it took to end after the signal, and the workers still
    alive 15 s later (killed here, after being listed).
    """
    pids = tmp_path / "pids"
    pids.mkdir()
    code = (
        "from dosctl.infra.sweep import sweep\n"
        "from tests.interrupt_analyses import slow_pid\n"
        f"sweep(slow_pid, {{'a': [1, 2], 'pids': [{str(pids)!r}]}}, progress=False,"
        f" out={str(tmp_path / 'res.csv')!r})\n"
    )
    # a shell's background job inherits SIGINT ignored, and Python then keeps it ignored: the
    # child gets the default disposition, as a sweep started from a terminal has
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stderr=subprocess.DEVNULL,
                            preexec_fn=_default_sigint)
    try:
        deadline = time.monotonic() + 60
        while len(list(pids.iterdir())) < 2 and time.monotonic() < deadline:
            assert proc.poll() is None, "the sweep ended before its workers started"
            time.sleep(0.1)
        workers = [int(p.name) for p in pids.iterdir()]
        assert len(workers) == 2 and all(_alive(w) for w in workers)
        t0 = time.monotonic()
        proc.send_signal(sig)
        proc.wait(timeout=30)
        took = time.monotonic() - t0
        deadline = time.monotonic() + 15
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        orphans = [w for w in workers if _alive(w)]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    for w in orphans:  # clean up before failing
        os.kill(w, signal.SIGKILL)
    return proc.returncode, took, orphans


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="checks pids through /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killed_sweep_leaves_no_worker(tmp_path: Path, sig: signal.Signals) -> None:
    _, _, orphans = _signalled_sweep(tmp_path, sig)
    assert not orphans, f"workers {orphans} survived their parent"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="checks pids through /proc")
def test_interrupted_sweep_ends_at_once(tmp_path: Path) -> None:
    # a sweep on its own pool, interrupted (Ctrl-C) while its workers run 60-second points,
    # ends in seconds with no worker left: it used to wait for the running points
    code, took, orphans = _signalled_sweep(tmp_path, signal.SIGINT)
    assert code != 0
    assert took < 15, f"the interrupted sweep took {took:.1f} s to end"
    assert not orphans


def test_files_get_the_usual_permissions(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        path = write_text_atomic(tmp_path / "a.csv", "x\n")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path: Path) -> None:
    stale = tmp_path / f".a.csv.dosctl-{_dead_pid()}-0123abcd.tmp"
    live = tmp_path / f".b.csv.dosctl-{os.getpid()}-0123abcd.tmp"
    other = tmp_path / ".c.csv.tmp"  # not ours: kept
    for p in (stale, live, other):
        p.write_text("half")
    assert TEMP_PATTERN.match(stale.name)
    assert remove_stale_temporaries(tmp_path) == [stale]
    assert not stale.exists() and live.exists() and other.exists()


def test_sweep_removes_stale_temporaries_beside_out(tmp_path: Path) -> None:
    stale = tmp_path / f".res.csv.dosctl-{_dead_pid()}-0123abcd.tmp"
    stale.write_text("half")
    sweep(an.fails_on_two, {"a": [1]}, executor="serial", progress=False, out=tmp_path / "res.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res.csv", "res.csv.journal.jsonl"]


def test_journal_of_another_sweep_is_not_reused(tmp_path: Path) -> None:
    out = tmp_path / "res.csv"
    sweep(an.fails_on_two, {"a": [1, 3]}, executor="serial", progress=False, out=out)
    journal = tmp_path / "res.csv.journal.jsonl"
    origin = json.loads(journal.read_text().splitlines()[0])["_origin"]
    assert origin["analysis"] == "tests.sweep_analyses.fails_on_two"
    assert set(origin) == {"dosctl", "analysis", "code", "seed", "grid"}
    # another analysis on the same out
    with pytest.raises(JournalMismatchError, match=r"analysis: expected 'tests.sweep_analyses"):
        sweep(an.noisy_sum, {"a": [1.0], "b": [0.0]}, executor="serial", progress=False, out=out)
    # another base seed
    with pytest.raises(JournalMismatchError, match="seed: expected 5, found 0"):
        sweep(an.fails_on_two, {"a": [1, 3]}, executor="serial", progress=False, out=out, seed=5)
    # another code version
    lines = [json.loads(x) for x in journal.read_text().splitlines()]
    for row in lines:
        row["_origin"]["dosctl"] = "0.0.1"
    journal.write_text("".join(json.dumps(r) + "\n" for r in lines))
    with pytest.raises(JournalMismatchError, match=r"dosctl: expected '.*', found '0.0.1'.*resume=False"):
        sweep(an.fails_on_two, {"a": [1, 3]}, executor="serial", progress=False, out=out)
    # an old journal without origins
    journal.write_text(json.dumps({"_key": "x", "a": 1}) + "\n")
    with pytest.raises(JournalMismatchError, match="without an origin"):
        sweep(an.fails_on_two, {"a": [1, 3]}, executor="serial", progress=False, out=out)
    # resume=False replaces the journal
    df = sweep(an.noisy_sum, {"a": [1.0], "b": [0.0]}, executor="serial", progress=False,
               out=out, resume=False)
    assert df["total"].tolist() == [1.0]
    assert len(journal.read_text().splitlines()) == 1
    with pytest.raises(InputError, match="resume must be True or False; found 'no'"):
        sweep(an.noisy_sum, {"a": [1.0]}, executor="serial", out=out, resume="no")  # type: ignore[arg-type]


def test_sweep_checks_out_before_any_work(tmp_path: Path) -> None:
    log = tmp_path / "calls.log"
    grid = {"a": [1], "log": [str(log)]}
    with pytest.raises(OutputError, match="out must be a CSV file path; found the existing folder"):
        sweep(an.counted, grid, executor="serial", progress=False, out=tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(OutputError, match="out must be in a folder"):
        sweep(an.counted, grid, executor="serial", progress=False, out=blocker / "res.csv")
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        try:
            with pytest.raises(OutputError, match="out must be in a writable folder"):
                sweep(an.counted, grid, executor="serial", progress=False, out=ro / "res.csv")
        finally:
            ro.chmod(0o755)
    if sys.platform.startswith("linux"):  # unwritable even for root
        with pytest.raises(OutputError, match="out must be in a writable folder; cannot create"):
            sweep(an.counted, grid, executor="serial", progress=False,
                  out="/proc/dosctl-no-such-folder/res.csv")
    assert not log.exists()
