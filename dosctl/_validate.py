"""The one validation module of dosctl: every argument check goes through these functions.

Policy (one rule per kind of value; the same bad value gets the same error class and the
same wording at every public entrance):

* Every message reads ``"<name> must be <expected>; found <found>"`` (``must lie in`` for a
  range), ``<name>`` the argument as the caller wrote it and ``<found>`` from
  :func:`describe`: ``'1.5' (a string)``, ``True (a boolean)``, ``nan``, ``-1``.
* **Numbers** are real numbers: ``int``, ``float``, numpy integer or floating scalars (and
  0-d numeric arrays).  Strings and booleans are never numbers, also inside lists or arrays:
  ``'1.5'`` and ``True`` raise :class:`InputError` (``x must be a real number; found '1.5'
  (a string)``).  Arrays use :func:`as_float_array` (``must be numeric``).
* **NaN and infinity** raise :class:`NonFiniteError` (``must be finite`` for a scalar,
  ``must have finite entries`` for an array), before any range check.
* **A sequence where one number goes** (``[0.1, 0.2]``) raises :class:`DimensionError`.
* **Ranges** of a real number raise :class:`InputError` (``must be >= 0``, ``must lie in
  (0, 1]``); **probabilities** (:func:`as_probability`, :func:`check_probabilities`) outside
  ``[0, 1]`` raise :class:`ProbabilityError` (``must lie in [0, 1]``).
* **Integers** (:func:`as_int`) are ``int`` or numpy integers, never ``2.0``, ``True`` or
  ``'2'``; a NaN is a :class:`NonFiniteError`.
* **Seeds** that draw random numbers (:func:`as_seed`, :func:`as_rng`) are ``None`` (fresh
  entropy), an integer ``>= 0`` or a :class:`numpy.random.Generator`, like scikit-learn's
  ``check_random_state``.  A *base* seed that is recorded (a sweep journal, a reproduction
  manifest, derived seeds ``seed + i``) must be an integer ``>= 0`` (``as_int(name, seed,
  minimum=0)``), since neither ``None`` nor a Generator can be written down.
* **Flags** (:func:`as_bool`) are ``True`` or ``False`` only: ``bool("no")`` is ``True``.
* **Objects** of a dosctl class (:func:`ensure_instance`) are checked by type, never coerced.

Entrances parse once and pass the parsed values inward; internal code trusts them.

Two checkers stay outside on purpose: the config loader (:mod:`dosctl.infra.config`) checks TOML
values itself, because its :class:`ConfigError` names the file and ``table.key`` and spells
values as TOML does; the CLI's argparse types parse text and hand ranges to this module.
"""

from __future__ import annotations

import math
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

_REAL_TYPES = (int, float, np.integer, np.floating)
_MAX_REPR = 60


