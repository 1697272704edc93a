"""simulate(..., monitor=M) with every monitor family, from the API and from the CLI.

The monitor ``dosctl defend`` recommends (a CUSUM, calibrated to a false-alarm target) runs in
the closed loop; its Monte Carlo alarm rate agrees with its exact alarm probability within the
rate's Clopper-Pearson interval, on the paper's shared and independent channels and on a
random plant with 3 states and 2 inputs.  The same for a window and the paper's running mean
with a burn-in; a monitor that does not fit the plant is refused naming ``monitor``.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import dosctl
from dosctl import (
    CusumMonitor,
    DetectionRegion,
    EWMAMonitor,
    MonitorAlarms,
    MPCDesign,
    RunningMeanMonitor,
    WindowMonitor,
    calibrate,
    load_system,
    simulate,
)
from dosctl.cli import main
from dosctl.errors import InputError, RegionDimensionError, RegionError
from dosctl.loop.closedloop import _simulate_loop
from dosctl.model.random_systems import draw_plant
from dosctl.monitors.spec import monitor_label, parse_monitor_spec
from dosctl.studies.defender import ALL_MONITORS, make_monitor

CFG = load_system()
PAPER = CFG.designs
STEPS = 30
FALSE_ALARM = 0.01


def recommended_cusum(region: DetectionRegion, kappa: float = 0.2) -> CusumMonitor:
    """The CUSUM member as dosctl defend builds and calibrates it (defender_point)."""
    label = monitor_label("cusum", kappa)  # what defend prints, e.g. cusum(kappa=0.2)
    spec = parse_monitor_spec(label)
    cal = calibrate(
        lambda h: make_monitor(region, spec.family, spec.parameter, h, spec.scaled),
        FALSE_ALARM,
        STEPS,
    )
    assert cal.method == "exact" and cal.achieved <= FALSE_ALARM
    assert isinstance(cal.monitor, CusumMonitor)
    return cal.monitor


def check_agreement(alarms: MonitorAlarms | None, R: int) -> None:
    assert alarms is not None and alarms.exact is not None and alarms.exact.exact
    assert alarms.alarm.shape == (R, STEPS) and alarms.realizations == R
    lo, hi = alarms.rate_ci(0.99)
    exact = alarms.exact_rate
    assert exact is not None and lo <= exact <= hi, (alarms.rate, lo, hi, exact)
    assert alarms.agrees(0.99)
    # the whole curve P(alarm by k): inside the pointwise intervals at a few steps (at a
    # level that allows for the number of steps and cases compared)
    mc = alarms.probability(0.9999)
    for k in (STEPS // 3, STEPS // 2, STEPS):
        assert mc.ci_low[k - 1] <= alarms.exact.values[k - 1] <= mc.ci_high[k - 1]
    np.testing.assert_array_equal(mc.values, alarms.alarmed.mean(axis=0))


def _plants() -> list[tuple[str, object, object]]:
    """(name, design, fixed attack means) of the paper's channels and two random plants."""
    out: list[tuple[str, object, object]] = [
        ("paper shared", PAPER["shared"], 0.6),
        ("paper independent", PAPER["independent"], [0.62, 0.05]),
    ]
    for shared in (False, True):
        rng = np.random.default_rng(20)
        plant = draw_plant(rng, 3, 2, shared=shared)
        # deliveries on a grid of 1/20, where the CUSUM's lattice (hence its exact
        # probability) is small; the rest as draw_design draws it
        mu = np.round(np.atleast_1d(np.asarray(plant.channel.spec, dtype=float)) * 20) / 20
        plant = plant.with_delivery(float(mu[0]) if shared else mu.tolist())
        Cq, Co = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        d = MPCDesign(plant, 3, Cq @ Cq.T + 0.5 * np.eye(3), Co @ Co.T + 0.5 * np.eye(3),
                      np.diag(rng.uniform(0.2, 2.0, size=2)))
        attack = float(mu[0] - 0.1) if shared else (mu - 0.1).tolist()
        out.append((f"random 3x2 {'shared' if shared else 'independent'}", d, attack))
    return out


PLANTS = _plants()


@pytest.mark.parametrize(("name", "design", "attack"), PLANTS, ids=[p[0] for p in PLANTS])
def test_recommended_cusum_runs_and_agrees_with_its_exact_probability(
    name: str, design, attack
) -> None:  # type: ignore[no-untyped-def]
    assert design.plant.n == (2 if name.startswith("paper") else 3) and design.plant.m == 2
    region = DetectionRegion.around(design, 0.1)
    mon = recommended_cusum(region)
    R = 3000
    sim = simulate(design, "udp", attack, steps=STEPS, realizations=R, seed=3, monitor=mon)
    assert sim.alarms is not None and sim.alarms.monitor is mon
    check_agreement(sim.alarms, R)
    # the exact probability is the monitor's own, under the attack's means
    table = design.plant.channel.draws(design.plant.channel.table(attack, STEPS))
    np.testing.assert_array_equal(
        sim.alarms.exact.values, mon.alarm_probability(table, STEPS, method="exact").values
    )
    # the nominal run's alarm rate is the calibrated false alarm
    nom = simulate(design, "udp", steps=STEPS, realizations=R, seed=4, monitor=mon)
    assert nom.alarms is not None and nom.alarms.exact_rate is not None
    assert nom.alarms.exact_rate <= FALSE_ALARM
    check_agreement(nom.alarms, R)


