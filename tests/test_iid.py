"""IID attacks (Section IV): closed forms vs direct evaluation, optimality vs dense grids."""

from __future__ import annotations

import itertools

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dosctl import DimensionError, InputError, MPCDesign, NetworkedPlant, Protocol
from dosctl.attacks.iid import (
    alpha_max,
    alpha_min,
    attack_term,
    attack_term_derivative,
    attack_term_second_derivative,
    channel_quadratic,
    curvature,
    f_udp,
    g_tcp,
    iid_attack,
    scalar_attack_term,
)
from dosctl.attacks.policy import IIDPolicy
from dosctl.monitors.detection import DetectionRegion

from .helpers import random_design

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)
PROTOCOLS = st.sampled_from(["udp", "tcp"])
FAST = settings(max_examples=40, deadline=None)

# ------------------------------------------------------------------------------ fixtures
# Concave UDP-like cases are rare (about 1 in 5 random 2x2 plants at a random state; never on
# the paper plant at its weights).  Found by the search
#   r = np.random.default_rng(seed); A = round(0.7 * r.normal(size=(2, 2)), 1);
#   B = round(r.normal(size=(2, 2)), 1)
# with Q = Omega = I, noise 0.01 I, x = (1, 1), keeping strongly concave f.
CONCAVE_SHARED = [
    # (seed, A, B, delivery, N, psi)
    (3927, [[-0.8, -0.7], [-0.7, 0.5]], [[0.4, 0.9], [-1.2, -1.9]], 0.9, 3, 0.01),
    (855, [[-1.1, -1.2], [0.7, 0.6]], [[-0.2, 0.2], [1.0, 1.4]], 0.9, 3, 0.01),
    (1101, [[0.1, -0.8], [-0.7, -0.2]], [[1.6, 1.0], [-0.9, -1.0]], 0.7, 3, 1.0),
]
# Independent channels, UDP-like, H_r = E'HE negative definite (concave box QP).
CONCAVE_INDEPENDENT = [
    # interior optimum (unconstrained maximiser (0.300, 0.282) inside the region)
    (1101, [[0.1, -0.8], [-0.7, -0.2]], [[1.6, 1.0], [-0.9, -1.0]], [0.9, 0.8], 3, 0.1),
    # optimum on a face (unconstrained maximiser (0.79, -1.65) outside)
    (1281, [[-0.8, -0.3], [-0.9, 0.6]], [[0.1, 0.9], [-1.8, -1.1]], [0.9, 0.8], 3, 0.1),
]
X0 = np.array([1.0, 1.0])


def build(A: list, B: list, delivery: float | list, N: int, psi: float) -> MPCDesign:
    A_, B_ = np.array(A, float), np.array(B, float)
    n, m = B_.shape
    sys = control.ss(A_, B_, np.eye(n), np.zeros((n, m)), True)
    plant = NetworkedPlant(sys, delivery, 0.01 * np.eye(n), x_mean=X0)
    return MPCDesign(plant, N, np.eye(n), np.eye(n), psi * np.eye(m))


def draw(seed: int, *, shared: bool, x_none: bool) -> tuple[MPCDesign, np.ndarray | None]:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 4))
    m = int(rng.integers(1, n + 1))
    N = int(rng.integers(1, 5))
    d = random_design(rng, n=n, m=m, N=N, shared=shared, x_cov=x_none)
    return d, (None if x_none else rng.normal(size=n))


def direct(design: MPCDesign, p: str, x: np.ndarray | None, alpha: float) -> float:
    """Attack term from the foundation's expected cost (no closed form involved)."""
    return design.expected_cost(p, x, alpha) - design.attack_quadratic(p, x).const


def concave_designs() -> list[MPCDesign]:
    return [build(A, B, mu, N, psi) for _, A, B, mu, N, psi in CONCAVE_SHARED]


def search_concave(count: int) -> list[tuple[MPCDesign, np.ndarray]]:
    """Seeded search of random plants for concave UDP-like f (shared channel)."""
    out = []
    for seed in range(1000):
        d, x = draw(seed, shared=True, x_none=False)
        assert x is not None
        if scalar_attack_term(d, "udp", x).curvature() == "concave":
            out.append((d, x))
            if len(out) == count:
                break
    return out


