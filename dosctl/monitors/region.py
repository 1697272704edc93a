r"""The safe operation region ``C(M, L)`` of the paper (label ``eq:region``).

Section "Monitoring of Packet Losses and Attack Detection" of the paper: the operator declares
an attack at step ``k`` when the running mean of the deliveries leaves the hypercube
``C(M, L)`` centred at the nominal delivery means ``M`` with half-widths
``L = diag(eps_1, ..., eps_m)``, intersected with ``[0, 1]^m``.  This module holds the region
itself (:class:`DetectionRegion`: bounds, membership, projection) and the check that a region
fits a plant's channel (:func:`check_region`).  The test run on deliveries is
:class:`dosctl.monitors.RunningMeanMonitor` (burn-in, time-varying ``L_k``, exact alarm
probabilities); the attacks read the region as their constraint.

**Integer comparison.** ``hat mu_k`` is outside ``[lo_k, hi_k]`` iff the integer count
``c_k = k hat mu_k`` is outside ``[k lo_k, k hi_k]``.  The count-based monitors compare the
integer ``c_k`` with ``ceil(k lo_k - tol_k)`` and ``floor(k hi_k + tol_k)``,
``tol_k = COUNT_TOL * k``, so that a count sitting exactly on the boundary is inside the
(closed) region even when ``k (mu +- eps)`` is not exactly representable: with ``mu = 0.7``,
``eps = 0.1``, ``10 * (0.7 + 0.1)`` evaluates to ``7.999999999999999`` and a count of 8 must
not alarm.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import FloatArray, as_float_array, check_probabilities
from ..errors import DimensionError, InputError, RegionDimensionError, RegionError
from ..model.channel import Channel

__all__ = [
    "COUNT_TOL",
    "REGION_CENTRE_ATOL",
    "DetectionRegion",
    "EpsilonSchedule",
    "check_region",
]

BoolArray = NDArray[np.bool_]

#: Relative tolerance of the integer-count comparison: ``tol_k = COUNT_TOL * k``.
COUNT_TOL = 1e-12

#: Largest distance between a region's centre and the plant's nominal delivery that
#: :func:`check_region` accepts (rounding only).
REGION_CENTRE_ATOL = 1e-9

#: A time-varying half-width: a callable ``k -> eps_k`` (``k = 1, 2, ...``; scalar or one value
#: per region dimension) or an array whose row ``k - 1`` is ``eps_k`` (shape ``(T,)`` or
#: ``(T, dim)``).
EpsilonSchedule = Callable[[int], ArrayLike] | ArrayLike


def _readonly(arr: FloatArray) -> FloatArray:
    arr = np.array(arr, dtype=float)
    arr.flags.writeable = False
    return arr


class DetectionRegion:
    """The safe operation region ``C(M, L)`` of ``eq:region``.

    :meth:`around` builds the region of a plant's channel; every analysis that takes a plant
    (or design) and a region checks them with :func:`check_region` (centre at the nominal
    delivery, the channel model's shape) and raises :class:`~dosctl.RegionError` otherwise.

    Parameters
    ----------
    delivery : float or sequence of float
        Nominal delivery probabilities ``M``.  A float means **one shared channel** (one
        Bernoulli draw per step gates all inputs, ``M = mu I``): the region is then the 1-D
        interval ``C(mu, eps)`` of the paper's Section IV.  A length-``m`` sequence means ``m``
        independent channels, ``M = diag(mu_1, ..., mu_m)``.
    epsilon : float or sequence of float
        Half-widths ``L = diag(eps_1, ..., eps_m)``, ``>= 0``; a scalar is shared by all
        channels.  A shared-channel region takes a scalar (or length-1) ``epsilon``.

    Raises
    ------
    ProbabilityError
        If a delivery probability lies outside ``[0, 1]``.
    InputError
        If an ``epsilon`` is negative (or an argument is not numeric).
    DimensionError
        If ``epsilon`` has a length different from ``delivery``.

    Notes
    -----
    The region is closed and clipped to ``[0, 1]^m`` (the paper's region is a subset of
    ``[0, 1]^{m x m}``).  Instances are immutable and hashable; the array properties are
    read-only views.

    Examples
    --------
    >>> r = DetectionRegion([0.7, 0.01], 0.1)
    >>> r.bounds
    (array([0.6, 0. ]), array([0.8 , 0.11]))
    >>> bool(r.contains([0.65, 0.0]))
    True
    """

    __slots__ = ("_delivery", "_epsilon", "_shared")

    _delivery: FloatArray
    _epsilon: FloatArray
    _shared: bool

    def __init__(self, delivery: float | ArrayLike, epsilon: float | ArrayLike) -> None:
        d = as_float_array("delivery", delivery)
        shared = d.ndim == 0
        if d.ndim > 1:
            raise DimensionError(
                "delivery must be a float (shared channel) or a 1-D sequence (independent "
                f"channels); found an array of shape {d.shape}"
            )
        d = d.reshape(-1)
        if d.size == 0:
            raise DimensionError("delivery must have at least one channel; found length 0")
        check_probabilities("delivery", d)
        e = as_float_array("epsilon", epsilon)
        if e.ndim > 1:
            raise DimensionError(
                f"epsilon must be a float or a 1-D sequence; found an array of shape {e.shape}"
            )
        if e.ndim == 1 and e.size != d.size:
            what = "1 (shared channel)" if shared else str(d.size)
            raise DimensionError(
                f"epsilon has the wrong length; expected {what} (one per channel of delivery), "
                f"found {e.size}"
            )
        e = np.broadcast_to(e, d.shape)
        if np.any(e < 0.0):
            raise InputError(
                f"epsilon must be >= 0 (detection half-widths); found {float(e[e < 0.0][0]):.6g}"
            )
        object.__setattr__(self, "_delivery", _readonly(d))
        object.__setattr__(self, "_epsilon", _readonly(e))
        object.__setattr__(self, "_shared", bool(shared))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"DetectionRegion is immutable; cannot set {name!r}")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"DetectionRegion is immutable; cannot delete {name!r}")

    @classmethod
    def around(cls, channel: Any, epsilon: float | ArrayLike) -> DetectionRegion:
        """The region ``C(M, L)`` centred at a channel's nominal delivery, shaped for its model.

        Parameters
        ----------
        channel : Channel, NetworkedPlant or MPCDesign
            The channel, or a plant or design whose channel it is (label ``eq:region``: the
            region is centred at the nominal ``M``).
        epsilon : float or sequence of float
            Half-widths, as for the constructor (one per channel on independent channels).

        Returns
        -------
        DetectionRegion
            1-D for a shared channel, ``m``-dimensional for independent channels.
        """
        ch = channel_of(channel, "channel")
        return cls(ch.spec, epsilon)

    # ------------------------------------------------------------------ properties
    @property
    def channel(self) -> Channel:
        """The nominal channel the region is centred at (a shared one is not bound to ``m``)."""
        if self._shared:
            return Channel.shared(float(self._delivery[0]))
        return Channel.independent(self._delivery)

    @property
    def delivery(self) -> FloatArray:
        """Nominal delivery means ``M`` (length 1 for a shared channel, ``m`` otherwise)."""
        return self._delivery

    @property
    def epsilon(self) -> FloatArray:
        """Half-widths ``eps_i`` (same length as :attr:`delivery`)."""
        return self._epsilon

    @property
    def shared(self) -> bool:
        """``True`` for one shared channel (1-D region), ``False`` for independent channels."""
        return self._shared

    @property
    def dim(self) -> int:
        """Dimension of the region: 1 for a shared channel, ``m`` for independent channels."""
        return int(self._delivery.size)

    @property
    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """``(lo, hi)`` with ``lo = max(M - eps, 0)`` and ``hi = min(M + eps, 1)``."""
        return self.bounds_for(self._epsilon)

    def bounds_for(self, epsilon: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Bounds of the region with the same centre and half-widths ``epsilon``.

        Parameters
        ----------
        epsilon : array_like
            Half-widths broadcastable against ``(..., dim)``.

        Returns
        -------
        lo, hi : ndarray
            ``clip(M - epsilon, 0, 1)`` and ``clip(M + epsilon, 0, 1)``.
        """
        e = np.asarray(epsilon, dtype=float)
        lo = np.clip(self._delivery - e, 0.0, 1.0)
        hi = np.clip(self._delivery + e, 0.0, 1.0)
        return lo, hi

    # ------------------------------------------------------------------ membership
    def _points(self, name: str, means: ArrayLike) -> tuple[FloatArray, bool]:
        x = as_float_array(name, means)
        single = x.ndim <= 1
        if x.ndim == 0:
            if self.dim != 1:
                raise DimensionError(
                    f"{name} must have a last axis of length {self.dim} (one mean per channel); "
                    "found a scalar"
                )
            x = x.reshape(1)
        if x.shape[-1] != self.dim:
            hint = (
                " (a shared-channel region is 1-D: pass shape (..., 1) or a scalar)"
                if (self.shared)
                else ""
            )
            raise DimensionError(
                f"{name} must have a last axis of length {self.dim} (one mean per channel); "
                f"found shape {x.shape}{hint}"
            )
        return x, single

    def contains(self, means: ArrayLike, *, atol: float = 1e-12) -> bool | BoolArray:
        """Membership test ``means in C(M, L)`` (closed region).

        Parameters
        ----------
        means : array_like, shape (..., dim)
            Points (delivery means).  A scalar is accepted for a 1-D (shared) region.
        atol : float, optional
            Absolute slack on every bound, so that points computed on the boundary
            (``mu - eps`` evaluated in floating point) count as inside.  Default ``1e-12``.

        Returns
        -------
        bool or ndarray of bool, shape (...)
            A Python ``bool`` for a single point, a boolean array otherwise.
        """
        x, single = self._points("means", means)
        lo, hi = self.bounds
        inside = np.all((x >= lo - atol) & (x <= hi + atol), axis=-1)
        if single:
            return bool(inside)
        return np.asarray(inside, dtype=bool)

    def clip(self, means: ArrayLike) -> float | FloatArray:
        """Project ``means`` onto the region (the Euclidean projection onto a box is a clip).

        Parameters
        ----------
        means : array_like, shape (..., dim)
            Points; a scalar is accepted for a 1-D (shared) region.

        Returns
        -------
        float or ndarray
            The projected points, same shape as ``means`` (a float for a scalar input).
            The result satisfies :meth:`contains` with ``atol=0``.
        """
        scalar = np.ndim(means) == 0
        x, _ = self._points("means", means)
        lo, hi = self.bounds
        out = np.clip(x, lo, hi)
        if scalar:
            return float(out[0])
        return out

    project = clip

    # ------------------------------------------------------------------ dunder
    def __repr__(self) -> str:
        if self._shared:
            return (
                f"DetectionRegion(delivery={float(self._delivery[0])!r}, "
                f"epsilon={float(self._epsilon[0])!r})"
            )
        return (
            f"DetectionRegion(delivery={self._delivery.tolist()!r}, "
            f"epsilon={self._epsilon.tolist()!r})"
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DetectionRegion):
            return NotImplemented
        return (
            self._shared == other._shared
            and np.array_equal(self._delivery, other._delivery)
            and np.array_equal(self._epsilon, other._epsilon)
        )

    def __hash__(self) -> int:
        return hash((self._shared, self._delivery.tobytes(), self._epsilon.tobytes()))

    def __reduce__(self) -> tuple[Any, ...]:
        if self._shared:
            return (DetectionRegion, (float(self._delivery[0]), float(self._epsilon[0])))
        return (DetectionRegion, (self._delivery.tolist(), self._epsilon.tolist()))


def channel_of(obj: Any, name: str) -> Channel:
    """The :class:`Channel` of a Channel, a plant (``.channel``) or a design (``.plant``)."""
    if isinstance(obj, Channel):
        return obj
    ch = getattr(obj, "channel", None)
    if isinstance(ch, Channel):
        return ch
    plant = getattr(obj, "plant", None)
    ch = getattr(plant, "channel", None)
    if isinstance(ch, Channel):
        return ch
    raise InputError(
        f"{name} must be a dosctl.Channel, NetworkedPlant or MPCDesign; found {type(obj).__name__}"
    )


def check_channel_model(
    name: str, kind: str, float_arg: str, shared: bool, dim: int, channel: Channel, want: str
) -> None:
    """Check that a region or monitor has the channel model and dimension of a plant.

    One statistic per independent draw: 1 on a shared channel, ``m`` on independent channels
    (label ``eq:region``).  Shared by :func:`check_region` and
    :meth:`dosctl.monitors.DeliveryMonitor.fits`.

    Parameters
    ----------
    name : str
        Argument name used in messages.
    kind : str
        ``"region"`` or ``"monitor"``.
    float_arg : str
        The argument whose float means a shared channel (``"delivery"``, ``"nominal"``).
    shared, dim : bool, int
        The channel model and dimension of the checked object.
    channel : Channel
        The plant's channel.
    want : str
        What would fit, for the messages.

    Raises
    ------
    RegionError
        A shared-channel object on independent channels or vice versa.
    RegionDimensionError
        An independent-channel object with a number of channels other than ``m``.
    """
    if shared != channel.is_shared:
        found = (
            f"a shared-channel {kind} (float {float_arg})"
            if shared
            else f"an independent-channel {kind} with {dim} channels"
        )
        if channel.is_shared:
            what = "the plant has one shared channel (one draw gates all inputs)"
        else:
            what = f"the plant has {channel.dim} independent channels (one draw per input)"
        raise RegionError(f"{name} does not fit the plant: {what}; expected {want}; found {found}")
    if dim != channel.dim:
        raise RegionDimensionError(
            f"{name} has the wrong number of channels for the plant; expected dim "
            f"{channel.dim} (one per input, {want}); found dim {dim}"
        )


def check_region(region: Any, channel: Any, *, name: str = "region") -> DetectionRegion:
    """Check that a detection region fits a plant's channel; return it.

    The region of label ``eq:region`` is centred at the nominal delivery ``M`` and has one
    dimension per independent draw: 1 on a shared channel (the interval ``C(mu, eps)`` of
    Section IV), ``m`` on independent channels. Every analysis that takes a plant (or design)
    and a region calls this at its entrance: a region built for another plant would silently
    give another analysis. :meth:`DetectionRegion.around` builds a region that passes.

    Parameters
    ----------
    region : DetectionRegion
        The region to check.
    channel : Channel, NetworkedPlant or MPCDesign
        The plant's channel (or a plant or design holding it).
    name : str, optional
        Argument name used in messages (default ``"region"``).

    Returns
    -------
    DetectionRegion
        ``region`` itself.

    Raises
    ------
    InputError
        ``region`` is not a :class:`DetectionRegion`.
    RegionError
        A shared-channel region on independent channels or vice versa, or a centre other than
        the nominal delivery (beyond :data:`REGION_CENTRE_ATOL`).
    RegionDimensionError
        An independent-channel region with a number of channels other than ``m``.
    """
    if not isinstance(region, DetectionRegion):
        raise InputError(f"{name} must be a DetectionRegion; found {type(region).__name__}")
    ch = channel_of(channel, "channel")
    want = f"a region around {ch!r} (DetectionRegion.around(plant, epsilon))"
    check_channel_model(name, "region", "delivery", region.shared, region.dim, ch, want)
    gap = np.abs(region.delivery - ch.mean)
    if np.any(gap > REGION_CENTRE_ATOL):
        found_c = region.channel.spec
        raise RegionError(
            f"{name} must be centred at the plant's nominal delivery {ch.spec!r} ({want}); "
            f"found a region centred at {found_c!r}"
        )
    return region
