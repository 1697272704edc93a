"""Shared validators for array arguments; every message names the argument."""

from __future__ import annotations

from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from .errors import (
    DefinitenessError,
    DimensionError,
    InputError,
    NonFiniteError,
    ProbabilityError,
    StructureError,
)

FloatArray = NDArray[np.floating[Any]]

#: Relative tolerance used for symmetry and semidefiniteness checks.
SYM_RTOL = 1e-9


def _non_numeric(value: Any) -> str | None:
    """Describe the first string or boolean inside ``value`` (nested lists/tuples), else None."""
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, (str, bytes)):
            return f"a string ({v!r})"
        if isinstance(v, (bool, np.bool_)):
            return f"a boolean ({v!r})"
        if isinstance(v, (list, tuple)):
            stack.extend(v)
        elif isinstance(v, np.ndarray):
            if v.dtype.kind in "USb":
                return f"an array of dtype {v.dtype}"
            if v.dtype.kind == "O":
                stack.extend(v.ravel().tolist())
    return None


def as_float_array(name: str, value: Any) -> FloatArray:
    """Convert ``value`` to a finite float array, raising :class:`InputError` naming ``name``.

    Strings and booleans are rejected (``"1.5"`` and ``True`` are not numbers here), also
    inside lists and object arrays.
    """
    bad = _non_numeric(value)
    if bad is not None:
        raise InputError(f"{name} must be numeric (array-like of floats); found {bad}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"{name} must be numeric (array-like of floats); found {type(value).__name__}: {exc}"
        ) from None
    if not np.all(np.isfinite(arr)):
        bad_count = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise NonFiniteError(
            f"{name} must have finite entries; found {bad_count} NaN/inf entries"
        )
    return arr


