r"""The free schedule: local optimisation of all ``steps x dim`` delivery means.

.. math::

    \max_{z \in [0, 1]^{T \times d}} J(z) \quad\text{s.t.}\quad \beta - P(z) \ge 0,

by SLSQP (:func:`scipy.optimize.minimize`) with the exact cost and its adjoint gradient
(:meth:`~dosctl.attacks.budget.cost.CostModel.value_and_gradient`) and the monitor's exact
alarm probability ``P = 1 - prod_i (1 - P_i(z_i))``, whose gradient is taken by forward
differences of each channel's own exact propagation (``T`` calls per channel).  Starts: the
best structured schedules and a few seeded perturbations of the best one.  Every answer goes
through :func:`~dosctl.attacks.budget.structured.accept_segment` from the best structured
schedule (accepted by the monitor), so the schedule returned never breaks the budget and its
value is never below that start.  An answer beyond the budget is first brought back by exact
coordinate moves (:func:`coordinate_restore`), and a run stopped there restarts from the
point it was brought back to; the best answer gets an exact coordinate ascent
(:func:`coordinate_polish`).  The problem is nonconvex: the result is ``"local"``.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import minimize

from ..._validate import FloatArray
from .alarm import AlarmModel
from .cost import CostModel
from .structured import FamilyResult, accept_segment

__all__ = ["FD_STEP", "coordinate_polish", "coordinate_restore", "search_schedule"]

#: Forward-difference step of the alarm gradient.
FD_STEP = 1e-7


class _Alarm:
    """``P(z)`` and its finite-difference gradient, cached at the last point."""

    def __init__(self, alarm: AlarmModel, steps: int) -> None:
        self.alarm, self.steps = alarm, steps
        self._key: bytes | None = None
        self._val: tuple[float, FloatArray] = (0.0, np.zeros(0))

    def _surv(self, i: int, p: FloatArray) -> float:
        v = self.alarm.channel(i, p)
        assert v is not None
        return 1.0 - v

    def __call__(self, x: FloatArray) -> tuple[float, FloatArray]:
        key = x.tobytes()
        if key == self._key:
            return self._val
        z = x.reshape(self.steps, -1)
        dim = z.shape[1]
        S = np.array([self._surv(i, z[:, i]) for i in range(dim)])
        grad = np.zeros_like(z)
        for i in range(dim):
            others = float(np.prod(np.delete(S, i)))
            for k in range(self.steps):
                p = z[:, i].copy()
                step = FD_STEP if p[k] + FD_STEP <= 1.0 else -FD_STEP
                p[k] += step
                grad[k, i] = -(self._surv(i, p) - S[i]) / step * others
        self._key = key
        self._val = (1.0 - float(np.prod(S)), np.asarray(grad.ravel(), dtype=float))
        return self._val


def coordinate_polish(
    cost: CostModel, alarm: AlarmModel, budget: float, z: FloatArray, sweeps: int
) -> FloatArray:
    """Exact coordinate ascent from an accepted schedule ``z`` (steps, dim).

    Both the cost and the alarm probability are affine in any one mean ``z[k, i]`` (the cost:
    ``S_{k+1}`` and ``E[l_k]`` are affine in ``p_k``, module notes of
    :mod:`~dosctl.attacks.budget.cost`; the alarm: the probability of any event is affine in
    one Bernoulli parameter).  So the best value of one coordinate, the others fixed, is an end
    of its feasible interval, found from the values at 0 and 1 (two propagations of its
    channel, two costs).  Sweeps stop when no coordinate improves.  The result is re-checked
    by the monitor; if rounding made it break the budget, ``z`` is returned.
    """
    T, dim = z.shape
    cur = z.copy()
    surv = np.array([1.0 - float(alarm.channel(i, cur[:, i]) or 0.0) for i in range(dim)])
    J = cost.cost(cost.table(cur))
    floor = 1.0 - budget + 1e-13  # survival needed (with a rounding margin)
    for _ in range(sweeps):
        gained = False
        for k in range(T):
            for i in range(dim):
                s0, s1, J0, J1 = _coordinate_ends(cost, alarm, cur, surv, k, i)
                lo, hi = 0.0, 1.0
                if s1 > 0:
                    lo = max(lo, (floor - s0) / s1)
                elif s1 < 0:
                    hi = min(hi, (floor - s0) / s1)
                elif s0 < floor:
                    continue
                if lo > hi:
                    continue
                p_new = hi if J1 > J0 else lo
                J_new = J0 + (J1 - J0) * p_new
                if J_new > J + 1e-12 * max(1.0, abs(J)):
                    cur[k, i] = p_new
                    surv[i] = 1.0 - float(alarm.channel(i, cur[:, i]) or 0.0)
                    J = J_new
                    gained = True
        if not gained:
            break
    return cur if alarm.value(cur) <= budget else z


def _coordinate_ends(
    cost: CostModel, alarm: AlarmModel, cur: FloatArray, surv: FloatArray, k: int, i: int
) -> tuple[float, float, float, float]:
    """Survival ``s0 + s1 p`` and cost ``J0 + (J1 - J0) p`` of coordinate ``(k, i)``."""
    others = float(np.prod(np.delete(surv, i)))
    ends = []
    for v in (0.0, 1.0):
        p = cur[:, i].copy()
        p[k] = v
        ends.append(1.0 - float(alarm.channel(i, p) or 0.0))
    tab = np.repeat(cur[None], 2, axis=0)
    tab[0, k, i], tab[1, k, i] = 0.0, 1.0
    J0, J1 = cost.costs(cost.table(tab))
    return others * ends[0], others * (ends[1] - ends[0]), float(J0), float(J1)


def coordinate_restore(
    cost: CostModel, alarm: AlarmModel, budget: float, z: FloatArray, moves: int
) -> FloatArray | None:
    """Bring a schedule beyond the budget back inside it, one exact coordinate move at a time.

    Each move is the one-coordinate change (cost and alarm affine in it,
    :func:`coordinate_polish`) that reaches the budget at the least cost; when no single
    coordinate can, the one with the best survival gain per unit of cost lost goes to its end.
    Keeps the structure of an optimiser's answer better than a segment back to the start.
    Returns ``None`` when ``moves`` moves do not suffice.
    """
    T, dim = z.shape
    cur = z.copy()
    floor = 1.0 - budget + 1e-13
    for _ in range(moves):
        surv = np.array([1.0 - float(alarm.channel(i, cur[:, i]) or 0.0) for i in range(dim)])
        if float(np.prod(surv)) >= floor:
            return cur if alarm.value(cur) <= budget else None
        best_reach: tuple[float, int, int, float] | None = None
        best_step: tuple[float, int, int, float] | None = None
        for k in range(T):
            for i in range(dim):
                s0, s1, J0, J1 = _coordinate_ends(cost, alarm, cur, surv, k, i)
                pc = cur[k, i]
                if s1 == 0.0:
                    continue
                Jc = J0 + (J1 - J0) * pc
                target = (floor - s0) / s1
                if 0.0 <= target <= 1.0:
                    loss = Jc - (J0 + (J1 - J0) * target)
                    if best_reach is None or loss < best_reach[0]:
                        best_reach = (loss, k, i, target)
                end = 1.0 if s1 > 0 else 0.0
                gain = (s0 + s1 * end) - (s0 + s1 * pc)
                if gain > 0:
                    loss = Jc - (J0 + (J1 - J0) * end)
                    ratio = max(loss, 0.0) / gain
                    if best_step is None or ratio < best_step[0]:
                        best_step = (ratio, k, i, end)
        pick = best_reach if best_reach is not None else best_step
        if pick is None:
            return None
        _, k, i, v = pick
        cur[k, i] = min(1.0, max(0.0, v))
    return None


def search_schedule(
    cost: CostModel,
    alarm: AlarmModel,
    budget: float,
    starts: list[FloatArray],
    *,
    random_starts: int,
    seed: int,
    maxiter: int,
    rounds: int = 3,
    polish_sweeps: int = 10,
    restore_moves: int = 10,
) -> FamilyResult:
    """SLSQP from each start; the best schedule the monitor accepts (module notes).

    Parameters
    ----------
    cost, alarm : CostModel, AlarmModel
        Objective and constraint (the alarm must be exact per channel).
    budget : float
        ``beta``.
    starts : list of ndarray (steps, dim)
        Accepted schedules, best first (the best structured optima).
    random_starts : int
        Seeded perturbations of ``starts[0]`` (uniform, +-0.25 per entry, clipped).
    seed : int
        Seed of the perturbations.
    maxiter : int
        SLSQP iterations per start and round.
    rounds : int, optional
        SLSQP runs per start (default 3): when a run stops beyond the budget, its pulled-back
        point starts the next run.
    polish_sweeps : int, optional
        Sweeps of :func:`coordinate_polish` on the best answer (default 10).
    restore_moves : int, optional
        Moves of :func:`coordinate_restore` for an answer beyond the budget (default 10);
        what remains is pulled back along the segment from the start.

    Returns
    -------
    FamilyResult
    """
    t0 = time.perf_counter()
    T = cost.steps
    base = starts[0]
    rng = np.random.default_rng(seed)
    inits = list(starts) + [
        np.clip(base + rng.uniform(-0.25, 0.25, size=base.shape), 0.0, 1.0)
        for _ in range(random_starts)
    ]
    P = _Alarm(alarm, T)
    scale = max(1.0, abs(cost.cost(cost.table(base))))

    def fun(x: FloatArray) -> tuple[float, FloatArray]:
        v, g = cost.value_and_gradient(x.reshape(T, -1))
        return -v / scale, -g.ravel() / scale

    cons = []
    if budget < 1.0:
        cons.append({
            "type": "ineq",
            "fun": lambda x: (budget - P(x)[0]) * 10.0,
            "jac": lambda x: -P(x)[1] * 10.0,
        })
    best = accept_segment(cost, alarm, budget, base, base)
    assert best is not None
    for z0 in inits:
        start, anchor = z0, base
        for _ in range(rounds):
            res = minimize(
                fun,
                start.ravel(),
                jac=True,
                bounds=[(0.0, 1.0)] * start.size,
                constraints=cons,
                method="SLSQP",
                options={"maxiter": maxiter, "ftol": 1e-12},
            )
            z = np.clip(np.asarray(res.x, dtype=float).reshape(base.shape), 0.0, 1.0)
            if alarm.value(z) > budget:
                restored = coordinate_restore(cost, alarm, budget, z, restore_moves)
                if restored is not None:
                    z = restored
            got = accept_segment(cost, alarm, budget, anchor, z)
            if got is None:
                break
            improved = got[1] > best[1] + 1e-9 * abs(best[1])
            if got[1] > best[1]:
                best = got
            if bool(res.success) and got[0] is z:
                break  # converged to an accepted point
            if not improved:
                break
            start, anchor = got[0], got[0]  # restart from the pulled-back point
    polished = coordinate_polish(cost, alarm, budget, best[0], polish_sweeps)
    got = accept_segment(cost, alarm, budget, best[0], polished)
    if got is not None and got[1] > best[1]:
        best = got
    z, val, ap = best
    note = (
        f"SLSQP from {len(starts)} structured + {random_starts} seeded starts, exact "
        "coordinate polish"
    )
    return FamilyResult(z, val, ap, "local", np.nan, 0, note, time.perf_counter() - t0)
