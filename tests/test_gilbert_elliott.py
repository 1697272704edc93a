"""Gilbert--Elliott (bursty) channels: the chain's statistics and the exact closed-loop moments.

Every formula is checked against an independent computation: enumeration of all chain paths
and delivery patterns for short runs, Monte Carlo within its confidence interval, the IID
special case (``p + r = 1`` or ``d_G = d_B``) against today's IID recursion, and the scalar
closed form ``(1 - r) a^2 < 1`` of deadbeat control.
"""

from __future__ import annotations

import itertools

import control
import numpy as np
import pytest

from dosctl import Channel, MPCDesign, NetworkedPlant
from dosctl.errors import DimensionError, InputError, ProbabilityError
from dosctl.loop.moments import (
    _markov_operator,
    critical_curve,
    expected_closed_loop_cost,
    mean_square_stable,
    second_moment_operator,
    spectral_radius,
)
from dosctl.model.gilbert_elliott import MAX_LINKS, GilbertElliott, as_chain
from dosctl.model.random_systems import draw_design


def _chain(rng: np.random.Generator, links: int = 1) -> GilbertElliott:
    return GilbertElliott(rng.uniform(0.05, 0.6, links), rng.uniform(0.05, 0.6, links),
                          rng.uniform(0.6, 1.0, links), rng.uniform(0.0, 0.4, links))


def _on(design: MPCDesign, channel: Channel) -> MPCDesign:
    """The same design over a plant with another channel."""
    return MPCDesign(design.plant.with_channel(channel), design.horizon, design.Q,
                     design.Omega, design.Psi)


def _paths(chain: GilbertElliott, steps: int):  # type: ignore[no-untyped-def]
    """Every joint-mode path with its probability (stationary start)."""
    P, pi, D = chain.modes()
    for path in itertools.product(range(len(pi)), repeat=steps):
        prob = pi[path[0]] * np.prod([P[a, b] for a, b in itertools.pairwise(path)])
        if prob > 0.0:
            yield path, prob, D


# ================================================================= chain statistics
def test_stationary_law_is_the_left_eigenvector_and_mean_follows() -> None:
    rng = np.random.default_rng(0)
    for _ in range(10):
        ge = _chain(rng, 3)
        P, pi, D = ge.modes()
        np.testing.assert_allclose(P.sum(1), 1.0, atol=1e-14)
        np.testing.assert_allclose(pi @ P, pi, atol=1e-14)
        w, V = np.linalg.eig(P.T)
        v = np.real(V[:, np.argmin(np.abs(w - 1.0))])
        np.testing.assert_allclose(pi, v / v.sum(), atol=1e-12)
        np.testing.assert_allclose(pi @ D, ge.mean, atol=1e-14)
        # per-link stationary law from the 2 x 2 eigenvector, independently of the formula
        for i in range(3):
            w1, V1 = np.linalg.eig(ge.transition[i].T)
            v1 = np.real(V1[:, np.argmin(np.abs(w1 - 1.0))])
            np.testing.assert_allclose(ge.stationary[i], v1 / v1.sum(), atol=1e-12)
            np.testing.assert_allclose(ge.correlation[i], min(np.real(w1), key=abs), atol=1e-12)


@pytest.mark.parametrize("steps", [1, 2, 5, 8])
def test_count_variance_equals_enumeration(steps: int) -> None:
    rng = np.random.default_rng(steps)
    for _ in range(3):
        ge = _chain(rng)
        m1 = m2 = 0.0
        for path, prob, D in _paths(ge, steps):
            d = D[list(path), 0]
            # the count given the path is Poisson-binomial: mean sum d, variance sum d(1-d)
            mean = d.sum()
            m1 += prob * mean
            m2 += prob * (np.sum(d * (1 - d)) + mean ** 2)
        np.testing.assert_allclose(ge.count_variance(steps)[0], m2 - m1 ** 2, rtol=1e-12)
        np.testing.assert_allclose(m1, steps * ge.mean[0], rtol=1e-12)


def test_running_mean_variance_tends_to_the_markov_clt_value() -> None:
    for p, r in [(0.1, 0.3), (0.4, 0.05), (0.7, 0.6)]:
        ge = GilbertElliott(p, r)  # d_G = 1, d_B = 0: the delivery is the chain's state
        pi, lam = r / (p + r), 1 - p - r
        clt = pi * (1 - pi) * (1 + lam) / (1 - lam)
        np.testing.assert_allclose(ge.asymptotic_variance()[0], clt, rtol=1e-12)
        T = 20_000
        np.testing.assert_allclose(ge.count_variance(T)[0] / T, clt, rtol=5e-3)


