"""The parameter-fit study (dosctl.studies.fit): one grid point recomputed independently."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dosctl import InputError, MPCDesign, expected_closed_loop_cost, load_system
from dosctl.attacks.named import iid_delivery
from dosctl.attacks.nonstationary import nonstationary_attack
from dosctl.paper import reproduce
from dosctl.studies import fit

#: The paper's Section VII table, typed from the paper (not from dosctl).
PAPER = {
    ("independent", "udp"): (7.671, 13.26, 18.217),
    ("independent", "tcp"): (7.3483, 8.6890, 8.5251),
    ("shared", "udp"): (7.736, 8.695, 8.862),
    ("shared", "tcp"): (7.3473, 7.3687, 7.3697),
}
POINT = {"reading": "per-step", "horizon": 3, "steps": 8, "psi": 0.5, "omega": 2.0,
         "angle": 0.7}


@pytest.fixture(scope="module")
def fitted():
    grid = [POINT, {**POINT, "angle": 2.0}]
    df = fit.fit_study(executor="serial", grid=grid)
    assert df["error"].isna().all()
    return fit.fit_residuals(df, reproduce.PAPER_TERMINAL_COSTS)


def _design(channel: str, noise: float) -> tuple[MPCDesign, object]:
    cfg = load_system()
    base = cfg.plants[channel]
    plant = type(base)(base.sys, base.channel, noise * np.eye(2))
    d = MPCDesign(plant, POINT["horizon"], np.eye(2), POINT["omega"] * np.eye(2),
                  POINT["psi"] * np.eye(2))
    return d, cfg.region(channel)


def test_one_point_recomputed_against_the_paper(fitted) -> None:
    row = fitted.iloc[0]
    r, s = float(row["x0_radius"]), float(row["noise"])
    u = np.array([math.cos(POINT["angle"]), math.sin(POINT["angle"])])
    T = POINT["steps"]
    rel = []
    for (ch, p), paper in PAPER.items():
        d, region = _design(ch, s)  # one design with the fitted noise, X_0 = r u: no split
        sched = fit.mean_path_schedule(d, p, region, u, T)
        # the schedule is the receding attacker's first step on the mean path
        mean = expected_closed_loop_cost(d, p, sched, x0=u, steps=T).mean
        for k in range(T):
            first = nonstationary_attack(d, p, mean[k], region).delivery[0]
            assert np.allclose(sched[k], first, atol=1e-12)
        for attack, schedule, target in zip(
            ("nominal", "iid", "nonstationary"),
            (None, iid_delivery(d, p, region, u), sched),
            paper,
            strict=True,
        ):
            cost = expected_closed_loop_cost(d, p, schedule, x0=r * u, steps=T).terminal_cost
            e = f"{ch}_{p}_{attack}"
            assert row[f"cost_{e}"] == pytest.approx(cost, rel=1e-9)
            assert row[f"rel_{e}"] == pytest.approx(cost / target - 1.0, rel=1e-9, abs=1e-12)
            rel.append(cost / target - 1.0)
    assert row["rms_rel_residual"] == pytest.approx(math.sqrt(np.mean(np.square(rel))), rel=1e-9)
    assert row["max_rel_residual"] == pytest.approx(np.max(np.abs(rel)), rel=1e-9)


def test_fitted_scale_minimises_the_relative_residual(fitted) -> None:
    row = fitted.iloc[0]
    entries = fit.fit_entries()
    a = np.array([row[f"unit_x0_{c}_{p}_{t}"] for c, p, t in entries])
    b = np.array([row[f"unit_noise_{c}_{p}_{t}"] for c, p, t in entries])
    target = np.array([PAPER[(c, p)][fit.FIT_ATTACKS.index(t)] for c, p, t in entries])

    def loss(r2: float, s: float) -> float:
        return float(np.sum(((r2 * a + s * b) / target - 1.0) ** 2))

    r2, s = float(row["x0_radius"]) ** 2, float(row["noise"])
    best = loss(r2, s)
    # a fine grid around the fit and the unconstrained least squares clipped to >= 0
    for f1 in np.linspace(0.5, 1.5, 21):
        for s2 in np.linspace(0.0, 2.0 * s + 0.05, 21):
            assert loss(f1 * r2, s2) >= best - 1e-12
    ls = np.linalg.lstsq(np.c_[a / target, b / target], np.ones(12), rcond=None)[0]
    if np.all(ls >= 0):
        assert np.allclose([r2, s], ls, rtol=1e-6, atol=1e-9)


def test_best_fit_summary_and_table(fitted) -> None:
    summary = fit.summarise_fit(fitted)
    assert len(summary) == 1 and summary["points"].iloc[0] == 2
    best = fit.best_fit(fitted)
    assert best["rms_rel_residual"] == fitted["rms_rel_residual"].min()
    assert summary["min_max_rel_residual"].iloc[0] == fitted["max_rel_residual"].min()
    table = fit.fitted_costs(best, reproduce.PAPER_TERMINAL_COSTS)
    assert len(table) == 12
    assert np.allclose(table["fitted"] - table["paper"], table["abs_residual"])
    assert set(table["paper"]) == {v for t in PAPER.values() for v in t}


def test_bad_inputs_and_the_monitor_burn_in() -> None:
    assert fit.DETECTION_BURN_IN == reproduce.DETECTION_BURN_IN
    with pytest.raises(InputError, match="reading"):
        fit.fit_point("per step", 3, 5, 1.0, 1.0, 0.0)
    with pytest.raises(InputError, match="psi"):
        fit.fit_point("per-step", 3, 5, -1.0, 1.0, 0.0)
    with pytest.raises(InputError, match="missing"):
        fit.fit_residuals(fit.fit_study(executor="serial", grid=[POINT]), {})


def test_looser_readings_open_loop_then_iid_and_whether_they_hold_over_the_run() -> None:
    d, region = _design("independent", 0.0)
    u = np.array([math.cos(0.7), math.sin(0.7)])
    lo, hi = (np.broadcast_to(b, (2,)) for b in region.bounds)
    sched, ok = fit.open_loop_schedule(d, "udp", region, u, 12, reading="horizon-mean")
    att = nonstationary_attack(d, "udp", u, region, constraint="horizon-mean")
    assert np.allclose(sched[:3], att.delivery) and np.allclose(sched[3:], att.iid_delivery)
    run_mean = sched.mean(axis=0)  # the run's mean, computed directly
    assert ok and np.all(run_mean >= lo - 1e-9) and np.all(run_mean <= hi + 1e-9)
    # a horizon of 3 inside a burn-in of 10 leaves the first steps free: the running mean of
    # the run can leave C after the burn-in, and the flag must say so when it does
    sched, ok = fit.open_loop_schedule(d, "udp", region, u, 12, reading="running-mean",
                                       burn_in=10)
    means = np.cumsum(sched, axis=0) / np.arange(1, 13)[:, None]
    inside = bool(np.all(means[10:] >= lo - 1e-9) and np.all(means[10:] <= hi + 1e-9))
    assert ok == inside
    rows = fit.fit_study(executor="serial", grid=[{**POINT, "reading": "horizon-mean"}])
    assert bool(rows["meets_reading"].iloc[0])


def test_receding_check_agrees_with_the_mean_path(fitted) -> None:
    row = fitted.iloc[0]
    check = fit.receding_check(row, realizations=200, seed=1)
    assert len(check) == 4
    for r in check.itertuples():
        assert r.mean_path_exact == pytest.approx(row[f"cost_{r.channel}_{r.protocol}_nonstationary"])
        # the state-feedback attacker's first step is the IID mean almost everywhere here, so
        # the two agree within the Monte Carlo error (4 standard errors)
        se = (r.receding_ci99_high - r.receding_ci99_low) / (2 * 2.576)
        assert abs(r.receding_mc - r.mean_path_exact) <= 4 * se
    with pytest.raises(InputError, match="per-step"):
        fit.receding_check({**dict(row), "reading": "horizon-mean"})
