r"""The readings of the detection region as linear rows on a schedule (Section VI).

A :class:`~dosctl.attacks.problem.RegionConstraint` reads the region ``C`` (label
``eq:region``) per step, on the running mean (with a burn-in) or on the horizon's mean
(:mod:`dosctl.attacks.nonstationary`, "Readings of the detection constraint").  Here: the
per-step bounds, the cumulative bounds of a (closed-loop) window, the rows ``A a <= b`` of a
reading, and the least widening that makes an infeasible window feasible.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import FloatArray, as_int, as_vector, ensure_instance
from ..model.design import MPCDesign
from ..monitors.detection import DetectionRegion, check_region
from .problem import check_reading

__all__ = ["VIOLATION_MARGIN", "least_violation", "reading_rows", "step_bounds"]


def step_bounds(design: MPCDesign, region: DetectionRegion) -> tuple[FloatArray, FloatArray]:
    """Per-step bounds of the attack variables: ``(m,)`` (independent) or ``(1,)`` (shared).

    The region must fit the plant (:func:`dosctl.check_region`): a 1-D region on a
    shared channel, an ``m``-channel region on independent channels, centred at the nominal
    delivery.

    Raises
    ------
    RegionError, RegionDimensionError
        If the region does not fit the plant's channel.
    """
    d = ensure_instance("design", design, MPCDesign)
    return _step_bounds(check_region(region, d.plant.channel))


def _step_bounds(region: DetectionRegion) -> tuple[FloatArray, FloatArray]:
    lo, hi = region.bounds
    return np.array(lo, dtype=float), np.array(hi, dtype=float)


def _window_bounds(
    constraint: str,
    lo: FloatArray,
    hi: FloatArray,
    horizon: int,
    *,
    burn_in: int = 0,
    start: int = 0,
    steps: int | None = None,
    delivered: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Bounds ``L <= s <= U`` of a reading on the window's cumulative planned deliveries.

    ``s[k-1, i] = a_1 + ... + a_k`` (window-local, channel ``i``), ``k = 1..horizon``; entries
    without a row are ``-inf`` / ``+inf``.  ``J`` holds the samples ``j`` of each row's running
    mean (0 where there is none).  See :func:`reading_rows` for the definitions.
    """
    c = lo.shape[0]
    T = horizon if steps is None else steps
    S = np.zeros(c) if delivered is None else np.asarray(delivered, dtype=float)
    L = np.full((horizon, c), -np.inf)
    U = np.full((horizon, c), np.inf)
    J = np.zeros((horizon, c))
    if constraint == "running-mean":
        for j in range(max(burn_in, start) + 1, min(T, start + horizon) + 1):
            k = j - start
            L[k - 1], U[k - 1], J[k - 1] = j * lo - S, j * hi - S, j
    elif constraint == "horizon-mean":
        nk = min(horizon, T - start)
        tail = max(0, T - start - horizon)
        if nk > 0:
            # the steps after the window can still deliver anything in [0, 1]
            L[nk - 1], U[nk - 1], J[nk - 1] = T * lo - S - tail, T * hi - S, T
    return L, U, J


