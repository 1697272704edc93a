"""Tests of dosctl.boxqp.polytope_presolve: the increment basis of cumulative-form polytopes."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from dosctl.boxqp import enumerate_polytope_qp, maximize_polytope_qp
from dosctl.boxqp.polytope_presolve import increment_form


def _cumulative(rng: np.random.Generator, N: int, c: int, kind: str,
                bounded: str) -> tuple[Any, ...]:
    """A QP in cumulative variables ``s = T a`` (``0 <= a <= 1``) with bounds on ``s``.

    ``bounded``: "last" (the horizon-mean reading: only the last step's ``s`` is bounded)
    or "all" (every step's, as the running-mean reading).
    """
    n = N * c
    M = rng.normal(size=(n, n))
    H = M @ M.T if kind == "convex" else 0.5 * (M + M.T)
    cv = rng.normal(size=n)
    D = np.kron(np.eye(N) - np.eye(N, k=-1), np.eye(c))
    Hs, cs = D.T @ H @ D, D.T @ cv
    k = np.repeat(np.arange(1, N + 1, dtype=float), c)
    slo, shi = np.zeros(n), k.copy()
    frac = rng.uniform(0.3, 0.7, size=c)
    width = rng.uniform(0.05, 0.2, size=c)
    steps = range(N - 1, N) if bounded == "last" else range(N)
    for j in steps:
        sl = slice(j * c, (j + 1) * c)
        slo[sl] = (frac - width) * (j + 1)
        shi[sl] = (frac + width) * (j + 1)
    slo[:c] = np.maximum(slo[:c], 0.0)
    shi[:c] = np.minimum(shi[:c], 1.0)
    Dr = D[c:]
    A = np.vstack([Dr, -Dr])
    b = np.r_[np.ones(Dr.shape[0]), np.zeros(Dr.shape[0])]
    return Hs, cs, slo, shi, A, b, (H, cv)


def _increment_rows(N: int, c: int, slo: Any, shi: Any) -> tuple[Any, Any]:
    """The horizon-mean rows in the increments, built directly: the last ``s`` per channel."""
    S = np.kron(np.ones((1, N)), np.eye(c))
    last = slice((N - 1) * c, N * c)
    return np.vstack([S, -S]), np.r_[shi[last], -slo[last]]


@pytest.mark.parametrize("kind", ["convex", "indefinite"])
@pytest.mark.parametrize("seed", range(6))
def test_increment_basis_matches_enumeration(kind: str, seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    N, c = (5 + seed % 2, 1)
    Hs, cs, slo, shi, A, b, (H, cv) = _cumulative(rng, N, c, kind, "last")
    inc = increment_form(0.5 * (Hs + Hs.T), cs, slo, shi, A, b)
    assert inc is not None and inc.A.shape[0] <= 2 * c
    # the exact reference in the increments, with the rows built independently
    Ai, bi = _increment_rows(N, c, slo, shi)
    ref = enumerate_polytope_qp(H, cv, np.zeros(N * c), np.ones(N * c), Ai, bi)
    res = maximize_polytope_qp(Hs, cs, slo, shi, A, b)
    assert res.certified
    scale = max(1.0, abs(ref.value))
    # the bound is valid and the value optimal, within the certificate's tolerance
    assert res.upper_bound >= ref.value - 1e-9 * scale
    assert abs(res.value - ref.value) <= 2e-6 * scale
    # the point is feasible in the caller's variables
    assert np.all(A @ res.x <= b + 1e-7)
    assert np.all(res.x >= slo - 1e-12) and np.all(res.x <= shi + 1e-12)


def test_increment_form_is_the_same_objective() -> None:
    rng = np.random.default_rng(7)
    Hs, cs, slo, shi, A, b, _ = _cumulative(rng, 6, 2, "indefinite", "last")
    Hs = 0.5 * (Hs + Hs.T)
    inc = increment_form(Hs, cs, slo, shi, A, b)
    assert inc is not None
    for _ in range(5):
        a = rng.uniform(inc.lo, inc.hi)
        s = inc.T @ a
        # the difference rows hold for any point of the increment box
        assert np.all(A @ s <= b + 1e-12)
        assert abs((s @ Hs @ s + cs @ s) - (a @ inc.H @ a + inc.c @ a)) <= 1e-9 * (
            1.0 + abs(s @ Hs @ s))


def test_increment_form_declined() -> None:
    rng = np.random.default_rng(3)
    # every step bounded (running-mean-like): the increment basis has as many rows
    Hs, cs, slo, shi, A, b, _ = _cumulative(rng, 6, 1, "indefinite", "all")
    assert increment_form(Hs, cs, slo, shi, A, b) is None
    # rows that are not differences of a chain
    n = 5
    H = np.eye(n)
    A2 = rng.normal(size=(3, n))
    assert increment_form(H, np.zeros(n), np.zeros(n), np.ones(n), A2, np.ones(3)) is None
    # a variable with two predecessors
    A3 = np.array([[-1.0, 0.0, 1.0], [1.0, 0.0, -1.0], [0.0, -1.0, 1.0], [0.0, 1.0, -1.0]])
    assert increment_form(np.eye(3), np.zeros(3), np.zeros(3), np.ones(3), A3,
                          np.r_[1.0, 0.0, 1.0, 0.0]) is None


def test_two_channels_agree_with_the_increment_problem() -> None:
    rng = np.random.default_rng(5)
    N, c = 6, 2
    Hs, cs, slo, shi, A, b, (H, cv) = _cumulative(rng, N, c, "indefinite", "last")
    res = maximize_polytope_qp(Hs, cs, slo, shi, A, b)
    Ai, bi = _increment_rows(N, c, slo, shi)
    ref = maximize_polytope_qp(H, cv, np.zeros(N * c), np.ones(N * c), Ai, bi)
    assert res.certified and ref.certified
    assert abs(res.value - ref.value) <= 2e-6 * max(1.0, abs(ref.value))


def test_increment_basis_cut_short_is_valid() -> None:
    rng = np.random.default_rng(11)
    N, c = 6, 1
    Hs, cs, slo, shi, A, b, (H, cv) = _cumulative(rng, N, c, "indefinite", "last")
    Ai, bi = _increment_rows(N, c, slo, shi)
    ref = enumerate_polytope_qp(H, cv, np.zeros(N * c), np.ones(N * c), Ai, bi)
    res = maximize_polytope_qp(Hs, cs, slo, shi, A, b, max_nodes=1)
    assert res.upper_bound >= ref.value - 1e-9 * max(1.0, abs(ref.value))
    assert res.value <= ref.value + 1e-9 * max(1.0, abs(ref.value))
