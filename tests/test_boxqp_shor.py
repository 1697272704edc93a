"""The Shor-RLT bound: valid for any multipliers, never below the optimum, used after the root."""

from __future__ import annotations

import numpy as np
import pytest

from dosctl.boxqp import branch_and_bound as bb
from dosctl.boxqp import enumerate_box_qp, maximize_box_qp
from dosctl.boxqp._problem import _fval, _normalise, _validate
from dosctl.boxqp.bounds import _qp_bound
from dosctl.boxqp.shor import _optimise_rlt, _rlt_bound, _rlt_objective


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
