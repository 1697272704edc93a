r"""The worst attack against a delivery monitor under an exact alarm budget.

Beyond the paper.  The attacker fixes in advance a schedule of delivery means ``a_k`` (one
per step, per channel; one per step on a shared channel) over a run of ``T = steps`` steps and
solves

.. math::

    \max_{a \in [0, 1]^{T \times d}} J(a) = \sum_{k=0}^{T-1} E[l_k]
    \quad\text{s.t.}\quad P_a(\text{monitor alarms by step } T) \le \beta,

where ``J`` is the exact expected closed-loop cost of the run
(:func:`dosctl.expected_closed_loop_cost`, the ``terminal_cost`` ``dosctl reproduce``
reports; Section VII) and the alarm probability is the monitor's own exact dynamic programme
for time-varying means (:meth:`dosctl.DeliveryMonitor.alarm_probability`).  For a monitor
without an exact computation the constraint is the upper end of a seeded Monte Carlo
interval, and the result says so (``alarm_method = "monte_carlo"``).

The default budget is the monitor's detection probability of the paper's optimal IID attack on
the detection region (Theorems 1-2, labels ``thm1``/``thm2``; the attack ``dosctl reproduce``
runs, solved at the initial mean state), so attacks are compared at equal risk.  A given budget
is used as given.

Families
--------
``"iid"``
    One constant mean per channel.  Searched on a grid, polished by SLSQP and **certified**
    for exact monitors: cost and alarm are polynomials of degree ``<= T`` per channel mean,
    recovered by Chebyshev interpolation, and a box subdivision with second-order Taylor
    bounds gives an upper bound on the family's optimum
    (:mod:`dosctl.attacks.budget.structured`).
``"front-loaded"``
    All means 0 for ``d`` steps, then a constant mean ``c`` per channel, over ``d = 0..T``
    and ``c`` (``d = 0`` is IID); certified the same way, per ``d``.
``"schedule"``
    A free time-varying schedule: SLSQP on the exact cost (adjoint gradient) and the exact
    alarm probability, from the best structured optima and seeded perturbations, with exact
    one-coordinate moves (cost and alarm are affine in any one mean) to restore and polish
    (:mod:`dosctl.attacks.budget.schedule`), also from the worst deterministic schedule that
    never alarms.  Needs an exact monitor (otherwise its row is the best structured schedule,
    marked as not optimised).  Its ``upper_bound`` is the randomised attack's value: cost
    and alarm are multilinear in the means, so the Lagrangian of the budget is maximised at a
    deterministic schedule (:mod:`dosctl.attacks.budget.vertex`); ``"local"`` unless that
    bound meets the schedule found.
``"mixed"``
    The attacker who randomises (asked for; not in :data:`DEFAULT_FAMILIES`): a coin at the
    start, then a deterministic schedule, the worst silent one with probability
    ``1 - beta`` and the worst of all with probability ``beta``.  It does at least as well
    as any schedule of means, its cost and alarm are exact, and it is **certified** when
    both searches over deterministic schedules finish (monitors with an automaton: running
    mean, window, CUSUM, EWMA within its state limit).

Every schedule returned is accepted by the monitor's own computation (``P <= budget``
exactly, or the Monte Carlo upper end ``<= budget``); a point that an optimiser returns beyond
the budget is brought back by exact coordinate moves, else along the segment from an accepted
start.  The problem is
nonconvex: the overall ``certified`` is ``True`` only when every requested family is
certified, and ``upper_bound`` bounds the optimum over the union of the requested families
whenever each has a bound (the free schedule's is usually far above the schedule found:
``gap`` says by how much).

Over 500 lines for one reason: the result, the entrance and the runner of the families are
one attack; the families' machinery is in :mod:`dosctl.attacks.budget`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from .._validate import FloatArray, as_bool, as_int
from ..boxqp.solve import _single_thread_blas
from ..errors import DimensionError, InputError
from ..loop.before_alarm import cost_before_alarm
from ..model.design import MPCDesign
from ..model.protocols import Protocol
from ..monitors import AlarmProbability, DeliveryMonitor
from ..monitors.base import DEFAULT_CONFIDENCE, DEFAULT_REALIZATIONS
from ..monitors.detection import DetectionRegion, check_region
from .budget.alarm import AlarmModel
from .budget.cost import CostModel
from .budget.schedule import search_schedule
from .budget.structured import FamilyResult, search_structured
from .budget.vertex import MixedSearch, mixed_attack
from .named import iid_delivery
from .problem import AlarmBudget, AttackProblem, register
from .result import Attack, uncertified

__all__ = [
    "DEFAULT_FAMILIES",
    "FAMILIES",
    "MAX_STRUCTURED_CHANNELS",
    "VERTEX_NODES",
    "VERTEX_RTOL",
    "BudgetedAttack",
    "budgeted_attack",
]

#: The families of :func:`budgeted_attack`.
FAMILIES = ("iid", "front-loaded", "schedule", "mixed")
#: The families searched by default: the schedules of delivery means (``"mixed"`` is asked for).
DEFAULT_FAMILIES = ("iid", "front-loaded", "schedule")
#: Node limit of each of the two searches over deterministic schedules (a node limit, not a
#: time limit, so that a search it stops gives the same answer on every machine).
VERTEX_NODES = 200_000
#: Relative tolerance of those searches (below the certificates' ``certify_rtol``).
VERTEX_RTOL = 1e-5
#: Largest number of monitored channels of the gridded structured families.
MAX_STRUCTURED_CHANNELS = 3
_GRID = {1: 101, 2: 101, 3: 21}
_GRID_FRONT = {1: 41, 2: 21, 3: 9}


@dataclass(frozen=True, eq=False, kw_only=True)
class BudgetedAttack(Attack):
    """The worst schedule of delivery means found against a monitor under an alarm budget.

    The fields of :class:`~dosctl.attacks.result.Attack` and the family's own.

    Attributes
    ----------
    delivery : ndarray, shape (steps, m)
        True delivery means per step and input (equal columns on a shared channel).  For the
        ``"mixed"`` family the marginal means of the mixture (the attack is the mixture,
        ``components`` and ``weights``, not the product of these means).
    weights : ndarray, shape (k,)
        The attacker's coin: the probability of each component (``[1.0]`` for a schedule of
        means).
    components : ndarray, shape (k, steps, m)
        The schedules the coin chooses between (``delivery[None]`` for a schedule of means;
        deterministic 0/1 schedules for the ``"mixed"`` family); :func:`dosctl.simulate`
        draws one per realisation.
    expected_cost : float
        Exact expected closed-loop cost of the run (:func:`dosctl.expected_closed_loop_cost`,
        ``terminal_cost``).
    nominal_cost : float
        The same at the nominal means.
    cost_increase : float
        ``expected_cost - nominal_cost``.
    certified : bool
        ``True`` when every requested family is certified and ``gap`` is within the
        tolerance.
    upper_bound : float
        A bound on the optimum over the requested families, by the certificates' own
        arithmetic: the structured families' Chebyshev bounds and, for the free schedule, the
        randomised attack's value (:mod:`dosctl.attacks.budget.vertex`).  ``nan`` when some
        requested family has none (the free schedule against a monitor without an
        automaton).
    gap : float
        ``upper_bound - expected_cost`` (``nan`` with ``upper_bound``).
    method : str
        The winning family and how the families were searched.
    protocol : Protocol
        The operator's protocol.
    alarm_probability : float
        ``P(alarm by step steps)`` under ``delivery`` (Monte Carlo: the point estimate).
    alarm_method : {"exact", "monte_carlo"}
        How it was computed.
    alarm_interval : tuple of float
        Its interval (equal ends when exact); the constraint is on the upper end.
    budget : float
        ``beta``.
    budget_source : str
        ``"given"`` or ``"iid boundary attack"`` (the default budget).
    family : str
        The family of the winner.
    families : pandas.DataFrame
        One row per requested family: ``family, expected_cost, cost_increase,
        alarm_probability, alarm_method, certified, upper_bound, drop_steps, seconds, note,
        optimised`` (False: the family's search could not run on this monitor, e.g. the free
        schedule against a Monte Carlo monitor, and the row is its best start).
    steps : int
        Run length.
    monitor : DeliveryMonitor
        The monitor.
    """

    delivery: FloatArray
    weights: FloatArray
    components: FloatArray
    alarm_probability: float
    alarm_method: str
    alarm_interval: tuple[float, float]
    budget: float
    budget_source: str
    family: str
    families: pd.DataFrame
    steps: int
    monitor: DeliveryMonitor = field(repr=False)

    @property
    def schedule(self) -> FloatArray:
        """The means as the monitor sees them, shape (steps, monitor.dim)."""
        return self.delivery[:, :1].copy() if self.monitor.shared else self.delivery.copy()

    def _extra(self) -> dict[str, Any]:
        return {
            "steps": self.steps,
            "monitor": repr(self.monitor),
            "budget": self.budget,
            "budget_source": self.budget_source,
            "family": self.family,
            "alarm_probability": self.alarm_probability,
            "alarm_method": self.alarm_method,
            "alarm_ci_low": self.alarm_interval[0],
            "alarm_ci_high": self.alarm_interval[1],
        }

    def verify(
        self,
        realizations: int = DEFAULT_REALIZATIONS,
        seed: int = 0,
        confidence: float = DEFAULT_CONFIDENCE,
    ) -> AlarmProbability:
        """Monte Carlo of the same monitor under ``delivery`` (an independent check).

        Parameters
        ----------
        realizations : int, optional
            Runs (default 20000).
        seed : int, optional
            Seed (default 0).
        confidence : float, optional
            Level of the Clopper-Pearson interval (default 0.99).

        Returns
        -------
        AlarmProbability
            ``method = "monte_carlo"``; ``.ci_high[-1] >= alarm_probability`` is expected at
            the interval's confidence, and ``.contains`` compares with exact values.
        """
        return self.monitor.alarm_probability(
            self.schedule,
            self.steps,
            method="monte_carlo",
            realizations=realizations,
            seed=seed,
            confidence=confidence,
        )


# =========================================================================== checks
def _check_families(families: Any) -> tuple[str, ...]:
    if isinstance(families, str):
        families = (families,)
    try:
        fams = tuple(families)
    except TypeError:
        raise InputError(
            f"families must be a sequence of names from {FAMILIES}; found {families!r}"
        ) from None
    if not fams:
        raise InputError(f"families must name at least one of {FAMILIES}; found none")
    for f in fams:
        if f not in FAMILIES:
            raise InputError(f"families: unknown family {f!r}; expected one of {FAMILIES}")
    if len(set(fams)) != len(fams):
        raise InputError(f"families must not repeat a name; found {list(fams)}")
    return fams


def _row(name: str, r: FamilyResult, nominal: float) -> dict[str, Any]:
    ap = r.alarm
    return {
        "family": name,
        "expected_cost": r.cost,
        "cost_increase": r.cost - nominal,
        "alarm_probability": float(ap.values[-1]) if isinstance(ap, AlarmProbability) else np.nan,
        "alarm_method": ap.method if isinstance(ap, AlarmProbability) else "",
        "certified": r.status == "certified",
        "upper_bound": r.upper_bound,
        "drop_steps": r.drop_steps,
        "seconds": r.seconds,
        "note": r.note,
        "optimised": r.optimised,
    }


def _run_families(
    cost: CostModel,
    alarm: AlarmModel,
    beta: float,
    fams: tuple[str, ...],
    steps: int,
    dim: int,
    grid_iid: int,
    grid_front: int,
    tol: float,
    extra: list[FloatArray],
    random_starts: int,
    seed: int,
    schedule_iterations: int,
    progress: bool | None,
    vertex_nodes: int,
) -> dict[str, FamilyResult]:
    """The requested families' results, in the order iid, front-loaded, schedule, mixed."""
    results: dict[str, FamilyResult] = {}
    bar = tqdm(
        total=len(fams), desc="budgeted_attack", unit="family", leave=False,
        disable=None if progress is None or progress else True,
    )
    for name in ("iid", "front-loaded"):
        if name in fams:
            t0 = time.perf_counter()
            drops = [0] if name == "iid" else list(range(steps + 1))
            g = grid_iid if name == "iid" else grid_front
            r = search_structured(cost, alarm, beta, drops, g, tol, extra)
            r.seconds = time.perf_counter() - t0
            results[name] = r
            bar.update(1)
    exact = alarm.exact and all(
        alarm.channel(i, np.zeros(steps)) is not None for i in range(dim)
    )
    mix = None
    if exact and vertex_nodes > 0 and ("schedule" in fams or "mixed" in fams):
        t0 = time.perf_counter()
        mix = mixed_attack(cost, alarm.monitor, beta, tol=VERTEX_RTOL, max_nodes=vertex_nodes,
                           time_limit=None)
        mix_seconds = time.perf_counter() - t0
    if "schedule" in fams:
        t0 = time.perf_counter()
        starts = sorted(
            (r for r in results.values() if r.z is not None), key=lambda r: -r.cost
        )
        if mix is not None and math.isfinite(mix.silent.value):
            # the worst silent deterministic schedule never alarms: a start within budget
            starts.append(_evaluated(cost, alarm, mix.silent_schedule, "worst silent schedule"))
        if not starts:  # no structured start asked for: the IID family gives one
            s = search_structured(cost, alarm, beta, [0], grid_iid, tol, extra)
            starts = [s] if s.z is not None else []
        if starts and exact:
            r = search_schedule(
                cost, alarm, beta, [s.z for s in starts if s.z is not None],
                random_starts=random_starts, seed=seed, maxiter=schedule_iterations,
            )
        elif starts:
            best = starts[0]
            r = FamilyResult(best.z, best.cost, best.alarm, "local", np.nan, best.drop_steps,
                             "not optimised: the monitor has no exact alarm probability "
                             "(Monte Carlo gives no gradient); best structured start",
                             optimised=False)
        else:
            r = FamilyResult(None, np.nan, None, "local", np.nan, 0,
                             "no structured start meets the budget")
        r.seconds = time.perf_counter() - t0
        if mix is not None:  # the randomised attack's value bounds every schedule of means
            r.upper_bound = max(mix.upper_bound, r.cost)
            if mix.complete and r.upper_bound - r.cost <= tol:
                r.status = "certified"
            r.note += (f"; upper bound: the randomised attack's ({_searches(mix)})")
            r.seconds += mix_seconds
        results["schedule"] = r
        bar.update(1)
    if "mixed" in fams:
        results["mixed"] = _mixed_row(cost, alarm, mix, tol)
        if mix is not None:
            results["mixed"].seconds = mix_seconds
        bar.update(1)
    bar.close()
    return results


