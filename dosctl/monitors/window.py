r"""Fixed-window mean of the last ``w`` deliveries.

The statistic of channel ``i`` at step ``k >= w`` is
:math:`\bar V_{i,k} = \frac1w \sum_{j=k-w+1}^{k} (V_j)_{i,i}`, the alarm
:math:`|\bar V_{i,k} - \mu_i| > h`.  **Rule for the first ``w - 1`` steps: no test** (the window
is not full; a partial window would be the running mean, with its start-up false alarms).

Like :mod:`dosctl.monitors.region` the comparison is on the integer window count
:math:`s_k = w \bar V_{i,k}`: the test passes iff ``lo <= s_k <= hi`` with
``lo = ceil(w (mu - h) - tol)``, ``hi = floor(w (mu + h) + tol)``, ``tol = COUNT_TOL * w``,
so that a count sitting on the boundary is inside in the simulation and in the exact
propagation alike.

Exact alarm probabilities propagate, per channel, the law of the last ``w`` deliveries (the
``2^w`` window patterns) restricted to the runs that have not alarmed; the pattern ``j`` has
bit ``t`` equal to ``V_{k-t}``.  A step maps ``j`` to ``((j << 1) mod 2^w) | V_k``, so every
pattern has two predecessors.  Cost ``O(steps 2^w)`` per channel; exact for
``w <= max_exact_window`` (default 16), Monte Carlo beyond.  A time-varying schedule only
changes the per-step weights.

**Bursty deliveries** (a Gilbert--Elliott chain per channel, beyond the paper): the same
programme carries the chain's state ``s`` beside the pattern, ``f[j, s]``; a step weights
pattern ``j`` by ``d_s`` or ``1 - d_s`` of the state that drew its newest delivery, then
moves the state, ``f <- f P``.  The IID programme is the one-state case; the condition
``w <= max_exact_window`` is the same.
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np

from .._validate import FloatArray, as_int
from ..model.gilbert_elliott import GilbertElliott, as_chain
from .base import BoolArray, DeliveryMonitor, IntArray
from .region import COUNT_TOL

__all__ = ["WindowMonitor"]

#: Largest window handled exactly by default (``2^16`` patterns per channel).
MAX_EXACT_WINDOW = 16


class WindowMonitor(DeliveryMonitor):
    r"""Mean of the last ``window`` deliveries against the nominal mean.

    Parameters
    ----------
    nominal : float, sequence of float or DetectionRegion
        Nominal delivery means ``mu`` (float: shared channel).
    threshold : float
        Half-width ``h >= 0``: alarm when ``|window mean - mu_i| > h``.
    window : int
        Window length ``w >= 1``; steps ``k < w`` are not tested.
    max_exact_window : int, optional
        Largest ``w`` for the exact ``2^w``-pattern propagation (default 16).
    scale : float or sequence of float, optional
        Per-channel factors: channel ``i`` uses ``h_i = threshold * scale[i]``.

    Notes
    -----
    ``window = 1`` tests each delivery on its own.  Exact probabilities: module notes.
    """

    family = "window"

    def __init__(
        self,
        nominal: Any,
        threshold: Any,
        *,
        window: int,
        max_exact_window: int = MAX_EXACT_WINDOW,
        scale: Any = None,
    ) -> None:
        self.window = as_int("window", window, minimum=1)
        self.max_exact_window = as_int("max_exact_window", max_exact_window, minimum=1)
        super().__init__(nominal, threshold, scale)
        w = self.window
        tol = COUNT_TOL * w
        lo = np.ceil(w * (self._mu - self.thresholds) - tol).astype(np.int64)
        hi = np.floor(w * (self._mu + self.thresholds) + tol).astype(np.int64)
        self.count_lo: IntArray = np.maximum(lo, 0)
        self.count_hi: IntArray = np.minimum(hi, w)

    def __repr__(self) -> str:
        return (
            f"WindowMonitor({self._nominal_arg()!r}, threshold={self.threshold!r}, "
            f"window={self.window}{self._scale_repr()})"
        )

    def with_threshold(self, threshold: float) -> Self:
        """Same nominal means and window, another half-width.

        Parameters
        ----------
        threshold : float
            The new half-width.

        Returns
        -------
        WindowMonitor
            A new monitor.
        """
        return type(self)(
            self._nominal_arg(),
            threshold,
            window=self.window,
            max_exact_window=self.max_exact_window,
            scale=self._scale_arg(),
        )

    def threshold_candidates(self, steps: int) -> FloatArray:
        """Scaled deviations ``|s / w - mu_i| / scale_i``, ``0 <= s <= w``, and 0.

        Parameters
        ----------
        steps : int
            Run length (unused: the candidates do not depend on it).

        Returns
        -------
        ndarray
            Sorted unique candidates.
        """
        as_int("steps", steps, minimum=1)
        s = np.arange(self.window + 1) / self.window
        dev = (np.abs(s[None, :] - self._mu[:, None]) / self._scale[:, None]).ravel()
        return np.unique(np.concatenate([np.zeros(1), dev]))

    def exact_available(self, steps: int, chain: GilbertElliott | None = None) -> bool:
        """``True`` iff ``window <= max_exact_window`` (the ``2^w`` patterns are few enough).

        Parameters
        ----------
        steps : int
            Run length (any).

        chain : GilbertElliott, optional
            Bursty deliveries: the same condition (the programme carries the chain's state
            beside the pattern, module notes).

        Returns
        -------
        bool
            Whether alarm probabilities are exact.
        """
        as_int("steps", steps, minimum=1)
        if chain is not None:
            as_chain("chain", chain, self.dim)
        return self.window <= self.max_exact_window

    # ------------------------------------------------------------------ hooks
    def _reset_state(self) -> None:
        self._buffer = np.zeros((self.window, self.dim), dtype=np.int64)
        self._sum = np.zeros(self.dim, dtype=np.int64)

    def _step(self, v: IntArray) -> BoolArray:
        slot = (self._k - 1) % self.window
        self._sum = self._sum - self._buffer[slot] + v
        self._buffer[slot] = v
        if self._k < self.window:
            return np.zeros(self.dim, dtype=bool)
        return np.asarray((self._sum < self.count_lo) | (self._sum > self.count_hi), dtype=bool)

    def _run_channels(self, d: IntArray) -> BoolArray:
        R, steps, dim = d.shape
        w = self.window
        c = np.zeros((R, steps + 1, dim), dtype=np.int64)
        np.cumsum(d, axis=1, out=c[:, 1:])
        alarm = np.zeros((R, steps, dim), dtype=bool)
        if steps >= w:
            s = c[:, w:] - c[:, : steps + 1 - w]  # window counts at steps k = w..steps
            alarm[:, w - 1 :] = (s < self.count_lo) | (s > self.count_hi)
        return alarm

    def _chain(
        self, channel: int
    ) -> tuple[IntArray, IntArray, BoolArray, BoolArray] | None:
        """The chain over the last ``w`` deliveries (bit 0 the newest), or ``None`` if too big.

        Returns each pattern's two predecessors, whether its newest delivery is 1, and whether
        its count alarms.
        """
        w = self.window
        if w > self.max_exact_window:
            return None
        n = 1 << w
        j = np.arange(n, dtype=np.int64)
        pred0 = j >> 1
        pred1 = pred0 | (1 << (w - 1))
        last = (j & 1).astype(bool)
        pop = np.zeros(n, dtype=np.int64)
        for t in range(w):
            pop += (j >> t) & 1
        bad = (pop < self.count_lo[channel]) | (pop > self.count_hi[channel])
        return pred0, pred1, last, bad

    def _propagate(
        self,
        channel: int,
        deliver: FloatArray,
        move: FloatArray | None,
        start: FloatArray,
        cumulative: bool,
    ) -> FloatArray | None:
        """The window's alarm programme over (pattern, channel state), or ``None`` if too big.

        ``f[j, s]``: probability of the last ``w`` deliveries forming pattern ``j`` with the
        channel in state ``s`` at the next step, no alarm yet.  At step ``k`` a state ``s``
        delivers with probability ``deliver[k - 1, s]``, the alarm patterns are absorbed
        (cumulative) or measured (per step), then the state moves by ``move`` (``None``: one
        state, IID deliveries of means ``deliver[:, 0]``).
        """
        chain = self._chain(channel)
        if chain is None:
            return None
        pred0, pred1, last, bad = chain
        w = self.window
        steps = deliver.shape[0]
        f = np.zeros((1 << w, start.size))
        f[0] = start  # before the first step: the (virtual, untested) all-zero window
        out = np.zeros(steps)
        alarmed = 0.0
        for k in range(1, steps + 1):
            dk = deliver[k - 1]
            f = (f[pred0] + f[pred1]) * np.where(last[:, None], dk, 1.0 - dk)
            if k >= w:
                mass = float(f[bad].sum())
                if cumulative:
                    alarmed += mass
                    f[bad] = 0.0
                    out[k - 1] = alarmed
                else:
                    out[k - 1] = mass
            elif cumulative:
                out[k - 1] = alarmed
            if move is not None:
                f = f @ move
        return out

    def _survival_gradient_channel(
        self, channel: int, p: FloatArray
    ) -> tuple[float, FloatArray] | None:
        # chain over the last w deliveries (bit 0 the newest): u_k = q_k * w_k with
        # q_k = f_{k-1}[pred0] + f_{k-1}[pred1], w_k = p_k or 1 - p_k by the newest bit,
        # f_k = u_k outside the alarm set (k >= w).  Backward: h_k = g_k off the alarm set,
        # dS/dp_k = sum h_k q_k (+-1), g_{k-1} = scatter of h_k w_k to both predecessors.
        chain = self._chain(channel)
        if chain is None:
            return None
        pred0, pred1, last, bad = chain
        w = self.window
        n = 1 << w
        sign = np.where(last, 1.0, -1.0)
        keep = ~bad
        steps = p.size
        qs: list[FloatArray] = []
        f = np.zeros(n)
        f[0] = 1.0
        for k in range(1, steps + 1):
            pk = p[k - 1]
            q = f[pred0] + f[pred1]
            qs.append(q)
            f = q * np.where(last, pk, 1.0 - pk)
            if k >= w:
                f = np.where(keep, f, 0.0)
        surv = float(f.sum())
        grad = np.empty(steps)
        g = np.ones(n)
        for k in range(steps, 0, -1):
            pk = p[k - 1]
            h = np.where(keep, g, 0.0) if k >= w else g
            grad[k - 1] = float(np.sum(h * qs[k - 1] * sign))
            hw = h * np.where(last, pk, 1.0 - pk)
            g = np.asarray(
                np.bincount(pred0, weights=hw, minlength=n)
                + np.bincount(pred1, weights=hw, minlength=n),
                dtype=float,
            )
        return surv, grad