def test_running_mean_variance_against_monte_carlo() -> None:
    ge = GilbertElliott([0.08, 0.3], [0.2, 0.5], [0.95, 0.9], [0.1, 0.3])
    T, R = 50, 20_000
    _, delivered = ge.sample(np.random.default_rng(1), T, R)
    counts = delivered.sum(1)
    sample_var = counts.var(0, ddof=1)
    exact = ge.count_variance(T)
    # the sample variance of R normal-ish counts: relative sd about sqrt(2 / R)
    assert np.all(np.abs(sample_var / exact - 1) < 5 * np.sqrt(2 / R) + 0.01)
    np.testing.assert_allclose(counts.mean(0) / T, ge.mean,
                               atol=5 * np.sqrt(exact.max()) / T / np.sqrt(R))


def test_burst_lengths_geometric_in_the_simple_chain_and_against_monte_carlo() -> None:
    ge = GilbertElliott(0.2, 0.35)
    surv = ge.burst_survival(6)[0]
    np.testing.assert_allclose(surv, (1 - 0.35) ** np.arange(6), rtol=1e-12)
    np.testing.assert_allclose(ge.mean_burst_length()[0], 1 / 0.35, rtol=1e-12)
    # a general chain: the survival function against bursts counted in long sampled runs
    ge = GilbertElliott(0.15, 0.3, 0.9, 0.2)
    _, delivered = ge.sample(np.random.default_rng(2), 4000, 50)
    lengths = []
    for run in delivered[:, :, 0]:
        lost = ~run
        edges = np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0]))
        starts, ends = edges[::2], edges[1::2]
        keep = (starts > 0) & (ends < run.size)  # bursts cut by the run's ends are biased
        lengths += (ends - starts)[keep].tolist()
    L = np.array(lengths)
    exact = ge.burst_survival(5)[0]
    emp = np.array([(L >= ell).mean() for ell in range(1, 6)])
    se = np.sqrt(exact * (1 - exact) / L.size)
    assert np.all(np.abs(emp - exact) <= 5 * se + 1e-12)
    np.testing.assert_allclose(ge.mean_burst_length()[0], L.mean(), rtol=0.03)
    # E[L] = sum_l P(L >= l)
    np.testing.assert_allclose(ge.mean_burst_length()[0], ge.burst_survival(400)[0].sum(),
                               rtol=1e-10)


def test_sampled_chain_visits_and_moves_at_the_stated_rates() -> None:
    ge = GilbertElliott(0.1, 0.25)
    bad, _ = ge.sample(np.random.default_rng(3), 2000, 20)
    b = bad[:, :, 0]
    assert abs(b.mean() - 0.1 / 0.35) < 0.02
    good_to_bad = (~b[:, :-1] & b[:, 1:]).sum() / (~b[:, :-1]).sum()
    bad_to_good = (b[:, :-1] & ~b[:, 1:]).sum() / b[:, :-1].sum()
    assert abs(good_to_bad - 0.1) < 0.01 and abs(bad_to_good - 0.25) < 0.02
    # the same seed gives the same draws
    again, _ = ge.sample(np.random.default_rng(3), 2000, 20)
    assert np.array_equal(bad, again)


def test_iid_special_cases_are_recognised() -> None:
    assert GilbertElliott(0.3, 0.7).is_iid.all()
    assert GilbertElliott(0.1, 0.2, 0.6, 0.6).is_iid.all()
    assert not GilbertElliott(0.1, 0.2).is_iid.any()


def test_bad_chains_are_refused_clearly() -> None:
    with pytest.raises(ProbabilityError, match="good_to_bad \\+ bad_to_good must be > 0"):
        GilbertElliott(0.0, 0.0)
    with pytest.raises(ProbabilityError, match="bad_to_good"):
        GilbertElliott(0.1, 1.5)
    with pytest.raises(DimensionError, match="found lengths \\[2, 3\\]"):
        GilbertElliott([0.1, 0.2], [0.1, 0.2, 0.3])
    with pytest.raises(DimensionError, match="at most"):
        GilbertElliott(np.full(MAX_LINKS + 1, 0.1), 0.2)
    with pytest.raises(InputError, match="delivery_good"):
        GilbertElliott(0.1, 0.2, "high")
    with pytest.raises(DimensionError, match="expected 2"):
        as_chain("delivery", GilbertElliott([0.1] * 3, 0.2), 2)
    assert as_chain("delivery", GilbertElliott(0.1, 0.2), 3).links == 3


