r"""The paper's running-mean test behind the :class:`DeliveryMonitor` interface (``eq:region``).

An adapter over :class:`dosctl.detection.Monitor`: the statistic is
:math:`\hat\mu_{i,k} = \frac1k \sum_{j \le k} (V_j)_{i,i}`, the alarm
:math:`|\hat\mu_{i,k} - \mu_i| > \varepsilon` at the tested steps ``k > burn_in``.  ``run`` and
the cumulative alarm probability are :meth:`dosctl.detection.Monitor.run` and its exact dynamic
programme over delivery counts; ``update`` and the per-step probability use the same integer
count bounds (:meth:`dosctl.detection.Monitor.count_bounds`).
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np

from .._validate import FloatArray, as_int
from ..detection import DetectionRegion, Monitor
from ..errors import InputError
from .base import BoolArray, DeliveryMonitor, IntArray

__all__ = ["RunningMeanMonitor"]


class RunningMeanMonitor(DeliveryMonitor):
    r"""Running mean of deliveries against ``C(M, L)`` (paper, label ``eq:region``).

    Parameters
    ----------
    nominal : float, sequence of float or DetectionRegion
        Nominal delivery means ``mu`` (float: shared channel).
    threshold : float, optional
        Half-width ``eps >= 0`` (times ``scale``); ``None`` takes the region's ``epsilon``
        (which must then be equal on all channels).
    burn_in : int, optional
        No test for ``k <= burn_in`` (default 0; the test as printed alarms at ``k = 1``, see
        :mod:`dosctl.detection`).
    scale : float or sequence of float, optional
        Per-channel factors: channel ``i`` uses ``eps_i = threshold * scale[i]``.

    Notes
    -----
    Exact for every run length: ``O(steps^2)`` per channel (cumulative: the dynamic programme
    of :func:`dosctl.detection.alarm_probability`; per step: the Poisson-binomial law of the
    count).
    """

    family = "running_mean"

    def __init__(
        self, nominal: Any, threshold: Any = None, *, burn_in: int = 0, scale: Any = None
    ) -> None:
        if threshold is None:
            if not isinstance(nominal, DetectionRegion):
                raise InputError(
                    "threshold is required unless nominal is a DetectionRegion; found None"
                )
            eps = nominal.epsilon
            if np.any(eps != eps[0]):
                raise InputError(
                    "threshold=None needs a region with one epsilon for all channels; found "
                    f"{eps.tolist()}"
                )
            threshold = float(eps[0])
        self.burn_in = as_int("burn_in", burn_in, minimum=0)
        super().__init__(nominal, threshold, scale)
        half_widths: float | list[float] = (
            float(self.thresholds[0]) if self._shared else self.thresholds.tolist()
        )
        region = DetectionRegion(self._nominal_arg(), half_widths)
        self.monitor = Monitor(region, burn_in=self.burn_in)
        self._bounds_cache: tuple[IntArray, IntArray] = self.monitor.count_bounds(16)
        # one single-channel Monitor per channel, built once (for _exact_channel)
        self._channel_monitors = [
            Monitor(
                DetectionRegion([float(self._mu[i])], float(self.thresholds[i])),
                burn_in=self.burn_in,
            )
            for i in range(self.dim)
        ]

    def __repr__(self) -> str:
        return (
            f"RunningMeanMonitor({self._nominal_arg()!r}, threshold={self.threshold!r}, "
            f"burn_in={self.burn_in}{self._scale_repr()})"
        )

    def with_threshold(self, threshold: float) -> Self:
        """Same nominal means and burn-in, another half-width.

        Parameters
        ----------
        threshold : float
            The new half-width.

        Returns
        -------
        RunningMeanMonitor
            A new monitor.
        """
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

    def exact_available(self, steps: int) -> bool:
        """Always ``True``: the dynamic programme over counts is exact for every run length.

        Parameters
        ----------
        steps : int
            Run length.

        Returns
        -------
        bool
            ``True``.
        """
        as_int("steps", steps, minimum=1)
        return True

    # ------------------------------------------------------------------ hooks
    def _bounds(self, k: int) -> tuple[IntArray, IntArray]:
        lo, hi = self._bounds_cache
        if lo.shape[0] < k:
            self._bounds_cache = self.monitor.count_bounds(max(k, 2 * lo.shape[0]))
            lo, hi = self._bounds_cache
        return lo[k - 1], hi[k - 1]

    def _reset_state(self) -> None:
        self._count = np.zeros(self.dim, dtype=np.int64)

    def _step(self, v: IntArray) -> BoolArray:
        self._count = self._count + v
        lo, hi = self._bounds(self._k)
        return np.asarray((self._count < lo) | (self._count > hi), dtype=bool)

    def _run_channels(self, d: IntArray) -> BoolArray:
        # detection.Monitor.run gives the union over channels, which is all run needs
        return self.monitor.run(d).alarm[..., None]

    def _exact(self, table: FloatArray, cumulative: bool) -> FloatArray | None:
        if cumulative:
            # + 0.0 turns the -0.0 of 1 - prod(1 - 0) into 0.0
            return (
                np.asarray(self.monitor.alarm_probability(table, table.shape[0]), dtype=float) + 0.0
            )
        return super()._exact(table, cumulative)

    def _exact_channel(self, channel: int, p: FloatArray, cumulative: bool) -> FloatArray | None:
        steps = p.size
        if cumulative:  # the channel's own dynamic programme, through the public API
            return np.asarray(
                self._channel_monitors[channel].alarm_probability(p[:, None], steps),
                dtype=float,
            )
        lo, hi = self.monitor.count_bounds(steps)
        law = np.zeros(steps + 1)
        law[0] = 1.0
        out = np.zeros(steps)
        c = np.arange(steps + 1)
        for k in range(1, steps + 1):
            law[1 : k + 1] = law[1 : k + 1] * (1.0 - p[k - 1]) + law[:k] * p[k - 1]
            law[0] *= 1.0 - p[k - 1]
            if k > self.burn_in:
                outside = (c[: k + 1] < lo[k - 1, channel]) | (c[: k + 1] > hi[k - 1, channel])
                out[k - 1] = law[: k + 1][outside].sum()
        return out

    def _exact_channel_final(self, channel: int, P: FloatArray) -> FloatArray | None:
        # the dynamic programme of dosctl.detection.alarm_probability, over a batch of
        # schedules at once (same operations per schedule)
        b, steps = P.shape
        self._bounds(steps)
        lo = self._bounds_cache[0][:steps, channel]
        hi = self._bounds_cache[1][:steps, channel]
        counts = np.arange(steps + 1)
        f = np.zeros((b, steps + 1))
        f[:, 0] = 1.0
        alarmed = np.zeros(b)
        for k in range(1, steps + 1):
            pk = P[:, k - 1][:, None]
            prev = f[:, :k]
            new = np.zeros((b, k + 1))
            new[:, :k] = prev * (1.0 - pk)
            new[:, 1:] += prev * pk
            if k > self.burn_in:
                c = counts[: k + 1]
                outside = (c < lo[k - 1]) | (c > hi[k - 1])
                alarmed += np.where(outside, new, 0.0).sum(axis=1)
                new[:, outside] = 0.0
            f[:, : k + 1] = new
        return np.clip(alarmed, 0.0, 1.0)

    def _survival_gradient_channel(
        self, channel: int, p: FloatArray
    ) -> tuple[float, FloatArray] | None:
        # The count chain: f_k[c] = P(count c after k steps, no alarm yet) (the dynamic
        # programme of dosctl.detection.alarm_probability), u_k = mix of f_{k-1} by p_k,
        # f_k = m_k * u_k (m_k the passing counts of step k).  Backward: g_T = 1,
        # h_k = m_k * g_k, dS/dp_k = f_{k-1} . (h_k[1:] - h_k[:-1]),
        # g_{k-1} = (1 - p_k) h_k[:-1] + p_k h_k[1:].
        steps = p.size
        self._bounds(steps)
        lo = self._bounds_cache[0][:steps, channel]
        hi = self._bounds_cache[1][:steps, channel]
        counts = np.arange(steps + 1)
        fs: list[FloatArray] = []
        masks: list[FloatArray | None] = []
        f = np.ones(1)
        for k in range(1, steps + 1):
            pk = p[k - 1]
            fs.append(f)
            u = np.zeros(k + 1)
            u[:k] = f * (1.0 - pk)
            u[1:] += f * pk
            if k > self.burn_in:
                c = counts[: k + 1]
                m = ((c >= lo[k - 1]) & (c <= hi[k - 1])).astype(float)
                u *= m
                masks.append(m)
            else:
                masks.append(None)
            f = u
        surv = float(f.sum())
        grad = np.empty(steps)
        g = np.ones(steps + 1)
        for k in range(steps, 0, -1):
            pk = p[k - 1]
            m = masks[k - 1]
            h = g if m is None else g * m
            grad[k - 1] = float(fs[k - 1] @ (h[1:] - h[:-1]))
            g = (1.0 - pk) * h[:-1] + pk * h[1:]
        return surv, grad