# --------------------------------------------------------------------- closed forms vs direct
@FAST
@given(seed=SEEDS, protocol=PROTOCOLS, shared=st.booleans(), x_none=st.booleans())
def test_attack_term_is_cost_minus_constant(seed, protocol, shared, x_none):
    d, x = draw(seed, shared=shared, x_none=x_none)
    q = d.attack_quadratic(protocol, x)
    t = scalar_attack_term(d, protocol, x)
    scale = 1.0 + abs(q.H.sum()) + abs(q.c.sum())
    # f(a) = a^2 1'H1 + a c'1 exactly
    assert t.h == pytest.approx(q.H.sum(), rel=1e-9, abs=1e-12 * scale)
    assert t.b == pytest.approx(q.c.sum(), rel=1e-9, abs=1e-12 * scale)
    for a in (0.0, 0.13, 0.5, 0.77, 1.0):
        assert attack_term(d, protocol, x, a) == pytest.approx(
            direct(d, protocol, x, a), rel=1e-9, abs=1e-10 * scale
        )
    # nominal value: attack term at the nominal means
    nominal = d.expected_cost(protocol, x) - q.const
    assert t.nominal_value == pytest.approx(nominal, rel=1e-9, abs=1e-10 * scale)


@FAST
@given(seed=SEEDS, protocol=PROTOCOLS, shared=st.booleans())
def test_derivatives_vs_finite_differences(seed, protocol, shared):
    d, x = draw(seed, shared=shared, x_none=False)
    h = 1e-3
    scale = 1.0 + abs(scalar_attack_term(d, protocol, x).scale)
    for a in (0.2, 0.5, 0.8):
        fd1 = (direct(d, protocol, x, a + h) - direct(d, protocol, x, a - h)) / (2 * h)
        assert attack_term_derivative(d, protocol, x, a) == pytest.approx(
            fd1, rel=1e-6, abs=1e-7 * scale
        )
    fd2 = (
        direct(d, protocol, x, 0.6) - 2 * direct(d, protocol, x, 0.5) + direct(d, protocol, x, 0.4)
    ) / 0.01
    assert attack_term_second_derivative(d, protocol, x) == pytest.approx(
        fd2, rel=1e-5, abs=1e-6 * scale
    )


def test_f_and_g_names_and_vectorisation():
    d = concave_designs()[0]
    grid = np.linspace(0, 1, 5)
    assert np.allclose(f_udp(d, X0, grid), [direct(d, "udp", X0, a) for a in grid])
    assert np.allclose(g_tcp(d, X0, grid), [direct(d, "tcp", X0, a) for a in grid])
    assert isinstance(f_udp(d, X0, 0.3), float)


# ----------------------------------------------------------------------------- curvature
@FAST
@given(seed=SEEDS, shared=st.booleans())
def test_curvature_classes(seed, shared):
    d, x = draw(seed, shared=shared, x_none=False)
    t = scalar_attack_term(d, "udp", x)
    c = curvature(d, "udp", x)
    if c == "concave":
        assert t.h < 0
    elif c == "convex":
        assert t.h > 0
    else:
        assert abs(t.second_derivative) <= 1e-9 * t.scale
    # TCP-like g is convex (lem4: g'' = 2 h_TCP > 0 when F x != 0)
    assert curvature(d, "tcp", x) in ("convex", "linear")
    assert attack_term_second_derivative(d, "tcp", x) >= 0
    # x = 0: the term vanishes
    assert curvature(d, "udp", np.zeros(d.plant.n)) == "linear"
    # a huge tolerance makes everything linear
    assert t.curvature(rtol=10.0) == "linear"


def test_curvature_rejects_negative_tolerance():
    with pytest.raises(InputError, match="rtol"):
        scalar_attack_term(concave_designs()[0], "udp", X0).curvature(-1.0)


def test_concave_fixtures_are_concave_and_search_finds_more():
    for d in concave_designs():
        assert curvature(d, "udp", X0) == "concave"
    found = search_concave(3)
    assert len(found) == 3  # concave cases exist among random plants


