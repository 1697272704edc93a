"""Cost increase analysis (Section V): every closed form vs the difference of expected costs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dosctl import InputError, load_system
from dosctl.attacks.cost_increase import (
    alpha_max_increase,
    cost_increase_table,
    direct_increase,
    open_loop_increase,
    perfect_channel_beats_open_loop,
    perfect_channel_condition,
    perfect_channel_increase,
    stationary_increase,
)
from dosctl.attacks.iid import alpha_max, curvature, scalar_attack_term

from .helpers import random_design
from .test_iid import CONCAVE_SHARED, X0, build, search_concave

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)
PROTOCOLS = st.sampled_from(["udp", "tcp"])
FAST = settings(max_examples=40, deadline=None)


def draw(seed: int, *, shared: bool, x_none: bool):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 4))
    m = int(rng.integers(1, n + 1))
    d = random_design(rng, n=n, m=m, N=int(rng.integers(1, 5)), shared=shared, x_cov=x_none)
    return d, (None if x_none else rng.normal(size=n))


def diff(d, p, x, alpha):
    """Direct: expected_cost(protocol, x, alpha) - expected_cost(protocol, x)."""
    return d.expected_cost(p, x, alpha) - d.expected_cost(p, x)


def approx(v, scale):
    return pytest.approx(v, rel=1e-9, abs=1e-10 * (1.0 + scale))


@FAST
@given(seed=SEEDS, protocol=PROTOCOLS, shared=st.booleans(), x_none=st.booleans())
def test_open_loop_and_perfect_channel_increase(seed, protocol, shared, x_none):
    d, x = draw(seed, shared=shared, x_none=x_none)
    s = scalar_attack_term(d, protocol, x).scale
    assert open_loop_increase(d, protocol, x) == approx(diff(d, protocol, x, 0.0), s)
    assert open_loop_increase(d, protocol, x) >= -1e-12 * (1 + s)  # eq39: > 0 for F x != 0
    assert perfect_channel_increase(d, protocol, x) == approx(diff(d, protocol, x, 1.0), s)
    assert direct_increase(d, protocol, x, 0.3) == approx(diff(d, protocol, x, 0.3), s)


@FAST
@given(seed=SEEDS, protocol=PROTOCOLS, shared=st.booleans(), x_none=st.booleans())
def test_stationary_increase(seed, protocol, shared, x_none):
    d, x = draw(seed, shared=shared, x_none=x_none)
    t = scalar_attack_term(d, protocol, x)
    s = t.stationary_point
    if s is None:
        with pytest.raises(InputError, match="linear"):
            stationary_increase(d, protocol, x)
        return
    q = d.attack_quadratic(protocol, x)
    a = np.full(d.horizon * d.plant.m, s)
    direct = q.value(a) - d.expected_cost(protocol, x)  # quadratic extended beyond [0, 1]
    assert stationary_increase(d, protocol, x) == approx(direct, t.scale)
    assert direct_increase(d, protocol, x, s) == approx(direct, t.scale)
    if protocol == "tcp" and shared:
        # alpha_min is the operator's best channel: no attack at alpha_min raises the cost
        assert stationary_increase(d, protocol, x) <= 1e-10 * (1 + t.scale)


def test_alpha_max_increase_on_concave_plants():
    cases = [(build(A, B, mu, N, psi), X0) for _, A, B, mu, N, psi in CONCAVE_SHARED]
    cases += search_concave(3)
    for d, x in cases:
        am = alpha_max(d, x)
        assert am is not None
        inc = alpha_max_increase(d, x)
        assert inc == pytest.approx(direct_increase(d, "udp", x, am), rel=1e-9, abs=1e-12)
        # the alpha_max increase exceeds the alpha -> 0 one (corrected sign)
        assert inc >= open_loop_increase(d, "udp", x)
        assert inc > 0


def test_alpha_max_increase_needs_concave_f():
    d = load_system().designs["shared"]
    assert curvature(d, "udp", d.plant.x_mean) == "convex"
    with pytest.raises(InputError, match="concave"):
        alpha_max_increase(d, d.plant.x_mean)


@FAST
@given(seed=SEEDS, protocol=PROTOCOLS, x_none=st.booleans())
def test_perfect_channel_condition_is_exact(seed, protocol, x_none):
    d, x = draw(seed, shared=True, x_none=x_none)
    s = scalar_attack_term(d, protocol, x).scale
    c = perfect_channel_condition(d, protocol, x)
    inc = diff(d, protocol, x, 1.0)
    assert c.margin == approx(inc, s)
    if abs(inc) > 1e-9 * (1 + s):
        assert c.holds == (inc > 0)
    # eq44 / eq:g1 decide alpha = 1 against alpha -> 0; margin = term(1)
    b = perfect_channel_beats_open_loop(d, protocol, x)
    assert b.margin == approx(
        d.expected_cost(protocol, x, 1.0) - d.expected_cost(protocol, x, 0.0), s
    )
    # printed eq44 (alpha = 1 beats 0) is sufficient for an increase, not necessary
    if b.holds:
        assert c.margin > -1e-9 * (1 + s)


@FAST
@given(seed=SEEDS, protocol=PROTOCOLS)
def test_beats_open_loop_any_diagonal_channel(seed, protocol):
    d, x = draw(seed, shared=False, x_none=False)
    b = perfect_channel_beats_open_loop(d, protocol, x)
    s = scalar_attack_term(d, protocol, x).scale
    assert b.margin == approx(
        d.expected_cost(protocol, x, 1.0) - d.expected_cost(protocol, x, 0.0), s
    )


def test_condition_needs_scalar_channel():
    d = load_system().designs["independent"]
    with pytest.raises(InputError, match="scalar nominal channel"):
        perfect_channel_condition(d, "udp", d.plant.x_mean)


def test_eq44_corrected_witness_on_the_paper_plant():
    # mu = 0.6: the printed eq44 fails but the alpha = 1 attack raises the cost
    from dosctl.paper.errata import paper_variant

    d = paper_variant(0.6)
    x = d.plant.x_mean
    assert not perfect_channel_beats_open_loop(d, "udp", x).holds
    assert perfect_channel_condition(d, "udp", x).holds
    assert diff(d, "udp", x, 1.0) > 0


@pytest.mark.parametrize("channel", ["shared", "independent"])
@pytest.mark.parametrize("use_x", [True, False])
def test_table_agrees_on_the_paper_system(channel, use_x):
    d = load_system().designs[channel]
    table = cost_increase_table(d, d.plant.x_mean if use_x else None)
    assert table["agree"].all()
    assert set(table["protocol"]) == {"udp", "tcp"}
    n_cond = table["quantity"].str.startswith("condition").sum()
    assert n_cond == (4 if channel == "shared" else 2)


@FAST
@given(seed=SEEDS, shared=st.booleans(), x_none=st.booleans())
def test_table_agrees_on_random_plants(seed, shared, x_none):
    d, x = draw(seed, shared=shared, x_none=x_none)
    table = cost_increase_table(d, x)
    assert table["agree"].all(), table[~table["agree"]]


def test_table_concave_row():
    _, A, B, mu, N, psi = CONCAVE_SHARED[0]
    table = cost_increase_table(build(A, B, mu, N, psi), X0, protocols=("udp",))
    row = table[table["quantity"].str.contains("alpha_max")]
    assert len(row) == 1 and bool(row["agree"].iloc[0])
