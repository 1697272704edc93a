"""The named closed-loop attacks ``"iid"`` and ``"nonstationary"`` of :func:`dosctl.simulate`.

Importing this module registers both in :data:`dosctl.loop.closedloop.ATTACK_RESOLVERS`; ``import
dosctl`` has :func:`dosctl.simulate` import it the first time it meets a name it
does not know, so every caller of simulate knows them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .._validate import FloatArray, as_vector
from ..errors import InputError
from ..loop.closedloop import ATTACK_RESOLVERS
from ..model.design import MPCDesign, parse_design_protocol
from ..model.protocols import Protocol
from ..monitors.detection import DetectionRegion, check_region
from .iid import _iid
from .policy import NonStationaryPolicy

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

    The IID attacker holds this mean fixed over the run (Theorems 1-2, labels ``thm1``,
    ``thm2``; per-channel box QP for independent channels).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    region : DetectionRegion
        The safe region, centred at the plant's nominal delivery
        (:func:`dosctl.check_region`).
    x : array_like (n,), optional
        State the attack is solved at; ``None`` takes the plant's ``x_mean``.
    """
    d, p = parse_design_protocol(design, protocol)
    reg = check_region(region, d.plant.channel)
    xs = d.plant.x_mean if x is None else as_vector("x", x, d.plant.n)
    return _iid_delivery(d, p, reg, xs)


def _iid_delivery(
    design: MPCDesign, p: Protocol, region: DetectionRegion, x: FloatArray
) -> FloatArray:
    alpha = _iid(design, p, x, region).delivery
    return np.broadcast_to(np.asarray(alpha, dtype=float), (design.plant.m,)).copy()


def nonstationary_closed_loop_policy(
    design: MPCDesign, protocol: Protocol | str, region: DetectionRegion
) -> Callable[[int, FloatArray], FloatArray]:
    """The receding-horizon non-stationary attacker as ``policy(k, X) -> (R, m)`` (Section VI).

    Re-solves from each current state and applies the first step, so it starts from the run's
    first state by construction. Two-state plants: solved on a grid of :data:`POLICY_ANGLES`
    angles and answered from it where both neighbouring angles agree, solved exactly elsewhere
    (``bracket=True``).  Any other plant: every decision certified, all realisations of a step
    at once (:meth:`NonStationaryPolicy.closed_loop`, :mod:`dosctl.attacks._batched`).  The
    policy object is the bound method's ``__self__`` (its counts of decisions).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    region : DetectionRegion
        The safe region, centred at the plant's nominal delivery.
    """
    d, p = parse_design_protocol(design, protocol)
    reg = check_region(region, d.plant.channel)
    return _ns_policy(d, p, reg)


def _ns_policy(
    design: MPCDesign, p: Protocol, region: DetectionRegion
) -> Callable[[int, FloatArray], FloatArray]:
    if design.plant.n == 2:
        policy = NonStationaryPolicy(design, p, region, bracket=True)
        policy.precompute(POLICY_ANGLES)
    else:
        policy = NonStationaryPolicy(design, p, region)
    return policy.closed_loop


# simulate() has parsed design and protocol and checked the region against the plant.
def _resolve_iid(
    design: MPCDesign, protocol: Protocol, region: DetectionRegion | None, *, x: FloatArray
) -> Any:
    return _iid_delivery(design, protocol, _need_region("iid", region), x)


def _resolve_ns(design: MPCDesign, protocol: Protocol, region: DetectionRegion | None) -> Any:
    return _ns_policy(design, protocol, _need_region("nonstationary", region))


ATTACK_RESOLVERS["iid"] = _resolve_iid
ATTACK_RESOLVERS["nonstationary"] = _resolve_ns