def _before_alarm(design: MPCDesign, proto: Protocol, mon: DeliveryMonitor, cost: CostModel,
                  r: FamilyResult, x0: Any, x_cov: Any) -> float:
    """The family's expected cost before the first alarm (a mixture: weighted)."""
    if r.z is None:
        return math.nan
    weights, comps = r.mixture if r.mixture is not None else (np.ones(1), r.z[None])
    try:
        return float(sum(
            w * cost_before_alarm(design, proto, mon, cost.table(z), steps=cost.steps, x0=x0,
                                  x_cov=x_cov).cost
            for w, z in zip(weights, comps, strict=True)))
    except InputError:  # no automaton, or its joint state beyond the limit
        return math.nan


def _searches(mix: MixedSearch) -> str:
    def one(name: str, r: Any) -> str:
        how = "complete" if r.complete else "stopped by its limit"
        return f"{name}: {how}, {r.nodes} nodes"
    return f"{one('silent', mix.silent)}; {one('worst', mix.worst)}"


def _evaluated(cost: CostModel, alarm: AlarmModel, z: FloatArray, note: str) -> FamilyResult:
    """A schedule of means with its exact cost and alarm (a start or a row)."""
    return FamilyResult(z, cost.reference_cost(cost.table(z)), alarm.evaluate(z), "local",
                        np.nan, 0, note)


