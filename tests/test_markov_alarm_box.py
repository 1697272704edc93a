"""The alarm probability over boxes of chains (dosctl.attacks.markov.alarm_box).

At a point it is the monitor's own exact probability on the chain; over a box it is below the
exact probability of every chain drawn in the box; and the alarm-budget search it prunes for
certifies an optimum that no chain of a dense grid beats.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import dosctl
from dosctl import (
    Channel,
    GilbertElliott,
    MPCDesign,
    NetworkedPlant,
    expected_closed_loop_cost,
    markov_attack,
)
from dosctl.attacks.markov.alarm_box import AlarmBox
from dosctl.attacks.markov.space import ChainSpace
from dosctl.model.random_systems import draw_design
from dosctl.monitors import CusumMonitor, EWMAMonitor, RunningMeanMonitor, WindowMonitor
from dosctl.monitors.automaton import channel_automaton


def _monitors(links: int) -> list[dosctl.DeliveryMonitor]:
    """Every automaton monitor on a shared channel (one link) or on two."""
    nominal: float | list[float] = 0.7 if links == 1 else [0.7, 0.6]
    region = dosctl.DetectionRegion(nominal, 0.2)
    return [RunningMeanMonitor(region, burn_in=2), WindowMonitor(nominal, 0.3, window=3),
            CusumMonitor(nominal, 1.0, drift=0.1), EWMAMonitor(nominal, 0.25, lam=0.5)]


def _exact(mon: dosctl.DeliveryMonitor, space: ChainSpace, point: np.ndarray,
           steps: int) -> float:
    return float(mon.alarm_probability(space.chain(point), steps, method="exact").values[-1])


def _box(mon: dosctl.DeliveryMonitor, steps: int, dg: np.ndarray, db: np.ndarray) -> AlarmBox:
    autos = [channel_automaton(mon, i, steps) for i in range(mon.dim)]
    assert all(a is not None for a in autos)
    return AlarmBox([a for a in autos if a is not None], dg, db)


def _draw_points(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, links: int,
                 k: int) -> np.ndarray:
    """``k`` chains of the box with ``p, r <= 1`` (rejection)."""
    pts = rng.uniform(lo, hi, size=(20 * k, lo.size))
    q, s = pts[:, :links], pts[:, links:]
    ok = np.all(s * np.maximum(q, 1.0 - q) <= 1.0, axis=1)
    return pts[ok][:k]


@pytest.mark.parametrize("links", [1, 2])
def test_at_a_point_it_is_the_monitors_exact_probability_on_the_chain(links: int) -> None:
    rng = np.random.default_rng(60 + links)
    steps = 9
    for mon in _monitors(links):
        dg, db = rng.uniform(0.8, 1.0, links), rng.uniform(0.0, 0.3, links)
        box = _box(mon, steps, dg, db)
        for _ in range(4):
            q, s = rng.uniform(0.05, 0.95, links), rng.uniform(0.05, 1.0, links)
            pt = np.r_[q, s]
            space = ChainSpace(dg, db, q, q, s, s)
            got = float(box.at(pt[None])[0])
            assert got == pytest.approx(_exact(mon, space, pt, steps), rel=1e-10, abs=1e-13)
            # the box bound of a point is the same number (the lower and upper ends agree)
            assert float(box.lower(pt[None], pt[None])[0]) == pytest.approx(got, rel=1e-10,
                                                                             abs=1e-13)


@pytest.mark.parametrize("links", [1, 2])
def test_over_a_box_it_is_below_every_chain_in_it(links: int) -> None:
    rng = np.random.default_rng(70 + links)
    steps = 10
    for mon in _monitors(links):
        dg, db = np.full(links, 0.95), np.full(links, 0.05)
        box = _box(mon, steps, dg, db)
        for width in (0.3, 0.05, 1e-3):
            c = np.r_[rng.uniform(0.2, 0.8, links), rng.uniform(0.2, 1.0, links)]
            lo, hi = np.clip(c - width / 2, 0.0, 2.0), np.clip(c + width / 2, 0.0, 2.0)
            bound = float(box.lower(lo[None], hi[None])[0])
            pts = _draw_points(rng, lo, hi, links, 25)
            corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
            qs, ss = corners[:, :links], corners[:, links:]
            corners = corners[np.all(ss * np.maximum(qs, 1.0 - qs) <= 1.0, axis=1)]
            space = ChainSpace(dg, db, lo[:links], hi[:links], lo[links:], hi[links:])
            least = min(_exact(mon, space, p, steps) for p in np.vstack([pts, corners]))
            assert bound <= least + 1e-12
            if width == 1e-3:  # the bound closes on the probability as the box shrinks
                assert bound >= least - 0.05


def test_the_budgeted_search_certifies_an_optimum_no_grid_chain_beats() -> None:
    rng = np.random.default_rng(80)
    drawn = draw_design(rng, 2, 2, 2, shared=True, x_cov=True)
    plant = drawn.plant  # on a channel of a rational mean (a CUSUM lattice)
    d = MPCDesign(NetworkedPlant(plant.sys, Channel.shared(0.75, inputs=2), plant.noise_cov,
                                 x_mean=plant.x_mean, x_cov=plant.x_cov),
                  drawn.horizon, drawn.Q, drawn.Omega, drawn.Psi)
    steps, band = 10, (-0.5, 0.9)
    region = dosctl.DetectionRegion.around(d, 0.2)
    for mon in (RunningMeanMonitor(region, burn_in=2),
                CusumMonitor(0.75, 1.5, drift=0.1)):
        beta = float(mon.false_alarm_probability(steps).values[-1]) + 0.15
        res = markov_attack(d, "udp", steps=steps, monitor=mon, probability=beta,
                            correlation=band, tol=1e-4, time_limit=120)
        assert res.certified and res.alarm_probability <= beta
        # a grid of chains (q, s) in the band; the feasible ones' best is within the gap
        best = -np.inf
        for q, lam in itertools.product(np.linspace(0.0, 1.0, 21), np.linspace(*band, 15)):
            s = 1.0 - lam
            if s * max(q, 1.0 - q) > 1.0:
                continue
            chain = GilbertElliott((1.0 - q) * s, q * s, 1.0, 0.0)
            if float(mon.alarm_probability(chain, steps, method="exact").values[-1]) > beta:
                continue
            best = max(best, expected_closed_loop_cost(d, "udp", chain,
                                                       steps=steps).terminal_cost)
        assert np.isfinite(best)
        assert res.upper_bound >= best * (1 - 1e-12)
        assert res.expected_cost >= best - res.gap - 1e-9 * best
