"""Tests of dosctl.loop.closedloop: exact moments, mean-square stability, Monte Carlo simulation."""

from __future__ import annotations

import itertools

import control
import numpy as np
import pandas as pd
import pytest

from dosctl import MPCDesign, NetworkedPlant, load_system
from dosctl.errors import DimensionError, InputError, ProbabilityError, ProtocolError
from dosctl.loop.closedloop import ATTACK_RESOLVERS, _simulate_loop, simulate
from dosctl.loop.moments import (
    critical_delivery,
    expected_closed_loop_cost,
    mean_square_stable,
    second_moment_operator,
    spectral_radius,
)
from dosctl.monitors import RunningMeanMonitor
from dosctl.monitors.detection import DetectionRegion

from .helpers import random_design

CFG = load_system()
PAPER = CFG.designs  # {"shared": ..., "independent": ...}


def scalar_design(
    a: float, b: float, p0: float, psi: float, *, N: int = 1, omega: float = 1.0
) -> MPCDesign:
    sys = control.ss([[a]], [[b]], [[1.0]], [[0.0]], True)
    plant = NetworkedPlant(sys, p0, [[0.01]], x_mean=[1.0], x_cov=[[0.04]])
    return MPCDesign(plant, N, [[1.0]], [[omega]], [[psi]])


def stable_random_design(seed: int, *, shared: bool, m: int = 2) -> MPCDesign:
    rng = np.random.default_rng(seed)
    while True:
        d = random_design(rng, n=3, m=m, N=3, shared=shared, x_cov=True)
        if all(spectral_radius(d, p) < 0.9 for p in ("tcp", "udp")):
            return d


# --------------------------------------------------------------------------- operator


@pytest.mark.parametrize("shared", [True, False])
@pytest.mark.parametrize("protocol", ["tcp", "udp"])
def test_operator_equals_enumeration_over_deliveries(shared: bool, protocol: str) -> None:
    d = stable_random_design(1 if shared else 2, shared=shared, m=3)
    A, B, m = d.plant.A, d.plant.B, d.plant.m
    K = d.feedback_gain(protocol)
    p = np.full(m, 0.55) if shared else np.array([0.3, 0.6, 0.9])
    expect = np.zeros((A.shape[0] ** 2,) * 2)
    outcomes = (
        [np.zeros(m), np.ones(m)]
        if shared
        else [np.array(v) for v in itertools.product((0, 1), repeat=m)]
    )
    for v in outcomes:
        prob = (p[0] if v[0] else 1 - p[0]) if shared else np.prod(np.where(v == 1, p, 1 - p))
        Acl = A - B @ np.diag(v) @ K
        expect += prob * np.kron(Acl, Acl)
    L = second_moment_operator(d, protocol, p[0] if shared else p)
    np.testing.assert_allclose(L, expect, atol=1e-12)


@pytest.mark.parametrize("channel", ["shared", "independent"])
def test_recursion_matches_operator(channel: str) -> None:
    d = PAPER[channel]
    p = 0.5 if channel == "shared" else [0.5, 0.2]
    mom = expected_closed_loop_cost(d, "udp", p, steps=5)
    L = second_moment_operator(d, "udp", p)
    Sw = d.plant.noise_cov.ravel()
    for k in range(5):
        np.testing.assert_allclose(
            mom.second_moment[k + 1].ravel(), L @ mom.second_moment[k].ravel() + Sw, atol=1e-13
        )


