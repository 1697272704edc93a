r"""The paper's detector: the running mean of deliveries against ``C(M, L)`` (``eq:region``).

Section "Monitoring of Packet Losses and Attack Detection" of the paper.  The operator
estimates the delivery mean of every actuation channel by the running average

.. math:: \hat\mu_{i,k} = \frac1k \sum_{j=1}^k (V_j)_{i,i}

(``V = 1`` means *delivered*) and declares an attack at step ``k`` when
:math:`\widehat M_k \notin C(M, L_k)`, the region of :class:`dosctl.DetectionRegion`
with half-widths ``L_k`` (constant, or the time-varying schedule the paper allows), tested at
the steps ``k > burn_in``.  :class:`RunningMeanMonitor` is that test behind the
:class:`~dosctl.monitors.DeliveryMonitor` interface: ``update`` / ``run`` on deliveries, the
exact alarm probabilities, their gradient, calibration.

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
stationary region is the intersection of the regions actually tested,
:meth:`RunningMeanMonitor.effective_region`.

**One alarm recursion.** Every exact probability of the monitor is the dynamic programme over
delivery counts on the integer bounds of :meth:`RunningMeanMonitor.count_bounds` (the
comparison of :mod:`dosctl.monitors.region`): :func:`_count_chain` for the cumulative ones
under IID deliveries (batched over schedules, and the forward pass of the gradient), the same
recursion with the channel's state as a second coordinate for per-step probabilities and for
bursty deliveries (a Gilbert--Elliott chain, one state for IID).  ``update`` and ``run`` use
the same bounds, so the simulated monitor and the dynamic programme agree on every sequence.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Self

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_float_array, as_int
from ..errors import DimensionError, InputError
from ..model.gilbert_elliott import GilbertElliott
from .base import BoolArray, DeliveryMonitor, IntArray
from .region import COUNT_TOL, DetectionRegion, EpsilonSchedule

__all__ = ["RunningMeanMonitor"]


def _count_chain(
    P: FloatArray, lo: IntArray, hi: IntArray, burn_in: int, keep: bool = False
) -> tuple[FloatArray, list[FloatArray]]:
    r"""The running mean's alarm recursion over delivery counts, for a batch of schedules.

    ``f_k(c) = P(count c after k steps, no alarm yet)`` follows
    ``f_k(c) = (1 - p_k) f_{k-1}(c) + p_k f_{k-1}(c - 1)`` (a Poisson-binomial recursion for
    time-varying ``p_k``); at a tested step ``k > burn_in`` the mass outside the integer bounds
    ``[lo_k, hi_k]`` is absorbed as "alarmed".  Cost ``O(steps^2)`` per schedule.

    Parameters
    ----------
    P : ndarray, shape (b, steps)
        Delivery means of one channel, one schedule per row.
    lo, hi : ndarray of int, shape (>= steps,)
        Count bounds of the channel (:meth:`RunningMeanMonitor.count_bounds`).
    burn_in : int
        No test for ``k <= burn_in``.
    keep : bool, optional
        Also return ``f_{k-1}`` of the first schedule for every ``k`` (the forward vectors of
        the gradient's backward pass) and ``f_steps`` last.

    Returns
    -------
    alarmed : ndarray, shape (b, steps)
        ``P(alarm at some step j <= k)`` per schedule (not clipped).
    forward : list of ndarray
        ``[f_0, ..., f_steps]`` of the first schedule when ``keep``, else empty.
    """
    b, steps = P.shape
    counts = np.arange(steps + 1)
    f = np.zeros((b, steps + 1))
    f[:, 0] = 1.0
    alarmed = np.zeros(b)
    out = np.empty((b, steps))
    forward: list[FloatArray] = []
    for k in range(1, steps + 1):
        pk = P[:, k - 1][:, None]
        prev = f[:, :k]  # counts 0..k-1
        if keep:
            forward.append(prev[0].copy())
        new = np.zeros((b, k + 1))
        new[:, :k] = prev * (1.0 - pk)
        new[:, 1:] += prev * pk
        if k > burn_in:
            c = counts[: k + 1]
            outside = (c < lo[k - 1]) | (c > hi[k - 1])
            alarmed += np.where(outside, new, 0.0).sum(axis=1)
            new[:, outside] = 0.0
        f[:, : k + 1] = new
        out[:, k - 1] = alarmed
    if keep:
        forward.append(f[0].copy())
    return out, forward


class RunningMeanMonitor(DeliveryMonitor):
    r"""Running mean of deliveries against ``C(M, L_k)`` (paper, label ``eq:region``).

    Parameters
    ----------
    nominal : float, sequence of float or DetectionRegion
        Nominal delivery means ``mu`` (float: shared channel), or the region ``C(M, L)``.
    threshold : float, optional
        Half-width ``eps >= 0`` (times ``scale``); ``None`` takes the region's ``epsilon``
        (``nominal`` must then be a :class:`~dosctl.DetectionRegion`; per-channel
        half-widths are kept as they are, and :attr:`threshold` is their largest).
    burn_in : int, optional
        No test for ``k <= burn_in`` (default 0; the test as printed alarms at ``k = 1``, see
        the module notes).
    scale : float or sequence of float, optional
        Per-channel factors: channel ``i`` uses ``eps_i = threshold * scale[i]``.
    epsilon_schedule : callable or array_like, optional
        Time-varying half-widths ``eps_k`` (``L_k`` of the paper), tested in place of the
        constant ones: a callable ``k -> eps_k`` for ``k = 1, 2, ...`` returning a scalar or
        one value per channel, or an array whose row ``k - 1`` is ``eps_k`` (shape ``(T,)`` or
        ``(T, dim)``, ``T >= steps``).  ``None`` (default) tests the constant half-widths.

    Raises
    ------
    InputError
        A bad threshold, burn-in, scale or schedule (negative half-widths, a non-number).
    DimensionError
        A schedule of the wrong shape.

    Notes
    -----
    Exact for every run length: ``O(steps^2)`` per channel (cumulative: the dynamic programme
    over counts of the module notes; per step: the Poisson-binomial law of the count).  With a
    schedule, :attr:`region` is the nominal region (centre and constant half-widths) and
    :meth:`effective_region` the intersection of the regions tested; calibrating the threshold
    (:meth:`with_threshold`) needs a constant half-width.

    Examples
    --------
    The test as printed alarms at once (module notes):

    >>> from dosctl import DetectionRegion
    >>> mon = RunningMeanMonitor(DetectionRegion(0.7, 0.1))
    >>> float(mon.false_alarm_probability(1).values[0])
    1.0
    """

    family = "running_mean"

    def __init__(
        self,
        nominal: Any,
        threshold: Any = None,
        *,
        burn_in: int = 0,
        scale: Any = None,
        epsilon_schedule: EpsilonSchedule | None = None,
    ) -> None:
        from_region = threshold is None
        if from_region:
            if not isinstance(nominal, DetectionRegion):
                raise InputError(
                    "threshold is required unless nominal is a DetectionRegion; found None"
                )
            if scale is not None:
                raise InputError(
                    "scale needs a threshold (threshold=None takes the region's epsilon as "
                    f"it is); found scale={scale!r}"
                )
            threshold = float(np.max(nominal.epsilon))
        self.burn_in = as_int("burn_in", burn_in, minimum=0)
        super().__init__(nominal, threshold, scale)
        if from_region:
            region = nominal
            th = np.array(region.epsilon, dtype=float)
            th.flags.writeable = False
            self._thresholds = th
            sc = th / self._threshold if self._threshold > 0.0 else np.ones(self.dim)
            sc.flags.writeable = False
            self._scale = sc
        else:
            half_widths: float | list[float] = (
                float(self.thresholds[0]) if self._shared else self.thresholds.tolist()
            )
            region = DetectionRegion(self._nominal_arg(), half_widths)
        self._region = region
        self._epsilon_schedule = epsilon_schedule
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
            if arr.ndim != 2 or arr.shape[1] not in (1, self.dim):
                raise DimensionError(
                    "epsilon_schedule must have shape (T,) or (T, "
                    f"{self.dim}); found {np.shape(epsilon_schedule)}"
                )
            if np.any(arr < 0.0):
                raise InputError(
                    f"epsilon_schedule must be >= 0; found {float(arr[arr < 0.0][0]):.6g}"
                )
            self._schedule_arr = np.broadcast_to(arr, (arr.shape[0], self.dim)).copy()
        self._bounds_cache: tuple[IntArray, IntArray] | None = None

    def __repr__(self) -> str:
        if self._schedule_fn is None and self._schedule_arr is None:
            sched = ""
        else:
            sched = ", epsilon_schedule=" + (
                "<callable>" if self._schedule_fn is not None else "<array>"
            )
        return (
            f"RunningMeanMonitor({self._nominal_arg()!r}, threshold={self.threshold!r}, "
            f"burn_in={self.burn_in}{self._scale_repr()}{sched})"
        )

    # ------------------------------------------------------------------ the region
    @property
    def region(self) -> DetectionRegion:
        """The nominal region ``C(M, L)``: centre ``mu``, half-widths :attr:`thresholds`."""
        return self._region

    @property
    def epsilon_schedule(self) -> EpsilonSchedule | None:
        """The time-varying half-widths as given (``None``: constant)."""
        return self._epsilon_schedule

    def epsilon_table(self, steps: int) -> FloatArray:
        """Half-widths ``eps_k`` tested at ``k = 1..steps``.

        Parameters
        ----------
        steps : int
            Number of steps (``>= 1``).

        Returns
        -------
        ndarray, shape (steps, dim)
            Row ``k - 1`` holds ``eps_k`` (the constant :attr:`thresholds` without a schedule).

        Raises
        ------
        DimensionError
            An array schedule shorter than ``steps``, or a callable's value of the wrong shape.
        InputError
            A negative value of a callable schedule.
        """
        steps = as_int("steps", steps, minimum=1)
        dim = self.dim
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
        return np.broadcast_to(self._region.epsilon, (steps, dim)).copy()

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
            ``tol_k = COUNT_TOL * k`` (:mod:`dosctl.monitors.region`).  Steps ``k <= burn_in``
            get the vacuous bounds ``[0, k]``.
        """
        eps = self.epsilon_table(steps)
        lo_f, hi_f = self._region.bounds_for(eps)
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
        tested.  Returns the nominal :attr:`region` when no step is tested.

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
            return self._region
        e = eps.min(axis=0)
        if self._region.shared:
            return DetectionRegion(float(self._region.delivery[0]), float(e[0]))
        return DetectionRegion(self._region.delivery.tolist(), e.tolist())

    # ------------------------------------------------------------------ calibration
    def with_threshold(self, threshold: float) -> Self:
        """Same nominal means, burn-in and scale, another half-width.

        Parameters
        ----------
        threshold : float
            The new half-width.

        Returns
        -------
        RunningMeanMonitor
            A new monitor.

        Raises
        ------
        InputError
            The monitor has an ``epsilon_schedule`` (the schedule sets every tested
            half-width: there is no threshold to replace), or a zero per-channel half-width
            beside a positive one (no scale reproduces it).
        """
        if self._epsilon_schedule is not None:
            raise InputError(
                "with_threshold needs a constant half-width; found a RunningMeanMonitor with "
                "an epsilon_schedule (the schedule sets every tested half-width)"
            )
        return type(self)(
            self._nominal_arg(), threshold, burn_in=self.burn_in, scale=self._scale_arg()
        )

    def threshold_candidates(self, steps: int) -> FloatArray:
        """Scaled deviations ``|c / k - mu_i| / scale_i`` (tested ``k <= steps``), and 0.

        Parameters
        ----------
        steps : int
            Run length.

        Returns
        -------
        ndarray
            Sorted unique candidates.
        """
        steps = as_int("steps", steps, minimum=1)
        vals = [np.zeros(1)]
        for k in range(self.burn_in + 1, steps + 1):
            c = np.arange(k + 1) / k
            vals.append((np.abs(c[None, :] - self._mu[:, None]) / self._scale[:, None]).ravel())
        return np.unique(np.concatenate(vals))

    def exact_available(self, steps: int, chain: GilbertElliott | None = None) -> bool:
        """Always ``True``: the dynamic programme over counts is exact for every run length.

        Parameters
        ----------
        steps : int
            Run length.
        chain : GilbertElliott, optional
            Bursty deliveries (the programme takes the chain's state as well).

        Returns
        -------
        bool
            ``True``.
        """
        as_int("steps", steps, minimum=1)
        return True

    # ------------------------------------------------------------------ hooks
    def _bounds(self, steps: int) -> tuple[IntArray, IntArray]:
        """Count bounds of steps ``1..steps`` (or more), cached and grown by doubling."""
        cache = self._bounds_cache
        if cache is None or cache[0].shape[0] < steps:
            have = 0 if cache is None else cache[0].shape[0]
            want = max(steps, 2 * have, 16)
            if self._schedule_arr is not None:  # never past the end of an array schedule
                want = max(steps, min(want, self._schedule_arr.shape[0]))
            cache = self._bounds_cache = self.count_bounds(want)
        return cache

    def _reset_state(self) -> None:
        self._count = np.zeros(self.dim, dtype=np.int64)

    def _step(self, v: IntArray) -> BoolArray:
        self._count = self._count + v
        lo, hi = self._bounds(self._k)
        k = self._k - 1
        return np.asarray((self._count < lo[k]) | (self._count > hi[k]), dtype=bool)

    def _run_channels(self, d: IntArray) -> BoolArray:
        counts = np.cumsum(d, axis=1, dtype=np.int64)
        lo, hi = self._bounds(d.shape[1])
        steps = d.shape[1]
        return np.asarray((counts < lo[:steps]) | (counts > hi[:steps]), dtype=bool)

    def _channel_bounds(self, channel: int, steps: int) -> tuple[IntArray, IntArray]:
        lo, hi = self._bounds(steps)
        return lo[:steps, channel], hi[:steps, channel]

    def _exact_channel(self, channel: int, p: FloatArray, cumulative: bool) -> FloatArray | None:
        if cumulative:
            lo, hi = self._channel_bounds(channel, p.size)
            return _count_chain(p[None, :], lo, hi, self.burn_in)[0][0]
        return self._propagate(channel, p[:, None], None, np.ones(1), False)

    def _propagate(
        self,
        channel: int,
        deliver: FloatArray,
        move: FloatArray | None,
        start: FloatArray,
        cumulative: bool,
    ) -> FloatArray:
        """The count programme over (count, channel state) for one channel.

        ``f[c, s] = P(count c after k steps, channel state s at step k + 1, no alarm yet)``:
        the delivery of step ``k`` has probability ``deliver[k - 1, s]`` of its state ``s``,
        the count bounds absorb (cumulative) or measure (per step) the mass outside, then the
        state moves by ``move`` (``None``: one state, the Poisson-binomial law of the count
        under IID deliveries of means ``deliver[:, 0]``, the per-step probabilities).  The
        cumulative IID case is :func:`_count_chain` (batched, with the gradient's pass).
        """
        steps = deliver.shape[0]
        lo, hi = self._channel_bounds(channel, steps)
        f = np.zeros((steps + 1, start.size))
        f[0] = start
        c = np.arange(steps + 1)
        out = np.zeros(steps)
        alarmed = 0.0
        for k in range(1, steps + 1):
            dk = deliver[k - 1]
            new = np.zeros((k + 1, start.size))
            new[:k] = f[:k] * (1.0 - dk)
            new[1:] += f[:k] * dk
            if k > self.burn_in:
                outside = (c[: k + 1] < lo[k - 1]) | (c[: k + 1] > hi[k - 1])
                mass = float(new[outside].sum())
                if cumulative:
                    alarmed += mass
                    new[outside] = 0.0
                    out[k - 1] = alarmed
                else:
                    out[k - 1] = mass
            elif cumulative:
                out[k - 1] = alarmed
            f[: k + 1] = new if move is None else new @ move
        return out

    def _exact_channel_final(self, channel: int, P: FloatArray) -> FloatArray | None:
        lo, hi = self._channel_bounds(channel, P.shape[1])
        return np.clip(_count_chain(P, lo, hi, self.burn_in)[0][:, -1], 0.0, 1.0)

    def _survival_gradient_channel(
        self, channel: int, p: FloatArray
    ) -> tuple[float, FloatArray] | None:
        # Forward: the count chain f_k of _count_chain (u_k the mix of f_{k-1} by p_k,
        # f_k = m_k * u_k with m_k the passing counts of step k).  Backward: g_T = 1,
        # h_k = m_k * g_k, dS/dp_k = f_{k-1} . (h_k[1:] - h_k[:-1]),
        # g_{k-1} = (1 - p_k) h_k[:-1] + p_k h_k[1:].
        steps = p.size
        lo, hi = self._channel_bounds(channel, steps)
        _, fs = _count_chain(p[None, :], lo, hi, self.burn_in, keep=True)
        surv = float(fs[-1].sum())
        counts = np.arange(steps + 1)
        grad = np.empty(steps)
        g = np.ones(steps + 1)
        for k in range(steps, 0, -1):
            pk = p[k - 1]
            if k > self.burn_in:
                c = counts[: k + 1]
                h = g * ((c >= lo[k - 1]) & (c <= hi[k - 1]))
            else:
                h = g
            grad[k - 1] = float(fs[k - 1] @ (h[1:] - h[:-1]))
            g = (1.0 - pk) * h[:-1] + pk * h[1:]
        return surv, grad