# ------------------------------------------------------------------------- alpha_max/min
def test_alpha_max_maximises_concave_f():
    cases = [(d, X0) for d in concave_designs()] + search_concave(4)
    for d, x in cases:
        am = alpha_max(d, x)
        assert am is not None
        grid = np.linspace(am - 1.0, am + 1.0, 20001)
        q = d.attack_quadratic("udp", x)
        vals = q.H.sum() * grid**2 + q.c.sum() * grid
        assert grid[np.argmax(vals)] == pytest.approx(am, abs=2e-4)
        assert alpha_min(d, x) is None or curvature(d, "tcp", x) == "convex"


@FAST
@given(seed=SEEDS, x_none=st.booleans())
def test_alpha_max_below_mu_minus_half_on_a_scalar_channel(seed, x_none):
    # |h_UDP| < <I o Delta^Gamma> on concave f, so alpha_max = mu - <Psi + D>/(2|h|) < mu - 1/2
    d, x = draw(seed, shared=True, x_none=x_none)
    mu = float(d.plant.delivery[0])
    am = alpha_max(d, x)
    if am is not None:
        assert am < mu - 0.5
    t = scalar_attack_term(d, "udp", x)
    assert t.derivative(mu) < 0  # eq49: f'(mu) = -<Psi + D> < 0


@FAST
@given(seed=SEEDS, shared=st.booleans())
def test_alpha_min_minimises_g(seed, shared):
    d, x = draw(seed, shared=shared, x_none=False)
    amin = alpha_min(d, x)
    if amin is None:
        return
    q = d.attack_quadratic("tcp", x)
    step = np.linspace(-1.0, 1.0, 20001)
    grid = amin + step
    # g(a) - g(amin), factored so that a large alpha_min loses no digits to cancellation
    vals = step * (q.H.sum() * (grid + amin) + q.c.sum())
    assert grid[np.argmin(vals)] == pytest.approx(amin, abs=2e-4)
    if shared:
        assert amin > float(d.plant.delivery[0])  # alpha_min = mu + <Psi>/(2 h_TCP)


# ------------------------------------------------------------------ optimal attack, shared
def _check_against_grid(d, protocol, x, region, att):
    lo, hi = (float(b[0]) for b in region.bounds)
    assert lo <= att.delivery <= hi
    grid = np.linspace(lo, hi, 10001)
    q = d.attack_quadratic(protocol, x)
    vals = q.H.sum() * grid**2 + q.c.sum() * grid
    scale = 1.0 + float(np.abs(vals).max())
    assert att.value >= vals.max() - 1e-10 * scale
    assert att.value == pytest.approx(direct(d, protocol, x, att.delivery), rel=1e-9, abs=1e-10)
    # the returned alpha is the argmax (up to the grid spacing when the optimum is flat)
    best = grid[np.argmax(vals)]
    assert direct(d, protocol, x, best) <= att.value + 1e-10 * scale
    nominal = d.expected_cost(protocol, x)
    assert att.cost_increase == pytest.approx(
        d.expected_cost(protocol, x, att.delivery) - nominal, rel=1e-9, abs=1e-10
    )
    assert att.cost_increase == pytest.approx(att.value - att.nominal_value, abs=1e-9 * scale)
    assert att.expected_cost == pytest.approx(nominal + att.cost_increase)
    cand = att.candidates
    assert cand["argmax"].sum() == 1
    assert bool(cand.loc[cand["argmax"], "feasible"].iloc[0])
    assert (cand["value"][cand["feasible"]] <= att.value + 1e-12 * scale).all()


@FAST
@given(
    seed=SEEDS,
    protocol=PROTOCOLS,
    mu=st.floats(0.05, 0.95),
    eps=st.floats(0.0, 1.0),
    x_none=st.booleans(),
)
def test_shared_attack_is_the_grid_argmax(seed, protocol, mu, eps, x_none):
    d, x = draw(seed, shared=True, x_none=x_none)
    # the region is centred at the plant's nominal delivery (an off-centre region is an error)
    d = MPCDesign(d.plant.with_delivery(mu), d.horizon, d.Q, d.Omega, d.Psi)
    region = DetectionRegion(mu, eps)
    att = iid_attack(d, protocol, x, region)
    _check_against_grid(d, protocol, x, region, att)
    assert att.protocol is Protocol(protocol)
    assert isinstance(att.delivery, float)