@pytest.mark.parametrize(("name", "design", "attack"), PLANTS, ids=[p[0] for p in PLANTS])
def test_window_and_running_mean_with_burn_in_agree(name: str, design, attack) -> None:  # type: ignore[no-untyped-def]
    region = DetectionRegion.around(design, 0.1)
    mu = design.plant.channel.spec
    R = 3000
    for mon in (
        WindowMonitor(mu, 0.25, window=8),
        RunningMeanMonitor(region, burn_in=10),
        RunningMeanMonitor(region, burn_in=5, epsilon_schedule=lambda k: max(0.1, 1.0 / k)),
    ):
        sim = simulate(design, "tcp", attack, steps=STEPS, realizations=R, seed=5, monitor=mon)
        check_agreement(sim.alarms, R)


def test_the_alarms_are_the_monitors_run_on_the_deliveries() -> None:
    d = PAPER["independent"]
    mon = WindowMonitor([0.7, 0.01], 0.25, window=5)
    sim = simulate(d, "udp", [0.6, 0.05], steps=STEPS, realizations=50, seed=1, monitor=mon)
    assert sim.alarms is not None
    np.testing.assert_array_equal(sim.alarms.alarm, mon.run(sim.delivered))
    first = sim.alarms.first_alarm
    for r in range(50):
        hits = np.flatnonzero(sim.alarms.alarm[r])
        assert first[r] == (hits[0] if hits.size else -1)
    assert sim.alarms.rate == pytest.approx(float(np.mean(first >= 0)))
    df = sim.alarms.to_pandas()
    assert list(df.columns) == ["step", "alarm_rate", "ci_low", "ci_high", "exact"]
    assert df.attrs["monitor"] == repr(mon)
    assert "alarm" in sim.to_pandas().columns
    # the reference loop reports the same alarms
    ref = _simulate_loop(d, "udp", [0.6, 0.05], steps=STEPS, realizations=50, seed=1,
                         monitor=mon)
    assert ref.alarms is not None
    np.testing.assert_array_equal(ref.alarms.alarm, sim.alarms.alarm)


def test_no_exact_probability_for_a_policy_or_a_monte_carlo_monitor() -> None:
    d = PAPER["shared"]
    cusum = recommended_cusum(DetectionRegion.around(d, 0.1))
    sim = simulate(d, "udp", lambda k, X: np.full(2, 0.6), steps=STEPS, realizations=20,
                   monitor=cusum)
    assert sim.alarms is not None and sim.alarms.exact is None and sim.alarms.agrees() is None
    ewma = EWMAMonitor(0.7, 0.2, lam=0.2)
    sim = simulate(d, "udp", 0.6, steps=STEPS, realizations=20, monitor=ewma)
    assert sim.alarms is not None and sim.alarms.exact is None
    assert np.isnan(sim.alarms.to_pandas()["exact"]).all()


def test_region_and_monitor() -> None:
    d = PAPER["independent"]
    region = DetectionRegion([0.7, 0.01], 0.1)
    cusum = recommended_cusum(region)
    # region alone: the paper's running mean on it is the operator's monitor
    sim = simulate(d, "udp", "iid", steps=5, realizations=3, region=region)
    assert sim.alarms is not None and isinstance(sim.alarms.monitor, RunningMeanMonitor)
    assert sim.alarms.monitor.region == region and sim.alarms.monitor.burn_in == 0
    # both: the attacker respects the region, the operator runs the monitor
    a = simulate(d, "udp", "iid", steps=5, realizations=3, region=region, monitor=cusum)
    assert a.alarms is not None and a.alarms.monitor is cusum
    np.testing.assert_array_equal(a.means, sim.means)
    # a running mean lends its effective region to a named attack; a CUSUM lends none
    rm = RunningMeanMonitor(region, burn_in=2)
    b = simulate(d, "udp", "iid", steps=5, realizations=3, monitor=rm)
    np.testing.assert_array_equal(b.means, sim.means)
    with pytest.raises(InputError, match="attack 'iid' needs a detection region"):
        simulate(d, "udp", "iid", steps=5, realizations=3, monitor=cusum)
    with pytest.raises(InputError, match=r"region must be a DetectionRegion or None; found "
                       r"RunningMeanMonitor \(a monitor goes in monitor="):
        simulate(d, "udp", steps=5, realizations=3, region=rm)  # type: ignore[arg-type]


