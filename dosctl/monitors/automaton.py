r"""A monitor as a deterministic automaton on the delivery bits of each channel.

Beyond the paper.  Every exact monitor here (the running mean of label ``eq:region``, the
window, the EWMA, the CUSUM) is, per channel, a deterministic automaton on the delivery bits
``V_k``: a live state before each step (the delivery count, the last ``w`` deliveries, the
EWMA value, the CUSUM lattice point), a successor for a lost and for a delivered packet, and
an absorbing *alarm*.  :func:`channel_automaton` reads that automaton off a monitor
(:class:`ChannelChain`: per step, the successor of every live state or ``-1`` where that
step's delivery raises the alarm), from the same integer bounds and recursions the monitor's
own exact probability uses (:meth:`dosctl.DeliveryMonitor.alarm_probability`), so the two
agree on every sequence.

**Steps.**  Step ``k`` of the automaton (0-based, ``k = 0..T-1``) reads the delivery ``V_k``
of the closed loop's step ``k`` (:mod:`dosctl.loop.moments`), which is the monitor's step
``k + 1`` in :meth:`~dosctl.DeliveryMonitor.alarm_probability`'s 1-based count: the mass that
has reached ``-1`` after automaton step ``k`` is ``alarm_probability(...).values[k]``.

Consumers: the jammer's monitor-aware bound (:mod:`dosctl.attacks.jamming.alarm`) and the
cost accrued before the first alarm (:mod:`dosctl.loop.before_alarm`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import FloatArray
from .base import DeliveryMonitor
from .cusum import CusumMonitor
from .ewma import EWMAMonitor
from .running_mean import RunningMeanMonitor
from .window import WindowMonitor

__all__ = ["ChannelChain", "channel_automaton"]

IntArray = np.ndarray


@dataclass(frozen=True)
class ChannelChain:
    """One channel's automaton over ``steps`` steps.

    Attributes
    ----------
    to0, to1 : list of ndarray of int
        ``to_v[k][x]``: the state after step ``k`` (0-based) from live state ``x`` when the
        delivery is ``v``; ``-1`` when that step alarms.  State 0 of step 0 is the start.
    sizes : list of int
        Live states before each step ``k = 0..T`` (``sizes[k] = len(to0[k])``).
    """

    to0: list[IntArray]
    to1: list[IntArray]
    sizes: list[int]

    def reachable(self, means: FloatArray) -> ChannelChain:
        """The automaton on the states a run with these delivery means can reach, relabelled.

        Parameters
        ----------
        means : ndarray, shape (steps,)
            The channel's delivery mean at each step; a delivery of probability 0 (``0``
            where the mean is 1, ``1`` where it is 0) moves no run.

        Returns
        -------
        ChannelChain
            Before each step only the states reached from the start by deliveries of
            positive probability, in their original order (a CUSUM's lattice rectangle, a
            window's patterns before step ``w`` hold many that no run reaches); a successor
            outside them (only under a delivery of probability 0) is ``-1``.  The law of
            every run, and so every probability of the automaton, is unchanged.
        """
        live = np.zeros(1, dtype=np.int64)
        to0, to1, sizes = [], [], [1]
        for k in range(len(self.to0)):
            t0, t1 = self.to0[k][live], self.to1[k][live]
            moved = [t for t, ok in ((t0, means[k] < 1.0), (t1, means[k] > 0.0)) if ok]
            cand = np.concatenate(moved)
            nxt = np.unique(cand[cand >= 0])
            label = np.full(self.sizes[k + 1] + 1, -1, dtype=np.int64)  # [-1] -> -1
            label[nxt] = np.arange(nxt.size)
            to0.append(label[t0])
            to1.append(label[t1])
            sizes.append(int(nxt.size))
            live = nxt
        return ChannelChain(to0, to1, sizes)


def _running_mean(mon: RunningMeanMonitor, ch: int, steps: int) -> ChannelChain:
    lo, hi = mon.count_bounds(steps)
    to0, to1 = [], []
    for k in range(steps):  # before step k: counts 0..k
        c = np.arange(k + 1)
        ok0 = (c >= lo[k, ch]) & (c <= hi[k, ch])
        ok1 = (c + 1 >= lo[k, ch]) & (c + 1 <= hi[k, ch])
        to0.append(np.where(ok0, c, -1))
        to1.append(np.where(ok1, c + 1, -1))
    return ChannelChain(to0, to1, [k + 1 for k in range(steps + 1)])


def _window(mon: WindowMonitor, ch: int, steps: int) -> ChannelChain:
    w = mon.window
    n = 1 << w
    j = np.arange(n, dtype=np.int64)
    nxt0 = (j << 1) & (n - 1)
    nxt1 = nxt0 | 1
    pop = np.zeros(n, dtype=np.int64)
    for t in range(w):
        pop += (j >> t) & 1
    bad = (pop < mon.count_lo[ch]) | (pop > mon.count_hi[ch])
    to0, to1 = [], []
    for k in range(steps):  # step k + 1 is tested when k + 1 >= w
        tested = k + 1 >= w
        to0.append(np.where(tested & bad[nxt0], -1, nxt0))
        to1.append(np.where(tested & bad[nxt1], -1, nxt1))
    return ChannelChain(to0, to1, [n] * (steps + 1))


def _cusum(mon: CusumMonitor, ch: int, steps: int) -> ChannelChain | None:
    got = mon._transitions(ch, steps, True)
    if got is None:
        return None
    size, ((i0, bad0), (i1, bad1)) = got
    t0 = np.where(bad0, -1, i0)
    t1 = np.where(bad1, -1, i1)
    return ChannelChain([t0] * steps, [t1] * steps, [size] * (steps + 1))


def _ewma(mon: EWMAMonitor, ch: int, steps: int) -> ChannelChain | None:
    mu, h = mon.nominal[ch], mon.thresholds[ch]
    z = np.array([mu])
    to0, to1, sizes = [], [], [1]
    for _ in range(steps):
        z_all = np.concatenate([mon._next(z, 0.0), mon._next(z, 1.0)])
        bad = np.abs(z_all - mu) > h
        z_new, inv = np.unique(z_all[~bad], return_inverse=True)
        idx = np.full(z_all.size, -1, dtype=np.int64)
        idx[~bad] = inv.ravel()
        to0.append(idx[: z.size])
        to1.append(idx[z.size:])
        z = z_new
        sizes.append(z.size)
        if z.size > mon.max_states:
            return None
    return ChannelChain(to0, to1, sizes)


def channel_automaton(monitor: DeliveryMonitor, channel: int,
                      steps: int) -> ChannelChain | None:
    """The automaton of one of the monitor's channels over ``steps`` steps (module notes).

    Parameters
    ----------
    monitor : DeliveryMonitor
        A running mean, window, CUSUM or EWMA monitor.
    channel : int
        The monitored channel, ``0 <= channel < monitor.dim`` (0 on a shared channel).
    steps : int
        Run length ``T >= 1``.

    Returns
    -------
    ChannelChain or None
        ``None`` for a monitor of another class, or one whose automaton exceeds the monitor's
        own exact limits (a window longer than ``max_exact_window``, no CUSUM lattice or more
        than ``max_states`` lattice points, more than ``max_states`` EWMA values): exactly
        where the monitor's own exact probability is not available either.
    """
    if isinstance(monitor, RunningMeanMonitor):
        return _running_mean(monitor, channel, steps)
    if isinstance(monitor, WindowMonitor):
        return (None if monitor.window > monitor.max_exact_window
                else _window(monitor, channel, steps))
    if isinstance(monitor, CusumMonitor):
        return _cusum(monitor, channel, steps)
    if isinstance(monitor, EWMAMonitor):
        return _ewma(monitor, channel, steps)
    return None
