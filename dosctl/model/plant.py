"""The plant with a lossy actuation channel, eq. (eq1) of the paper."""

from __future__ import annotations

from typing import Any

import control
import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray, as_matrix, as_vector, check_psd
from ..errors import ContinuousTimeError, DimensionError, InputError, ReachabilityError
from .channel import Channel, ChannelLike

__all__ = [
    "NetworkedPlant",
    "reachability_rank",
    "reachable_subsystem",
    "unreachable_modes",
]

#: Relative tolerance of the rank decisions (singular values against the largest, after the
#: matrix is brought to unit scale: see :func:`numerical_rank`).
_RANK_RTOL = 1e-10


def _unit_columns(M: FloatArray) -> FloatArray:
    """``M`` with every nonzero column scaled to unit Euclidean norm (zero columns kept)."""
    norms = np.linalg.norm(M, axis=0)
    return M / np.where(norms > 0.0, norms, 1.0)


def numerical_rank(M: FloatArray) -> int:
    """Rank of ``M`` decided independently of the units of its columns.

    The columns are scaled to unit norm (a diagonal change of units does not change the rank)
    and a singular value counts when it exceeds ``_RANK_RTOL * max(M.shape)`` times the
    largest, so ``M`` and ``M @ diag(d)`` (``d > 0``) get the same verdict.

    Parameters
    ----------
    M : ndarray (r, c)
        The matrix.

    Returns
    -------
    int
        The numerical rank.
    """
    s = np.linalg.svd(_unit_columns(np.asarray(M, dtype=float)), compute_uv=False)
    if s.size == 0 or s[0] == 0.0:
        return 0
    return int(np.sum(s > _RANK_RTOL * max(M.shape) * s[0]))


