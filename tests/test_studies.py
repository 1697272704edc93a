"""dosctl.studies: point functions vs direct computation, regime theory, pooled = serial."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pandas as pd
import pytest

from benchmarks.bench_sweep import bench_grid, bench_sweep
from dosctl import (
    DetectionRegion,
    InputError,
    MPCDesign,
    ProtocolError,
    expected_closed_loop_cost,
    iid_attack,
    load_system,
    nonstationary_attack,
)
from dosctl import studies as st
from dosctl.attacks.iid import scalar_attack_term
from dosctl.infra.sweep import sweep, sweep_points

from .helpers import random_design

CFG = load_system()
SMALL_REGIME = st.regime_grid(
    ratios=[0.03, 1.0, 30.0], horizons=[2, 10], deliveries=[0.05, 0.2, 0.7], epsilons=[0.1, 0.3]
)


def _paper_design(mu: float, N: int, ratio: float) -> MPCDesign:
    plant = CFG.plants["shared"].with_delivery(mu)
    return MPCDesign(plant, N, np.eye(2), ratio * np.eye(2), np.eye(2))


# ------------------------------------------------------------------------ (a) regimes
@pytest.mark.parametrize(
    ("ratio", "N", "mu", "eps", "proto", "regime"),
    [(1.0, 10, 0.7, 0.1, "udp", "lower"), (10.0, 20, 0.05, 0.3, "tcp", "upper")],
)
def test_regime_point_matches_direct(
    ratio: float, N: int, mu: float, eps: float, proto: str, regime: str
) -> None:
    row = st.regime_point(ratio, N, mu, eps, proto)
    d = _paper_design(mu, N, ratio)
    x = d.plant.x_mean
    reg = DetectionRegion(mu, eps)
    att = iid_attack(d, proto, x, reg)
    lo, hi = (float(b[0]) for b in reg.bounds)
    assert row["regime"] == regime
    assert row["alpha"] == pytest.approx(float(att.delivery), abs=1e-14)
    assert row["cost_increase"] == pytest.approx(att.cost_increase, rel=1e-12)
    assert row["curvature"] == att.curvature
    assert (row["lower"], row["upper"]) == (lo, hi)
    nominal = d.expected_cost(proto, x)
    assert row["nominal_cost"] == pytest.approx(nominal, rel=1e-12)
    assert row["increase_upper"] == pytest.approx(d.expected_cost(proto, x, hi) - nominal, abs=1e-9)
    assert row["increase_lower"] == pytest.approx(d.expected_cost(proto, x, lo) - nominal, abs=1e-9)


def test_regime_classification_and_theory() -> None:
    df = st.regime_study("serial", SMALL_REGIME)
    assert df["error"].isna().all() and len(df) == 72
    for _, r in df.iterrows():
        # the regime is where iid_attack's alpha sits in the region
        if r.regime == "lower":
            assert r.alpha == r.lower
        elif r.regime == "upper":
            assert r.alpha == r.upper and r.margin > 0
        else:
            assert r.lower < r.alpha < r.upper
        assert r.upper_hurts == (r.increase_upper > 0)
        # theory (module notes): a region not clipped at 0 puts the optimum on its lower bound
        if not r.clipped_lower:
            assert r.regime == "lower"
        if r.regime == "upper":
            assert r.stationary < (r.delivery + r.epsilon) / 2
        # more delivery hurts iff the upper bound is farther from s than mu is (convex term)
        if r.curvature == "convex":
            excess = (r.upper - r.delivery) - 2 * (r.stationary - r.delivery)
            if abs(excess) > 1e-9:
                assert r.upper_hurts == (excess > 0)
    assert set(df.loc[df.clipped_lower, "regime"]) == {"lower", "upper"}  # both occur
    summ = st.summarise_regimes(df)
    assert (summ[list(st.REGIMES)].sum(axis=1) == summ["points"]).all()
    m = st.regime_map(df, "tcp")
    assert m.shape == (3, 3) and (m[0.7] == 0).all()
    with pytest.raises(InputError, match="no rows for protocol 'x'"):
        st.regime_map(df, "x")


def test_lower_bound_theorem_on_random_designs() -> None:
    """Scalar nominal channel, region not clipped at 0, eps <= 1/2: alpha* is the lower bound."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        d = random_design(
            rng, n=int(rng.integers(2, 4)), m=2, N=int(rng.integers(1, 6)), shared=True
        )
        mu = float(d.plant.delivery[0])
        eps = float(rng.uniform(0.01, min(mu, 0.5)))
        reg = DetectionRegion(mu, eps)
        x = rng.normal(size=d.plant.n)
        for proto in ("udp", "tcp"):
            att = iid_attack(d, proto, x, reg)
            assert att.delivery == float(reg.bounds[0][0])


