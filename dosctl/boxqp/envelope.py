r"""The McCormick envelope data of every product term on a node box (shared by the bounds).

Each product term :math:`b\,z_i z_j` (``b = 2 Q_ij``, ``i < j``) of the normalised objective
``z'Qz + q'z`` is over-estimated on the node box ``[l, u]`` by either face of its McCormick
envelope, two affine functions :math:`E^1_{ij}(z), E^2_{ij}(z) \ge b z_i z_j`.
:func:`_pairs` gathers their coefficients once per node (:class:`_Pairs`), in the form the
Lagrangian bound (:mod:`~dosctl.boxqp.lagrangian`), its multiplier repair
(:mod:`~dosctl.boxqp.repair`) and the polytope bounds (:mod:`~dosctl.boxqp.polytope_bounds`)
read: face 2 and the difference face 1 minus face 2, so a multiplier ``lambda`` in ``[0, 1]``
mixes them as ``E^2 + lambda (E^1 - E^2)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray
from ._problem import BoolArray


def _scatter(
    iu: NDArray[np.intp], ju: NDArray[np.intp], wi: FloatArray, wj: FloatArray, n: int
) -> FloatArray:
    """``out[k] = sum of wi where iu == k plus sum of wj where ju == k``."""
    out = np.bincount(iu, weights=wi, minlength=n) + np.bincount(ju, weights=wj, minlength=n)
    return np.asarray(out, dtype=float)


@dataclass
class _Pairs:
    """Affine faces of the McCormick envelopes of every product on a node box."""

    iu: NDArray[np.intp]
    ju: NDArray[np.intp]
    #: coefficient of z_i, z_j and the constant in face 2, and face 1 minus face 2
    a2i: FloatArray
    a2j: FloatArray
    b2: FloatArray
    dai: FloatArray
    daj: FloatArray
    db: FloatArray
    d: FloatArray
    rho: FloatArray
    const: float
    mag: float


def _envelope_terms(
    b: FloatArray, li: FloatArray, ui: FloatArray, lj: FloatArray, uj: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The two McCormick over-estimators ``E1, E2`` of each term ``b z_i z_j`` on its box.

    Returns ``(a1i, a1j, b1, a2i, a2j, b2)`` with ``E_k = a_ki z_i + a_kj z_j + b_k``.
    """
    pos = b > 0.0
    # b > 0: E1 = b(u_j z_i + l_i z_j - l_i u_j), E2 = b(l_j z_i + u_i z_j - u_i l_j)
    # b < 0: E1 = b(l_j z_i + l_i z_j - l_i l_j), E2 = b(u_j z_i + u_i z_j - u_i u_j)
    a1i = b * np.where(pos, uj, lj)
    a1j = b * li
    b1 = -b * li * np.where(pos, uj, lj)
    a2i = b * np.where(pos, lj, uj)
    a2j = b * ui
    b2 = -b * ui * np.where(pos, lj, uj)
    return a1i, a1j, b1, a2i, a2j, b2


def _pairs(
    Q: FloatArray, q: FloatArray, lw: FloatArray, up: FloatArray, vertex: BoolArray
) -> _Pairs:
    """The envelope data of ``z'Qz + q'z`` (vertex form) on ``[lw, up]``."""
    n = q.shape[0]
    iu, ju = np.triu_indices(n, 1)
    b = 2.0 * Q[iu, ju]
    keep = b != 0.0
    iu, ju, b = iu[keep], ju[keep], b[keep]
    a1i, a1j, b1, a2i, a2j, b2 = _envelope_terms(b, lw[iu], up[iu], lw[ju], up[ju])
    d = np.where(vertex, 0.0, np.minimum(np.diag(Q), 0.0))
    rho = q + _scatter(iu, ju, a2i, a2j, n)
    amax = max(1.0, float(np.max(np.abs(np.r_[lw, up])))) if n else 1.0
    mag = (float(np.abs(b).sum()) + float(np.abs(d).sum())) * amax**2 + float(
        np.abs(q).sum()
    ) * amax
    return _Pairs(iu, ju, a2i, a2j, b2, a1i - a2i, a1j - a2j, b1 - b2, d, rho,
                  float(b2.sum()), mag)