def test_channel_carries_the_chain() -> None:
    ch = Channel.gilbert_elliott(0.1, 0.4, shared=True, inputs=2)
    assert ch.is_shared and ch.spec == pytest.approx(0.8) and ch.burst == GilbertElliott(0.1, 0.4)
    ind = Channel.gilbert_elliott([0.1, 0.2], 0.4, 0.9, 0.1, shared=False)
    assert ind.inputs == 2 and ind.burst is not None and ind.burst.links == 2
    np.testing.assert_allclose(ind.mean, ind.burst.mean)
    import pickle

    assert pickle.loads(pickle.dumps(ind)) == ind and hash(ind) == hash(pickle.loads(
        pickle.dumps(ind)))
    assert ind != Channel.independent(list(ind.mean))
    assert "Gilbert-Elliott" in ind.describe() and "gilbert_elliott" in repr(ind)
    with pytest.raises(InputError, match="assumes IID deliveries"):
        ind.require_iid("the IID attack")
    assert Channel.shared(0.5).require_iid("x").burst is None
    with pytest.raises(DimensionError):
        Channel.gilbert_elliott([0.1, 0.2], 0.4, shared=True)
    with pytest.raises(InputError, match="shared must be True or False"):
        Channel.gilbert_elliott(0.1, 0.4, shared="yes")  # type: ignore[arg-type]


# ========================================================================= moments
def _enumerated_cost(design: MPCDesign, protocol: str, chain: GilbertElliott,
                     steps: int) -> float:
    """Expected cost by enumerating every mode path and delivery pattern (no recursion
    shared with the code under test: the state's second moment is propagated along each
    deterministic delivery sequence)."""
    plant = design.plant
    A, B, Sw = plant.A, plant.B, plant.noise_cov
    K = design.feedback_gain(protocol)
    Q, psi = design.Q, np.diag(design.Psi)[: plant.m]
    shared = plant.channel.is_shared
    S0 = plant.x_cov + np.outer(plant.x_mean, plant.x_mean)
    total = 0.0
    draws = chain.links
    for path, prob, D in _paths(chain, steps):
        for pattern in itertools.product((0, 1), repeat=steps * draws):
            v = np.array(pattern, dtype=float).reshape(steps, draws)
            d = D[list(path)]
            pv = prob * np.prod(np.where(v == 1, d, 1 - d))
            if pv == 0.0:
                continue
            S = S0.copy()
            cost = 0.0
            for k in range(steps):
                vk = np.repeat(v[k], plant.m) if shared else v[k]
                Ak = A - B @ np.diag(vk) @ K
                KSK = K @ S @ K.T
                cost += np.sum(Q * S) + np.sum(psi * vk * np.diag(KSK))
                S = Ak @ S @ Ak.T + Sw
            total += pv * cost
    return total


@pytest.mark.parametrize("shared", [True, False])
@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_moments_equal_enumeration_on_random_plants(shared: bool, protocol: str) -> None:
    rng = np.random.default_rng(10 + shared)
    for _ in range(2):
        d = draw_design(rng, 2, 2, 2, shared=shared, x_cov=True)
        chain = _chain(rng, 1 if shared else 2)
        steps = 3
        exact = expected_closed_loop_cost(d, protocol, chain, steps=steps).terminal_cost
        np.testing.assert_allclose(exact, _enumerated_cost(d, protocol, chain, steps),
                                   rtol=1e-10)


