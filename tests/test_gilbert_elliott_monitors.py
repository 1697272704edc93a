"""Exact alarm probabilities of every monitor on a Gilbert--Elliott (bursty) channel.

Each monitor's dynamic programme with the chain's state in it is checked against independent
computations: enumeration of every chain path and every delivery sequence (the monitor's own
``run`` gives the alarms of each sequence, so the union over two independent links is not
assumed to factor), the IID programme when ``p + r = 1`` or ``d_G = d_B``, and Monte Carlo
of the sampled chain at ``T = 50`` within a Clopper-Pearson interval.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dosctl import (
    CusumMonitor,
    DeliveryMonitor,
    DetectionRegion,
    EWMAMonitor,
    GilbertElliott,
    RunningMeanMonitor,
    WindowMonitor,
    calibrate,
)
from dosctl.errors import DimensionError, InputError
from dosctl.monitors.estimate import clopper_pearson


def _sequences(steps: int) -> np.ndarray:
    """All 0/1 sequences of length ``steps``, shape (2^steps, steps), in product order."""
    return np.array(list(itertools.product((0, 1), repeat=steps)), dtype=bool)


def _likelihood(chain: GilbertElliott, link: int, steps: int) -> np.ndarray:
    """P(delivery sequence) of one stationary link, summed over all 2^steps state paths."""
    p, r = float(chain.good_to_bad[link]), float(chain.bad_to_good[link])
    dg, db = float(chain.delivery_good[link]), float(chain.delivery_bad[link])
    P = np.array([[1 - p, p], [r, 1 - r]])
    pi = np.array([r, p]) / (p + r)
    paths = _sequences(steps).astype(int)  # 1 = bad
    prob = pi[paths[:, 0]] * np.prod(P[paths[:, :-1], paths[:, 1:]], axis=1)
    d = np.where(paths == 1, db, dg)  # (paths, steps)
    seq = _sequences(steps)[:, None, :]  # (sequences, 1, steps)
    per = np.prod(np.where(seq, d[None], 1.0 - d[None]), axis=2)  # (sequences, paths)
    return np.asarray(per @ prob)


def _enumerated(monitor: DeliveryMonitor, chain: GilbertElliott, steps: int,
                inputs: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """P(alarm by k), P(alarm at k) by enumeration; ``inputs`` columns gated by one link."""
    seqs = _sequences(steps)
    if chain.links == 1:
        delivered = np.repeat(seqs[:, :, None], inputs, axis=2)
        weight = _likelihood(chain, 0, steps)
    else:
        assert chain.links == 2
        n = seqs.shape[0]
        delivered = np.stack([np.repeat(seqs, n, axis=0), np.tile(seqs, (n, 1))], axis=2)
        weight = np.outer(_likelihood(chain, 0, steps), _likelihood(chain, 1, steps)).ravel()
    assert weight.sum() == pytest.approx(1.0, abs=1e-12)
    alarm = monitor.run(delivered)
    return weight @ np.maximum.accumulate(alarm, axis=1), weight @ alarm


def _random_link(rng: np.random.Generator, links: int) -> GilbertElliott:
    return GilbertElliott(rng.uniform(0.05, 0.6, links), rng.uniform(0.05, 0.6, links),
                          rng.uniform(0.6, 1.0, links), rng.uniform(0.0, 0.5, links))


def _monitors(mu: list[float], rng: np.random.Generator) -> list[DeliveryMonitor]:
    """One member of every family on the nominal means ``mu`` (a float list: one per channel)."""
    nominal: float | list[float] = mu[0] if len(mu) == 1 else mu
    scale = None if len(mu) == 1 else [1.0, float(rng.uniform(0.6, 1.0))]
    lattice: float | list[float] = (round(mu[0], 1) if len(mu) == 1
                                    else [round(m, 1) for m in mu])
    return [
        RunningMeanMonitor(nominal, float(rng.uniform(0.1, 0.3)), burn_in=int(rng.integers(0, 3)),
                           scale=scale),
        WindowMonitor(nominal, float(rng.uniform(0.1, 0.4)), window=3, scale=scale),
        CusumMonitor(lattice, float(rng.uniform(0.2, 0.8)), drift=0.1, scale=scale),
        EWMAMonitor(nominal, float(rng.uniform(0.1, 0.3)), lam=float(rng.uniform(0.2, 0.6)),
                    scale=scale),
    ]


@pytest.mark.parametrize("links", [1, 2])
def test_alarms_on_a_chain_equal_enumeration_of_paths_and_deliveries(links: int) -> None:
    rng = np.random.default_rng(230 + links)
    steps = 7 if links == 1 else 5
    for _ in range(2):
        chain = _random_link(rng, links)
        for mon in _monitors(chain.mean.tolist(), rng):
            assert mon.exact_available(steps, chain)
            # a shared link gating two inputs, and independent links, one chain each
            cum, per = _enumerated(mon, chain, steps, inputs=2)
            got = mon.alarm_probability(chain, steps)
            assert got.method == "exact", mon
            np.testing.assert_allclose(got.values, cum, atol=1e-13, err_msg=repr(mon))
            np.testing.assert_allclose(mon.alarm_probability(chain, steps, cumulative=False)
                                       .values, per, atol=1e-13, err_msg=repr(mon))
            assert cum[-1] > 1e-3  # the alarm is not vacuous


def test_a_chain_of_iid_deliveries_gives_the_iid_alarm_probabilities() -> None:
    rng = np.random.default_rng(7)
    steps = 12
    for links in (1, 2):
        p = rng.uniform(0.1, 0.9, links)
        dg, db = rng.uniform(0.6, 1.0, links), rng.uniform(0.0, 0.5, links)
        # p + r = 1 (states independent step to step), and d_G = d_B (the state is irrelevant)
        for chain in (GilbertElliott(p, 1.0 - p, dg, db), GilbertElliott(p, 0.2, dg, dg)):
            mean = chain.mean.tolist()
            means = mean[0] if links == 1 else mean
            for mon in _monitors(mean, rng):
                for cumulative in (True, False):
                    np.testing.assert_allclose(
                        mon.alarm_probability(chain, steps, cumulative=cumulative).values,
                        mon.alarm_probability(means, steps, cumulative=cumulative,
                                              method="exact").values,
                        rtol=1e-10, atol=1e-14, err_msg=repr(mon))
    # a bursty chain does differ from the IID channel of its mean
    chain = GilbertElliott(0.1, 0.2, 0.95, 0.3)
    mon = WindowMonitor(float(chain.mean[0]), 0.3, window=4)
    assert abs(float(mon.alarm_probability(chain, steps).values[-1])
               - float(mon.alarm_probability(chain.mean, steps).values[-1])) > 0.05


def test_alarms_on_a_chain_against_monte_carlo_at_fifty_steps() -> None:
    steps, R = 50, 20_000
    shared = GilbertElliott(0.05, 0.15, 0.95, 0.2)
    mu = float(shared.mean[0])
    rare = GilbertElliott(0.005, 0.25)  # mean 0.98, losses in bursts of mean length 4
    two = GilbertElliott([0.1, 0.3], [0.2, 0.4], [0.95, 0.9], [0.05, 0.2])
    cases: list[tuple[DeliveryMonitor, GilbertElliott]] = [
        (RunningMeanMonitor(mu, 0.2, burn_in=10), shared),
        (WindowMonitor(mu, 0.35, window=10), shared),
        (CusumMonitor(0.75, 4.0, drift=0.1), shared),
        # the EWMA is exact at 50 steps only where its states stay few: lam = 1, z_k = V_k
        (EWMAMonitor(float(rare.mean[0]), 0.5, lam=1.0), rare),
        (CusumMonitor([0.65, 0.7], 5.0, drift=0.1), two),
        (WindowMonitor([0.65, 0.7], 0.45, window=8), two),
    ]
    rng = np.random.default_rng(2024)
    for mon, chain in cases:
        exact = mon.alarm_probability(chain, steps)
        assert exact.method == "exact", mon
        _, delivered = chain.sample(rng, steps, R)
        alarmed = np.maximum.accumulate(mon.run(delivered), axis=1).sum(axis=0)
        lo, hi = clopper_pearson(alarmed, R, 0.999)
        assert np.all((lo <= exact.values + 1e-12) & (exact.values <= hi + 1e-12)), mon
        assert 0.1 < exact.values[-1] < 0.9  # an informative comparison


def test_calibration_under_the_chain_is_exact_and_minimal() -> None:
    chain = GilbertElliott.with_mean(0.8, 0.75, 0.95, 0.1)
    mu = 0.8
    steps, beta = 30, 0.05
    for mon in (WindowMonitor(mu, 0.1, window=8), CusumMonitor(mu, 1.0, drift=0.1)):
        cal = calibrate(mon, beta, steps, chain=chain)
        assert cal.method == "exact" and cal.search == "candidates"
        rate = float(cal.monitor.alarm_probability(chain, steps).values[-1])
        assert rate == pytest.approx(cal.achieved, rel=1e-12) and rate <= beta * (1 + 1e-12)
        cands = mon.threshold_candidates(steps)
        below = cands[cands < cal.threshold]
        if below.size:  # the next smaller candidate misses the target: the smallest threshold
            worse = mon.with_threshold(float(below[-1])).alarm_probability(chain, steps)
            assert float(worse.values[-1]) > beta
        # calibrated under IID, the monitor alarms more on the bursty channel
        iid = calibrate(mon, beta, steps)
        assert iid.threshold < cal.threshold
        assert float(iid.monitor.alarm_probability(chain, steps).values[-1]) > beta
        # per step: every step's false-alarm probability on the chain meets the target
        step = calibrate(mon, beta, steps, per_step=True, chain=chain)
        per = step.monitor.alarm_probability(chain, steps, cumulative=False).values
        assert step.method == "exact" and per.max() == pytest.approx(step.achieved, rel=1e-12)
        assert per.max() <= beta * (1 + 1e-12) and step.threshold <= cal.threshold
    ewma = EWMAMonitor(mu, 0.1, lam=0.4)
    cal = calibrate(ewma, beta, 8, chain=chain, tol=1e-4)
    assert cal.method == "exact" and cal.search == "bisection"
    assert cal.achieved <= beta * (1 + 1e-12)
    lower = ewma.with_threshold(cal.threshold * (1 - 2e-4) - 1e-4)
    assert float(lower.alarm_probability(chain, 8).values[-1]) > beta
    # a chain of the wrong number of links is refused, naming the argument
    for mon in (WindowMonitor([0.8, 0.8], 0.1, window=3), CusumMonitor([0.8, 0.8], 1.0, drift=0.1),
                EWMAMonitor([0.8, 0.8], 0.1, lam=0.4)):
        with pytest.raises(DimensionError, match="chain has the wrong number of links"):
            mon.exact_available(5, GilbertElliott([0.1] * 3, 0.2))
        with pytest.raises(DimensionError, match="schedule has the wrong number of links"):
            mon.alarm_probability(GilbertElliott([0.1] * 3, 0.2), 5)


def test_iid_calibrated_false_alarms_against_enumeration() -> None:
    from dosctl.model.random_systems import draw_design
    from dosctl.studies.bursty import IID_CALIBRATED_COLUMNS, iid_calibrated_false_alarms
    from dosctl.studies.defender import make_monitor

    rng = np.random.default_rng(23)
    members = [("running_mean", 2.0), ("window", 3.0), ("ewma", 0.3), ("cusum", 0.1)]
    for shared in (True, False):
        d = draw_design(rng, 2, 2, 2, shared=shared)
        ch = d.plant.channel
        steps = 8 if shared else 5
        tab = iid_calibrated_false_alarms(d, [0.0, 0.6], monitors=members, steps=steps,
                                          false_alarm=0.1, realizations=4000, seed=3)
        assert tuple(tab.columns) == IID_CALIBRATED_COLUMNS and len(tab) == 8
        region = DetectionRegion(ch.spec, 0.1 if shared else [0.1] * ch.dim)
        for (family, parameter), (_, rows) in zip(members, tab.groupby("family", sort=False),
                                                  strict=True):
            iid, bursty = rows.iloc[0], rows.iloc[1]
            mon = make_monitor(region, family, parameter, float(iid["iid_threshold"]))
            # its rate under IID loss, and on the channel of correlation 0 (the same law)
            want = float(mon.alarm_probability(ch.spec, steps).values[-1])
            if iid["iid_method"] == "exact":
                assert iid["iid_false_alarm"] == pytest.approx(want, rel=1e-12)
                assert want <= 0.1 * (1 + 1e-12)
            for row, lam in ((iid, 0.0), (bursty, 0.6)):
                got = _enumerated(mon, GilbertElliott.with_mean(ch.mean, lam), steps)[0][-1]
                if row["method"] == "exact":
                    assert row["false_alarm_on_chain"] == pytest.approx(got, abs=1e-12)
                else:  # no CUSUM lattice on random means: Monte Carlo of the chain
                    assert family == "cusum"
                    assert row["ci_low"] <= got <= row["ci_high"]
            assert (rows["method"] == "exact").all() == (family != "cusum")
    with pytest.raises(InputError, match="monitors must name at least one"):
        iid_calibrated_false_alarms(d, [0.5], monitors=[])
    with pytest.raises(InputError, match="correlations must be"):
        iid_calibrated_false_alarms(d, [1.0])
