r"""Attack detection by the paper's running-mean test: the entrances of label ``eq:region``.

Section "Monitoring of Packet Losses and Attack Detection" of the paper.  The detector is
:class:`dosctl.monitors.RunningMeanMonitor` (burn-in, time-varying ``L_k``, the exact alarm
recursion over delivery counts); the region ``C(M, L)`` it tests is
:class:`dosctl.DetectionRegion`.  This module keeps the two functions that answer the
paper's question directly from a region:

* :func:`alarm_probability` / :func:`false_alarm_probability` -- the *exact* probability that
  the running-mean test has raised an alarm by step ``k`` under independent Bernoulli
  deliveries with given (possibly time-varying) means, through
  :meth:`RunningMeanMonitor.alarm_probability <dosctl.monitors.DeliveryMonitor.alarm_probability>`.

The region's names (:class:`~dosctl.DetectionRegion`, :func:`~dosctl.check_region`,
:data:`~dosctl.monitors.region.COUNT_TOL`, :data:`~dosctl.monitors.region.REGION_CENTRE_ATOL`,
:data:`~dosctl.monitors.region.EpsilonSchedule`) are importable from here as well.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_int
from ..errors import InputError
from .region import (
    COUNT_TOL,
    REGION_CENTRE_ATOL,
    DetectionRegion,
    EpsilonSchedule,
    check_region,
)
from .running_mean import RunningMeanMonitor

__all__ = [
    "COUNT_TOL",
    "REGION_CENTRE_ATOL",
    "DetectionRegion",
    "EpsilonSchedule",
    "alarm_probability",
    "check_region",
    "false_alarm_probability",
]


def alarm_probability(
    p: ArrayLike,
    region: DetectionRegion,
    steps: int,
    *,
    burn_in: int = 0,
    epsilon_schedule: EpsilonSchedule | None = None,
) -> FloatArray:
    """Exact probability that the monitor of ``eq:region`` has alarmed by step ``k``.

    Deliveries are independent Bernoulli variables with means ``p`` (the attacked means
    ``M^alpha`` of the paper, or the nominal ones for false alarms).  A thin entrance to
    ``RunningMeanMonitor(region, burn_in=burn_in, epsilon_schedule=epsilon_schedule)``.

    Parameters
    ----------
    p : float or array_like
        True delivery means.  For an independent-channel region with ``m`` channels: a float
        (same on all channels), shape ``(m,)`` (per channel, stationary) or ``(steps, m)``
        (per step and channel: non-stationary attacks).  For a shared-channel region: a float
        or a per-step schedule of shape ``(steps,)`` or ``(steps, 1)``.
    region : DetectionRegion
        The region ``C(M, L)``.
    steps : int
        Number of steps (``>= 1``).
    burn_in : int, optional
        No test for ``k <= burn_in``.
    epsilon_schedule : callable or array_like, optional
        Time-varying half-widths, as for :class:`~dosctl.monitors.RunningMeanMonitor`.

    Returns
    -------
    ndarray, shape (steps,)
        Entry ``k - 1`` is ``P(the test failed at some step j <= k)``; non-decreasing.

    Notes
    -----
    The dynamic programme over delivery counts of :mod:`dosctl.monitors.running_mean`: for
    each channel the distribution of the count ``c_k`` restricted to the paths that have not
    alarmed is propagated by ``f_k(c) = (1 - p_k) f_{k-1}(c) + p_k f_{k-1}(c - 1)``, then the
    mass outside the integer bounds of step ``k``
    (:meth:`~dosctl.monitors.RunningMeanMonitor.count_bounds`) is absorbed as "alarmed".  An
    alarm of the monitor is the union of the channel alarms; with independent channels
    ``P(no alarm by k) = prod_i P(channel i has not alarmed by k)``.  A shared channel has a
    single count.  Cost ``O(steps^2)`` per channel.

    Examples
    --------
    The test as printed alarms at once (:mod:`dosctl.monitors.running_mean`):

    >>> float(false_alarm_probability(DetectionRegion(0.7, 0.1), 1)[0])
    1.0
    """
    if not isinstance(region, DetectionRegion):
        raise InputError(f"region must be a DetectionRegion; found {type(region).__name__}")
    monitor = RunningMeanMonitor(region, burn_in=burn_in, epsilon_schedule=epsilon_schedule)
    steps = as_int("steps", steps, minimum=1)
    ch = region.channel
    # (steps, dim): per-step, per-draw delivery means, parsed as the region's channel reads p
    table = np.ascontiguousarray(ch.draws(ch.table(p, steps, name="p")))
    return monitor.alarm_probability(table, steps, method="exact").values


def false_alarm_probability(
    region: DetectionRegion,
    steps: int,
    *,
    burn_in: int = 0,
    epsilon_schedule: EpsilonSchedule | None = None,
) -> FloatArray:
    """Exact false-alarm probability by step ``k``: :func:`alarm_probability` at ``p = M``.

    Parameters
    ----------
    region : DetectionRegion
        The region ``C(M, L)``; deliveries follow its nominal means.
    steps : int
        Number of steps.
    burn_in : int, optional
        No test for ``k <= burn_in``.
    epsilon_schedule : callable or array_like, optional
        Time-varying half-widths, as for :class:`~dosctl.monitors.RunningMeanMonitor`.

    Returns
    -------
    ndarray, shape (steps,)
        ``P(false alarm by step k)`` for ``k = 1..steps``.
    """
    if not isinstance(region, DetectionRegion):
        raise InputError(f"region must be a DetectionRegion; found {type(region).__name__}")
    return alarm_probability(
        region.channel.spec, region, steps, burn_in=burn_in, epsilon_schedule=epsilon_schedule
    )
