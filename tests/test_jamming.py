"""The randomised jammer (dosctl.attacks.jamming): one Constraint subclass on the one problem.

Every value is checked against a computation that does not go through the module: the
expected cost of :meth:`dosctl.MPCDesign.expected_cost` at the returned delivery, and the
exact maximum over the polytope of delivery means written directly in the means ``a``
(``0 <= a <= mu``, ``sum (1 - a / mu) <= limit``) by face enumeration
(:func:`dosctl.boxqp.enumerate_polytope_qp`) or by a grid of jamming probabilities.
"""

from __future__ import annotations

import functools
import itertools
import math
from typing import Any

import numpy as np
import pytest

import dosctl
from dosctl import InputError, MPCDesign, NonFiniteError
from dosctl.attacks import (
    Attack,
    AttackProblem,
    ExpectedJamming,
    JammingAttack,
    jamming_attack,
    solve,
)
from dosctl.attacks.problem import families
from dosctl.attacks.result import RESULT_COLUMNS
from dosctl.boxqp import enumerate_box_qp, enumerate_polytope_qp
from dosctl.model.random_systems import draw_design

TOL = 1e-6
PROTOCOLS = ("udp", "tcp")
CHANNELS = ("shared", "independent")


# ============================================================================== helpers
@functools.cache
def _cfg() -> dosctl.SystemConfig:
    return dosctl.load_system()


@functools.cache
def _paper(channel: str, N: int | None = None) -> MPCDesign:
    """The paper system's design of ``channel`` (its own horizon, or ``N``)."""
    d = _cfg().designs[channel]
    if N is None:
        return d
    n, m = d.plant.n, d.plant.m
    return MPCDesign(d.plant, N, d.Q, d.Omega[:n, :n], d.Psi[:m, :m])


@functools.cache
def _random(seed: int, shared: bool, N: int) -> MPCDesign:
    return draw_design(np.random.default_rng(seed), 2, 2, N, shared=shared)


def _x(d: MPCDesign) -> Any:
    return d.plant.x_mean


def _scale(v: float) -> float:
    """The absolute tolerance of a cost ``v`` (the certificate's)."""
    return TOL * max(1.0, abs(v))


def _transmissions(d: MPCDesign) -> int:
    """Transmissions over the horizon: one per step (shared) or per input and step."""
    return d.horizon * (1 if d.plant.shared_channel else d.plant.m)


def _brute_force(d: MPCDesign, protocol: str, limit: float, per_input: bool = False) -> float:
    """Exact maximum of the paper's expected cost over the jammer's delivery means.

    Written in the means themselves: on independent channels ``a`` (time-major, ``N m``) with
    ``0 <= a <= mu`` and ``sum (1 - a / mu) <= limit`` (per input with ``per_input``); on a
    shared channel ``t`` (one mean per step, ``a = kron(t, 1_m)``) with ``0 <= t <= mu`` and
    ``sum (1 - t / mu) <= limit``.  Face enumeration is exact for every inertia.
    """
    q = d.attack_quadratic(protocol, _x(d))
    N, m = d.horizon, d.plant.m
    if d.plant.shared_channel:
        E = np.kron(np.eye(N), np.ones((m, 1)))
        H, c = E.T @ q.H @ E, E.T @ q.c
        mu = np.full(N, float(d.plant.channel.mean[0]))
        A, b = -(1.0 / mu)[None, :], np.array([limit - N])
    else:
        H, c = q.H, q.c
        mu = d.attack_means(None).ravel()
        if per_input:
            A = np.zeros((m, N * m))
            for i in range(m):
                A[i, i::m] = -1.0 / mu[i::m]
            b = np.full(m, limit - N)
        else:
            A, b = -(1.0 / mu)[None, :], np.array([limit - N * m])
    res = enumerate_polytope_qp(H, c, np.zeros(mu.size), mu, A, b)
    return float(res.value + q.const)


def _per_input_jammed(res: JammingAttack, d: MPCDesign) -> np.ndarray:
    """Expected jammed transmissions of each input (one channel on a shared channel)."""
    jam = np.asarray(res.jamming, dtype=float)
    if res.family == "iid":
        return d.horizon * np.atleast_1d(jam)
    return jam[:, :1].sum(axis=0) if res.shared else jam.sum(axis=0)


