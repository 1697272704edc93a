"""The worst stationary Markov attack (dosctl.attacks.markov), against independent computations."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import dosctl
from dosctl import Channel, GilbertElliott, expected_closed_loop_cost
from dosctl.attacks import AlarmBudget, AttackProblem, RegionConstraint, solve
from dosctl.attacks.markov import MarkovAttack, markov_attack
from dosctl.attacks.markov.space import (
    ChainSpace,
    MarkovLoop,
    alarm_slope,
    box_factors,
    box_points,
    joint,
)
from dosctl.attacks.problem import families, handles_chains
from dosctl.errors import InputError
from dosctl.model.design import MPCDesign
from dosctl.model.protocols import Protocol
from dosctl.model.random_systems import draw_design


def _on(design: MPCDesign, channel: Channel) -> MPCDesign:
    return MPCDesign(design.plant.with_channel(channel), design.horizon, design.Q,
                     design.Omega, design.Psi)


def _loop(d: MPCDesign, proto: str, dg: np.ndarray, db: np.ndarray, steps: int) -> MarkovLoop:
    pl = d.plant
    S0 = np.outer(pl.x_mean, pl.x_mean) + pl.x_cov
    return MarkovLoop.build(A=pl.A, B=pl.B, K=d._feedback_gain(Protocol(proto)), Q=d.Q,
                            psi=np.diag(d.Psi)[:pl.m].copy(), Sw=pl.noise_cov, S0=S0,
                            delivery_good=dg, delivery_bad=db,
                            shared=bool(pl.channel.is_shared), steps=steps)


def _feasible(points: np.ndarray, L: int) -> np.ndarray:
    q, s = points[:, :L], points[:, L:]
    return np.all(s * np.maximum(q, 1 - q) <= 1.0, axis=1)


# ================================================================= the cost and its bounds
@pytest.mark.parametrize("shared", [True, False])
def test_the_bounds_hold_at_random_points_of_random_boxes(shared: bool) -> None:
    rng = np.random.default_rng(10 + shared)
    d = draw_design(rng, 3, 2, 2, shared=shared, x_cov=True)
    L = d.plant.channel.dim
    steps = 7
    dg, db = rng.uniform(0.6, 1.0, L), rng.uniform(0.0, 0.4, L)
    mon = dosctl.RunningMeanMonitor(d.plant.channel.spec, 0.15, burn_in=2)
    for proto in ("udp", "tcp"):
        loop = _loop(d, proto, dg, db, steps)
        # the exact cost of a chain: the recursion of dosctl.loop.moments (another code path)
        ch = GilbertElliott(rng.uniform(0.05, 0.9, L), rng.uniform(0.05, 0.9, L), dg, db)
        np.testing.assert_allclose(
            loop.point_cost(ChainSpace.coordinates(ch)[None], L)[0],
            expected_closed_loop_cost(d, proto, ch, steps=steps).terminal_cost, rtol=1e-12)
        space = ChainSpace(dg, db, np.zeros(L), np.ones(L), np.zeros(L), np.full(L, 2.0))
        for w in (0.5, 0.05, 0.004):
            c = rng.uniform(0.05, 0.95, 2 * L) * np.r_[np.ones(L), np.full(L, 1.2)]
            lo = np.clip(c - w * rng.random(2 * L), 0.0, None)
            hi = np.minimum(c + w * rng.random(2 * L), np.r_[np.ones(L), np.full(L, 2.0)])
            pts = lo + rng.random((60, 2 * L)) * (hi - lo)
            pts = pts[_feasible(pts, L)]
            rep, ok = box_points(lo[None], hi[None], L)
            assert ok[0] and _feasible(rep, L)[0] == 1
            assert np.all(rep >= lo) and np.all(rep <= hi)
            vals = loop.point_cost(np.vstack([pts, rep]), L)
            up = loop.box_cost(lo[None], hi[None], L, True)[0]
            low = loop.box_cost(lo[None], hi[None], L, False)[0]
            second = loop.second_order_bound(lo[None], hi[None], L)[0][0]
            norm = loop.normalised_bound(*joint(*box_factors(lo[None], hi[None], L, False)))[0]
            assert low <= vals.min() * (1 + 1e-12)
            assert up >= vals.max() * (1 - 1e-12)
            assert second >= vals.max() * (1 - 1e-12)
            assert norm >= vals.max() * (1 - 1e-12)
            if w < 0.01:  # the second-order bound is tight on small boxes
                assert second - vals.max() <= 0.01 * vals.max()
            # the alarm's fall from the box's point bounds every feasible point's alarm
            fall = alarm_slope(lo[None], hi[None], rep, L, steps)[0]
            a = [float(mon.alarm_probability(space.chain(p), steps).values[-1])
                 for p in np.vstack([pts[:8], rep])]
            assert min(a[:-1]) >= a[-1] - fall - 1e-12
            assert max(a[:-1]) <= a[-1] + fall + 1e-12


@pytest.mark.parametrize("shared", [True, False])
def test_the_normalised_bound_is_the_cost_at_a_point_and_above_it_over_long_runs(
        shared: bool) -> None:
    rng = np.random.default_rng(20 + shared)
    d = draw_design(rng, 3, 2, 2, shared=shared, x_cov=True)
    L = d.plant.channel.dim
    dg, db = rng.uniform(0.6, 1.0, L), rng.uniform(0.0, 0.4, L)
    for proto, steps in (("udp", 30), ("tcp", 12)):
        loop = _loop(d, proto, dg, db, steps)
        pts = rng.uniform(0.05, 0.95, (5, 2 * L)) * np.r_[np.ones(L), np.full(L, 1.0)]
        np.testing.assert_allclose(loop.normalised_bound(*joint(*box_factors(pts, pts, L,
                                                                              False))),
                                   loop.point_cost(pts, L), rtol=1e-10)
        for w in (1.0, 0.2, 0.02):  # up to the whole space, where the factors' bound explodes
            c = rng.uniform(0.1, 0.9, 2 * L)
            lo = np.clip(c - w, 0.0, None)
            hi = np.minimum(c + w, np.r_[np.ones(L), np.full(L, 2.0)])
            pts = lo + rng.random((200, 2 * L)) * (hi - lo)
            pts = pts[_feasible(pts, L)]
            norm = loop.normalised_bound(*joint(*box_factors(lo[None], hi[None], L, False)))[0]
            assert np.isfinite(norm) and norm >= loop.point_cost(pts, L).max() * (1 - 1e-12)


def test_the_matrix_above_all_modes_is_above_each_in_the_semidefinite_order() -> None:
    from dosctl.attacks.markov.space import _above_all

    rng = np.random.default_rng(25)
    G = rng.normal(size=(200, 4, 3, 3))
    X = G @ np.swapaxes(G, -1, -2)  # random PSD sets, no one above the others in general
    Y = _above_all(X)
    least = np.linalg.eigvalsh(Y[:, None] - X).min()
    assert least >= -1e-10
    # where one is above every other, it is that one
    X[:, 2] = X.sum(axis=1)
    np.testing.assert_allclose(_above_all(X), X[:, 2], rtol=1e-10, atol=1e-10)


# ================================================================= against IID attacks
@pytest.mark.parametrize(("shared", "proto"), [(True, "udp"), (True, "tcp"), (False, "udp")])
def test_with_p_plus_r_one_it_is_the_iid_attack_on_a_dense_grid(shared: bool, proto: str) -> None:
    rng = np.random.default_rng(20 + 2 * shared + (proto == "tcp"))
    d = draw_design(rng, 2, 2, 2, shared=shared, x_cov=True)
    steps, eps = 8, 0.15
    res = markov_attack(d, proto, steps=steps, epsilon=eps, correlation=(0.0, 0.0), tol=1e-5)
    assert isinstance(res, MarkovAttack) and res.certified
    np.testing.assert_allclose(res.good_to_bad + res.bad_to_good, 1.0, atol=1e-12)
    # p + r = 1: the chain's deliveries are IID with its mean, the IID code path agrees
    iid = expected_closed_loop_cost(d, proto, res.delivery, steps=steps).terminal_cost
    np.testing.assert_allclose(res.expected_cost, iid, rtol=1e-10)
    lo, hi = (np.asarray(b, dtype=float).ravel() for b in
              dosctl.DetectionRegion.around(d, eps).bounds)
    axes = [np.linspace(a, b, 41 if shared else 15) for a, b in zip(lo, hi, strict=True)]
    grid = max(expected_closed_loop_cost(
        d, proto, float(g[0]) if shared else np.array(g), steps=steps).terminal_cost
        for g in itertools.product(*axes))
    assert res.upper_bound >= grid * (1 - 1e-12)
    assert res.expected_cost >= grid - res.gap - 1e-9 * grid
    assert res.gap <= 1e-5 * res.expected_cost


def test_under_an_alarm_budget_with_p_plus_r_one_it_is_the_closed_loop_iid_family() -> None:
    rng = np.random.default_rng(30)
    d = draw_design(rng, 2, 2, 2, shared=True, x_cov=True)
    steps = 8
    region = dosctl.DetectionRegion.around(d, 0.2)
    mon = dosctl.RunningMeanMonitor(region, burn_in=2)
    beta = float(mon.false_alarm_probability(steps).values[-1]) + 0.1
    res = markov_attack(d, "udp", steps=steps, monitor=mon, probability=beta,
                        correlation=(0.0, 0.0), tol=1e-5)
    ref = dosctl.budgeted_attack(d, "udp", mon, steps=steps, budget=beta, families=("iid",),
                                 certify_rtol=1e-5)
    assert res.certified and ref.certified
    assert res.alarm_probability <= beta
    tol = 2e-5 * res.expected_cost
    assert abs(res.expected_cost - ref.expected_cost) <= tol
    assert res.upper_bound >= ref.expected_cost - 1e-9 and ref.upper_bound >= res.expected_cost
    # the alarm is the monitor's own exact one on the returned chain
    assert res.alarm_probability == pytest.approx(
        float(mon.alarm_probability(res.chain, steps).values[-1]), rel=1e-12)


# =============================================================== bursty attacks on a grid
@pytest.mark.parametrize(("shared", "proto"), [(True, "udp"), (True, "tcp"), (False, "tcp")])
def test_the_optimum_beats_a_dense_grid_of_chains_and_is_within_its_gap(shared: bool,
                                                                        proto: str) -> None:
    rng = np.random.default_rng(40 + 2 * shared + (proto == "tcp"))
    d = draw_design(rng, 2, 2, 2, shared=shared, x_cov=True)
    steps, eps, band = (8, 0.1, (-0.6, 0.8)) if shared else (4, 0.1, (0.0, 0.5))
    res = markov_attack(d, proto, steps=steps, epsilon=eps, correlation=band, tol=1e-3)
    assert res.certified
    assert res.expected_cost >= res.nominal_cost
    L = d.plant.channel.dim
    lo, hi = (np.asarray(b, dtype=float).ravel() for b in
              dosctl.DetectionRegion.around(d, eps).bounds)
    k = 25 if shared else 5
    qs = [np.linspace(a, b, k) for a, b in zip(lo, hi, strict=True)]
    ss = [np.linspace(1 - band[1], 1 - band[0], k)] * L
    best = -np.inf
    for g in itertools.product(*qs, *ss):
        q, s = np.array(g[:L]), np.array(g[L:])
        if np.any(s * np.maximum(q, 1 - q) > 1):
            continue
        ch = GilbertElliott((1 - q) * s, q * s)
        best = max(best, expected_closed_loop_cost(d, proto, ch, steps=steps).terminal_cost)
    assert res.upper_bound >= best * (1 - 1e-12)
    assert res.expected_cost >= best - res.gap - 1e-9 * best
    assert np.all(res.correlation >= band[0] - 1e-12)
    assert np.all(res.correlation <= band[1] + 1e-12)
    assert np.all((np.atleast_1d(res.delivery) >= lo - 1e-12)
                  & (np.atleast_1d(res.delivery) <= hi + 1e-12))


@pytest.mark.parametrize("shared", [True, False])
def test_monte_carlo_of_the_returned_chain_agrees_with_its_cost(shared: bool) -> None:
    rng = np.random.default_rng(50 + shared)
    d = draw_design(rng, 2, 2, 2, shared=shared, x_cov=True)
    steps = 6
    res = markov_attack(d, "udp", steps=steps, epsilon=0.1, correlation=(0.0, 0.7), tol=1e-3)
    sim = dosctl.simulate(d, "udp", res.chain, steps=steps, realizations=4000, seed=3)
    lo, hi = sim.terminal_cost_ci(0.999)
    assert lo <= res.expected_cost <= hi


@pytest.mark.parametrize("bursty", [False, True])
def test_the_result_itself_runs_as_its_chain_in_simulate(bursty: bool) -> None:
    """``simulate(design, protocol, markov_result)`` ran the chain's stationary *mean* as IID
    deliveries on an IID channel (another attack: 6.0 for an exact 21.8 on the paper system)
    and was refused on a bursty one; it runs the attacker's chain, as its ``chain`` does."""
    rng = np.random.default_rng(70 + bursty)
    d = draw_design(rng, 2, 2, 2, shared=True, x_cov=True)
    if bursty:
        d = _on(d, Channel.gilbert_elliott(0.2, 0.5, 0.95, 0.15, shared=True))
    steps = 6
    res = markov_attack(d, "udp", steps=steps, epsilon=0.05, correlation=(0.5, 0.9),
                        tol=1e-3)
    assert float(res.correlation[0]) >= 0.5 - 1e-12  # a bursty attack, not an IID one
    mon = dosctl.RunningMeanMonitor(dosctl.DetectionRegion.around(d, 0.05))
    kw = {"steps": steps, "realizations": 4000, "seed": 3, "monitor": mon}
    sim = dosctl.simulate(d, "udp", res, **kw)
    by_chain = dosctl.simulate(d, "udp", res.chain, **kw)
    np.testing.assert_array_equal(sim.delivered, by_chain.delivered)
    np.testing.assert_array_equal(sim.stage_cost, by_chain.stage_cost)
    lo, hi = sim.terminal_cost_ci(0.999)
    assert lo <= res.expected_cost <= hi
    assert sim.alarms is not None and sim.alarms.exact is not None  # the chain's own alarm
    with pytest.raises(InputError, match="computed for the protocol simulated"):
        dosctl.simulate(d, "tcp", res, steps=steps, realizations=2)