def as_float(
    name: str,
    value: Any,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    strict_minimum: bool = False,
) -> float:
    """Return ``value`` as a finite Python float, optionally bounded.

    Parameters
    ----------
    name : str
        Argument name used in messages.
    value : Any
        A real number (int, float or numpy scalar); strings and booleans are rejected.
    minimum, maximum : float, optional
        Inclusive bounds (``minimum`` exclusive with ``strict_minimum=True``).
    strict_minimum : bool, optional
        Require ``value > minimum``.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise InputError(f"{name} must be a real number; found {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise NonFiniteError(f"{name} must be finite; found {v}")
    if minimum is not None and (v <= minimum if strict_minimum else v < minimum):
        op = ">" if strict_minimum else ">="
        raise InputError(f"{name} must be {op} {minimum:g}; found {v:g}")
    if maximum is not None and v > maximum:
        raise InputError(f"{name} must be <= {maximum:g}; found {v:g}")
    return v


def as_seed(name: str, value: Any) -> int | np.random.Generator | None:
    """Return a seed for :func:`numpy.random.default_rng`: None, an int >= 0 or a Generator.

    Parameters
    ----------
    name : str
        Argument name used in messages.
    value : Any
        ``None`` (fresh entropy), an integer ``>= 0`` (not a boolean) or a
        :class:`numpy.random.Generator`.
    """
    if value is None or isinstance(value, np.random.Generator):
        return value
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(
            f"{name} must be None, an integer >= 0 or a numpy.random.Generator; found {value!r}"
        )
    if value < 0:
        raise InputError(
            f"{name} must be None, an integer >= 0 or a numpy.random.Generator; found {value}"
        )
    return int(value)


def as_matrix(name: str, value: Any, shape: tuple[int, int] | None = None) -> FloatArray:
    """Return ``value`` as a finite 2-D float array of the given shape (scalars become 1x1)."""
    arr = as_float_array(name, value)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2:
        raise DimensionError(f"{name} must be a 2-D matrix; found an array with {arr.ndim} dims")
    if shape is not None and arr.shape != shape:
        raise DimensionError(
            f"{name} has the wrong shape; expected {shape[0]}x{shape[1]}, "
            f"found {arr.shape[0]}x{arr.shape[1]}"
        )
    return arr


def as_vector(name: str, value: Any, length: int | None = None) -> FloatArray:
    """Return ``value`` as a finite 1-D float array of the given length."""
    arr = as_float_array(name, value)
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.ravel()
    if arr.ndim != 1:
        raise DimensionError(f"{name} must be a vector; found an array of shape {arr.shape}")
    if length is not None and arr.shape[0] != length:
        raise DimensionError(
            f"{name} has the wrong length; expected {length}, found {arr.shape[0]}"
        )
    return arr


def check_symmetric(name: str, mat: FloatArray) -> FloatArray:
    """Check symmetry to relative tolerance :data:`SYM_RTOL` and return the symmetrised matrix."""
    if mat.shape[0] != mat.shape[1]:
        raise DimensionError(f"{name} must be square; found {mat.shape[0]}x{mat.shape[1]}")
    scale = max(1.0, float(np.max(np.abs(mat)))) if mat.size else 1.0
    asym = float(np.max(np.abs(mat - mat.T))) if mat.size else 0.0
    if asym > SYM_RTOL * scale:
        raise DefinitenessError(
            f"{name} must be symmetric; found max |{name} - {name}'| = {asym:.3g}"
        )
    return 0.5 * (mat + mat.T)


def check_psd(name: str, mat: FloatArray, *, strict: bool) -> FloatArray:
    """Check ``mat`` is symmetric positive definite (``strict``) or semidefinite."""
    sym = check_symmetric(name, mat)
    eig_min = float(np.linalg.eigvalsh(sym).min()) if sym.size else 1.0
    scale = max(1.0, float(np.max(np.abs(sym)))) if sym.size else 1.0
    if strict and eig_min <= 0.0:
        raise DefinitenessError(
            f"{name} must be symmetric positive definite; found smallest eigenvalue {eig_min:.6g}"
        )
    if not strict and eig_min < -SYM_RTOL * scale:
        raise DefinitenessError(
            f"{name} must be symmetric positive semidefinite; "
            f"found smallest eigenvalue {eig_min:.6g}"
        )
    return sym


def check_positive_diagonal(name: str, mat: FloatArray) -> FloatArray:
    """Check ``mat`` is diagonal with strictly positive diagonal entries."""
    off = mat - np.diag(np.diag(mat))
    if np.any(off != 0.0):
        i, j = np.argwhere(off != 0.0)[0]
        raise StructureError(f"{name} must be diagonal; found {name}[{i}, {j}] = {mat[i, j]:.6g}")
    d = np.diag(mat)
    if np.any(d <= 0.0):
        i = int(np.argmin(d))
        raise StructureError(
            f"{name} must have positive diagonal entries; found {name}[{i}, {i}] = {d[i]:.6g}"
        )
    return mat


def check_probabilities(name: str, values: FloatArray) -> FloatArray:
    """Check every entry lies in [0, 1]."""
    if np.any(values < 0.0) or np.any(values > 1.0):
        bad = values[(values < 0.0) | (values > 1.0)].ravel()[0]
        raise ProbabilityError(
            f"{name} must lie in [0, 1] (delivery probabilities); found {bad:.6g}"
        )
    return values


def as_int(name: str, value: Any, *, minimum: int) -> int:
    """Return ``value`` as an int >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name} must be an integer >= {minimum}; found {value!r}")
    if value < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}; found {value}")
    return int(value)


def as_bool(name: str, value: Any) -> bool:
    """Return ``value`` if it is a boolean (``True``/``False``, numpy bool), else raise.

    ``bool("no")`` is ``True``: flags are never coerced from other types.
    """
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} must be True or False; found {value!r}")
    return bool(value)


_T = TypeVar("_T")


def ensure_instance(name: str, value: Any, cls: type[_T]) -> _T:
    """Return ``value`` if it is a ``cls``, else raise :class:`InputError` naming ``name``."""
    if not isinstance(value, cls):
        raise InputError(f"{name} must be a dosctl.{cls.__name__}; found {type(value).__name__}")
    return value
