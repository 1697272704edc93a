"""Tests of the paper's detector: region, running-mean monitor, exact alarm probabilities.

Label eq:region; the monitor is dosctl.monitors.RunningMeanMonitor (it was
dosctl.monitors.detection.Monitor, whose run returned (running_mean, alarm, first_alarm): the alarms
are now run(), the first alarm MonitorAlarms.first_alarm, the running mean
Simulation.running_delivery).
"""

from __future__ import annotations

import itertools
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dosctl.errors import DimensionError, InputError, ProbabilityError
from dosctl.monitors import RunningMeanMonitor
from dosctl.monitors.alarms import watch
from dosctl.monitors.detection import (
    DetectionRegion,
    alarm_probability,
    false_alarm_probability,
)

# --------------------------------------------------------------------------- helpers


def all_sequences(steps: int, dim: int) -> np.ndarray:
    """Every 0/1 delivery sequence, shape (2**(steps*dim), steps, dim)."""
    seqs = np.array(list(itertools.product((0, 1), repeat=steps * dim)), dtype=np.int8)
    return seqs.reshape(-1, steps, dim)


def first_alarm(monitor: RunningMeanMonitor, seqs: np.ndarray) -> np.ndarray:
    """0-based index of the first alarm of each sequence (-1: none)."""
    return watch(monitor, np.asarray(seqs)).first_alarm


def brute_force_alarm(
    p_table: np.ndarray, monitor: RunningMeanMonitor, steps: int
) -> np.ndarray:
    """P(alarm by k) by enumerating every sequence; p_table has shape (steps, dim)."""
    dim = monitor.region.dim
    seqs = all_sequences(steps, dim)
    prob = np.prod(np.where(seqs == 1, p_table, 1.0 - p_table), axis=(1, 2))
    first = first_alarm(monitor, seqs)
    k = np.arange(1, steps + 1)
    alarmed_by = (first[:, None] >= 0) & (first[:, None] < k[None, :])
    return (prob[:, None] * alarmed_by).sum(axis=0)


# --------------------------------------------------------------------------- region


def test_region_shared_and_independent_properties() -> None:
    r = DetectionRegion(0.7, 0.1)
    assert r.shared and r.dim == 1
    np.testing.assert_allclose(r.delivery, [0.7])
    np.testing.assert_allclose(r.epsilon, [0.1])
    lo, hi = r.bounds
    np.testing.assert_allclose(lo, [0.6])
    np.testing.assert_allclose(hi, [0.8])

    q = DetectionRegion([0.7, 0.01], 0.1)
    assert not q.shared and q.dim == 2
    lo, hi = q.bounds
    np.testing.assert_allclose(lo, [0.6, 0.0])  # clipped at 0
    np.testing.assert_allclose(hi, [0.8, 0.11])
    lo, hi = DetectionRegion([0.95, 0.5], [0.1, 0.7]).bounds
    np.testing.assert_allclose(lo, [0.85, 0.0])
    np.testing.assert_allclose(hi, [1.0, 1.0])  # clipped at 1


def test_region_immutable_eq_hash_repr_pickle() -> None:
    r = DetectionRegion([0.7, 0.01], [0.1, 0.05])
    with pytest.raises(AttributeError):
        r.foo = 1  # type: ignore[attr-defined]
    with pytest.raises(ValueError):
        r.delivery[0] = 0.5
    assert r == DetectionRegion([0.7, 0.01], [0.1, 0.05])
    assert r != DetectionRegion(0.7, 0.1)
    assert hash(r) == hash(DetectionRegion([0.7, 0.01], [0.1, 0.05]))
    assert repr(r) == "DetectionRegion(delivery=[0.7, 0.01], epsilon=[0.1, 0.05])"
    assert repr(DetectionRegion(0.7, 0.1)) == "DetectionRegion(delivery=0.7, epsilon=0.1)"
    assert pickle.loads(pickle.dumps(r)) == r
    assert eval(repr(r)) == r


