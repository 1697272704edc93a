"""The one result of the jammer's constraints: :class:`JammingAttack`.

Both jamming constraints of the attack problem return it: the randomised jammer under an
expected budget (:class:`~dosctl.attacks.jamming.ExpectedJamming`, the paper's horizon cost)
and the budgeted jammer of at most ``n`` jammed transmissions
(:class:`~dosctl.attacks.jamming.JammingBudget`, the exact closed-loop cost of the run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..._validate import FloatArray
from ..result import Attack, delivery_cell

__all__ = ["JammingAttack"]


@dataclass(frozen=True, eq=False, kw_only=True)
class JammingAttack(Attack):
    """The worst jamming under a budget, with its certificate.

    The fields of :class:`~dosctl.attacks.result.Attack` and the family's own.

    Attributes
    ----------
    delivery : float or numpy.ndarray
        The true delivery means: ``mu (1 - j)``.  An ``(N, m)`` schedule for the randomised
        ``"nonstationary"`` family, a float (shared channel) or ``(m,)`` array for its
        ``"iid"`` family; a ``(steps, m)`` schedule for the budgeted jammer (0 on a jammed
        transmission, the nominal mean otherwise; equal columns on a shared channel), which
        :func:`dosctl.simulate` runs as it is.
    expected_cost : float
        The randomised jammer: the paper's expected horizon cost at ``delivery``
        (:meth:`dosctl.MPCDesign.expected_cost`).  The budgeted jammer: the exact expected
        closed-loop cost of the run (:func:`dosctl.expected_closed_loop_cost`,
        ``terminal_cost``).
    nominal_cost : float
        The same cost without jamming.
    cost_increase : float
        ``expected_cost - nominal_cost``.
    upper_bound : float
        A valid upper bound on the cost over every jamming of the family within the budget
        (``nan`` when none is known).
    gap : float
        ``upper_bound - expected_cost``.
    certified : bool
        ``gap <= tol * max(1, |expected_cost|)``.
    method : str
        How the answer was found (the polytope-QP solver's method, ``"branch-and-bound"``,
        ``"blocks"``, ``"no-jamming"``).
    protocol : Protocol
        The operator's protocol.
    jamming : float or numpy.ndarray
        The jamming probabilities ``j`` (0 or 1 for the budgeted jammer), shaped as
        ``delivery``.
    expected_jammed : float
        The expected number of jammed transmissions (``sum j`` over inputs and steps; over
        steps on a shared channel); for the budgeted jammer the number jammed.
    limit : float
        The budget (the budgeted jammer: ``n``).
    per_input : bool
        Whether the budget bounds each input's transmissions.
    family : str
        ``"nonstationary"`` or ``"iid"`` (randomised); ``"schedule"`` or ``"block"``
        (budgeted).
    shared : bool
        Whether the plant has one shared channel.
    nodes : int
        Branch-and-bound nodes of the solve (blocks evaluated for ``"block"``).
    solve_time : float
        Seconds of the solve.
    window : int or None
        The budgeted jammer's sliding window ``w`` (at most ``limit`` in any ``w``
        consecutive steps); ``None``: one budget for the run (and for the randomised jammer).
    alarm_probability : float
        The monitor's exact probability of an alarm by the end of the run under ``delivery``
        (budgeted jammer against a monitor; ``nan`` otherwise).
    alarm_budget : float
        The alarm budget it was kept under (``nan`` without a monitor).
    """

    jamming: float | FloatArray
    expected_jammed: float
    limit: float
    per_input: bool
    family: str
    shared: bool
    nodes: int
    solve_time: float
    window: int | None = None
    alarm_probability: float = math.nan
    alarm_budget: float = math.nan

    @property
    def jammed_steps(self) -> npt.NDArray[np.intp]:
        """The steps with at least one jammed transmission (budgeted jammer), ascending."""
        jam = np.asarray(self.jamming, dtype=float)
        if jam.ndim != 2:
            return np.zeros(0, dtype=int)
        return np.flatnonzero(jam.max(axis=1) > 0.5)

    def _extra(self) -> dict[str, Any]:
        return {
            "jamming": delivery_cell(self.jamming),
            "expected_jammed": self.expected_jammed,
            "limit": self.limit,
            "per_input": self.per_input,
            "family": self.family,
            "shared": self.shared,
            "nodes": self.nodes,
            "solve_time": self.solve_time,
            "window": self.window,
            "alarm_probability": self.alarm_probability,
            "alarm_budget": self.alarm_budget,
        }
