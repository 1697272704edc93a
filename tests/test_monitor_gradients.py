"""Exact alarm gradients of the delivery monitors (one forward-backward pass per channel).

Checked against three independent computations: the exact end values (the alarm probability
is affine in any one mean, so its partial derivative is the difference of the values at 0 and
1), central finite differences of :meth:`alarm_probability`, and brute-force enumeration of all
delivery sequences through the monitor's own ``run``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest

from dosctl.errors import DimensionError, InputError
from dosctl.monitors import (
    CusumMonitor,
    DeliveryMonitor,
    EWMAMonitor,
    RunningMeanMonitor,
    WindowMonitor,
)
from dosctl.monitors.detection import DetectionRegion

GRADIENT_MONITORS: dict[str, Callable[[], DeliveryMonitor]] = {
    "rm-shared": lambda: RunningMeanMonitor(0.7, 0.1, burn_in=2),
    "rm-indep": lambda: RunningMeanMonitor(DetectionRegion([0.7, 0.4], 0.2), burn_in=3),
    "rm-printed": lambda: RunningMeanMonitor(0.6, 0.45),
    "rm-scaled": lambda: RunningMeanMonitor([0.7, 0.2], 1.0, burn_in=3, scale=[0.2, 0.25]),
    "win-shared": lambda: WindowMonitor(0.7, 0.25, window=3),
    "win-indep": lambda: WindowMonitor([0.7, 0.4], 0.2, window=4),
    "win-1": lambda: WindowMonitor([0.9, 0.5], 0.5, window=1),
    "cusum-shared": lambda: CusumMonitor(0.7, 0.8, drift=0.1),
    "cusum-indep": lambda: CusumMonitor([0.7, 0.25], 0.9, drift=0.05),
    "cusum-thirds": lambda: CusumMonitor(1 / 3, 1.0, drift=0.0),
    "cusum-scaled": lambda: CusumMonitor([0.7, 0.2], 2.0, drift=0.1, scale=[0.5, 0.35]),
    "ewma-shared": lambda: EWMAMonitor(0.7, 0.25, lam=0.3),
    "ewma-indep": lambda: EWMAMonitor([0.7, 0.2], 0.3, lam=0.5),
    "ewma-lam1": lambda: EWMAMonitor([0.6, 0.95], 0.5, lam=1.0),
    "ewma-scaled": lambda: EWMAMonitor([0.7, 0.2], 1.0, lam=0.4, scale=[0.35, 0.3]),
}
STEPS = 9


def schedule(mon: DeliveryMonitor, steps: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(0.15, 0.95, size=(steps, mon.dim))


def final(mon: DeliveryMonitor, z: np.ndarray) -> float:
    return float(mon.alarm_probability(z, z.shape[0], method="exact").values[-1])


@pytest.mark.parametrize("name", list(GRADIENT_MONITORS))
def test_gradient_equals_end_differences_and_finite_differences(name):
    mon = GRADIENT_MONITORS[name]()
    assert mon.gradient_available(STEPS)
    z = schedule(mon, STEPS, 1)
    P, g = mon.alarm_gradient(z, STEPS)
    assert g.shape == (STEPS, mon.dim)
    assert P == pytest.approx(final(mon, z), rel=0, abs=1e-14)
    assert np.abs(g).max() > 1e-6  # a schedule where the alarm depends on the means
    h = 1e-6
    for k in range(STEPS):
        for i in range(mon.dim):
            lo, hi = z.copy(), z.copy()
            lo[k, i], hi[k, i] = 0.0, 1.0
            assert g[k, i] == pytest.approx(final(mon, hi) - final(mon, lo), abs=1e-13)
            zp, zm = z.copy(), z.copy()
            zp[k, i] += h
            zm[k, i] -= h
            fd = (final(mon, zp) - final(mon, zm)) / (2 * h)
            assert g[k, i] == pytest.approx(fd, abs=1e-8)


@pytest.mark.parametrize(
    "name", ["rm-shared", "rm-indep", "win-indep", "cusum-shared", "ewma-indep"]
)
def test_gradient_against_enumeration(name):
    """``dS/dp_k`` = sum over alarm-free sequences of their probability without step ``k``'s
    factor, signed by the delivery at ``k``."""
    mon = GRADIENT_MONITORS[name]()
    steps = 6 if mon.dim == 1 else 4
    z = schedule(mon, steps, 2)
    dim = mon.dim
    seqs = np.array(list(itertools.product([0, 1], repeat=steps * dim))).reshape(-1, steps, dim)
    free = ~np.asarray(mon.run(seqs)).reshape(len(seqs), -1).any(axis=1)
    factors = np.where(seqs == 1, z[None], 1.0 - z[None])  # (R, steps, dim)
    prob = factors.prod(axis=(1, 2))
    S = float(prob[free].sum())
    dS = np.zeros((steps, dim))
    for k in range(steps):
        for i in range(dim):
            rest = prob / factors[:, k, i]
            dS[k, i] = float(np.sum(np.where(seqs[:, k, i] == 1, rest, -rest)[free]))
    P, g = mon.alarm_gradient(z, steps)
    assert P == pytest.approx(1.0 - S, abs=1e-14)
    np.testing.assert_allclose(g, -dS, rtol=0, atol=1e-14)


def test_gradient_of_paper_sized_run_against_end_differences():
    """T = 50 and the paper's burn-in: a few coordinates against the exact end values."""
    mon = RunningMeanMonitor(DetectionRegion([0.7, 0.4], 0.2), burn_in=10)
    rng = np.random.default_rng(4)
    z = np.clip(np.array([0.7, 0.4]) + rng.uniform(-0.15, 0.15, size=(50, 2)), 0, 1)
    P, g = mon.alarm_gradient(z, 50)
    assert P == pytest.approx(final(mon, z), abs=1e-13)
    for k, i in [(0, 0), (10, 1), (30, 0), (49, 1)]:
        lo, hi = z.copy(), z.copy()
        lo[k, i], hi[k, i] = 0.0, 1.0
        assert g[k, i] == pytest.approx(final(mon, hi) - final(mon, lo), abs=1e-13)


