"""One attack problem, one result shape (dosctl.attacks.problem, dosctl.attacks.result)."""

from __future__ import annotations

import math
import sys
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import dosctl
from dosctl.attacks import (
    AlarmBudget,
    Attack,
    AttackProblem,
    BudgetedAttack,
    Constraint,
    DetectionAwareAttack,
    IIDAttack,
    NonStationaryAttack,
    RegionConstraint,
    solve,
)
from dosctl.attacks.problem import check_probability, families
from dosctl.attacks.result import RESULT_COLUMNS
from dosctl.errors import DimensionError, InputError, NonFiniteError, ProbabilityError, RegionError
from dosctl.model import protocols


@pytest.fixture(scope="module")
def cfg() -> dosctl.SystemConfig:
    return dosctl.load_system()


def _mon(region: dosctl.DetectionRegion) -> dosctl.RunningMeanMonitor:
    return dosctl.RunningMeanMonitor(region, burn_in=3)


def _budget(mon: dosctl.RunningMeanMonitor, steps: int) -> float:
    """The false-alarm probability by ``steps`` plus 0.05: a budget the nominal means meet."""
    return float(mon.false_alarm_probability(steps).values[-1]) + 0.05


def _results(cfg: dosctl.SystemConfig) -> list[Attack]:
    d, r = cfg.designs["shared"], cfg.region("shared")
    x = d.plant.x_mean
    return [
        dosctl.iid_attack(d, "udp", x, r),
        dosctl.iid_attack(cfg.designs["independent"], "tcp", x, cfg.region("independent")),
        dosctl.nonstationary_attack(d, "udp", x, r),
        dosctl.detection_aware_attack(d, "udp", x, r, budget=0.9, steps=20, burn_in=5, grid=51),
        dosctl.budgeted_attack(d, "udp", _mon(r), steps=8, budget=_budget(_mon(r), 8),
                               families=("iid",)),
    ]


def test_every_result_has_the_one_shape(cfg: dosctl.SystemConfig) -> None:
    for res in _results(cfg):
        assert isinstance(res, Attack)
        df = res.to_pandas()
        assert tuple(df.columns[: len(RESULT_COLUMNS)]) == RESULT_COLUMNS
        assert len(df) == 1
        assert res.cost_increase == pytest.approx(res.expected_cost - res.nominal_cost,
                                                  rel=1e-12, abs=1e-12)
        assert isinstance(res.certified, bool)
        if res.certified:
            assert res.upper_bound >= res.expected_cost - 1e-9 * max(1.0, abs(res.expected_cost))
            assert res.gap == pytest.approx(res.upper_bound - res.expected_cost,
                                            rel=1e-9, abs=1e-9)
        else:  # a local search: no bound, never None
            assert math.isnan(res.upper_bound) and math.isnan(res.gap)
        assert isinstance(res.method, str) and res.method
        assert df["protocol"].iloc[0] == res.protocol.value


def test_certificates_are_honest(cfg: dosctl.SystemConfig) -> None:
    iid_s, iid_i, ns, da, bud = _results(cfg)
    assert isinstance(iid_s, IIDAttack) and iid_s.certified and iid_s.gap == 0.0
    assert isinstance(iid_i, IIDAttack) and iid_i.certified
    assert isinstance(ns, NonStationaryAttack) and ns.certified
    assert ns.upper_bound == pytest.approx(ns.value + ns.const + ns.gap, rel=1e-12)
    assert isinstance(da, DetectionAwareAttack) and not da.certified
    assert isinstance(bud, BudgetedAttack) and bud.certified  # the IID family is certified
    assert isinstance(iid_s.delivery, float)
    assert np.asarray(iid_i.delivery).shape == (cfg.designs["independent"].plant.m,)
    assert ns.delivery.shape == (cfg.designs["shared"].horizon, cfg.designs["shared"].plant.m)


