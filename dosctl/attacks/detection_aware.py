r"""Detection-aware IID attacks: the exact alarm probability as the attacker's constraint.

Beyond the paper.  The paper's detection constraint (labels ``eq:region``, ``eq:UDP-opt``,
``eq:TCP-opt``) asks that the attack *mean* lies in ``C(M, L)``.  The running-mean test of
``eq:region`` is random, though: with the region as printed it alarms at ``k = 1`` with
probability one (the running mean is 0 or 1), it keeps a large false-alarm probability under a
burn-in (0.78 by step 50 with burn-in 10 for ``mu = 0.7``, ``eps = 0.1``), and an attack on the
region's boundary is caught about half the time or more.  "Undetectable in expectation" is not
undetected.

This module replaces the mean constraint by the **exact probability of an alarm** by step
``steps`` under IID deliveries with means ``alpha``
(:func:`dosctl.alarm_probability`, dynamic programming over delivery counts), and
maximises the paper's expected horizon cost (:meth:`dosctl.MPCDesign.expected_cost`: labels
``eq11``/``eq:basic`` for UDP-like, ``eq:31`` for TCP-like) over IID attacks:

.. math::

    \max_{\alpha \in [0, 1]^d} J_A(\alpha) \quad \text{s.t.} \quad
    P_\alpha(\text{alarm by step } T) \le \delta
    \quad (\text{or } \le P_\mu(\text{alarm by } T) + \delta \text{ with } ``relative=True``).

``d = 1`` on a shared channel (one mean for all inputs and steps) and ``d = m`` (one mean per
channel, constant over the horizon) with independent channels.

Method
------
*Separability.*  Channels are independent, so
:math:`P(\text{no alarm}) = \prod_i P_i(\text{no alarm} \mid \alpha_i)`; each channel's alarm
probability depends on its own mean only.  Under IID deliveries it is an explicit polynomial in
that mean, :math:`P_i(\alpha_i) = \sum_{(k, c)} N_{k,c}\,\alpha_i^c (1-\alpha_i)^{k-c}` with
:math:`N_{k,c}` the number of count paths that first leave the integer bounds at step ``k``
with count ``c`` (a few terms per step, computed once by the recursion of
:func:`~dosctl.alarm_probability` on the same bounds; agreement to ``1e-15`` is
tested).  It is tabulated on a grid of each ``alpha_i`` (``grid`` equispaced points on
``[0, 1]`` plus the nominal mean ``mu_i``).

*Grid search.*  The product grid (``m <= 3``) is searched exhaustively: combined alarm
probability ``-expm1(sum_i log1p(-P_i))`` (the formula of
:func:`~dosctl.alarm_probability`) and the expected cost, a quadratic in ``alpha``
(:meth:`dosctl.MPCDesign.attack_quadratic` reduced to ``alpha``), on every grid point.  The
best feasible point is **exactly** the optimum over the grid (``refine=False`` returns it).

*Refinement* (``refine=True``). (i) Coordinate ascent: for one channel, the others fixed, the
feasible set of ``alpha_i`` is read off the tabulated grid as runs of feasible points; the ends
of each run are located by bisection (done as multisection, 65 points a pass) on the exact
alarm probability between a feasible and an infeasible grid neighbour -- the invariant
"feasible end / infeasible end" holds whatever the shape of the function, so the point returned
is always feasible -- and the one-dimensional quadratic is maximised exactly on each interval
(ends and stationary point). On a shared channel this alone gives the optimum up to the
bisection tolerance and the grid's resolution of feasible islands. (ii) With independent
channels coordinate ascent stops on a curved constraint boundary, where only a joint move
helps; SLSQP then follows the binding constraint (exact gradients of the cost and of the
polynomials), and the last feasible point of the segment to its answer is kept if it improves
the cost; (i) and (ii) alternate. The refinement starts from the grid optimum and from the next
best local maxima of the grid (up to 5, not in neighbouring cells), so that a better basin along
a flat boundary is not missed. Every step keeps feasibility and never lowers the cost: the
result is at least the grid optimum. It is a local refinement: two basins whose values differ
by less than the grid's error can still be ranked wrongly (never seen in the tests, where the
result is at least the optimum of a grid eight times finer).

*Shape of the alarm probability (checked, not assumed).*  The refinement needs only that the
feasible set has no hole or island narrower than the grid spacing.  Under that the feasible
set of every channel is an interval when the alarm probability is unimodal in ``alpha_i``
(non-increasing up to its minimiser, non-decreasing after it).  This is checked numerically on
every grid and reported as :attr:`DetectionAwareAttack.alarm_unimodal`; for the paper system it
holds.  Note that the minimiser need not be the nominal mean: the count bounds are integers,
so the least-detectable mean can sit off ``mu`` (``0.705`` rather than ``0.7`` on the paper's
shared channel with burn-in 10, 50 steps).  Non-unimodal tables are handled too (every feasible
run is examined); only the interval guarantee is lost.

*Feasibility tolerance.*  The search (grid and bisection) uses the strict test
``alarm <= limit`` on the per-channel probabilities combined as
``-expm1(sum_i log1p(-P_i))``; with ``relative=True`` the false-alarm probability in the limit
is combined the same way, so the nominal means are always feasible.  The attack returned is
re-checked with :func:`~dosctl.alarm_probability` on the full region, which combines
the channels inside one call and can differ in the last bits: it is declared feasible when
that probability is at most the limit plus :data:`ALARM_TOL` (``1e-12``).  The tolerance is
never used to move the attack: the search itself is strict.  If no grid point meets the
budget, :attr:`DetectionAwareAttack.feasible` is ``False`` and the **least-detectable** grid
point (per channel the grid minimiser of its alarm probability, by separability) is returned.

Code
----
The pieces live in :mod:`dosctl.attacks.budget` beside the closed-loop family: the alarm
polynomial and tables (:mod:`~dosctl.attacks.budget.polynomial`), the budget-independent
problem (:mod:`~dosctl.attacks.budget.horizon`), the grid search
(:mod:`~dosctl.attacks.budget.grid`) and the refinement (:mod:`~dosctl.attacks.budget.refine`);
this module holds the result, the solver of the ``"iid"`` family of an
:class:`~dosctl.attacks.problem.AlarmBudget` and the two public functions.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from .._validate import FloatArray, ensure_instance
from ..errors import InputError
from ..model.design import MPCDesign
from ..model.protocols import Protocol
from ..monitors import RunningMeanMonitor
from ..monitors.detection import DetectionRegion, EpsilonSchedule, check_region
from .budget.grid import grid_search
from .budget.horizon import MAX_CHANNELS, MAX_GRID_POINTS, AlarmBudgetProblem
from .budget.polynomial import combine, log_survival
from .budget.refine import BISECTION_TOL, refine
from .problem import AlarmBudget, AttackProblem, check_probability, register
from .result import Attack, uncertified

__all__ = [
    "ALARM_TOL",
    "BISECTION_TOL",
    "MAX_CHANNELS",
    "MAX_GRID_POINTS",
    "DetectionAwareAttack",
    "detection_aware_attack",
    "detection_tradeoff",
]

#: Absolute slack of the final full-region check (module notes, "Feasibility tolerance").
ALARM_TOL = 1e-12


# =========================================================================== result
@dataclass(frozen=True, eq=False, kw_only=True)
class DetectionAwareAttack(Attack):
    """An IID attack maximising the expected cost under an alarm-probability budget.

    The fields of :class:`~dosctl.attacks.result.Attack` and the family's own.  The search is
    a grid search with a local refinement (module notes): ``certified`` is ``False`` and
    ``upper_bound``, ``gap`` are ``nan``.

    Attributes
    ----------
    delivery : float or ndarray, shape (m,)
        True delivery means of the attack: a float on a shared channel, one per channel with
        independent channels (constant over the horizon).
    expected_cost : float
        Expected horizon cost of the attack, :meth:`dosctl.MPCDesign.expected_cost` (labels
        ``eq11``/``eq:basic`` UDP-like, ``eq:31`` TCP-like).
    nominal_cost : float
        Expected horizon cost at the nominal means.
    cost_increase : float
        ``expected_cost - nominal_cost``.
    certified : bool
        Always ``False`` (a local search).
    upper_bound, gap : float
        ``nan`` (no certificate).
    method : str
        The grid and, with ``refine``, the refinement.
    protocol : Protocol
        Operator's protocol.
    alarm_probability : float
        Exact probability that the monitor of ``eq:region`` has alarmed by step ``steps``
        under the attack (:func:`dosctl.alarm_probability`, full region).
    false_alarm_probability : float
        The same at the nominal means (:func:`dosctl.false_alarm_probability`).
    budget : float
        The budget ``delta`` in ``[0, 1]``.
    relative : bool
        ``True`` when ``budget`` is an excess over the false-alarm probability.
    alarm_limit : float
        The limit the attack must respect: ``budget``, or ``min(1, false_alarm_probability +
        budget)`` when ``relative``.
    feasible : bool
        ``True`` when ``alarm_probability <= alarm_limit + ALARM_TOL`` (module notes).  When no
        grid point meets the budget the least-detectable grid point is returned with
        ``feasible=False``.
    grid_value : float
        Best expected cost over the grid (before refinement; equals ``expected_cost`` with
        ``refine=False``).
    alarm_unimodal : bool
        Whether every channel's tabulated alarm probability is non-increasing up to its
        minimiser and non-decreasing after it (module notes).
    steps, burn_in : int
        Monitor horizon and burn-in.
    """

    alarm_probability: float
    false_alarm_probability: float
    budget: float
    relative: bool
    alarm_limit: float
    feasible: bool
    grid_value: float
    alarm_unimodal: bool
    steps: int
    burn_in: int

    @property
    def excess_alarm_probability(self) -> float:
        """``alarm_probability - false_alarm_probability``."""
        return self.alarm_probability - self.false_alarm_probability

    @property
    def slack(self) -> float:
        """``alarm_limit - alarm_probability``: about 0 when the budget binds, < 0 if infeasible."""
        return self.alarm_limit - self.alarm_probability

    def _extra(self) -> dict[str, Any]:
        return {
            "budget": self.budget,
            "relative": self.relative,
            "alarm_limit": self.alarm_limit,
            "alarm_probability": self.alarm_probability,
            "false_alarm_probability": self.false_alarm_probability,
            "excess_alarm_probability": self.excess_alarm_probability,
            "feasible": self.feasible,
        }


# =========================================================================== helpers
def _solve(
    prob: AlarmBudgetProblem,
    budget: float,
    relative: bool,
    refined: bool,
    warm_starts: Sequence[FloatArray] = (),
) -> DetectionAwareAttack:
    """The attack under one budget: grid search, then (``refined``) local refinement."""
    limit = prob.limit(budget, relative)
    alpha, grid_value, starts = grid_search(prob, limit)
    if alpha is None:
        best = prob.least_detectable()
        feasible = False
    else:
        if not refined or prob.dim == 1:
            starts = starts[:1]  # the 1-D refinement examines every feasible run
        for w in warm_starts:
            w = np.asarray(w, dtype=float)
            ls = sum(
                float(log_survival(ch.alarm_at(float(a))))
                for ch, a in zip(prob.channels, w, strict=True)
            )
            if combine(ls) <= limit:
                starts.append(w)
        cands = [refine(prob, s, limit) if refined else s for s in starts]
        vals = [prob.cost(cnd) for cnd in cands]
        best = cands[int(np.argmax(vals))]
        feasible = True
    p_alarm = prob.full_alarm(best)
    if feasible and p_alarm > limit + ALARM_TOL:  # pragma: no cover - defensive
        # the grid combination and the full-region call disagree beyond ALARM_TOL
        feasible = False
    value = prob.horizon_cost(prob.attack_arg(best))
    points = prob.channels[0].grid.size
    method = (
        f"grid search ({points} points per channel, exact over the grid)"
        + (", refined locally (coordinate ascent with bisection, SLSQP)" if refined else "")
    )
    upper, gap = uncertified()
    return DetectionAwareAttack(
        delivery=prob.attack_arg(best),
        expected_cost=value,
        nominal_cost=prob.nominal_cost,
        cost_increase=value - prob.nominal_cost,
        certified=False,
        upper_bound=upper,
        gap=gap,
        method=method,
        protocol=prob.protocol,
        alarm_probability=p_alarm,
        false_alarm_probability=prob.false_alarm,
        budget=budget,
        relative=relative,
        alarm_limit=limit,
        feasible=feasible,
        grid_value=grid_value if alpha is not None else value,
        alarm_unimodal=all(ch.unimodal() for ch in prob.channels),
        steps=prob.steps,
        burn_in=prob.burn_in,
    )


def _problem(problem: AttackProblem, grid: int) -> AlarmBudgetProblem:
    """The budget-independent search problem of an alarm-budget problem (the ``"iid"`` family).

    The monitor must be the paper's running-mean test, a :class:`~dosctl.RunningMeanMonitor`
    (its region centred at the nominal means).
    """
    con = problem.constraint
    assert isinstance(con, AlarmBudget)
    mon = con.monitor
    if not isinstance(mon, RunningMeanMonitor):
        raise InputError(
            "the 'iid' family over the horizon cost needs the paper's running-mean test "
            f"(RunningMeanMonitor); found {mon!r}"
        )
    return AlarmBudgetProblem(problem.design, problem.protocol, problem.x0, mon,
                              steps=con.steps, grid=grid)


@register(AlarmBudget, "iid")
def _solve_iid_budget(
    problem: AttackProblem, *, grid: int = 201, refine: bool = True
) -> DetectionAwareAttack:
    """The ``"iid"`` family of an alarm-budget problem over the horizon cost (module notes)."""
    con = problem.constraint
    assert isinstance(con, AlarmBudget)
    if con.probability is None:
        raise InputError(
            "budget must be a number in [0, 1] for the 'iid' family over the horizon cost; "
            "found None"
        )
    return _solve(_problem(problem, grid), con.probability, con.relative, bool(refine))


def _entrance(
    design: MPCDesign,
    protocol: Protocol | str,
    x: Any,
    region: DetectionRegion,
    budget: Any,
    steps: int,
    burn_in: int,
    epsilon_schedule: EpsilonSchedule | None,
    relative: bool,
) -> AttackProblem:
    """The problem of the public functions: the paper's running-mean test under a budget."""
    ensure_instance("region", region, DetectionRegion)
    if isinstance(design, MPCDesign):  # the user's region, by its name (else: the design's error)
        check_region(region, design, name="region")
    monitor = RunningMeanMonitor(region, burn_in=burn_in, epsilon_schedule=epsilon_schedule)
    return AttackProblem(design, protocol, x,
                         AlarmBudget(monitor, budget, steps, relative=bool(relative)),
                         state_name="x")


