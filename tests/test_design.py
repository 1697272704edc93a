"""Foundation: horizon matrices, operator laws and expected costs vs independent computations."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dosctl import MPCDesign, Protocol

from .helpers import random_design


def rollout(design: MPCDesign, x: np.ndarray, u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Roll X_{k+1} = A X_k + B u_k + w_k forward N steps; return the stacked states."""
    A, B = design.plant.A, design.plant.B
    n, m = B.shape
    states = []
    for k in range(design.horizon):
        x = A @ x + B @ u[k * m : (k + 1) * m] + w[k * n : (k + 1) * n]
        states.append(x)
    return np.concatenate(states)


def horizon_cost(design: MPCDesign, x: np.ndarray, ups: np.ndarray, v: np.ndarray) -> float:
    """Noise-free horizon cost of eq4 for one delivery pattern v (0/1 per input and step)."""
    chi = rollout(design, x, v * ups, np.zeros(design.horizon * design.plant.n))
    vu = v * ups
    return float(x @ design.Q @ x + chi @ design.Omega @ chi + vu @ design.Psi @ vu)


def noise_term(design: MPCDesign) -> float:
    """E[noise part of chi' Omega chi] from the state-covariance recursion P+ = A P A' + Sw."""
    n, A = design.plant.n, design.plant.A
    P = np.zeros((n, n))
    total = 0.0
    for k in range(design.horizon):
        P = A @ P @ A.T + design.plant.noise_cov
        total += float(np.trace(design.Omega[k * n : (k + 1) * n, k * n : (k + 1) * n] @ P))
    return total


def enumerate_cost(design: MPCDesign, protocol: str, x: np.ndarray, means: np.ndarray) -> float:
    """Exact expectation by enumerating every delivery pattern under the channel model."""
    ups = design.control_law(protocol, x)
    N, m = design.horizon, design.plant.m
    shared = design.plant.shared_channel
    k = N if shared else N * m
    p = means[:, 0] if shared else means.ravel()
    total = 0.0
    for bits in itertools.product((0.0, 1.0), repeat=k):
        b = np.array(bits)
        prob = float(np.prod(np.where(b == 1.0, p, 1.0 - p)))
        v = np.repeat(b, m) if shared else b
        total += prob * horizon_cost(design, x, ups, v)
    return total + noise_term(design)


@pytest.mark.parametrize("seed", range(5))
def test_prediction_matrices_match_rollout(seed: int) -> None:
    rng = np.random.default_rng(seed)
    d = random_design(rng, n=3, m=2, N=4)
    x = rng.normal(size=3)
    u = rng.normal(size=8)
    w = rng.normal(size=12)
    np.testing.assert_allclose(d.Phi @ x + d.Gamma @ u + d.Lambda @ w, rollout(d, x, u, w))
    np.testing.assert_allclose(d.Delta_Gamma, d.Gamma.T @ d.Omega @ d.Gamma)
    np.testing.assert_allclose(d.F, d.Gamma.T @ d.Omega @ d.Phi)
    np.testing.assert_allclose(d.Vbar, np.kron(np.eye(4), np.diag(d.plant.delivery)))


