"""Local refinement of a feasible point under the alarm budget (never infeasible, never worse).

Coordinate ascent over one channel mean at a time, with the ends of each feasible run located
by multisection on the exact alarm probability (:func:`coordinate_step`, :func:`section`),
and, with independent channels, SLSQP along the binding constraint (:func:`along_boundary`);
:func:`refine` alternates the two. Notes in :mod:`dosctl.attacks.detection_aware`
("Refinement").
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from ..._validate import FloatArray
from .horizon import AlarmBudgetProblem
from .polynomial import ChannelAlarm, log_survival

__all__ = [
    "BISECTION_TOL",
    "along_boundary",
    "coordinate_ascent",
    "coordinate_step",
    "quad_max_on",
    "refine",
    "section",
]

#: Width of the bracket at which the bisection on the binding constraint stops.
BISECTION_TOL = 1e-12

_MAX_SWEEPS = 50
_SWEEP_RTOL = 1e-9
_SECTION_POINTS = 65
_BOUNDARY_ROUNDS = 5


def quad_max_on(h: float, c: float, lo: float, hi: float) -> float:
    """Maximiser of ``h a^2 + c a`` on ``[lo, hi]`` (ties: the smaller point)."""
    cands = [lo, hi]
    if h < 0.0:
        s = -c / (2.0 * h)
        if lo < s < hi:
            cands.append(s)
    vals = [h * a * a + c * a for a in cands]
    best = max(vals)
    return min(a for a, v in zip(cands, vals, strict=True) if v == best)


def section(
    prob: AlarmBudgetProblem,
    ch: ChannelAlarm,
    other_ls: float,
    limit: float,
    a_in: float,
    a_out: float,
) -> float:
    """Feasible end of the bracket ``[a_in (feasible), a_out (infeasible)]``.

    Multisection (``_SECTION_POINTS`` points per pass, the bisection of the module notes
    done many points at a time): the bracket is replaced by the first infeasible point
    and its feasible predecessor, so the invariant holds whatever the shape of the alarm
    probability between the ends.
    """
    while abs(a_out - a_in) > BISECTION_TOL:
        t = np.linspace(a_in, a_out, _SECTION_POINTS)
        ok = prob.feasible(other_ls + log_survival(ch.alarm_many(t)), limit)
        ok[0], ok[-1] = True, False
        j = int(np.argmin(ok))  # first infeasible point
        new_in, new_out = float(t[j - 1]), float(t[j])
        if (new_in, new_out) == (a_in, a_out):
            break
        a_in, a_out = new_in, new_out
    return a_in


def coordinate_step(
    prob: AlarmBudgetProblem, alpha: FloatArray, i: int, limit: float
) -> FloatArray:
    """Best feasible value of ``alpha_i`` with the other means fixed."""
    ch = prob.channels[i]
    other_ls = prob.other_log_survival(alpha, i)
    # 1-D quadratic in alpha_i: h a^2 + c a (+ const)
    h = float(prob.H[i, i])
    c = float(prob.c[i] + 2.0 * sum(prob.H[i, j] * alpha[j] for j in range(prob.dim) if j != i))

    def q(a: float) -> float:
        return h * a * a + c * a

    g = ch.grid
    feas = prob.feasible(other_ls + log_survival(ch.alarm), limit)
    best_a = float(alpha[i])
    best_v = q(best_a)
    # runs of feasible grid points
    idx = np.flatnonzero(feas)
    if idx.size == 0:
        return alpha
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        lo, hi = float(g[s]), float(g[e])
        a = quad_max_on(h, c, lo, hi)
        if q(a) > best_v:
            best_a, best_v = a, q(a)
        # extend each end towards its infeasible neighbour when that could pay
        if s > 0:
            gap_lo = float(g[s - 1])
            if q(quad_max_on(h, c, gap_lo, lo)) > best_v:
                end = section(prob, ch, other_ls, limit, lo, gap_lo)
                a = quad_max_on(h, c, end, lo)
                if q(a) > best_v:
                    best_a, best_v = a, q(a)
        if e < g.size - 1:
            gap_hi = float(g[e + 1])
            if q(quad_max_on(h, c, hi, gap_hi)) > best_v:
                end = section(prob, ch, other_ls, limit, hi, gap_hi)
                a = quad_max_on(h, c, hi, end)
                if q(a) > best_v:
                    best_a, best_v = a, q(a)
    if best_a == float(alpha[i]):
        return alpha
    # the interior of a run is feasible on the grid; confirm the new point itself
    cand = alpha.copy()
    cand[i] = best_a
    if prob.feasible(other_ls + log_survival(ch.alarm_at(best_a)), limit):
        return cand
    return alpha


def coordinate_ascent(prob: AlarmBudgetProblem, alpha: FloatArray, limit: float) -> FloatArray:
    """Sweeps of :func:`coordinate_step` until a sweep gains less than ``_SWEEP_RTOL``.

    Every accepted step raises the cost; the stopping rule only ends the slow zig-zag
    along a curved boundary, which :func:`along_boundary` then takes over.
    """
    cur = alpha.copy()
    cur_v = prob.cost(cur)
    for _ in range(_MAX_SWEEPS):
        start_v = cur_v
        for i in range(prob.dim):
            new = coordinate_step(prob, cur, i, limit)
            new_v = prob.cost(new)
            if new_v > cur_v:
                cur, cur_v = new, new_v
        if prob.dim == 1 or cur_v - start_v <= _SWEEP_RTOL * max(1.0, abs(cur_v)):
            break
    return cur


def along_boundary(prob: AlarmBudgetProblem, alpha: FloatArray, limit: float) -> FloatArray:
    r"""Move a feasible ``alpha`` along the binding constraint (independent channels).

    Coordinate ascent stops on a curved constraint boundary where only a joint move of
    the means helps.  From there SLSQP solves the smooth local problem
    :math:`\max J(\alpha)` subject to :math:`\sum_i \log(1 - P_i(\alpha_i)) \ge
    \log(1 - \text{limit})` and the box (the box only when ``limit = 1``), with exact
    gradients of ``J`` and of the per-channel alarm polynomials.  Its answer
    may violate the constraint by rounding, so the point taken is the last feasible point
    of the segment from ``alpha`` to it (multisection, as for one channel), and only if
    it improves the cost.
    """
    target = float(np.log1p(-limit)) if limit < 1.0 else -np.inf
    d = prob.dim

    def ls_vec(a: FloatArray) -> FloatArray:
        return np.array(
            [
                float(np.log1p(-min(ch.alarm_at(float(ai)), 1.0 - 1e-16)))
                for ch, ai in zip(prob.channels, a, strict=True)
            ]
        )

    def cons(a: FloatArray) -> float:
        return float(np.sum(ls_vec(np.clip(a, 0.0, 1.0))) - target)

    def cons_jac(a: FloatArray) -> FloatArray:
        a = np.clip(a, 0.0, 1.0)
        out = np.empty(d)
        for i, ch in enumerate(prob.channels):
            ai = np.array([a[i]])
            p = min(float(ch.poly(ai)[0]), 1.0 - 1e-16)
            out[i] = -float(ch.poly.derivative(ai)[0]) / (1.0 - p)
        return out

    def obj(a: FloatArray) -> tuple[float, FloatArray]:
        return -prob.cost(a), -(2.0 * prob.H @ a + prob.c)

    res = minimize(
        obj,
        alpha,
        jac=True,
        method="SLSQP",
        bounds=[(0.0, 1.0)] * d,
        constraints=(
            [{"type": "ineq", "fun": cons, "jac": cons_jac}] if np.isfinite(target) else []
        ),
        options={"ftol": 1e-15, "maxiter": 200},
    )
    end_pt = np.clip(np.asarray(res.x, dtype=float), 0.0, 1.0)
    if not np.all(np.isfinite(end_pt)) or prob.cost(end_pt) <= prob.cost(alpha):
        return alpha
    # last feasible point of the segment alpha -> end_pt
    t_in, t_out = 0.0, 1.0
    if prob.feasible(float(np.sum(prob.log_survival_at(end_pt))), limit):
        t_in = 1.0
    while t_out - t_in > BISECTION_TOL and t_in < 1.0:
        t = np.linspace(t_in, t_out, _SECTION_POINTS)
        pts = alpha[None, :] + t[:, None] * (end_pt - alpha)[None, :]
        ls = np.zeros(t.size)
        for i, ch in enumerate(prob.channels):
            ls = ls + log_survival(ch.alarm_many(pts[:, i]))
        ok = prob.feasible(ls, limit)
        ok[0], ok[-1] = True, False
        j = int(np.argmin(ok))
        if (float(t[j - 1]), float(t[j])) == (t_in, t_out):
            break
        t_in, t_out = float(t[j - 1]), float(t[j])
    cand = alpha + t_in * (end_pt - alpha)
    if t_in > 0.0 and prob.feasible(float(np.sum(prob.log_survival_at(cand))), limit):
        if prob.cost(cand) > prob.cost(alpha):
            return cand
    return alpha


def refine(prob: AlarmBudgetProblem, alpha: FloatArray, limit: float) -> FloatArray:
    """Local refinement of a feasible ``alpha`` (module notes, "Refinement")."""
    cur = coordinate_ascent(prob, alpha, limit)
    if prob.dim > 1:
        for _ in range(_BOUNDARY_ROUNDS):
            new = coordinate_ascent(prob, along_boundary(prob, cur, limit), limit)
            if not prob.cost(new) > prob.cost(cur):
                break
            cur = new
    return cur


# ------------------------------------------------------------------ solve
