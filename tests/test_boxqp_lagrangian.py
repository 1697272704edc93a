"""The Lagrangian McCormick bound is valid for any multipliers; peers agree where installed."""

from __future__ import annotations

import multiprocessing

import numpy as np
import pytest

from dosctl.boxqp import enumerate_box_qp, maximize_box_qp
from dosctl.boxqp._problem import _normalise, _validate
from dosctl.boxqp.lagrangian import _lagrangian_value, _mccormick_dual_bound, _pairs


def _problem(rng: np.random.Generator, n: int, spatial: bool):
    M = rng.normal(size=(n, n))
    H = M + M.T
    if spatial:
        H[np.diag_indices(n)] = rng.normal(size=n) * 2.0
    else:
        np.fill_diagonal(H, 0.0)
    return H, rng.normal(size=n)


@pytest.mark.parametrize("spatial", [False, True])
def test_any_multipliers_bound_the_maximum_on_any_sub_box(spatial: bool) -> None:
    rng = np.random.default_rng(21 + spatial)
    for _ in range(40):
        n = int(rng.integers(2, 8))
        H, c = _problem(rng, n, spatial)
        P = _normalise(*_validate(H, c, np.zeros(n), np.ones(n)))
        # a node box: vertex coordinates free in [0, 1] or fixed, spatial ones a sub-interval
        lw = np.where(P.vertex, 0.0, rng.uniform(0.0, 0.5, n))
        up = np.where(P.vertex, 1.0, lw + rng.uniform(0.05, 0.5, n))
        # exact maximum of the normalised (vertex-form) objective over the node box
        ref = enumerate_box_qp(P.Q, P.q, lw, up)
        pr = _pairs(P.Q, P.q, lw, up, P.vertex)
        for _ in range(5):
            lam = rng.uniform(-0.2, 1.2, pr.iu.shape[0])  # clipped inside
            b, _ = _lagrangian_value(pr, lam, lw, up)
            assert b >= ref.value - 1e-9 * max(1.0, abs(ref.value))
        z = np.clip(ref.x, lw, up)
        b, _ = _mccormick_dual_bound(P.Q, P.q, lw, up, P.vertex, z, -np.inf)
        assert b >= ref.value - 1e-9 * max(1.0, abs(ref.value))


def test_vertex_problem_certified_at_the_root_by_multipliers() -> None:
    # a supermodular maximisation with the optimum at 0: complementary multipliers certify it
    rng = np.random.default_rng(4)
    n = 30
    A = np.abs(rng.normal(size=(n, n))) * 0.01
    H = A + A.T
    np.fill_diagonal(H, 0.0)
    c = -np.ones(n)
    res = maximize_box_qp(H, c, np.zeros(n), np.ones(n))
    assert res.certified and res.nodes == 1
    assert res.value == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("peer", ["gurobi", "xpress"])
def test_peer_reference_agrees(peer: str) -> None:
    pytest.importorskip({"gurobi": "gurobipy", "xpress": "xpress"}[peer])
    from benchmarks._peers import PeerRefused, solve_box_qp_gurobi, solve_box_qp_xpress

    solve = solve_box_qp_gurobi if peer == "gurobi" else solve_box_qp_xpress
    rng = np.random.default_rng(9)
    n = 8
    # the peer runs in a child process: after an Xpress solve in this process, SLSQP's local
    # optimum of the budgeted attack's free schedule (notebook 10, the README's memory block)
    # moved in the 3rd decimal, so a peer must not share the process with later tests
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(1) as pool:
        for spatial in (False, True):
            H, c = _problem(rng, n, spatial)
            lo, hi = -np.ones(n), np.ones(n)
            try:
                x, val, _ = pool.apply(solve, (H, c, lo, hi))
            except PeerRefused as exc:  # pragma: no cover - licence of the environment
                pytest.skip(str(exc))
            ours = maximize_box_qp(H, c, lo, hi)
            assert np.all(x >= lo) and np.all(x <= hi)
            assert val == pytest.approx(ours.value, rel=1e-6, abs=1e-6)


def test_highs_banner_never_reaches_stdout() -> None:
    # HiGHS prints a copyright banner from C++ when a process builds its first instance; it
    # must not land in a user's terminal or a notebook's output
    import subprocess
    import sys

    code = "from dosctl.boxqp.lagrangian import _highs\n_highs()\n_highs()\nprint('done')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout == "done\n" and "HiGHS" not in out.stderr
