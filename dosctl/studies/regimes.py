r"""Study (a): regimes of the optimal IID attack on the paper plant (:func:`regime_point`).

The paper's plant (:func:`dosctl.load_system`: ``A``, ``B``, ``Sigma_W``, ``x_mean``) with
``Q = Psi = I``, ``Omega = ratio * I`` per step, horizon ``N``, one shared channel with delivery
``mu`` and the region ``C(mu, eps)`` (clipped to ``[0, 1]``). The optimal IID attack
(:func:`dosctl.iid_attack`, Theorems 1-2) at ``x_mean`` sits at the region's **lower**
bound, its **upper** bound (more delivery than nominal is the most harmful attack) or in the
**interior** (``alpha_max`` of label ``eq24``).

*What the closed forms imply* (checked by the tests, not assumed). On a scalar nominal channel
(:math:`\bar\nu = \mu I`) write the attack term as :math:`h\alpha^2 + b\alpha` and
:math:`\langle\cdot\rangle` as in :mod:`dosctl.attacks.iid`. Its stationary point is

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
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from .._validate import as_float, as_int, as_probability
from ..attacks.iid import iid_attack, scalar_attack_term
from ..errors import InputError
from ..model.channel import Channel
from ..model.design import MPCDesign
from ..model.protocols import as_protocol
from ..monitors.detection import DetectionRegion
from ._common import base_plant, ok_rows, relative_gain, study_system
from .study import Study

__all__ = [
    "REGIMES",
    "REGIME_ATOL",
    "classify_regime",
    "regime_grid",
    "regime_map",
    "regime_point",
    "regime_study",
    "summarise_regimes",
]

#: The three regimes of the optimal IID attack on a shared channel.
REGIMES = ("lower", "upper", "interior")

#: Absolute tolerance of :func:`classify_regime` (the IID solver returns the bounds exactly).
REGIME_ATOL = 1e-12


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
def _regime_design(
    ratio: float, horizon: int, delivery: float, system: str | None = None
) -> MPCDesign:
    """The paper plant (or ``system``'s) on a shared channel, ``Q = Psi = I``, ``Omega = ratio I``.

    Cached per process: the points of a sweep that differ only in ``epsilon`` and ``protocol``
    share one design (its prediction matrices and laws), and the grid keeps them adjacent.
    """
    plant = base_plant(study_system(system)).with_channel(Channel.shared(delivery))
    n, m = plant.n, plant.m
    return MPCDesign(plant, horizon, np.eye(n), ratio * np.eye(n), np.eye(m))


def regime_point(
    ratio: float,
    horizon: int,
    delivery: float,
    epsilon: float,
    protocol: str,
    seed: int | None = None,
    system: str | None = None,
) -> dict[str, Any]:
    r"""Regime of the optimal IID attack on the paper plant (or another) with ``Omega = ratio I``.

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
        Accepted for :func:`dosctl.sweep` and unused: the point is deterministic.
    system : str, optional
        Path of a system file whose plant (``A``, ``B``, noise, ``x_mean``: that of its first
        channel entry) replaces the paper's, on a shared channel of delivery ``delivery``.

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
    r = as_float("ratio", ratio, minimum=0.0, strict_minimum=True)
    N = as_int("horizon", horizon, minimum=1)
    mu = as_probability("delivery", delivery)
    eps = as_float("epsilon", epsilon, minimum=0.0, strict_minimum=True)
    p = as_protocol(protocol)
    design = _regime_design(r, N, mu, None if system is None else str(system))
    region = DetectionRegion(mu, eps)
    x = design.plant.x_mean
    att = iid_attack(design, p, x, region)
    term = scalar_attack_term(design, p, x)
    lo, hi = (float(b[0]) for b in region.bounds)
    alpha = float(att.delivery)  # shared-channel region: one mean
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
        "relative_increase": relative_gain(att.cost_increase, att.nominal_cost),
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
    system: str | None = None,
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
    system : str, optional
        A system file's path for every point (:func:`regime_point`; default: the paper's
        plant, and no ``system`` axis).

    Returns
    -------
    dict
        Axis name -> values, in the order ``ratio, horizon, delivery, epsilon, protocol`` (the
        last two vary fastest, so points sharing a design are adjacent), then ``system`` when
        given.
    """
    r = np.logspace(-2.0, 2.0, 10) if ratios is None else np.asarray(ratios, dtype=float)
    grid: dict[str, list[Any]] = {
        "ratio": [float(v) for v in r],
        "horizon": [int(v) for v in horizons],
        "delivery": [float(v) for v in deliveries],
        "epsilon": [float(v) for v in epsilons],
        "protocol": [str(v) for v in protocols],
    }
    if system is not None:
        grid["system"] = [str(system)]
    return grid



def summarise_regimes(df: pd.DataFrame) -> pd.DataFrame:
    """Count regimes per protocol and region clipping.

    Returns
    -------
    pandas.DataFrame
        One row per ``(protocol, clipped_lower)``: ``points``, one count column per regime,
        ``upper_hurts`` (points where the upper bound raises the cost above nominal),
        ``median_relative_increase``.
    """
    d = ok_rows(df)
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
    d = ok_rows(df)
    d = d[d["protocol"] == protocol]
    if d.empty:
        raise InputError(f"no rows for protocol {protocol!r}; found {sorted(set(df['protocol']))}")
    hit = (d[column] == value).astype(float)
    return (
        d.assign(_hit=hit)
        .pivot_table(index="ratio", columns="delivery", values="_hit", aggfunc="mean")
        .sort_index()
    )



#: Study (a): :func:`regime_point` over :func:`regime_grid` (1,000 points), summarised by
#: :func:`summarise_regimes`. Call it as ``regime_study(executor, grid, progress=, out=, seed=)``.
regime_study = Study("regime", regime_point, regime_grid, summarise_regimes)
