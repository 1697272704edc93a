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


def _assert_exact(H: Any, c: Any, lo: Any, hi: Any, A: Any, b: Any) -> None:
    """The solver's result is the enumeration's optimum, certified, at a feasible point."""
    res = maximize_polytope_qp(H, c, lo, hi, A, b)
    ref = enumerate_polytope_qp(H, c, lo, hi, A, b)
    assert res.certified
    assert res.value == pytest.approx(ref.value, rel=1e-6, abs=1e-8)
    assert res.upper_bound >= ref.value - 1e-9
    assert _feasible(A, b, lo, hi, res.x)
    assert res.value == pytest.approx(float(res.x @ H @ res.x + c @ res.x), abs=1e-12)


def _low_rank_instance(rng: np.random.Generator, n: int, rows: int,
                       convex: bool) -> tuple[Any, ...]:
    """Two convex directions (the attack QPs' shape), concave elsewhere unless ``convex``."""
    V = rng.normal(size=(n, 2))
    M = rng.normal(size=(n, n))
    H = V @ V.T * 3.0 + (0.0 if convex else -0.3 * M @ M.T / n)
    c = rng.normal(size=n)
    A = rng.normal(size=(rows, n))
    b = A @ rng.uniform(size=n) + rng.uniform(0.0, 0.3, size=rows)
    return H, c, np.zeros(n), np.ones(n), A, b


@pytest.mark.parametrize("kind", ["convex", "concave", "indefinite"])
def test_matches_enumeration(kind: str) -> None:
    rng = np.random.default_rng({"convex": 0, "concave": 1, "indefinite": 2}[kind])
    for _ in range(8):
        n = int(rng.integers(2, 5))
        k = int(rng.integers(1, 4))
        _assert_exact(*_instance(rng, n, k, kind))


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


@pytest.mark.parametrize("kind", ["convex", "indefinite"])
def test_offset_against_enumeration(kind: str) -> None:
    # the tolerance relative to the objective plus ``offset``: a large offset certifies a
    # point within it of the enumerated optimum, one that cancels the value tightens it
    rng = np.random.default_rng({"convex": 10, "indefinite": 11}[kind])
    for _ in range(4):
        H, c, lo, hi, A, b = _instance(rng, 4, 3, kind)
        ref = enumerate_polytope_qp(H, c, lo, hi, A, b)
        for off in (0.0, 1e4, -ref.value + 0.25):
            res = maximize_polytope_qp(H, c, lo, hi, A, b, tol=1e-3, offset=off)
            allowed = 1e-3 * max(1.0, abs(res.value + off))
            assert res.certified and res.gap <= allowed
            assert res.upper_bound >= ref.value - 1e-9
            assert res.value >= ref.value - allowed - 1e-9
            assert _feasible(A, b, lo, hi, res.x)
    with pytest.raises(InputError, match="offset"):
        maximize_polytope_qp(H, c, lo, hi, A, b, offset=float("nan"))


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


def test_triangle_rows_hold_at_every_product_point() -> None:
    """The triangle rows separated on a node box hold at every ``(z, z z')`` of that box."""
    from dosctl.boxqp.polytope_bounds import _triangle_cuts

    rng = np.random.default_rng(11)
    n = 6
    iu, ju = np.triu_indices(n)
    pos = np.zeros((n, n), dtype=np.intp)
    pos[iu, ju] = n + np.arange(iu.shape[0])
    pos[ju, iu] = pos[iu, ju]
    ncol = n + iu.shape[0]
    found = 0
    for _ in range(10):
        lw = rng.uniform(0.0, 0.5, size=n)
        up = lw + rng.uniform(0.05, 0.5, size=n)
        # an LP-like point: z in the box, W anything (symmetric), so some rows are violated
        z = lw + (up - lw) * rng.uniform(size=n)
        W = rng.uniform(-0.2, 1.2, size=(n, n))
        W = 0.5 * (W + W.T)
        cuts = _triangle_cuts(z, W, lw, up, pos, ncol, limit=40)
        if cuts is None:
            continue
        R, rhs = cuts
        x = np.r_[z, W[iu, ju]]
        assert np.any(R @ x > rhs + 1e-9)  # they cut the point off
        found += 1
        for _ in range(200):
            zp = lw + (up - lw) * rng.uniform(size=n)
            at = rng.integers(0, 3, size=n)  # some coordinates at a bound of the box
            zp = np.where(at == 1, lw, np.where(at == 2, up, zp))
            Wp = np.outer(zp, zp)
            assert np.all(R @ np.r_[zp, Wp[iu, ju]] <= rhs + 1e-12)
        # the box's vertices too, where the rows are tight
        for corner in itertools.product([0, 1], repeat=n):
            zc = np.where(np.array(corner) == 1, up, lw)
            Wc = np.outer(zc, zc)
            assert np.all(R @ np.r_[zc, Wc[iu, ju]] <= rhs + 1e-12)
    assert found >= 5


