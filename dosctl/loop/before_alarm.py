r"""The expected cost accrued before a monitor's first alarm, exact.

Beyond the paper (issue 25, item 4).  An operator watching the deliveries with a monitor
(:mod:`dosctl.monitors`) reacts at its first alarm; what the attack has cost by then is

.. math::

    C_{\mathrm{before}} = \sum_{k=0}^{T-1} E\big[l_k \, 1\{A_k\}\big], \qquad
    A_k = \{\text{the deliveries } V_0, \dots, V_{k-1} \text{ raise no alarm}\},

with :math:`l_k = X_k' Q X_k + u_k' \Psi u_k` the stage cost of the closed loop
:math:`u_k = -V_k K X_k` (:mod:`dosctl.loop.moments`).

**Steps.**  The loop's step ``k`` (0-based) uses the delivery ``V_k``, which the monitor reads
at its own step ``k + 1`` (the 1-based count of
:meth:`dosctl.DeliveryMonitor.alarm_probability`, whose ``values[k]`` is the probability of an
alarm by the monitor's step ``k + 1``, i.e. raised by one of ``V_0..V_k``).  So the stage
whose delivery raises the alarm is counted (its cost is incurred before the operator sees
the alarm), the later ones are not, and a run without an alarm counts whole.
:attr:`BeforeAlarm.survival` is ``P(A_k)`` for ``k = 0..T``: ``survival[0] = 1`` and
``survival[k] = 1 - alarm_probability(...).values[k - 1]`` (tested).

**The recursion.**  Each exact monitor is a deterministic automaton on the delivery bits
(:func:`dosctl.monitors.automaton.channel_automaton`), completed here with an absorbing
*alarmed* state.  The loop with the automaton's state :math:`s_k` as its mode is a jump
linear system (the Markov jump linear system of :mod:`dosctl.loop.moments`, "Bursty
deliveries", with a deterministic mode driven by the deliveries).  With
:math:`M_k(s) = E[X_k X_k' 1\{s_k = s\}]`, :math:`\pi_k(s) = P(s_k = s)`, :math:`\delta_k(s, v)`
the automaton's successor and :math:`P_k(v)` the probability of the delivery bits ``v`` at
step ``k`` (IID Bernoulli across steps of the scheduled means; one bit for every input on a
shared channel, one bit per input on independent channels; bursty deliveries below),
independence of ``V_k`` from
:math:`(X_k, s_k)` gives

.. math::

    M_{k+1}(t) = \sum_v P_k(v) \sum_{s:\,\delta_k(s, v) = t}
        \big[(A - B\,\mathrm{diag}(v) K) M_k(s) (A - B\,\mathrm{diag}(v) K)' + \pi_k(s)
        \Sigma_W\big],

the bracket being the one-step map of :func:`dosctl.second_moment_operator` at the delivery
means ``v`` (for 0/1 means its expectation is the map itself), and

.. math::

    E[l_k 1\{A_k\}] = \mathrm{tr}(Q M_k^{\mathrm{live}})
        + \textstyle\sum_i \psi_i p_{k,i} (K M_k^{\mathrm{live}} K')_{ii},
    \qquad M_k^{\mathrm{live}} = \sum_{s \text{ live}} M_k(s),

the stage cost of :func:`dosctl.expected_closed_loop_cost` on the live mass.  Summed over
every state, alarmed ones included, the same recursion gives the whole run's cost
(:attr:`BeforeAlarm.whole_run_cost`, equal to
:func:`dosctl.expected_closed_loop_cost`'s ``terminal_cost``: tested).

**Independent channels.**  The monitor runs one automaton per channel and alarms when any
does: the joint state is the product of the channels' states (each with its alarmed state),
``prod_i (N_i + 1)`` states of ``n^2 + 1`` numbers each (``M_k(s)`` and ``pi_k(s)``).  Above
``max_entries`` (default :data:`MAX_ENTRIES`, ``2^24`` numbers: 128 MiB per copy, four
copies and three index arrays at once) the computation is refused with an
:class:`~dosctl.InputError` naming the monitor and the size.  Only the states a run can reach
are kept (:meth:`~dosctl.monitors.automaton.ChannelChain.reachable`: a CUSUM's lattice
rectangle holds many more).  Cost ``O(T 2^m S (n^2 + 1)^2)`` for ``S`` joint states.

**Bursty deliveries.**  When Gilbert--Elliott chains gate the deliveries (a chain passed as
``delivery``, or a bursty channel's own), the links' joint state :math:`\theta_k` joins the
mode, ``(s_k, theta_k)``: the bits ``v`` of step ``k`` have probability
:math:`P(v \mid \theta_k)` (the mode's delivery means), the automaton moves on them, then
:math:`\theta` moves by the chains' transition matrix (started in their stationary law,
independent of :math:`X_0`, as in :mod:`dosctl.loop.moments` and in the monitors' own
programme :meth:`dosctl.DeliveryMonitor.alarm_probability`).  ``V_k`` now depends on
:math:`X_k` through :math:`\theta_k`, so the stage cost is summed per mode with the mode's
means.  The joint state has ``2^links`` times as many states.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from .._memory import check_memory
from .._validate import FloatArray, as_int
from ..errors import InputError
from ..model.design import MPCDesign, parse_design_protocol
from ..model.protocols import Protocol
from ..monitors import DeliveryMonitor
from ..monitors.automaton import ChannelChain, channel_automaton
from .moments import _chain, _initial_moments, _operator, _stage_cost

__all__ = ["MAX_ENTRIES", "BeforeAlarm", "cost_before_alarm"]

#: Default limit on the numbers held per copy of the joint state (module notes).
MAX_ENTRIES = 1 << 24

_BLOCK = 1 << 13

IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class BeforeAlarm:
    """The expected cost accrued before a monitor's first alarm (module notes).

    Attributes
    ----------
    cost : float
        ``sum_k E[l_k 1{no alarm raised by V_0..V_{k-1}}]``.
    whole_run_cost : float
        ``sum_k E[l_k]`` (equal to :func:`dosctl.expected_closed_loop_cost`'s
        ``terminal_cost``).
    stage_costs : ndarray, shape (steps,)
        ``E[l_k 1{A_k}]``, ``k = 0..steps-1``.
    whole_run_stage_costs : ndarray, shape (steps,)
        ``E[l_k]``.
    survival : ndarray, shape (steps + 1,)
        ``P(A_k)``: no alarm raised by ``V_0..V_{k-1}`` (``survival[0] = 1``).
    delivery : ndarray, shape (steps, m)
        True delivery means of each step and input (bursty: the chains' stationary means).
    protocol : Protocol
        Protocol of the operator's gain.
    states : int
        The largest number of joint automaton states held at one step (alarmed ones
        included).
    """

    cost: float
    whole_run_cost: float
    stage_costs: FloatArray
    whole_run_stage_costs: FloatArray
    survival: FloatArray
    delivery: FloatArray
    protocol: Protocol
    states: int

    @property
    def steps(self) -> int:
        """Number of steps."""
        return int(self.stage_costs.shape[0])

    @property
    def alarm_probability(self) -> FloatArray:
        """``P(alarm by the monitor's step k + 1)``, ``k = 0..steps-1`` (``1 - survival[1:]``).

        The same convention as :meth:`dosctl.DeliveryMonitor.alarm_probability`'s ``values``.
        """
        return np.asarray(1.0 - self.survival[1:], dtype=float)

    @property
    def cost_after_alarm(self) -> float:
        """``whole_run_cost - cost``: what the run costs after the first alarm."""
        return self.whole_run_cost - self.cost


def _automata(monitor: DeliveryMonitor, steps: int) -> list[ChannelChain]:
    chains = []
    for i in range(monitor.dim):
        c = channel_automaton(monitor, i, steps)
        if c is None:
            raise InputError(
                f"monitor must have a finite alarm automaton over steps={steps} (a running "
                "mean, a window of at most max_exact_window steps, a CUSUM on a lattice of "
                "at most max_states points, an EWMA of at most max_states values: where "
                "its exact alarm probability exists); found "
                f"{monitor!r}, whose exact alarm probability is not available over "
                f"steps={steps}"
            )
        chains.append(c)
    return chains


def _times(Z: FloatArray, R: FloatArray) -> FloatArray:
    """``Z @ R`` for a tall ``Z``, in blocks of rows.

    One BLAS call on a tall, narrow matrix was measured many times slower (OpenBLAS).
    """
    out = np.empty((Z.shape[0], R.shape[1]))
    for i in range(0, Z.shape[0], _BLOCK):
        np.matmul(Z[i:i + _BLOCK], R, out=out[i:i + _BLOCK])
    return out


def _inputs(D: FloatArray, shared: bool, m: int) -> FloatArray:
    """Per-mode delivery means of the ``m`` inputs from those of the draws (``D``: modes x dim)."""
    return np.repeat(D, m, axis=1) if shared else D


def _extended(chain: ChannelChain, k: int) -> tuple[IntArray, IntArray]:
    """Step ``k``'s successors on the live states and the alarmed one (the last index)."""
    sink = chain.sizes[k + 1]
    out = []
    for to in (chain.to0[k], chain.to1[k]):
        out.append(np.append(np.where(to >= 0, to, sink), sink).astype(np.int64))
    return out[0], out[1]


def cost_before_alarm(
    design: MPCDesign,
    protocol: Protocol | str,
    monitor: DeliveryMonitor,
    delivery: Any = None,
    *,
    steps: int,
    x0: ArrayLike | None = None,
    x_cov: ArrayLike | None = None,
    max_entries: int = MAX_ENTRIES,
) -> BeforeAlarm:
    r"""Exact expected cost accrued before the monitor's first alarm (module notes).

    Parameters
    ----------
    design : MPCDesign
        The operator's design; the gain is ``design.feedback_gain(protocol)``.
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    monitor : DeliveryMonitor
        The operator's monitor, on the plant's channel (:meth:`~dosctl.DeliveryMonitor.fits`),
        with a finite automaton over ``steps`` (running mean, window, CUSUM, EWMA where their
        exact alarm probability exists).
    delivery : None, "nominal", float, array_like (m,) or (steps, m), or GilbertElliott
        True delivery means, as for :func:`dosctl.expected_closed_loop_cost`: IID Bernoulli
        across steps, a per-step schedule for a non-stationary attack; or a
        :class:`~dosctl.GilbertElliott` chain (one link per draw of the channel; a one-link
        chain serves every input) for bursty deliveries (module notes); ``None`` on a bursty
        channel is its own chain, and means are refused there.
    steps : int
        Number of steps ``T >= 1``.
    x0, x_cov : array_like, optional
        Mean and covariance of the initial state, as for
        :func:`dosctl.expected_closed_loop_cost`.
    max_entries : int, optional
        Limit on the numbers of the joint state, ``states * (n^2 + 1)`` (default
        :data:`MAX_ENTRIES`).

    Returns
    -------
    BeforeAlarm

    Raises
    ------
    InputError
        A bad argument; means on a bursty channel; a monitor without an automaton; a joint
        state above ``max_entries`` (or above the memory available).
    RegionError, RegionDimensionError
        A monitor that does not watch the plant's channel.
    """
    design, proto = parse_design_protocol(design, protocol)
    steps = as_int("steps", steps, minimum=1)
    if not isinstance(monitor, DeliveryMonitor):
        raise InputError(
            "monitor must be a dosctl.monitors.DeliveryMonitor (RunningMeanMonitor, "
            f"WindowMonitor, EWMAMonitor, CusumMonitor); found {type(monitor).__name__}"
        )
    max_entries = as_int("max_entries", max_entries, minimum=1)
    plant = design.plant
    channel = plant.channel
    monitor.fits(channel, name="monitor")
    chain = _chain(channel, delivery)
    m = plant.m
    move: FloatArray | None = None
    start: FloatArray = np.ones(1)
    if chain is None:  # one mode: IID deliveries of the scheduled means
        table = channel.table(delivery, steps, name="delivery")
        draws = channel.draws(table)
        per_mode = [draws[k][None, :] for k in range(steps)]
        support = draws
    else:  # the mode is the links' joint state (module notes, "Bursty deliveries")
        move, start, D = chain.modes()
        per_mode = [D] * steps
        support = np.broadcast_to(D.mean(axis=0), (steps, D.shape[1]))
        table = np.broadcast_to(start @ _inputs(D, channel.is_shared, m), (steps, m)).copy()
    mean0, cov0 = _initial_moments(design, x0, x_cov)
    chains = [ch.reachable(support[:, i]) for i, ch in enumerate(_automata(monitor, steps))]
    n, modes = plant.n, start.size
    c = n * n + 1
    joint = [int(np.prod([ch.sizes[k] + 1 for ch in chains])) for k in range(steps + 1)]
    big = max(joint) * modes
    if big * c > max_entries:
        sizes = " x ".join(str(max(ch.sizes) + 1) for ch in chains)
        of_modes = f" x {modes} chain modes" if modes > 1 else ""
        raise InputError(
            f"monitor {monitor!r} over steps={steps} needs a joint automaton of {big} states "
            f"({sizes}{of_modes}, alarmed states included) of {c} numbers each, {big * c} > "
            f"max_entries={max_entries}; use a shared channel, a smaller monitor or fewer steps"
        )
    # the state, the next one, one mapped copy, its moved copy, and three index arrays
    check_memory("monitor", monitor, 8.0 * big * (4 * c + 3),
                 f"the joint automaton of {big} states ({c} numbers each)",
                 "choose a monitor with fewer states")
    A, B, Sw = plant.A, plant.B, plant.noise_cov
    K = design._feedback_gain(proto)
    Q = design.Q
    psi = np.diag(design.Psi)[:m]
    bits = list(itertools.product((0, 1), repeat=monitor.dim))
    maps = []
    for v in bits:  # the augmented map on rows [vec(M), pi]: vec(M) L' + pi vec(Sw)'
        inputs = np.full(m, float(v[0])) if channel.is_shared else np.array(v, dtype=float)
        R = np.zeros((c, c))
        R[:-1, :-1] = _operator(A, B, K, inputs, channel).T
        R[-1, :-1] = Sw.ravel()
        R[-1, -1] = 1.0
        maps.append(R)
    # rows: (joint automaton state, mode), the mode fastest
    Z = np.zeros((joint[0] * modes, c))
    Z[:modes, :-1] = start[:, None] * (np.outer(mean0, mean0) + cov0).ravel()[None, :]
    Z[:modes, -1] = start
    stage = np.empty(steps)
    whole = np.empty(steps)
    survival = np.empty(steps + 1)
    lanes = np.arange(modes)
    for k in range(steps + 1):
        shape = [ch.sizes[k] + 1 for ch in chains]
        live = Z.reshape(*shape, modes, c)[tuple(slice(0, s - 1) for s in shape)]
        live = live.reshape(-1, modes, c).sum(axis=0)
        survival[k] = live[:, -1].sum()
        if k == steps:
            break
        D = per_mode[k]  # (modes, dim): each mode's delivery means
        P_in = _inputs(D, channel.is_shared, m)
        for out, rows in ((stage, live), (whole, Z.reshape(-1, modes, c).sum(axis=0))):
            out[k] = 0.0
            for row, p in zip(rows, P_in, strict=True):  # V_k depends on X_k via the mode only
                S = row[:-1].reshape(n, n)
                out[k] += _stage_cost(Q, psi, S, K @ S @ K.T, p)
        ext = [_extended(ch, k) for ch in chains]
        nxt = [ch.sizes[k + 1] + 1 for ch in chains]
        new = np.zeros((joint[k + 1] * modes, c))
        for v, R in zip(bits, maps, strict=True):
            w = np.prod(np.where(np.array(v, dtype=bool)[None, :], D, 1.0 - D), axis=1)
            if not np.any(w):
                continue
            target = ext[0][v[0]]
            for i in range(1, len(chains)):
                target = (target[:, None] * nxt[i] + ext[i][v[i]][None, :]).ravel()
            target = (target[:, None] * modes + lanes[None, :]).ravel()
            weight = np.tile(w, joint[k])
            moved = sp.csc_matrix((weight, target, np.arange(target.size + 1)),
                                  shape=(joint[k + 1] * modes, target.size))
            new += moved @ _times(Z, R)
        if move is not None:  # then the mode moves: new(s, t) = sum_u P[u, t] new(s, u)
            X = new.reshape(joint[k + 1], modes, c)
            new = np.ascontiguousarray(
                (X.transpose(0, 2, 1) @ move).transpose(0, 2, 1)).reshape(-1, c)
        Z = new
    return BeforeAlarm(
        cost=float(stage.sum()),
        whole_run_cost=float(whole.sum()),
        stage_costs=stage,
        whole_run_stage_costs=whole,
        survival=survival,
        delivery=table,
        protocol=proto,
        states=big,
    )
