r"""The actuation channel: one shared Bernoulli draw per step, or one per input (label ``eq1``).

In the plant of label ``eq1``, :math:`X_{k+1} = A X_k + B V_k U_k + W_k`, the diagonal
:math:`V_k` holds the deliveries (``1`` = delivered). The paper writes its nominal mean as
``M``: a scalar ``M = mu`` is **one shared channel** (one draw per step gates all ``m``
inputs, :math:`V_k = \nu_k I`), a diagonal ``M = diag(mu_1, ..., mu_m)`` is ``m``
**independent channels** (one draw per input and step).

:class:`Channel` is the only code that knows

* how a delivery specification (nominal, a constant, one mean per channel, a per-step schedule,
  a flat time-major horizon vector) becomes a ``(steps, m)`` table of true means
  (:meth:`Channel.table`), and
* how an exact expectation treats the deliveries: the second moment :math:`E[vv^\top]` is
  block-diagonal with blocks of ones on a shared channel and diagonal on independent channels
  (:meth:`Channel.second_moment`).

A channel's draws are IID Bernoulli across steps (the paper's model) unless it was built with
:meth:`Channel.gilbert_elliott`: then each draw is gated by a two-state Markov chain
(:mod:`dosctl.model.gilbert_elliott`, beyond the paper), :attr:`Channel.burst` holds the
chains and :attr:`Channel.mean` is their stationary delivery mean.  Analyses that assume IID
draws call :meth:`Channel.require_iid` at their entrance.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_float_array, as_int, check_probabilities, describe
from ..errors import DimensionError, InputError
from .gilbert_elliott import GilbertElliott

__all__ = ["Channel", "ChannelLike", "DeliverySpec"]

#: A delivery specification (:meth:`Channel.table`): None or "nominal", a float, an (m,)
#: array, an (N, m) schedule, a flat (N m,) time-major vector, or (shared channel) a (steps,)
#: per-step sequence.  Its shape is checked at run time, its kind by mypy.
DeliverySpec: TypeAlias = Literal["nominal"] | float | ArrayLike | None

#: What a plant accepts as its channel (:meth:`Channel.coerce`): a :class:`Channel`, a float
#: (one shared channel) or a length-m sequence (independent channels).
ChannelLike: TypeAlias = "Channel | float | Sequence[float] | FloatArray"


def _readonly(arr: FloatArray) -> FloatArray:
    out = np.array(arr, dtype=float)
    out.flags.writeable = False
    return out


class Channel:
    r"""Nominal model of the actuation channel of label ``eq1``: shared or independent.

    Build one with :meth:`shared` (one Bernoulli draw per step gates all inputs, the paper's
    scalar ``M = mu``) or :meth:`independent` (one draw per input and step, ``M = diag(mu)``),
    or a bursty one with :meth:`gilbert_elliott` (each draw gated by a Markov chain; ``M`` is
    the chains' stationary mean, which the operator's design uses).  A shared channel may
    leave the number of inputs open (``inputs=None``); a
    :class:`~dosctl.NetworkedPlant` binds it to its ``m``. Instances are immutable and
    hashable.

    Parameters
    ----------
    mean : array_like, shape (dim,)
        Nominal mean of each independent draw (already validated; prefer the constructors).
    shared : bool
        One draw per step for all inputs (``True``) or one per input (``False``).
    inputs : int, optional
        Number of inputs ``m`` (``None``: a shared channel not yet bound to a plant).
    burst : GilbertElliott, optional
        The chains of a bursty channel, one link per draw (``None``: IID draws).

    Examples
    --------
    >>> Channel.shared(0.7, inputs=2)
    Channel.shared(0.7, inputs=2)
    >>> Channel.independent([0.7, 0.01]).nominal
    array([0.7 , 0.01])
    """

    __slots__ = ("_burst", "_inputs", "_mean", "_shared")

    _mean: FloatArray
    _shared: bool
    _inputs: int | None
    _burst: GilbertElliott | None

    def __init__(
        self,
        mean: Any,
        *,
        shared: bool,
        inputs: int | None = None,
        burst: GilbertElliott | None = None,
    ) -> None:
        # private: use Channel.shared / Channel.independent / Channel.gilbert_elliott
        object.__setattr__(self, "_mean", _readonly(mean))
        object.__setattr__(self, "_shared", bool(shared))
        object.__setattr__(self, "_inputs", inputs)
        object.__setattr__(self, "_burst", burst)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def shared(cls, p: float, *, inputs: int | None = None) -> Channel:
        """One shared channel: one Bernoulli draw with mean ``p`` per step gates all inputs.

        Parameters
        ----------
        p : float
            Nominal delivery probability, in [0, 1].
        inputs : int, optional
            Number of inputs ``m`` it gates; ``None`` leaves it to the plant.

        Raises
        ------
        InputError, ProbabilityError
            ``p`` not a real number in [0, 1], ``inputs`` not an integer >= 1.
        """
        a = as_float_array("delivery", p)
        if a.ndim != 0:
            raise DimensionError(
                "delivery of a shared channel must be one float (one draw gates all inputs); "
                f"found an array of shape {a.shape} (use Channel.independent for one mean per "
                "input)"
            )
        check_probabilities("delivery", a)
        m = None if inputs is None else as_int("inputs", inputs, minimum=1)
        return cls(np.array([float(a)]), shared=True, inputs=m)

    @classmethod
    def independent(cls, p: Sequence[float] | FloatArray) -> Channel:
        """Independent channels: one Bernoulli draw per input and step, means ``p``.

        Parameters
        ----------
        p : sequence of float, length m >= 1
            Nominal delivery probability of each input, in [0, 1].

        Raises
        ------
        InputError, DimensionError, ProbabilityError
            Not numeric, not a non-empty 1-D sequence, or outside [0, 1].
        """
        a = as_float_array("delivery", p)
        if a.ndim != 1 or a.size == 0:
            raise DimensionError(
                "delivery of independent channels must be a non-empty 1-D sequence (one mean "
                f"per input); found shape {a.shape} (use Channel.shared for one float)"
            )
        check_probabilities("delivery", a)
        return cls(a, shared=False, inputs=int(a.size))

    @classmethod
    def gilbert_elliott(
        cls,
        good_to_bad: Any,
        bad_to_good: Any,
        delivery_good: Any = 1.0,
        delivery_bad: Any = 0.0,
        *,
        shared: bool,
        inputs: int | None = None,
    ) -> Channel:
        """A bursty channel: each draw gated by a Gilbert--Elliott chain (beyond the paper).

        Parameters
        ----------
        good_to_bad, bad_to_good, delivery_good, delivery_bad : float or sequence of float
            ``p``, ``r``, ``d_G`` (default 1) and ``d_B`` (default 0) of
            :class:`~dosctl.model.gilbert_elliott.GilbertElliott`: floats on a shared channel;
            on independent channels a float (every input) or one value per input.
        shared : bool
            One chain gates all inputs (``True``) or one chain per input (``False``).
        inputs : int, optional
            Number of inputs ``m``: ``None`` leaves a shared channel to the plant and takes
            the independent channels' count from the sequences.

        Returns
        -------
        Channel
            Its :attr:`mean` is the chains' stationary delivery mean, :attr:`burst` the chains.

        Raises
        ------
        InputError, ProbabilityError, DimensionError
            As :class:`~dosctl.model.gilbert_elliott.GilbertElliott`; a sequence on a shared
            channel.

        Examples
        --------
        >>> ch = Channel.gilbert_elliott(0.1, 0.4, shared=True, inputs=2)
        >>> ch.spec
        0.8
        """
        if not isinstance(shared, bool):
            raise InputError(f"shared must be True or False; found {describe(shared)}")
        m = None if inputs is None else as_int("inputs", inputs, minimum=1)
        if shared:
            chain = GilbertElliott(good_to_bad, bad_to_good, delivery_good, delivery_bad,
                                   links=1)
            return cls(chain.mean, shared=True, inputs=m, burst=chain)
        chain = GilbertElliott(good_to_bad, bad_to_good, delivery_good, delivery_bad, links=m)
        return cls(chain.mean, shared=False, inputs=chain.links, burst=chain)

    @classmethod
    def coerce(
        cls, spec: ChannelLike, inputs: int | None = None, *, name: str = "delivery"
    ) -> Channel:
        """Turn a :data:`ChannelLike` into a :class:`Channel` bound to ``inputs``.

        A :class:`Channel` is bound (:meth:`bind`); a float is :meth:`shared`; a sequence is
        :meth:`independent`.

        Parameters
        ----------
        spec : Channel, float or sequence of float
            The channel or its convenience form.
        inputs : int, optional
            Number of inputs ``m`` to bind to.
        name : str, optional
            Argument name used in messages.
        """
        if isinstance(spec, Channel):
            return spec if inputs is None else spec.bind(inputs)
        a = as_float_array(name, spec)
        if a.ndim == 0:
            return cls.shared(float(a), inputs=inputs)
        if a.ndim > 1:
            raise DimensionError(
                f"{name} must be a float (shared channel), a length-m sequence (independent "
                f"channels) or a dosctl.Channel; found shape {a.shape}"
            )
        ch = cls.independent(a)
        return ch if inputs is None else ch.bind(inputs)

    def bind(self, inputs: int) -> Channel:
        """The same channel for a plant with ``inputs`` inputs (fixes ``m`` of a shared channel).

        Raises
        ------
        DimensionError
            If the channel already has another number of inputs.
        """
        m = as_int("inputs", inputs, minimum=1)
        if self._inputs == m:
            return self
        if self._inputs is not None:
            what = "independent channels" if not self._shared else "a shared channel"
            raise DimensionError(
                f"delivery has the wrong number of inputs; expected {m} (the columns of B), "
                f"found {what} for {self._inputs} inputs"
            )
        return Channel(self._mean, shared=True, inputs=m, burst=self._burst)

    # ------------------------------------------------------------------ properties
    @property
    def burst(self) -> GilbertElliott | None:
        """The Gilbert--Elliott chains of a bursty channel, one per draw; ``None`` if IID."""
        return self._burst

    def require_iid(self, what: str) -> Channel:
        """Refuse a bursty channel in an analysis that assumes IID draws; return ``self``.

        Parameters
        ----------
        what : str
            The analysis, named in the message.

        Raises
        ------
        InputError
            The channel is a Gilbert--Elliott channel.
        """
        if self._burst is not None:
            raise InputError(
                f"{what} assumes IID deliveries across steps (label eq1); found a bursty "
                f"channel, {self.describe()}; on a Gilbert-Elliott channel use the exact "
                "moments (dosctl.expected_closed_loop_cost, spectral_radius, critical_curve)"
            )
        return self

    @property
    def is_shared(self) -> bool:
        """``True`` for one shared channel (one draw per step), ``False`` for independent."""
        return self._shared

    @property
    def model(self) -> str:
        """``"shared"`` or ``"independent"``."""
        return "shared" if self._shared else "independent"

    @property
    def inputs(self) -> int | None:
        """Number of inputs ``m`` (``None`` for a shared channel not yet bound to a plant)."""
        return self._inputs

    @property
    def dim(self) -> int:
        """Number of independent draws per step: 1 (shared) or ``m`` (independent)."""
        return 1 if self._shared else int(self._mean.size)

    @property
    def mean(self) -> FloatArray:
        """Nominal mean of each draw, shape ``(dim,)`` (length 1 for a shared channel)."""
        return self._mean

    @property
    def nominal(self) -> FloatArray:
        """Nominal delivery mean of each input, shape ``(m,)`` (``m = 1`` if unbound)."""
        return np.full(self._width, float(self._mean[0])) if self._shared else self._mean.copy()

    @property
    def spec(self) -> float | list[float]:
        """The nominal delivery as the paper writes ``M``: a float (shared) or a list."""
        return float(self._mean[0]) if self._shared else [float(v) for v in self._mean]

    @property
    def M(self) -> FloatArray:
        """Diagonal matrix of nominal delivery means (m x m), the paper's ``M``."""
        return np.diag(self.nominal)

    @property
    def _width(self) -> int:
        if self._inputs is not None:
            return self._inputs
        return 1 if self._shared else int(self._mean.size)

    # ------------------------------------------------------------------ tables
    def check_rows(self, name: str, table: FloatArray) -> FloatArray:
        """Check a ``(..., m)`` table of means fits the model: equal columns if shared.

        Raises
        ------
        InputError
            On a shared channel, different means across inputs within one step.
        """
        if self._shared and np.any(table != table[..., :1]):
            idx = np.argwhere(table != table[..., :1])[0]
            raise InputError(
                f"{name} must give one delivery mean per step on a shared channel (one draw "
                f"gates all inputs); found different means across inputs at index "
                f"{tuple(idx.tolist())}"
            )
        return table

    def table(self, spec: DeliverySpec, steps: int, *, name: str = "delivery") -> FloatArray:
        """Resolve a delivery specification to a ``(steps, m)`` table of true means.

        Parameters
        ----------
        spec : None, "nominal", float or array_like
            ``None`` / ``"nominal"``: the nominal means; a float: that mean on every input and
            step; ``(m,)``: one mean per input, constant; ``(steps, m)`` or ``(steps, 1)``: a
            per-step schedule; ``(steps * m,)``: a flat schedule, time-major (``a[k*m + i]``
            is input ``i`` at step ``k``); on a shared channel also ``(steps,)``: one mean per
            step.
        steps : int
            Number of rows (steps or the horizon ``N``).
        name : str, optional
            Argument name used in messages.

        Returns
        -------
        ndarray, shape (steps, m)
            A fresh array; every entry in [0, 1]; equal columns on a shared channel.

        Raises
        ------
        InputError, DimensionError, ProbabilityError
            A string other than ``"nominal"``, a shape that fits none of the forms, a mean
            outside [0, 1], or unequal means within a step on a shared channel.
        """
        m = self._width
        if spec is None or (isinstance(spec, str) and spec.strip().lower() == "nominal"):
            return np.tile(self.nominal, (steps, 1))
        if isinstance(spec, str):
            raise InputError(
                f"{name} must be None, 'nominal' or numeric; found {describe(spec)}"
            )
        a = as_float_array(name, spec)
        if a.ndim == 0:
            table = np.full((steps, m), float(a))
        elif a.ndim == 1:
            L = a.shape[0]
            if L == m and (not self._shared or np.all(a == a[0]) or L != steps):
                table = np.tile(a, (steps, 1))
            elif self._shared and L == steps:
                table = np.repeat(a[:, None], m, axis=1)
            elif L == steps * m:
                table = a.reshape(steps, m).copy()
            elif self._shared:
                raise DimensionError(
                    f"{name} has the wrong length; expected {m} (one delivery mean per channel "
                    f"(length {m})) or a per-step schedule of length steps={steps}; found "
                    f"length {L} (a flat time-major schedule has length {steps * m})"
                )
            else:
                raise DimensionError(
                    f"{name} has the wrong length; expected {m} values, one delivery mean per "
                    f"channel (length {m}); found length {L} (found {L} values; pass a per-step "
                    f"schedule as shape ({steps}, {m}) or flat, time-major, of length "
                    f"{steps * m})"
                )
        elif a.ndim == 2:
            if a.shape[0] != steps or a.shape[1] not in (1, m):
                raise DimensionError(
                    f"{name} must be None, a float, an ({m},) array or a per-step schedule; a "
                    f"per-step schedule must have shape ({steps}, {m}); found {a.shape}"
                )
            table = np.array(np.broadcast_to(a, (steps, m)))
        else:
            raise DimensionError(f"{name} must have at most 2 dims; found shape {a.shape}")
        check_probabilities(name, table)
        return self.check_rows(name, table)

    def stationary(self, spec: DeliverySpec, *, name: str = "delivery") -> FloatArray:
        """Resolve a stationary specification (None, float or ``(m,)``) to ``(m,)`` means.

        Raises
        ------
        DimensionError
            For a per-step schedule.
        """
        if spec is not None and not isinstance(spec, str) and np.ndim(spec) > 1:
            raise DimensionError(
                f"{name} must be stationary here (a float or an ({self._width},) array); "
                f"found shape {np.shape(spec)}"
            )
        return self.table(spec, 1, name=name)[0]

    def draws(self, table: FloatArray) -> FloatArray:
        """The means of the independent draws: ``table[..., :1]`` if shared, else ``table``."""
        return table[..., :1] if self._shared else table

    # ------------------------------------------------------------------ moments
    def second_moment(self, means: FloatArray) -> FloatArray:
        r"""Exact :math:`E[v v^\top]` of the deliveries ``v`` with the given means.

        Parameters
        ----------
        means : ndarray, shape (k m,)
            True means of ``k >= 1`` consecutive steps, time-major, as from
            ``table(...).ravel()``.

        Returns
        -------
        ndarray, shape (k m, k m)
            Independent channels: :math:`aa^\top + \mathrm{diag}(a(1-a))` (one draw per entry).
            Shared channel: :math:`aa^\top` off the time blocks and :math:`a_i` inside each
            ``m x m`` block (one draw per step, :math:`\nu^2 = \nu`): the block-diagonal
            variance term of the exact expectation (not the paper's :math:`I\odot\cdot`).
        """
        a = np.asarray(means, dtype=float).ravel()
        if not self._shared:
            return np.outer(a, a) + np.diag(a * (1.0 - a))
        m = self._width
        if a.size % m:
            raise DimensionError(
                f"means must have a multiple of {m} entries (time-major steps); found {a.size}"
            )
        block = np.kron(np.eye(a.size // m, dtype=bool), np.ones((m, m), dtype=bool))
        return np.where(block, np.broadcast_to(a[:, None], (a.size, a.size)), np.outer(a, a))

    # ------------------------------------------------------------------ dunder
    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Channel is immutable; cannot set {name!r}")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"Channel is immutable; cannot delete {name!r}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Channel):
            return NotImplemented
        return (
            self._shared == other._shared
            and self._inputs == other._inputs
            and np.array_equal(self._mean, other._mean)
            and self._burst == other._burst
        )

    def __hash__(self) -> int:
        return hash((self._shared, self._inputs, self._mean.tobytes(), self._burst))

    def __reduce__(self) -> tuple[Any, ...]:
        return (_make_channel, (self._mean.tolist(), self._shared, self._inputs, self._burst))

    def __repr__(self) -> str:
        if self._burst is not None:
            args = ", ".join(f"{k}={v!r}" for k, v in self._burst.spec().items())
            tail = "" if self._inputs is None or not self._shared else f", inputs={self._inputs}"
            return f"Channel.gilbert_elliott({args}, shared={self._shared}{tail})"
        if self._shared:
            tail = "" if self._inputs is None else f", inputs={self._inputs}"
            return f"Channel.shared({float(self._mean[0])!r}{tail})"
        return f"Channel.independent({[float(v) for v in self._mean]!r})"

    def describe(self) -> str:
        """A phrase stating the model, e.g. ``"shared channel, delivery 0.7"``."""
        if self._burst is not None:
            kind = ("shared Gilbert-Elliott channel (one chain gates all inputs)" if self._shared
                    else "independent Gilbert-Elliott channels (one chain per input)")
            args = ", ".join(f"{k} {v}" for k, v in self._burst.spec().items())
            return f"{kind}, {args}, mean delivery {np.array2string(self._mean)}"
        if self._shared:
            return f"shared channel (one draw per step), delivery {float(self._mean[0]):g}"
        return (
            "independent channels (one draw per input), delivery "
            f"{np.array2string(self._mean)}"
        )


def _make_channel(
    mean: list[float], shared: bool, inputs: int | None, burst: GilbertElliott | None = None
) -> Channel:
    """Unpickle a :class:`Channel`."""
    return Channel(np.asarray(mean, dtype=float), shared=shared, inputs=inputs, burst=burst)