# =========================================================================== public API
def detection_aware_attack(
    design: MPCDesign,
    protocol: Protocol | str,
    x: Any,
    region: DetectionRegion,
    *,
    budget: float,
    steps: int,
    burn_in: int = 0,
    epsilon_schedule: EpsilonSchedule | None = None,
    grid: int = 201,
    relative: bool = False,
    refine: bool = True,
) -> DetectionAwareAttack:
    r"""IID attack maximising the expected cost subject to an alarm-probability budget.

    Solves :math:`\max_\alpha J_A(\alpha)` subject to
    :math:`P_\alpha(\text{alarm by step } T) \le \delta` (module notes): the paper's IID
    problems ``eq:UDP-opt`` / ``eq:TCP-opt`` with the mean constraint of ``eq:region``
    replaced by the exact detection probability of the running-mean test.

    Parameters
    ----------
    design : MPCDesign
        Operator's design; its plant fixes the channel model (shared or independent).
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    x : array_like (n,) or None
        Current state of the horizon cost (``None``: expectation over the plant's initial
        state distribution), as in :meth:`dosctl.MPCDesign.expected_cost`.
    region : DetectionRegion
        The monitor's region ``C(M, L)``; must be centred at the plant's nominal means and
        have the design's channel structure (shared: 1-D; independent: ``m`` channels,
        ``m <= MAX_CHANNELS``).
    budget : float
        ``delta`` in ``[0, 1]``: the largest admissible probability of an alarm by step
        ``steps`` (with ``relative=True``: the largest admissible excess over the nominal
        false-alarm probability).
    steps : int
        Monitor horizon ``T`` (``>= 1``).
    burn_in : int, optional
        No test for ``k <= burn_in`` (default 0, the test as printed).
    epsilon_schedule : callable or array_like, optional
        Time-varying half-widths ``eps_k`` (the paper's ``L_k``), as for
        :class:`dosctl.monitors.RunningMeanMonitor`.
    grid : int, optional
        Grid points per channel on ``[0, 1]`` (default 201; the nominal mean is added).
    relative : bool, optional
        Interpret ``budget`` as an excess: the constraint becomes
        ``P_alpha(alarm) <= min(1, P_mu(alarm) + budget)``.  The nominal means are then always
        feasible.
    refine : bool, optional
        Refine the best grid point by coordinate ascent with bisection on the binding
        constraint (default ``True``); ``False`` returns the exact optimum over the grid.

    Returns
    -------
    DetectionAwareAttack

    Raises
    ------
    ProbabilityError
        If ``budget`` lies outside ``[0, 1]``.
    InputError
        For a wrong argument type, a region not centred at the nominal means or of the wrong
        channel structure, ``steps < 1``, ``burn_in < 0``, ``grid < 2`` or a product grid above
        :data:`MAX_GRID_POINTS`.
    DimensionError
        If the region has more than :data:`MAX_CHANNELS` channels or the wrong count.

    Notes
    -----
    With the test as printed (``burn_in = 0``, constant ``eps``) every attack with
    ``0 < mu - eps`` and ``mu + eps < 1`` is detected with probability one at ``k = 1``, so only
    ``budget = 1`` (or ``relative=True``) is feasible.

    Examples
    --------
    >>> import dosctl
    >>> cfg = dosctl.load_system()
    >>> r = detection_aware_attack(cfg.designs["shared"], "udp", None, cfg.region("shared"),
    ...                            budget=0.9, steps=50, burn_in=10)
    >>> bool(r.feasible and r.alarm_probability <= 0.9 + ALARM_TOL)
    True
    """
    problem = _entrance(design, protocol, x, region, check_probability("budget", budget), steps,
                        burn_in, epsilon_schedule, relative)
    return _solve_iid_budget(problem, grid=grid, refine=refine)


