r"""The one random-plant generator of dosctl: seeded draws of ``(A, B)``, plants and designs.

Every draw comes from a :class:`numpy.random.Generator` passed in, in a fixed, documented
order, so a seed reproduces a plant exactly. :func:`draw_system` is the core (one draw of
``A`` and ``B``); :func:`reachable_system` redraws it until the gates of Section II hold
(``(A, B)`` reachable and ``rank B = m``, so that :math:`\Delta^\Gamma > 0`);
:func:`draw_plant` and :func:`draw_design` add a channel, noise, a state and the weights. The
random-plant study (:func:`dosctl.studies.random_plant`), the test suite, the search behind
the paper fixtures (:func:`dosctl.paper.fixtures.search_system`) and notebook 04 all draw
through these functions.
"""

from __future__ import annotations

import control
import numpy as np

from .._validate import FloatArray
from ..errors import InputError
from .design import MPCDesign
from .plant import NetworkedPlant

__all__ = ["draw_design", "draw_plant", "draw_system", "is_gated", "reachable_system"]


def draw_system(
    rng: np.random.Generator,
    n: int,
    m: int,
    *,
    scale: float = 1.0,
    spectral_radius: tuple[float, float] | None = None,
    decimals: int | None = None,
) -> tuple[FloatArray, FloatArray]:
    """One draw of ``A`` (``n x n``) and ``B`` (``n x m``), in this order.

    ``A`` is standard normal, then either multiplied by ``scale`` or (with
    ``spectral_radius = (lo, hi)``) rescaled to a spectral radius drawn uniformly from
    ``[lo, hi]`` (that draw comes right after ``A``); ``B`` is standard normal. With
    ``decimals`` both are rounded.

    Parameters
    ----------
    rng : numpy.random.Generator
        The generator drawn from.
    n, m : int
        State and input dimensions.
    scale : float, optional
        Factor of ``A`` when ``spectral_radius`` is not given (default 1).
    spectral_radius : (float, float), optional
        Range of the spectral radius of ``A``.
    decimals : int, optional
        Round ``A`` and ``B`` to this many decimals.

    Returns
    -------
    A, B : ndarray
    """
    A = rng.normal(size=(n, n))
    if spectral_radius is not None:
        rho = float(np.max(np.abs(np.linalg.eigvals(A))))
        target = float(rng.uniform(*spectral_radius))
        A = A * (target / rho) if rho > 0 else A
    else:
        A = A * scale
    B = rng.normal(size=(n, m))
    if decimals is not None:
        A, B = np.round(A, decimals), np.round(B, decimals)
    return A, B


def is_gated(A: FloatArray, B: FloatArray) -> bool:
    """``(A, B)`` is reachable and ``B`` has full column rank."""
    n, m = B.shape
    reach = np.linalg.matrix_rank(np.asarray(control.ctrb(A, B)))
    return bool(reach == n and np.linalg.matrix_rank(B) == m)


def reachable_system(
    rng: np.random.Generator,
    n: int,
    m: int,
    *,
    max_draws: int | None = None,
    scale: float = 1.0,
    spectral_radius: tuple[float, float] | None = None,
    decimals: int | None = None,
) -> tuple[FloatArray, FloatArray, int]:
    """:func:`draw_system` repeated until ``(A, B)`` is reachable and ``rank B = m``.

    Parameters
    ----------
    rng : numpy.random.Generator
        The generator drawn from.
    n, m : int
        State and input dimensions (``m <= n``).
    max_draws : int, optional
        Give up after this many draws (default: never).
    scale, spectral_radius, decimals
        As for :func:`draw_system`.

    Returns
    -------
    A, B : ndarray
        The first draw that passes both gates.
    draws : int
        The number of draws made.

    Raises
    ------
    InputError
        If ``max_draws`` draws all fail a gate.
    """
    draws = 0
    while True:
        draws += 1
        A, B = draw_system(
            rng, n, m, scale=scale, spectral_radius=spectral_radius, decimals=decimals
        )
        if is_gated(A, B):
            return A, B, draws
        if max_draws is not None and draws >= max_draws:
            raise InputError(f"no reachable (A, B) with rank B = m in {max_draws} draws")


def draw_plant(
    rng: np.random.Generator,
    n: int = 2,
    m: int = 2,
    *,
    shared: bool = False,
    x_cov: bool = False,
) -> NetworkedPlant:
    """A random reachable plant with ``rank B = m``.

    Draws, in this order: ``(A, B)`` by :func:`reachable_system` with ``A`` scaled by 0.7;
    the delivery ``U(0.2, 0.95)`` (one value for a shared channel, ``m`` for independent
    channels); a noise factor ``W`` (normal, times 0.2; ``Sigma_W = W W'``); with ``x_cov`` a
    factor ``C`` (normal, times 0.3; ``x_cov = C C'``); the mean state (normal).

    Parameters
    ----------
    rng : numpy.random.Generator
        The generator drawn from.
    n, m : int, optional
        State and input dimensions (default 2, 2).
    shared : bool, optional
        One shared channel (one draw per step gates all inputs) or independent channels.
    x_cov : bool, optional
        Draw a covariance of the initial state.

    Returns
    -------
    NetworkedPlant
    """
    A, B, _ = reachable_system(rng, n, m, scale=0.7)
    sys = control.ss(A, B, np.eye(n), np.zeros((n, m)), True)
    delivery = float(rng.uniform(0.2, 0.95)) if shared else rng.uniform(0.2, 0.95, size=m)
    W = rng.normal(size=(n, n)) * 0.2
    cov = None
    if x_cov:
        C = rng.normal(size=(n, n)) * 0.3
        cov = C @ C.T
    return NetworkedPlant(sys, delivery, W @ W.T, x_mean=rng.normal(size=n), x_cov=cov)


def draw_design(
    rng: np.random.Generator,
    n: int = 2,
    m: int = 2,
    N: int = 3,
    *,
    shared: bool = False,
    x_cov: bool = False,
) -> MPCDesign:
    """A random design over :func:`draw_plant`, with random SPD ``Q``, ``Omega`` and ``Psi``.

    Draws, after the plant: factors ``Cq``, ``Co`` (normal; ``Q = Cq Cq' + I/2``,
    ``Omega = Co Co' + I/2`` per step) and the diagonal of ``Psi`` (``U(0.2, 2)``).

    Parameters
    ----------
    rng : numpy.random.Generator
        The generator drawn from.
    n, m : int, optional
        State and input dimensions (default 2, 2).
    N : int, optional
        Horizon (default 3).
    shared, x_cov : bool, optional
        As for :func:`draw_plant`.

    Returns
    -------
    MPCDesign
    """
    plant = draw_plant(rng, n, m, shared=shared, x_cov=x_cov)
    Cq = rng.normal(size=(n, n))
    Co = rng.normal(size=(n, n))
    Q = Cq @ Cq.T + 0.5 * np.eye(n)
    Omega = Co @ Co.T + 0.5 * np.eye(n)
    Psi = np.diag(rng.uniform(0.2, 2.0, size=m))
    return MPCDesign(plant, N, Q, Omega, Psi)