def test_contains_vectorised_and_scalar() -> None:
    r = DetectionRegion([0.7, 0.01], 0.1)
    assert r.contains([0.65, 0.0]) is True
    assert r.contains([0.85, 0.0]) is False
    pts = np.array([[[0.6, 0.11], [0.59, 0.0]], [[0.7, 0.12], [0.8, 0.05]]])
    out = r.contains(pts)
    assert isinstance(out, np.ndarray) and out.shape == (2, 2)
    np.testing.assert_array_equal(out, [[True, False], [False, True]])
    s = DetectionRegion(0.7, 0.1)
    assert s.contains(0.75) is True
    assert s.contains(0.7 - 0.1) is True  # boundary computed in floating point
    assert s.contains(0.5) is False
    np.testing.assert_array_equal(s.contains([[0.5], [0.7]]), [False, True])
    # outside [0, 1] is never inside even with a wide epsilon
    assert DetectionRegion(0.9, 0.5).contains(1.2) is False


def test_clip_projects_into_region() -> None:
    r = DetectionRegion([0.7, 0.01], 0.1)
    pts = np.array([[0.0, 1.0], [0.75, 0.05], [1.0, -0.2]])
    c = r.clip(pts)
    assert isinstance(c, np.ndarray)
    np.testing.assert_allclose(c, [[0.6, 0.11], [0.75, 0.05], [0.8, 0.0]])
    assert np.all(r.contains(c, atol=0.0))
    s = DetectionRegion(0.7, 0.1)
    assert s.project(0.1) == pytest.approx(0.6)
    assert isinstance(s.clip(0.1), float)


def test_region_errors() -> None:
    with pytest.raises(ProbabilityError, match=r"delivery must lie in \[0, 1\].*1\.2"):
        DetectionRegion(1.2, 0.1)
    with pytest.raises(ProbabilityError, match="delivery"):
        DetectionRegion([0.5, -0.1], 0.1)
    with pytest.raises(InputError, match=r"epsilon must be >= 0.*-0\.1"):
        DetectionRegion(0.5, -0.1)
    with pytest.raises(DimensionError, match="epsilon has the wrong length; expected 2.*found 3"):
        DetectionRegion([0.5, 0.6], [0.1, 0.1, 0.1])
    with pytest.raises(DimensionError, match=r"expected 1 \(shared channel\)"):
        DetectionRegion(0.5, [0.1, 0.2])
    with pytest.raises(DimensionError, match="delivery must be a float"):
        DetectionRegion([[0.5]], 0.1)
    with pytest.raises(InputError, match="delivery must be numeric"):
        DetectionRegion("abc", 0.1)
    r = DetectionRegion([0.7, 0.01], 0.1)
    with pytest.raises(DimensionError, match="means must have a last axis of length 2.*scalar"):
        r.contains(0.5)
    with pytest.raises(DimensionError, match=r"last axis of length 1.*found shape \(2,\)"):
        DetectionRegion(0.7, 0.1).contains([0.7, 0.7])


# --------------------------------------------------------------------------- monitor


def test_monitor_hand_computed_sequence() -> None:
    s = DetectionRegion(0.5, 0.25)  # [0.25, 0.75]
    seq = np.array([1, 0, 1, 1, 0, 0, 0, 0])[:, None]
    alarm = RunningMeanMonitor(s).run(seq)
    first = first_alarm(RunningMeanMonitor(s), seq[None])[0]
    # running means 1, 1/2, 2/3, 3/4, 3/5, 3/6, 3/7, 3/8
    # k=1: 1 > 0.75 alarms; k=4: 0.75 on the boundary does not; k=8: 0.375 ok; k=3: 0.667 ok
    np.testing.assert_array_equal(alarm, [True, False, False, False, False, False, False, False])
    assert int(first) == 0
    alarm = RunningMeanMonitor(s, burn_in=1).run(seq)
    first = first_alarm(RunningMeanMonitor(s, burn_in=1), seq[None])[0]
    assert not alarm.any() and int(first) == -1
    seq2 = np.array([1, 1, 1, 0, 0, 0, 0, 0])[:, None]  # means 1,1,1,.75,.6,.5,3/7,3/8
    alarm = RunningMeanMonitor(s, burn_in=2).run(seq2)
    first = first_alarm(RunningMeanMonitor(s, burn_in=2), seq2[None])[0]
    np.testing.assert_array_equal(alarm, [False, False, True, False, False, False, False, False])
    assert int(first) == 2


