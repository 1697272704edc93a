"""Delivery monitors beside the paper's running mean (issue 15, item 1).

One interface, :class:`DeliveryMonitor`, and four families: the paper's running mean
(:class:`RunningMeanMonitor`, label ``eq:region``), a fixed window (:class:`WindowMonitor`),
an EWMA (:class:`EWMAMonitor`) and a two-sided CUSUM (:class:`CusumMonitor`).  Alarm
probabilities are exact where the monitor's state is finite and small, Monte Carlo with a
Clopper-Pearson interval otherwise (:class:`AlarmProbability` says which); :func:`calibrate`
sets a threshold for a false-alarm target.
"""

from .base import AlarmProbability, DeliveryMonitor, clopper_pearson
from .calibrate import Calibration, calibrate
from .cusum import CusumMonitor, lattice_denominator
from .ewma import EWMAMonitor
from .running_mean import RunningMeanMonitor
from .window import WindowMonitor

__all__ = [
    "AlarmProbability",
    "Calibration",
    "CusumMonitor",
    "DeliveryMonitor",
    "EWMAMonitor",
    "RunningMeanMonitor",
    "WindowMonitor",
    "calibrate",
    "clopper_pearson",
    "lattice_denominator",
]
