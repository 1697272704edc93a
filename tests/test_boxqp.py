"""Tests of dosctl.boxqp: certified box-QP maximisation against exhaustive enumeration."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dosctl.boxqp import BoxQPResult, enumerate_box_qp, maximize_box_qp
from dosctl.errors import DimensionError, InputError, NonFiniteError


def _f(H: np.ndarray, c: np.ndarray, x: np.ndarray) -> float:
    Hs = 0.5 * (H + H.T)
    return float(x @ Hs @ x + c @ x)


def _instance(rng: np.random.Generator, kind: str, n: int) -> tuple[np.ndarray, ...]:
    M = rng.normal(size=(n, n))
    if kind == "zero-diag":
        H = M + M.T
        np.fill_diagonal(H, 0.0)
    elif kind == "psd":
        H = M @ M.T
    elif kind == "indefinite":
        H = M + M.T
    elif kind == "negdiag":  # mostly concave: negative diagonal, interior optima
        H = -(M @ M.T) + 0.5 * (M + M.T)
    elif kind == "nsd":
        H = -(M @ M.T)
    else:  # pragma: no cover
        raise AssertionError(kind)
    c = 2.0 * rng.normal(size=n)
    lo = rng.uniform(-1.0, 0.5, size=n)
    hi = lo + rng.uniform(0.0, 2.0, size=n)
    if n > 1 and rng.random() < 0.2:
        hi[0] = lo[0]  # a fixed coordinate
    return H, c, lo, hi


def _check(res: BoxQPResult, H: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    assert np.all(res.x >= lo) and np.all(res.x <= hi)
    assert res.value == pytest.approx(_f(H, c, res.x), rel=1e-12, abs=1e-12)
    assert res.gap >= 0.0
    assert res.upper_bound >= res.value
    assert res.gap == pytest.approx(res.upper_bound - res.value, abs=1e-12)
    if res.certified:
        assert res.gap <= 1e-6 * max(1.0, abs(res.value)) + 1e-15


KINDS = ["zero-diag", "psd", "indefinite", "negdiag", "nsd"]


@pytest.mark.parametrize("kind", KINDS)
def test_equals_enumeration_random(kind: str) -> None:
    rng = np.random.default_rng(KINDS.index(kind))
    for _ in range(60):
        n = int(rng.integers(1, 9))
        H, c, lo, hi = _instance(rng, kind, n)
        ref = enumerate_box_qp(H, c, lo, hi)
        _check(ref, H, c, lo, hi)
        for method in ("auto", "branch-and-bound"):
            res = maximize_box_qp(H, c, lo, hi, method=method)
            _check(res, H, c, lo, hi)
            assert res.certified
            tol = 1e-6 * max(1.0, abs(ref.value))
            assert res.value >= ref.value - tol
            assert res.upper_bound >= ref.value - 1e-9
            assert res.value <= ref.value + 1e-9  # enumeration is exact


@pytest.mark.parametrize("kind", ["zero-diag", "psd"])
def test_branch_and_bound_vertex_problems(kind: str) -> None:
    # n > 16 skips the enumeration fast path: exercises the branch-and-bound on vertices
    rng = np.random.default_rng(7 + len(kind))
    for _ in range(4):
        n = 18
        H, c, _, _ = _instance(rng, kind, n)
        lo, hi = np.zeros(n), np.ones(n)
        ref = enumerate_box_qp(H, c, lo, hi)
        res = maximize_box_qp(H, c, lo, hi)
        _check(res, H, c, lo, hi)
        assert res.method == "branch-and-bound"
        assert res.certified
        assert res.value == pytest.approx(ref.value, rel=1e-6, abs=1e-6)


def test_interior_optimum_found() -> None:
    # strictly concave in each coordinate: maximiser inside the box
    H = np.array([[-2.0, 0.5], [0.5, -1.0]])
    c = np.array([1.0, 0.3])
    res = maximize_box_qp(H, c, [-5.0, -5.0], [5.0, 5.0])
    xstar = np.linalg.solve(-2.0 * H, c)
    assert res.method == "concave-qp"
    assert res.certified
    np.testing.assert_allclose(res.x, xstar, atol=1e-5)


def test_mixed_spatial_vertex_branch_and_bound() -> None:
    rng = np.random.default_rng(11)
    for _ in range(15):
        n = 7
        M = rng.normal(size=(n, n))
        H = M + M.T
        H[np.diag_indices(n)] = rng.normal(size=n) * 2.0
        c = rng.normal(size=n)
        lo, hi = -np.ones(n), np.ones(n)
        ref = enumerate_box_qp(H, c, lo, hi)
        res = maximize_box_qp(H, c, lo, hi, tol=1e-8)
        _check(res, H, c, lo, hi)
        assert res.certified
        assert res.value == pytest.approx(ref.value, rel=1e-6, abs=1e-6)


def test_never_certified_with_open_gap() -> None:
    rng = np.random.default_rng(3)
    n = 30
    M = rng.normal(size=(n, n))
    H = M + M.T
    np.fill_diagonal(H, 0.0)
    c = rng.normal(size=n)
    res = maximize_box_qp(H, c, np.zeros(n), np.ones(n), max_nodes=1)
    _check(res, H, c, np.zeros(n), np.ones(n))
    if not res.certified:
        assert res.gap > 1e-6 * max(1.0, abs(res.value))
    assert res.nodes <= 1


def test_enumeration_too_large() -> None:
    n = 30
    with pytest.raises(InputError, match="too large to enumerate"):
        enumerate_box_qp(np.zeros((n, n)), np.zeros(n), np.zeros(n), np.ones(n))


def test_to_pandas_one_row() -> None:
    res = maximize_box_qp(np.eye(2), [1.0, -1.0], [0.0, 0.0], [1.0, 1.0])
    df = res.to_pandas()
    assert len(df) == 1
    assert {"value", "upper_bound", "gap", "certified", "method", "x"} <= set(df.columns)


def test_fixed_and_empty() -> None:
    res = maximize_box_qp(np.eye(2), [1.0, 1.0], [0.5, 0.5], [0.5, 0.5])
    assert res.certified and res.value == pytest.approx(1.5)
    res0 = maximize_box_qp(np.zeros((0, 0)), np.zeros(0), np.zeros(0), np.zeros(0))
    assert res0.value == 0.0 and res0.certified


def test_asymmetric_H_is_symmetrised() -> None:
    H = np.array([[0.0, 2.0], [0.0, 0.0]])
    c = np.array([-0.5, -0.5])
    res = maximize_box_qp(H, c, [0.0, 0.0], [1.0, 1.0])
    assert res.value == pytest.approx(1.0)  # 2 x1 x2 - x1/2 - x2/2 at (1, 1)


@pytest.mark.parametrize(
    ("args", "exc", "match"),
    [
        ((np.zeros((2, 3)), np.zeros(2), np.zeros(2), np.ones(2)), DimensionError, "H"),
        ((np.eye(2), np.zeros(3), np.zeros(2), np.ones(2)), DimensionError, "c"),
        ((np.eye(2), np.zeros(2), np.zeros(3), np.ones(2)), DimensionError, "lo"),
        ((np.eye(2), np.zeros(2), np.zeros(2), np.ones(1)), DimensionError, "hi"),
        ((np.eye(2), np.zeros(2), np.ones(2), np.zeros(2)), InputError, "lo must not exceed hi"),
        ((np.eye(2) * np.nan, np.zeros(2), np.zeros(2), np.ones(2)), NonFiniteError, "H"),
        ((np.eye(2), [0.0, np.nan], np.zeros(2), np.ones(2)), NonFiniteError, "c"),
        ((np.eye(2), np.zeros(2), [np.nan, 0.0], np.ones(2)), NonFiniteError, "lo"),
        ((np.eye(2), np.zeros(2), np.zeros(2), [1.0, np.inf]), NonFiniteError, "hi"),
    ],
)
def test_bad_input(args: tuple[object, ...], exc: type[Exception], match: str) -> None:
    with pytest.raises(exc, match=match):
        maximize_box_qp(*args)
    with pytest.raises(exc, match=match):
        enumerate_box_qp(*args)


def test_bad_options() -> None:
    with pytest.raises(InputError, match="tol"):
        maximize_box_qp(np.eye(1), [0.0], [0.0], [1.0], tol=-1.0)
    with pytest.raises(InputError, match="max_nodes"):
        maximize_box_qp(np.eye(1), [0.0], [0.0], [1.0], max_nodes=0)
    with pytest.raises(InputError, match="time_limit"):
        maximize_box_qp(np.eye(1), [0.0], [0.0], [1.0], time_limit=0.0)
    with pytest.raises(InputError, match="method"):
        maximize_box_qp(np.eye(1), [0.0], [0.0], [1.0], method="magic")
    # a string or a NaN is a dosctl error naming the argument, not a ValueError from float()
    for kw in ({"tol": "x"}, {"tol": float("nan")}, {"time_limit": "soon"}, {"offset": "x"},
               {"offset": float("inf")}):
        with pytest.raises(InputError, match=next(iter(kw))):
            maximize_box_qp(np.eye(1), [0.0], [0.0], [1.0], **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_offset_sets_what_the_tolerance_is_relative_to(seed: int) -> None:
    # an attack's cost is its attack term plus a constant: with ``offset`` the certificate is
    # relative to the term plus the offset. A root-only run's gap decides both verdicts
    rng = np.random.default_rng(seed)
    n = 30
    M = rng.normal(size=(n, n))
    H = M + M.T
    np.fill_diagonal(H, 0.0)
    c = rng.normal(size=n)
    lo, hi = np.zeros(n), np.ones(n)
    tol = 1e-6
    root = maximize_box_qp(H, c, lo, hi, max_nodes=1, tol=tol)
    assert root.gap > tol * max(1.0, abs(root.value))  # open at the root: the case under test
    big = 2.0 * root.gap / tol + abs(root.value)
    loose = maximize_box_qp(H, c, lo, hi, max_nodes=1, tol=tol, offset=big)
    assert loose.certified and loose.gap <= tol * max(1.0, abs(loose.value + big))
    # the looser tolerance ends the search sooner, at a value within it of the optimum
    exact = maximize_box_qp(H, c, lo, hi, tol=1e-9)
    assert exact.certified
    for off in (0.0, 1e3 * abs(exact.value), -exact.value + 0.5):
        res = maximize_box_qp(H, c, lo, hi, tol=1e-4, offset=off)
        assert res.certified and res.gap <= 1e-4 * max(1.0, abs(res.value + off))
        assert res.upper_bound >= exact.value - 1e-9 * max(1.0, abs(exact.value))
        assert res.value >= exact.value - 1e-4 * max(1.0, abs(res.value + off)) - 1e-12
        assert res.value == pytest.approx(float(res.x @ H @ res.x + c @ res.x), abs=1e-9)


def test_deterministic() -> None:
    rng = np.random.default_rng(5)
    n = 20
    H, c, _, _ = _instance(rng, "indefinite", n)
    a = maximize_box_qp(H, c, -np.ones(n), np.ones(n))
    b = maximize_box_qp(H, c, -np.ones(n), np.ones(n))
    # proxqp's last bits differ between identical calls (the bound moved in the 14th digit):
    # the same point and the same certified value within tolerance, never bit-equality
    assert a.certified and b.certified
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
    assert a.value == pytest.approx(b.value, rel=1e-12, abs=1e-12)
    assert a.upper_bound == pytest.approx(b.upper_bound, rel=1e-9, abs=1e-9)
    assert a.upper_bound >= a.value - 1e-9 * max(1.0, abs(a.value))


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(min_value=1, max_value=6),
    seed=st.integers(min_value=0, max_value=2**31 - 1),
    diag_shift=st.floats(min_value=-3.0, max_value=3.0),
)
def test_property_matches_enumeration(n: int, seed: int, diag_shift: float) -> None:
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    H = M + M.T + diag_shift * np.eye(n)
    c = rng.normal(size=n)
    lo = rng.uniform(-2.0, 0.0, size=n)
    hi = lo + rng.uniform(0.0, 2.0, size=n)
    ref = enumerate_box_qp(H, c, lo, hi)
    for method in ("auto", "branch-and-bound"):
        res = maximize_box_qp(H, c, lo, hi, method=method)
        _check(res, H, c, lo, hi)
        assert res.certified
        assert res.value == pytest.approx(ref.value, rel=1e-6, abs=1e-6)
        assert res.upper_bound >= ref.value - 1e-9


@pytest.mark.parametrize("kind", ["zero-diag", "indefinite"])
def test_scip_reference_agrees(kind: str) -> None:
    pytest.importorskip("pyscipopt")
    from benchmarks._scip import solve_box_qp_scip

    rng = np.random.default_rng(100 + KINDS.index(kind))
    n = 6
    H, c, _, _ = _instance(rng, kind, n)
    lo, hi = -np.ones(n), np.ones(n)
    x, val, info = solve_box_qp_scip(H, c, lo, hi)
    ours = maximize_box_qp(H, c, lo, hi)
    assert np.all(x >= lo) and np.all(x <= hi)
    assert val == pytest.approx(_f(H, c, x), rel=1e-12, abs=1e-12)
    assert val == pytest.approx(ours.value, rel=1e-6, abs=1e-6)
    assert info["scip"] >= 0.0 and info["wall"] >= info["scip"] * 0.5


def test_single_thread_blas_nests() -> None:
    # a caller solving many problems enters the limit once; the solves inside do not set and
    # restore it again, and leaving an inner context keeps the outer one's limit
    from threadpoolctl import threadpool_info

    from dosctl.boxqp.solve import _single_thread_blas

    def blas() -> list[int]:
        return [int(i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]

    before = blas()
    with _single_thread_blas():
        assert all(t == 1 for t in blas())
        with _single_thread_blas():
            res = maximize_box_qp(np.eye(3), -np.ones(3), np.zeros(3), np.ones(3))
            assert all(t == 1 for t in blas())
        assert res.certified and all(t == 1 for t in blas())
    assert blas() == before
