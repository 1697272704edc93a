"""Tests of dosctl.attacks.nonstationary: certified non-stationary attacks (Section VI)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

import dosctl
from dosctl import DetectionRegion, load_system
from dosctl.attacks.nonstationary import nonstationary_attack
from dosctl.attacks.policy import NonStationaryPolicy
from dosctl.boxqp import enumerate_box_qp
from dosctl.errors import DimensionError, InputError

from .helpers import random_design


def _region_for(design: Any, eps: float) -> DetectionRegion:
    return DetectionRegion(design.plant.channel_delivery, eps)


def _brute_force_independent(design: Any, protocol: str, x: Any, region: Any) -> float:
    """Max of the design's expected cost over every vertex schedule (reference)."""
    N, m = design.horizon, design.plant.m
    lo, hi = region.bounds
    best = -np.inf
    for bits in itertools.product((0, 1), repeat=N * m):
        b = np.array(bits, dtype=float).reshape(N, m)
        sched = lo + (hi - lo) * b
        best = max(best, design.expected_cost(protocol, x, attack=sched))
    return float(best)


@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_independent_equals_enumeration(protocol: str) -> None:
    rng = np.random.default_rng(0 if protocol == "udp" else 1)
    for _ in range(6):
        N = int(rng.integers(2, 5))
        design = random_design(rng, n=2, m=2, N=N)
        region = _region_for(design, float(rng.uniform(0.05, 0.3)))
        x = rng.normal(size=2)
        att = nonstationary_attack(design, protocol, x, region)
        ref = _brute_force_independent(design, protocol, x, region)
        assert att.certified
        assert att.expected_cost == pytest.approx(ref, rel=1e-6, abs=1e-8)
        assert att.expected_cost == pytest.approx(
            design.expected_cost(protocol, x, attack=att.delivery), rel=1e-10, abs=1e-10
        )
        lo, hi = region.bounds
        assert np.all(att.delivery >= lo - 1e-15) and np.all(att.delivery <= hi + 1e-15)
        assert att.value >= att.iid_value - 1e-12
        assert att.upper_bound >= att.expected_cost
        assert att.gap == pytest.approx(att.upper_bound - att.expected_cost)


@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_shared_equals_enumeration(protocol: str) -> None:
    rng = np.random.default_rng(10 if protocol == "udp" else 11)
    for _ in range(8):
        N = int(rng.integers(2, 6))
        design = random_design(rng, n=2, m=2, N=N, shared=True)
        region = _region_for(design, float(rng.uniform(0.1, 0.5)))
        x = rng.normal(size=2)
        att = nonstationary_attack(design, protocol, x, region)
        q = design.attack_quadratic(protocol, x)
        E = np.kron(np.eye(N), np.ones((2, 1)))
        lo, hi = region.bounds
        ref = enumerate_box_qp(E.T @ q.H @ E, E.T @ q.c, np.full(N, lo[0]), np.full(N, hi[0]))
        assert att.certified
        assert att.value == pytest.approx(ref.value, rel=1e-6, abs=1e-8)
        # one mean per step, shared by the inputs, inside the region
        assert np.all(att.delivery == att.delivery[:, :1])
        assert np.all(att.delivery >= lo[0] - 1e-15) and np.all(att.delivery <= hi[0] + 1e-15)
        assert att.value >= att.iid_value - 1e-12
        # the IID optimum is the best constant schedule (1-D check on a fine grid)
        ts = np.linspace(lo[0], hi[0], 2001)
        vals = [design.expected_cost(protocol, x, attack=float(t)) for t in ts]
        assert att.iid_expected_cost >= max(vals) - 1e-9


@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_independent_branch_and_bound_equals_enumeration(protocol: str) -> None:
    # N m = 18 > 16: the box-QP solver runs its branch-and-bound, not the enumeration path
    rng = np.random.default_rng(40 if protocol == "udp" else 41)
    for _ in range(3):
        design = random_design(rng, n=2, m=2, N=9)
        region = _region_for(design, 0.3)
        x = rng.normal(size=2)
        att = nonstationary_attack(design, protocol, x, region)
        q = design.attack_quadratic(protocol, x)
        lo, hi = region.bounds
        ref = enumerate_box_qp(q.H, q.c, np.tile(lo, 9), np.tile(hi, 9))
        assert att.method == "branch-and-bound"
        assert att.certified
        assert att.value == pytest.approx(ref.value, rel=1e-6, abs=1e-8)


