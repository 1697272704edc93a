r"""The interface shared by every delivery monitor.

A *delivery monitor* watches the 0/1 delivery indicators ``V_k`` of the actuation channels
(``1`` = delivered) and raises an alarm when a statistic of them
departs from the nominal delivery means ``mu`` (the operator's side of the paper's Section
"Monitoring of Packet Losses and Attack Detection", label ``eq:region``).

Channel models follow :class:`dosctl.DetectionRegion`: a float ``mu`` is **one shared
channel** (one draw per step gates every input, the monitor has one statistic), a sequence
``(mu_1, ..., mu_m)`` is ``m`` independent channels, each with its own statistic.  An alarm of a
multi-channel monitor is the union of its per-channel alarms; under independent deliveries
``P(no alarm) = prod_i P(channel i has not alarmed)``.

Every monitor offers

* :meth:`DeliveryMonitor.reset` / :meth:`DeliveryMonitor.update` -- one step at a time;
* :meth:`DeliveryMonitor.run` -- vectorised over realisations, equal to repeated ``update``;
* :meth:`DeliveryMonitor.alarm_probability` -- ``P(alarm by step k)`` (or ``P(alarm at step
  k)``) under independent Bernoulli deliveries or bursty ones drawn by a Gilbert--Elliott
  chain per channel (:meth:`DeliveryMonitor._exact_channel_markov`: the chain's state in the
  monitor's dynamic programme), exact where the monitor's state is finite and small, Monte
  Carlo with a Clopper-Pearson interval otherwise (:mod:`dosctl.monitors.estimate`); the
  returned :class:`~dosctl.monitors.estimate.AlarmProbability` says which;
* :meth:`DeliveryMonitor.fits` -- the check that the monitor watches a plant's channel.

Over 500 lines for one reason: the interface and the machinery every monitor shares (channel
parsing, schedules, the exact/Monte Carlo switch, gradients, calibration hooks) are one
concept; the argument validators at the top are on their way to :mod:`dosctl._validate`, the
Monte Carlo estimation is in :mod:`dosctl.monitors.estimate` and the monitors themselves live
in their own modules.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Literal, Self

import numpy as np
from numpy.typing import NDArray

from .._validate import (
    FloatArray,
    as_bool,
    as_float,
    as_float_array,
    as_int,
    as_probability,
    as_rng,
    as_seed,
    check_probabilities,
)
from ..errors import DimensionError, InputError, RegionError
from ..model.gilbert_elliott import GilbertElliott, as_chain
from .estimate import (
    DEFAULT_CONFIDENCE,
    DEFAULT_REALIZATIONS,
    AlarmProbability,
    bernoulli_deliveries,
    monte_carlo_result,
)
from .region import REGION_CENTRE_ATOL, DetectionRegion, channel_of, check_channel_model

# the Monte Carlo defaults are those of dosctl.monitors.estimate (also imported from here)
__all__ = ["DEFAULT_CONFIDENCE", "DEFAULT_REALIZATIONS", "DeliveryMonitor"]

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


# ---------------------------------------------------------------------- channel parsing
def resolve_nominal(nominal: Any) -> tuple[FloatArray, bool]:
    """Nominal delivery means and channel model from a float, a sequence or a region.

    Parameters
    ----------
    nominal : float, sequence of float or DetectionRegion
        A float is one shared channel; a sequence is independent channels; a region gives its
        ``delivery`` and ``shared``.

    Returns
    -------
    mu : ndarray, shape (dim,)
        Nominal delivery means (read-only).
    shared : bool
        Whether the monitor watches one shared channel.

    Raises
    ------
    ProbabilityError
        If a mean lies outside ``[0, 1]``.
    DimensionError
        If ``nominal`` has more than one axis or no entry.
    """
    if isinstance(nominal, DetectionRegion):
        mu = np.array(nominal.delivery, dtype=float)
        shared = nominal.shared
    else:
        arr = as_float_array("nominal", nominal)
        if arr.ndim > 1:
            raise DimensionError(
                "nominal must be a float (shared channel) or a 1-D sequence (independent "
                f"channels); found shape {arr.shape}"
            )
        shared = arr.ndim == 0
        mu = arr.reshape(-1).copy()
        if mu.size == 0:
            raise DimensionError("nominal must have at least one channel; found length 0")
        check_probabilities("nominal", mu)
    mu.flags.writeable = False
    return mu, shared


def schedule_table(schedule: Any, dim: int, shared: bool, steps: int) -> FloatArray:
    """Resolve a delivery-mean schedule to a ``(steps, dim)`` table.

    Parameters
    ----------
    schedule : float or array_like
        A float (all channels, all steps); shape ``(dim,)`` (per channel); shape
        ``(steps, dim)`` or ``(steps, 1)`` (per step).  For a one-dimensional monitor (a shared
        channel or a single channel) a vector of length ``steps`` is a per-step schedule.
    dim : int
        Number of monitored channels.
    shared : bool
        Whether the monitor watches one shared channel.
    steps : int
        Number of steps.

    Returns
    -------
    ndarray, shape (steps, dim)
        ``table[k - 1, i]`` is the delivery mean of channel ``i`` at step ``k``.

    Raises
    ------
    DimensionError
        If the shape fits none of the above.
    ProbabilityError
        If a mean lies outside ``[0, 1]``.
    """
    arr = as_float_array("schedule", schedule)
    if arr.ndim == 0:
        table = np.broadcast_to(arr, (steps, dim))
    elif arr.ndim == 1:
        if arr.size == dim:
            table = np.broadcast_to(arr, (steps, dim))
        elif dim == 1 and arr.size == steps:
            table = arr[:, None]
        else:
            what = "1 (shared channel)" if shared else str(dim)
            raise DimensionError(
                f"schedule must be a float, one mean per channel (length {what}) or a per-step "
                f"table of shape ({steps}, {dim}); found length {arr.size}"
            )
    elif arr.ndim == 2:
        if arr.shape[0] != steps or arr.shape[1] not in (1, dim):
            raise DimensionError(
                f"schedule as a per-step table must have shape ({steps}, {dim}); found {arr.shape}"
            )
        table = np.broadcast_to(arr, (steps, dim))
    else:
        raise DimensionError(f"schedule must have at most 2 axes; found shape {arr.shape}")
    check_probabilities("schedule", np.asarray(table))
    return np.array(table, dtype=float)


# ---------------------------------------------------------------------- interface
class DeliveryMonitor(ABC):
    """A test on the delivery indicators of the actuation channels.

    Subclasses define the per-channel statistic and its alarm rule through three hooks:
    :meth:`_reset_state` / :meth:`_step` (one step, for :meth:`update`), :meth:`_run_channels`
    (vectorised, for :meth:`run`) and :meth:`_exact_channel` (finite-state propagation, or
    ``None`` when the state space is too large).  The two simulation paths are written
    separately and tested equal.

    Parameters
    ----------
    nominal : float, sequence of float or DetectionRegion
        Nominal delivery means ``mu``: a float is one shared channel, a sequence independent
        channels (a region gives its own).
    threshold : float
        Alarm threshold ``>= 0`` (the meaning depends on the monitor).
    scale : float or sequence of float, optional
        Positive per-channel factors: channel ``i`` is tested against ``threshold * scale[i]``
        (:attr:`thresholds`), so one scalar still calibrates a family whose channels differ
        (e.g. ``scale = sqrt(mu (1 - mu))``, thresholds in standard deviations of a delivery).
        Default: 1 on every channel.
    """

    #: Short family name used in tables.
    family: str = "monitor"

    def __init__(self, nominal: Any, threshold: Any, scale: Any = None) -> None:
        self._mu, self._shared = resolve_nominal(nominal)
        self._threshold = as_float("threshold", threshold, minimum=0.0)
        if scale is None:
            sc: FloatArray = np.ones(self._mu.size)
        else:
            sc = as_float_array("scale", scale)
            if sc.ndim > 1 or (sc.ndim == 1 and sc.size != self._mu.size):
                raise DimensionError(
                    f"scale must be a float or have one entry per channel (length "
                    f"{self._mu.size}); found shape {sc.shape}"
                )
            sc = np.broadcast_to(sc, self._mu.shape).astype(float)
            if np.any(sc <= 0.0):
                raise InputError(f"scale must be > 0; found {float(np.min(sc))!r}")
        sc.flags.writeable = False
        self._scale = sc
        th = self._threshold * sc
        th.flags.writeable = False
        self._thresholds = th
        self._k = 0
        self._reset_state()

    # ------------------------------------------------------------------ properties
    @property
    def nominal(self) -> FloatArray:
        """Nominal delivery means ``mu`` (length 1 for a shared channel)."""
        return self._mu

    @property
    def shared(self) -> bool:
        """``True`` for one shared channel."""
        return self._shared

    @property
    def dim(self) -> int:
        """Number of monitored statistics: 1 for a shared channel, ``m`` otherwise."""
        return int(self._mu.size)

    @property
    def threshold(self) -> float:
        """The alarm threshold."""
        return self._threshold

    @property
    def scale(self) -> FloatArray:
        """Per-channel factors of the threshold (ones by default)."""
        return self._scale

    @property
    def thresholds(self) -> FloatArray:
        """Per-channel thresholds ``threshold * scale``."""
        return self._thresholds

    def _scale_arg(self) -> list[float] | None:
        return None if np.all(self._scale == 1.0) else self._scale.tolist()

    def _scale_repr(self) -> str:
        s = self._scale_arg()
        return "" if s is None else f", scale={s!r}"

    def fits(self, channel: Any, *, name: str = "monitor") -> Self:
        """Check that the monitor watches a plant's channel; return it.

        A monitor tests the deliveries of one channel model: one statistic on a shared
        channel, one per input on independent channels, around the nominal delivery ``M``
        (label ``eq:region``).  A monitor built for another plant would silently watch other
        means, so every entrance that runs a monitor on a plant (:func:`dosctl.simulate`)
        calls this.

        Parameters
        ----------
        channel : Channel, NetworkedPlant or MPCDesign
            The plant's channel (or a plant or design holding it).
        name : str, optional
            Argument name used in messages (default ``"monitor"``).

        Returns
        -------
        DeliveryMonitor
            The monitor itself.

        Raises
        ------
        RegionError
            A shared-channel monitor on independent channels or vice versa, or nominal means
            other than the plant's (beyond :data:`dosctl.monitors.region.REGION_CENTRE_ATOL`).
        RegionDimensionError
            An independent-channel monitor with a number of channels other than ``m``.
        """
        ch = channel_of(channel, "channel")
        kind = type(self).__name__
        want = f"a monitor on the nominal means {ch.spec!r} (e.g. {kind}(plant.channel.spec, ...))"
        check_channel_model(name, "monitor", "nominal", self._shared, self.dim, ch, want)
        if np.any(np.abs(self._mu - ch.mean) > REGION_CENTRE_ATOL):
            raise RegionError(
                f"{name} must watch the plant's nominal delivery {ch.spec!r} ({want}); found "
                f"a monitor with nominal {self._nominal_arg()!r}"
            )
        return self

    @property
    def step_count(self) -> int:
        """Number of :meth:`update` calls since the last :meth:`reset`."""
        return self._k

    def _nominal_arg(self) -> float | list[float]:
        return float(self._mu[0]) if self._shared else self._mu.tolist()

    @abstractmethod
    def with_threshold(self, threshold: float) -> Self:
        """The same monitor with another threshold (used by calibration).

        Parameters
        ----------
        threshold : float
            The new threshold.

        Returns
        -------
        DeliveryMonitor
            A new monitor of the same family.
        """

    def threshold_candidates(self, steps: int) -> FloatArray | None:
        """Thresholds at which the alarm probability can change, or ``None`` if continuous.

        For count- and lattice-based monitors the alarm event, hence its probability, is a
        right-continuous step function of the threshold: constant on ``[c_j, c_{j+1})``.
        The sorted candidates start at 0 and end at a threshold above which no alarm is
        possible within ``steps``.

        Parameters
        ----------
        steps : int
            Run length.

        Returns
        -------
        ndarray or None
            Sorted candidate thresholds.
        """
        del steps
        return None

    def threshold_ceiling(self, steps: int) -> float:
        """A threshold at which no alarm is possible within ``steps`` (bisection bracket).

        Parameters
        ----------
        steps : int
            Run length.

        Returns
        -------
        float
            Upper end of the threshold bracket.
        """
        del steps
        return 1.0

    # ------------------------------------------------------------------ stepping
    def reset(self) -> None:
        """Forget all deliveries seen by :meth:`update`."""
        self._k = 0
        self._reset_state()

    def update(self, deliveries: Any) -> bool:
        """Feed one step of deliveries; return whether the monitor alarms at this step.

        Parameters
        ----------
        deliveries : int, bool or array_like of {0, 1}
            Shape ``(dim,)``; a scalar on a shared channel (or on one channel); on a shared
            channel also ``(m,)`` with equal entries (the ``m`` inputs gated by one draw).

        Returns
        -------
        bool
            ``True`` if the test fails at this step (not cumulative).

        Raises
        ------
        InputError
            If an entry is not 0 or 1, or a shared channel gets unequal entries.
        DimensionError
            For a wrong number of channels.
        """
        v = np.asarray(deliveries)
        if v.ndim == 0:
            if self.dim != 1:
                raise DimensionError(
                    f"deliveries must have one entry per channel (length {self.dim}); "
                    "found a scalar"
                )
            v = v.reshape(1)
        if v.ndim != 1:
            raise DimensionError(
                f"deliveries must be a vector of length {self.dim}; found shape {v.shape}"
            )
        v = self._as_binary("deliveries", v)
        if v.size != self.dim:
            if not (self._shared and v.size >= 1):
                raise DimensionError(
                    f"deliveries has the wrong number of channels; expected {self.dim}, "
                    f"found {v.size}"
                )
            if np.any(v != v[0]):
                raise InputError(
                    "deliveries must have equal entries on a shared channel (one draw gates "
                    f"all {v.size} inputs); found {v.tolist()}"
                )
            v = v[:1]
        self._k += 1
        return bool(np.any(self._step(v.astype(np.int64))))

    @staticmethod
    def _as_binary(name: str, d: NDArray[Any]) -> NDArray[Any]:
        if d.dtype == np.bool_:
            return d
        if d.dtype.kind not in "iuf":
            raise InputError(f"{name} must be 0/1 or bool; found dtype {d.dtype}")
        bad = (d != 0) & (d != 1)
        if np.any(bad):
            raise InputError(
                f"{name} must contain only 0 (lost) and 1 (delivered); found "
                f"{d[bad].ravel()[0].item()!r}"
            )
        return d

    def run(self, delivered: Any) -> BoolArray:
        """Apply the monitor to delivery sequences (vectorised over realisations).

        Parameters
        ----------
        delivered : array_like of {0, 1} or bool, shape (R, steps, channels) or (steps, channels)
            ``1`` = delivered; ``channels = dim``, or on a shared channel ``m >= 1`` equal
            columns.  A 2-D input is one realisation.

        Returns
        -------
        ndarray of bool, shape (R, steps) (or (steps,))
            ``alarm[r, k - 1]``: the test fails at step ``k`` (not cumulative).  Equal to
            :meth:`reset` followed by ``steps`` calls of :meth:`update`.

        Raises
        ------
        InputError
            If an entry is not 0 or 1, or a shared channel gets unequal columns.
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
        d = self._as_binary("delivered", d)
        _, steps, channels = d.shape
        if steps == 0:
            raise DimensionError("delivered must have at least one step; found 0")
        if channels != self.dim:
            if not (self._shared and channels >= 1):
                raise DimensionError(
                    f"delivered has the wrong number of channels; expected {self.dim}, "
                    f"found {channels}"
                )
            if np.any(d != d[..., :1]):
                raise InputError(
                    "delivered must have equal columns on a shared channel (one draw gates "
                    f"all {channels} inputs); found unequal columns"
                )
            d = d[..., :1]
        alarm = np.any(self._run_channels(d.astype(np.int64)), axis=-1)
        return alarm[0] if single else alarm

    # ------------------------------------------------------------------ hooks
    @abstractmethod
    def _reset_state(self) -> None:
        """Reset the per-channel state used by :meth:`_step`."""

    @abstractmethod
    def _step(self, v: IntArray) -> BoolArray:
        """Advance the state by one step of deliveries ``v`` (dim,); per-channel alarms."""

    @abstractmethod
    def _run_channels(self, d: IntArray) -> BoolArray:
        """Per-channel alarms (R, steps, dim) of deliveries ``d`` (R, steps, dim)."""

    def _exact_channel(self, channel: int, p: FloatArray, cumulative: bool) -> FloatArray | None:
        """Exact per-channel alarm probability (steps,) for means ``p`` (steps,), or ``None``.

        The one-state case of :meth:`_propagate` (IID deliveries of means ``p``).
        """
        return self._propagate(channel, p[:, None], None, np.ones(1), cumulative)

    def _survival_gradient_channel(
        self, channel: int, p: FloatArray
    ) -> tuple[float, FloatArray] | None:
        """Exact ``P(channel has not alarmed by step steps)`` and its gradient in ``p``.

        One forward and one backward pass of the channel's finite-state chain (``p`` of shape
        (steps,); gradient of shape (steps,)), or ``None`` where the monitor has none (the
        default).  See :meth:`alarm_gradient`.
        """
        return None

    def _exact_channel_final(self, channel: int, P: FloatArray) -> FloatArray | None:
        """Exact ``P(channel alarms by step steps)`` for a batch of means ``P`` (b, steps).

        Shape (b,), clipped to ``[0, 1]``; the last entries of :meth:`_exact_channel`
        (the default loops over it; a monitor may propagate the batch at once), or ``None``.
        """
        out = np.empty(P.shape[0])
        for j in range(P.shape[0]):
            a = self._exact_channel(channel, np.ascontiguousarray(P[j]), True)
            if a is None:
                return None
            out[j] = float(np.clip(a[-1], 0.0, 1.0))
        return out

    def _propagate(
        self,
        channel: int,
        deliver: FloatArray,
        move: FloatArray | None,
        start: FloatArray,
        cumulative: bool,
    ) -> FloatArray | None:
        """The channel's exact alarm programme with the delivery channel's state in it.

        Probabilities (steps,) of alarm by (``cumulative``) or at each step, propagating the
        mass of (monitor state, channel state ``s``) among the runs not yet alarmed: at step
        ``k`` a run in state ``s`` is delivered with probability ``deliver[k - 1, s]``, then
        ``s`` moves by the row-stochastic ``move`` (``None``: one state, IID deliveries of
        means ``deliver[:, 0]``); ``start`` is the law of ``s`` at step 1.  ``None`` where the
        monitor has no such programme (the default) or its conditions fail (a long window,
        no CUSUM lattice, too many EWMA states).  A monitor's :meth:`_exact_channel` is its
        one-state case.
        """
        return None

    def _exact_channel_markov(
        self, channel: int, chain: GilbertElliott, steps: int, cumulative: bool
    ) -> FloatArray | None:
        """Exact per-channel alarm probability (steps,) on a one-link Gilbert--Elliott chain.

        :meth:`_propagate` with the chain's two states (delivery ``d_G`` or ``d_B``, the
        chain's transition matrix, started in its stationary law), or ``None`` (Monte Carlo
        of the chain).  Channels are independent links, each with its own statistic, so the
        union of their alarms factors as under IID deliveries (:func:`combine_channels`).
        """
        d = np.array([float(chain.delivery_good[0]), float(chain.delivery_bad[0])])
        return self._propagate(channel, np.broadcast_to(d, (steps, 2)), chain.transition[0],
                               chain.stationary[0], cumulative)

    def _exact_markov(self, chain: GilbertElliott, steps: int,
                      cumulative: bool) -> FloatArray | None:
        per = []
        for i in range(self.dim):
            link = GilbertElliott(*(float(a[i]) for a in (
                chain.good_to_bad, chain.bad_to_good, chain.delivery_good, chain.delivery_bad)))
            a = self._exact_channel_markov(i, link, steps, cumulative)
            if a is None:
                return None
            per.append(np.clip(a, 0.0, 1.0))
        return combine_channels(np.array(per))

    # ------------------------------------------------------------------ probabilities
    def exact_available(self, steps: int, chain: GilbertElliott | None = None) -> bool:
        """Whether :meth:`alarm_probability` can be exact for runs of ``steps`` steps.

        Parameters
        ----------
        steps : int
            Run length.
        chain : GilbertElliott, optional
            Bursty deliveries drawn by this chain instead of IID ones.

        Returns
        -------
        bool
            ``True`` when every channel has a finite, small enough state space (and, with a
            chain, a dynamic programme that takes the chain's state).
        """
        steps = as_int("steps", steps, minimum=1)
        if chain is not None:
            return self._exact_markov(as_chain("chain", chain, self.dim), steps, True) is not None
        p = np.broadcast_to(self._mu, (steps, self.dim))
        return all(
            self._exact_channel(i, np.array(p[:, i]), True) is not None for i in range(self.dim)
        )

    def alarm_probability(
        self,
        schedule: Any,
        steps: int,
        *,
        cumulative: bool = True,
        method: Literal["auto", "exact", "monte_carlo"] = "auto",
        realizations: int = DEFAULT_REALIZATIONS,
        seed: int | np.random.Generator | None = 0,
        confidence: float = DEFAULT_CONFIDENCE,
    ) -> AlarmProbability:
        """Probability that the monitor has alarmed by step ``k`` (or alarms at step ``k``).

        Deliveries are independent Bernoulli variables with means ``schedule`` (the attacked
        means ``M^alpha``, or the nominal ones for false alarms), independent across steps
        and channels (a shared channel has one draw per step); or bursty, drawn by
        Gilbert--Elliott chains started in their stationary law (beyond the paper).

        Parameters
        ----------
        schedule : float, array_like or GilbertElliott
            Delivery means: a float, one per channel ``(dim,)``, or per step ``(steps, dim)``
            (see :func:`schedule_table`); or a :class:`dosctl.GilbertElliott` with one link
            per channel (or one for all): exact where the IID deliveries are (every
            monitor's dynamic programme takes the chain's state, under the same conditions),
            Monte Carlo of the chain otherwise.
        steps : int
            Number of steps ``>= 1``.
        cumulative : bool, optional
            ``True`` (default): ``P(alarm at some step j <= k)``; ``False``: ``P(alarm at
            step k)`` (the per-step false-alarm rate).
        method : {"auto", "exact", "monte_carlo"}, optional
            ``"auto"`` is exact where available (:meth:`exact_available`), Monte Carlo
            otherwise; ``"exact"`` raises if not available.
        realizations : int, optional
            Monte Carlo runs (default 20000).
        seed : int, numpy.random.Generator or None, optional
            Monte Carlo seed (default 0); the same seed gives the same numbers.
        confidence : float, optional
            Level of the Monte Carlo interval (default 0.99).

        Returns
        -------
        AlarmProbability
            Values, method, interval.

        Raises
        ------
        InputError
            For a bad ``method``, ``steps``, ``realizations``, ``seed`` or ``confidence``,
            or ``method="exact"`` where no exact computation exists.
        DimensionError, ProbabilityError
            For a bad ``schedule``.
        """
        steps = as_int("steps", steps, minimum=1)
        cumulative = as_bool("cumulative", cumulative)
        if method not in ("auto", "exact", "monte_carlo"):
            raise InputError(f"method must be 'auto', 'exact' or 'monte_carlo'; found {method!r}")
        chain = (as_chain("schedule", schedule, self.dim)
                 if isinstance(schedule, GilbertElliott) else None)
        table = (np.empty((steps, self.dim)) if chain is not None
                 else schedule_table(schedule, self.dim, self._shared, steps))
        if method != "monte_carlo":
            exact = (self._exact(table, cumulative) if chain is None
                     else self._exact_markov(chain, steps, cumulative))
            if exact is not None:
                return AlarmProbability(
                    values=exact,
                    method="exact",
                    ci_low=exact.copy(),
                    ci_high=exact.copy(),
                    cumulative=cumulative,
                )
            if method == "exact":
                raise InputError(
                    f"method='exact' is not available for {self!r} over steps={steps} (state "
                    "space too large or not finite); use method='auto' or 'monte_carlo'"
                )
        realizations = as_int("realizations", realizations, minimum=1)
        confidence = as_probability("confidence", confidence, strict=True)
        seed = as_seed("seed", seed)
        seed_val = None if isinstance(seed, np.random.Generator) else seed
        rng = as_rng("seed", seed)
        delivered = (self.simulate_deliveries(table, realizations, rng) if chain is None
                     else chain.sample(rng, steps, realizations)[1])
        alarms = self.run(delivered)
        return monte_carlo_result(alarms, cumulative, confidence, seed_val)

    def gradient_available(self, steps: int) -> bool:
        """Whether :meth:`alarm_gradient` is available for runs of ``steps`` steps.

        Parameters
        ----------
        steps : int
            Run length.

        Returns
        -------
        bool
            ``True`` when every channel has an exact forward-backward pass.
        """
        steps = as_int("steps", steps, minimum=1)
        p = np.broadcast_to(self._mu, (steps, self.dim))
        return all(
            self._survival_gradient_channel(i, np.array(p[:, i])) is not None
            for i in range(self.dim)
        )

    def alarm_gradient(self, schedule: Any, steps: int) -> tuple[float, FloatArray]:
        r"""Exact ``P(alarm by step steps)`` and its gradient in every per-step mean.

        Each channel's exact computation is a Markov chain over a finite state whose
        one-step matrix is affine in that step's mean ``p_k``, so the survival
        ``S_i = P(channel i has not alarmed by T)`` is a product of such matrices and all
        ``T`` partial derivatives ``dS_i / dp_k = b_k' (dA_k / dp_k) f_{k-1}`` come from the
        forward vectors ``f`` and backward vectors ``b`` of one pass each, ``O(T x states)``
        (instead of ``T`` propagations for finite differences).  Channels are independent:
        ``P = 1 - prod_i S_i`` and ``dP / dp_{k,i} = -dS_i / dp_k prod_{j != i} S_j``.
        Beyond the paper (the exact probability behind the budget of
        :func:`dosctl.budgeted_attack`).

        Parameters
        ----------
        schedule : float or array_like
            Delivery means as for :meth:`alarm_probability`.
        steps : int
            Number of steps ``>= 1``.

        Returns
        -------
        probability : float
            ``P(alarm at some step k <= steps)`` (``1 - prod_i S_i``; agrees with
            :meth:`alarm_probability` to rounding).
        gradient : ndarray, shape (steps, dim)
            Its partial derivatives with respect to ``schedule[k, i]`` (on a shared channel,
            the one mean of step ``k``).

        Raises
        ------
        InputError
            Bad ``steps``, or no exact forward-backward pass for this monitor
            (:meth:`gradient_available`).
        DimensionError, ProbabilityError
            For a bad ``schedule``.
        """
        steps = as_int("steps", steps, minimum=1)
        table = schedule_table(schedule, self.dim, self._shared, steps)
        out = self._alarm_gradient(table)
        if out is None:
            raise InputError(
                f"alarm_gradient is not available for {self!r} over steps={steps} (no exact "
                "finite-state forward-backward pass); found gradient_available() False"
            )
        return out

    def _alarm_gradient(self, table: FloatArray) -> tuple[float, FloatArray] | None:
        """:meth:`alarm_gradient` of a checked ``(steps, dim)`` table, or ``None``."""
        surv = np.empty(self.dim)
        grads = np.empty(table.shape)
        for i in range(self.dim):
            got = self._survival_gradient_channel(i, np.ascontiguousarray(table[:, i]))
            if got is None:
                return None
            surv[i], grads[:, i] = got
        surv = np.clip(surv, 0.0, 1.0)
        grad = np.empty(table.shape)
        for i in range(self.dim):
            grad[:, i] = -grads[:, i] * float(np.prod(np.delete(surv, i)))
        return 1.0 - float(np.prod(surv)), grad

    def false_alarm_probability(self, steps: int, **kwargs: Any) -> AlarmProbability:
        """:meth:`alarm_probability` at the nominal means ``mu``.

        Parameters
        ----------
        steps : int
            Number of steps.
        **kwargs
            Passed to :meth:`alarm_probability` (``cumulative``, ``method``, ...).

        Returns
        -------
        AlarmProbability
            False-alarm probabilities.
        """
        return self.alarm_probability(self._mu, steps, **kwargs)

    def simulate_deliveries(
        self, table: FloatArray, realizations: int, rng: np.random.Generator
    ) -> BoolArray:
        """Draw independent Bernoulli deliveries with means ``table``.

        Parameters
        ----------
        table : ndarray, shape (steps, dim)
            Delivery means (from :func:`schedule_table`).
        realizations : int
            Number of runs ``R``.
        rng : numpy.random.Generator
            Source of randomness; draws are taken in batches of a fixed size so the numbers
            depend on the seed only.

        Returns
        -------
        ndarray of bool, shape (R, steps, dim)
            ``True`` = delivered.
        """
        return bernoulli_deliveries(table, realizations, rng)

    def _exact(self, table: FloatArray, cumulative: bool) -> FloatArray | None:
        per = []
        for i in range(self.dim):
            a = self._exact_channel(i, np.ascontiguousarray(table[:, i]), cumulative)
            if a is None:
                return None
            per.append(np.clip(a, 0.0, 1.0))
        return combine_channels(np.array(per))


def combine_channels(per_channel: FloatArray) -> FloatArray:
    """Union of independent per-channel alarm events: ``1 - prod_i (1 - a_i)``.

    Parameters
    ----------
    per_channel : ndarray, shape (dim, steps)
        Per-channel probabilities.

    Returns
    -------
    ndarray, shape (steps,)
        Probability that some channel alarms.
    """
    if per_channel.shape[0] == 1:
        return np.array(per_channel[0], dtype=float)
    with np.errstate(divide="ignore"):
        return np.asarray(0.0 - np.expm1(np.sum(np.log1p(-per_channel), axis=0)), dtype=float)