# ========================================================================== bursty channel
def test_on_a_bursty_channel_the_markov_family_keeps_the_physical_deliveries() -> None:
    rng = np.random.default_rng(60)
    d = draw_design(rng, 2, 2, 2, shared=True, x_cov=True)
    ch = Channel.gilbert_elliott(0.2, 0.5, 0.95, 0.15, shared=True)
    db = _on(d, ch)
    steps = 8
    res = markov_attack(db, "tcp", steps=steps, epsilon=0.05, correlation=(-0.2, 0.6),
                        tol=1e-3)
    assert res.certified
    assert res.chain.delivery_good[0] == 0.95 and res.chain.delivery_bad[0] == 0.15
    np.testing.assert_allclose(res.nominal_cost,
                               expected_closed_loop_cost(db, "tcp", steps=steps).terminal_cost,
                               rtol=1e-12)
    # the nominal chain (correlation 0.3, the region's centre) is one of the family's
    assert res.expected_cost >= res.nominal_cost * (1 - 1e-12)
    assert abs(res.delivery - float(ch.mean[0])) <= 0.05 + 1e-12
    problem = AttackProblem(db, "tcp", None, RegionConstraint(dosctl.DetectionRegion.around(
        db, 0.05)))
    again = solve(problem, "markov", steps=steps, correlation=(-0.2, 0.6), tol=1e-3)
    assert again.expected_cost == res.expected_cost


