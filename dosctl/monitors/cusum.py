r"""Two-sided CUSUM test for a shift of the delivery mean in either direction.

Channel ``i`` keeps (Page's recursion, both directions, ``S_0^+ = S_0^- = 0``)

.. math::

    S_k^+ = \max(0, S_{k-1}^+ + (V_k - \mu_i) - \kappa), \qquad
    S_k^- = \max(0, S_{k-1}^- - (V_k - \mu_i) - \kappa),

and alarms at step ``k`` when :math:`S_k^+ > h` or :math:`S_k^- > h`.  ``kappa >= 0`` is the
allowance (half the smallest shift of interest), ``h`` the threshold.  Every step is tested.

**The lattice.**  Write :math:`\mu_i = a/q` and :math:`\kappa = c/q` with a common denominator
``q`` (the least one: the lcm of the denominators of the two rationals within ``1e-12`` of the
floats, denominators up to ``max_denominator``, default 1000; ``mu = 0.7``, ``kappa = 0.1``
give ``q = 10``).  The increments of ``q S^+`` are the integers ``q - a - c`` (delivered) and
``-a - c`` (lost), those of ``q S^-`` are ``a - c`` (lost) and ``a - c - q`` (delivered), and the
clip at 0 keeps integers integers, so ``q S^{+/-}`` are non-negative integers.  The alarm
``S > h`` is ``q S > H`` with ``H = floor(q h + tol)``, ``tol = COUNT_TOL * max(1, q h)``.
Among the runs that have not alarmed ``(q S^+, q S^-)`` lies in ``{0..H}^2``, and within
``steps`` steps also in ``{0..steps u^+} x {0..steps u^-}`` (``u^+ = q - a - c`` and
``u^- = a - c`` the largest increments; a statistic with ``u <= 0`` stays at 0): a finite chain,
propagated exactly step by step (a time-varying schedule only changes the weights).
Per-step probabilities do not absorb, so they use the reachable range alone.  When the
lattice exists, ``update`` and ``run`` also compute in integer units of ``1/q``, so
simulation and exact probabilities agree on every sequence.  Without a lattice
(irrational-looking ``mu`` or ``kappa``) the recursion is evaluated in floating point and
``alarm_probability`` uses Monte Carlo; so it does when the chain would exceed
``max_states`` (default ``2^20``) states.

**Bursty deliveries** (a Gilbert--Elliott chain per channel, beyond the paper): the same
lattice programme carries the chain's state ``s`` beside ``(q S^+, q S^-)``; a step weights the
delivered and the lost move by ``d_s`` and ``1 - d_s``, then moves the state (``f <- f P``).
The IID programme is the one-state case; the conditions (a lattice, at most ``max_states``
lattice states) are the same.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any, Self

import numpy as np

from .._validate import FloatArray, as_float, as_int
from ..model.gilbert_elliott import GilbertElliott, as_chain
from .base import BoolArray, DeliveryMonitor, IntArray
from .region import COUNT_TOL

__all__ = ["CusumMonitor", "lattice_denominator"]

#: Default bound on the number of lattice states of the exact chain.
MAX_CUSUM_STATES = 1 << 20


def lattice_denominator(values: list[float], max_denominator: int = 1000) -> int | None:
    """Least common denominator ``q`` of the rationals nearest to ``values``, if any.

    Parameters
    ----------
    values : list of float
        Numbers to put on a common grid ``Z / q``.
    max_denominator : int, optional
        Largest denominator tried per value.

    Returns
    -------
    int or None
        ``q`` such that every value is within ``1e-12`` of a multiple of ``1/q``, or ``None``
        when some value has no rational of denominator ``<= max_denominator`` that close.
    """
    q = 1
    for x in values:
        frac = Fraction(x).limit_denominator(max_denominator)
        if abs(float(frac) - x) > 1e-12:
            return None
        q = q * frac.denominator // math.gcd(q, frac.denominator)
    return q


class CusumMonitor(DeliveryMonitor):
    r"""Two-sided CUSUM of deliveries (module notes).

    Parameters
    ----------
    nominal : float, sequence of float or DetectionRegion
        Nominal delivery means ``mu`` (float: shared channel).
    threshold : float
        Decision threshold ``h >= 0``.
    drift : float
        Allowance ``kappa >= 0`` subtracted from every increment.
    max_denominator : int, optional
        Largest denominator of ``mu_i`` and ``kappa`` searched for the lattice (default 1000).
    max_states : int, optional
        Bound on the lattice states of the exact chain (default ``2^20``).
    scale : float or sequence of float, optional
        Per-channel factors: channel ``i`` uses ``h_i = threshold * scale[i]``.

    Attributes
    ----------
    denominators : list of int or None
        Lattice denominator ``q_i`` per channel (``None``: no lattice, floating point).
    """

    family = "cusum"

    def __init__(
        self,
        nominal: Any,
        threshold: Any,
        *,
        drift: Any,
        max_denominator: int = 1000,
        max_states: int = MAX_CUSUM_STATES,
        scale: Any = None,
    ) -> None:
        self.drift = as_float("drift", drift, minimum=0.0)
        self.max_denominator = as_int("max_denominator", max_denominator, minimum=1)
        self.max_states = as_int("max_states", max_states, minimum=1)
        super().__init__(nominal, threshold, scale)
        self.denominators: list[int | None] = []
        # integer increments (up on delivery, up on loss, down-stat on delivery, on loss)
        self._inc: list[tuple[int, int, int, int]] = []
        self._H: list[int] = []
        for mu, h in zip(self._mu, self.thresholds, strict=True):
            q = lattice_denominator([float(mu), self.drift], self.max_denominator)
            self.denominators.append(q)
            if q is None:
                self._inc.append((0, 0, 0, 0))
                self._H.append(0)
                continue
            a = round(float(mu) * q)
            c = round(self.drift * q)
            self._inc.append((q - a - c, -a - c, a - c - q, a - c))
            qh = q * float(h)
            self._H.append(math.floor(qh + COUNT_TOL * max(1.0, qh)))
        self._lattice = all(q is not None for q in self.denominators)
        self._reset_state()  # the base class reset before the lattice was known

    def __repr__(self) -> str:
        return (
            f"CusumMonitor({self._nominal_arg()!r}, threshold={self.threshold!r}, "
            f"drift={self.drift!r}{self._scale_repr()})"
        )

    @property
    def lattice(self) -> bool:
        """Whether every channel has a lattice (integer arithmetic, exact probabilities)."""
        return self._lattice

    def with_threshold(self, threshold: float) -> Self:
        """Same nominal means and drift, another threshold.

        Parameters
        ----------
        threshold : float
            The new threshold ``h``.

        Returns
        -------
        CusumMonitor
            A new monitor.
        """
        return type(self)(
            self._nominal_arg(),
            threshold,
            drift=self.drift,
            max_denominator=self.max_denominator,
            max_states=self.max_states,
            scale=self._scale_arg(),
        )

    def threshold_ceiling(self, steps: int) -> float:
        """``steps * max(1 - mu_i - kappa, mu_i - kappa, 0) / scale_i`` (+ 1): above all.

        Parameters
        ----------
        steps : int
            Run length.

        Returns
        -------
        float
            The bracket's upper end.
        """
        up = np.maximum(np.maximum(1.0 - self._mu - self.drift, self._mu - self.drift), 0.0)
        return float(steps * np.max(up / self._scale)) + 1.0

    def threshold_candidates(self, steps: int) -> FloatArray | None:
        """Scaled lattice points ``j / (q_i scale_i)`` up to the largest reachable statistic.

        Parameters
        ----------
        steps : int
            Run length.

        Returns
        -------
        ndarray or None
            Sorted unique candidates, ``None`` without a lattice.
        """
        steps = as_int("steps", steps, minimum=1)
        if not self._lattice:
            return None
        vals = []
        for q, inc, sc in zip(self.denominators, self._inc, self._scale, strict=True):
            assert q is not None
            top = steps * max(inc[0], inc[3], 0)
            vals.append(np.arange(top + 1) / q / sc)
        return np.unique(np.concatenate(vals))

    def _chain_size(self, channel: int, steps: int, cumulative: bool) -> tuple[int, int]:
        up1, _, _, dn0 = self._inc[channel]
        np_ = steps * max(up1, 0) + 1
        nm = steps * max(dn0, 0) + 1
        if cumulative:
            H = self._H[channel]
            np_, nm = min(np_, H + 1), min(nm, H + 1)
        return np_, nm

    def exact_available(self, steps: int, chain: GilbertElliott | None = None) -> bool:
        """``True`` iff every channel has a lattice and its chain has ``<= max_states`` states.

        Parameters
        ----------
        steps : int
            Run length.

        chain : GilbertElliott, optional
            Bursty deliveries: the same condition (the programme carries the chain's state
            beside the lattice state, module notes).

        Returns
        -------
        bool
            Whether ``P(alarm by k)`` is exact (per-step probabilities need the larger,
            non-absorbing chain, see the module notes).
        """
        steps = as_int("steps", steps, minimum=1)
        if chain is not None:
            as_chain("chain", chain, self.dim)
        if not self._lattice:
            return False
        sizes = [self._chain_size(i, steps, True) for i in range(self.dim)]
        return all(a * b <= self.max_states for a, b in sizes)

    # ------------------------------------------------------------------ recursion
    def _reset_state(self) -> None:
        if getattr(self, "_lattice", False):
            self._sp: Any = np.zeros(self.dim, dtype=np.int64)
            self._sm: Any = np.zeros(self.dim, dtype=np.int64)
        else:
            self._sp = np.zeros(self.dim)
            self._sm = np.zeros(self.dim)

    def _int_increments(self) -> tuple[IntArray, IntArray, IntArray, IntArray]:
        arr = np.array(self._inc, dtype=np.int64)
        return arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3]

    def _advance(self, sp: Any, sm: Any, v: Any) -> tuple[Any, Any, BoolArray]:
        # one step of both statistics, shared by update and run; v broadcasts over channels
        if self._lattice:
            up1, up0, dn1, dn0 = self._int_increments()
            H = np.array(self._H, dtype=np.int64)
            sp = np.maximum(0, sp + np.where(v == 1, up1, up0))
            sm = np.maximum(0, sm + np.where(v == 1, dn1, dn0))
            return sp, sm, (sp > H) | (sm > H)
        dev = v - self._mu
        sp = np.maximum(0.0, sp + dev - self.drift)
        sm = np.maximum(0.0, sm - dev - self.drift)
        return sp, sm, (sp > self.thresholds) | (sm > self.thresholds)

    def _step(self, v: IntArray) -> BoolArray:
        self._sp, self._sm, alarm = self._advance(
            self._sp, self._sm, v if self._lattice else v.astype(float)
        )
        return np.asarray(alarm, dtype=bool)

    def _run_channels(self, d: IntArray) -> BoolArray:
        R, steps, dim = d.shape
        if self._lattice:
            sp: Any = np.zeros((R, dim), dtype=np.int64)
            sm: Any = np.zeros((R, dim), dtype=np.int64)
            dd: Any = d
        else:
            sp, sm, dd = np.zeros((R, dim)), np.zeros((R, dim)), d.astype(float)
        alarm = np.empty((R, steps, dim), dtype=bool)
        for k in range(steps):
            sp, sm, alarm[:, k] = self._advance(sp, sm, dd[:, k])
        return alarm

    def statistics(self) -> tuple[FloatArray, FloatArray]:
        """Current ``(S^+, S^-)`` per channel of the :meth:`update` state.

        Returns
        -------
        s_plus, s_minus : ndarray, shape (dim,)
            The statistics (in units of 1, also on the lattice).
        """
        if self._lattice:
            q = np.array(self.denominators, dtype=float)
            return self._sp / q, self._sm / q
        return np.array(self._sp, dtype=float), np.array(self._sm, dtype=float)

    def _survival_gradient_channel(
        self, channel: int, p: FloatArray
    ) -> tuple[float, FloatArray] | None:
        # the chain of _exact_channel (cumulative): f_k = sum_t bincount(idx_t, w_t f_{k-1}
        # off bad_t), w_t = 1 - p_k (lost) or p_k (delivered).  Backward: g_T = 1,
        # dS/dp_k = f_{k-1} . (keep_1 g_k[idx_1] - keep_0 g_k[idx_0]),
        # g_{k-1} = sum_t w_t keep_t g_k[idx_t].
        steps = p.size
        chain = self._transitions(channel, steps, True)
        if chain is None:
            return None
        size, ((i0, bad0), (i1, bad1)) = chain
        k0, k1 = ~bad0, ~bad1
        fs: list[FloatArray] = []
        f = np.zeros(size)
        f[0] = 1.0
        for k in range(steps):
            pk = p[k]
            fs.append(f)
            f = np.asarray(
                np.bincount(i0, weights=np.where(k0, f * (1.0 - pk), 0.0), minlength=size)
                + np.bincount(i1, weights=np.where(k1, f * pk, 0.0), minlength=size),
                dtype=float,
            )
        surv = float(f.sum())
        grad = np.empty(steps)
        g = np.ones(size)
        for k in range(steps - 1, -1, -1):
            pk = p[k]
            a0 = np.where(k0, g[i0], 0.0)
            a1 = np.where(k1, g[i1], 0.0)
            grad[k] = float(fs[k] @ (a1 - a0))
            g = (1.0 - pk) * a0 + pk * a1
        return surv, grad

    def _transitions(
        self, channel: int, steps: int, cumulative: bool
    ) -> tuple[int, list[tuple[IntArray, BoolArray]]] | None:
        """The channel's chain over ``(q S^+, q S^-)``, or ``None`` if there is none.

        Returns its size and, for a lost and for a delivered packet, each state's target index
        and whether that step alarms; ``None`` when the channel has no lattice or the chain
        exceeds ``max_states``.
        """
        if self.denominators[channel] is None:
            return None
        up1, up0, dn1, dn0 = self._inc[channel]
        H = self._H[channel]
        # reachable range of q S^+ and q S^- within `steps` steps; absorbing runs also stop at H
        np_, nm = self._chain_size(channel, steps, cumulative)
        if np_ * nm > self.max_states:
            return None
        grid_p, grid_m = np.meshgrid(np.arange(np_), np.arange(nm), indexing="ij")
        sp, sm = grid_p.ravel(), grid_m.ravel()
        targets = []
        for du, dd in ((up0, dn0), (up1, dn1)):  # lost, delivered
            tp = np.maximum(0, sp + du)
            tm = np.maximum(0, sm + dd)
            bad = (tp > H) | (tm > H)
            idx = np.minimum(tp, np_ - 1) * nm + np.minimum(tm, nm - 1)
            targets.append((idx, bad))
        return np_ * nm, targets

    def _propagate(
        self,
        channel: int,
        deliver: FloatArray,
        move: FloatArray | None,
        start: FloatArray,
        cumulative: bool,
    ) -> FloatArray | None:
        """The lattice programme over (``(q S^+, q S^-)``, channel state), or ``None``.

        ``f[x, s]``: probability of lattice state ``x`` with the channel in state ``s`` at the
        next step, no alarm yet.  At step ``k`` a state ``s`` delivers with probability
        ``deliver[k - 1, s]``, the alarming moves are absorbed (cumulative) or measured (per
        step), then the state moves by ``move`` (``None``: one state, IID deliveries of means
        ``deliver[:, 0]``).
        """
        steps = deliver.shape[0]
        chain = self._transitions(channel, steps, cumulative)
        if chain is None:
            return None
        size, targets = chain
        n = start.size
        cols = np.arange(n)
        f = np.zeros((size, n))
        f[0] = start
        out = np.zeros(steps)
        alarmed = 0.0
        for k in range(steps):
            dk = deliver[k]
            new = np.zeros(size * n)
            mass = 0.0
            for (idx, bad), wv in zip(targets, (1.0 - dk, dk), strict=True):
                g = f * wv
                mass += float(g[bad].sum())
                if cumulative:
                    g = np.where(bad[:, None], 0.0, g)
                new += np.bincount((idx[:, None] * n + cols).ravel(), weights=g.ravel(),
                                   minlength=size * n)
            f = new.reshape(size, n)
            if move is not None:
                f = f @ move
            if cumulative:
                alarmed += mass
                out[k] = alarmed
            else:
                out[k] = mass
        return out
