"""The machinery of the attacks under an exact alarm budget (an ``AlarmBudget`` problem).

Both families of an alarm-budget problem live here, sharing the constraint class, its one
budget check and its one monitor check (:mod:`dosctl.attacks.problem`).

The ``"closed-loop"`` family (:mod:`dosctl.attacks.budgeted`: any delivery monitor, the exact
closed-loop cost):

* :mod:`~dosctl.attacks.budget.cost` -- the exact expected closed-loop cost of many delivery
  schedules at once and its adjoint gradient (the recursion of :mod:`dosctl.loop.moments`,
  vectorised; tested equal to :func:`dosctl.expected_closed_loop_cost`);
* :mod:`~dosctl.attacks.budget.alarm` -- the monitor's alarm probability as the constraint
  (exact dynamic programme, or the upper end of a seeded Monte Carlo interval);
* :mod:`~dosctl.attacks.budget.structured` -- the IID and front-loaded families, with a
  certificate from Chebyshev expansions where the alarm probability is exact;
* :mod:`~dosctl.attacks.budget.schedule` -- the free schedule by SLSQP from the best
  structured starts.

The ``"iid"`` family over the paper's horizon cost (:mod:`dosctl.attacks.detection_aware`:
the paper's running-mean test; a grid search with a local refinement, a different numerical
method from the closed-loop IID family, kept for its numbers):

* :mod:`~dosctl.attacks.budget.polynomial` -- one channel's exact alarm probability as a
  polynomial in its IID mean, tabulated; how channels combine;
* :mod:`~dosctl.attacks.budget.horizon` -- the budget-independent problem (alarm tables, the
  horizon cost as a quadratic in the means);
* :mod:`~dosctl.attacks.budget.grid` -- the exhaustive product-grid search;
* :mod:`~dosctl.attacks.budget.refine` -- the local refinement (coordinate ascent with
  multisection, SLSQP along the binding constraint).
"""