@pytest.mark.parametrize("shared", [True, False])
def test_iid_special_case_equals_the_iid_recursion(shared: bool) -> None:
    rng = np.random.default_rng(20 + shared)
    for _ in range(4):
        n = int(rng.integers(1, 5))
        m = int(rng.integers(1, n + 1))  # rank B = m needs m <= n
        d = draw_design(rng, n, m, 3, shared=shared, x_cov=True)
        links = 1 if shared else m
        p = rng.uniform(0.05, 0.95, links)
        dg, db = rng.uniform(0.5, 1.0, links), rng.uniform(0.0, 0.5, links)
        for chain in (GilbertElliott(p, 1 - p, dg, db), GilbertElliott(p, 0.3, dg, dg)):
            for proto in ("udp", "tcp"):
                got = expected_closed_loop_cost(d, proto, chain, steps=12)
                mean = chain.mean[0] if shared else chain.mean
                want = expected_closed_loop_cost(d, proto, mean, steps=12)
                np.testing.assert_allclose(got.cumulative_cost, want.cumulative_cost,
                                           rtol=1e-10)
                np.testing.assert_allclose(got.second_moment, want.second_moment, rtol=1e-9,
                                           atol=1e-12)
                np.testing.assert_allclose(got.mean, want.mean, rtol=1e-9, atol=1e-12)
                np.testing.assert_allclose(
                    spectral_radius(d, proto, chain), spectral_radius(d, proto, mean),
                    rtol=1e-9)


def test_moments_against_monte_carlo_of_the_jump_system() -> None:
    rng = np.random.default_rng(30)
    d = draw_design(rng, 3, 2, 3, shared=False, x_cov=True)
    chain = GilbertElliott([0.1, 0.3], [0.2, 0.4], [0.95, 0.9], [0.05, 0.2])
    steps, R = 15, 40_000
    exact = expected_closed_loop_cost(d, "udp", chain, steps=steps)
    plant = d.plant
    A, B, K = plant.A, plant.B, d.feedback_gain("udp")
    sim = np.random.default_rng(31)
    _, v = chain.sample(sim, steps, R)
    L = np.linalg.cholesky(plant.x_cov + 1e-300 * np.eye(plant.n))
    X = plant.x_mean + sim.standard_normal((R, plant.n)) @ L.T
    Lw = np.linalg.cholesky(plant.noise_cov)
    cost = np.zeros(R)
    psi = np.diag(d.Psi)[: plant.m]
    for k in range(steps):
        u = -(X @ K.T) * v[:, k]
        cost += np.einsum("ri,ij,rj->r", X, d.Q, X) + (u ** 2) @ psi
        X = X @ A.T + u @ B.T + sim.standard_normal((R, plant.n)) @ Lw.T
    se = cost.std(ddof=1) / np.sqrt(R)
    assert abs(cost.mean() - exact.terminal_cost) < 4.5 * se
    # second moments at the end of the run, entry by entry
    XX = np.einsum("ri,rj->rij", X, X)
    se2 = XX.std(0, ddof=1) / np.sqrt(R)
    assert np.all(np.abs(XX.mean(0) - exact.second_moment[-1]) < 4.5 * se2 + 1e-9)


def test_bursty_channel_is_the_nominal_and_means_are_refused() -> None:
    rng = np.random.default_rng(40)
    d = draw_design(rng, 2, 2, 2, shared=True)
    ch = Channel.gilbert_elliott(0.2, 0.3, 0.9, 0.1, shared=True)
    db = _on(d, ch)
    assert db.plant.channel.burst is not None
    a = expected_closed_loop_cost(db, "udp", steps=10)
    b = expected_closed_loop_cost(db, "udp", ch.burst, steps=10)
    np.testing.assert_array_equal(a.cumulative_cost, b.cumulative_cost)
    np.testing.assert_allclose(a.delivery, np.full((10, 2), ch.mean[0]))
    with pytest.raises(InputError, match="delivery on a bursty channel must be"):
        expected_closed_loop_cost(db, "udp", 0.5, steps=10)
    with pytest.raises(DimensionError, match="wrong number of links"):
        expected_closed_loop_cost(d, "udp", GilbertElliott([0.1, 0.2], 0.3), steps=3)


# ======================================================================= stability
def _deadbeat_design(a: float, channel: Channel) -> MPCDesign:
    """x+ = a x + u with (almost) deadbeat control: horizon 1, negligible input weight."""
    sys = control.ss([[a]], [[1.0]], [[1.0]], [[0.0]], True)
    plant = NetworkedPlant(sys, channel, [[0.01]], x_mean=[1.0])
    return MPCDesign(plant, 1, [[1.0]], [[1.0]], [[1e-9]])