def test_shared_instances_include_spatial_coordinates() -> None:
    # the shared-channel tests above must exercise negative diagonals (spatial branching)
    rng = np.random.default_rng(10)
    found = 0
    for _ in range(8):
        N = int(rng.integers(2, 6))
        design = random_design(rng, n=2, m=2, N=N, shared=True)
        q = design.attack_quadratic("udp", rng.normal(size=2))
        E = np.kron(np.eye(N), np.ones((2, 1)))
        found += int(np.any(np.diag(E.T @ q.H @ E) < 0.0))
        _region_for(design, float(rng.uniform(0.1, 0.5)))
    assert found >= 1


def test_iid_is_best_constant_independent() -> None:
    rng = np.random.default_rng(5)
    design = random_design(rng, n=2, m=2, N=3)
    region = _region_for(design, 0.2)
    x = rng.normal(size=2)
    att = nonstationary_attack(design, "udp", x, region)
    lo, hi = region.bounds
    best = max(
        design.expected_cost("udp", x, attack=np.array([a, b]))
        for a in np.linspace(lo[0], hi[0], 41)
        for b in np.linspace(lo[1], hi[1], 41)
    )
    assert att.iid_expected_cost >= best - 1e-9
    assert np.all(att.iid_delivery >= lo) and np.all(att.iid_delivery <= hi)


def test_paper_system_and_x_none() -> None:
    cfg = load_system()
    for ch in cfg.channels:
        design, region = cfg.designs[ch], cfg.region(ch)
        for protocol in ("udp", "tcp"):
            att = nonstationary_attack(design, protocol, None, region)
            assert att.certified
            assert att.value >= att.iid_value - 1e-12
            df = att.to_pandas()
            assert len(df) == 1 and bool(df["certified"].iloc[0])


def test_never_certified_with_open_gap() -> None:
    rng = np.random.default_rng(2)
    design = random_design(rng, n=2, m=2, N=12)
    region = _region_for(design, 0.3)
    att = nonstationary_attack(design, "udp", rng.normal(size=2), region, max_nodes=1)
    if not att.certified:
        assert att.gap > 1e-6 * max(1.0, abs(att.value))
    else:
        assert att.gap <= 1e-6 * max(1.0, abs(att.value))


def test_bad_arguments() -> None:
    rng = np.random.default_rng(3)
    design = random_design(rng, n=2, m=2, N=2)
    region = _region_for(design, 0.1)
    with pytest.raises(InputError, match="design"):
        nonstationary_attack("nope", "udp", None, region)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="region"):
        nonstationary_attack(design, "udp", None, (0.0, 1.0))  # type: ignore[arg-type]
    with pytest.raises(DimensionError, match="x"):
        nonstationary_attack(design, "udp", [1.0, 2.0, 3.0], region)
    with pytest.raises(DimensionError, match="region"):
        nonstationary_attack(design, "udp", None, DetectionRegion([0.5, 0.5, 0.5], 0.1))
    with pytest.raises(InputError, match="protocol"):
        nonstationary_attack(design, "ftp", None, region)


@pytest.mark.parametrize("shared", [False, True])
def test_policy_equals_direct_solve(shared: bool) -> None:
    rng = np.random.default_rng(20 + int(shared))
    design = random_design(rng, n=2, m=2, N=4, shared=shared)
    region = _region_for(design, 0.25)
    policy = NonStationaryPolicy(design, "udp", region)
    for _ in range(5):
        x = rng.normal(size=2)
        direct = nonstationary_attack(design, "udp", x, region).delivery[0]
        np.testing.assert_allclose(policy(x), direct, atol=1e-12)
        # same direction, other scale and sign: served from the cache, same answer
        misses = policy.misses
        np.testing.assert_allclose(policy(-2.5 * x), direct, atol=1e-12)
        assert policy.misses == misses
    np.testing.assert_allclose(policy(np.zeros(2)), design.plant.delivery)
    out = policy.closed_loop(0, rng.normal(size=(3, 2)))
    assert out.shape == (3, 2)


