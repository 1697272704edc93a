r"""The monitor's alarm probability over a box of chains: a lower bound by monotone factors.

Beyond the paper.  The Markov attacker under an alarm budget
(:mod:`dosctl.attacks.markov.search`) drops a box of chains when no chain in it meets the
budget.  On each link the monitor is a deterministic automaton on the delivery bits
(:func:`dosctl.monitors.automaton.channel_automaton`, the same recursions as the monitor's
exact probability), so the probability of the alarm by step ``T`` on a link is a sum over
chain paths and delivery sequences,

.. math::

    a = \sum_{\theta, v} \pi(\theta_0) \prod_k P(\theta_k, \theta_{k+1})
        \prod_k d_{\theta_k}^{v_k} (1 - d_{\theta_k})^{1 - v_k}\; [\text{alarm}(v)],

with the deliveries ``d_G``, ``d_B`` fixed and every chain factor (``q``, ``1 - q``,
``1 - (1 - q) s``, ``(1 - q) s``, ``q s``, ``1 - q s``) between its lower and upper ends on
the box (:func:`~dosctl.attacks.markov.space.box_factors`).  Every term is a product of
nonnegative factors, so the programme run with the lower ends gives a lower bound of the
alarm's mass, and run with the upper ends an upper bound of the mass that never alarms
(``1 - a``); the larger of ``sum(lower alarm mass)`` and ``1 - sum(upper surviving mass)``
is a lower bound of ``a`` at every chain of the box (:meth:`AlarmBox.lower`).  Links are
independent chains, each with its own statistic, so the union of their alarms is
``1 - prod(1 - a_i)``, increasing in every ``a_i``: the links' lower bounds combine into one.

The bound's excess is first order in the box's width, like
:func:`~dosctl.attacks.markov.space.alarm_slope`'s, but it scales with the smaller of the
alarm's and the silence's mass instead of with the whole run: near a budget of 0.1 (or 0.9)
about ten times tighter.

Each link's automaton is first restricted to the states a run can reach
(:meth:`~dosctl.monitors.automaton.ChannelChain.reachable`: a CUSUM's lattice rectangle holds
thousands that none reaches) and written as one sparse matrix per step and delivery, so a
batch of boxes costs one sparse product per step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..._validate import FloatArray
from ...monitors.automaton import ChannelChain
from .space import box_factors

__all__ = ["AlarmBox"]


@dataclass(frozen=True)
class _Link:
    """One link's automaton as sparse moves.

    ``moves[k]`` maps the live states before step ``k``, lost then delivered (stacked), to
    the live states after it and, in its last row, the alarm.
    """

    moves: list[sp.csr_matrix]
    delivery: FloatArray  # (2,): good, bad

    @classmethod
    def of(cls, chain: ChannelChain, d_good: float, d_bad: float) -> _Link:
        steps = len(chain.to0)
        live = chain.reachable(np.full(steps, 0.5))
        moves = []
        for k in range(steps):
            size, rows = live.sizes[k + 1], live.sizes[k]
            dest = np.where(np.r_[live.to0[k], live.to1[k]] < 0, size,
                            np.r_[live.to0[k], live.to1[k]])
            moves.append(sp.csr_matrix((np.ones(2 * rows), (dest, np.arange(2 * rows))),
                                       shape=(size + 1, 2 * rows)))
        return cls(moves, np.array([d_good, d_bad]))

    def run(self, init: FloatArray, trans: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The mass that alarmed and the mass live after the last step, per column.

        ``init`` (c, 2) and ``trans`` (c, 2, 2): one end of each chain factor per column.
        """
        c = init.shape[0]
        # columns: the c runs in the good state, then the c in the bad one
        mass = init.T.reshape(1, 2 * c)
        lost = np.repeat(1.0 - self.delivery, c)
        got = np.repeat(self.delivery, c)
        alarmed = np.zeros(c)
        steps = len(self.moves)
        for k, move in enumerate(self.moves):
            nxt = move @ np.vstack([mass * lost, mass * got])
            alarmed += nxt[-1, :c] + nxt[-1, c:]
            g, bad = nxt[:-1, :c], nxt[:-1, c:]
            if k == steps - 1:
                return alarmed, g.sum(axis=0) + bad.sum(axis=0)
            # the chain moves between deliveries
            mass = np.concatenate([g * trans[:, 0, 0] + bad * trans[:, 1, 0],
                                   g * trans[:, 0, 1] + bad * trans[:, 1, 1]], axis=1)
        return alarmed, np.ones(c)  # pragma: no cover - steps >= 1


class AlarmBox:
    """A monitor's alarm probability by step ``T`` over boxes of chains (module notes).

    Parameters
    ----------
    chains : sequence of ChannelChain
        The monitor's automaton of each link (link ``i`` drives the monitor's channel ``i``).
    delivery_good, delivery_bad : ndarray (links,)
        The links' fixed state deliveries.
    """

    def __init__(self, chains: Sequence[ChannelChain], delivery_good: FloatArray,
                 delivery_bad: FloatArray) -> None:
        self.links = [_Link.of(c, float(delivery_good[i]), float(delivery_bad[i]))
                      for i, c in enumerate(chains)]

    def lower(self, lo: FloatArray, hi: FloatArray) -> FloatArray:
        """A lower bound of the alarm probability over each box ``[lo, hi]`` (b, 2 links).

        At most the alarm probability of every chain in the box (``p, r <= 1``); at a point
        (``lo = hi``) the exact probability up to rounding.
        """
        return self._union(lo, hi, lo.shape[0])

    def at(self, points: FloatArray) -> FloatArray:
        """The alarm probability at each point (b, 2 links): the programme on its chain."""
        return self._union(points, points, 0)

    def with_points(self, lo: FloatArray, hi: FloatArray,
                    points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`lower` over the boxes and :meth:`at` the points, in one run."""
        b = lo.shape[0]
        out = self._union(np.concatenate([lo, points]), np.concatenate([hi, points]), b)
        return out[:b], out[b:]

    def _union(self, lo: FloatArray, hi: FloatArray, boxes: int) -> FloatArray:
        """The links' alarms combined; the first ``boxes`` rows are boxes, the rest points.

        A box takes the larger of its lower ends' alarm and one less its upper ends' survival
        (one run over both ends); a point, whose ends agree, its alarm.
        """
        L, n = len(self.links), lo.shape[0]
        init_lo, trans_lo = box_factors(lo, hi, L, False)
        init_hi, trans_hi = box_factors(lo[:boxes], hi[:boxes], L, True)
        silent = np.ones(n)
        for i, link in enumerate(self.links):
            alarmed, live = link.run(np.concatenate([init_lo[:, i], init_hi[:, i]]),
                                     np.concatenate([trans_lo[:, i], trans_hi[:, i]]))
            a = alarmed[:n].copy()
            a[:boxes] = np.maximum(a[:boxes], 1.0 - live[n:])
            silent *= 1.0 - np.clip(a, 0.0, 1.0)
        return np.asarray(1.0 - silent)
