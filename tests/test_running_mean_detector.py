"""The paper's detector is one class: RunningMeanMonitor's numbers are the old Monitor's.

``dosctl.monitors.detection.Monitor`` (with its own alarm recursion) was folded into
:class:`dosctl.monitors.RunningMeanMonitor`.  These tests hold the new class to (1) every
delivery sequence enumerated for small runs, with the alarm rule in exact rational arithmetic,
and (2) the old dynamic programme, kept here verbatim as the reference, bit for bit.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
import pytest

from dosctl import DetectionRegion, RunningMeanMonitor, alarm_probability
from dosctl.errors import InputError

COUNT_TOL = 1e-12


def _old_count_bounds(mu, eps_table, burn_in):  # type: ignore[no-untyped-def]
    """detection.Monitor.count_bounds as it was (constant or scheduled half-widths)."""
    steps = eps_table.shape[0]
    lo_f = np.clip(mu - eps_table, 0.0, 1.0)
    hi_f = np.clip(mu + eps_table, 0.0, 1.0)
    k = np.arange(1, steps + 1, dtype=float)[:, None]
    tol = COUNT_TOL * k
    lo = np.ceil(k * lo_f - tol).astype(np.int64)
    hi = np.floor(k * hi_f + tol).astype(np.int64)
    kk = np.arange(1, steps + 1, dtype=np.int64)[:, None]
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, kk)
    b = min(burn_in, steps)
    lo[:b] = 0
    hi[:b] = kk[:b]
    return lo, hi


def _old_alarm_probability(table, lo, hi, burn_in):  # type: ignore[no-untyped-def]
    """detection._alarm_probability as it was: the DP over counts, all channels at once."""
    steps, dim = table.shape
    f = np.zeros((dim, steps + 1))
    f[:, 0] = 1.0
    alarmed = np.zeros(dim)
    out = np.empty(steps)
    counts = np.arange(steps + 1)
    for k in range(1, steps + 1):
        pk = table[k - 1][:, None]
        prev = f[:, :k]
        new = np.zeros((dim, k + 1))
        new[:, :k] = prev * (1.0 - pk)
        new[:, 1:] += prev * pk
        if k > burn_in:
            c = counts[: k + 1]
            outside = (c < lo[k - 1][:, None]) | (c > hi[k - 1][:, None])
            alarmed += np.where(outside, new, 0.0).sum(axis=1)
            new[outside] = 0.0
        f[:, : k + 1] = new
        a = np.clip(alarmed, 0.0, 1.0)
        if dim == 1:
            out[k - 1] = a[0]
        else:
            with np.errstate(divide="ignore"):
                out[k - 1] = -np.expm1(np.sum(np.log1p(-a)))
    return out


CASES = [
    # (nominal, epsilon, burn_in, schedule, means (steps, dim) or per channel)
    (0.7, 0.1, 0, None, 0.7),
    (0.7, 0.1, 3, None, 0.55),
    (0.5, 0.3, 0, None, 0.5),
    ([0.7, 0.01], 0.1, 2, None, [0.7, 0.01]),
    ([0.6, 0.4], [0.25, 0.3], 1, "sqrt", [0.5, 0.45]),
    ([0.9, 0.2], 0.15, 0, [0.9, 0.6, 0.4, 0.3, 0.2, 0.2, 0.15, 0.15], [0.8, 0.3]),
    ([0.7, 0.3, 0.5], [0.1, 0.2, 0.15], 4, None, "random"),
]


def _monitor(nominal, eps, burn_in, sched):  # type: ignore[no-untyped-def]
    region = DetectionRegion(nominal, eps)
    s = (lambda k: 0.5 / np.sqrt(k)) if sched == "sqrt" else sched
    return region, RunningMeanMonitor(region, burn_in=burn_in, epsilon_schedule=s)


def _table(region, means, steps, seed=0):  # type: ignore[no-untyped-def]
    if isinstance(means, str):
        return np.random.default_rng(seed).uniform(0.05, 0.95, size=(steps, region.dim))
    return np.array(np.broadcast_to(np.asarray(means, dtype=float), (steps, region.dim)))


@pytest.mark.parametrize("case", CASES)
def test_bit_for_bit_the_old_dynamic_programme(case) -> None:  # type: ignore[no-untyped-def]
    nominal, eps, burn_in, sched, means = case
    steps = 8 if isinstance(sched, list) else 60
    region, mon = _monitor(nominal, eps, burn_in, sched)
    table = _table(region, means, steps)
    lo, hi = _old_count_bounds(region.delivery, mon.epsilon_table(steps), burn_in)
    new_lo, new_hi = mon.count_bounds(steps)
    np.testing.assert_array_equal(new_lo, lo)
    np.testing.assert_array_equal(new_hi, hi)
    old = _old_alarm_probability(table, lo, hi, burn_in)
    np.testing.assert_array_equal(mon.alarm_probability(table, steps).values, old)
    s = sched if sched != "sqrt" else (lambda k: 0.5 / np.sqrt(k))
    np.testing.assert_array_equal(
        alarm_probability(table, region, steps, burn_in=burn_in, epsilon_schedule=s), old
    )
    # the gradient's survival is the same recursion
    prob, _ = mon.alarm_gradient(table, steps)
    assert prob == pytest.approx(old[-1], abs=1e-14)


def _exact_rule(mu: list[Fraction], eps: list[list[Fraction]], burn_in: int):  # type: ignore[no-untyped-def]
    """Alarm at step k iff some channel's c/k leaves [max(mu-eps, 0), min(mu+eps, 1)]."""

    def alarms(seq: tuple[tuple[int, ...], ...]) -> list[bool]:
        counts = [0] * len(mu)
        out = []
        for k, v in enumerate(seq, start=1):
            counts = [c + x for c, x in zip(counts, v, strict=True)]
            bad = False
            if k > burn_in:
                for i, c in enumerate(counts):
                    m = Fraction(c, k)
                    lo = max(mu[i] - eps[k - 1][i], Fraction(0))
                    hi = min(mu[i] + eps[k - 1][i], Fraction(1))
                    bad = bad or m < lo or m > hi
            out.append(bad)
        return out

    return alarms


