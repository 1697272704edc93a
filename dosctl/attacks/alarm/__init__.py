"""The machinery of detection-aware attacks (:mod:`dosctl.attacks.detection_aware`).

* :mod:`~dosctl.attacks.alarm.polynomial` — one channel's exact alarm probability as a
  polynomial in its IID mean, tabulated; how channels combine;
* :mod:`~dosctl.attacks.alarm.problem` — the budget-independent problem (checked arguments,
  alarm tables, the expected cost as a quadratic in the means);
* :mod:`~dosctl.attacks.alarm.grid` — the exhaustive product-grid search;
* :mod:`~dosctl.attacks.alarm.refine` — the local refinement (coordinate ascent with
  multisection, SLSQP along the binding constraint).
"""
