r"""The free schedule: local optimisation of all ``steps x dim`` delivery means.

.. math::

    \max_{z \in [0, 1]^{T \times d}} J(z) \quad\text{s.t.}\quad \beta - P(z) \ge 0,

by SLSQP (:func:`scipy.optimize.minimize`) with the exact cost and its adjoint gradient
(:meth:`~dosctl.attacks.budget.cost.CostModel.value_and_gradient`) and the monitor's exact
alarm probability ``P = 1 - prod_i (1 - P_i(z_i))``, whose gradient comes from one
forward-backward pass of each channel's chain
(:meth:`~dosctl.DeliveryMonitor.alarm_gradient`; forward differences of the channel's own
propagation, ``T`` calls per channel, for a monitor without one).  Starts: the
best structured schedules and a few seeded perturbations of the best one.  Every answer goes
through :func:`~dosctl.attacks.budget.structured.accept_segment` from the best structured
schedule (accepted by the monitor), so the schedule returned never breaks the budget and its
value is never below that start.  An answer beyond the budget is first brought back by exact
coordinate moves (:func:`coordinate_restore`), and a run stopped there restarts from the
point it was brought back to; the best answer gets an exact coordinate ascent
(:func:`coordinate_polish`).  The coordinate moves take the values of every coordinate at its
ends from one gradient pass (both functions are affine in one mean); the schedules they
return are re-checked by the monitor's exact computation.  The problem is nonconvex: the
result is ``"local"``.
"""

from __future__ import annotations

import time

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from ..._validate import FloatArray
from .alarm import AlarmModel
from .cost import CostModel
from .structured import FamilyResult, accept_segment

__all__ = ["FD_STEP", "coordinate_polish", "coordinate_restore", "search_schedule"]

#: Forward-difference step of the alarm gradient.
FD_STEP = 1e-7


class _Alarm:
    """``P(z)`` and its gradient, cached at the last point.

    The gradient is exact where the monitor has a forward-backward pass
    (:meth:`~dosctl.DeliveryMonitor.alarm_gradient`: one pass per channel), else forward
    differences of the channel's own propagation (``T`` propagations per channel).
    """

    def __init__(self, alarm: AlarmModel, steps: int) -> None:
        self.alarm, self.steps = alarm, steps
        self._key: bytes | None = None
        self._val: tuple[float, FloatArray] = (0.0, np.zeros(0))

    def _surv(self, i: int, p: FloatArray) -> float:
        v = self.alarm.channel(i, p)
        assert v is not None
        return 1.0 - v

    def _fd(self, i: int, p: FloatArray, s: float) -> FloatArray:
        """Forward differences of channel ``i``'s survival at ``p`` (value ``s``)."""
        out = np.empty(self.steps)
        for k in range(self.steps):
            q = p.copy()
            step = FD_STEP if q[k] + FD_STEP <= 1.0 else -FD_STEP
            q[k] += step
            out[k] = (self._surv(i, q) - s) / step
        return out

    def __call__(self, x: FloatArray) -> tuple[float, FloatArray]:
        key = x.tobytes()
        if key == self._key:
            return self._val
        z = x.reshape(self.steps, -1)
        S, dS = _survivals(self.alarm, z)
        if dS is None:  # no forward-backward pass: finite differences
            dS = np.stack([self._fd(i, z[:, i].copy(), S[i]) for i in range(z.shape[1])], 1)
        grad = -dS * _others(S)[None, :]
        self._key = key
        self._val = (1.0 - float(np.prod(S)), np.asarray(grad.ravel(), dtype=float))
        return self._val


def _others(S: FloatArray) -> FloatArray:
    """``prod_{j != i} S_j`` for every channel ``i``."""
    return np.array([float(np.prod(np.delete(S, i))) for i in range(S.size)])


def _survivals(alarm: AlarmModel, z: FloatArray) -> tuple[FloatArray, FloatArray | None]:
    """Per-channel survivals ``S_i`` (dim,) and, where available, ``dS_i / dz[k, i]``.

    Both from the monitor's forward-backward pass where every channel has one; else the
    survivals from its own propagation (:meth:`AlarmModel.channel`) and ``None``.
    """
    T, dim = z.shape
    S = np.empty(dim)
    dS = np.empty((T, dim))
    for i in range(dim):
        got = alarm.survival_gradient(i, z[:, i])
        if got is None:
            S = np.array([1.0 - float(alarm.channel(j, z[:, j]) or 0.0) for j in range(dim)])
            return S, None
        S[i], dS[:, i] = got
    return np.clip(S, 0.0, 1.0), dS


