"""Delivery monitors: the paper's running mean and the monitors beside it.

One interface, :class:`DeliveryMonitor`, and four families: the paper's detector, the running
mean against ``C(M, L_k)`` with a burn-in and a time-varying ``L_k`` (:class:`RunningMeanMonitor`,
label ``eq:region``), a fixed window (:class:`WindowMonitor`), an EWMA (:class:`EWMAMonitor`)
and a two-sided CUSUM (:class:`CusumMonitor`).  Alarm probabilities are exact where the
monitor's state is finite and small, Monte Carlo with a Clopper-Pearson interval otherwise
(:class:`AlarmProbability` says which, :mod:`dosctl.monitors.estimate`); :func:`calibrate`
sets a threshold for a false-alarm target; :func:`dosctl.simulate` runs any of them in the
closed loop and reports :class:`MonitorAlarms`.
"""

from .alarms import MonitorAlarms
from .base import DeliveryMonitor
from .calibrate import Calibration, calibrate
from .cusum import CusumMonitor, lattice_denominator
from .estimate import AlarmProbability, clopper_pearson
from .ewma import EWMAMonitor
from .running_mean import RunningMeanMonitor
from .window import WindowMonitor

__all__ = [
    "AlarmProbability",
    "Calibration",
    "CusumMonitor",
    "DeliveryMonitor",
    "EWMAMonitor",
    "MonitorAlarms",
    "RunningMeanMonitor",
    "WindowMonitor",
    "calibrate",
    "clopper_pearson",
    "lattice_denominator",
]
