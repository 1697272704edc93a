r"""Bursty loss: the two-state Markov (Gilbert--Elliott) delivery chain of a link.

Beyond the paper, whose deliveries are independent Bernoulli draws (label ``eq1``).  A link
is in a *good* or a *bad* state :math:`\theta_k \in \{G, B\}`; at step ``k`` its packet is
delivered with probability :math:`d_{\theta_k}` (``d_G`` good, ``d_B`` bad), and the state
moves good -> bad with probability ``p`` and bad -> good with probability ``r``:

.. math::

    P = \begin{pmatrix} 1 - p & p \\ r & 1 - r \end{pmatrix}, \qquad
    \pi = \Big(\frac{r}{p + r}, \frac{p}{p + r}\Big), \qquad
    \lambda = 1 - p - r .

The stationary delivery mean is :math:`\mu = \pi_G d_G + \pi_B d_B`; consecutive states are
correlated by :math:`\lambda^{|j - k|}`, the correlation time is :math:`1/(p + r)`.  With
:math:`\lambda = 0` (``p + r = 1``) or :math:`d_G = d_B` the deliveries are IID Bernoulli with
mean :math:`\mu`: the paper's channel is the special case.

A :class:`GilbertElliott` holds one chain per independent draw: one on a shared channel (one
chain gates all inputs), one per input on independent channels; a
:class:`~dosctl.Channel` built with :meth:`dosctl.Channel.gilbert_elliott` carries it as its
nominal model, and the exact moments (:mod:`dosctl.loop.moments`) take a chain wherever they
take delivery means.  The joint chain of ``dim`` links has :math:`2^{dim}` modes
(:meth:`GilbertElliott.modes`): mode ``s`` is the tuple of link states, bit ``i`` of ``s`` set
when link ``i`` is bad.

Delivery statistics
-------------------
With :math:`\delta = d_G - d_B`, the delivery indicators of one link have
:math:`\mathrm{Var}\, v_k = \mu (1 - \mu)` and, for :math:`j \ne k`,
:math:`\mathrm{Cov}(v_j, v_k) = \delta^2 \pi_G \pi_B \lambda^{|j-k|}` in stationarity, so

.. math::

    \mathrm{Var} \sum_{k=1}^{T} v_k = T \mu (1 - \mu)
        + 2 \delta^2 \pi_G \pi_B \sum_{h=1}^{T-1} (T - h) \lambda^h,

and :math:`T\, \mathrm{Var}(\bar v_T) \to \mu(1-\mu) + 2\delta^2\pi_G\pi_B \lambda/(1-\lambda)`,
which is the Markov-chain CLT value :math:`\pi(1-\pi)(1+\lambda)/(1-\lambda)` when the chain's
state is the delivery (``d_G = 1``, ``d_B = 0``).  A loss *burst* is a maximal run of
consecutive losses; with :math:`F = P\,\mathrm{diag}(1 - d)` and the state at a burst's first
loss distributed as :math:`\alpha \propto \pi\, \mathrm{diag}(d)\, F`,
:math:`P(L \ge \ell) = \alpha F^{\ell - 1} \mathbf 1` (geometric with parameter ``r`` when
``d_G = 1``, ``d_B = 0``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import FloatArray, as_float_array, as_int, check_probabilities
from ..errors import DimensionError, InputError, ProbabilityError

__all__ = ["MAX_LINKS", "GilbertElliott", "as_chain"]

#: Most links of one joint chain: ``2**MAX_LINKS`` modes (the exact moments carry one
#: ``n x n`` second moment per mode).
MAX_LINKS = 10

_FIELDS = ("good_to_bad", "bad_to_good", "delivery_good", "delivery_bad")


def _readonly(a: FloatArray) -> FloatArray:
    out = np.array(a, dtype=float)
    out.flags.writeable = False
    return out


class GilbertElliott:
    r"""Two-state Markov delivery chains, one per independent draw (module notes).

    Parameters
    ----------
    good_to_bad : float or sequence of float
        ``p``: probability of moving good -> bad at a step, one per link (a float: every link).
    bad_to_good : float or sequence of float
        ``r``: probability of moving bad -> good.
    delivery_good : float or sequence of float, optional
        ``d_G``: delivery probability in the good state (default 1).
    delivery_bad : float or sequence of float, optional
        ``d_B``: delivery probability in the bad state (default 0).
    links : int, optional
        Number of links ``dim``; ``None`` takes it from the longest sequence (1 if all are
        floats).

    Raises
    ------
    InputError, ProbabilityError, DimensionError
        A value not a probability, sequences of different lengths, or ``p + r = 0`` on a link
        (a chain that never moves has no unique stationary law: give an IID channel instead).

    Examples
    --------
    >>> ge = GilbertElliott(0.1, 0.4)
    >>> float(ge.mean[0]), float(ge.correlation[0])
    (0.8, 0.5)
    """

    __slots__ = ("_db", "_dg", "_dim", "_p", "_r")

    _dim: int
    _p: FloatArray
    _r: FloatArray
    _dg: FloatArray
    _db: FloatArray

    def __init__(
        self,
        good_to_bad: Any,
        bad_to_good: Any,
        delivery_good: Any = 1.0,
        delivery_bad: Any = 0.0,
        *,
        links: int | None = None,
    ) -> None:
        raw = [as_float_array(name, v) for name, v in
               zip(_FIELDS, (good_to_bad, bad_to_good, delivery_good, delivery_bad), strict=True)]
        for name, a in zip(_FIELDS, raw, strict=True):
            if a.ndim > 1 or (a.ndim == 1 and a.size == 0):
                raise DimensionError(
                    f"{name} must be a float or a non-empty 1-D sequence (one value per link); "
                    f"found shape {a.shape}"
                )
            check_probabilities(name, a)
        lengths = {int(a.size) for a in raw if a.ndim == 1}
        if links is None:
            if len(lengths) > 1:
                raise DimensionError(
                    "good_to_bad, bad_to_good, delivery_good and delivery_bad must have one value "
                    f"per link, the same number; found lengths {sorted(lengths)}"
                )
            dim = lengths.pop() if lengths else 1
        else:
            dim = as_int("links", links, minimum=1)
            if lengths - {dim}:
                raise DimensionError(
                    f"the chain's parameters must have one value per link ({dim} links); found "
                    f"lengths {sorted(lengths)}"
                )
        if dim > MAX_LINKS:
            raise DimensionError(
                f"a Gilbert-Elliott channel has at most {MAX_LINKS} links (its joint chain has "
                f"2**links modes); found {dim}"
            )
        p, r, dg, db = (_readonly(np.broadcast_to(a, (dim,))) for a in raw)
        stuck = np.flatnonzero(p + r <= 0.0)
        if stuck.size:
            raise ProbabilityError(
                "good_to_bad + bad_to_good must be > 0 on every link (a chain that never moves "
                f"has no unique stationary law; use an IID channel); found 0 on link "
                f"{int(stuck[0])}"
            )
        for name, value in zip(("_dim", "_p", "_r", "_dg", "_db"), (dim, p, r, dg, db),
                               strict=True):
            object.__setattr__(self, name, value)

    @classmethod
    def with_mean(
        cls,
        mean: Any,
        correlation: float,
        delivery_good: float = 1.0,
        delivery_bad: float = 0.0,
    ) -> GilbertElliott:
        r"""The chain of a given stationary mean delivery and state correlation.

        Solves :math:`\pi_G d_G + \pi_B d_B = \mu` and :math:`1 - p - r = \lambda`:
        :math:`r = \pi_G (1 - \lambda)`, :math:`p = (1 - \pi_G)(1 - \lambda)` with
        :math:`\pi_G = (\mu - d_B)/(d_G - d_B)`.  ``correlation = 0`` gives IID deliveries
        of mean ``mean``; towards 1 the same mean comes in ever longer bursts.

        Parameters
        ----------
        mean : float or sequence of float
            Stationary delivery mean per link, in ``[d_B, d_G]``.
        correlation : float
            ``lambda`` in ``[0, 1)``.
        delivery_good, delivery_bad : float, optional
            ``d_G > d_B`` (defaults 1 and 0).

        Raises
        ------
        InputError, ProbabilityError
            A mean outside ``[d_B, d_G]``, ``d_G <= d_B`` or a correlation outside ``[0, 1)``.

        Examples
        --------
        >>> ge = GilbertElliott.with_mean(0.7, 0.5)
        >>> round(float(ge.mean[0]), 12), round(float(ge.correlation[0]), 12)
        (0.7, 0.5)
        """
        mu = as_float_array("mean", mean)
        lam = as_float_array("correlation", correlation)
        if lam.ndim != 0 or not 0.0 <= float(lam) < 1.0:
            raise ProbabilityError(
                f"correlation must be one number in [0, 1); found {lam.tolist()}"
            )
        dg = as_float_array("delivery_good", delivery_good)
        db = as_float_array("delivery_bad", delivery_bad)
        check_probabilities("delivery_good", dg)
        check_probabilities("delivery_bad", db)
        if dg.ndim or db.ndim or float(dg) <= float(db):
            raise InputError(
                "delivery_good and delivery_bad must be numbers with delivery_good > "
                f"delivery_bad; found {dg.tolist()} and {db.tolist()}"
            )
        if np.any(mu < float(db)) or np.any(mu > float(dg)):
            raise ProbabilityError(
                f"mean must lie in [delivery_bad, delivery_good] = [{float(db)}, {float(dg)}]; "
                f"found {mu.tolist()}"
            )
        pi_good = (mu - float(db)) / (float(dg) - float(db))
        move = 1.0 - float(lam)
        return cls(np.clip((1.0 - pi_good) * move, 0.0, 1.0), np.clip(pi_good * move, 0.0, 1.0),
                   float(dg), float(db), links=None if mu.ndim == 0 else int(mu.size))

    # ------------------------------------------------------------------ parameters
    @property
    def links(self) -> int:
        """Number of links (independent chains)."""
        return int(self._dim)

    @property
    def good_to_bad(self) -> FloatArray:
        """``p`` per link."""
        return self._p

    @property
    def bad_to_good(self) -> FloatArray:
        """``r`` per link."""
        return self._r

    @property
    def delivery_good(self) -> FloatArray:
        """``d_G`` per link."""
        return self._dg

    @property
    def delivery_bad(self) -> FloatArray:
        """``d_B`` per link."""
        return self._db

    @property
    def transition(self) -> FloatArray:
        """Per-link transition matrices, shape ``(links, 2, 2)``, states ordered (good, bad)."""
        p, r = self._p, self._r
        return np.stack([np.stack([1.0 - p, p], -1), np.stack([r, 1.0 - r], -1)], 1)

    @property
    def stationary(self) -> FloatArray:
        """Stationary law per link, shape ``(links, 2)``: ``(r, p) / (p + r)``."""
        s = self._p + self._r
        return np.stack([self._r / s, self._p / s], -1)

    @property
    def mean(self) -> FloatArray:
        """Stationary delivery mean per link, ``pi_G d_G + pi_B d_B``, shape ``(links,)``."""
        pi = self.stationary
        return np.asarray(pi[:, 0] * self._dg + pi[:, 1] * self._db, dtype=float)

    @property
    def correlation(self) -> FloatArray:
        """``lambda = 1 - p - r`` per link: the correlation of states one step apart."""
        return np.asarray(1.0 - self._p - self._r, dtype=float)

    @property
    def correlation_time(self) -> FloatArray:
        """``1 / (p + r)`` per link (steps)."""
        return np.asarray(1.0 / (self._p + self._r), dtype=float)

    @property
    def is_iid(self) -> FloatArray:
        """Per link: whether the deliveries are IID (``p + r = 1`` or ``d_G = d_B``)."""
        return np.asarray(
            np.isclose(self._p + self._r, 1.0, rtol=0.0, atol=1e-15) | (self._dg == self._db)
        )

    # ------------------------------------------------------------------ statistics
    def count_variance(self, steps: int) -> FloatArray:
        r"""Exact ``Var(sum_{k=1}^{steps} v_k)`` per link in stationarity (module notes).

        Parameters
        ----------
        steps : int
            Run length ``T >= 1``.

        Returns
        -------
        ndarray, shape (links,)
        """
        T = as_int("steps", steps, minimum=1)
        mu = self.mean
        pi = self.stationary
        cross = (self._dg - self._db) ** 2 * pi[:, 0] * pi[:, 1]
        h = np.arange(1, T, dtype=float)
        lags = np.sum((T - h)[None, :] * self.correlation[:, None] ** h[None, :], axis=1)
        return np.asarray(T * mu * (1.0 - mu) + 2.0 * cross * lags, dtype=float)

    def asymptotic_variance(self) -> FloatArray:
        r"""``lim T Var(mean of T deliveries)`` per link: the Markov-chain CLT variance.

        ``mu (1 - mu) + 2 (d_G - d_B)^2 pi_G pi_B lambda / (1 - lambda)``; with ``d_G = 1``,
        ``d_B = 0`` it is ``pi (1 - pi) (1 + lambda) / (1 - lambda)``.
        """
        mu = self.mean
        pi = self.stationary
        lam = self.correlation
        cross = (self._dg - self._db) ** 2 * pi[:, 0] * pi[:, 1]
        return np.asarray(mu * (1.0 - mu) + 2.0 * cross * lam / (1.0 - lam), dtype=float)

    def burst_survival(self, length: int) -> FloatArray:
        r"""``P(L >= l)``, ``l = 1..length``, of a loss burst's length ``L`` per link.

        A burst is a maximal run of losses in the stationary chain (module notes).

        Parameters
        ----------
        length : int
            Largest length tabulated (``>= 1``).

        Returns
        -------
        ndarray, shape (links, length)
            Row ``i``: ``P(L >= 1) = 1, P(L >= 2), ...``; NaN on a link that never loses
            (or never delivers: a single burst without end).
        """
        n = as_int("length", length, minimum=1)
        out = np.full((self.links, n), np.nan)
        for i in range(self.links):
            start = self._burst_start(i)
            if start is None:
                continue
            v, F = start
            for ell in range(n):
                out[i, ell] = float(v.sum())
                v = v @ F
        return out

    def mean_burst_length(self) -> FloatArray:
        r"""``E[L]`` of a loss burst per link: ``alpha (I - F)^{-1} 1 / (alpha 1)``.

        Returns
        -------
        ndarray, shape (links,)
            ``1 / r`` when ``d_G = 1``, ``d_B = 0``; NaN on a link that never loses, ``inf``
            on one that never delivers again once bad (``r = 0`` with ``d_B = 0``).
        """
        out = np.full(self.links, np.nan)
        for i in range(self.links):
            start = self._burst_start(i)
            if start is None:
                continue
            alpha, F = start
            if np.max(np.abs(np.linalg.eigvals(F))) >= 1.0 - 1e-15:
                out[i] = np.inf
                continue
            out[i] = float(alpha @ np.linalg.solve(np.eye(2) - F, np.ones(2)))
        return out

    def _burst_start(self, i: int) -> tuple[FloatArray, FloatArray] | None:
        """Link ``i``'s state law at a burst's first loss and its loss-continuation ``F``.

        ``alpha`` normalised (module notes), ``F = P diag(1 - d)``; ``None`` on a link whose
        bursts never start (it never loses, or never delivers).
        """
        d = np.array([self._dg[i], self._db[i]])
        F = self.transition[i] * (1.0 - d)[None, :]
        alpha = (self.stationary[i] * d) @ F
        total = float(alpha.sum())
        return None if total <= 0.0 else (alpha / total, F)

    # ------------------------------------------------------------------ joint chain
    def modes(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The joint chain of all links: transition, stationary law and per-mode deliveries.

        Returns
        -------
        transition : ndarray, shape (2**links, 2**links)
            ``P[s, t]`` for modes ``s -> t`` (bit ``i`` of a mode: link ``i`` bad).
        stationary : ndarray, shape (2**links,)
        delivery : ndarray, shape (2**links, links)
            Delivery probability of each link in each mode.
        """
        P1 = self.transition
        pi1 = self.stationary
        P = np.ones((1, 1))
        pi = np.ones(1)
        # link 0 is the least significant bit: kron puts the last factor fastest
        for i in reversed(range(self.links)):
            P = np.kron(P, P1[i])
            pi = np.kron(pi, pi1[i])
        s = np.arange(2 ** self.links)
        bad = (s[:, None] >> np.arange(self.links)[None, :]) & 1
        delivery = np.where(bad == 1, self._db[None, :], self._dg[None, :])
        return P, pi, np.asarray(delivery, dtype=float)

    def sample(
        self, rng: np.random.Generator, steps: int, realizations: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Draw the links' states and deliveries from the stationary chain.

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of randomness (the caller's seeded generator).
        steps, realizations : int
            Run length and number of independent runs.

        Returns
        -------
        bad : ndarray of bool, shape (realizations, steps, links)
            Whether each link is in its bad state at each step.
        delivered : ndarray of bool, shape (realizations, steps, links)
        """
        T = as_int("steps", steps, minimum=1)
        R = as_int("realizations", realizations, minimum=1)
        bad = self.sample_states(rng, T, R)
        delivered = rng.random((R, T, self.links)) < self.state_delivery(bad)
        return bad, delivered

    def sample_states(
        self, rng: np.random.Generator, steps: int, realizations: int
    ) -> np.ndarray:
        """Draw the links' states from the stationary chain (the first half of :meth:`sample`).

        Random numbers, in order: uniforms ``(realizations, links)`` for the initial states
        (bad when below ``pi_B``), then per step uniforms ``(realizations, links)`` for the
        moves (good -> bad below ``p``, bad -> good below ``r``).

        Returns
        -------
        ndarray of bool, shape (realizations, steps, links)
            ``True`` where a link is in its bad state.
        """
        T = as_int("steps", steps, minimum=1)
        R = as_int("realizations", realizations, minimum=1)
        bad = np.empty((R, T, self.links), dtype=bool)
        state = rng.random((R, self.links)) < self.stationary[:, 1]
        for k in range(T):
            bad[:, k] = state
            if k + 1 < T:
                u = rng.random((R, self.links))
                state = np.where(state, u >= self._r, u < self._p)
        return bad

    def state_delivery(self, bad: np.ndarray) -> FloatArray:
        """Delivery probability: ``d_B`` where ``bad`` holds, else ``d_G`` (``(..., links)``)."""
        return np.asarray(np.where(bad, self._db, self._dg), dtype=float)

    # ------------------------------------------------------------------ dunder
    def _key(self) -> tuple[Any, ...]:
        return tuple(tuple(float(x) for x in a) for a in (self._p, self._r, self._dg, self._db))

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"GilbertElliott is immutable; cannot set {name!r}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GilbertElliott):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __reduce__(self) -> tuple[Any, ...]:
        return (GilbertElliott, tuple(a.tolist() for a in (self._p, self._r, self._dg,
                                                          self._db)))

    def spec(self) -> dict[str, float | list[float]]:
        """The parameters as a config writes them: floats on one link, lists otherwise."""
        return {name: (float(a[0]) if self.links == 1 else [float(x) for x in a])
                for name, a in zip(_FIELDS, (self._p, self._r, self._dg, self._db),
                                   strict=True)}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.spec().items())
        return f"GilbertElliott({args})"


def as_chain(name: str, value: Any, links: int) -> GilbertElliott:
    """``value`` as a :class:`GilbertElliott` of ``links`` links (a one-link chain broadcasts).

    Raises
    ------
    InputError
        Not a chain.
    DimensionError
        A chain of another number of links.
    """
    if not isinstance(value, GilbertElliott):
        raise InputError(f"{name} must be a dosctl.GilbertElliott; found {type(value).__name__}")
    if value.links == links:
        return value
    if value.links == 1:
        return GilbertElliott(*(float(getattr(value, f)[0]) for f in _FIELDS), links=links)
    raise DimensionError(
        f"{name} has the wrong number of links; expected {links} (one chain per independent "
        f"draw of the channel), found {value.links}"
    )
