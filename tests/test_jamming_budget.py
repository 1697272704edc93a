"""The budgeted jammer (dosctl.attacks.jamming.budget): at most n jammed transmissions, certified.

Every optimum is checked against a computation that does not go through the search: brute force
over every admissible set of jammed transmissions, each schedule costed by
:func:`dosctl.expected_closed_loop_cost` (the moments recursion of :mod:`dosctl.loop.moments`),
and Monte Carlo of :func:`dosctl.simulate` with the returned schedule.
"""

from __future__ import annotations

import functools
import itertools
import math
from typing import Any

import numpy as np
import pytest

import dosctl
from dosctl import InputError, MPCDesign
from dosctl.attacks import AttackProblem, JammingAttack, JammingBudget, solve
from dosctl.attacks.problem import families
from dosctl.model.random_systems import draw_design
from dosctl.monitors import WindowMonitor

PROTOCOLS = ("udp", "tcp")
CHANNELS = ("shared", "independent")
TOL = 1e-6


@functools.cache
def _paper(channel: str) -> MPCDesign:
    return dosctl.load_system().designs[channel]


@functools.cache
def _random(seed: int, shared: bool, n: int = 2) -> MPCDesign:
    return draw_design(np.random.default_rng(seed), n, n, 3, shared=shared)


def _nominal_table(design: MPCDesign, T: int) -> np.ndarray:
    m = design.plant.m
    mu = np.broadcast_to(np.asarray(design.plant.channel.mean, dtype=float), (m,))
    return np.tile(mu, (T, 1))


def _cost(design: MPCDesign, protocol: str, table: np.ndarray) -> float:
    return dosctl.expected_closed_loop_cost(design, protocol, table,
                                            steps=table.shape[0]).terminal_cost


def _window_ok(jam: np.ndarray, n: int, w: int | None, per_input: bool) -> bool:
    counts = jam if per_input else jam.sum(axis=1, keepdims=True)
    T = jam.shape[0]
    w = T if w is None else w
    return all(np.all(counts[max(0, k - w + 1):k + 1].sum(axis=0) <= n) for k in range(T))


def _brute(design: MPCDesign, protocol: str, T: int, n: int, *, per_input: bool = False,
           window: int | None = None, accept: Any = None) -> tuple[float, np.ndarray]:
    """The worst admissible schedule by enumeration (shared: steps; else transmissions)."""
    base = _nominal_table(design, T)
    shared = bool(design.plant.shared_channel)
    m = design.plant.m
    cells = ([(k, None) for k in range(T)] if shared
             else [(k, i) for k in range(T) for i in range(m) if base[0, i] > 0])
    cap = len(cells) if (per_input or window is not None) else n
    best, arg = -math.inf, base
    for size in range(min(cap, len(cells)) + 1):
        for J in itertools.combinations(cells, size):
            jam = np.zeros((T, m))
            for k, i in J:
                if i is None:
                    jam[k] = 1.0
                else:
                    jam[k, i] = 1.0
            if shared:
                if not _window_ok(jam[:, :1], n, window, True):
                    continue
            elif not _window_ok(jam, n, window, per_input):
                continue
            table = base * (1.0 - jam)
            if accept is not None and not accept(table):
                continue
            v = _cost(design, protocol, table)
            if v > best:
                best, arg = v, table
    return best, arg


def _check(res: JammingAttack, design: MPCDesign, protocol: str, n: int) -> None:
    """The result's own consistency: cost recomputed, certificate honest, budget kept."""
    table = np.asarray(res.delivery)
    assert res.expected_cost == pytest.approx(_cost(design, protocol, table), rel=1e-12)
    assert res.certified
    assert res.upper_bound >= res.expected_cost
    assert res.gap <= TOL * max(1.0, res.expected_cost)
    jam = np.asarray(res.jamming)
    base = _nominal_table(design, table.shape[0])
    np.testing.assert_allclose(table, base * (1.0 - jam))
    assert set(np.unique(jam)) <= {0.0, 1.0}


