"""The free schedule's bound and the randomised attack (dosctl.attacks.budget.vertex).

References: exact enumeration of every deterministic schedule (the worst silent one, the
worst one, every pair mixed with its best coin), a grid and seeded samples of schedules of
means, and multilinearity itself by second differences of the exact cost and alarm.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

from dosctl import (
    CusumMonitor,
    EWMAMonitor,
    InputError,
    MPCDesign,
    RunningMeanMonitor,
    WindowMonitor,
    budgeted_attack,
    expected_closed_loop_cost,
)
from dosctl.attacks.budget.cost import CostModel
from dosctl.attacks.budget.vertex import automata, mixed_attack, vertex_model, vertex_search
from dosctl.model.protocols import as_protocol
from dosctl.monitors import DeliveryMonitor

from .helpers import random_design_on

FAMILIES = ("running_mean", "window", "cusum", "ewma")


def _design(seed: int, shared: bool, mu: Any) -> MPCDesign:
    return random_design_on(seed, shared, mu)


def _monitor(family: str, mu: Any) -> DeliveryMonitor:
    if family == "running_mean":
        return RunningMeanMonitor(mu, 0.3, burn_in=2)
    if family == "window":
        return WindowMonitor(mu, 0.4, window=3)
    if family == "cusum":
        return CusumMonitor(mu, 1.2, drift=0.1)
    return EWMAMonitor(mu, 0.4, lam=0.5)


def _patterns(steps: int, dim: int) -> np.ndarray:
    """Every deterministic schedule, monitor-shaped ``(2^(steps dim), steps, dim)``."""
    bits = np.array(list(itertools.product((0.0, 1.0), repeat=steps * dim)))
    return bits.reshape(-1, steps, dim)


def _table(design: MPCDesign, z: np.ndarray) -> np.ndarray:
    return np.repeat(z, design.plant.m, axis=1) if design.plant.shared_channel else z


def _enumerate(design: MPCDesign, proto: str, mon: DeliveryMonitor,
               steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Cost (exact, per schedule) and alarm (0/1, the monitor's own computation)."""
    pats = _patterns(steps, mon.dim)
    J = np.array([expected_closed_loop_cost(design, proto, _table(design, z),
                                            steps=steps).terminal_cost for z in pats])
    P = np.array([mon.alarm_probability(z, steps, method="exact").values[-1] for z in pats])
    assert set(np.round(P, 12)) <= {0.0, 1.0}  # a deterministic schedule alarms or not
    return J, P


CASES = [(fam, shared, proto) for fam in FAMILIES for shared, proto in
         ((True, "udp"), (False, "tcp"))]


@pytest.mark.parametrize(("family", "shared", "proto"), CASES)
def test_searches_match_enumeration(family: str, shared: bool, proto: str) -> None:
    mu = 0.7 if shared else [0.7, 0.4]
    steps = 8 if shared else 4
    design = _design(11 + len(family), shared, mu)
    mon = _monitor(family, mu)
    J, P = _enumerate(design, proto, mon, steps)
    silent = P < 0.5
    assert silent.any() and not silent.all()  # the constraint binds
    cost = CostModel(design, as_protocol(proto), None, None, steps)
    model = vertex_model(cost)
    autos = automata(model, mon)
    assert autos is not None
    a = vertex_search(model, autos, tol=1e-9, max_nodes=10**6, time_limit=None)
    b = vertex_search(model, [], tol=1e-9, max_nodes=10**6, time_limit=None)
    assert a.complete and b.complete
    assert a.value == pytest.approx(J[silent].max(), rel=1e-9)
    assert b.value == pytest.approx(J.max(), rel=1e-9)
    assert a.upper_bound >= J[silent].max() - 1e-9
    beta = 0.2
    mix = mixed_attack(cost, mon, beta, tol=1e-9, max_nodes=10**6, time_limit=None)
    assert mix is not None and mix.complete
    # the best coin over every pair of deterministic schedules, by enumeration: mixing a
    # silent one (weight 1 - beta) with any (weight beta) is the best pair
    best_pair = max((1 - beta) * J[silent].max() + beta * J.max(), J[silent].max())
    assert mix.value == pytest.approx(best_pair, rel=1e-9)
    assert mix.upper_bound >= best_pair - 1e-9
    # the components are what they claim: exact alarm of the mixture within the budget
    alarm = sum(w * mon.alarm_probability(z, steps, method="exact").values[-1]
                for w, z in zip(mix.weights, mix.components, strict=True))
    assert alarm <= beta + 1e-12


def _pair_values(J: np.ndarray, P: np.ndarray, beta: float) -> float:
    """The best two-point mixture of deterministic schedules with alarm <= beta (enumeration)."""
    best = -np.inf
    order = np.argsort(-J)
    for i in order[:64]:
        for j in range(J.size):
            # weight t on i and 1 - t on j, t P_i + (1 - t) P_j <= beta, t in [0, 1]
            for t in (0.0, 1.0, beta):
                if t * P[i] + (1 - t) * P[j] <= beta + 1e-12:
                    best = max(best, t * J[i] + (1 - t) * J[j])
    return best


