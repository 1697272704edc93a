"""The normalised problem: input checks and the change of variables to the unit cube."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import FloatArray, as_matrix, as_vector
from ..errors import DimensionError, InputError

BoolArray = NDArray[np.bool_]


def _validate(
    H: Any, c: Any, lo: Any, hi: Any
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Check and convert the arguments; ``H`` is returned symmetrised."""
    Hm = as_matrix("H", H)
    n = Hm.shape[0]
    if Hm.shape != (n, n):
        raise DimensionError(f"H must be square; found {Hm.shape[0]}x{Hm.shape[1]}")
    cv = as_vector("c", c, n)
    lov = as_vector("lo", lo, n)
    hiv = as_vector("hi", hi, n)
    if np.any(lov > hiv):
        i = int(np.argmax(lov > hiv))
        raise InputError(
            f"lo must not exceed hi; found lo[{i}] = {lov[i]:.6g} > hi[{i}] = {hiv[i]:.6g}"
        )
    return 0.5 * (Hm + Hm.T), cv, lov, hiv


def _objective(H: FloatArray, c: FloatArray, x: FloatArray) -> float:
    return float(x @ H @ x + c @ x)


@dataclass
class _Normalised:
    """``f(lo + w z) = z' Q z + q' z + k0`` on the free coordinates, in vertex form."""

    Q: FloatArray
    q: FloatArray
    k0: float
    vertex: BoolArray
    free: NDArray[np.intp]
    width: FloatArray


def _normalise(H: FloatArray, c: FloatArray, lo: FloatArray, hi: FloatArray) -> _Normalised:
    w_all = hi - lo
    free = np.flatnonzero(w_all > 0.0)
    # coordinates with lo == hi are constants: fold them into q and k0
    g_lo = 2.0 * H @ lo + c
    w = w_all[free]
    Q = w[:, None] * H[np.ix_(free, free)] * w[None, :]
    q = w * g_lo[free]
    k0 = _objective(H, c, lo)
    vertex = np.diag(Q) >= 0.0
    dq = np.where(vertex, np.diag(Q), 0.0)
    Q = Q - np.diag(dq)
    q = q + dq
    return _Normalised(Q=Q, q=q, k0=k0, vertex=vertex, free=free, width=w)


def _to_original(prob: _Normalised, lo: FloatArray, hi: FloatArray, z: FloatArray) -> FloatArray:
    x = lo.copy()
    x[prob.free] = lo[prob.free] + prob.width * np.clip(z, 0.0, 1.0)
    return np.clip(x, lo, hi)


def _fval(Q: FloatArray, q: FloatArray, z: FloatArray) -> float:
    return float(z @ Q @ z + q @ z)
