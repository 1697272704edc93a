"""The randomised defence (dosctl.attacks.budget.game) against enumeration and brute force.

References: the game on every deterministic schedule of a short run (exact enumeration),
the attacker's and the operator's linear programmes solved separately (max-min = min-max),
and a brute-force search over the operator's mixtures on a grid of the simplex.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog

from dosctl import (
    CusumMonitor,
    InputError,
    MPCDesign,
    RunningMeanMonitor,
    WindowMonitor,
    expected_closed_loop_cost,
    randomised_defence,
)
from dosctl.attacks.budget.game import solve_game

from .helpers import random_design_on


def _design(seed: int) -> MPCDesign:
    return random_design_on(seed, True, 0.7)


MONITORS = (RunningMeanMonitor(0.7, 0.3, burn_in=2), WindowMonitor(0.7, 0.4, window=3),
            CusumMonitor(0.7, 1.2, drift=0.1))


def _enumerate(design: MPCDesign, steps: int) -> tuple[np.ndarray, np.ndarray]:
    pats = np.array(list(itertools.product((0.0, 1.0), repeat=steps)))[:, :, None]
    c = np.array([expected_closed_loop_cost(design, "udp", np.repeat(z, 2, axis=1),
                                            steps=steps).terminal_cost for z in pats])
    a = np.array([[m.alarm_probability(z, steps, method="exact").values[-1] for z in pats]
                  for m in MONITORS])
    return c, a


def _value_against(q: np.ndarray, c: np.ndarray, a: np.ndarray, beta: float) -> float:
    """The attacker's best mixture against the operator's mixture ``q`` (one constraint)."""
    res = linprog(-c, A_ub=(q @ a)[None, :], b_ub=[beta], A_eq=np.ones((1, c.size)),
                  b_eq=[1.0], bounds=[(0, None)] * c.size, method="highs")
    assert res.status == 0
    return float(-res.fun)


@pytest.mark.parametrize("seed", [1, 2])
def test_game_matches_enumeration_and_brute_force(seed: int) -> None:
    design, steps, beta = _design(seed), 7, 0.15
    c, a = _enumerate(design, steps)
    assert 0 < a.mean() < 1  # the monitors do alarm on some schedules and not on others
    exact, mu, dual, _w, _t = solve_game(c, a, beta)
    assert exact == pytest.approx(dual, rel=1e-9)  # max-min = min-max
    assert np.all(a @ mu <= beta + 1e-9) and mu.sum() == pytest.approx(1.0)
    g = randomised_defence(design, "udp", MONITORS, steps=steps, budget=beta,
                           labels=["rm", "window", "cusum"], tol=1e-9)
    nominal = g.nominal_cost
    assert g.certified
    assert g.value + nominal == pytest.approx(exact, rel=1e-7)
    assert g.upper_bound + nominal == pytest.approx(exact, rel=1e-7)
    # the equilibrium mixture holds the attacker to the value ...
    assert _value_against(g.mixture, c, a, beta) == pytest.approx(exact, rel=1e-7)
    # ... and no mixture on a grid of the simplex does better
    grid = [np.array(q) / 20 for q in itertools.product(range(21), repeat=3) if sum(q) == 20]
    values = [_value_against(q, c, a, beta) for q in grid]
    assert min(values) >= exact - 1e-9
    # every monitor alone: (1 - beta) A_i + beta B, and the mixture is no worse
    for i, row in g.pure.iterrows():
        silent = c[a[i] < 0.5].max()
        assert row["value"] + nominal == pytest.approx(
            (1 - beta) * silent + beta * max(c.max(), silent), rel=1e-9)
        assert _value_against(np.eye(3)[i], c, a, beta) == pytest.approx(
            row["value"] + nominal, rel=1e-7)
    assert g.value <= g.pure["value"].min() + 1e-9
    # the attacker's best response keeps every monitor's own budget
    alarms = np.array([[lab in r.split(",") for lab in g.labels]
                       for r in g.response["alarms"]], dtype=float)
    assert np.all(g.response["weight"].to_numpy() @ alarms <= beta + 1e-9)


def test_solve_game_fractional_alarms() -> None:
    """Primal and dual agree on schedules of means too (alarm probabilities in (0, 1))."""
    rng = np.random.default_rng(4)
    c = rng.uniform(0, 10, 30)
    a = rng.uniform(0, 1, (4, 30))
    a[:, 0] = 0.0  # one schedule keeps every budget
    v, mu, d, w, _t = solve_game(c, a, 0.2)
    assert v == pytest.approx(d, rel=1e-9)
    assert np.all(w >= -1e-12) and np.all(a @ mu <= 0.2 + 1e-9)


def test_bad_input() -> None:
    design = _design(1)
    with pytest.raises(InputError, match="monitors must hold 2"):
        randomised_defence(design, "udp", MONITORS[:1], steps=5, budget=0.1)
    with pytest.raises(InputError, match="labels"):
        randomised_defence(design, "udp", MONITORS, steps=5, budget=0.1, labels=["a"])
    with pytest.raises(InputError, match="monitors"):
        randomised_defence(design, "udp", [MONITORS[0], "cusum"], steps=5, budget=0.1)