# ================================================================== brute force = optimum
@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("channel", CHANNELS)
@pytest.mark.parametrize("n", [1, 3])
def test_paper_system_optimum_equals_brute_force(channel: str, protocol: str, n: int) -> None:
    d = _paper(channel)
    T = 12 if channel == "shared" else 8
    res = dosctl.jamming_schedule(d, protocol, n, T)
    best, _ = _brute(d, protocol, T, n)
    _check(res, d, protocol, n)
    assert res.expected_cost == pytest.approx(best, rel=1e-9)
    assert res.expected_jammed <= n


@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("shared", [True, False])
@pytest.mark.parametrize("seed", [4, 6, 17])
def test_random_plants_optimum_equals_brute_force(seed: int, shared: bool,
                                                  protocol: str) -> None:
    d = _random(seed, shared)
    T, n = (10, 3) if shared else (6, 3)
    res = dosctl.jamming_schedule(d, protocol, n, T)
    best, _ = _brute(d, protocol, T, n)
    _check(res, d, protocol, n)
    assert res.expected_cost == pytest.approx(best, rel=1e-9)


@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("seed", [0, 6])
def test_per_input_budget_equals_brute_force(seed: int, protocol: str) -> None:
    d = _random(seed, False)
    res = dosctl.jamming_schedule(d, protocol, 2, 5, per_input=True)
    best, _ = _brute(d, protocol, 5, 2, per_input=True)
    _check(res, d, protocol, 2)
    assert res.expected_cost == pytest.approx(best, rel=1e-9)
    assert np.all(np.asarray(res.jamming).sum(axis=0) <= 2)


@pytest.mark.parametrize(("channel", "T", "n", "w"),
                         [("shared", 12, 2, 4), ("shared", 10, 1, 3), ("independent", 6, 1, 3)])
@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_window_budget_equals_brute_force(channel: str, T: int, n: int, w: int,
                                          protocol: str) -> None:
    d = _paper(channel) if channel == "shared" else _random(6, False)
    res = dosctl.jamming_schedule(d, protocol, n, T, window=w)
    best, _ = _brute(d, protocol, T, n, window=w)
    _check(res, d, protocol, n)
    assert res.expected_cost == pytest.approx(best, rel=1e-9)
    jam = np.asarray(res.jamming)
    assert _window_ok(jam[:, :1] if channel == "shared" else jam, n, w, channel == "shared")
    assert res.window == w


# ============================================================================ references
@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("channel", CHANNELS)
def test_no_budget_is_the_nominal_cost(channel: str, protocol: str) -> None:
    d = _paper(channel)
    res = dosctl.jamming_schedule(d, protocol, 0, 20)
    nominal = dosctl.expected_closed_loop_cost(d, protocol, None, steps=20).terminal_cost
    assert res.expected_cost == pytest.approx(nominal, rel=1e-12)
    assert res.nominal_cost == pytest.approx(nominal, rel=1e-12)
    assert res.cost_increase == pytest.approx(0.0, abs=1e-12)
    assert res.expected_jammed == 0.0


def test_a_given_state_and_covariance_reach_the_nominal_cost() -> None:
    d = draw_design(np.random.default_rng(2), 2, 2, 3, shared=False, x_cov=True)
    x0, cov = np.array([0.5, -1.0]), 0.2 * np.eye(2)
    for kwargs in ({}, {"x0": x0}, {"x0": x0, "x_cov": cov}):
        res = dosctl.jamming_schedule(d, "udp", 0, 10, **kwargs)
        ref = dosctl.expected_closed_loop_cost(d, "udp", None, steps=10, **kwargs).terminal_cost
        assert res.nominal_cost == pytest.approx(ref, rel=1e-12)
        assert res.expected_cost == pytest.approx(ref, rel=1e-12)
    res = dosctl.jamming_schedule(d, "tcp", 2, 6, x0=x0, x_cov=cov)
    best = max(
        dosctl.expected_closed_loop_cost(d, "tcp", t, steps=6, x0=x0, x_cov=cov).terminal_cost
        for t in _all_tables(d, 6, 2))
    assert res.expected_cost == pytest.approx(best, rel=1e-9)