# ================================================================== the constraint's shape
def test_one_constraint_class_registers_two_families() -> None:
    assert set(families(ExpectedJamming)) == {"nonstationary", "iid"}
    assert ExpectedJamming.default_family == "nonstationary"
    d = _paper("independent")
    prob = AttackProblem(d, "udp", _x(d), ExpectedJamming(2))
    assert isinstance(prob.constraint, ExpectedJamming)
    assert prob.constraint.limit == 2.0 and isinstance(prob.constraint.limit, float)
    res = solve(prob)
    assert isinstance(res, JammingAttack) and isinstance(res, Attack)
    assert res.family == "nonstationary"
    same = jamming_attack(d, "udp", _x(d), 2)
    assert same.expected_cost == pytest.approx(res.expected_cost, rel=TOL)
    with pytest.raises(InputError, match="family must be one of"):
        solve(prob, "closed-loop")


def test_the_result_has_the_one_shape() -> None:
    for family in ("nonstationary", "iid"):
        for channel in CHANNELS:
            d = _paper(channel)
            res = jamming_attack(d, "udp", _x(d), 1.5, family=family)
            df = res.to_pandas()
            assert tuple(df.columns[: len(RESULT_COLUMNS)]) == RESULT_COLUMNS
            for col in ("jamming", "expected_jammed", "limit", "per_input", "family"):
                assert col in df.columns
            assert res.certified
            assert res.upper_bound >= res.expected_cost
            assert res.gap == pytest.approx(res.upper_bound - res.expected_cost, abs=1e-12)
            assert res.gap <= _scale(res.expected_cost)
            assert res.cost_increase == pytest.approx(res.expected_cost - res.nominal_cost,
                                                      rel=1e-12, abs=1e-12)
    d = _paper("shared")
    assert isinstance(jamming_attack(d, "udp", _x(d), 1.5, family="iid").delivery, float)
    d = _paper("independent")
    assert np.shape(jamming_attack(d, "udp", _x(d), 1.5, family="iid").delivery) == (2,)
    assert np.shape(jamming_attack(d, "udp", _x(d), 1.5).delivery) == (d.horizon, 2)


# ============================================================== (a) the ends of the budget
@pytest.mark.parametrize("channel", CHANNELS)
@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("family", ["nonstationary", "iid"])
def test_no_budget_is_the_nominal_cost(channel: str, protocol: str, family: str) -> None:
    d = _paper(channel)
    res = jamming_attack(d, protocol, _x(d), 0, family=family)
    nominal = d.expected_cost(protocol, _x(d))
    assert res.expected_cost == nominal  # j = 0 exactly: no solver involved
    assert res.nominal_cost == nominal and res.cost_increase == 0.0
    assert res.expected_jammed == 0.0 and res.certified
    np.testing.assert_array_equal(np.asarray(res.jamming), 0.0)


@pytest.mark.parametrize("channel", CHANNELS)
@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_a_budget_that_cannot_bind_is_the_whole_box(channel: str, protocol: str) -> None:
    """From N m (N per input) the budget does not bind: the maximum over ``[0, mu]``.

    Delivery 0 everywhere is feasible, so the optimum is at least the all-dropped cost; it is
    the exact box maximum (enumerated), which can exceed it (test below).
    """
    d = _paper(channel, 3)
    x = _x(d)
    dropped = d.expected_cost(protocol, x, 0.0)
    q = d.attack_quadratic(protocol, x)
    N, m = d.horizon, d.plant.m
    if channel == "shared":
        E = np.kron(np.eye(N), np.ones((m, 1)))
        mu = np.full(N, float(d.plant.channel.mean[0]))
        box = enumerate_box_qp(E.T @ q.H @ E, E.T @ q.c, np.zeros(N), mu)
    else:
        box = enumerate_box_qp(q.H, q.c, np.zeros(N * m), d.attack_means(None).ravel())
    exact = float(box.value + q.const)
    for per_input, limit in ((False, _transmissions(d)), (False, 1e3), (True, N)):
        res = jamming_attack(d, protocol, x, limit, per_input=per_input)
        assert res.certified
        assert res.expected_cost >= dropped - _scale(dropped)
        assert res.expected_cost == pytest.approx(exact, rel=TOL, abs=TOL)
        assert res.expected_cost <= res.upper_bound
        iid = jamming_attack(d, protocol, x, limit, per_input=per_input, family="iid")
        assert iid.expected_cost >= dropped - _scale(dropped)  # j = 1 is a constant jamming


