"""Tests of dosctl.attacks.budgeted: the worst schedule against a monitor under an alarm budget."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dosctl import (
    BudgetedAttack,
    CusumMonitor,
    DetectionRegion,
    EWMAMonitor,
    RunningMeanMonitor,
    WindowMonitor,
    budgeted_attack,
    expected_closed_loop_cost,
    load_system,
    simulate,
)
from dosctl.attacks.budget.alarm import AlarmModel
from dosctl.attacks.budget.cost import CostModel
from dosctl.attacks.budget.schedule import (
    _Alarm,
    _all_ends,
    _coordinate_ends,
    _polish_direct,
    _restore_direct,
    coordinate_polish,
    coordinate_restore,
)
from dosctl.attacks.budget.structured import _nodes, _Polys
from dosctl.errors import DimensionError, InputError, NonFiniteError, ProbabilityError
from dosctl.loop.moments import second_moment_operator
from dosctl.model.protocols import as_protocol

STEPS = 10
BURN = 3


@pytest.fixture(scope="module")
def cfg():
    return load_system()


def monitors(channel: str) -> dict[str, object]:
    """Several monitors of the paper's channel ``channel`` (small enough to be fast)."""
    mu: float | list[float] = 0.7 if channel == "shared" else [0.7, 0.01]
    region = DetectionRegion(mu, 0.1)
    return {
        "running-mean": RunningMeanMonitor(region, burn_in=BURN),
        "window": WindowMonitor(mu, 0.3, window=4),
        "cusum": CusumMonitor(mu, 1.0, drift=0.1),
    }


def exact_alarm(mon, r: BudgetedAttack) -> float:
    return float(mon.alarm_probability(r.schedule, r.steps, method="exact").values[-1])


# --------------------------------------------------------------------------- the cost engine
@pytest.mark.parametrize("channel", ["shared", "independent"])
@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_cost_engine_equals_moments(cfg, channel, protocol):
    design = cfg.designs[channel]
    cm = CostModel(design, as_protocol(protocol), None, None, STEPS)
    dim = 1 if cm.shared else design.plant.m
    rng = np.random.default_rng(3)
    z = rng.uniform(size=(6, STEPS, dim))
    tables = cm.table(z)
    ref = [
        expected_closed_loop_cost(design, protocol, t, steps=STEPS).terminal_cost for t in tables
    ]
    np.testing.assert_allclose(cm.costs(tables), ref, rtol=1e-12, atol=0)
    # constant schedules through the one-step operator, and the operator itself
    c = cm.table(rng.uniform(size=(4, dim)))
    L, _ = cm.operators(c)
    for i in range(4):
        np.testing.assert_allclose(
            L[i], second_moment_operator(design, protocol, c[i]), rtol=0, atol=1e-13
        )
    np.testing.assert_allclose(
        cm.constant_costs(c, STEPS), cm.costs(np.repeat(c[:, None], STEPS, 1)), rtol=1e-11
    )
    # a prefix then the rest equals the whole
    S, pre = cm.prefix(tables[:, :5])
    np.testing.assert_allclose(pre + cm.costs(tables[:, 5:], S), ref, rtol=1e-11)
    # adjoint gradient against central differences of the reference
    v, g = cm.value_and_gradient(z[0])
    assert v == pytest.approx(ref[0], rel=1e-12)
    h = 1e-6
    for k, i in [(0, 0), (5, dim - 1), (STEPS - 1, 0)]:
        zp, zm = z[0].copy(), z[0].copy()
        zp[k, i] += h
        zm[k, i] -= h
        fd = (cm.reference_cost(cm.table(zp)) - cm.reference_cost(cm.table(zm))) / (2 * h)
        assert g[k, i] == pytest.approx(fd, rel=1e-6, abs=1e-8)


