"""Study (c): does attacker memory pay on random plants? (:func:`random_plant_point`).

Random reachable plants (``n <= 4``, ``m <= 2``, ``rank B = m``) with random weights, channels,
regions and state directions, all drawn from ``numpy.random.default_rng(seed)`` in a fixed order
(the same ``seed`` gives the same plant for both protocols and both channel models): how often
the non-stationary attack (Section VI) beats the best IID attack (Theorems 1-2),
``(ns - iid) / |iid - nominal|``, with the solver certificate.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import control
import numpy as np
import pandas as pd

from .._validate import FloatArray, as_int
from ..attacks.nonstationary import nonstationary_attack
from ..errors import InputError
from ..model.design import MPCDesign
from ..model.plant import NetworkedPlant
from ..model.protocols import as_protocol
from ..model.random_systems import reachable_system
from ..monitors.detection import DetectionRegion
from ._common import ok_rows, relative_gain
from .memory import MEMORY_PAYS_RTOL, exact_gain
from .regimes import classify_regime
from .study import Study

__all__ = [
    "RANDOM_MAX_M",
    "RANDOM_MAX_N",
    "random_plant",
    "random_plant_grid",
    "random_plant_point",
    "random_plant_study",
    "random_plant_sweep_point",
    "summarise_random_plants",
]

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
    ``(A, B)`` is reachable and ``rank B = m``
    (:func:`dosctl.model.random_systems.reachable_system`);
    per-step weights ``Omega = diag(10^U(-1, 1))`` (``n``), ``Psi = diag(10^U(-1, 1))``
    (``m``), ``Q = I``; channel deliveries ``U(0.3, 0.95)`` (``m``; a shared channel takes the
    first); ``eps ~ U(0.05, 0.25)``; the state, a uniform unit direction (the attack depends on
    the state only through ``x x'``, so on its direction). Process noise is ``0.01 I`` (it does
    not affect the attack).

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
    A, B, draws = reachable_system(rng, n, m, spectral_radius=(0.5, 1.2), max_draws=_MAX_DRAWS)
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
    :func:`dosctl.sweep` replaces a grid column named ``seed`` by its own per-point seed;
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
    rel = relative_gain(gain, iid_inc)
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
        "upper_bound": ns.upper_bound - nominal,
        "nodes": ns.nodes,
        "iid_regime": iid_regime,
        "ns_interior": int(interior.sum()),
        "steps_off_iid": int(off.sum()),
        "sched_exact_gain": ex_ns - ex_iid,
        "sched_exact_rel_gain": relative_gain(ex_ns - ex_iid, ex_iid - ex_nom),
        **exact_gain(design, p, x, region),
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



def summarise_random_plants(df: pd.DataFrame) -> pd.DataFrame:
    """How often and by how much memory pays on random plants, per protocol and channel model.

    Returns
    -------
    pandas.DataFrame
        One row per ``(protocol, shared)``: ``points``, ``certified``, ``pays`` (count),
        ``pays_fraction``, ``median_rel_gain_when_pays``, ``max_rel_gain``, ``interior``
        (points whose schedule has an entry strictly inside its bounds).
    """
    d = ok_rows(df)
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



#: Study (c): :func:`random_plant_sweep_point` over :func:`random_plant_grid` (1,600 points),
#: summarised by :func:`summarise_random_plants`.
random_plant_study = Study(
    "random", random_plant_sweep_point, random_plant_grid, summarise_random_plants
)
