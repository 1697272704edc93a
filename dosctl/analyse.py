"""``dosctl analyse``: gates, IID, non-stationary (and jamming) attack tables of a system.

A bursty channel entry (``model = "gilbert-elliott"``, :mod:`dosctl.model.gilbert_elliott`)
gets the table ``bursty`` instead of ``gates`` and ``attacks`` (:func:`_bursty_row`): the
exact moments on its chain and their Monte Carlo check, the stability margin of the augmented
second-moment operator, the same-mean IID comparison and the paper's monitor's false alarms.
The paper's attacks set IID delivery means (their costs, labels ``eq11``/``eq:31``, assume
IID deliveries) and are not defined on a chain; the table ``not_analysed`` says so per entry
(:data:`BURSTY_LEFT_OUT`).  The worst stationary Markov attack inside the entry's region
(:func:`dosctl.markov_attack`) is in the same table.
"""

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
from .attacks.markov import markov_attack
from .attacks.nonstationary import nonstationary_attack
from .errors import DosctlWarning
from .infra.attack_spec import JammingSpec
from .infra.config import SystemConfig, load_system
from .infra.progress import progress_bar
from .loop.closedloop import simulate
from .loop.moments import (
    critical_curve,
    critical_delivery,
    expected_closed_loop_cost,
    spectral_radius,
)
from .model.design import MPCDesign
from .model.gilbert_elliott import GilbertElliott
from .model.protocols import Protocol
from .monitors.detection import DetectionRegion
from .monitors.running_mean import RunningMeanMonitor
from .paper.settings import DETECTION_BURN_IN

__all__ = ["BURSTY_LEFT_OUT", "MARKOV_TIME_LIMIT", "analyse_system", "same_mean_iid"]

#: Time limit (seconds) of the worst Markov attack of an entry in the table ``bursty``; a run
#: stopped by it reports its valid bound with ``markov attack certified`` False.
MARKOV_TIME_LIMIT = 30.0