def test_concave_interior_optimum_is_alpha_max():
    for d in concave_designs():
        region = DetectionRegion(float(d.plant.delivery[0]), 1.0)  # [0, 1]
        att = iid_attack(d, "udp", X0, region)
        am = alpha_max(d, X0)
        assert am is not None and 0.0 < am < 1.0
        assert att.delivery == pytest.approx(am)
        assert att.curvature == "concave"
        row = att.candidates[att.candidates["argmax"]].iloc[0]
        assert "alpha_max" in row["candidate"]
        _check_against_grid(d, "udp", X0, region, att)
        assert att.cost_increase > 0


def test_concave_alpha_max_outside_region_gives_nearest_bound():
    d = concave_designs()[0]
    region = DetectionRegion(0.9, 0.1)  # [0.8, 1.0]; alpha_max ~ 0.37 outside
    att = iid_attack(d, "udp", X0, region)
    assert att.delivery == pytest.approx(0.8)
    infeasible = att.candidates[~att.candidates["feasible"]]
    assert len(infeasible) == 1 and "alpha_max" in infeasible["candidate"].iloc[0]
    _check_against_grid(d, "udp", X0, region, att)


# ----------------------------------------------------------- optimal attack, independent
def _grid_max_2d(H, c, lo, hi, n=401):
    g0 = np.linspace(lo[0], hi[0], n)
    g1 = np.linspace(lo[1], hi[1], n)
    P0, P1 = np.meshgrid(g0, g1, indexing="ij")
    V = H[0, 0] * P0**2 + 2 * H[0, 1] * P0 * P1 + H[1, 1] * P1**2 + c[0] * P0 + c[1] * P1
    i = np.unravel_index(np.argmax(V), V.shape)
    return np.array([g0[i[0]], g1[i[1]]]), float(V.max())


@settings(max_examples=30, deadline=None)
@given(seed=SEEDS, protocol=PROTOCOLS, eps=st.floats(0.05, 0.6), x_none=st.booleans())
def test_independent_attack_vs_brute_force_m2(seed, protocol, eps, x_none):
    rng = np.random.default_rng(seed)
    d = random_design(rng, n=2, m=2, N=int(rng.integers(1, 4)), x_cov=x_none)
    x = None if x_none else rng.normal(size=2)
    region = DetectionRegion(d.plant.delivery, eps)
    att = iid_attack(d, protocol, x, region)
    lo, hi = region.bounds
    a = np.asarray(att.delivery)
    assert a.shape == (2,)
    assert np.all(a >= lo) and np.all(a <= hi)
    H, c, const = channel_quadratic(d, protocol, x)
    _, vmax = _grid_max_2d(H, c, lo, hi)
    scale = 1.0 + abs(vmax)
    assert att.value >= vmax - 1e-9 * scale  # never worse than the fine grid
    # ... and not better than the grid by more than the grid resolution allows
    step = float(np.max(hi - lo)) / 400
    lip = float(np.abs(2 * H).sum() + np.abs(c).sum())
    assert att.value <= vmax + lip * step + 1e-9 * scale
    assert att.value + const == pytest.approx(d.expected_cost(protocol, x, a), rel=1e-9, abs=1e-9)
    if att.curvature != "concave":
        assert "projected Newton" not in att.method  # the convex solver never sees one
    if protocol == "tcp":
        assert att.curvature in ("convex", "linear")  # H = Delta o U is PSD


@pytest.mark.parametrize("case", CONCAVE_INDEPENDENT, ids=lambda c: f"seed{c[0]}")
def test_concave_independent_solved_as_a_convex_qp(case):
    _, A, B, delivery, N, psi = case
    d = build(A, B, delivery, N, psi)
    region = DetectionRegion(delivery, 0.7)
    att = iid_attack(d, "udp", X0, region)
    assert att.curvature == "concave"
    assert att.method.startswith("concave box QP") and "KKT verified" in att.method
    H, c, _ = channel_quadratic(d, "udp", X0)
    assert np.linalg.eigvalsh(H).max() < 0
    lo, hi = region.bounds
    pgrid, vmax = _grid_max_2d(H, c, lo, hi, n=801)
    assert att.value >= vmax - 1e-9
    assert np.allclose(att.delivery, pgrid, atol=3e-3)
    # KKT of the concave maximum
    grad = 2 * H @ att.delivery + c
    free = (att.delivery > lo + 1e-9) & (att.delivery < hi - 1e-9)
    assert np.allclose(grad[free], 0.0, atol=1e-7)


