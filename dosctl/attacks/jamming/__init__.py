"""The jammer (beyond the paper): an attacker limited by energy, not by a detection region.

One concept per module, all on the one attack problem (:mod:`dosctl.attacks.problem`) and one
result (:class:`~dosctl.attacks.jamming.result.JammingAttack`):

* :mod:`~dosctl.attacks.jamming.randomised` -- :class:`ExpectedJamming`: jam each
  transmission with a chosen probability, the expected number jammed at most a limit (the
  paper's horizon cost, a polytope QP; the bridge back to the paper's means);
* :mod:`~dosctl.attacks.jamming.budget` -- :class:`JammingBudget`: at most ``n`` jammed
  transmissions in a run of ``T`` steps (or in any window of ``w`` steps), optionally under a
  monitor's alarm budget, the exact closed-loop cost of the run, certified;
* :mod:`~dosctl.attacks.jamming.search` -- the exact moments, their adjoint, the bounds and
  the branch and bound of the budgeted jammer.
"""

from .budget import JammingBudget, jamming_schedule
from .randomised import ExpectedJamming, jamming_attack
from .result import JammingAttack

__all__ = ["ExpectedJamming", "JammingAttack", "JammingBudget", "jamming_attack",
           "jamming_schedule"]