def test_monitor_independent_channels_union() -> None:
    r = DetectionRegion([0.5, 0.5], [0.5, 0.2])  # ch0 never alarms, ch1 in [0.3, 0.7]
    seq = np.array([[[1, 1], [0, 0], [1, 1], [0, 1], [1, 1]]])  # ch1 means 1, .5, .67, .75, .8
    alarm = RunningMeanMonitor(r).run(seq)
    first = first_alarm(RunningMeanMonitor(r), seq)
    np.testing.assert_array_equal(alarm[0], [True, False, False, True, True])
    np.testing.assert_array_equal(first, [0])


def test_monitor_boundary_float_tolerance() -> None:
    # 10 * (0.7 + 0.1) == 7.999999999999999 in floating point: 8 of 10 is on the boundary.
    assert 10 * (0.7 + 0.1) < 8
    r = DetectionRegion(0.7, 0.1)
    seq = np.array([1, 1, 1, 1, 1, 1, 1, 1, 0, 0])[:, None]
    alarm = RunningMeanMonitor(r).run(seq)
    assert not alarm[9]
    lo, hi = RunningMeanMonitor(r).count_bounds(10)
    assert (lo[9, 0], hi[9, 0]) == (6, 8)
    seq6 = np.array([1, 1, 1, 1, 1, 1, 0, 0, 0, 0])[:, None]  # 6/10 = 0.6 = lower boundary
    assert not RunningMeanMonitor(r).run(seq6)[9]


def test_k1_immediate_alarm_fact() -> None:
    # At k = 1 the running mean is 0 or 1: the printed test alarms at once (paper gap).
    for region in (DetectionRegion(0.7, 0.1), DetectionRegion([0.7, 0.01], 0.1)):
        np.testing.assert_allclose(false_alarm_probability(region, 1), [1.0])
        seqs = all_sequences(1, region.dim)
        assert RunningMeanMonitor(region).run(seqs).all()
    # ... unless a bound is clipped: mu + eps >= 1 and mu - eps <= 0 never alarms at k = 1
    np.testing.assert_allclose(false_alarm_probability(DetectionRegion(0.5, 0.5), 1), [0.0])
    # ... and the burn-in removes it
    assert false_alarm_probability(DetectionRegion(0.7, 0.1), 1, burn_in=1)[0] == 0.0


def test_monitor_shared_region_with_m_equal_columns() -> None:
    r = DetectionRegion(0.5, 0.25)
    seq1 = np.array([[1, 0, 1, 1, 0]]).T  # (5, 1)
    seqm = np.repeat(seq1, 3, axis=1)  # one draw gates 3 inputs
    a = RunningMeanMonitor(r).run(seq1)
    b = RunningMeanMonitor(r).run(seqm)
    np.testing.assert_array_equal(a, b)
    bad = seqm.copy()
    bad[2, 1] = 0
    with pytest.raises(InputError, match="equal columns on a shared channel"):
        RunningMeanMonitor(r).run(bad)


def test_time_varying_epsilon_callable_equals_array() -> None:
    r = DetectionRegion([0.6, 0.3], 0.1)
    steps = 30

    def sched(k: int) -> float:
        return max(0.1, 1.5 / np.sqrt(k))

    arr = np.array([sched(k) for k in range(1, steps + 1)])
    rng = np.random.default_rng(1)
    seqs = (rng.random((200, steps, 2)) < [0.6, 0.3]).astype(int)
    a = RunningMeanMonitor(r, epsilon_schedule=sched).run(seqs)
    b = RunningMeanMonitor(r, epsilon_schedule=arr).run(seqs)
    c = RunningMeanMonitor(r, epsilon_schedule=np.column_stack([arr, arr])).run(seqs)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    pa = alarm_probability([0.6, 0.3], r, steps, epsilon_schedule=sched)
    pb = alarm_probability([0.6, 0.3], r, steps, epsilon_schedule=arr)
    np.testing.assert_allclose(pa, pb, atol=0, rtol=0)
    # a schedule that shrinks to eps cuts the false alarms of the constant test
    assert pa[-1] < false_alarm_probability(r, steps)[-1]
    eff = RunningMeanMonitor(r, epsilon_schedule=sched).effective_region(steps)
    np.testing.assert_allclose(eff.epsilon, [1.5 / np.sqrt(steps)] * 2)
    np.testing.assert_allclose(
        RunningMeanMonitor(r, epsilon_schedule=sched).effective_region(500).epsilon, [0.1, 0.1]
    )
    eff = RunningMeanMonitor(r, burn_in=5, epsilon_schedule=arr).effective_region(10)
    np.testing.assert_allclose(eff.epsilon, [1.5 / np.sqrt(10)] * 2)


