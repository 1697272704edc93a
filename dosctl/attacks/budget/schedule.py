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
value is never below that start.  The problem is nonconvex: the result is ``"local"``.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import minimize

from ..._validate import FloatArray
from .alarm import AlarmModel
from .cost import CostModel
from .structured import FamilyResult, accept_segment

__all__ = ["FD_STEP", "search_schedule"]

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


def search_schedule(
    cost: CostModel,
    alarm: AlarmModel,
    budget: float,
    starts: list[FloatArray],
    *,
    random_starts: int,
    seed: int,
    maxiter: int,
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
        SLSQP iterations per start.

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
            "fun": lambda x: (budget - P(x)[0]) * 1e3,
            "jac": lambda x: -P(x)[1] * 1e3,
        })
    best = accept_segment(cost, alarm, budget, base, base)
    assert best is not None
    for z0 in inits:
        res = minimize(
            fun,
            z0.ravel(),
            jac=True,
            bounds=[(0.0, 1.0)] * z0.size,
            constraints=cons,
            method="SLSQP",
            options={"maxiter": maxiter, "ftol": 1e-12},
        )
        z = np.clip(np.asarray(res.x, dtype=float).reshape(base.shape), 0.0, 1.0)
        got = accept_segment(cost, alarm, budget, base, z)
        if got is not None and got[1] > best[1]:
            best = got
    z, val, ap = best
    note = f"SLSQP from {len(starts)} structured + {random_starts} seeded starts"
    return FamilyResult(z, val, ap, "local", np.nan, 0, note, time.perf_counter() - t0)
