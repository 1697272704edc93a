"""The plant with a lossy actuation channel, eq. (eq1) of the paper."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import control
import numpy as np

from ._validate import (
    FloatArray,
    as_float_array,
    as_matrix,
    as_vector,
    check_probabilities,
    check_psd,
)
from .errors import ContinuousTimeError, DimensionError, InputError

__all__ = ["NetworkedPlant", "reachability_rank"]


def reachability_rank(A: FloatArray, B: FloatArray) -> int:
    """Rank of the reachability matrix ``[B, AB, ..., A^{n-1} B]`` (``control.ctrb``).

    Parameters
    ----------
    A : ndarray (n, n)
        Dynamics matrix.
    B : ndarray (n, m)
        Input matrix.
    """
    return int(np.linalg.matrix_rank(np.asarray(control.ctrb(A, B))))


class NetworkedPlant:
    r"""Discrete-time plant whose inputs pass through a lossy channel, eq. (eq1).

    .. math:: X_{k+1} = A X_k + B V_k U_k + W_k,

    with :math:`V_k = 1` meaning the packet is **delivered** (NOTES, convention 1).

    Parameters
    ----------
    sys : control.StateSpace
        Discrete-time state-space system (``dt`` True or > 0); only ``A`` and ``B`` are used.
    delivery : float or sequence of float
        Delivery probability, in [0, 1]. A float is one shared channel: one Bernoulli draw
        per step gates all ``m`` inputs. A length-``m`` sequence gives independent channels,
        one draw per input and step.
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
    """

    def __init__(
        self,
        sys: control.StateSpace,
        delivery: float | Sequence[float] | FloatArray,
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
        d = as_float_array("delivery", delivery)
        Sw = as_matrix("noise_cov", noise_cov)
        xm = np.zeros(n) if x_mean is None else as_float_array("x_mean", x_mean)
        xc = np.zeros((n, n)) if x_cov is None else as_matrix("x_cov", x_cov)
        # shapes
        if d.ndim > 1:
            raise DimensionError(
                f"delivery must be a float or a length-{m} sequence; found shape {d.shape}"
            )
        if d.ndim == 1 and d.shape[0] != m:
            raise DimensionError(
                f"delivery must have one entry per input (independent channels); "
                f"expected length {m}, found {d.shape[0]}"
            )
        Sw = as_matrix("noise_cov", Sw, (n, n))
        xm = as_vector("x_mean", xm, n)
        xc = as_matrix("x_cov", xc, (n, n))
        check_probabilities("delivery", d)
        self.A: FloatArray = A
        self.B: FloatArray = B
        self.n: int = n
        self.m: int = m
        self.shared_channel: bool = d.ndim == 0
        self.delivery: FloatArray = np.full(m, float(d)) if d.ndim == 0 else d.copy()
        self.noise_cov: FloatArray = check_psd("noise_cov", Sw, strict=False)
        self.x_mean: FloatArray = xm
        self.x_cov: FloatArray = check_psd("x_cov", xc, strict=False)

    @property
    def M(self) -> FloatArray:
        """Diagonal matrix of nominal delivery probabilities (m x m), the paper's M."""
        return np.diag(self.delivery)

    @property
    def channel_delivery(self) -> float | FloatArray:
        """Nominal delivery as given: a float (shared channel) or an (m,) array."""
        return float(self.delivery[0]) if self.shared_channel else self.delivery.copy()

    @property
    def reachability_rank(self) -> int:
        """Rank of ``[B, AB, ..., A^{n-1} B]``; the pair is reachable iff it equals ``n``."""
        return reachability_rank(self.A, self.B)

    @property
    def is_reachable(self) -> bool:
        """Whether (A, B) is reachable."""
        return self.reachability_rank == self.n

    @property
    def second_moment(self) -> FloatArray:
        """E[X X'] = x_mean x_mean' + x_cov of the initial-state distribution."""
        return np.outer(self.x_mean, self.x_mean) + self.x_cov

    def with_delivery(self, delivery: float | Sequence[float] | FloatArray) -> NetworkedPlant:
        """Return a copy of this plant with another nominal delivery (and channel model)."""
        return NetworkedPlant(
            self.sys, delivery, self.noise_cov, x_mean=self.x_mean, x_cov=self.x_cov
        )

    def __repr__(self) -> str:
        chan = (
            f"shared channel, delivery {self.delivery[0]:g}"
            if self.shared_channel
            else f"independent channels, delivery {np.array2string(self.delivery)}"
        )
        return f"NetworkedPlant(n={self.n}, m={self.m}, {chan})"