def test_moments_structure_and_initial_state() -> None:
    d = PAPER["independent"]
    mom = expected_closed_loop_cost(d, "tcp", steps=7)
    assert mom.mean.shape == (8, 2) and mom.cov.shape == (8, 2, 2)
    assert mom.stage_cost.shape == (7,) and mom.cumulative_cost.shape == (7,)
    np.testing.assert_allclose(mom.mean[0], d.plant.x_mean)
    np.testing.assert_allclose(mom.cov[0], d.plant.x_cov)
    np.testing.assert_allclose(mom.cumulative_cost, np.cumsum(mom.stage_cost))
    assert mom.terminal_cost == pytest.approx(mom.cumulative_cost[-1])
    # stage 0 is deterministic from x0: x0'Q x0 + sum psi p (K x0)^2
    x0 = d.plant.x_mean
    u = d.feedback_gain("tcp") @ x0
    l0 = x0 @ d.Q @ x0 + np.sum(np.diag(d.Psi)[:2] * d.plant.delivery * u**2)
    assert mom.stage_cost[0] == pytest.approx(l0, rel=1e-14)
    # x0 given: known state unless x_cov is given too
    m2 = expected_closed_loop_cost(d, "tcp", x0=[2.0, -1.0], steps=3)
    np.testing.assert_allclose(m2.cov[0], 0.0)
    m3 = expected_closed_loop_cost(d, "tcp", x0=[2.0, -1.0], x_cov=0.1 * np.eye(2), steps=3)
    np.testing.assert_allclose(m3.cov[0], 0.1 * np.eye(2))
    df = mom.to_pandas()
    assert list(df.columns) == [
        "step",
        "mean_0",
        "mean_1",
        "cov_0_0",
        "cov_0_1",
        "cov_1_1",
        "stage_cost",
        "cumulative_cost",
    ]
    assert len(df) == 8 and np.isnan(df["stage_cost"].iloc[-1])


def test_shared_vs_independent_second_moment_of_v() -> None:
    # with p in (0, 1) the shared channel correlates the inputs: second moments differ
    d_sh = PAPER["shared"]
    d_in = NetworkedPlant(
        d_sh.plant.sys,
        [0.7, 0.7],
        d_sh.plant.noise_cov,
        x_mean=d_sh.plant.x_mean,
        x_cov=d_sh.plant.x_cov,
    )
    d_in2 = MPCDesign(d_in, d_sh.horizon, d_sh.Q, d_sh.Omega, d_sh.Psi)
    np.testing.assert_allclose(d_in2.feedback_gain("tcp"), d_sh.feedback_gain("tcp"))
    a = expected_closed_loop_cost(d_sh, "tcp", steps=10)
    b = expected_closed_loop_cost(d_in2, "tcp", steps=10)
    np.testing.assert_allclose(a.mean, b.mean, atol=1e-14)  # means agree
    assert not np.allclose(a.second_moment[2:], b.second_moment[2:])


# --------------------------------------------------------------------------- Monte Carlo


CASES = [
    ("shared", "tcp", "fixed"),
    ("shared", "udp", "fixed"),
    ("independent", "tcp", "fixed"),
    ("independent", "udp", "fixed"),
    ("shared", "tcp", "per-step"),
    ("shared", "udp", "per-step"),
    ("independent", "tcp", "per-step"),
    ("independent", "udp", "per-step"),
    ("random-shared", "udp", "fixed"),
    ("random-independent", "tcp", "per-step"),
]


def case_delivery(design: MPCDesign, kind: str, steps: int) -> object:
    m = design.plant.m
    rng = np.random.default_rng(7)
    if design.plant.shared_channel:
        if kind == "fixed":
            return 0.55
        return np.repeat(rng.uniform(0.3, 0.9, size=(steps, 1)), m, axis=1)
    if kind == "fixed":
        return np.linspace(0.4, 0.8, m)
    return rng.uniform(0.2, 0.95, size=(steps, m))


def case_design(channel: str) -> MPCDesign:
    if channel.startswith("random"):
        return stable_random_design(11, shared=channel.endswith("shared"))
    return PAPER[channel]


@pytest.mark.parametrize(("channel", "protocol", "kind"), CASES)
def test_mc_cost_within_ci_of_exact(channel: str, protocol: str, kind: str) -> None:
    steps, R = 30, 4000
    d = case_design(channel)
    delivery = case_delivery(d, kind, steps)
    exact = expected_closed_loop_cost(d, protocol, delivery, steps=steps)
    sim = simulate(d, protocol, delivery, steps=steps, realizations=R, seed=2024)
    lo, hi = sim.terminal_cost_ci(0.99)
    assert lo <= exact.terminal_cost <= hi, (lo, exact.terminal_cost, hi)
    # and at an intermediate step
    c = sim.cumulative_cost[:, 9]
    half = 2.5758 * c.std(ddof=1) / np.sqrt(R)
    assert abs(c.mean() - exact.cumulative_cost[9]) <= half


