r"""The budgeted jammer: at most ``n`` jammed transmissions in a run, the worst schedule certified.

Beyond the paper: the attacker model of Zhang, Cheng, Shi and Chen ("Optimal DoS attack
scheduling in wireless networked control system", IEEE TCST 24(3), 2016; "Optimal
denial-of-service attack scheduling with energy constraint", IEEE TAC 60(11), 2015).  A
jammer limited by energy jams at most ``n`` of the ``T`` transmissions of a run and chooses
which.  A jammed transmission is lost (delivery mean 0); every other one goes through the
nominal channel, whose own losses stay random (mean ``mu``).  On a shared channel a jammed
step loses every input; on independent channels the jammer picks inputs and steps, and the
budget bounds their total, or with ``per_input=True`` each input's count.  Options:

* ``window=w``: a duty cycle, at most ``n`` jammed in any ``w`` consecutive steps (per group);
* ``monitor`` and ``probability``: the schedule must keep the monitor's exact probability of
  an alarm by the end of the run at most ``probability``
  (:meth:`dosctl.DeliveryMonitor.alarm_probability`; a jammed transmission has mean 0): the
  attack problem's :class:`~dosctl.attacks.problem.AlarmBudget`, held by the constraint
  (``alarm``).  The certificate is monitor-aware (:mod:`dosctl.attacks.jamming.alarm`); when
  the search stops by a limit, the unmonitored jammer's bound (a relaxation) also holds.

The objective is the exact expected closed-loop cost of the run,
:func:`dosctl.expected_closed_loop_cost` ``(..., steps=T).terminal_cost`` (the cost
``dosctl reproduce`` reports, Section VII), multilinear in the per-step delivery means, so the
worst jamming is a vertex problem.  Families:

``"schedule"``
    The certified worst schedule: branch and bound with the moments' bounds
    (:mod:`dosctl.attacks.jamming.search`), started from the best block.
``"block"``
    The cited papers' structure: one consecutive block of jammed steps (one jammed set of
    inputs, any start and length the budget admits), by exact evaluation of every block.

The cost reported is recomputed by :func:`dosctl.expected_closed_loop_cost` at the returned
schedule, which :func:`dosctl.simulate` runs as it is (the result's ``delivery``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Self

import numpy as np

from ..._validate import as_bool, as_float, as_int, ensure_instance
from ...boxqp.solve import _single_thread_blas
from ...errors import InputError
from ...loop.moments import _initial_moments, expected_closed_loop_cost
from ...model.design import MPCDesign
from ...model.protocols import Protocol
from ...monitors import DeliveryMonitor
from ..problem import (
    AlarmBudget,
    AttackProblem,
    Constraint,
    register,
    solve,
    solver_options,
)
from .alarm import AlarmChain, alarm_chain
from .result import JammingAttack
from .search import LoopModel, SearchResult, best_blocks, branch_and_bound

__all__ = ["JammingBudget", "jamming_schedule", "loop_model"]


# ========================================================================== constraint
@dataclass(frozen=True)
class JammingBudget(Constraint):
    """At most ``count`` jammed transmissions in a run of ``steps`` steps.

    Parameters
    ----------
    count : int
        The budget ``n >= 0``.
    steps : int
        The run length ``T >= 1`` (the cost is the exact closed-loop cost of these steps).
    per_input : bool, optional
        Independent channels: bound each input's jammed transmissions by ``count`` instead of
        their total (default False).  A shared channel is one channel: the same budget.
    window : int or None, optional
        A duty cycle: at most ``count`` jammed in any ``window`` consecutive steps (``None``,
        default: ``count`` for the whole run).
    alarm : AlarmBudget or None, optional
        The operator's monitor and the jammer's alarm budget, the attack problem's
        :class:`~dosctl.attacks.problem.AlarmBudget` over the same ``steps``:
        ``P(alarm by step steps) <= alarm.probability`` (a probability, not relative),
        for a monitor with an exact alarm probability over ``steps``.
    """

    default_family: ClassVar[str] = "schedule"

    count: int
    steps: int
    per_input: bool = False
    window: int | None = None
    alarm: AlarmBudget | None = None

    @property
    def monitor(self) -> DeliveryMonitor | None:
        """The alarm budget's monitor (``None`` without one)."""
        return None if self.alarm is None else self.alarm.monitor

    @property
    def probability(self) -> float | None:
        """The alarm budget ``beta`` (``None`` without a monitor)."""
        return None if self.alarm is None else self.alarm.probability

    def check(self, design: MPCDesign) -> Self:
        """Counts integers, the window ``>= 1``, the alarm budget over the same run."""
        count = as_int("count", self.count, minimum=0)
        steps = as_int("steps", self.steps, minimum=1)
        window = None if self.window is None else as_int("window", self.window, minimum=1)
        alarm = self.alarm
        if alarm is not None:
            alarm = ensure_instance("alarm", alarm, AlarmBudget).check(design)
            if alarm.probability is None:
                raise InputError(
                    "probability (the alarm budget) is required with a monitor; found None"
                )
            if alarm.steps != steps or alarm.relative:
                raise InputError(
                    f"alarm must bound P(alarm by step {steps}) (steps={steps}, "
                    f"relative=False), the jammer's run; found steps={alarm.steps}, "
                    f"relative={alarm.relative}"
                )
            if not alarm.monitor.exact_available(steps):
                raise InputError(
                    f"monitor must have an exact alarm probability over steps={steps} (the "
                    f"search prunes on it); found {alarm.monitor!r} without one"
                )
        return replace(self, count=count, steps=steps, window=window,
                       per_input=as_bool("per_input", self.per_input), alarm=alarm)