def test_a_monitor_that_does_not_fit_the_plant_is_refused() -> None:
    d, ds = PAPER["independent"], PAPER["shared"]
    with pytest.raises(RegionError, match=r"monitor does not fit the plant: the plant has 2 "
                       r"independent channels.*found a shared-channel monitor"):
        simulate(d, "udp", steps=3, realizations=2, monitor=CusumMonitor(0.7, 3.0, drift=0.2))
    with pytest.raises(RegionError, match=r"monitor does not fit the plant: the plant has one "
                       r"shared channel.*found an independent-channel monitor with 2"):
        simulate(ds, "udp", steps=3, realizations=2,
                 monitor=WindowMonitor([0.7, 0.7], 0.2, window=4))
    with pytest.raises(RegionDimensionError, match="monitor has the wrong number of channels "
                       "for the plant; expected dim 2.*found dim 3"):
        simulate(d, "udp", steps=3, realizations=2,
                 monitor=WindowMonitor([0.7, 0.01, 0.5], 0.2, window=4))
    with pytest.raises(RegionError, match=r"monitor must watch the plant's nominal delivery "
                       r"\[0.7, 0.01\].*found a monitor with nominal \[0.6, 0.01\]"):
        simulate(d, "udp", steps=3, realizations=2,
                 monitor=RunningMeanMonitor([0.6, 0.01], 0.1))
    with pytest.raises(InputError, match="monitor must be a dosctl.monitors.DeliveryMonitor .* "
                       "found DetectionRegion"):
        simulate(d, "udp", steps=3, realizations=2,
                 monitor=DetectionRegion([0.7, 0.01], 0.1))  # type: ignore[arg-type]


# --------------------------------------------------------------------------- labels and CLI