def test_concave_independent_interior_point():
    _, A, B, delivery, N, psi = CONCAVE_INDEPENDENT[0]
    d = build(A, B, delivery, N, psi)
    att = iid_attack(d, "udp", X0, DetectionRegion(delivery, 0.7))
    H, c, _ = channel_quadratic(d, "udp", X0)
    assert np.allclose(att.delivery, np.linalg.solve(-2 * H, c), atol=1e-8)


def test_independent_m3_enumeration_matches_vertices_and_boxqp():
    rng = np.random.default_rng(7)
    d = random_design(rng, n=3, m=3, N=2)
    region = DetectionRegion(d.plant.delivery, 0.3)
    lo, hi = region.bounds
    for protocol in ("udp", "tcp"):
        att = iid_attack(d, protocol, None, region)
        H, c, _ = channel_quadratic(d, protocol, None)
        # random feasible points never beat it
        pts = lo + (hi - lo) * rng.uniform(size=(20000, 3))
        vals = np.einsum("ij,jk,ik->i", pts, H, pts) + pts @ c
        assert att.value >= vals.max() - 1e-9
        for bits in itertools.product((0, 1), repeat=3):
            v = np.where(np.array(bits) == 1, hi, lo)
            assert att.value >= v @ H @ v + c @ v - 1e-9
        try:
            from dosctl.boxqp import maximize_box_qp
        except ImportError:  # pragma: no cover
            continue
        res = maximize_box_qp(H, c, lo, hi)
        assert att.value == pytest.approx(res.value, rel=1e-6, abs=1e-8)


def test_to_pandas_rows():
    d = concave_designs()[0]
    s = iid_attack(d, "udp", X0, DetectionRegion(0.9, 0.2)).to_pandas()
    assert list(s.columns[:2]) == ["protocol", "delivery"] and len(s) == 1
    _, A, B, delivery, N, psi = CONCAVE_INDEPENDENT[0]
    di = build(A, B, delivery, N, psi)
    t = iid_attack(di, "udp", X0, DetectionRegion(delivery, 0.7)).to_pandas()
    assert {"delivery", "cost_increase", "method"} <= set(t.columns)


# ------------------------------------------------------------------------------- lemmas
@FAST
@given(seed=SEEDS, mu=st.floats(0.05, 0.95), eps=st.floats(0.01, 0.5))
def test_lem2_convex_or_linear_max_on_the_boundary(seed, mu, eps):
    d, x = draw(seed, shared=True, x_none=False)
    if curvature(d, "udp", x) == "concave":
        return
    lo, hi = (float(b[0]) for b in DetectionRegion(mu, eps).bounds)
    grid = np.linspace(lo, hi, 2001)
    vals = [direct(d, "udp", x, a) for a in (lo, hi)]
    t = scalar_attack_term(d, "udp", x)
    assert float(np.max(t.value(grid))) <= max(vals) + 1e-9 * (1 + abs(max(vals)))


def test_lem5_concave_max_among_candidates():
    for d in concave_designs():
        for eps in (0.05, 0.3, 0.6, 1.0):
            region = DetectionRegion(float(d.plant.delivery[0]), eps)
            att = iid_attack(d, "udp", X0, region)
            _check_against_grid(d, "udp", X0, region, att)


@FAST
@given(seed=SEEDS, x_none=st.booleans())
def test_lem1_corrected(seed, x_none):
    # Corrected lem1: inf over [0, 1) of f is strictly below f(mu) (f'(mu) < 0) ...
    d, x = draw(seed, shared=True, x_none=x_none)
    mu = float(d.plant.delivery[0])
    t = scalar_attack_term(d, "udp", x)
    grid = np.linspace(0.0, 1.0, 10001)[:-1]
    assert float(np.min(t.value(grid))) < float(t.value(mu))


