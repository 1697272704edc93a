"""The named closed-loop attacks ``"iid"`` and ``"nonstationary"`` of :func:`dosctl.simulate`.

Importing :mod:`dosctl` registers both in :data:`dosctl.closedloop.ATTACK_RESOLVERS`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .._validate import FloatArray
from ..closedloop import ATTACK_RESOLVERS
from ..design import MPCDesign
from ..detection import DetectionRegion
from ..errors import InputError
from ..protocols import Protocol
from .iid import iid_attack
from .nonstationary import NonStationaryPolicy

__all__ = ["iid_delivery", "nonstationary_closed_loop_policy"]

#: Grid of state angles for two-state plants (see :class:`NonStationaryPolicy`, bracket mode).
POLICY_ANGLES = 720


def _need_region(name: str, region: DetectionRegion | None) -> DetectionRegion:
    if region is None:
        raise InputError(
            f"attack {name!r} needs a detection region: pass region=DetectionRegion(...) "
            "to simulate (the attack is optimal inside it)"
        )
    return region


def iid_delivery(
    design: MPCDesign, protocol: Protocol | str, region: DetectionRegion, x: Any = None
) -> FloatArray:
    """(m,) delivery means of the optimal IID attack at ``x`` (default: the plant's x_mean).

    The IID attacker holds this mean fixed over the run (Theorems 1-2; per-channel box QP for
    independent channels).
    """
    xs = design.plant.x_mean if x is None else x
    alpha = iid_attack(design, protocol, xs, region).alpha
    return np.broadcast_to(np.asarray(alpha, dtype=float), (design.plant.m,)).copy()


def nonstationary_closed_loop_policy(
    design: MPCDesign, protocol: Protocol | str, region: DetectionRegion
) -> Callable[[int, FloatArray], FloatArray]:
    """The receding-horizon non-stationary attacker as ``policy(k, X) -> (R, m)`` (Section VI).

    Re-solves from each current state and applies the first step. Two-state plants: solved on a
    grid of :data:`POLICY_ANGLES` angles and answered from it where both neighbouring angles
    agree, solved exactly elsewhere (``bracket=True``).
    """
    if design.plant.n == 2:
        policy = NonStationaryPolicy(design, protocol, region, bracket=True)
        policy.precompute(POLICY_ANGLES)
    else:
        policy = NonStationaryPolicy(design, protocol, region)
    return policy.closed_loop


def _resolve_iid(design: MPCDesign, protocol: Protocol, region: DetectionRegion | None) -> Any:
    return iid_delivery(design, protocol, _need_region("iid", region))


def _resolve_ns(design: MPCDesign, protocol: Protocol, region: DetectionRegion | None) -> Any:
    return nonstationary_closed_loop_policy(design, protocol, _need_region("nonstationary", region))


ATTACK_RESOLVERS["iid"] = _resolve_iid
ATTACK_RESOLVERS["nonstationary"] = _resolve_ns