def test_every_label_defend_prints_is_read_back() -> None:
    for family, parameter in ALL_MONITORS:
        for scaled in (False, True):
            label = monitor_label(family, parameter, scaled)
            spec = parse_monitor_spec(label)
            assert (spec.family, spec.parameter, spec.scaled, spec.threshold) == (
                family, parameter, scaled, None
            )
            assert spec.label == label
    spec = parse_monitor_spec(" window( w = 10 , threshold=0.3 ) ")
    assert (spec.family, spec.parameter, spec.threshold) == ("window", 10.0, 0.3)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("cusum", "--monitor must be a monitor label FAMILY"),
        ("cusum(kappa=0.2", "--monitor must be a monitor label"),
        ("bogus(kappa=0.2)", "unknown monitor family; expected one of running_mean, window, "
         "ewma, cusum; found 'bogus'"),
        ("cusum(kapa=0.2)", "cusum takes kappa= and optionally threshold=; found 'kapa'"),
        ("cusum()", "must list KEY=VALUE pairs"),
        ("cusum(threshold=2)", "cusum needs kappa="),
        ("cusum(kappa=0.2, kappa=0.3)", "gives kappa= twice"),
        ("cusum(kappa=nan)", "kappa must be a finite number; found 'nan'"),
        ("cusum(kappa=-1)", "kappa must be >= 0"),
        ("ewma(lambda=0)", r"lambda must lie in \(0, 1\]"),
        ("window(w=2.5)", "w must be an integer >= 1; found '2.5'"),
        ("running_mean(burn_in=-1)", "burn_in must be an integer >= 0"),
        ("cusum(kappa=0.2, threshold=-1)", "threshold must be >= 0"),
        ("cusum(kappa=0.2) scaledd", "may end with 'scaled' only"),
    ],
)
def test_bad_monitor_labels_give_one_line_errors(
    text: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(InputError, match=message):
        parse_monitor_spec(text)
    assert main(["simulate", "--monitor", text, "--steps", "3", "--realizations", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("dosctl simulate: error: --monitor")
    assert re.search(message, err)


def _cli_numbers(out: str) -> tuple[float, float, float, float]:
    m = re.search(r"alarm rate by step \d+ ([\d.]+) \(99% CI ([\d.]+) \.\. ([\d.]+)\); exact "
                  r"P\(alarm by step \d+\) ([\d.]+)", out)
    assert m is not None, out
    rate, lo, hi, exact = (float(g) for g in m.groups())
    return rate, lo, hi, exact


@pytest.mark.parametrize(("channel", "attack"), [("shared", "0.6"), ("independent", "0.65")])
def test_cli_runs_defends_recommendation(
    channel: str, attack: str, capsys: pytest.CaptureFixture[str]
) -> None:
    R = 1500
    label = monitor_label("cusum", 0.2)
    assert main(["simulate", "--channel", channel, "--attack", attack, "--monitor", label,
                 "--steps", str(STEPS), "--realizations", str(R), "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert f"monitor {label}: threshold" in out and "calibrated to P(false alarm by step" in out
    rate, lo, hi, exact = _cli_numbers(out)
    assert lo <= exact <= hi
    # the same numbers from the API
    design, region = PAPER[channel], CFG.region(channel)
    mon = recommended_cusum(region)
    sim = simulate(design, "udp", float(attack), steps=STEPS, realizations=R, seed=2,
                   region=region, monitor=mon)
    assert sim.alarms is not None and sim.alarms.exact_rate is not None
    assert rate == pytest.approx(sim.alarms.rate, abs=5e-5)
    assert exact == pytest.approx(sim.alarms.exact_rate, abs=5e-5)
    assert (lo, hi) == pytest.approx(sim.alarms.rate_ci(0.99), abs=5e-5)


def test_cli_threshold_given_and_flag_conflicts(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--channel", "independent", "--attack", "0.65", "--monitor",
                 "running_mean(burn_in=10, threshold=0.1)", "--steps", str(STEPS),
                 "--realizations", "400"]) == 0
    out = capsys.readouterr().out
    assert "monitor running_mean(burn_in=10): threshold 0.1 (given)" in out
    _, lo, hi, exact = _cli_numbers(out)
    assert lo <= exact <= hi
    region = CFG.region("independent")
    expect = RunningMeanMonitor(region, burn_in=10).alarm_probability([0.65, 0.65], STEPS)
    assert exact == pytest.approx(float(expect.values[-1]), abs=5e-5)
    for argv, message in [
        (["--monitor", "cusum(kappa=0.2, threshold=3)", "--false-alarm", "0.05"],
         "--false-alarm calibrates the threshold; found both --false-alarm 0.05 and "
         "threshold=3 in --monitor"),
        (["--false-alarm", "0.05"], "--false-alarm calibrates the threshold of --monitor; "
         "found --false-alarm 0.05 without --monitor"),
        (["--monitor", "cusum(kappa=0.2)", "--false-alarm", "0.01,0.02"],
         "--false-alarm must be one probability"),
        (["--monitor", "cusum(kappa=0.2) scaled", "--channel", "shared"],
         "scaled needs independent channels"),
    ]:
        assert main(["simulate", "--steps", "3", "--realizations", "2", *argv]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err


# ------------------------------------------------- dosctl's own attack objects in simulate
def test_simulate_takes_attack_results_and_policies_as_they_come_back() -> None:
    # issue 21: simulate(design, "udp", iid_attack_result) said "attack must be numeric"
    cfg = load_system()
    for channel in ("shared", "independent"):
        d, region = cfg.designs[channel], cfg.region(channel)
        x = d.plant.x_mean
        iid = dosctl.iid_attack(d, "udp", x, region)
        a = simulate(d, "udp", iid, steps=6, realizations=50, seed=1)
        b = simulate(d, "udp", iid.delivery, steps=6, realizations=50, seed=1)
        np.testing.assert_array_equal(a.means, b.means)
        np.testing.assert_array_equal(a.cumulative_cost, b.cumulative_cost)
        mon = RunningMeanMonitor(region, burn_in=2)
        bud = dosctl.budgeted_attack(d, "udp", mon, steps=6, budget=1.0, families=("iid",),
                                     progress=False)
        c = simulate(d, "udp", bud, steps=6, realizations=50, seed=1, monitor=mon)
        np.testing.assert_allclose(c.means[0], bud.delivery)
        assert c.alarms is not None and c.alarms.exact_rate is not None
        pol = dosctl.NonStationaryPolicy(d, "udp", region)
        p = simulate(d, "udp", pol, steps=3, realizations=4, seed=1)
        q = simulate(d, "udp", pol.closed_loop, steps=3, realizations=4, seed=1)
        np.testing.assert_array_equal(p.means, q.means)
        ns = dosctl.nonstationary_attack(d, "udp", x, region)
        r = simulate(d, "udp", ns, steps=d.horizon, realizations=10, seed=1)
        np.testing.assert_allclose(r.means[0], ns.delivery)
        # a result for another protocol, another design or a shorter run is refused, naming it
        with pytest.raises(InputError, match=r"attack must be computed for the protocol "
                           r"simulated \(tcp\); found a IIDAttack for udp"):
            simulate(d, "tcp", iid, steps=6, realizations=5)
        with pytest.raises(InputError, match=rf"attack must cover the run: the "
                           rf"NonStationaryAttack's schedule has {d.horizon} steps"):
            simulate(d, "udp", ns, steps=d.horizon + 5, realizations=5)
        other = cfg.designs["independent" if channel == "shared" else "shared"]
        with pytest.raises(InputError, match="policy of the design simulated"):
            simulate(other, "udp", pol, steps=3, realizations=2)
