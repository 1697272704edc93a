r"""The alarms a monitor raised on simulated deliveries, and what they estimate.

:func:`dosctl.simulate` runs any :class:`~dosctl.monitors.DeliveryMonitor` on the deliveries of
its realisations and reports a :class:`MonitorAlarms`: the per-realisation alarm flags of every
step, the fraction of realisations alarmed by each step with its Clopper-Pearson interval
(:mod:`dosctl.monitors.estimate`), and, when the attacker's delivery means are fixed in
advance and the monitor has an exact computation, the exact probability they estimate.  The
operator's side of the paper's Section VII, which reports alarms of simulated runs (label
``eq:region``); the interval and the exact comparison are beyond the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray, as_probability
from ..model.gilbert_elliott import GilbertElliott
from .base import BoolArray, DeliveryMonitor
from .estimate import DEFAULT_CONFIDENCE, AlarmProbability, clopper_pearson, monte_carlo_result

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["MonitorAlarms", "watch"]


def _level(confidence: Any) -> float:
    return as_probability("confidence", confidence, strict=True)


@dataclass(frozen=True)
class MonitorAlarms:
    """Alarms of a monitor on ``R`` simulated runs of ``steps`` steps.

    Attributes
    ----------
    monitor : DeliveryMonitor
        The monitor that was run.
    alarm : ndarray of bool, shape (R, steps)
        ``alarm[r, k - 1]`` is ``True`` when the test fails at step ``k`` in realisation ``r``
        (:meth:`DeliveryMonitor.run`; not cumulative).
    exact : AlarmProbability or None
        The exact ``P(alarm by step k)`` under the run's delivery means, when they were fixed
        in advance (the same schedule in every realisation) and the monitor has an exact
        computation (:meth:`DeliveryMonitor.exact_available`); ``None`` otherwise (a policy
        that reacts to the state, an EWMA, a long window).
    """

    monitor: DeliveryMonitor
    alarm: BoolArray
    exact: AlarmProbability | None = None

    @property
    def realizations(self) -> int:
        """Number of realisations ``R``."""
        return int(self.alarm.shape[0])

    @property
    def steps(self) -> int:
        """Number of steps."""
        return int(self.alarm.shape[1])

    @property
    def first_alarm(self) -> NDArray[np.int64]:
        """0-based index of each realisation's first alarm, shape (R,); ``-1`` if none.

        The first alarm is at step ``first_alarm + 1``.
        """
        a = self.alarm
        return np.where(a.any(axis=1), np.argmax(a, axis=1), -1).astype(np.int64)

    @property
    def alarmed(self) -> BoolArray:
        """``alarmed[r, k - 1]``: realisation ``r`` has alarmed at some step ``j <= k``."""
        return np.logical_or.accumulate(self.alarm, axis=1)

    @property
    def rate(self) -> float:
        """Fraction of realisations alarmed by the last step (estimates ``P(alarm by T)``)."""
        return float(np.mean(self.alarm.any(axis=1)))

    def rate_ci(self, confidence: float = DEFAULT_CONFIDENCE) -> tuple[float, float]:
        """Clopper-Pearson interval of :attr:`rate`.

        Parameters
        ----------
        confidence : float, optional
            Level in ``(0, 1)`` (default 0.99).

        Returns
        -------
        (float, float)
            Lower and upper ends; they cover ``P(alarm by T)`` with probability at least
            ``confidence``.

        Raises
        ------
        ProbabilityError
            ``confidence`` outside ``(0, 1)``.
        """
        level = _level(confidence)
        caught = int(np.sum(self.alarm.any(axis=1)))
        lo, hi = clopper_pearson(caught, self.realizations, level)
        return float(lo), float(hi)

    def probability(self, confidence: float = DEFAULT_CONFIDENCE) -> AlarmProbability:
        """Monte Carlo ``P(alarm by step k)``, ``k = 1..steps``, with pointwise intervals.

        Parameters
        ----------
        confidence : float, optional
            Level in ``(0, 1)`` (default 0.99).

        Returns
        -------
        AlarmProbability
            Method ``"monte_carlo"`` over the ``R`` realisations (seed ``None``: the
            simulation's).
        """
        return monte_carlo_result(self.alarm, True, _level(confidence), None)

    @property
    def exact_rate(self) -> float | None:
        """The exact ``P(alarm by T)`` (:attr:`exact` at the last step), or ``None``."""
        return None if self.exact is None else float(self.exact.values[-1])

    def agrees(self, confidence: float = DEFAULT_CONFIDENCE) -> bool | None:
        """Whether the exact ``P(alarm by T)`` lies in the interval of :attr:`rate`.

        Parameters
        ----------
        confidence : float, optional
            Level of the interval (default 0.99).

        Returns
        -------
        bool or None
            ``None`` without an exact probability.
        """
        exact = self.exact_rate
        if exact is None:
            return None
        lo, hi = self.rate_ci(confidence)
        return bool(lo <= exact <= hi)

    def to_pandas(self, confidence: float = DEFAULT_CONFIDENCE) -> pd.DataFrame:
        """One row per step: ``step``, ``alarm_rate``, ``ci_low``, ``ci_high``, ``exact``.

        Parameters
        ----------
        confidence : float, optional
            Level of the interval (default 0.99).

        Returns
        -------
        pandas.DataFrame
            ``alarm_rate`` is the fraction of realisations alarmed by the step; ``exact`` the
            exact probability (NaN without one); ``attrs["monitor"]`` the monitor's repr.
        """
        mc = self.probability(confidence)
        df = mc.to_pandas().rename(columns={"probability": "alarm_rate"}).drop(columns="method")
        df["exact"] = np.nan if self.exact is None else self.exact.values
        df.attrs["monitor"] = repr(self.monitor)
        return df


def watch(
    monitor: DeliveryMonitor,
    delivered: BoolArray,
    means: FloatArray | GilbertElliott | None = None,
) -> MonitorAlarms:
    """Run ``monitor`` on simulated deliveries; add its exact probability where it has one.

    Parameters
    ----------
    monitor : DeliveryMonitor
        The monitor (already checked against the plant, :meth:`DeliveryMonitor.fits`).
    delivered : ndarray of bool, shape (R, steps, m)
        The deliveries (``True`` = delivered; equal columns on a shared channel).
    means : ndarray, shape (steps, dim), or GilbertElliott, optional
        The delivery means every realisation was drawn with, one column per draw (one on a
        shared channel), when they were fixed in advance, or the chains that drew them;
        ``None`` for means that depend on the realisation (a state-feedback policy).

    Returns
    -------
    MonitorAlarms
        The alarms; :attr:`MonitorAlarms.exact` when ``means`` is given and
        :meth:`DeliveryMonitor.exact_available` holds.
    """
    alarm = monitor.run(delivered)
    steps = alarm.shape[1]
    exact = None
    chain = means if isinstance(means, GilbertElliott) else None
    if means is not None and monitor.exact_available(steps, chain):
        exact = monitor.alarm_probability(means, steps, method="exact")
    return MonitorAlarms(monitor=monitor, alarm=alarm, exact=exact)
