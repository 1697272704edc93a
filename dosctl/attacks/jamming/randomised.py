r"""A randomised jammer with an expected energy budget (beyond the paper), certified.

The jammer jams transmission ``k`` with probability ``j`` in ``[0, 1]``: of input ``i`` at
step ``k`` on independent channels, of step ``k`` (all inputs at once) on a shared channel.  A
jammed packet is lost; otherwise the nominal channel delivers it with its nominal mean
``mu``.  The true delivery mean is therefore

.. math:: a = \mu \, (1 - j) \in [0, \mu],

so the jammer is the paper's attacker (it chooses the delivery means, Section VI) restricted
to means at or below the nominal ones, and its budget is linear in the means.  The constraint
(:class:`ExpectedJamming`) bounds the expected number of jammed transmissions over the
horizon: :math:`\sum j \le` ``limit`` (all transmissions), or, with ``per_input=True``, the
sum over each input's transmissions ``<= limit``.  A shared channel is one channel, so there
the two budgets are the same row.

The objective is the paper's expected horizon cost (:meth:`dosctl.MPCDesign.expected_cost`,
labels ``eq11``/``eq:basic``, ``eq:31``), the quadratic ``a'Ha + c'a + const`` of
:meth:`dosctl.MPCDesign.attack_quadratic`.  In the jamming probabilities,
``a = a_0 - S j`` (``a_0`` the nominal means; ``S = diag(a_0)`` on independent channels,
``S = mu kron(I_N, 1_m)`` on a shared channel), it is

.. math:: f(j) = f(a_0) + j^\top S^\top H S\, j - (2 S^\top H a_0 + S^\top c)^\top j,

maximised over the polytope ``{0 <= j <= 1, budget rows}`` by
:func:`dosctl.boxqp.maximize_polytope_qp`, with its certificate.  Two families:

* ``"nonstationary"``: the worst schedule over the horizon (one probability per transmission);
* ``"iid"``: one probability per input (one on a shared channel), constant over the horizon:
  ``j = T r`` with ``T = 1_N ⊗ I_m`` (``1_N`` on a shared channel), the reduced quadratic
  ``T'(.)T`` in ``m`` variables (one), the total budget one row ``N 1'r <= limit`` and a
  per-input budget a bound ``r_i <= limit / N``.

A budget row that cannot bind (``limit`` at least its number of transmissions) is dropped, and
``j_i <= limit`` tightens the box (exact: ``j >= 0``); without rows the problem is a box QP.
The best constant schedule is feasible for the non-stationary problem and is offered to it as
an incumbent, so the ``"nonstationary"`` cost is never below the ``"iid"`` one.  A schedule
returned by the solver that exceeds a row by a rounding-level amount is scaled down onto it,
so the schedule reported satisfies its budget.  With a channel whose nominal mean is 0 the
packet is lost anyway: its probability is fixed at 0 (jamming it would only spend budget).

This is the randomised jammer of the energy-limited jammer's issue, the bridge back to the
paper's means; the budget of a whole number of jammed transmissions (a vertex problem) is not
here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Self

import numpy as np

from ..._validate import FloatArray, as_bool, as_float
from ...boxqp import BoxQPResult, maximize_polytope_qp
from ...model.design import MPCDesign
from ...model.protocols import Protocol
from ..problem import AttackProblem, Constraint, register, solve, solver_options
from ..result import uncertified
from .result import JammingAttack

__all__ = ["ExpectedJamming", "jamming_attack"]

#: Relative allowance added to the upper bound for the change of variables ``a -> j``.
CHANGE_RTOL = 1e-12


# ========================================================================== constraint
@dataclass(frozen=True)
class ExpectedJamming(Constraint):
    """The jammer's expected budget: at most ``limit`` jammed transmissions, on average.

    Parameters
    ----------
    limit : float
        The bound on the expected number of jammed transmissions over the horizon, a real
        number ``>= 0`` (``0``: no jamming; from ``N m``, ``N`` per input or ``N`` on a shared
        channel, the budget does not bind).
    per_input : bool, optional
        Bound each input's expected number of jammed transmissions by ``limit`` instead of
        their total (default False).  A shared channel is one channel: both are one row.
    """

    default_family: ClassVar[str] = "nonstationary"

    limit: float
    per_input: bool = False

    def check(self, design: MPCDesign) -> Self:
        """``limit`` a real number ``>= 0``, ``per_input`` a flag (:mod:`dosctl._validate`)."""
        del design  # every channel model takes a jamming budget
        return replace(self, limit=as_float("limit", self.limit, minimum=0.0),
                       per_input=as_bool("per_input", self.per_input))


# ============================================================================= solvers
@dataclass(frozen=True)
class _Reduced:
    """The problem in jamming probabilities: ``max j'Hj + c'j`` over ``0 <= j <= hi``, rows."""

    H: FloatArray
    c: FloatArray
    hi: FloatArray
    A: FloatArray
    b: FloatArray


def _tighten(H: FloatArray, c: FloatArray, hi: FloatArray, A: FloatArray,
             b: FloatArray) -> _Reduced:
    """Rows with nonnegative coefficients: tighten ``hi`` by each row, drop rows that cannot bind.

    ``j_i <= b_r / A_ri`` holds on the polytope (``j >= 0``); a row with one variable is that
    bound, and a row whose maximum over the box is within ``b_r`` is redundant.
    """
    hi = hi.copy()
    keep = []
    for r in range(A.shape[0]):
        on = A[r] > 0.0
        hi[on] = np.minimum(hi[on], b[r] / A[r, on])
        if np.count_nonzero(on & (hi > 0.0)) > 1 and float(A[r] @ hi) > b[r]:
            keep.append(r)
    return _Reduced(H=H, c=c, hi=hi, A=A[keep], b=b[keep])


def _repair(j: FloatArray, red: _Reduced) -> FloatArray:
    """Clip ``j`` to its box and scale each row's variables down onto the row (disjoint rows)."""
    j = np.clip(j, 0.0, red.hi)
    for r in range(red.A.shape[0]):
        load = float(red.A[r] @ j)
        if load > red.b[r]:
            on = red.A[r] > 0.0
            j[on] *= red.b[r] / load
    return j


