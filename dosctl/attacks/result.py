r"""One result shape for every attack: :class:`Attack`.

Every solver of the attacker's problem (:mod:`dosctl.attacks.problem`) returns a subclass of
:class:`Attack`: :class:`~dosctl.attacks.iid.IIDAttack` (Theorems 1-2, labels ``thm1``,
``thm2``), :class:`~dosctl.attacks.nonstationary.NonStationaryAttack` (Section VI),
:class:`~dosctl.attacks.detection_aware.DetectionAwareAttack` and
:class:`~dosctl.attacks.budgeted.BudgetedAttack` (alarm budgets, beyond the paper).  The
fields of the base mean the same in every result; each subclass adds its family's own.

Certificates are reported honestly: an answer known to be optimal (a closed form, an exact
enumeration, a closed branch-and-bound gap) has ``certified=True`` and a finite
``upper_bound``; a local search has ``certified=False`` and ``upper_bound = gap = nan``
(never ``None``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from .._validate import FloatArray
from ..model.protocols import Protocol

__all__ = ["RESULT_COLUMNS", "Attack", "delivery_cell", "uncertified"]

#: The columns every :meth:`Attack.to_pandas` starts with, in this order.
RESULT_COLUMNS = (
    "protocol",
    "delivery",
    "expected_cost",
    "nominal_cost",
    "cost_increase",
    "certified",
    "upper_bound",
    "gap",
    "method",
)


def delivery_cell(delivery: float | FloatArray) -> float | tuple[Any, ...]:
    """A delivery as one table cell: the float itself, or nested tuples of floats."""
    if isinstance(delivery, float):
        return delivery
    a = np.asarray(delivery, dtype=float)
    if a.ndim == 0:
        return float(a)
    if a.ndim == 1:
        return tuple(float(v) for v in a)
    return tuple(tuple(float(v) for v in row) for row in a.reshape(a.shape[0], -1))


@dataclass(frozen=True, eq=False, kw_only=True)
class Attack:
    """What every attack result holds (the shape shared by all the attack families).

    Attributes
    ----------
    delivery : float or numpy.ndarray
        The attacker's true delivery means, shaped by the channel and the family: a float for
        an IID attack on a shared channel (one mean for every input and step), an ``(m,)``
        array for an IID attack on independent channels (one mean per channel, constant over
        time), an ``(N, m)`` or ``(steps, m)`` schedule otherwise (equal columns on a shared
        channel).
    expected_cost : float
        The family's expected cost under the attack: the paper's horizon cost
        (:meth:`dosctl.MPCDesign.expected_cost`, labels ``eq11``/``eq:basic``, ``eq:31``) for
        the IID, non-stationary and detection-aware attacks; the exact closed-loop cost of the
        run (:func:`dosctl.expected_closed_loop_cost`) for the budgeted attack.
    nominal_cost : float
        The same cost at the nominal means.
    cost_increase : float
        ``expected_cost - nominal_cost``.
    certified : bool
        Whether ``expected_cost`` is certified optimal for the problem (within the solver's
        tolerance, ``gap``).
    upper_bound : float
        A valid upper bound on the optimal ``expected_cost`` when ``certified``; ``nan`` for a
        local search.
    gap : float
        ``upper_bound - expected_cost`` (0 for an exact answer; ``nan`` when uncertified).
    method : str
        How the answer was found.
    protocol : Protocol
        The operator's protocol.
    """

    delivery: float | FloatArray
    expected_cost: float
    nominal_cost: float
    cost_increase: float
    certified: bool
    upper_bound: float
    gap: float
    method: str
    protocol: Protocol

    def summary(self) -> dict[str, Any]:
        """The shared fields as one flat row (columns :data:`RESULT_COLUMNS`)."""
        return {
            "protocol": self.protocol.value,
            "delivery": delivery_cell(self.delivery),
            "expected_cost": float(self.expected_cost),
            "nominal_cost": float(self.nominal_cost),
            "cost_increase": float(self.cost_increase),
            "certified": bool(self.certified),
            "upper_bound": float(self.upper_bound),
            "gap": float(self.gap),
            "method": self.method,
        }

    def _extra(self) -> dict[str, Any]:
        """The family's own columns (after :data:`RESULT_COLUMNS`)."""
        return {}

    def as_dict(self) -> dict[str, Any]:
        """:meth:`summary` followed by the family's own fields, as one flat dictionary."""
        return {**self.summary(), **self._extra()}

    def to_pandas(self) -> pd.DataFrame:
        """One-row table: the columns :data:`RESULT_COLUMNS`, then the family's own."""
        return pd.DataFrame([self.as_dict()])


def uncertified() -> tuple[float, float]:
    """``(upper_bound, gap)`` of a local search: both ``nan``."""
    return math.nan, math.nan
