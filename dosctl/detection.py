r"""Monitoring of packet deliveries and attack detection (paper, label ``eq:region``).

Section "Monitoring of Packet Losses and Attack Detection" of the paper.  The operator
estimates the delivery mean of every actuation channel by the running average

.. math:: \hat\mu_{i,k} = \frac1k \sum_{j=1}^k (V_j)_{i,i}

(``V = 1`` means *delivered*) and declares an attack at step ``k``
when :math:`\widehat M_k \notin C(M, L)`, the hypercube of ``eq:region`` centred at the
nominal delivery means ``M`` with half-widths ``L = diag(eps_1, ..., eps_m)``, intersected
with ``[0, 1]^m``.

This module provides

* :class:`DetectionRegion` -- the region ``C(M, L)`` itself (bounds, membership, projection);
* :class:`Monitor` -- the running-mean test applied to simulated delivery sequences,
  vectorised over realisations, with a burn-in and a time-varying ``L_k``;
* :func:`alarm_probability` / :func:`false_alarm_probability` -- the *exact* probability that
  the monitor has raised an alarm by step ``k`` under independent Bernoulli deliveries with
  given (possibly time-varying) means, by dynamic programming over delivery counts.

Notes
-----
**The test as printed alarms at once (a gap in the paper).** At ``k = 1`` the running mean is
either 0 or 1, so unless ``mu - eps <= 0`` or ``mu + eps >= 1`` the first sample lies outside
``[mu - eps, mu + eps]`` and the alarm is raised with probability one; for small ``k`` the
false-alarm probability stays large (``k * hat mu_k`` is an integer, so the test can only pass
when the interval ``[k (mu - eps), k (mu + eps)]`` contains an integer and the count hits it).
The paper allows a time-varying ``L_k`` ("define ``C(M, L)`` as the intersection of all the
time varying regions"); a burn-in (no test for ``k <= burn_in``) and/or a schedule ``eps_k``
that shrinks to ``eps`` are the remedies implemented here.  For attack design the relevant
stationary region is the intersection of the regions actually tested, see
:meth:`Monitor.effective_region`.

**Integer comparison.** ``hat mu_k`` is outside ``[lo_k, hi_k]`` iff the integer count
``c_k = k hat mu_k`` is outside ``[k lo_k, k hi_k]``.  The monitor and the dynamic programme
both compare the integer ``c_k`` with ``ceil(k lo_k - tol_k)`` and ``floor(k hi_k + tol_k)``,
``tol_k = 1e-12 k``, so that a count sitting exactly on the boundary is inside the (closed)
region even when ``k (mu +- eps)`` is not exactly representable: with ``mu = 0.7``,
``eps = 0.1``, ``10 * (0.7 + 0.1)`` evaluates to ``7.999999999999999`` and a count of 8 must
not alarm.  The simulated monitor and the exact probabilities use the same integer bounds,
so they agree on every sequence.

Over 500 lines for one reason: the region, the running-mean monitor and its exact alarm
probabilities are the paper's detector, one concept; they share the integer-count bounds
(:meth:`Monitor.count_bounds`), which must be one piece of code for the simulated monitor and
the dynamic programme to agree on every sequence.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import FloatArray, as_float_array, as_int, check_probabilities
from .channel import Channel
from .errors import DimensionError, InputError, RegionDimensionError, RegionError

__all__ = [
    "COUNT_TOL",
    "REGION_CENTRE_ATOL",
    "DetectionRegion",
    "EpsilonSchedule",
    "Monitor",
    "MonitorResult",
    "alarm_probability",
    "check_region",
    "false_alarm_probability",
]

IntArray = NDArray[np.int64]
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
        ch = _channel_of(channel, "channel")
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


class MonitorResult(NamedTuple):
    """Output of :meth:`Monitor.run` (a named tuple: unpack as ``mean, alarm, first = ...``).

    Attributes
    ----------
    running_mean : ndarray, shape (R, steps, channels)
        ``hat mu_k`` per realisation, step (index ``k - 1``) and channel.
    alarm : ndarray of bool, shape (R, steps)
        ``alarm[r, k - 1]`` is ``True`` when the test fails at step ``k`` (``hat mu_k`` outside
        the region tested at step ``k``, ``k > burn_in``).  Not cumulative.
    first_alarm : ndarray of int, shape (R,)
        0-based index of the first alarm (step ``first_alarm + 1``), ``-1`` if none.
    """

    running_mean: FloatArray
    alarm: BoolArray
    first_alarm: IntArray


class Monitor:
    """Running-mean test of ``eq:region`` with burn-in and time-varying half-widths.

    Parameters
    ----------
    region : DetectionRegion
        The nominal region ``C(M, L)``.
    burn_in : int, optional
        No test for ``k <= burn_in`` (default 0: test from the first step).
    epsilon_schedule : callable or array_like, optional
        Time-varying half-widths ``eps_k`` (``L_k`` of the paper): a callable ``k -> eps_k``
        for ``k = 1, 2, ...`` returning a scalar or one value per region dimension, or an array
        whose row ``k - 1`` is ``eps_k`` (shape ``(T,)`` or ``(T, dim)``, ``T >= steps``).
        ``None`` uses the region's ``epsilon`` at every step.

    Notes
    -----
    With the constant region the test alarms at ``k = 1`` with probability one whenever
    ``0 < mu - eps`` and ``mu + eps < 1`` (module notes): use ``burn_in`` or a schedule.
    """

    def __init__(
        self,
        region: DetectionRegion,
        *,
        burn_in: int = 0,
        epsilon_schedule: EpsilonSchedule | None = None,
    ) -> None:
        if not isinstance(region, DetectionRegion):
            raise InputError(f"region must be a DetectionRegion; found {type(region).__name__}")
        self.region = region
        self.burn_in = as_int("burn_in", burn_in, minimum=0)
        self._schedule_fn: Callable[[int], ArrayLike] | None = None
        self._schedule_arr: FloatArray | None = None
        if epsilon_schedule is None:
            pass
        elif callable(epsilon_schedule):
            self._schedule_fn = epsilon_schedule
        else:
            arr = as_float_array("epsilon_schedule", epsilon_schedule)
            if arr.ndim == 1:
                arr = arr[:, None]
            if arr.ndim != 2 or arr.shape[1] not in (1, region.dim):
                raise DimensionError(
                    "epsilon_schedule must have shape (T,) or (T, "
                    f"{region.dim}); found {np.shape(epsilon_schedule)}"
                )
            if np.any(arr < 0.0):
                raise InputError(
                    f"epsilon_schedule must be >= 0; found {float(arr[arr < 0.0][0]):.6g}"
                )
            self._schedule_arr = np.broadcast_to(arr, (arr.shape[0], region.dim)).copy()

    def __repr__(self) -> str:
        sched = (
            "None"
            if self._schedule_fn is None and self._schedule_arr is None
            else ("<callable>" if self._schedule_fn is not None else "<array>")
        )
        return f"Monitor({self.region!r}, burn_in={self.burn_in}, epsilon_schedule={sched})"

    # ------------------------------------------------------------------ thresholds
    def epsilon_table(self, steps: int) -> FloatArray:
        """Half-widths ``eps_k`` for ``k = 1..steps``.

        Parameters
        ----------
        steps : int
            Number of steps (``>= 1``).

        Returns
        -------
        ndarray, shape (steps, dim)
            Row ``k - 1`` holds ``eps_k``.
        """
        steps = as_int("steps", steps, minimum=1)
        dim = self.region.dim
        if self._schedule_arr is not None:
            if self._schedule_arr.shape[0] < steps:
                raise DimensionError(
                    f"epsilon_schedule is too short; expected at least {steps} rows (one per "
                    f"step), found {self._schedule_arr.shape[0]}"
                )
            return self._schedule_arr[:steps].copy()
        if self._schedule_fn is not None:
            out = np.empty((steps, dim))
            for k in range(1, steps + 1):
                e = as_float_array(f"epsilon_schedule({k})", self._schedule_fn(k))
                if e.ndim > 1 or (e.ndim == 1 and e.size not in (1, dim)):
                    raise DimensionError(
                        f"epsilon_schedule({k}) must be a scalar or have length {dim}; "
                        f"found shape {e.shape}"
                    )
                if np.any(e < 0.0):
                    raise InputError(
                        f"epsilon_schedule({k}) must be >= 0; found {float(np.min(e)):.6g}"
                    )
                out[k - 1] = e.reshape(-1) if e.ndim else e
            return out
        return np.broadcast_to(self.region.epsilon, (steps, dim)).copy()

    def count_bounds(self, steps: int) -> tuple[IntArray, IntArray]:
        """Integer count bounds of the test at steps ``k = 1..steps``.

        Parameters
        ----------
        steps : int
            Number of steps.

        Returns
        -------
        lo, hi : ndarray of int, shape (steps, dim)
            The test passes at step ``k`` iff ``lo[k-1] <= c_k <= hi[k-1]`` for the delivery
            counts ``c_k = k hat mu_k`` of every channel:
            ``lo = ceil(k lo_k - tol_k)``, ``hi = floor(k hi_k + tol_k)``,
            ``tol_k = COUNT_TOL * k`` (module notes).  Steps ``k <= burn_in`` get the
            vacuous bounds ``[0, k]``.
        """
        eps = self.epsilon_table(steps)
        lo_f, hi_f = self.region.bounds_for(eps)
        k = np.arange(1, steps + 1, dtype=float)[:, None]
        tol = COUNT_TOL * k
        lo = np.ceil(k * lo_f - tol).astype(np.int64)
        hi = np.floor(k * hi_f + tol).astype(np.int64)
        kk = np.arange(1, steps + 1, dtype=np.int64)[:, None]
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, kk)
        b = min(self.burn_in, steps)
        lo[:b] = 0
        hi[:b] = kk[:b]
        return lo, hi

    def effective_region(self, steps: int) -> DetectionRegion:
        """Intersection of the regions tested at steps ``burn_in < k <= steps``.

        The paper defines ``C(M, L)`` for a time-varying ``L_k`` as the intersection of all
        the time-varying regions; an attack whose mean lies in it is inside every region
        tested.  Returns the nominal region when no step is tested.

        Parameters
        ----------
        steps : int
            Run length.

        Returns
        -------
        DetectionRegion
            Same centre, half-widths ``min_{burn_in < k <= steps} eps_k``.
        """
        eps = self.epsilon_table(steps)[self.burn_in :]
        if eps.shape[0] == 0:
            return self.region
        e = eps.min(axis=0)
        if self.region.shared:
            return DetectionRegion(float(self.region.delivery[0]), float(e[0]))
        return DetectionRegion(self.region.delivery.tolist(), e.tolist())

    # ------------------------------------------------------------------ simulation
    def run(self, delivered: ArrayLike) -> MonitorResult:
        """Apply the test to delivery sequences.

        Parameters
        ----------
        delivered : array_like of {0, 1} or bool, shape (R, steps, channels) or (steps, channels)
            ``1`` = delivered.  ``channels`` must equal the region dimension; for a shared
            region, ``channels = m > 1`` is accepted when all columns are equal (the ``m``
            inputs gated by one draw), and the test uses the common column.  A 2-D input is one
            realisation, and the outputs then lose their leading axis.

        Returns
        -------
        MonitorResult
            ``(running_mean, alarm, first_alarm)``, see :class:`MonitorResult`.

        Raises
        ------
        InputError
            If an entry is not 0 or 1, or a shared region gets unequal columns.
        DimensionError
            For a wrong number of axes or channels.
        """
        d = np.asarray(delivered)
        single = d.ndim == 2
        if single:
            d = d[None]
        if d.ndim != 3:
            raise DimensionError(
                "delivered must have shape (realizations, steps, channels); "
                f"found shape {np.shape(delivered)}"
            )
        if d.dtype != np.bool_:
            if not np.issubdtype(d.dtype, np.number):
                raise InputError(f"delivered must be 0/1 or bool; found dtype {d.dtype}")
            bad = (d != 0) & (d != 1)
            if np.any(bad):
                raise InputError(
                    f"delivered must contain only 0 (lost) and 1 (delivered); found "
                    f"{d[bad].ravel()[0].item()!r}"
                )
        R, steps, channels = d.shape
        if steps == 0:
            raise DimensionError("delivered must have at least one step; found 0")
        dim = self.region.dim
        if channels != dim:
            if not (self.region.shared and channels >= 1):
                raise DimensionError(
                    f"delivered has the wrong number of channels; expected {dim}, found {channels}"
                )
            if np.any(d != d[..., :1]):
                raise InputError(
                    "delivered must have equal columns for a shared-channel region (one draw "
                    f"gates all {channels} inputs); found unequal columns"
                )
        counts = np.cumsum(d[..., :1] if channels != dim else d, axis=1, dtype=np.int64)
        lo, hi = self.count_bounds(steps)
        alarm = np.any((counts < lo) | (counts > hi), axis=-1)
        k = np.arange(1, steps + 1, dtype=float)[:, None]
        running = counts / k
        if channels != dim:
            running = np.broadcast_to(running, (R, steps, channels)).copy()
        first = np.where(alarm.any(axis=1), np.argmax(alarm, axis=1), -1).astype(np.int64)
        if single:
            return MonitorResult(running[0], alarm[0], first[0:1].reshape(()))
        return MonitorResult(running, alarm, first)

    def alarm_probability(self, p: ArrayLike, steps: int) -> FloatArray:
        """Exact probability of an alarm by step ``k``, see :func:`alarm_probability`.

        Parameters
        ----------
        p : array_like
            True delivery means (float, per channel, or per step).
        steps : int
            Number of steps.

        Returns
        -------
        ndarray, shape (steps,)
            ``P(alarm raised at some step j <= k)`` for ``k = 1..steps``.
        """
        return _alarm_probability(self, p, steps)


def _channel_of(obj: Any, name: str) -> Channel:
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
    ch = _channel_of(channel, "channel")
    want = f"a region around {ch!r} (DetectionRegion.around(plant, epsilon))"
    if region.shared != ch.is_shared:
        found = (
            "a shared-channel region (float delivery)"
            if region.shared
            else f"an independent-channel region with {region.dim} channels"
        )
        if ch.is_shared:
            what = "the plant has one shared channel (one draw gates all inputs)"
        else:
            what = f"the plant has {ch.dim} independent channels (one draw per input)"
        raise RegionError(f"{name} does not fit the plant: {what}; expected {want}; found {found}")
    if region.dim != ch.dim:
        raise RegionDimensionError(
            f"{name} has the wrong number of channels for the plant; expected dim {ch.dim} "
            f"(one per input, {want}); found dim {region.dim}"
        )
    gap = np.abs(region.delivery - ch.mean)
    if np.any(gap > REGION_CENTRE_ATOL):
        found_c = region.channel.spec
        raise RegionError(
            f"{name} must be centred at the plant's nominal delivery {ch.spec!r} ({want}); "
            f"found a region centred at {found_c!r}"
        )
    return region


def _alarm_probability(monitor: Monitor, p: ArrayLike, steps: int) -> FloatArray:
    steps = as_int("steps", steps, minimum=1)
    region = monitor.region
    ch = region.channel
    # (steps, dim): per-step, per-draw delivery means
    table = np.ascontiguousarray(ch.draws(ch.table(p, steps, name="p")))
    lo, hi = monitor.count_bounds(steps)
    dim = region.dim
    # f[i, c]: probability that channel i has c deliveries after k steps and has not alarmed.
    f = np.zeros((dim, steps + 1))
    f[:, 0] = 1.0
    alarmed = np.zeros(dim)  # probability that channel i has alarmed by step k
    out = np.empty(steps)
    counts = np.arange(steps + 1)
    for k in range(1, steps + 1):
        pk = table[k - 1][:, None]
        prev = f[:, :k]  # counts 0..k-1
        new = np.zeros((dim, k + 1))
        new[:, :k] = prev * (1.0 - pk)
        new[:, 1:] += prev * pk
        if k > monitor.burn_in:
            c = counts[: k + 1]
            outside = (c < lo[k - 1][:, None]) | (c > hi[k - 1][:, None])
            alarmed += np.where(outside, new, 0.0).sum(axis=1)
            new[outside] = 0.0
        f[:, : k + 1] = new
        a = np.clip(alarmed, 0.0, 1.0)
        if dim == 1:
            out[k - 1] = a[0]
        else:
            # channels are independent: P(no alarm) = prod_i (1 - a_i); log1p keeps small
            # probabilities accurate.
            with np.errstate(divide="ignore"):
                out[k - 1] = -np.expm1(np.sum(np.log1p(-a)))
    return out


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
    ``M^alpha`` of the paper, or the nominal ones for false alarms).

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
        Time-varying half-widths, as for :class:`Monitor`.

    Returns
    -------
    ndarray, shape (steps,)
        Entry ``k - 1`` is ``P(the test failed at some step j <= k)``; non-decreasing.

    Notes
    -----
    Dynamic programming over delivery counts: for each channel the distribution of the count
    ``c_k`` restricted to the paths that have not alarmed is propagated by
    ``f_k(c) = (1 - p_k) f_{k-1}(c) + p_k f_{k-1}(c - 1)`` (a Poisson-binomial recursion for
    time-varying ``p_k``), then the mass outside the integer bounds of step ``k``
    (:meth:`Monitor.count_bounds`) is absorbed as "alarmed".  An alarm of the monitor is the
    union of the channel alarms; with independent channels
    ``P(no alarm by k) = prod_i P(channel i has not alarmed by k)``.  A shared channel has a
    single count.  Cost ``O(steps^2)`` per channel, vectorised over counts.

    Examples
    --------
    The test as printed alarms at once (module notes):

    >>> float(false_alarm_probability(DetectionRegion(0.7, 0.1), 1)[0])
    1.0
    """
    monitor = Monitor(region, burn_in=burn_in, epsilon_schedule=epsilon_schedule)
    return _alarm_probability(monitor, p, steps)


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
        Time-varying half-widths, as for :class:`Monitor`.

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
