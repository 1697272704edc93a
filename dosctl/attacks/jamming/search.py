r"""The budgeted jammer's search: exact closed-loop moments, their adjoint, bounds, the B&B.

The loop is the jump linear system of :mod:`dosctl.loop.moments`: with ``u_k = -K X_k`` and
delivery means ``p_k`` (``p_{k,i} = 0`` on a jammed transmission, the nominal ``mu_i``
otherwise) the second moment ``S_k = E[X_k X_k']`` follows

.. math::

    S_{k+1} = \mathcal{F}_{p_k}(S_k) = A S_k A' - A S_k (B P_k K)' - B P_k K S_k A'
              + B (E_k \circ K S_k K') B' + \Sigma_W,
    \qquad E[l_k] = \mathrm{tr}\big((Q + K' \mathrm{diag}(\psi \circ p_k) K) S_k\big),

(:func:`dosctl.expected_closed_loop_cost`), affine in ``S_k`` and multilinear in the entries
of ``p_k``.  For a fixed tail ``p_k, ..., p_{T-1}`` the cost-to-go is linear in the state,
``V_k(S) = tr(P_k S) + c_k``, with the adjoint recursion

.. math::

    P_k = \mathcal{G}_{p_k}(P_{k+1}) = Q + K' \mathrm{diag}(\psi \circ p_k) K + A' P A
          - A' P B P_k K - (B P_k K)' P A + K' ((B' P B) \circ E_k) K,
    \qquad c_k = c_{k+1} + \mathrm{tr}(P_{k+1} \Sigma_W),

``P = P_{k+1}``, ``P_T = 0``, ``c_T = 0``.  Both maps are monotone in the positive
semidefinite order (they are expectations of congruences).

**The bound** (:func:`bound_table`).  For every step ``k`` and remaining budget ``r`` (one
count per budget group) the table holds ``(\bar P_{k,r}, \bar c_{k,r})`` with
``tr(\bar P_{k,r} S) + \bar c_{k,r} >= V_k(S)`` for every ``S >= 0`` and every tail that jams
at most ``r``: at ``k = T`` it is ``(0, 0)``; at step ``k`` each admissible choice ``s`` gives
``\mathcal{G}_s(\bar P_{k+1, r - cost(s)})`` (monotonicity of ``\mathcal{G}_s`` carries the
bound through), and a common upper bound of several symmetric matrices in the semidefinite
order is built pairwise, ``P_1 + (P_2 - P_1)_+`` (the positive part through an eigenvalue
decomposition), the constants by their maximum.  One pass backwards over ``T`` steps and all
budgets, vectorised over the budgets.

**The search** (:func:`branch_and_bound`).  Depth-first over the steps, children (the
admissible choices of the step) in decreasing order of their bound; a node at step ``k`` with
exact second moment ``S_k`` (the forward recursion, exact), accumulated exact cost ``C`` and
remaining budget ``r`` is pruned when ``C + tr(\bar P_{k,r} S_k) + \bar c_{k,r}`` is within
the tolerance of the incumbent.  The incumbent starts from the best consecutive block
(:func:`best_blocks`).  The largest bound of every pruned or unexplored node is kept, so the
reported upper bound is valid also when a node or time limit stops the search.  The budget
of a sliding window (at most ``n`` in any ``w`` consecutive steps) is enforced on the path
(the last ``w - 1`` steps' counts); its bound takes ``r = min(n ceil(R / w), cap R)`` for the
``R`` remaining steps (disjoint blocks of ``w`` steps each hold at most ``n``).  A monitor's
alarm budget (:mod:`dosctl.attacks.jamming.alarm`) enters twice: each child's remaining budget
is capped by the most jams any completion within the alarm budget can still hold (the child
is dropped when none is left), and a *profile* (the most jams the first ``t`` steps of such a
schedule may hold, for every ``t``) is enforced on the path and kept by a second bound table,
whose bound the search takes where it is the lesser.

**Dominance.**  The cost-to-go of any tail is increasing in the state's second moment (the
maps are monotone), so a node is dropped when a node met earlier at the same step, with the
same remaining budget (the same last ``w - 1`` steps' counts under a window), had a second
moment above it in the semidefinite order and an accumulated cost at least its own: every
completion of the dropped node is matched by one of the earlier node, whose subtree is
already searched or bounded (not with a monitor, whose alarm depends on the whole prefix).

Over 500 lines for one reason: the moments, their adjoint, the bound table and the search
read the same :class:`LoopModel` and are one algorithm; the monitor's side is in
:mod:`dosctl.attacks.jamming.alarm`.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..._validate import FloatArray
from .alarm import AlarmChain, PrefixAlarm

__all__ = ["LoopModel", "SearchResult", "best_blocks", "bound_table", "branch_and_bound",
           "cluster_bound", "evaluate", "nominal_scale", "probes"]

IntArray = np.ndarray


@dataclass(frozen=True)
class LoopModel:
    """The closed loop as the jammer's search sees it (module notes).

    Attributes
    ----------
    A, B, K, Q, Sw : ndarray
        Plant, gain, state weight, noise covariance.
    S0 : ndarray (n, n)
        ``E[X_0 X_0']``.
    choices : ndarray (C, m) of int
        The jam masks of one step (``1`` = jammed); row 0 jams nothing.
    cost : ndarray (C, g) of int
        Transmissions each choice spends from each budget group.
    cap : ndarray (g,) of int
        Largest spend of one step per group.
    p, E, Bp, Qc : ndarray
        Per choice: delivery means ``(C, m)``, ``E[v v']`` ``(C, m, m)``, ``B diag(p) K`` and
        ``Q + K' diag(psi p) K`` ``(C, n, n)``.
    steps, count, window : int
        ``T``, the budget ``n`` and the window ``w`` (``w = T``: one budget for the run).
    """

    A: FloatArray
    B: FloatArray
    K: FloatArray
    Q: FloatArray
    Sw: FloatArray
    S0: FloatArray
    choices: IntArray
    cost: IntArray
    cap: IntArray
    p: FloatArray
    E: FloatArray
    Bp: FloatArray
    Qc: FloatArray
    steps: int
    count: int
    window: int

    @classmethod
    def build(cls, *, A: FloatArray, B: FloatArray, K: FloatArray, Q: FloatArray,
              psi: FloatArray, Sw: FloatArray, S0: FloatArray, mu: FloatArray, shared: bool,
              per_input: bool, steps: int, count: int, window: int | None) -> LoopModel:
        """The model of a plant, its gain and the budget (inputs checked by the caller)."""
        m = B.shape[1]
        jammable = [i for i in range(m) if mu[i] > 0.0]  # a lost channel is never jammed
        if shared:
            masks = [np.zeros(m, int)] + ([np.ones(m, int)] if jammable else [])
            cost = np.array([[int(s.any())] for s in masks])
        else:
            masks = []
            for bits in itertools.product((0, 1), repeat=len(jammable)):
                s = np.zeros(m, int)
                s[jammable] = bits
                masks.append(s)
            cost = (np.array(masks) if per_input else
                    np.array([[int(s.sum())] for s in masks]))
        choices = np.array(masks, dtype=int)
        p = mu[None, :] * (1 - choices)
        if shared:
            E = np.array([pi[0] * np.ones((m, m)) for pi in p])
        else:
            E = np.array([np.outer(pi, pi) + np.diag(pi * (1.0 - pi)) for pi in p])
        Bp = np.array([B @ (pi[:, None] * K) for pi in p])
        Qc = np.array([Q + K.T @ ((psi * pi)[:, None] * K) for pi in p])
        cap = cost.max(axis=0)
        return cls(A=A, B=B, K=K, Q=Q, Sw=Sw, S0=S0, choices=choices, cost=cost, cap=cap,
                   p=p, E=E, Bp=Bp, Qc=Qc, steps=steps, count=count,
                   window=steps if window is None else min(window, steps))

    # --------------------------------------------------------------------- one step
    def forward(self, S: FloatArray, c: int) -> tuple[FloatArray, float]:
        """``(S_{k+1}, E[l_k])`` from ``S_k`` under choice ``c`` (exact)."""
        K, A, B = self.K, self.A, self.B
        AS = A @ S
        X = AS @ self.Bp[c].T
        S1 = AS @ A.T - X - X.T + B @ (self.E[c] * (K @ S @ K.T)) @ B.T + self.Sw
        return 0.5 * (S1 + S1.T), float(np.sum(self.Qc[c] * S))

    def adjoint(self, P: FloatArray, c: int) -> FloatArray:
        """``G_c(P)`` (module notes), vectorised over leading axes of ``P``."""
        A, B, K = self.A, self.B, self.K
        PA = P @ A
        Y = np.swapaxes(PA, -1, -2) @ self.Bp[c]  # A' P B P_c K
        BPB = B.T @ P @ B
        G = (self.Qc[c] + A.T @ PA - Y - np.swapaxes(Y, -1, -2)
             + K.T @ (BPB * self.E[c]) @ K)
        return 0.5 * (G + np.swapaxes(G, -1, -2))

    def remaining(self, k: int, used: IntArray) -> IntArray:
        """The bound's budget index for the steps ``k..T-1`` after spending ``used``."""
        R = self.steps - k
        if self.window >= self.steps:
            return np.asarray(self.count - used, dtype=int)
        blocks = -(-R // self.window)  # the history does not enter this bound
        return np.asarray(np.minimum(self.count * blocks, self.cap * R), dtype=int)


def _positive_part(D: FloatArray) -> FloatArray:
    w, V = np.linalg.eigh(D)
    return (V * np.maximum(w, 0.0)[..., None, :]) @ np.swapaxes(V, -1, -2)


def probes(model: LoopModel, pairs: int) -> FloatArray:
    """Unit-trace directions at which the bound's pairs are kept apart (module notes).

    Two states: rank-one ``v v'`` at ``pairs`` evenly spaced angles; more: the identity and
    rank-one directions of a seeded generator (seed 0, deterministic).
    """
    n = model.A.shape[0]
    if n == 1 or pairs == 1:
        return np.eye(n)[None] / n
    if n == 2:
        th = np.pi * np.arange(pairs) / pairs
        v = np.stack([np.cos(th), np.sin(th)], axis=1)
    else:
        v = np.random.default_rng(0).normal(size=(pairs, n))
        v[0] = 1.0
        v /= np.linalg.norm(v, axis=1, keepdims=True)
    return np.einsum("li,lj->lij", v, v)


def nominal_scale(model: LoopModel) -> list[float]:
    """``tr S_k`` of the run without jamming, ``k = 0..T`` (the scale of the probes)."""
    scale, S = [], model.S0
    for _ in range(model.steps + 1):
        scale.append(max(float(np.trace(S)), 1e-300))
        S, _st = model.forward(S, 0)
    return scale


def bound_table(model: LoopModel, pairs: int = 8,
                profile: IntArray | None = None) -> tuple[list[FloatArray], list[FloatArray]]:
    """``(Pbar, cbar)``: per step ``k = 0..T`` arrays over the budget grid (module notes).

    With ``profile`` (one budget group, no window; ``profile[t]`` the most jams the first
    ``t`` steps may hold, :meth:`dosctl.attacks.jamming.alarm.AlarmChain.profile`) the budget
    index ``r`` means ``count - r`` used so far, and a jam at step ``k`` is admissible only
    while the count after it stays within ``profile[k + 1]``.

    ``Pbar[k]`` has shape ``(*R, L, n, n)`` and ``cbar[k]`` shape ``(*R, L)`` (``R_g`` one
    more than the largest budget index of group ``g``, ``L = pairs``): the bound is the
    largest of the ``L`` affine functions.  Each step makes ``C L`` candidates (a choice and a
    pair of the next step); candidate ``i`` joins the cluster of the probe direction ``l``
    (:func:`probes`, scaled by the nominal second moment's trace) where it comes closest to
    the best candidate, and a cluster keeps a common upper bound of its members (its best
    member at the probe, raised by the positive part of every other member's excess).  Every
    candidate is below its cluster's pair, so the bound is valid for any assignment; with one
    pair per step and budget it is the pairwise bound of the module notes.
    """
    T, n = model.steps, model.A.shape[0]
    g = model.cost.shape[1]
    if model.window >= T:
        rmax = np.full(g, model.count)
    else:
        rmax = np.minimum(model.count * (-(-T // model.window)), model.cap * T)
    rmax = np.minimum(rmax, model.cap * T)
    shape = tuple(int(r) + 1 for r in rmax)
    D = probes(model, pairs)
    L = D.shape[0]
    scale = nominal_scale(model)  # the probes are scaled to it
    P = np.zeros((*shape, L, n, n))
    c = np.zeros((*shape, L))
    Ps, cs = [P], [c]
    grid = np.indices(shape)  # (g, *shape)
    C = model.choices.shape[0]
    for k in range(T - 1, -1, -1):
        Pn, cn = Ps[0], cs[0]
        cw = cn + np.einsum("...ij,ji->...", Pn, model.Sw)
        candP: list[FloatArray] = []
        candc: list[FloatArray] = []
        for ci in range(C):
            cost = model.cost[ci]
            valid = np.all(grid >= cost.reshape((g,) + (1,) * g), axis=0)
            if profile is not None:
                valid &= model.count - grid[0] + cost[0] <= profile[k + 1]
            src = tuple(np.clip(grid[i] - cost[i], 0, None) for i in range(g))
            Pc = model.adjoint(Pn[src], ci)
            cc = cw[src]
            if ci:  # an unaffordable choice: a copy of no jamming (duplicates are harmless)
                Pc = np.where(valid[..., None, None, None], Pc, candP[0])
                cc = np.where(valid[..., None], cc, candc[0])
            candP.append(Pc)
            candc.append(cc)
        Pcand = np.concatenate(candP, axis=-3)  # (*R, C L, n, n)
        ccand = np.concatenate(candc, axis=-1)  # (*R, C L)
        newP, newc = cluster_bound(Pcand, ccand, D * scale[k])
        Ps.insert(0, newP)
        cs.insert(0, newc)
    return Ps, cs


def cluster_bound(Pcand: FloatArray, ccand: FloatArray, Dk: FloatArray,
                  valid: npt.NDArray[np.bool_] | None = None) -> tuple[FloatArray, FloatArray]:
    """``L`` affine pieces above every candidate ``tr(P_i S) + c_i`` (:func:`bound_table`).

    Candidate ``i`` joins the cluster of the probe direction ``l`` (``Dk``, shape
    ``(L, n, n)``) where it comes closest to the best candidate; a cluster keeps its best
    member at the probe, raised by the positive part of every other member's excess, and the
    largest constant.  Leading axes of ``Pcand`` ``(*R, M, n, n)`` and ``ccand`` ``(*R, M)``
    are batch axes.  ``valid`` (``(*R, M)``) leaves candidates out; where none is valid the
    pieces have constant ``-inf`` (no completion).
    """
    if valid is not None:
        ccand = np.where(valid, ccand, -np.inf)
    L = Dk.shape[0]
    with np.errstate(invalid="ignore"):
        val = np.einsum("...aij,lji->...al", Pcand, Dk) + ccand[..., None]  # (*R, M, L)
        best = val.max(axis=-2, keepdims=True)
        assign = np.argmax(np.where(np.isfinite(val), val - best, -np.inf), axis=-1)
    champ = np.argmax(val, axis=-2)  # (*R, L)
    newP = np.take_along_axis(Pcand, champ[..., None, None], axis=-3).copy()  # (*R, L, n, n)
    newc = np.take_along_axis(ccand, champ, axis=-1).copy()  # (*R, L)
    for i in range(Pcand.shape[-3]):
        mask = (assign[..., i][..., None] == np.arange(L)) & (champ != i)  # (*R, L)
        if valid is not None:
            mask &= valid[..., i][..., None]
        if not mask.any():
            continue
        # only the entries of the cluster the candidate joins (one of L per batch entry)
        at = np.nonzero(mask)
        Diff = np.broadcast_to(Pcand[..., i:i + 1, :, :], newP.shape)[at] - newP[at]
        newP[at] += _positive_part(0.5 * (Diff + np.swapaxes(Diff, -1, -2)))
        newc[at] = np.maximum(newc[at], np.broadcast_to(ccand[..., i:i + 1], newc.shape)[at])
    return newP, newc


def evaluate(model: LoopModel, schedule: IntArray) -> float:
    """The exact expected cost of a schedule of choice indices ``(T,)`` (forward recursion)."""
    S, total = model.S0, 0.0
    for c in schedule:
        S, stage = model.forward(S, int(c))
        total += stage
    return total


@dataclass
class SearchResult:
    """What :func:`branch_and_bound` and :func:`best_blocks` return."""

    schedule: IntArray
    value: float
    upper_bound: float
    nodes: int
    seconds: float
    complete: bool
    bound_seconds: float = 0.0
    root_bound: float = math.nan
    extra: dict[str, float] = field(default_factory=dict)


def _feasible_blocks(model: LoopModel) -> list[tuple[int, int, int]]:
    """``(choice, start, length)`` of every single consecutive block the budget admits."""
    T, n, w = model.steps, model.count, model.window
    out: list[tuple[int, int, int]] = []
    for ci in range(1, model.choices.shape[0]):
        per = int(model.cost[ci].max())
        # at most n in any w consecutive steps: a block of L steps spends per * min(L, w)
        Lmax = T if per * w <= n else n // per
        if w >= T:
            Lmax = n // per
        for L in range(1, min(Lmax, T) + 1):
            out.extend((ci, s, L) for s in range(T - L + 1))
    return out


def best_blocks(model: LoopModel,
                accept: Callable[[IntArray], bool] | None = None) -> tuple[SearchResult,
                                                                         list[tuple[float,
                                                                                    IntArray]]]:
    """The best single consecutive block (one choice repeated on steps ``s..s+L-1``), exact.

    Every admissible block (and no jamming) is evaluated exactly: a nominal prefix, the
    block, and the nominal tail by its adjoint.  With ``accept`` (the monitor's check) the
    best accepted block is returned.  Also returns every block as ``(value, schedule)``,
    best first.
    """
    t0 = time.perf_counter()
    T = model.steps
    # nominal prefix second moments and costs, nominal tail adjoints
    Spre, Cpre = [model.S0], [0.0]
    for _ in range(T):
        S, st = model.forward(Spre[-1], 0)
        Spre.append(S)
        Cpre.append(Cpre[-1] + st)
    Ptail = [np.zeros_like(model.S0)]
    ctail = [0.0]
    for _ in range(T):
        Ptail.insert(0, model.adjoint(Ptail[0], 0))
        ctail.insert(0, ctail[0] + float(np.sum(Ptail[1] * model.Sw)))
    found: list[tuple[float, IntArray]] = [(Cpre[T], np.zeros(T, int))]
    starts: dict[tuple[int, int], tuple[FloatArray, float]] = {}
    for ci, s, L in sorted(_feasible_blocks(model), key=lambda b: (b[0], b[1], b[2])):
        key = (ci, s)
        if L == 1 or key not in starts:
            S, acc = Spre[s], Cpre[s]
        else:
            S, acc = starts[key]
        S, st = model.forward(S, ci)
        acc += st
        starts[key] = (S, acc)
        end = s + L
        value = acc + float(np.sum(Ptail[end] * S)) + ctail[end]
        sched = np.zeros(T, int)
        sched[s:end] = ci
        found.append((value, sched))
    found.sort(key=lambda vs: -vs[0])
    best = found[0]
    if accept is not None:
        best = next((f for f in found if accept(f[1])), (math.nan, np.zeros(T, int)))
    seconds = time.perf_counter() - t0
    return SearchResult(schedule=best[1], value=best[0], upper_bound=best[0],
                        nodes=len(found), seconds=seconds, complete=True), found


class _Stop(Exception):
    pass


def branch_and_bound(
    model: LoopModel,
    *,
    tol: float,
    max_nodes: int,
    time_limit: float | None,
    incumbent: tuple[float, IntArray] | None = None,
    alarm: AlarmChain | PrefixAlarm | None = None,
    groups: IntArray | None = None,
    profile: IntArray | None = None,
    pairs: int = 8,
    memory: int = 32,
) -> SearchResult:
    """The certified worst schedule (module notes).

    Parameters
    ----------
    model : LoopModel
    tol : float
        Relative tolerance: a node is pruned when its bound is at most
        ``best + tol * max(1, |best|)``.
    max_nodes, time_limit
        Limits; when one stops the search the result is incomplete, its ``upper_bound`` still
        valid (the largest bound of the nodes left).
    incumbent : (value, schedule), optional
        A feasible schedule to start from.
    alarm : AlarmChain or PrefixAlarm, optional
        The monitor's alarm budget (:mod:`dosctl.attacks.jamming.alarm`): each child's
        remaining budget is capped by :meth:`~dosctl.attacks.jamming.alarm.AlarmChain.cap`
        (``None``: no completion keeps the budget, the child is dropped); at ``k = T`` the
        cap is the exact check of the schedule.
    groups : ndarray of int, optional
        The budget group of each monitored channel (with ``alarm``).
    profile : ndarray of int (T + 1,), optional
        The most jams the first ``t`` steps of a schedule that keeps the alarm budget may
        hold (:meth:`~dosctl.attacks.jamming.alarm.AlarmChain.profile`; one budget group, no
        window): a node beyond it is dropped, and a second bound table that keeps to it
        bounds every node (the search takes the lesser bound).
    pairs : int, optional
        Affine pieces of the bound per step and budget (:func:`bound_table`).
    memory : int, optional
        Nodes remembered per step and budget state for the dominance test (module notes).
    """
    t0 = time.perf_counter()
    Pbar, cbar = bound_table(model, pairs)
    if profile is not None:
        Ppro, cpro = bound_table(model, pairs, profile)
    t_bound = time.perf_counter() - t0
    T, g = model.steps, model.cost.shape[1]
    w, n = model.window, model.count
    C = model.choices.shape[0]
    best_val = -math.inf if incumbent is None else float(incumbent[0])
    best_sched = None if incumbent is None else np.array(incumbent[1], int)
    open_max = -math.inf  # the largest bound of a pruned or unexplored node
    nodes = 0
    path = np.zeros(T, int)
    spent = np.zeros((T, g), int)  # per step and group
    deadline = None if time_limit is None else t0 + time_limit

    def bound_at(k: int, S: FloatArray, r: IntArray) -> float:
        ri = tuple(int(v) for v in r)
        return float(np.max(np.einsum("lij,ji->l", Pbar[k][ri], S) + cbar[k][ri]))

    if alarm is not None:
        grp = np.zeros(1, int) if groups is None else np.asarray(groups, int)
        a0: Any = alarm.start()
        # the monitored channels a choice jams: the one shared channel, or each input
        jam_of = [np.array([int(model.choices[ci].any())]) if alarm.mu.size == 1
                  else model.choices[ci] for ci in range(C)]
    def profiled(k: int, S: FloatArray, used: IntArray) -> float:
        ri = (n - int(used[0]),)
        return float(np.max(np.einsum("lij,ji->l", Ppro[k][ri], S) + cpro[k][ri]))

    root_r = model.remaining(0, np.zeros(g, int))
    if alarm is not None:
        capped = alarm.cap(a0, 0, root_r, grp)
        root_r = root_r if capped is None else capped
    root = bound_at(0, model.S0, root_r)
    if profile is not None:
        root = min(root, profiled(0, model.S0, np.zeros(g, int)))

    def slack(value: float) -> float:
        return tol * max(1.0, abs(value))

    seen: dict[tuple[int, ...], list[tuple[FloatArray, float]]] = {}

    def dominated(k: int, S: FloatArray, acc: float, used: IntArray) -> bool:
        """Whether a node met before at this step and budget state dominates this one."""
        if alarm is not None or k == 0:
            return False
        state = used if w >= T else spent[max(0, k - w + 1):k].ravel()
        key = (k, *(int(v) for v in state))
        bucket = seen.setdefault(key, [])
        for S2, a2 in bucket:
            if a2 >= acc and float(np.linalg.eigvalsh(S2 - S)[0]) >= 0.0:
                return True
        bucket.append((S, acc))
        if len(bucket) > memory:
            bucket.pop(0)
        return False

    def dive(k: int, S: FloatArray, acc: float, used: IntArray, astate: Any) -> None:
        nonlocal best_val, best_sched, open_max, nodes
        if dominated(k, S, acc, used):
            return
        nodes += 1
        if nodes > max_nodes or (deadline is not None and time.perf_counter() > deadline):
            raise _Stop
        if k == T:  # with a monitor the cap at k = T checked the schedule exactly
            if acc > best_val:
                best_val, best_sched = acc, path.copy()
            return
        lo = max(0, k - w + 1)
        inwin = spent[lo:k].sum(axis=0)
        kids = []
        for ci in range(C):
            cost = model.cost[ci]
            if np.any(inwin + cost > n):
                continue
            S1, st = model.forward(S, ci)
            u1 = used + cost
            r1 = model.remaining(k + 1, u1)
            a1: Any = None
            if alarm is not None:
                a1 = alarm.step(astate, k, jam_of[ci])
                capped = alarm.cap(a1, k + 1, r1, grp)
                if capped is None:  # no completion keeps the alarm budget
                    continue
                r1 = capped
            b1 = bound_at(k + 1, S1, r1)
            if profile is not None:
                if int(u1[0]) > profile[k + 1]:  # no completion keeps the alarm budget
                    continue
                b1 = min(b1, profiled(k + 1, S1, u1))
            kids.append((acc + st + b1, ci, S1, acc + st, u1, a1))
        kids.sort(key=lambda t: -t[0])
        for i, (b, ci, S1, acc1, u1, a1) in enumerate(kids):
            if b <= best_val + slack(best_val):
                open_max = max(open_max, b)
                continue
            path[k] = ci
            spent[k] = model.cost[ci]
            try:
                dive(k + 1, S1, acc1, u1, a1)
            except _Stop:
                for b2, *_ in kids[i:]:
                    open_max = max(open_max, b2)
                raise
        spent[k] = 0

    complete = True
    try:
        dive(0, model.S0, 0.0, np.zeros(g, int), None if alarm is None else a0)
    except _Stop:
        complete = False
    if best_sched is None:
        best_sched, best_val = np.zeros(T, int), math.nan
    upper = max(best_val, open_max) if math.isfinite(best_val) else open_max
    return SearchResult(schedule=best_sched, value=best_val, upper_bound=upper, nodes=nodes,
                        seconds=time.perf_counter() - t0, complete=complete,
                        bound_seconds=t_bound, root_bound=root)
