r"""The Markov attacker's chains, the exact cost of a chain and its bounds over a box.

Beyond the paper.  The attacker sets, on each link ``i`` of the channel (one on a shared
channel, one per input on independent channels), a Gilbert--Elliott chain
(:mod:`dosctl.model.gilbert_elliott`) with the link's delivery probabilities ``d_G``, ``d_B``
held fixed.  The search runs in the coordinates

.. math::

    q = \pi_G = \frac{r}{p + r}, \qquad s = p + r = 1 - \lambda, \qquad
    p = (1 - q)\, s, \quad r = q\, s,

in which the detection region is a box (the stationary mean
:math:`\mu = d_B + q (d_G - d_B)` is affine in ``q``), a band on the correlation
:math:`\lambda` is a box, and ``p, r <= 1`` reads :math:`s \max(q, 1 - q) \le 1`.

The cost (:meth:`MarkovLoop.cost`)
    The exact expected closed-loop cost of ``T`` steps from the stationary start is a sum over
    mode paths :math:`\theta_0 \dots \theta_{T-1}` of the joint chain,

    .. math::

        J = \sum_{\theta} \pi(\theta_0) \prod_{k} P(\theta_k, \theta_{k+1})\,
            c(\theta), \qquad c(\theta) = E\Big[\sum_k l_k \,\Big|\, \theta\Big] \ge 0,

    the deliveries given the path being independent Bernoulli draws of means
    :math:`d_{\theta_k}`.  The mode-weighted recursion of :mod:`dosctl.loop.moments`
    ("Bursty deliveries"; Costa, Fragoso and Marques 2005, Prop. 3.35),
    :math:`S^t_{k+1} = \sum_s P_{st} F_s(S^s_k) + w_{k+1}(t) \Sigma_W`,
    :math:`w_{k+1} = w_k P`, :math:`S^s_0 = w_0(s) E[X_0 X_0']`, computes this sum for *any*
    nonnegative weights ``(w_0, P)``, stochastic or not: it is linear in every factor of the
    path weight, and :math:`F_s` maps positive semidefinite matrices to positive
    semidefinite ones.

The bound (:func:`box_factors`)
    Over a box of ``(q, s)`` per link every factor (``q``, ``1 - q``, ``1 - (1 - q) s``,
    ``(1 - q) s``, ``q s``, ``1 - q s``) is monotone in each coordinate, so its largest and
    smallest values on the box are at known corners (clipped to ``[0, 1]``, the range of a
    probability).  The joint chain's factors are products of the links' (Kronecker
    products).  Replacing every factor by its upper (lower) end in the recursion gives an
    upper (lower) bound of ``J`` over the box, because every term of the sum is a product of
    nonnegative factors times :math:`c(\theta) \ge 0`.  At a point the bounds are the value.
    Over a wide box the upper factors' rows sum to well above 1 and the bound grows like that
    sum to the power ``T``.

The normalised bound (:meth:`MarkovLoop.normalised_bound`)
    The same cost, backward: from mode ``s`` at step ``k`` with conditional second moment
    ``S`` the rest of the run costs :math:`\operatorname{tr}(X^s_k S) + c^s_k`, with
    :math:`X^s_k = Q_s + F_s^*\big(\sum_u P_{su} X^u_{k+1}\big)` and
    :math:`c^s_k = \sum_u P_{su} (\operatorname{tr}(X^u_{k+1} \Sigma_W) + c^u_{k+1})`
    (:math:`F_s^*` the adjoint of the mode's second-moment map, monotone on positive
    semidefinite matrices), and :math:`J = \sum_s \pi_s (\operatorname{tr}(X^s_0 S_0) +
    c^s_0)`.  On a box write every row as its lower ends plus a nonnegative rest of known total
    :math:`\rho_s = 1 - \sum_u \underline P_{su}` (rows of a chain sum to 1).  Wherever the rest
    goes it adds at most :math:`\rho_s Y_{k+1}`, with ``Y`` above every :math:`X^u_{k+1}` in the
    semidefinite order (the largest-trace one plus the positive parts of the others'
    differences from it), and for the scalars :math:`\rho_s \max_u`; likewise the initial law.
    By induction the recursion with these terms bounds every chain of the box from above, and
    since the rest's total is exact it does not grow with ``T`` as the factors' product does:
    on a wide box it is the tighter bound by orders of magnitude.

The alarm (:func:`alarm_slope`)
    The monitor's alarm probability is :math:`\sum_\theta w(\theta) a(\theta)` with
    :math:`a \in [0, 1]`; since :math:`\sum_\theta \partial w = 0`,
    :math:`|\partial a| \le \tfrac12 \sum_\theta |\partial w(\theta)|`, and with the
    stationary marginal ``(q, 1 - q)`` at every step this is at most
    :math:`1 + (T - 1) s` in ``q`` and :math:`2 (T - 1) q (1 - q)` in ``s`` per link.  A
    box's feasible points are joined to its representative point (:func:`box_points`) by
    coordinate moves that stay feasible (``s`` first down, then ``q``, then ``s`` up), so the
    alarm anywhere in the box is at least the point's minus these slopes times the
    distances.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._validate import FloatArray
from ...model.gilbert_elliott import GilbertElliott

__all__ = ["ChainSpace", "MarkovLoop", "alarm_slope", "box_factors", "box_points", "gradient_jets",
           "joint", "joint_jets", "second_jets", "within_cut"]


# =============================================================================== chains
@dataclass(frozen=True)
class ChainSpace:
    """The attacker's chains: per link ``q`` in ``[q_lo, q_hi]``, ``s`` in ``[s_lo, s_hi]``.

    Attributes
    ----------
    delivery_good, delivery_bad : ndarray (links,)
        The links' fixed ``d_G``, ``d_B``.
    q_lo, q_hi, s_lo, s_hi : ndarray (links,)
        The box of the search (module notes); ``s max(q, 1 - q) <= 1`` cuts it.
    """

    delivery_good: FloatArray
    delivery_bad: FloatArray
    q_lo: FloatArray
    q_hi: FloatArray
    s_lo: FloatArray
    s_hi: FloatArray

    @property
    def links(self) -> int:
        """Number of links."""
        return int(self.q_lo.size)

    @property
    def lo(self) -> FloatArray:
        """Lower corner of the root box, ``(q_0..q_{L-1}, s_0..s_{L-1})``."""
        return np.concatenate([self.q_lo, self.s_lo])

    @property
    def hi(self) -> FloatArray:
        """Upper corner of the root box."""
        return np.concatenate([self.q_hi, self.s_hi])

    def mean(self, q: FloatArray) -> FloatArray:
        """Stationary delivery mean ``d_B + q (d_G - d_B)`` (``q`` of shape ``(..., links)``)."""
        return np.asarray(self.delivery_bad + q * (self.delivery_good - self.delivery_bad))

    def chain(self, point: FloatArray) -> GilbertElliott:
        """The chain at a point ``(q, s)`` of the space (``p = (1 - q) s``, ``r = q s``)."""
        L = self.links
        q, s = point[:L], point[L:]
        p = np.clip((1.0 - q) * s, 0.0, 1.0)
        r = np.clip(q * s, 0.0, 1.0)
        return GilbertElliott(p, r, self.delivery_good, self.delivery_bad, links=L)

    @staticmethod
    def coordinates(chain: GilbertElliott) -> FloatArray:
        """``(q, s)`` of a chain: ``q = r / (p + r)``, ``s = p + r``."""
        s = chain.good_to_bad + chain.bad_to_good
        return np.concatenate([chain.bad_to_good / s, s])


def box_points(lo: FloatArray, hi: FloatArray, links: int) -> tuple[FloatArray, FloatArray]:
    """A feasible point of each box (``s max(q, 1 - q) <= 1``) and which boxes have one.

    Per link: the centre, its ``s`` lowered to the cut if needed; when the cut passes below
    the box at the centre's ``q``, the ``q`` of the box nearest 1/2 (where the cut is highest).

    Parameters
    ----------
    lo, hi : ndarray (b, 2 links)
        The boxes.

    Returns
    -------
    points : ndarray (b, 2 links)
    feasible : ndarray of bool (b,)
        False when no point of the box meets the cut (its point is then meaningless).
    """
    L = links
    qlo, qhi, slo, shi = lo[:, :L], hi[:, :L], lo[:, L:], hi[:, L:]
    q = 0.5 * (qlo + qhi)
    s = np.minimum(0.5 * (slo + shi), _cut(q))
    low = s < slo
    q = np.where(low, np.clip(0.5, qlo, qhi), q)
    s = np.where(low, np.minimum(0.5 * (slo + shi), _cut(q)), s)
    ok = np.all(s >= slo, axis=1)
    return np.concatenate([q, np.maximum(s, slo)], axis=1), ok


def within_cut(points: FloatArray, links: int) -> FloatArray:
    """Which points ``(b, 2 links)`` are chains: ``p, r <= 1``, i.e. ``s max(q, 1 - q) <= 1``."""
    q, s = points[:, :links], points[:, links:]
    return np.asarray(np.all(s * np.maximum(q, 1.0 - q) <= 1.0, axis=1))


def _cut(q: FloatArray) -> FloatArray:
    """Largest ``s`` with ``p, r <= 1`` at ``q``: ``1 / max(q, 1 - q)``."""
    return np.asarray(1.0 / np.maximum(q, 1.0 - q))


def box_factors(lo: FloatArray, hi: FloatArray, links: int,
                upper: bool) -> tuple[FloatArray, FloatArray]:
    """Per-link bounds of the initial law and the transitions over boxes (module notes).

    Parameters
    ----------
    lo, hi : ndarray (b, 2 links)
        The boxes (``lo = hi``: points, where both bounds are the chain itself).
    upper : bool
        Upper (``True``) or lower ends.

    Returns
    -------
    init : ndarray (b, links, 2)
        Bounds of ``(pi_G, pi_B) = (q, 1 - q)``.
    trans : ndarray (b, links, 2, 2)
        Bounds of ``[[1 - (1 - q) s, (1 - q) s], [q s, 1 - q s]]``, clipped to ``[0, 1]``.
    """
    L = links
    qlo, qhi, slo, shi = lo[:, :L], hi[:, :L], lo[:, L:], hi[:, L:]
    if upper:
        init = np.stack([qhi, 1.0 - qlo], -1)
        gg, gb = 1.0 - (1.0 - qhi) * slo, (1.0 - qlo) * shi
        bg, bb = qhi * shi, 1.0 - qlo * slo
    else:
        init = np.stack([qlo, 1.0 - qhi], -1)
        gg, gb = 1.0 - (1.0 - qlo) * shi, (1.0 - qhi) * slo
        bg, bb = qlo * slo, 1.0 - qhi * shi
    trans = np.stack([np.stack([gg, gb], -1), np.stack([bg, bb], -1)], -2)
    return np.clip(init, 0.0, 1.0), np.clip(trans, 0.0, 1.0)


def joint(init: FloatArray, trans: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The joint chain's weights from the links' (Kronecker products, link 0 the low bit).

    The mode order of :meth:`dosctl.GilbertElliott.modes`.

    Parameters
    ----------
    init : ndarray (b, links, 2)
    trans : ndarray (b, links, 2, 2)

    Returns
    -------
    w0 : ndarray (b, 2**links)
    P : ndarray (b, 2**links, 2**links)
    """
    w0, P = joint_jets(init[:, None], trans[:, None], _PLAIN)
    return w0[:, 0], P[:, 0]