def detection_tradeoff(
    design: MPCDesign,
    protocol: Protocol | str,
    x: Any,
    region: DetectionRegion,
    budgets: Iterable[float],
    *,
    steps: int,
    burn_in: int = 0,
    epsilon_schedule: EpsilonSchedule | None = None,
    grid: int = 201,
    relative: bool = False,
    refine: bool = True,
) -> pd.DataFrame:
    """Cost increase of the detection-aware IID attack against the detection budget.

    One :func:`detection_aware_attack` per budget, sharing the alarm tables.  Budgets are
    solved in increasing order and each solve is also started from the previous solution
    (feasible for every larger budget), so the cost column is non-decreasing in the budget;
    a row can therefore exceed a lone call of :func:`detection_aware_attack` with the same
    budget when coordinate ascent stops early there (independent channels only).

    Parameters
    ----------
    design, protocol, x, region : see :func:`detection_aware_attack`
        As for :func:`detection_aware_attack`.
    budgets : iterable of float
        Budgets ``delta`` in ``[0, 1]`` (absolute, or excess with ``relative=True``).
    steps, burn_in, epsilon_schedule, grid, relative, refine : see :func:`detection_aware_attack`
        As for :func:`detection_aware_attack`.

    Returns
    -------
    pandas.DataFrame
        One row per budget, in the given order, with the columns of
        :meth:`DetectionAwareAttack.to_pandas`.

    Raises
    ------
    ProbabilityError
        If a budget lies outside ``[0, 1]``.
    InputError
        If ``budgets`` is empty, and as for :func:`detection_aware_attack`.
    """
    bs = [check_probability("budget", b) for b in budgets]
    if not bs:
        raise InputError("budgets must hold at least one budget in [0, 1]; found none")
    problem = _entrance(design, protocol, x, region, bs[0], steps, burn_in, epsilon_schedule,
                        relative)
    prob = _problem(problem, grid)
    order = sorted(range(len(bs)), key=lambda i: bs[i])
    results: dict[int, DetectionAwareAttack] = {}
    warm: list[FloatArray] = []
    for i in order:
        res = _solve(prob, bs[i], bool(relative), bool(refine), warm)
        results[i] = res
        if res.feasible:
            warm = [np.atleast_1d(np.asarray(res.delivery, dtype=float))]
    return pd.DataFrame([results[i].as_dict() for i in range(len(bs))])
