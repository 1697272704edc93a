"""Tests of dosctl.boxqp.polytope: certified QP maximisation over a polytope, and its reference."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

from dosctl.boxqp import (
    enumerate_polytope_qp,
    maximize_box_qp,
    maximize_polytope_qp,
)
from dosctl.errors import DimensionError, InputError


def _instance(rng: np.random.Generator, n: int, k: int, kind: str) -> tuple[Any, ...]:
    M = rng.normal(size=(n, n))
    if kind == "convex":
        H = M @ M.T
    elif kind == "concave":
        H = -(M @ M.T)
    else:
        H = 0.5 * (M + M.T)
    c = rng.normal(size=n)
    lo = -rng.uniform(0.0, 1.0, size=n)
    hi = rng.uniform(0.1, 1.0, size=n)
    A = rng.normal(size=(k, n))
    x0 = lo + (hi - lo) * rng.uniform(size=n)  # a point of the box: the polytope is not empty
    b = A @ x0 + rng.uniform(0.0, 0.3, size=k)
    return H, c, lo, hi, A, b


def _feasible(A: Any, b: Any, lo: Any, hi: Any, x: Any, tol: float = 1e-8) -> bool:
    return bool(np.all(A @ x <= b + tol * (1 + np.abs(b))) and np.all(x >= lo) and np.all(x <= hi))


@pytest.mark.parametrize("kind", ["convex", "concave", "indefinite"])
def test_matches_enumeration(kind: str) -> None:
    rng = np.random.default_rng({"convex": 0, "concave": 1, "indefinite": 2}[kind])
    for _ in range(8):
        n = int(rng.integers(2, 5))
        k = int(rng.integers(1, 4))
        H, c, lo, hi, A, b = _instance(rng, n, k, kind)
        res = maximize_polytope_qp(H, c, lo, hi, A, b)
        ref = enumerate_polytope_qp(H, c, lo, hi, A, b)
        assert res.certified
        assert res.value == pytest.approx(ref.value, rel=1e-6, abs=1e-8)
        assert res.upper_bound >= ref.value - 1e-9
        assert _feasible(A, b, lo, hi, res.x)
        assert res.value == pytest.approx(float(res.x @ H @ res.x + c @ res.x), abs=1e-12)


def test_enumeration_against_a_grid() -> None:
    """The exact reference itself: never below a dense grid of feasible points, and close."""
    rng = np.random.default_rng(5)
    g = np.linspace(0.0, 1.0, 201)
    Z = np.array(list(itertools.product(g, g)))
    for kind in ("convex", "concave", "indefinite"):
        H, c, _lo, _hi, A, b = _instance(rng, 2, 2, kind)
        lo, hi = np.zeros(2), np.ones(2)
        b = np.maximum(b, A @ np.full(2, 0.5))  # keep the centre feasible
        ref = enumerate_polytope_qp(H, c, lo, hi, A, b)
        ok = np.all(Z @ A.T <= b, axis=1)
        vals = np.einsum("pi,ij,pj->p", Z[ok], H, Z[ok]) + Z[ok] @ c
        assert ref.value >= vals.max() - 1e-12
        assert ref.value <= vals.max() + 0.05 * (1 + abs(vals.max()))
        assert _feasible(A, b, lo, hi, ref.x)


def test_equality_rows() -> None:
    rng = np.random.default_rng(7)
    for _ in range(5):
        H, c, lo, hi, A, b = _instance(rng, 4, 1, "indefinite")
        x0 = 0.5 * (lo + hi)
        Ae = rng.normal(size=(1, 4))
        be = Ae @ x0
        res = maximize_polytope_qp(H, c, lo, hi, A, np.maximum(b, A @ x0), Ae, be)
        ref = enumerate_polytope_qp(H, c, lo, hi, A, np.maximum(b, A @ x0), Ae, be)
        assert res.certified
        assert res.value == pytest.approx(ref.value, rel=1e-6, abs=1e-8)
        assert float(np.abs(Ae @ res.x - be).max()) <= 1e-8


def test_without_rows_is_the_box_solver() -> None:
    rng = np.random.default_rng(8)
    H, c, lo, hi, _A, _b = _instance(rng, 5, 1, "indefinite")
    res = maximize_polytope_qp(H, c, lo, hi)
    box = maximize_box_qp(H, c, lo, hi)
    assert res.value == box.value and res.method == box.method


@pytest.mark.parametrize("limit", ["nodes", "time"])
def test_cut_short_bound_is_valid(limit: str) -> None:
    """A run stopped early never certifies wrongly: its bound is above the exact maximum."""
    rng = np.random.default_rng(11)
    seen_open = False
    for _ in range(12):
        H, c, lo, hi, A, b = _instance(rng, 5, 3, "indefinite")
        kw: dict[str, Any] = {"max_nodes": 1} if limit == "nodes" else {"time_limit": 1e-9}
        res = maximize_polytope_qp(H, c, lo, hi, A, b, **kw)
        ref = enumerate_polytope_qp(H, c, lo, hi, A, b)
        assert res.upper_bound >= ref.value - 1e-9
        assert res.value <= ref.value + 1e-9
        assert _feasible(A, b, lo, hi, res.x)
        if res.certified:
            assert ref.value - res.value <= res.tol * max(1.0, abs(res.value)) + 1e-9
        else:
            seen_open = True
    if limit == "time":
        assert seen_open  # the time limit did stop some searches


def test_scip_agrees_on_a_polytope() -> None:
    scip = pytest.importorskip("pyscipopt")
    rng = np.random.default_rng(13)
    for _ in range(3):
        n = 4
        H, c, lo, hi, A, b = _instance(rng, n, 2, "indefinite")
        model = scip.Model()
        model.hideOutput()
        a = [model.addVar(lb=float(lo[i]), ub=float(hi[i]), name=f"a{i}") for i in range(n)]
        t = model.addVar(lb=None, ub=None, name="t")
        for r in range(A.shape[0]):
            model.addCons(scip.quicksum(float(A[r, i]) * a[i] for i in range(n)) <= float(b[r]))
        model.addCons(t <= scip.quicksum(float(H[i, j]) * a[i] * a[j] for i in range(n)
                                         for j in range(n)) + scip.quicksum(
            float(c[i]) * a[i] for i in range(n)))
        model.setObjective(t, "maximize")
        model.optimize()
        res = maximize_polytope_qp(H, c, lo, hi, A, b)
        assert res.certified
        assert res.value == pytest.approx(model.getObjVal(), rel=1e-5, abs=1e-6)


def test_bad_inputs() -> None:
    H, c, lo, hi = np.eye(2), np.ones(2), np.zeros(2), np.ones(2)
    with pytest.raises(InputError, match="empty"):
        maximize_polytope_qp(H, c, lo, hi, [[1.0, 1.0]], [-1.0])
    with pytest.raises(InputError, match="empty"):
        enumerate_polytope_qp(H, c, lo, hi, [[1.0, 1.0]], [-1.0])
    with pytest.raises(DimensionError, match="A_ub must have 2 columns"):
        maximize_polytope_qp(H, c, lo, hi, [[1.0, 1.0, 1.0]], [1.0])
    with pytest.raises(DimensionError, match="b_ub"):
        maximize_polytope_qp(H, c, lo, hi, [[1.0, 1.0]], [1.0, 2.0])
    with pytest.raises(InputError, match="A_ub was given without b_ub"):
        maximize_polytope_qp(H, c, lo, hi, [[1.0, 1.0]])
    with pytest.raises(InputError, match="max_nodes"):
        maximize_polytope_qp(H, c, lo, hi, [[1.0, 1.0]], [1.0], max_nodes=0)
    with pytest.raises(InputError, match="too large"):
        enumerate_polytope_qp(np.eye(30), np.ones(30), np.zeros(30), np.ones(30),
                              np.ones((1, 30)), [5.0])
