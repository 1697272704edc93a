r"""Exact expected closed-loop cost of delivery schedules, batched, with its adjoint gradient.

The recursion is the one of :func:`dosctl.expected_closed_loop_cost` (module notes of
:mod:`dosctl.loop.moments`): with ``S_k = E[X_k X_k']``, ``P_k = diag(p_k)``, ``E_k = E[v_k v_k']``
(independent channels ``p p' + diag(p (1 - p))``, shared channel ``t 1 1'``),

.. math::

    S_{k+1} = A S_k A' - A S_k K' P_k B' - B P_k K S_k A' + B (E_k \circ K S_k K') B'
    + \Sigma_W, \qquad J = \sum_{k=0}^{T-1} \mathrm{tr}(Q S_k) + \psi' (p_k \circ
    \mathrm{diag}(K S_k K')),

written here over a batch of schedules (``numpy`` broadcasting) because the structured
families evaluate tens of thousands of them; :func:`dosctl.expected_closed_loop_cost` stays
the reference (the tests compare the two to ``1e-12``).  ``J`` is the same number as
:attr:`dosctl.ClosedLoopMoments.terminal_cost`, the cost ``dosctl reproduce`` reports.

The gradient is the adjoint of the recursion: with ``Lambda_T = 0`` and
``Lambda_k = Q + K' diag(psi p_k) K + A' Lambda A - A' Lambda B P K - (B P K)' Lambda A
+ K' (E_k \circ B' Lambda B) K`` (``Lambda = Lambda_{k+1}``),
``dJ/dp_{k,i} = psi_i (K S_k K')_{ii} - 2 (B' Lambda A S_k K')_{ii} + <B' Lambda B \circ
K S_k K', dE_k/dp_{k,i}>`` (tested against finite differences).

A remark the structured families rely on: ``S_k`` is a polynomial in the means of steps
``0..k-1`` of degree at most one in each of them (``E_k`` is ``p_i p_j`` off the diagonal and
``p_i`` on it), so for a schedule constant from step ``d`` on, ``J`` is a polynomial of degree
at most ``T - d`` in each channel's constant mean.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..._validate import FloatArray
from ...loop.moments import expected_closed_loop_cost
from ...model.design import MPCDesign
from ...model.protocols import Protocol

__all__ = ["CostModel"]


class CostModel:
    """The exact expected closed-loop cost of schedules of delivery means over ``steps`` steps.

    Parameters
    ----------
    design : MPCDesign
        The operator's design (checked by the caller).
    protocol : Protocol
        The operator's protocol.
    x0, x_cov : array_like or None
        Initial state as for :func:`dosctl.expected_closed_loop_cost`.
    steps : int
        Run length ``T``.
    """

    def __init__(
        self, design: MPCDesign, protocol: Protocol, x0: Any, x_cov: Any, steps: int
    ) -> None:
        plant = design.plant
        self.design, self.protocol, self.steps = design, protocol, steps
        self.x0, self.x_cov = x0, x_cov
        self.m, self.n = plant.m, plant.n
        self.shared = bool(plant.shared_channel)
        self.A, self.B, self.Sw = plant.A, plant.B, plant.noise_cov
        self.K = design.feedback_gain(protocol)
        self.Q = design.Q
        self.psi = np.diag(design.Psi)[: self.m].copy()
        # the initial second moment, from the reference (one step)
        ref = expected_closed_loop_cost(design, protocol, None, x0=x0, x_cov=x_cov, steps=1)
        self.S0 = ref.second_moment[0].copy()
        self.nominal_table = plant.channel.table(None, steps)

    # ------------------------------------------------------------------ helpers
    def table(self, z: FloatArray) -> FloatArray:
        """A ``(steps, m)`` delivery table from monitor-shaped means ``(steps, dim)``."""
        z = np.asarray(z, dtype=float)
        return np.repeat(z, self.m, axis=-1) if self.shared else z

    def _second(self, p: FloatArray) -> FloatArray:
        """``E[v v']`` for a batch of means ``p`` (b, m)."""
        if self.shared:
            return p[:, :1, None] * np.ones((1, self.m, self.m))
        E = p[:, :, None] * p[:, None, :]
        idx = np.arange(self.m)
        E[:, idx, idx] = p
        return E

    # ------------------------------------------------------------------ values
    def costs(self, tables: FloatArray, start: FloatArray | None = None) -> FloatArray:
        """Expected costs of a batch of ``(steps, m)`` tables, shape (b, steps, m) -> (b,).

        ``start`` (b, n, n) replaces ``S_0`` (to continue from a common prefix); the tables
        then cover the remaining steps only.
        """
        return self.prefix(tables, start)[1]

    def prefix(
        self, tables: FloatArray, start: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Second moments after a batch of (prefix) schedules and their accumulated costs.

        Parameters
        ----------
        tables : ndarray, shape (b, d, m)
            Schedules of ``d`` steps.
        start : ndarray, shape (b, n, n) or (n, n), optional
            Second moment at the first of these steps (default ``S_0``).

        Returns
        -------
        S : ndarray, shape (b, n, n)
            The second moment after the ``d`` steps.
        cost : ndarray, shape (b,)
            ``sum`` of the ``d`` expected stage costs.
        """
        P = np.asarray(tables, dtype=float)
        b = P.shape[0]
        S = np.broadcast_to(self.S0 if start is None else start, (b, self.n, self.n)).copy()
        A, B, K, Q, psi = self.A, self.B, self.K, self.Q, self.psi
        total = np.zeros(b)
        Kt, At, Bt = K.T, A.T, B.T
        diag = np.arange(self.m)
        for k in range(P.shape[1]):
            p = P[:, k, :]
            T = K @ S @ Kt
            total += np.sum(Q * S, axis=(1, 2)) + (p * T[:, diag, diag]) @ psi
            BPK = (B * p[:, None, :]) @ K
            AS = A @ S
            ASBPK = AS @ np.swapaxes(BPK, 1, 2)
            S = AS @ At - ASBPK - np.swapaxes(ASBPK, 1, 2) + B @ (self._second(p) * T) @ Bt
            S += self.Sw
            S = 0.5 * (S + np.swapaxes(S, 1, 2))
        return S, total

    def operators(self, p: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The one-step linear maps of a batch of constant means ``p`` (b, m).

        Returns ``L`` (b, n^2, n^2), the exact second-moment operator of
        :func:`dosctl.loop.moments.second_moment_operator` (row-major ``vec``), and ``w``
        (b, n^2) with ``E[l_k] = w . vec(S_k)``.
        """
        p = np.asarray(p, dtype=float)
        b, n = p.shape[0], self.n
        A, B, K = self.A, self.B, self.K
        BPK = (B * p[:, None, :]) @ K
        AA = np.kron(A, A)
        ABPK = np.einsum("ij,bkl->bikjl", A, BPK).reshape(b, n * n, n * n)
        BPKA = np.einsum("bij,kl->bikjl", BPK, A).reshape(b, n * n, n * n)
        BB = np.kron(B, B)
        KK = np.kron(K, K)
        Ev = self._second(p).reshape(b, -1)
        L = AA - ABPK - BPKA + (BB[None] * Ev[:, None, :]) @ KK
        Kq = np.einsum("ij,ik->ijk", K, K).reshape(self.m, n * n)  # rows vec(K_i' K_i)
        w = self.Q.reshape(-1)[None] + (p * self.psi) @ Kq
        return L, w

    def constant_costs(
        self, p: FloatArray, steps: int, start: FloatArray | None = None
    ) -> FloatArray:
        """Expected costs of ``steps`` steps at constant means ``p`` (b, m), from ``start``.

        The same numbers as :meth:`costs` on constant tables, through the one-step operator
        (faster for constant schedules).
        """
        p = np.asarray(p, dtype=float)
        b, n = p.shape[0], self.n
        L, w = self.operators(p)
        S = np.broadcast_to(self.S0 if start is None else start, (b, n, n))
        s = np.array(S.reshape(b, n * n))
        sw = self.Sw.reshape(-1)
        total = np.zeros(b)
        for _ in range(steps):
            total += np.einsum("bi,bi->b", w, s)
            s = np.einsum("bij,bj->bi", L, s) + sw
        return total

    def cost(self, table: FloatArray) -> float:
        """Expected cost of one ``(steps, m)`` table."""
        return float(self.costs(np.asarray(table, dtype=float)[None])[0])

    def reference_cost(self, table: FloatArray) -> float:
        """:func:`dosctl.expected_closed_loop_cost` of one table (the authoritative value)."""
        return expected_closed_loop_cost(
            self.design, self.protocol, table, x0=self.x0, x_cov=self.x_cov, steps=self.steps
        ).terminal_cost

    def value_and_gradient(self, z: FloatArray) -> tuple[float, FloatArray]:
        """Cost and its gradient in the monitor-shaped means ``z`` (steps, dim).

        ``dim = 1`` on a shared channel (the gradient is then with respect to the one mean
        of each step), ``m`` with independent channels.  The recursion and its adjoint run in
        ``vec`` form on the one-step maps of all steps (:meth:`operators`, built at once);
        the partial derivatives (module notes) are then evaluated for all steps together.
        """
        P = self.table(z)
        steps, n = P.shape[0], self.n
        A, B, K, psi = self.A, self.B, self.K, self.psi
        # the recursion in vec form (row-major): s_{k+1} = L_k s_k + vec(Sigma_W),
        # J = sum_k w_k . s_k; the one-step maps of all steps at once (:meth:`operators`)
        L, w = self.operators(P)
        sw = self.Sw.reshape(-1)
        s = np.empty((steps + 1, n * n))
        s[0] = self.S0.reshape(-1)
        for k in range(steps):
            s[k + 1] = L[k] @ s[k] + sw
        total = float(np.einsum("ki,ki->", w, s[:steps]))
        # adjoint: lam_k = w_k + L_k' lam_{k+1}, lam_T = 0 (lam_k = vec(Lambda_k))
        lam = np.zeros((steps + 1, n * n))
        for k in range(steps - 1, -1, -1):
            lam[k] = w[k] + lam[k + 1] @ L[k]
        S = s[:steps].reshape(steps, n, n)
        S = 0.5 * (S + np.swapaxes(S, 1, 2))
        Lam = lam[1:].reshape(steps, n, n)  # Lambda_{k+1}
        Lam = 0.5 * (Lam + np.swapaxes(Lam, 1, 2))
        T = np.einsum("ij,kjl,ml->kim", K, S, K)  # K S_k K'
        dT = np.einsum("kii->ki", T)
        G = np.einsum("ji,kjl,lm->kim", B, Lam, B)  # B' Lambda B
        H = G * T
        # diag(B' Lambda A S K')
        cross = np.einsum("ji,kjl,lo,kop,ip->ki", B, Lam, A, S, K)
        if self.shared:
            grad = (dT @ psi - 2.0 * cross.sum(axis=1) + H.sum(axis=(1, 2)))[:, None]
        else:
            dH = np.einsum("kii->ki", H)
            grad = psi * dT - 2.0 * cross + 2.0 * np.einsum("kij,kj->ki", H, P) - 2.0 * dH * P + dH
        return total, np.asarray(grad, dtype=float)
