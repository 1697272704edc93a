"""Tests of :func:`dosctl.simulate` on a randomised attack (a coin at the start, issue 25).

An attack result with several ``components`` runs as the mixture: each realisation draws its
component once, with probabilities ``weights``, from a child of the run's generator.  Checked
against the exact mixture cost and alarm (``sum_i w_i`` of each schedule's exact values), a
binomial interval on the draws, and realisation by realisation against the plain runs of the
components with the same seed (the run's own random numbers do not move).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pytest
from scipy import stats

from dosctl import CusumMonitor, MPCDesign, budgeted_attack, expected_closed_loop_cost
from dosctl.errors import DimensionError, InputError, NonFiniteError, ProbabilityError
from dosctl.loop.closedloop import Simulation, _simulate_loop, simulate
from dosctl.model.protocols import Protocol, as_protocol

from .helpers import random_design_on

Z99 = 2.5758  # two-sided 99% normal quantile


@dataclass(frozen=True)
class HandMixture:
    """A randomised attack built by hand: the attributes :func:`simulate` reads of a result."""

    delivery: np.ndarray
    weights: np.ndarray
    components: np.ndarray
    protocol: Protocol
    expected_cost: float = float("nan")
    certified: bool = False


def _design(seed: int, shared: bool, mu: float | None = None) -> MPCDesign:
    return random_design_on(seed, shared, mu)


def _hand(design: MPCDesign, proto: str, weights: Any, steps: int, seed: int) -> HandMixture:
    """Components of random means in (0.05, 0.95) (equal columns on a shared channel)."""
    rng = np.random.default_rng(seed)
    m = design.plant.m
    w = np.asarray(weights, dtype=float)
    width = 1 if design.plant.shared_channel else m
    comps = np.repeat(rng.uniform(0.05, 0.95, (w.size, steps, width)), m // width, axis=2)
    return HandMixture(delivery=np.tensordot(w, comps, axes=1), weights=w, components=comps,
                       protocol=as_protocol(proto))


def _exact_mixture_cost(design: MPCDesign, proto: str, attack: Any, steps: int) -> float:
    return float(sum(w * expected_closed_loop_cost(design, proto, c, steps=steps).terminal_cost
                     for w, c in zip(attack.weights, attack.components, strict=True)))


def _check_draws(sim: Simulation, weights: np.ndarray, components: np.ndarray) -> None:
    """Each component's count within its two-sided 99.9% binomial interval; means match."""
    assert sim.component is not None and sim.component.shape == (sim.realizations,)
    R = sim.realizations
    counts = np.bincount(sim.component, minlength=weights.size)
    assert counts.size == weights.size  # no draw outside 0..k-1
    for c, w in zip(counts, weights, strict=True):
        lo, hi = stats.binom.ppf([0.0005, 0.9995], R, w)
        assert lo <= c <= hi, (c, R * w)
    assert np.array_equal(sim.means, components[sim.component])