def _maximise(red: _Reduced, *, tol: float, max_nodes: int,
              time_limit: float | None) -> BoxQPResult:
    """The certified maximum (no solve when the budget is 0: ``j = 0``, exact)."""
    n = red.c.shape[0]
    if not np.any(red.hi > 0.0):
        return BoxQPResult(x=np.zeros(n), value=0.0, upper_bound=0.0, gap=0.0, certified=True,
                           nodes=0, solve_time=0.0, method="no-jamming", tol=tol)
    rows = (red.A, red.b) if red.A.shape[0] else (None, None)
    return maximize_polytope_qp(red.H, red.c, np.zeros(n), red.hi, *rows, tol=tol,
                                max_nodes=max_nodes, time_limit=time_limit)


def _budget_rows(groups: FloatArray, per_input: bool, limit: float) -> tuple[FloatArray,
                                                                               FloatArray]:
    """The budget rows over variables labelled by input: one row, or one per input."""
    if not per_input:
        return np.ones((1, groups.shape[0])), np.array([limit])
    labels = np.unique(groups)
    return (groups[None, :] == labels[:, None]).astype(float), np.full(labels.shape[0], limit)


def _solve(problem: AttackProblem, family: str, tol: Any, max_nodes: Any,
           time_limit: Any) -> JammingAttack:
    """Both families: the schedule (``"nonstationary"``) or a constant (``"iid"``) jamming."""
    con = problem.constraint
    assert isinstance(con, ExpectedJamming)
    tol, max_nodes, time_limit = solver_options(tol, max_nodes, time_limit)
    d, p = problem.design, problem.protocol
    N, m = d.horizon, d.plant.m
    shared = bool(d.plant.shared_channel)
    q = d._attack_quadratic(p, problem.x0)
    a0 = d.attack_means(None).ravel()
    # one jamming probability per transmission: (N,) on a shared channel, (N m,) time-major
    S: FloatArray
    T: FloatArray
    if shared:
        S = float(d.plant.channel.mean[0]) * np.kron(np.eye(N), np.ones((m, 1)))
        groups = np.zeros(N)
        T = np.ones((N, 1))
    else:
        S = np.diag(a0)
        groups = np.tile(np.arange(m, dtype=float), N)
        T = np.kron(np.ones((N, 1)), np.eye(m))
    Hj = S.T @ q.H @ S
    cj = -(2.0 * S.T @ (q.H @ a0) + S.T @ q.c)
    hi = (np.abs(S).sum(axis=0) > 0.0).astype(float)
    A, b = _budget_rows(groups, con.per_input, con.limit)
    # the best constant jamming: r per input (one on a shared channel), j = T r
    iid = _tighten(T.T @ Hj @ T, T.T @ cj, (T.T @ hi > 0.0).astype(float), A @ T, b)
    res_iid = _maximise(iid, tol=tol, max_nodes=max_nodes, time_limit=time_limit)
    j_iid = T @ _repair(res_iid.x, iid)
    j: FloatArray
    if family == "iid":
        j, res, nodes, seconds = j_iid, res_iid, res_iid.nodes, res_iid.solve_time
    else:
        full = _tighten(Hj, cj, hi, A, b)
        res = _maximise(full, tol=tol, max_nodes=max_nodes, time_limit=time_limit)
        j = _repair(res.x, full)
        if float(j_iid @ Hj @ j_iid + cj @ j_iid) > float(j @ Hj @ j + cj @ j):
            j = np.minimum(j_iid, full.hi)  # feasible for the schedule problem
        nodes, seconds = res.nodes + res_iid.nodes, res.solve_time + res_iid.solve_time
    per_input = np.repeat(j, m) if shared else j  # (N m,) time-major, one per input
    delivery = a0 * (1.0 - per_input)
    expected = q.value(delivery)
    nominal = q.value(a0)
    if math.isfinite(res.upper_bound):
        allowance = CHANGE_RTOL * max(1.0, abs(nominal), abs(res.upper_bound))
        upper = max(nominal + res.upper_bound + allowance, expected)
        gap = upper - expected
        certified = bool(gap <= tol * max(1.0, abs(expected)))
    else:
        (upper, gap), certified = uncertified(), False
    sched = delivery.reshape(N, m)
    jam = per_input.reshape(N, m)
    out_delivery: float | FloatArray
    out_jamming: float | FloatArray
    if family == "iid":
        out_delivery = float(sched[0, 0]) if shared else sched[0].copy()
        out_jamming = float(jam[0, 0]) if shared else jam[0].copy()
    else:
        out_delivery, out_jamming = sched.copy(), jam.copy()
    return JammingAttack(
        delivery=out_delivery,
        expected_cost=expected,
        nominal_cost=nominal,
        cost_increase=expected - nominal,
        certified=certified,
        upper_bound=upper,
        gap=gap,
        method=res.method,
        protocol=p,
        jamming=out_jamming,
        expected_jammed=float(j.sum()),
        limit=con.limit,
        per_input=con.per_input,
        family=family,
        shared=shared,
        nodes=int(nodes),
        solve_time=float(seconds),
    )


