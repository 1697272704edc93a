"""The alarm constraint of a budgeted attack: a monitor's ``P(alarm by step T)``.

Exact where the monitor has a finite-state computation for the schedule (its own dynamic
programme for time-varying means, :meth:`dosctl.DeliveryMonitor.alarm_probability`), else the
**upper end** of the seeded Monte Carlo interval (Clopper-Pearson, :mod:`dosctl.monitors`), so
that a schedule accepted under Monte Carlo is within budget at the interval's confidence.
"""

from __future__ import annotations

import numpy as np

from ..._validate import FloatArray
from ...monitors import AlarmProbability, DeliveryMonitor

__all__ = ["SCREEN_REALIZATIONS", "AlarmModel"]

#: Monte Carlo runs of the screening test (:meth:`AlarmModel.screen_out`).
SCREEN_REALIZATIONS = 500


class AlarmModel:
    """A monitor's alarm probability by step ``steps`` as the attacker's constraint.

    Parameters
    ----------
    monitor : DeliveryMonitor
        The monitor (channel model checked by the caller).
    steps : int
        Run length.
    realizations, seed, confidence
        Monte Carlo settings where no exact computation exists.
    """

    def __init__(
        self,
        monitor: DeliveryMonitor,
        steps: int,
        *,
        realizations: int,
        seed: int,
        confidence: float,
    ) -> None:
        self.monitor, self.steps = monitor, steps
        self.dim = monitor.dim
        self.realizations, self.seed, self.confidence = realizations, seed, confidence
        self.exact = monitor.exact_available(steps)

    def evaluate(self, z: FloatArray) -> AlarmProbability:
        """The monitor's alarm probabilities under the schedule ``z`` (steps, dim)."""
        return self.monitor.alarm_probability(
            np.asarray(z, dtype=float),
            self.steps,
            method="auto",
            realizations=self.realizations,
            seed=self.seed,
            confidence=self.confidence,
        )

    @staticmethod
    def bound(ap: AlarmProbability) -> float:
        """The constraint value: exact ``P(alarm by T)``, or the upper end of its interval."""
        return float(ap.values[-1] if ap.exact else ap.ci_high[-1])

    def value(self, z: FloatArray) -> float:
        """:meth:`bound` of :meth:`evaluate`."""
        return self.bound(self.evaluate(z))

    def screen_out(self, z: FloatArray, budget: float) -> bool:
        """Whether a small Monte Carlo rules the schedule out (skip the full one).

        :data:`SCREEN_REALIZATIONS` runs with the same seed; ``True`` when the lower end of
        their interval lies above ``budget``.  A screen never accepts: accepted schedules pass
        :meth:`value`.  ``False`` for exact monitors.
        """
        if self.exact or self.realizations <= SCREEN_REALIZATIONS:
            return False
        ap = self.monitor.alarm_probability(
            np.asarray(z, dtype=float), self.steps, method="monte_carlo",
            realizations=SCREEN_REALIZATIONS, seed=self.seed, confidence=self.confidence,
        )
        return bool(ap.ci_low[-1] > budget)

    def channel(self, i: int, p: FloatArray) -> float | None:
        """Exact ``P(channel i alarms by T)`` for its means ``p`` (steps,), or ``None``.

        The monitor's own per-channel propagation (the hook its exact
        :meth:`~dosctl.DeliveryMonitor.alarm_probability` combines across channels).
        """
        out = self.monitor._exact_channel(i, np.ascontiguousarray(p, dtype=float), True)
        return None if out is None else float(np.clip(out[-1], 0.0, 1.0))
