r"""The randomised defence: the operator draws its monitor at random, the attacker randomises.

Beyond the paper.  The operator picks monitor ``i`` of a set with probability ``q_i`` (each
calibrated to the same false-alarm rate, so the mixture meets it too); the attacker knows
``q``, not the draw, and keeps the mixture's alarm probability
``sum_i q_i P_i <= beta``.  Against an attacker who randomises between deterministic schedules
(the family ``"mixed"`` of :func:`dosctl.budgeted_attack`, :mod:`dosctl.attacks.budget.vertex`),
with ``c(v)`` the exact cost of a deterministic schedule ``v`` and ``a_i(v) \in \{0, 1\}``
whether monitor ``i`` alarms on it, the attacker's value against ``q`` is
``V(q) = max_mu { E_mu c : sum_i q_i E_mu a_i <= beta }``, and Lagrangian duality with
``w = lambda q`` gives the game's value as one linear programme and its dual,

.. math::

    \min_q V(q) = \min_{w \ge 0,\, t} \; t + \beta \textstyle\sum_i w_i
    \;\text{ s.t. }\; t \ge c(v) - \textstyle\sum_i w_i a_i(v) \;\forall v
    \;=\; \max_{\mu \ge 0,\, \sum \mu = 1} \textstyle\sum_v \mu_v c(v)
    \;\text{ s.t. }\; \textstyle\sum_v \mu_v a_i(v) \le \beta \;\forall i,

the equilibrium mixture ``q = w / sum w`` and the attacker's best response ``mu`` (a
mixture that keeps every monitor's own budget).  The schedules enter by **column
generation**: for a set ``S`` of monitors, ``A_S`` is the worst deterministic schedule silent
for all of ``S`` (:func:`~dosctl.attacks.budget.vertex.vertex_search` on their automata), and
the dual constraint of every ``v`` is implied by ``t >= max_S (A_S - sum_{i \notin S} w_i)``.
A set not yet searched is bounded by the search of any subset of it (``A_S <= A_{S'}`` for
``S' \subseteq S``), so the loop stops with a **certificate**: the primal value (a mixture the
attacker can play against every ``q``) and the dual value (a ``q`` that holds every attacker
to it) within the tolerance, both by the searches' own bounds.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import linprog

from ..._validate import FloatArray, as_float, as_int, as_probability, ensure_instance
from ...errors import InputError
from ...model.design import MPCDesign
from ...model.protocols import Protocol, as_protocol
from ...monitors import DeliveryMonitor
from ..problem import check_monitor
from .cost import CostModel
from .vertex import Automaton, automata, vertex_model, vertex_search

__all__ = ["MAX_GAME_MONITORS", "DefenceGame", "randomised_defence", "solve_game"]

#: Most monitors of one game (the sets of monitors are enumerated).
MAX_GAME_MONITORS = 8


@dataclass(frozen=True)
class DefenceGame:
    """The randomised defence against the randomised attacker (module notes).

    Attributes
    ----------
    labels : list of str
        The monitors, in the order given.
    mixture : ndarray (k,)
        The operator's equilibrium probabilities ``q`` (uniform when no budget binds); when
        the searches leave the dual side above the best monitor played alone, that monitor
        (its guarantee is then the better one).
    value : float
        The game's value, the attacker's best cost against ``mixture`` (primal side).
    upper_bound : float
        The dual side: no randomised attacker gets more than this against ``mixture``.
    certified : bool
        ``upper_bound - value`` within the tolerance.
    pure : pandas.DataFrame
        Per monitor played alone: ``label``, ``value`` and ``upper_bound`` of
        ``(1 - beta) A_i + beta max(B, A_i)``.
    best_pure : str
        The monitor with the least value alone.
    response : pandas.DataFrame
        The attacker's best response: one row per schedule it plays, ``weight``, ``cost``
        and ``alarms`` (the monitors it alarms, comma-separated).
    schedules : ndarray (r, steps, dim)
        Those schedules (monitor-shaped 0/1 delivery means).
    nominal_cost : float
        The run's exact cost at the nominal means.
    budget : float
        ``beta``.
    searches : pandas.DataFrame
        One row per search over deterministic schedules: ``silent_for`` (the set of
        monitors kept silent, comma-separated; empty: no constraint), ``cost_increase`` and
        ``upper_increase`` of the worst such schedule (over ``nominal_cost``), ``complete``,
        ``nodes``, ``seconds``.
    """

    labels: list[str]
    mixture: FloatArray
    value: float
    upper_bound: float
    certified: bool
    pure: pd.DataFrame
    best_pure: str
    response: pd.DataFrame
    schedules: FloatArray
    nominal_cost: float
    budget: float
    searches: pd.DataFrame


def solve_game(costs: FloatArray, alarms: FloatArray, beta: float) -> tuple[
        float, FloatArray, float, FloatArray, float]:
    """The game on a finite set of schedules, primal and dual solved separately.

    Parameters
    ----------
    costs : ndarray (r,)
        ``c(v)`` per schedule.
    alarms : ndarray (k, r)
        Each monitor's alarm probability on each schedule (0/1 for deterministic ones; any
        probability is allowed).
    beta : float
        The budget.

    Returns
    -------
    (value, mu, dual_value, w, t)
        The attacker's LP (max over mixtures ``mu`` keeping every monitor's budget) and the
        operator's (min over ``w >= 0`` and ``t``); equal at optimality.
    """
    r = costs.size
    k = alarms.shape[0]
    prim = linprog(-costs, A_ub=alarms, b_ub=np.full(k, beta), A_eq=np.ones((1, r)),
                   b_eq=[1.0], bounds=[(0, None)] * r, method="highs")
    # variables (t, w_1..w_k): min t + beta sum w, t + sum_i w_i a_i(v) >= c(v)
    A = -np.hstack([np.ones((r, 1)), alarms.T])
    dual = linprog(np.concatenate([[1.0], np.full(k, beta)]), A_ub=A, b_ub=-costs,
                   bounds=[(None, None)] + [(0, None)] * k, method="highs")
    if prim.status != 0 or dual.status != 0:
        raise InputError(
            f"the game's linear programmes did not solve (status {prim.status}, "
            f"{dual.status}): {prim.message}; {dual.message}"
        )
    return (float(-prim.fun), np.asarray(prim.x), float(dual.fun), np.asarray(dual.x[1:]),
            float(dual.x[0]))


def _alarm_vector(autos: list[list[Automaton]], schedule: Any) -> FloatArray:
    """Whether each monitor alarms on a schedule of choice indices (its automata)."""
    out = np.zeros(len(autos))
    for i, chains in enumerate(autos):
        for a in chains:
            s = 0
            for k, c in enumerate(schedule):
                s = int(a.nxt[k][int(c), s])
                if s < 0:
                    out[i] = 1.0
                    break
            if out[i]:
                break
    return out


def randomised_defence(
    design: MPCDesign,
    protocol: Protocol | str,
    monitors: Sequence[DeliveryMonitor],
    *,
    steps: int,
    budget: float,
    labels: Sequence[str] | None = None,
    x0: Any = None,
    x_cov: Any = None,
    tol: float = 1e-4,
    max_nodes: int = 100_000,
) -> DefenceGame:
    """The operator's best random choice of monitor against the randomised attacker.

    Module notes.  Each search over deterministic schedules has ``max_nodes`` nodes; one
    stopped by it enters with its bound, so the answer stays valid and ``certified`` says
    whether the two sides met.

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    monitors : sequence of DeliveryMonitor
        Two to :data:`MAX_GAME_MONITORS` monitors of the plant's channel model, each with an
        automaton (running mean, window, CUSUM, EWMA within its state limit), calibrated by
        the caller to a common false-alarm rate.
    steps : int
        Run length ``T``.
    budget : float
        The attacker's alarm budget ``beta`` in ``[0, 1]``.
    labels : sequence of str, optional
        Names of the monitors (default their ``repr``).
    x0, x_cov : array_like, optional
        Initial state as for :func:`dosctl.expected_closed_loop_cost`.
    tol : float, optional
        Tolerance of the certificate, relative to the nominal cost (default ``1e-4``).
    max_nodes : int, optional
        Node limit per search (default 100000; a node limit, so the answer is the same on
        every machine).

    Returns
    -------
    DefenceGame

    Raises
    ------
    InputError
        Fewer than two or more than :data:`MAX_GAME_MONITORS` monitors, a monitor that is
        not a :class:`~dosctl.DeliveryMonitor` or has no automaton, bad labels or options.
    DimensionError
        A monitor of another channel model than the plant
        (:func:`~dosctl.attacks.problem.check_monitor`).
    """
    design = ensure_instance("design", design, MPCDesign)
    proto = as_protocol(protocol)
    mons = list(monitors)
    if not 2 <= len(mons) <= MAX_GAME_MONITORS:
        raise InputError(f"monitors must hold 2 to {MAX_GAME_MONITORS} monitors; found "
                         f"{len(mons)}")
    for i, m in enumerate(mons):
        if not isinstance(m, DeliveryMonitor):
            raise InputError(f"monitors[{i}] must be a DeliveryMonitor; found "
                             f"{type(m).__name__} {m!r}")
    mons = [check_monitor(m, design) for m in mons]
    names = [repr(m) for m in mons] if labels is None else [str(v) for v in labels]
    if len(names) != len(mons):
        raise InputError(f"labels must name each of the {len(mons)} monitors; found "
                         f"{len(names)}")
    beta = as_probability("budget", budget)
    tol = as_float("tol", tol, minimum=0.0)
    max_nodes = as_int("max_nodes", max_nodes, minimum=1)
    steps = as_int("steps", steps, minimum=1)
    cost = CostModel(design, proto, x0, x_cov, steps)
    model = vertex_model(cost)
    autos: list[list[Automaton]] = []
    for i, m in enumerate(mons):
        got = automata(model, m)
        if got is None:
            raise InputError(f"monitors[{i}] ({names[i]}) has no automaton over steps="
                             f"{steps}; expected a running mean, window, CUSUM or EWMA within "
                             "its exact state limit")
        autos.append(got)
    nominal = cost.reference_cost(cost.nominal_table)
    k = len(mons)
    searched: dict[frozenset[int], Any] = {}
    cols_c: list[float] = []
    cols_a: list[FloatArray] = []
    cols_s: list[Any] = []

    floors: dict[frozenset[int], float] = {}

    def search(S: frozenset[int], floor: float = -math.inf) -> None:
        chains = [a for i in sorted(S) for a in autos[i]]
        res = vertex_search(model, chains, tol=1e-6, max_nodes=max_nodes, time_limit=None,
                            floor=floor)
        searched[S], floors[S] = res, floor
        if math.isfinite(res.value):
            cols_c.append(float(res.value))
            cols_a.append(_alarm_vector(autos, res.schedule))
            cols_s.append(np.asarray(res.schedule, dtype=int))

    subsets = [frozenset(c) for r in range(k + 1) for c in itertools.combinations(range(k), r)]
    for S in [frozenset(), *(frozenset([i]) for i in range(k)), frozenset(range(k))]:
        if S not in searched:
            search(S)

    def bound_of(S: frozenset[int]) -> float:
        """An upper bound on ``A_S``: the least of its searched subsets' (``A_S <= A_T``)."""
        return min(float(searched[T].upper_bound) for T in searched if T <= S)

    slack = tol * max(1.0, abs(nominal))
    while True:
        value, mu, _dual, w, t = solve_game(np.array(cols_c), np.array(cols_a).T, beta)
        # the dual constraint of every schedule, by sets of monitors it keeps silent
        reduced = {S: bound_of(S) - float(sum(w[i] for i in range(k) if i not in S))
                   for S in subsets}
        worst = max(reduced, key=lambda S: reduced[S])
        upper = max(t, reduced[worst]) + beta * float(w.sum())
        if upper - value <= slack:
            break
        # the search only needs to tell whether A_S - sum_{i not in S} w_i exceeds t
        need = t + float(sum(w[i] for i in range(k) if i not in worst)) + slack / 2
        if worst in searched and (not searched[worst].complete
                                  or floors[worst] <= need):
            break  # stopped by its node limit, or already searched this deep: no progress
        search(worst, need)
    q = w / w.sum() if w.sum() > 0 else np.full(k, 1.0 / k)
    B = searched[frozenset()]
    pure = []
    for i in range(k):
        A = searched[frozenset([i])]
        pure.append({"label": names[i],
                     "value": (1 - beta) * A.value + beta * max(B.value, A.value) - nominal,
                     "upper_bound": (1 - beta) * A.upper_bound
                     + beta * max(B.upper_bound, A.upper_bound) - nominal})
    pure_df = pd.DataFrame(pure)
    alone = int(np.argmin(pure_df["upper_bound"].to_numpy()))
    if float(pure_df["upper_bound"].iloc[alone]) + nominal < upper:
        # the operator can always play one monitor alone: its bound is the better guarantee
        q, upper = np.eye(k)[alone], float(pure_df["upper_bound"].iloc[alone]) + nominal
    certified = bool(upper - value <= slack)
    keep = mu > 1e-12
    rows = [{"weight": float(mu[j]), "cost_increase": cols_c[j] - nominal,
             "alarms": ",".join(names[i] for i in range(k) if cols_a[j][i] > 0.5)}
            for j in np.flatnonzero(keep)]
    schedules = np.array([model.p[cols_s[j]][:, :1] if mons[0].shared else model.p[cols_s[j]]
                          for j in np.flatnonzero(keep)])
    return DefenceGame(
        labels=names, mixture=q, value=value - nominal, upper_bound=upper - nominal,
        certified=certified, pure=pure_df,
        best_pure=str(pure_df.sort_values("value", kind="stable")["label"].iloc[0]),
        response=pd.DataFrame(rows), schedules=schedules, nominal_cost=nominal, budget=beta,
        searches=pd.DataFrame([
            {"silent_for": ",".join(names[i] for i in sorted(S)),
             "cost_increase": float(r.value) - nominal,
             "upper_increase": float(r.upper_bound) - nominal, "complete": bool(r.complete),
             "nodes": int(r.nodes), "seconds": float(r.seconds)}
            for S, r in searched.items()]),
    )

