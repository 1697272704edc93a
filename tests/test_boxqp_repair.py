"""The greedy multiplier repair: its multipliers give valid bounds, never worse than before."""

from __future__ import annotations

import numpy as np
import pytest

from dosctl.boxqp import enumerate_box_qp, maximize_box_qp
from dosctl.boxqp._problem import _fval, _normalise, _validate
from dosctl.boxqp.lagrangian import _complementary, _lagrangian_value, _pairs
from dosctl.boxqp.local_search import _local_search
from dosctl.boxqp.repair import _repair_multipliers


def _vertex_problem(rng: np.random.Generator, n: int, convex: bool):
    if convex:  # the paper's TCP-like shape: a low-rank PSD quadratic plus a linear term
        L = rng.normal(size=(2, n))
        return L.T @ L, rng.normal(size=n) * 2.0
    M = rng.normal(size=(n, n))
    H = M + M.T
    np.fill_diagonal(H, 0.0)
    return H, rng.normal(size=n)


@pytest.mark.parametrize("convex", [False, True])
def test_repaired_multipliers_bound_the_maximum_and_improve(convex: bool) -> None:
    rng = np.random.default_rng(31 + convex)
    improved = 0
    for _ in range(60):
        n = int(rng.integers(2, 9))
        H, c = _vertex_problem(rng, n, convex)
        P = _normalise(*_validate(H, c, np.zeros(n), np.ones(n)))
        assert np.all(P.vertex)
        lw, up = np.zeros(n), np.ones(n)
        ref = enumerate_box_qp(P.Q, P.q, lw, up)
        pr = _pairs(P.Q, P.q, lw, up, P.vertex)
        # at the optimum and at random vertices
        for z in (np.round(ref.x), rng.integers(0, 2, n).astype(float)):
            scale = 1e-12 * max(1.0, pr.mag)
            lam, deg = _complementary(pr, z, scale)
            b0, _ = _lagrangian_value(pr, lam, lw, up)
            rep = _repair_multipliers(pr, lam, deg, lw, up, z, scale)
            assert np.all((rep >= 0.0) & (rep <= 1.0))
            assert np.array_equal(rep[~deg], np.clip(lam, 0.0, 1.0)[~deg])
            b1, _ = _lagrangian_value(pr, rep, lw, up)
            assert b1 >= ref.value - 1e-9 * max(1.0, abs(ref.value))
            # tight faces at z: the bound is f(z) plus the violations, which repair lowers
            assert b1 <= b0 + 1e-9 * max(1.0, abs(b0))
            improved += b1 < b0 - 1e-9
    assert improved > 0  # the repair does something on these problems


def test_repair_certifies_convex_vertex_problems_at_the_root() -> None:
    # low-rank PSD quadratic plus a linear term (the independent TCP-like structure)
    rng = np.random.default_rng(5)
    certified_root = 0
    for _ in range(10):
        n = 14
        H, c = _vertex_problem(rng, n, convex=True)
        ref = enumerate_box_qp(H, c, np.zeros(n), np.ones(n))
        res = maximize_box_qp(H, c, np.zeros(n), np.ones(n), method="branch-and-bound")
        assert res.certified
        assert res.value == pytest.approx(ref.value, rel=1e-9, abs=1e-9)
        assert res.upper_bound >= ref.value - 1e-9 * max(1.0, abs(ref.value))
        certified_root += res.nodes == 1
    assert certified_root >= 5


def test_cut_short_runs_keep_a_valid_bound() -> None:
    rng = np.random.default_rng(8)
    for _ in range(6):
        n = 15
        H, c = _vertex_problem(rng, n, convex=False)
        ref = enumerate_box_qp(H, c, np.zeros(n), np.ones(n))
        for nodes in (1, 3):
            res = maximize_box_qp(H, c, np.zeros(n), np.ones(n), max_nodes=nodes,
                                  method="branch-and-bound")
            assert res.upper_bound >= ref.value - 1e-9 * max(1.0, abs(ref.value))
            assert res.value <= ref.value + 1e-9 * max(1.0, abs(ref.value))
            assert res.certified == (res.gap <= res.tol * max(1.0, abs(res.value)))


def test_local_search_block_ascent_never_worse_than_its_start() -> None:
    rng = np.random.default_rng(2)
    for _ in range(30):
        n = int(rng.integers(2, 20))
        H, c = _vertex_problem(rng, n, convex=bool(rng.integers(0, 2)))
        P = _normalise(*_validate(H, c, np.zeros(n), np.ones(n)))
        z0 = rng.integers(0, 2, n).astype(float)
        z, val = _local_search(P.Q, P.q, P.vertex, z0)
        assert val >= _fval(P.Q, P.q, z0) - 1e-12
        assert val == pytest.approx(_fval(P.Q, P.q, z), abs=1e-9)
        # 1-flip optimal: no single flip improves
        for i in range(n):
            zf = z.copy()
            zf[i] = 1.0 - zf[i]
            assert _fval(P.Q, P.q, zf) <= val + 1e-9 * max(1.0, abs(val))