@pytest.mark.parametrize("kind", ["convex", "indefinite"])
def test_race_of_the_two_searches_matches_enumeration(
    kind: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With a weak root (no cut rounds) the lifted and low-rank searches alternate from one
    node each; the result is still the exact optimum, certified."""
    from dosctl.boxqp import polytope as P
    from dosctl.boxqp import polytope_bounds as PB
    from dosctl.boxqp.polytope_lowrank import LowRank

    monkeypatch.setattr(PB, "RLT_ROUNDS", 0)
    monkeypatch.setattr(P, "RACE_RATIO", 0.0)
    calls = {"low": 0, "lifted": 0}
    search, run = LowRank.search, P._PolySolver.run

    def spy_search(self: Any, *a: Any, **k: Any) -> Any:
        calls["low"] += 1
        return search(self, *a, **k)

    def spy_run(self: Any, *a: Any, **k: Any) -> Any:
        calls["lifted"] += 1
        return run(self, *a, **k)

    monkeypatch.setattr(LowRank, "search", spy_search)
    monkeypatch.setattr(P._PolySolver, "run", spy_run)
    rng = np.random.default_rng({"convex": 3, "indefinite": 4}[kind])
    for _ in range(4):
        _assert_exact(*_low_rank_instance(rng, int(rng.integers(5, 7)), 3, kind == "convex"))
    # every instance has its root, and the race resumed each search at least once
    assert calls["low"] >= 2 and calls["lifted"] >= 5


def test_basis_switch_matches_the_other_basis(monkeypatch: pytest.MonkeyPatch) -> None:
    """A running-mean polytope in cumulative variables: when the root does not close the gap
    the increment basis's root is tried and the search may go on there; either way the value
    equals the same problem solved directly in increments and the enumeration.  Each solve in
    the other basis is handed the caller's time limit (it deducts the time since the start
    itself, once)."""
    from dosctl.attacks.nonstationary import _solve_cumulative
    from dosctl.boxqp import polytope as P
    from dosctl.boxqp import polytope_bounds as PB

    monkeypatch.setattr(PB, "RLT_ROUNDS", 0)
    tried = {"n": 0}
    limits: list[float] = []
    inc = P._solve_increments

    def spy(*a: Any, **k: Any) -> Any:
        tried["n"] += 1
        limits.append(k["time_limit"])
        return inc(*a, **k)

    monkeypatch.setattr(P, "_solve_increments", spy)
    rng = np.random.default_rng(21)
    N = 5  # the enumeration's time grows about 8x per step
    for _ in range(6):
        M = rng.normal(size=(N, N))
        H = 0.5 * (M + M.T)
        c = rng.normal(size=N)
        k = np.arange(1, N + 1, dtype=float)
        L = np.where(k > 2, 0.3 * k, -np.inf)[:, None]
        U = np.where(k > 2, 0.7 * k, np.inf)[:, None]
        res = _solve_cumulative(H, c, L, U, tol=1e-6, max_nodes=100_000, time_limit=300.0)
        # the same polytope in increments: 0 <= a <= 1 and the running sums in [L, U]
        S = np.tril(np.ones((N, N)))[2:]
        A = np.vstack([S, -S])
        b = np.r_[0.7 * k[2:], -0.3 * k[2:]]
        ref = enumerate_polytope_qp(H, c, np.zeros(N), np.ones(N), A, b)
        assert res.certified
        assert res.value == pytest.approx(ref.value, rel=1e-6, abs=1e-8)
        assert res.upper_bound >= ref.value - 1e-9
        assert _feasible(A, b, np.zeros(N), np.ones(N), res.x)
    assert tried["n"] >= 1
    assert limits == [300.0] * len(limits)


def test_race_takes_the_same_path_every_time() -> None:
    """The race is by nodes, not by the clock: the same problem gives the same point, bound
    and node count, bit for bit (seeded closed loops with a polytope reading depend on it)."""
    from dosctl.boxqp import polytope_bounds as PB

    rng = np.random.default_rng(8)
    for _ in range(3):
        case = _low_rank_instance(rng, 14, 4, False)
        runs = []
        for _ in range(3):
            rounds = PB.RLT_ROUNDS
            PB.RLT_ROUNDS = 0  # a weak root, so that the race decides
            try:
                runs.append(maximize_polytope_qp(*case))
            finally:
                PB.RLT_ROUNDS = rounds
        first = runs[0]
        assert first.certified and first.nodes > 1
        for r in runs[1:]:
            assert np.array_equal(r.x, first.x)
            assert (r.value, r.upper_bound, r.nodes) == (first.value, first.upper_bound,
                                                         first.nodes)


def test_highs_time_limit_counts_its_accumulated_run_time(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """HiGHS compares ``time_limit`` with the run time its instance accumulated over all its
    solves; each node's LP is given that plus the time left (else, late in a long run, every
    lifted LP stopped at once and the nodes fell back to the weak bound)."""
    import highspy
    import scipy.sparse as sp

    from dosctl.boxqp import polytope as P
    from dosctl.boxqp.polytope_bounds import _lp_sparse, _new_highs

    # the semantics the solver relies on
    rng = np.random.default_rng(0)
    A = sp.csc_matrix(rng.uniform(size=(200, 300)))
    h = _new_highs()
    for _ in range(3):
        _lp_sparse(rng.normal(size=300), np.zeros(300), np.ones(300), A, np.full(200, 5.0), h)
    h.setOptionValue("time_limit", 0.5 * float(h.getRunTime()))
    _lp_sparse(rng.normal(size=300), np.zeros(300), np.ones(300), A, np.full(200, 5.0), h)
    assert h.getModelStatus() == highspy.HighsModelStatus.kTimeLimit
    # and what each node's LP is given: at least the time left of the call's 300 s beyond the
    # run time the instance has accumulated (the shortfall is below zero)
    import time

    short: list[float] = []
    rlt = P._rlt_lp

    def spy(Q: Any, q: Any, G: Any, g: Any, lw: Any, up: Any, hh: Any, stop: float,
            **kw: Any) -> Any:
        limit = hh.getOptionValue("time_limit")  # (status, value) in some highspy versions
        limit = limit[1] if isinstance(limit, tuple) else limit
        left = 300.0 - (time.perf_counter() - t0)
        short.append(left - (float(limit) - float(hh.getRunTime())))
        return rlt(Q, q, G, g, lw, up, hh, stop, **kw)

    monkeypatch.setattr(P, "_rlt_lp", spy)
    H, c, lo, hi, A2, b2 = _instance(np.random.default_rng(3), 8, 4, "indefinite")
    t0 = time.perf_counter()
    maximize_polytope_qp(H, c, lo, hi, A2, b2, time_limit=300.0)
    assert short and max(short) <= 0.0


def _unlifted_value(qn: Any, const: float, keep: Any, Q: Any, z: Any) -> float:
    """The lifted LP's objective at ``W = z z'`` with the unlifted products' faces."""
    iu, ju = np.triu_indices(z.shape[0])
    w = np.where(iu == ju, 1.0, 2.0) * Q[iu, ju]
    return float(qn @ z + const + np.sum(np.where(keep, w * z[iu] * z[ju], 0.0)))