def _all_ends(
    cost: CostModel, alarm: AlarmModel, cur: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float, float] | None:
    """:func:`_coordinate_ends` of every coordinate at once, from exact gradients.

    Survival and cost are affine in each coordinate (:func:`coordinate_polish`), so the
    values at ``z[k, i] = 0`` and ``1`` follow from the value and partial derivative at
    ``cur``: one forward-backward pass per channel and one adjoint cost gradient instead of
    two propagations and two costs per coordinate.  Returns ``(s0, s1, J0, J1, J)`` with
    arrays of shape (steps, dim) and ``S = prod_i S_i`` (the monitor's own survival at
    ``cur``), or ``None`` without a forward-backward pass.
    """
    S, dS = _survivals(alarm, cur)
    if dS is None:
        return None
    others = _others(S)[None, :]
    J, gJ = cost.value_and_gradient(cur)
    s1 = others * dS
    s0 = others * S[None, :] - s1 * cur
    J0 = J - gJ * cur
    return s0, s1, J0, J0 + gJ, float(J), float(np.prod(S))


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
    floor = 1.0 - budget + 1e-13  # survival needed (with a rounding margin)
    ends = _all_ends(cost, alarm, cur)
    if ends is None:
        return _polish_direct(cost, alarm, budget, z, sweeps)
    J = ends[4]
    for _ in range(sweeps):
        gained = False
        for k in range(T):
            for i in range(dim):
                s0, s1, J0, J1 = (float(e[k, i]) for e in ends[:4])
                p_new = _best_end(s0, s1, J0, J1, floor)
                if p_new is None:
                    continue
                J_new = J0 + (J1 - J0) * p_new
                if J_new > J + 1e-12 * max(1.0, abs(J)):
                    old_p = cur[k, i]
                    cur[k, i] = p_new
                    got = _all_ends(cost, alarm, cur)
                    assert got is not None
                    if got[5] < 1.0 - budget:  # rounding beyond the margin: undo the move
                        cur[k, i] = old_p
                        continue
                    ends, J = got, got[4]
                    gained = True
        if not gained:
            break
    return cur if alarm.value(cur) <= budget else z


def _tighten(
    cost: CostModel, alarm: AlarmModel, budget: float, z: FloatArray
) -> FloatArray | None:
    """The one-coordinate move of most gain up to the budget itself (no rounding margin).

    :func:`coordinate_polish` stops :math:`10^{-13}` short of the budget; this move may end
    beyond it by rounding, so the caller checks it along the segment from ``z``
    (:func:`~dosctl.attacks.budget.structured.accept_segment`).  ``None`` without a
    gradient pass or a gaining move.
    """
    ends = _all_ends(cost, alarm, z)
    if ends is None:
        return None
    s0, s1, J0, J1, J, _ = ends
    best: tuple[float, int, int, float] | None = None
    for k in range(z.shape[0]):
        for i in range(z.shape[1]):
            p = _best_end(float(s0[k, i]), float(s1[k, i]), float(J0[k, i]), float(J1[k, i]),
                          1.0 - budget)
            if p is None:
                continue
            gain = float(J0[k, i] + (J1[k, i] - J0[k, i]) * p) - J
            if gain > 0 and (best is None or gain > best[0]):
                best = (gain, k, i, p)
    if best is None:
        return None
    out = z.copy()
    out[best[1], best[2]] = best[3]
    return out


def _best_end(s0: float, s1: float, J0: float, J1: float, floor: float) -> float | None:
    """The best feasible end of one coordinate (``None``: no feasible value)."""
    lo, hi = 0.0, 1.0
    if s1 > 0:
        lo = max(lo, (floor - s0) / s1)
    elif s1 < 0:
        hi = min(hi, (floor - s0) / s1)
    elif s0 < floor:
        return None
    if lo > hi:
        return None
    return hi if J1 > J0 else lo