def test_interior_needs_concave_term_and_wide_region() -> None:
    """alpha_max < mu - 1/2: interior optima exist, but only for regions wider than 1/2."""
    rng = np.random.default_rng(0)
    found = 0
    for _ in range(300):
        d = random_design(
            rng, n=int(rng.integers(2, 4)), m=2, N=int(rng.integers(2, 6)), shared=True
        )
        x = rng.normal(size=d.plant.n)
        term = scalar_attack_term(d, "udp", x)
        if term.alpha_max is None:
            continue
        mu = float(d.plant.delivery[0])
        assert term.alpha_max < mu - 0.5
        if 0.0 < term.alpha_max:
            att = iid_attack(d, "udp", x, DetectionRegion(mu, 1.0))  # the whole [0, 1]
            assert st.classify_regime(float(att.delivery), 0.0, 1.0) == "interior"
            assert float(att.delivery) == pytest.approx(term.alpha_max)
            found += 1
    assert found >= 2


def test_classify_regime_and_bad_points() -> None:
    assert st.classify_regime(0.5, 0.4, 0.6) == "interior"
    assert st.classify_regime(0.6, 0.4, 0.6) == "upper"
    with pytest.raises(InputError, match=r"alpha must lie in \[0.4, 0.6\]; found 0.7"):
        st.classify_regime(0.7, 0.4, 0.6)
    with pytest.raises(InputError, match="lower < upper"):
        st.classify_regime(0.5, 0.5, 0.5)
    with pytest.raises(InputError, match="epsilon must be > 0; found 0.0"):
        st.regime_point(1.0, 5, 0.7, 0.0, "udp")
    with pytest.raises(InputError, match=r"delivery must lie in \[0, 1\]; found 1.5"):
        st.regime_point(1.0, 5, 1.5, 0.1, "udp")
    with pytest.raises(ProtocolError):
        st.regime_point(1.0, 5, 0.7, 0.1, "quic")
    assert len(bench_grid(1000)) == 1000


# -------------------------------------------------------------------- (b) memory gain
@pytest.mark.parametrize(
    ("proto", "channel", "mu", "eps", "mu2"),
    [
        ("udp", "independent", 0.9, 0.1, 0.01),
        ("tcp", "shared", 0.7, 0.1, None),
        ("tcp", "independent", 0.7, 0.2, 0.01),
    ],
)
def test_memory_gain_point_matches_direct(
    proto: str, channel: str, mu: float, eps: float, mu2: float | None
) -> None:
    row = st.memory_gain_point(proto, channel, mu, eps, 10, mu2)
    chan = mu if channel == "shared" else [mu, mu2]
    d = CFG.designs[channel if mu2 is None or channel == "shared" else "independent"]
    plant = d.plant.with_delivery(chan)
    d = MPCDesign(plant, 10, np.eye(2), np.eye(2), np.eye(2))
    x = plant.x_mean
    reg = DetectionRegion(chan, eps)
    ns = nonstationary_attack(d, proto, x, reg)
    iid = iid_attack(d, proto, x, reg)
    assert ns.iid_value == pytest.approx(iid.value, rel=1e-9, abs=1e-12)  # same best IID
    assert row["iid_increase"] == pytest.approx(iid.cost_increase, rel=1e-9, abs=1e-12)
    assert row["gain"] == pytest.approx(ns.value - ns.iid_value, abs=1e-12)
    assert row["gain"] >= 0 and row["certified"]
    sched = ns.delivery
    cl = expected_closed_loop_cost(d, proto, sched, x0=x, steps=10).terminal_cost
    cl_iid = expected_closed_loop_cost(d, proto, ns.iid_delivery, x0=x, steps=10).terminal_cost
    assert row["cl_gain"] == pytest.approx(cl - cl_iid, abs=1e-10)
    ex = d.exact_expected_cost(proto, x, sched) - d.exact_expected_cost(proto, x, ns.iid_delivery)
    assert row["sched_exact_gain"] == pytest.approx(ex, abs=1e-10)
    assert row["exact_gain"] >= -1e-9 and row["exact_certified"]
    if proto == "udp" and channel == "independent":  # the paper's cost is exact there
        assert row["exact_gain"] == pytest.approx(row["gain"], abs=1e-9)
    assert row["pays"] == (row["rel_gain"] > st.MEMORY_PAYS_RTOL)


def test_memory_gain_bad_arguments() -> None:
    with pytest.raises(InputError, match="channel must be one of"):
        st.memory_gain_point("udp", "wifi", 0.7, 0.1)
    with pytest.raises(InputError, match="expected None for channel 'shared'"):
        st.memory_gain_point("udp", "shared", 0.7, 0.1, 10, 0.01)


@pytest.mark.parametrize("shared", [True, False])
@pytest.mark.parametrize("proto", ["udp", "tcp"])
def test_exact_attack_quadratic(shared: bool, proto: str) -> None:
    rng = np.random.default_rng(3)
    d = random_design(rng, n=3, m=2, N=4, shared=shared)
    x = rng.normal(size=3)
    q = st.exact_attack_quadratic(d, proto, x)
    for _ in range(5):
        t = rng.uniform(size=(4, 1 if shared else 2))
        a = np.repeat(t, 2, axis=1) if shared else t
        assert q.value(a.ravel()) == pytest.approx(d.exact_expected_cost(proto, x, a), rel=1e-11)
    if proto == "udp" and not shared:
        p = d.attack_quadratic(proto, x)
        np.testing.assert_allclose(q.H, p.H, atol=1e-12)
        np.testing.assert_allclose(q.c, p.c, atol=1e-12)


