r"""The chains the Markov attacker may set: the root box of its search.

:func:`chain_space` turns the constraint and the family's options (the detection region of
the stationary means, a band on the correlation ``1 - p - r``, a fixed mean, the states'
deliveries) into the box of ``(q, s)`` per link of
:class:`~dosctl.attacks.markov.space.ChainSpace` (module notes there), checking that some
chain meets them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..._validate import FloatArray, as_float_array, check_probabilities
from ...errors import InputError
from ...model.design import MPCDesign
from ...monitors.detection import DetectionRegion, check_region
from .space import ChainSpace, box_points

__all__ = ["chain_space"]


def _per_link(name: str, value: Any, links: int) -> FloatArray:
    a = as_float_array(name, value)
    if a.ndim > 1 or (a.ndim == 1 and a.size not in (1, links)):
        raise InputError(
            f"{name} must be a float or one value per link ({links}); found shape {a.shape}"
        )
    return np.array(np.broadcast_to(a.reshape(-1), (links,)), dtype=float)


def _band(correlation: Any, steps: int) -> tuple[float, float]:
    if correlation is None:
        return -1.0, 1.0 - 1.0 / steps
    band = as_float_array("correlation", correlation)
    if band.shape != (2,) or not (-1.0 <= band[0] <= band[1] < 1.0):
        raise InputError(
            "correlation must be a band (lo, hi) of the state correlation 1 - p - r with "
            f"-1 <= lo <= hi < 1; found {np.asarray(correlation).tolist()!r}"
        )
    return float(band[0]), float(band[1])


def chain_space(
    design: MPCDesign,
    *,
    steps: int,
    region: DetectionRegion | None = None,
    correlation: Any = None,
    mean: Any = None,
    delivery_good: Any = None,
    delivery_bad: Any = None,
) -> tuple[ChainSpace, tuple[float, float]]:
    """The chains the attacker may set (module notes): the search's root box and its band.

    Parameters
    ----------
    design : MPCDesign
        The design (its channel fixes the links and, when bursty, ``d_G`` and ``d_B``).
    steps : int
        The run length (the default band's upper end ``1 - 1/steps``).
    region : DetectionRegion, optional
        The region of the stationary means (checked against the channel).
    correlation : (float, float), optional
        The band of ``1 - p - r``.
    mean : float or array_like, optional
        Fix every link's stationary mean (inside the region).
    delivery_good, delivery_bad : float or array_like, optional
        The states' deliveries (default: the channel's chains', or 1 and 0 on an IID
        channel).

    Raises
    ------
    InputError
        A band, a mean or deliveries the region or the chains cannot meet.
    """
    channel = design.plant.channel
    L = channel.dim
    burst = channel.burst
    dg = (burst.delivery_good if burst is not None else np.ones(L)) if delivery_good is None \
        else check_probabilities("delivery_good", _per_link("delivery_good", delivery_good, L))
    db = (burst.delivery_bad if burst is not None else np.zeros(L)) if delivery_bad is None \
        else check_probabilities("delivery_bad", _per_link("delivery_bad", delivery_bad, L))
    dg, db = np.array(dg, dtype=float), np.array(db, dtype=float)
    lam_lo, lam_hi = _band(correlation, steps)
    if region is None:
        lo_m, hi_m = np.zeros(L), np.ones(L)
    else:
        region = check_region(region, channel)
        lo_m, hi_m = (np.asarray(b, dtype=float).reshape(-1) for b in region.bounds)
    span = dg - db
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (lo_m - db) / span, (hi_m - db) / span
    q_lo = np.where(span > 0, a, np.where(span < 0, b, 0.0))
    q_hi = np.where(span > 0, b, np.where(span < 0, a, 1.0))
    flat = span == 0
    reach = np.where(flat, (lo_m <= dg) & (dg <= hi_m), True)
    q_lo, q_hi = np.clip(q_lo, 0.0, 1.0), np.clip(q_hi, 0.0, 1.0)
    bad = np.flatnonzero(~reach | (q_lo > q_hi))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"region: no chain with delivery_good {dg[i]:.6g} and delivery_bad {db[i]:.6g} on "
            f"link {i} has a stationary mean in [{lo_m[i]:.6g}, {hi_m[i]:.6g}]; expected a "
            "region the link's deliveries can reach"
        )
    if mean is not None:
        mu = _per_link("mean", mean, L)
        if np.any(flat):
            raise InputError(
                "mean can only be fixed on links with delivery_good != delivery_bad; found "
                f"equal deliveries on link {int(np.flatnonzero(flat)[0])}"
            )
        q = (mu - db) / span
        out = np.flatnonzero((q < q_lo - 1e-12) | (q > q_hi + 1e-12))
        if out.size:
            i = int(out[0])
            raise InputError(
                f"mean must lie in the region's means reachable on link {i}, "
                f"[{float(db[i] + q_lo[i] * span[i]):.6g}, {float(db[i] + q_hi[i] * span[i]):.6g}]"
                f"; found {float(mu[i])!r}"
            )
        q_lo = q_hi = np.clip(q, q_lo, q_hi)
    space = ChainSpace(delivery_good=dg, delivery_bad=db, q_lo=q_lo, q_hi=q_hi,
                       s_lo=np.full(L, 1.0 - lam_hi), s_hi=np.full(L, min(2.0, 1.0 - lam_lo)))
    _, ok = box_points(space.lo[None], space.hi[None], L)
    if not ok[0]:
        raise InputError(
            f"correlation: no chain with p, r <= 1 has a correlation in [{lam_lo}, {lam_hi}] "
            "and a stationary mean in the region (a negative correlation needs a mean near the "
            "middle of [delivery_bad, delivery_good])"
        )
    return space, (lam_lo, lam_hi)


