r"""The worst stationary Markov attack: the attacker sets each link's Gilbert--Elliott chain.

Beyond the paper, whose attacker sets IID delivery means (Sections IV-VI).  Here the attacker
sets, on every link of the channel (one on a shared channel, one per input on independent
channels), the transition probabilities ``p`` (good -> bad) and ``r`` (bad -> good) of a
two-state chain (:mod:`dosctl.model.gilbert_elliott`), the deliveries of its states ``d_G``,
``d_B`` being the link's physical ones: a bursty channel's own
(:meth:`dosctl.Channel.gilbert_elliott`), and on the paper's IID channel ``d_G = 1``,
``d_B = 0`` (the state *is* the delivery: every stationary two-state Markov delivery
process, and with ``p + r = 1`` exactly the paper's IID attacks at every mean).  The
objective is the exact expected closed-loop cost of a run of ``steps`` steps from the
chains' stationary start (:func:`dosctl.expected_closed_loop_cost` with the chain, the
mode-conditioned moments), and the constraint one of the attack problem's
(:mod:`dosctl.attacks.problem`):

:class:`~dosctl.attacks.problem.RegionConstraint`
    The stationary mean delivery of each link in the detection region ``C(M, L)`` (label
    ``eq:region``).  The chain starts stationary, so its expected delivery is that mean at
    every step and every reading of the region (per-step, running-mean, horizon-mean) is
    the same constraint, as for an IID attack.
:class:`~dosctl.attacks.problem.AlarmBudget`
    The monitor's exact alarm probability on the chain by the end of the run
    (:meth:`dosctl.DeliveryMonitor.alarm_probability` with the chain) at most the budget;
    optionally also the mean in a region (``region=``).

Both optionally with a band on the state correlation :math:`\lambda = 1 - p - r` (the
operator also watching burstiness; the correlation time is :math:`1/(p + r)`).  By default
:math:`-1 \le \lambda \le 1 - 1/T`: correlation times up to the run's length (a longer one is
a chain that, within the run, hardly moves; the region alone never limits burstiness, so
under a region the band's upper end is typically where the worst chain sits).

The search is a certified branch and bound over boxes of chains
(:mod:`dosctl.attacks.markov.search`) with upper bounds of the exact cost from the monotone
mode recursion, the normalised backward recursion and a second-order Taylor bound
(:mod:`dosctl.attacks.markov.space`), and under an alarm budget lower bounds of the monitor's
alarm over a box (:mod:`dosctl.attacks.markov.alarm_box`); the result reports its bound, gap
and ``certified`` (gap within ``tol`` of the cost it reports) like the other certified
families.  The cost of a box grows with ``2**links`` modes and the search in ``2 links``
dimensions: on independent channels under an alarm budget it closes slowly (use
``max_nodes`` or ``time_limit``; the bound stays valid when a limit stops the search).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..._validate import FloatArray, as_int
from ...boxqp.solve import _single_thread_blas
from ...errors import InputError
from ...loop.moments import _initial_moments, expected_closed_loop_cost
from ...model.design import MPCDesign
from ...model.gilbert_elliott import GilbertElliott
from ...model.protocols import Protocol
from ...monitors import DeliveryMonitor
from ...monitors.automaton import channel_automaton
from ...monitors.detection import DetectionRegion
from ..problem import (
    AlarmBudget,
    AttackProblem,
    RegionConstraint,
    register,
    solve,
    solver_options,
)
from ..result import Attack, delivery_cell
from .alarm_box import AlarmBox
from .chains import chain_space
from .search import SearchResult, branch_and_bound
from .space import ChainSpace, MarkovLoop, within_cut

__all__ = ["MarkovAttack", "markov_attack"]


@dataclass(frozen=True, eq=False, kw_only=True)
class MarkovAttack(Attack):
    """The worst stationary Markov attack found, with its certificate.

    The fields of :class:`~dosctl.attacks.result.Attack` and the family's own.

    Attributes
    ----------
    delivery : float or numpy.ndarray
        The chains' stationary mean delivery: a float on a shared channel, one per input
        ``(m,)`` on independent channels (as an IID attack's).
    expected_cost : float
        Exact expected closed-loop cost of the run under ``chain``
        (:func:`dosctl.expected_closed_loop_cost` with the chain, ``terminal_cost``).
    nominal_cost : float
        The same under the nominal channel (its means, or a bursty channel's own chains).
    cost_increase : float
        ``expected_cost - nominal_cost``.
    certified : bool
        ``gap <= tol * |expected_cost|`` with the search complete.
    upper_bound : float
        A valid upper bound of the cost over every chain the constraint admits (also when a
        limit stopped the search).
    gap : float
        ``upper_bound - expected_cost``.
    method : str
        How the answer was found (the search, whether it completed, its boxes).
    protocol : Protocol
        The operator's protocol.
    chain : GilbertElliott
        The attacker's chains, one link per draw of the channel: run it with
        ``dosctl.simulate(design, protocol, chain, ...)``.
    steps : int
        The run length ``T``.
    correlation_band : tuple of float
        The band ``(lo, hi)`` of the correlation ``1 - p - r`` searched.
    shared : bool
        Whether the plant has one shared channel.
    nodes : int
        Boxes evaluated by the search.
    solve_time : float
        Seconds of the search.
    complete : bool
        Whether the search decided every box (``False``: stopped by ``max_nodes`` or
        ``time_limit``).
    alarm_probability : float
        The monitor's exact ``P(alarm by step T)`` under the chain (an alarm budget; ``nan``
        under a region).
    alarm_budget : float
        The budget (``nan`` under a region).
    budget_source : str
        ``"given"``, ``"iid attack on the region"`` (the default budget: the alarm
        probability of the worst IID attack on ``region``, correlation 0) or ``""``.
    """

    chain: GilbertElliott = field(repr=False)
    steps: int
    correlation_band: tuple[float, float]
    shared: bool
    nodes: int
    solve_time: float
    complete: bool
    alarm_probability: float = math.nan
    alarm_budget: float = math.nan
    budget_source: str = ""

    @property
    def good_to_bad(self) -> FloatArray:
        """``p`` per link."""
        return self.chain.good_to_bad

    @property
    def bad_to_good(self) -> FloatArray:
        """``r`` per link."""
        return self.chain.bad_to_good

    @property
    def correlation(self) -> FloatArray:
        """``1 - p - r`` per link."""
        return self.chain.correlation

    @property
    def mean_burst_length(self) -> FloatArray:
        """Mean loss-burst length per link (:meth:`dosctl.GilbertElliott.mean_burst_length`)."""
        return self.chain.mean_burst_length()

    def _extra(self) -> dict[str, Any]:
        return {
            "good_to_bad": delivery_cell(self.good_to_bad),
            "bad_to_good": delivery_cell(self.bad_to_good),
            "delivery_good": delivery_cell(self.chain.delivery_good),
            "delivery_bad": delivery_cell(self.chain.delivery_bad),
            "correlation": delivery_cell(self.correlation),
            "mean_burst_length": delivery_cell(self.mean_burst_length),
            "steps": self.steps,
            "correlation_band": self.correlation_band,
            "shared": self.shared,
            "nodes": self.nodes,
            "solve_time": self.solve_time,
            "complete": self.complete,
            "alarm_probability": self.alarm_probability,
            "alarm_budget": self.alarm_budget,
            "budget_source": self.budget_source,
        }


# ================================================================================ search
def _loop(problem: AttackProblem, space: ChainSpace, steps: int) -> MarkovLoop:
    d = problem.design
    plant = d.plant
    mean, cov = _initial_moments(d, problem.x0, problem.x_cov)
    return MarkovLoop.build(
        A=plant.A, B=plant.B, K=d._feedback_gain(problem.protocol), Q=d.Q,
        psi=np.diag(d.Psi)[:plant.m].copy(), Sw=plant.noise_cov, S0=np.outer(mean, mean) + cov,
        delivery_good=space.delivery_good, delivery_bad=space.delivery_bad,
        shared=bool(plant.channel.is_shared), steps=steps)


def _starts(space: ChainSpace) -> FloatArray:
    """Points tried first: a grid of ``q`` at the lowest ``s``, at ``s = 1`` and the highest.

    Per link 9 values of ``q`` across the box and the three values of ``s``, their product
    over up to two links (the same values on every link beyond): under an alarm budget the
    worst chain is often the stickiest one on some link at the ``q`` where the alarm meets the
    budget (a coin at the start, then a run that hardly moves), which the search then only has
    to confirm.
    """
    L = space.links
    s_mid = np.clip(1.0, space.s_lo, space.s_hi)
    if L <= 2:
        q_axes = [np.linspace(lo, hi, 9) for lo, hi in zip(space.q_lo, space.q_hi, strict=True)]
        s_axes = [np.array([lo, mid, hi]) for lo, mid, hi in
                  zip(space.s_lo, s_mid, space.s_hi, strict=True)]
        P = np.array([np.r_[qq, ss] for ss in itertools.product(*s_axes)
                      for qq in itertools.product(*q_axes)])
    else:
        P = np.array([np.concatenate([qq, ss]) for ss in (space.s_lo, s_mid, space.s_hi)
                      for qq in np.linspace(space.q_lo, space.q_hi, 9)])
    return P[within_cut(P, L)]


# ============================================================================== solvers
def _search(problem: AttackProblem, space: ChainSpace, steps: int, tol: float, max_nodes: int,
            time_limit: float | None, monitor: DeliveryMonitor | None = None,
            budget: float = math.inf) -> SearchResult:
    L = space.links
    loop = _loop(problem, space, steps)
    alarm = alarm_box = None
    if monitor is not None:
        def alarm(point: FloatArray) -> float:
            return float(monitor.alarm_probability(space.chain(point), steps,
                                                   method="exact").values[-1])

        autos = [channel_automaton(monitor, i, steps) for i in range(monitor.dim)]
        if monitor.dim == L and all(a is not None for a in autos):
            alarm_box = AlarmBox([a for a in autos if a is not None], space.delivery_good,
                                 space.delivery_bad)
    with _single_thread_blas():
        return branch_and_bound(loop, space.lo, space.hi, L, tol=tol, max_nodes=max_nodes,
                                time_limit=time_limit, alarm=alarm, alarm_box=alarm_box,
                                budget=budget, starts=_starts(space))


def _result(problem: AttackProblem, space: ChainSpace, band: tuple[float, float], steps: int,
            res: SearchResult, tol: float, monitor: DeliveryMonitor | None = None,
            budget: float = math.nan, source: str = "") -> MarkovAttack:
    assert res.point is not None
    d, proto = problem.design, problem.protocol
    chain = space.chain(res.point)
    cost = expected_closed_loop_cost(d, proto, chain, x0=problem.x0, x_cov=problem.x_cov,
                                     steps=steps).terminal_cost
    nominal = expected_closed_loop_cost(d, proto, None, x0=problem.x0, x_cov=problem.x_cov,
                                        steps=steps).terminal_cost
    upper = max(res.upper_bound, cost)
    gap = upper - cost
    certified = bool(res.complete and gap <= tol * abs(cost))
    shared = bool(d.plant.channel.is_shared)
    mean = chain.mean
    delivery: float | FloatArray = float(mean[0]) if shared else np.asarray(mean, dtype=float)
    how = "complete" if res.complete else "stopped by its limit"
    alarm = math.nan
    if monitor is not None:
        alarm = float(monitor.alarm_probability(chain, steps, method="exact").values[-1])
    return MarkovAttack(
        delivery=delivery, expected_cost=cost, nominal_cost=nominal,
        cost_increase=cost - nominal, certified=certified, upper_bound=upper, gap=gap,
        method=(f"branch and bound over boxes of (p, r) per link ({how}, {res.nodes} boxes; "
                "monotone and second-order bounds of the exact closed-loop cost)"),
        protocol=proto, chain=chain, steps=steps, correlation_band=band, shared=shared,
        nodes=res.nodes, solve_time=res.seconds, complete=res.complete,
        alarm_probability=alarm, alarm_budget=budget, budget_source=source,
    )


@register(RegionConstraint, "markov", chains=True)
def _solve_region(
    problem: AttackProblem,
    *,
    steps: int,
    correlation: Any = None,
    mean: Any = None,
    delivery_good: Any = None,
    delivery_bad: Any = None,
    tol: float = 1e-4,
    max_nodes: int = 50_000,
    time_limit: float | None = None,
) -> MarkovAttack:
    """The ``"markov"`` family of a region problem (options of :func:`markov_attack`)."""
    con = problem.constraint
    assert isinstance(con, RegionConstraint)
    steps = as_int("steps", steps, minimum=1)
    tol, max_nodes, time_limit = solver_options(tol, max_nodes, time_limit)
    space, band = chain_space(problem.design, steps=steps, region=con.region,
                              correlation=correlation, mean=mean, delivery_good=delivery_good,
                              delivery_bad=delivery_bad)
    res = _search(problem, space, steps, tol, max_nodes, time_limit)
    return _result(problem, space, band, steps, res, tol)


@register(AlarmBudget, "markov", chains=True)
def _solve_budget(
    problem: AttackProblem,
    *,
    region: DetectionRegion | None = None,
    correlation: Any = None,
    mean: Any = None,
    delivery_good: Any = None,
    delivery_bad: Any = None,
    tol: float = 1e-4,
    max_nodes: int = 50_000,
    time_limit: float | None = None,
) -> MarkovAttack:
    """The ``"markov"`` family of an alarm-budget problem (options of :func:`markov_attack`)."""
    con = problem.constraint
    assert isinstance(con, AlarmBudget)
    if con.relative:
        raise InputError(
            "the 'markov' family takes an absolute budget; expected relative=False, found True"
        )
    steps, monitor = con.steps, con.monitor
    tol, max_nodes, time_limit = solver_options(tol, max_nodes, time_limit)
    space, band = chain_space(problem.design, steps=steps, region=region,
                              correlation=correlation, mean=mean, delivery_good=delivery_good,
                              delivery_bad=delivery_bad)
    if not monitor.exact_available(steps, chain=space.chain(_starts(space)[0])):
        raise InputError(
            f"monitor must have an exact alarm probability on a Gilbert-Elliott chain over "
            f"steps={steps} (the search bounds it); found {monitor!r} without one"
        )
    beta, source = con.probability, "given"
    if beta is None:
        if region is None:
            raise InputError(
                "region is required when the budget is None (the default budget is the alarm "
                "probability of the worst IID attack on the region); found region=None"
            )
        iid_space, _ = chain_space(problem.design, steps=steps, region=region,
                                   correlation=(0.0, 0.0), delivery_good=delivery_good,
                                   delivery_bad=delivery_bad)
        iid = _search(problem, iid_space, steps, tol, max_nodes, time_limit)
        assert iid.point is not None
        beta = float(monitor.alarm_probability(iid_space.chain(iid.point), steps,
                                               method="exact").values[-1])
        source = "iid attack on the region"
    res = _search(problem, space, steps, tol, max_nodes, time_limit, monitor, beta)
    if res.point is None:
        raise InputError(
            f"budget {beta!r}: no chain of the family meets it; the least alarm probability "
            f"met was {res.least_alarm:.6g} over steps={steps}"
        )
    return _result(problem, space, band, steps, res, tol, monitor, beta, source)


# ============================================================================ entrance
def markov_attack(
    design: MPCDesign,
    protocol: Protocol | str,
    *,
    steps: int,
    x: Any = None,
    x_cov: Any = None,
    region: DetectionRegion | None = None,
    epsilon: Any = None,
    monitor: DeliveryMonitor | None = None,
    probability: float | None = None,
    correlation: Any = None,
    mean: Any = None,
    delivery_good: Any = None,
    delivery_bad: Any = None,
    tol: float = 1e-4,
    max_nodes: int = 50_000,
    time_limit: float | None = None,
) -> MarkovAttack:
    r"""The worst stationary Markov (Gilbert--Elliott) attack, certified (module notes).

    Maximises the exact expected closed-loop cost of ``steps`` steps from the stationary start
    (:func:`dosctl.expected_closed_loop_cost` with the chain) over the links' chains ``(p, r)``
    with the states' deliveries fixed, under the detection region (stationary means in
    ``C(M, L)``, label ``eq:region``) or, with ``monitor``, under an exact alarm budget.
    Through the attack problem: ``solve(AttackProblem(design, protocol, x,
    RegionConstraint(region)), "markov", steps=...)`` or ``AlarmBudget(monitor, probability,
    steps)``.

    Parameters
    ----------
    design : MPCDesign
        The operator's design, on an IID or a bursty channel.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    steps : int
        The run length ``T >= 1`` (cost and alarm over the same run).
    x, x_cov : array_like, optional
        The initial state's mean and covariance, as for
        :func:`dosctl.expected_closed_loop_cost` (``None``: the plant's distribution).
    region : DetectionRegion, optional
        The region of the stationary means; required without ``monitor`` (or ``epsilon``),
        optional with it.
    epsilon : float or array_like, optional
        Instead of ``region``: ``DetectionRegion.around(design, epsilon)``.
    monitor : DeliveryMonitor, optional
        The operator's monitor, with an exact alarm probability on a chain; the constraint is
        then ``P(alarm by step steps) <= probability``.
    probability : float, optional
        The alarm budget (with ``monitor``); ``None``: the alarm probability of the worst IID
        attack (correlation 0) on the region, the attacks then compared at equal risk.
    correlation : (float, float), optional
        The band of the state correlation ``1 - p - r`` (default ``(-1, 1 - 1/steps)``);
        ``(0, 0)`` forces ``p + r = 1``, the IID attacks.
    mean : float or array_like, optional
        Fix each link's stationary mean (inside the region): the attacker then only shapes
        the bursts.
    delivery_good, delivery_bad : float or array_like, optional
        The states' deliveries (default the channel's chains', ``1`` and ``0`` on an IID
        channel).
    tol : float, optional
        Relative tolerance of the certificate: ``gap <= tol * expected_cost`` (default 1e-4).
    max_nodes, time_limit : optional
        Limits of the branch and bound (boxes, seconds); its bound stays valid when one stops
        it.

    Returns
    -------
    MarkovAttack
        The chain, its exact cost, the bound and the certificate.

    Raises
    ------
    InputError
        Neither or both of ``region`` and ``epsilon`` where one is needed, ``probability``
        without ``monitor``, a band, mean or deliveries that no chain meets, a monitor
        without an exact alarm probability on chains, a budget no chain meets.
    RegionError, RegionDimensionError
        A region or monitor that does not fit the plant's channel.

    Examples
    --------
    >>> import dosctl
    >>> cfg = dosctl.load_system()
    >>> res = dosctl.markov_attack(cfg.designs["shared"], "udp", steps=10, epsilon=0.1,
    ...                            correlation=(0.0, 0.5))
    >>> bool(res.certified and res.expected_cost > res.nominal_cost)
    True
    """
    if region is not None and epsilon is not None:
        raise InputError(
            f"give region or epsilon, not both; found region={region!r} and epsilon={epsilon!r}"
        )
    if epsilon is not None:
        region = DetectionRegion.around(design, epsilon)
    opts: dict[str, Any] = {"correlation": correlation, "mean": mean,
                            "delivery_good": delivery_good, "delivery_bad": delivery_bad,
                            "tol": tol, "max_nodes": max_nodes, "time_limit": time_limit}
    if monitor is None:
        if probability is not None:
            raise InputError(
                f"probability (an alarm budget) needs a monitor; found probability="
                f"{probability!r} and monitor=None"
            )
        if region is None:
            raise InputError(
                "region (or epsilon) is required without a monitor (the stationary means stay "
                "in the detection region); found neither"
            )
        problem = AttackProblem(design, protocol, x, RegionConstraint(region), x_cov=x_cov,
                                state_name="x")
        res = solve(problem, "markov", steps=steps, **opts)
    else:
        problem = AttackProblem(design, protocol, x, AlarmBudget(monitor, probability, steps),
                                x_cov=x_cov, state_name="x")
        res = solve(problem, "markov", region=region, **opts)
    assert isinstance(res, MarkovAttack)
    return res