def test_dropping_everything_is_not_always_the_worst() -> None:
    """TCP-like, independent channels, paper system: with an unlimited budget the jammer lets
    some packets through (the delivered inputs are paid for in ``Psi`` and the law was designed
    for the nominal means), and the certified optimum is above the all-dropped cost."""
    d = _paper("independent")
    x = _x(d)
    res = jamming_attack(d, "tcp", x, _transmissions(d))
    dropped = d.expected_cost("tcp", x, 0.0)
    assert res.certified
    assert res.expected_cost > dropped + 1e3 * _scale(dropped)
    assert res.expected_jammed < _transmissions(d) - 1.0
    assert res.upper_bound >= res.expected_cost


# ======================================================= (b) the certified optimum is exact
BRUTE_CASES = [
    *[("paper", ch, N, p, lim) for ch, N in (("shared", 2), ("shared", 4), ("independent", 2),
                                            ("independent", 3))
      for p in PROTOCOLS for lim in (0.5, 1.3)],
    *[("random", ch, N, p, lim) for ch, N in (("shared", 3), ("independent", 2))
      for p in PROTOCOLS for lim in (0.7, 1.6)],
]


@pytest.mark.parametrize(("source", "channel", "N", "protocol", "limit"), BRUTE_CASES)
def test_certified_optimum_equals_brute_force(
    source: str, channel: str, N: int, protocol: str, limit: float
) -> None:
    designs = (
        [_paper(channel, N)] if source == "paper"
        else [_random(seed, channel == "shared", N) for seed in range(4)]
    )
    for d in designs:
        exact = _brute_force(d, protocol, limit)
        res = jamming_attack(d, protocol, _x(d), limit)
        assert res.certified
        assert res.expected_cost == pytest.approx(exact, rel=TOL, abs=TOL)
        assert res.upper_bound >= exact - _scale(exact)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_per_input_budget_equals_brute_force(protocol: str) -> None:
    for d in (_paper("independent", 2), _random(7, False, 2), _random(8, False, 3)):
        for limit in (0.4, 1.1):
            exact = _brute_force(d, protocol, limit, per_input=True)
            res = jamming_attack(d, protocol, _x(d), limit, per_input=True)
            assert res.certified
            assert res.expected_cost == pytest.approx(exact, rel=TOL, abs=TOL)


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_shared_channel_against_a_grid_of_the_cost_itself(protocol: str) -> None:
    """N = 2 on a shared channel: a grid of jamming probabilities, costs from expected_cost."""
    d = _paper("shared", 2)
    x = _x(d)
    mu = float(d.plant.channel.mean[0])
    grid = np.linspace(0.0, 1.0, 81)  # the limits below are on the grid
    for limit in (0.5, 1.0, 1.5):
        best = -math.inf
        for j1, j2 in itertools.product(grid, grid):
            if j1 + j2 <= limit + 1e-12:
                a = mu * (1.0 - np.array([j1, j2]))
                best = max(best, d.expected_cost(protocol, x, a))
        res = jamming_attack(d, protocol, x, limit)
        assert res.expected_cost >= best - _scale(best)  # never below a feasible point
        assert res.expected_cost <= best + 1e-3 * max(1.0, best)  # and the grid comes close


def test_per_input_on_a_shared_channel_is_the_same_row() -> None:
    d = _paper("shared")
    for limit in (0.5, 2.0):
        a = jamming_attack(d, "udp", _x(d), limit)
        b = jamming_attack(d, "udp", _x(d), limit, per_input=True)
        assert b.expected_cost == pytest.approx(a.expected_cost, rel=TOL)


# ==================================================================== (c) monotone in limit
@pytest.mark.parametrize("channel", CHANNELS)
@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("family", ["nonstationary", "iid"])
def test_optimum_is_non_decreasing_in_the_limit(channel: str, protocol: str,
                                                 family: str) -> None:
    d = _paper(channel)
    limits = np.linspace(0.0, _transmissions(d) + 1.0, 12)
    costs = [jamming_attack(d, protocol, _x(d), float(v), family=family) for v in limits]
    for lo, hi in itertools.pairwise(costs):
        assert lo.certified and hi.certified
        assert hi.expected_cost >= lo.expected_cost - _scale(lo.expected_cost)
        assert hi.upper_bound >= lo.expected_cost - _scale(lo.expected_cost)


