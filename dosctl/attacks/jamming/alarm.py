r"""The monitor as the jammer's search sees it: its alarm automaton and a certified bound.

Beyond the paper.  Every exact monitor of :mod:`dosctl.monitors` (the running mean of label
``eq:region``, the window, the EWMA, the CUSUM) is, per channel, a deterministic automaton
on the delivery bits: a state before step ``k`` (the delivery count, the last ``w``
deliveries, the EWMA value, the CUSUM lattice point), a successor for a lost and for a
delivered packet, and an absorbing *alarm* (:mod:`dosctl.monitors.automaton`, read off the
monitor by :func:`~dosctl.monitors.automaton.channel_automaton` from the same integer bounds
and recursions the monitor's own exact probability uses).  :func:`alarm_chain` collects one
per channel (:class:`AlarmChain`: per step, the successor of every live state or ``-1`` for
an alarm); the tests check it against :meth:`dosctl.DeliveryMonitor.alarm_probability` on
random schedules.

**Exact prefixes.**  Along a jamming schedule (a jammed step delivers nothing, any other the
nominal channel, mean ``mu``) the search carries, per channel, the law ``pi_k`` of the live
states and the alarmed mass ``a_k`` (a forward pass, exact); the alarm probability of a
complete schedule is ``1 - prod_i (1 - a_{T,i})`` (channels are independent).

**The bound on every completion** (:meth:`AlarmChain.floor`).  Jamming need not raise the
alarm probability: every monitor here is two-sided, and a jam can stop a run of deliveries
that would alarm on the upper side (the CUSUM's ``S^+``), so the nominal completion is *not*
in general the least alarming one (the tests keep a counterexample).  What holds for every
monitor: let ``H_{k,j}(x)`` be the least probability of an alarm in steps ``k..T-1`` from
state ``x`` over every *adaptive* jammer that jams exactly ``j`` of those transmissions
(one that sees the monitor's state: a relaxation of the open-loop schedules),

.. math::

    H_{k,j}(x) = \min\big((1 - \mu) H^{0}_{k+1,j} + \mu H^{1}_{k+1,j},\; H^{0}_{k+1,j-1}\big),
    \qquad H_{T,0} = 0,

``H^{v}_{k+1,j} = 1`` where the successor of ``x`` under delivery ``v`` alarms and
``H_{k+1,j}`` of that successor otherwise (the jam term only for ``j >= 1``; ``j <= T - k``).
Then every completion of a prefix with exactly ``j`` more jams on channel ``i`` alarms on it
with probability at least ``L_{k,j} = a_k + pi_k . H_{k,j}``, and the union over channels at
least ``1 - prod_i (1 - L^i_{k,j_i})``.  A completion that keeps the alarm budget ``beta``
therefore jams at most ``j^*`` more transmissions, the largest ``j`` whose least union is at
most ``beta``: the search bounds the node's cost with the budget ``min(r, j^*)`` instead of
``r`` (:func:`dosctl.attacks.jamming.search.branch_and_bound`), and drops the node when no
``j`` is left.  This couples the cost bound to the monitor: the certificate is
monitor-aware.  One backward pass per channel, ``O(T n states)``.

**The profile** (:meth:`AlarmChain.profile`).  ``P(alarm by T) >= P(alarm by t)``, so the same
bound over the first ``t`` steps, from the start, limits the jams the first ``t`` steps of any
schedule within the budget can hold: ``J[t]``, non-decreasing in ``t``.  Unlike the cap it
says *when* jams may fall (the running mean with a burn-in allows every early jam until its
first test, then few); the search enforces it on its path and keeps a cost bound table that
respects it (:func:`dosctl.attacks.jamming.search.bound_table`).
"""

from __future__ import annotations

import numpy as np

from ..._validate import FloatArray
from ...monitors import DeliveryMonitor
from ...monitors.automaton import ChannelChain, channel_automaton

__all__ = ["AlarmChain", "PrefixAlarm", "alarm_chain"]

IntArray = np.ndarray


def _push(pi: FloatArray, to: IntArray, size: int) -> tuple[FloatArray, float]:
    """Mass ``pi`` moved along ``to``: the next law and the mass that alarms."""
    live = to >= 0
    nxt = np.bincount(to[live], weights=pi[live], minlength=size).astype(float)
    return nxt, float(pi[~live].sum())


