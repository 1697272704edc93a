r"""The branch and bound of the Markov attacker over boxes of chains (``(q, s)`` per link).

Best first over boxes of :class:`~dosctl.attacks.markov.space.ChainSpace`: the box of the
largest upper bound (the smaller of the monotone recursion on the factors' upper ends,
:meth:`~dosctl.attacks.markov.space.MarkovLoop.cost`, and the normalised backward bound,
:meth:`~dosctl.attacks.markov.space.MarkovLoop.normalised_bound`, and on small boxes the
second-order one) is split in two along its widest coordinate (relative to the root box), a batch at
a time; every child's representative point (:func:`~dosctl.attacks.markov.space.box_points`)
is evaluated exactly and, when it meets the constraint, is a candidate incumbent.  A child is
dropped when

* no point of it has ``p, r <= 1`` (it lies beyond the cut ``s max(q, 1 - q) = 1``);
* with an alarm budget ``beta``: a lower bound of the alarm probability over the box exceeds
  ``beta``: no point of it meets the budget.  The bound is the larger of the alarm at its
  point minus the largest fall over the box (:func:`~dosctl.attacks.markov.space.alarm_slope`)
  and the monitor's programme run with the chain factors' ends
  (:class:`~dosctl.attacks.markov.alarm_box.AlarmBox`, where the monitor is an automaton);
* its upper bound is within the tolerance of the incumbent (the bound is kept: the reported
  upper bound is the largest of the incumbent and every such bound, so it stays valid when a
  node or time limit stops the search).

Before the first box, the best feasible start of each ``s`` among the starts is improved by a
coordinate search (9 moves per coordinate, the step halved when none improves), and the best
of them is the first incumbent: under an alarm budget the worst chain often sits on the
budget's boundary between starts (a sticky link at the mean where the alarm meets the budget),
where best-first boxes reach it late.

The search is complete when no box is left above ``best + tol |best|``; the bound then
certifies the incumbent within the tolerance.  The bounds converge as the boxes shrink
(first order in the width: the factors' ranges are), so every box is eventually decided.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..._validate import FloatArray
from .alarm_box import AlarmBox
from .space import MarkovLoop, alarm_slope, box_factors, box_points, joint, within_cut

__all__ = ["SearchResult", "branch_and_bound"]

#: Relative rounding allowance added to every bound (the recursion's floating point).
ROUNDING = 1e-12
#: The incumbent's coordinate search stops at this step, relative to the root box, or after
#: this many rounds.
POLISH_STEP = 1e-2
POLISH_ROUNDS = 200
#: An incumbent's alarm by the monitor's programme on boxes (:class:`AlarmBox`, exact at a point
#: up to rounding) decides whether it meets the budget, except within this of the budget, where
#: the monitor's own exact probability (the one the result reports) decides.
INCUMBENT_MARGIN = 1e-9


@dataclass
class SearchResult:
    """What :func:`branch_and_bound` returns.

    Attributes
    ----------
    point : ndarray (2 links,) or None
        The best feasible point ``(q, s)`` found (``None``: none meets the constraint).
    value : float
        Its exact cost (``-inf`` when none).
    upper_bound : float
        A valid upper bound of the cost over the feasible chains of the root box.
    nodes : int
        Boxes evaluated.
    seconds : float
        Time of the search.
    complete : bool
        Whether every box was decided (``False``: stopped by a limit).
    least_alarm : float
        The smallest alarm probability met at an evaluated point (``nan`` without a budget).
    """

    point: FloatArray | None
    value: float
    upper_bound: float
    nodes: int
    seconds: float
    complete: bool
    least_alarm: float = math.nan


def branch_and_bound(
    loop: MarkovLoop,
    lo: FloatArray,
    hi: FloatArray,
    links: int,
    *,
    tol: float,
    max_nodes: int,
    time_limit: float | None,
    alarm: Callable[[FloatArray], float] | None = None,
    alarm_box: AlarmBox | None = None,
    budget: float = math.inf,
    starts: FloatArray | None = None,
    batch: int = 16,
) -> SearchResult:
    """The worst chain of the box ``[lo, hi]`` (module notes).

    Parameters
    ----------
    loop : MarkovLoop
        The closed loop (cost and bounds).
    lo, hi : ndarray (2 links,)
        The root box of ``(q_0.., s_0..)``.
    links : int
        Number of links.
    tol : float
        Relative tolerance: a box is dropped when its bound is at most ``best + tol |best|``.
    max_nodes, time_limit
        Limits of the search (boxes evaluated, seconds).
    alarm : callable, optional
        ``alarm(point)``: the monitor's exact alarm probability of the chain at a point.
    alarm_box : AlarmBox, optional
        The monitor's alarm over boxes (:class:`~dosctl.attacks.markov.alarm_box.AlarmBox`),
        with ``alarm``: its lower bound drops boxes and its value at points decides the
        incumbents (``alarm`` where that value is within :data:`INCUMBENT_MARGIN` of the
        budget).
    budget : float, optional
        The alarm budget ``beta`` (with ``alarm``).
    starts : ndarray (k, 2 links), optional
        Feasible points (``p, r <= 1``) tried first as incumbents.
    batch : int, optional
        Boxes split per round.
    """
    t0 = time.perf_counter()
    deadline = None if time_limit is None else t0 + time_limit
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    best_val, best_pt = -math.inf, None
    least = math.inf
    nodes = 0
    kept = -math.inf  # the largest bound of a box dropped by the incumbent

    def slack(v: float) -> float:
        return tol * abs(v) if math.isfinite(v) else 0.0

    def first_feasible(points: FloatArray, values: FloatArray, floor: float,
                       alarms: FloatArray | None = None) -> int | None:
        """The best of ``points`` above ``floor`` that meets the constraint (its index).

        ``alarms``: the points' alarm probabilities when the caller has them (the
        programme's with ``alarm_box``, else the monitor's).
        """
        nonlocal least
        if alarms is None and alarm is not None and alarm_box is not None:
            alarms = alarm_box.at(points)
        for j in np.argsort(-values):
            if values[j] <= floor:
                return None
            if alarm is not None:
                a = float(alarms[j]) if alarms is not None else alarm(points[j])
                least = min(least, a)
                if not _meets(a, points[j], alarm_box is not None):
                    continue
            return int(j)
        return None

    def _meets(a: float, point: FloatArray, programme: bool) -> bool:
        """Whether a point's alarm probability ``a`` meets the budget.

        The programme's value (``programme``) decides unless it is within
        :data:`INCUMBENT_MARGIN` of the budget; there the monitor's own exact probability does.
        """
        if not programme or a > budget + INCUMBENT_MARGIN:
            return a <= budget
        assert alarm is not None
        return a <= budget - INCUMBENT_MARGIN or alarm(point) <= budget

    def polish(pt: FloatArray, val: float) -> tuple[FloatArray, float]:
        """Coordinate search from a feasible point: 9 moves a coordinate, halving the step."""
        nonlocal nodes
        step = (hi - lo) / 8.0
        for _ in range(POLISH_ROUNDS):
            if not np.max(step) > POLISH_STEP * np.max(hi - lo):
                break
            before = val
            for j in range(lo.size):
                if step[j] <= 0.0:
                    continue
                cand = np.repeat(pt[None], 9, axis=0)
                cand[:, j] = np.clip(pt[j] + step[j] * np.arange(-4, 5), lo[j], hi[j])
                cand = cand[within_cut(cand, links)]
                if not cand.shape[0]:
                    continue
                vals = loop.point_cost(cand, links)
                nodes += cand.shape[0]
                k = first_feasible(cand, vals, val + ROUNDING * abs(val))
                if k is not None:
                    pt, val = cand[k].copy(), float(vals[k])
            if not val > before:
                step = step / 2.0
        return pt, val

    if starts is not None and len(starts):
        # the best feasible start of each ``s`` of the starts, each polished
        st = np.asarray(starts, dtype=float).reshape(-1, lo.size)
        values = loop.point_cost(st, links)
        nodes += st.shape[0]
        _, group = np.unique(st[:, links:], axis=0, return_inverse=True)
        for g in range(int(group.max()) + 1):
            sel = np.flatnonzero(group.ravel() == g)
            k = first_feasible(st[sel], values[sel], -math.inf)
            if k is not None:
                pt, val = polish(st[sel[k]].copy(), float(values[sel[k]]))
                if val > best_val:
                    best_val, best_pt = val, pt

    # the root box
    heap: list[tuple[float, int, FloatArray, FloatArray, FloatArray]] = []
    counter = 0

    def evaluate(blo: FloatArray, bhi: FloatArray) -> None:
        """Bound, point, value and feasibility of a batch of boxes; push the live ones."""
        nonlocal counter, kept, least
        pts, ok = box_points(blo, bhi, links)
        if not ok.any():
            return
        blo, bhi, pts = blo[ok], bhi[ok], pts[ok]
        b = blo.shape[0]
        both = loop.cost(*_stack(blo, bhi, pts, links))
        val = both[b:]
        ub = np.minimum(both[:b], loop.normalised_bound(*joint(*box_factors(blo, bhi, links,
                                                                            False))))
        grad = np.zeros_like(blo)
        rem = ub - val
        small = _variation(blo, bhi, links, loop.steps).sum(axis=1) * loop.steps < 1.0
        if small.any():  # where the second-order bound can be the tighter one
            second, grad[small], rem[small] = loop.second_order_bound(blo[small], bhi[small],
                                                                      links)
            ub[small] = np.minimum(ub[small], second)
        ub = ub + ROUNDING * np.abs(ub)
        score = _split_scores(blo, bhi, links, loop.steps, grad, rem)
        live = np.ones(b, dtype=bool)
        if alarm is not None:
            fall = alarm_slope(blo, bhi, pts, links, loop.steps)
            idx = np.flatnonzero(ub > best_val + slack(best_val))
            if idx.size:
                if alarm_box is None:
                    a_pts = np.array([alarm(pts[j]) for j in idx])
                    lower = a_pts - fall[idx]
                else:
                    box_lb, a_pts = alarm_box.with_points(blo[idx], bhi[idx], pts[idx])
                    lower = np.maximum(a_pts - fall[idx], box_lb)
                least = min(least, float(a_pts.min()))
                # no point of the box meets the budget (allowing for the rounding)
                live[idx[lower > budget + ROUNDING]] = False
                k = first_feasible(pts[idx], val[idx], best_val, a_pts)
                if k is not None:
                    _set_best(float(val[idx[k]]), pts[idx[k]])
        else:
            top = int(np.argmax(val))
            if val[top] > best_val:
                _set_best(float(val[top]), pts[top])
        for i in np.flatnonzero(live):
            if ub[i] <= best_val + slack(best_val):
                kept = max(kept, float(ub[i]))
                continue
            counter += 1
            heapq.heappush(heap, (-float(ub[i]), counter, blo[i], bhi[i], score[i]))

    def _set_best(v: float, pt: FloatArray) -> None:
        nonlocal best_val, best_pt
        best_val, best_pt = v, pt.copy()

    evaluate(lo[None], hi[None])
    nodes += 1
    complete = True
    while heap:
        if -heap[0][0] <= best_val + slack(best_val):
            break
        if nodes >= max_nodes or (deadline is not None and time.perf_counter() > deadline):
            complete = False
            break
        take: list[tuple[float, int, FloatArray, FloatArray, FloatArray]] = []
        while heap and len(take) < batch and -heap[0][0] > best_val + slack(best_val):
            take.append(heapq.heappop(heap))
        clo, chi = [], []
        for negub, _, blo, bhi, sc in take:
            if not np.any(bhi > blo):  # a point: its bound is its value, already met
                kept = max(kept, -negub)
                continue
            i = int(np.argmax(np.where(bhi > blo, sc, -1.0)))
            mid = 0.5 * (blo[i] + bhi[i])
            left_hi, right_lo = bhi.copy(), blo.copy()
            left_hi[i], right_lo[i] = mid, mid
            clo += [blo, right_lo]
            chi += [left_hi, bhi]
        if clo:
            evaluate(np.array(clo), np.array(chi))
            nodes += len(clo)
    for negub, *_ in heap:
        kept = max(kept, -negub)
    upper = max(best_val, kept)
    return SearchResult(point=best_pt, value=best_val, upper_bound=upper, nodes=nodes,
                        seconds=time.perf_counter() - t0, complete=complete,
                        least_alarm=least if alarm is not None else math.nan)


def _split_scores(lo: FloatArray, hi: FloatArray, links: int, steps: int, grad: FloatArray,
                  rem: FloatArray) -> FloatArray:
    """How much each coordinate of a box adds to its bound's excess (the split goes there).

    The linear term ``|d_j J| h_j`` and the coordinate's share of the remainder, in
    proportion to its part of the factors' first variation (:func:`_variation`).
    """
    h = 0.5 * (hi - lo)
    var = _variation(lo, hi, links, steps)
    share = var / np.maximum(var.sum(axis=1, keepdims=True), 1e-300)
    return np.asarray(np.abs(grad) * h + np.maximum(rem, 0.0)[:, None] * share)


def _variation(lo: FloatArray, hi: FloatArray, links: int, steps: int) -> FloatArray:
    """Per coordinate, the largest first variation of a step's factors over the box.

    ``h_s`` for ``s``; for ``q``, ``s h_q`` in each transition and ``h_q`` in the initial law,
    which is one factor of the run's ``T``: ``(s + 1 / T) h_q`` per step.  On a sticky chain
    (small ``s``) the initial law is what ``q`` moves (the coin at the start), and a box wide
    in ``q`` is then split there.
    """
    L = links
    h = 0.5 * (hi - lo)
    return np.concatenate([(hi[:, L:] + 1.0 / steps) * h[:, :L], h[:, L:]], axis=1)


def _stack(blo: FloatArray, bhi: FloatArray, pts: FloatArray,
           links: int) -> tuple[FloatArray, FloatArray]:
    """Weights of the boxes' upper factors followed by the points' exact chains."""
    wu, Pu = joint(*box_factors(blo, bhi, links, True))
    wp, Pp = joint(*box_factors(pts, pts, links, True))
    return np.concatenate([wu, wp]), np.concatenate([Pu, Pp])
