"""``dosctl analyse``: gates, IID, non-stationary (and jamming) attack tables of a system."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ._validate import as_vector
from .attacks.iid import iid_attack
from .attacks.jamming import jamming_schedule
from .attacks.nonstationary import nonstationary_attack
from .errors import DosctlWarning
from .infra.attack_spec import JammingSpec
from .infra.config import SystemConfig, load_system
from .infra.progress import progress_bar
from .loop.moments import critical_delivery, spectral_radius
from .model.protocols import Protocol

__all__ = ["analyse_system"]


def analyse_system(
    path: str | Path | SystemConfig | None = None,
    x: Any = None,
    jamming: JammingSpec | None = None,
    *,
    progress: bool | None = False,
    log: Callable[[str], None] | None = None,
) -> dict[str, pd.DataFrame]:
    """Analyse every channel of a config file, both protocols.

    Parameters
    ----------
    path : path or SystemConfig, optional
        System TOML file (``dosctl template`` prints a commented one), or a loaded
        :class:`~dosctl.SystemConfig`; default: the embedded paper test system.
    x : array_like (n,), optional
        State at which attacks are computed; default: the file's ``x_mean``. The optimal
        attacks depend on the direction of ``x`` only.
    jamming : JammingSpec, optional
        The budgeted jammer to analyse (:mod:`dosctl.infra.attack_spec`); default the file's
        ``[jamming]`` table, if any.
    progress : bool or None, optional
        Progress over the channel entries and protocols (:mod:`dosctl.infra.progress`):
        ``False`` (default) none, ``None`` a bar on a terminal and a line per finished one
        through ``log`` elsewhere (``dosctl analyse``).
    log : callable, optional
        Where the progress lines go off a terminal.

    Returns
    -------
    dict of DataFrame
        ``gates``: reachability rank, smallest eigenvalue of Delta_Gamma, spectral radius of
        the second-moment operator at the nominal channel and at delivery 1, whether the loop
        is mean-square stable at each, and the critical delivery (NaN when the loop is
        unstable even at delivery 1).  ``attacks``: nominal, IID and certified non-stationary
        expected horizon costs (Sections IV-VI).  The ``... cost`` columns are the paper's
        model (labels ``eq11``/``eq:basic`` UDP-like, ``eq:31`` TCP-like); the ``... exact
        cost`` columns are the exact expectation over Bernoulli deliveries
        (:meth:`~dosctl.MPCDesign.exact_expected_cost`) of the same attack.  The two agree for
        UDP-like on independent channels; the TCP-like model drops a variance term, and on a
        shared channel the model ignores the correlation of inputs gated by one draw.
        ``jamming`` (with a jamming spec): the certified worst schedule of the budgeted jammer
        (:func:`dosctl.jamming_schedule`) over the file's ``[simulation] steps`` from ``x``
        (a known state): the exact closed-loop costs nominal and jammed, the jammed steps.

    Warns
    -----
    DosctlWarning
        For each channel and protocol whose loop is not mean-square stable at the nominal
        delivery, or even at delivery 1 (a finding: the tables are still complete); and for
        each channel analysed at the state x = 0, where no attack changes the cost.
    """
    cfg = path if isinstance(path, SystemConfig) else load_system(path)
    spec = cfg.jamming if jamming is None else jamming
    gates, attacks, jams = [], [], []
    bar = progress_bar(2 * len(cfg.designs), "analyse", "configuration", progress, log)
    for channel, design in cfg.designs.items():
        plant = design.plant
        region = cfg.region(channel)
        xs = plant.x_mean if x is None else as_vector("x", x, plant.n)
        if not np.any(xs):
            source = "plant.x_mean of the config file" if x is None else "the given state x"
            warnings.warn(
                f"channel {channel!r}: the attacks are computed at x = 0 ({source}), where the "
                "operator's input is zero and no attack changes the cost; give a nonzero "
                "x_mean or state",
                DosctlWarning,
                stacklevel=2,
            )
        for protocol in (Protocol.UDP, Protocol.TCP):
            rho_nominal = spectral_radius(design, protocol)
            rho_full = spectral_radius(design, protocol, 1.0)
            if rho_full >= 1.0:
                critical = float("nan")
                warnings.warn(
                    f"channel {channel!r}, {protocol}: the design is not mean-square stable "
                    f"even at delivery 1 (spectral radius {rho_full:.6g} >= 1); no critical "
                    "delivery exists: the state's second moment grows without bound",
                    DosctlWarning,
                    stacklevel=2,
                )
            else:
                critical = critical_delivery(design, protocol)
                if rho_nominal >= 1.0:
                    warnings.warn(
                        f"channel {channel!r}, {protocol}: the loop is not mean-square stable "
                        f"at the nominal delivery (spectral radius {rho_nominal:.6g} >= 1; "
                        f"critical delivery {critical:.6g})",
                        DosctlWarning,
                        stacklevel=2,
                    )
            gates.append({
                "channel": channel,
                "protocol": str(protocol),
                "reachability rank": plant.reachability_rank,
                "n": plant.n,
                "min eig Delta_Gamma": float(np.linalg.eigvalsh(design.Delta_Gamma).min()),
                "spectral radius (nominal)": rho_nominal,
                "stable (nominal)": bool(rho_nominal < 1.0),
                "spectral radius (delivery 1)": rho_full,
                "stable (delivery 1)": bool(rho_full < 1.0),
                "critical delivery": critical,
            })
            iid = iid_attack(design, protocol, xs, region)
            ns = nonstationary_attack(design, protocol, xs, region)
            attacks.append({
                "channel": channel,
                "protocol": str(protocol),
                "nominal cost": iid.nominal_cost,
                "nominal exact cost": design.exact_expected_cost(protocol, xs),
                "iid alpha": np.atleast_1d(iid.delivery).round(6).tolist(),
                "iid cost": iid.expected_cost,
                "iid exact cost": design.exact_expected_cost(protocol, xs, iid.delivery),
                "iid method": iid.method,
                "nonstationary cost": ns.expected_cost,
                "nonstationary exact cost": design.exact_expected_cost(
                    protocol, xs, ns.delivery
                ),
                "nonstationary first step": np.asarray(ns.delivery[0]).round(6).tolist(),
                "certified": bool(ns.certified),
                "gap": float(ns.gap),
                "memory gain": ns.expected_cost - iid.expected_cost,
            })
            if spec is not None:
                jam = jamming_schedule(design, protocol, spec.count, cfg.steps, x0=xs,
                                       per_input=spec.per_input, window=spec.window)
                jams.append({
                    "channel": channel,
                    "protocol": str(protocol),
                    "spec": spec.label,
                    "steps": cfg.steps,
                    "nominal cost": jam.nominal_cost,
                    "jammed cost": jam.expected_cost,
                    "jammed transmissions": int(jam.expected_jammed),
                    "jammed steps": jam.jammed_steps.tolist(),
                    "certified": bool(jam.certified),
                    "gap": float(jam.gap),
                })
            bar.update(1)
    bar.close()
    out = {"gates": pd.DataFrame(gates), "attacks": pd.DataFrame(attacks)}
    if spec is not None:
        out["jamming"] = pd.DataFrame(jams)
    return out
