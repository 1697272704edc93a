"""``run_reproduction(executor=)`` and ``dosctl reproduce --dask``: each channel entry and
protocol one task, the same tables as the run in this process (issue 21, a cluster from the
CLI)."""

from __future__ import annotations

from concurrent.futures import Executor, Future
from pathlib import Path

import pandas as pd
import pytest

import dosctl.paper.reproduce as rp
from dosctl.cli import main
from tests.test_reproduce_any_system import THREE_STATE

TABLES = ("terminal_costs", "horizon_costs", "detection", "claims", "memory")


@pytest.fixture
def own(tmp_path: Path) -> Path:
    path = tmp_path / "my_plant.toml"
    path.write_text(THREE_STATE)
    return path


class _Remote(Executor):
    """Each task and its result through cloudpickle, as a dask worker receives and returns them."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple[object, ...]]] = []

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def, override]
        import cloudpickle

        self.calls.append((fn.__name__, args))

        call = cloudpickle.loads(cloudpickle.dumps((fn, args, kwargs)))
        fut: Future[object] = Future()
        fut.set_result(cloudpickle.loads(cloudpickle.dumps(call[0](*call[1], **call[2]))))
        return fut


def _same_tables(a: pd.DataFrame, b: pd.DataFrame, name: str) -> None:
    """Equal tables but for the clock (``closed_loop_seconds``, a run's own timing)."""
    drop = [c for c in ("closed_loop_seconds",) if c in a]
    assert (a[drop].isna() == b[drop].isna()).all().all()
    pd.testing.assert_frame_equal(a.drop(columns=drop), b.drop(columns=drop), obj=name)


def test_an_executor_gives_the_tables_of_this_process(own: Path) -> None:
    pytest.importorskip("cloudpickle")
    here = rp.run_reproduction(system=own, realizations=20, progress=False)
    lines: list[str] = []
    remote = _Remote()
    there = rp.run_reproduction(system=own, realizations=20, progress=None, log=lines.append,
                                executor=remote)
    for name in TABLES:
        _same_tables(getattr(there, name), getattr(here, name), name)
    # the history-keeping runs first, the largest decision problems first (the independent
    # channel's running-mean runs: most variables and rows), then the configurations
    from dosctl.paper.runs import _history_size

    names = [name for name, _ in remote.calls]
    assert names[:8] == ["_history_run"] * 8 and "_history_run" not in names[8:]
    sizes = [_history_size(list(a[0].designs.values())[a[1]], a[4])  # type: ignore[attr-defined]
             for _, a in remote.calls[:8]]
    assert sizes == sorted(sizes, reverse=True) and sizes[0] > sizes[-1]
    assert remote.calls[0][1][4] == "running-mean"
    # the history-keeping closed-loop runs ran (tasks of their own on the executor)
    hist = here.memory[here.memory.reading.isin(["running-mean", "horizon-mean"])]
    assert (hist["status"] == "receding with history").all() and len(hist) == 8
    assert list(there.simulations) == list(here.simulations)
    assert list(there.budgeted) == list(here.budgeted)
    # the progress lines count every run of the four configurations (2 channels x 2 protocols),
    # the two history-keeping runs of each included, one line per run
    counts = [int(ln.split()[1].split("/")[0]) for ln in lines if ln.startswith("reproduce: ")]
    assert counts == list(range(1, 25))
    assert lines[-1].startswith("reproduce: 24/24 runs done")


def test_a_local_process_pool_gives_the_tables_of_this_process(own: Path,
                                                                tmp_path: Path) -> None:
    # the default `dosctl reproduce` runs on a pool of one process per core: a plant pickles
    # (python-control's StateSpace does not) and the tables are those of --workers 1
    small = ["--realizations", "10", "--readings-realizations", "2"]
    assert main(["reproduce", "--system", str(own), *small, "--workers", "1",
                 "--out", str(tmp_path / "serial")]) == 0
    assert main(["reproduce", "--system", str(own), *small, "--workers", "2",
                 "--out", str(tmp_path / "pool")]) == 0
    for name in TABLES:
        _same_tables(pd.read_csv(tmp_path / "pool" / f"{name}.csv"),
                     pd.read_csv(tmp_path / "serial" / f"{name}.csv"), name)


@pytest.mark.slow
def test_reproduce_on_a_dask_cluster_matches_the_local_run(own: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    argv = ["reproduce", "--system", str(own), "--realizations", "20",
            "--readings-realizations", "2"]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        assert main([*argv, "--dask", cluster.scheduler_address,
                     "--out", str(tmp_path / "dask")]) == 0
    assert main([*argv, "--out", str(tmp_path / "local")]) == 0
    for name in TABLES:
        _same_tables(pd.read_csv(tmp_path / "dask" / f"{name}.csv"),
                     pd.read_csv(tmp_path / "local" / f"{name}.csv"), name)


def test_reproduce_dask_flag_errors(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "--dask", "tcp://127.0.0.1:9", "--workers", "2"]) == 2
    assert "--dask and --workers exclude each other" in capsys.readouterr().err