@pytest.mark.parametrize("channel", ["shared", "independent"])
def test_chebyshev_interpolants_are_the_functions(cfg, channel):
    """Cost and alarm are polynomials of degree <= n: the interpolants equal them."""
    design = cfg.designs[channel]
    cm = CostModel(design, as_protocol("udp"), None, None, STEPS)
    mon = monitors(channel)["running-mean"]
    am = AlarmModel(mon, STEPS, realizations=10, seed=0, confidence=0.99)
    d = 3
    S, pre = cm.prefix(np.zeros((1, d, design.plant.m)))
    poly = _Polys(cm, am, d, S[0], float(pre[0]))
    rng = np.random.default_rng(0)
    for c in rng.uniform(size=(5, mon.dim)):
        z = np.vstack([np.zeros((d, mon.dim)), np.tile(c, (STEPS - d, 1))])
        J, dJ, P, _ = poly.evaluate(c[None])
        assert J[0] == pytest.approx(cm.reference_cost(cm.table(z)), rel=1e-11)
        exact = mon.alarm_probability(z, STEPS, method="exact").values[-1]
        assert P[0] == pytest.approx(exact, abs=1e-12)
        # the derivative polynomial against a central difference of the reference
        h = 1e-6
        e = np.zeros(mon.dim)
        e[0] = h
        zp = z.copy()
        zm = z.copy()
        zp[d:] += e
        zm[d:] -= e
        fd = (cm.reference_cost(cm.table(zp)) - cm.reference_cost(cm.table(zm))) / (2 * h)
        assert dJ[0, 0] == pytest.approx(fd, rel=1e-5)
    # the curvature bound dominates the second difference found on a fine line
    x = np.linspace(0.0, 1.0, 2001)
    pts = np.tile(rng.uniform(size=mon.dim), (x.size, 1))
    pts[:, 0] = x
    J = poly.evaluate(pts)[0]
    second = np.abs(np.diff(J, 2)) / (x[1] - x[0]) ** 2
    assert second.max() <= poly.MJ[0, 0]
    assert _nodes(4).min() > 0.0 and _nodes(4).max() < 1.0


@pytest.mark.parametrize("channel", ["shared", "independent"])
def test_cost_and_alarm_are_affine_in_one_mean(cfg, channel):
    """What the coordinate moves rely on; and they keep (or restore) the budget."""
    design = cfg.designs[channel]
    cm = CostModel(design, as_protocol("tcp"), None, None, STEPS)
    rng = np.random.default_rng(5)
    restored = 0
    for name, mon in monitors(channel).items():
        am = AlarmModel(mon, STEPS, realizations=10, seed=0, confidence=0.99)
        z = rng.uniform(size=(STEPS, mon.dim))
        k, i = int(rng.integers(STEPS)), int(rng.integers(mon.dim))
        vals = []
        for v in (0.0, 0.3, 1.0):
            zz = z.copy()
            zz[k, i] = v
            vals.append((cm.reference_cost(cm.table(zz)), am.value(zz)))
        (J0, P0), (Jm, Pm), (J1, P1) = vals
        assert Jm == pytest.approx(0.7 * J0 + 0.3 * J1, rel=1e-12), name
        assert Pm == pytest.approx(0.7 * P0 + 0.3 * P1, abs=1e-13), name
        # restore from beyond the budget, then polish: inside the budget, cost not lowered
        budget = 0.8 * am.value(z)
        assert am.value(z) > budget
        zr = coordinate_restore(cm, am, budget, z, 4 * STEPS)
        if zr is None:  # allowed (the caller falls back to the segment), but not always
            continue
        restored += 1
        assert am.value(zr) <= budget
        zp = coordinate_polish(cm, am, budget, zr, 3)
        assert am.value(zp) <= budget
        assert cm.cost(cm.table(zp)) >= cm.cost(cm.table(zr)) - 1e-12
    assert restored >= 1


