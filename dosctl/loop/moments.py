r"""Exact closed-loop moments and mean-square stability under packet-drop attacks.

The operator applies the first block of :math:`\Upsilon^*` (label ``eq:Upsilon``), a constant
gain: :math:`u_k = -K X_k` (:meth:`dosctl.MPCDesign.feedback_gain`).  With the lossy channel of
label ``eq1`` the loop is the jump linear system

.. math:: X_{k+1} = A X_k - B V_k K X_k + W_k, \qquad W_k \sim N(0, \Sigma_W),

``V_k = diag(v_k)`` with ``v_k`` Bernoulli deliveries (``1`` = delivered) whose true means are
set by the attacker (one draw per step on a shared channel, one per input on independent
channels: :class:`dosctl.Channel`).  Under IID (or per-step fixed) means the mean and second
moment of :math:`X_k` follow exact linear recursions (the approach of the Jitterbug toolbox);
the stage cost is the one of :mod:`dosctl.loop.closedloop`.

Bursty deliveries
-----------------
Beyond the paper: when the deliveries are gated by Gilbert--Elliott chains
(:mod:`dosctl.model.gilbert_elliott`; a bursty :class:`~dosctl.Channel` or a chain passed as
``delivery``) the loop is a Markov jump linear system whose mode :math:`\theta_k` is the
chains' joint state.  With the mode-conditioned moments
:math:`m^s_k = E[X_k 1\{\theta_k = s\}]`, :math:`S^s_k = E[X_k X_k' 1\{\theta_k = s\}]`
(Costa, Fragoso and Marques, *Discrete-Time Markov Jump Linear Systems*, 2005, Prop. 3.35),
:math:`F_s` the one-step map above with the mode's delivery means and :math:`P` the joint
transition matrix,

.. math::

    m^t_{k+1} = \sum_s P_{st} (A - B P_s K) m^s_k, \qquad
    S^t_{k+1} = \sum_s P_{st} F_s(S^s_k) + \pi_{k+1}(t) \Sigma_W ,

the chains start in their stationary law, independent of :math:`X_0`, and the loop is
mean-square stable iff the augmented operator with blocks :math:`P_{st} L_s` has spectral
radius below one (ibid., Theorem 3.9).

Contents
--------
* :func:`expected_closed_loop_cost` -- exact mean / second-moment recursion (IID means, a
  per-step schedule, or Gilbert--Elliott chains);
* :func:`second_moment_operator`, :func:`spectral_radius`, :func:`mean_square_stable`,
  :func:`critical_delivery` -- mean-square stability from the exact linear operator;
* :func:`critical_curve` -- its counterpart for bursty loss: the critical recovery
  probability ``r`` against ``p`` in the ``(p, r)`` plane.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from .._validate import FloatArray, as_float, as_float_array, as_int, as_matrix, check_psd
from ..errors import DimensionError, InputError
from ..model.channel import Channel
from ..model.design import MPCDesign, parse_design_protocol
from ..model.gilbert_elliott import GilbertElliott, as_chain
from ..model.protocols import Protocol

__all__ = [
    "ClosedLoopMoments",
    "critical_curve",
    "critical_delivery",
    "expected_closed_loop_cost",
    "mean_square_stable",
    "second_moment_operator",
    "spectral_radius",
]


@dataclass(frozen=True)
class ClosedLoopMoments:
    """Exact first and second moments of the closed loop and its expected costs.

    Attributes
    ----------
    mean : ndarray, shape (steps + 1, n)
        ``E[X_k]``, ``k = 0..steps``.
    cov : ndarray, shape (steps + 1, n, n)
        ``Cov[X_k]``.
    second_moment : ndarray, shape (steps + 1, n, n)
        ``E[X_k X_k']``.
    stage_cost : ndarray, shape (steps,)
        ``E[l_k]``, ``k = 0..steps-1`` (module notes).
    cumulative_cost : ndarray, shape (steps,)
        ``cumulative_cost[k] = sum_{j=0}^{k} E[l_j]``.
    delivery : ndarray, shape (steps, m)
        True delivery means used at each step.
    protocol : Protocol
        Protocol of the operator's gain.
    """

    mean: FloatArray
    cov: FloatArray
    second_moment: FloatArray
    stage_cost: FloatArray
    cumulative_cost: FloatArray
    delivery: FloatArray
    protocol: Protocol

    @property
    def steps(self) -> int:
        """Number of steps."""
        return int(self.stage_cost.shape[0])

    @property
    def terminal_cost(self) -> float:
        """``cumulative_cost[-1]``: the expected cost summed over all steps."""
        return float(self.cumulative_cost[-1])

    def to_pandas(self) -> pd.DataFrame:
        """Tidy table, one row per step ``k = 0..steps``.

        Returns
        -------
        pandas.DataFrame
            Columns ``step``, ``mean_i``, ``cov_i_j`` (``i <= j``), ``stage_cost`` and
            ``cumulative_cost`` (NaN on the last row, whose state is not costed).
        """
        T1, n = self.mean.shape
        data: dict[str, Any] = {"step": np.arange(T1)}
        for i in range(n):
            data[f"mean_{i}"] = self.mean[:, i]
        for i in range(n):
            for j in range(i, n):
                data[f"cov_{i}_{j}"] = self.cov[:, i, j]
        data["stage_cost"] = np.append(self.stage_cost, np.nan)
        data["cumulative_cost"] = np.append(self.cumulative_cost, np.nan)
        return pd.DataFrame(data)


def _initial_moments(design: MPCDesign, x0: Any, x_cov: Any) -> tuple[FloatArray, FloatArray]:
    plant = design.plant
    n = plant.n
    if x0 is None:
        mean = plant.x_mean.copy()
        cov = plant.x_cov.copy() if x_cov is None else as_matrix("x_cov", x_cov, (n, n))
    else:
        mean = as_float_array("x0", x0)
        if mean.shape != (n,):
            raise DimensionError(f"x0 must have shape ({n},); found {mean.shape}")
        cov = np.zeros((n, n)) if x_cov is None else as_matrix("x_cov", x_cov, (n, n))
    return mean, check_psd("x_cov", cov, strict=False)


def expected_closed_loop_cost(
    design: MPCDesign,
    protocol: Protocol | str,
    delivery: Any = None,
    *,
    x0: ArrayLike | None = None,
    x_cov: ArrayLike | None = None,
    steps: int,
) -> ClosedLoopMoments:
    r"""Exact moments and expected costs of the closed loop under IID / scheduled deliveries.

    Parameters
    ----------
    design : MPCDesign
        The operator's design; the gain is ``design.feedback_gain(protocol)``.
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    delivery : None, "nominal", float, array_like (m,) or (steps, m), or GilbertElliott
        True delivery means (the attack): ``None``/``"nominal"`` uses the plant's nominal
        means (its chains on a bursty channel); a per-step schedule models a non-stationary
        attack.  On a shared channel all entries of a step must be equal.  A
        :class:`~dosctl.model.gilbert_elliott.GilbertElliott` (one link per draw of the
        channel; a one-link chain serves every input) makes the deliveries bursty (module
        notes, "Bursty deliveries"); on a bursty channel means are refused.
    x0 : array_like (n,), optional
        Mean of the initial state; ``None`` uses ``plant.x_mean``.
    x_cov : array_like (n, n), optional
        Covariance of the initial state; ``None`` uses ``plant.x_cov`` when ``x0`` is
        ``None`` and zero (a known state) when ``x0`` is given.
    steps : int
        Number of steps (``>= 1``).

    Returns
    -------
    ClosedLoopMoments

    Notes
    -----
    With ``m_k = E[X_k]``, ``S_k = E[X_k X_k']``, ``P_k = diag(p_k)`` and
    ``E_k = E[v_k v_k']`` (independent: ``p p' + diag(p (1 - p))``; shared:
    ``p 1 1'`` since ``V = nu I`` and ``nu^2 = nu``), independence of ``V_k`` from ``X_k`` gives

    .. math::

        m_{k+1} &= (A - B P_k K) m_k, \\
        S_{k+1} &= A S_k A' - A S_k K' P_k B' - B P_k K S_k A'
                   + B \big(E_k \circ (K S_k K')\big) B' + \Sigma_W, \\
        E[l_k] &= \mathrm{tr}(Q S_k) + \textstyle\sum_i \psi_i p_{k,i} (K S_k K')_{ii},

    the middle term being the exact :math:`E[V_k K S_k K' V_k]` of the channel model.
    """
    design, proto = parse_design_protocol(design, protocol)
    steps = as_int("steps", steps, minimum=1)
    plant = design.plant
    chain = _chain(plant.channel, delivery)
    mu, cov0 = _initial_moments(design, x0, x_cov)
    if chain is not None:
        return _markov_moments(design, proto, chain, mu, cov0, steps)
    table = plant.channel.table(delivery, steps, name="delivery")
    n, m = plant.n, plant.m
    A, B, Sw = plant.A, plant.B, plant.noise_cov
    K = design._feedback_gain(proto)
    Q = design.Q
    psi = np.diag(design.Psi)[:m]
    S = np.outer(mu, mu) + cov0
    means = np.empty((steps + 1, n))
    seconds = np.empty((steps + 1, n, n))
    stage = np.empty(steps)
    means[0], seconds[0] = mu, S
    for k in range(steps):
        p = table[k]
        Ev = plant.channel.second_moment(p)
        T = K @ S @ K.T
        stage[k] = _stage_cost(Q, psi, S, T, p)
        BPK = B @ (p[:, None] * K)
        ASBPK = A @ S @ BPK.T
        S = A @ S @ A.T - ASBPK - ASBPK.T + B @ (Ev * T) @ B.T + Sw
        S = 0.5 * (S + S.T)
        mu = A @ mu - BPK @ mu
        means[k + 1], seconds[k + 1] = mu, S
    return _result(means, seconds, stage, table, proto)


def _stage_cost(Q: FloatArray, psi: FloatArray, S: FloatArray, T: FloatArray,
                p: FloatArray) -> float:
    """``E[l_k] = tr(Q S) + sum_i psi_i p_i T_ii`` from ``S = E[X_k X_k']``, ``T = K S K'``.

    Also the expectation on an event of ``X_k``'s past (``S`` restricted to it): ``V_k``, of
    means ``p``, is independent of both (:func:`expected_closed_loop_cost`, Notes).
    """
    return float(np.sum(Q * S)) + float(np.sum(psi * p * np.diag(T)))


def _result(means: FloatArray, seconds: FloatArray, stage: FloatArray, table: FloatArray,
            proto: Protocol) -> ClosedLoopMoments:
    covs = seconds - np.einsum("ki,kj->kij", means, means)
    return ClosedLoopMoments(
        mean=means,
        cov=0.5 * (covs + np.swapaxes(covs, 1, 2)),
        second_moment=seconds,
        stage_cost=stage,
        cumulative_cost=np.cumsum(stage),
        delivery=table,
        protocol=proto,
    )


# ===================================================================== bursty deliveries
def _chain(channel: Channel, delivery: Any) -> GilbertElliott | None:
    """The chains gating the deliveries, or ``None`` for IID / scheduled means."""
    if isinstance(delivery, GilbertElliott):
        return as_chain("delivery", delivery, channel.dim)
    if channel.burst is None:
        return None
    if delivery is None or (isinstance(delivery, str) and delivery.strip().lower() == "nominal"):
        return channel.burst
    raise InputError(
        "delivery on a bursty channel must be None, 'nominal' or a dosctl.GilbertElliott chain "
        f"(the attacker acts on the chain; {channel.describe()}); found delivery means "
        f"{np.asarray(delivery).tolist() if not isinstance(delivery, str) else delivery!r}"
    )


def _mode_means(channel: Channel, chain: GilbertElliott, m: int) -> tuple[FloatArray,
                                                                             FloatArray,
                                                                             FloatArray]:
    """Joint transition ``P``, stationary law and per-mode, per-input delivery means."""
    P, pi, D = chain.modes()
    return P, pi, (np.repeat(D, m, axis=1) if channel.is_shared else D)


def _markov_moments(design: MPCDesign, proto: Protocol, chain: GilbertElliott,
                    mu0: FloatArray, cov0: FloatArray, steps: int) -> ClosedLoopMoments:
    """Mode-conditioned moment recursion (module notes, "Bursty deliveries")."""
    plant = design.plant
    n, m = plant.n, plant.m
    A, B, Sw = plant.A, plant.B, plant.noise_cov
    K = design._feedback_gain(proto)
    Q = design.Q
    psi = np.diag(design.Psi)[:m]
    P, pi, D = _mode_means(plant.channel, chain, m)
    E = np.stack([plant.channel.second_moment(d) for d in D])  # (M, m, m)
    ms = pi[:, None] * mu0[None, :]
    Ss = pi[:, None, None] * (np.outer(mu0, mu0) + cov0)[None]
    means = np.empty((steps + 1, n))
    seconds = np.empty((steps + 1, n, n))
    stage = np.empty(steps)
    table = np.empty((steps, m))
    means[0], seconds[0] = ms.sum(0), Ss.sum(0)
    for k in range(steps):
        T = np.einsum("ij,sjk,lk->sil", K, Ss, K)  # K S_s K'
        stage[k] = float(np.einsum("ij,sij->", Q, Ss)) + float(
            np.einsum("i,si,sii->", psi, D, T))
        BPK = np.einsum("ij,sj,jk->sik", B, D, K)  # B P_s K
        ASBPK = np.einsum("ij,sjk,slk->sil", A, Ss, BPK)
        F = (np.einsum("ij,sjk,lk->sil", A, Ss, A) - ASBPK - np.swapaxes(ASBPK, 1, 2)
             + np.einsum("ij,sjk,lk->sil", B, E * T, B))
        table[k] = pi @ D
        pi = pi @ P
        Ss = np.einsum("st,sij->tij", P, F) + pi[:, None, None] * Sw[None]
        Ss = 0.5 * (Ss + np.swapaxes(Ss, 1, 2))
        ms = np.einsum("st,sj->tj", P, ms @ A.T - np.einsum("sij,sj->si", BPK, ms))
        means[k + 1], seconds[k + 1] = ms.sum(0), Ss.sum(0)
    return _result(means, seconds, stage, table, proto)


def _markov_operator(A: FloatArray, B: FloatArray, K: FloatArray, channel: Channel,
                     chain: GilbertElliott) -> FloatArray:
    """The augmented second-moment operator: block ``(t, s)`` is ``P[s, t] L_s``."""
    P, _, D = _mode_means(channel, chain, B.shape[1])
    blocks = [_operator(A, B, K, d, channel) for d in D]
    n2 = A.shape[0] ** 2
    M = len(blocks)
    out = np.zeros((M * n2, M * n2))
    for t in range(M):
        for s_ in range(M):
            if P[s_, t] != 0.0:
                out[t * n2:(t + 1) * n2, s_ * n2:(s_ + 1) * n2] = P[s_, t] * blocks[s_]
    return out


# =========================================================================== stability
def _operator(
    A: FloatArray, B: FloatArray, K: FloatArray, p: FloatArray, channel: Channel
) -> FloatArray:
    """``E[(A - B V K) kron (A - B V K)]`` (row-major ``vec``)."""
    BPK = B @ (p[:, None] * K)
    Ev = channel.second_moment(p)
    BB = np.kron(B, B)
    KK = np.kron(K, K)
    return np.asarray(
        np.kron(A, A) - np.kron(A, BPK) - np.kron(BPK, A) + (BB * Ev.ravel()) @ KK,
        dtype=float,
    )


def second_moment_operator(
    design: MPCDesign, protocol: Protocol | str, delivery: Any = None
) -> FloatArray:
    r"""The exact linear map ``S -> E[(A - B V K) S (A - B V K)']`` on ``vec(S)``.

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    delivery : None, float, array_like (m,) or GilbertElliott
        Stationary true delivery means (``None``: nominal); channel model of the plant.  A
        chain (or a bursty channel's nominal chains) gives the augmented operator.

    Returns
    -------
    ndarray, shape (n^2, n^2), or (M n^2, M n^2) for ``M`` chain modes
        ``L`` with ``vec(S_{k+1}) = L vec(S_k) + vec(Sigma_W)`` for row-major ``vec``
        (``S.ravel()``): ``L = A⊗A - A⊗(BPK) - (BPK)⊗A + (B⊗B) diag(vec E[v v']) (K⊗K)``.
        Bursty: block ``(t, s)`` is ``P[s, t] L_s`` on the stacked mode-conditioned second
        moments (module notes).
    """
    return _second_moment_operator(*parse_design_protocol(design, protocol), delivery)


def _second_moment_operator(design: MPCDesign, proto: Protocol, delivery: Any) -> FloatArray:
    plant = design.plant
    chain = _chain(plant.channel, delivery)
    if chain is not None:
        return _markov_operator(plant.A, plant.B, design._feedback_gain(proto), plant.channel,
                                chain)
    p = plant.channel.stationary(delivery)
    return _operator(plant.A, plant.B, design._feedback_gain(proto), p, plant.channel)


def _spectral_radius(design: MPCDesign, proto: Protocol, delivery: Any) -> float:
    L = _second_moment_operator(design, proto, delivery)
    return float(np.max(np.abs(np.linalg.eigvals(L))))


def spectral_radius(design: MPCDesign, protocol: Protocol | str, delivery: Any = None) -> float:
    """Spectral radius of :func:`second_moment_operator` (mean-square stable iff ``< 1``).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    delivery : None, float, array_like (m,) or GilbertElliott
        Stationary true delivery means (``None``: nominal), or chains.

    Returns
    -------
    float
        ``max |eig(L)|``; the second moment grows (or decays) like ``rho^k``.
    """
    return _spectral_radius(*parse_design_protocol(design, protocol), delivery)


def mean_square_stable(design: MPCDesign, protocol: Protocol | str, delivery: Any = None) -> bool:
    """Whether the closed loop is mean-square stable under IID deliveries with these means.

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    delivery : None, float, array_like (m,) or GilbertElliott
        Stationary true delivery means (``None``: nominal), or chains.

    Returns
    -------
    bool
        ``spectral_radius(...) < 1``.  Decided from the exact operator, never from simulation
        (near the boundary sample means under-estimate the second moment).
    """
    return _spectral_radius(*parse_design_protocol(design, protocol), delivery) < 1.0


def critical_delivery(
    design: MPCDesign,
    protocol: Protocol | str,
    *,
    grid: int = 201,
    tol: float = 1e-10,
) -> float:
    r"""Smallest IID delivery probability keeping the closed loop mean-square stable.

    The same mean ``p`` on every channel, the plant's channel model, the operator's gain
    fixed at its nominal design (the operator does not know it is attacked).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    grid : int, optional
        Number of points of the monotonicity scan of ``rho(p)`` on ``[0, 1]`` (default 201).
    tol : float, optional
        Width of the final bisection bracket (default ``1e-10``).

    Returns
    -------
    float
        ``p_c`` such that the loop is mean-square stable for every scanned ``p > p_c``
        (``rho(p_c) = 1`` within ``tol``); ``0.0`` when it is stable for all ``p`` in
        ``[0, 1]``.

    Raises
    ------
    InputError
        If the loop is not mean-square stable even at ``p = 1`` (no critical delivery).

    Notes
    -----
    ``rho(p)`` is the spectral radius of :func:`second_moment_operator`.  On a shared channel
    the operator is affine in ``p``, ``(1 - p) A⊗A + p (A - BK)⊗(A - BK)``, with independent
    channels it is quadratic in ``p``; neither makes ``rho`` monotone in general (a gain that
    over-corrects can make *more* delivery worse).  The function therefore does not assume
    monotonicity: it scans ``rho`` on a grid, takes the largest unstable grid point below the
    stable set that contains ``p = 1`` and bisects between it and the next grid point.  If
    ``rho`` is monotone decreasing (the usual case, checked in the tests) this is *the*
    critical delivery; otherwise it is the lower end of the stability interval ending at
    ``p = 1`` (stable windows further down, separated by unstable points, are ignored).

    A lower bound in the spirit of Schenato et al. (2007): the map is positive and dominates
    its ``v = 0`` term, so ``rho(p) >= P(v = 0) rho(A)^2``; a shared channel therefore needs
    ``p > 1 - 1/rho(A)^2`` whatever the gain.
    """
    design, proto = parse_design_protocol(design, protocol)
    grid = as_int("grid", grid, minimum=2)
    tol = as_float("tol", tol, minimum=0.0, strict_minimum=True)
    plant = design.plant
    K = design._feedback_gain(proto)
    m = plant.m

    def rho(p: float) -> float:
        L = _operator(plant.A, plant.B, K, np.full(m, p), plant.channel)
        return float(np.max(np.abs(np.linalg.eigvals(L))))

    r1 = rho(1.0)
    if r1 >= 1.0:
        raise InputError(
            "design is not mean-square stable even with perfect delivery (p = 1): spectral "
            f"radius of the second-moment operator {r1:.6g} >= 1; no critical delivery exists"
        )
    return _stability_edge(rho, 0.0, grid, tol)


def _stability_edge(rho: Any, start: float, grid: int, tol: float) -> float:
    """Lower end of the stable interval of ``rho(q) < 1`` that ends at ``q = 1``.

    ``rho(1) < 1`` is the caller's; ``q`` is scanned on ``grid`` points of ``[start, 1]``,
    then bisected to ``tol`` between the largest unstable grid point and the next one
    (:func:`critical_delivery`, Notes); ``start`` when every scanned point is stable.
    """
    qs = np.linspace(start, 1.0, grid)
    rhos = np.array([rho(float(q)) for q in qs])
    unstable = np.flatnonzero(rhos >= 1.0)
    if unstable.size == 0:
        return start
    j = int(unstable[-1])
    lo, hi = float(qs[j]), float(qs[j + 1])
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if rho(mid) >= 1.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def critical_curve(
    design: MPCDesign,
    protocol: Protocol | str,
    good_to_bad: ArrayLike,
    *,
    delivery_good: float = 1.0,
    delivery_bad: float = 0.0,
    grid: int = 201,
    tol: float = 1e-10,
) -> pd.DataFrame:
    r"""The critical curve of bursty loss: smallest recovery ``r`` for each ``p``.

    :func:`critical_delivery`'s counterpart for Gilbert--Elliott chains
    (:mod:`dosctl.model.gilbert_elliott`): the same chain ``(p, r, d_G, d_B)`` on every
    draw of the plant's channel model, the operator's gain fixed at its nominal design, and
    the loop mean-square stable iff the augmented operator's spectral radius is below one
    (module notes, "Bursty deliveries").

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    good_to_bad : float or array_like
        The values of ``p`` (each in ``(0, 1]``).
    delivery_good, delivery_bad : float, optional
        ``d_G`` (default 1) and ``d_B`` (default 0).
    grid : int, optional
        Points of the scan of ``r`` on ``[0, 1]`` (default 201).
    tol : float, optional
        Width of the final bisection bracket (default ``1e-10``).

    Returns
    -------
    pandas.DataFrame
        One row per ``p``: ``good_to_bad``, ``critical_bad_to_good`` (``r_c``: stable for
        every scanned ``r > r_c``; 0 when stable for all ``r``; NaN when unstable even at
        ``r = 1``), ``spectral_radius_at_r1``, ``mean_delivery_at_critical`` (the chain's
        stationary mean at ``r_c``) and ``correlation_at_critical`` (``1 - p - r_c``).

    Notes
    -----
    A closed form to check against: for the scalar plant ``x+ = a x + u`` under deadbeat
    control on delivery and open loop on loss, with ``d_G = 1``, ``d_B = 0``, the loop is
    mean-square stable iff ``(1 - r) a^2 < 1`` whatever ``p`` (the IID limit ``p + r = 1``
    is Schenato et al.'s ``(1 - d) a^2 < 1``).
    """
    design, proto = parse_design_protocol(design, protocol)
    ps = as_float_array("good_to_bad", good_to_bad).ravel()
    if ps.size == 0 or np.any(~(ps > 0.0)) or np.any(ps > 1.0):
        raise InputError(
            "good_to_bad must be one or more values in (0, 1] (p = 0 never leaves the good "
            f"state); found {ps.tolist()}"
        )
    grid = as_int("grid", grid, minimum=2)
    tol = as_float("tol", tol, minimum=0.0, strict_minimum=True)
    GilbertElliott(0.5, 0.5, delivery_good, delivery_bad)  # checks d_G, d_B once
    plant = design.plant
    K = design._feedback_gain(proto)
    links = plant.channel.dim
    rows = []
    for p in ps:
        def rho(r: float, p: float = float(p)) -> float:
            chain = GilbertElliott(p, r, delivery_good, delivery_bad, links=links)
            L = _markov_operator(plant.A, plant.B, K, plant.channel, chain)
            return float(np.max(np.abs(np.linalg.eigvals(L))))

        r1 = rho(1.0)
        rc = float("nan") if r1 >= 1.0 else _stability_edge(rho, 0.0, grid, tol)
        mean = corr = float("nan")
        if np.isfinite(rc):
            ge = GilbertElliott(float(p), rc, delivery_good, delivery_bad)
            mean, corr = float(ge.mean[0]), float(ge.correlation[0])
        rows.append({"good_to_bad": float(p), "critical_bad_to_good": rc,
                     "spectral_radius_at_r1": r1, "mean_delivery_at_critical": mean,
                     "correlation_at_critical": corr})
    return pd.DataFrame(rows)