def joint_jets(init: FloatArray, trans: FloatArray,
               C: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`joint` in an algebra of jets (:meth:`MarkovLoop.jet_cost`).

    Parameters
    ----------
    init : ndarray (b, J, links, 2)
    trans : ndarray (b, J, links, 2, 2)
    C : ndarray (J, J, J)

    Returns
    -------
    w0 : ndarray (b, J, 2**links)
    P : ndarray (b, J, 2**links, 2**links)
    """
    b, J, L = init.shape[:3]
    w0 = np.zeros((b, J, 1))
    w0[:, 0] = 1.0
    P = np.zeros((b, J, 1, 1))
    P[:, 0] = 1.0
    for i in reversed(range(L)):
        w0 = np.einsum("acd,bax,bcy->bdxy", C, w0, init[:, :, i]).reshape(b, J, -1)
        M = P.shape[-1]
        P = np.einsum("acd,baxy,bcuv->bdxuyv", C, P, trans[:, :, i]).reshape(
            b, J, 2 * M, 2 * M)
    return w0, P


def _dual(D: int) -> FloatArray:
    """Structure tensor of dual numbers ``(value, d_1..d_D)``."""
    C = np.zeros((D + 1, D + 1, D + 1))
    C[0, 0, 0] = 1.0
    for j in range(1, D + 1):
        C[j, 0, j] = C[0, j, j] = 1.0
    return C


#: One component: plain numbers.
_PLAIN = np.ones((1, 1, 1))

#: ``(value, first, second)`` bounds: ``(a b)'' = a'' b + 2 a' b' + a b''``.
_SECOND = np.zeros((3, 3, 3))
_SECOND[0, 0, 0] = 1.0
_SECOND[1, 0, 1] = _SECOND[0, 1, 1] = 1.0
_SECOND[2, 0, 2] = _SECOND[0, 2, 2] = 1.0
_SECOND[1, 1, 2] = 2.0


def _link_polys(q: FloatArray, s: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Per link the initial law and transitions as polynomials, unclipped: ``(b, L, ...)``."""
    init = np.stack([q, 1.0 - q], -1)
    trans = np.stack([np.stack([1.0 - (1.0 - q) * s, (1.0 - q) * s], -1),
                      np.stack([q * s, 1.0 - q * s], -1)], -2)
    return init, trans


def gradient_jets(points: FloatArray, links: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Dual-number factors at points: the value and the partials in every coordinate.

    Returns
    -------
    init : ndarray (b, D + 1, links, 2)
    trans : ndarray (b, D + 1, links, 2, 2)
    C : ndarray (D + 1, D + 1, D + 1)
        ``D = 2 links``; component ``1 + i`` is ``d/dq_i``, ``1 + links + i`` is ``d/ds_i``.
    """
    L = links
    b = points.shape[0]
    q, s = points[:, :L], points[:, L:]
    D = 2 * L
    init = np.zeros((b, D + 1, L, 2))
    trans = np.zeros((b, D + 1, L, 2, 2))
    init[:, 0], trans[:, 0] = _link_polys(q, s)
    one = np.ones_like(q)
    for i in range(L):
        # d/dq_i: init (1, -1); trans [[s, -s], [s, -s]]
        init[:, 1 + i, i] = np.stack([one[:, i], -one[:, i]], -1)
        si = s[:, i]
        trans[:, 1 + i, i] = np.stack([np.stack([si, -si], -1), np.stack([si, -si], -1)], -2)
        # d/ds_i: init 0; trans [[q - 1, 1 - q], [q, -q]]
        qi = q[:, i]
        trans[:, 1 + L + i, i] = np.stack([np.stack([qi - 1.0, 1.0 - qi], -1),
                                           np.stack([qi, -qi], -1)], -2)
    return init, trans, _dual(D)


def second_jets(lo: FloatArray, hi: FloatArray,
                links: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(|f|, |f'|, |f''|)`` bounds of every factor over boxes, along any move within them.

    ``f' = grad f . delta`` and ``f'' = delta' hess f delta`` for ``|delta_j| <= h_j`` (the
    half-widths): ``|f'| <= sum_j |d_j f| h_j`` and ``|f''| <= sum_jk |d_jk f| h_j h_k``, each
    at its largest over the box (module notes, "The second-order bound").

    Returns
    -------
    init : ndarray (b, 3, links, 2)
    trans : ndarray (b, 3, links, 2, 2)
    C : ndarray (3, 3, 3)
    """
    L = links
    qlo, qhi, slo, shi = lo[:, :L], hi[:, :L], lo[:, L:], hi[:, L:]
    hq, hs = 0.5 * (qhi - qlo), 0.5 * (shi - slo)
    corners = [_link_polys(qq, ss) for qq in (qlo, qhi) for ss in (slo, shi)]
    init = np.zeros((lo.shape[0], 3, *corners[0][0].shape[1:]))
    trans = np.zeros((lo.shape[0], 3, *corners[0][1].shape[1:]))
    # bilinear factors: the largest |f| over a box is at a corner
    init[:, 0] = np.max(np.abs([c[0] for c in corners]), axis=0)
    trans[:, 0] = np.max(np.abs([c[1] for c in corners]), axis=0)
    init[:, 1] = hq[..., None]
    good = shi * hq + (1.0 - qlo) * hs  # |d_q| = s, |d_s| = 1 - q  (row G)
    bad = shi * hq + qhi * hs  # |d_q| = s, |d_s| = q  (row B)
    trans[:, 1] = np.stack([np.stack([good, good], -1), np.stack([bad, bad], -1)], -2)
    trans[:, 2] = (2.0 * hq * hs)[..., None, None]  # d_qs = +-1 in every transition
    return init, trans, _SECOND


def alarm_slope(lo: FloatArray, hi: FloatArray, points: FloatArray, links: int,
                steps: int) -> FloatArray:
    """How far the alarm probability can fall from a box's point to any feasible box point.

    ``sum_i Lq_i |dq_i| + Ls_i |ds_i|`` with the slopes of the module notes taken at their
    largest over the box and the distances at their largest from the point.

    Returns
    -------
    ndarray (b,)
    """
    L = links
    qlo, qhi, shi = lo[:, :L], hi[:, :L], hi[:, L:]
    n = max(steps - 1, 0)
    qq = np.clip(0.5, qlo, qhi)
    slope_q = 1.0 + n * shi
    slope_s = 2.0 * n * qq * (1.0 - qq)
    dist = np.maximum(points - lo, hi - points)
    return np.asarray(np.sum(slope_q * dist[:, :L] + slope_s * dist[:, L:], axis=1))


# ================================================================================ loop
@dataclass(frozen=True)
class MarkovLoop:
    """The closed loop as the Markov attacker's search sees it (module notes).

    Attributes
    ----------
    A, B, K, Sw : ndarray
        Plant, the operator's gain ``u = -K x``, noise covariance.
    S0 : ndarray (n, n)
        ``E[X_0 X_0']``.
    Qc : ndarray (M, n, n)
        Per mode ``Q + K' diag(psi d_s) K`` (the stage cost is ``tr(Qc_s S_s)``).
    BPK : ndarray (M, n, n)
        Per mode ``B diag(d_s) K``.
    E : ndarray (M, m, m)
        Per mode ``E[v v']`` of the channel model.
    steps : int
        ``T``.
    """

    A: FloatArray
    B: FloatArray
    K: FloatArray
    Sw: FloatArray
    S0: FloatArray
    Qc: FloatArray
    BPK: FloatArray
    E: FloatArray
    steps: int

    @classmethod
    def build(cls, *, A: FloatArray, B: FloatArray, K: FloatArray, Q: FloatArray,
              psi: FloatArray, Sw: FloatArray, S0: FloatArray, delivery_good: FloatArray,
              delivery_bad: FloatArray, shared: bool, steps: int) -> MarkovLoop:
        """The model of a plant, its gain and the links' deliveries (inputs checked)."""
        m = B.shape[1]
        links = delivery_good.size
        modes = np.arange(2 ** links)
        bad = (modes[:, None] >> np.arange(links)[None, :]) & 1
        d = np.where(bad == 1, delivery_bad[None, :], delivery_good[None, :])
        D = np.repeat(d, m, axis=1) if shared else d  # (M, m)
        if shared:
            E = D[:, :, None] * np.ones((1, 1, m))
        else:
            E = D[:, :, None] * D[:, None, :] + np.einsum("si,ij->sij", D * (1.0 - D),
                                                          np.eye(m))
        Qc = Q[None] + np.einsum("ji,sj,jk->sik", K, psi[None, :] * D, K)
        BPK = np.einsum("ij,sj,jk->sik", B, D, K)
        return cls(A=A, B=B, K=K, Sw=Sw, S0=S0, Qc=Qc, BPK=BPK, E=E, steps=steps)

    def cost(self, w0: FloatArray, P: FloatArray) -> FloatArray:
        """``sum_theta w(theta) c(theta)`` for weights ``(w0, P)`` (module notes), batched.

        Parameters
        ----------
        w0 : ndarray (b, M)
            Initial weights (the stationary law for a chain).
        P : ndarray (b, M, M)
            Transition weights (the joint transition matrix for a chain).

        Returns
        -------
        ndarray (b,)
            The exact expected cost of ``steps`` steps for a chain; an upper (lower) bound
            for the upper (lower) factors of a box (:func:`box_factors`).
        """
        return self.jet_cost(w0[:, None], P[:, None], _PLAIN)[:, 0]

    def jet_cost(self, w0: FloatArray, P: FloatArray, C: FloatArray) -> FloatArray:
        """The recursion on weights in an algebra of jets (value, derivatives, bounds).

        The weights' components multiply by the structure tensor ``C``:
        ``(x y)_c = sum_ab C[a, b, c] x_a y_b`` (one component: plain numbers; the value and
        partial derivatives: dual numbers; value, first and second bounds: the second-order
        bound of :func:`second_order_bound`).  The recursion is linear in every factor, so
        each component of the result is the matching component of
        ``sum_theta w(theta) c(theta)``.

        Parameters
        ----------
        w0 : ndarray (b, J, M)
        P : ndarray (b, J, M, M)
        C : ndarray (J, J, J)

        Returns
        -------
        ndarray (b, J)
        """
        A, B, K, Sw = self.A, self.B, self.K, self.Sw
        b, J, M = w0.shape
        n = A.shape[0]
        terms = [(a, c_, d) for a in range(J) for c_ in range(J) for d in range(J)
                 if C[a, c_, d] != 0.0]
        S = w0[..., None, None] * self.S0
        w = w0
        PT = np.swapaxes(P, 2, 3)
        BPKt = np.swapaxes(self.BPK, 1, 2)
        total = np.zeros((b, J))
        for k in range(self.steps):
            total += np.einsum("sij,bcsji->bc", self.Qc, S)
            if k == self.steps - 1:
                break
            AS = A @ S
            X = AS @ BPKt
            F = (AS @ A.T - X - np.swapaxes(X, -1, -2)
                 + B @ (self.E * (K @ S @ K.T)) @ B.T).reshape(b, J, M, n * n)
            Sn = np.zeros((b, J, M, n * n))
            wn = np.zeros((b, J, M))
            for a, c_, d in terms:  # (P w)_d = sum C[a, c, d] P_a (S, w)_c
                Sn[:, d] += C[a, c_, d] * (PT[:, a] @ F[:, c_])
                wn[:, d] += C[a, c_, d] * np.einsum("bs,bst->bt", w[:, c_], P[:, a])
            w = wn
            S = Sn.reshape(b, J, M, n, n) + w[..., None, None] * Sw
            S = 0.5 * (S + np.swapaxes(S, -1, -2))
        return total

    def normalised_bound(self, w0: FloatArray, P: FloatArray) -> FloatArray:
        """An upper bound of the cost over boxes from the weights' lower ends (module notes).

        Parameters
        ----------
        w0 : ndarray (b, M)
            Lower ends of the initial law's entries (:func:`box_factors` with ``upper=False``,
            :func:`joint`).
        P : ndarray (b, M, M)
            Lower ends of the joint transition matrix's entries.

        Returns
        -------
        ndarray (b,)
            At least the exact cost of every chain whose weights are at least these, entry
            by entry (rows summing to 1); at a point (the chain itself) the exact cost up to
            rounding.
        """
        A, B, K, Sw = self.A, self.B, self.K, self.Sw
        b, M = w0.shape
        rest = np.maximum(1.0 - P.sum(axis=2), 0.0)  # (b, M): the rows' unplaced mass
        X = np.broadcast_to(self.Qc, (b, *self.Qc.shape)).copy()  # the last counted step
        c = np.zeros((b, M))
        BPKt = np.swapaxes(self.BPK, 1, 2)
        for _ in range(self.steps - 1):
            Y = _above_all(X)
            g = np.einsum("buij,ji->bu", X, Sw) + c
            Z = np.einsum("bsu,buij->bsij", P, X) + rest[:, :, None, None] * Y[:, None]
            ZA = Z @ A
            T2 = BPKt @ ZA
            X = (self.Qc + A.T @ ZA - T2 - np.swapaxes(T2, -1, -2)
                 + K.T @ (self.E * (B.T @ Z @ B)) @ K)
            X = 0.5 * (X + np.swapaxes(X, -1, -2))
            c = np.einsum("bsu,bu->bs", P, g) + rest * g.max(axis=1, keepdims=True)
        v = np.einsum("bsij,ji->bs", X, self.S0) + c
        spare = np.maximum(1.0 - w0.sum(axis=1), 0.0)
        return np.asarray((w0 * v).sum(axis=1) + spare * v.max(axis=1))

    def second_order_bound(self, lo: FloatArray, hi: FloatArray,
                           links: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``J(c) + sum_j |d_j J(c)| h_j + M2 / 2`` over boxes (module notes).

        ``c`` the centre, ``h`` the half-widths, ``M2`` the bound of the second derivative
        along any move within the box (:func:`second_jets`); Taylor's formula with the
        remainder of the polynomial ``J`` along the segment from ``c``.

        Returns
        -------
        bound : ndarray (b,)
        gradient : ndarray (b, 2 links)
            ``d_j J(c)``.
        remainder : ndarray (b,)
            ``M2 / 2``.
        """
        c = 0.5 * (lo + hi)
        h = 0.5 * (hi - lo)
        g = self.jet_cost(*_joint_of(gradient_jets(c, links)))
        rem = 0.5 * self.jet_cost(*_joint_of(second_jets(lo, hi, links)))[:, 2]
        bound = g[:, 0] + np.sum(np.abs(g[:, 1:]) * h, axis=1) + rem
        return np.asarray(bound), np.asarray(g[:, 1:]), np.asarray(rem)

    def box_cost(self, lo: FloatArray, hi: FloatArray, links: int, upper: bool) -> FloatArray:
        """The cost's upper (lower) bound over boxes; the exact cost at points (``lo = hi``)."""
        w0, P = joint(*box_factors(lo, hi, links, upper))
        return self.cost(w0, P)

    def point_cost(self, points: FloatArray, links: int) -> FloatArray:
        """The exact cost of the chains at points ``(b, 2 links)``."""
        return self.box_cost(points, points, links, True)


def _joint_of(jets: tuple[FloatArray, FloatArray, FloatArray]) -> tuple[FloatArray, FloatArray,
                                                                      FloatArray]:
    init, trans, C = jets
    return (*joint_jets(init, trans, C), C)


def as_points(value: Any, links: int) -> FloatArray:
    """Points as a ``(b, 2 links)`` array (one point: a ``(2 links,)`` vector)."""
    a = np.asarray(value, dtype=float)
    return a.reshape(-1, 2 * links)


def _above_all(X: FloatArray) -> FloatArray:
    """A matrix above every ``X[:, u]`` in the semidefinite order, per batch entry.

    The largest-trace one plus the positive parts of the others' differences from it (equal to
    it when it is above them all already).

    Parameters
    ----------
    X : ndarray (b, M, n, n)
        Symmetric matrices.

    Returns
    -------
    ndarray (b, n, n)
    """
    top = np.argmax(np.trace(X, axis1=2, axis2=3), axis=1)
    base = X[np.arange(X.shape[0]), top]
    D = X - base[:, None]
    ev, V = np.linalg.eigh(D)
    pos = (V * np.maximum(ev, 0.0)[..., None, :]) @ np.swapaxes(V, -1, -2)
    return np.asarray(base + pos.sum(axis=1))