@register(ExpectedJamming, "nonstationary")
def _solve_nonstationary(
    problem: AttackProblem,
    *,
    tol: float = 1e-6,
    max_nodes: int = 100_000,
    time_limit: float | None = None,
) -> JammingAttack:
    """The ``"nonstationary"`` family: the worst jamming schedule over the horizon."""
    return _solve(problem, "nonstationary", tol, max_nodes, time_limit)


@register(ExpectedJamming, "iid")
def _solve_iid(
    problem: AttackProblem,
    *,
    tol: float = 1e-6,
    max_nodes: int = 100_000,
    time_limit: float | None = None,
) -> JammingAttack:
    """The ``"iid"`` family: the worst jamming probability per input, constant over time."""
    return _solve(problem, "iid", tol, max_nodes, time_limit)


# ============================================================================ entrance
def jamming_attack(
    design: MPCDesign,
    protocol: Protocol | str,
    x: Any,
    limit: float,
    *,
    family: str = "nonstationary",
    per_input: bool = False,
    tol: float = 1e-6,
    max_nodes: int = 100_000,
    time_limit: float | None = None,
) -> JammingAttack:
    r"""The worst randomised jamming within an expected budget, certified (module docstring).

    Maximises the paper's expected horizon cost (labels ``eq11``/``eq:basic``, ``eq:31``;
    the quadratic of Section VI) over delivery means ``a = mu (1 - j)``, ``j`` the jamming
    probabilities, with at most ``limit`` jammed transmissions in expectation.

    Parameters
    ----------
    design : MPCDesign
        The operator's design (its plant says whether the channel is shared).
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    x : array_like (n,) or None
        Current state; ``None`` takes the expectation over the initial-state distribution.
    limit : float
        Expected number of jammed transmissions over the horizon, ``>= 0``
        (:class:`ExpectedJamming`).
    family : {"nonstationary", "iid"}, optional
        A schedule over the horizon (default) or one probability per input, constant.
    per_input : bool, optional
        Bound each input's jammed transmissions by ``limit`` instead of their total.
    tol : float, optional
        Relative optimality tolerance of the certificate.
    max_nodes, time_limit : optional
        Limits passed to :func:`dosctl.boxqp.maximize_polytope_qp`.

    Returns
    -------
    JammingAttack
        The delivery means, the jamming probabilities, the expected cost and its certificate.

    Raises
    ------
    InputError, NonFiniteError, DimensionError
        A bad ``limit`` (not a real number, NaN, negative), ``per_input``, state, option or
        an unknown ``family``.
    """
    problem = AttackProblem(design, protocol, x, ExpectedJamming(limit, per_input),
                            state_name="x")
    res = solve(problem, family, tol=tol, max_nodes=max_nodes, time_limit=time_limit)
    assert isinstance(res, JammingAttack)
    return res
