"""The expected cost accrued before a monitor's first alarm (:mod:`dosctl.loop.before_alarm`).

The reference is exact enumeration: every delivery pattern of a short run, its probability
under the schedule, its stage costs from a direct second-moment recursion given the bits
(written here, not taken from dosctl) and its first alarm from the monitor's own simulation
code (:meth:`dosctl.DeliveryMonitor.run`, not its automaton).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

import dosctl
from dosctl import (
    CusumMonitor,
    DeliveryMonitor,
    EWMAMonitor,
    GilbertElliott,
    MPCDesign,
    RunningMeanMonitor,
    WindowMonitor,
    cost_before_alarm,
    expected_closed_loop_cost,
)
from dosctl.errors import DimensionError, InputError, ProbabilityError, RegionError

from .helpers import random_design_on


def _design(seed: int, shared: bool, mu: Any) -> MPCDesign:
    """A random design on the delivery ``mu`` (rational, tenths: the CUSUM has its lattice)."""
    return random_design_on(seed, shared, mu)


def _monitor(family: str, mu: Any) -> DeliveryMonitor:
    """One member of each family, with thresholds that alarm in a short run now and then."""
    if family == "running_mean":
        return RunningMeanMonitor(mu, 0.5, burn_in=2)
    if family == "window":
        return WindowMonitor(mu, 0.5, window=3)
    if family == "cusum":
        return CusumMonitor(mu, 1.2, drift=0.1)
    return EWMAMonitor(mu, 0.5, lam=0.5)


def _iid(table: np.ndarray) -> Any:
    """The probability of each pattern ``(R, steps, d)`` under IID means ``table[:, :d]``."""
    def prob(pats: np.ndarray) -> np.ndarray:
        means = table[:, : pats.shape[2]]
        return np.prod(np.where(pats == 1, means[None], 1.0 - means[None]), axis=(1, 2))
    return prob


def _bursty(p: Any, r: Any, dg: Any, db: Any) -> Any:
    """The probability of each pattern under independent Gilbert--Elliott links.

    Link ``i``: good -> bad with probability ``p[i]``, bad -> good ``r[i]``, delivery ``dg[i]``
    (good) or ``db[i]`` (bad), started in its stationary law; the forward algorithm per link.
    """
    def prob(pats: np.ndarray) -> np.ndarray:
        out = np.ones(pats.shape[0])
        for i in range(pats.shape[2]):
            P = np.array([[1 - p[i], p[i]], [r[i], 1 - r[i]]])
            d = np.array([dg[i], db[i]])
            alpha = np.broadcast_to(np.array([r[i], p[i]]) / (p[i] + r[i]), (pats.shape[0], 2))
            for k in range(pats.shape[1]):
                v = pats[:, k, i][:, None]
                alpha = (alpha * np.where(v == 1, d[None], 1 - d[None])) @ P
            out *= alpha.sum(axis=1)
        return out
    return prob


def _brute(design: MPCDesign, protocol: str, monitor: DeliveryMonitor, prob_of: Any,
           steps: int) -> dict[str, Any]:
    """Exact enumeration over every delivery pattern (module notes)."""
    plant = design.plant
    A, B, Sw = plant.A, plant.B, plant.noise_cov
    K = design.feedback_gain(protocol)
    Q, psi = design.Q, np.diag(design.Psi)[: plant.m]
    shared = plant.channel.is_shared
    d = 1 if shared else plant.m
    pats = np.array(list(itertools.product((0, 1), repeat=steps * d))).reshape(-1, steps, d)
    prob = prob_of(pats)
    alarm = monitor.run(pats)  # (R, steps): the test fails at the monitor's step k + 1
    first = np.where(alarm.any(axis=1), alarm.argmax(axis=1), steps)
    counted = np.arange(steps)[None, :] <= first[:, None]  # stage k: no alarm from V_0..V_{k-1}
    S = np.broadcast_to(np.outer(plant.x_mean, plant.x_mean) + plant.x_cov,
                        (pats.shape[0], plant.n, plant.n)).copy()
    costs = np.empty((pats.shape[0], steps))
    for k in range(steps):
        v = np.repeat(pats[:, k], plant.m, axis=1) if shared else pats[:, k]  # (R, m)
        KSK = np.einsum("ij,rjk,lk->ril", K, S, K)
        costs[:, k] = (np.einsum("ij,rij->r", Q, S)
                       + np.einsum("i,ri,rii->r", psi, v, KSK))
        Acl = A[None] - np.einsum("ij,rj,jk->rik", B, v, K)
        S = np.einsum("rij,rjk,rlk->ril", Acl, S, Acl) + Sw[None]
    return {
        "cost": float(prob @ (costs * counted).sum(axis=1)),
        "stage": prob @ (costs * counted),
        "whole": float(prob @ costs.sum(axis=1)),
        "survival": np.array([prob @ (first >= k) for k in range(steps + 1)]),
    }


def _schedule(rng: np.random.Generator, steps: int, d: int) -> np.ndarray:
    """A time-varying schedule with one jammed and one perfect step."""
    s = rng.uniform(0.15, 0.9, size=(steps, d))
    s[1] = 0.0
    s[steps - 2, 0] = 1.0
    return s


@pytest.mark.parametrize("family", ["running_mean", "window", "cusum", "ewma"])
@pytest.mark.parametrize("protocol", ["udp", "tcp"])
def test_shared_channel_against_enumeration(family: str, protocol: str) -> None:
    T = 10
    seed = {"running_mean": 1, "window": 2, "cusum": 3, "ewma": 4}[family]
    design = _design(seed, True, 0.7)
    mon = _monitor(family, 0.7)
    rng = np.random.default_rng(seed + 10)
    sched = _schedule(rng, T, 1)[:, 0]
    res = cost_before_alarm(design, protocol, mon, sched, steps=T)
    ref = _brute(design, protocol, mon, _iid(design.plant.channel.table(sched, T)), T)
    # the case can fail: an alarm happens, but not always
    assert 0.05 < 1.0 - ref["survival"][-1] < 0.95
    np.testing.assert_allclose(res.cost, ref["cost"], rtol=1e-10)
    np.testing.assert_allclose(res.stage_costs, ref["stage"], rtol=1e-10)
    np.testing.assert_allclose(res.survival, ref["survival"], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(res.whole_run_cost, ref["whole"], rtol=1e-10)
    assert res.cost < res.whole_run_cost - 1e-6


@pytest.mark.parametrize("family", ["running_mean", "window", "cusum", "ewma"])
def test_independent_channels_against_enumeration(family: str) -> None:
    T = 6
    seed = {"running_mean": 5, "window": 6, "cusum": 7, "ewma": 8}[family]
    mu = [0.7, 0.4]
    design = _design(seed, False, mu)
    mon = _monitor(family, mu)
    rng = np.random.default_rng(seed + 10)
    sched = _schedule(rng, T, 2)
    protocol = "udp" if seed % 2 else "tcp"
    res = cost_before_alarm(design, protocol, mon, sched, steps=T)
    ref = _brute(design, protocol, mon, _iid(sched), T)
    assert 0.05 < 1.0 - ref["survival"][-1] < 0.95
    np.testing.assert_allclose(res.cost, ref["cost"], rtol=1e-10)
    np.testing.assert_allclose(res.stage_costs, ref["stage"], rtol=1e-10)
    np.testing.assert_allclose(res.survival, ref["survival"], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(res.whole_run_cost, ref["whole"], rtol=1e-10)


@pytest.mark.parametrize(("shared", "family", "protocol"), [(True, "cusum", "udp"),
                                                            (True, "ewma", "tcp"),
                                                            (False, "window", "udp"),
                                                            (False, "running_mean", "tcp")])
def test_bursty_deliveries_against_enumeration(shared: bool, family: str, protocol: str) -> None:
    T = 8 if shared else 5
    mu: Any = 0.7 if shared else [0.7, 0.4]
    design = _design(21, shared, mu)
    mon = _monitor(family, mu)
    links = 1 if shared else 2
    p, r = [0.2, 0.35][:links], [0.4, 0.3][:links]
    dg, db = [0.9, 0.8][:links], [0.1, 0.3][:links]
    chain = GilbertElliott(p, r, dg, db)
    res = cost_before_alarm(design, protocol, mon, chain, steps=T)
    ref = _brute(design, protocol, mon, _bursty(p, r, dg, db), T)
    assert 0.05 < 1.0 - ref["survival"][-1] < 0.95
    np.testing.assert_allclose(res.cost, ref["cost"], rtol=1e-10)
    np.testing.assert_allclose(res.stage_costs, ref["stage"], rtol=1e-10)
    np.testing.assert_allclose(res.survival, ref["survival"], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(res.whole_run_cost, ref["whole"], rtol=1e-10)
    # and the monitor's own programme on the chain, the moments' own bursty recursion
    exact = mon.alarm_probability(chain, T, method="exact").values
    np.testing.assert_allclose(res.alarm_probability, exact, atol=1e-12)
    ecl = expected_closed_loop_cost(design, protocol, chain, steps=T)
    np.testing.assert_allclose(res.whole_run_stage_costs, ecl.stage_cost, rtol=1e-10)
    np.testing.assert_allclose(res.delivery, ecl.delivery, rtol=1e-12)


def test_a_bursty_channel_is_watched_under_its_own_chain() -> None:
    chain = GilbertElliott(0.1, 0.3, 0.95, 0.2)
    d = _design(22, True, 0.7)
    plant = d.plant.with_channel(dosctl.Channel.gilbert_elliott(0.1, 0.3, 0.95, 0.2, shared=True))
    design = MPCDesign(plant, d.horizon, d.Q, d.Omega, d.Psi)
    mon = CusumMonitor(plant.channel.spec, 1.2, drift=0.1)
    T = 20
    res = cost_before_alarm(design, "udp", mon, steps=T)
    same = cost_before_alarm(design, "udp", mon, chain, steps=T)
    assert res.cost == same.cost
    np.testing.assert_allclose(res.alarm_probability,
                               mon.alarm_probability(chain, T, method="exact").values, atol=1e-12)
    np.testing.assert_allclose(res.whole_run_cost,
                               expected_closed_loop_cost(design, "udp", steps=T).terminal_cost,
                               rtol=1e-10)
    with pytest.raises(InputError, match="delivery"):
        cost_before_alarm(design, "udp", mon, 0.5, steps=T)


@pytest.mark.parametrize(("shared", "family"), [(True, "cusum"), (False, "running_mean"),
                                                (False, "window"), (True, "ewma")])
def test_survival_and_whole_run_agree_with_the_monitor_and_the_moments(shared: bool,
                                                                       family: str) -> None:
    T = 30 if family != "ewma" else 12
    mu: Any = 0.7 if shared else [0.7, 0.5]
    design = _design(11, shared, mu)
    mon = _monitor(family, mu)
    rng = np.random.default_rng(12)
    sched = rng.uniform(0.3, 0.9, size=(T, 1 if shared else 2))
    sched[3:6] = 0.0
    res = cost_before_alarm(design, "udp", mon, sched, steps=T)
    exact = mon.alarm_probability(sched, T, method="exact").values
    np.testing.assert_allclose(res.survival, np.concatenate([[1.0], 1.0 - exact]), atol=1e-12)
    np.testing.assert_allclose(res.alarm_probability, exact, atol=1e-12)
    ecl = expected_closed_loop_cost(design, "udp", sched, steps=T)
    np.testing.assert_allclose(res.whole_run_cost, ecl.terminal_cost, rtol=1e-10)
    np.testing.assert_allclose(res.whole_run_stage_costs, ecl.stage_cost, rtol=1e-10)
    assert np.all(res.stage_costs <= res.whole_run_stage_costs * (1 + 1e-12))
    assert res.cost <= res.whole_run_cost
    assert np.all(np.diff(res.survival) <= 1e-15)
    np.testing.assert_allclose(res.cost_after_alarm, res.whole_run_cost - res.cost)


@pytest.mark.parametrize("shared", [True, False])
def test_a_monitor_that_cannot_alarm_costs_the_whole_run(shared: bool) -> None:
    mu: Any = 0.6 if shared else [0.6, 0.3]
    design = _design(13, shared, mu)
    T = 15
    for mon in (RunningMeanMonitor(mu, 5.0, burn_in=1), CusumMonitor(mu, 100.0, drift=0.1)):
        res = cost_before_alarm(design, "tcp", mon, 0.2, steps=T, x0=[1.0, -2.0])
        ecl = expected_closed_loop_cost(design, "tcp", 0.2, steps=T, x0=[1.0, -2.0])
        np.testing.assert_allclose(res.survival, 1.0, atol=0)
        np.testing.assert_allclose(res.cost, ecl.terminal_cost, rtol=1e-10)
        np.testing.assert_allclose(res.stage_costs, ecl.stage_cost, rtol=1e-10)


class _Odd(DeliveryMonitor):
    """A monitor class the automata do not know."""

    def with_threshold(self, threshold: float) -> _Odd:
        return _Odd(self._nominal_arg(), threshold)

    def _reset_state(self) -> None:
        pass

    def _step(self, v: Any) -> Any:
        return np.zeros(self.dim, dtype=bool)

    def _run_channels(self, d: Any) -> Any:
        return np.zeros(d.shape, dtype=bool)


def test_bad_inputs_raise_dosctl_errors_naming_the_argument() -> None:
    design = _design(14, True, 0.7)
    mon = RunningMeanMonitor(0.7, 0.3)
    with pytest.raises(InputError, match="monitor must be a dosctl.monitors.DeliveryMonitor"):
        cost_before_alarm(design, "udp", "cusum", steps=5)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="design"):
        cost_before_alarm(None, "udp", mon, steps=5)  # type: ignore[arg-type]
    with pytest.raises(dosctl.ProtocolError):
        cost_before_alarm(design, "ftp", mon, steps=5)
    with pytest.raises(InputError, match="steps"):
        cost_before_alarm(design, "udp", mon, steps=0)
    with pytest.raises(DimensionError, match="delivery"):
        cost_before_alarm(design, "udp", mon, np.full((4, 2), 0.5), steps=5)
    with pytest.raises(ProbabilityError, match="delivery"):
        cost_before_alarm(design, "udp", mon, 1.5, steps=5)
    with pytest.raises(DimensionError, match="delivery"):
        cost_before_alarm(_design(14, False, [0.7, 0.7]), "udp",
                          RunningMeanMonitor([0.7, 0.7], 0.3),
                          GilbertElliott([0.1] * 3, [0.5] * 3), steps=5)
    with pytest.raises(DimensionError, match="x0"):
        cost_before_alarm(design, "udp", mon, steps=5, x0=[1.0])
    with pytest.raises(InputError, match="max_entries"):
        cost_before_alarm(design, "udp", mon, steps=5, max_entries=0)
    # a monitor of the other channel model, or centred elsewhere
    with pytest.raises(RegionError, match="monitor"):
        cost_before_alarm(design, "udp", RunningMeanMonitor([0.7, 0.7], 0.3), steps=5)
    with pytest.raises(RegionError, match="monitor"):
        cost_before_alarm(design, "udp", RunningMeanMonitor(0.5, 0.3), steps=5)
    # no automaton: an unknown class, a window beyond its exact limit, an EWMA past its states
    for odd in (_Odd(0.7, 1.0), WindowMonitor(0.7, 0.3, window=4, max_exact_window=3),
                EWMAMonitor(0.7, 0.3, lam=0.3, max_states=20)):
        with pytest.raises(InputError, match=r"monitor must have a finite alarm automaton"
                                             r".*found .*" + type(odd).__name__):
            cost_before_alarm(design, "udp", odd, steps=8)


def test_a_joint_automaton_beyond_the_limit_is_refused_naming_monitor_and_size() -> None:
    mu = [0.7, 0.4]
    design = _design(15, False, mu)
    mon = WindowMonitor(mu, 0.35, window=3)
    res = cost_before_alarm(design, "udp", mon, steps=6)
    assert res.states > 9  # the product of the channels' states
    limit = 5 * res.states - 1  # 5 numbers per state (n = 2)
    with pytest.raises(InputError, match=rf"WindowMonitor.*{res.states} states"
                                         rf".*max_entries={limit}"):
        cost_before_alarm(design, "udp", mon, steps=6, max_entries=limit)
    assert cost_before_alarm(design, "udp", mon, steps=6, max_entries=limit + 1).cost == res.cost
