"""Study (d): detection-aware IID attacks on the paper system (:func:`detection_point`).

A thin wrapper of :func:`dosctl.attacks.detection_aware.detection_aware_attack` for sweeps: the
best IID attack whose exact probability of an alarm of the running-mean test (Section III,
``eps`` of the region ``C(mu, eps)``) by a given step stays within a budget.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..attacks.detection_aware import detection_aware_attack
from ..errors import InputError
from ._common import paper_system
from .study import Study

__all__ = ["detection_grid", "detection_point", "detection_study"]


def detection_point(
    protocol: str,
    channel: str,
    budget: float,
    steps: int = 50,
    burn_in: int = 10,
    relative: bool = False,
    seed: int | None = None,
) -> dict[str, Any]:
    """Detection-aware IID attack on the paper system (:mod:`dosctl.attacks.detection_aware`).

    A thin wrapper for sweeps: the paper system's design and region of ``channel``
    (``"shared"`` or ``"independent"``), state ``x_mean``, and
    :func:`dosctl.attacks.detection_aware.detection_aware_attack` with the given alarm budget.

    Parameters
    ----------
    protocol : str
        ``"udp"`` or ``"tcp"``.
    channel : str
        ``"shared"`` or ``"independent"``: the paper system's design and region.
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

    Returns
    -------
    dict
        The attack's :meth:`~dosctl.attacks.detection_aware.DetectionAwareAttack.as_dict`
        without the point's own inputs, the per-channel means of independent channels as
        columns ``delivery_0 .. delivery_{m-1}``.
    """
    del seed  # deterministic point
    cfg = paper_system()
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


def detection_grid(
    budgets: Sequence[float] = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0),
) -> list[dict[str, Any]]:
    """Default grid of study (d): excess alarm budgets x protocols x channels of the paper system.

    Budgets are excesses over the nominal false-alarm probability (``relative=True``), by step
    50 with a burn-in of 10 steps.
    """
    return [
        {"protocol": p, "channel": ch, "budget": float(b), "relative": True}
        for p in ("udp", "tcp")
        for ch in ("shared", "independent")
        for b in budgets
    ]




#: Study (d): :func:`detection_point` over :func:`detection_grid` (36 points); no summary (the
#: table is already small).
detection_study = Study("detection", detection_point, detection_grid)