# ============================================================================== solvers
def loop_model(problem: AttackProblem) -> LoopModel:
    """The search's model of a :class:`JammingBudget` problem."""
    con = problem.constraint
    assert isinstance(con, JammingBudget)
    d = problem.design
    plant = d.plant
    mean, cov = _initial_moments(d, problem.x0, problem.x_cov)
    mu = np.broadcast_to(np.asarray(plant.channel.mean, dtype=float), (plant.m,)).copy()
    return LoopModel.build(
        A=plant.A, B=plant.B, K=d._feedback_gain(problem.protocol), Q=d.Q,
        psi=np.diag(d.Psi)[:plant.m].copy(), Sw=plant.noise_cov,
        S0=np.outer(mean, mean) + cov, mu=mu, shared=bool(plant.shared_channel),
        per_input=con.per_input, steps=con.steps, count=con.count, window=con.window,
    )


class _Alarm:
    """The monitor's exact alarm probability of a schedule of choices (or a prefix)."""

    def __init__(self, model: LoopModel, monitor: DeliveryMonitor, budget: float) -> None:
        self.model, self.monitor, self.budget = model, monitor, budget

    def probability(self, choices: Any) -> float:
        table = self.model.p[np.asarray(choices, dtype=int)]
        if self.monitor.shared:
            table = table[:, :1]
        k = table.shape[0]
        return float(self.monitor.alarm_probability(table, k, method="exact").values[-1])

    def __call__(self, choices: Any) -> bool:
        return self.probability(choices) <= self.budget


def _result(problem: AttackProblem, model: LoopModel, res: SearchResult, family: str,
            method: str, tol: float, certify: bool, alarm: _Alarm | None) -> JammingAttack:
    con = problem.constraint
    assert isinstance(con, JammingBudget)
    d, p = problem.design, problem.protocol
    T = con.steps
    sched = np.asarray(res.schedule, dtype=int)
    delivery = model.p[sched]
    jam = model.choices[sched].astype(float)
    cost = expected_closed_loop_cost(d, p, delivery, x0=problem.x0, x_cov=problem.x_cov,
                                     steps=T).terminal_cost
    nominal = expected_closed_loop_cost(d, p, None, x0=problem.x0, x_cov=problem.x_cov,
                                        steps=T).terminal_cost
    if certify and math.isfinite(res.upper_bound):
        upper = max(res.upper_bound + 1e-12 * max(1.0, abs(res.upper_bound)), cost)
        gap = upper - cost
        certified = bool(res.complete and gap <= tol * max(1.0, abs(cost)))
    else:
        upper, gap, certified = math.nan, math.nan, False
    shared = bool(d.plant.shared_channel)
    jammed = float(jam[:, 0].sum()) if shared else float(jam.sum())
    return JammingAttack(
        delivery=delivery, expected_cost=cost, nominal_cost=nominal,
        cost_increase=cost - nominal, certified=certified, upper_bound=upper, gap=gap,
        method=method, protocol=p, jamming=jam, expected_jammed=jammed,
        limit=float(con.count), per_input=con.per_input, family=family, shared=shared,
        nodes=int(res.nodes), solve_time=float(res.seconds), window=con.window,
        alarm_probability=math.nan if alarm is None else alarm.probability(sched),
        alarm_budget=math.nan if con.probability is None else float(con.probability),
    )


def _setup(problem: AttackProblem) -> tuple[LoopModel, _Alarm | None]:
    con = problem.constraint
    assert isinstance(con, JammingBudget)
    model = loop_model(problem)
    alarm = None
    if con.monitor is not None:
        assert con.probability is not None
        alarm = _Alarm(model, con.monitor, con.probability)
    return model, alarm


def _blocks(model: LoopModel, alarm: _Alarm | None) -> SearchResult:
    res, _ = best_blocks(model, alarm)
    if not math.isfinite(res.value):
        assert alarm is not None
        raise InputError(
            f"probability {alarm.budget!r}: no schedule meets the alarm budget, neither no "
            f"jamming (false-alarm probability {alarm.probability(res.schedule):.6g} over "
            f"steps={model.steps}) nor any single block; expected a budget at least the "
            "false-alarm probability"
        )
    return res