def describe(value: Any) -> str:
    """The ``found ...`` part of a message: the value, and its kind when it is not a number.

    Parameters
    ----------
    value : Any
        The offending value.

    Returns
    -------
    str
        ``'1.5' (a string)``, ``True (a boolean)``, ``nan``, ``-1``, ``[1, 2] (a list)``.
    """
    if isinstance(value, (str, bytes)):
        return f"{value!r} (a string)"
    if isinstance(value, (bool, np.bool_)):
        return f"{bool(value)!r} (a boolean)"
    if value is None:
        return "None"
    if isinstance(value, (int, np.integer)):
        return repr(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    text = repr(value)
    if len(text) > _MAX_REPR:
        text = text[: _MAX_REPR - 3] + "..."
    return f"{text} (a {type(value).__name__})"


def _non_numeric(value: Any) -> str | None:
    """Describe the first string, boolean or None inside ``value`` (nested lists), else None."""
    stack = [value]
    while stack:
        v = stack.pop()
        if v is None or isinstance(v, (str, bytes, bool, np.bool_)):
            return describe(v)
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

    Parameters
    ----------
    name : str
        Argument name used in messages.
    value : Any
        A real number or an array-like of real numbers.  Strings, booleans and None are
        rejected (``"1.5"`` and ``True`` are not numbers here, None is not a NaN), also inside
        lists and object arrays.

    Returns
    -------
    ndarray
        The values as floats (a new array).

    Raises
    ------
    InputError
        For strings, booleans or anything numpy cannot read as floats.
    NonFiniteError
        For NaN or infinite entries.
    """
    bad = _non_numeric(value)
    if bad is not None:
        raise InputError(f"{name} must be numeric (real numbers); found {bad}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"{name} must be numeric (real numbers); found {type(value).__name__}: {exc}"
        ) from None
    if not np.all(np.isfinite(arr)):
        bad_count = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise NonFiniteError(
            f"{name} must have finite entries; found {bad_count} NaN/inf entries"
        )
    return arr


def _range_text(
    minimum: float | None, maximum: float | None, strict_minimum: bool, strict_maximum: bool
) -> str:
    """``lie in [a, b)``, ``be >= a`` or ``be <= b``."""
    if minimum is not None and maximum is not None:
        left = "(" if strict_minimum else "["
        right = ")" if strict_maximum else "]"
        return f"lie in {left}{minimum:g}, {maximum:g}{right}"
    if minimum is not None:
        return f"be {'>' if strict_minimum else '>='} {minimum:g}"
    return f"be {'<' if strict_maximum else '<='} {maximum:g}"


def _real(name: str, value: Any) -> float:
    """``value`` as a finite float: a real number, never a string or a boolean."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value[()]
    if isinstance(value, (list, tuple, np.ndarray)):
        try:
            found = f"a sequence of shape {np.shape(value)}"
        except ValueError:  # ragged
            found = f"a {type(value).__name__} of {len(value)} items"
        raise DimensionError(f"{name} must be a real number (one value); found {found}")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, _REAL_TYPES):
        raise InputError(f"{name} must be a real number; found {describe(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise NonFiniteError(f"{name} must be finite; found {v!r}")
    return v


def as_float(
    name: str,
    value: Any,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    strict_minimum: bool = False,
    strict_maximum: bool = False,
) -> float:
    """Return ``value`` as a finite Python float, optionally bounded.

    Parameters
    ----------
    name : str
        Argument name used in messages.
    value : Any
        A real number (int, float, numpy scalar or 0-d array); strings and booleans are
        rejected.
    minimum, maximum : float, optional
        Inclusive bounds (exclusive with ``strict_minimum`` / ``strict_maximum``).
    strict_minimum, strict_maximum : bool, optional
        Require ``value > minimum`` / ``value < maximum``.

    Returns
    -------
    float
        The value.

    Raises
    ------
    InputError
        If ``value`` is not a real number or lies out of range.
    DimensionError
        If ``value`` is a sequence or an array with an axis.
    NonFiniteError
        If ``value`` is NaN or infinite.
    """
    v = _real(name, value)
    low = minimum is not None and (v <= minimum if strict_minimum else v < minimum)
    high = maximum is not None and (v >= maximum if strict_maximum else v > maximum)
    if low or high:
        what = _range_text(minimum, maximum, strict_minimum, strict_maximum)
        raise InputError(f"{name} must {what}; found {v!r}")
    return v


def as_probability(name: str, value: Any, *, strict: bool = False) -> float:
    """Return ``value`` as a probability: a finite float in ``[0, 1]`` (``(0, 1)`` if strict).

    Parameters
    ----------
    name : str
        Argument name used in messages.
    value : Any
        A real number; strings and booleans are rejected.
    strict : bool, optional
        Exclude 0 and 1 (a confidence level).

    Returns
    -------
    float
        The probability.

    Raises
    ------
    InputError
        If ``value`` is not a real number.
    NonFiniteError
        If ``value`` is NaN or infinite.
    ProbabilityError
        If ``value`` lies outside the interval.
    """
    v = _real(name, value)
    if (v <= 0.0 or v >= 1.0) if strict else not 0.0 <= v <= 1.0:
        interval = "(0, 1)" if strict else "[0, 1]"
        raise ProbabilityError(f"{name} must lie in {interval}; found {v!r}")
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

    Returns
    -------
    int, numpy.random.Generator or None
        The seed (a numpy integer becomes an int).

    Raises
    ------
    InputError
        For anything else, a negative integer included.
    """
    if value is None or isinstance(value, np.random.Generator):
        return value
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, np.integer))
        or value < 0
    ):
        raise InputError(
            f"{name} must be None, an integer >= 0 or a numpy.random.Generator; "
            f"found {describe(value)}"
        )
    return int(value)


def as_rng(name: str, value: Any) -> np.random.Generator:
    """A :class:`numpy.random.Generator` from a seed accepted by :func:`as_seed`.

    Parameters
    ----------
    name : str
        Argument name used in messages.
    value : Any
        ``None``, an integer ``>= 0`` or a Generator (returned as is, not copied).

    Returns
    -------
    numpy.random.Generator
        ``numpy.random.default_rng(value)``; the same int gives the same numbers.
    """
    seed = as_seed(name, value)
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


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
    """Check every entry of a float array (from :func:`as_float_array`) lies in [0, 1].

    Raises
    ------
    ProbabilityError
        Naming the first entry outside ``[0, 1]``.
    """
    if np.any(values < 0.0) or np.any(values > 1.0):
        bad = float(values[(values < 0.0) | (values > 1.0)].ravel()[0])
        raise ProbabilityError(f"{name} must lie in [0, 1] (probabilities); found {bad!r}")
    return values


def as_int(name: str, value: Any, *, minimum: int) -> int:
    """Return ``value`` as an int >= ``minimum``.

    Parameters
    ----------
    name : str
        Argument name used in messages.
    value : Any
        An ``int`` or numpy integer (not a boolean, not ``2.0``, not ``'2'``).
    minimum : int
        Smallest accepted value.

    Returns
    -------
    int
        The value.

    Raises
    ------
    NonFiniteError
        If ``value`` is a NaN or infinite float.
    InputError
        For any other non-integer or a value below ``minimum``.
    """
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        raise NonFiniteError(
            f"{name} must be an integer >= {minimum}; found {describe(value)}"
        )
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, np.integer))
        or value < minimum
    ):
        raise InputError(f"{name} must be an integer >= {minimum}; found {describe(value)}")
    return int(value)


def as_bool(name: str, value: Any) -> bool:
    """Return ``value`` if it is a boolean (``True``/``False``, numpy bool), else raise.

    ``bool("no")`` is ``True``: flags are never coerced from other types.
    """
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} must be True or False; found {describe(value)}")
    return bool(value)


_T = TypeVar("_T")


def ensure_instance(name: str, value: Any, cls: type[_T]) -> _T:
    """Return ``value`` if it is a ``cls``, else raise :class:`InputError` naming ``name``."""
    if not isinstance(value, cls):
        raise InputError(f"{name} must be a dosctl.{cls.__name__}; found {type(value).__name__}")
    return value