def test_unlifted_products_over_estimate_within_their_slack() -> None:
    """The faces of the products left unlifted lie above them on the box, by at most ``slack``,
    and are exact at a vertex reference point."""
    from dosctl.boxqp.polytope_bounds import _unlifted

    rng = np.random.default_rng(5)
    n = 8
    iu, ju = np.triu_indices(n)
    dropped = 0
    for _ in range(20):
        M = rng.normal(size=(n, n)) * np.exp(-rng.uniform(0.0, 8.0, size=(n, n)))
        Q = 0.5 * (M + M.T)
        q = rng.normal(size=n)
        lw = rng.uniform(-1.0, 0.5, size=n)
        up = lw + rng.uniform(0.1, 1.0, size=n)
        zr = np.where(rng.integers(0, 2, size=n) == 1, lw, up)
        slack = float(rng.uniform(1e-4, 1e-1))
        qn, const, keep = _unlifted(Q, q, lw, up, iu, ju, slack, zr)
        assert keep[iu == ju].all()
        dropped += int((~keep).sum())
        for _ in range(300):
            z = lw + (up - lw) * rng.uniform(size=n)
            z = np.where(rng.integers(0, 4, size=n) == 0, lw, z)
            exact = float(z @ Q @ z + q @ z)
            assert exact - 1e-12 <= _unlifted_value(qn, const, keep, Q, z) <= exact + slack + 1e-12
        assert _unlifted_value(qn, const, keep, Q, zr) == pytest.approx(
            float(zr @ Q @ zr + q @ zr), abs=1e-12)
    assert dropped > 50