def _assert_same_run(a: Simulation, b: Simulation) -> None:
    for name in ("states", "inputs", "delivered", "means", "stage_cost", "cumulative_cost"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


# --------------------------------------------------------------------------- Monte Carlo
def test_budgeted_mixed_attack_cost_alarm_and_draws() -> None:
    """The 'mixed' family of budgeted_attack: mean cost, alarm rate and coin as computed."""
    mu, steps, beta = 0.7, 10, 0.1
    design = _design(4, True, mu)
    mon = CusumMonitor(mu, 1.2, drift=0.1)
    r = budgeted_attack(design, "udp", mon, steps=steps, budget=beta, families=("mixed",))
    assert r.family == "mixed" and r.weights.size > 1 and np.all(r.weights > 0.01)
    exact = _exact_mixture_cost(design, "udp", r, steps)
    assert exact == pytest.approx(r.expected_cost, rel=1e-9)
    sim = simulate(design, "udp", r, steps=steps, realizations=4000, seed=11, monitor=mon)
    lo, hi = sim.terminal_cost_ci(0.99)
    assert lo <= exact <= hi, (lo, exact, hi)
    _check_draws(sim, r.weights, r.components)
    assert sim.alarms is not None and sim.alarms.exact is None  # the means are not fixed
    a_lo, a_hi = sim.alarms.rate_ci(0.999)
    assert a_lo <= r.alarm_probability <= a_hi, (a_lo, r.alarm_probability, a_hi)


def test_mixture_is_not_its_marginal_means() -> None:
    """All delivered or all dropped, a fair coin: not the run of the marginal means 1/2."""
    steps, R = 8, 3000
    design = _design(8, True)  # open loop unstable: dropping everything costs
    comps = np.stack([np.ones((steps, 2)), np.zeros((steps, 2))])
    w = np.array([0.5, 0.5])
    attack = HandMixture(delivery=np.tensordot(w, comps, axes=1), weights=w, components=comps,
                         protocol=as_protocol("udp"))
    sim = simulate(design, "udp", attack, steps=steps, realizations=R, seed=1)
    lo, hi = sim.terminal_cost_ci(0.99)
    exact = _exact_mixture_cost(design, "udp", attack, steps)
    marginal = expected_closed_loop_cost(design, "udp", attack.delivery,
                                         steps=steps).terminal_cost
    assert lo <= exact <= hi, (lo, exact, hi)
    assert not lo <= marginal <= hi, (lo, marginal, hi)  # the test tells the two apart
    _check_draws(sim, w, comps)
    # a realisation delivers always or never
    assert np.array_equal(sim.delivered.all(axis=(1, 2)), sim.component == 0)
    assert not sim.delivered[sim.component == 1].any()


@pytest.mark.parametrize(("shared", "proto"), [(False, "tcp"), (True, "udp")])
def test_hand_mixture_cost_within_ci_and_reference_loop(shared: bool, proto: str) -> None:
    """Three random (not 0/1) schedules; and the per-realisation loop gives the same run."""
    steps, R = 8, 3000
    design = _design(7 if shared else 8, shared)
    w = np.array([0.5, 0.2, 0.3])
    attack = _hand(design, proto, w, steps, seed=3)
    sim = simulate(design, proto, attack, steps=steps, realizations=R, seed=5)
    lo, hi = sim.terminal_cost_ci(0.99)
    exact = _exact_mixture_cost(design, proto, attack, steps)
    assert lo <= exact <= hi, (lo, exact, hi)
    _check_draws(sim, w, attack.components)
    ref = _simulate_loop(design, proto, attack, steps=steps, realizations=40, seed=5)
    vec = simulate(design, proto, attack, steps=steps, realizations=40, seed=5)
    assert ref.component is not None and vec.component is not None
    assert np.array_equal(ref.component, vec.component)
    assert np.array_equal(ref.delivered, vec.delivered)
    assert np.array_equal(ref.means, vec.means)
    assert np.allclose(ref.states, vec.states, rtol=1e-12, atol=1e-12)
    assert np.allclose(ref.cumulative_cost, vec.cumulative_cost, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- randomness
@pytest.mark.parametrize("shared", [False, True])
def test_each_realisation_is_the_run_of_its_component(shared: bool) -> None:
    """The coin does not draw from the run's generator: realisation r of the mixture is
    realisation r of the plain run of its component, with the same seed (x0 drawn too)."""
    steps, R = 6, 60
    design = _design(2, shared)
    attack = _hand(design, "tcp", [0.3, 0.7], steps, seed=1)
    sim = simulate(design, "tcp", attack, steps=steps, realizations=R, seed=9)
    assert sim.component is not None and 0 < sim.component.sum() < R  # both drawn
    for i, comp in enumerate(attack.components):
        plain = simulate(design, "tcp", comp, steps=steps, realizations=R, seed=9)
        rows = sim.component == i
        assert np.array_equal(sim.delivered[rows], plain.delivered[rows])
        assert np.allclose(sim.states[rows], plain.states[rows], rtol=1e-12, atol=0.0)
        assert np.allclose(sim.stage_cost[rows], plain.stage_cost[rows], rtol=1e-12, atol=0.0)
    # two equal components: the whole run is the plain run
    same = replace(attack, components=attack.components[[0, 0]])
    _assert_same_run(simulate(design, "tcp", same, steps=steps, realizations=R, seed=9),
                     simulate(design, "tcp", attack.components[0], steps=steps,
                              realizations=R, seed=9))


def test_same_seed_same_numbers_other_seed_other_draw() -> None:
    steps, R = 5, 200
    design = _design(3, False)
    attack = _hand(design, "udp", [0.5, 0.5], steps, seed=2)
    a = simulate(design, "udp", attack, steps=steps, realizations=R, seed=4)
    b = simulate(design, "udp", attack, steps=steps, realizations=R, seed=4)
    c = simulate(design, "udp", attack, steps=steps, realizations=R, seed=5)
    _assert_same_run(a, b)
    assert a.component is not None and b.component is not None and c.component is not None
    assert np.array_equal(a.component, b.component)
    assert not np.array_equal(a.component, c.component)
    # a fresh Generator of the same seed is the same run: the child is SeedSequence(4, (0,))
    g = np.random.default_rng(4)
    d = simulate(design, "udp", attack, steps=steps, realizations=R, seed=g)
    _assert_same_run(a, d)
    assert d.component is not None and np.array_equal(a.component, d.component)
    child = np.random.default_rng(np.random.SeedSequence(4, spawn_key=(0,))).random(R)
    assert np.array_equal(d.component, (child >= 0.5).astype(int))
    # the Generator's stream moved exactly as under a plain run; its next run draws anew
    h = np.random.default_rng(4)
    simulate(design, "udp", attack.components[0], steps=steps, realizations=R, seed=h)
    assert g.random() == h.random()
    e = simulate(design, "udp", attack, steps=steps, realizations=R, seed=g)
    assert e.component is not None and not np.array_equal(e.component, a.component)


def test_generator_that_cannot_spawn_is_refused() -> None:
    design = _design(3, False)
    attack = _hand(design, "udp", [0.5, 0.5], 4, seed=2)
    bits = np.random.MT19937()
    bits._legacy_seeding(3)
    with pytest.raises(InputError, match="seed must be"):
        simulate(design, "udp", attack, steps=4, realizations=5, seed=np.random.Generator(bits))


# --------------------------------------------------------------------------- one component
def test_single_component_result_runs_as_its_delivery() -> None:
    """A schedule of means (weights [1]) is bit-identical to the run of its delivery array."""
    mu, steps = 0.7, 10
    design = _design(4, True, mu)
    mon = CusumMonitor(mu, 1.2, drift=0.1)
    r = budgeted_attack(design, "udp", mon, steps=steps, budget=0.1,
                        families=("iid", "schedule"), schedule_iterations=20)
    assert r.weights.tolist() == [1.0] and r.components.shape == (1, steps, 2)
    a = simulate(design, "udp", r, steps=steps, realizations=50, seed=3, monitor=mon)
    b = simulate(design, "udp", r.delivery, steps=steps, realizations=50, seed=3, monitor=mon)
    _assert_same_run(a, b)
    assert a.component is None and b.component is None
    assert a.alarms is not None and b.alarms is not None and a.alarms.exact is not None
    assert np.array_equal(a.alarms.alarm, b.alarms.alarm)
    assert b.alarms.exact is not None
    assert np.array_equal(a.alarms.exact.values, b.alarms.exact.values)
    assert "component" not in a.to_pandas().columns


def test_to_pandas_reports_the_component() -> None:
    design = _design(3, False)
    attack = _hand(design, "tcp", [0.4, 0.6], 3, seed=2)
    sim = simulate(design, "tcp", attack, steps=3, realizations=4, seed=0)
    df = sim.to_pandas()
    assert sim.component is not None
    assert np.array_equal(df.groupby("realization")["component"].first().to_numpy(),
                          sim.component)


# --------------------------------------------------------------------------- bad input
BAD = [
    ("weights", [0.5, 0.6], ProbabilityError, "sum to 1"),
    ("weights", [1.2, -0.2], ProbabilityError, r"\[0, 1\]"),
    ("weights", [[0.5, 0.5]], DimensionError, "vector"),
    ("weights", [0.2, 0.3, 0.5], DimensionError, r"shape \(3, 4, 2\)"),
    ("weights", [np.nan, 0.5], NonFiniteError, "finite"),
    ("components", "steps", InputError, "must cover the run"),
    ("components", "width", DimensionError, r"shape \(2, 4, 2\)"),
    ("components", "2d", DimensionError, r"shape \(2, 4, 2\)"),
    ("components", "range", ProbabilityError, r"\[0, 1\]"),
    ("components", "columns", InputError, "shared channel"),
]


@pytest.mark.parametrize(("field", "value", "error", "match"), BAD)
def test_bad_weights_or_components(field: str, value: Any, error: type, match: str) -> None:
    steps = 4
    shared = value == "columns"
    design = _design(3, shared)
    attack = _hand(design, "udp", [0.5, 0.5], steps, seed=2)
    comps = attack.components
    if field == "weights":
        attack = replace(attack, weights=np.asarray(value, dtype=float))
    else:
        bad = {"steps": comps[:, :3], "width": comps[:, :, :1], "2d": comps[0],
               "range": comps + 1.0,
               "columns": comps + np.array([0.0, 0.01])}[value]
        attack = replace(attack, components=bad)
    with pytest.raises(error, match=match) as info:
        simulate(design, "udp", attack, steps=steps, realizations=3, seed=0)
    assert "attack" in str(info.value)