@pytest.mark.parametrize("channel", ["shared", "independent"])
@pytest.mark.parametrize("protocol", ["tcp", "udp"])
def test_mc_mean_and_covariance(channel: str, protocol: str) -> None:
    steps, R = 12, 20000
    d = stable_random_design(5, shared=channel == "shared")
    delivery = case_delivery(d, "fixed", steps)
    exact = expected_closed_loop_cost(d, protocol, delivery, steps=steps)
    sim = simulate(d, protocol, delivery, steps=steps, realizations=R, seed=99)
    z = 4.0  # ~ 99.99% per entry; many entries are tested
    for k in (1, 4, 12):
        X = sim.states[:, k]
        se = X.std(axis=0, ddof=1) / np.sqrt(R)
        assert np.all(np.abs(X.mean(axis=0) - exact.mean[k]) <= z * se + 1e-12)
        prods = X[:, :, None] * X[:, None, :]
        se2 = prods.std(axis=0, ddof=1) / np.sqrt(R)
        assert np.all(np.abs(prods.mean(axis=0) - exact.second_moment[k]) <= z * se2 + 1e-12)
        np.testing.assert_allclose(
            np.cov(X.T), exact.cov[k], rtol=0.1, atol=0.05 * np.abs(exact.cov[k]).max()
        )


# --------------------------------------------------------------------------- stability


def test_mean_square_stability_vs_recursion_growth() -> None:
    d = PAPER["shared"]
    pc = critical_delivery(d, "udp")
    for p, stable in ((pc * 0.5, False), (min(1.0, pc + 0.2), True)):
        assert mean_square_stable(d, "udp", p) is stable
        rho = spectral_radius(d, "udp", p)
        mom = expected_closed_loop_cost(d, "udp", p, steps=400)
        tr = np.trace(mom.second_moment, axis1=1, axis2=2)
        if stable:
            assert rho < 1
            assert abs(tr[-1] - tr[-2]) < 1e-9 * tr[-1]  # converged to the stationary value
        else:
            assert rho > 1
            assert tr[-1] / tr[-2] == pytest.approx(rho, rel=1e-6)  # grows like rho^k
    # at the critical delivery the spectral radius crosses 1
    assert spectral_radius(d, "udp", pc) == pytest.approx(1.0, abs=1e-8)


@pytest.mark.parametrize("protocol", ["tcp", "udp"])
@pytest.mark.parametrize(
    ("a", "b", "p0", "psi", "N"),
    [
        (1.25, 0.8, 0.7, 0.5, 3),
        (1.6, 1.0, 0.6, 2.0, 2),
        (2.0, 0.5, 0.9, 0.01, 2),
        (1.5, 2.0, 0.8, 0.1, 4),
    ],
)
def test_critical_delivery_scalar_closed_form(
    protocol: str, a: float, b: float, p0: float, psi: float, N: int
) -> None:
    # x+ = a x - b v k x: E[x^2] multiplier a^2 - 2 a b k p + b^2 k^2 p
    d = scalar_design(a, b, p0, psi, N=N)
    k = float(d.feedback_gain(protocol)[0, 0])
    slope = 2 * a * b * k - b**2 * k**2
    for p in (0.0, 0.3, 1.0):
        assert spectral_radius(d, protocol, p) == pytest.approx(a**2 - slope * p, rel=1e-12)
    assert slope > 0 and a**2 - slope < 1  # stable at p = 1 for these designs
    expect = (a**2 - 1) / slope
    assert critical_delivery(d, protocol) == pytest.approx(expect, abs=1e-9)


def test_critical_delivery_stable_for_all_p() -> None:
    d = scalar_design(0.9, 1.0, 0.7, 1.0)
    assert critical_delivery(d, "udp") == 0.0
    assert critical_delivery(d, "tcp") == 0.0