#: What ``dosctl analyse`` leaves out on a Gilbert-Elliott channel entry, and why (the rows of
#: its ``not_analysed`` table).
BURSTY_LEFT_OUT: dict[str, str] = {
    "iid and nonstationary attacks (table attacks)":
        "they set IID delivery means and their costs (labels eq11, eq:basic, eq:31) assume "
        "IID deliveries across steps; on a Gilbert-Elliott channel the attacker acts on the "
        "chain: the worst stationary Markov attack (dosctl.markov_attack) is in the table "
        "bursty instead",
    "critical delivery (table gates)":
        "an IID delivery mean; its counterpart on the chain is the critical bad_to_good of "
        "the table bursty (dosctl.critical_curve)",
    "jamming":
        "the budgeted jammer's certified schedule is computed on IID deliveries "
        "(dosctl.jamming_schedule); it does not compose with a chain",
}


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
        ``bursty`` (with a Gilbert-Elliott channel entry, which is then in neither ``gates``
        nor ``attacks`` nor ``jamming``): per entry and protocol the chain, its mean delivery,
        correlation and mean burst length, the gates, the augmented operator's spectral radius
        and stability margin on the chain, at IID deliveries of the same mean and at delivery
        1, the critical ``bad_to_good``, the exact expected cost over ``[simulation] steps``
        from ``x`` with its Monte Carlo check and its increase over the same-mean IID channel,
        and the paper's running mean's false-alarm probability on the chain and on the IID
        channel (:func:`_bursty_row`); ``not_analysed``: what is left out on those entries and
        why (:data:`BURSTY_LEFT_OUT`).

    Warns
    -----
    DosctlWarning
        For each channel and protocol whose loop is not mean-square stable at the nominal
        delivery, or even at delivery 1 (a finding: the tables are still complete); and for
        each channel analysed at the state x = 0, where no attack changes the cost.
    """
    cfg = path if isinstance(path, SystemConfig) else load_system(path)
    spec = cfg.jamming if jamming is None else jamming
    gates, attacks, jams, bursty = [], [], [], []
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
            if cfg.chain(channel) is not None:
                bursty.append(_bursty_row(cfg, channel, design, protocol, xs, region))
                bar.update(1)
                continue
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
            if spec is not None:  # (a bursty entry has no jammer: BURSTY_LEFT_OUT)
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
    if bursty:
        out["bursty"] = pd.DataFrame(bursty)
        out["not_analysed"] = pd.DataFrame([
            {"channel": channel, "left out": what, "why": why}
            for channel in cfg.bursty for what, why in BURSTY_LEFT_OUT.items()
            if what != "jamming" or spec is not None
        ])
    return out


def same_mean_iid(chain: GilbertElliott) -> GilbertElliott:
    """IID deliveries of the chain's stationary means, as a chain of correlation 0.

    :meth:`~dosctl.GilbertElliott.with_mean` at correlation 0: independent Bernoulli draws of
    mean ``chain.mean`` per link, the IID channel of the same mean for the exact moments and
    monitors that take a chain.
    """
    return GilbertElliott.with_mean(chain.mean, 0.0)


def _critical_recovery(design: MPCDesign, protocol: Protocol, chain: GilbertElliott) -> float:
    """Smallest ``bad_to_good`` keeping the loop stable at the chain's ``good_to_bad``, d_G, d_B.

    :func:`dosctl.critical_curve` (the same chain on every link); NaN for links of different
    parameters (no one curve) or a loop unstable even at ``r = 1``.
    """
    fields = (chain.good_to_bad, chain.delivery_good, chain.delivery_bad)
    if any(np.ptp(a) > 0.0 for a in fields) or not float(chain.good_to_bad[0]) > 0.0:
        return float("nan")
    curve = critical_curve(design, protocol, float(chain.good_to_bad[0]),
                           delivery_good=float(chain.delivery_good[0]),
                           delivery_bad=float(chain.delivery_bad[0]))
    return float(curve["critical_bad_to_good"].iloc[0])


def _bursty_row(cfg: SystemConfig, channel: str, design: MPCDesign, protocol: Protocol,
                xs: Any, region: DetectionRegion) -> dict[str, Any]:
    """One row of the table ``bursty``: a Gilbert-Elliott channel entry under one protocol.

    All exact on the chain (:mod:`dosctl.loop.moments`, "Bursty deliveries") except the Monte
    Carlo check of the cost: the augmented operator's spectral radius and its margin
    ``1 - rho``, at perfect delivery and at IID deliveries of the same mean
    (:func:`same_mean_iid`); the critical ``bad_to_good``; the expected cost summed over the
    file's ``[simulation] steps`` from the known state ``xs`` with its Monte Carlo estimate
    (``realizations`` runs, the file's seed, 99 % interval) and against the same-mean IID
    channel; the paper's running mean on the entry's region (burn-in
    :data:`~dosctl.paper.settings.DETECTION_BURN_IN`), its false-alarm probability by the last
    step on the chain and on the same-mean IID channel.
    """
    chain = cfg.chain(channel)
    plant = design.plant
    iid = same_mean_iid(chain)
    T, R = cfg.steps, cfg.realizations
    rho = spectral_radius(design, protocol)
    rho_iid = spectral_radius(design, protocol, iid)
    perfect = GilbertElliott(chain.good_to_bad, chain.bad_to_good, 1.0, 1.0)
    if rho >= 1.0:
        warnings.warn(
            f"channel {channel!r}, {protocol}: the loop is not mean-square stable on its "
            f"Gilbert-Elliott chain (spectral radius of the augmented operator {rho:.6g} >= 1; "
            f"{rho_iid:.6g} at IID deliveries of the same mean)",
            DosctlWarning,
            stacklevel=3,
        )
    exact = expected_closed_loop_cost(design, protocol, x0=xs, steps=T).terminal_cost
    exact_iid = expected_closed_loop_cost(design, protocol, iid, x0=xs, steps=T).terminal_cost
    sim = simulate(design, protocol, "nominal", x0=xs, steps=T, realizations=R, seed=cfg.seed,
                   progress=False)
    lo, hi = sim.terminal_cost_ci(0.99)
    monitor = RunningMeanMonitor(region, burn_in=DETECTION_BURN_IN)
    fa = monitor.alarm_probability(chain, T, seed=cfg.seed)
    fa_iid = monitor.alarm_probability(iid, T, seed=cfg.seed)
    row: dict[str, Any] = {
        "channel": channel,
        "protocol": str(protocol),
        "chain": plant.channel.describe(),
        "mean delivery": np.round(chain.mean, 12).tolist(),
        "correlation": np.round(chain.correlation, 12).tolist(),
        "mean burst length": chain.mean_burst_length().tolist(),
        "reachability rank": plant.reachability_rank,
        "n": plant.n,
        "min eig Delta_Gamma": float(np.linalg.eigvalsh(design.Delta_Gamma).min()),
        "spectral radius (chain)": rho,
        "stable (chain)": bool(rho < 1.0),
        "stability margin (chain)": 1.0 - rho,
        "spectral radius (IID, same mean)": rho_iid,
        "stability margin (IID, same mean)": 1.0 - rho_iid,
        "spectral radius (delivery 1)": spectral_radius(design, protocol, perfect),
        "critical bad_to_good": _critical_recovery(design, protocol, chain),
        "steps": T,
        "exact cost": exact,
        "mc cost": sim.terminal_cost,
        "mc ci99 low": lo,
        "mc ci99 high": hi,
        "exact cost (IID, same mean)": exact_iid,
        "burstiness cost increase %": 100.0 * (exact / exact_iid - 1.0) if exact_iid else np.nan,
        "false alarm (chain)": float(fa.values[-1]),
        "false alarm (IID, same mean)": float(fa_iid.values[-1]),
        "false alarm method": fa.method,
    }
    # the worst stationary Markov attack inside the entry's region, certified within its limit
    atk = markov_attack(design, protocol, steps=T, x=xs, region=region,
                        time_limit=MARKOV_TIME_LIMIT)
    row.update({
        "markov attack cost": atk.expected_cost,
        "markov attack upper bound": atk.upper_bound,
        "markov attack certified": bool(atk.certified),
        "markov attack mean delivery": np.round(atk.chain.mean, 12).tolist(),
        "markov attack correlation": np.round(atk.chain.correlation, 12).tolist(),
        "markov attack increase %": 100.0 * (atk.expected_cost / exact - 1.0) if exact else np.nan,
    })
    return row