def _mixed_row(cost: CostModel, alarm: AlarmModel, mix: MixedSearch | None,
               tol: float) -> FamilyResult:
    """The ``"mixed"`` family: the randomised attack, cost and alarm exact."""
    if mix is None:
        return FamilyResult(None, np.nan, None, "local", np.nan, 0,
                            "not searched: the monitor has no automaton (exact alarm "
                            "probability of every deterministic schedule), or vertex_nodes=0",
                            optimised=False)
    if not math.isfinite(mix.silent.value) and mix.weights.size > 1:
        # every deterministic schedule alarms: so does every schedule of means (P = 1)
        return FamilyResult(None, np.nan, None, "certified", -math.inf, 0,
                            "no deterministic schedule is silent: every attack alarms")
    w, comps = mix.weights, mix.components
    parts = [_evaluated(cost, alarm, z, "") for z in comps]
    value = float(sum(wi * p.cost for wi, p in zip(w, parts, strict=True)))
    probs = [p.alarm for p in parts]
    assert all(isinstance(p, AlarmProbability) for p in probs)
    values = np.sum([wi * p.values for wi, p in zip(w, probs, strict=True)  # type: ignore[union-attr]
                     ], axis=0)
    ap = AlarmProbability(values=values, method="exact", ci_low=values, ci_high=values)
    upper = max(mix.upper_bound, value)
    certified = mix.complete and upper - value <= tol
    note = (f"a coin at the start: {len(w)} deterministic schedule(s) with weights "
            f"{', '.join(f'{x:.6g}' for x in w)} ({_searches(mix)})")
    z = np.tensordot(w, comps, axes=1)  # the marginal means
    return FamilyResult(z, value, ap, "certified" if certified else "local", upper, 0, note,
                        mixture=(np.asarray(w, dtype=float), np.asarray(comps, dtype=float)))


