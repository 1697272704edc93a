"""Tests of dosctl.boxqp.polytope_lowrank: branching only on the convex directions of a QP.

Every check is against an independent computation: the exact KKT enumeration of
:func:`dosctl.boxqp.enumerate_polytope_qp`, and feasible points of a node drawn by LPs.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

from dosctl.boxqp import enumerate_polytope_qp, maximize_polytope_qp
from dosctl.boxqp import polytope as P
from dosctl.boxqp.polytope_bounds import _lp, _new_highs
from dosctl.boxqp.polytope_lowrank import LowRank


def _instance(rng: np.random.Generator, n: int, rank: int, k: int,
              convex: bool = False) -> tuple[Any, ...]:
    """A QP with ``rank`` positive eigenvalues (the attack QPs' shape) over a polytope.

    ``convex``: no negative eigenvalue (the TCP-like attack QPs), so the node problem is an LP.
    """
    V = rng.normal(size=(n, rank))
    W = rng.normal(size=(n, n))
    H = V @ V.T * rng.uniform(1.0, 4.0) - (0.0 if convex else 0.5) * W @ W.T / n
    c = rng.normal(size=n)
    lo, hi = np.zeros(n), np.ones(n)
    A = rng.normal(size=(k, n))
    x0 = rng.uniform(size=n)
    b = A @ x0 + rng.uniform(0.0, 0.3, size=k)
    return 0.5 * (H + H.T), c, lo, hi, A, b


@pytest.mark.parametrize("convex", [False, True])
@pytest.mark.parametrize("seed", range(3))
def test_low_rank_search_equals_enumeration(
    seed: int, convex: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(seed)
    # the low-rank search from the start (no lifted-LP root; it goes first in the race, with
    # a budget that outlasts it), so that it is what certifies
    monkeypatch.setattr(P, "LIFTED_FIRST", 0)
    monkeypatch.setattr(P, "RACE_RATIO", 1e9)
    for _ in range(3):
        n, rank, k = int(rng.integers(4, 7)), int(rng.integers(1, 3)), int(rng.integers(2, 5))
        H, c, lo, hi, A, b = _instance(rng, n, rank, k, convex)
        assert LowRank.few(H)
        res = maximize_polytope_qp(H, c, lo, hi, A, b)
        ref = enumerate_polytope_qp(H, c, lo, hi, A, b)
        assert res.method == "polytope-low-rank-branch-and-bound"
        assert res.certified
        assert res.value == pytest.approx(ref.value, rel=1e-6, abs=1e-8)
        assert res.upper_bound >= ref.value - 1e-9
        assert np.all(A @ res.x <= b + 1e-8 * (1 + np.abs(b)))


@pytest.mark.parametrize("convex", [False, True])
def test_node_bound_holds_for_any_multipliers(convex: bool) -> None:
    """The dual bound of a node is above every feasible point of it, whatever the multipliers.

    ``convex``: no concave part, the node problem is an LP and the bound keeps the box.
    """
    rng = np.random.default_rng(7)
    h = _new_highs()
    for _ in range(6):
        n = int(rng.integers(4, 8))
        H, c, lo, hi, A, b = _instance(rng, n, int(rng.integers(1, 3)), 3, convex)
        pb = P._normalise_poly(H, c, lo, hi, A, b)
        lr = LowRank(pb.Q, pb.q, pb.G, pb.g)
        y_lo, y_hi = lr.y_range(h)
        for _ in range(4):
            # a random sub-box of y and feasible points of it: LP vertices in random directions
            a, w = rng.uniform(size=y_lo.shape), rng.uniform(0.2, 1.0, size=y_lo.shape)
            lw = y_lo + a * (1 - w) * (y_hi - y_lo)
            up = lw + w * (y_hi - y_lo)
            rows = np.vstack([lr.G, lr.V.T, -lr.V.T])
            rhs = np.r_[lr.g, up, -lw]
            pts = [out[0] for out in (_lp(rng.normal(size=lr.n), np.zeros(lr.n),
                                          np.ones(lr.n), rows, rhs, h) for _ in range(12))
                   if out is not None]
            if not pts:
                continue
            pts += [t * p + (1 - t) * q for p, q in itertools.pairwise(pts)
                    for t in rng.uniform(size=3)]
            best = max(float(z @ pb.Q @ z + pb.q @ z) for z in pts)
            rx = lr.relax(lw, up)
            assert rx is not None
            assert (lr.W.shape[1] == 0) == convex
            assert lr.bound(lw, up, rx.mu, rx.rho, rx.sigma, rx.ydual) >= best - 1e-9
            k, r = lr.G.shape[0], lr.V.shape[1]
            for _ in range(3):
                mu, rho, sig, yd = (rng.exponential(size=k), rng.exponential(size=lr.n),
                                    rng.exponential(size=lr.n), rng.exponential(size=2 * r))
                assert lr.bound(lw, up, mu, rho, sig, yd) >= best - 1e-9