def _balanced(A: FloatArray, B: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(T^-1 A T, T^-1 B, T)`` with ``T`` the diagonal scaling of ``A``'s balancing.

    A diagonal change of state units is undone by the balancing (LAPACK ``gebal``, no
    permutation), so the reachability decisions below do not depend on the state's units.
    """
    from scipy.linalg import matrix_balance

    _, T = matrix_balance(A, permute=False, separate=False)
    d = np.diag(T)
    return A * (d[None, :] / d[:, None]), B / d[:, None], T


def _reachable_basis(A: FloatArray, B: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Orthonormal bases ``(R, U)`` of the reachable subspace and its complement.

    The rank is decided on the balanced pair with unit columns (:func:`numerical_rank`), so
    it does not depend on the units of the states or the inputs; the bases are of the
    original coordinates.
    """
    n = A.shape[0]
    Ab, Bb, T = _balanced(A, B)
    C = _unit_columns(np.asarray(control.ctrb(Ab, _unit_columns(Bb)), dtype=float))
    Uf, s, _ = np.linalg.svd(C)
    r = 0 if s.size == 0 or s[0] == 0.0 else int(np.sum(s > _RANK_RTOL * max(C.shape) * s[0]))
    if r == n:
        return np.eye(n), np.zeros((n, 0))
    # the reachable subspace in original coordinates is T (range of C): orthonormalise it
    Q, _ = np.linalg.qr(np.hstack([T @ Uf[:, :r], np.eye(n)]))
    return Q[:, :r], Q[:, r:]


def reachability_rank(A: FloatArray, B: FloatArray) -> int:
    """Rank of the reachability matrix ``[B, AB, ..., A^{n-1} B]`` (``control.ctrb``).

    Decided on the balanced pair with unit input columns (:func:`numerical_rank`): the same
    physical plant in other units of its states or inputs gets the same rank.

    Parameters
    ----------
    A : ndarray (n, n)
        Dynamics matrix.
    B : ndarray (n, m)
        Input matrix.
    """
    R, _ = _reachable_basis(np.asarray(A, dtype=float), np.asarray(B, dtype=float))
    return int(R.shape[1])


def unreachable_modes(A: FloatArray, B: FloatArray) -> NDArray[np.complexfloating[Any, Any]]:
    r"""Eigenvalues of ``A`` on the unreachable part of the state space (Kalman decomposition).

    With ``T = [R, U]`` orthonormal, ``R`` spanning the reachable subspace (range of
    ``[B, AB, ..., A^{n-1}B]``), :math:`T^\top A T` is block upper triangular and the
    unreachable modes are the eigenvalues of :math:`U^\top A U`.

    Parameters
    ----------
    A : ndarray (n, n)
        Dynamics matrix.
    B : ndarray (n, m)
        Input matrix.

    Returns
    -------
    ndarray of complex, shape (n - rank,)
        Empty when (A, B) is reachable.
    """
    A = np.asarray(A, dtype=float)
    _, U = _reachable_basis(A, np.asarray(B, dtype=float))
    if U.shape[1] == 0:
        return np.zeros(0, dtype=complex)
    return np.asarray(np.linalg.eigvals(U.T @ A @ U), dtype=complex)


def reachable_subsystem(sys: control.StateSpace) -> control.StateSpace:
    r"""The reachable part of ``sys`` (Kalman reachability decomposition).

    With ``R`` an orthonormal basis of the reachable subspace, returns
    ``(R' A R, R' B, C R, D)`` with the same ``dt``: it is reachable, its eigenvalues are the
    reachable modes of ``A``, and its transfer function from ``u`` equals that of ``sys``
    (the unreachable part does not respond to ``u``). Use it when
    :class:`~dosctl.MPCDesign` refuses a plant with a :class:`~dosctl.ReachabilityError`
    whose unreachable modes are stable (they then only decay from the initial state).

    Parameters
    ----------
    sys : control.StateSpace
        State-space system (discrete or continuous time).

    Returns
    -------
    control.StateSpace
        The reduced system (``sys`` itself, unchanged, when it is already reachable).
    """
    if not isinstance(sys, control.StateSpace):
        raise InputError(
            f"sys must be a control.StateSpace; found {type(sys).__name__}"
            " (build one with control.ss(A, B, C, D, dt))"
        )
    A = as_matrix("sys.A", sys.A)
    B = as_matrix("sys.B", sys.B)
    R, U = _reachable_basis(A, B)
    if U.shape[1] == 0:
        return sys
    C = np.asarray(sys.C, dtype=float)
    D = np.asarray(sys.D, dtype=float)
    return control.ss(R.T @ A @ R, R.T @ B, C @ R, D, sys.dt)


def reachability_error(A: FloatArray, B: FloatArray) -> ReachabilityError:
    """The :class:`ReachabilityError` for an unreachable (A, B): rank, modes, how to proceed."""
    n = A.shape[0]
    rank = reachability_rank(A, B)
    modes = unreachable_modes(A, B)
    parts = []
    for lam in modes:
        mag = abs(complex(lam))
        txt = f"{lam.real:.6g}" if abs(lam.imag) < 1e-12 else f"{complex(lam):.6g}"
        parts.append(f"{txt} (|lambda| = {mag:.4g}, {'stable' if mag < 1.0 else 'NOT stable'})")
    all_stable = bool(np.all(np.abs(modes) < 1.0))
    advice = (
        "all unreachable modes are stable (stabilisable): reduce to the reachable subsystem "
        "with dosctl.reachable_subsystem(sys) and analyse that"
        if all_stable
        else "an unreachable mode is not stable, so no input can stabilise it (not "
        "stabilisable): change B or A; dosctl.reachable_subsystem(sys) gives the reachable "
        "part if you want to analyse it alone"
    )
    return ReachabilityError(
        f"(A, B) must be reachable; rank of [B, AB, ..., A^{n - 1}B] is {rank}, expected "
        f"n = {n}; unreachable modes (eigenvalues of A on the unreachable part): "
        f"{', '.join(parts)}; {advice}"
    )


class NetworkedPlant:
    r"""Discrete-time plant whose inputs pass through a lossy channel, eq. (eq1).

    .. math:: X_{k+1} = A X_k + B V_k U_k + W_k,

    with :math:`V_k = 1` meaning the packet is **delivered**.

    Parameters
    ----------
    sys : control.StateSpace
        Discrete-time state-space system (``dt`` True or > 0); only ``A`` and ``B`` are used.
    delivery : Channel, float or sequence of float
        The actuation channel and its nominal delivery probabilities, in [0, 1]. A
        :class:`~dosctl.Channel` states the model explicitly. As a convenience a float is
        ``Channel.shared(p)``: **one shared channel**, one Bernoulli draw per step gates all
        ``m`` inputs; a length-``m`` sequence is ``Channel.independent(p)``: **independent
        channels**, one draw per input and step. The model picked is :attr:`channel` and is
        shown by ``repr``.
    noise_cov : array_like, shape (n, n)
        Process-noise covariance :math:`\Sigma_W`, symmetric positive semidefinite.
    x_mean : array_like, shape (n,), optional
        Mean of the initial state :math:`\bar X` used for expectations over :math:`X_k`
        (default zero).
    x_cov : array_like, shape (n, n), optional
        Covariance :math:`\Sigma_X` of the initial state (default zero: a known state).

    Raises
    ------
    ContinuousTimeError, NonFiniteError, DimensionError, ProbabilityError, DefinitenessError
        Checked in this order.

    Attributes
    ----------
    channel : Channel
        The channel model, bound to ``m`` inputs.
    """

    def __init__(
        self,
        sys: control.StateSpace,
        delivery: ChannelLike,
        noise_cov: Any,
        *,
        x_mean: Any = None,
        x_cov: Any = None,
    ) -> None:
        if not isinstance(sys, control.StateSpace):
            raise InputError(
                f"sys must be a control.StateSpace; found {type(sys).__name__}"
                " (build one with control.ss(A, B, C, D, dt))"
            )
        if not control.isdtime(sys, strict=True):
            raise ContinuousTimeError(
                f"sys must be discrete time (dt True or > 0); found dt = {sys.dt!r}"
            )
        self.sys = sys
        self.dt: float = 1.0 if sys.dt is True else float(sys.dt)
        A = as_matrix("sys.A", sys.A)
        B = as_matrix("sys.B", sys.B)
        n, m = B.shape
        A = as_matrix("sys.A", A, (n, n))
        Sw = as_matrix("noise_cov", noise_cov)
        xm = np.zeros(n) if x_mean is None else as_vector("x_mean", x_mean)
        xc = np.zeros((n, n)) if x_cov is None else as_matrix("x_cov", x_cov)
        channel = Channel.coerce(delivery, name="delivery")
        if not channel.is_shared and channel.dim != m:
            raise DimensionError(
                f"delivery must have one entry per input (independent channels); "
                f"expected length {m}, found {channel.dim}"
            )
        channel = channel.bind(m)
        Sw = as_matrix("noise_cov", Sw, (n, n))
        xm = as_vector("x_mean", xm, n)
        xc = as_matrix("x_cov", xc, (n, n))
        self.A: FloatArray = A
        self.B: FloatArray = B
        self.n: int = n
        self.m: int = m
        self.channel: Channel = channel
        self.noise_cov: FloatArray = check_psd("noise_cov", Sw, strict=False)
        self.x_mean: FloatArray = xm
        self.x_cov: FloatArray = check_psd("x_cov", xc, strict=False)

    def __reduce__(self) -> tuple[Any, ...]:
        # python-control's StateSpace holds a lambda and does not pickle; a plant travels to
        # worker processes (``dosctl reproduce --workers``) as its matrices and labels
        s = self.sys
        labels = (list(s.input_labels), list(s.output_labels), list(s.state_labels), s.name)
        return (_make_plant, (s.A, s.B, s.C, s.D, s.dt, labels, self.channel, self.noise_cov,
                              self.x_mean, self.x_cov))

    @property
    def shared_channel(self) -> bool:
        """Whether the plant has one shared channel (``channel.is_shared``)."""
        return self.channel.is_shared

    @property
    def delivery(self) -> FloatArray:
        """Nominal delivery mean of each input, shape (m,) (``channel.nominal``)."""
        return self.channel.nominal

    @property
    def M(self) -> FloatArray:
        """Diagonal matrix of nominal delivery probabilities (m x m), the paper's M."""
        return self.channel.M

    @property
    def channel_delivery(self) -> float | FloatArray:
        """Nominal delivery as the model has it: a float (shared channel) or an (m,) array."""
        return float(self.channel.mean[0]) if self.shared_channel else self.channel.nominal

    @property
    def reachability_rank(self) -> int:
        """Rank of ``[B, AB, ..., A^{n-1} B]``; the pair is reachable iff it equals ``n``."""
        return reachability_rank(self.A, self.B)

    @property
    def is_reachable(self) -> bool:
        """Whether (A, B) is reachable."""
        return self.reachability_rank == self.n

    @property
    def unreachable_modes(self) -> NDArray[np.complexfloating[Any, Any]]:
        """Eigenvalues of ``A`` on the unreachable part (empty when reachable)."""
        return unreachable_modes(self.A, self.B)

    @property
    def second_moment(self) -> FloatArray:
        """E[X X'] = x_mean x_mean' + x_cov of the initial-state distribution."""
        return np.outer(self.x_mean, self.x_mean) + self.x_cov

    def with_delivery(self, delivery: Any) -> NetworkedPlant:
        """Return a copy with other nominal delivery means and the **same** channel model.

        Parameters
        ----------
        delivery : float or sequence of float
            On a shared channel: one float (a sequence is an error: use :meth:`with_channel`
            to change the model). On independent channels: a length-``m`` sequence, or a
            float, which gives every input that mean (the channels stay independent).

        Raises
        ------
        InputError
            A sequence on a shared-channel plant, or a :class:`~dosctl.Channel` (use
            :meth:`with_channel`).
        """
        if isinstance(delivery, Channel):
            raise InputError(
                "delivery must be a float or a sequence of floats here; found a dosctl.Channel "
                "(use with_channel to change the channel model)"
            )
        if self.shared_channel:
            if np.ndim(delivery) != 0:
                raise InputError(
                    "delivery must be one float on a shared-channel plant (with_delivery keeps "
                    f"the channel model, {self.channel!r}); found shape {np.shape(delivery)} "
                    "(use with_channel(Channel.independent(...)) to switch to independent "
                    "channels)"
                )
            channel = Channel.shared(delivery, inputs=self.m)
        else:
            d = delivery
            if np.ndim(delivery) == 0 and not isinstance(delivery, str):
                ch = Channel.shared(delivery)  # validates the float
                d = np.full(self.m, float(ch.mean[0]))
            channel = Channel.independent(d)
        return self.with_channel(channel)

    def with_channel(self, channel: Channel) -> NetworkedPlant:
        """Return a copy of this plant with another channel (the model may change).

        Parameters
        ----------
        channel : Channel
            ``Channel.shared(p)`` or ``Channel.independent([...])`` for the ``m`` inputs.
        """
        if not isinstance(channel, Channel):
            raise InputError(
                f"channel must be a dosctl.Channel (Channel.shared(p) or "
                f"Channel.independent([...])); found {type(channel).__name__}"
            )
        return NetworkedPlant(
            self.sys, channel, self.noise_cov, x_mean=self.x_mean, x_cov=self.x_cov
        )

    def __repr__(self) -> str:
        return f"NetworkedPlant(n={self.n}, m={self.m}, channel={self.channel!r})"


def _make_plant(
    A: Any, B: Any, C: Any, D: Any, dt: Any, labels: tuple[list[str], list[str], list[str], str],
    channel: Channel, noise_cov: Any, x_mean: Any, x_cov: Any,
) -> NetworkedPlant:
    """Unpickle a :class:`NetworkedPlant` (its system rebuilt from matrices and labels)."""
    inputs, outputs, states, name = labels
    sys = control.ss(A, B, C, D, dt, inputs=inputs, outputs=outputs, states=states, name=name)
    return NetworkedPlant(sys, channel, noise_cov, x_mean=x_mean, x_cov=x_cov)