def test_the_iid_families_refuse_a_bursty_channel_with_a_clear_error() -> None:
    rng = np.random.default_rng(61)
    d = draw_design(rng, 2, 2, 2, shared=False)
    db = _on(d, Channel.gilbert_elliott([0.1, 0.2], 0.4, shared=False))
    region = dosctl.DetectionRegion.around(db, 0.1)
    mon = dosctl.RunningMeanMonitor(region, burn_in=2)
    x = np.ones(2)
    calls = {
        "'iid' family of a RegionConstraint": lambda: dosctl.iid_attack(db, "udp", x, region),
        "'nonstationary' family": lambda: dosctl.nonstationary_attack(db, "udp", x, region),
        "'iid' family of a AlarmBudget": lambda: dosctl.detection_aware_attack(
            db, "udp", x, region, budget=0.5, steps=5),
        "'closed-loop' family": lambda: dosctl.budgeted_attack(db, "udp", mon, steps=5,
                                                               budget=0.5),
        "'schedule' family": lambda: dosctl.jamming_schedule(db, "udp", 1, 4),
        "'nonstationary' family of a ExpectedJamming": lambda: dosctl.jamming_attack(
            db, "udp", x, 1.0),
    }
    for what, call in calls.items():
        with pytest.raises(InputError, match=f"{what}.*assumes IID deliveries"):
            call()
    for kind in (RegionConstraint, AlarmBudget):
        assert "markov" in families(kind) and handles_chains(kind, "markov")
        assert not handles_chains(kind, "iid")