def test_scalar_deadbeat_closed_form() -> None:
    a = 1.6
    for p in (0.05, 0.3, 0.9):
        for r in (0.2, 0.5, 0.8):
            L = _markov_operator(np.array([[a]]), np.array([[1.0]]), np.array([[a]]),
                                 Channel.shared(0.5, inputs=1), GilbertElliott(p, r))
            np.testing.assert_allclose(np.max(np.abs(np.linalg.eigvals(L))), (1 - r) * a * a,
                                       rtol=1e-12)
    iid_p = 1 / a ** 2  # with r_c = 1 - 1/a^2 this p makes p + r_c = 1: IID deliveries
    curve = critical_curve(_deadbeat_design(a, Channel.shared(0.5)), "udp",
                           [0.05, 0.4, iid_p, 1.0])
    np.testing.assert_allclose(curve["critical_bad_to_good"], 1 - 1 / a ** 2, atol=1e-6)
    # the IID limit p + r = 1 is Schenato's (1 - d) a^2 < 1, the mean delivery d being r
    row = curve.set_index("good_to_bad").loc[iid_p]
    np.testing.assert_allclose(row["correlation_at_critical"], 0.0, atol=1e-6)
    np.testing.assert_allclose(row["mean_delivery_at_critical"], 1 - 1 / a ** 2, atol=1e-6)


def _scaled(d: MPCDesign, factor: float) -> MPCDesign:
    """The design over the plant with ``A`` scaled (unstable open loops: losses matter)."""
    sys = control.ss(d.plant.A * factor, d.plant.B, np.eye(d.plant.n),
                     np.zeros((d.plant.n, d.plant.m)), True)
    plant = NetworkedPlant(sys, d.plant.channel, d.plant.noise_cov)
    return MPCDesign(plant, d.horizon, d.Q, d.Omega, d.Psi)


def test_spectral_radius_is_the_growth_rate_of_the_exact_moments() -> None:
    rng = np.random.default_rng(50)
    unstable = stable = 0
    for _ in range(20):
        shared = bool(rng.integers(2))
        d = _scaled(draw_design(rng, 2, 2, 2, shared=shared), 2.0)
        chain = _chain(rng, 1 if shared else 2)
        rho = spectral_radius(d, "udp", chain)
        S = expected_closed_loop_cost(d, "udp", chain, steps=400).second_moment
        tr = np.trace(S, axis1=1, axis2=2)
        if rho > 1.0:
            # the growth rate over the last 200 steps (sub-dominant eigenvalues of nearly the
            # same modulus, complex ones included, make one step's ratio converge slowly)
            np.testing.assert_allclose((tr[-1] / tr[-201]) ** (1 / 200), rho, rtol=5e-3)
            assert not mean_square_stable(d, "udp", chain)
            unstable += 1
        else:  # bounded: converges to the stationary second moment
            np.testing.assert_allclose(tr[-1], tr[-2], rtol=1e-6)
            assert mean_square_stable(d, "udp", chain)
            stable += 1
        modes = 2 if shared else 4
        assert second_moment_operator(d, "udp", chain).shape == (4 * modes, 4 * modes)
    assert unstable and stable  # both sides of the boundary were exercised


def test_critical_curve_separates_stable_from_unstable_chains() -> None:
    rng = np.random.default_rng(60)
    for shared in (True, False):
        dd = _scaled(draw_design(rng, 2, 2, 2, shared=shared), 1.9)
        plant = dd.plant
        curve = critical_curve(dd, "tcp", [0.1, 0.5], delivery_good=1.0, delivery_bad=0.0)
        for p, rc in zip(curve["good_to_bad"], curve["critical_bad_to_good"], strict=True):
            if not np.isfinite(rc) or rc == 0.0:
                continue
            assert mean_square_stable(dd, "tcp", GilbertElliott(p, min(1.0, rc + 1e-4),
                                                                links=plant.channel.dim))
            assert not mean_square_stable(dd, "tcp", GilbertElliott(p, rc - 1e-4,
                                                                    links=plant.channel.dim))
    with pytest.raises(InputError, match="good_to_bad must be one or more values in \\(0, 1\\]"):
        critical_curve(dd, "tcp", [0.0])


def test_analyses_that_assume_iid_deliveries_refuse_a_bursty_channel() -> None:
    import dosctl

    rng = np.random.default_rng(70)
    d = draw_design(rng, 2, 2, 2, shared=False)
    db = _on(d, Channel.gilbert_elliott([0.1, 0.2], 0.4, shared=False))
    x = np.ones(2)
    calls = {
        "the horizon cost": lambda: db.expected_cost("udp", x),
        "the attack problem": lambda: dosctl.nonstationary_attack(
            db, "udp", x, dosctl.DetectionRegion.around(db, 0.1)),
        "simulate": lambda: dosctl.simulate(db, "udp", 0.5, steps=3, realizations=2),
    }
    for what, call in calls.items():
        with pytest.raises(InputError, match=f"{what}.*assumes IID deliveries"):
            call()
    # what holds on a bursty channel runs
    assert np.isfinite(expected_closed_loop_cost(db, "udp", steps=4).terminal_cost)
    assert np.isfinite(spectral_radius(db, "tcp"))


