"""Direct values the errata compare against, and how witnesses print numbers.

Every direct value comes from the expected cost itself (:meth:`dosctl.MPCDesign.expected_cost`
and its quadratic :meth:`dosctl.MPCDesign.attack_quadratic`), by finite differences or dense
grids, never from a closed form.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..._validate import FloatArray
from ...model.design import MPCDesign
from ...model.protocols import Protocol

__all__ = ["RTOL", "close", "direct_term", "fd1", "fd1_left", "fd2", "fmt", "grid_points", "xs"]

#: Relative tolerance of :func:`close`.
RTOL = 1e-8


def direct_term(design: MPCDesign, p: Protocol, x: Any, alpha: FloatArray | float) -> Any:
    """Attack term from the cost quadratic (independent of the closed forms)."""
    q = design.attack_quadratic(p, x)
    a = np.asarray(alpha, dtype=float)
    return q.H.sum() * a * a + q.c.sum() * a


def fd1(design: MPCDesign, p: Protocol, x: Any, a: float, h: float = 1e-3) -> float:
    """Central difference of the expected cost in the scalar attack mean at ``a``."""

    def cost(t: float) -> float:
        return design.expected_cost(p, x, t)

    return (cost(a + h) - cost(a - h)) / (2 * h)


def fd1_left(design: MPCDesign, p: Protocol, x: Any, a: float, h: float = 1e-3) -> float:
    """One-sided second-order difference (exact for a quadratic), staying inside [0, 1]."""

    def cost(t: float) -> float:
        return design.expected_cost(p, x, t)

    return (3 * cost(a) - 4 * cost(a - h) + cost(a - 2 * h)) / (2 * h)


def fd2(design: MPCDesign, p: Protocol, x: Any, a: float, h: float = 1e-2) -> float:
    """Central second difference of the expected cost in the scalar attack mean at ``a``."""

    def cost(t: float) -> float:
        return design.expected_cost(p, x, t)

    return (cost(a + h) - 2 * cost(a) + cost(a - h)) / (h * h)


def grid_points(lo: float, hi: float, n: int = 10001) -> FloatArray:
    """The dense grid of ``[lo, hi]`` (10^4 intervals) the argmax and argmin witnesses use."""
    return np.linspace(lo, hi, n)


def close(a: float, b: float, rtol: float = RTOL) -> bool:
    """``a`` and ``b`` agree to ``rtol`` relative to ``max(1, |a|, |b|)``."""
    return abs(a - b) <= rtol * max(1.0, abs(a), abs(b))


def fmt(v: float) -> str:
    """Six significant digits; rounding noise (|v| < 1e-9) prints as zero on every machine."""
    if v == 0.0:
        return "0"
    if abs(v) < 1e-9:
        return "0 (|.| < 1e-9)"
    return f"{v:.6g}"


def xs(x: FloatArray) -> str:
    """A state as witnesses print it (4 digits)."""
    return np.array2string(np.asarray(x), precision=4, separator=", ")