@pytest.mark.parametrize("channel", ["shared", "independent"])
def test_gradient_moves_equal_the_direct_moves(cfg, channel):
    """The coordinate ends from one gradient pass equal two propagations per coordinate;
    restore and polish from gradients give the direct versions' schedules; the constraint
    gradient of SLSQP equals its finite-difference version."""
    design = cfg.designs[channel]
    cm = CostModel(design, as_protocol("udp"), None, None, STEPS)
    rng = np.random.default_rng(8)
    for name, mon in monitors(channel).items():
        am = AlarmModel(mon, STEPS, realizations=10, seed=0, confidence=0.99)
        z = rng.uniform(size=(STEPS, mon.dim))
        ends = _all_ends(cm, am, z)
        assert ends is not None, name
        surv = np.array([1.0 - am.channel(i, z[:, i]) for i in range(mon.dim)])
        assert ends[5] == pytest.approx(float(np.prod(surv)), abs=1e-14)
        for k in range(STEPS):
            for i in range(mon.dim):
                direct = _coordinate_ends(cm, am, z, surv, k, i)
                got = [float(e[k, i]) for e in ends[:4]]
                np.testing.assert_allclose(got, direct, rtol=1e-11, atol=1e-13)
        budget = 0.8 * am.value(z)
        zr = coordinate_restore(cm, am, budget, z, 4 * STEPS)
        ref = _restore_direct(cm, am, budget, z, 4 * STEPS)
        if ref is not None:  # the gradient moves restore whenever the direct ones do
            assert zr is not None, name
        if zr is not None:
            assert am.value(zr) <= budget
            zp, zq = coordinate_polish(cm, am, budget, zr, 3), _polish_direct(cm, am, budget, zr, 3)
            assert am.value(zp) <= budget
            assert cm.cost(cm.table(zp)) == pytest.approx(cm.cost(cm.table(zq)), rel=1e-9), name
        # SLSQP's constraint: exact gradient against the finite-difference fallback
        P = _Alarm(am, STEPS)
        v, g = P(z.ravel())
        assert v == pytest.approx(am.value(z), abs=1e-14)
        S = [1.0 - am.channel(i, z[:, i]) for i in range(mon.dim)]
        fd = np.stack([P._fd(i, z[:, i].copy(), S[i]) for i in range(mon.dim)], 1)
        others = np.array([np.prod(np.delete(S, i)) for i in range(mon.dim)])
        np.testing.assert_allclose(g, (-fd * others).ravel(), atol=1e-6)


# --------------------------------------------------------------------------- the budget
@pytest.mark.parametrize("channel", ["shared", "independent"])
@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_never_exceeds_budget_exact(cfg, channel, protocol):
    design = cfg.designs[channel]
    for name, mon in monitors(channel).items():
        fa = float(mon.false_alarm_probability(STEPS).values[-1])
        budgets = {
            "running-mean": (0.0, min(1.0, fa + 0.02)),
            "window": (0.5 * fa,),
            "cusum": (min(1.0, fa + 0.02),),
        }[name]
        for budget in budgets:
            try:
                r = budgeted_attack(
                    design, protocol, mon, steps=STEPS, budget=budget,
                    families=("iid", "front-loaded"),
                )
            except InputError as exc:  # only when nothing meets the budget
                assert "no schedule" in str(exc)
                assert budget < fa  # above the false alarm the nominal-like means meet it
                continue
            assert r.alarm_method == "exact"
            assert r.budget == budget  # a given budget is never replaced
            p = exact_alarm(mon, r)
            assert p == r.alarm_probability
            assert p <= budget, (name, budget, p)
            assert set(r.families["family"]) == {"iid", "front-loaded"}
            assert (r.families["alarm_probability"].dropna() <= budget).all()


