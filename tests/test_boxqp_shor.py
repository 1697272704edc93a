"""The Shor-RLT bound: valid for any multipliers, never below the optimum, used after the root."""

from __future__ import annotations

import numpy as np
import pytest

from dosctl.boxqp import branch_and_bound as bb
from dosctl.boxqp import enumerate_box_qp, maximize_box_qp
from dosctl.boxqp._problem import _fval, _normalise, _validate
from dosctl.boxqp.bounds import _qp_bound
from dosctl.boxqp.shor import (
    _node_linear,
    _optimise_rlt,
    _products,
    _rlt_bound,
    _rlt_objective,
)


def _dense(rng: np.random.Generator, n: int):
    M = rng.normal(size=(n, n))
    return (M + M.T) / np.sqrt(2.0), rng.normal(size=n) * 0.5


def test_folded_objective_dominates_f_on_the_box_for_any_multipliers() -> None:
    # L_mu(z) + sum d_i z_i (1 - z_i) >= f(z) on [0, 1]^n for mu >= 0, d >= 0: the products of
    # bound factors added are non-negative there, so no point (the optimum included) is cut
    rng = np.random.default_rng(3)
    for _ in range(30):
        n = int(rng.integers(2, 7))
        Q, q = _dense(rng, n)
        iu, ju = np.triu_indices(n, 1)
        mu = rng.uniform(-0.5, 2.0, (4, iu.shape[0]))  # negatives are clipped to 0
        obj = _rlt_objective(Q, q, iu, ju, mu)
        for z in rng.uniform(0.0, 1.0, (50, n)):
            assert _fval(obj.Q, obj.q, z) + obj.k >= _fval(Q, q, z) - 1e-9


@pytest.mark.parametrize("n", [5, 8])
def test_rlt_bound_is_above_the_enumerated_maximum(n: int) -> None:
    rng = np.random.default_rng(10 + n)
    for _ in range(12):
        H, c = _dense(rng, n)
        P = _normalise(*_validate(H, c, np.zeros(n), np.ones(n)))
        ref = enumerate_box_qp(P.Q, P.q, np.zeros(n), np.ones(n))
        tol = 1e-9 * max(1.0, abs(ref.value))
        lam = float(np.linalg.eigvalsh(P.Q).max())
        d0 = np.full(n, lam)
        d0[~P.vertex] = np.maximum(d0[~P.vertex], 0.0)
        plain, _ = _qp_bound(P.Q, P.q, np.zeros(n), np.ones(n), d0)
        obj, d, b = _optimise_rlt(P.Q, P.q, P.vertex, d0, 60, lower=ref.value)
        assert b >= ref.value - tol
        assert b <= plain + tol  # only improvements are kept
        # the returned objective and shift reproduce a valid bound, also on sub-boxes
        b2, _, _, _ = _rlt_bound(obj, P.vertex, d - float(np.linalg.eigvalsh(
            obj.Q - np.diag(d)).max()))
        assert b2 >= ref.value - tol
        # a node box: vertex coordinates free or fixed at 0 / 1, spatial ones a sub-interval
        fixed = P.vertex & (rng.random(n) < 0.4)
        val = rng.integers(0, 2, n).astype(float)
        lw = np.where(P.vertex, np.where(fixed, val, 0.0), rng.uniform(0.0, 0.5, n))
        up = np.where(P.vertex, np.where(fixed, val, 1.0), lw + rng.uniform(0.0, 0.5, n))
        sub = enumerate_box_qp(P.Q, P.q, lw, up)
        dd = d.copy()
        dd += float(np.linalg.eigvalsh(obj.Q - np.diag(dd)).max())
        dd[~P.vertex] = np.maximum(dd[~P.vertex], 0.0)
        bs, _ = _qp_bound(obj.Q, obj.q, lw, up, dd)
        assert bs + obj.k >= sub.value - 1e-9 * max(1.0, abs(sub.value))