def test_monitor_errors() -> None:
    r = DetectionRegion([0.7, 0.01], 0.1)
    with pytest.raises(
        InputError, match="threshold is required unless nominal is a DetectionRegion; found None"
    ):
        RunningMeanMonitor(0.7)
    with pytest.raises(InputError, match="burn_in must be an integer >= 0; found -1"):
        RunningMeanMonitor(r, burn_in=-1)
    with pytest.raises(
        DimensionError, match=r"epsilon_schedule must have shape \(T,\) or \(T, 2\)"
    ):
        RunningMeanMonitor(r, epsilon_schedule=np.ones((5, 3)))
    with pytest.raises(InputError, match="epsilon_schedule must be >= 0"):
        RunningMeanMonitor(r, epsilon_schedule=[0.1, -0.1])
    with pytest.raises(DimensionError, match="epsilon_schedule is too short; expected at least 5"):
        RunningMeanMonitor(r, epsilon_schedule=[0.1, 0.1]).run(np.ones((1, 5, 2)))
    with pytest.raises(InputError, match=r"epsilon_schedule\(1\) must be >= 0"):
        RunningMeanMonitor(r, epsilon_schedule=lambda k: -1.0).run(np.ones((1, 5, 2)))
    with pytest.raises(InputError, match="only 0 .* and 1 .*found 2"):
        RunningMeanMonitor(r).run(np.full((1, 5, 2), 2))
    with pytest.raises(DimensionError, match="wrong number of channels; expected 2, found 3"):
        RunningMeanMonitor(r).run(np.ones((1, 5, 3)))
    with pytest.raises(DimensionError, match=r"delivered must have shape \(realizations"):
        RunningMeanMonitor(r).run(np.ones(5))


# --------------------------------------------------------------------------- exact probability


@pytest.mark.parametrize(
    ("region", "p", "burn_in", "sched"),
    [
        (DetectionRegion(0.7, 0.1), 0.7, 0, None),
        (DetectionRegion(0.7, 0.1), 0.55, 3, None),
        (DetectionRegion(0.5, 0.3), 0.5, 0, None),
        (DetectionRegion([0.7, 0.01], 0.1), [0.7, 0.01], 2, None),
        (DetectionRegion([0.6, 0.4], [0.25, 0.3]), [0.5, 0.45], 1, lambda k: 0.5 / np.sqrt(k)),
        (DetectionRegion([0.9, 0.2], 0.15), [0.8, 0.3], 0, [0.9, 0.6, 0.4, 0.3, 0.2, 0.2, 0.15]),
    ],
)
def test_dp_equals_brute_force(region, p, burn_in, sched) -> None:  # type: ignore[no-untyped-def]
    steps = 7
    mon = RunningMeanMonitor(region, burn_in=burn_in, epsilon_schedule=sched)
    table = np.broadcast_to(np.asarray(p, dtype=float), (steps, region.dim))
    exact = brute_force_alarm(table, mon, steps)
    dp = alarm_probability(p, region, steps, burn_in=burn_in, epsilon_schedule=sched)
    np.testing.assert_allclose(dp, exact, atol=1e-12, rtol=0)
    np.testing.assert_allclose(mon.alarm_probability(p, steps).values, dp, atol=0, rtol=0)
    assert np.all(np.diff(dp) >= -1e-15)


def test_dp_per_step_schedule_brute_force() -> None:
    steps = 6
    rng = np.random.default_rng(3)
    ind = DetectionRegion([0.6, 0.3], [0.3, 0.25])
    table = rng.uniform(0.1, 0.9, size=(steps, 2))
    mon = RunningMeanMonitor(ind, burn_in=1)
    np.testing.assert_allclose(
        alarm_probability(table, ind, steps, burn_in=1),
        brute_force_alarm(table, mon, steps),
        atol=1e-12,
    )
    sh = DetectionRegion(0.6, 0.3)
    t1 = rng.uniform(0.1, 0.9, size=steps)
    expect = brute_force_alarm(t1[:, None], RunningMeanMonitor(sh, burn_in=1), steps)
    np.testing.assert_allclose(alarm_probability(t1, sh, steps, burn_in=1), expect, atol=1e-12)
    np.testing.assert_allclose(
        alarm_probability(t1[:, None], sh, steps, burn_in=1), expect, atol=1e-12
    )