@pytest.mark.parametrize("name", ["rm-indep", "win-indep", "cusum-indep"])
def test_batched_final_values_equal_the_channel_propagation(name):
    mon = GRADIENT_MONITORS[name]()
    rng = np.random.default_rng(5)
    P = rng.uniform(size=(7, STEPS))
    P[:3, :4] = 0.0  # front-loaded rows
    for i in range(mon.dim):
        got = mon._exact_channel_final(i, P)
        assert got is not None
        ref = [float(np.clip(mon._exact_channel(i, P[j].copy(), True)[-1], 0, 1)) for j in range(7)]
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-15)


def test_no_gradient_and_bad_input():
    """No forward-backward pass where the exact computation itself has none."""
    for mon, steps in [
        (EWMAMonitor(0.7, 0.3, lam=0.3, max_states=1000), 30),
        (WindowMonitor(0.7, 0.1, window=17), 20),
        (CusumMonitor(1 / math.pi, 1.0, drift=0.05), 10),
        (CusumMonitor(0.7, 2.0, drift=0.1, max_states=10), 30),
    ]:
        assert not mon.exact_available(steps)
        assert not mon.gradient_available(steps)
        with pytest.raises(InputError, match="alarm_gradient is not available"):
            mon.alarm_gradient(0.5, steps)
    assert EWMAMonitor(0.7, 0.3, lam=0.3, max_states=1000).gradient_available(8)
    mon = GRADIENT_MONITORS["rm-indep"]()
    with pytest.raises(InputError, match="steps"):
        mon.alarm_gradient(0.5, 0)
    with pytest.raises(DimensionError):
        mon.alarm_gradient(np.full((5, 3), 0.5), 5)
    # a float broadcasts over steps and channels
    P, g = mon.alarm_gradient(0.6, 5)
    assert g.shape == (5, 2) and P == pytest.approx(final(mon, np.full((5, 2), 0.6)), abs=1e-14)
