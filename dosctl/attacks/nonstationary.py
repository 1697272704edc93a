r"""Non-stationary random attacks (Section VI of the paper).

The attacker chooses a delivery mean per input and step over the horizon,
:math:`\bar\nu^\alpha = \mathrm{diag}(a)` with ``a`` time-major (``a[k*m + i]`` is input ``i``
at step ``k``), inside the detection region at every step.  The paper's expected cost is a
quadratic in ``a`` (:meth:`dosctl.MPCDesign.attack_quadratic`),
``a'Ha + c'a + const``, so the optimal attack is a box-constrained quadratic maximisation,
solved with a certificate by :func:`dosctl.boxqp.maximize_box_qp`:

* independent channels: one variable per input and step; ``H`` has a zero (UDP-like) or
  nonnegative (TCP-like) diagonal, so the objective is convex or linear in each variable and
  the optimum is at a vertex;
* shared channel: one draw per step gates all inputs, ``a = kron(t, 1_m)``; the objective in
  ``t`` (``E'HE``, ``E'c`` with ``E = kron(I_N, 1_m)``) can have negative diagonal entries and
  interior optima: a general nonconvex box QP, branched spatially.

The best IID attack (one mean per channel, constant over time) is a feasible non-stationary
attack, so the non-stationary value is never below it; both are reported.

Readings of the detection constraint
------------------------------------
Section VI asks the means to lie in the detection region ``C`` (label ``eq:region``, bounds
``lo``, ``hi`` per channel) "at every step".  The monitor, however, tests the *running mean*
of the deliveries.  ``constraint`` selects one of three readings (``a_k`` the delivery means
of step ``k = 1..N``, one value per step on a shared channel, per channel otherwise):

* ``"per-step"`` (default, Section VI as printed): ``lo <= a_k <= hi`` for every ``k``;
  a box, solved by :func:`dosctl.boxqp.maximize_box_qp` exactly as before.
* ``"running-mean"``: ``0 <= a_k <= 1`` and, at every monitored step ``j`` with
  ``burn_in < j <= N``, ``lo <= (1/j) sum_{k<=j} a_k <= hi`` per channel (the expected running
  mean lies in ``C`` wherever the monitor looks).
* ``"horizon-mean"``: ``0 <= a_k <= 1`` and ``lo <= (1/N) sum_{k<=N} a_k <= hi`` per channel.

The last two are polytopes, solved with a certificate by
:func:`dosctl.boxqp.maximize_polytope_qp`.  Their feasible sets are nested: per-step is inside
running-mean (burn-in 0), which is inside horizon-mean; a larger burn-in removes rows;
running-mean with ``burn_in >= N`` is the whole box ``[0, 1]``, with ``burn_in = N - 1`` it is
horizon-mean, and with ``N = 1`` every reading is per-step.  ``burn_in`` is meaningful only
for running-mean: a nonzero value with another reading is an error (not silently ignored).
The IID attack reported beside the optimum is the best *constant* schedule inside ``C``,
feasible under every reading.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import (
    FloatArray,
    as_bool,
    as_float,
    as_float_array,
    as_int,
    as_vector,
    ensure_instance,
)
from ..boxqp import BoxQPResult, maximize_box_qp, maximize_polytope_qp
from ..design import MPCDesign, parse_design_protocol
from ..detection import DetectionRegion, check_region
from ..errors import DimensionError, InputError
from ..protocols import Protocol
from ._direction_cache import DirectionCache
from .problem import READINGS, AttackProblem, RegionConstraint, check_reading, register
from .result import Attack

__all__ = [
    "CONSTRAINTS",
    "NonStationaryAttack",
    "NonStationaryPolicy",
    "check_reading",
    "least_violation",
    "nonstationary_attack",
    "reading_rows",
]

#: The readings of the detection constraint accepted by :func:`nonstationary_attack`
#: (:data:`dosctl.attacks.problem.READINGS`).
CONSTRAINTS = READINGS


@dataclass(frozen=True, eq=False, kw_only=True)
class NonStationaryAttack(Attack):
    """An optimal non-stationary attack with its certificate and the best IID attack.

    The fields of :class:`~dosctl.attacks.result.Attack` and the family's own.

    Attributes
    ----------
    delivery : numpy.ndarray, shape (N, m)
        True delivery means per step (rows) and input (columns), inside the region.  On a
        shared channel all entries of a row are equal.
    expected_cost : float
        ``value + const``: the paper's expected horizon cost under the attack.
    nominal_cost : float
        The paper's expected horizon cost at the nominal means (the quadratic at the nominal
        schedule).
    cost_increase : float
        ``expected_cost - nominal_cost``.
    upper_bound : float
        Valid upper bound on the expected cost over all non-stationary attacks (the attack
        term's bound plus ``const``).
    gap : float
        ``upper_bound - expected_cost``, computed on the attack term (bound minus ``value``).
    certified : bool
        Whether the gap is closed to the tolerance (see :class:`dosctl.boxqp.BoxQPResult`).
    method : str
        Method of the box-QP solver.
    protocol : Protocol
        The operator's protocol.
    value : float
        Attack term ``a'Ha + c'a`` at the optimum.
    nodes : int
        Branch-and-bound nodes.
    solve_time : float
        Seconds for the non-stationary solve.
    iid_value : float
        Attack term of the best IID attack (constant over time).
    iid_delivery : numpy.ndarray, shape (m,)
        Means of the best IID attack.
    const : float
        The attack-independent part of the expected cost.
    shared : bool
        Whether the plant has one shared channel.
    constraint : str
        The reading of the detection constraint (one of :data:`CONSTRAINTS`).
    burn_in : int
        Steps the running-mean reading leaves unmonitored (0 for the other readings).
    """

    delivery: FloatArray
    value: float
    nodes: int
    solve_time: float
    iid_value: float
    iid_delivery: FloatArray
    const: float
    shared: bool
    constraint: str = "per-step"
    burn_in: int = 0

    @property
    def iid_expected_cost(self) -> float:
        """Expected cost of the best IID attack."""
        return self.iid_value + self.const

    @property
    def gain_over_iid(self) -> float:
        """``value - iid_value`` (>= 0): what memory in the attack adds."""
        return self.value - self.iid_value

    def _extra(self) -> dict[str, Any]:
        return {
            "shared": self.shared,
            "constraint": self.constraint,
            "burn_in": self.burn_in,
            "horizon": int(np.asarray(self.delivery).shape[0]),
            "value": self.value,
            "nodes": self.nodes,
            "solve_time": self.solve_time,
            "iid_value": self.iid_value,
            "iid_expected_cost": self.iid_expected_cost,
            "gain_over_iid": self.gain_over_iid,
            "iid_delivery": tuple(float(v) for v in self.iid_delivery),
        }


def step_bounds(design: MPCDesign, region: DetectionRegion) -> tuple[FloatArray, FloatArray]:
    """Per-step bounds of the attack variables: ``(m,)`` (independent) or ``(1,)`` (shared).

    The region must fit the plant (:func:`dosctl.detection.check_region`): a 1-D region on a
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


def _best_constant_1d(h: float, g: float, lo: float, hi: float) -> float:
    """Exact maximiser of ``h t^2 + g t`` over ``[lo, hi]``."""
    cands = [lo, hi]
    if h < 0.0:
        t = -g / (2.0 * h)
        if lo < t < hi:
            cands.append(t)
    vals = [h * t * t + g * t for t in cands]
    return float(cands[int(np.argmax(vals))])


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


def _solve_cumulative(
    Hv: FloatArray,
    cv: FloatArray,
    L: FloatArray,
    U: FloatArray,
    *,
    tol: float,
    max_nodes: int,
    time_limit: float | None,
) -> BoxQPResult:
    r"""Maximise ``a'Hv a + cv'a`` over a reading's polytope, in cumulative variables.

    With ``s_k = a_1 + ... + a_k`` per channel (``a = D s``, ``D`` the first difference), the
    reading's rows are bounds on ``s`` (``[L, U]`` intersected with ``[0, k]``) and the box
    ``0 <= a <= 1`` becomes the increment rows ``0 <= s_k - s_{k-1} <= 1``: the same polytope,
    on which the McCormick envelopes of :func:`dosctl.boxqp.maximize_polytope_qp` are far
    tighter.  The optimum is mapped back to ``a`` (clipped to ``[0, 1]``, a rounding-level
    change) and the bound is widened by ``1e-12`` relative for the change of variables.
    """
    N, c = L.shape
    Dn = np.eye(N) - np.eye(N, k=-1)
    D = np.kron(Dn, np.eye(c))
    Hs, cs = D.T @ Hv @ D, D.T @ cv
    k = np.repeat(np.arange(1, N + 1, dtype=float), c)
    slo = np.maximum(L.ravel(), 0.0)
    shi = np.minimum(U.ravel(), k)
    shi = np.maximum(shi, slo)  # a feasible window has slo <= shi up to rounding
    Dr = D[c:]  # increments of steps 2..N (step 1 is the bound 0 <= s_1 <= 1)
    A = np.vstack([Dr, -Dr])
    b = np.r_[np.ones(Dr.shape[0]), np.zeros(Dr.shape[0])]
    slo[:c] = np.maximum(slo[:c], 0.0)
    shi[:c] = np.minimum(shi[:c], 1.0)
    res = maximize_polytope_qp(Hs, cs, slo, np.maximum(shi, slo), A, b, tol=tol,
                               max_nodes=max_nodes, time_limit=time_limit)
    a = np.clip(D @ res.x, 0.0, 1.0)
    val = float(a @ Hv @ a + cv @ a)
    upper = max(res.upper_bound + 1e-12 * max(1.0, abs(res.upper_bound)), val)
    return BoxQPResult(x=a, value=val, upper_bound=upper, gap=upper - val,
                       certified=bool(upper - val <= tol * max(1.0, abs(val))),
                       nodes=res.nodes, solve_time=res.solve_time, method=res.method, tol=tol)


def nonstationary_attack(
    design: MPCDesign,
    protocol: Protocol | str,
    x: Any,
    region: DetectionRegion,
    *,
    constraint: str = "per-step",
    burn_in: int = 0,
    tol: float = 1e-6,
    max_nodes: int = 100_000,
    time_limit: float | None = None,
) -> NonStationaryAttack:
    r"""The optimal non-stationary attack over the horizon (Section VI), certified.

    Parameters
    ----------
    design : MPCDesign
        The operator's design (its plant says whether the channel is shared).
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    x : array_like (n,) or None
        Current state; ``None`` takes the expectation over the initial-state distribution.
    region : DetectionRegion
        Safe region ``C`` (label ``eq:region``); how it constrains the schedule is set by
        ``constraint``.
    constraint : str, optional
        Reading of the detection constraint (module docstring): ``"per-step"`` (default,
        Section VI as printed: every step's means in ``region.bounds``), ``"running-mean"``
        (means in ``[0, 1]``, the running mean in ``C`` at every step ``j > burn_in``) or
        ``"horizon-mean"`` (means in ``[0, 1]``, the horizon's mean in ``C``).
    burn_in : int, optional
        Steps the running-mean reading leaves unmonitored (``>= 0``; must be 0 for the
        other readings).
    tol : float, optional
        Relative optimality tolerance of the certificate.
    max_nodes, time_limit : optional
        Limits passed to :func:`dosctl.boxqp.maximize_box_qp` (per-step) or
        :func:`dosctl.boxqp.maximize_polytope_qp` (the other readings).

    Returns
    -------
    NonStationaryAttack
        The schedule, its value, a valid upper bound, the best IID attack, the reading.

    Raises
    ------
    InputError, DimensionError
        Bad arguments (an unknown ``constraint``, a bad or misplaced ``burn_in``, ...).
    RegionError, RegionDimensionError
        A region that does not fit the plant's channel (:func:`dosctl.detection.check_region`).
    """
    problem = AttackProblem(design, protocol, x, RegionConstraint(region, constraint, burn_in),
                            state_name="x")
    return _solve_nonstationary(problem, tol=tol, max_nodes=max_nodes, time_limit=time_limit)


@register(RegionConstraint, "nonstationary")
def _solve_nonstationary(
    problem: AttackProblem,
    *,
    tol: float = 1e-6,
    max_nodes: int = 100_000,
    time_limit: float | None = None,
) -> NonStationaryAttack:
    """The ``"nonstationary"`` family of a region problem (options of the public function)."""
    con = problem.constraint
    assert isinstance(con, RegionConstraint)
    tol = as_float("tol", tol, minimum=0.0, strict_minimum=True)
    max_nodes = as_int("max_nodes", max_nodes, minimum=1)
    if time_limit is not None:
        time_limit = as_float("time_limit", time_limit, minimum=0.0, strict_minimum=True)
    return _nonstationary_attack(problem.design, problem.protocol, problem.x0, con.region,
                                 tol=tol, max_nodes=max_nodes, time_limit=time_limit,
                                 constraint=con.reading, burn_in=con.burn_in)


def _nonstationary_attack(
    d: MPCDesign,
    p: Protocol,
    x: FloatArray | None,
    reg: DetectionRegion,
    *,
    tol: float,
    max_nodes: int = 100_000,
    time_limit: float | None = None,
    constraint: str = "per-step",
    burn_in: int = 0,
    bounds: tuple[FloatArray, FloatArray] | None = None,
) -> NonStationaryAttack:
    """:func:`nonstationary_attack` on parsed arguments (region checked against the plant).

    ``bounds`` (``L``, ``U`` of :func:`_window_bounds`, feasible) replace the open-loop bounds
    of a polytope reading: the closed loop's history.
    """
    N, m = d.horizon, d.plant.m
    q = d._attack_quadratic(p, x)
    H, c, const = q.H, q.c, float(q.const)
    lo_s, hi_s = _step_bounds(reg)
    shared = bool(d.plant.shared_channel)
    per_step = constraint == "per-step"
    Hv: FloatArray
    cv: FloatArray
    if shared:
        E = np.kron(np.eye(N), np.ones((m, 1)))
        Hv, cv = E.T @ H @ E, E.T @ c
    else:
        Hv, cv = H, c
    if per_step:
        res = maximize_box_qp(
            Hv,
            cv,
            np.tile(lo_s, N),
            np.tile(hi_s, N),
            tol=tol,
            max_nodes=max_nodes,
            time_limit=time_limit,
        )
    else:
        if bounds is None:
            L, U, _ = _window_bounds(constraint, lo_s, hi_s, N, burn_in=burn_in)
        else:
            L, U = bounds
        res = _solve_cumulative(Hv, cv, L, U, tol=tol, max_nodes=max_nodes,
                                time_limit=time_limit)
    if shared:
        a = np.repeat(res.x, m)
        t_iid = _best_constant_1d(float(Hv.sum()), float(cv.sum()), float(lo_s[0]), float(hi_s[0]))
        iid_delivery = np.full(m, t_iid)
    else:
        a = res.x
        T = np.kron(np.ones((N, 1)), np.eye(m))
        iid = maximize_box_qp(T.T @ H @ T, T.T @ c, lo_s, hi_s, tol=tol)
        iid_delivery = iid.x
    a_iid = np.tile(iid_delivery, N)
    iid_value = float(a_iid @ H @ a_iid + c @ a_iid)
    value = float(a @ H @ a + c @ a)
    if iid_value > value and (bounds is None or per_step):
        # the IID attack is a feasible schedule (open loop, every reading): never report less
        a, value = a_iid, iid_value
    upper = max(float(res.upper_bound), value)
    gap = upper - value
    nominal_cost = q.value(d.attack_means(None).ravel())
    return NonStationaryAttack(
        delivery=a.reshape(N, m).copy(),
        expected_cost=value + const,
        nominal_cost=nominal_cost,
        cost_increase=value + const - nominal_cost,
        certified=bool(gap <= tol * max(1.0, abs(value))),
        upper_bound=upper + const,
        gap=gap,
        method=res.method,
        protocol=p,
        value=value,
        nodes=res.nodes,
        solve_time=res.solve_time,
        iid_value=iid_value,
        iid_delivery=np.asarray(iid_delivery, dtype=float).copy(),
        const=const,
        shared=shared,
        constraint=constraint,
        burn_in=burn_in,
    )


class NonStationaryPolicy:
    """State feedback attack: the first step of the optimal non-stationary schedule.

    ``policy(x)`` re-solves :func:`nonstationary_attack` from state ``x`` and returns the
    (m,) delivery means of its first step (receding horizon).  The objective is
    ``x' M(a) x`` (homogeneous of degree 2), so the optimum depends on ``x`` only through its
    direction up to sign: results are cached by the unit direction with a canonical sign,
    rounded to ``decimals`` digits (LRU, ``cache_size`` entries).  At ``x = 0`` the attack term
    vanishes and the nominal means are returned.

    For two-state plants, :meth:`precompute` solves on a grid of angles in ``[0, pi)``; with
    ``snap=True`` a call is answered from the nearest grid angle (an approximation whose
    resolution is the grid step); with ``bracket=True`` a call whose two neighbouring grid
    angles have the same first step is answered with it, and any other direction is solved
    exactly (this misses only a first step that changes and changes back within one grid
    cell); otherwise grid entries only serve exact hits and any other direction is solved
    exactly.

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    region : DetectionRegion
        The safe region.
    tol : float, optional
        Tolerance of each solve.
    cache_size : int, optional
        Largest number of cached directions (default 4096).
    decimals : int, optional
        Rounding of the unit direction used as cache key (default 10).
    snap : bool, optional
        Answer from the nearest precomputed grid angle (two-state plants, after
        :meth:`precompute`).
    bracket : bool, optional
        Answer from the grid where both neighbouring grid angles agree, else solve exactly
        (two-state plants, after :meth:`precompute`).
    constraint : str, optional
        Reading of the detection constraint (:data:`CONSTRAINTS`, see the module docstring);
        default ``"per-step"``, the behaviour above, unchanged.
    burn_in : int, optional
        Samples the monitor leaves unchecked (running-mean only, else it must be 0).
    steps : int, optional
        Run length ``T``: the monitor's last sample.  Required for horizon-mean; for
        running-mean ``None`` means every sample in the window is monitored (no end).
    max_nodes : int, optional
        Node limit of each windowed solve under the history readings (default 2000); a solve
        cut short applies its best feasible schedule and counts in :attr:`uncertified`.

    Notes
    -----
    **The running-mean and horizon-mean readings in closed loop** (:meth:`closed_loop` with
    ``delivered``; :func:`dosctl.simulate` passes it).  What the attacker knows at run step
    ``t`` (0-based; ``t`` samples realised): the current state ``x_t``, and the realised
    deliveries of its channel(s) so far, of which only the counts ``S_t`` per channel matter.
    It plans means for the window of steps ``t..t+N-1`` and constrains the *expected running
    mean of the whole run*, ``(S_t + planned means up to j)/j``, at the monitored samples
    inside its window (running-mean: ``burn_in < j <= T``, ``t < j <= t + N``; horizon-mean:
    ``j = T``, with the steps after the window allowed any mean in ``[0, 1]``), and applies
    the first step (:func:`reading_rows` gives the rows).  Monitored samples after the window
    are not looked ahead.

    **When the history makes the window infeasible** (the realised running mean is too far
    out to be brought back into ``C`` at the window's monitored samples), the attacker steers
    back at the least violation: it widens the region by the smallest ``delta`` per channel
    (running-mean units, :func:`least_violation`) that makes the window feasible, and
    maximises its cost inside the widened region; it never raises mid-simulation.
    :attr:`relaxed` counts such windows (solved ones: cache hits are not counted again) and
    :attr:`max_violation` records the largest ``delta``.

    **Speed.**  Each windowed solve is a certified polytope QP
    (:func:`dosctl.boxqp.maximize_polytope_qp`), 5-130 ms on the paper system (module
    ``dosctl.paper.reproduce``); the solver stops a node's cut loop as soon as its validated
    bound prunes the node (this changes the work, not what is certified).  Warm-starting
    HiGHS across decisions and handing a node's cuts to its children were tried and dropped:
    no clear gain, and on independent channels under TCP-like horizon-mean a warm start
    sent one decision to the node limit.  A looser ``tol`` (the reproduction
    uses ``1e-4``, ``READINGS_TOL`` of ``dosctl.paper.reproduce``) is faster still; a decision
    within ``tol`` relative of its window's optimum counts as certified.

    Answers are cached by ``(unit direction, t, S_t)`` (the constraint depends on the history
    only through ``t`` and ``S_t``); the angle grid (``snap``, ``bracket``,
    :meth:`precompute`) applies to per-step only.  ``"per-step"`` ignores ``delivered`` and
    behaves exactly as before.
    """

    def __init__(
        self,
        design: MPCDesign,
        protocol: Protocol | str,
        region: DetectionRegion,
        *,
        tol: float = 1e-6,
        cache_size: int = 4096,
        decimals: int = 10,
        snap: bool = False,
        bracket: bool = False,
        constraint: str = "per-step",
        burn_in: int = 0,
        steps: int | None = None,
        max_nodes: int = 2000,
    ) -> None:
        self.design, self.protocol = parse_design_protocol(design, protocol)
        self.region = check_region(region, self.design.plant.channel)
        self.tol = as_float("tol", tol, minimum=0.0, strict_minimum=True)
        self.cache_size = as_int("cache_size", cache_size, minimum=1)
        self.decimals = as_int("decimals", decimals, minimum=1)
        self.snap = as_bool("snap", snap)
        self.bracket = as_bool("bracket", bracket)
        self.constraint, self.burn_in = check_reading(constraint, burn_in)
        self.steps = None if steps is None else as_int("steps", steps, minimum=1)
        self.max_nodes = as_int("max_nodes", max_nodes, minimum=1)
        if self.constraint == "horizon-mean" and self.steps is None:
            raise InputError(
                "steps (the run length T) is required with constraint='horizon-mean': the "
                "constraint is on the run's mean over T samples; found None"
            )
        if self.constraint != "per-step" and (self.snap or self.bracket):
            raise InputError(
                "snap and bracket answer from an angle grid that does not know the history; "
                f"expected both False with constraint={self.constraint!r}, found "
                f"snap={self.snap}, bracket={self.bracket}"
            )
        self._cache = DirectionCache(self.cache_size, self.decimals)
        self._grid: FloatArray | None = None
        self._grid_means: FloatArray | None = None
        #: Calls whose window was infeasible and was widened (least violation).
        self.relaxed = 0
        #: Largest widening ``delta`` applied (running-mean units).
        self.max_violation = 0.0
        #: Windows solved (history readings) whose certificate did not close in max_nodes.
        self.uncertified = 0

    @property
    def hits(self) -> int:
        """Calls answered from the cache or the grid."""
        return self._cache.hits

    @property
    def misses(self) -> int:
        """Directions solved exactly."""
        return self._cache.misses

    # -------------------------------------------------------------------------- helpers
    def _nominal(self) -> FloatArray:
        return np.asarray(self.design.plant.delivery, dtype=float).copy()

    def attack(self, x: Any) -> NonStationaryAttack:
        """The full :class:`NonStationaryAttack` at state ``x`` (not cached)."""
        xv = None if x is None else as_vector("x", x, self.design.plant.n)
        return _nonstationary_attack(self.design, self.protocol, xv, self.region, tol=self.tol)

    def _solve_first(self, u: FloatArray) -> FloatArray:
        att = _nonstationary_attack(self.design, self.protocol, u, self.region, tol=self.tol)
        sched = att.delivery
        return np.asarray(sched[0], dtype=float).copy()

    # -------------------------------------------------------------------------- public
    def precompute(self, angles: int | Any = 360) -> FloatArray:
        """Solve on a grid of directions ``(cos t, sin t)`` (two-state plants only).

        Parameters
        ----------
        angles : int or array_like
            Number of equally spaced angles in ``[0, pi)`` or the angles themselves.

        Returns
        -------
        numpy.ndarray, shape (len(angles), m)
            First-step means at each grid angle.
        """
        if self.design.plant.n != 2:
            raise DimensionError(
                f"precompute needs a two-state plant (angle grid); found n = {self.design.plant.n}"
            )
        if self.constraint != "per-step":
            raise InputError(
                "precompute solves without history; it applies to constraint='per-step' only, "
                f"found constraint={self.constraint!r}"
            )
        if isinstance(angles, (int, np.integer)) and not isinstance(angles, bool):
            k = as_int("angles", int(angles), minimum=1)
            th = np.arange(k) * (np.pi / k)
        else:
            th = np.sort(np.mod(as_float_array("angles", angles).ravel(), np.pi))
        means = np.empty((th.shape[0], self.design.plant.m))
        for j, t in enumerate(th):
            u = DirectionCache.unit(np.array([np.cos(t), np.sin(t)]))
            assert u is not None
            means[j] = self._cache.lookup(u, self._solve_first)
        self._grid, self._grid_means = th, means
        return means.copy()

    def __call__(self, x: Any) -> FloatArray:
        """(m,) delivery means of the first step of the optimal schedule from state ``x``."""
        xv = as_vector("x", x, self.design.plant.n)
        u = DirectionCache.unit(xv)
        if u is None:
            return self._nominal()
        grid = self._grid is not None and self._grid_means is not None
        if (self.snap or self.bracket) and grid and self._grid is not None:
            assert self._grid_means is not None
            t = float(np.mod(np.arctan2(u[1], u[0]), np.pi))
            g = self._grid
            if self.snap:
                dist = np.abs(g - t)
                dist = np.minimum(dist, np.pi - dist)
                self._cache.hits += 1
                return self._grid_means[int(np.argmin(dist))].copy()
            j = int(np.searchsorted(g, t, side="right")) % g.shape[0]
            left, right = self._grid_means[j - 1], self._grid_means[j]
            if np.array_equal(left, right):
                self._cache.hits += 1
                return left.copy()
        return self._cache.lookup(u, self._solve_first)

    @property
    def uses_history(self) -> bool:
        """Whether the reading depends on the realised deliveries (not ``"per-step"``)."""
        return self.constraint != "per-step"

    def _window(
        self, t: int, counts: FloatArray
    ) -> tuple[FloatArray, FloatArray, float]:
        """Feasible cumulative bounds of the window at run step ``t``; widening delta (max)."""
        lo, hi = _step_bounds(self.region)
        N = self.design.horizon
        T = t + N if self.steps is None else self.steps
        L, U, J = _window_bounds(self.constraint, lo, hi, N, burn_in=self.burn_in, start=t,
                                 steps=T, delivered=counts)
        delta = least_violation(L, U, J)
        if np.any(delta > 0.0):
            L = L - J * delta[None, :]
            U = U + J * delta[None, :]
        return L, U, float(delta.max(initial=0.0))

    def _counts(self, delivered: Any, t: int, R: int) -> FloatArray:
        """Deliveries so far per realisation and channel, ``(R, c)``, from ``(R, t, m)``."""
        m = self.design.plant.m
        if delivered is None:
            if t == 0:
                D = np.zeros((R, 0, m), dtype=bool)
            else:
                raise InputError(
                    f"delivered (the realised deliveries of steps 0..{t - 1}, shape "
                    f"({R}, {t}, {m})) is required at step {t} with "
                    f"constraint={self.constraint!r}; found None"
                )
        else:
            D = np.asarray(delivered)
            if D.shape != (R, t, m):
                raise DimensionError(
                    f"delivered must have shape ({R}, {t}, {m}) at step {t}; found {D.shape}"
                )
        if self.design.plant.shared_channel:
            return np.asarray(D[:, :, :1].sum(axis=1), dtype=float)
        return np.asarray(D.sum(axis=1), dtype=float)

    def attack_at(self, x: Any, t: int = 0, delivered: Any = None) -> NonStationaryAttack:
        """The window's :class:`NonStationaryAttack` at run step ``t`` given the history.

        Parameters
        ----------
        x : array_like (n,)
            Current state.
        t : int, optional
            Run step (samples already realised).
        delivered : array_like (c,), optional
            Deliveries realised so far per channel (``c = 1`` on a shared channel); default
            none.  Ignored by ``"per-step"``.

        Returns
        -------
        NonStationaryAttack
            Schedule of the window (first row: the means applied at step ``t``).
        """
        xv = as_vector("x", x, self.design.plant.n)
        t = as_int("t", t, minimum=0)
        if self.constraint == "per-step":
            return self.attack(xv)
        c = _step_bounds(self.region)[0].shape[0]
        S = np.zeros(c) if delivered is None else as_vector("delivered", delivered, c)
        self._check_step(t)
        L, U, delta = self._window(t, S)
        if delta > 0.0:
            self.relaxed += 1
            self.max_violation = max(self.max_violation, delta)

        def solve(Lw: FloatArray, Uw: FloatArray) -> NonStationaryAttack:
            return _nonstationary_attack(self.design, self.protocol, xv, self.region,
                                         tol=self.tol, max_nodes=self.max_nodes,
                                         constraint=self.constraint, burn_in=self.burn_in,
                                         bounds=(Lw, Uw))

        try:
            att = solve(L, U)
        except InputError:
            # a window widened to the margin of feasibility that the LP tolerances reject:
            # widen by 1e-7 more (running-mean units) rather than stop the simulation
            _, _, J = _window_bounds(self.constraint, *_step_bounds(self.region),
                                     self.design.horizon, burn_in=self.burn_in, start=t,
                                     steps=t + self.design.horizon if self.steps is None
                                     else self.steps, delivered=S)
            att = solve(L - 1e-7 * J, U + 1e-7 * J)
        if not att.certified:
            self.uncertified += 1
        return att

    def _check_step(self, t: int) -> None:
        if self.steps is not None and t >= self.steps:
            raise InputError(
                f"step {t} is past the run this policy was built for (steps={self.steps}); "
                "build it with the simulation's steps"
            )

    def closed_loop(self, k: int, X: Any, delivered: Any = None) -> FloatArray:
        """:data:`dosctl.closedloop.AttackPolicy` form: means ``(R, m)`` for states ``(R, n)``.

        ``delivered`` (``(R, k, m)`` booleans, the realised deliveries of steps ``0..k-1``)
        is what :func:`dosctl.simulate` passes to a policy that accepts it; ``"per-step"``
        ignores it.
        """
        Xa = np.atleast_2d(as_float_array("X", X))
        if self.constraint == "per-step":
            return np.vstack([self(row) for row in Xa])
        k = as_int("k", k, minimum=0)
        self._check_step(k)
        S = self._counts(delivered, k, Xa.shape[0])
        out = np.empty((Xa.shape[0], self.design.plant.m))
        for r, row in enumerate(Xa):
            out[r] = self._first_with_history(row, k, S[r])
        return out

    def _first_with_history(self, x: FloatArray, t: int, S: FloatArray) -> FloatArray:
        u = DirectionCache.unit(x)
        if u is None:
            u = np.zeros_like(x)

        def solve(_key: FloatArray) -> FloatArray:
            att = self.attack_at(u, t, S)
            return np.asarray(att.delivery[0], dtype=float).copy()

        return self._cache.lookup(np.r_[u, float(t), S], solve)

    def __repr__(self) -> str:
        return (
            f"NonStationaryPolicy(protocol={self.protocol}, "
            f"shared={self.design.plant.shared_channel}, cached={len(self._cache)}, "
            f"snap={self.snap}, constraint={self.constraint!r}, burn_in={self.burn_in})"
        )
