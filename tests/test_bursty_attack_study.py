"""Study: burstiness against added losses (dosctl.studies.bursty_attack)."""

from __future__ import annotations

import numpy as np
import pytest

import dosctl
from dosctl import GilbertElliott, expected_closed_loop_cost
from dosctl.model.random_systems import draw_design
from dosctl.studies.bursty_attack import (
    BURSTY_ATTACK_COLUMNS,
    BURSTY_ATTACKERS,
    bursty_attack_table,
)


@pytest.mark.parametrize("with_monitor", [False, True])
def test_the_attackers_rows_against_direct_evaluation(with_monitor: bool) -> None:
    rng = np.random.default_rng(70 + with_monitor)
    d = draw_design(rng, 2, 2, 2, shared=True, x_cov=True)
    steps, band = 8, (0.0, 0.6)
    mon = (dosctl.RunningMeanMonitor(dosctl.DetectionRegion.around(d, 0.2), burn_in=2)
           if with_monitor else None)
    tab = bursty_attack_table(d, "udp", epsilon=0.1, steps=steps, correlation=band,
                              monitor=mon, tol=1e-3)
    assert tuple(tab.columns) == BURSTY_ATTACK_COLUMNS
    assert tuple(tab["attacker"]) == ("nominal", *BURSTY_ATTACKERS)
    assert bool(tab["certified"].all())
    rows = tab.set_index("attacker")
    mu = float(d.plant.channel.mean[0])
    np.testing.assert_allclose(rows.loc["nominal", "expected_cost"],
                               expected_closed_loop_cost(d, "udp", steps=steps).terminal_cost,
                               rtol=1e-12)
    iid = rows.loc["iid"]
    assert iid["correlation"] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(iid["expected_cost"], expected_closed_loop_cost(
        d, "udp", iid["mean_delivery"], steps=steps).terminal_cost, rtol=1e-10)
    assert abs(iid["mean_delivery"] - mu) <= 0.1 + 1e-12
    same, free, nominal = (rows.loc[a] for a in BURSTY_ATTACKERS[1:])
    assert same["mean_delivery"] == pytest.approx(iid["mean_delivery"], abs=1e-12)
    assert nominal["mean_delivery"] == pytest.approx(mu, abs=1e-12)
    for r in (same, free, nominal):  # the chain of (mean, correlation) has the row's cost
        ch = GilbertElliott.with_mean(r["mean_delivery"], max(float(r["correlation"]), 0.0))
        np.testing.assert_allclose(r["expected_cost"], expected_closed_loop_cost(
            d, "udp", ch, steps=steps).terminal_cost, rtol=1e-9)
        assert band[0] - 1e-12 <= r["correlation"] <= band[1] + 1e-12
    # IID chains are in every Markov family at the same mean, and the free family holds all
    assert same["expected_cost"] >= iid["expected_cost"] - iid["gap"]
    assert free["expected_cost"] >= max(same["expected_cost"], nominal["expected_cost"]) - (
        free["gap"] + 1e-9)
    np.testing.assert_allclose(tab["gain_over_iid"], tab["cost_increase"] / iid["cost_increase"],
                               rtol=1e-12)
    if with_monitor:
        assert mon is not None
        beta = iid["alarm_probability"]
        assert (tab["alarm_probability"].iloc[1:] <= beta + 1e-12).all()
        np.testing.assert_allclose(rows.loc["nominal", "alarm_probability"],
                                   mon.false_alarm_probability(steps).values[-1], rtol=1e-12)
    else:
        assert tab["alarm_probability"].isna().all()
