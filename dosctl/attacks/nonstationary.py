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
)
from ..boxqp import BoxQPResult, maximize_box_qp, maximize_polytope_qp
from ..boxqp.solve import _single_thread_blas
from ..model.design import MPCDesign
from ..model.protocols import Protocol
from ..monitors.detection import DetectionRegion
from .budget.refine import quad_max_on
from .problem import (
    READINGS,
    AttackProblem,
    RegionConstraint,
    check_reading,
    register,
    solver_options,
)
from .readings import _step_bounds, _window_bounds, least_violation, reading_rows, step_bounds
from .result import Attack

__all__ = [
    "CONSTRAINTS",
    "NonStationaryAttack",
    "check_reading",
    "least_violation",
    "nonstationary_attack",
    "reading_rows",
    "step_bounds",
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
        ``gap <= tol * max(1, |expected_cost|)``: the gap is within the tolerance of the cost
        reported (not of the attack term, which can be orders of magnitude larger).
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


def _solve_cumulative(
    Hv: FloatArray,
    cv: FloatArray,
    L: FloatArray,
    U: FloatArray,
    *,
    tol: float,
    max_nodes: int,
    time_limit: float | None,
    offset: float = 0.0,
) -> BoxQPResult:
    r"""Maximise ``a'Hv a + cv'a`` over a reading's polytope, in cumulative variables.

    With ``s_k = a_1 + ... + a_k`` per channel (``a = D s``, ``D`` the first difference), the
    reading's rows are bounds on ``s`` (``[L, U]`` intersected with ``[0, k]``) and the box
    ``0 <= a <= 1`` becomes the increment rows ``0 <= s_k - s_{k-1} <= 1``: the same polytope,
    on which the McCormick envelopes of :func:`dosctl.boxqp.maximize_polytope_qp` are far
    tighter.  The optimum is mapped back to ``a`` (clipped to ``[0, 1]``, a rounding-level
    change) and the bound is widened by ``1e-12`` relative for the change of variables.
    ``offset`` is the attack's constant: the tolerance is relative to the cost.
    """
    with _single_thread_blas():  # the change of basis too: a second thread only costs CPU
        return _cumulative(Hv, cv, L, U, tol=tol, max_nodes=max_nodes, time_limit=time_limit,
                           offset=offset)


def _cumulative(
    Hv: FloatArray, cv: FloatArray, L: FloatArray, U: FloatArray, *, tol: float,
    max_nodes: int, time_limit: float | None, offset: float
) -> BoxQPResult:
    """:func:`_solve_cumulative` inside one BLAS thread."""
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
                               max_nodes=max_nodes, time_limit=time_limit, offset=offset)
    a = np.clip(D @ res.x, 0.0, 1.0)
    val = float(a @ Hv @ a + cv @ a)
    upper = max(res.upper_bound + 1e-12 * max(1.0, abs(res.upper_bound)), val)
    return BoxQPResult(x=a, value=val, upper_bound=upper, gap=upper - val,
                       certified=bool(upper - val <= tol * max(1.0, abs(val + offset))),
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
        A region that does not fit the plant's channel (:func:`dosctl.check_region`).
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
    tol, max_nodes, time_limit = solver_options(tol, max_nodes, time_limit)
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
    if not per_step and bounds is None:
        L, U, _ = _window_bounds(constraint, lo_s, hi_s, N, burn_in=burn_in)
    elif not per_step:
        L, U = bounds  # type: ignore[misc]

    # the solver's tolerance is relative to the cost the user reads (the attack term a'Ha +
    # c'a plus const), so that "certified" means the gap is within tol of the reported cost:
    # tighter than the attack term's where the cost is the smaller (unstable plants, long
    # horizons), looser where the attack term is a small part of the cost
    if per_step:
        res = maximize_box_qp(Hv, cv, np.tile(lo_s, N), np.tile(hi_s, N), tol=tol,
                              max_nodes=max_nodes, time_limit=time_limit, offset=const)
    else:
        res = _solve_cumulative(Hv, cv, L, U, tol=tol, max_nodes=max_nodes,
                                time_limit=time_limit, offset=const)
    if shared:
        a = np.repeat(res.x, m)
        t_iid = quad_max_on(float(Hv.sum()), float(cv.sum()), float(lo_s[0]), float(hi_s[0]))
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
        certified=bool(gap <= tol * max(1.0, abs(value + const))),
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