@pytest.mark.parametrize("shared", [False, True])
@pytest.mark.parametrize("protocol", ["tcp", "udp"])
@pytest.mark.parametrize("seed", range(4))
def test_exact_expected_cost_matches_enumeration(shared: bool, protocol: str, seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    d = random_design(rng, n=2, m=2, N=3, shared=shared)
    x = rng.normal(size=2)
    if shared:
        means = np.repeat(rng.uniform(0, 1, size=(3, 1)), 2, axis=1)
    else:
        means = rng.uniform(0, 1, size=(3, 2))
    expected = enumerate_cost(d, protocol, x, means)
    assert d.exact_expected_cost(protocol, x, means) == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize("seed", range(6))
def test_udp_formula_is_exact_for_independent_channels(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    d = random_design(rng, n=2, m=2, N=3)
    x = rng.normal(size=2)
    for attack in (None, 0.3, rng.uniform(size=2), rng.uniform(size=(3, 2))):
        assert d.expected_cost("udp", x, attack) == pytest.approx(
            d.exact_expected_cost("udp", x, attack), rel=1e-12
        )


def test_tcp_model_and_shared_channel_differ_from_exact() -> None:
    rng = np.random.default_rng(7)
    d = random_design(rng, n=2, m=2, N=3)
    x = rng.normal(size=2)
    # the TCP model drops sum_i DG_ii U_ii a_i (1 - a_i), a strictly positive term
    U = np.outer(d.control_law("tcp", x), d.control_law("tcp", x))
    a = d.attack_means(0.4).ravel()
    dropped = float(np.sum(np.diag(d.Delta_Gamma) * np.diag(U) * a * (1 - a)))
    gap = d.exact_expected_cost("tcp", x, 0.4) - d.expected_cost("tcp", x, 0.4)
    assert gap == pytest.approx(dropped, rel=1e-10)
    assert dropped > 0
    ds = random_design(np.random.default_rng(8), n=2, m=2, N=3, shared=True)
    assert abs(ds.exact_expected_cost("udp", x, 0.4) - ds.expected_cost("udp", x, 0.4)) > 1e-6


@pytest.mark.parametrize("protocol", ["tcp", "udp"])
def test_attack_quadratic_equals_expected_cost(protocol: str) -> None:
    rng = np.random.default_rng(11)
    d = random_design(rng, n=3, m=2, N=4)
    x = rng.normal(size=3)
    q = d.attack_quadratic(protocol, x)
    for _ in range(5):
        a = rng.uniform(size=(4, 2))
        assert q.value(a.ravel()) == pytest.approx(d.expected_cost(protocol, x, a), rel=1e-12)


@pytest.mark.parametrize("protocol", ["tcp", "udp"])
def test_expectation_over_initial_state_is_sigma_point_average(protocol: str) -> None:
    # sigma points m +- sqrt(n) L e_i, weights 1/(2n), integrate quadratics exactly
    rng = np.random.default_rng(12)
    d = random_design(rng, n=3, m=2, N=3, x_cov=True)
    n = 3
    Lc = np.linalg.cholesky(d.plant.x_cov + 1e-14 * np.eye(n))
    pts = [d.plant.x_mean + s * np.sqrt(n) * Lc[:, i] for i in range(n) for s in (1, -1)]
    for attack in (None, 0.2):
        avg = np.mean([d.exact_expected_cost(protocol, p, attack) for p in pts])
        assert d.exact_expected_cost(protocol, None, attack) == pytest.approx(avg, rel=1e-10)
        avg = np.mean([d.expected_cost(protocol, p, attack) for p in pts])
        assert d.expected_cost(protocol, None, attack) == pytest.approx(avg, rel=1e-10)


def test_laws_minimise_their_nominal_costs() -> None:
    # eq:Upsilon: the TCP law minimises the TCP model, the UDP law the (exact) UDP cost
    rng = np.random.default_rng(13)
    d = random_design(rng, n=2, m=2, N=3)
    x = rng.normal(size=2)
    vbar = np.diag(d.Vbar)
    DG, Fx = d.Delta_Gamma, d.F @ x

    def tcp_model(y: np.ndarray) -> float:
        return float(y @ np.diag(vbar) @ (2 * Fx + (DG @ np.diag(vbar) + d.Psi) @ y))

    def udp_exact(y: np.ndarray) -> float:
        G = DG @ np.diag(vbar) + d.Psi + np.diag(np.diag(DG)) @ np.diag(1 - vbar)
        return float(y @ np.diag(vbar) @ (2 * Fx + G @ y))

    for protocol, fun in (("tcp", tcp_model), ("udp", udp_exact)):
        y0 = d.control_law(protocol, x)
        for _ in range(20):
            dy = rng.normal(size=y0.size) * 1e-3
            assert fun(y0 + dy) >= fun(y0) - 1e-12
        assert np.allclose(y0, -np.linalg.solve(d.gain(protocol), Fx))


def test_feedback_gain_is_first_block() -> None:
    d = random_design(np.random.default_rng(14), n=2, m=2, N=4)
    x = np.array([0.3, -1.2])
    np.testing.assert_allclose(-d.feedback_gain(Protocol.UDP) @ x, d.control_law("UDP", x)[:2])


@st.composite
def designs(draw: st.DrawFn) -> MPCDesign:
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(1, 3))
    m = draw(st.integers(1, n))
    N = draw(st.integers(1, 3))
    shared = draw(st.booleans())
    return random_design(np.random.default_rng(seed), n=n, m=m, N=N, shared=shared)


@settings(max_examples=30, deadline=None)
@given(designs(), st.sampled_from(["tcp", "udp"]), st.floats(0.0, 1.0))
def test_property_exact_cost_matches_enumeration(d: MPCDesign, protocol: str, p: float) -> None:
    x = np.linspace(1.0, -0.5, d.plant.n)
    means = np.full((d.horizon, d.plant.m), p)
    assert d.exact_expected_cost(protocol, x, p) == pytest.approx(
        enumerate_cost(d, protocol, x, means), rel=1e-9, abs=1e-9
    )
