"""dosctl.sweep: executors, deterministic seeds, error rows, resume."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd
import pytest

from dosctl.errors import InputError
from dosctl.infra.sweep import point_seed, sweep, sweep_points

from . import sweep_analyses as an

GRID = {"a": [1.0, 2.0, 3.0], "b": [0.0, 0.5]}


def test_points_and_seeds() -> None:
    pts = sweep_points(GRID)
    assert len(pts) == 6 and pts[0] == {"a": 1.0, "b": 0.0}
    assert point_seed({"a": 1.0, "b": 0.0}) == point_seed({"b": 0.0, "a": 1.0})
    assert point_seed({"a": 1.0}) != point_seed({"a": 1.0}, base_seed=1)


def test_same_numbers_on_every_executor() -> None:
    serial = sweep(an.noisy_sum, GRID, executor="serial", progress=False)
    with ThreadPoolExecutor(2) as ex:
        threaded = sweep(an.noisy_sum, GRID, executor=ex, progress=False)
    pooled = sweep(an.noisy_sum, GRID, progress=False)  # default: local process pool
    pd.testing.assert_frame_equal(serial, threaded)
    pd.testing.assert_frame_equal(serial, pooled)
    assert (serial["total"] == serial["a"] + serial["b"]).all()
    # the seed depends on the point, not on the grid order
    rev = sweep(
        an.noisy_sum, {"a": [3.0, 2.0, 1.0], "b": [0.5, 0.0]}, executor="serial", progress=False
    )
    merged = serial.merge(rev, on=["a", "b"])
    assert (merged["draw_x"] == merged["draw_y"]).all()


def test_failing_point_is_recorded_and_sweep_goes_on() -> None:
    df = sweep(an.fails_on_two, {"a": [1, 2, 3]}, executor="serial", progress=False)
    assert df.loc[df.a == 2, "error"].item() == "ValueError: two is not allowed"
    assert df.loc[df.a == 3, "square"].item() == 9
    assert df.loc[df.a == 1, "error"].isna().all()


def test_resume_skips_finished_points(tmp_path: Path) -> None:
    out = tmp_path / "res.csv"
    log = tmp_path / "calls.log"
    journal = tmp_path / "res.csv.journal.jsonl"
    first = sweep(
        an.counted, {"a": [1, 2], "log": [str(log)]}, executor="serial", progress=False, out=out
    )
    assert len(log.read_text().splitlines()) == 2
    # an interrupted later run: the journal holds a finished point and a half-written line
    lines = journal.read_text().splitlines()
    journal.write_text(lines[0] + "\n" + lines[1][:10])
    log.write_text("")
    df = sweep(
        an.counted, {"a": [1, 2, 3], "log": [str(log)]}, executor="serial", progress=False, out=out
    )
    called = sorted(int(s.split()[0]) for s in log.read_text().splitlines())
    assert called == [2, 3]
    assert list(df["double"]) == [2, 4, 6]
    assert pd.read_csv(out)["double"].tolist() == [2, 4, 6]
    assert first["double"].tolist() == [2, 4]
    assert all("_key" in json.loads(x) for x in journal.read_text().splitlines()[-2:])


def test_bad_arguments() -> None:
    with pytest.raises(InputError, match="executor must be a concurrent.futures.Executor"):
        sweep(an.fails_on_two, {"a": [1]}, executor="threads")
    with pytest.raises(InputError, match=r"grid\['a'\] must be a sequence of values; found int"):
        sweep(an.fails_on_two, {"a": 1})
    with pytest.raises(InputError, match="repeated points"):
        sweep(an.fails_on_two, [{"a": 1}, {"a": 1}])


def test_dask_local_cluster() -> None:
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        df = sweep(an.noisy_sum, GRID, executor=client.get_executor(), progress=False)
    serial = sweep(an.noisy_sum, GRID, executor="serial", progress=False)
    pd.testing.assert_frame_equal(df, serial)


def test_grid_seed_column_is_kept() -> None:
    df = sweep(an.noisy_sum, {"a": [1.0], "b": [0.0], "seed": [7, 8]}, executor="serial",
               progress=False)
    assert df["seed"].tolist() == [7, 8]
    import numpy as np

    assert df["draw"].iloc[0] == float(np.random.default_rng(7).normal())


def _returns_x(x):
    return {"x": 2 * x}


def _returns_value(x, seed=0):
    return {"value": 2 * x}


def test_sweep_keeps_user_columns_and_reserves_its_own():
    with pytest.raises(InputError, match="reserves"):
        sweep(_returns_value, {"x": [1], "error": ["mine"]}, executor="serial", progress=False)
    with pytest.raises(InputError, match="reserves"):
        sweep_points([{"x": 1, "_key": "k"}])
    df = sweep(_returns_x, {"x": [1, 2]}, executor="serial", progress=False)
    assert df["x"].tolist() == [1, 2]  # the grid column is kept, never overwritten
    assert all("grid columns or reserved" in e for e in df["error"])
    df = sweep(_returns_value, [{"x": 1, "seed": 7}, {"x": 2, "seed": 9}], executor="serial",
               progress=False)
    assert df["seed"].tolist() == [7, 9] and df["value"].tolist() == [2, 4]
    assert df["error"].isna().all()
