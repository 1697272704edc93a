r"""The exact alarm probability of one monitored channel as a polynomial in its IID mean.

The running-mean test of label ``eq:region`` alarms when the delivery count leaves integer
bounds (:meth:`dosctl.monitors.RunningMeanMonitor.count_bounds`). Under IID deliveries the
probability of an alarm by step ``T`` is an explicit polynomial in the channel's mean
(:class:`AlarmPolynomial`); :class:`ChannelAlarm` tabulates it on a grid of means for one
channel; independent channels combine through their log-survival probabilities
(:func:`log_survival`, :func:`combine`), as :func:`dosctl.alarm_probability` does.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy.special import xlogy

from ..._validate import FloatArray
from ...monitors.detection import DetectionRegion
from ...monitors.running_mean import RunningMeanMonitor

__all__ = [
    "AlarmPolynomial",
    "ChannelAlarm",
    "channel_grid",
    "combine",
    "log_survival",
    "polynomial_for",
]


def channel_grid(mu: float, grid: int) -> FloatArray:
    """``grid`` equispaced points on ``[0, 1]`` plus the nominal mean ``mu``, sorted, unique."""
    g = np.linspace(0.0, 1.0, grid)
    return np.unique(np.concatenate([g, [mu]]))


class AlarmPolynomial:
    r"""The alarm probability of one channel as an explicit polynomial in its IID mean.

    Under IID deliveries with mean ``p`` every delivery path reaching count ``c`` at step
    ``k`` has probability :math:`p^c (1-p)^{k-c}`, so the recursion of
    :func:`dosctl.alarm_probability` factorises:

    .. math:: P(\text{alarm by } T) = \sum_{(k, c)} N_{k,c}\, p^c (1-p)^{k-c},

    where :math:`N_{k,c}` is the number of paths that stay inside the count bounds of the
    steps before ``k`` and leave them at step ``k`` with count ``c`` (at most a few pairs per
    step).  The path counts are computed once, in log space (no overflow for long runs), by
    the same recursion on the integer count bounds of
    :meth:`dosctl.monitors.RunningMeanMonitor.count_bounds`; a sum of positive terms then gives the
    probability at any ``p`` (and its derivative) in microseconds.  Agreement with
    :func:`~dosctl.alarm_probability` is checked in the tests.
    """

    def __init__(self, lo: NDArray[np.int64], hi: NDArray[np.int64], burn_in: int) -> None:
        steps = int(lo.shape[0])
        logf = np.zeros(1)  # log #paths at count c after k steps that have not alarmed
        ks: list[NDArray[np.int64]] = []
        cs: list[NDArray[np.int64]] = []
        ws: list[FloatArray] = []
        for k in range(1, steps + 1):
            new = np.full(k + 1, -np.inf)
            new[:k] = logf
            new[1:] = np.logaddexp(new[1:], logf)
            if k > burn_in:
                c = np.arange(k + 1)
                outside = (c < lo[k - 1]) | (c > hi[k - 1])
                sel = outside & np.isfinite(new)
                ks.append(np.full(int(sel.sum()), k, dtype=np.int64))
                cs.append(c[sel].astype(np.int64))
                ws.append(new[sel])
                new[outside] = -np.inf
            logf = new
        self.k = np.concatenate(ks) if ks else np.zeros(0, dtype=np.int64)
        self.c = np.concatenate(cs) if cs else np.zeros(0, dtype=np.int64)
        self.logn = np.concatenate(ws) if ws else np.zeros(0)
        self.d = self.k - self.c
        self.cf = self.c.astype(float)
        self.df = self.d.astype(float)

    def scalar(self, p: float) -> float:
        """Alarm probability at one mean ``p`` (fast path of :meth:`__call__`)."""
        if self.k.size == 0:
            return 0.0
        if 0.0 < p < 1.0:
            t = self.logn + self.cf * math.log(p) + self.df * math.log1p(-p)
            return min(max(float(np.exp(t).sum()), 0.0), 1.0) + 0.0
        return float(self(np.array([p]))[0])

    def __call__(self, p: FloatArray) -> FloatArray:
        """Alarm probability at each mean of ``p`` (1-D array)."""
        pp = np.asarray(p, dtype=float).reshape(-1, 1)
        if self.k.size == 0:
            return np.zeros(pp.shape[0])
        with np.errstate(divide="ignore"):
            t = self.logn + xlogy(self.c, pp) + xlogy(self.d, 1.0 - pp)
        return np.clip(np.exp(t).sum(axis=1), 0.0, 1.0) + 0.0

    def derivative(self, p: FloatArray) -> FloatArray:
        """Derivative of the alarm probability at each mean of ``p`` (1-D array)."""
        pp = np.asarray(p, dtype=float).reshape(-1, 1)
        if self.k.size == 0:
            return np.zeros(pp.shape[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(
                self.c > 0,
                np.exp(
                    self.logn
                    + np.log(np.maximum(self.c, 1))
                    + xlogy(np.maximum(self.c - 1, 0), pp)
                    + xlogy(self.d, 1.0 - pp)
                ),
                0.0,
            )
            down = np.where(
                self.d > 0,
                np.exp(
                    self.logn
                    + np.log(np.maximum(self.d, 1))
                    + xlogy(self.c, pp)
                    + xlogy(np.maximum(self.d - 1, 0), 1.0 - pp)
                ),
                0.0,
            )
        return np.asarray((up - down).sum(axis=1), dtype=float)


@lru_cache(maxsize=256)
def polynomial_for(lo_bytes: bytes, hi_bytes: bytes, burn_in: int) -> AlarmPolynomial:
    """The :class:`AlarmPolynomial` of count bounds given as int64 bytes (cached per process)."""
    lo = np.frombuffer(lo_bytes, dtype=np.int64)
    hi = np.frombuffer(hi_bytes, dtype=np.int64)
    return AlarmPolynomial(lo, hi, burn_in)


class ChannelAlarm:
    """One channel of the monitor: its 1-D region, count bounds and alarm table."""

    def __init__(self, mu: float, eps: FloatArray, steps: int, burn_in: int, grid: int) -> None:
        self.mu = mu
        self.eps = np.ascontiguousarray(eps, dtype=float)
        self.steps = steps
        self.burn_in = burn_in
        self.region = DetectionRegion(mu, float(self.eps[0]))
        monitor = RunningMeanMonitor(self.region, burn_in=burn_in, epsilon_schedule=self.eps)
        lo, hi = monitor.count_bounds(steps)
        lo_b = np.ascontiguousarray(lo[:, 0], dtype=np.int64).tobytes()
        hi_b = np.ascontiguousarray(hi[:, 0], dtype=np.int64).tobytes()
        self.poly = polynomial_for(lo_b, hi_b, burn_in)
        self.grid = channel_grid(mu, grid)
        self.alarm = self.poly(self.grid)

    def alarm_many(self, alphas: FloatArray) -> FloatArray:
        """Alarm probability by ``steps`` of this channel alone at each mean of ``alphas``."""
        return self.poly(alphas)

    def alarm_at(self, a: float) -> float:
        """Alarm probability by ``steps`` of this channel alone at mean ``a``."""
        return self.poly.scalar(float(a))

    def unimodal(self) -> bool:
        """The tabulated alarm probability falls up to its minimiser and rises after it."""
        p = self.alarm
        i = int(np.argmin(p))
        d = np.diff(p)
        return bool(np.all(d[:i] <= 1e-12) and np.all(d[i:] >= -1e-12))


def combine(log_surv: FloatArray | float) -> FloatArray:
    """Alarm probability from the summed ``log1p(-P_i)`` (as in ``alarm_probability``)."""
    with np.errstate(divide="ignore"):
        out = -np.expm1(np.asarray(log_surv, dtype=float))
    return np.clip(out, 0.0, 1.0) + 0.0


def log_survival(p: FloatArray | float) -> FloatArray:
    """``log1p(-p)``: the log-probability of no alarm (``-inf`` at ``p = 1``)."""
    if isinstance(p, float):
        return np.asarray(math.log1p(-p) if p < 1.0 else -math.inf)
    with np.errstate(divide="ignore"):
        return np.log1p(-np.clip(np.asarray(p, dtype=float), 0.0, 1.0))
