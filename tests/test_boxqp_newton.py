"""The concave node QPs by projected Newton and the root's propagation tree, against enumeration."""

from __future__ import annotations

import numpy as np
import pytest

from dosctl.boxqp import enumerate_box_qp, maximize_box_qp
from dosctl.boxqp._problem import _normalise, _validate
from dosctl.boxqp.bounds import _corner_bound, _propagation_tree
from dosctl.boxqp.concave import _concave_max, _projected_newton


def _concave(rng: np.random.Generator, n: int, rank: int) -> tuple[np.ndarray, np.ndarray]:
    """``P = -L'L`` of the given rank (singular below ``n``: flat directions) and a linear term."""
    L = rng.normal(size=(rank, n)) * rng.uniform(0.1, 10.0)
    return -(L.T @ L), rng.normal(size=n) * rng.uniform(0.1, 10.0)


@pytest.mark.parametrize("rank", [1, 3, 6])
def test_concave_bound_is_valid_and_tight_against_face_enumeration(rank: int) -> None:
    rng = np.random.default_rng(rank)
    for _ in range(40):
        n = int(rng.integers(1, 8))
        P, p = _concave(rng, n, min(rank, n))
        lw = rng.uniform(-1.0, 0.5, size=n)
        up = lw + rng.uniform(0.1, 2.0, size=n)
        exact = enumerate_box_qp(P, p, lw, up).value
        bound, z = _concave_max(P, p, lw, up)
        assert np.all(z >= lw) and np.all(z <= up)
        val = float(z @ P @ z + p @ z)
        assert val <= exact + 1e-9 * max(1.0, abs(exact))
        assert bound >= exact - 1e-12 * max(1.0, abs(exact))
        assert bound - exact <= 1e-7 * max(1.0, abs(exact))


def test_projected_newton_reaches_the_optimum_of_a_nearly_singular_shifted_qp() -> None:
    # the shape of a shifted TCP-like attack QP: Q low-rank PSD, P = Q - lambda_max I
    rng = np.random.default_rng(7)
    n = 60
    L = rng.normal(size=(3, n)) * np.array([[30.0], [5.0], [0.1]])
    Q = L.T @ L
    P = Q - np.linalg.eigvalsh(Q).max() * np.eye(n)
    p = rng.normal(size=n) * 20.0
    lw, up = np.zeros(n), np.ones(n)
    z, _ = _projected_newton(P, p, lw, up)
    g = 2.0 * P @ z + p
    # Frank-Wolfe gap: what a linear step could still gain (zero at the maximiser)
    fw = float(np.sum(np.maximum(g * (up - z), g * (lw - z))))
    assert fw <= 1e-7 * max(1.0, abs(float(z @ P @ z + p @ z)))


def _vertex_max(Q: np.ndarray, q: np.ndarray) -> float:
    n = q.shape[0]
    Z = ((np.arange(2**n)[:, None] >> np.arange(n)) & 1).astype(float)
    return float(np.max(np.einsum("ki,ij,kj->k", Z, Q, Z) + Z @ q))


@pytest.mark.parametrize("convex", [True, False])
def test_propagation_tree_finished_is_the_enumerated_maximum(convex: bool) -> None:
    rng = np.random.default_rng(11 + convex)
    finished = 0
    for _ in range(60):
        n = int(rng.integers(2, 11))
        if convex:  # low-rank PSD plus a large linear term: propagation decides much
            L = rng.normal(size=(2, n))
            H, c = L.T @ L, rng.normal(size=n) * rng.uniform(0.5, 8.0)
        else:
            M = rng.normal(size=(n, n))
            H, c = M + M.T, rng.normal(size=n)
            np.fill_diagonal(H, np.abs(np.diag(H)))
        prob = _normalise(*_validate(H, c, np.zeros(n), np.ones(n)))
        assert np.all(prob.vertex)
        exact = _vertex_max(prob.Q, prob.q)
        budget = int(rng.integers(1, 40))
        val, z, done = _propagation_tree(prob.Q, prob.q, prob.vertex, np.zeros(n), np.ones(n),
                                         budget)
        if np.isfinite(val):  # a leaf: a vertex with its exact value, never above the maximum
            assert set(np.unique(z)) <= {0.0, 1.0}
            assert val == pytest.approx(float(z @ prob.Q @ z + prob.q @ z), abs=1e-12)
            assert val <= exact + 1e-12 * max(1.0, abs(exact))
        if done:
            finished += 1
            assert val == pytest.approx(exact, rel=1e-12, abs=1e-12)
    assert finished >= 10


def test_binary_qps_closed_by_the_propagation_tree_match_enumeration() -> None:
    # TCP-like shape (convex, low rank, ill-conditioned) with 14-18 variables
    rng = np.random.default_rng(3)
    for _ in range(12):
        n = int(rng.integers(14, 19))
        L = rng.normal(size=(3, n)) * np.array([[20.0], [3.0], [0.2]])
        H, c = L.T @ L, rng.normal(size=n) * 40.0
        lo = rng.uniform(0.2, 0.6, size=n)
        hi = lo + 0.2
        res = maximize_box_qp(H, c, lo, hi, method="branch-and-bound")
        ref = enumerate_box_qp(H, c, lo, hi)
        assert res.certified
        assert res.value == pytest.approx(ref.value, rel=1e-6, abs=1e-9)
        assert res.upper_bound >= ref.value - 1e-9 * max(1.0, abs(ref.value))


def test_corner_bound_is_above_every_vertex_of_a_sub_box_and_exact_when_fixed() -> None:
    rng = np.random.default_rng(5)
    for _ in range(50):
        n = int(rng.integers(1, 9))
        M = rng.normal(size=(n, n))
        Q = M + M.T
        np.fill_diagonal(Q, 0.0)
        q = rng.normal(size=n)
        lw, up = np.zeros(n), np.ones(n)
        fixed = rng.random(n) < 0.4
        lw[fixed] = up[fixed] = rng.integers(0, 2, size=int(fixed.sum()))
        F = np.flatnonzero(~fixed)
        Z = np.tile(lw, (2 ** F.size, 1))
        Z[:, F] = (np.arange(2 ** F.size)[:, None] >> np.arange(F.size)) & 1
        best = float(np.max(np.einsum("ki,ij,kj->k", Z, Q, Z) + Z @ q))
        b = _corner_bound(Q, q, lw, up)
        assert b >= best - 1e-12 * max(1.0, abs(best))
        if F.size == 0:
            assert b == pytest.approx(best, abs=1e-12)