# =============================================================== (d) the schedule is feasible
@pytest.mark.parametrize("channel", CHANNELS)
@pytest.mark.parametrize("protocol", PROTOCOLS)
@pytest.mark.parametrize("family", ["nonstationary", "iid"])
@pytest.mark.parametrize("per_input", [False, True])
def test_schedule_is_feasible_and_its_cost_is_reported(
    channel: str, protocol: str, family: str, per_input: bool
) -> None:
    for d in (_paper(channel), _random(3, channel == "shared", 4)):
        x = _x(d)
        mu = d.attack_means(None)  # (N, m) nominal
        for limit in (0.3, 1.7, 4.0):
            res = jamming_attack(d, protocol, x, limit, family=family, per_input=per_input)
            deliv = np.asarray(res.delivery, dtype=float)
            jam = np.asarray(res.jamming, dtype=float)
            assert deliv.shape == jam.shape
            nominal = mu if deliv.ndim == 2 else (mu[0, 0] if deliv.ndim == 0 else mu[0])
            assert np.all(deliv >= 0.0) and np.all(deliv <= nominal)
            assert np.all(jam >= 0.0) and np.all(jam <= 1.0)
            np.testing.assert_allclose(deliv, nominal * (1.0 - jam), rtol=0, atol=1e-15)
            slack = limit * (1.0 + 1e-12)
            if per_input or res.shared:
                assert np.all(_per_input_jammed(res, d) <= slack)
            assert res.expected_jammed == pytest.approx(float(_per_input_jammed(res, d).sum()),
                                                        rel=1e-12, abs=1e-12)
            if not per_input:
                assert res.expected_jammed <= slack
            if res.shared and deliv.ndim == 2:
                np.testing.assert_array_equal(deliv[:, 0:1] * np.ones((1, d.plant.m)), deliv)
            cost = d.expected_cost(protocol, x, res.delivery)
            assert cost == pytest.approx(res.expected_cost, rel=1e-12, abs=1e-12)


# ========================================================================= (e) bad limits
BAD = [
    (-1, InputError, r"^limit must be >= 0; found -1(\.0)?$"),
    ("1.5", InputError, r"^limit must be a real number; found '1\.5' \(a string\)$"),
    (True, InputError, r"^limit must be a real number; found True \(a boolean\)$"),
    (math.nan, NonFiniteError, r"^limit must be finite; found nan$"),
]


@pytest.mark.parametrize(("value", "cls", "pattern"), BAD, ids=["negative", "string",
                                                                "boolean", "nan"])
def test_bad_limits_get_the_one_error(value: Any, cls: type[Exception], pattern: str) -> None:
    d = _paper("independent")
    for make in (
        lambda: jamming_attack(d, "udp", _x(d), value),
        lambda: jamming_attack(d, "udp", _x(d), value, family="iid"),
        lambda: AttackProblem(d, "udp", _x(d), ExpectedJamming(value)),
    ):
        with pytest.raises(cls, match=pattern) as info:
            make()
        assert type(info.value) is cls


def test_bad_per_input_is_a_flag_error() -> None:
    d = _paper("independent")
    with pytest.raises(InputError, match=r"^per_input must be True or False; found 'yes'"):
        jamming_attack(d, "udp", _x(d), 1.0, per_input="yes")  # type: ignore[arg-type]


# ============================================================ (f) iid is at most the schedule
@pytest.mark.parametrize("channel", CHANNELS)
@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_iid_is_at_most_the_schedule(channel: str, protocol: str) -> None:
    for d in (_paper(channel), _random(5, channel == "shared", 5)):
        for limit in (0.5, 2.0, 6.0):
            for per_input in (False, True):
                ns = jamming_attack(d, protocol, _x(d), limit, per_input=per_input)
                iid = jamming_attack(d, protocol, _x(d), limit, per_input=per_input,
                                     family="iid")
                assert iid.certified and ns.certified
                assert iid.expected_cost <= ns.expected_cost + _scale(ns.expected_cost)
                assert iid.upper_bound >= iid.expected_cost