def test_never_exceeds_budget_schedule_and_monte_carlo(cfg):
    design = cfg.designs["independent"]
    region = cfg.region("independent")
    mon = RunningMeanMonitor(region, burn_in=BURN)
    steps = 8
    r = budgeted_attack(
        design, "udp", mon, steps=steps, region=region, random_starts=1,
        schedule_iterations=10,
    )
    assert r.budget_source == "iid boundary attack"
    assert exact_alarm(mon, r) <= r.budget
    rows = r.families.set_index("family")
    # the schedule family starts from the structured optima: never below them
    assert rows.loc["schedule", "expected_cost"] >= rows.loc["front-loaded", "expected_cost"]
    assert rows.loc["front-loaded", "expected_cost"] >= rows.loc["iid", "expected_cost"] - 1e-12
    # the free schedule is bounded by the randomised attack, far above it here
    assert not r.certified and r.upper_bound >= r.expected_cost
    assert r.gap == pytest.approx(r.upper_bound - r.expected_cost)
    mc = r.verify(realizations=4000, seed=1)
    assert mc.method == "monte_carlo"
    exact = mon.alarm_probability(r.schedule, steps, method="exact").values
    assert mc.contains(exact)


@pytest.mark.parametrize("channel", ["shared", "independent"])
@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_schedule_family_never_exceeds_budget(cfg, channel, protocol):
    """Every family, several monitors: exact check, and Monte Carlo covers the exact values."""
    design = cfg.designs[channel]
    steps = 8
    for i, mon in enumerate(monitors(channel).values()):
        fa = float(mon.false_alarm_probability(steps).values[-1])
        budget = min(1.0, fa + 0.05)
        r = budgeted_attack(
            design, protocol, mon, steps=steps, budget=budget, random_starts=1,
            schedule_iterations=8, seed=i,
        )
        exact = mon.alarm_probability(r.schedule, steps, method="exact").values
        assert exact[-1] <= budget
        assert (r.families["alarm_probability"] <= budget).all()
        assert r.verify(realizations=2000, seed=11 + i).contains(exact)


def test_monte_carlo_monitor_uses_the_upper_end(cfg):
    design = cfg.designs["shared"]
    mon = EWMAMonitor(0.7, 0.4, lam=0.3, max_states=4)  # too many states: Monte Carlo
    assert not mon.exact_available(STEPS)
    r = budgeted_attack(
        design, "udp", mon, steps=STEPS, budget=0.5, families=("iid", "schedule"),
        realizations=2000,
    )
    assert r.alarm_method == "monte_carlo"
    assert r.alarm_interval[1] <= 0.5
    assert not r.certified
    # the same seed gives the same interval; an independent seed covers it
    again = mon.alarm_probability(r.schedule, STEPS, realizations=2000, seed=0).ci_high[-1]
    assert again == r.alarm_interval[1]
    other = r.verify(realizations=2000, seed=7)
    assert other.ci_low[-1] <= r.alarm_interval[1]


def test_monte_carlo_monitor_finds_the_feasible_band(cfg):
    """Independent channels, a two-sided Monte Carlo monitor and a small budget.

    The costliest points of a fine grid all alarm, and so do the cheapest ones (delivering
    more than nominal): the feasible schedules are a band of the cost order.  The search must
    still find one (the nominal means meet the budget) and return something costlier than
    nominal that meets it, and the answer must move with the budget.
    """
    design = cfg.designs["independent"]
    got = []
    for lam, budget in ((0.3, 0.03), (0.3, 0.12)):
        mon = EWMAMonitor([0.7, 0.01], 0.55, lam=lam, max_states=4)
        assert not mon.exact_available(STEPS)
        nominal = mon.alarm_probability(mon.nominal, STEPS, realizations=2000, seed=0)
        assert nominal.ci_high[-1] <= budget
        r = budgeted_attack(design, "udp", mon, steps=STEPS, budget=budget,
                            families=("iid",), realizations=2000)
        assert r.alarm_interval[1] <= budget
        assert r.expected_cost >= r.nominal_cost
        got.append(r.expected_cost)
    assert got[0] != got[1]


