"""The result type of the box-QP solvers."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .._validate import FloatArray

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["BoxQPResult"]


@dataclass(frozen=True)
class BoxQPResult:
    """Result of a box-constrained quadratic maximisation.

    Attributes
    ----------
    x : numpy.ndarray
        Best point found, inside ``[lo, hi]``.
    value : float
        ``f(x) = x' H x + c' x``, recomputed from ``H`` and ``c``.
    upper_bound : float
        A valid upper bound on the maximum of ``f`` over the box (``>= value``).
    gap : float
        ``upper_bound - value`` (``>= 0``).
    certified : bool
        True only when ``gap <= tol * max(1, |value|)``.
    nodes : int
        Branch-and-bound nodes processed (1 for enumeration and the concave QP).
    solve_time : float
        Wall time in seconds.
    method : str
        ``"enumeration"``, ``"concave-qp"`` or ``"branch-and-bound"``.
    tol : float
        Relative tolerance of the certificate.
    """

    x: FloatArray
    value: float
    upper_bound: float
    gap: float
    certified: bool
    nodes: int
    solve_time: float
    method: str
    tol: float = field(default=1e-6, repr=False)

    def to_pandas(self) -> pd.DataFrame:
        """Return the result as a one-row :class:`pandas.DataFrame` (``x`` as a tuple)."""
        import pandas as pd

        return pd.DataFrame(
            [
                {
                    "n": int(self.x.shape[0]),
                    "value": self.value,
                    "upper_bound": self.upper_bound,
                    "gap": self.gap,
                    "certified": self.certified,
                    "nodes": self.nodes,
                    "solve_time": self.solve_time,
                    "method": self.method,
                    "x": tuple(float(v) for v in self.x),
                }
            ]
        )
