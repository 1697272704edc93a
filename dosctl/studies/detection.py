"""Study (d): detection-aware IID attacks on the paper system or another (:func:`detection_point`).

A thin wrapper of :func:`dosctl.attacks.detection_aware.detection_aware_attack` for sweeps: the
best IID attack whose exact probability of an alarm of the running-mean test (Section III,
``eps`` of the region ``C(mu, eps)``) by a given step stays within a budget.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..attacks.detection_aware import detection_aware_attack
from ..attacks.problem import AlarmBudget, AttackProblem
from ..errors import InputError
from ..infra.preflight import check_channels
from ..monitors import RunningMeanMonitor
from ._common import study_system
from .study import Study

__all__ = ["check_detection_grid", "detection_grid", "detection_point", "detection_study"]


def detection_point(
    protocol: str,
    channel: str,
    budget: float,
    steps: int = 50,
    burn_in: int = 10,
    relative: bool = False,
    seed: int | None = None,
    system: str | None = None,
) -> dict[str, Any]:
    """Detection-aware IID attack on a system (:mod:`dosctl.attacks.detection_aware`).

    A thin wrapper for sweeps: the system's design and region of ``channel`` (the paper
    system's ``"shared"`` or ``"independent"`` by default), state ``x_mean``, and
    :func:`dosctl.attacks.detection_aware.detection_aware_attack` with the given alarm budget.

    Parameters
    ----------
    protocol : str
        ``"udp"`` or ``"tcp"``.
    channel : str
        A channel entry of the system (the paper system's ``"shared"`` or
        ``"independent"``): its design and region.
    budget : float
        Alarm budget (probability; with ``relative``, the excess over the nominal false-alarm
        probability).
    steps : int, optional
        The alarm probability is the probability of an alarm by this step (default 50).
    burn_in : int, optional
        Steps before the test is monitored (default 10).
    relative : bool, optional
        ``budget`` is relative to the nominal false-alarm probability.
    seed : int, optional
        Accepted for :func:`dosctl.sweep` and unused: the point is deterministic.
    system : str, optional
        Path of a system file (default: the embedded paper system).

    Returns
    -------
    dict
        The attack's :meth:`~dosctl.attacks.detection_aware.DetectionAwareAttack.as_dict`
        without the point's own inputs, the per-channel means of independent channels as
        columns ``delivery_0 .. delivery_{m-1}``.
    """
    del seed  # deterministic point
    cfg = study_system(None if system is None else str(system))
    if channel not in cfg.designs:
        raise InputError(f"channel must be one of {cfg.channels}; found {channel!r}")
    design = cfg.designs[channel]
    res = detection_aware_attack(
        design,
        protocol,
        design.plant.x_mean,
        cfg.region(channel),
        budget=budget,
        steps=steps,
        burn_in=burn_in,
        relative=relative,
    )
    row = dict(res.as_dict())
    for key in ("protocol", "budget", "relative"):  # inputs of the point: already in the row
        row.pop(key, None)
    if isinstance(row["delivery"], tuple):  # one mean per channel: flat columns for the table
        for i, v in enumerate(row.pop("delivery")):
            row[f"delivery_{i}"] = v
    return row


def check_detection_grid(points: Sequence[Mapping[str, Any]]) -> None:
    """Build the monitor and attack problem of every point before any point runs.

    What :func:`detection_point` builds before its search: the channel's region, the
    paper's running-mean test on it (its burn-in) and the alarm-budget problem
    (:class:`~dosctl.attacks.problem.AttackProblem`, checked at construction), so that a
    grid that cannot run fails in seconds (:func:`dosctl.infra.preflight.check_channels`).

    Parameters
    ----------
    points : sequence of mapping
        Points of :func:`detection_grid`.

    Raises
    ------
    ConfigError
        Naming the channel entry (``channels.NAME``) that cannot run.
    """
    for system in dict.fromkeys(p.get("system") for p in points):
        mine = [p for p in points if p.get("system") == system]

        def build(channel: str, design: Any, region: Any,
                  mine: list[Mapping[str, Any]] = mine) -> None:
            for p in (q for q in mine if q["channel"] == channel):
                mon = RunningMeanMonitor(region, burn_in=int(p.get("burn_in", 10)))
                AttackProblem(design, p["protocol"], design.plant.x_mean,
                              AlarmBudget(mon, float(p["budget"]), int(p.get("steps", 50)),
                                          relative=bool(p.get("relative", False))))

        check_channels(study_system(None if system is None else str(system)),
                       "dosctl sweep detection", build,
                       channels=list(dict.fromkeys(str(p["channel"]) for p in mine)))


def detection_grid(
    budgets: Sequence[float] = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0),
    system: str | None = None,
) -> list[dict[str, Any]]:
    """Default grid of study (d): excess alarm budgets x protocols x channels of the system.

    Budgets are excesses over the nominal false-alarm probability (``relative=True``), by step
    50 with a burn-in of 10 steps.  With ``system`` (a file path) the channels are that file's
    entries and every point carries the path; without it, the paper system's two channels.
    """
    extra = {} if system is None else {"system": str(system)}
    return [
        {"protocol": p, "channel": ch, "budget": float(b), "relative": True, **extra}
        for p in ("udp", "tcp")
        for ch in study_system(None if system is None else str(system)).channels
        for b in budgets
    ]




#: Study (d): :func:`detection_point` over :func:`detection_grid` (36 points); no summary (the
#: table is already small).
detection_study = Study("detection", detection_point, detection_grid)
