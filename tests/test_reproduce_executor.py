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

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def, override]
        import cloudpickle

        call = cloudpickle.loads(cloudpickle.dumps((fn, args, kwargs)))
        fut: Future[object] = Future()
        fut.set_result(cloudpickle.loads(cloudpickle.dumps(call[0](*call[1], **call[2]))))
        return fut


def test_an_executor_gives_the_tables_of_this_process(own: Path) -> None:
    pytest.importorskip("cloudpickle")
    here = rp.run_reproduction(system=own, realizations=20, progress=False)
    lines: list[str] = []
    there = rp.run_reproduction(system=own, realizations=20, progress=None, log=lines.append,
                                executor=_Remote())
    for name in TABLES:
        pd.testing.assert_frame_equal(getattr(there, name), getattr(here, name), obj=name)
    assert list(there.simulations) == list(here.simulations)
    assert list(there.budgeted) == list(here.budgeted)
    # the progress lines count every run of the four configurations (2 channels x 2 protocols)
    assert lines and lines[-1].startswith("reproduce: 16/16 runs done")


@pytest.mark.slow
def test_reproduce_on_a_dask_cluster_matches_the_local_run(own: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    argv = ["reproduce", "--system", str(own), "--realizations", "20"]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        assert main([*argv, "--dask", cluster.scheduler_address,
                     "--out", str(tmp_path / "dask")]) == 0
    assert main([*argv, "--out", str(tmp_path / "local")]) == 0
    for name in TABLES:
        pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "dask" / f"{name}.csv"),
                                      pd.read_csv(tmp_path / "local" / f"{name}.csv"), obj=name)


def test_reproduce_dask_flag_errors(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "--dask", "tcp://127.0.0.1:9", "--workers", "2"]) == 2
    assert "unrecognized arguments: --workers 2" in capsys.readouterr().err