@pytest.mark.parametrize("kind", ["convex", "indefinite"])
def test_unlifted_lifted_lp_bound_is_valid(kind: str) -> None:
    """The lifted LP with its smallest products unlifted (any slack) bounds the enumerated
    optimum, and the solver, which leaves them unlifted, certifies it."""
    from dosctl.boxqp.polytope_bounds import _new_highs, _rlt_lp

    rng = np.random.default_rng(8)
    for _ in range(6):
        H, c, lo, hi, A, b = _instance(rng, 6, 3, kind)
        H = H * np.exp(-rng.uniform(0.0, 10.0, size=H.shape))
        H = 0.5 * (H + H.T)
        ref = enumerate_polytope_qp(H, c, lo, hi, A, b)
        for slack in (1e-6, 1e-3, 1e-1, 10.0):
            out = _rlt_lp(H, c, A, b, lo, hi, _new_highs(), -np.inf, slack=slack, z_ref=ref.x)
            assert out is not None
            assert out[0] >= ref.value - 1e-9
        _assert_exact(H, c, lo, hi, A, b)


def _full_mccormick_lp(H: Any, c: Any, lo: Any, hi: Any, A: Any, b: Any) -> float:
    """The McCormick LP with all four rows of every product, the rows and each product's
    interval as its column's bounds, solved by scipy's HiGHS."""
    from scipy.optimize import linprog

    n = c.shape[0]
    iu, ju = np.triu_indices(n)
    P = iu.shape[0]
    rows, rhs = [], []
    for p, (i, j) in enumerate(zip(iu, ju, strict=True)):
        li, ui, lj, uj = lo[i], hi[i], lo[j], hi[j]
        for sgn, ci, cj, rr in ((-1.0, lj, li, li * lj), (-1.0, uj, ui, ui * uj),
                                (1.0, -uj, -li, -li * uj), (1.0, -lj, -ui, -ui * lj)):
            r = np.zeros(n + P)
            r[n + p] = sgn
            r[i] += ci
            r[j] += cj
            rows.append(r)
            rhs.append(rr)
    rows += [np.r_[a, np.zeros(P)] for a in A]
    rhs += list(b)
    cost = np.r_[c, np.where(iu == ju, np.diag(H)[iu], 2.0 * H[iu, ju])]
    # each W_ij within the interval of z_i z_j on the box (a square's contains 0 if z_i may)
    ends = np.stack([lo[iu] * lo[ju], lo[iu] * hi[ju], hi[iu] * lo[ju], hi[iu] * hi[ju]])
    wl, wu = ends.min(axis=0), ends.max(axis=0)
    wl = np.where((iu == ju) & (lo[iu] <= 0.0) & (hi[iu] >= 0.0), 0.0, wl)
    res = linprog(-cost, A_ub=np.array(rows), b_ub=np.array(rhs),
                  bounds=[(lo[i], hi[i]) for i in range(n)] + list(zip(wl, wu, strict=True)),
                  method="highs")
    assert res.status == 0
    return float(-res.fun)


