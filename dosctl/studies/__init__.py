r"""Parameter studies beyond the paper, as picklable point functions for :func:`dosctl.sweep`.

Every ``*_point`` function is module level (picklable for process and dask executors), takes
plain values and returns a flat ``dict`` of plain values: one tidy row of a sweep. Every
``*_study`` function runs :func:`dosctl.sweep.sweep` over a default grid (or the one given) and
returns the tidy DataFrame; the ``summarise_*`` functions reduce it to small tables.

(a) Regimes of the optimal IID attack (:func:`regime_point`)
-----------------------------------------------------------
The paper's plant (``data/paper_test_system.toml``: ``A``, ``B``, ``Sigma_W``, ``x_mean``) with
``Q = Psi = I``, ``Omega = ratio * I`` per step, horizon ``N``, one shared channel with delivery
``mu`` and the region ``C(mu, eps)`` (clipped to ``[0, 1]``). The optimal IID attack
(:func:`dosctl.iid.iid_attack`, Theorems 1-2) at ``x_mean`` sits at the region's **lower**
bound, its **upper** bound (more delivery than nominal is the most harmful attack) or in the
**interior** (``alpha_max`` of label ``eq24``).

*What the closed forms imply* (checked by the tests, not assumed). On a scalar nominal channel
(:math:`\bar\nu = \mu I`) write the attack term as :math:`h\alpha^2 + b\alpha` and
:math:`\langle\cdot\rangle` as in :mod:`dosctl.iid`. Its stationary point is

.. math::

    s_\mathrm{UDP} = \mu + \frac{\langle\Psi\rangle + \langle I\odot\Delta^\Gamma\rangle}
    {2 h_\mathrm{UDP}}, \qquad
    s_\mathrm{TCP} = \mu + \frac{\langle\Psi\rangle}{2\langle\Delta^\Gamma\rangle} > \mu .

When the term is convex (always for TCP-like; for UDP-like when :math:`h_\mathrm{UDP} > 0`) the
maximum over the region is at the bound farther from :math:`s > \mu`; when it is concave,
:math:`\alpha_\mathrm{max} = s < \mu - 1/2`; when it is linear it decreases. Hence:

* if the region is **not clipped at 0** (``mu >= eps``) the optimum is the **lower bound**, for
  both protocols and every state, unless the UDP-like term is concave and ``eps > 1/2``;
* **upper** needs ``mu < eps`` (lower bound clipped to 0, so the open-loop attack is the lower
  candidate) and :math:`s < (\mu + \epsilon)/2`;
* **interior** needs a concave UDP-like term and ``eps > 1/2`` (then ``mu - eps < alpha_max``
  is possible).

The paper's "surprise" (cost increase analysis, "Attack performance when alpha* = 1", after
``eq39``: the cost can *increase* when the attacker lets every packet through) is reported
separately as ``upper_hurts``: the upper bound raises the cost above nominal,
:math:`f(\mu+\epsilon) > f(\mu)`, i.e. (convex term)
:math:`\min(\mu + \epsilon, 1) - \mu > 2(s - \mu)`. It is common; the upper bound being the
*best* attack is not.

(b) Memory gain (:func:`memory_gain_point`)
------------------------------------------
The gain of the optimal non-stationary attack (:func:`dosctl.nonstationary.nonstationary_attack`,
certified box QP) over the best IID attack, for the paper system, on a shared channel or on
independent channels, in three measures: the paper's expected horizon cost (the model both
attacks optimise); its exact expectation (:meth:`dosctl.MPCDesign.exact_expected_cost`), both
for the model's two schedules (``sched_exact_*``) and for both attacks re-optimised for the
exact expectation (``exact_*``: :func:`exact_attack_quadratic` solved by the certified
:func:`dosctl.boxqp.maximize_box_qp`); and the exact expected closed-loop cost over ``N`` steps
(:func:`dosctl.expected_closed_loop_cost`) with the model's two open-loop schedules applied to
the receding-horizon loop ``u_k = -K x_k`` (``cl_*``).

(c) Random plants (:func:`random_plant_point`)
---------------------------------------------
Random reachable plants (``n <= 4``, ``m <= 2``, ``rank B = m``) with random weights, channels,
regions and state directions, all drawn from ``numpy.random.default_rng(seed)`` in a fixed order
(the same ``seed`` gives the same plant for both protocols and both channel models): how often
memory pays, ``(ns - iid) / |iid - nominal|``, with the solver certificate.

The tests check every claim above: the points against direct computation, the regime rules on
random designs, and a two-process sweep against the serial one. Notebook
``notebooks/09_sweeps_beyond_the_paper.ipynb`` shows the results.

Running the full studies takes seconds to minutes (``regime_study()``: 1,000 points; see
:mod:`dosctl.bench_sweep`); every study accepts any :class:`concurrent.futures.Executor`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import control
import numpy as np
import pandas as pd

from .._validate import FloatArray, as_int
from ..attacks.iid import iid_attack, scalar_attack_term
from ..attacks.nonstationary import nonstationary_attack, step_bounds
from ..boxqp import maximize_box_qp
from ..closedloop import expected_closed_loop_cost
from ..config import SystemConfig, load_system
from ..design import AttackQuadratic, MPCDesign
from ..detection import DetectionRegion
from ..errors import InputError
from ..plant import NetworkedPlant
from ..protocols import Protocol, as_protocol
from ..sweep import sweep

__all__ = [
    "MEMORY_PAYS_RTOL",
    "REGIMES",
    "classify_regime",
    "detection_point",
    "exact_attack_quadratic",
    "memory_gain_grid",
    "memory_gain_point",
    "memory_gain_study",
    "memory_study",
    "random_plant",
    "random_plant_grid",
    "random_plant_point",
    "random_plant_study",
    "random_plant_sweep_point",
    "regime_grid",
    "regime_map",
    "regime_point",
    "regime_study",
    "summarise_memory_gain",
    "summarise_random_plants",
    "summarise_regimes",
]

#: The three regimes of the optimal IID attack on a shared channel.
REGIMES = ("lower", "upper", "interior")

#: Memory "pays" when the relative gain ``(ns - iid) / |iid - nominal|`` exceeds this: well
#: above the solver tolerance (``1e-6`` relative) so that rounding does not count as a gain.
MEMORY_PAYS_RTOL = 1e-4

#: Absolute tolerance of :func:`classify_regime` (the IID solver returns the bounds exactly).
REGIME_ATOL = 1e-12

Grid = Mapping[str, Sequence[Any]] | Iterable[Mapping[str, Any]]


# ------------------------------------------------------------------------------ helpers
@functools.lru_cache(maxsize=1)
def _paper() -> SystemConfig:
    """The embedded paper system, loaded once per process."""
    return load_system()


def _positive(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a positive number; found {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise InputError(f"{name} must be a positive finite number; found {v!r}")
    return v


def _probability(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a probability in [0, 1]; found {value!r}") from None
    if not 0.0 <= v <= 1.0:
        raise InputError(f"{name} must be a probability in [0, 1]; found {v!r}")
    return v


def _rel(gain: float, base: float) -> float:
    """``gain / |base|`` (NaN when ``base`` is 0)."""
    return gain / abs(base) if base != 0.0 else math.nan


def _study(
    point: Any,
    grid: Grid,
    executor: Executor | str | None,
    progress: bool | None,
    out: str | Path | None,
    seed: int,
) -> pd.DataFrame:
    return sweep(point, grid, executor=executor, progress=progress, out=out, seed=seed)


def _ok(df: pd.DataFrame) -> pd.DataFrame:
    """Rows without an error."""
    if "error" not in df:
        return df
    return df[df["error"].isna()]


# ============================================================ exact-expectation attacks
def exact_attack_quadratic(design: MPCDesign, protocol: Protocol | str, x: Any) -> AttackQuadratic:
    r"""The exact expected horizon cost as a quadratic in the attack means.

    :meth:`dosctl.MPCDesign.exact_expected_cost` (the expectation over Bernoulli deliveries of
    the channel model, :math:`\Upsilon^*` fixed at the nominal law) equals
    ``a' H a + c' a + const`` for every admissible time-major ``a`` (on a shared channel: equal
    entries within each step). With :math:`W = \Delta^\Gamma \circ U`, ``r`` the row sums of
    :math:`W` over the entries gated by the same draw (independent: :math:`r_i = W_{ii}`;
    shared: the sum over the step's block, since :math:`E[\nu_i\nu_j] = a_i` there),

    .. math:: H = W - \mathrm{diag}(r), \qquad
              c = 2e + \mathrm{diag}(U)\circ\mathrm{diag}(\Psi) + r .

    For UDP-like with independent channels this is the paper's quadratic
    (:meth:`~dosctl.MPCDesign.attack_quadratic`); for TCP-like the paper's model keeps ``W``
    whole and drops ``r`` (NOTES §2).
    """
    p = as_protocol(protocol)
    q = design.attack_quadratic(p, x)
    U = design.law_moment(p, x)
    W = design.Delta_Gamma * U
    # q.c = 2e + diag(U) (psi [+ diag(Delta_Gamma) for UDP-like])
    lin = q.c - (np.diag(U) * np.diag(design.Delta_Gamma) if p is Protocol.UDP else 0.0)
    if design.plant.shared_channel:
        m = design.plant.m
        blk = np.kron(np.eye(design.horizon), np.ones((m, m)))
        r = (W * blk).sum(axis=1)
    else:
        r = np.diag(W).copy()
    H = W - np.diag(r)
    return AttackQuadratic(H=0.5 * (H + H.T), c=lin + r, const=q.const)


def _best_attacks(
    design: MPCDesign, q: AttackQuadratic, region: DetectionRegion
) -> tuple[FloatArray, FloatArray, bool, float]:
    """Certified best non-stationary and best IID schedules ``(N, m)`` of the quadratic ``q``.

    Returns ``(ns, iid, certified, gap)``; the IID schedule is one mean per channel (shared:
    one mean), constant over the horizon; the non-stationary value is never below the IID one.
    """
    N, m = design.horizon, design.plant.m
    lo, hi = step_bounds(design, region)
    E: FloatArray
    T: FloatArray
    if design.plant.shared_channel:
        E = np.kron(np.eye(N), np.ones((m, 1)))  # a = E t, one mean per step
        T = np.ones((N, 1))  # t = T s, one mean for the horizon
        lo_v, hi_v = np.full(N, lo[0]), np.full(N, hi[0])
        lo_i, hi_i = lo[:1], hi[:1]
    else:
        E = np.eye(N * m)
        T = np.kron(np.ones((N, 1)), np.eye(m))
        lo_v, hi_v = np.tile(lo, N), np.tile(hi, N)
        lo_i, hi_i = lo, hi
    Hv, cv = E.T @ q.H @ E, E.T @ q.c
    ns = maximize_box_qp(Hv, cv, lo_v, hi_v)
    iid = maximize_box_qp(T.T @ Hv @ T, T.T @ cv, lo_i, hi_i)
    a_ns = E @ ns.x
    a_iid = E @ (T @ iid.x)
    certified = bool(ns.certified and iid.certified)
    if q.value(a_iid) > q.value(a_ns):  # the IID attack is a feasible schedule
        a_ns = a_iid
    return a_ns.reshape(N, m), a_iid.reshape(N, m), certified, max(ns.gap, iid.gap)


def _exact_gain(design: MPCDesign, p: Protocol, x: Any, region: DetectionRegion) -> dict[str, Any]:
    """Memory gain when both attacks maximise the exact expectation (not the paper's model)."""
    q = exact_attack_quadratic(design, p, x)
    a_ns, a_iid, cert, gap = _best_attacks(design, q, region)
    nominal = q.value(np.tile(design.plant.delivery, design.horizon))
    v_ns, v_iid = q.value(a_ns.ravel()), q.value(a_iid.ravel())
    rel = _rel(v_ns - v_iid, v_iid - nominal)
    return {
        "exact_nominal_cost": nominal,
        "exact_iid_increase": v_iid - nominal,
        "exact_ns_increase": v_ns - nominal,
        "exact_gain": v_ns - v_iid,
        "exact_rel_gain": rel,
        "exact_pays": bool(rel > MEMORY_PAYS_RTOL),
        "exact_certified": cert,
        "exact_gap": gap,
    }


# ====================================================================== (a) regimes
def classify_regime(alpha: float, lower: float, upper: float, atol: float = REGIME_ATOL) -> str:
    """Regime of a shared-channel IID attack: ``"lower"``, ``"upper"`` or ``"interior"``.

    Parameters
    ----------
    alpha : float
        The attack's delivery mean.
    lower, upper : float
        The region's bounds (``lower < upper``).
    atol : float, optional
        Absolute tolerance of "at a bound".

    Raises
    ------
    InputError
        If ``alpha`` lies outside ``[lower - atol, upper + atol]`` or ``lower >= upper``.
    """
    if not lower < upper:
        raise InputError(f"the region must have lower < upper; found [{lower!r}, {upper!r}]")
    if not lower - atol <= alpha <= upper + atol:
        raise InputError(f"alpha must lie in [{lower:.6g}, {upper:.6g}]; found {alpha!r}")
    if abs(alpha - lower) <= atol:
        return "lower"
    if abs(alpha - upper) <= atol:
        return "upper"
    return "interior"


@functools.lru_cache(maxsize=64)
def _regime_design(ratio: float, horizon: int, delivery: float) -> MPCDesign:
    """The paper plant on a shared channel with ``Q = Psi = I``, ``Omega = ratio I``.

    Cached per process: the points of a sweep that differ only in ``epsilon`` and ``protocol``
    share one design (its prediction matrices and laws), and the grid keeps them adjacent.
    """
    base = _paper().plants["shared"]
    plant = base.with_delivery(delivery)
    n, m = plant.n, plant.m
    return MPCDesign(plant, horizon, np.eye(n), ratio * np.eye(n), np.eye(m))


def regime_point(
    ratio: float,
    horizon: int,
    delivery: float,
    epsilon: float,
    protocol: str,
    seed: int | None = None,
) -> dict[str, Any]:
    r"""Regime of the optimal IID attack on the paper plant with ``Omega = ratio I``.

    Parameters
    ----------
    ratio : float
        State-to-input weight ratio: ``Omega = ratio I`` per step, ``Q = Psi = I``.
    horizon : int
        Prediction horizon ``N >= 1``.
    delivery : float
        Nominal delivery ``mu`` of the one shared channel.
    epsilon : float
        Half-width of the region ``C(mu, eps)`` (``> 0``; clipped to ``[0, 1]``).
    protocol : str
        ``"udp"`` or ``"tcp"``.
    seed : int, optional
        Accepted for :func:`dosctl.sweep.sweep` and unused: the point is deterministic.

    Returns
    -------
    dict
        ``regime`` (:data:`REGIMES`), ``alpha`` (the argmax), ``lower``, ``upper`` (region
        bounds), ``clipped_lower`` (``mu - eps < 0``), ``curvature``, ``h`` (half the second
        derivative of the attack term), ``stationary`` (its stationary point, NaN if linear),
        ``stationary_offset`` (``stationary - mu``), ``cost_increase`` (of the optimal attack,
        the paper's model), ``relative_increase`` (over the nominal cost), ``nominal_cost``,
        ``increase_lower`` and ``increase_upper`` (cost increase of the attack at each bound),
        ``upper_hurts`` (``increase_upper > 0``: more delivery than nominal raises the cost),
        ``margin`` (attack term at the upper bound minus at the lower bound).

    Raises
    ------
    InputError
        Bad arguments (non-positive ``ratio`` or ``epsilon``, ``delivery`` outside [0, 1],
        unknown protocol).
    """
    del seed  # deterministic point
    r = _positive("ratio", ratio)
    N = as_int("horizon", horizon, minimum=1)
    mu = _probability("delivery", delivery)
    eps = _positive("epsilon", epsilon)
    p = as_protocol(protocol)
    design = _regime_design(r, N, mu)
    region = DetectionRegion(mu, eps)
    x = design.plant.x_mean
    att = iid_attack(design, p, x, region)
    term = scalar_attack_term(design, p, x)
    lo, hi = (float(b[0]) for b in region.bounds)
    alpha = float(att.alpha)  # shared-channel region: one mean
    s = term.stationary_point
    nominal_term = float(term.value(mu))
    v_lo, v_hi = float(term.value(lo)), float(term.value(hi))
    tol = 1e-12 * max(1.0, abs(nominal_term))
    return {
        "regime": classify_regime(alpha, lo, hi),
        "alpha": alpha,
        "lower": lo,
        "upper": hi,
        "clipped_lower": bool(mu - eps < 0.0),
        "curvature": att.curvature,
        "h": term.h,
        "stationary": math.nan if s is None else float(s),
        "stationary_offset": math.nan if s is None else float(s) - mu,
        "cost_increase": att.cost_increase,
        "relative_increase": _rel(att.cost_increase, att.nominal_cost),
        "nominal_cost": att.nominal_cost,
        "increase_lower": v_lo - nominal_term,
        "increase_upper": v_hi - nominal_term,
        "upper_hurts": bool(v_hi - nominal_term > tol),
        "margin": v_hi - v_lo,
    }


def regime_grid(
    ratios: Sequence[float] | None = None,
    horizons: Sequence[int] = (2, 5, 10, 20, 40),
    deliveries: Sequence[float] = (0.05, 0.1, 0.2, 0.4, 0.7),
    epsilons: Sequence[float] = (0.1, 0.3),
    protocols: Sequence[str] = ("udp", "tcp"),
) -> dict[str, list[Any]]:
    """Grid of :func:`regime_point` (default: 10 x 5 x 5 x 2 x 2 = 1,000 points).

    Parameters
    ----------
    ratios : sequence of float, optional
        ``Omega / Psi`` ratios; default 10 values log-spaced over ``[0.01, 100]``.
    horizons, deliveries, epsilons, protocols : sequence
        The other axes. The default deliveries include small ``mu`` (``mu < eps``: the region
        is clipped at 0), the only place the upper regime can occur (module notes); ``0.7`` is
        the paper's.

    Returns
    -------
    dict
        Axis name -> values, in the order ``ratio, horizon, delivery, epsilon, protocol`` (the
        last two vary fastest, so points sharing a design are adjacent).
    """
    r = np.logspace(-2.0, 2.0, 10) if ratios is None else np.asarray(ratios, dtype=float)
    return {
        "ratio": [float(v) for v in r],
        "horizon": [int(v) for v in horizons],
        "delivery": [float(v) for v in deliveries],
        "epsilon": [float(v) for v in epsilons],
        "protocol": [str(v) for v in protocols],
    }


def regime_study(
    executor: Executor | str | None = None,
    grid: Grid | None = None,
    *,
    progress: bool | None = False,
    out: str | Path | None = None,
    seed: int = 0,
) -> pd.DataFrame:
    """Run :func:`regime_point` over ``grid`` (default :func:`regime_grid`) with the sweep.

    Parameters
    ----------
    executor : Executor, "serial" or None
        As for :func:`dosctl.sweep.sweep` (``None``: a local process pool).
    grid : mapping or iterable of mappings, optional
        Points (default :func:`regime_grid`, 1,000 points).
    progress : bool or None, optional
        Progress bar (default off).
    out : path, optional
        CSV output with a resumable journal (see :func:`dosctl.sweep.sweep`).
    seed : int, optional
        Base seed of the sweep.

    Returns
    -------
    pandas.DataFrame
        One row per point: the point, ``seed``, ``error`` and the columns of
        :func:`regime_point`.
    """
    return _study(
        regime_point, regime_grid() if grid is None else grid, executor, progress, out, seed
    )


def summarise_regimes(df: pd.DataFrame) -> pd.DataFrame:
    """Count regimes per protocol and region clipping.

    Returns
    -------
    pandas.DataFrame
        One row per ``(protocol, clipped_lower)``: ``points``, one count column per regime,
        ``upper_hurts`` (points where the upper bound raises the cost above nominal),
        ``median_relative_increase``.
    """
    d = _ok(df)
    rows = []
    for (proto, clipped), g in d.groupby(["protocol", "clipped_lower"], sort=True):
        row: dict[str, Any] = {"protocol": proto, "clipped_lower": bool(clipped), "points": len(g)}
        for reg in REGIMES:
            row[reg] = int((g["regime"] == reg).sum())
        row["upper_hurts"] = int(g["upper_hurts"].astype(bool).sum())
        row["median_relative_increase"] = float(g["relative_increase"].median())
        rows.append(row)
    return pd.DataFrame(rows)


def regime_map(
    df: pd.DataFrame, protocol: str, column: str = "regime", value: str = "upper"
) -> pd.DataFrame:
    """Fraction of points with ``df[column] == value`` over ``ratio`` (rows) x ``delivery``.

    The fraction is over the other axes (horizon, epsilon) of the grid; ``column="upper_hurts"``
    with ``value=True`` maps where more delivery raises the cost.
    """
    d = _ok(df)
    d = d[d["protocol"] == protocol]
    if d.empty:
        raise InputError(f"no rows for protocol {protocol!r}; found {sorted(set(df['protocol']))}")
    hit = (d[column] == value).astype(float)
    return (
        d.assign(_hit=hit)
        .pivot_table(index="ratio", columns="delivery", values="_hit", aggfunc="mean")
        .sort_index()
    )


# ================================================================== (b) memory gain
_CHANNELS = ("shared", "independent")


def _memory_design(channel: str, delivery: float, delivery2: float | None, horizon: int) -> Any:
    cfg = _paper()
    base = cfg.plants["shared"]
    file_design = cfg.designs["shared"]
    n, m = base.n, base.m
    if channel == "shared":
        if delivery2 is not None:
            raise InputError(
                "delivery2 is the second channel of independent channels; expected None for "
                f"channel 'shared', found {delivery2!r}"
            )
        chan: float | list[float] = delivery
    else:
        chan = [delivery, delivery if delivery2 is None else delivery2]
    plant = base.with_delivery(chan)
    # the file's per-step weights (Q = Omega = Psi = I), with this horizon
    design = MPCDesign(
        plant, horizon, file_design.Q, file_design.Omega[:n, :n], file_design.Psi[:m, :m]
    )
    return design, chan


def memory_gain_point(
    protocol: str,
    channel: str,
    delivery: float,
    epsilon: float,
    horizon: int = 10,
    delivery2: float | None = None,
    seed: int | None = None,
) -> dict[str, Any]:
    """Gain of the non-stationary attack over the best IID attack on the paper system.

    Parameters
    ----------
    protocol : str
        ``"udp"`` or ``"tcp"``.
    channel : str
        ``"shared"`` (one draw per step gates both inputs) or ``"independent"``.
    delivery : float
        Nominal delivery of the (first) channel.
    epsilon : float
        Region half-width (every channel).
    horizon : int, optional
        Horizon ``N`` (default 10, the file's); weights ``Q``, ``Omega``, ``Psi`` are the file's
        per-step ones.
    delivery2 : float, optional
        Second channel of independent channels (default: equal to ``delivery``); ``0.01`` with
        ``delivery = 0.7`` is the paper's ``diag(0.7, 0.01)``.
    seed : int, optional
        Accepted for :func:`dosctl.sweep.sweep` and unused: the point is deterministic.

    Returns
    -------
    dict
        ``case``; paper's model (what both attacks maximise): ``nominal_cost``, ``iid_cost``,
        ``ns_cost``, ``iid_increase``, ``ns_increase``, ``gain`` (``ns - iid``), ``rel_gain``
        (``gain / |iid_increase|``), ``pays`` (``rel_gain > MEMORY_PAYS_RTOL``);
        ``sched_exact_gain``, ``sched_exact_rel_gain``: the same two schedules under the exact
        expectation (:meth:`~dosctl.MPCDesign.exact_expected_cost`); ``exact_*``: both attacks
        re-optimised for the exact expectation (:func:`exact_attack_quadratic`, certified
        ``exact_certified``, ``exact_pays``); exact expected closed-loop cost over ``N`` steps
        with the model's schedules applied: ``cl_*``; the model solver's ``certified``, ``gap``,
        ``nodes``; ``steps_off_iid`` (steps where the schedule differs from the IID means),
        ``iid_alpha`` (first channel's IID mean) and ``ns_first`` (first step's mean, first
        channel).

    Raises
    ------
    InputError
        Bad arguments (unknown channel or protocol, probabilities outside [0, 1], ...).
    """
    del seed  # deterministic point
    p = as_protocol(protocol)
    if channel not in _CHANNELS:
        raise InputError(f"channel must be one of {_CHANNELS}; found {channel!r}")
    mu = _probability("delivery", delivery)
    mu2 = None if delivery2 is None else _probability("delivery2", delivery2)
    eps = _positive("epsilon", epsilon)
    N = as_int("horizon", horizon, minimum=1)
    design, chan = _memory_design(channel, mu, mu2, N)
    x = design.plant.x_mean
    region = DetectionRegion(chan, eps)
    ns = nonstationary_attack(design, p, x, region)
    iid_sched = np.tile(ns.iid_delivery, (N, 1))
    nominal = design.expected_cost(p, x)
    iid_cost, ns_cost = ns.iid_expected_cost, ns.expected_cost
    ex_nom = design.exact_expected_cost(p, x)
    ex_iid = design.exact_expected_cost(p, x, iid_sched)
    ex_ns = design.exact_expected_cost(p, x, ns.delivery)

    def cl(delivery: Any) -> float:
        return expected_closed_loop_cost(design, p, delivery, x0=x, steps=N).terminal_cost

    cl_nom, cl_iid, cl_ns = cl(None), cl(iid_sched), cl(ns.delivery)
    gain = ns_cost - iid_cost
    if channel == "shared":
        case = "shared"
    elif mu2 is None:
        case = "independent, mu2 = mu"
    else:
        case = f"independent, mu2 = {mu2:g}"
    off = np.any(np.abs(ns.delivery - iid_sched) > 1e-9, axis=1)
    return {
        "case": case,
        "nominal_cost": nominal,
        "iid_cost": iid_cost,
        "ns_cost": ns_cost,
        "iid_increase": iid_cost - nominal,
        "ns_increase": ns_cost - nominal,
        "gain": gain,
        "rel_gain": _rel(gain, iid_cost - nominal),
        "pays": bool(_rel(gain, iid_cost - nominal) > MEMORY_PAYS_RTOL),
        "sched_exact_gain": ex_ns - ex_iid,
        "sched_exact_rel_gain": _rel(ex_ns - ex_iid, ex_iid - ex_nom),
        **_exact_gain(design, p, x, region),
        "cl_nominal_cost": cl_nom,
        "cl_iid_cost": cl_iid,
        "cl_ns_cost": cl_ns,
        "cl_gain": cl_ns - cl_iid,
        "cl_rel_gain": _rel(cl_ns - cl_iid, cl_iid - cl_nom),
        "certified": ns.certified,
        "gap": ns.gap,
        "nodes": ns.nodes,
        "steps_off_iid": int(off.sum()),
        "iid_alpha": float(ns.iid_delivery[0]),
        "ns_first": float(ns.delivery[0, 0]),
    }


def memory_gain_grid(
    deliveries: Sequence[float] = (0.3, 0.5, 0.7, 0.9),
    epsilons: Sequence[float] = (0.05, 0.1, 0.2),
    horizons: Sequence[int] = (5, 10),
    protocols: Sequence[str] = ("udp", "tcp"),
    paper_second_channel: float | None = 0.01,
) -> list[dict[str, Any]]:
    """Points of :func:`memory_gain_point` (default 2 x 3 x 4 x 3 x 2 = 144 points).

    Per protocol, delivery, epsilon and horizon: the shared channel, independent channels at
    equal deliveries, and (with ``paper_second_channel``) independent channels with the second
    at that delivery (``0.01``: the paper's ``diag(mu, 0.01)``). Every point carries the same
    keys (``delivery2`` is ``None`` where unused).
    """
    pts: list[dict[str, Any]] = []
    seconds: list[float | None] = [None]
    if paper_second_channel is not None:
        seconds.append(float(paper_second_channel))
    for proto in protocols:
        for N in horizons:
            for mu in deliveries:
                for eps in epsilons:
                    base = {
                        "protocol": str(proto),
                        "delivery": float(mu),
                        "epsilon": float(eps),
                        "horizon": int(N),
                    }
                    pts.append({**base, "channel": "shared", "delivery2": None})
                    for d2 in seconds:
                        pts.append({**base, "channel": "independent", "delivery2": d2})
    return pts


def memory_gain_study(
    executor: Executor | str | None = None,
    grid: Grid | None = None,
    *,
    progress: bool | None = False,
    out: str | Path | None = None,
    seed: int = 0,
) -> pd.DataFrame:
    """Run :func:`memory_gain_point` over ``grid`` (default :func:`memory_gain_grid`).

    Parameters are those of :func:`regime_study`.

    Returns
    -------
    pandas.DataFrame
        One row per point with the columns of :func:`memory_gain_point`.
    """
    return _study(
        memory_gain_point,
        memory_gain_grid() if grid is None else grid,
        executor,
        progress,
        out,
        seed,
    )


#: Alias of :func:`memory_gain_study` (the name the ``dosctl sweep memory`` command uses).
memory_study = memory_gain_study


def _gain_summary(g: pd.DataFrame, prefix: str) -> dict[str, Any]:
    rel = g[f"{prefix}rel_gain"]
    gain = g[f"{prefix}gain"]
    return {
        f"{prefix}pays": int((rel > MEMORY_PAYS_RTOL).sum()),
        f"{prefix}hurts": int((rel < -MEMORY_PAYS_RTOL).sum()),
        f"{prefix}max_rel_gain": float(rel.max()),
        f"{prefix}min_rel_gain": float(rel.min()),
        f"{prefix}max_gain": float(gain.max()),
    }


def summarise_memory_gain(df: pd.DataFrame) -> pd.DataFrame:
    """How often and by how much memory pays, per protocol and channel case.

    Returns
    -------
    pandas.DataFrame
        One row per ``(protocol, case)``: ``points``, ``certified``; for the paper's model
        (no prefix), the model's schedules under the exact expectation (``sched_exact_``), the
        attacks re-optimised for the exact expectation (``exact_``) and the model's schedules in
        the closed loop (``cl_``): points
        where memory pays (relative gain above :data:`MEMORY_PAYS_RTOL`), where the
        non-stationary schedule does worse than the IID one (``hurts``), and the largest and
        smallest relative gains and the largest absolute gain.
    """
    d = _ok(df)
    rows = []
    for (proto, case), g in d.groupby(["protocol", "case"], sort=True):
        row: dict[str, Any] = {
            "protocol": proto,
            "case": case,
            "points": len(g),
            "certified": int(g["certified"].astype(bool).sum()),
        }
        for prefix in ("", "sched_exact_", "exact_", "cl_"):
            row.update(_gain_summary(g, prefix))
        rows.append(row)
    return pd.DataFrame(rows)


# ================================================================== (c) random plants
#: Largest state dimension and number of inputs of :func:`random_plant`.
RANDOM_MAX_N, RANDOM_MAX_M = 4, 2
_MAX_DRAWS = 100


def random_plant(
    n: int, m: int, seed: int, shared: bool, horizon: int = 6
) -> tuple[MPCDesign, DetectionRegion, FloatArray, dict[str, float]]:
    """A random reachable plant, design, region and state direction from ``seed``.

    Draws from ``numpy.random.default_rng(seed)``, in this order whatever ``shared`` is (so a
    seed gives the same plant, weights and means for both channel models): ``A`` (normal,
    rescaled to a spectral radius uniform in ``[0.5, 1.2]``) and ``B`` (normal), redrawn until
    ``(A, B)`` is reachable and ``rank B = m``; per-step weights ``Omega = diag(10^U(-1, 1))``
    (``n``), ``Psi = diag(10^U(-1, 1))`` (``m``), ``Q = I``; channel deliveries ``U(0.3,
    0.95)`` (``m``; a shared channel takes the first); ``eps ~ U(0.05, 0.25)``; the state, a
    uniform unit direction (the attack depends on the direction only, NOTES §2). Process noise
    is ``0.01 I`` (it does not affect the attack).

    Parameters
    ----------
    n, m : int
        State and input dimensions, ``1 <= m <= n <= 4``, ``m <= 2``.
    seed : int
        Seed of the generator.
    shared : bool
        One shared channel (one draw per step gates all inputs) or independent channels.
    horizon : int, optional
        Horizon ``N`` (default 6).

    Returns
    -------
    design, region, x, info
        ``info`` holds ``spectral_radius``, ``mu`` (first channel), ``epsilon``, ``draws``.

    Raises
    ------
    InputError
        Dimensions out of range, or no reachable draw in 100 attempts.
    """
    n = as_int("n", n, minimum=1)
    m = as_int("m", m, minimum=1)
    if n > RANDOM_MAX_N or m > RANDOM_MAX_M or m > n:
        raise InputError(
            f"random plants need 1 <= m <= n, n <= {RANDOM_MAX_N}, m <= {RANDOM_MAX_M} "
            f"(rank B = m); found n = {n}, m = {m}"
        )
    seed = as_int("seed", seed, minimum=0)
    N = as_int("horizon", horizon, minimum=1)
    rng = np.random.default_rng(seed)
    draws = 0
    while True:
        draws += 1
        A = rng.normal(size=(n, n))
        rho = float(np.max(np.abs(np.linalg.eigvals(A))))
        target = float(rng.uniform(0.5, 1.2))
        A = A * (target / rho) if rho > 0 else A
        B = rng.normal(size=(n, m))
        reach = np.linalg.matrix_rank(np.asarray(control.ctrb(A, B)))
        if reach == n and np.linalg.matrix_rank(B) == m:
            break
        if draws >= _MAX_DRAWS:  # pragma: no cover - a normal draw is reachable a.s.
            raise InputError(f"no reachable (A, B) in {_MAX_DRAWS} draws for seed {seed}")
    omega = 10.0 ** rng.uniform(-1.0, 1.0, size=n)
    psi = 10.0 ** rng.uniform(-1.0, 1.0, size=m)
    mus = rng.uniform(0.3, 0.95, size=m)
    eps = float(rng.uniform(0.05, 0.25))
    x = rng.normal(size=n)
    x = x / np.linalg.norm(x)
    sys = control.ss(A, B, np.eye(n), np.zeros((n, m)), 1.0)
    chan: float | FloatArray = float(mus[0]) if shared else mus
    plant = NetworkedPlant(sys, chan, 0.01 * np.eye(n), x_mean=x)
    design = MPCDesign(plant, N, np.eye(n), np.diag(omega), np.diag(psi))
    info = {
        "spectral_radius": float(np.max(np.abs(np.linalg.eigvals(A)))),
        "mu": float(mus[0]),
        "epsilon": eps,
        "draws": float(draws),
    }
    return design, DetectionRegion(chan, eps), x, info


def random_plant_point(
    n: int, m: int, seed: int, protocol: str, shared: bool, horizon: int = 6
) -> dict[str, Any]:
    """Does attacker memory pay on a random plant? (:func:`random_plant` from ``seed``).

    Parameters
    ----------
    n, m, seed, shared, horizon
        See :func:`random_plant`.
    protocol : str
        ``"udp"`` or ``"tcp"``.

    Returns
    -------
    dict
        ``spectral_radius``, ``mu``, ``epsilon``; ``nominal_cost``; ``iid_increase`` and
        ``ns_increase`` (paper's model, over nominal); ``gain`` (``ns - iid``), ``rel_gain``
        (``gain / |iid_increase|``), ``pays`` (``rel_gain > MEMORY_PAYS_RTOL``); the certificate
        ``certified``, ``gap``, ``upper_bound``, ``nodes``; ``iid_regime`` (shared channel: the
        IID attack's regime; independent: ``"vertex"`` or ``"face"``); ``ns_interior`` (number
        of schedule entries strictly inside their bounds); ``steps_off_iid``; as in
        :func:`memory_gain_point`: ``sched_exact_gain``, ``sched_exact_rel_gain`` (the model's
        schedules under the exact expectation) and the ``exact_*`` columns (both attacks
        re-optimised for the exact expectation).

    Notes
    -----
    :func:`dosctl.sweep.sweep` replaces a grid column named ``seed`` by its own per-point seed;
    sweep :func:`random_plant_sweep_point` (grid column ``plant_seed``) instead.
    """
    p = as_protocol(protocol)
    design, region, x, info = random_plant(n, m, seed, bool(shared), horizon)
    N, mm = design.horizon, design.plant.m
    ns = nonstationary_attack(design, p, x, region)
    nominal = design.expected_cost(p, x)
    iid_inc = ns.iid_expected_cost - nominal
    gain = ns.expected_cost - ns.iid_expected_cost
    lo, hi = (np.asarray(b, dtype=float) for b in region.bounds)
    if design.plant.shared_channel:
        iid_regime = classify_regime(float(ns.iid_delivery[0]), float(lo[0]), float(hi[0]), 1e-9)
        lo_t, hi_t = np.full((N, mm), lo[0]), np.full((N, mm), hi[0])
        inner = ns.delivery[:, :1]
        interior = (inner > lo_t[:, :1] + 1e-9) & (inner < hi_t[:, :1] - 1e-9)
    else:
        at_bound = np.minimum(np.abs(ns.iid_delivery - lo), np.abs(ns.iid_delivery - hi)) <= 1e-9
        iid_regime = "vertex" if bool(np.all(at_bound)) else "face"
        interior = (ns.delivery > lo + 1e-9) & (ns.delivery < hi - 1e-9)
    iid_sched = np.tile(ns.iid_delivery, (N, 1))
    off = np.any(np.abs(ns.delivery - iid_sched) > 1e-9, axis=1)
    rel = _rel(gain, iid_inc)
    ex_iid = design.exact_expected_cost(p, x, iid_sched)
    ex_ns = design.exact_expected_cost(p, x, ns.delivery)
    ex_nom = design.exact_expected_cost(p, x)
    return {
        "spectral_radius": info["spectral_radius"],
        "mu": info["mu"],
        "epsilon": info["epsilon"],
        "nominal_cost": nominal,
        "iid_increase": iid_inc,
        "ns_increase": ns.expected_cost - nominal,
        "gain": gain,
        "rel_gain": rel,
        "pays": bool(rel > MEMORY_PAYS_RTOL),
        "certified": ns.certified,
        "gap": ns.gap,
        "upper_bound": ns.upper_bound + ns.const - nominal,
        "nodes": ns.nodes,
        "iid_regime": iid_regime,
        "ns_interior": int(interior.sum()),
        "steps_off_iid": int(off.sum()),
        "sched_exact_gain": ex_ns - ex_iid,
        "sched_exact_rel_gain": _rel(ex_ns - ex_iid, ex_iid - ex_nom),
        **_exact_gain(design, p, x, region),
    }


def random_plant_sweep_point(
    n: int, m: int, plant_seed: int, protocol: str, shared: bool, horizon: int = 6
) -> dict[str, Any]:
    """:func:`random_plant_point` with the plant's seed in a grid column ``plant_seed``.

    The sweep overwrites a column named ``seed`` with its own derived seed, which would give
    each protocol and channel model a different plant; ``plant_seed`` keeps them paired.
    """
    return random_plant_point(n, m, plant_seed, protocol, shared, horizon)


def random_plant_grid(
    plants: int = 50,
    dims: Sequence[tuple[int, int]] = ((2, 1), (2, 2), (3, 1), (3, 2), (4, 2)),
    protocols: Sequence[str] = ("udp", "tcp"),
    horizon: int = 6,
) -> list[dict[str, Any]]:
    """Points of :func:`random_plant_sweep_point` (default 50 plants x 5 shapes: 1,600 points).

    Every plant (seed ``0 .. plants - 1`` per shape) is evaluated under both protocols and,
    when ``m > 1``, both channel models (with ``m = 1`` the two models coincide; only the shared
    one is kept).
    """
    k = as_int("plants", plants, minimum=1)
    pts: list[dict[str, Any]] = []
    for n, m in dims:
        for s in range(k):
            for proto in protocols:
                for shared in (True, False) if m > 1 else (True,):
                    pts.append(
                        {
                            "n": int(n),
                            "m": int(m),
                            "plant_seed": s,
                            "protocol": str(proto),
                            "shared": shared,
                            "horizon": int(horizon),
                        }
                    )
    return pts


def random_plant_study(
    executor: Executor | str | None = None,
    grid: Grid | None = None,
    *,
    progress: bool | None = False,
    out: str | Path | None = None,
    seed: int = 0,
) -> pd.DataFrame:
    """Run :func:`random_plant_sweep_point` over ``grid`` (default :func:`random_plant_grid`).

    Parameters are those of :func:`regime_study`.

    Returns
    -------
    pandas.DataFrame
        One row per point with the columns of :func:`random_plant_point`.
    """
    return _study(
        random_plant_sweep_point,
        random_plant_grid() if grid is None else grid,
        executor,
        progress,
        out,
        seed,
    )


def summarise_random_plants(df: pd.DataFrame) -> pd.DataFrame:
    """How often and by how much memory pays on random plants, per protocol and channel model.

    Returns
    -------
    pandas.DataFrame
        One row per ``(protocol, shared)``: ``points``, ``certified``, ``pays`` (count),
        ``pays_fraction``, ``median_rel_gain_when_pays``, ``max_rel_gain``, ``interior``
        (points whose schedule has an entry strictly inside its bounds).
    """
    d = _ok(df)
    rows = []
    for (proto, shared), g in d.groupby(["protocol", "shared"], sort=True):
        pays = g["pays"].astype(bool)
        xpays = g["exact_pays"].astype(bool)
        rel = g["rel_gain"]
        rows.append(
            {
                "protocol": proto,
                "shared": bool(shared),
                "points": len(g),
                "certified": int(g["certified"].astype(bool).sum()),
                "pays": int(pays.sum()),
                "pays_fraction": float(pays.mean()),
                "median_rel_gain_when_pays": float(rel[pays].median()) if pays.any() else 0.0,
                "max_rel_gain": float(rel.max()),
                "interior": int((g["ns_interior"] > 0).sum()),
                "sched_exact_hurts": int((g["sched_exact_rel_gain"] < -MEMORY_PAYS_RTOL).sum()),
                "exact_certified": int(g["exact_certified"].astype(bool).sum()),
                "exact_pays": int(xpays.sum()),
                "exact_pays_fraction": float(xpays.mean()),
                "exact_median_rel_gain_when_pays": (
                    float(g["exact_rel_gain"][xpays].median()) if xpays.any() else 0.0
                ),
                "exact_max_rel_gain": float(g["exact_rel_gain"].max()),
            }
        )
    return pd.DataFrame(rows)


# ====================================================== (d) detection-aware (thin wrapper)
def detection_point(
    protocol: str,
    channel: str,
    budget: float,
    steps: int = 50,
    burn_in: int = 10,
    relative: bool = False,
    seed: int | None = None,
) -> dict[str, Any]:
    """Detection-aware IID attack on the paper system (:mod:`dosctl.detection_aware`).

    A thin wrapper for sweeps: the file's design and region of ``channel`` (``"shared"`` or
    ``"independent"``), state ``x_mean``, and
    :func:`dosctl.detection_aware.detection_aware_attack` with the given alarm budget.

    Returns
    -------
    dict
        The attack's :meth:`~dosctl.detection_aware.DetectionAwareAttack.as_dict` (already
        flat) without the point's own inputs.
    """
    del seed  # deterministic point
    from ..attacks.detection_aware import detection_aware_attack

    cfg = _paper()
    if channel not in cfg.designs:
        raise InputError(f"channel must be one of {cfg.channels}; found {channel!r}")
    design = cfg.designs[channel]
    res = detection_aware_attack(
        design,
        protocol,
        design.plant.x_mean,
        cfg.region(channel),
        budget=budget,
        steps=steps,
        burn_in=burn_in,
        relative=relative,
    )
    row = dict(res.as_dict())
    for key in ("protocol", "budget", "relative"):  # inputs of the point: already in the row
        row.pop(key, None)
    return row


def detection_grid(
    budgets: Sequence[float] = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0),
) -> list[dict[str, Any]]:
    """Default grid of study (d): excess alarm budgets x protocols x channels of the paper system.

    Budgets are excesses over the nominal false-alarm probability (``relative=True``), by step
    50 with a burn-in of 10 steps.
    """
    return [
        {"protocol": p, "channel": ch, "budget": float(b), "relative": True}
        for p in ("udp", "tcp")
        for ch in ("shared", "independent")
        for b in budgets
    ]


def detection_study(
    executor: Executor | str | None = None,
    grid: Grid | None = None,
    *,
    progress: bool | None = False,
    out: str | Path | None = None,
    seed: int = 0,
) -> pd.DataFrame:
    """Run :func:`detection_point` over ``grid`` (default :func:`detection_grid`): study (d).

    Parameters are those of :func:`regime_study`.

    Returns
    -------
    pandas.DataFrame
        One row per point: the detection-aware attack, its exact alarm probability and cost
        increase.
    """
    return _study(
        detection_point,
        detection_grid() if grid is None else grid,
        executor,
        progress,
        out,
        seed,
    )