@register(JammingBudget, "schedule")
def _solve_schedule(
    problem: AttackProblem,
    *,
    tol: float = 1e-6,
    max_nodes: int = 1_000_000,
    time_limit: float | None = None,
) -> JammingAttack:
    """The ``"schedule"`` family: the certified worst schedule (branch and bound)."""
    tol, max_nodes, time_limit = solver_options(tol, max_nodes, time_limit)
    with _single_thread_blas():
        model, alarm = _setup(problem)
        start = _blocks(model, alarm)
        chain, groups, profile = None, None, None
        if alarm is not None:
            g = model.cost.shape[1]
            jmax = int(max(model.remaining(0, np.zeros(g, int)).max(), 0))
            chain = alarm_chain(alarm.monitor, model.steps, alarm.budget, jmax)
            dim = alarm.monitor.dim
            groups = np.arange(dim) if g == dim and g > 1 else np.zeros(dim, int)
            if isinstance(chain, AlarmChain) and g == 1 and model.window >= model.steps:
                profile = chain.profile(model.count, groups)
        res = branch_and_bound(model, tol=tol, max_nodes=max_nodes, time_limit=time_limit,
                               incumbent=(start.value, start.schedule), alarm=chain,
                               groups=groups, profile=profile)
        if alarm is not None and not res.complete:
            # the jammer without the monitor is a relaxation: its bound holds too
            free = branch_and_bound(model, tol=tol, max_nodes=max_nodes,
                                    time_limit=time_limit)
            res.upper_bound = min(res.upper_bound, free.upper_bound)
            res.seconds += free.seconds
    res.seconds += start.seconds
    how = "complete" if res.complete else "stopped by its limit"
    return _result(problem, model, res, "schedule",
                   f"branch-and-bound ({how}, {res.nodes} nodes, from the best block)", tol,
                   True, alarm)


@register(JammingBudget, "block")
def _solve_block(problem: AttackProblem, *, tol: float = 1e-6) -> JammingAttack:
    """The ``"block"`` family: the best single consecutive block, by exact enumeration."""
    tol = as_float("tol", tol, minimum=0.0, strict_minimum=True)
    with _single_thread_blas():
        model, alarm = _setup(problem)
        res = _blocks(model, alarm)
    return _result(problem, model, res, "block",
                   f"blocks (every block evaluated exactly: {res.nodes})", tol, True, alarm)


# ============================================================================ entrance
def jamming_schedule(
    design: MPCDesign,
    protocol: Protocol | str,
    count: int,
    steps: int,
    *,
    x0: Any = None,
    x_cov: Any = None,
    per_input: bool = False,
    window: int | None = None,
    monitor: DeliveryMonitor | None = None,
    probability: float | None = None,
    family: str = "schedule",
    tol: float = 1e-6,
    max_nodes: int = 1_000_000,
    time_limit: float | None = None,
) -> JammingAttack:
    r"""The worst schedule of at most ``count`` jammed transmissions in ``steps``, certified.

    Maximises the exact expected closed-loop cost of the run
    (:func:`dosctl.expected_closed_loop_cost`, Section VII's terminal cost) over jamming
    schedules (module docstring; :class:`JammingBudget`).

    Parameters
    ----------
    design : MPCDesign
        The operator's design (its plant says whether the channel is shared).
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    count : int
        The budget ``n >= 0`` of jammed transmissions.
    steps : int
        The run length ``T >= 1``.
    x0, x_cov : array_like, optional
        The initial state's mean and covariance, as for
        :func:`dosctl.expected_closed_loop_cost` (``None``: the plant's distribution).
    per_input : bool, optional
        Bound each input's jammed transmissions (independent channels).
    window : int, optional
        At most ``count`` jammed in any ``window`` consecutive steps.
    monitor : DeliveryMonitor, optional
        A monitor with an exact alarm probability; ``probability`` its alarm budget.
    probability : float, optional
        ``P(alarm by step steps) <= probability`` (with ``monitor``).
    family : {"schedule", "block"}, optional
        The certified worst schedule (default) or the best consecutive block.
    tol : float, optional
        Relative optimality tolerance of the certificate.
    max_nodes, time_limit : optional
        Limits of the branch and bound (its bound stays valid when one stops it).

    Returns
    -------
    JammingAttack
        The schedule (``delivery``, ``jamming``), its exact cost and certificate.

    Raises
    ------
    InputError
        A bad count, steps, window, flag, monitor, budget or option; an alarm budget that no
        schedule meets.
    """
    if monitor is None and probability is not None:
        raise InputError(
            f"probability (an alarm budget) needs a monitor; found probability={probability!r} "
            "and monitor=None"
        )
    if monitor is not None and probability is None:
        raise InputError("probability (the alarm budget) is required with a monitor; found None")
    alarm = None if monitor is None else AlarmBudget(monitor, probability, steps)
    problem = AttackProblem(
        design, protocol, x0,
        JammingBudget(count, steps, per_input=per_input, window=window, alarm=alarm),
        x_cov=x_cov, state_name="x0",
    )
    opts: dict[str, Any] = {"tol": tol}
    if family == "schedule":
        opts.update(max_nodes=max_nodes, time_limit=time_limit)
    res = solve(problem, family, **opts)
    assert isinstance(res, JammingAttack)
    return res

