"""Study (e), the defender's frontier (:mod:`dosctl.studies.defender`).

Checked against independent computations: the calibrated thresholds against the monitors'
exact false-alarm probabilities (and their minimality over the candidate thresholds), the
worst attack against its budget, the boundary attack's catch probability against the running
mean's own dynamic programme and a fresh Monte Carlo, the recommendation against a hand-built
table, and reproducibility from the base seed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dosctl.attacks.iid import iid_attack
from dosctl.errors import InputError
from dosctl.infra.config import load_system, template
from dosctl.monitors import CusumMonitor, EWMAMonitor, RunningMeanMonitor, WindowMonitor
from dosctl.monitors.detection import DetectionRegion, alarm_probability
from dosctl.studies import defender
from dosctl.studies.defender import (
    ALL_MONITORS,
    defender_grid,
    defender_point,
    defender_study,
    frontier_table,
    make_monitor,
    monitor_label,
    plot_frontier,
    recommend_monitor,
)

#: A small, fast grid: the shared channel, UDP-like, one member of each family, 20 steps.
SMALL = [("running_mean", 10.0), ("window", 8.0), ("ewma", 0.3), ("cusum", 0.1)]


def _small_grid(**kw: object) -> list[dict[str, object]]:
    args: dict[str, object] = {
        "channels": ["shared"], "protocols": ["udp"], "monitors": SMALL,
        "false_alarms": [0.02], "steps": 20, "families": ("iid",),
    }
    args.update(kw)
    return defender_grid(**args)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def small() -> pd.DataFrame:
    df = defender_study(executor="serial", grid=_small_grid(), seed=5)
    assert df["error"].isna().all(), df["error"].dropna().tolist()
    return df


# ------------------------------------------------------------------ monitors of the grid
def test_make_monitor_builds_each_family() -> None:
    reg = DetectionRegion(0.7, 0.1)
    assert isinstance(make_monitor(reg, "running_mean", 10.0, 0.2), RunningMeanMonitor)
    assert make_monitor(reg, "running_mean", 10.0, 0.2).burn_in == 10
    assert make_monitor(reg, "window", 8.0, 0.2).window == 8
    assert isinstance(make_monitor(reg, "window", 8, 0.2), WindowMonitor)
    assert isinstance(make_monitor(reg, "ewma", 0.3, 0.2), EWMAMonitor)
    assert isinstance(make_monitor(reg, "cusum", 0.1, 2.0), CusumMonitor)
    assert monitor_label("window", 8.0) == "window(w=8)"
    assert monitor_label("running_mean", 10.0, True) == "running_mean(burn_in=10) scaled"
    with pytest.raises(InputError, match="monitor must be one of"):
        make_monitor(reg, "shewhart", 1.0, 0.2)
    with pytest.raises(InputError, match="parameter"):
        make_monitor(reg, "window", 2.5, 0.2)


def test_scaled_thresholds_follow_the_delivery_standard_deviation() -> None:
    reg = DetectionRegion([0.7, 0.01], 0.1)
    mon = make_monitor(reg, "running_mean", 10.0, 0.3, scaled=True)
    sd = np.sqrt(np.array([0.7 * 0.3, 0.01 * 0.99]))
    np.testing.assert_allclose(mon.thresholds, 0.3 * sd / sd.max(), rtol=1e-12)
    # on one shared channel "scaled" is the unscaled member
    shared = make_monitor(DetectionRegion(0.7, 0.1), "running_mean", 10.0, 0.3, scaled=True)
    np.testing.assert_allclose(shared.thresholds, [0.3])


def test_default_grid_covers_both_channels_protocols_and_every_monitor() -> None:
    pts = defender_grid()
    # 12 members per channel and protocol, plus the scaled running mean on independent channels
    assert len(pts) == 2 * len(ALL_MONITORS) + 2 * (len(ALL_MONITORS) + 1)
    assert {p["channel"] for p in pts} == {"shared", "independent"}
    assert {p["protocol"] for p in pts} == {"udp", "tcp"}
    assert {p["monitor"] for p in pts} == set(defender.MONITOR_FAMILIES)
    assert not any(p["scaled"] for p in pts if p["channel"] == "shared")
    with pytest.raises(InputError, match="channels must be among"):
        defender_grid(channels=["wifi"])
    with pytest.raises(InputError, match="false_alarm"):
        defender_grid(false_alarms=[1.5])
    with pytest.raises(InputError, match="families"):
        defender_grid(families=())


# ------------------------------------------------------------------ the frontier's claims
def test_calibrated_thresholds_meet_their_target(small: pd.DataFrame) -> None:
    reg = load_system().region("shared")
    for _, row in small.iterrows():
        mon = make_monitor(reg, row["monitor"], row["parameter"], row["threshold"])
        target = row["false_alarm"]
        if row["calibration"] == "exact":
            fa = mon.false_alarm_probability(row["steps"], method="exact")
            assert fa.values[-1] <= target + 1e-15
            assert fa.values[-1] == pytest.approx(row["false_alarm_achieved"], abs=1e-15)
            cand = mon.threshold_candidates(row["steps"])
            lower = cand[cand < row["threshold"]]
            if lower.size:  # the next smaller threshold misses the target: the smallest one
                below = mon.with_threshold(float(lower.max()))
                assert below.false_alarm_probability(row["steps"]).values[-1] > target
        else:  # Monte Carlo: the interval's upper end meets the target; a fresh run agrees
            assert row["false_alarm_ci_high"] <= target
            fresh = mon.false_alarm_probability(row["steps"], seed=12345, realizations=20000)
            assert fresh.ci_low[-1] <= target
    assert set(small["calibration"]) == {"exact", "monte_carlo"}  # the EWMA is Monte Carlo


def test_worst_attack_never_breaks_its_budget(small: pd.DataFrame) -> None:
    for _, row in small.iterrows():
        assert row["attack_alarm_probability"] <= row["attack_budget"] + 1e-12
        assert row["status"] in ("certified", "local")
        assert row["searched"] == "iid"
        assert row["expected_cost"] == pytest.approx(row["nominal_cost"] + row["cost_increase"])
        # the nominal channel is one of the attacker's options: the worst case is >= 0
        assert row["cost_increase"] >= -1e-9 * abs(row["nominal_cost"])


def test_boundary_attack_catch_probability(small: pd.DataFrame) -> None:
    cfg = load_system()
    design, reg = cfg.designs["shared"], cfg.region("shared")
    alpha = float(iid_attack(design, "udp", design.plant.x_mean, reg).delivery)
    for _, row in small.iterrows():
        assert float(row["boundary_alpha"]) == pytest.approx(alpha, rel=1e-5)
        if row["monitor"] == "running_mean":  # detection's own dynamic programme
            eps_region = DetectionRegion(0.7, row["threshold"])
            dp = alarm_probability(alpha, eps_region, row["steps"], burn_in=int(row["parameter"]))
            assert row["boundary_caught"] == pytest.approx(float(dp[-1]), abs=1e-12)
        # an independent simulation of the same monitor, within its 99.9 % interval
        mon = make_monitor(reg, row["monitor"], row["parameter"], row["threshold"])
        rng = np.random.default_rng(99)
        runs = 20000
        d = (rng.random((runs, row["steps"], 1)) < alpha).astype(np.int64)
        hits = int(mon.run(d).any(axis=1).sum())  # alarm at some step <= T
        p = hits / runs
        half = 3.3 * math.sqrt(max(p * (1 - p), 1.0 / runs) / runs)
        assert abs(row["boundary_caught"] - p) <= half + 1e-3


def test_frontier_is_reproducible_from_a_seed(small: pd.DataFrame) -> None:
    # the EWMA point (Monte Carlo calibration, attack and catch) and one exact point, again
    grid = [p for p in _small_grid() if p["monitor"] in ("ewma", "cusum")]
    keep = small["monitor"].isin(["ewma", "cusum"]).to_numpy()
    again = defender_study(executor="serial", grid=grid, seed=5)
    pd.testing.assert_frame_equal(small[keep].reset_index(drop=True), again)
    other = defender_study(executor="serial", grid=grid, seed=6)
    assert not other["seed"].equals(again["seed"])
    exact = (again["calibration"] == "exact").to_numpy()
    assert exact.any() and not exact.all()
    # exact calibrations do not depend on the seed; Monte Carlo ones do (and are seeded)
    np.testing.assert_array_equal(other["threshold"][exact], again["threshold"][exact])
    assert (other["threshold"][~exact] != again["threshold"][~exact]).all()


def test_point_rejects_bad_input() -> None:
    base = {"channel": "shared", "protocol": "udp", "monitor": "window", "parameter": 8.0,
            "false_alarm": 0.02, "steps": 20, "families": "iid"}
    with pytest.raises(InputError, match="channel must be one of"):
        defender_point(**{**base, "channel": "wifi"})  # type: ignore[arg-type]
    with pytest.raises(InputError, match="false_alarm"):
        defender_point(**{**base, "false_alarm": -0.1})  # type: ignore[arg-type]
    with pytest.raises(InputError, match="budget"):
        defender_point(**{**base, "budget": 2.0})  # type: ignore[arg-type]
    with pytest.raises(InputError, match="monitor must be one of"):
        defender_point(**{**base, "monitor": "shewhart"})  # type: ignore[arg-type]


# ------------------------------------------------------------------ summaries
def _table() -> pd.DataFrame:
    rows = []
    for fam, par, inc, caught in [("running_mean", 10.0, 3.0, 0.1), ("window", 8.0, 1.0, 0.2),
                                  ("cusum", 0.1, 1.0, 0.5), ("ewma", 0.3, 2.0, 0.3)]:
        rows.append({"channel": "shared", "protocol": "udp", "false_alarm": 0.01,
                     "monitor": fam, "parameter": par, "scaled": False,
                     "label": monitor_label(fam, par), "false_alarm_achieved": 0.009,
                     "calibration": "exact", "cost_increase": inc, "relative_increase": inc / 6,
                     "worst_family": "iid", "status": "local", "boundary_caught": caught,
                     "nominal_cost": 6.0, "error": None})
    return pd.DataFrame(rows)


def test_recommendation_and_margin_over_the_paper_monitor() -> None:
    rec = recommend_monitor(_table())
    assert len(rec) == 1
    r = rec.iloc[0]
    # window and cusum tie at 1.0; the tie goes to the one catching the paper's attack more
    assert r["recommended"] == "cusum(kappa=0.1)"
    assert r["paper_increase"] == 3.0 and r["margin"] == 2.0
    assert r["margin_relative"] == pytest.approx(2.0 / 3.0)
    no_ref = recommend_monitor(_table().iloc[1:])
    assert math.isnan(no_ref["paper_increase"].iloc[0])


def test_certified_only_when_the_bound_is_below_every_other_worst_case() -> None:
    """``certified``/``overlap``: the recommended monitor's bound against the others' found.

    cusum (found 1.0) is recommended; window found 1.0 too, ewma 2.0, the running mean 3.0.
    """
    t = _table()
    labels = dict(zip(t["monitor"], t["label"], strict=True))

    def rec(upper: float) -> pd.Series:
        return recommend_monitor(t.assign(upper_increase=upper)).iloc[0]

    r = rec(1.5)  # within the bound: window (1.0); ewma (2.0) and running mean (3.0) beaten
    assert r["recommended"] == labels["cusum"] and r["upper_increase"] == 1.5
    assert not r["certified"] and r["overlap"] == labels["window"]
    r = rec(2.5)
    assert not r["certified"] and r["overlap"] == f"{labels['window']},{labels['ewma']}"
    r = rec(math.nan)  # no bound: nothing is beaten for certain
    assert not r["certified"]
    assert set(r["overlap"].split(",")) == {labels[m] for m in ("window", "ewma", "running_mean")}
    # the tie removed: a bound below every other worst case found certifies
    t.loc[t["monitor"] == "window", "cost_increase"] = 1.2
    r = rec(1.1)
    assert r["certified"] and r["overlap"] == ""
    r = rec(1.2)  # equal to a worst case found: that monitor may be as good
    assert not r["certified"] and r["overlap"] == labels["window"]
    # a monitor left out of the comparison (weaker search) is not in the overlap
    t2 = t.assign(not_optimised="", upper_increase=1.1)
    t2.loc[t2["monitor"] == "window", ["cost_increase", "not_optimised"]] = [1.05, "schedule"]
    r = recommend_monitor(t2).iloc[0]
    assert r["certified"] and r["overlap"] == "" and r["not_compared"] == labels["window"]


def test_mixed_columns_certify_against_every_monitor_of_the_pool() -> None:
    t = _table().assign(increase_mixed=[3.5, 1.4, 1.6, 2.5], upper_mixed=[4.0, 1.5, 1.7, 2.6])
    labels = dict(zip(t["monitor"], t["label"], strict=True))
    r = recommend_monitor(t).iloc[0]
    assert r["recommended_mixed"] == labels["window"] and r["mixed_increase"] == 1.4
    assert r["mixed_certified"] and r["mixed_overlap"] == ""
    t.loc[t["monitor"] == "window", "upper_mixed"] = 1.6  # cusum's 1.6 is within it
    r = recommend_monitor(t).iloc[0]
    assert not r["mixed_certified"] and r["mixed_overlap"] == labels["cusum"]
    # a monitor without the randomised attack: its value unknown, nothing certified
    t.loc[t["monitor"] == "window", "upper_mixed"] = 1.5
    t.loc[t["monitor"] == "ewma", ["increase_mixed", "upper_mixed"]] = math.nan
    r = recommend_monitor(t).iloc[0]
    assert r["recommended_mixed"] == labels["window"] and not r["mixed_certified"]
    assert r["mixed_overlap"] == ""
    none = recommend_monitor(_table()).iloc[0]
    assert none["recommended_mixed"] == "" and math.isnan(none["mixed_increase"])
    assert not none["mixed_certified"]


@pytest.mark.parametrize("seed", range(20))
def test_certificate_columns_against_a_plain_loop_on_random_tables(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = _table()
    t["cost_increase"] = rng.choice([0.5, 1.0, 1.5, 2.0], size=len(t))
    t["upper_increase"] = t["cost_increase"] + rng.choice([0.0, 0.25, 0.6, np.inf], size=len(t))
    r = recommend_monitor(t).iloc[0]
    rows = sorted(t.to_dict("records"),
                  key=lambda d: (d["cost_increase"], -d["boundary_caught"]))
    best = rows[0]
    upper = best["upper_increase"]
    within = [d["label"] for d in t.to_dict("records")
              if d["label"] != best["label"] and not (d["cost_increase"] > upper)]
    assert r["recommended"] == best["label"]
    assert r["certified"] == (math.isfinite(upper) and not within)
    assert r["overlap"] == ",".join(within)


def test_a_monitor_whose_schedule_search_could_not_run_is_not_compared() -> None:
    # the EWMA's smaller worst case (0.5) comes from a weaker search (no free schedule): the
    # recommendation compares only fully searched monitors and names the one left out
    t = _table().assign(not_optimised="")
    t.loc[t["monitor"] == "ewma", ["cost_increase", "not_optimised"]] = [0.5, "schedule"]
    r = recommend_monitor(t).iloc[0]
    assert r["recommended"] == "cusum(kappa=0.1)" and r["cost_increase"] == 1.0
    assert r["not_compared"] == "ewma(lambda=0.3)"
    assert frontier_table(t)["not_optimised"].tolist().count("schedule") == 1
    # with no fully searched monitor in the group, the best found is still recommended
    only = recommend_monitor(t[t["monitor"] == "ewma"]).iloc[0]
    assert only["recommended"] == "ewma(lambda=0.3)" and only["not_compared"] == ""
    # tables written before the column existed: every monitor compared
    assert recommend_monitor(_table())["not_compared"].iloc[0] == ""


def test_schedule_search_is_reported_as_not_optimised_on_a_monte_carlo_monitor() -> None:
    # 20 steps: more EWMA states than the exact propagation keeps, so Monte Carlo
    base = {"channel": "shared", "protocol": "udp", "parameter": 0.3, "false_alarm": 0.05,
            "steps": 20, "families": "iid,schedule", "seed": 1}
    ewma = defender_point(monitor="ewma", **base)  # type: ignore[arg-type]
    assert ewma["calibration"] == "monte_carlo"
    assert ewma["not_optimised"] == "schedule"
    cusum = defender_point(monitor="cusum", **{**base, "parameter": 0.1})  # type: ignore[arg-type]
    assert cusum["not_optimised"] == ""


def test_frontier_table_keeps_the_best_member_per_family() -> None:
    t = pd.concat([_table(), _table().assign(parameter=20.0, cost_increase=0.5,
                                             label="x")]).reset_index(drop=True)
    front = frontier_table(t)
    assert len(front) == 4 and (front["cost_increase"] == 0.5).all()
    with pytest.raises(InputError):
        frontier_table(t.assign(error="boom"))


def test_plot_frontier_draws_one_curve_per_family(small: pd.DataFrame) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plot_frontier(small)
    ax = fig.axes[0]
    assert len(ax.get_lines()) == 4
    styles = {(ln.get_linestyle(), ln.get_marker()) for ln in ax.get_lines()}
    assert len(styles) == 4  # greyscale-distinguishable
    plt.close(fig)


def test_any_system_file(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(template().replace("delivery = 0.7", "delivery = 0.8"), encoding="utf-8")
    cfg = load_system(path)
    grid = defender_grid(system=path, channels=cfg.channels[:1], protocols=["tcp"],
                         monitors=[("cusum", 0.1)], steps=15, families=("iid",))
    df = defender_study(executor="serial", grid=grid)
    assert df["error"].isna().all(), df["error"].tolist()
    assert df["system"].iloc[0] == str(path)
    reg = cfg.region(cfg.channels[0])
    mon = make_monitor(reg, "cusum", 0.1, df["threshold"].iloc[0])
    assert mon.false_alarm_probability(15).values[-1] <= 0.01 + 1e-15