def test_critical_delivery_meets_schenato_bound() -> None:
    # Deadbeat scalar gain (b k = a): the fixed-gain critical delivery equals the TCP-LQG
    # bound 1 - 1/a^2 of Schenato et al. (2007).  TCP-like N = 1: K = b a / (psi + p0 b^2).
    d = scalar_design(1.25, 1.0, 0.7, 0.3)
    assert float(d.feedback_gain("tcp")[0, 0]) == pytest.approx(1.25)
    assert critical_delivery(d, "tcp") == pytest.approx(1 - 1 / 1.25**2, abs=1e-9)
    # No fixed gain beats the bound on a shared channel: rho(p) >= (1 - p) rho(A)^2.
    A = PAPER["shared"].plant.A
    rhoA = max(abs(np.linalg.eigvals(A)))
    bound = 1 - 1 / rhoA**2
    assert bound == pytest.approx(0.0634, abs=1e-4)  # Schenato et al. 2007: nu > 1 - 1/rho(A)^2
    for proto in ("tcp", "udp"):
        assert critical_delivery(PAPER["shared"], proto) >= bound
        # independent channels (m = 2): rho(p) >= (1 - p)^2 rho(A)^2
        assert critical_delivery(PAPER["independent"], proto) >= 1 - 1 / rhoA
    for seed in range(5):
        rng = np.random.default_rng(seed)
        dd = random_design(rng, n=3, m=2, N=3, shared=True)
        rA = max(abs(np.linalg.eigvals(dd.plant.A)))
        for proto in ("tcp", "udp"):
            try:
                pc = critical_delivery(dd, proto)
            except InputError:
                continue  # unstable even at p = 1
            assert pc >= max(0.0, 1 - 1 / rA**2) - 1e-9


@pytest.mark.parametrize("channel", ["shared", "independent"])
@pytest.mark.parametrize("protocol", ["tcp", "udp"])
def test_spectral_radius_monotone_on_paper_system(channel: str, protocol: str) -> None:
    # the monotonicity assumption behind a single critical delivery, checked numerically
    d = PAPER[channel]
    rhos = [spectral_radius(d, protocol, p) for p in np.linspace(0, 1, 101)]
    assert np.all(np.diff(rhos) < 0)
    pc = critical_delivery(d, protocol)
    assert not mean_square_stable(d, protocol, max(0.0, pc - 1e-6))
    assert mean_square_stable(d, protocol, pc + 1e-6)


def test_critical_delivery_unstable_at_full_delivery_raises() -> None:
    # The paper's TCP-like law with a tiny input weight over-corrects by 1/p0 (K ~ a / (b p0)):
    # more delivery makes the loop worse and even p = 1 is not mean-square stable.
    d = scalar_design(1.25, 1.0, 0.3, 1e-3)
    assert float(d.feedback_gain("tcp")[0, 0]) == pytest.approx(1.25 / 0.3, rel=1e-2)
    with pytest.raises(
        InputError, match=r"not mean-square stable even with perfect delivery \(p = 1\)"
    ):
        critical_delivery(d, "tcp")
    assert spectral_radius(d, "tcp", 1.0) > spectral_radius(d, "tcp", 0.3) > 1


# --------------------------------------------------------------------------- simulation


def test_same_seed_same_numbers() -> None:
    d = PAPER["independent"]
    a = simulate(d, "udp", steps=20, realizations=50, seed=3)
    b = simulate(d, "udp", steps=20, realizations=50, seed=3)
    c = simulate(d, "udp", steps=20, realizations=50, seed=4)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.delivered, b.delivered)
    assert a.terminal_cost == b.terminal_cost
    assert not np.array_equal(a.states, c.states)
    g = simulate(d, "udp", steps=20, realizations=50, seed=np.random.default_rng(3))
    np.testing.assert_array_equal(a.states, g.states)


def policy_attack(k: int, X: np.ndarray) -> np.ndarray:
    """A state-feedback attacker: drop more when the first state is large."""
    hi = np.abs(X[:, 0]) > 0.5
    p = np.where(hi, 0.4, 0.8)
    return np.column_stack([p, np.full_like(p, 0.01)])


