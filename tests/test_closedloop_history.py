"""The receding non-stationary attacker with the monitor's history, in closed loop."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import dosctl
from dosctl import Channel, DetectionRegion, MPCDesign
from dosctl.attacks.nonstationary import least_violation, reading_rows
from dosctl.attacks.policy import NonStationaryPolicy
from dosctl.boxqp import enumerate_polytope_qp
from dosctl.errors import DimensionError, InputError
from dosctl.loop.closedloop import _simulate_loop

from .helpers import random_design


def _design(N: int, channel: Channel, seed: int = 0) -> MPCDesign:
    base = random_design(np.random.default_rng(seed), n=2, m=2, N=N)
    plant = base.plant.with_channel(channel)
    return MPCDesign(plant, N, base.Q, base.Omega[:2, :2], base.Psi[:2, :2])


def _window_qp(design: MPCDesign, x: Any) -> tuple[Any, Any]:
    q = design.attack_quadratic("udp", x)
    E = np.kron(np.eye(design.horizon), np.ones((2, 1)))
    return E.T @ q.H @ E, E.T @ q.c


def test_running_mean_window_by_hand() -> None:
    """N = 2, T = 3, shared channel 0.7 +- 0.1, burn-in 0, at t = 1 after one delivery.

    Monitored samples in the window: j = 2 and j = 3.
    j = 2: 0.6 <= (1 + a1)/2 <= 0.8      ->  0.2 <= a1 <= 0.6
    j = 3: 0.6 <= (1 + a1 + a2)/3 <= 0.8 ->  0.8 <= a1 + a2 <= 1.4
    """
    reg = DetectionRegion(0.7, 0.1)
    A_hand = np.array([[1.0, 0.0], [-1.0, 0.0], [1.0, 1.0], [-1.0, -1.0]])
    b_hand = np.array([0.6, -0.2, 1.4, -0.8])
    A, b = reading_rows("running-mean", reg, 2, start=1, steps=3, delivered=[1.0])
    assert np.allclose(A, A_hand) and np.allclose(b, b_hand)
    d = _design(2, Channel.shared(0.7, inputs=2))
    pol = NonStationaryPolicy(d, "udp", reg, constraint="running-mean", steps=3)
    x = np.array([0.8, -0.6])
    att = pol.attack_at(x, 1, [1.0])
    H, c = _window_qp(d, x)
    ref = enumerate_polytope_qp(H, c, np.zeros(2), np.ones(2), A_hand, b_hand)
    assert att.certified
    assert att.value == pytest.approx(ref.value, rel=1e-7, abs=1e-9)
    a = att.delivery[:, 0]
    assert 0.2 - 1e-9 <= a[0] <= 0.6 + 1e-9 and 0.8 - 1e-9 <= a.sum() <= 1.4 + 1e-9
    assert pol.relaxed == 0
    # in closed loop the same window is what the policy applies at k = 1
    D = np.array([[[True, True]]])  # (R = 1, k = 1, m = 2): step 0 delivered
    first = pol.closed_loop(1, x[None, :], delivered=D)
    assert np.allclose(first[0], a[0])


def test_infeasible_history_steers_back_at_least_violation() -> None:
    """Same window after a drop (S = 0): j = 2 needs a1 >= 1.2, impossible.

    Widening the region by delta: a1/2 >= 0.6 - delta with a1 <= 1 gives delta >= 0.1, and
    with delta = 0.1 the j = 3 row (a1 + a2)/3 in [0.5, 0.9] holds with a2 >= 0.5.  So the least
    violation is 0.1, the first step must deliver fully (a1 = 1) and a2 >= 0.5.
    """
    reg = DetectionRegion(0.7, 0.1)
    from dosctl.attacks.nonstationary import _window_bounds

    L, U, J = _window_bounds("running-mean", np.array([0.6]), np.array([0.8]), 2, start=1,
                             steps=3, delivered=np.array([0.0]))
    assert np.allclose(L.ravel(), [1.2, 1.8]) and np.allclose(U.ravel(), [1.6, 2.4])
    assert least_violation(L, U, J)[0] == pytest.approx(0.1, abs=1e-8)
    d = _design(2, Channel.shared(0.7, inputs=2))
    pol = NonStationaryPolicy(d, "udp", reg, constraint="running-mean", steps=3)
    att = pol.attack_at(np.array([0.3, 1.0]), 1, [0.0])
    a = att.delivery[:, 0]
    assert a[0] == pytest.approx(1.0, abs=1e-7)
    assert a[1] >= 0.5 - 1e-7
    assert pol.relaxed == 1 and pol.max_violation == pytest.approx(0.1, abs=1e-8)


def test_horizon_mean_window_by_hand() -> None:
    """T = 5, N = 2, shared 0.7 +- 0.1: the run's mean over 5 samples in [0.6, 0.8].

    t = 3, S = 1: the window (steps 3, 4) ends the run: 3 <= 1 + a1 + a2 <= 4 -> a = (1, 1).
    t = 2, S = 0: one step after the window (any mean in [0, 1]): a1 + a2 >= 3 - 1 = 2.
    t = 1, S = 1: a1 + a2 >= 3 - 1 - 2 = 0 and <= 4 - 1: no restriction.
    """
    reg = DetectionRegion(0.7, 0.1)
    A, b = reading_rows("horizon-mean", reg, 2, start=3, steps=5, delivered=[1.0])
    assert np.allclose(A, [[1, 1], [-1, -1]]) and np.allclose(b, [3.0, -2.0])
    A, b = reading_rows("horizon-mean", reg, 2, start=2, steps=5, delivered=[0.0])
    assert np.allclose(b, [4.0, -2.0])
    A, b = reading_rows("horizon-mean", reg, 2, start=1, steps=5, delivered=[1.0])
    assert np.allclose(b, [3.0, 0.0])
    d = _design(2, Channel.shared(0.7, inputs=2))
    pol = NonStationaryPolicy(d, "udp", reg, constraint="horizon-mean", steps=5)
    for t, S in ((3, 1.0), (2, 0.0)):
        att = pol.attack_at(np.array([1.0, 0.2]), t, [S])
        assert np.allclose(att.delivery, 1.0, atol=1e-7)
    x = np.array([1.0, 0.2])
    att = pol.attack_at(x, 1, [1.0])
    H, c = _window_qp(d, x)
    ref = enumerate_polytope_qp(H, c, np.zeros(2), np.ones(2))
    assert att.value == pytest.approx(ref.value, rel=1e-7, abs=1e-9)


def test_simulate_passes_the_history() -> None:
    d = _design(3, Channel.independent([0.7, 0.4]))
    seen: list[Any] = []

    def policy(k: int, X: Any, delivered: Any) -> Any:
        assert not delivered.flags.writeable
        seen.append(np.array(delivered))
        return np.full((X.shape[0], 2), 0.5)

    sim = dosctl.simulate(d, "udp", policy, steps=5, realizations=4, seed=1)
    assert [s.shape for s in seen] == [(4, k, 2) for k in range(5)]
    for k, s in enumerate(seen):
        assert np.array_equal(s, sim.delivered[:, :k])


def test_history_policy_vectorised_equals_loop() -> None:
    d = _design(2, Channel.independent([0.7, 0.4]), seed=3)
    reg = DetectionRegion([0.7, 0.4], 0.1)

    def run(sim_fn: Any) -> Any:
        pol = NonStationaryPolicy(d, "udp", reg, constraint="running-mean", burn_in=1, steps=4)
        return sim_fn(d, "udp", pol.closed_loop, steps=4, realizations=3, seed=2, region=reg)

    a, b = run(dosctl.simulate), run(_simulate_loop)
    assert np.allclose(a.states, b.states, rtol=1e-12, atol=1e-12)
    assert np.allclose(a.means, b.means, atol=1e-9)


def test_per_step_policy_ignores_history() -> None:
    d = _design(2, Channel.shared(0.7, inputs=2), seed=4)
    reg = DetectionRegion(0.7, 0.1)
    pol = NonStationaryPolicy(d, "tcp", reg)
    with_hist = dosctl.simulate(d, "tcp", pol.closed_loop, steps=4, realizations=3, seed=5)
    pol2 = NonStationaryPolicy(d, "tcp", reg)
    without = dosctl.simulate(d, "tcp", lambda k, X: pol2.closed_loop(k, X), steps=4,
                              realizations=3, seed=5)
    assert np.array_equal(with_hist.states, without.states)
    assert np.array_equal(with_hist.means, without.means)


def test_policy_bad_arguments() -> None:
    d = _design(2, Channel.shared(0.7, inputs=2))
    reg = DetectionRegion(0.7, 0.1)
    with pytest.raises(InputError, match="steps .* is required with constraint='horizon-mean'"):
        NonStationaryPolicy(d, "udp", reg, constraint="horizon-mean")
    with pytest.raises(InputError, match="snap and bracket"):
        NonStationaryPolicy(d, "udp", reg, constraint="running-mean", bracket=True)
    with pytest.raises(InputError, match="burn_in applies only"):
        NonStationaryPolicy(d, "udp", reg, burn_in=3)
    pol = NonStationaryPolicy(d, "udp", reg, constraint="running-mean", steps=3)
    with pytest.raises(InputError, match="precompute"):
        pol.precompute(4)
    with pytest.raises(InputError, match="past the run"):
        pol.closed_loop(3, np.ones((1, 2)), delivered=np.ones((1, 3, 2), dtype=bool))
    with pytest.raises(DimensionError, match="delivered must have shape"):
        pol.closed_loop(1, np.ones((1, 2)), delivered=np.ones((1, 2, 2), dtype=bool))
    with pytest.raises(InputError, match="delivered .* is required at step 1"):
        pol.closed_loop(1, np.ones((1, 2)))