def test_policy_grid_precompute() -> None:
    rng = np.random.default_rng(30)
    design = random_design(rng, n=2, m=2, N=3)
    region = _region_for(design, 0.2)
    policy = NonStationaryPolicy(design, "tcp", region)
    grid = policy.precompute(12)
    th = np.arange(12) * np.pi / 12
    for j, t in enumerate(th):
        x = np.array([np.cos(t), np.sin(t)])
        direct = nonstationary_attack(design, "tcp", x, region).delivery[0]
        np.testing.assert_allclose(grid[j], direct, atol=1e-12)
        np.testing.assert_allclose(policy(3.0 * x), direct, atol=1e-12)
    # off-grid directions are solved exactly unless snapping is asked for
    x = np.array([np.cos(0.1), np.sin(0.1)])
    direct = nonstationary_attack(design, "tcp", x, region).delivery[0]
    np.testing.assert_allclose(policy(x), direct, atol=1e-12)
    snap = NonStationaryPolicy(design, "tcp", region, snap=True)
    snap.precompute(12)
    np.testing.assert_allclose(snap(x), grid[0], atol=1e-12)
    d3 = random_design(rng, n=3, m=2, N=2)
    with pytest.raises(DimensionError, match="two-state"):
        NonStationaryPolicy(d3, "tcp", _region_for(d3, 0.2)).precompute(4)


@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_bracketed_grid_policy_equals_direct_solves(protocol: str) -> None:
    # the reproduction's attacker: 720-angle grid, exact solve where neighbours disagree
    from dosctl import load_system

    cfg = load_system()
    design, region = cfg.designs["independent"], cfg.region("independent")
    policy = NonStationaryPolicy(design, protocol, region, bracket=True)
    grid = policy.precompute(720)
    assert np.any(np.any(grid != np.roll(grid, 1, axis=0), axis=1))  # switches exist
    rng = np.random.default_rng(5)
    for t in rng.uniform(0, 2 * np.pi, size=40):
        x = np.array([np.cos(t), np.sin(t)]) * rng.uniform(0.1, 3)
        direct = nonstationary_attack(design, protocol, x, region).delivery[0]
        np.testing.assert_allclose(policy(x), direct, atol=1e-9)
    assert policy.hits > 0


@pytest.mark.parametrize("seed", [3, 4])
def test_certified_means_within_tolerance_of_the_reported_cost(seed: int) -> None:
    # issue 21: an N = 40 attack on an unstable plant reported certified=True with a gap of
    # 49.95 on a cost of 3.16e6: the tolerance was relative to the attack term (1.1e8), not to
    # the cost. Unstable random plants over N = 40, where the two differ by 10-20x
    import control

    from dosctl.attacks.readings import _step_bounds
    from dosctl.boxqp import maximize_box_qp

    rng = np.random.default_rng(seed)
    checked = 0
    while checked < 3:
        n, m = 3, 2
        A = rng.normal(size=(n, n))
        A *= rng.uniform(1.0, 1.4) / max(abs(np.linalg.eigvals(A)))
        sys = control.ss(A, rng.normal(size=(n, m)), np.eye(n), np.zeros((n, m)), 1.0)
        mu = list(rng.uniform(0.3, 0.95, size=m))
        p = dosctl.NetworkedPlant(sys, mu, 0.01 * np.eye(n), x_mean=rng.normal(size=n))
        d = dosctl.MPCDesign(p, 40, np.eye(n), np.eye(n), 10 ** rng.uniform(-2, 1) * np.eye(m))
        r = dosctl.DetectionRegion.around(d, 0.1)
        q = d._attack_quadratic(dosctl.Protocol.UDP, p.x_mean)
        if abs(q.const) < 10 * abs(q.value(d.attack_means(None).ravel())):
            continue  # no cancellation: not the case under test
        checked += 1
        a = dosctl.nonstationary_attack(d, "udp", p.x_mean, r, time_limit=60)
        assert a.certified
        assert a.gap <= 1e-6 * max(1.0, abs(a.expected_cost))
        assert a.upper_bound >= a.expected_cost
        # the attack term's certificate alone does not give this (a looser gap, the old rule)
        lo, hi = _step_bounds(r)
        loose = maximize_box_qp(q.H, q.c, np.tile(lo, 40), np.tile(hi, 40), tol=1e-6)
        assert loose.upper_bound >= a.expected_cost - q.const - 1e-6 * abs(a.expected_cost)