# =========================================================================== entrance
def budgeted_attack(
    design: MPCDesign,
    protocol: Protocol | str,
    monitor: DeliveryMonitor,
    *,
    steps: int,
    budget: float | None = None,
    region: DetectionRegion | None = None,
    families: Sequence[str] = DEFAULT_FAMILIES,
    x0: Any = None,
    x_cov: Any = None,
    seed: int = 0,
    grid: int | None = None,
    certify_rtol: float = 1e-4,
    random_starts: int = 1,
    schedule_iterations: int = 150,
    realizations: int = DEFAULT_REALIZATIONS,
    confidence: float = DEFAULT_CONFIDENCE,
    progress: bool | None = None,
    vertex_nodes: int = VERTEX_NODES,
    before_alarm: bool = False,
) -> BudgetedAttack:
    r"""The worst schedule of delivery means against ``monitor`` with ``P(alarm by T) <= beta``.

    Parameters
    ----------
    design : MPCDesign
        The operator's design; its plant fixes the channel model.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    monitor : DeliveryMonitor
        The operator's monitor, of the plant's channel model (one statistic on a shared
        channel, ``m`` with independent channels).
    steps : int
        Run length ``T >= 1`` (cost and alarm over the same run).
    budget : float, optional
        ``beta`` in ``[0, 1]``.  ``None``: the monitor's detection probability of the paper's
        optimal IID attack on ``region`` (the Monte Carlo upper end for a monitor without an
        exact computation), so that the attack is compared at equal risk.
    region : DetectionRegion, optional
        The paper's detection region ``C(M, L)`` (label ``eq:region``); required when
        ``budget`` is ``None``.  Its IID attack is also a candidate of the ``"iid"`` family.
    families : sequence of str, optional
        Any of ``"iid"``, ``"front-loaded"``, ``"schedule"`` (module notes).
    x0, x_cov : array_like, optional
        Initial state as for :func:`dosctl.expected_closed_loop_cost` (``None``: the plant's
        ``x_mean`` and ``x_cov``); the IID attack of the default budget is solved at ``x0``
        (or ``x_mean``).
    seed : int, optional
        Seed of the schedule family's perturbed starts and of every Monte Carlo (default 0).
    grid : int, optional
        Grid points per channel of the IID search (default 101; 21 for three channels).  The
        front-loaded family searches ``max(2, grid // 5)`` points per channel and drop length
        (by default 41 on a shared channel, 21 for two channels, 9 for three).  The
        certificates subdivide from these grids.
    certify_rtol : float, optional
        A family is ``"certified"`` when its bound exceeds its value by at most
        ``certify_rtol * |nominal_cost|`` (default ``1e-4``).
    random_starts : int, optional
        Seeded perturbed starts of the schedule family (default 1).
    schedule_iterations : int, optional
        SLSQP iterations per start (default 150).
    realizations : int, optional
        Monte Carlo runs where no exact alarm probability exists (default 20000).
    confidence : float, optional
        Level of the Monte Carlo interval (default 0.99).
    progress : bool, optional
        A tqdm bar over the families (``None``: only on a terminal).
    vertex_nodes : int, optional
        Node limit of each of the two searches over deterministic schedules (the randomised
        attack and the free schedule's bound; default :data:`VERTEX_NODES`).  A search
        stopped by it leaves a valid, looser bound.  ``0``: no such search (the free schedule
        then has no bound and no start from the worst silent schedule, and ``"mixed"`` is not
        searched).
    before_alarm : bool, optional
        Add the column ``cost_before_alarm`` to ``families``: the exact expected cost
        accrued before the monitor's first alarm under each family's attack
        (:func:`dosctl.cost_before_alarm`; NaN where the monitor has no automaton or its
        joint state is too large).  Default False.

    Returns
    -------
    BudgetedAttack

    Raises
    ------
    InputError
        A bad argument (named in the message): ``steps < 1``, an unknown or repeated family,
        ``budget=None`` without ``region``, a monitor that is not a
        :class:`~dosctl.DeliveryMonitor`; or no schedule of the requested families meets the
        budget (the message gives the least alarm probability met).
    ProbabilityError
        ``budget`` outside ``[0, 1]``.
    DimensionError
        A monitor of another channel model or dimension than the plant; more than
        :data:`MAX_STRUCTURED_CHANNELS` channels for the structured families.
    RegionError
        ``region`` does not fit the plant's channel.

    Examples
    --------
    >>> import dosctl
    >>> cfg = dosctl.load_system()
    >>> mon = dosctl.RunningMeanMonitor(cfg.region("shared"), burn_in=10)
    >>> r = budgeted_attack(cfg.designs["shared"], "udp", mon, steps=50,
    ...                     region=cfg.region("shared"), families=("iid",))
    >>> (r.certified, r.alarm_probability <= r.budget)
    (True, True)
    """
    problem = AttackProblem(design, protocol, x0, AlarmBudget(monitor, budget, steps),
                            x_cov=x_cov, state_name="x0")
    return _solve_closed_loop(
        problem, region=region, families=families, seed=seed, grid=grid,
        certify_rtol=certify_rtol, random_starts=random_starts,
        schedule_iterations=schedule_iterations, realizations=realizations,
        confidence=confidence, progress=progress, vertex_nodes=vertex_nodes,
        before_alarm=before_alarm,
    )