# --------------------------------------------------------------------------- optimality
def test_iid_against_brute_force(cfg):
    design = cfg.designs["independent"]
    steps = 12
    mon = RunningMeanMonitor(DetectionRegion([0.7, 0.01], 0.1), burn_in=3)
    budget = float(mon.false_alarm_probability(steps).values[-1]) + 0.05
    r = budgeted_attack(design, "udp", mon, steps=steps, budget=budget, families=("iid",))
    assert r.certified
    g = np.linspace(0.0, 1.0, 41)
    best = -np.inf
    for a, b in itertools.product(g, g):
        z = np.tile([a, b], (steps, 1))
        if mon.alarm_probability(z, steps).values[-1] <= budget:
            best = max(best, expected_closed_loop_cost(design, "udp", z, steps=steps).terminal_cost)
    assert r.expected_cost >= best - 1e-12
    assert r.upper_bound is not None and r.upper_bound >= r.expected_cost
    assert r.upper_bound - r.expected_cost <= 1e-4 * abs(r.nominal_cost)


def test_budget_one_is_the_unconstrained_optimum(cfg):
    """The cost is affine in each step's mean, so the free optimum is a vertex: enumerate."""
    design = cfg.designs["shared"]
    steps = 8
    mon = RunningMeanMonitor(0.7, 0.1, burn_in=2)
    for protocol in ("udp", "tcp"):
        r = budgeted_attack(
            design, protocol, mon, steps=steps, budget=1.0, random_starts=0,
            schedule_iterations=30,
        )
        best = max(
            expected_closed_loop_cost(design, protocol, np.array(v, float), steps=steps)
            .terminal_cost
            for v in itertools.product([0.0, 1.0], repeat=steps)
        )
        assert r.expected_cost == pytest.approx(best, rel=1e-10)


# --------------------------------------------------------------------------- cost check
def test_cost_matches_monte_carlo(cfg):
    design = cfg.designs["shared"]
    mon = RunningMeanMonitor(0.7, 0.1, burn_in=BURN)
    budget = float(mon.false_alarm_probability(STEPS).values[-1]) + 0.05
    r = budgeted_attack(design, "udp", mon, steps=STEPS, budget=budget,
                        families=("front-loaded",))
    sim = simulate(design, "udp", r.delivery, steps=STEPS, realizations=4000, seed=3)
    lo, hi = sim.terminal_cost_ci(0.99)
    assert lo <= r.expected_cost <= hi
    assert r.expected_cost == pytest.approx(
        expected_closed_loop_cost(design, "udp", r.delivery, steps=STEPS).terminal_cost,
        rel=1e-12,
    )


# --------------------------------------------------------------------------- bad input
def test_bad_input(cfg):
    design = cfg.designs["independent"]
    mon = RunningMeanMonitor([0.7, 0.01], 0.1)
    with pytest.raises(DimensionError, match="monitor"):
        budgeted_attack(design, "udp", RunningMeanMonitor(0.7, 0.1), steps=5, budget=0.5)
    with pytest.raises(DimensionError, match="monitor"):
        budgeted_attack(design, "udp", RunningMeanMonitor([0.7, 0.1, 0.2], 0.1), steps=5,
                        budget=0.5)
    for b in (-0.1, 1.5):
        with pytest.raises(ProbabilityError, match="budget"):
            budgeted_attack(design, "udp", mon, steps=5, budget=b)
    with pytest.raises(NonFiniteError, match="budget"):  # NaN: NonFiniteError everywhere
        budgeted_attack(design, "udp", mon, steps=5, budget=float("nan"))
    with pytest.raises(InputError, match="budget"):
        budgeted_attack(design, "udp", mon, steps=5, budget=True)
    with pytest.raises(InputError, match="steps"):
        budgeted_attack(design, "udp", mon, steps=0, budget=0.5)
    with pytest.raises(InputError, match="family"):
        budgeted_attack(design, "udp", mon, steps=5, budget=0.5, families=("greedy",))
    with pytest.raises(InputError, match="families"):
        budgeted_attack(design, "udp", mon, steps=5, budget=0.5, families=())
    with pytest.raises(InputError, match="region"):
        budgeted_attack(design, "udp", mon, steps=5)
    with pytest.raises(InputError, match="monitor"):
        budgeted_attack(design, "udp", "running-mean", steps=5, budget=0.5)