def _all_tables(design: MPCDesign, T: int, n: int) -> list[np.ndarray]:
    base = _nominal_table(design, T)
    cells = [(k, i) for k in range(T) for i in range(design.plant.m)]
    out = []
    for size in range(n + 1):
        for J in itertools.combinations(cells, size):
            t = base.copy()
            for k, i in J:
                t[k, i] = 0.0
            out.append(t)
    return out


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_n_equal_to_T_on_the_paper_system_is_all_dropped_but_the_last(protocol: str) -> None:
    """n = T: the worst schedule delivers only the last input (its cost psi u^2 counts, its
    effect on the state falls after the run); all dropped is the next worst."""
    d = _paper("shared")
    T = 12
    res = dosctl.jamming_schedule(d, protocol, T, T)
    best, _ = _brute(d, protocol, T, T)
    dropped = _cost(d, protocol, np.zeros((T, d.plant.m)))
    last = np.zeros((T, d.plant.m))
    last[-1] = 0.7
    assert res.expected_cost == pytest.approx(best, rel=1e-9)
    assert res.jammed_steps.tolist() == list(range(T - 1))
    assert res.expected_cost == pytest.approx(_cost(d, protocol, last), rel=1e-12)
    assert res.expected_cost > dropped
    # with T - 1 jams the same schedule: the all-dropped cost is the optimum of no budget
    assert dosctl.jamming_schedule(d, protocol, T - 1, T).expected_cost == pytest.approx(
        res.expected_cost, rel=1e-12)


def test_with_every_transmission_allowed_all_dropped_is_not_always_worst() -> None:
    """n = T m on independent channels: the optimum is above the all-dropped cost, by brute force."""
    d = _random(6, False)
    T = 5
    res = dosctl.jamming_schedule(d, "tcp", T * 2, T)
    best, _ = _brute(d, "tcp", T, T * 2)
    dropped = _cost(d, "tcp", np.zeros((T, 2)))
    assert res.expected_cost == pytest.approx(best, rel=1e-9)
    assert res.expected_cost >= dropped * (1 - 1e-12)


@pytest.mark.parametrize(("channel", "protocol"), [("shared", "udp"), ("independent", "tcp")])
def test_optimum_is_non_decreasing_in_the_budget(channel: str, protocol: str) -> None:
    d = _paper(channel) if channel == "shared" else _random(17, False)
    values = [dosctl.jamming_schedule(d, protocol, n, 14).expected_cost for n in range(0, 8)]
    assert all(b >= a * (1 - 1e-9) for a, b in itertools.pairwise(values))


@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("channel", CHANNELS)
def test_monte_carlo_of_the_returned_schedule_agrees(channel: str, protocol: str) -> None:
    d = _paper(channel)
    T = 30
    res = dosctl.jamming_schedule(d, protocol, 6, T)
    sim = dosctl.simulate(d, protocol, res, steps=T, realizations=4000, seed=3)
    lo, hi = sim.terminal_cost_ci(0.999)
    assert lo <= res.expected_cost <= hi
    np.testing.assert_allclose(sim.means[0], np.asarray(res.delivery))


def test_the_certificate_stays_valid_when_a_limit_stops_the_search() -> None:
    d = _random(4, True)
    T, n = 10, 3
    res = dosctl.jamming_schedule(d, "udp", n, T, max_nodes=3)
    best, _ = _brute(d, "udp", T, n)
    assert not res.certified
    assert res.upper_bound >= best * (1 - 1e-12)
    assert res.expected_cost <= best * (1 + 1e-12)


# ============================================================ the block structure
@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("shared", [True, False])
@pytest.mark.parametrize("seed", range(6))
def test_scalar_plant_optimum_is_one_consecutive_block(seed: int, shared: bool,
                                                       protocol: str) -> None:
    """The cited papers' structure where their assumptions hold: a scalar plant, LQ cost."""
    d = _random(seed, shared, n=1)
    T = 10
    for n in (2, 4):
        best, table = _brute(d, protocol, T, n)
        jammed = np.flatnonzero(table[:, 0] < _nominal_table(d, T)[0, 0])
        assert jammed.size == 0 or jammed[-1] - jammed[0] + 1 == jammed.size
        block = dosctl.jamming_schedule(d, protocol, n, T, family="block")
        assert block.expected_cost == pytest.approx(best, rel=1e-9)