@pytest.mark.parametrize(
    ("nominal", "eps", "burn_in", "steps", "shrink"),
    [
        (["0.7"], ["0.1"], 0, 10, False),  # 8/10 sits on 0.7 + 0.1 (7.999... in floats)
        (["0.5"], ["0.25"], 1, 9, True),
        (["0.7", "0.3"], ["0.1", "0.2"], 2, 6, False),
        (["0.6", "0.4"], ["0.25", "0.3"], 0, 6, True),
    ],
)
def test_enumeration_of_every_delivery_sequence(
    nominal: list[str], eps: list[str], burn_in: int, steps: int, shrink: bool
) -> None:
    dim = len(nominal)
    mu_q = [Fraction(x) for x in nominal]
    eps_q = [[Fraction(e) * (Fraction(4, k + 3) + 1 if shrink else 1) for e in eps]
             for k in range(1, steps + 1)]
    mu_f = [float(x) for x in nominal]
    eps_arr = np.array([[float(e) for e in row] for row in eps_q])
    region = DetectionRegion(mu_f if dim > 1 else mu_f[0], [float(e) for e in eps]
                             if dim > 1 else float(eps[0]))
    mon = RunningMeanMonitor(region, burn_in=burn_in,
                             epsilon_schedule=eps_arr if shrink else None)
    rule = _exact_rule(mu_q, eps_q, burn_in)
    rng = np.random.default_rng(steps)
    table = rng.uniform(0.1, 0.9, size=(steps, dim))
    by_k = np.zeros(steps)
    at_k = np.zeros(steps)
    seqs = list(itertools.product(list(itertools.product((0, 1), repeat=dim)), repeat=steps))
    arr = np.array(seqs, dtype=np.int64)
    np.testing.assert_array_equal(mon.run(arr), [rule(s) for s in seqs])
    for seq in seqs:
        a = np.array(seq)
        prob = float(np.prod(np.where(a == 1, table, 1.0 - table)))
        flags = np.array(rule(seq))
        by_k += prob * np.logical_or.accumulate(flags)
        at_k += prob * flags
    np.testing.assert_allclose(mon.alarm_probability(table, steps).values, by_k, atol=1e-13)
    # per step: channels are independent at each step, so their union combines as well
    np.testing.assert_allclose(
        mon.alarm_probability(table, steps, cumulative=False).values, at_k, atol=1e-13
    )
    # the one-step path (update) agrees with run on every sequence
    for seq in seqs[:: max(1, len(seqs) // 64)]:
        mon.reset()
        assert [mon.update(v) for v in seq] == rule(seq)


def test_effective_region_serves_as_the_attackers_region() -> None:
    region = DetectionRegion([0.7, 0.01], 0.1)
    mon = RunningMeanMonitor(region, burn_in=5, epsilon_schedule=lambda k: max(0.1, 2 / k))
    assert mon.effective_region(10) == DetectionRegion([0.7, 0.01], [2 / 10, 2 / 10])
    assert mon.effective_region(50) == region
    assert RunningMeanMonitor(region, burn_in=20).effective_region(10) == region


def test_a_schedule_has_no_threshold_to_calibrate() -> None:
    mon = RunningMeanMonitor(DetectionRegion(0.7, 0.1), epsilon_schedule=[0.3, 0.2, 0.1])
    with pytest.raises(InputError, match="with_threshold needs a constant half-width"):
        mon.with_threshold(0.2)
    assert "epsilon_schedule=<array>" in repr(mon)