@register(AlarmBudget, "closed-loop")
def _solve_closed_loop(
    problem: AttackProblem,
    *,
    region: DetectionRegion | None = None,
    families: Sequence[str] = DEFAULT_FAMILIES,
    seed: int = 0,
    grid: int | None = None,
    certify_rtol: float = 1e-4,
    random_starts: int = 1,
    schedule_iterations: int = 150,
    realizations: int = DEFAULT_REALIZATIONS,
    confidence: float = DEFAULT_CONFIDENCE,
    progress: bool | None = None,
    vertex_nodes: int = VERTEX_NODES,
    before_alarm: bool = False,
) -> BudgetedAttack:
    """The ``"closed-loop"`` family of an alarm-budget problem (options of the public function)."""
    con = problem.constraint
    assert isinstance(con, AlarmBudget)
    if con.relative:
        raise InputError(
            "the 'closed-loop' family takes an absolute budget; expected relative=False, "
            "found True"
        )
    if not isinstance(con.monitor, DeliveryMonitor):
        raise InputError(
            f"monitor must be a DeliveryMonitor; found {type(con.monitor).__name__} "
            f"{con.monitor!r}"
        )
    design, proto, mon, beta, steps = (problem.design, problem.protocol, con.monitor,
                                       con.probability, con.steps)
    x0, x_cov = problem.x0, problem.x_cov
    fams = _check_families(families)
    seed = as_int("seed", seed, minimum=0)
    random_starts = as_int("random_starts", random_starts, minimum=0)
    schedule_iterations = as_int("schedule_iterations", schedule_iterations, minimum=1)
    realizations = as_int("realizations", realizations, minimum=1)
    vertex_nodes = as_int("vertex_nodes", vertex_nodes, minimum=0)
    before_alarm = as_bool("before_alarm", before_alarm)
    if isinstance(certify_rtol, bool) or not isinstance(certify_rtol, (int, float)) or not (
        certify_rtol >= 0.0
    ):
        raise InputError(f"certify_rtol must be a number >= 0; found {certify_rtol!r}")
    if region is not None:
        region = check_region(region, design.plant.channel)
    if beta is None and region is None:
        raise InputError(
            "region is required when budget is None (the default budget is the detection "
            "probability of the paper's IID attack on the region); found region=None"
        )
    dim = mon.dim
    structured = [f for f in fams if f != "schedule"]
    if structured and dim > MAX_STRUCTURED_CHANNELS:
        raise DimensionError(
            f"the iid and front-loaded families grid at most {MAX_STRUCTURED_CHANNELS} "
            f"channels; found a monitor of {dim}"
        )
    grid_iid = _GRID[min(dim, 3)] if grid is None else as_int("grid", grid, minimum=2)
    grid_front = _GRID_FRONT[min(dim, 3)] if grid is None else max(2, grid // 5)

    cost = CostModel(design, proto, x0, x_cov, steps)
    alarm = AlarmModel(mon, steps, realizations=realizations, seed=seed, confidence=confidence)
    nominal = cost.reference_cost(cost.nominal_table)
    tol = certify_rtol * abs(nominal)
    extra: list[FloatArray] = []
    if region is not None:
        x_at = design.plant.x_mean if x0 is None else x0
        a = iid_delivery(design, proto, region, x_at)
        z_iid = np.tile(a[:dim] if not mon.shared else a[:1], (steps, 1))
        extra.append(z_iid)
    source = "given"
    if beta is None:
        beta = alarm.value(extra[0])
        source = "iid boundary attack"

    with _single_thread_blas():  # small matrices: BLAS threads only contend for the cores
        results = _run_families(
            cost, alarm, beta, fams, steps, dim, grid_iid, grid_front, tol, extra,
            random_starts, seed, schedule_iterations, progress, vertex_nodes,
        )

    table = pd.DataFrame([_row(n, results[n], nominal) for n in fams])
    if before_alarm:
        table["cost_before_alarm"] = [
            _before_alarm(design, proto, mon, cost, results[n], x0, x_cov) for n in fams]
    found = [(n, r) for n, r in results.items() if r.z is not None]
    if not found:
        raise InputError(
            f"budget {beta!r}: no schedule of the families {list(fams)} meets it "
            f"(alarm probability <= budget); found none"
        )
    name, win = max(found, key=lambda t: t[1].cost)
    bounds = [float(r.upper_bound) for r in results.values()]
    upper, gap = uncertified()
    if all(not math.isnan(b) for b in bounds):  # every family has a bound
        upper = max(max(bounds), win.cost)
        gap = upper - win.cost
    all_cert = (all(r.status == "certified" for r in results.values())
                and bool(gap <= tol))
    ap = win.alarm
    assert isinstance(ap, AlarmProbability) and win.z is not None
    how = ("every family certified" if all_cert else
           "a bound on every family, not within tolerance" if math.isfinite(gap) else
           "local search")
    method = f"{name} family (families searched: {', '.join(fams)}; {how})"
    weights, comps = (win.mixture if win.mixture is not None
                      else (np.ones(1), win.z[None]))
    return BudgetedAttack(
        weights=np.asarray(weights, dtype=float),
        components=np.array([cost.table(z) for z in comps]),
        delivery=cost.table(win.z),
        expected_cost=win.cost,
        nominal_cost=nominal,
        cost_increase=win.cost - nominal,
        certified=all_cert,
        upper_bound=upper,
        gap=gap,
        method=method,
        protocol=proto,
        alarm_probability=float(ap.values[-1]),
        alarm_method=ap.method,
        alarm_interval=(float(ap.ci_low[-1]), float(ap.ci_high[-1])),
        budget=beta,
        budget_source=source,
        family=name,
        families=table,
        steps=steps,
        monitor=mon,
    )