class AlarmChain:
    """A monitor's automata, one per channel, and their bounds (module notes).

    Parameters
    ----------
    chains : list of ChannelChain
        One per monitored channel.
    mu : ndarray (dim,)
        The nominal delivery means of the channels.
    budget : float
        The alarm budget ``beta``.
    jmax : int
        The largest number of further jams per channel the bound is tabulated for.
    """

    def __init__(self, chains: list[ChannelChain], mu: FloatArray, budget: float,
                 jmax: int) -> None:
        self.chains, self.mu, self.budget = chains, np.asarray(mu, dtype=float), budget
        self.steps = len(chains[0].to0)
        self.jmax = min(jmax, self.steps)
        self.H = [self._table(c, float(m)) for c, m in zip(chains, self.mu, strict=True)]

    # ------------------------------------------------------------------ forward
    def start(self) -> list[tuple[FloatArray, float]]:
        """Per channel ``(pi_0, a_0)``: the start state, nothing alarmed."""
        return [(np.eye(1, c.sizes[0])[0], 0.0) for c in self.chains]

    def step(self, state: list[tuple[FloatArray, float]], k: int,
             jam: IntArray) -> list[tuple[FloatArray, float]]:
        """The laws after step ``k`` with channel ``i`` jammed where ``jam[i]`` (exact)."""
        out = []
        for i, (c, (pi, a)) in enumerate(zip(self.chains, state, strict=True)):
            size = c.sizes[k + 1]
            n0, m0 = _push(pi, c.to0[k], size)
            if jam[i]:
                out.append((n0, a + m0))
                continue
            mu = self.mu[i]
            n1, m1 = _push(pi, c.to1[k], size)
            out.append(((1.0 - mu) * n0 + mu * n1, a + (1.0 - mu) * m0 + mu * m1))
        return out

    @staticmethod
    def probability(state: list[tuple[FloatArray, float]]) -> float:
        """``P(alarm so far)``: the union over the channels."""
        return 1.0 - float(np.prod([1.0 - a for _, a in state]))

    # ------------------------------------------------------------------ bound
    def _table(self, c: ChannelChain, mu: float) -> list[FloatArray]:
        """``H[k]`` of shape ``(jmax + 1, sizes[k])``; ``inf`` where ``j > T - k``."""
        T, J = self.steps, self.jmax
        H = [np.full((J + 1, c.sizes[T]), np.inf)]
        H[0][0] = 0.0
        for k in range(T - 1, -1, -1):
            Hn = H[0]
            pad = np.concatenate([Hn, np.ones((J + 1, 1))], axis=1)  # column -1: alarmed
            v0, v1 = pad[:, c.to0[k]], pad[:, c.to1[k]]
            with np.errstate(invalid="ignore"):
                free = (1.0 - mu) * v0 + mu * v1 if 0.0 < mu < 1.0 else (v1 if mu else v0)
            h = free.copy()
            h[1:] = np.minimum(free[1:], v0[:-1])
            h[min(J, T - k) + 1:] = np.inf
            H.insert(0, h)
        return H

    def floor(self, state: list[tuple[FloatArray, float]], k: int) -> FloatArray:
        """``L[i, j]``: the least alarm probability on channel ``i`` of any completion.

        Over the completions from step ``k`` with exactly ``j`` more jams of channel ``i``
        (module notes); ``inf`` for ``j > T - k``.
        """
        lim = min(self.jmax, self.steps - k)
        L = np.full((len(state), self.jmax + 1), np.inf)
        for i, (pi, a) in enumerate(state):
            L[i, :lim + 1] = a + self.H[i][k][:lim + 1] @ pi
        return L

    def cap(self, state: list[tuple[FloatArray, float]], k: int, r: IntArray,
            groups: IntArray) -> IntArray | None:
        """The budget left to a completion that keeps the alarm budget, or ``None``.

        Parameters
        ----------
        state : list
            The channels' laws after ``k`` steps.
        k : int
            Steps done.
        r : ndarray of int (g,)
            The cost bound's remaining budget per group.
        groups : ndarray of int (dim,)
            The budget group of each monitored channel (one group: a total budget, or one
            shared channel).

        Returns
        -------
        ndarray of int (g,) or None
            ``min(r, j^*)`` per group; ``None`` when every completion breaks the budget.
        """
        L = self.floor(state, k)  # (dim, J + 1)
        J = L.shape[1] - 1
        # log-survival of each channel for j more jams (-inf: impossible)
        with np.errstate(divide="ignore", invalid="ignore"):
            ls = np.log(np.clip(1.0 - L, 0.0, 1.0))
        ls[~np.isfinite(L)] = -np.inf
        thresh = np.log1p(-min(self.budget + 1e-9, 1.0)) if self.budget < 1.0 else -np.inf
        g = int(r.size)
        out = np.zeros(g, dtype=int)
        for grp in range(g):
            members = np.flatnonzero(groups == grp)
            others = np.flatnonzero(groups != grp)
            rest = float(np.sum([np.max(ls[i, :min(J, int(r[groups[i]])) + 1])
                                 for i in others])) if others.size else 0.0
            # the group's best log-survival for a total of j jams over its members
            best = ls[members[0]].copy()
            for i in members[1:]:
                nb = np.full(J + 1, -np.inf)
                for j in range(J + 1):
                    if np.isfinite(best[j]):
                        nb[j:] = np.maximum(nb[j:], best[j] + ls[i, :J + 1 - j])
                best = nb
            lim = min(J, int(r[grp]))
            ok = np.flatnonzero(best[:lim + 1] + rest >= thresh)
            if ok.size == 0:
                return None
            out[grp] = int(ok[-1])
        return out


    def profile(self, count: int, groups: IntArray) -> IntArray:
        """``J[t]``: the most jams the first ``t`` steps of a schedule within budget may hold.

        ``P(alarm by T) >= P(alarm by t)``, and the least ``P(alarm by t)`` of any schedule
        that jams ``j`` of its first ``t`` transmissions is at least the automaton's bound
        over ``t`` steps from the start (module notes): ``J[t]`` is the largest ``j <=
        min(count, t)`` that bound allows (``-1``: none), lowered to ``J[t + 1]`` where that is
        less (the first ``t`` steps hold no more jams than the first ``t + 1``).  One bound per
        ``t``,
        ``O(T^2 count states)``.  One budget group (``groups`` all 0).
        """
        out = np.zeros(self.steps + 1, dtype=int)
        for t in range(1, self.steps + 1):
            sub = AlarmChain([ChannelChain(c.to0[:t], c.to1[:t], c.sizes[:t + 1])
                              for c in self.chains], self.mu, self.budget, min(count, t))
            got = sub.cap(sub.start(), 0, np.array([min(count, t)]), groups)
            out[t] = -1 if got is None else int(got[0])
        # the first t steps hold no more jams than the first t + 1
        return np.minimum.accumulate(out[::-1])[::-1].copy()