# ------------------------------------------------------------------ (c) random plants
def test_random_plant_is_seeded_and_paired() -> None:
    d1, r1, x1, i1 = st.random_plant(3, 2, 11, shared=True)
    d2, r2, x2, i2 = st.random_plant(3, 2, 11, shared=False)
    np.testing.assert_array_equal(d1.plant.A, d2.plant.A)
    np.testing.assert_array_equal(x1, x2)
    assert i1 == i2 and d1.plant.is_reachable and np.linalg.matrix_rank(d1.plant.B) == 2
    assert d1.plant.shared_channel and not d2.plant.shared_channel
    assert float(r1.delivery[0]) == float(r2.delivery[0])
    d3, *_ = st.random_plant(3, 2, 11, shared=True)
    np.testing.assert_array_equal(d1.Delta_Gamma, d3.Delta_Gamma)
    with pytest.raises(InputError, match="found n = 2, m = 3"):
        st.random_plant(2, 3, 0, True)
    with pytest.raises(InputError, match="found n = 5, m = 1"):
        st.random_plant(5, 1, 0, True)


@pytest.mark.parametrize(("seed", "proto", "shared"), [(2, "tcp", True), (5, "udp", False)])
def test_random_plant_point_matches_direct(seed: int, proto: str, shared: bool) -> None:
    row = st.random_plant_point(4, 2, seed, proto, shared)
    d, reg, x, info = st.random_plant(4, 2, seed, shared)
    ns = nonstationary_attack(d, proto, x, reg)
    nominal = d.expected_cost(proto, x)
    assert row["gain"] == pytest.approx(ns.value - ns.iid_value, abs=1e-12)
    assert row["iid_increase"] == pytest.approx(ns.iid_expected_cost - nominal, abs=1e-12)
    assert row["certified"] == ns.certified and row["spectral_radius"] == info["spectral_radius"]
    assert row["rel_gain"] == pytest.approx(row["gain"] / abs(row["iid_increase"]))
    if shared:  # unclipped region (mu >= 0.3 > 0.25 >= eps): the theorem's lower bound
        assert row["iid_regime"] == "lower"


def test_random_plant_grid_keeps_plants_paired() -> None:
    grid = st.random_plant_grid(plants=2, dims=[(2, 1), (3, 2)])
    assert len(grid) == 2 * 2 * 1 + 2 * 2 * 2
    df = st.random_plant_study("serial", grid)
    assert df["error"].isna().all()
    # the sweep replaces a column named "seed"; plant_seed keeps one plant per (n, m, plant_seed)
    per_plant = df.groupby(["n", "m", "plant_seed"])["spectral_radius"].nunique()
    assert (per_plant == 1).all()
    summ = st.summarise_random_plants(df)
    assert summ["points"].sum() == len(df)
    assert set(summ.columns) >= {"pays_fraction", "exact_pays_fraction", "certified"}


# ------------------------------------------------------------------------- executors
def test_pool_of_two_equals_serial() -> None:
    mem = st.memory_gain_grid(deliveries=[0.7], epsilons=[0.1], horizons=[5], protocols=["udp"])
    rp = st.random_plant_grid(plants=1, dims=[(2, 2)])
    serial = [
        st.regime_study("serial", SMALL_REGIME),
        st.memory_gain_study("serial", mem),
        st.random_plant_study("serial", rp),
    ]
    with ProcessPoolExecutor(2) as pool:
        pooled = [
            st.regime_study(pool, SMALL_REGIME),
            st.memory_gain_study(pool, mem),
            st.random_plant_study(pool, rp),
        ]
    for a, b in zip(serial, pooled, strict=True):
        pd.testing.assert_frame_equal(a, b)
    summ = st.summarise_memory_gain(serial[1])
    assert list(summ["case"]) == ["independent, mu2 = 0.01", "independent, mu2 = mu", "shared"]


def test_detection_point_wraps_detection_aware() -> None:
    from dosctl.attacks.detection_aware import detection_aware_attack

    row = st.detection_point("udp", "shared", 0.9)
    d = CFG.designs["shared"]
    res = detection_aware_attack(
        d, "udp", d.plant.x_mean, CFG.region("shared"), budget=0.9, steps=50, burn_in=10
    )
    assert row["delivery"] == res.delivery and row["cost_increase"] == res.cost_increase
    df = sweep(
        st.detection_point,
        {"protocol": ["tcp"], "channel": ["independent"], "budget": [0.9]},
        executor="serial",
        progress=False,
    )
    assert df["error"].isna().all() and "delivery_1" in df


def test_bench_sweep_small() -> None:
    out = bench_sweep(points=30, verbose=False)
    assert list(out["workers"]) == [1, 2, 2] and (out["points"] == 30).all()
    assert out.attrs["meets_target"]
    assert bench_grid(1000) == sweep_points(st.regime_grid())  # the default 1,000 points
