r"""Greedy repair of the McCormick-Lagrangian multipliers at a vertex (no LP).

At a vertex ``z`` of a node box where the multipliers are complementary
(:func:`~dosctl.boxqp.lagrangian._complementary`), every face chosen is tight at ``z``, so

.. math:: \max_{box} F_\lambda = f(z) + \sum_i w_i \max(0, s_i(\lambda)),\qquad
          s_i = \sigma_i r_i(\lambda),

with ``w_i = u_i - l_i`` and ``sigma_i = +1`` where ``z_i = l_i``, ``-1`` where ``z_i = u_i``.
The multiplier of a *degenerate* pair (both faces tight at ``z``) can move freely in
``[0, 1]`` without changing ``F_lambda(z)``; moving it shifts slope between its two
coordinates.  :func:`_repair_multipliers` takes all coordinates with ``s_i > 0`` at once and
moves their degenerate multipliers, taking only what the partner coordinate can give without
becoming positive itself (moves that help the partner too first, each tier in proportion).  It
is a heuristic run before the small LP of
:func:`~dosctl.boxqp.lagrangian._mccormick_dual_bound`: on the paper's attack problems (UDP-like
and TCP-like, independent channels) it certifies the incumbent on its own.  The bound is
never taken from here: the caller evaluates the returned multipliers by
:func:`~dosctl.boxqp.lagrangian._lagrangian_value`, valid for any multipliers in ``[0, 1]``.
"""

from __future__ import annotations

import numpy as np

from .._validate import FloatArray
from ._problem import BoolArray
from .envelope import _Pairs, _scatter


def _repair_multipliers(
    pr: _Pairs,
    lam: FloatArray,
    degenerate: BoolArray,
    lw: FloatArray,
    up: FloatArray,
    z: FloatArray,
    tol: float,
    rounds: int = 8,
    budget: float = 0.0,
) -> FloatArray:
    """Multipliers with a smaller violation sum at the vertex ``z`` (a copy; ``lam`` kept).

    Each round treats every violated coordinate at once: a partner's slack is split evenly
    among the violated coordinates that would draw on it, and a multiplier shared by two
    violated coordinates gets half its room from each, so one round never makes a satisfied
    coordinate violated (up to rounding, which the caller's evaluation covers).

    Parameters
    ----------
    pr : _Pairs
        Envelope data of the node (every coordinate a vertex coordinate).
    lam : numpy.ndarray
        Multipliers complementary to ``z``.
    degenerate : numpy.ndarray of bool
        Pairs whose two faces are both tight at ``z`` (free multipliers).
    lw, up, z : numpy.ndarray
        Node box and a vertex of it.
    tol : float
        Slopes ``s_i <= tol`` count as satisfied.
    rounds : int
        Largest number of rounds.
    budget : float
        Stop once the violation sum ``sum_i w_i max(0, s_i)`` is at most this (the slack
        the caller can afford above ``f(z)``).

    Returns
    -------
    numpy.ndarray
        Multipliers in ``[0, 1]``, equal to ``lam`` on the non-degenerate pairs.
    """
    n = pr.rho.shape[0]
    lam = np.clip(lam, 0.0, 1.0).copy()
    dpairs = np.flatnonzero(degenerate)
    if dpairs.shape[0] == 0:
        return lam
    sigma = np.where(z <= 0.5 * (lw + up), 1.0, -1.0)
    # incidence of the degenerate pairs, grouped by coordinate (each pair as its i and j end)
    ends = np.r_[pr.iu[dpairs], pr.ju[dpairs]]
    pair_of = np.r_[dpairs, dpairs]
    side_i = np.r_[np.ones(dpairs.shape[0], bool), np.zeros(dpairs.shape[0], bool)]
    order = np.argsort(ends, kind="stable")
    ends, pair_of, side_i = ends[order], pair_of[order], side_i[order]
    starts = np.searchsorted(ends, np.arange(n + 1))
    for _ in range(rounds):
        r = pr.rho + _scatter(pr.iu, pr.ju, lam * pr.dai, lam * pr.daj, n)
        s = sigma * r
        pos = np.maximum(s, 0.0)
        if float(np.sum((up - lw) * pos)) <= budget:
            break
        bad = np.flatnonzero(s > tol)
        # the incident entries of every violated coordinate, segment by segment
        bad = bad[starts[bad + 1] > starts[bad]]
        if bad.shape[0] == 0:
            break
        lens = starts[bad + 1] - starts[bad]
        tot = int(lens.sum())
        if tot == 0:
            break
        seg = np.repeat(np.arange(bad.shape[0]), lens)
        first = np.r_[0, np.cumsum(lens)[:-1]]
        rows = np.repeat(starts[bad] - first, lens) + np.arange(tot)
        i = bad[seg]
        p = pair_of[rows]
        own_i = side_i[rows]
        j = np.where(own_i, pr.ju[p], pr.iu[p])
        a = sigma[i] * np.where(own_i, pr.dai[p], pr.daj[p])  # ds_i / dlam_p
        b = sigma[j] * np.where(own_i, pr.daj[p], pr.dai[p])  # ds_j / dlam_p
        sgn = -np.sign(a)  # direction of lam_p that lowers s_i
        room = np.where(sgn > 0.0, 1.0 - lam[p], np.where(sgn < 0.0, lam[p], 0.0))
        room = room / np.bincount(p, minlength=pr.iu.shape[0])[p]
        rate_j = b * sgn  # ds_j per unit move
        draws = (rate_j > 0.0) & (room > 0.0)
        users = np.bincount(j[draws], minlength=n)
        with np.errstate(divide="ignore", invalid="ignore"):
            cap = np.where(
                rate_j > 0.0,
                np.maximum(-s[j] - tol, 0.0) / (rate_j * np.maximum(users[j], 1)),
                np.inf,
            )
        move = np.minimum(room, cap)
        gain = np.abs(a) * move
        # per segment: the moves whose partner improves too first, then the others, each
        # tier scaled down in proportion when it offers more than the coordinate needs
        need = s[bad] - tol
        nseg = bad.shape[0]
        tier_b = rate_j > 0.0
        ga = np.bincount(seg, weights=np.where(tier_b, 0.0, gain), minlength=nseg)
        gb = np.bincount(seg, weights=np.where(tier_b, gain, 0.0), minlength=nseg)
        with np.errstate(divide="ignore", invalid="ignore"):
            fa = np.where(ga > 0.0, np.minimum(1.0, need / ga), 0.0)
            fb = np.where(gb > 0.0, np.minimum(1.0, np.maximum(need - ga, 0.0) / gb), 0.0)
        take = move * np.where(tier_b, fb[seg], fa[seg])
        take = np.where(gain > 0.0, take, 0.0)
        if not np.any(take > 0.0):
            break
        lam += np.bincount(p, weights=sgn * take, minlength=lam.shape[0])
        np.clip(lam, 0.0, 1.0, out=lam)
    return lam
