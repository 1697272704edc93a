"""The receding per-step non-stationary attacker batched across realisations
(dosctl.attacks._batched): the same quadratics, the same certified decisions and the same
closed-loop runs as the per-realisation path, every decision certified or counted."""

from __future__ import annotations

import numpy as np
import pytest

import dosctl.attacks._batched as batched
from dosctl.attacks._batched import StepQuadratics, solve_step
from dosctl.attacks.nonstationary import _nonstationary_attack
from dosctl.attacks.policy import NonStationaryPolicy
from dosctl.attacks.readings import _step_bounds
from dosctl.boxqp import BoxQPResult
from dosctl.loop.closedloop import simulate
from dosctl.model.protocols import Protocol
from dosctl.studies import random_plant

CASES = [(n, m, seed, shared, p) for n, m, seed in ((3, 2, 1), (4, 2, 2), (4, 1, 3), (2, 2, 4))
         for shared in (False, True) for p in (Protocol.UDP, Protocol.TCP)]


def _box(design, region):  # type: ignore[no-untyped-def]
    lo, hi = _step_bounds(region)
    return np.tile(lo, design.horizon), np.tile(hi, design.horizon), lo.shape[0]


@pytest.mark.parametrize(("n", "m", "seed", "shared", "p"), CASES)
def test_quadratics_equal_the_design_s(n: int, m: int, seed: int, shared: bool,
                                       p: Protocol) -> None:
    d, _, _, _ = random_plant(n, m, seed, shared, horizon=5)
    X = np.random.default_rng(seed).standard_normal((7, n))
    H, c, const = StepQuadratics(d, p)(X)
    E = np.kron(np.eye(d.horizon), np.ones((m, 1))) if shared else np.eye(d.horizon * m)
    for r, x in enumerate(X):
        q = d._attack_quadratic(p, x)  # one state, the design's own formula
        np.testing.assert_allclose(H[r], E.T @ q.H @ E, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(c[r], E.T @ q.c, rtol=1e-10, atol=1e-12)
        assert const[r] == pytest.approx(q.const, rel=1e-12)


@pytest.mark.parametrize(("n", "m", "seed", "shared", "p"), CASES)
def test_batched_decisions_equal_per_realisation_decisions(n: int, m: int, seed: int,
                                                           shared: bool, p: Protocol) -> None:
    d, region, _, _ = random_plant(n, m, seed, shared, horizon=5)
    X = np.random.default_rng(10 + seed).standard_normal((40, n))
    X /= np.linalg.norm(X, axis=1)[:, None]
    lo, hi, per = _box(d, region)
    H, c, const = StepQuadratics(d, p)(X)
    tol = 1e-6
    res = solve_step(H, c, const, lo, hi, tol=tol, pool=np.array([np.zeros(lo.size)]))
    assert res.certified.all()
    for r, x in enumerate(X):
        exact = _nonstationary_attack(d, p, x, region, tol=tol)
        assert exact.certified
        allowed = 2 * tol * max(1.0, abs(exact.expected_cost))
        # a valid bound, and a value within tolerance of the certified optimum
        assert res.upper[r] >= exact.value - allowed
        assert res.values[r] == pytest.approx(exact.value, abs=allowed)
        assert exact.upper_bound - exact.const >= res.values[r] - allowed
        a = res.schedules[r]
        assert np.all(a >= lo - 1e-12) and np.all(a <= hi + 1e-12)
        assert float(a @ H[r] @ a + c[r] @ a) == pytest.approx(res.values[r], rel=1e-12)
        first, first_exact = a[:per], exact.delivery[0, :per]
        if not np.allclose(first, first_exact, atol=1e-9):
            # two optima within tolerance (a tie): the exact path's schedule is as good
            a_ex = exact.delivery[:, :per].ravel()
            assert float(a_ex @ H[r] @ a_ex + c[r] @ a_ex) == pytest.approx(res.values[r],
                                                                            abs=allowed)


@pytest.mark.parametrize(("n", "seed", "shared", "p"),
                         [(3, 5, False, Protocol.UDP), (4, 6, True, Protocol.UDP),
                          (4, 7, False, Protocol.TCP), (3, 8, True, Protocol.TCP)])
def test_closed_loop_runs_equal_the_per_realisation_path(n: int, seed: int, shared: bool,
                                                         p: Protocol) -> None:
    d, region, x, _ = random_plant(n, 2, seed, shared, horizon=4)
    pol = NonStationaryPolicy(d, p, region)
    exact = NonStationaryPolicy(d, p, region)  # per direction, one certified solve each

    def one_by_one(k: int, X: np.ndarray) -> np.ndarray:
        return np.vstack([exact(row) for row in X])

    R, T = 25, 6
    a = simulate(d, p, pol.closed_loop, x0=x, steps=T, realizations=R, seed=seed)
    b = simulate(d, p, one_by_one, x0=x, steps=T, realizations=R, seed=seed)
    np.testing.assert_allclose(a.means, b.means, atol=1e-9)
    np.testing.assert_array_equal(a.delivered, b.delivered)
    np.testing.assert_allclose(a.states, b.states, rtol=1e-9, atol=1e-12)
    # every decision counted: certified in the batch or solved one by one, none uncertified
    assert pol.batched + pol.misses == R * T
    assert pol.decisions == R * T
    assert pol.uncertified == 0
    if p is Protocol.UDP:
        # multilinear (zero diagonal): the root certificate closes for most states; TCP-like
        # (convex maximisation) on a horizon this short goes to the solver's enumeration
        assert pol.batched > 0


def test_uncertified_decisions_are_counted(monkeypatch: pytest.MonkeyPatch) -> None:
    d, region, x, _ = random_plant(3, 2, 9, False, horizon=4)
    real_phi = batched._phi

    def loose_phi(*args):  # type: ignore[no-untyped-def]
        vals, z = real_phi(*args)
        return vals + 1.0, z  # a bound that never closes: every realisation falls back

    real_solve = batched.maximize_box_qp

    def open_solve(*args, **kwargs):  # type: ignore[no-untyped-def]
        res = real_solve(*args, **kwargs)
        up = res.upper_bound + 1.0 + abs(res.upper_bound)
        return BoxQPResult(x=res.x, value=res.value, upper_bound=up, gap=up - res.value,
                           certified=False, nodes=res.nodes, solve_time=res.solve_time,
                           method=res.method, tol=res.tol)

    monkeypatch.setattr(batched, "_phi", loose_phi)
    monkeypatch.setattr(batched, "maximize_box_qp", open_solve)
    pol = NonStationaryPolicy(d, "udp", region)
    simulate(d, "udp", pol.closed_loop, x0=x, steps=3, realizations=5, seed=0)
    assert (pol.batched, pol.misses, pol.uncertified) == (0, 15, 15)


def test_zero_state_gets_the_nominal_means() -> None:
    d, region, _, _ = random_plant(3, 2, 11, False, horizon=4)
    pol = NonStationaryPolicy(d, "tcp", region)
    out = pol.closed_loop(0, np.zeros((3, 3)))
    np.testing.assert_array_equal(out, np.broadcast_to(d.plant.delivery, (3, 2)))
    assert pol.decisions == 0
