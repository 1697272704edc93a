"""The budgeted jammer against a monitor, and brute force up to T = 16 (issue 24's references).

The monitor's automaton (:mod:`dosctl.attacks.jamming.alarm`) is checked against the monitor's
own exact alarm probability; its bound on every completion against enumeration of the
completions (with a monitor on which jamming *lowers* the alarm, so that the nominal completion
is not the least alarming one); the certified optimum under an alarm budget against brute force
over every schedule, each with its exact alarm probability, for every exact monitor; and the
certified optimum without a monitor against brute force over all ``C(T, n)`` schedules at
``T = 16`` (both protocols, both channel models, the paper's system and random plants).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import dosctl
from dosctl import InputError
from dosctl.attacks import AttackProblem, JammingBudget, solve
from dosctl.attacks.jamming.alarm import AlarmChain, PrefixAlarm, alarm_chain
from dosctl.attacks.problem import AlarmBudget
from dosctl.monitors import (
    CusumMonitor,
    DeliveryMonitor,
    EWMAMonitor,
    RunningMeanMonitor,
    WindowMonitor,
)

from .test_jamming_budget import _brute, _check, _paper, _random


def _monitors(mu: float | list[float]) -> list[DeliveryMonitor]:
    """One member of every exact family on the nominal means ``mu``."""
    return [
        RunningMeanMonitor(mu, 0.3, burn_in=2),
        WindowMonitor(mu, 0.3, window=3),
        CusumMonitor(mu, 0.6, drift=0.1),
        EWMAMonitor(mu, 0.3, lam=0.5),
    ]


def _walk(chain: AlarmChain, jam: np.ndarray) -> float:
    state = chain.start()
    for k in range(jam.shape[0]):
        state = chain.step(state, k, jam[k])
    return chain.probability(state)


# ============================================================================ automaton
@pytest.mark.parametrize("mu", [0.7, [0.7, 0.01]], ids=["shared", "independent"])
def test_the_automaton_is_the_monitors_exact_alarm_probability(mu: float | list[float]) -> None:
    T = 12
    rng = np.random.default_rng(3)
    for mon in _monitors(mu):
        chain = alarm_chain(mon, T, 0.5, 3)
        assert isinstance(chain, AlarmChain), mon
        for _ in range(3):
            jam = (rng.random((T, mon.dim)) < 0.3).astype(int)
            table = np.asarray(mon.nominal) * (1 - jam)
            want = float(mon.alarm_probability(table, T, method="exact").values[-1])
            assert _walk(chain, jam) == pytest.approx(want, abs=1e-12), mon


def test_jamming_can_lower_the_alarm_so_the_nominal_completion_is_no_bound() -> None:
    # a two-sided CUSUM whose upper statistic grows on deliveries: a jam resets it
    mon = CusumMonitor(0.7, 1.0, drift=0.0)
    T = 10
    nominal = float(mon.alarm_probability(0.7, T, method="exact").values[-1])
    p = np.full(T, 0.7)
    p[3] = 0.0
    jammed = float(mon.alarm_probability(p, T, method="exact").values[-1])
    assert jammed < nominal - 1e-3
    # the automaton's bound on every completion stays below that schedule's alarm
    chain = alarm_chain(mon, T, 0.5, T)
    assert isinstance(chain, AlarmChain)
    assert chain.floor(chain.start(), 0)[0, 1] <= jammed + 1e-12


@pytest.mark.parametrize("index", range(4))
def test_the_bound_on_every_completion_holds_and_is_exact_without_jams(index: int) -> None:
    T, k = 7, 2
    mon = [*_monitors(0.7)[:3], CusumMonitor(0.7, 1.0, drift=0.0)][index]
    chain = alarm_chain(mon, T, 0.5, T)
    assert isinstance(chain, AlarmChain)
    for prefix in itertools.product((0, 1), repeat=k):
        state = chain.start()
        for t, b in enumerate(prefix):
            state = chain.step(state, t, np.array([b]))
        floor = chain.floor(state, k)[0]
        least = np.full(T - k + 1, np.inf)
        for tail in itertools.product((0, 1), repeat=T - k):
            p = 0.7 * (1.0 - np.array(prefix + tail, dtype=float))
            a = float(mon.alarm_probability(p, T, method="exact").values[-1])
            j = sum(tail)
            least[j] = min(least[j], a)
        assert np.all(floor[:T - k + 1] <= least + 1e-12), mon
        assert floor[0] == pytest.approx(least[0], abs=1e-12)


def test_another_monitor_falls_back_on_the_exact_prefix() -> None:
    mon = WindowMonitor(0.7, 0.3, window=3, max_exact_window=2)
    assert isinstance(alarm_chain(mon, 8, 0.1, 2), PrefixAlarm)


# ============================================================ the optimum under a budget
def _budgeted_against_brute(design: dosctl.MPCDesign, protocol: str, mon: DeliveryMonitor,
                            T: int, n: int) -> None:
    free = dosctl.jamming_schedule(design, protocol, n, T)
    cols = slice(0, 1) if mon.shared else slice(None)
    fa = float(mon.false_alarm_probability(T, method="exact").values[-1])
    p_free = float(mon.alarm_probability(np.asarray(free.delivery)[:, cols], T,
                                         method="exact").values[-1])
    beta = fa + 0.4 * (p_free - fa)  # binding: the unmonitored optimum breaks it

    def accept(table: np.ndarray) -> bool:
        return float(mon.alarm_probability(table[:, cols], T,
                                           method="exact").values[-1]) <= beta

    best, _ = _brute(design, protocol, T, n, accept=accept)
    assert best < free.expected_cost - 1e-9  # the budget binds
    res = dosctl.jamming_schedule(design, protocol, n, T, monitor=mon, probability=beta)
    _check(res, design, protocol, n)
    assert res.expected_cost == pytest.approx(best, rel=1e-9), mon
    assert res.alarm_probability <= beta


@pytest.mark.parametrize("index", range(4))
def test_budgeted_optimum_equals_brute_force_for_every_exact_monitor(index: int) -> None:
    mon = _monitors(0.7)[index]
    _budgeted_against_brute(_paper("shared"), ("udp", "tcp")[index % 2], mon, 8, 3)


@pytest.mark.parametrize("index", [0, 2])
def test_budgeted_optimum_on_independent_channels_equals_brute_force(index: int) -> None:
    mon = _monitors([0.7, 0.01])[index]
    _budgeted_against_brute(_paper("independent"), "tcp", mon, 6, 2)


def test_budgeted_optimum_on_a_random_plant_equals_brute_force() -> None:
    d = _random(1, False)
    mu = [float(v) for v in np.asarray(d.plant.channel.mean)]
    _budgeted_against_brute(d, "udp", RunningMeanMonitor(mu, 0.3, burn_in=1), 6, 2)


def test_the_jamming_budget_holds_the_problems_alarm_budget() -> None:
    d = _paper("shared")
    mon = WindowMonitor(0.7, 0.3, window=3)
    fa = float(mon.false_alarm_probability(8, method="exact").values[-1])
    prob = AttackProblem(d, "udp", None,
                         JammingBudget(2, 8, alarm=AlarmBudget(mon, fa + 0.05, 8)))
    res = solve(prob)
    ent = dosctl.jamming_schedule(d, "udp", 2, 8, monitor=mon, probability=fa + 0.05)
    assert res.expected_cost == pytest.approx(ent.expected_cost, rel=1e-12)
    assert prob.constraint.monitor is mon  # type: ignore[attr-defined]
    for bad, pattern in [(AlarmBudget(mon, 0.1, 9), "steps=8"),
                         (AlarmBudget(mon, 0.1, 8, relative=True), "relative"),
                         (AlarmBudget(mon, None, 8), "required"),
                         ("window", "alarm")]:
        with pytest.raises(InputError, match=pattern):
            AttackProblem(d, "udp", None, JammingBudget(2, 8, alarm=bad))  # type: ignore[arg-type]


# ============================================================== brute force at T = 16
@pytest.mark.parametrize(
    ("system", "protocol", "n"),
    [("shared", "udp", 3), ("shared", "tcp", 2), ("independent", "udp", 2),
     ("independent", "tcp", 1), ("random-shared", "tcp", 3), ("random-independent", "udp", 2)],
)
def test_optimum_equals_brute_force_over_every_schedule_at_T_16(system: str, protocol: str,
                                                                n: int) -> None:
    T = 16
    d = (_paper(system) if system in ("shared", "independent")
         else _random(2, system == "random-shared"))
    res = dosctl.jamming_schedule(d, protocol, n, T)
    best, _ = _brute(d, protocol, T, n)
    _check(res, d, protocol, n)
    assert res.expected_cost == pytest.approx(best, rel=1e-9)


def test_a_stopped_search_against_a_monitor_keeps_a_valid_bound() -> None:
    d = _paper("shared")
    T, n = 8, 3
    mon = RunningMeanMonitor(0.7, 0.3, burn_in=2)
    beta = 0.5
    res = dosctl.jamming_schedule(d, "udp", n, T, monitor=mon, probability=beta, max_nodes=2)
    free = dosctl.jamming_schedule(d, "udp", n, T)

    def accept(table: np.ndarray) -> bool:
        return float(mon.alarm_probability(table[:, :1], T,
                                           method="exact").values[-1]) <= beta

    best, _ = _brute(d, "udp", T, n, accept=accept)
    assert not res.certified
    assert best * (1 - 1e-12) <= res.upper_bound <= free.upper_bound * (1 + 1e-12)
    assert res.expected_cost <= best * (1 + 1e-12)
    assert res.alarm_probability <= beta


def test_the_monitor_table_of_the_study() -> None:
    from dosctl.studies import jamming_monitor_table

    T, n, fa, beta = 20, 4, 0.01, 0.1
    members = (("running_mean", 10.0), ("cusum", 0.2))
    df = jamming_monitor_table("shared", "udp", count=n, steps=T, false_alarm=fa,
                               budget=beta, monitors=members, time_limit=20.0)
    assert df["monitor"].tolist() == ["unmonitored", "running_mean(burn_in=10)",
                                      "cusum(kappa=0.2)"]
    free = dosctl.jamming_schedule(_paper("shared"), "udp", n, T)
    assert df["cost"].iloc[0] == pytest.approx(free.expected_cost, rel=1e-12)
    mon = df.iloc[1:]
    assert (mon["alarm"] <= beta).all() and (mon["false_alarm"] <= fa).all()
    assert (mon["cost"] <= free.expected_cost * (1 + 1e-12)).all()
    assert mon["certified"].all()
    damage = free.cost_increase
    want = 1.0 - (mon["cost"] - free.nominal_cost) / damage
    np.testing.assert_allclose(mon["reduction_found"], want.clip(lower=0.0), atol=1e-9)
    assert mon["reduction_found"].iloc[0] > 0.1  # the running mean binds here
    assert df["best"].sum() == 1
    assert df.loc[df["best"], "upper_bound"].iloc[0] == mon["upper_bound"].min()


@pytest.mark.parametrize("index", range(4))
def test_every_schedule_within_the_budget_keeps_to_the_profile(index: int) -> None:
    T, beta = 8, 0.3
    mon = [*_monitors(0.7)[:3], CusumMonitor(0.7, 1.0, drift=0.0)][index]
    chain = alarm_chain(mon, T, beta, T)
    assert isinstance(chain, AlarmChain)
    prof = chain.profile(T, np.zeros(1, int))
    assert np.all(np.diff(prof) >= 0)
    tight = False
    for jams in itertools.product((0, 1), repeat=T):
        p = 0.7 * (1.0 - np.array(jams, dtype=float))
        if float(mon.alarm_probability(p, T, method="exact").values[-1]) <= beta:
            used = np.concatenate([[0], np.cumsum(jams)])
            assert np.all(used <= prof), (mon, jams)
            tight |= bool(np.any(used == prof) and sum(jams) > 0)
    assert tight or index != 0  # on the running mean the profile is reached: it can fail
    assert prof[-1] < T  # the budget does bind the profile
