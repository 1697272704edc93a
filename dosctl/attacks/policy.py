r"""Closed-loop attack policies: the attacks re-solved from the current state.

The attacks of :mod:`~dosctl.attacks.iid` and :mod:`~dosctl.attacks.nonstationary` as state
feedback (receding horizon).

:class:`IIDPolicy` applies the optimal IID attack (Theorems 1-2, labels ``thm1``, ``thm2``)
for the current state; :class:`NonStationaryPolicy` the first step of the optimal
non-stationary schedule (Section VI), under any reading of the detection region, with the
realised deliveries as history.  Both cache answers by the state's direction
(:mod:`~dosctl.attacks._direction_cache`) and take the
:data:`dosctl.loop.closedloop.AttackPolicy` form through ``closed_loop``.
"""

from __future__ import annotations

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
from ..errors import DimensionError, InputError
from ..model.design import MPCDesign, parse_design_protocol
from ..model.protocols import Protocol, as_protocol
from ..monitors.detection import DetectionRegion, check_region
from ._batched import RecedingBatch
from ._direction_cache import DirectionCache
from .iid import IIDAttack, _iid, iid_attack
from .nonstationary import NonStationaryAttack, _nonstationary_attack
from .problem import check_reading
from .readings import _step_bounds, _window_bounds, least_violation

__all__ = ["IIDPolicy", "NonStationaryPolicy"]


class IIDPolicy:
    """State feedback attack: the IID attack from the current state, for closed-loop runs.

    ``policy(x)`` returns the (m,) true delivery means to apply at the current step: the
    optimal IID attack of :func:`iid_attack` for state ``x`` (a shared-channel region gives
    the same mean on every input). The optimum depends on ``x`` only through ``x x'`` (the
    law is linear in ``x``), hence only on its direction up to sign: results are cached by the
    unit direction with a canonical sign, rounded to ``decimals`` digits (LRU, ``cache_size``
    entries). At ``x = 0`` the attack term vanishes and the region's centre (the nominal
    means) is returned.

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    region : DetectionRegion
        The safe region ``C(M, L)``.
    cache_size : int, optional
        Largest number of cached directions (default 4096).
    decimals : int, optional
        Rounding of the direction used as cache key (default 10).
    """

    def __init__(
        self,
        design: MPCDesign,
        protocol: Protocol | str,
        region: DetectionRegion,
        *,
        cache_size: int = 4096,
        decimals: int = 10,
    ) -> None:
        self.design = ensure_instance("design", design, MPCDesign)
        self.protocol = as_protocol(protocol)
        self.region = check_region(region, self.design.plant.channel)
        self.cache_size = as_int("cache_size", cache_size, minimum=1)
        self.decimals = as_int("decimals", decimals, minimum=1)
        self._cache = DirectionCache(self.cache_size, self.decimals)

    @property
    def hits(self) -> int:
        """Calls answered from the cache."""
        return self._cache.hits

    @property
    def misses(self) -> int:
        """Calls that solved a new direction."""
        return self._cache.misses

    def _centre(self) -> FloatArray:
        m = self.design.plant.m
        c = np.asarray(self.region.delivery, dtype=float)
        return np.full(m, float(c[0])) if self.region.shared else c.copy()

    def _means(self, delivery: float | FloatArray) -> FloatArray:
        m = self.design.plant.m
        if isinstance(delivery, float):
            return np.full(m, delivery)
        return np.asarray(delivery, dtype=float).copy()

    def attack(self, x: Any) -> IIDAttack:
        """The full :class:`IIDAttack` at state ``x`` (not cached)."""
        return iid_attack(self.design, self.protocol, x, self.region)

    def __call__(self, x: Any) -> FloatArray:
        """(m,) delivery means of the optimal IID attack at state ``x``."""
        u = DirectionCache.unit(as_vector("x", x, self.design.plant.n))
        if u is None:
            return self._centre()
        return self._cache.lookup(
            u,
            lambda v: self._means(_iid(self.design, self.protocol, v, self.region).delivery),
        )

    def closed_loop(self, k: int, X: Any) -> FloatArray:
        """As an :data:`~dosctl.loop.closedloop.AttackPolicy`: ``(R, m)`` means for ``(R, n)``."""
        return np.vstack([self(row) for row in np.atleast_2d(as_float_array("X", X))])

    def __repr__(self) -> str:
        return (
            f"IIDPolicy(protocol={self.protocol}, region shared={self.region.shared}, "
            f"cached={len(self._cache)})"
        )


class NonStationaryPolicy:
    """State feedback attack: the first step of the optimal non-stationary schedule.

    ``policy(x)`` re-solves :func:`nonstationary_attack` from state ``x`` and returns the
    (m,) delivery means of its first step (receding horizon).  The objective is
    ``x' M(a) x`` (homogeneous of degree 2), so the optimum depends on ``x`` only through its
    direction up to sign: results are cached by the unit direction with a canonical sign,
    rounded to ``decimals`` digits (LRU, ``cache_size`` entries).  At ``x = 0`` the attack term
    vanishes and the nominal means are returned.

    :meth:`closed_loop` under the per-step reading solves the decisions of all realisations of
    a step at once (:mod:`dosctl.attacks._batched`: the attack quadratics of every state, an
    incumbent from each realisation's previous schedule shifted by one step and the recent
    optima, the solver's McCormick-Lagrangian root certificate on all of them as one
    block-diagonal problem), and solves the realisations whose certificate does not close one
    by one with the certified solver: :attr:`batched` and :attr:`misses` count the two,
    :attr:`uncertified` the decisions neither certified.  The angle grid, when precomputed
    with ``snap`` or ``bracket``, answers instead (two-state plants).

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
    (:func:`dosctl.boxqp.maximize_polytope_qp`; tens of milliseconds per decision on the
    paper's plant, the history readings are not batched: their windows are polytopes, where
    the box's root certificate does not apply); the solver stops a node's cut loop as soon
    as its validated bound prunes the node (this changes the work, not what is certified).
    Warm-starting HiGHS across decisions and handing a node's cuts to its children were tried
    and dropped: no clear gain, and on independent channels under TCP-like horizon-mean a warm start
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
        #: Decisions not certified: windows solved (history readings) whose certificate did
        #: not close in max_nodes, and per-step solves of :meth:`closed_loop` that did not.
        self.uncertified = 0
        self._batch = RecedingBatch(self)

    @property
    def hits(self) -> int:
        """Calls answered from the cache or the grid."""
        return self._cache.hits

    @property
    def misses(self) -> int:
        """Directions solved exactly, one by one (the batched decisions not counted)."""
        return self._cache.misses

    @property
    def batched(self) -> int:
        """Per-step decisions of :meth:`closed_loop` certified in a batch (module notes)."""
        return self._batch.certified

    @property
    def decisions(self) -> int:
        """Decisions solved: one by one (:attr:`misses`) and certified in a batch."""
        return self.misses + self.batched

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
        """:data:`dosctl.loop.closedloop.AttackPolicy` form: means ``(R, m)`` for states ``(R, n)``.

        ``delivered`` (``(R, k, m)`` booleans, the realised deliveries of steps ``0..k-1``)
        is what :func:`dosctl.simulate` passes to a policy that accepts it; ``"per-step"``
        ignores it.
        """
        Xa = np.atleast_2d(as_float_array("X", X))
        if self.constraint == "per-step":
            if self._grid is not None and (self.snap or self.bracket):
                return np.vstack([self(row) for row in Xa])
            k = as_int("k", k, minimum=0)
            return self._batch.decide(k, Xa)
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