# ==================================================================== Monte Carlo runs
@pytest.mark.parametrize("shared", [True, False])
def test_simulate_draws_the_chain_and_agrees_with_the_exact_moments(shared: bool) -> None:
    import dosctl
    from dosctl.loop.closedloop import _simulate_loop

    rng = np.random.default_rng(80 + shared)
    d = draw_design(rng, 3, 2, 3, shared=shared, x_cov=True)
    links = 1 if shared else 2
    ch = (Channel.gilbert_elliott(0.15, 0.3, 0.95, 0.1, shared=True) if shared else
          Channel.gilbert_elliott([0.15, 0.05], [0.3, 0.2], [0.95, 0.9], [0.1, 0.3],
                                  shared=False))
    db = _on(d, ch)
    steps = 20
    sim = dosctl.simulate(db, "udp", steps=steps, realizations=20_000, seed=5)
    exact = expected_closed_loop_cost(db, "udp", steps=steps)
    lo, hi = sim.terminal_cost_ci(0.999)
    assert lo <= exact.terminal_cost <= hi
    # the realised means are the chains' state-conditional ones, their average the mean
    assert set(np.unique(sim.means)) <= set(ch.burst.delivery_good) | set(
        ch.burst.delivery_bad)
    # vectorised and per-realisation reference draw the same numbers
    a = dosctl.simulate(db, "tcp", steps=6, realizations=7, seed=3)
    b = _simulate_loop(db, "tcp", steps=6, realizations=7, seed=3)
    assert np.array_equal(a.delivered, b.delivered)
    np.testing.assert_allclose(a.states, b.states, rtol=1e-12, atol=1e-12)
    # a chain as the attack on an IID channel: bursty deliveries there too
    chain = GilbertElliott(0.2, 0.4, 0.9, 0.2)
    sim = dosctl.simulate(d, "udp", chain, steps=steps, realizations=20_000, seed=6)
    lo, hi = sim.terminal_cost_ci(0.999)
    exact = expected_closed_loop_cost(d, "udp", as_chain("c", chain, links), steps=steps)
    assert lo <= exact.terminal_cost <= hi


def test_a_monitor_calibrated_for_iid_loss_alarms_more_on_a_bursty_channel() -> None:
    import dosctl

    rng = np.random.default_rng(90)
    d = draw_design(rng, 2, 2, 2, shared=True)
    ch = Channel.gilbert_elliott(0.05, 0.2, shared=True)  # mean 0.8, correlation 0.75
    db = _on(d, ch)
    steps = 50
    mon = dosctl.calibrate(dosctl.RunningMeanMonitor(ch.spec, 0.1, burn_in=10), 0.05,
                           steps).monitor
    iid = dosctl.simulate(_on(d, Channel.shared(ch.spec)), "udp", steps=steps,
                          realizations=4000, seed=1, monitor=mon)
    bursty = dosctl.simulate(db, "udp", steps=steps, realizations=4000, seed=1, monitor=mon)
    assert iid.alarms is not None and bursty.alarms is not None
    assert iid.alarms.exact is not None and bursty.alarms.exact is not None
    lo, hi = iid.alarms.rate_ci(0.999)
    assert lo <= float(iid.alarms.exact.values[-1]) <= hi
    blo, bhi = bursty.alarms.rate_ci(0.999)
    assert blo <= float(bursty.alarms.exact.values[-1]) <= bhi  # the chain's exact number
    assert blo > 2 * hi
    assert float(bursty.alarms.exact.values[-1]) == pytest.approx(
        float(mon.alarm_probability(ch.burst, steps).values[-1]), rel=1e-12)


def test_simulate_on_a_bursty_channel_refuses_the_iid_attacks() -> None:
    import dosctl

    rng = np.random.default_rng(95)
    d = draw_design(rng, 2, 2, 2, shared=True)
    db = _on(d, Channel.gilbert_elliott(0.05, 0.2, shared=True))
    for attack in ("iid", 0.5, [0.5, 0.5]):
        with pytest.raises(InputError, match="simulate with delivery means or an attack "
                           "policy assumes IID deliveries"):
            dosctl.simulate(db, "udp", attack, steps=3, realizations=2)
    with pytest.raises(DimensionError, match="attack has the wrong number of links"):
        dosctl.simulate(db, "udp", GilbertElliott([0.1, 0.2], 0.3), steps=3, realizations=2)