@settings(max_examples=25, deadline=None)
@given(
    mu=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=2),
    eps=st.floats(0.0, 0.6),
    p=st.floats(0.0, 1.0),
    burn_in=st.integers(0, 3),
    steps=st.integers(1, 6),
)
def test_dp_equals_brute_force_property(
    mu: list[float], eps: float, p: float, burn_in: int, steps: int
) -> None:
    region = DetectionRegion(mu, eps)
    mon = RunningMeanMonitor(region, burn_in=burn_in)
    table = np.full((steps, region.dim), p)
    np.testing.assert_allclose(
        alarm_probability(p, region, steps, burn_in=burn_in),
        brute_force_alarm(table, mon, steps),
        atol=1e-12,
    )


def test_independent_channels_product_rule() -> None:
    ind = DetectionRegion([0.7, 0.3], [0.1, 0.2])
    steps = 80
    both = alarm_probability([0.65, 0.35], ind, steps, burn_in=10)
    a = alarm_probability([0.65], DetectionRegion([0.7], [0.1]), steps, burn_in=10)
    b = alarm_probability([0.35], DetectionRegion([0.3], [0.2]), steps, burn_in=10)
    np.testing.assert_allclose(1 - both, (1 - a) * (1 - b), atol=1e-14)
    # one shared draw is one count: the shared region equals a single-channel region
    np.testing.assert_allclose(
        alarm_probability(0.65, DetectionRegion(0.7, 0.1), steps, burn_in=10), a, atol=0
    )


@pytest.mark.parametrize(
    ("region", "p"),
    [
        (DetectionRegion(0.7, 0.1), 0.7),
        (DetectionRegion([0.7, 0.01], 0.1), [0.62, 0.05]),
    ],
)
def test_dp_vs_monte_carlo(region, p) -> None:  # type: ignore[no-untyped-def]
    steps, R = 60, 20000
    burn_in = 15
    rng = np.random.default_rng(12345)
    pv = np.broadcast_to(np.asarray(p, dtype=float), (region.dim,))
    delivered = rng.random((R, steps, region.dim)) < pv
    first = first_alarm(RunningMeanMonitor(region, burn_in=burn_in), delivered)
    dp = alarm_probability(p, region, steps, burn_in=burn_in)
    for k in (16, 20, 30, 45, 60):
        phat = np.mean((first >= 0) & (first < k))
        half = 2.5758 * np.sqrt(dp[k - 1] * (1 - dp[k - 1]) / R) + 1e-12
        assert abs(phat - dp[k - 1]) <= half, (k, phat, dp[k - 1])


def test_dp_is_fast() -> None:
    import time

    region = DetectionRegion([0.7, 0.01, 0.5], 0.1)
    t0 = time.perf_counter()
    out = alarm_probability([0.7, 0.01, 0.5], region, 2000, burn_in=50)
    assert time.perf_counter() - t0 < 5.0
    assert out.shape == (2000,) and 0.0 <= out[-1] <= 1.0


def test_alarm_probability_errors() -> None:
    ind = DetectionRegion([0.7, 0.01], 0.1)
    sh = DetectionRegion(0.7, 0.1)
    with pytest.raises(
        DimensionError, match="one delivery mean per channel .length 2.; found length 3"
    ):
        alarm_probability([0.7, 0.01, 0.3], ind, 5)
    with pytest.raises(DimensionError, match=r"per-step schedule must have shape \(5, 2\)"):
        alarm_probability(np.ones((4, 2)), ind, 5)
    with pytest.raises(DimensionError, match="per-step schedule of length steps=5; found length 3"):
        alarm_probability([0.7, 0.7, 0.7], sh, 5)
    with pytest.raises(ProbabilityError, match=r"p must lie in \[0, 1\]"):
        alarm_probability(1.5, sh, 5)
    with pytest.raises(InputError, match="steps must be an integer >= 1; found 0"):
        alarm_probability(0.7, sh, 0)
    with pytest.raises(InputError, match="region must be a DetectionRegion"):
        false_alarm_probability("region", 5)  # type: ignore[arg-type]