@pytest.mark.parametrize("kind", ["convex", "concave", "indefinite"])
def test_first_lifted_lp_keeps_the_full_mccormick_optimum(kind: str) -> None:
    """The first lifted LP holds only the McCormick rows that bound each product in the
    direction of its cost: its validated bound is the optimum of the LP with all four rows of
    every product (built here independently and solved by scipy), never below it."""
    from dosctl.boxqp.polytope_bounds import _new_highs, _rlt_lp

    rng = np.random.default_rng(21)
    for _ in range(8):
        H, c, lo, hi, A, b = _instance(rng, 5, 3, kind)
        full = _full_mccormick_lp(H, c, lo, hi, A, b)
        # a stop above every bound: the first LP's bound is returned, no cut round
        out = _rlt_lp(H, c, A, b, lo, hi, _new_highs(), np.inf)
        assert out is not None
        assert out[0] == pytest.approx(full, rel=1e-7, abs=1e-7)
        assert out[0] >= full - 1e-9 * (1.0 + abs(full))


def test_ascent_reports_a_stationary_point_only_where_it_is_one() -> None:
    """Frank-Wolfe plus the face's KKT polish says "stationary" only at a first-order point:
    on concave objectives (a local maximum is the global one) the point it calls stationary
    has the enumerated optimum's value; SLSQP is skipped only from such points."""
    from dosctl.boxqp.polytope import _Ascent

    rng = np.random.default_rng(5)
    seen = 0
    for _ in range(10):
        n, k = 5, 3
        M = rng.normal(size=(n, n))
        Q = -(M @ M.T) / n
        q = rng.normal(size=n)
        G = rng.normal(size=(k, n))
        g = G @ rng.uniform(size=n) + rng.uniform(0.0, 0.3, size=k)
        ref = enumerate_polytope_qp(Q, q, np.zeros(n), np.ones(n), G, g)
        z, stationary = _Ascent(Q, q, G, g).run(np.full(n, 0.5) if _feasible(
            G, g, np.zeros(n), np.ones(n), np.full(n, 0.5)) else ref.x)
        if stationary:
            seen += 1
            assert float(z @ Q @ z + q @ z) == pytest.approx(ref.value, rel=1e-7, abs=1e-9)
    assert seen >= 5


def test_rlt_bound_is_the_dense_dual_bound_plus_an_allowance() -> None:
    """The lifted LP's bound by dosctl's arithmetic, block by block: the dual bound
    ``mu'b + max over the column bounds of (cost - R'mu)'x`` evaluated densely here, plus a
    non-negative rounding allowance of a few ulps."""
    import scipy.sparse as sp

    from dosctl.boxqp.polytope_bounds import _rlt_bound

    rng = np.random.default_rng(3)
    for _ in range(50):
        ncol = int(rng.integers(3, 40))
        blocks = [sp.random(int(rng.integers(1, 30)), ncol, density=0.3, format="csr",
                            random_state=int(rng.integers(1 << 30))) for _ in range(3)]
        rhs = [rng.normal(size=B.shape[0]) for B in blocks]
        mu = np.abs(rng.normal(size=sum(B.shape[0] for B in blocks)))
        cost = rng.normal(size=ncol)
        lo, hi = -rng.uniform(size=ncol), rng.uniform(size=ncol)
        R = np.vstack([B.toarray() for B in blocks])
        red = cost - R.T @ mu
        dense = float(mu @ np.concatenate(rhs)) + float(np.maximum(red * lo, red * hi).sum())
        got = _rlt_bound(blocks, rhs, mu, cost, lo, hi)
        assert got is not None
        assert dense <= got <= dense + 1e-12 * (1.0 + abs(dense) + float(mu.sum()))
    assert _rlt_bound(blocks, rhs, mu[:-1], cost, lo, hi) is None  # a short dual