class PrefixAlarm:
    """The bound of a monitor without an automaton here: its prefix's exact alarm.

    The interface of :class:`AlarmChain` on the monitor's own exact probability
    (:meth:`dosctl.DeliveryMonitor.alarm_probability`): ``P(alarm by step k)`` of a prefix
    bounds every completion from below (the event only grows with the run); the number of
    further jams is not capped.
    """

    def __init__(self, monitor: DeliveryMonitor, budget: float) -> None:
        self.monitor, self.budget = monitor, budget
        self.mu = np.asarray(monitor.nominal, dtype=float)

    def start(self) -> list[FloatArray]:
        """No step yet."""
        return []

    def step(self, state: list[FloatArray], k: int, jam: IntArray) -> list[FloatArray]:
        """The prefix's delivery means with step ``k`` appended."""
        del k
        return [*state, self.mu * (1 - np.asarray(jam))]

    def probability(self, state: list[FloatArray]) -> float:
        """``P(alarm by the prefix's last step)``, exact."""
        if not state:
            return 0.0
        table = np.array(state)
        return float(self.monitor.alarm_probability(table, len(state),
                                                    method="exact").values[-1])

    def cap(self, state: list[FloatArray], k: int, r: IntArray,
            groups: IntArray) -> IntArray | None:
        """``r`` while the prefix keeps the budget, else ``None``."""
        del k, groups
        return r if self.probability(state) <= self.budget + 1e-9 else None


def alarm_chain(monitor: DeliveryMonitor, steps: int, budget: float,
                jmax: int) -> AlarmChain | PrefixAlarm:
    """The monitor's automata over ``steps`` (module notes).

    A monitor of another class, or one whose automaton is too large (the monitor's own exact
    limits), gets the weaker :class:`PrefixAlarm`.
    """
    chains = []
    for ch in range(monitor.dim):
        c = channel_automaton(monitor, ch, steps)
        if c is None:
            return PrefixAlarm(monitor, budget)
        chains.append(c)
    return AlarmChain(chains, np.asarray(monitor.nominal, dtype=float), budget, jmax)