def test_solve_dispatches_to_the_public_functions(cfg: dosctl.SystemConfig) -> None:
    d, r = cfg.designs["independent"], cfg.region("independent")
    x = d.plant.x_mean
    region_problem = AttackProblem(d, "udp", x, RegionConstraint(r))
    a, b = solve(region_problem), dosctl.iid_attack(d, "udp", x, r)
    assert np.array_equal(a.delivery, b.delivery) and a.expected_cost == b.expected_cost
    ns_problem = AttackProblem(d, "tcp", x, RegionConstraint(r, "running-mean", burn_in=1))
    a = solve(ns_problem, "nonstationary")
    b = dosctl.nonstationary_attack(d, "tcp", x, r, constraint="running-mean", burn_in=1)
    assert a.expected_cost == pytest.approx(b.expected_cost, rel=1e-9)
    budget = AlarmBudget(dosctl.RunningMeanMonitor(r, burn_in=5), 0.5, 20)
    a = solve(AttackProblem(d, "udp", x, budget), "iid", grid=41)
    b = dosctl.detection_aware_attack(d, "udp", x, r, budget=0.5, steps=20, burn_in=5, grid=41)
    assert np.array_equal(a.delivery, b.delivery) and a.expected_cost == b.expected_cost
    mon = _mon(r)
    beta = _budget(mon, 6)
    a = solve(AttackProblem(d, "udp", None, AlarmBudget(mon, beta, 6)), families=("iid",))
    b = dosctl.budgeted_attack(d, "udp", mon, steps=6, budget=beta, families=("iid",))
    assert np.allclose(a.delivery, b.delivery) and a.expected_cost == b.expected_cost
    assert set(families(RegionConstraint)) == {"iid", "nonstationary", "markov"}
    assert set(families(AlarmBudget)) == {"iid", "closed-loop", "markov"}


def test_problem_is_checked_once_at_construction(cfg: dosctl.SystemConfig) -> None:
    d, r = cfg.designs["shared"], cfg.region("shared")
    with pytest.raises(InputError, match="design"):
        AttackProblem("design", "udp", None, RegionConstraint(r))
    with pytest.raises(InputError, match="constraint"):
        AttackProblem(d, "udp", None, r)  # type: ignore[arg-type]
    with pytest.raises(RegionError):
        AttackProblem(d, "udp", None, RegionConstraint(cfg.region("independent")))
    with pytest.raises(InputError, match="constraint"):
        AttackProblem(d, "udp", None, RegionConstraint(r, "mean"))
    with pytest.raises(InputError, match="burn_in"):
        AttackProblem(d, "udp", None, RegionConstraint(r, "horizon-mean", burn_in=2))
    with pytest.raises(DimensionError, match="x0"):
        AttackProblem(d, "udp", [1.0, 2.0, 3.0], RegionConstraint(r))
    with pytest.raises(ProbabilityError, match="budget"):
        AttackProblem(d, "udp", None, AlarmBudget(dosctl.RunningMeanMonitor(r, burn_in=2), 1.5, 10))
    with pytest.raises(DimensionError, match="monitor"):
        AttackProblem(d, "udp", None,
                      AlarmBudget(dosctl.RunningMeanMonitor([0.7, 0.7], 0.1), 0.5, 10))
    with pytest.raises(InputError, match="steps"):
        AttackProblem(d, "udp", None, AlarmBudget(dosctl.RunningMeanMonitor(r), 0.5, 0))
    p = AttackProblem(d, "UDP", d.plant.x_mean, RegionConstraint(r))
    assert p.protocol is dosctl.Protocol.UDP and isinstance(p.constraint, Constraint)
    with pytest.raises(InputError, match="family"):
        solve(p, "schedule")
    with pytest.raises(InputError, match="problem"):
        solve("problem")  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", ["0.5", True, None, [0.1, 0.2], float("nan"), -0.1, 2])
def test_one_budget_check(bad: Any) -> None:
    # the one validation policy (dosctl._validate): NaN is not finite, a number outside [0, 1]
    # is not a probability, a list is not one number, a string or a boolean is not a number
    kind = (DimensionError if isinstance(bad, list)
            else NonFiniteError if isinstance(bad, float) and np.isnan(bad)
            else ProbabilityError if isinstance(bad, (float, int)) and not isinstance(bad, bool)
            else InputError)
    with pytest.raises(kind, match="budget"):
        check_probability("budget", bad)
    assert check_probability("budget", np.float32(0.25)) == 0.25


def _count(fn: Callable[[], object]) -> Counter[str]:
    """Calls of the protocol parser and of the design's state moments during ``fn()``."""
    codes = {
        protocols.as_protocol.__code__: "as_protocol",
        dosctl.MPCDesign.state_moment.__code__: "state_moment",
    }
    seen: Counter[str] = Counter()

    def prof(frame: Any, event: str, arg: object) -> None:
        if event == "call" and frame.f_code in codes:
            seen[codes[frame.f_code]] += 1

    sys.setprofile(prof)
    try:
        fn()
    finally:
        sys.setprofile(None)
    return seen


def test_iid_attack_parses_once(cfg: dosctl.SystemConfig) -> None:
    for ch in cfg.channels:
        d, r = cfg.designs[ch], cfg.region(ch)
        seen = _count(lambda d=d, r=r: dosctl.iid_attack(d, "udp", d.plant.x_mean, r))
        assert seen["as_protocol"] == 1
        assert seen["state_moment"] <= 2  # the law moment and the quadratic (was 4)