class _AffineCost:
    """A cost ``sum_k w_k (1 - z_k)`` of one channel: the attacker gains by dropping."""

    def __init__(self, w: list[float]) -> None:
        self.w = np.asarray(w, dtype=float)
        self.steps = self.w.size

    def table(self, z: np.ndarray) -> np.ndarray:
        return np.asarray(z, dtype=float)

    def costs(self, tab: np.ndarray) -> np.ndarray:
        return ((1.0 - tab.reshape(-1, self.steps)) @ self.w).astype(float)

    def cost(self, tab: np.ndarray) -> float:
        return float(self.costs(tab)[0])

    def value_and_gradient(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        return self.cost(z), -self.w.reshape(z.shape)


class _AffineAlarm:
    """Survival ``1 - sum_k c_k (1 - z_k)`` of one channel (affine in each mean, exact slope)."""

    def __init__(self, c: list[float]) -> None:
        self.c = np.asarray(c, dtype=float)

    def channel(self, i: int, p: np.ndarray) -> float:
        return float(self.c @ (1.0 - np.asarray(p, dtype=float)))

    def survival_gradient(self, i: int, p: np.ndarray) -> tuple[float, np.ndarray]:
        return 1.0 - self.channel(i, p), self.c.copy()

    def value(self, z: np.ndarray) -> float:
        return self.channel(0, z[:, 0])


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize(
    ("slopes", "budget", "expected"),
    [
        # one coordinate reaches the budget (0.3 + 0.5 * 0.8 = 0.7); the denormal slope's
        # quotient overflowed
        ([0.5, 1e-320, 0.2], 0.3, [0.8, 0.0, 0.0]),
        # none reaches it: the best survival gain per cost lost first (5 < 15, the denormal
        # gain's ratio beyond every float), then the last coordinate to the budget
        ([0.2, 1e-320, 0.2], 0.1, [1.0, 0.0, 0.5]),
    ],
)
def test_restore_with_a_denormal_survival_slope_warns_not(slopes, budget, expected):
    # issue 21: `dosctl defend` leaked "RuntimeWarning: overflow encountered in divide" from
    # coordinate_restore: every coordinate's quotient was formed, also where a survival slope
    # of a denormal size makes it overflow (and where it is not used)
    cost, alarm = _AffineCost([1.0, 2.0, 3.0]), _AffineAlarm(slopes)
    z = np.zeros((3, 1))
    got = coordinate_restore(cost, alarm, budget, z, 5)  # type: ignore[arg-type]
    assert got is not None
    np.testing.assert_allclose(got[:, 0], expected, atol=1e-9)  # the moves worked out by hand
    assert alarm.value(got) <= budget
    # the direct moves (two propagations per coordinate) choose the same coordinates; they
    # may stop 1e-13 short where rounding leaves the survival just under the floor
    ref = _restore_direct(cost, alarm, budget, z, 5)  # type: ignore[arg-type]
    if ref is not None:
        np.testing.assert_allclose(got, ref, atol=1e-9)


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_schedule_family_on_the_paper_channels_warns_not(cfg):
    # the free-schedule search against the monitors of the paper's channels (the independent
    # pair has a channel at 0.01, whose survival slopes are tiny), with warnings as errors
    for channel in ("shared", "independent"):
        region = cfg.region(channel)
        for name, mon in monitors(channel).items():
            # the budget: the monitor's catch probability of the paper's boundary IID attack
            r = budgeted_attack(cfg.designs[channel], "udp", mon, steps=STEPS, region=region,
                                families=("schedule",), seed=1)
            assert r.alarm_probability <= r.budget + 1e-12, (channel, name)
