r"""Attacks on the exact expected horizon cost (not the paper's model).

The paper's UDP-like cost (labels ``eq11``, ``eq:basic``) is the exact expectation over
independent Bernoulli deliveries; its TCP-like model (label ``eq:31``) drops a variance term,
and a shared channel (one draw per step) correlates the entries of a time block. This module
writes the exact expectation of :meth:`dosctl.MPCDesign.exact_expected_cost` as a quadratic in
the attack means (:func:`exact_attack_quadratic`) and maximises a quadratic over the detection
region twice, as a non-stationary schedule and as an IID one (:func:`best_attacks`), with the
certified solver :func:`dosctl.boxqp.maximize_box_qp`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import FloatArray
from ..boxqp import maximize_box_qp
from ..model.design import AttackQuadratic, MPCDesign
from ..model.protocols import Protocol, as_protocol
from ..monitors.detection import DetectionRegion
from .nonstationary import step_bounds

__all__ = ["best_attacks", "exact_attack_quadratic"]


def exact_attack_quadratic(design: MPCDesign, protocol: Protocol | str, x: Any) -> AttackQuadratic:
    r"""The exact expected horizon cost as a quadratic in the attack means.

    :meth:`dosctl.MPCDesign.exact_expected_cost` (the expectation over Bernoulli deliveries of
    the channel model, :math:`\Upsilon^*` of label ``eq:Upsilon`` fixed at the nominal law)
    equals ``a' H a + c' a + const`` for every admissible time-major ``a`` (on a shared
    channel: equal entries within each step). With :math:`W = \Delta^\Gamma \circ U`, ``r``
    the row sums of :math:`W` over the entries gated by the same draw (independent:
    :math:`r_i = W_{ii}`; shared: the sum over the step's block, since
    :math:`E[\nu_i\nu_j] = a_i` there),

    .. math:: H = W - \mathrm{diag}(r), \qquad
              c = 2e + \mathrm{diag}(U)\circ\mathrm{diag}(\Psi) + r .

    For UDP-like with independent channels this is the paper's quadratic (labels ``eq11``,
    ``eq:basic``; :meth:`~dosctl.MPCDesign.attack_quadratic`); for TCP-like the paper's model
    (label ``eq:31``) keeps ``W`` whole and drops ``r``.

    Parameters
    ----------
    design : MPCDesign
        The operator's design; its plant's channel model decides the draws.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    x : array_like
        The state ``X_k`` (``(n,)``).

    Returns
    -------
    AttackQuadratic
        ``H`` (symmetric), ``c`` and ``const`` over the ``N m`` time-major attack means.
    """
    p = as_protocol(protocol)
    q = design.attack_quadratic(p, x)
    U = design.law_moment(p, x)
    W = design.Delta_Gamma * U
    # q.c = 2e + diag(U) (psi [+ diag(Delta_Gamma) for UDP-like])
    lin = q.c - (np.diag(U) * np.diag(design.Delta_Gamma) if p is Protocol.UDP else 0.0)
    if design.plant.shared_channel:
        m = design.plant.m
        blk = np.kron(np.eye(design.horizon), np.ones((m, m)))
        r = (W * blk).sum(axis=1)
    else:
        r = np.diag(W).copy()
    H = W - np.diag(r)
    return AttackQuadratic(H=0.5 * (H + H.T), c=lin + r, const=q.const)


def best_attacks(
    design: MPCDesign, q: AttackQuadratic, region: DetectionRegion
) -> tuple[FloatArray, FloatArray, bool, float]:
    """Certified best non-stationary and best IID schedules ``(N, m)`` of the quadratic ``q``.

    The non-stationary schedule has one mean per step and channel (shared channel: one per
    step), within the region's per-step bounds (Section VI); the IID schedule is one mean per
    channel (shared: one mean), constant over the horizon (Sections IV-V). Both are maximised
    by :func:`dosctl.boxqp.maximize_box_qp`.

    Parameters
    ----------
    design : MPCDesign
        The design (horizon, inputs, channel model).
    q : AttackQuadratic
        The objective over the ``N m`` time-major attack means (e.g.
        :func:`exact_attack_quadratic`).
    region : DetectionRegion
        The detection region bounding every mean.

    Returns
    -------
    ns, iid : ndarray
        The two schedules, ``(N, m)``; the non-stationary value is never below the IID one (the
        IID schedule is a feasible non-stationary one).
    certified : bool
        Both maximisations certified.
    gap : float
        The larger of the two optimality gaps.
    """
    N, m = design.horizon, design.plant.m
    lo, hi = step_bounds(design, region)
    E: FloatArray
    T: FloatArray
    if design.plant.shared_channel:
        E = np.kron(np.eye(N), np.ones((m, 1)))  # a = E t, one mean per step
        T = np.ones((N, 1))  # t = T s, one mean for the horizon
        lo_v, hi_v = np.full(N, lo[0]), np.full(N, hi[0])
        lo_i, hi_i = lo[:1], hi[:1]
    else:
        E = np.eye(N * m)
        T = np.kron(np.ones((N, 1)), np.eye(m))
        lo_v, hi_v = np.tile(lo, N), np.tile(hi, N)
        lo_i, hi_i = lo, hi
    Hv, cv = E.T @ q.H @ E, E.T @ q.c
    ns = maximize_box_qp(Hv, cv, lo_v, hi_v)
    iid = maximize_box_qp(T.T @ Hv @ T, T.T @ cv, lo_i, hi_i)
    a_ns = E @ ns.x
    a_iid = E @ (T @ iid.x)
    certified = bool(ns.certified and iid.certified)
    if q.value(a_iid) > q.value(a_ns):  # the IID attack is a feasible schedule
        a_ns = a_iid
    return a_ns.reshape(N, m), a_iid.reshape(N, m), certified, max(ns.gap, iid.gap)