# ================================================================================= errors
def test_bad_arguments_name_what_was_expected() -> None:
    cfg = dosctl.load_system()
    d = cfg.designs["shared"]
    mon = dosctl.RunningMeanMonitor(cfg.region("shared"), burn_in=2)
    with pytest.raises(InputError, match="region .or epsilon. is required"):
        markov_attack(d, "udp", steps=5)
    with pytest.raises(InputError, match="give region or epsilon, not both"):
        markov_attack(d, "udp", steps=5, epsilon=0.1, region=cfg.region("shared"))
    with pytest.raises(InputError, match="probability .an alarm budget. needs a monitor"):
        markov_attack(d, "udp", steps=5, epsilon=0.1, probability=0.1)
    with pytest.raises(InputError, match="correlation must be a band"):
        markov_attack(d, "udp", steps=5, epsilon=0.1, correlation=(0.5, 1.0))
    with pytest.raises(InputError, match="correlation must be a band"):
        markov_attack(d, "udp", steps=5, epsilon=0.1, correlation=0.5)
    with pytest.raises(InputError, match="mean must lie in"):
        markov_attack(d, "udp", steps=5, epsilon=0.1, mean=0.9)
    with pytest.raises(InputError, match="no chain with p, r <= 1"):
        markov_attack(d, "udp", steps=5, epsilon=0.05, correlation=(-1.0, -0.9))
    with pytest.raises(InputError, match="region is required when the budget is None"):
        markov_attack(d, "udp", steps=5, monitor=mon)
    with pytest.raises(InputError, match="absolute budget"):
        solve(AttackProblem(d, "udp", None, AlarmBudget(mon, 0.5, 5, relative=True)), "markov")
    with pytest.raises(InputError, match="no chain of the family meets it"):
        markov_attack(d, "udp", steps=5, monitor=mon, probability=0.0, tol=1e-2)


def test_the_entrance_follows_the_validation_policy() -> None:
    from dosctl.errors import NonFiniteError, ProbabilityError

    cfg = dosctl.load_system()
    d = cfg.designs["shared"]
    mon = dosctl.RunningMeanMonitor(cfg.region("shared"), burn_in=2)
    with pytest.raises(InputError, match="steps must be an integer"):
        markov_attack(d, "udp", steps="5", epsilon=0.1)  # type: ignore[arg-type]
    with pytest.raises(NonFiniteError, match="tol must be finite"):
        markov_attack(d, "udp", steps=5, epsilon=0.1, tol=float("nan"))
    with pytest.raises(ProbabilityError, match="budget must lie in"):
        markov_attack(d, "udp", steps=5, monitor=mon, probability=1.5)
    with pytest.raises(ProbabilityError, match="delivery_good must lie in"):
        markov_attack(d, "udp", steps=5, epsilon=0.1, delivery_good=1.5)
