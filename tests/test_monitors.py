"""Delivery monitors: every exact alarm probability is checked against
brute-force enumeration of all delivery sequences and against a Monte Carlo of the same
monitor's ``run``; ``run`` against ``update`` and against naive reference implementations;
calibrated thresholds against their target, exactly."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from fractions import Fraction

import numpy as np
import pytest

from dosctl.errors import DimensionError, InputError, ProbabilityError
from dosctl.monitors import (
    AlarmProbability,
    CusumMonitor,
    DeliveryMonitor,
    EWMAMonitor,
    RunningMeanMonitor,
    WindowMonitor,
    calibrate,
    clopper_pearson,
    lattice_denominator,
)
from dosctl.monitors.detection import DetectionRegion, alarm_probability

# ---------------------------------------------------------------------- monitors under test
EXACT_MONITORS: dict[str, Callable[[], DeliveryMonitor]] = {
    "rm-shared": lambda: RunningMeanMonitor(0.7, 0.1, burn_in=2),
    "rm-indep": lambda: RunningMeanMonitor(DetectionRegion([0.7, 0.4], 0.2), burn_in=3),
    "rm-printed": lambda: RunningMeanMonitor(0.6, 0.45),
    "win-shared": lambda: WindowMonitor(0.7, 0.25, window=3),
    "win-indep": lambda: WindowMonitor([0.7, 0.4], 0.2, window=4),
    "win-1": lambda: WindowMonitor([0.9, 0.5], 0.5, window=1),  # channel 2 on the boundary
    "ewma-shared": lambda: EWMAMonitor(0.7, 0.25, lam=0.3),
    "ewma-indep": lambda: EWMAMonitor([0.7, 0.2], 0.3, lam=0.5),
    "ewma-lam1": lambda: EWMAMonitor([0.6, 0.95], 0.5, lam=1.0),
    "cusum-shared": lambda: CusumMonitor(0.7, 0.8, drift=0.1),
    "cusum-indep": lambda: CusumMonitor([0.7, 0.25], 0.9, drift=0.05),
    "cusum-thirds": lambda: CusumMonitor(1 / 3, 1.0, drift=0.0),
    # per-channel thresholds threshold * scale (channel 2 of cusum-scaled sits on a boundary)
    "rm-scaled": lambda: RunningMeanMonitor([0.7, 0.2], 1.0, burn_in=3, scale=[0.2, 0.25]),
    "win-scaled": lambda: WindowMonitor([0.7, 0.2], 2.0, window=3, scale=[0.15, 0.2]),
    "ewma-scaled": lambda: EWMAMonitor([0.7, 0.2], 1.0, lam=0.4, scale=[0.35, 0.3]),
    "cusum-scaled": lambda: CusumMonitor([0.7, 0.2], 2.0, drift=0.1, scale=[0.5, 0.35]),
}


def all_sequences(steps: int, dim: int) -> np.ndarray:
    """Every delivery sequence, shape (2**(steps*dim), steps, dim)."""
    bits = np.array(list(itertools.product([0, 1], repeat=steps * dim)), dtype=np.int64)
    return bits.reshape(-1, steps, dim)


def brute_force(mon: DeliveryMonitor, table: np.ndarray, cumulative: bool) -> np.ndarray:
    """Alarm probabilities by enumerating every delivery sequence through ``run``."""
    steps, dim = table.shape
    seqs = all_sequences(steps, dim)
    weight = np.prod(np.where(seqs == 1, table, 1.0 - table), axis=(1, 2))
    assert math.isclose(weight.sum(), 1.0, rel_tol=1e-12)
    alarms = mon.run(seqs)
    events = np.logical_or.accumulate(alarms, axis=1) if cumulative else alarms
    return weight @ events


def schedules(dim: int, steps: int) -> dict[str, object]:
    rng = np.random.default_rng(7)
    return {
        "nominal": None,
        "constant": 0.55,
        "per-channel": [0.35, 0.9][:dim] if dim == 2 else [0.45],
        "time-varying": rng.uniform(0.05, 0.95, size=(steps, dim)),
    }


CASES = [
    (name, sched, cum)
    for name in EXACT_MONITORS
    for sched in ("nominal", "constant", "per-channel", "time-varying")
    for cum in (True, False)
]


@pytest.mark.parametrize(("name", "sched", "cumulative"), CASES)
def test_exact_equals_brute_force(name: str, sched: str, cumulative: bool) -> None:
    mon = EXACT_MONITORS[name]()
    steps = 8 if mon.dim == 1 else 6
    s = schedules(mon.dim, steps)[sched]
    schedule = mon.nominal if s is None else s
    res = mon.alarm_probability(schedule, steps, cumulative=cumulative)
    assert res.method == "exact" and res.exact
    assert res.values.shape == (steps,)
    table = np.broadcast_to(np.asarray(schedule, dtype=float), (steps, mon.dim))
    if np.ndim(schedule) == 1 and mon.dim == 1 and np.size(schedule) == steps:
        table = np.asarray(schedule, dtype=float)[:, None]
    np.testing.assert_allclose(res.values, brute_force(mon, table, cumulative), rtol=0, atol=1e-12)
    if cumulative:
        assert np.all(np.diff(res.values) >= -1e-15)


def test_alarms_happen_in_the_brute_force_cases() -> None:
    # guard against a vacuous comparison: every case alarms with a non-trivial probability
    for name, make in EXACT_MONITORS.items():
        mon = make()
        steps = 8 if mon.dim == 1 else 6
        p = mon.false_alarm_probability(steps).values
        assert 0.0 < p[-1] < 1.0, name


@pytest.mark.parametrize("name", list(EXACT_MONITORS))
def test_exact_within_monte_carlo_interval(name: str) -> None:
    # every curve of this test (all monitors, both modes, every step) against a family-wise
    # 99 % band: Bonferroni, pointwise level 1 - 0.01 / (steps * curves), so that the seeded
    # runs of the whole parametrised test fail by chance with probability at most 1 %
    mon = EXACT_MONITORS[name]()
    steps = 12 if name.startswith("ewma") else 25
    level = 1.0 - 0.01 / (steps * 2 * len(EXACT_MONITORS))
    rng = np.random.default_rng(3)
    table = rng.uniform(0.3, 0.9, size=(steps, mon.dim))
    for cumulative in (True, False):
        exact = mon.alarm_probability(table, steps, cumulative=cumulative)
        mc = mon.alarm_probability(
            table, steps, cumulative=cumulative, method="monte_carlo", realizations=4000,
            seed=11, confidence=level,
        )
        assert exact.method == "exact" and mc.method == "monte_carlo"
        assert mc.realizations == 4000 and mc.confidence == level
        assert mc.contains(exact.values), (cumulative, exact.values, mc.ci_low, mc.ci_high)


def test_shared_channel_per_step_schedule_vector() -> None:
    mon = WindowMonitor(0.7, 0.2, window=2)
    sched = np.linspace(0.2, 0.9, 7)
    a = mon.alarm_probability(sched, 7).values
    b = mon.alarm_probability(sched[:, None], 7).values
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a, brute_force(mon, sched[:, None], True), atol=1e-12)


# ---------------------------------------------------------------------- run vs update vs reference
ALL_MONITORS: dict[str, Callable[[], DeliveryMonitor]] = {
    **EXACT_MONITORS,
    "cusum-float": lambda: CusumMonitor([1 / math.pi, 0.5], 0.5, drift=math.sqrt(2) / 20),
    "win-20": lambda: WindowMonitor(0.7, 0.1, window=20),
}


@pytest.mark.parametrize("name", list(ALL_MONITORS))
def test_update_equals_run(name: str) -> None:
    mon = ALL_MONITORS[name]()
    rng = np.random.default_rng(5)
    d = rng.random((40, 30, mon.dim)) < 0.6
    alarms = mon.run(d)
    assert alarms.shape == (40, 30) and alarms.dtype == np.bool_
    for r in range(d.shape[0]):
        mon.reset()
        stepped = [mon.update(d[r, k].astype(int)) for k in range(d.shape[1])]
        assert stepped == alarms[r].tolist()
        assert mon.step_count == 30
    np.testing.assert_array_equal(mon.run(d[0]), alarms[0])  # one realisation, 2-D input


def test_shared_channel_accepts_equal_columns() -> None:
    mon = CusumMonitor(0.7, 0.5, drift=0.1)
    rng = np.random.default_rng(1)
    d = (rng.random((10, 20, 1)) < 0.7).astype(int)
    np.testing.assert_array_equal(mon.run(np.repeat(d, 3, axis=2)), mon.run(d))
    mon.reset()
    assert [mon.update([v, v, v]) for v in d[0, :, 0]] == mon.run(d[0]).tolist()
    mon.reset()
    assert [mon.update(int(v)) for v in d[0, :, 0]] == mon.run(d[0]).tolist()


def _ref_running_mean(seq: np.ndarray, mu: list[float], eps: float, burn: int) -> list[bool]:
    out, counts = [], [0] * len(mu)
    for k, v in enumerate(seq, start=1):
        counts = [c + int(x) for c, x in zip(counts, v, strict=True)]
        out.append(
            k > burn and any(abs(c / k - m) > eps + 1e-9 for c, m in zip(counts, mu, strict=True))
        )
    return out


def _ref_window(seq: np.ndarray, mu: list[float], h: float, w: int) -> list[bool]:
    out = []
    for k in range(1, len(seq) + 1):
        if k < w:
            out.append(False)
            continue
        means = seq[k - w : k].sum(axis=0) / w
        out.append(any(abs(x - m) > h + 1e-9 for x, m in zip(means, mu, strict=True)))
    return out


def _ref_ewma(seq: np.ndarray, mu: list[float], h: float, lam: float) -> list[bool]:
    z, out = list(mu), []
    for v in seq:
        z = [(1.0 - lam) * zi + lam * float(x) for zi, x in zip(z, v, strict=True)]
        out.append(any(abs(zi - m) > h for zi, m in zip(z, mu, strict=True)))
    return out


def _ref_cusum(seq: np.ndarray, mu: list[Fraction], h: Fraction, kappa: Fraction) -> list[bool]:
    sp = [Fraction(0)] * len(mu)
    sm = [Fraction(0)] * len(mu)
    out = []
    for v in seq:
        sp = [max(Fraction(0), s + int(x) - m - kappa) for s, x, m in zip(sp, v, mu, strict=True)]
        sm = [max(Fraction(0), s - int(x) + m - kappa) for s, x, m in zip(sm, v, mu, strict=True)]
        out.append(any(s > h for s in sp) or any(s > h for s in sm))
    return out


def test_run_matches_reference_implementations() -> None:
    rng = np.random.default_rng(9)
    d = (rng.random((60, 25, 2)) < 0.65).astype(int)
    cases = [
        (RunningMeanMonitor([0.7, 0.4], 0.1, burn_in=3),
         lambda s: _ref_running_mean(s, [0.7, 0.4], 0.1, 3)),
        (WindowMonitor([0.7, 0.4], 0.2, window=5), lambda s: _ref_window(s, [0.7, 0.4], 0.2, 5)),
        (EWMAMonitor([0.7, 0.4], 0.22, lam=0.15), lambda s: _ref_ewma(s, [0.7, 0.4], 0.22, 0.15)),
        (CusumMonitor([0.7, 0.4], 0.8, drift=0.1),
         lambda s: _ref_cusum(s, [Fraction(7, 10), Fraction(2, 5)], Fraction(4, 5), Fraction(1, 10))),
    ]
    for mon, ref in cases:
        alarms = mon.run(d)
        for r in range(d.shape[0]):
            assert alarms[r].tolist() == ref(d[r]), (mon, r)
        assert alarms.any() and not alarms.all()


def test_running_mean_adapter_is_the_papers_monitor() -> None:
    region = DetectionRegion([0.7, 0.01], 0.1)
    mon = RunningMeanMonitor(region, burn_in=10)
    assert mon.threshold == 0.1 and mon.burn_in == 10 and mon.region == region
    sched = np.full((50, 2), [0.62, 0.05])
    np.testing.assert_allclose(
        mon.alarm_probability(sched, 50).values,
        alarm_probability(sched, region, 50, burn_in=10),
        atol=1e-15,
    )
    rng = np.random.default_rng(2)
    d = rng.random((30, 50, 2)) < [0.7, 0.01]
    # the alarms are the counts outside the integer bounds after the burn-in
    lo, hi = mon.count_bounds(50)
    counts = np.cumsum(d, axis=1)
    np.testing.assert_array_equal(mon.run(d), ((counts < lo) | (counts > hi)).any(axis=-1))


def test_cusum_statistics_on_the_lattice() -> None:
    mon = CusumMonitor(0.7, 10.0, drift=0.1)
    assert mon.lattice and mon.denominators == [10]
    for v in [1, 1, 0, 1]:
        mon.update(v)
    sp, sm = mon.statistics()
    # increments: S+ +0.2 / -0.8, S- -0.4 / +0.6 (delivered / lost)
    # S+: 0.2, 0.4, 0 (0.4 - 0.8 clipped), 0.2 ; S-: 0, 0, 0.6, 0.2
    np.testing.assert_allclose(sp, [0.2], atol=1e-15)
    np.testing.assert_allclose(sm, [0.2], atol=1e-15)


def test_scale_gives_per_channel_thresholds() -> None:
    mon = CusumMonitor([0.7, 0.2], 2.0, drift=0.1, scale=[0.5, 0.35])
    np.testing.assert_allclose(mon.thresholds, [1.0, 0.7])
    assert mon.with_threshold(4.0).thresholds.tolist() == pytest.approx([2.0, 1.4])
    assert "scale=[0.5, 0.35]" in repr(mon)
    rm = RunningMeanMonitor([0.7, 0.2], 1.0, scale=[0.2, 0.25])
    assert rm.region == DetectionRegion([0.7, 0.2], [0.2, 0.25])
    assert "scale" not in repr(RunningMeanMonitor(0.7, 0.1))


def test_lattice_denominator() -> None:
    assert lattice_denominator([0.7, 0.1]) == 10
    assert lattice_denominator([0.25, 0.05]) == 20
    assert lattice_denominator([1 / 3, 0.0]) == 3
    assert lattice_denominator([1 / math.pi]) is None
    assert CusumMonitor([0.7, 0.3], 1.0, drift=0.05).denominators == [20, 20]


# ---------------------------------------------------------------------- exact or Monte Carlo
def test_methods_reported() -> None:
    assert WindowMonitor(0.7, 0.1, window=16).exact_available(20)
    big = WindowMonitor(0.7, 0.1, window=17)
    assert not big.exact_available(20)
    res = big.alarm_probability(0.7, 30, realizations=500)
    assert res.method == "monte_carlo" and not res.exact and res.realizations == 500
    assert np.all(res.ci_low <= res.values) and np.all(res.values <= res.ci_high)
    with pytest.raises(InputError, match="method='exact' is not available"):
        big.alarm_probability(0.7, 30, method="exact")
    floating = CusumMonitor(1 / math.pi, 1.0, drift=0.05)
    assert not floating.lattice and floating.denominators == [None]
    assert floating.alarm_probability(0.3, 10, realizations=500).method == "monte_carlo"
    # EWMA: exact while the distinct states stay few, Monte Carlo beyond
    ewma = EWMAMonitor(0.7, 0.3, lam=0.3, max_states=1000)
    assert ewma.alarm_probability(0.7, 8).method == "exact"
    assert ewma.alarm_probability(0.7, 30, realizations=500).method == "monte_carlo"
    assert EWMAMonitor(0.7, 0.3, lam=1.0).alarm_probability(0.7, 200).method == "exact"


def test_large_exact_window_and_cusum_agree_with_monte_carlo() -> None:
    # w = 16 (2^16 patterns) and a fine CUSUM lattice (q = 100) on a longer run
    for mon in (
        WindowMonitor([0.7, 0.4], 0.12, window=16),
        CusumMonitor([0.73, 0.41], 1.5, drift=0.07),
    ):
        sched = np.full((60, 2), [0.62, 0.47])
        exact = mon.alarm_probability(sched, 60)
        mc = mon.alarm_probability(
            sched, 60, method="monte_carlo", realizations=4000, seed=4, confidence=1 - 0.01 / 120
        )
        assert exact.method == "exact"
        assert mc.contains(exact.values)


def test_same_seed_same_numbers() -> None:
    mon = EWMAMonitor([0.7, 0.4], 0.2, lam=0.2)
    a = mon.alarm_probability(0.6, 40, realizations=3000, seed=123)
    b = mon.alarm_probability(0.6, 40, realizations=3000, seed=123)
    c = mon.alarm_probability(0.6, 40, realizations=3000, seed=124)
    assert a.method == "monte_carlo" and a.seed == 123
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.ci_high, b.ci_high)
    assert not np.array_equal(a.values, c.values)
    # a Generator is used as is
    g1, g2 = np.random.default_rng(5), np.random.default_rng(5)
    x = mon.alarm_probability(0.6, 40, realizations=5000, seed=g1)
    y = mon.alarm_probability(0.6, 40, realizations=5000, seed=g2)
    np.testing.assert_array_equal(x.values, y.values)
    assert x.seed is None


def test_clopper_pearson() -> None:
    low, high = clopper_pearson([0, 5, 100], 100, 0.99)
    assert low[0] == 0.0 and high[2] == 1.0
    assert math.isclose(high[0], 1 - 0.005 ** (1 / 100), rel_tol=1e-9)
    assert low[1] < 0.05 < high[1]


def test_result_table() -> None:
    res = WindowMonitor(0.7, 0.2, window=3).alarm_probability(0.7, 5)
    df = res.to_pandas()
    assert list(df.columns) == ["step", "probability", "ci_low", "ci_high", "method"]
    assert df["method"].unique().tolist() == ["exact"] and len(df) == 5
    assert isinstance(res, AlarmProbability)


# ---------------------------------------------------------------------- calibration
def _exact_rate(mon: DeliveryMonitor, steps: int, per_step: bool) -> float:
    res = mon.alarm_probability(mon.nominal, steps, cumulative=not per_step, method="exact")
    return float(res.values.max() if per_step else res.values[-1])


CALIBRATED = {
    "rm": lambda: RunningMeanMonitor([0.7, 0.01], 0.1, burn_in=10),
    "rm-shared": lambda: RunningMeanMonitor(0.7, 0.1),
    "window": lambda: WindowMonitor([0.7, 0.01], 0.1, window=10),
    "cusum": lambda: CusumMonitor([0.7, 0.01], 1.0, drift=0.05),
    # thresholds in standard deviations of one delivery: one scalar, channels on one footing
    "window-sd": lambda: WindowMonitor([0.7, 0.01], 1.0, window=10, scale=[0.21**0.5, 0.0099**0.5]),
    "cusum-sd": lambda: CusumMonitor([0.7, 0.01], 1.0, drift=0.05, scale=[0.21**0.5, 0.0099**0.5]),
    "rm-sd": lambda: RunningMeanMonitor([0.7, 0.01], 1.0, burn_in=10, scale=[0.21**0.5, 0.0099**0.5]),
}


@pytest.mark.parametrize("per_step", [False, True])
@pytest.mark.parametrize("name", list(CALIBRATED))
def test_calibrated_threshold_meets_target_exactly(name: str, per_step: bool) -> None:
    steps, beta = 40, 0.01
    cal = calibrate(CALIBRATED[name](), false_alarm=beta, steps=steps, per_step=per_step)
    assert cal.method == "exact" and cal.search == "candidates"
    achieved = _exact_rate(cal.monitor, steps, per_step)
    assert achieved <= beta and achieved == pytest.approx(cal.achieved, abs=1e-15)
    assert cal.monitor.threshold == cal.threshold
    # smallest: the next lower candidate misses the target
    cands = cal.monitor.threshold_candidates(steps)
    assert cands is not None
    i = int(np.searchsorted(cands, cal.threshold))
    assert cands[i] == cal.threshold
    if i > 0:
        assert _exact_rate(cal.monitor.with_threshold(float(cands[i - 1])), steps, per_step) > beta


def test_calibration_step_function_returns_smallest_threshold() -> None:
    # brute force over a fine threshold grid: no smaller threshold meets the target
    mon = WindowMonitor(0.7, 0.0, window=5)
    cal = calibrate(mon, 0.2, 12)
    grid = np.linspace(0.0, 0.7, 141)
    rates = np.array([_exact_rate(mon.with_threshold(float(h)), 12, False) for h in grid])
    assert np.all(rates[grid < cal.threshold - 1e-12] > 0.2)
    assert np.all(rates[grid >= cal.threshold] <= cal.achieved + 1e-15)


def test_calibrate_ewma_exact_short_run_and_callable_family() -> None:
    cal = calibrate(lambda h: EWMAMonitor([0.7, 0.4], h, lam=0.4), 0.05, 8, tol=1e-9)
    assert cal.method == "exact" and cal.search == "bisection"
    assert _exact_rate(cal.monitor, 8, False) <= 0.05
    # just below the threshold the target is missed (bisection tolerance)
    assert _exact_rate(cal.monitor.with_threshold(cal.threshold - 1e-6), 8, False) > 0.05


def test_calibrate_monte_carlo_meets_target_at_upper_end() -> None:
    beta, steps = 0.05, 30
    mon = WindowMonitor([0.7, 0.4], 0.1, window=6)
    cal = calibrate(mon, beta, steps, method="monte_carlo", realizations=4000, seed=8)
    assert cal.method == "monte_carlo" and cal.ci_high <= beta and cal.realizations == 4000
    assert _exact_rate(cal.monitor, steps, False) <= beta  # checked exactly
    ewma = calibrate(EWMAMonitor(0.7, 0.0, lam=0.2), beta, steps, realizations=4000, seed=8)
    assert ewma.method == "monte_carlo" and ewma.ci_high <= beta
    check = ewma.monitor.alarm_probability(0.7, steps, realizations=20000, seed=99)
    assert check.ci_low[-1] <= beta
    again = calibrate(EWMAMonitor(0.7, 0.0, lam=0.2), beta, steps, realizations=4000, seed=8)
    assert again.threshold == ewma.threshold
    assert cal.to_pandas().loc[0, "method"] == "monte_carlo"


def test_calibrate_errors() -> None:
    mon = WindowMonitor(0.7, 0.1, window=3)
    with pytest.raises(ProbabilityError, match="false_alarm"):
        calibrate(mon, 1.5, 10)
    with pytest.raises(InputError, match="false_alarm"):
        calibrate(mon, True, 10)
    with pytest.raises(InputError, match="steps"):
        calibrate(mon, 0.1, 10.0)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="monitor_family"):
        calibrate("window", 0.1, 10)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="monitor_family"):
        calibrate(lambda h: 3, 0.1, 10)  # type: ignore[arg-type, return-value]
    with pytest.raises(InputError, match="per_step"):
        calibrate(mon, 0.1, 10, per_step=1)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="method='exact' is not available"):
        calibrate(WindowMonitor(0.7, 0.1, window=20), 0.1, 30, method="exact")
    with pytest.raises(InputError, match="realizations"):
        calibrate(EWMAMonitor(0.7, 0.1, lam=0.2), 0.001, 30, realizations=100)


# ---------------------------------------------------------------------- bad inputs
BAD = [
    (lambda: WindowMonitor(0.7, 0.1, window=0), InputError, "window"),
    (lambda: WindowMonitor(0.7, 0.1, window=3.0), InputError, "window"),
    (lambda: WindowMonitor(0.7, True, window=3), InputError, "threshold"),
    (lambda: WindowMonitor(0.7, "0.1", window=3), InputError, "threshold"),
    (lambda: WindowMonitor(0.7, -0.1, window=3), InputError, "threshold"),
    (lambda: WindowMonitor(0.7, float("nan"), window=3), InputError, "threshold"),
    (lambda: WindowMonitor(1.2, 0.1, window=3), ProbabilityError, "nominal"),
    (lambda: WindowMonitor([[0.7]], 0.1, window=3), DimensionError, "nominal"),
    (lambda: WindowMonitor([], 0.1, window=3), DimensionError, "nominal"),
    (lambda: WindowMonitor(True, 0.1, window=3), InputError, "nominal"),
    (lambda: WindowMonitor("0.7", 0.1, window=3), InputError, "nominal"),
    (lambda: EWMAMonitor(0.7, 0.1, lam=0.0), InputError, "lam"),
    (lambda: EWMAMonitor(0.7, 0.1, lam=1.5), InputError, "lam"),
    (lambda: EWMAMonitor(0.7, 0.1, lam=True), InputError, "lam"),
    (lambda: CusumMonitor(0.7, 0.1, drift=-0.1), InputError, "drift"),
    (lambda: CusumMonitor(0.7, 0.1, drift=0.1, max_states=0), InputError, "max_states"),
    (lambda: RunningMeanMonitor(0.7, 0.1, burn_in=-1), InputError, "burn_in"),
    (lambda: RunningMeanMonitor(0.7, 0.1, burn_in=1.0), InputError, "burn_in"),
    (lambda: RunningMeanMonitor(0.7), InputError, "threshold"),
    (lambda: WindowMonitor([0.7, 0.2], 0.1, window=3, scale=[1.0]), DimensionError, "scale"),
    (lambda: WindowMonitor([0.7, 0.2], 0.1, window=3, scale=[1.0, 0.0]), InputError, "scale"),
    (lambda: CusumMonitor(0.7, 0.1, drift=0.1, scale=True), InputError, "scale"),
    (lambda: RunningMeanMonitor(DetectionRegion(0.7, 0.1), scale=2.0), InputError, "scale"),
]


def test_running_mean_takes_a_region_with_per_channel_half_widths() -> None:
    # the paper's L = diag(eps_1, ..., eps_m): the monitor tests the region as it is (it was
    # refused with "threshold=None needs a region with one epsilon" before detection.Monitor
    # became this class)
    region = DetectionRegion([0.7, 0.2], [0.1, 0.2])
    mon = RunningMeanMonitor(region)
    assert mon.region == region and mon.threshold == 0.2
    assert mon.thresholds.tolist() == [0.1, 0.2]
    np.testing.assert_allclose(mon.with_threshold(0.4).thresholds, [0.2, 0.4])


@pytest.mark.parametrize(("make", "error", "match"), BAD)
def test_bad_constructor_arguments(make: Callable[[], object], error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        make()


def test_bad_call_arguments() -> None:
    mon = WindowMonitor([0.7, 0.4], 0.1, window=3)
    shared = WindowMonitor(0.7, 0.1, window=3)
    cases = [
        (lambda: mon.update([1, 2]), InputError, "deliveries"),
        (lambda: mon.update(1), DimensionError, "deliveries"),
        (lambda: mon.update([1, 0, 1]), DimensionError, "deliveries"),
        (lambda: mon.update([[1, 0]]), DimensionError, "deliveries"),
        (lambda: mon.update(["a", "b"]), InputError, "deliveries"),
        (lambda: shared.update([1, 0]), InputError, "equal entries"),
        (lambda: mon.run(np.zeros((4, 5, 3))), DimensionError, "delivered"),
        (lambda: mon.run(np.zeros(5)), DimensionError, "delivered"),
        (lambda: mon.run(np.zeros((4, 0, 2))), DimensionError, "delivered"),
        (lambda: mon.run(np.full((4, 5, 2), 0.5)), InputError, "delivered"),
        (lambda: shared.run(np.array([[[1, 0]]])), InputError, "equal columns"),
        (lambda: mon.alarm_probability(0.7, 0), InputError, "steps"),
        (lambda: mon.alarm_probability(0.7, 5.0), InputError, "steps"),
        (lambda: mon.alarm_probability(0.7, True), InputError, "steps"),
        (lambda: mon.alarm_probability(1.5, 5), ProbabilityError, "schedule"),
        (lambda: mon.alarm_probability([0.5, 0.5, 0.5], 5), DimensionError, "schedule"),
        (lambda: mon.alarm_probability(np.full((4, 2), 0.5), 5), DimensionError, "schedule"),
        (lambda: mon.alarm_probability(np.full((5, 2, 1), 0.5), 5), DimensionError, "schedule"),
        (lambda: mon.alarm_probability(True, 5), InputError, "schedule"),
        (lambda: mon.alarm_probability("0.5", 5), InputError, "schedule"),
        (lambda: mon.alarm_probability(0.5, 5, method="exakt"), InputError, "method"),
        (lambda: mon.alarm_probability(0.5, 5, cumulative=1), InputError, "cumulative"),
        (lambda: mon.alarm_probability(0.5, 5, method="monte_carlo", realizations=0),
         InputError, "realizations"),
        (lambda: mon.alarm_probability(0.5, 5, method="monte_carlo", seed=-1), InputError, "seed"),
        (lambda: mon.alarm_probability(0.5, 5, method="monte_carlo", seed=1.5), InputError, "seed"),
        (lambda: mon.alarm_probability(0.5, 5, method="monte_carlo", confidence=1.0),
         ProbabilityError, "confidence"),
        (lambda: mon.threshold_candidates(0), InputError, "steps"),
    ]
    for call, error, match in cases:
        with pytest.raises(error, match=match):
            call()


# ---------------------------------------------------------------------- sanity and docs
def test_shift_raises_the_alarm_probability() -> None:
    # every family reacts to a drop of the delivery mean: P(alarm by T) above the false alarm
    monitors = [
        RunningMeanMonitor(0.7, 0.1, burn_in=10),
        WindowMonitor(0.7, 0.25, window=10),
        EWMAMonitor(0.7, 0.2, lam=0.1),
        CusumMonitor(0.7, 1.5, drift=0.1),
    ]
    for mon in monitors:
        fa = mon.false_alarm_probability(40, realizations=2000)
        hit = mon.alarm_probability(0.4, 40, realizations=2000)
        assert hit.ci_low[-1] > fa.ci_high[-1], mon


def test_cusum_state_bound_falls_back_to_monte_carlo() -> None:
    mon = CusumMonitor(0.7, 2.0, drift=0.1, max_states=10)
    assert mon.lattice and not mon.exact_available(30)
    res = mon.alarm_probability(0.7, 30, realizations=500, confidence=1 - 0.01 / 30)
    assert res.method == "monte_carlo"
    full = CusumMonitor(0.7, 2.0, drift=0.1)
    assert full.exact_available(30)
    assert res.contains(full.alarm_probability(0.7, 30).values)


def _public_callables() -> list[tuple[str, object]]:
    import inspect

    import dosctl.monitors as mod

    out: list[tuple[str, object]] = []
    for name in mod.__all__:
        obj = getattr(mod, name)
        if inspect.isfunction(obj):
            out.append((name, obj))
        elif inspect.isclass(obj):
            out.append((name, obj.__init__))
            for meth, fn in vars(obj).items():
                if not meth.startswith("_") and inspect.isfunction(fn):
                    out.append((f"{name}.{meth}", fn))
    return out


@pytest.mark.parametrize(("name", "fn"), _public_callables(), ids=[n for n, _ in _public_callables()])
def test_public_parameters_documented(name: str, fn: Callable[..., object]) -> None:
    import inspect
    import re

    params = [p for p in inspect.signature(fn).parameters if p not in ("self", "kwargs")]
    doc = inspect.getdoc(fn) or ""
    if fn.__name__ == "__init__":
        owner = getattr(__import__("dosctl.monitors", fromlist=["x"]), name)
        doc = inspect.getdoc(owner) or ""
    if not params:
        return
    assert doc, f"{name} has no docstring"
    missing = [
        p for p in params
        if not re.search(rf"^\s*(\w+\s*,\s*)*{re.escape(p)}(\s*,\s*\w+)*\s*:", doc, re.M)
    ]
    assert not missing, f"{name}: parameters not documented: {missing}"


def test_calibrate_per_step_monte_carlo_checked_exactly() -> None:
    beta, steps = 0.05, 20
    mon = CusumMonitor([0.7, 0.4], 0.0, drift=0.1)
    cal = calibrate(mon, beta, steps, per_step=True, method="monte_carlo", realizations=3000, seed=2)
    assert cal.method == "monte_carlo" and cal.per_step and cal.ci_high <= beta
    exact = cal.monitor.alarm_probability(mon.nominal, steps, cumulative=False, method="exact")
    assert exact.values.max() <= beta
    exact_cal = calibrate(mon, beta, steps, per_step=True)
    assert exact_cal.method == "exact" and exact_cal.threshold <= cal.threshold


def test_calibration_target_is_an_open_probability_and_a_small_target_is_met() -> None:
    # issue 21: false_alarm = 0 returned a threshold whose rate was 8.8e-16 (within an absolute
    # slack of 1e-15), and the API took false_alarm = 1 where dosctl defend refuses it
    mon = WindowMonitor(0.7, 0.0, window=5)
    for beta in (0.0, 1.0):
        with pytest.raises(ProbabilityError, match=r"false_alarm must lie in \(0, 1\)"):
            calibrate(mon, beta, 12)
    for beta in (1e-12, 1e-6):
        cal = calibrate(mon, beta, 12)
        assert cal.achieved <= beta * (1 + 1e-12)
        # no smaller threshold of the brute-force grid meets it
        grid = np.linspace(0.0, 0.7, 141)
        rates = np.array([_exact_rate(mon.with_threshold(float(h)), 12, False) for h in grid])
        assert np.all(rates[grid < cal.threshold - 1e-12] > beta)