# ======================================================== monitors on a Markov channel
def _enumerated_alarms(monitor, chain: GilbertElliott, steps: int):  # type: ignore[no-untyped-def]
    """P(alarm by k) and P(alarm at k) by enumerating every chain path and delivery sequence;
    the monitor's own run() gives the alarms of each delivery sequence."""
    links = chain.links
    patterns = np.array(list(itertools.product((0, 1), repeat=steps * links)), dtype=bool)
    delivered = patterns.reshape(-1, steps, links)
    alarm = monitor.run(delivered)  # (2^(T links), steps)
    by_k = np.maximum.accumulate(alarm, axis=1)
    weight = np.zeros(delivered.shape[0])
    for path, prob, D in _paths(chain, steps):
        d = D[list(path)]  # (steps, links)
        weight += prob * np.prod(np.where(delivered, d, 1 - d), axis=(1, 2))
    return weight @ by_k, weight @ alarm


@pytest.mark.parametrize("burn_in", [0, 2])
def test_running_mean_alarms_on_a_chain_equal_enumeration(burn_in: int) -> None:
    from dosctl import RunningMeanMonitor

    rng = np.random.default_rng(100 + burn_in)
    for _ in range(3):
        ge = _chain(rng)
        mon = RunningMeanMonitor(float(ge.mean[0]), float(rng.uniform(0.05, 0.3)),
                                 burn_in=burn_in)
        steps = 8
        cum, per = _enumerated_alarms(mon, ge, steps)
        np.testing.assert_allclose(mon.alarm_probability(ge, steps).values, cum, atol=1e-13)
        np.testing.assert_allclose(
            mon.alarm_probability(ge, steps, cumulative=False).values, per, atol=1e-13)
    # independent channels, one chain each
    ge = GilbertElliott([0.1, 0.4], [0.3, 0.2], [0.9, 1.0], [0.2, 0.0])
    mon = RunningMeanMonitor(list(ge.mean), 0.2, scale=[1.0, 0.75], burn_in=burn_in)
    cum, per = _enumerated_alarms(mon, ge, 4)
    np.testing.assert_allclose(mon.alarm_probability(ge, 4).values, cum, atol=1e-13)


def test_running_mean_alarms_on_a_chain_against_monte_carlo_and_the_iid_case() -> None:
    from dosctl import RunningMeanMonitor

    ge = GilbertElliott(0.05, 0.15, 0.95, 0.2)
    mon = RunningMeanMonitor(float(ge.mean[0]), 0.08, burn_in=10)
    exact = mon.alarm_probability(ge, 50)
    mc = mon.alarm_probability(ge, 50, method="monte_carlo", realizations=20_000, seed=2,
                               confidence=0.999)
    assert exact.method == "exact" and mc.method == "monte_carlo"
    assert np.all((mc.ci_low <= exact.values + 1e-12) & (exact.values <= mc.ci_high + 1e-12))
    # p + r = 1: the chain's deliveries are IID with its mean
    iid = GilbertElliott(0.3, 0.7, 0.9, 0.4)
    np.testing.assert_allclose(mon.alarm_probability(iid, 50).values,
                               mon.alarm_probability(float(iid.mean[0]), 50).values,
                               rtol=1e-10, atol=1e-14)


def test_monitors_beyond_their_exact_conditions_fall_back_to_monte_carlo() -> None:
    from dosctl import CusumMonitor, EWMAMonitor, WindowMonitor

    ge = GilbertElliott(0.05, 0.2)
    # the IID programme's conditions hold on the chain too (tests/test_gilbert_elliott_monitors)
    for mon in (EWMAMonitor(0.8, 0.3, lam=0.3, max_states=64),
                WindowMonitor(0.8, 0.3, window=5, max_exact_window=4),
                CusumMonitor(0.8 + 1e-7, 3.0, drift=0.2)):
        assert not mon.exact_available(30) and not mon.exact_available(30, ge)
        got = mon.alarm_probability(ge, 30, realizations=2000)
        assert got.method == "monte_carlo"
        with pytest.raises(InputError, match="method='exact' is not available"):
            mon.alarm_probability(ge, 30, method="exact")


