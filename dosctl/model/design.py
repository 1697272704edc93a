r"""Horizon model and the operator's MPC design (Sections II-III of the paper).

The prediction model (label ``eq2``, matrices of the figure labelled ``big``) is

.. math:: \chi_k = \Phi X_k + \Gamma \nu_k \Upsilon_k + \Lambda \Xi_k ,

and the operator's law (label ``eq:Upsilon``) is :math:`\Upsilon^* = -G^{-1} F X_k` with
:math:`G_F = \Psi + \Delta^\Gamma \bar\nu` (TCP-like) or
:math:`G_G = \Psi + \Delta^\Gamma \bar\nu + (I \odot \Delta^\Gamma)(I - \bar\nu)` (UDP-like),
always built from the **nominal** delivery means :math:`\bar\nu = I_N \otimes M`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, TypeAlias

import numpy as np

from .._memory import check_memory
from .._validate import (
    FloatArray,
    as_int,
    as_matrix,
    as_vector,
    check_positive_diagonal,
    check_psd,
    ensure_instance,
)
from ..errors import DefinitenessError, DimensionError
from .channel import DeliverySpec
from .plant import NetworkedPlant, numerical_rank, reachability_error
from .protocols import Protocol, as_protocol

__all__ = ["AttackQuadratic", "MPCDesign", "parse_design_protocol", "prediction_matrices"]

#: An attack argument: None (nominal), a float, an (m,) array or an (N, m) schedule
#: (see :meth:`dosctl.Channel.table`).
AttackLike: TypeAlias = DeliverySpec


def prediction_matrices(
    A: FloatArray, B: FloatArray, horizon: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    r"""Return :math:`(\Phi, \Gamma, \Lambda)` of the figure labelled ``big``.

    ``Phi`` is (Nn x n) with blocks :math:`A^i` (i = 1..N); ``Gamma`` (Nn x Nm) and
    ``Lambda`` (Nn x Nn) are block lower triangular with blocks :math:`A^{i-j} B` and
    :math:`A^{i-j}`.

    Parameters
    ----------
    A : ndarray (n, n)
        Dynamics matrix.
    B : ndarray (n, m)
        Input matrix.
    horizon : int
        Prediction horizon N.
    """
    n, m = B.shape
    N = horizon
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    Phi = np.vstack(powers[1:])
    Gamma = np.zeros((N * n, N * m))
    Lam = np.zeros((N * n, N * n))
    for i in range(N):
        for j in range(i + 1):
            Gamma[i * n : (i + 1) * n, j * m : (j + 1) * m] = powers[i - j] @ B
            Lam[i * n : (i + 1) * n, j * n : (j + 1) * n] = powers[i - j]
    return Phi, Gamma, Lam


@dataclass(frozen=True)
class AttackQuadratic:
    r"""The paper's expected cost as a quadratic in the attack means.

    ``expected_cost(protocol, x, attack=a) == a @ H @ a + c @ a + const`` where ``a`` is the
    (N m,) vector of true delivery means, time-major (``a[k*m + i]`` is input ``i`` at step
    ``k``). Section VI: UDP-like :math:`H = (\Delta^\Gamma - I\odot\Delta^\Gamma)\circ U`,
    TCP-like :math:`H = \Delta^\Gamma \circ U`, with :math:`U = E[\Upsilon^*\Upsilon^{*\prime}]`.

    Attributes
    ----------
    H : ndarray (Nm, Nm)
        Symmetric quadratic part.
    c : ndarray (Nm,)
        Linear part.
    const : float
        The part of the expected cost that does not depend on the attack.
    """

    H: FloatArray
    c: FloatArray
    const: float

    def value(self, a: FloatArray) -> float:
        """Evaluate ``a' H a + c' a + const``."""
        return float(a @ self.H @ a + self.c @ a + self.const)


def _over_horizon(name: str, W: FloatArray, k: int, N: int) -> FloatArray:
    r"""A weight given per step (``k x k``, repeated ``N`` times) or for the whole horizon.

    Parameters
    ----------
    name : str
        The weight's name in the error message (``"Omega"`` or ``"Psi"``).
    W : ndarray
        The weight as given.
    k : int
        Size of one step's block (``n`` for ``Omega``, ``m`` for ``Psi``).
    N : int
        Horizon.

    Returns
    -------
    ndarray, shape (N k, N k)
        :math:`I_N \otimes W` for a per-step ``W``, else ``W`` itself.
    """
    if W.shape == (k, k):
        return np.kron(np.eye(N), W)
    if W.shape != (N * k, N * k):
        raise DimensionError(
            f"{name} has the wrong shape; expected {k}x{k} (per step) or "
            f"{N * k}x{N * k} (whole horizon), found {W.shape[0]}x{W.shape[1]}"
        )
    return W

class MPCDesign:
    r"""The operator's receding-horizon design over a :class:`NetworkedPlant`.

    Parameters
    ----------
    plant : NetworkedPlant
        Plant and nominal channel.
    horizon : int
        Prediction horizon N >= 1.
    Q : array_like, shape (n, n)
        Weight of the current state, symmetric positive definite (label ``eq4``).
    Omega : array_like, shape (n, n) or (Nn, Nn)
        Weight of predicted states: per step (repeated on the block diagonal) or whole;
        symmetric positive definite.
    Psi : array_like, shape (m, m) or (Nm, Nm)
        Input weight, diagonal with positive entries: per step or whole.

    Raises
    ------
    NonFiniteError, InputError, DimensionError, DefinitenessError, StructureError,
    ReachabilityError
        Checked in this order: finite entries; horizon >= 1; shapes; Q and Omega symmetric
        positive definite; Psi diagonal positive; reachability of (A, B); :math:`\Delta^\Gamma
        \succ 0`.

    Attributes
    ----------
    Phi, Gamma, Lambda : ndarray
        Prediction matrices (figure ``big``).
    Delta_Phi, Delta_Gamma, Delta_Lambda, F : ndarray
        :math:`\Phi'\Omega\Phi`, :math:`\Gamma'\Omega\Gamma`, :math:`\Lambda'\Omega\Lambda`,
        :math:`\Gamma'\Omega\Phi` (definitions after ``eq11``).
    Vbar : ndarray
        :math:`I_N \otimes M`, the operator's nominal delivery means.
    Sigma_Xi : ndarray
        :math:`I_N \otimes \Sigma_W`, covariance of the stacked noise :math:`\Xi_k`.
    """

    def __init__(self, plant: NetworkedPlant, horizon: int, Q: Any, Omega: Any, Psi: Any) -> None:
        ensure_instance("plant", plant, NetworkedPlant)
        n, m = plant.n, plant.m
        Qa = as_matrix("Q", Q)
        Om = as_matrix("Omega", Omega)
        Ps = as_matrix("Psi", Psi)
        N = as_int("horizon", horizon, minimum=1)
        # the design holds about six (Nn x Nn), six (Nm x Nm) and four (Nn x Nm) float arrays
        Nn, Nm = N * n, N * m
        check_memory(
            "horizon", horizon, 8.0 * (6 * Nn * Nn + 6 * Nm * Nm + 4 * Nn * Nm),
            f"the design's horizon matrices (N n = {Nn}, N m = {Nm})",
        )
        Qa = as_matrix("Q", Qa, (n, n))
        Om = _over_horizon("Omega", Om, n, N)
        Ps = _over_horizon("Psi", Ps, m, N)
        self.plant = plant
        self.horizon: int = N
        self.Q: FloatArray = check_psd("Q", Qa, strict=True)
        self.Omega: FloatArray = check_psd("Omega", Om, strict=True)
        self.Psi: FloatArray = check_positive_diagonal("Psi", Ps)
        if plant.reachability_rank != n:
            raise reachability_error(plant.A, plant.B)
        self.Phi, self.Gamma, self.Lambda = prediction_matrices(plant.A, plant.B, N)
        self.Delta_Phi: FloatArray = self.Phi.T @ self.Omega @ self.Phi
        self.Delta_Gamma: FloatArray = self.Gamma.T @ self.Omega @ self.Gamma
        self.Delta_Lambda: FloatArray = self.Lambda.T @ self.Omega @ self.Lambda
        self.F: FloatArray = self.Gamma.T @ self.Omega @ self.Phi
        # Delta_Gamma > 0 iff Gamma has full column rank iff rank B = m (Omega > 0; Gamma is
        # block lower triangular with B on its diagonal): decided on B with unit columns, so
        # the verdict does not depend on units; the eigenvalue reported is that of Delta_Gamma
        # scaled to unit diagonal (invariant under a change of input units)
        rank_B = numerical_rank(plant.B)
        if rank_B < m:
            dg = np.sqrt(np.diag(self.Delta_Gamma))
            unit = self.Delta_Gamma / np.outer(np.where(dg > 0, dg, 1.0), np.where(dg > 0, dg, 1.0))
            eig_min = max(0.0, float(np.linalg.eigvalsh(unit).min()))
            raise DefinitenessError(
                f"Delta_Gamma = Gamma' Omega Gamma must be positive definite (needs rank B = m = "
                f"{m}, found rank {rank_B}); smallest eigenvalue of Delta_Gamma scaled to unit "
                f"diagonal {eig_min:.6g}"
            )
        self.Vbar: FloatArray = np.kron(np.eye(N), plant.channel.M)
        self.Sigma_Xi: FloatArray = np.kron(np.eye(N), plant.noise_cov)
        self._law: dict[Protocol, FloatArray] = {}

    # ------------------------------------------------------------------ operator side
    @cached_property
    def Delta_Gamma_diag(self) -> FloatArray:
        r""":math:`I \odot \Delta^\Gamma` as a matrix."""
        return np.diag(np.diag(self.Delta_Gamma))

    def gain(self, protocol: Protocol | str) -> FloatArray:
        r"""Operator gain :math:`G_F` (TCP-like) or :math:`G_G` (UDP-like), (Nm x Nm).

        Label ``eq:Upsilon``; always with the nominal :math:`\bar\nu`.
        """
        return self._gain(as_protocol(protocol))

    def _gain(self, p: Protocol) -> FloatArray:
        G = self.Psi + self.Delta_Gamma @ self.Vbar
        if p is Protocol.UDP:
            G = G + self.Delta_Gamma_diag @ (np.eye(self.Vbar.shape[0]) - self.Vbar)
        return G

    def law_matrix(self, protocol: Protocol | str) -> FloatArray:
        r""":math:`L = G^{-1} F` (Nm x n), so that :math:`\Upsilon^* = -L X_k` (``eq:Upsilon``)."""
        return self._law_matrix(as_protocol(protocol))

    def _law_matrix(self, p: Protocol) -> FloatArray:
        if p not in self._law:
            self._law[p] = np.linalg.solve(self._gain(p), self.F)
        return self._law[p]

    def control_law(self, protocol: Protocol | str, x: Any) -> FloatArray:
        r"""Operator's inputs :math:`\Upsilon^* = -G^{-1} F x` (Nm,), label ``eq:Upsilon``."""
        L = self.law_matrix(protocol)
        return -L @ as_vector("x", x, self.plant.n)

    def feedback_gain(self, protocol: Protocol | str) -> FloatArray:
        r"""Receding-horizon gain K (m x n): the applied input is ``u_k = -K x_k``.

        K is the first m rows of :math:`G^{-1}F`: the first block of :math:`\Upsilon^*`.
        """
        return self.law_matrix(protocol)[: self.plant.m].copy()

    def _feedback_gain(self, p: Protocol) -> FloatArray:
        return self._law_matrix(p)[: self.plant.m].copy()

    # ------------------------------------------------------------------ attack side
    def attack_means(self, attack: AttackLike = None) -> FloatArray:
        """Return the true delivery means over the horizon as an (N, m) array.

        Resolved by the plant's channel (:meth:`dosctl.Channel.table` with ``steps = N``).

        Parameters
        ----------
        attack : None, float, array_like (m,) or (N, m)
            ``None``: nominal means; a float: the same mean on every channel and step; an (m,)
            array: per channel, constant over the horizon; an (N, m) schedule. A flat (N m,)
            vector is read time-major; on a shared channel an (N,) vector is one mean per step.
        """
        return self.plant.channel.table(attack, self.horizon, name="attack")

    def state_moment(self, x: Any = None) -> FloatArray:
        r""":math:`E[X X^\top]`: ``x x'`` for a state, the plant's second moment for ``None``.

        Parameters
        ----------
        x : array_like (n,) or None
            State; ``None`` takes the plant's initial-state distribution.
        """
        if x is None:
            return self.plant.second_moment
        xv = as_vector("x", x, self.plant.n)
        return np.outer(xv, xv)

    def law_moment(self, protocol: Protocol | str, x: Any = None) -> FloatArray:
        r""":math:`U = E[\Upsilon^*\Upsilon^{*\top}] = L\,E[XX^\top]L^\top`, ``L = G^{-1}F``.

        Label ``eq:Upsilon``.

        Parameters
        ----------
        protocol : Protocol or str
            ``"tcp"`` or ``"udp"``.
        x : array_like (n,) or None
            State; ``None`` takes the expectation over the initial-state distribution.
        """
        L = self.law_matrix(protocol)
        return L @ self.state_moment(x) @ L.T

    def _law_moment(self, p: Protocol, x: Any) -> FloatArray:
        L = self._law_matrix(p)
        return L @ self.state_moment(x) @ L.T

    def _moments(self, protocol: Protocol, x: Any) -> tuple[FloatArray, FloatArray, float]:
        """Return (U, e, const): U = E[Y Y'], e_i = E[Y_i (F x)_i], const of the cost."""
        # every horizon-cost formula (labels eq11, eq:basic, eq:31) takes the deliveries of
        # the horizon's steps to be independent
        self.plant.channel.require_iid("the horizon cost (labels eq11, eq:basic, eq:31)")
        S = self.state_moment(x)
        L = self._law_matrix(protocol)
        U = L @ S @ L.T
        e = -np.einsum("ij,ij->i", L @ S, self.F)
        const = float(np.trace((self.Q + self.Delta_Phi) @ S)) + float(
            np.trace(self.Delta_Lambda @ self.Sigma_Xi)
        )
        return U, e, const

    def attack_quadratic(self, protocol: Protocol | str, x: Any = None) -> AttackQuadratic:
        """The paper's expected cost as a quadratic in the attack means (Section VI).

        See :class:`AttackQuadratic`. UDP-like from labels ``eq11``/``eq:basic``, TCP-like from
        label ``eq:31``. ``x=None`` takes the expectation over the initial-state distribution.
        """
        return self._attack_quadratic(as_protocol(protocol), x)

    def _attack_quadratic(self, p: Protocol, x: Any) -> AttackQuadratic:
        U, e, const = self._moments(p, x)
        DG = self.Delta_Gamma
        dU = np.diag(U)
        psi = np.diag(self.Psi)
        if p is Protocol.UDP:
            H = (DG - np.diag(np.diag(DG))) * U
            c = 2.0 * e + dU * (psi + np.diag(DG))
        else:
            H = DG * U
            c = 2.0 * e + dU * psi
        return AttackQuadratic(H=0.5 * (H + H.T), c=c, const=const)

    def expected_cost(
        self, protocol: Protocol | str, x: Any = None, attack: AttackLike = None
    ) -> float:
        r"""The paper's expected horizon cost :math:`J_A` under the operator's nominal law.

        UDP-like: labels ``eq11`` with ``eq:basic``; TCP-like: label ``eq:31``; both include
        :math:`\mathrm{tr}(\Delta^\Lambda \Sigma_\Xi)`.

        For UDP-like with independent channels this is the exact expectation over Bernoulli
        deliveries. The TCP-like expression is the paper's **model**: it drops the variance term
        :math:`(I\odot\Delta^\Gamma)\bar\nu^\alpha(I-\bar\nu^\alpha)`; and on a shared channel
        the paper's :math:`I\odot\Delta^\Gamma` ignores the correlation of inputs gated by one
        draw (:meth:`dosctl.Channel.second_moment`). Use :meth:`exact_expected_cost` for the
        true expectation.

        Parameters
        ----------
        protocol : Protocol or str
            ``"tcp"`` or ``"udp"``.
        x : array_like (n,) or None
            Current state; ``None`` takes the expectation over the plant's initial-state
            distribution.
        attack : None, float, (m,) or (N, m)
            True delivery means, see :meth:`attack_means`.
        """
        return self.attack_quadratic(protocol, x).value(self.attack_means(attack).ravel())

    def _expected_cost(self, p: Protocol, x: Any, attack: AttackLike = None) -> float:
        return self._attack_quadratic(p, x).value(self.attack_means(attack).ravel())

    def exact_expected_cost(
        self, protocol: Protocol | str, x: Any = None, attack: AttackLike = None
    ) -> float:
        r"""Exact expectation of the horizon cost (label ``eq4``) over Bernoulli deliveries.

        :math:`\Upsilon^*` is held fixed at the operator's nominal law; deliveries follow the
        plant's channel model (shared: one draw per step gates all inputs; independent: one draw
        per input and step) with the true means ``attack``. Equals :meth:`expected_cost` for
        UDP-like with independent channels; differs for TCP-like (the paper's model drops a
        variance term) and for a shared channel (block-diagonal second moment of the
        deliveries, :meth:`dosctl.Channel.second_moment`).
        """
        p = as_protocol(protocol)
        channel = self.plant.channel
        a = self.attack_means(attack).ravel()
        U, e, const = self._moments(p, x)
        quad = float(np.sum(self.Delta_Gamma * U * channel.second_moment(a)))
        lin = float(2.0 * e @ a + (np.diag(U) * np.diag(self.Psi)) @ a)
        return const + lin + quad

    def __repr__(self) -> str:
        return f"MPCDesign(horizon={self.horizon}, plant={self.plant!r})"


def parse_design_protocol(design: Any, protocol: Protocol | str) -> tuple[MPCDesign, Protocol]:
    """Parse the two leading arguments of an analysis once, at its entrance.

    Parameters
    ----------
    design : MPCDesign
        Checked to be an :class:`MPCDesign` (:class:`~dosctl.InputError` naming ``design``).
    protocol : Protocol or str
        Parsed by :func:`dosctl.model.protocols.as_protocol` (:class:`~dosctl.ProtocolError`).

    Returns
    -------
    (MPCDesign, Protocol)
        The parsed pair; private helpers take these types and do not re-check them.
    """
    return ensure_instance("design", design, MPCDesign), as_protocol(protocol)
