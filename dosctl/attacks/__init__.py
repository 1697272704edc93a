"""The attacker's side.

IID attacks (Sections IV-V), non-stationary attacks (Section VI), detection-aware attacks under
an alarm budget, the worst schedule against a delivery monitor under an exact alarm budget
(:mod:`~dosctl.attacks.budgeted`), and the cost-increase closed forms.

Importing this package registers the named closed-loop attacks ``"iid"`` and
``"nonstationary"`` of :func:`dosctl.simulate` (:mod:`dosctl.attacks.named`).
"""

from . import named as _named  # noqa: F401  (registers "iid"/"nonstationary" for simulate)
from .budgeted import BudgetedAttack, budgeted_attack
from .cost_increase import cost_increase_table
from .detection_aware import DetectionAwareAttack, detection_aware_attack, detection_tradeoff
from .iid import IIDAttack, IIDPolicy, iid_attack
from .nonstationary import NonStationaryAttack, NonStationaryPolicy, nonstationary_attack

__all__ = [
    "BudgetedAttack",
    "DetectionAwareAttack",
    "IIDAttack",
    "IIDPolicy",
    "NonStationaryAttack",
    "NonStationaryPolicy",
    "budgeted_attack",
    "cost_increase_table",
    "detection_aware_attack",
    "detection_tradeoff",
    "iid_attack",
    "nonstationary_attack",
]