def test_lem1_alpha_one_can_be_the_minimiser():
    # ... but alpha = 1 can minimise f over [0, 1] (paper plant, mu = 0.9): the printed claim
    # "alpha = 1 is not a minimising solution" fails; the erratum is recorded.
    from dosctl.paper.errata import errata, paper_variant

    d = paper_variant(0.9)
    x = d.plant.x_mean
    grid = np.linspace(0.0, 1.0, 10001)
    vals = [direct(d, "udp", x, a) for a in grid[::100]]  # 101 points, last is alpha = 1
    assert np.argmin(vals) == len(vals) - 1
    assert attack_term_derivative(d, "udp", x, 1.0) < 0
    table = errata()
    assert bool(table.loc[table["label"] == "lem1", "printed fails on witness"].iloc[0])


@FAST
@given(seed=SEEDS, shared=st.booleans(), x_none=st.booleans())
def test_lem4_tcp_convex(seed, shared, x_none):
    d, x = draw(seed, shared=shared, x_none=x_none)
    g2 = attack_term_second_derivative(d, "tcp", x)
    S = d.plant.second_moment if x is None else np.outer(x, x)
    Fx_norm = float(np.trace(d.F @ S @ d.F.T))
    assert g2 >= 0
    if Fx_norm > 1e-12:
        assert g2 > 0


# ------------------------------------------------------------------------------- policy
def test_policy_caches_by_direction():
    d = concave_designs()[0]
    region = DetectionRegion(0.9, 1.0)
    pol = IIDPolicy(d, "udp", region)
    m0 = pol(X0)
    assert m0.shape == (2,)
    assert np.allclose(m0, alpha_max(d, X0))
    assert np.allclose(pol(3.0 * X0), m0) and np.allclose(pol(-X0), m0)
    assert pol.hits == 2 and pol.misses == 1
    assert np.allclose(pol(np.zeros(2)), 0.9)  # no state, no incentive: the nominal means
    att = pol.attack(2 * X0)
    assert np.allclose(att.delivery, m0[0])
    # independent region
    _, A, B, delivery, N, psi = CONCAVE_INDEPENDENT[0]
    di = build(A, B, delivery, N, psi)
    pi = IIDPolicy(di, "udp", DetectionRegion(delivery, 0.7), cache_size=1)
    v = pi(X0)
    assert np.allclose(v, iid_attack(di, "udp", X0, DetectionRegion(delivery, 0.7)).delivery)
    pi(np.array([1.0, -1.0]))
    assert len(pi._cache) == 1
    assert "IIDPolicy" in repr(pi)


@FAST
@given(seed=SEEDS, protocol=PROTOCOLS)
def test_policy_feasible(seed, protocol):
    rng = np.random.default_rng(seed)
    d = random_design(rng, n=2, m=2, N=2)
    region = DetectionRegion(d.plant.delivery, 0.2)
    pol = IIDPolicy(d, protocol, region)
    lo, hi = region.bounds
    for _ in range(3):
        v = pol(rng.normal(size=2))
        assert np.all(v >= lo) and np.all(v <= hi)


# ------------------------------------------------------------------------------- errors
def test_errors_name_the_argument():
    d = concave_designs()[0]
    with pytest.raises(InputError, match="region"):
        iid_attack(d, "udp", X0, (0.0, 1.0))
    with pytest.raises(InputError, match="design"):
        iid_attack("not a design", "udp", X0, DetectionRegion(0.9, 0.1))
    with pytest.raises(InputError, match="shared channel"):
        iid_attack(d, "udp", X0, DetectionRegion([0.9, 0.9], 0.1))
    _, A, B, delivery, N, psi = CONCAVE_INDEPENDENT[0]
    di = build(A, B, delivery, N, psi)
    with pytest.raises(DimensionError, match="dim 2"):
        iid_attack(di, "udp", X0, DetectionRegion([0.9, 0.8, 0.5], 0.1))
    with pytest.raises(DimensionError, match="x"):
        iid_attack(di, "udp", [1.0, 2.0, 3.0], DetectionRegion(delivery, 0.1))
    with pytest.raises(DimensionError, match="region"):
        IIDPolicy(di, "udp", DetectionRegion([0.9, 0.8, 0.5], 0.1))