def _reading_rows(
    constraint: str,
    lo: FloatArray,
    hi: FloatArray,
    horizon: int,
    **kw: Any,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Rows ``A a <= b`` of a reading on a window, and the sample count ``j`` of each row."""
    L, U, J = _window_bounds(constraint, lo, hi, horizon, **kw)
    c = lo.shape[0]
    rows: list[FloatArray] = []
    rhs: list[float] = []
    js: list[float] = []
    for k in range(horizon):
        for i in range(c):
            if J[k, i] == 0.0:
                continue
            row = np.zeros(horizon * c)
            row[i:(k + 1) * c:c] = 1.0
            rows.extend([row, -row])
            rhs.extend([float(U[k, i]), -float(L[k, i])])
            js.extend([J[k, i], J[k, i]])
    A = np.array(rows) if rows else np.zeros((0, horizon * c))
    return A, np.array(rhs, dtype=float), np.array(js, dtype=float)


def _reachable(L: FloatArray, U: FloatArray) -> bool:
    """Whether some increments in ``[0, 1]`` keep every cumulative sum within ``[L, U]``.

    Exact: the sums reachable after ``k`` steps form an interval (a forward recursion).
    """
    rlo = np.zeros(L.shape[1])
    rhi = np.zeros(L.shape[1])
    for k in range(L.shape[0]):
        rlo = np.maximum(rlo, L[k])
        rhi = np.minimum(rhi + 1.0, U[k])
        if np.any(rlo > rhi):
            return False
    return True


#: Relative margin added to the least violation, so that the widened set is not empty.
VIOLATION_MARGIN = 1e-9


def least_violation(L: FloatArray, U: FloatArray, J: FloatArray) -> FloatArray:
    """Smallest widening ``delta`` (per channel, running-mean units) that makes a window feasible.

    The rows ``L <= s <= U`` on cumulative sums come from running means ``(S + s)/j`` bounded
    by ``[lo, hi]``; widening the region to ``[lo - delta, hi + delta]`` moves each bound by
    ``j delta``.  Returns ``delta = 0`` where the window is feasible, else the least such
    ``delta`` found by bisection on the exact test :func:`_reachable`, plus
    :data:`VIOLATION_MARGIN` (relative) and ``1e-12``; ``delta <= 1`` always suffices.
    """
    c = L.shape[1]
    out = np.zeros(c)
    for i in range(c):
        Li, Ui, Ji = L[:, i:i + 1], U[:, i:i + 1], J[:, i:i + 1]
        if _reachable(Li, Ui):
            continue
        a, b = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (a + b)
            if _reachable(Li - Ji * mid, Ui + Ji * mid):
                b = mid
            else:
                a = mid
        out[i] = b * (1.0 + VIOLATION_MARGIN) + 1e-12
    return out


def reading_rows(
    constraint: str,
    region: DetectionRegion,
    horizon: int,
    *,
    burn_in: int = 0,
    start: int = 0,
    steps: int | None = None,
    delivered: Any = None,
) -> tuple[FloatArray, FloatArray]:
    r"""The linear rows ``A a <= b`` of a reading of the detection constraint on a window.

    Variables: ``a[k*c + i]``, the delivery mean of channel ``i`` (``c`` channels of the region:
    1 for a shared channel) at window step ``k = 0..horizon-1``, i.e. run step ``start + k``.
    With ``start = 0``, no history and ``steps = horizon`` these are the open-loop rows of
    :func:`nonstationary_attack`.  In closed loop (:class:`NonStationaryPolicy`) ``delivered``
    holds the deliveries ``S`` counted per channel over run steps ``0..start-1`` and the rows
    constrain the expected running mean of the whole run, ``(S + sum of the planned means)/j``:

    * running-mean: every monitored ``j`` (samples) with ``max(burn_in, start) < j <=
      min(steps, start + horizon)``, i.e. inside the window;
    * horizon-mean: the run's mean over ``steps`` samples; when the window ends before the
      run, the unplanned steps are allowed any mean in ``[0, 1]`` (the exact projection).

    The box ``0 <= a <= 1`` is not included; per-step has no rows (it is a box).

    Parameters
    ----------
    constraint : str
        One of :data:`CONSTRAINTS`.
    region : DetectionRegion
        Gives ``lo``, ``hi`` per channel.
    horizon : int
        Window length ``N``.
    burn_in : int, optional
        Samples the monitor leaves unchecked (running-mean only).
    start : int, optional
        Run step of the window's first mean (= samples already realised).
    steps : int, optional
        Run length ``T`` (default ``start + horizon``... the open loop's ``N`` when ``start``
        is 0).
    delivered : array_like (c,), optional
        Deliveries realised per channel before ``start`` (default none).

    Returns
    -------
    (A, b)
        ``A`` of shape ``(rows, horizon * c)``, ``b`` of shape ``(rows,)``.
    """
    con, b = check_reading(constraint, burn_in)
    lo, hi = _step_bounds(region)
    N = as_int("horizon", horizon, minimum=1)
    s0 = as_int("start", start, minimum=0)
    T = s0 + N if steps is None else as_int("steps", steps, minimum=1)
    S = None if delivered is None else as_vector("delivered", delivered, lo.shape[0])
    A, rhs, _ = _reading_rows(con, lo, hi, N, burn_in=b, start=s0, steps=T, delivered=S)
    return A, rhs
