"""``dosctl analyse``: gates, IID and non-stationary attack tables for a user's own system."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ._validate import as_vector
from .attacks.iid import iid_attack
from .attacks.nonstationary import nonstationary_attack
from .closedloop import critical_delivery, spectral_radius
from .config import load_system
from .protocols import Protocol

__all__ = ["analyse_system"]


def analyse_system(path: str | Path | None = None, x: Any = None) -> dict[str, pd.DataFrame]:
    """Analyse every channel of a system file, both protocols.

    Parameters
    ----------
    path : path, optional
        System TOML file (format in ``data/paper_test_system.toml``); default: the paper system.
    x : array_like (n,), optional
        State at which attacks are computed; default: the file's ``x_mean``. The optimal
        attacks depend on the direction of ``x`` only (NOTES §2).

    Returns
    -------
    dict of DataFrame
        ``gates`` (reachability rank, smallest eigenvalue of Delta_Gamma, mean-square stability
        at the nominal channel, critical delivery) and ``attacks`` (nominal, IID and certified
        non-stationary expected horizon costs, Sections IV-VI).
    """
    cfg = load_system(path)
    gates, attacks = [], []
    for channel, design in cfg.designs.items():
        plant = design.plant
        region = cfg.region(channel)
        xs = plant.x_mean if x is None else as_vector("x", x, plant.n)
        for protocol in (Protocol.UDP, Protocol.TCP):
            gates.append({
                "channel": channel,
                "protocol": str(protocol),
                "reachability rank": plant.reachability_rank,
                "n": plant.n,
                "min eig Delta_Gamma": float(np.linalg.eigvalsh(design.Delta_Gamma).min()),
                "spectral radius (nominal)": spectral_radius(design, protocol),
                "critical delivery": critical_delivery(design, protocol),
            })
            iid = iid_attack(design, protocol, xs, region)
            ns = nonstationary_attack(design, protocol, xs, region)
            attacks.append({
                "channel": channel,
                "protocol": str(protocol),
                "nominal cost": iid.nominal_cost,
                "iid alpha": np.atleast_1d(iid.alpha).round(6).tolist(),
                "iid cost": iid.expected_cost,
                "iid method": iid.method,
                "nonstationary cost": ns.expected_cost,
                "nonstationary first step": np.asarray(ns.delivery[0]).round(6).tolist(),
                "certified": bool(ns.certified),
                "gap": float(ns.gap),
                "memory gain": ns.expected_cost - iid.expected_cost,
            })
    return {"gates": pd.DataFrame(gates), "attacks": pd.DataFrame(attacks)}
