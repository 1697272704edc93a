"""The machinery of attacks under an exact alarm budget (:mod:`dosctl.attacks.budgeted`).

* :mod:`~dosctl.attacks.budget.cost` -- the exact expected closed-loop cost of many delivery
  schedules at once and its adjoint gradient (the recursion of :mod:`dosctl.moments`,
  vectorised; tested equal to :func:`dosctl.expected_closed_loop_cost`);
* :mod:`~dosctl.attacks.budget.alarm` -- the monitor's alarm probability as the constraint
  (exact dynamic programme, or the upper end of a seeded Monte Carlo interval);
* :mod:`~dosctl.attacks.budget.structured` -- the IID and front-loaded families, with a
  certificate from Chebyshev expansions where the alarm probability is exact;
* :mod:`~dosctl.attacks.budget.schedule` -- the free schedule by SLSQP from the best
  structured starts.
"""