def _polish_direct(
    cost: CostModel, alarm: AlarmModel, budget: float, z: FloatArray, sweeps: int
) -> FloatArray:
    """:func:`coordinate_polish` by two propagations per coordinate (no gradient pass)."""
    T, dim = z.shape
    cur = z.copy()
    surv = np.array([1.0 - float(alarm.channel(i, cur[:, i]) or 0.0) for i in range(dim)])
    J = cost.cost(cost.table(cur))
    floor = 1.0 - budget + 1e-13
    for _ in range(sweeps):
        gained = False
        for k in range(T):
            for i in range(dim):
                s0, s1, J0, J1 = _coordinate_ends(cost, alarm, cur, surv, k, i)
                p_new = _best_end(s0, s1, J0, J1, floor)
                if p_new is None:
                    continue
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
    dim = z.shape[1]
    cur = z.copy()
    floor = 1.0 - budget + 1e-13
    for _ in range(moves):
        ends = _all_ends(cost, alarm, cur)
        if ends is None:
            return _restore_direct(cost, alarm, budget, cur, moves)
        s0, s1, J0, J1, _, surv = ends
        if surv >= floor:
            return cur if alarm.value(cur) <= budget else None
        Jc = J0 + (J1 - J0) * cur
        # the value reaching the floor, divided only where it can lie in [0, 1]: |floor - s0|
        # <= 2 |s1| (elsewhere the quotient exceeds 2, and a survival slope of a denormal size
        # overflowed the division of every coordinate; s1 == 0 was divided too)
        num = floor - s0
        target = np.full(num.shape, np.nan)
        near = (s1 != 0.0) & (np.abs(num) <= 2.0 * np.abs(s1))
        np.divide(num, s1, out=target, where=near)
        reach = near & (target >= 0.0) & (target <= 1.0)
        end = np.where(s1 > 0, 1.0, 0.0)
        gain = s1 * (end - cur)
        step = (s1 != 0.0) & (gain > 0)
        if reach.any():
            loss = np.where(reach, Jc - (J0 + (J1 - J0) * np.where(reach, target, 0.0)), np.inf)
            at = int(np.argmin(loss))  # first least loss in (k, i) order
            v = float(target.flat[at])
        elif step.any():
            at = int(np.argmin(_loss_per_gain(Jc - (J0 + (J1 - J0) * end), gain, step)))
            v = float(end.flat[at])
        else:
            return None
        k, i = divmod(at, dim)
        cur[k, i] = min(1.0, max(0.0, v))
    return None


def _loss_per_gain(
    loss: FloatArray, gain: FloatArray, step: npt.NDArray[np.bool_]
) -> FloatArray:
    """``max(loss, 0) / gain`` on ``step`` (``gain > 0``), ``inf`` elsewhere, without overflow.

    A survival gain is at most 1 (a slope of a probability over [0, 1]), so the quotient is
    computed where ``max(loss, 0) <= min(gain, 1) * MAX / 4`` (it is then finite) and is
    ``inf`` where it would exceed ``MAX / 4``: the order of every finite ratio is kept, the
    coordinates beyond come last (a denormal gain made the division overflow).
    """
    lost = np.maximum(loss, 0.0)
    ratio = np.full(lost.shape, np.inf)
    fits = step & (lost <= np.minimum(gain, 1.0) * (np.finfo(float).max / 4.0))
    np.divide(lost, gain, out=ratio, where=fits)
    return ratio


def _restore_direct(
    cost: CostModel, alarm: AlarmModel, budget: float, z: FloatArray, moves: int
) -> FloatArray | None:
    """:func:`coordinate_restore` by two propagations per coordinate (no gradient pass)."""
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
    tight = _tighten(cost, alarm, budget, best[0])
    if tight is not None:  # the last step to the budget itself, checked by the monitor
        got = accept_segment(cost, alarm, budget, best[0], tight)
        if got is not None and got[1] > best[1]:
            best = got
    z, val, ap = best
    note = (
        f"SLSQP from {len(starts)} structured + {random_starts} seeded starts, exact "
        "coordinate polish"
    )
    return FamilyResult(z, val, ap, "local", np.nan, 0, note, time.perf_counter() - t0)