def test_searches_past_the_rlt_trigger_match_enumeration_and_cut_short_runs_stay_valid(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(bb, "RLT_AFTER_NODES", 1)
    monkeypatch.setattr(bb, "RLT_ITERS", 40)
    rng = np.random.default_rng(7)
    used = 0
    for _ in range(5):
        n = 10
        H, c = _dense(rng, n)
        lo, hi = -np.ones(n), np.ones(n)
        ref = enumerate_box_qp(H, c, lo, hi)
        tol = 1e-6 * max(1.0, abs(ref.value))
        res = maximize_box_qp(H, c, lo, hi, method="branch-and-bound")
        assert res.certified
        assert res.value == pytest.approx(ref.value, rel=1e-6, abs=1e-6)
        assert res.upper_bound >= ref.value - tol
        used += res.nodes > 1
        for nodes in (2, 5):
            cut = maximize_box_qp(H, c, lo, hi, max_nodes=nodes, method="branch-and-bound")
            assert cut.upper_bound >= ref.value - 1e-9 * max(1.0, abs(ref.value))
            assert cut.value <= ref.value + 1e-9 * max(1.0, abs(ref.value))
    assert used > 0  # the RLT path ran


def _sub_box(rng: np.random.Generator, vertex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A node box: vertex coordinates free or fixed at 0 / 1, spatial ones a sub-interval."""
    n = vertex.shape[0]
    fixed = vertex & (rng.random(n) < 0.4)
    val = rng.integers(0, 2, n).astype(float)
    a, b = np.sort(rng.uniform(0.0, 1.0, (2, n)), axis=0)
    lw = np.where(vertex, np.where(fixed, val, 0.0), a)
    up = np.where(vertex, np.where(fixed, val, 1.0), b)
    return lw, up


def test_node_products_dominate_f_and_are_never_above_the_root_products() -> None:
    # f(z) <= f(z) + sum mu_p g_p^node(z) <= f(z) + sum mu_p g_p^root(z) on the node box, by
    # direct evaluation of the products; on the root box the node form is the root's
    rng = np.random.default_rng(11)
    for _ in range(30):
        n = int(rng.integers(2, 7))
        Q, q = _dense(rng, n)
        iu, ju = np.triu_indices(n, 1)
        root = _rlt_objective(Q, q, iu, ju, rng.uniform(-0.5, 2.0, (4, iu.shape[0])))
        qn, kn = _node_linear(q, iu, ju, root.mu, np.zeros(n), np.ones(n))
        np.testing.assert_allclose(qn, root.q, rtol=0, atol=1e-12)
        assert kn == pytest.approx(root.k, abs=1e-12)
        lw, up = _sub_box(rng, np.zeros(n, dtype=bool))
        qn, kn = _node_linear(q, iu, ju, root.mu, lw, up)
        for z in rng.uniform(lw, up, (40, n)):
            direct = _fval(Q, q, z) + float(np.sum(root.mu * _products(z, iu, ju, lw, up)))
            node = _fval(root.Q, qn, z) + kn
            assert node == pytest.approx(direct, abs=1e-9)
            assert _fval(Q, q, z) - 1e-9 <= node <= _fval(root.Q, root.q, z) + root.k + 1e-9


def _solver_with_rlt(rng: np.random.Generator, n: int) -> bb._Solver:
    H, c = _dense(rng, n)
    P = _normalise(*_validate(H, c, np.zeros(n), np.ones(n)))
    s = bb._Solver(P, 1e-6, 1, None, 0.0)
    s.run()  # one node: the root's shift
    if not s._shift_ready:
        s._root_shift()
    # the root's free problem (set by the search only when the root is not closed)
    s._root_data = (np.arange(n), s.Q, s.q, s.vertex, 0.0)
    s._root_rlt()
    assert s.rlt is not None
    return s


@pytest.mark.parametrize("n", [6, 9])
def test_node_and_complementary_bounds_are_above_the_enumerated_node_maximum(n: int) -> None:
    rng = np.random.default_rng(20 + n)
    checked = 0
    for _ in range(6):
        s = _solver_with_rlt(rng, n)
        for _ in range(8):
            lw, up = _sub_box(rng, s.vertex)
            ref = enumerate_box_qp(s.Q, s.q, lw, up).value
            tol = 1e-9 * max(1.0, abs(ref))
            F, _, _, const = bb._reduce(s.Q, s.q, lw, up)
            if F.shape[0] == 0:
                continue
            z = rng.uniform(lw[F], up[F])
            b, _, _, mc = s._complementary_bound(lw, up, F, s.vertex[F], z, const)
            assert b + const >= ref - tol
            assert np.all(mc >= 0.0) and np.all(mc <= s.rlt.mu)
            s.best_val = -np.inf  # no pruning: every bound of the node is computed
            bound, _, _, _ = s._evaluate(lw, up, root=False)
            assert bound >= ref - tol
            checked += 1
    assert checked > 40


def test_gap_shares_add_up_to_the_relaxation_excess_at_its_point() -> None:
    # sum_i share_i = L(z) - f(z) with L the folded objective plus the shift term
    rng = np.random.default_rng(5)
    for _ in range(10):
        n = 7
        s = _solver_with_rlt(rng, n)
        lw, up = _sub_box(rng, s.vertex)
        F = np.flatnonzero(up > lw)
        z = rng.uniform(lw, up)
        d = rng.uniform(0.0, 3.0, F.shape[0])
        s._gap_shares(z, lw, up, F, d, s.rlt.mu)
        qn, kn = _node_linear(s.q, s.rlt.iu, s.rlt.ju, s.rlt.mu, lw, up)
        excess = (_fval(s.rlt.Q, qn, z) + kn - _fval(s.Q, s.q, z)
                  + float(np.sum(d * (z[F] - lw[F]) * (up[F] - z[F]))))
        assert s._gap.sum() == pytest.approx(excess, rel=1e-9, abs=1e-9)
        assert np.all(s._gap >= -1e-12)
