"""Named closed-loop attacks of simulate ("iid", "nonstationary") and study (d) on a grid."""

from __future__ import annotations

import numpy as np
import pytest

import dosctl
from dosctl.attacks.named import iid_delivery
from dosctl.studies import detection_point, detection_study


@pytest.fixture(scope="module")
def cfg() -> dosctl.SystemConfig:
    return dosctl.load_system()


def test_iid_name_is_the_fixed_optimal_mean(cfg: dosctl.SystemConfig) -> None:
    d, r = cfg.designs["independent"], cfg.region("independent")
    by_name = dosctl.simulate(d, "udp", "iid", steps=8, realizations=50, seed=3, region=r)
    means = iid_delivery(d, "udp", r)
    np.testing.assert_allclose(means, dosctl.iid_attack(d, "udp", d.plant.x_mean, r).delivery)
    fixed = dosctl.simulate(d, "udp", means, steps=8, realizations=50, seed=3, region=r)
    np.testing.assert_array_equal(by_name.states, fixed.states)


def test_nonstationary_name_is_the_receding_policy(cfg: dosctl.SystemConfig) -> None:
    d, r = cfg.designs["independent"], cfg.region("independent")
    by_name = dosctl.simulate(d, "tcp", "nonstationary", steps=6, realizations=20, seed=4,
                              region=r)
    exact = dosctl.NonStationaryPolicy(d, "tcp", r)  # no grid: every state solved exactly
    direct = dosctl.simulate(d, "tcp", exact.closed_loop, steps=6, realizations=20, seed=4,
                             region=r)
    np.testing.assert_allclose(by_name.states, direct.states, atol=1e-12)


def test_named_attack_needs_a_region(cfg: dosctl.SystemConfig) -> None:
    with pytest.raises(dosctl.InputError, match="attack 'iid' needs a detection region"):
        dosctl.simulate(cfg.designs["shared"], "udp", "iid", steps=3, realizations=2)


def test_detection_study_matches_points() -> None:
    grid = [{"protocol": "udp", "channel": "shared", "budget": b, "relative": True}
            for b in (0.0, 0.05)]
    df = detection_study(executor="serial", grid=grid)
    for row, point in zip(df.itertuples(), grid, strict=True):
        ref = detection_point(**point)
        assert row.expected_cost == pytest.approx(ref["expected_cost"], rel=1e-12)
    assert df["expected_cost"].is_monotonic_increasing


def test_iid_policy_closed_loop_form(cfg: dosctl.SystemConfig) -> None:
    d, r = cfg.designs["independent"], cfg.region("independent")
    policy = dosctl.IIDPolicy(d, "udp", r)
    X = np.random.default_rng(0).normal(size=(5, 2))
    np.testing.assert_allclose(policy.closed_loop(0, X), np.vstack([policy(x) for x in X]))
    assert policy.hits >= 5  # the second pass is served from the direction cache
