"""The attacker's side.

One problem, one result: an :class:`~dosctl.attacks.problem.AttackProblem` (design, protocol,
state, one :class:`~dosctl.attacks.problem.Constraint`) is solved by a family
(:func:`~dosctl.attacks.problem.solve`) into an :class:`~dosctl.attacks.result.Attack`.

IID attacks (Sections IV-V), non-stationary attacks (Section VI), detection-aware attacks under
an alarm budget, the worst schedule against a delivery monitor under an exact alarm budget
(:mod:`~dosctl.attacks.budgeted`), the worst stationary Markov (Gilbert--Elliott) attack
(:mod:`~dosctl.attacks.markov`), and the cost-increase closed forms.

Importing this package registers the named closed-loop attacks ``"iid"`` and
``"nonstationary"`` of :func:`dosctl.simulate` (:mod:`dosctl.attacks.named`).
"""

from . import named as _named  # noqa: F401  (registers "iid"/"nonstationary" for simulate)
from .budgeted import BudgetedAttack, budgeted_attack
from .cost_increase import cost_increase_table
from .detection_aware import DetectionAwareAttack, detection_aware_attack, detection_tradeoff
from .iid import IIDAttack, iid_attack
from .jamming import (
    ExpectedJamming,
    JammingAttack,
    JammingBudget,
    jamming_attack,
    jamming_schedule,
)
from .markov import MarkovAttack, markov_attack
from .nonstationary import NonStationaryAttack, nonstationary_attack
from .policy import IIDPolicy, NonStationaryPolicy
from .problem import AlarmBudget, AttackProblem, Constraint, RegionConstraint, solve
from .result import Attack

__all__ = [
    "AlarmBudget",
    "Attack",
    "AttackProblem",
    "BudgetedAttack",
    "Constraint",
    "DetectionAwareAttack",
    "ExpectedJamming",
    "IIDAttack",
    "IIDPolicy",
    "JammingAttack",
    "JammingBudget",
    "MarkovAttack",
    "NonStationaryAttack",
    "NonStationaryPolicy",
    "RegionConstraint",
    "budgeted_attack",
    "cost_increase_table",
    "detection_aware_attack",
    "detection_tradeoff",
    "iid_attack",
    "jamming_attack",
    "jamming_schedule",
    "markov_attack",
    "nonstationary_attack",
    "solve",
]