def shared_policy(k: int, X: np.ndarray) -> np.ndarray:
    p = np.where(np.abs(X[:, 0]) > 0.5, 0.6, 0.8)
    return np.column_stack([p, p])


@pytest.mark.parametrize(
    ("channel", "attack"),
    [
        ("shared", "nominal"),
        ("independent", "nominal"),
        ("shared", 0.65),
        ("independent", [0.6, 0.11]),
        ("independent", "per-step"),
        ("independent", "policy"),
        ("shared", "policy"),
    ],
)
def test_vectorised_equals_loop(channel: str, attack: object) -> None:
    d = (
        stable_random_design(3, shared=channel == "shared")
        if attack == "nominal"
        else PAPER[channel]
    )
    steps, R = 15, 25
    if attack == "per-step":
        attack = np.random.default_rng(0).uniform(0.2, 0.9, size=(steps, 2))
    elif attack == "policy":
        attack = policy_attack if channel == "independent" else shared_policy
    region = DetectionRegion(d.plant.channel_delivery, 0.1)
    kw = {"steps": steps, "realizations": R, "seed": 17, "monitor": RunningMeanMonitor(region, burn_in=5)}
    a = simulate(d, "udp", attack, **kw)  # type: ignore[arg-type]
    b = _simulate_loop(d, "udp", attack, **kw)  # type: ignore[arg-type]
    np.testing.assert_array_equal(a.delivered, b.delivered)
    np.testing.assert_allclose(a.states, b.states, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.inputs, b.inputs, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.stage_cost, b.stage_cost, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(a.means, b.means)
    assert a.alarms is not None and b.alarms is not None
    np.testing.assert_array_equal(a.alarms.alarm, b.alarms.alarm)


def test_simulation_fields_and_monitor() -> None:
    d = PAPER["independent"]
    region = DetectionRegion([0.7, 0.01], 0.1)
    sim = simulate(
        d,
        "tcp",
        [0.65, 0.05],
        steps=40,
        realizations=30,
        seed=1,
        monitor=RunningMeanMonitor(region, burn_in=10),
    )
    R, T = 30, 40
    assert sim.states.shape == (R, T + 1, 2)
    assert sim.delivered.shape == (R, T, 2) and sim.delivered.dtype == bool
    assert sim.running_delivery.shape == (R, T, 2)
    np.testing.assert_allclose(
        sim.running_delivery, np.cumsum(sim.delivered, axis=1) / np.arange(1, T + 1)[None, :, None]
    )
    np.testing.assert_allclose(sim.cumulative_cost, np.cumsum(sim.stage_cost, axis=1))
    assert sim.terminal_cost == pytest.approx(sim.cumulative_cost[:, -1].mean())
    np.testing.assert_allclose(sim.means, np.broadcast_to([0.65, 0.05], (R, T, 2)))
    assert sim.alarms is not None
    assert sim.alarms.alarm.shape == (R, T) and not sim.alarms.alarm[:, :10].any()
    lo, hi = sim.terminal_cost_ci()
    assert lo < sim.terminal_cost < hi
    lo95, hi95 = sim.terminal_cost_ci(0.95)
    assert lo < lo95 < hi95 < hi
    df = sim.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == R * (T + 1)
    for col in (
        "realization",
        "step",
        "state_0",
        "state_1",
        "delivered_0",
        "running_delivery_1",
        "stage_cost",
        "cumulative_cost",
        "alarm",
    ):
        assert col in df.columns
    row = df[(df.realization == 3) & (df.step == 5)].iloc[0]
    assert row["state_1"] == sim.states[3, 5, 1]
    assert row["cumulative_cost"] == sim.cumulative_cost[3, 5]
    assert simulate(d, "tcp", steps=3, realizations=2).alarms is None
    # shared channel: one draw gates all inputs
    sh = simulate(PAPER["shared"], "udp", steps=30, realizations=40, seed=0)
    assert np.array_equal(sh.delivered[..., 0], sh.delivered[..., 1])
    # x0 given: every realisation starts there; (R, n) per realisation
    s1 = simulate(d, "tcp", x0=[3.0, -1.0], steps=2, realizations=4)
    np.testing.assert_allclose(s1.states[:, 0], [[3.0, -1.0]] * 4)
    X0 = np.arange(8.0).reshape(4, 2)
    np.testing.assert_allclose(simulate(d, "tcp", x0=X0, steps=2, realizations=4).states[:, 0], X0)


def test_x0_drawn_from_plant_distribution() -> None:
    d = stable_random_design(8, shared=False)
    sim = simulate(d, "udp", steps=1, realizations=40000, seed=5)
    X0 = sim.states[:, 0]
    np.testing.assert_allclose(
        X0.mean(axis=0), d.plant.x_mean, atol=4 * np.sqrt(np.diag(d.plant.x_cov).max() / 40000)
    )
    np.testing.assert_allclose(np.cov(X0.T), d.plant.x_cov, atol=0.05 * np.abs(d.plant.x_cov).max())


def test_attack_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    d = PAPER["independent"]
    seen: list[object] = []

    def resolver(design: MPCDesign, protocol: object, region: object) -> object:
        seen.append((design, protocol, region))
        return lambda k, X: np.array([0.6, 0.0])

    monkeypatch.setitem(ATTACK_RESOLVERS, "iid", resolver)
    monkeypatch.setitem(ATTACK_RESOLVERS, "nonstationary", lambda d_, p_, r_: [0.65, 0.02])
    region = DetectionRegion([0.7, 0.01], 0.1)
    sim = simulate(d, "udp", "iid", steps=5, realizations=3, region=region)
    assert np.all(sim.means == [0.6, 0.0])
    assert seen[0][2] == region
    mon = RunningMeanMonitor(region, epsilon_schedule=lambda k: max(0.1, 1 / k))
    simulate(d, "udp", "iid", steps=5, realizations=3, monitor=mon)
    assert seen[1][2] == mon.effective_region(5)
    sim2 = simulate(d, "udp", "nonstationary", steps=5, realizations=3)
    assert np.all(sim2.means == [0.65, 0.02])
    with pytest.raises(
        InputError,
        match=r"unknown attack; expected one of: iid, nominal, nonstationary.*found 'bogus'",
    ):
        simulate(d, "udp", "bogus", steps=5, realizations=3)


def test_progress_is_quiet_by_default(capsys: pytest.CaptureFixture[str]) -> None:
    d = PAPER["shared"]
    simulate(d, "tcp", steps=5, realizations=10)
    simulate(d, "tcp", steps=5, realizations=10, progress=False)
    assert capsys.readouterr().err == ""
    simulate(d, "tcp", steps=5, realizations=10, progress=True)
    assert "simulate" in capsys.readouterr().err


# --------------------------------------------------------------------------- errors


def test_bad_inputs() -> None:
    d = PAPER["independent"]
    sh = PAPER["shared"]
    with pytest.raises(InputError, match="design must be a dosctl.MPCDesign; found str"):
        expected_closed_loop_cost("d", "tcp", steps=3)  # type: ignore[arg-type]
    with pytest.raises(ProtocolError, match="protocol must be 'tcp' or 'udp'"):
        simulate(d, "quic", steps=3)
    with pytest.raises(InputError, match="steps must be an integer >= 1; found 0"):
        expected_closed_loop_cost(d, "tcp", steps=0)
    with pytest.raises(InputError, match="realizations must be an integer >= 1; found 0"):
        simulate(d, "tcp", steps=3, realizations=0)
    with pytest.raises(DimensionError, match=r"delivery has the wrong length; expected 2.*found 3"):
        expected_closed_loop_cost(d, "tcp", [0.5, 0.5, 0.5], steps=3)
    with pytest.raises(
        DimensionError, match=r"per-step schedule must have shape \(3, 2\); found \(4, 2\)"
    ):
        expected_closed_loop_cost(d, "tcp", np.full((4, 2), 0.5), steps=3)
    with pytest.raises(ProbabilityError, match=r"delivery must lie in \[0, 1\].*1.5"):
        expected_closed_loop_cost(d, "tcp", 1.5, steps=3)
    with pytest.raises(InputError, match="one delivery mean per step on a shared channel"):
        expected_closed_loop_cost(sh, "tcp", [0.5, 0.6], steps=3)
    with pytest.raises(InputError, match="one delivery mean per step on a shared channel"):
        simulate(sh, "tcp", lambda k, X: np.array([0.5, 0.6]), steps=3)
    with pytest.raises(
        DimensionError,
        match=r"attack policy output at step 0 must have shape \(5, 2\) or \(2,\); found \(3,\)",
    ):
        simulate(d, "tcp", lambda k, X: np.ones(3), steps=3, realizations=5)
    with pytest.raises(ProbabilityError, match="attack policy output at step 0 must lie in"):
        simulate(d, "tcp", lambda k, X: np.full(2, -0.1), steps=3, realizations=5)
    with pytest.raises(
        DimensionError, match=r"x0 must have shape \(2,\) or \(5, 2\); found \(3,\)"
    ):
        simulate(d, "tcp", x0=[1.0, 2.0, 3.0], steps=3, realizations=5)
    with pytest.raises(DimensionError, match=r"x0 must have shape \(2,\); found \(3,\)"):
        expected_closed_loop_cost(d, "tcp", x0=[1.0, 2.0, 3.0], steps=3)
    with pytest.raises(InputError, match="x_cov must be symmetric positive semidefinite"):
        expected_closed_loop_cost(d, "tcp", x0=[1.0, 2.0], x_cov=-np.eye(2), steps=3)
    with pytest.raises(
        DimensionError, match=r"delivery must be stationary here.*found shape \(3, 2\)"
    ):
        spectral_radius(d, "tcp", np.full((3, 2), 0.5))
    with pytest.raises(
        InputError, match="region must be a DetectionRegion or None; found float"
    ):
        simulate(d, "tcp", steps=3, region=0.1)  # type: ignore[arg-type]
    with pytest.raises(ProbabilityError, match=r"level must lie in \(0, 1\); found 1.5"):
        simulate(d, "tcp", steps=3, realizations=3).terminal_cost_ci(1.5)
    with pytest.raises(InputError, match="grid must be an integer >= 2"):
        critical_delivery(d, "tcp", grid=1)


def test_bench_simulation_small() -> None:
    from benchmarks.bench_closedloop import TARGET_LOOP_RATIO, bench_simulation

    df = bench_simulation(steps=10, realizations=40, repeats=1)
    assert list(df["method"].str.split().str[0]) == [
        "simulate",
        "_simulate_loop",
        "expected_closed_loop_cost",
    ]
    assert df.attrs["max_abs_diff"] < 1e-10
    assert df.attrs["exact_within_ci"]
    assert df.attrs["target_loop_ratio"] == TARGET_LOOP_RATIO
    assert df.attrs["loop_ratio"] > 1.0  # the >= 50x target is measured at full size
    assert df["terminal_cost"].iloc[0] == pytest.approx(df["terminal_cost"].iloc[1], rel=1e-12)


def test_receding_law_without_terminal_cost_can_be_unstable_on_a_perfect_channel() -> None:
    # x+ = 2x + 0.5 v u, UDP-like, N = 4, Psi = 0.1, nominal delivery 0.9: the first block of
    # the horizon law does not stabilise the loop even when every packet is delivered
    d = scalar_design(2.0, 0.5, 0.9, 0.1, N=4)
    k = float(d.feedback_gain("udp")[0, 0])
    rho = spectral_radius(d, "udp", 1.0)
    assert rho == pytest.approx((2.0 - 0.5 * k) ** 2, rel=1e-12)  # closed form at p = 1
    assert rho > 1.0


def test_a_run_beyond_memory_is_refused_before_allocating() -> None:
    # issue 21: --steps 100000000 gave a raw numpy._ArrayMemoryError
    from dosctl.cli import main

    d = load_system().designs["shared"]
    with pytest.raises(InputError, match=r"steps = 100000000 needs about .* GiB .* choose fewer"):
        simulate(d, "udp", steps=100_000_000, realizations=1000)
    assert main(["simulate", "--channel", "shared", "--steps", "100000000"]) == 2
