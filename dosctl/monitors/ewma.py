r"""Exponentially weighted moving average (EWMA) of deliveries.

Channel ``i`` keeps :math:`z_{i,k} = (1 - \lambda) z_{i,k-1} + \lambda (V_k)_{i,i}`,
:math:`z_{i,0} = \mu_i`, and alarms at step ``k`` when :math:`|z_{i,k} - \mu_i| > h`
(every step is tested; ``z_0 = mu`` avoids the start-up alarms of the running mean).
``lam = 1`` tests each delivery on its own; small ``lam`` approaches a long window.

**Exact or Monte Carlo.**  The state ``z`` is continuous: after ``k`` steps it takes up to
``2^k`` values (all distinct for generic ``lam``; for ``lam = 1/2`` they are the binary
fractions, still ``2^k``), so no finite lattice exists in general.  The exact method here
propagates the *distinct* values of ``z`` among the runs that have not alarmed, merging runs
only when their floating-point states are equal (sound: the future of a run depends on its
state only), with the same floating-point recursion as the simulation.  It is exact when the
number of states stays at most ``max_states`` (default ``2^16``: short runs, or ``lam = 1``,
or thresholds that prune most runs); otherwise ``alarm_probability`` uses Monte Carlo with a
99 % Clopper-Pearson interval.

**Bursty deliveries** (a Gilbert--Elliott chain per channel, beyond the paper): the same
propagation carries the chain's state ``s`` beside each distinct ``z``, weights ``w[z, s]``;
a step weights the delivered and the lost branch by ``d_s`` and ``1 - d_s``, then moves the
state (``w <- w P``).  The IID propagation is the one-state case; the set of distinct states,
hence the condition ``<= max_states``, is the same (zero weights are kept, not pruned).
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np

from .._validate import FloatArray, as_float, as_int
from .base import BoolArray, DeliveryMonitor, IntArray

__all__ = ["EWMAMonitor"]

#: Default bound on the number of distinct EWMA states in the exact propagation.
MAX_EWMA_STATES = 1 << 16


class EWMAMonitor(DeliveryMonitor):
    r"""EWMA of deliveries against the nominal mean.

    Parameters
    ----------
    nominal : float, sequence of float or DetectionRegion
        Nominal delivery means ``mu`` (float: shared channel); also the start ``z_0``.
    threshold : float
        Half-width ``h >= 0``: alarm when ``|z_k - mu_i| > h``.
    lam : float
        Smoothing weight ``lambda`` in ``(0, 1]``.
    max_states : int, optional
        Bound on the distinct states of the exact propagation (default ``2^16``).
    scale : float or sequence of float, optional
        Per-channel factors: channel ``i`` uses ``h_i = threshold * scale[i]``.

    Notes
    -----
    See the module notes for when the alarm probability is exact.
    """

    family = "ewma"

    def __init__(
        self,
        nominal: Any,
        threshold: Any,
        *,
        lam: Any,
        max_states: int = MAX_EWMA_STATES,
        scale: Any = None,
    ) -> None:
        self.lam = as_float("lam", lam, minimum=0.0, maximum=1.0, strict_minimum=True)
        self.max_states = as_int("max_states", max_states, minimum=1)
        super().__init__(nominal, threshold, scale)

    def __repr__(self) -> str:
        return (
            f"EWMAMonitor({self._nominal_arg()!r}, threshold={self.threshold!r}, "
            f"lam={self.lam!r}{self._scale_repr()})"
        )

    def with_threshold(self, threshold: float) -> Self:
        """Same nominal means and ``lam``, another half-width.

        Parameters
        ----------
        threshold : float
            The new half-width.

        Returns
        -------
        EWMAMonitor
            A new monitor.
        """
        return type(self)(
            self._nominal_arg(),
            threshold,
            lam=self.lam,
            max_states=self.max_states,
            scale=self._scale_arg(),
        )

    def threshold_ceiling(self, steps: int) -> float:
        """``max_i max(mu_i, 1 - mu_i) / scale_i``: ``z`` stays in ``[0, 1]``, no alarm above.

        Parameters
        ----------
        steps : int
            Run length (unused).

        Returns
        -------
        float
            The bracket's upper end.
        """
        del steps
        return float(np.max(np.maximum(self._mu, 1.0 - self._mu) / self._scale))

    # ------------------------------------------------------------------ recursion
    def _next(self, z: Any, v: Any) -> Any:
        # the one recursion used by update, run and the exact propagation (bit-identical)
        return (1.0 - self.lam) * z + self.lam * v

    def _reset_state(self) -> None:
        self._z = np.array(self._mu, dtype=float)

    def _step(self, v: IntArray) -> BoolArray:
        self._z = self._next(self._z, v.astype(float))
        return np.asarray(np.abs(self._z - self._mu) > self.thresholds, dtype=bool)

    def _run_channels(self, d: IntArray) -> BoolArray:
        R, steps, dim = d.shape
        z = np.broadcast_to(self._mu, (R, dim)).astype(float)
        alarm = np.empty((R, steps, dim), dtype=bool)
        df = d.astype(float)
        for k in range(steps):
            z = self._next(z, df[:, k])
            alarm[:, k] = np.abs(z - self._mu) > self.thresholds
        return alarm

    def _propagate(
        self,
        channel: int,
        deliver: FloatArray,
        move: FloatArray | None,
        start: FloatArray,
        cumulative: bool,
    ) -> FloatArray | None:
        """The programme over (distinct ``z``, channel state), or ``None`` past ``max_states``.

        ``w[x, s]``: probability of the statistic ``z[x]`` with the channel in state ``s`` at
        the next step, no alarm yet.  At step ``k`` a state ``s`` delivers with probability
        ``deliver[k - 1, s]``, the alarming statistics are absorbed (cumulative) or measured
        (per step), equal statistics merged, then the state moves by ``move`` (``None``: one
        state, IID deliveries of means ``deliver[:, 0]``).
        """
        mu = self._mu[channel]
        h = self.thresholds[channel]
        n = start.size
        cols = np.arange(n)
        z = np.array([mu])
        w = np.asarray(start, dtype=float)[None, :]
        out = np.zeros(deliver.shape[0])
        alarmed = 0.0
        for k in range(deliver.shape[0]):
            dk = deliver[k]
            z_all = np.concatenate([self._next(z, 0.0), self._next(z, 1.0)])
            w_all = np.concatenate([w * (1.0 - dk), w * dk])
            bad = np.abs(z_all - mu) > h
            mass = float(w_all[bad].sum())
            if cumulative:
                alarmed += mass
                out[k] = alarmed
                z_all, w_all = z_all[~bad], w_all[~bad]
            else:
                out[k] = mass
            z, inv = np.unique(z_all, return_inverse=True)
            w = np.bincount((inv.ravel()[:, None] * n + cols).ravel(), weights=w_all.ravel(),
                            minlength=z.size * n).reshape(z.size, n)
            if z.size > self.max_states:
                return None
            if move is not None:
                w = w @ move
        return out

    def _survival_gradient_channel(
        self, channel: int, p: FloatArray
    ) -> tuple[float, FloatArray] | None:
        # the chain of _exact_channel (cumulative) over the reachable statistics: each state
        # splits into lost / delivered (weights 1 - p_k, p_k), alarmed ones are dropped and
        # equal statistics merged.  Backward through the same maps: a = g_k pulled back to
        # the split states, dS/dp_k = w_{k-1} . (a_delivered - a_lost).
        mu = self._mu[channel]
        h = self.thresholds[channel]
        z = np.array([mu])
        w = np.array([1.0])
        tape: list[tuple[FloatArray, BoolArray, IntArray]] = []
        for k in range(p.size):
            pk = p[k]
            z_all = np.concatenate([self._next(z, 0.0), self._next(z, 1.0)])
            w_all = np.concatenate([w * (1.0 - pk), w * pk])
            keep = ~(np.abs(z_all - mu) > h)
            z, inv = np.unique(z_all[keep], return_inverse=True)
            inv = inv.ravel()
            tape.append((w, keep, inv))
            w = np.bincount(inv, weights=w_all[keep], minlength=z.size)
            if z.size > self.max_states:
                return None
        surv = float(w.sum())
        grad = np.empty(p.size)
        g = np.ones(w.size)
        for k in range(p.size - 1, -1, -1):
            pk = p[k]
            w_prev, keep, inv = tape[k]
            a = np.zeros(keep.size)
            a[keep] = g[inv]
            n = w_prev.size
            grad[k] = float(w_prev @ (a[n:] - a[:n]))
            g = (1.0 - pk) * a[:n] + pk * a[n:]
        return surv, grad