def test_calibration_under_the_nominal_chain() -> None:
    from dosctl import CusumMonitor, EWMAMonitor, RunningMeanMonitor, calibrate

    ge = GilbertElliott(0.05, 0.2)  # mean 0.8, correlation 0.75
    base = RunningMeanMonitor(0.8, 0.1, burn_in=10)
    iid = calibrate(base, 0.05, 50)
    bursty = calibrate(base, 0.05, 50, chain=ge)
    assert bursty.method == "exact" and bursty.achieved <= 0.05 * (1 + 1e-9)
    # the chain's running mean wanders further: a wider band for the same rate
    assert bursty.threshold > iid.threshold
    assert float(bursty.monitor.alarm_probability(ge, 50).values[-1]) == pytest.approx(
        bursty.achieved, rel=1e-12)
    # the IID-calibrated monitor on the chain: its real false-alarm rate
    assert float(iid.monitor.alarm_probability(ge, 50).values[-1]) > 2 * 0.05
    assert calibrate(CusumMonitor(0.8, 1.0, drift=0.1), 0.05, 30, chain=ge).method == "exact"
    mc = calibrate(EWMAMonitor(0.8, 0.1, lam=0.3, max_states=64), 0.05, 30, chain=ge,
                   realizations=4000)
    assert mc.method == "monte_carlo"
    with pytest.raises(InputError, match="chain must have the monitor's nominal means"):
        calibrate(base, 0.05, 50, chain=GilbertElliott(0.1, 0.2))


# ============================================================================ study
def test_with_mean_solves_for_the_chain() -> None:
    rng = np.random.default_rng(110)
    for _ in range(10):
        mu = rng.uniform(0.1, 0.9, 2)
        lam = float(rng.uniform(0, 0.95))
        dg, db = float(rng.uniform(0.9, 1.0)), float(rng.uniform(0.0, 0.05))
        ge = GilbertElliott.with_mean(mu, lam, dg, db)
        np.testing.assert_allclose(ge.mean, mu, rtol=1e-12)
        np.testing.assert_allclose(ge.correlation, lam, atol=1e-12)
    with pytest.raises(ProbabilityError, match="correlation must be one number in \\[0, 1\\)"):
        GilbertElliott.with_mean(0.5, 1.0)
    with pytest.raises(ProbabilityError, match="mean must lie in"):
        GilbertElliott.with_mean(0.95, 0.3, 0.9, 0.1)


def test_burstiness_table_against_direct_computation() -> None:
    from dosctl import RunningMeanMonitor, calibrate
    from dosctl.studies.bursty import BURSTY_COLUMNS, burstiness_table

    rng = np.random.default_rng(120)
    for shared in (True, False):
        d = draw_design(rng, 3, 2, 3, shared=shared)
        tab = burstiness_table(d, "udp", [0.0, 0.6], steps=20, false_alarm=0.1, burn_in=3)
        assert tuple(tab.columns) == BURSTY_COLUMNS
        iid = tab.iloc[0]
        np.testing.assert_allclose(
            iid["terminal_cost"], expected_closed_loop_cost(d, "udp", steps=20).terminal_cost,
            rtol=1e-10)
        np.testing.assert_allclose(iid["spectral_radius"], spectral_radius(d, "udp"),
                                   rtol=1e-9)
        assert iid["cost_increase_pct"] == 0.0
        bursty = tab.iloc[1]
        chain = GilbertElliott.with_mean(d.plant.channel.mean, 0.6)
        np.testing.assert_allclose(
            bursty["terminal_cost"],
            expected_closed_loop_cost(d, "udp", chain, steps=20).terminal_cost, rtol=1e-12)
        mon = calibrate(RunningMeanMonitor(d.plant.channel.spec, 0.1, burn_in=3), 0.1,
                        20).monitor
        np.testing.assert_allclose(bursty["iid_false_alarm_on_chain"],
                                   mon.alarm_probability(chain, 20).values[-1], rtol=1e-12)
        assert bursty["chain_false_alarm"] <= 0.1 * (1 + 1e-9)
    with pytest.raises(InputError, match="correlations must be"):
        burstiness_table(d, "udp", [1.0])
    with pytest.raises(InputError, match="assumes IID deliveries"):
        burstiness_table(_on(d, Channel.gilbert_elliott([0.1, 0.2], 0.3, shared=False)), "udp")
