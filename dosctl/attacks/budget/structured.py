r"""The structured families, searched on a grid and certified: IID and front-loaded.

IID: one constant mean per channel.  Front-loaded: every mean 0 for ``d`` steps, then a
constant mean ``c`` per channel (``d = 0`` is IID).

Certificate (exact monitors)
----------------------------
For a schedule that is ``0`` for ``d`` steps and ``c`` after, with ``n = T - d``:

* the expected cost ``J_d(c)`` is a polynomial of degree at most ``n`` in each coordinate of
  ``c`` (:mod:`dosctl.attacks.budget.cost`, last remark);
* channel ``i``'s alarm probability ``P_i(c_i)`` is a polynomial of degree at most ``n`` in
  ``c_i``: every path of ``n`` Bernoulli draws has probability ``prod c_i^{v}(1-c_i)^{1-v}``,
  whatever the monitor's (finite) state.  The combined ``P = 1 - prod_i (1 - P_i)`` has
  ``|d^2 P / dc_i dc_j| <= sup|P_i'| sup|P_j'|`` (``i != j``) and ``<= sup|P_i''|``.

Both are recovered exactly (up to rounding) by interpolation at ``n + 1`` Chebyshev points per
coordinate (tested against the direct computations).  With ``x = 2c - 1``, Markov's bounds
``|T_j'| <= j^2`` and ``|T_j''| <= j^2 (j^2 - 1) / 3`` on ``[-1, 1]`` turn the coefficients into
global bounds ``M_ij`` of the second derivatives.  Over a box of half-width ``r`` around ``g``
(second-order Taylor with remainder)

.. math::

    J(c) \le J(g) + r \sum_i |\partial_i J(g)| + \tfrac{r^2}{2} \sum_{ij} M^J_{ij}, \qquad
    P(c) \ge P(g) - r \sum_i |\partial_i P(g)| - \tfrac{r^2}{2} \sum_{ij} M^P_{ij}.

A box whose alarm bound exceeds ``beta`` holds no feasible point and is dropped; a box whose
cost bound is at most the best accepted value plus half the tolerance is closed; the others
are split in ``2^dim`` (:func:`_branch_and_bound`).  The largest bound over closed and
remaining boxes bounds the family's optimum, whatever the shape of ``J`` and ``P`` (plus a
rounding margin, :data:`ROUNDING`).  The value itself is the best grid node that the
**monitor's own** exact computation accepts, polished by SLSQP on the two polynomials and
re-checked exactly; the family is ``"certified"`` when bound minus value is within the
tolerance.

Monitors without an exact computation: a grid only (every drop length together), coarse
enough that all of its at most :data:`MAX_MC_CHECKS` schedules (the nominal means among them)
can be checked; the constraint is the upper end of the seeded Monte Carlo interval, and grid
schedules are checked in decreasing order of cost until one is accepted, which is then the
grid's optimum under that constraint, refined on a grid ten times finer around it; the result
is ``"local"`` (no bound).  (Checking only the costliest points of a fine grid can miss every
feasible one: delivering more than nominal alarms a two-sided monitor too, so the feasible set
is a band in the cost order, not its cheap end.)

Over 500 lines for one reason: the two structured families share one certified search (the
Chebyshev polynomials of cost and alarm, their bounds and the branch and bound on them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev as C
from scipy.optimize import minimize

from ..._validate import FloatArray
from ...monitors import AlarmProbability
from .alarm import AlarmModel
from .cost import CostModel

__all__ = ["MAX_MC_CHECKS", "ROUNDING", "FamilyResult", "accept_segment", "search_structured"]

#: Relative rounding margin added to the bounds (the interpolants agree with the direct
#: computations to about 1e-12 in the tests).
ROUNDING = 1e-9

#: Most grid schedules checked by Monte Carlo (in decreasing cost) for a monitor without an
#: exact computation (each first screened by a small Monte Carlo,
#: :meth:`~dosctl.attacks.budget.alarm.AlarmModel.screen_out`).
MAX_MC_CHECKS = 5000


@dataclass
class FamilyResult:
    """The best schedule of one family.

    Attributes
    ----------
    z : ndarray (steps, dim) or None
        Monitor-shaped means (``None``: no schedule of the family meets the budget).
    cost : float
        Exact expected cost (:func:`dosctl.expected_closed_loop_cost`).
    alarm : AlarmProbability or None
        The monitor's alarm probabilities under ``z``.
    status : str
        ``"certified"`` or ``"local"``.
    upper_bound : float
        Certified bound on the family's optimum (``nan`` without certificate; ``-inf`` when
        the certificate proves that no schedule of the family meets the budget).
    drop_steps : int
        ``d`` of the front-loaded family (0 for IID and free schedules).
    note : str
        How the value was obtained.
    seconds : float
        Wall time.
    optimised : bool
        False when the family's search could not run on this monitor and the row holds the
        best start it would have used (the free schedule against a Monte Carlo monitor).
    mixture : (ndarray (k,), ndarray (k, steps, dim)) or None
        The randomised attack's weights and deterministic schedules (``z`` is then their
        marginal means); ``None`` for a schedule of means.
    """

    z: FloatArray | None
    cost: float
    alarm: AlarmProbability | None
    status: str
    upper_bound: float
    drop_steps: int
    note: str
    seconds: float = 0.0
    optimised: bool = True
    mixture: tuple[FloatArray, FloatArray] | None = None


def _nodes(n: int) -> FloatArray:
    j = np.arange(n + 1)
    return np.asarray(0.5 * (np.cos(np.pi * (j + 0.5) / (n + 1)) + 1.0), dtype=float)


def _mode_product(T: FloatArray, M: FloatArray) -> FloatArray:
    """Apply ``M`` (r, s) along every axis of the tensor ``T`` (s, ..., s)."""
    out = T
    for ax in range(T.ndim):
        out = np.moveaxis(np.tensordot(M, out, axes=([1], [ax])), 0, ax)
    return out


def _lipschitz(coef: FloatArray) -> FloatArray:
    """``2 sum |a| j_i^2`` per axis ``i`` of a Chebyshev coefficient tensor on ``[0, 1]``."""
    a = np.abs(coef)
    out = []
    for ax in range(coef.ndim):
        j2 = np.arange(coef.shape[ax], dtype=float) ** 2
        shape = [1] * coef.ndim
        shape[ax] = -1
        out.append(2.0 * float(np.sum(a * j2.reshape(shape))))
    return np.array(out)


def _grid_tensor(values: list[FloatArray]) -> FloatArray:
    """``(b, dim)`` points of the tensor grid of per-axis values (C order)."""
    mesh = np.meshgrid(*values, indexing="ij")
    return np.stack([g.ravel() for g in mesh], axis=-1)


def _eval(coef: FloatArray, W: list[FloatArray]) -> FloatArray:
    """Values at ``b`` points of a Chebyshev tensor, given per-axis Vandermondes (b, n+1)."""
    out = np.tensordot(W[0], coef, axes=([1], [0]))  # (b, ...)
    for Wi in W[1:]:
        out = np.einsum("bj,bj...->b...", Wi, out)
    return np.asarray(out, dtype=float)


def _pad_der(coef: FloatArray, axis: int) -> FloatArray:
    """Chebyshev coefficients of the derivative along ``axis`` on ``[0, 1]``, same shape."""
    der = C.chebder(coef, axis=axis, scl=2.0)
    pad = [(0, 0)] * coef.ndim
    pad[axis] = (0, 1)
    return np.pad(der, pad)


def _curvature(coef: FloatArray) -> FloatArray:
    """Global bounds ``M_ij >= sup |d^2 f / dc_i dc_j|`` on ``[0, 1]^dim``.

    ``|T_j'| <= j^2`` and ``|T_j''| <= j^2 (j^2 - 1) / 3`` on ``[-1, 1]`` (Markov), times 2 per
    derivative for ``x = 2c - 1``.
    """
    a = np.abs(coef)
    dim = coef.ndim
    idx = [np.arange(s, dtype=float) for s in coef.shape]
    M = np.zeros((dim, dim))
    for i in range(dim):
        for k in range(dim):
            w = np.ones(coef.shape)
            for ax in {i, k}:
                shape = [1] * dim
                shape[ax] = -1
                j2 = idx[ax] ** 2
                fac = j2 * (j2 - 1.0) / 3.0 if (ax == i == k) else j2
                w = w * fac.reshape(shape)
            M[i, k] = 4.0 * float(np.sum(a * w))
    return M


class _Polys:
    """Chebyshev expansions of cost and per-channel alarm for one drop length ``d``."""

    def __init__(
        self, cost: CostModel, alarm: AlarmModel, d: int, start: FloatArray, pre: float
    ) -> None:
        T = cost.steps
        self.d, self.n = d, T - d
        n, dim = self.n, alarm.dim
        self.dim = dim
        x = _nodes(n)
        Vinv = np.linalg.inv(C.chebvander(2.0 * x - 1.0, n))
        pts = _grid_tensor([x] * dim)
        vals = cost.constant_costs(cost.table(pts), n, start) + pre
        self.cost_coef = _mode_product(vals.reshape((n + 1,) * dim), Vinv)
        self.cost_der = [_pad_der(self.cost_coef, i) for i in range(dim)]
        self.MJ = _curvature(self.cost_coef)
        self.alarm_coef = []
        sched = np.concatenate([np.zeros((x.size, d)), np.repeat(x[:, None], n, axis=1)], 1)
        for i in range(dim):
            a = alarm.channel_batch(i, sched)
            assert a is not None
            self.alarm_coef.append(Vinv @ a)
        self.alarm_der = [_pad_der(b, 0) for b in self.alarm_coef]
        LP = np.array([_lipschitz(b)[0] for b in self.alarm_coef])
        self.MP = np.outer(LP, LP)
        for i, b in enumerate(self.alarm_coef):
            self.MP[i, i] = _curvature(b)[0, 0]
        self.tolJ = ROUNDING * (1.0 + float(np.sum(np.abs(self.cost_coef))))

    def evaluate(self, c: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Cost, its gradient, combined alarm and its gradient at points ``c`` (b, dim)."""
        c = np.atleast_2d(np.asarray(c, dtype=float))
        W = [C.chebvander(2.0 * c[:, i] - 1.0, self.n) for i in range(self.dim)]
        J = _eval(self.cost_coef, W)
        dJ = np.stack([_eval(g, W) for g in self.cost_der], axis=-1)
        Pi = np.stack([W[i] @ b for i, b in enumerate(self.alarm_coef)], axis=-1)
        dPi = np.stack([W[i] @ b for i, b in enumerate(self.alarm_der)], axis=-1)
        S = 1.0 - np.clip(Pi, 0.0, 1.0)
        P = 1.0 - np.prod(S, axis=-1)
        dP = np.stack(
            [dPi[:, i] * np.prod(np.delete(S, i, axis=-1), axis=-1) for i in range(self.dim)],
            axis=-1,
        )
        return J, dJ, P, dP

    def cost_at(self, c: FloatArray) -> float:
        return float(self.evaluate(c)[0][0])

    def cost_grad(self, c: FloatArray) -> FloatArray:
        return np.asarray(self.evaluate(c)[1][0], dtype=float)

    def alarm_at(self, c: FloatArray) -> tuple[float, FloatArray]:
        _, _, P, dP = self.evaluate(c)
        return float(P[0]), np.asarray(dP[0], dtype=float)

    def bounds(
        self, c: FloatArray, r: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Cost upper and alarm lower bounds over boxes of half-width ``r`` centred at ``c``.

        Second-order Taylor with the global curvature bounds; also the centre values.
        """
        J, dJ, P, dP = self.evaluate(c)
        quad_J = 0.5 * float(np.sum(self.MJ)) * r * r
        quad_P = 0.5 * float(np.sum(self.MP)) * r * r
        ub = J + np.sum(np.abs(dJ), axis=-1) * r + quad_J + self.tolJ
        lb = P - np.sum(np.abs(dP), axis=-1) * r - quad_P - ROUNDING
        return ub, lb, J, P


def _branch_and_bound(
    poly: _Polys, budget: float, incumbent: float, tol: float, cells: int, max_cells: int,
    max_levels: int,
) -> tuple[float, FloatArray | None]:
    """Certified upper bound of ``J_d`` over ``{c : P(c) <= budget}`` by box subdivision.

    Boxes whose cost bound is at most ``incumbent + tol / 2`` are closed (their bound
    recorded); boxes whose alarm lower bound exceeds the budget are dropped; the rest are
    split in ``2^dim``.  Returns the bound (``-inf`` when every box is infeasible) and the
    best centre accepted by the polynomials with cost above ``incumbent`` (or ``None``).
    """
    dim = poly.dim
    h = 1.0 / cells
    g = (np.arange(cells) + 0.5) * h
    centres = _grid_tensor([g] * dim)
    r = h / 2
    closed = -np.inf
    better: FloatArray | None = None
    best_val = incumbent
    offsets = _grid_tensor([np.array([-0.5, 0.5])] * dim)
    for level in range(max_levels + 1):
        ub, lb, J, P = poly.bounds(centres, r)
        ok = P <= budget - ROUNDING
        if np.any(ok & (J > best_val)):
            k = int(np.argmax(np.where(ok, J, -np.inf)))
            best_val, better = float(J[k]), centres[k].copy()
        keep = lb <= budget
        done = keep & (ub <= incumbent + tol / 2)
        if np.any(done):
            closed = max(closed, float(ub[done].max()))
        open_ = keep & ~done
        if not np.any(open_):
            return closed, better
        if level == max_levels or open_.sum() * 2**dim > max_cells:
            return max(closed, float(ub[open_].max())), better
        centres = (centres[open_][:, None, :] + offsets[None] * r).reshape(-1, dim)
        r /= 2
    return closed, better  # pragma: no cover - the loop returns


def _schedule(d: int, c: FloatArray, steps: int) -> FloatArray:
    z = np.empty((steps, c.size))
    z[:d] = 0.0
    z[d:] = c
    return z


def _refine(poly: _Polys, c0: FloatArray, budget: float) -> FloatArray:
    """SLSQP on the two polynomials from the grid node ``c0`` (a polish, checked after)."""
    if poly.n == 0:
        return c0
    scale = max(1.0, abs(poly.cost_at(c0)))
    cons = []
    if budget < 1.0:
        cons.append(
            {
                "type": "ineq",
                "fun": lambda c: (budget - poly.alarm_at(c)[0]) * 1e3,
                "jac": lambda c: -poly.alarm_at(c)[1] * 1e3,
            }
        )
    res = minimize(
        lambda c: -poly.cost_at(c) / scale,
        c0,
        jac=lambda c: -poly.cost_grad(c) / scale,
        bounds=[(0.0, 1.0)] * poly.dim,
        constraints=cons,
        method="SLSQP",
        options={"maxiter": 100, "ftol": 1e-14},
    )
    return np.clip(np.asarray(res.x, dtype=float), 0.0, 1.0)


def accept_segment(
    cost: CostModel, alarm: AlarmModel, budget: float, z_start: FloatArray, z_end: FloatArray
) -> tuple[FloatArray, float, AlarmProbability] | None:
    """The best of ``z_start`` and ``z_end`` that the monitor accepts (exact or MC bound).

    ``None`` when ``z_start`` breaks the budget.  When ``z_end`` breaks it, the segment from
    ``z_start`` is bisected (40 halvings) and its last accepted point kept instead: the
    returned schedule is always accepted by the monitor's own computation.
    """
    out = []
    ap0 = alarm.evaluate(z_start)
    if alarm.bound(ap0) > budget:
        return None
    out.append((z_start, cost.reference_cost(cost.table(z_start)), ap0))
    ap1 = alarm.evaluate(z_end)
    if alarm.bound(ap1) <= budget:
        out.append((z_end, cost.reference_cost(cost.table(z_end)), ap1))
    else:
        lo, hi = 0.0, 1.0
        best = None
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            zm = z_start + mid * (z_end - z_start)
            apm = alarm.evaluate(zm)
            if alarm.bound(apm) <= budget:
                lo, best = mid, (zm, apm)
            else:
                hi = mid
        if best is not None:
            out.append((best[0], cost.reference_cost(cost.table(best[0])), best[1]))
    return max(out, key=lambda t: t[1])


def _accept(
    cost: CostModel, alarm: AlarmModel, budget: float, d: int, c_node: FloatArray,
    c_ref: FloatArray,
) -> tuple[FloatArray, float, AlarmProbability] | None:
    """:func:`accept_segment` between the front-loaded schedules of ``c_node`` and ``c_ref``."""
    T = cost.steps
    return accept_segment(cost, alarm, budget, _schedule(d, c_node, T), _schedule(d, c_ref, T))


def _mc_grid(grid: int, dim: int, n_drops: int) -> FloatArray:
    """Per-channel grid of the Monte Carlo search: at most :data:`MAX_MC_CHECKS` points in all."""
    k = int((MAX_MC_CHECKS / max(n_drops, 1)) ** (1.0 / dim))
    return np.linspace(0.0, 1.0, max(2, min(grid, k)))


def _mc_pool(
    cost: CostModel, d: int, pts: FloatArray, start: FloatArray, pre: float
) -> list[tuple[float, int, FloatArray]]:
    """``(cost, d, c)`` of the schedules ``0`` for ``d`` steps then ``c``, for each row ``c``."""
    vals = cost.constant_costs(cost.table(pts), cost.steps - d, start) + pre
    return [(float(v), d, c) for v, c in zip(vals, pts, strict=True)]


def _first_accepted(
    cost: CostModel,
    alarm: AlarmModel,
    budget: float,
    pool: list[tuple[float, int, FloatArray]],
    T: int,
) -> tuple[FloatArray, float, AlarmProbability, int] | None:
    """The costliest schedule of ``pool`` whose Monte Carlo bound meets ``budget``."""
    for _, d, c in sorted(pool, key=lambda t: -t[0])[:MAX_MC_CHECKS]:
        z = _schedule(d, c, T)
        if alarm.screen_out(z, budget):
            continue
        ap = alarm.evaluate(z)
        if alarm.bound(ap) <= budget:
            return z, cost.reference_cost(cost.table(z)), ap, d
    return None


def search_structured(
    cost: CostModel,
    alarm: AlarmModel,
    budget: float,
    drops: list[int],
    grid: int,
    certify_tol: float,
    extra: list[FloatArray] | None = None,
    *,
    max_cells: int = 200_000,
    max_levels: int = 40,
) -> FamilyResult:
    """The best schedule ``0`` for ``d`` steps then ``c``, over ``d`` in ``drops`` and ``c``.

    Parameters
    ----------
    cost, alarm : CostModel, AlarmModel
        Objective and constraint.
    budget : float
        ``beta``.
    drops : list of int
        Drop lengths ``d`` (``[0]``: the IID family).
    grid : int
        Grid points per channel of ``c`` on ``[0, 1]`` (search grid; the certificate starts
        from boxes of the same size and subdivides).
    certify_tol : float
        Largest ``upper_bound - cost`` for ``"certified"``.
    extra : list of ndarray, optional
        Further candidate schedules ``(steps, dim)`` (e.g. the paper's IID attack), kept if the
        monitor accepts them.
    max_cells, max_levels : int, optional
        Limits of the subdivision (the bound stays valid when they bind, only looser).

    Returns
    -------
    FamilyResult
    """
    T, dim = cost.steps, alarm.dim
    cands: list[tuple[FloatArray, float, AlarmProbability, int]] = []
    for z in extra or []:
        ap = alarm.evaluate(z)
        if alarm.bound(ap) <= budget:
            cands.append((z, cost.reference_cost(cost.table(z)), ap, 0))
    exact = alarm.exact and all(alarm.channel(i, np.zeros(T)) is not None for i in range(dim))
    g = np.linspace(0.0, 1.0, grid)
    g_mc = _mc_grid(grid, dim, len(drops))
    zeros = np.zeros((1, max(drops), cost.m))
    polys: dict[int, _Polys] = {}
    allzero_value = -np.inf
    per_d = []
    mc_pool: list[tuple[float, int, FloatArray]] = []
    for d in drops:
        if d > 0:
            S_d, pre_arr = cost.prefix(zeros[:, :d])
            start, pre = S_d[0], float(pre_arr[0])
        else:
            start, pre = cost.S0, 0.0
        if d == T:
            z = np.zeros((T, dim))
            ap = alarm.evaluate(z)
            if alarm.bound(ap) <= budget:
                allzero_value = cost.reference_cost(cost.table(z))
                cands.append((z, allzero_value, ap, d))
            continue
        if exact:
            poly = _Polys(cost, alarm, d, start, pre)
            polys[d] = poly
            pts = _grid_tensor([g] * dim)
            J, _, P, _ = poly.evaluate(pts)
            feas = P <= budget - ROUNDING
            if not np.any(feas):
                continue
            Jf = np.where(feas, J, -np.inf)
            order = np.argsort(Jf)[::-1][:5]
            per_d.append((float(Jf[order[0]]), d, pts[order]))
        else:
            mc_pool.extend(_mc_pool(cost, d, _grid_tensor([g_mc] * dim), start, pre))
    if not exact:
        # the grid's best point accepted by the Monte Carlo bound, checked in decreasing cost
        # on a grid coarse enough that every point can be checked (the feasible set is not an
        # upper set of the cost: delivering more than nominal alarms too), with the nominal
        # means among them; then a grid ten times finer around the accepted point
        if 0 in drops:
            c_nom = np.asarray(alarm.monitor.nominal, dtype=float).reshape(1, dim)
            mc_pool.extend(_mc_pool(cost, 0, c_nom, cost.S0, 0.0))
        found = _first_accepted(cost, alarm, budget, mc_pool, T)
        if found is not None:
            cands.append(found)
            z0, v0, _, d0 = found
            h = float(g_mc[1] - g_mc[0])
            fine = _grid_tensor([np.unique(np.clip(z0[-1, i] + h * np.linspace(-1.0, 1.0, 21),
                                                   0.0, 1.0)) for i in range(dim)])
            if d0 > 0:
                S_d, pre_arr = cost.prefix(zeros[:, :d0])
                start0, pre0 = S_d[0], float(pre_arr[0])
            else:
                start0, pre0 = cost.S0, 0.0
            finer = [t for t in _mc_pool(cost, d0, fine, start0, pre0) if t[0] > v0]
            refined = _first_accepted(cost, alarm, budget, finer, T)
            if refined is not None:
                cands.append(refined)
    per_d.sort(key=lambda t: -t[0])

    def polish(d: int, nodes: FloatArray) -> None:
        for c_node in nodes:
            got = _accept(cost, alarm, budget, d, c_node, _refine(polys[d], c_node, budget))
            if got is not None:
                cands.append((*got, d))
                return

    for _, d, nodes in per_d[:3]:
        polish(d, nodes)
    if not exact:
        if not cands:
            return FamilyResult(None, np.nan, None, "local", np.nan, 0,
                                "no schedule of the grid meets the budget (Monte Carlo)")
        z, val, ap, d = max(cands, key=lambda t: t[1])
        return FamilyResult(z, val, ap, "local", np.nan, d,
                            f"grid {grid}/channel, Monte Carlo upper bound as constraint")
    # certificate: subdivide, each drop length, against the best accepted value
    upper = allzero_value
    for d, poly in polys.items():
        while True:
            inc = max((t[1] for t in cands), default=-np.inf)
            ub, better = _branch_and_bound(
                poly, budget, inc, certify_tol, grid - 1, max_cells, max_levels
            )
            if better is None:
                break
            before = len(cands)
            polish(d, better[None])
            if len(cands) == before or cands[-1][1] <= inc:
                break
        upper = max(upper, ub)
    if not cands:
        proven = upper == -np.inf
        return FamilyResult(None, np.nan, None, "certified" if proven else "local", upper, 0,
                            "no schedule of the family meets the budget"
                            + (" (proved by the bound)" if proven else ""))
    z, val, ap, d = max(cands, key=lambda t: t[1])
    upper = max(upper, val)
    certified = upper - val <= certify_tol
    return FamilyResult(z, val, ap, "certified" if certified else "local", upper, d,
                        f"grid {grid}/channel, certified bound by subdivision")
