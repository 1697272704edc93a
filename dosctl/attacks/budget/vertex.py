r"""Deterministic schedules: the vertices of the schedule box and the attacker who randomises.

Beyond the paper.  The exact expected cost ``J(a)`` of a run
(:func:`dosctl.expected_closed_loop_cost`) and every monitor's alarm probability ``P(a)`` are
expectations of functions of independent Bernoulli deliveries, so they are **multilinear**
in the delivery means ``a \in [0, 1]^{T \times d}`` (affine in each one).  Hence, for every
multiplier ``\lambda \ge 0``, the Lagrangian ``J(a) - \lambda (P(a) - \beta)`` is maximised at a
vertex ``v \in \{0, 1\}^{T \times d}``: a deterministic schedule of deliveries, for which a
monitor's alarm is 0 or 1.  With ``A`` the worst cost of a deterministic schedule that never
alarms and ``B`` the worst of any deterministic schedule,

.. math::

    \max_{P(a) \le \beta} J(a) \;\le\; \min_{\lambda \ge 0}
    \big(\max(A, B - \lambda) + \lambda\beta\big) = A + \beta \max(B - A, 0),

the bound of the free schedule (:func:`mixed_attack`).  It is attained by an attacker who
tosses a coin at the start of the run: with probability ``beta`` it plays the worst
schedule, otherwise the worst silent one (the **randomised attack**, family ``"mixed"`` of
:func:`dosctl.budgeted_attack`).  Every product of Bernoulli means is a mixture of
deterministic schedules with the same cost and alarm probability, so this attacker does at
least as well as any schedule of means; the bound is exact for it.

**The search** (:func:`vertex_search`).  Depth-first over the steps, one choice of
delivered inputs per step (:class:`~dosctl.attacks.jamming.search.LoopModel` with every
nominal mean 1: a jammed transmission is lost, every other one delivered), the exact second
moment along the path, every monitored channel's automaton state along the path (a
deterministic schedule moves it deterministically; a step that alarms ends the branch).  The
bound of a node is the least of one table per automaton: for every step and state of that
automaton, affine pieces above the cost-to-go of every tail that keeps it silent
(:func:`silent_table`, the backward pass of
:func:`~dosctl.attacks.jamming.search.bound_table` with the automaton's states in place of
the jammer's remaining budget, the same clustering).  A node met at the same step with the
same automaton states as an earlier one whose second moment and accumulated cost are both
at least its own is dropped: the earlier one's completions include every completion of it,
at a cost at least as high (the maps are monotone).  The largest bound of a node left is
kept, so the upper bound holds when a limit stops the search.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._validate import FloatArray
from ...monitors import DeliveryMonitor
from ...monitors.automaton import channel_automaton
from ..jamming.search import LoopModel, SearchResult, cluster_bound, nominal_scale, probes
from .cost import CostModel

__all__ = ["PRODUCT_STATES", "Automaton", "MixedSearch", "automata", "mixed_attack", "product",
           "silent_table", "vertex_model", "vertex_search"]

IntArray = np.ndarray

#: Largest number of reachable joint states per step of the automata run side by side
#: (:func:`product`) for which the search's bound follows them jointly.
PRODUCT_STATES = 8192


@dataclass(frozen=True)
class Automaton:
    """One monitored channel's automaton on the choices of a :class:`LoopModel`.

    Attributes
    ----------
    nxt : list of ndarray of int
        ``nxt[k][c, s]``: the state after step ``k`` from state ``s`` under choice ``c``,
        ``-1`` when that step alarms.
    sizes : list of int
        States before each step ``k = 0..T``.
    """

    nxt: list[IntArray]
    sizes: list[int]


def vertex_model(cost: CostModel) -> LoopModel:
    """The loop of deterministic schedules: every nominal mean 1, no budget on jamming."""
    m = cost.m
    return LoopModel.build(
        A=cost.A, B=cost.B, K=cost.K, Q=cost.Q, psi=cost.psi, Sw=cost.Sw, S0=cost.S0,
        mu=np.ones(m), shared=cost.shared, per_input=False, steps=cost.steps,
        count=cost.steps * (1 if cost.shared else m), window=None,
    )


def automata(model: LoopModel, monitor: DeliveryMonitor) -> list[Automaton] | None:
    """The monitor's automata (one per monitored channel) on the model's choices.

    ``None`` for a monitor without one (:mod:`dosctl.monitors.automaton`).
    """
    out = []
    delivered = 1 - model.choices  # (C, m)
    for ch in range(monitor.dim):
        chain = channel_automaton(monitor, ch, model.steps)
        if chain is None:
            return None
        bit = delivered[:, 0] if monitor.shared else delivered[:, ch]
        nxt = [np.where(bit[:, None] == 1, t1[None, :], t0[None, :])
               for t0, t1 in zip(chain.to0, chain.to1, strict=True)]
        out.append(Automaton(nxt, list(chain.sizes)))
    return out


def product(autos: Sequence[Automaton], limit: int = PRODUCT_STATES) -> Automaton | None:
    """The automaton of several run side by side (silent when all are), reachable states only.

    ``None`` when some step has more than ``limit`` reachable states.
    """
    T = len(autos[0].nxt)
    states = np.zeros((1, len(autos)), dtype=np.int64)  # reachable joint states before step k
    nxt_out, sizes = [], [1]
    for k in range(T):
        tgt = np.stack([a.nxt[k][:, states[:, j]] for j, a in enumerate(autos)], axis=-1)
        alive = np.all(tgt >= 0, axis=-1)  # (C, size)
        new, inv = np.unique(tgt[alive], axis=0, return_inverse=True)
        if new.shape[0] > limit:
            return None
        idx = np.full(alive.shape, -1, dtype=np.int64)
        idx[alive] = inv.ravel()
        nxt_out.append(idx)
        states = new if new.size else np.zeros((0, len(autos)), dtype=np.int64)
        sizes.append(int(states.shape[0]))
    return Automaton(nxt_out, sizes)


def _grouped(autos: list[Automaton]) -> list[Automaton]:
    """The automata run side by side in groups (:func:`product`) as large as the limit allows.

    Smallest first: each group takes the next automaton while the joint one stays within
    :data:`PRODUCT_STATES`; the search follows and bounds each group jointly.
    """
    rest = sorted(autos, key=lambda a: max(a.sizes))
    groups: list[Automaton] = []
    while rest:
        cur = rest.pop(0)
        keep = []
        for a in rest:
            joint = product([cur, a])
            if joint is None:
                keep.append(a)
            else:
                cur = joint
        rest = keep
        groups.append(cur)
    return groups


def silent_table(model: LoopModel, auto: Automaton | None,
                 pairs: int = 8) -> tuple[list[FloatArray], list[FloatArray]]:
    """``(Pbar, cbar)``: per step, per automaton state, pieces above every silent tail.

    ``Pbar[k]`` has shape ``(sizes[k], L, n, n)``, ``cbar[k]`` shape ``(sizes[k], L)``:
    ``max_l tr(Pbar[k][s, l] S) + cbar[k][s, l]`` bounds the cost of steps ``k..T-1`` from
    second moment ``S`` over every deterministic tail that keeps the automaton silent from
    state ``s`` (``-inf`` where none does).  ``auto=None``: one state, never alarming.
    """
    T, n = model.steps, model.A.shape[0]
    C = model.choices.shape[0]
    sizes = [1] * (T + 1) if auto is None else auto.sizes
    D = probes(model, pairs)
    L = D.shape[0]
    scale = nominal_scale(model)
    Ps: list[FloatArray] = [np.zeros((sizes[T], L, n, n))]
    cs: list[FloatArray] = [np.zeros((sizes[T], L))]
    for k in range(T - 1, -1, -1):
        Pn, cn = Ps[0], cs[0]
        cw = cn + np.einsum("...ij,ji->...", Pn, model.Sw)
        nxt = (np.zeros((C, sizes[k]), dtype=np.int64) if auto is None
               else np.asarray(auto.nxt[k]))
        candP, candc, valid = [], [], []
        for ci in range(C):
            to = nxt[ci]
            ok = to >= 0
            src = np.where(ok, to, 0)
            candP.append(model.adjoint(Pn[src], ci))  # (size, L, n, n)
            candc.append(np.where(ok[:, None], cw[src], -np.inf))
            valid.append(np.repeat(ok[:, None], L, axis=1))
        newP, newc = cluster_bound(np.concatenate(candP, axis=1), np.concatenate(candc, axis=1),
                                   D * scale[k], np.concatenate(valid, axis=1))
        Ps.insert(0, newP)
        cs.insert(0, newc)
    return Ps, cs


def _any_above(Sb: FloatArray, ab: FloatArray, S: FloatArray, acc: float) -> bool:
    """Whether some ``(Sb[i], ab[i])`` has ``ab[i] >= acc`` and ``Sb[i] - S`` semidefinite."""
    cand = ab >= acc
    if not cand.any():
        return False
    D = Sb[cand] - S
    d = np.diagonal(D, axis1=1, axis2=2)
    ok = np.all(d >= 0.0, axis=1)
    if not ok.any():
        return False
    D = D[ok]
    if D.shape[1] == 2:
        return bool(np.any(D[:, 0, 0] * D[:, 1, 1] - D[:, 0, 1] * D[:, 1, 0] >= 0.0))
    return bool(np.any(np.linalg.eigvalsh(D)[:, 0] >= 0.0))


class _Stop(Exception):
    """A limit of the search was reached."""


def vertex_search(
    model: LoopModel,
    autos: Sequence[Automaton],
    *,
    tol: float,
    max_nodes: int,
    time_limit: float | None,
    pairs: int | None = None,
    memory: int = 32,
    floor: float = -math.inf,
) -> SearchResult:
    """The worst deterministic schedule that keeps every automaton of ``autos`` silent.

    Module notes.  ``autos`` empty: the worst deterministic schedule.  ``schedule`` holds
    choice indices of ``model`` (``value = -inf``, ``upper_bound = -inf`` and ``complete``
    when no schedule is silent).  A node is pruned when its bound is at most
    ``best + tol * max(1, |best|)``.  ``pairs``: affine pieces per table entry (default 4
    with two choices per step, 8 with more).  ``floor``: also prune nodes whose bound is at
    most ``floor`` (a caller that only needs to know whether the optimum exceeds it); the
    result's ``upper_bound`` stays valid, ``max(value, floor)`` at worst.
    """
    t0 = time.perf_counter()
    if pairs is None:
        pairs = 4 if model.choices.shape[0] == 2 else 8
    follow = _grouped(list(autos))  # silent: every one silent
    tables = [silent_table(model, a, pairs) for a in follow] or [silent_table(model, None, pairs)]
    t_bound = time.perf_counter() - t0
    T = model.steps
    C = model.choices.shape[0]
    deadline = None if time_limit is None else t0 + time_limit
    best_val, best_sched = -math.inf, None
    open_max = -math.inf
    nodes = 0
    path = np.zeros(T, int)
    seen: dict[tuple[int, ...], list[Any]] = {}

    def bound(k: int, S: FloatArray, states: tuple[int, ...]) -> float:
        out = math.inf
        for j, (Pb, cb) in enumerate(tables):
            s = states[j] if follow else 0
            v = float(np.max(np.einsum("lij,ji->l", Pb[k][s], S) + cb[k][s]))
            out = min(out, v)
        return out

    n = model.A.shape[0]

    def dominated(k: int, S: FloatArray, acc: float, states: tuple[int, ...]) -> bool:
        key = (k, *states)
        got = seen.get(key)
        if got is None:
            got = seen[key] = [np.zeros((memory, n, n)), np.full(memory, -np.inf), 0]
        Sb, ab, used = got
        if used and _any_above(Sb[:min(used, memory)], ab[:min(used, memory)], S, acc):
            return True
        Sb[used % memory], ab[used % memory] = S, acc
        got[2] = used + 1
        return False

    def slack(value: float) -> float:
        return tol * max(1.0, abs(value))

    def dive(k: int, S: FloatArray, acc: float, states: tuple[int, ...]) -> None:
        nonlocal best_val, best_sched, open_max, nodes
        if k and dominated(k, S, acc, states):
            return
        nodes += 1
        if nodes > max_nodes or (deadline is not None and time.perf_counter() > deadline):
            raise _Stop
        if k == T:
            if acc > best_val:
                best_val, best_sched = acc, path.copy()
            return
        kids = []
        for ci in range(C):
            nxt = tuple(int(a.nxt[k][ci, s]) for a, s in zip(follow, states, strict=True))
            if any(s < 0 for s in nxt):
                continue
            S1, stage = model.forward(S, ci)
            b = acc + stage + bound(k + 1, S1, nxt)
            if b > -math.inf:
                kids.append((b, ci, S1, acc + stage, nxt))
        kids.sort(key=lambda t: -t[0])
        for i, (b, ci, S1, acc1, nxt) in enumerate(kids):
            if b <= max(best_val + slack(best_val), floor):
                open_max = max(open_max, b)
                continue
            path[k] = ci
            try:
                dive(k + 1, S1, acc1, nxt)
            except _Stop:
                for b2, *_ in kids[i:]:
                    open_max = max(open_max, b2)
                raise

    start = tuple(0 for _ in follow)
    root = bound(0, model.S0, start)
    complete = True
    try:
        dive(0, model.S0, 0.0, start)
    except _Stop:
        complete = False
    if best_sched is None:
        best_sched = np.zeros(T, int)
    upper = max(best_val, open_max)
    return SearchResult(schedule=best_sched, value=best_val, upper_bound=upper, nodes=nodes,
                        seconds=time.perf_counter() - t0, complete=complete,
                        bound_seconds=t_bound, root_bound=root)


@dataclass(frozen=True)
class MixedSearch:
    """The randomised attack and the bound of the free schedule (module notes).

    Attributes
    ----------
    silent, worst : SearchResult
        The searches for ``A`` (every monitored channel silent) and ``B`` (no constraint).
    weights : ndarray (k,)
        The coin: ``1 - beta`` on the silent schedule and ``beta`` on the worst (one
        component, weight 1, when the worst is silent or ``B <= A``).
    components : ndarray (k, steps, dim)
        The deterministic schedules, monitor-shaped delivery means 0/1.
    value : float
        ``sum_i w_i J(v_i)`` by the searches' own arithmetic.
    upper_bound : float
        ``A_up + beta max(B_up - A_up, 0)`` from the searches' upper bounds: a bound on the
        randomised attack and on every schedule of means within the alarm budget.
    complete : bool
        Both searches finished.
    silent_schedule : ndarray (steps, dim)
        The worst silent deterministic schedule, monitor-shaped (all delivered when none was
        found).
    """

    silent: SearchResult
    worst: SearchResult
    weights: FloatArray
    components: FloatArray
    value: float
    upper_bound: float
    complete: bool
    silent_schedule: FloatArray


def mixed_attack(cost: CostModel, monitor: DeliveryMonitor, beta: float, *, tol: float,
                 max_nodes: int, time_limit: float | None) -> MixedSearch | None:
    """The randomised attack against ``monitor`` at alarm budget ``beta`` (module notes).

    ``None`` when the monitor has no automaton here.  ``time_limit`` applies to each of the
    two searches.
    """
    model = vertex_model(cost)
    autos = automata(model, monitor)
    if autos is None:
        return None
    silent = vertex_search(model, autos, tol=tol, max_nodes=max_nodes, time_limit=time_limit)
    worst = vertex_search(model, [], tol=tol, max_nodes=max_nodes, time_limit=time_limit)
    a_up, b_up = silent.upper_bound, worst.upper_bound
    if a_up == -math.inf:  # no deterministic schedule is silent: every one alarms
        upper = b_up if beta >= 1.0 else -math.inf
    else:
        upper = a_up + beta * max(b_up - a_up, 0.0)

    def shaped(s: SearchResult) -> FloatArray:
        z = model.p[np.asarray(s.schedule, dtype=int)]
        return z[:, :1] if monitor.shared else z

    if beta >= 1.0 or worst.value <= silent.value:
        comps = [shaped(worst if beta >= 1.0 else silent)]
        weights = [1.0]
        value = worst.value if beta >= 1.0 else silent.value
    else:
        comps = [shaped(silent), shaped(worst)]
        weights = [1.0 - beta, beta]
        value = (1.0 - beta) * silent.value + beta * worst.value
    return MixedSearch(silent=silent, worst=worst, weights=np.asarray(weights),
                       components=np.asarray(comps), value=float(value),
                       upper_bound=float(upper), complete=silent.complete and worst.complete,
                       silent_schedule=shaped(silent))