@pytest.mark.parametrize(("shared", "steps"), [(True, 6), (False, 3)])
def test_bound_above_schedules_of_means(shared: bool, steps: int) -> None:
    """The bound is at least every schedule of means within budget (a grid, seeded samples)
    and every pair of deterministic schedules mixed (enumeration)."""
    mu = 0.7 if shared else [0.7, 0.4]
    design = _design(5, shared, mu)
    mon = _monitor("running_mean", mu)
    beta = 0.15
    cost = CostModel(design, as_protocol("udp"), None, None, steps)
    mix = mixed_attack(cost, mon, beta, tol=1e-9, max_nodes=10**6, time_limit=None)
    assert mix is not None and mix.complete
    J, P = _enumerate(design, "udp", mon, steps)
    assert mix.upper_bound >= _pair_values(J, P, beta) - 1e-9
    dim = mon.dim
    grid = np.linspace(0.0, 1.0, 4 if shared else 3)
    cands = [np.array(c).reshape(steps, dim)
             for c in itertools.product(grid, repeat=steps * dim)]
    rng = np.random.default_rng(3)
    cands += list(rng.random((400, steps, dim)) ** rng.uniform(0.2, 3.0, (400, 1, 1)))
    best = -np.inf
    feasible = 0
    for z in cands:
        p = mon.alarm_probability(z, steps, method="exact").values[-1]
        if p <= beta:
            feasible += 1
            c = expected_closed_loop_cost(design, "udp", _table(design, z),
                                          steps=steps).terminal_cost
            best = max(best, c)
            assert c <= mix.upper_bound + 1e-9
    assert feasible > 20
    assert best < mix.upper_bound  # a product of means does not reach the coin here


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("shared", [True, False])
def test_multilinear(family: str, shared: bool) -> None:
    """Cost and alarm are affine in each mean: second differences vanish."""
    mu = 0.7 if shared else [0.7, 0.4]
    steps = 6
    design = _design(2, shared, mu)
    mon = _monitor(family, mu)
    rng = np.random.default_rng(9)
    z = rng.uniform(0.2, 0.8, (steps, mon.dim))
    h = 0.15

    def J(x: np.ndarray) -> float:
        return expected_closed_loop_cost(design, "tcp", _table(design, x),
                                         steps=steps).terminal_cost

    def P(x: np.ndarray) -> float:
        return float(mon.alarm_probability(x, steps, method="exact").values[-1])

    moved = 0
    for k in range(steps):
        for i in range(mon.dim):
            e = np.zeros_like(z)
            e[k, i] = h
            for f in (J, P):
                first = f(z + e) - f(z)
                second = f(z + e) - 2 * f(z) + f(z - e)
                assert abs(second) <= 1e-9 * max(1.0, abs(f(z))), (family, k, i, f.__name__)
                moved += abs(first) > 1e-6
    assert moved > steps  # the functions do depend on the means


def test_budgeted_attack_mixed_family() -> None:
    """The 'mixed' family: certified, exact cost and alarm, above every schedule of means."""
    mu = 0.7
    design = _design(4, True, mu)
    mon = _monitor("cusum", mu)
    steps, beta = 10, 0.1
    r = budgeted_attack(design, "udp", mon, steps=steps, budget=beta,
                        families=("iid", "schedule", "mixed"), schedule_iterations=20)
    rows = r.families.set_index("family")
    assert r.family == "mixed" and bool(rows.loc["mixed", "certified"])
    assert r.weights.sum() == pytest.approx(1.0) and r.components.shape[1:] == (steps, 2)
    cost = sum(w * expected_closed_loop_cost(design, "udp", c, steps=steps).terminal_cost
               for w, c in zip(r.weights, r.components, strict=True))
    assert r.expected_cost == pytest.approx(cost, rel=1e-12)
    alarm = sum(w * mon.alarm_probability(c[:, :1], steps, method="exact").values[-1]
                for w, c in zip(r.weights, r.components, strict=True))
    assert r.alarm_probability == pytest.approx(alarm, abs=1e-12) and alarm <= beta + 1e-12
    assert rows.loc["mixed", "expected_cost"] >= rows.loc["schedule", "expected_cost"]
    assert rows.loc["schedule", "upper_bound"] >= rows.loc["schedule", "expected_cost"]
    assert r.upper_bound == pytest.approx(rows.loc["mixed", "upper_bound"])
    assert np.allclose(r.delivery, np.tensordot(r.weights, r.components, axes=1))


def test_no_silent_schedule_is_an_error_not_a_number() -> None:
    """A monitor that every deterministic schedule alarms: every attack alarms (P = 1)."""
    design = _design(1, True, 0.7)
    mon = RunningMeanMonitor(0.7, 0.01, burn_in=0)  # no running mean of 0/1 stays in the band
    with pytest.raises(InputError, match="no schedule of the families"):
        budgeted_attack(design, "udp", mon, steps=4, budget=0.5, families=("mixed",))