def test_a_two_state_plant_where_the_consecutive_block_is_far_from_optimal() -> None:
    """Counterexample (random plant seed 6, independent channels, UDP-like): every other step."""
    d = _random(6, False)
    T, n = 8, 3
    best, _ = _brute(d, "udp", T, n)
    res = dosctl.jamming_schedule(d, "udp", n, T)
    block = dosctl.jamming_schedule(d, "udp", n, T, family="block")
    assert res.expected_cost == pytest.approx(best, rel=1e-9)
    assert res.jammed_steps.tolist() == [0, 2, 4]
    assert block.expected_cost < 0.5 * res.expected_cost
    assert block.certified and block.family == "block"


# ============================================================================ monitor
@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_against_a_monitor_equals_brute_force_under_the_alarm_budget(protocol: str) -> None:
    d = _paper("shared")
    T, n = 10, 4
    mon = WindowMonitor(0.7, 0.3, window=4)
    free = dosctl.jamming_schedule(d, protocol, n, T)
    p_free = float(mon.alarm_probability(np.asarray(free.delivery)[:, :1], T).values[-1])
    beta = 0.5 * p_free
    res = dosctl.jamming_schedule(d, protocol, n, T, monitor=mon, probability=beta)

    def accept(table: np.ndarray) -> bool:
        return float(mon.alarm_probability(table[:, :1], T).values[-1]) <= beta

    best, _ = _brute(d, protocol, T, n, accept=accept)
    _check(res, d, protocol, n)
    assert res.expected_cost == pytest.approx(best, rel=1e-9)
    assert res.alarm_probability <= beta
    assert res.alarm_budget == beta
    assert res.expected_cost <= free.expected_cost


def test_an_alarm_budget_below_the_false_alarm_probability_is_an_error() -> None:
    mon = WindowMonitor(0.7, 0.1, window=4)
    with pytest.raises(InputError, match="no schedule meets the alarm budget"):
        dosctl.jamming_schedule(_paper("shared"), "udp", 2, 10, monitor=mon, probability=0.0)


# ============================================================================ the model
def test_one_constraint_two_families_one_result() -> None:
    assert set(families(JammingBudget)) == {"schedule", "block"}
    d = _paper("shared")
    prob = AttackProblem(d, "udp", None, JammingBudget(3, 12))
    res = solve(prob)
    assert isinstance(res, JammingAttack)
    assert res.family == "schedule"
    ent = dosctl.jamming_schedule(d, "udp", 3, 12)
    assert res.expected_cost == pytest.approx(ent.expected_cost, rel=1e-12)
    row = res.to_pandas()
    assert list(row.columns[:9]) == list(dosctl.attacks.result.RESULT_COLUMNS)
    assert row["window"].iloc[0] is None


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"count": -1}, "count"),
        ({"count": 1.5}, "count"),
        ({"count": "3"}, "count"),
        ({"steps": 0}, "steps"),
        ({"window": 0}, "window"),
        ({"per_input": "yes"}, "per_input"),
        ({"probability": 0.1}, "needs a monitor"),
        ({"monitor": WindowMonitor(0.7, 0.3, window=4)}, "probability"),
        ({"monitor": WindowMonitor([0.7, 0.01], 0.3, window=4), "probability": 0.1},
         "monitor"),
        ({"tol": 0.0}, "tol"),
        ({"max_nodes": 0}, "max_nodes"),
        ({"family": "greedy"}, "family"),
    ],
)
def test_bad_inputs_get_the_one_error(kwargs: dict[str, Any], pattern: str) -> None:
    args: dict[str, Any] = {"count": 2, "steps": 8}
    args.update(kwargs)
    count, steps = args.pop("count"), args.pop("steps")
    with pytest.raises(InputError, match=pattern):
        dosctl.jamming_schedule(_paper("shared"), "udp", count, steps, **args)
