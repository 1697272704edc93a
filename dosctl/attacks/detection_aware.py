r"""Detection-aware IID attacks: the exact alarm probability as the attacker's constraint.

Beyond the paper.  The paper's detection constraint (labels ``eq:region``, ``eq:UDP-opt``,
``eq:TCP-opt``) asks that the attack *mean* lies in ``C(M, L)``.  The running-mean test of
``eq:region`` is random, though: with the region as printed it alarms at ``k = 1`` with
probability one (the running mean is 0 or 1), it keeps a large false-alarm probability under a
burn-in (0.78 by step 50 with burn-in 10 for ``mu = 0.7``, ``eps = 0.1``), and an attack on the
region's boundary is caught about half the time or more.  "Undetectable in expectation" is not
undetected (``NOTES.md`` section 2).

This module replaces the mean constraint by the **exact probability of an alarm** by step
``steps`` under IID deliveries with means ``alpha``
(:func:`dosctl.detection.alarm_probability`, dynamic programming over delivery counts), and
maximises the paper's expected horizon cost (:meth:`dosctl.MPCDesign.expected_cost`: labels
``eq11``/``eq:basic`` for UDP-like, ``eq:31`` for TCP-like) over IID attacks:

.. math::

    \max_{\alpha \in [0, 1]^d} J_A(\alpha) \quad \text{s.t.} \quad
    P_\alpha(\text{alarm by step } T) \le \delta
    \quad (\text{or } \le P_\mu(\text{alarm by } T) + \delta \text{ with } ``relative=True``).

``d = 1`` on a shared channel (one mean for all inputs and steps) and ``d = m`` (one mean per
channel, constant over the horizon) with independent channels.

Method
------
*Separability.*  Channels are independent, so
:math:`P(\text{no alarm}) = \prod_i P_i(\text{no alarm} \mid \alpha_i)`; each channel's alarm
probability depends on its own mean only.  Under IID deliveries it is an explicit polynomial in
that mean, :math:`P_i(\alpha_i) = \sum_{(k, c)} N_{k,c}\,\alpha_i^c (1-\alpha_i)^{k-c}` with
:math:`N_{k,c}` the number of count paths that first leave the integer bounds at step ``k``
with count ``c`` (a few terms per step, computed once by the recursion of
:func:`~dosctl.detection.alarm_probability` on the same bounds; agreement to ``1e-15`` is
tested).  It is tabulated on a grid of each ``alpha_i`` (``grid`` equispaced points on
``[0, 1]`` plus the nominal mean ``mu_i``).

*Grid search.*  The product grid (``m <= 3``) is searched exhaustively: combined alarm
probability ``-expm1(sum_i log1p(-P_i))`` (the formula of
:func:`~dosctl.detection.alarm_probability`) and the expected cost, a quadratic in ``alpha``
(:meth:`dosctl.MPCDesign.attack_quadratic` reduced to ``alpha``), on every grid point.  The
best feasible point is **exactly** the optimum over the grid (``refine=False`` returns it).

*Refinement* (``refine=True``). (i) Coordinate ascent: for one channel, the others fixed, the
feasible set of ``alpha_i`` is read off the tabulated grid as runs of feasible points; the ends
of each run are located by bisection (done as multisection, 65 points a pass) on the exact
alarm probability between a feasible and an infeasible grid neighbour -- the invariant
"feasible end / infeasible end" holds whatever the shape of the function, so the point returned
is always feasible -- and the one-dimensional quadratic is maximised exactly on each interval
(ends and stationary point). On a shared channel this alone gives the optimum up to the
bisection tolerance and the grid's resolution of feasible islands. (ii) With independent
channels coordinate ascent stops on a curved constraint boundary, where only a joint move
helps; SLSQP then follows the binding constraint (exact gradients of the cost and of the
polynomials), and the last feasible point of the segment to its answer is kept if it improves
the cost; (i) and (ii) alternate. The refinement starts from the grid optimum and from the next
best local maxima of the grid (up to 5, not in neighbouring cells), so that a better basin along
a flat boundary is not missed. Every step keeps feasibility and never lowers the cost: the
result is at least the grid optimum. It is a local refinement: two basins whose values differ
by less than the grid's error can still be ranked wrongly (never seen in the tests, where the
result is at least the optimum of a grid eight times finer).

*Shape of the alarm probability (checked, not assumed).*  The refinement needs only that the
feasible set has no hole or island narrower than the grid spacing.  Under that the feasible
set of every channel is an interval when the alarm probability is unimodal in ``alpha_i``
(non-increasing up to its minimiser, non-decreasing after it).  This is checked numerically on
every grid and reported as :attr:`DetectionAwareAttack.alarm_unimodal`; for the paper system it
holds.  Note that the minimiser need not be the nominal mean: the count bounds are integers,
so the least-detectable mean can sit off ``mu`` (``0.705`` rather than ``0.7`` on the paper's
shared channel with burn-in 10, 50 steps).  Non-unimodal tables are handled too (every feasible
run is examined); only the interval guarantee is lost.

*Feasibility tolerance.*  The search (grid and bisection) uses the strict test
``alarm <= limit`` on the per-channel probabilities combined as
``-expm1(sum_i log1p(-P_i))``; with ``relative=True`` the false-alarm probability in the limit
is combined the same way, so the nominal means are always feasible.  The attack returned is
re-checked with :func:`~dosctl.detection.alarm_probability` on the full region, which combines
the channels inside one call and can differ in the last bits: it is declared feasible when
that probability is at most the limit plus :data:`ALARM_TOL` (``1e-12``).  The tolerance is
never used to move the attack: the search itself is strict.  If no grid point meets the
budget, :attr:`DetectionAwareAttack.feasible` is ``False`` and the **least-detectable** grid
point (per channel the grid minimiser of its alarm probability, by separability) is returned.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.ndimage import maximum_filter
from scipy.optimize import minimize
from scipy.special import xlogy

from .._validate import FloatArray, as_float_array, as_int, ensure_instance
from ..design import MPCDesign
from ..detection import DetectionRegion, EpsilonSchedule, Monitor, alarm_probability
from ..errors import DimensionError, InputError, ProbabilityError
from ..protocols import Protocol, as_protocol

__all__ = [
    "ALARM_TOL",
    "BISECTION_TOL",
    "MAX_CHANNELS",
    "MAX_GRID_POINTS",
    "DetectionAwareAttack",
    "detection_aware_attack",
    "detection_tradeoff",
]

#: Absolute slack of the final full-region check (module notes, "Feasibility tolerance").
ALARM_TOL = 1e-12

#: Width of the bracket at which the bisection on the binding constraint stops.
BISECTION_TOL = 1e-12

#: Largest number of independent channels of the exhaustive product-grid search.
MAX_CHANNELS = 3

#: Largest number of points of the product grid (memory bound of the exhaustive search).
MAX_GRID_POINTS = 20_000_000

_MAX_SWEEPS = 50
_SWEEP_RTOL = 1e-9
_SECTION_POINTS = 65
_BOUNDARY_ROUNDS = 5
_STARTS = 6
_START_SEPARATION = 1


# =========================================================================== result
@dataclass(frozen=True)
class DetectionAwareAttack:
    """An IID attack maximising the expected cost under an alarm-probability budget.

    Attributes
    ----------
    delivery : float or ndarray, shape (m,)
        True delivery means of the attack: a float on a shared channel, one per channel with
        independent channels (constant over the horizon).
    value : float
        Expected horizon cost of the attack, :meth:`dosctl.MPCDesign.expected_cost` (labels
        ``eq11``/``eq:basic`` UDP-like, ``eq:31`` TCP-like).
    nominal_cost : float
        Expected horizon cost at the nominal means.
    cost_increase : float
        ``value - nominal_cost``.
    alarm_probability : float
        Exact probability that the monitor of ``eq:region`` has alarmed by step ``steps``
        under the attack (:func:`dosctl.detection.alarm_probability`, full region).
    false_alarm_probability : float
        The same at the nominal means (:func:`dosctl.detection.false_alarm_probability`).
    budget : float
        The budget ``delta`` in ``[0, 1]``.
    relative : bool
        ``True`` when ``budget`` is an excess over the false-alarm probability.
    alarm_limit : float
        The limit the attack must respect: ``budget``, or ``min(1, false_alarm_probability +
        budget)`` when ``relative``.
    feasible : bool
        ``True`` when ``alarm_probability <= alarm_limit + ALARM_TOL`` (module notes).  When no
        grid point meets the budget the least-detectable grid point is returned with
        ``feasible=False``.
    grid_value : float
        Best expected cost over the grid (before refinement; equals ``value`` with
        ``refine=False``).
    alarm_unimodal : bool
        Whether every channel's tabulated alarm probability is non-increasing up to its
        minimiser and non-decreasing after it (module notes).
    protocol : Protocol
        Operator's protocol.
    steps, burn_in : int
        Monitor horizon and burn-in.
    """

    delivery: float | FloatArray
    value: float
    nominal_cost: float
    cost_increase: float
    alarm_probability: float
    false_alarm_probability: float
    budget: float
    relative: bool
    alarm_limit: float
    feasible: bool
    grid_value: float
    alarm_unimodal: bool
    protocol: Protocol
    steps: int
    burn_in: int

    @property
    def excess_alarm_probability(self) -> float:
        """``alarm_probability - false_alarm_probability``."""
        return self.alarm_probability - self.false_alarm_probability

    @property
    def slack(self) -> float:
        """``alarm_limit - alarm_probability``: about 0 when the budget binds, < 0 if infeasible."""
        return self.alarm_limit - self.alarm_probability

    def as_dict(self) -> dict[str, Any]:
        """Flat dictionary of the result (``delivery`` split as ``delivery_i``)."""
        d = np.atleast_1d(np.asarray(self.delivery, dtype=float))
        out: dict[str, Any] = {"protocol": self.protocol.value, "budget": self.budget}
        out["relative"] = self.relative
        out["alarm_limit"] = self.alarm_limit
        if isinstance(self.delivery, float):
            out["delivery"] = self.delivery
        else:
            for i, v in enumerate(d):
                out[f"delivery_{i}"] = float(v)
        out.update(
            value=self.value,
            nominal_cost=self.nominal_cost,
            cost_increase=self.cost_increase,
            alarm_probability=self.alarm_probability,
            false_alarm_probability=self.false_alarm_probability,
            excess_alarm_probability=self.excess_alarm_probability,
            feasible=self.feasible,
        )
        return out

    def to_pandas(self) -> pd.DataFrame:
        """One-row table of the result.

        Returns
        -------
        pandas.DataFrame
            Columns ``protocol``, ``budget``, ``relative``, ``alarm_limit``, ``delivery`` (shared
            channel) or ``delivery_0 .. delivery_{m-1}``, ``value``, ``nominal_cost``,
            ``cost_increase``, ``alarm_probability``, ``false_alarm_probability``,
            ``excess_alarm_probability``, ``feasible``.
        """
        return pd.DataFrame([self.as_dict()])


# =========================================================================== helpers
def _check_budget(budget: Any) -> float:
    if isinstance(budget, bool):
        raise InputError(f"budget must be a number in [0, 1]; found {budget!r}")
    b = as_float_array("budget", budget)
    if b.ndim != 0:
        raise DimensionError(f"budget must be a scalar in [0, 1]; found shape {b.shape}")
    value = float(b)
    if not 0.0 <= value <= 1.0:
        raise ProbabilityError(
            f"budget must lie in [0, 1] (a probability of alarm); found {value:.6g}"
        )
    return value


def _channel_grid(mu: float, grid: int) -> FloatArray:
    """``grid`` equispaced points on ``[0, 1]`` plus the nominal mean ``mu``, sorted, unique."""
    g = np.linspace(0.0, 1.0, grid)
    return np.unique(np.concatenate([g, [mu]]))


class _AlarmPolynomial:
    r"""The alarm probability of one channel as an explicit polynomial in its IID mean.

    Under IID deliveries with mean ``p`` every delivery path reaching count ``c`` at step
    ``k`` has probability :math:`p^c (1-p)^{k-c}`, so the recursion of
    :func:`dosctl.detection.alarm_probability` factorises:

    .. math:: P(\text{alarm by } T) = \sum_{(k, c)} N_{k,c}\, p^c (1-p)^{k-c},

    where :math:`N_{k,c}` is the number of paths that stay inside the count bounds of the
    steps before ``k`` and leave them at step ``k`` with count ``c`` (at most a few pairs per
    step).  The path counts are computed once, in log space (no overflow for long runs), by
    the same recursion on the integer count bounds of
    :meth:`dosctl.detection.Monitor.count_bounds`; a sum of positive terms then gives the
    probability at any ``p`` (and its derivative) in microseconds.  Agreement with
    :func:`~dosctl.detection.alarm_probability` is checked in the tests.
    """

    def __init__(self, lo: NDArray[np.int64], hi: NDArray[np.int64], burn_in: int) -> None:
        steps = int(lo.shape[0])
        logf = np.zeros(1)  # log #paths at count c after k steps that have not alarmed
        ks: list[NDArray[np.int64]] = []
        cs: list[NDArray[np.int64]] = []
        ws: list[FloatArray] = []
        for k in range(1, steps + 1):
            new = np.full(k + 1, -np.inf)
            new[:k] = logf
            new[1:] = np.logaddexp(new[1:], logf)
            if k > burn_in:
                c = np.arange(k + 1)
                outside = (c < lo[k - 1]) | (c > hi[k - 1])
                sel = outside & np.isfinite(new)
                ks.append(np.full(int(sel.sum()), k, dtype=np.int64))
                cs.append(c[sel].astype(np.int64))
                ws.append(new[sel])
                new[outside] = -np.inf
            logf = new
        self.k = np.concatenate(ks) if ks else np.zeros(0, dtype=np.int64)
        self.c = np.concatenate(cs) if cs else np.zeros(0, dtype=np.int64)
        self.logn = np.concatenate(ws) if ws else np.zeros(0)
        self.d = self.k - self.c
        self.cf = self.c.astype(float)
        self.df = self.d.astype(float)

    def scalar(self, p: float) -> float:
        """Alarm probability at one mean ``p`` (fast path of :meth:`__call__`)."""
        if self.k.size == 0:
            return 0.0
        if 0.0 < p < 1.0:
            t = self.logn + self.cf * math.log(p) + self.df * math.log1p(-p)
            return min(max(float(np.exp(t).sum()), 0.0), 1.0) + 0.0
        return float(self(np.array([p]))[0])

    def __call__(self, p: FloatArray) -> FloatArray:
        """Alarm probability at each mean of ``p`` (1-D array)."""
        pp = np.asarray(p, dtype=float).reshape(-1, 1)
        if self.k.size == 0:
            return np.zeros(pp.shape[0])
        with np.errstate(divide="ignore"):
            t = self.logn + xlogy(self.c, pp) + xlogy(self.d, 1.0 - pp)
        return np.clip(np.exp(t).sum(axis=1), 0.0, 1.0) + 0.0

    def derivative(self, p: FloatArray) -> FloatArray:
        """Derivative of the alarm probability at each mean of ``p`` (1-D array)."""
        pp = np.asarray(p, dtype=float).reshape(-1, 1)
        if self.k.size == 0:
            return np.zeros(pp.shape[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(
                self.c > 0,
                np.exp(
                    self.logn
                    + np.log(np.maximum(self.c, 1))
                    + xlogy(np.maximum(self.c - 1, 0), pp)
                    + xlogy(self.d, 1.0 - pp)
                ),
                0.0,
            )
            down = np.where(
                self.d > 0,
                np.exp(
                    self.logn
                    + np.log(np.maximum(self.d, 1))
                    + xlogy(self.c, pp)
                    + xlogy(np.maximum(self.d - 1, 0), 1.0 - pp)
                ),
                0.0,
            )
        return np.asarray((up - down).sum(axis=1), dtype=float)


@lru_cache(maxsize=256)
def _polynomial_cached(lo_bytes: bytes, hi_bytes: bytes, burn_in: int) -> _AlarmPolynomial:
    lo = np.frombuffer(lo_bytes, dtype=np.int64)
    hi = np.frombuffer(hi_bytes, dtype=np.int64)
    return _AlarmPolynomial(lo, hi, burn_in)


class _Channel:
    """One channel of the monitor: its 1-D region, count bounds and alarm table."""

    def __init__(self, mu: float, eps: FloatArray, steps: int, burn_in: int, grid: int) -> None:
        self.mu = mu
        self.eps = np.ascontiguousarray(eps, dtype=float)
        self.steps = steps
        self.burn_in = burn_in
        self.region = DetectionRegion(mu, float(self.eps[0]))
        monitor = Monitor(self.region, burn_in=burn_in, epsilon_schedule=self.eps)
        lo, hi = monitor.count_bounds(steps)
        lo_b = np.ascontiguousarray(lo[:, 0], dtype=np.int64).tobytes()
        hi_b = np.ascontiguousarray(hi[:, 0], dtype=np.int64).tobytes()
        self.poly = _polynomial_cached(lo_b, hi_b, burn_in)
        self.grid = _channel_grid(mu, grid)
        self.alarm = self.poly(self.grid)

    def alarm_many(self, alphas: FloatArray) -> FloatArray:
        """Alarm probability by ``steps`` of this channel alone at each mean of ``alphas``."""
        return self.poly(alphas)

    def alarm_at(self, a: float) -> float:
        """Alarm probability by ``steps`` of this channel alone at mean ``a``."""
        return self.poly.scalar(float(a))

    def unimodal(self) -> bool:
        p = self.alarm
        i = int(np.argmin(p))
        d = np.diff(p)
        return bool(np.all(d[:i] <= 1e-12) and np.all(d[i:] >= -1e-12))


def _combine(log_surv: FloatArray | float) -> FloatArray:
    """Alarm probability from the summed ``log1p(-P_i)`` (as in ``alarm_probability``)."""
    with np.errstate(divide="ignore"):
        out = -np.expm1(np.asarray(log_surv, dtype=float))
    return np.clip(out, 0.0, 1.0) + 0.0


def _log_surv(p: FloatArray | float) -> FloatArray:
    if isinstance(p, float):
        return np.asarray(math.log1p(-p) if p < 1.0 else -math.inf)
    with np.errstate(divide="ignore"):
        return np.log1p(-np.clip(np.asarray(p, dtype=float), 0.0, 1.0))


def _quad_max_on(h: float, c: float, lo: float, hi: float) -> float:
    """Maximiser of ``h a^2 + c a`` on ``[lo, hi]`` (ties: the smaller point)."""
    cands = [lo, hi]
    if h < 0.0:
        s = -c / (2.0 * h)
        if lo < s < hi:
            cands.append(s)
    vals = [h * a * a + c * a for a in cands]
    best = max(vals)
    return min(a for a, v in zip(cands, vals, strict=True) if v == best)


class _Problem:
    """Everything the search needs that does not depend on the budget."""

    def __init__(
        self,
        design: Any,
        protocol: Protocol | str,
        x: Any,
        region: Any,
        *,
        steps: int,
        burn_in: int,
        epsilon_schedule: EpsilonSchedule | None,
        grid: int,
    ) -> None:
        self.design = ensure_instance("design", design, MPCDesign)
        ensure_instance("region", region, DetectionRegion)
        self.protocol = as_protocol(protocol)
        self.x = x
        self.region = region
        self.steps = as_int("steps", steps, minimum=1)
        self.burn_in = as_int("burn_in", burn_in, minimum=0)
        self.epsilon_schedule = epsilon_schedule
        grid = as_int("grid", grid, minimum=2)
        plant = design.plant
        m, N = plant.m, design.horizon
        self.shared = bool(plant.shared_channel)
        if self.shared != region.shared:
            raise InputError(
                "region must match the design's channel; expected a "
                f"{'shared' if self.shared else 'independent'}-channel region, found a "
                f"{'shared' if region.shared else 'independent'}-channel region"
            )
        if not self.shared and region.dim != m:
            raise DimensionError(
                f"region has the wrong number of channels; expected {m} (inputs of the design), "
                f"found {region.dim}"
            )
        if not np.allclose(region.delivery, plant.channel_delivery, rtol=0.0, atol=1e-12):
            raise InputError(
                "region must be centred at the plant's nominal delivery means; expected "
                f"{np.atleast_1d(plant.channel_delivery).tolist()}, found "
                f"{region.delivery.tolist()}"
            )
        dim = region.dim
        if dim > MAX_CHANNELS:
            raise DimensionError(
                "detection_aware_attack searches the product grid of the channel means; "
                f"expected at most {MAX_CHANNELS} channels, found {dim}"
            )
        n_points = (grid + 1) ** dim
        if n_points > MAX_GRID_POINTS:
            raise InputError(
                f"grid is too fine for {dim} channels; expected (grid + 1)^{dim} <= "
                f"{MAX_GRID_POINTS}, found grid = {grid} ({n_points} points)"
            )
        self.dim = dim
        monitor = Monitor(region, burn_in=self.burn_in, epsilon_schedule=epsilon_schedule)
        eps_table = monitor.epsilon_table(self.steps)
        self.channels = [
            _Channel(float(region.delivery[i]), eps_table[:, i], self.steps, self.burn_in, grid)
            for i in range(dim)
        ]
        # expected cost as a quadratic in alpha: a = E alpha, E = 1_{Nm} (shared) or 1_N (x) I_m
        q = design.attack_quadratic(self.protocol, x)
        E = np.ones((N * m, 1)) if self.shared else np.kron(np.ones((N, 1)), np.eye(m))
        self.H = E.T @ q.H @ E
        self.c = E.T @ q.c
        self.const = q.const
        self.nominal_cost = float(design.expected_cost(self.protocol, x, None))
        self.false_alarm = self.full_alarm(region.delivery)
        # the same, combined from the per-channel tables as the search does (module notes)
        self.false_alarm_search = float(
            _combine(sum(float(_log_surv(ch.alarm_at(ch.mu))) for ch in self.channels))
        )

    # ------------------------------------------------------------------ evaluation
    def attack_arg(self, alpha: FloatArray) -> float | FloatArray:
        return float(alpha[0]) if self.shared else np.array(alpha, dtype=float)

    def full_alarm(self, alpha: FloatArray) -> float:
        """Alarm probability by ``steps`` on the full region (the authoritative check)."""
        p = float(alpha[0]) if self.shared else np.asarray(alpha, dtype=float)
        out = alarm_probability(
            p,
            self.region,
            self.steps,
            burn_in=self.burn_in,
            epsilon_schedule=self.epsilon_schedule,
        )[-1]
        return float(np.clip(out, 0.0, 1.0)) + 0.0

    def cost(self, alpha: FloatArray) -> float:
        return float(alpha @ self.H @ alpha + self.c @ alpha + self.const)

    def limit(self, budget: float, relative: bool) -> float:
        return min(1.0, self.false_alarm_search + budget) if relative else budget

    # ------------------------------------------------------------------ grid search
    def grid_search(self, limit: float) -> tuple[FloatArray | None, float, list[FloatArray]]:
        """Best feasible point of the product grid, its cost and further starting points.

        Returns ``(None, -inf, [])`` when no grid point is feasible.  The starting points are
        the best ``_STARTS`` local maxima of the cost over the feasible grid points (3^d
        stencil) more than ``_START_SEPARATION`` cells apart, best first; the first is the
        grid optimum.
        """
        grids = [ch.grid for ch in self.channels]
        shape = tuple(g.size for g in grids)
        ls = np.zeros(shape)
        J = np.full(shape, self.const)
        axes = []
        for i, ch in enumerate(self.channels):
            view = [1] * self.dim
            view[i] = -1
            ls = ls + _log_surv(ch.alarm).reshape(view)
            axes.append(ch.grid.reshape(view))
        for i in range(self.dim):
            J = J + self.c[i] * axes[i]
            for j in range(self.dim):
                J = J + self.H[i, j] * (axes[i] * axes[j])
        feas = _combine(ls) <= limit
        if not np.any(feas):
            return None, -math.inf, []
        Jm = np.where(feas, J, -np.inf)
        idx = np.unravel_index(int(np.argmax(Jm)), shape)
        alpha = np.array([grids[i][idx[i]] for i in range(self.dim)])
        peaks = np.isfinite(Jm) & (maximum_filter(Jm, size=3, mode="constant", cval=-np.inf) <= Jm)
        flat = np.flatnonzero(peaks)
        order = flat[np.argsort(-Jm.ravel()[flat], kind="stable")]
        starts = [alpha]
        taken = [np.array(idx)]
        for f in order.tolist():
            if len(starts) >= _STARTS:
                break
            pi = np.array(np.unravel_index(f, shape))
            # distinct basins only: peaks of a feasible staircase come in neighbouring cells
            if min(int(np.max(np.abs(pi - t))) for t in taken) <= _START_SEPARATION:
                continue
            taken.append(pi)
            starts.append(np.array([grids[i][pi[i]] for i in range(self.dim)]))
        return alpha, float(Jm[idx]), starts

    def least_detectable(self) -> FloatArray:
        return np.array([ch.grid[int(np.argmin(ch.alarm))] for ch in self.channels])

    # ------------------------------------------------------------------ refinement
    def _feasible(self, ls: FloatArray | float, limit: float) -> FloatArray:
        """The strict search test ``alarm <= limit`` from summed log-survivals."""
        return np.asarray(_combine(ls) <= limit)

    def _section(
        self, ch: _Channel, other_ls: float, limit: float, a_in: float, a_out: float
    ) -> float:
        """Feasible end of the bracket ``[a_in (feasible), a_out (infeasible)]``.

        Multisection (``_SECTION_POINTS`` points per pass, the bisection of the module notes
        done many points at a time): the bracket is replaced by the first infeasible point
        and its feasible predecessor, so the invariant holds whatever the shape of the alarm
        probability between the ends.
        """
        while abs(a_out - a_in) > BISECTION_TOL:
            t = np.linspace(a_in, a_out, _SECTION_POINTS)
            ok = self._feasible(other_ls + _log_surv(ch.alarm_many(t)), limit)
            ok[0], ok[-1] = True, False
            j = int(np.argmin(ok))  # first infeasible point
            new_in, new_out = float(t[j - 1]), float(t[j])
            if (new_in, new_out) == (a_in, a_out):
                break
            a_in, a_out = new_in, new_out
        return a_in

    def _other_ls(self, alpha: FloatArray, i: int) -> float:
        return float(
            sum(
                float(_log_surv(cj.alarm_at(float(alpha[j]))))
                for j, cj in enumerate(self.channels)
                if j != i
            )
        )

    def _coordinate_step(self, alpha: FloatArray, i: int, limit: float) -> FloatArray:
        """Best feasible value of ``alpha_i`` with the other means fixed."""
        ch = self.channels[i]
        other_ls = self._other_ls(alpha, i)
        # 1-D quadratic in alpha_i: h a^2 + c a (+ const)
        h = float(self.H[i, i])
        c = float(self.c[i] + 2.0 * sum(self.H[i, j] * alpha[j] for j in range(self.dim) if j != i))

        def q(a: float) -> float:
            return h * a * a + c * a

        g = ch.grid
        feas = self._feasible(other_ls + _log_surv(ch.alarm), limit)
        best_a = float(alpha[i])
        best_v = q(best_a)
        # runs of feasible grid points
        idx = np.flatnonzero(feas)
        if idx.size == 0:
            return alpha
        breaks = np.flatnonzero(np.diff(idx) > 1)
        starts = np.concatenate([[idx[0]], idx[breaks + 1]])
        ends = np.concatenate([idx[breaks], [idx[-1]]])
        for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
            lo, hi = float(g[s]), float(g[e])
            a = _quad_max_on(h, c, lo, hi)
            if q(a) > best_v:
                best_a, best_v = a, q(a)
            # extend each end towards its infeasible neighbour when that could pay
            if s > 0:
                gap_lo = float(g[s - 1])
                if q(_quad_max_on(h, c, gap_lo, lo)) > best_v:
                    end = self._section(ch, other_ls, limit, lo, gap_lo)
                    a = _quad_max_on(h, c, end, lo)
                    if q(a) > best_v:
                        best_a, best_v = a, q(a)
            if e < g.size - 1:
                gap_hi = float(g[e + 1])
                if q(_quad_max_on(h, c, hi, gap_hi)) > best_v:
                    end = self._section(ch, other_ls, limit, hi, gap_hi)
                    a = _quad_max_on(h, c, hi, end)
                    if q(a) > best_v:
                        best_a, best_v = a, q(a)
        if best_a == float(alpha[i]):
            return alpha
        # the interior of a run is feasible on the grid; confirm the new point itself
        cand = alpha.copy()
        cand[i] = best_a
        if self._feasible(other_ls + _log_surv(ch.alarm_at(best_a)), limit):
            return cand
        return alpha

    def _coordinate_ascent(self, alpha: FloatArray, limit: float) -> FloatArray:
        """Sweeps of :meth:`_coordinate_step` until a sweep gains less than ``_SWEEP_RTOL``.

        Every accepted step raises the cost; the stopping rule only ends the slow zig-zag
        along a curved boundary, which :meth:`_along_boundary` then takes over.
        """
        cur = alpha.copy()
        cur_v = self.cost(cur)
        for _ in range(_MAX_SWEEPS):
            start_v = cur_v
            for i in range(self.dim):
                new = self._coordinate_step(cur, i, limit)
                new_v = self.cost(new)
                if new_v > cur_v:
                    cur, cur_v = new, new_v
            if self.dim == 1 or cur_v - start_v <= _SWEEP_RTOL * max(1.0, abs(cur_v)):
                break
        return cur

    def _log_surv_at(self, alpha: FloatArray) -> FloatArray:
        """Per-channel ``log1p(-P_i(alpha_i))``, shape (d,)."""
        return np.array(
            [
                float(_log_surv(ch.alarm_at(float(a))))
                for ch, a in zip(self.channels, alpha, strict=True)
            ]
        )

    def _along_boundary(self, alpha: FloatArray, limit: float) -> FloatArray:
        r"""Move a feasible ``alpha`` along the binding constraint (independent channels).

        Coordinate ascent stops on a curved constraint boundary where only a joint move of
        the means helps.  From there SLSQP solves the smooth local problem
        :math:`\max J(\alpha)` subject to :math:`\sum_i \log(1 - P_i(\alpha_i)) \ge
        \log(1 - \text{limit})` and the box (the box only when ``limit = 1``), with exact
        gradients of ``J`` and of the per-channel alarm polynomials.  Its answer
        may violate the constraint by rounding, so the point taken is the last feasible point
        of the segment from ``alpha`` to it (multisection, as for one channel), and only if
        it improves the cost.
        """
        target = float(np.log1p(-limit)) if limit < 1.0 else -np.inf
        d = self.dim

        def ls_vec(a: FloatArray) -> FloatArray:
            return np.array(
                [
                    float(np.log1p(-min(ch.alarm_at(float(ai)), 1.0 - 1e-16)))
                    for ch, ai in zip(self.channels, a, strict=True)
                ]
            )

        def cons(a: FloatArray) -> float:
            return float(np.sum(ls_vec(np.clip(a, 0.0, 1.0))) - target)

        def cons_jac(a: FloatArray) -> FloatArray:
            a = np.clip(a, 0.0, 1.0)
            out = np.empty(d)
            for i, ch in enumerate(self.channels):
                ai = np.array([a[i]])
                p = min(float(ch.poly(ai)[0]), 1.0 - 1e-16)
                out[i] = -float(ch.poly.derivative(ai)[0]) / (1.0 - p)
            return out

        def obj(a: FloatArray) -> tuple[float, FloatArray]:
            return -self.cost(a), -(2.0 * self.H @ a + self.c)

        res = minimize(
            obj,
            alpha,
            jac=True,
            method="SLSQP",
            bounds=[(0.0, 1.0)] * d,
            constraints=(
                [{"type": "ineq", "fun": cons, "jac": cons_jac}] if np.isfinite(target) else []
            ),
            options={"ftol": 1e-15, "maxiter": 200},
        )
        end_pt = np.clip(np.asarray(res.x, dtype=float), 0.0, 1.0)
        if not np.all(np.isfinite(end_pt)) or self.cost(end_pt) <= self.cost(alpha):
            return alpha
        # last feasible point of the segment alpha -> end_pt
        t_in, t_out = 0.0, 1.0
        if self._feasible(float(np.sum(self._log_surv_at(end_pt))), limit):
            t_in = 1.0
        while t_out - t_in > BISECTION_TOL and t_in < 1.0:
            t = np.linspace(t_in, t_out, _SECTION_POINTS)
            pts = alpha[None, :] + t[:, None] * (end_pt - alpha)[None, :]
            ls = np.zeros(t.size)
            for i, ch in enumerate(self.channels):
                ls = ls + _log_surv(ch.alarm_many(pts[:, i]))
            ok = self._feasible(ls, limit)
            ok[0], ok[-1] = True, False
            j = int(np.argmin(ok))
            if (float(t[j - 1]), float(t[j])) == (t_in, t_out):
                break
            t_in, t_out = float(t[j - 1]), float(t[j])
        cand = alpha + t_in * (end_pt - alpha)
        if t_in > 0.0 and self._feasible(float(np.sum(self._log_surv_at(cand))), limit):
            if self.cost(cand) > self.cost(alpha):
                return cand
        return alpha

    def refine(self, alpha: FloatArray, limit: float) -> FloatArray:
        """Local refinement of a feasible ``alpha`` (module notes, "Refinement")."""
        cur = self._coordinate_ascent(alpha, limit)
        if self.dim > 1:
            for _ in range(_BOUNDARY_ROUNDS):
                new = self._coordinate_ascent(self._along_boundary(cur, limit), limit)
                if not self.cost(new) > self.cost(cur):
                    break
                cur = new
        return cur

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        budget: float,
        relative: bool,
        refine: bool,
        warm_starts: Sequence[FloatArray] = (),
    ) -> DetectionAwareAttack:
        limit = self.limit(budget, relative)
        alpha, grid_value, starts = self.grid_search(limit)
        if alpha is None:
            best = self.least_detectable()
            feasible = False
        else:
            if not refine or self.dim == 1:
                starts = starts[:1]  # the 1-D refinement examines every feasible run
            for w in warm_starts:
                w = np.asarray(w, dtype=float)
                ls = sum(
                    float(_log_surv(ch.alarm_at(float(a))))
                    for ch, a in zip(self.channels, w, strict=True)
                )
                if _combine(ls) <= limit:
                    starts.append(w)
            cands = [self.refine(s, limit) if refine else s for s in starts]
            vals = [self.cost(cnd) for cnd in cands]
            best = cands[int(np.argmax(vals))]
            feasible = True
        p_alarm = self.full_alarm(best)
        if feasible and p_alarm > limit + ALARM_TOL:  # pragma: no cover - defensive
            # the grid combination and the full-region call disagree beyond ALARM_TOL
            feasible = False
        value = float(self.design.expected_cost(self.protocol, self.x, self.attack_arg(best)))
        return DetectionAwareAttack(
            delivery=self.attack_arg(best),
            value=value,
            nominal_cost=self.nominal_cost,
            cost_increase=value - self.nominal_cost,
            alarm_probability=p_alarm,
            false_alarm_probability=self.false_alarm,
            budget=budget,
            relative=relative,
            alarm_limit=limit,
            feasible=feasible,
            grid_value=grid_value if alpha is not None else value,
            alarm_unimodal=all(ch.unimodal() for ch in self.channels),
            protocol=self.protocol,
            steps=self.steps,
            burn_in=self.burn_in,
        )


# =========================================================================== public API
def detection_aware_attack(
    design: MPCDesign,
    protocol: Protocol | str,
    x: Any,
    region: DetectionRegion,
    *,
    budget: float,
    steps: int,
    burn_in: int = 0,
    epsilon_schedule: EpsilonSchedule | None = None,
    grid: int = 201,
    relative: bool = False,
    refine: bool = True,
) -> DetectionAwareAttack:
    r"""IID attack maximising the expected cost subject to an alarm-probability budget.

    Solves :math:`\max_\alpha J_A(\alpha)` subject to
    :math:`P_\alpha(\text{alarm by step } T) \le \delta` (module notes): the paper's IID
    problems ``eq:UDP-opt`` / ``eq:TCP-opt`` with the mean constraint of ``eq:region``
    replaced by the exact detection probability of the running-mean test.

    Parameters
    ----------
    design : MPCDesign
        Operator's design; its plant fixes the channel model (shared or independent).
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    x : array_like (n,) or None
        Current state of the horizon cost (``None``: expectation over the plant's initial
        state distribution), as in :meth:`dosctl.MPCDesign.expected_cost`.
    region : DetectionRegion
        The monitor's region ``C(M, L)``; must be centred at the plant's nominal means and
        have the design's channel structure (shared: 1-D; independent: ``m`` channels,
        ``m <= MAX_CHANNELS``).
    budget : float
        ``delta`` in ``[0, 1]``: the largest admissible probability of an alarm by step
        ``steps`` (with ``relative=True``: the largest admissible excess over the nominal
        false-alarm probability).
    steps : int
        Monitor horizon ``T`` (``>= 1``).
    burn_in : int, optional
        No test for ``k <= burn_in`` (default 0, the test as printed).
    epsilon_schedule : callable or array_like, optional
        Time-varying half-widths ``eps_k`` (the paper's ``L_k``), as for
        :class:`dosctl.detection.Monitor`.
    grid : int, optional
        Grid points per channel on ``[0, 1]`` (default 201; the nominal mean is added).
    relative : bool, optional
        Interpret ``budget`` as an excess: the constraint becomes
        ``P_alpha(alarm) <= min(1, P_mu(alarm) + budget)``.  The nominal means are then always
        feasible.
    refine : bool, optional
        Refine the best grid point by coordinate ascent with bisection on the binding
        constraint (default ``True``); ``False`` returns the exact optimum over the grid.

    Returns
    -------
    DetectionAwareAttack

    Raises
    ------
    ProbabilityError
        If ``budget`` lies outside ``[0, 1]``.
    InputError
        For a wrong argument type, a region not centred at the nominal means or of the wrong
        channel structure, ``steps < 1``, ``burn_in < 0``, ``grid < 2`` or a product grid above
        :data:`MAX_GRID_POINTS`.
    DimensionError
        If the region has more than :data:`MAX_CHANNELS` channels or the wrong count.

    Notes
    -----
    With the test as printed (``burn_in = 0``, constant ``eps``) every attack with
    ``0 < mu - eps`` and ``mu + eps < 1`` is detected with probability one at ``k = 1``, so only
    ``budget = 1`` (or ``relative=True``) is feasible.

    Examples
    --------
    >>> import dosctl
    >>> cfg = dosctl.load_system()
    >>> r = detection_aware_attack(cfg.designs["shared"], "udp", None, cfg.region("shared"),
    ...                            budget=0.9, steps=50, burn_in=10)
    >>> bool(r.feasible and r.alarm_probability <= 0.9 + ALARM_TOL)
    True
    """
    from ..detection import check_region  # the region must fit the plant's channel

    b = _check_budget(budget)
    check_region(region, ensure_instance("design", design, MPCDesign).plant.channel)
    prob = _Problem(
        design,
        protocol,
        x,
        region,
        steps=steps,
        burn_in=burn_in,
        epsilon_schedule=epsilon_schedule,
        grid=grid,
    )
    return prob.solve(b, bool(relative), bool(refine))


def detection_tradeoff(
    design: MPCDesign,
    protocol: Protocol | str,
    x: Any,
    region: DetectionRegion,
    budgets: Iterable[float],
    *,
    steps: int,
    burn_in: int = 0,
    epsilon_schedule: EpsilonSchedule | None = None,
    grid: int = 201,
    relative: bool = False,
    refine: bool = True,
) -> pd.DataFrame:
    """Cost increase of the detection-aware IID attack against the detection budget.

    One :func:`detection_aware_attack` per budget, sharing the alarm tables.  Budgets are
    solved in increasing order and each solve is also started from the previous solution
    (feasible for every larger budget), so the cost column is non-decreasing in the budget;
    a row can therefore exceed a lone call of :func:`detection_aware_attack` with the same
    budget when coordinate ascent stops early there (independent channels only).

    Parameters
    ----------
    design, protocol, x, region : see :func:`detection_aware_attack`
        As for :func:`detection_aware_attack`.
    budgets : iterable of float
        Budgets ``delta`` in ``[0, 1]`` (absolute, or excess with ``relative=True``).
    steps, burn_in, epsilon_schedule, grid, relative, refine : see :func:`detection_aware_attack`
        As for :func:`detection_aware_attack`.

    Returns
    -------
    pandas.DataFrame
        One row per budget, in the given order, with the columns of
        :meth:`DetectionAwareAttack.to_pandas`.

    Raises
    ------
    ProbabilityError
        If a budget lies outside ``[0, 1]``.
    InputError
        If ``budgets`` is empty, and as for :func:`detection_aware_attack`.
    """
    bs = [_check_budget(b) for b in budgets]
    if not bs:
        raise InputError("budgets must hold at least one budget in [0, 1]; found none")
    prob = _Problem(
        design,
        protocol,
        x,
        region,
        steps=steps,
        burn_in=burn_in,
        epsilon_schedule=epsilon_schedule,
        grid=grid,
    )
    order = sorted(range(len(bs)), key=lambda i: bs[i])
    results: dict[int, DetectionAwareAttack] = {}
    warm: list[FloatArray] = []
    for i in order:
        res = prob.solve(bs[i], bool(relative), bool(refine), warm)
        results[i] = res
        if res.feasible:
            warm = [np.atleast_1d(np.asarray(res.delivery, dtype=float))]
    return pd.DataFrame([results[i].as_dict() for i in range(len(bs))])
