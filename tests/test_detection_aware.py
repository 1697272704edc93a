"""Tests of dosctl.attacks.detection_aware: IID attacks under an exact alarm-probability budget."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dosctl import (
    DetectionRegion,
    RunningMeanMonitor,
    alarm_probability,
    load_system,
    simulate,
)
from dosctl.attacks.budget.polynomial import ChannelAlarm as _Channel
from dosctl.attacks.detection_aware import (
    ALARM_TOL,
    DetectionAwareAttack,
    detection_aware_attack,
    detection_tradeoff,
)
from dosctl.errors import DimensionError, InputError, ProbabilityError
from dosctl.monitors.detection import false_alarm_probability

from .helpers import random_design

STEPS = 50
BURN = 10


@pytest.fixture(scope="module")
def cfg():
    return load_system()


def setup(cfg, channel):
    return cfg.designs[channel], cfg.region(channel), cfg.plants[channel].x_mean


def random_case(seed: int):
    rng = np.random.default_rng(seed)
    design = random_design(rng, 2, 2, 3)
    region = DetectionRegion(design.plant.delivery.tolist(), 0.1)
    return design, region, design.plant.x_mean


def schedule(k: int) -> float:
    return max(0.1, 3.0 * np.sqrt(0.7 * 0.3 / k))


def grid_points(mu: float, grid: int) -> np.ndarray:
    return np.unique(np.concatenate([np.linspace(0.0, 1.0, grid), [mu]]))


# --------------------------------------------------------------------------- alarm tables


@pytest.mark.parametrize(
    ("mu", "eps", "steps", "burn_in", "sched"),
    [
        (0.7, 0.1, 50, 10, None),
        (0.01, 0.1, 50, 0, None),
        (0.4, 0.05, 200, 20, None),
        (0.7, 0.1, 60, 0, schedule),
    ],
)
def test_channel_polynomial_matches_alarm_probability(mu, eps, steps, burn_in, sched):
    region = DetectionRegion(mu, eps)
    table = RunningMeanMonitor(
        region, burn_in=burn_in, epsilon_schedule=sched
    ).epsilon_table(steps)[:, 0]
    ch = _Channel(mu, table, steps, burn_in, 11)
    ps = np.concatenate([np.random.default_rng(1).uniform(size=15), [0.0, 1.0, mu]])
    ref = [
        alarm_probability(p, region, steps, burn_in=burn_in, epsilon_schedule=sched)[-1] for p in ps
    ]
    np.testing.assert_allclose(ch.alarm_many(ps), ref, rtol=0, atol=1e-14)
    q = ps[:15]
    h = 1e-6
    fd = (ch.alarm_many(q + h) - ch.alarm_many(q - h)) / (2 * h)
    np.testing.assert_allclose(ch.poly.derivative(q), fd, rtol=0, atol=1e-7)


def test_separability_product_of_channels():
    region = DetectionRegion([0.7, 0.3], [0.1, 0.15])
    rng = np.random.default_rng(2)
    for _ in range(5):
        a = rng.uniform(size=2)
        full = alarm_probability(a, region, 40, burn_in=5)[-1]
        parts = [
            alarm_probability(float(a[i]), DetectionRegion(mu, e), 40, burn_in=5)[-1]
            for i, (mu, e) in enumerate([(0.7, 0.1), (0.3, 0.15)])
        ]
        assert full == pytest.approx(1 - (1 - parts[0]) * (1 - parts[1]), abs=1e-14)


# --------------------------------------------------------------------------- grid = brute force


def brute_force_shared(design, protocol, x, region, limit, grid, **kw):
    g = grid_points(float(region.delivery[0]), grid)
    best = None
    for a in g:
        p = alarm_probability(float(a), region, STEPS, **kw)[-1]
        if p <= limit:
            v = design.expected_cost(protocol, x, float(a))
            if best is None or v > best[0]:
                best = (v, float(a))
    return best


@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_grid_search_equals_brute_force_shared(cfg, protocol):
    design, region, x = setup(cfg, "shared")
    res = detection_aware_attack(
        design,
        protocol,
        x,
        region,
        budget=0.85,
        steps=STEPS,
        burn_in=BURN,
        grid=101,
        refine=False,
    )
    v, a = brute_force_shared(design, protocol, x, region, 0.85, 101, burn_in=BURN)
    assert res.delivery == a
    assert res.expected_cost == pytest.approx(v, abs=1e-12)
    assert res.grid_value == pytest.approx(v, abs=1e-12)


def test_grid_search_equals_brute_force_independent():
    design, region, x = random_case(5)
    grid = 21
    kw = {"burn_in": 8}
    gs = [grid_points(float(mu), grid) for mu in region.delivery]
    fa = false_alarm_probability(region, 40, **kw)[-1]
    limit = fa + 0.03
    best = None
    for a0, a1 in itertools.product(*gs):  # full-region alarm, no separability used
        p = alarm_probability([a0, a1], region, 40, **kw)[-1]
        if p <= limit:
            v = design.expected_cost("udp", x, [a0, a1])
            if best is None or v > best[0]:
                best = (v, (a0, a1))
    res = detection_aware_attack(
        design,
        "udp",
        x,
        region,
        budget=0.03,
        relative=True,
        steps=40,
        grid=grid,
        refine=False,
        **kw,
    )
    np.testing.assert_array_equal(res.delivery, best[1])
    assert res.expected_cost == pytest.approx(best[0], abs=1e-12)


@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_refined_shared_matches_fine_brute_force(cfg, protocol):
    design, region, x = setup(cfg, "shared")
    fine = 2001
    res = detection_aware_attack(
        design,
        protocol,
        x,
        region,
        budget=0.05,
        relative=True,
        steps=STEPS,
        burn_in=BURN,
        grid=41,
    )
    g = grid_points(0.7, fine)
    ch = _Channel(0.7, np.full(STEPS, 0.1), STEPS, BURN, 3)
    p = ch.alarm_many(g)
    np.testing.assert_allclose(  # spot check of the table used below
        p[::250],
        [alarm_probability(a, region, STEPS, burn_in=BURN)[-1] for a in g[::250]],
        atol=1e-14,
    )
    J = np.array([design.expected_cost(protocol, x, float(a)) for a in g])
    ok = p <= res.alarm_limit
    vbest = J[ok].max()
    abest = g[ok][np.argmax(J[ok])]
    assert res.expected_cost >= vbest - 1e-12  # at least the fine grid's optimum
    assert res.expected_cost - vbest < 0.05  # and within its resolution (slope * spacing)
    assert abs(res.delivery - abest) <= 1.0 / (fine - 1)
    assert res.grid_value <= res.expected_cost


@pytest.mark.parametrize("seed", [3, 7])
@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_refined_independent_at_least_fine_grid(seed, protocol):
    design, region, x = random_case(seed)
    kw = {"steps": 40, "burn_in": 10, "relative": True, "budget": 0.02}
    res = detection_aware_attack(design, protocol, x, region, grid=51, **kw)
    fine = detection_aware_attack(design, protocol, x, region, grid=401, refine=False, **kw)
    assert res.expected_cost >= fine.expected_cost - 1e-9
    assert res.expected_cost - fine.expected_cost < 0.02
    assert res.grid_value <= res.expected_cost


# --------------------------------------------------------------------------- constraint


@pytest.mark.parametrize("channel", ["shared", "independent"])
@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_constraint_satisfied_exactly(cfg, channel, protocol):
    design, region, x = setup(cfg, channel)
    for budget, relative, kw in [
        (0.85, False, {"burn_in": BURN}),
        (0.02, True, {"burn_in": BURN}),
        (0.1, True, {"epsilon_schedule": schedule}),
    ]:
        res = detection_aware_attack(
            design, protocol, x, region, budget=budget, relative=relative, steps=STEPS, **kw
        )
        p = alarm_probability(res.delivery, region, STEPS, **kw)[-1]
        fa = false_alarm_probability(region, STEPS, **kw)[-1]
        limit = min(1.0, fa + budget) if relative else budget
        assert res.feasible
        assert p == res.alarm_probability
        assert res.false_alarm_probability == fa
        assert p <= limit + ALARM_TOL
        # the attack lowers deliveries to the budget: the constraint binds
        assert limit - p < 1e-9
        assert res.expected_cost == pytest.approx(
            design.expected_cost(protocol, x, res.delivery), abs=1e-12
        )
        assert res.cost_increase == pytest.approx(
            res.expected_cost - design.expected_cost(protocol, x), abs=1e-12
        )
        assert res.alarm_unimodal


def test_relative_zero_budget_keeps_nominal_feasible(cfg):
    design, region, x = setup(cfg, "shared")
    res = detection_aware_attack(
        design, "udp", x, region, budget=0.0, relative=True, steps=STEPS, burn_in=BURN
    )
    assert res.feasible
    assert res.cost_increase >= -1e-12
    assert res.alarm_probability <= res.false_alarm_probability + ALARM_TOL


def test_independent_zero_excess_exploits_quiet_channel(cfg):
    # channel 2 (mu = 0.01) has a false-alarm share; alpha_2 = 0 removes it and frees budget
    design, region, x = setup(cfg, "independent")
    res = detection_aware_attack(
        design, "udp", x, region, budget=0.0, relative=True, steps=STEPS, burn_in=BURN
    )
    assert res.feasible
    assert res.delivery[1] == 0.0
    assert res.delivery[0] < 0.7
    assert res.cost_increase > 0.0


def test_infeasible_budget_returns_least_detectable(cfg):
    design, region, x = setup(cfg, "shared")
    res = detection_aware_attack(
        design, "udp", x, region, budget=0.5, steps=STEPS, burn_in=BURN, grid=201
    )
    assert not res.feasible
    g = grid_points(0.7, 201)
    p = [alarm_probability(a, region, STEPS, burn_in=BURN)[-1] for a in g]
    assert res.delivery == g[int(np.argmin(p))]
    assert res.alarm_probability == pytest.approx(min(p), abs=1e-14)
    assert res.alarm_probability > 0.5
    assert res.slack < 0


def test_test_as_printed_detects_everything(cfg):
    design, region, x = setup(cfg, "shared")
    res = detection_aware_attack(design, "udp", x, region, budget=0.999, steps=STEPS)
    assert not res.feasible
    assert res.alarm_probability == 1.0
    # relative: every attack has zero excess over the certain false alarm
    rel = detection_aware_attack(design, "udp", x, region, budget=0.0, relative=True, steps=20)
    assert rel.feasible
    assert rel.false_alarm_probability == 1.0


# --------------------------------------------------------------------------- trade-off


@pytest.mark.parametrize("channel", ["shared", "independent"])
def test_tradeoff_monotone(cfg, channel):
    design, region, x = setup(cfg, channel)
    budgets = [0.2, 0.0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.15]
    df = detection_tradeoff(
        design, "udp", x, region, budgets, steps=STEPS, burn_in=BURN, relative=True
    )
    assert list(df["budget"]) == budgets  # input order kept
    s = df.sort_values("budget")
    assert np.all(np.diff(s["expected_cost"].to_numpy()) >= -1e-12)
    assert np.all(s["cost_increase"] >= -1e-12)
    assert np.all(s["feasible"])
    assert np.all(s["alarm_probability"] <= s["alarm_limit"] + ALARM_TOL)


def test_tradeoff_random_independent_monotone():
    design, region, x = random_case(11)
    budgets = np.linspace(0.0, 0.1, 6)
    df = detection_tradeoff(design, "tcp", x, region, budgets, steps=30, burn_in=5, relative=True)
    assert np.all(np.diff(df["expected_cost"].to_numpy()) >= -1e-12)


def box_optimum(H, c):
    """Max of a'Ha + c'a over [0, 1]^d by enumerating the faces (small d)."""
    d = len(c)
    best = -np.inf
    for pattern in itertools.product((0.0, 1.0, None), repeat=d):
        free = [i for i in range(d) if pattern[i] is None]
        a = np.array([0.0 if p is None else p for p in pattern])
        if free:
            fixed = [i for i in range(d) if pattern[i] is not None]
            Hff = H[np.ix_(free, free)]
            rhs = -(c[free] + 2 * H[np.ix_(free, fixed)] @ a[fixed])
            try:
                af = np.linalg.solve(2 * Hff, rhs)
            except np.linalg.LinAlgError:
                continue
            if np.any(af < 0) or np.any(af > 1):
                continue
            a[free] = af
        best = max(best, float(a @ H @ a + c @ a))
    return best


@pytest.mark.parametrize("seed", [0, 1, 2, 4])
@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_budget_one_is_box_optimum(seed, protocol):
    design, region, x = random_case(seed)
    res = detection_aware_attack(design, protocol, x, region, budget=1.0, steps=30, burn_in=5)
    q = design.attack_quadratic(protocol, x)
    N, m = design.horizon, design.plant.m
    E = np.kron(np.ones((N, 1)), np.eye(m))
    opt = box_optimum(E.T @ q.H @ E, E.T @ q.c) + q.const
    assert res.feasible
    assert res.expected_cost == pytest.approx(opt, abs=1e-9)


@pytest.mark.parametrize("channel", ["shared", "independent"])
def test_budget_one_paper_system(cfg, channel):
    design, region, x = setup(cfg, channel)
    res = detection_aware_attack(design, "udp", x, region, budget=1.0, steps=STEPS)
    m = design.plant.m
    vertices = [np.array(v) for v in itertools.product((0.0, 1.0), repeat=m)]
    if channel == "shared":
        vertices = [0.0, 1.0]
    best = max(design.expected_cost("udp", x, v) for v in vertices)
    assert res.expected_cost == pytest.approx(best, abs=1e-9)
    assert res.feasible


# --------------------------------------------------------------------------- Monte Carlo


def test_monte_carlo_alarm_probability(cfg):
    design, region, x = setup(cfg, "shared")
    res = detection_aware_attack(
        design, "udp", x, region, budget=0.05, relative=True, steps=STEPS, burn_in=BURN
    )
    R = 4000
    sim = simulate(
        design,
        "udp",
        res.delivery,
        x0=x,
        steps=STEPS,
        realizations=R,
        seed=7,
        monitor=RunningMeanMonitor(region, burn_in=BURN),
    )
    frac = float(np.mean(sim.alarms.first_alarm >= 0))
    p = res.alarm_probability
    half = 2.5758293035489 * np.sqrt(p * (1 - p) / R)
    assert abs(frac - p) <= half


# --------------------------------------------------------------------------- output / errors


def test_to_pandas(cfg):
    design, region, x = setup(cfg, "independent")
    res = detection_aware_attack(
        design, "tcp", x, region, budget=0.02, relative=True, steps=STEPS, burn_in=BURN
    )
    assert isinstance(res, DetectionAwareAttack)
    df = res.to_pandas()
    assert df.shape[0] == 1
    for col in (
        "delivery",
        "expected_cost",
        "cost_increase",
        "alarm_probability",
        "false_alarm_probability",
        "feasible",
        "alarm_limit",
    ):
        assert col in df.columns
    assert df["expected_cost"].iloc[0] == res.expected_cost
    sdesign, sregion, sx = setup(cfg, "shared")
    shared = detection_aware_attack(sdesign, "tcp", sx, sregion, budget=1.0, steps=5)
    assert "delivery" in shared.to_pandas().columns
    assert isinstance(shared.delivery, float)


@pytest.mark.parametrize("budget", [-0.1, 1.5, 2])
def test_budget_outside_unit_interval(cfg, budget):
    design, region, x = setup(cfg, "shared")
    with pytest.raises(ProbabilityError, match="budget"):
        detection_aware_attack(design, "udp", x, region, budget=budget, steps=10)
    with pytest.raises(ProbabilityError, match="budget"):
        detection_tradeoff(design, "udp", x, region, [0.1, budget], steps=10)


def test_argument_errors(cfg):
    design, region, x = setup(cfg, "shared")
    with pytest.raises(InputError, match="budget"):
        detection_aware_attack(design, "udp", x, region, budget="a lot", steps=10)
    with pytest.raises(InputError, match="budget"):
        detection_aware_attack(design, "udp", x, region, budget=True, steps=10)
    with pytest.raises(DimensionError, match="budget"):
        detection_aware_attack(design, "udp", x, region, budget=[0.1, 0.2], steps=10)
    with pytest.raises(InputError, match="region"):
        detection_aware_attack(design, "udp", x, cfg.region("independent"), budget=0.5, steps=10)
    with pytest.raises(InputError, match="region"):
        detection_aware_attack(design, "udp", x, (0.7, 0.1), budget=0.5, steps=10)
    with pytest.raises(InputError, match="centred"):
        detection_aware_attack(design, "udp", x, DetectionRegion(0.6, 0.1), budget=0.5, steps=10)
    with pytest.raises(InputError, match="design"):
        detection_aware_attack("design", "udp", x, region, budget=0.5, steps=10)
    with pytest.raises(InputError, match="steps"):
        detection_aware_attack(design, "udp", x, region, budget=0.5, steps=0)
    with pytest.raises(InputError, match="grid"):
        detection_aware_attack(design, "udp", x, region, budget=0.5, steps=10, grid=1)
    with pytest.raises(InputError, match="budgets"):
        detection_tradeoff(design, "udp", x, region, [], steps=10)
