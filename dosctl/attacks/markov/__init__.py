"""The Markov attacker (beyond the paper): the worst stationary Gilbert--Elliott chains.

One attack on the one attack problem (:mod:`dosctl.attacks.problem`), the family
``"markov"`` of a :class:`~dosctl.attacks.problem.RegionConstraint` and of an
:class:`~dosctl.attacks.problem.AlarmBudget`, one result
(:class:`~dosctl.attacks.markov.attack.MarkovAttack`):

* :mod:`~dosctl.attacks.markov.chains` -- the chains the constraint and the options admit (the
  root box of the search);
* :mod:`~dosctl.attacks.markov.space` -- the chains in the search's coordinates, the exact
  mode-weighted cost and its bounds over boxes of chains;
* :mod:`~dosctl.attacks.markov.search` -- the certified branch and bound over those boxes;
* :mod:`~dosctl.attacks.markov.attack` -- the result, the registered solvers and
  :func:`markov_attack`.
"""

from .attack import MarkovAttack, markov_attack

__all__ = ["MarkovAttack", "markov_attack"]
