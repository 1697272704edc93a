"""``dosctl reproduce``: the paper's numerical section (Section VII), on any system file.

For every channel configuration of the system (the paper's test system has a shared channel
0.7 and independent channels diag(0.7, 0.01)), under UDP-like and TCP-like operation, three
attacks:

* ``nominal``: the channel as the operator assumes it;
* ``iid``: the optimal IID attack of Theorems 1-2 (shared channel) or of the per-channel box QP
  (independent channels), computed at the initial state and held fixed over the run: IID means
  a constant delivery mean, so its detection probability is exact (:func:`alarm_probability`);
* ``nonstationary``: the Section VI attack, re-solved from the current state at every step with
  its first block applied (receding horizon), so it adapts to each realisation.

The table ``memory`` answers the paper's claim that memory pays (issue 14) for each reading of
the detection constraint (:data:`READINGS`): Section VI as printed (``per-step``: the receding
attacker of the run above), the monitor's running mean after its burn-in (``running-mean``)
and the mean over the horizon (``horizon-mean``), and the attack under an exact alarm budget
equal to the IID attack's detection probability
(:func:`dosctl.attacks.budgeted.budgeted_attack`, ``alarm-budget``: a schedule fixed in
advance over the run, its terminal cost and catch probability exact, its run Monte Carlo).
Every reading but the budget also gets its certified open-loop optimum at ``X_0`` over the
horizon (expected horizon cost, the paper's model, and its gain over the best constant
schedule). **Opt-in:** the receding attacker that keeps the monitor's history under
``running-mean`` and ``horizon-mean`` (:class:`dosctl.attacks.policy.NonStationaryPolicy`
with ``delivered``) is run in closed loop only with ``readings_realizations=R'``
(``dosctl reproduce --readings-realizations R'``): each of its ``R' x T`` decisions is a
certified polytope QP (tolerance :data:`READINGS_TOL`) with no reuse across realisations
(the history differs).  Measured on the paper system (50 steps, a shared 2-core machine):
about 7-20 ms per decision on the shared channel and under TCP-like on independent
channels, 45 ms (horizon-mean) and 110 ms (running-mean) under UDP-like on independent
channels; ``--readings-realizations 60`` adds about 12 minutes.  Without it those rows
give the open-loop optimum and say ``closed loop not run``.  With it they give the terminal
cost with its 99 % interval, the gain over an IID run of the same ``R'`` realisations and
seed (common random numbers: the IID attack is re-run with ``R'`` realisations for this
comparison), the Monte Carlo probability that the paper's monitor catches it (burn-in
:data:`DETECTION_BURN_IN`, the monitor object of the other rows; under running-mean the
attacker plans against that monitor's region and burn-in, keeping the *expected* running
mean inside it, while the monitor tests the realised one), and how many of its decisions
were relaxed (the history made the window infeasible) or not certified within the node
limit.

The paper's "terminal cost" is read as the mean over realisations of the cumulative stage cost
at the last step (:attr:`dosctl.Simulation.terminal_cost`). The paper's reported numbers
(:data:`PAPER_TERMINAL_COSTS`) appear only when the system is the paper's test system,
recognised by its content (:func:`paper_channels`), whatever the file is called.

Every row of ``terminal_costs`` names the channel, protocol, attack, seed, steps and
realisations of its run, so ``dosctl simulate --system FILE --channel C --protocol P --attack A
--steps S --realizations R --seed K`` re-runs it.

Over 500 lines for one reason: the reproduction is one concept (runs, tables, claims, figures,
output folder and manifest of one ``dosctl reproduce``); the figures themselves are drawn by
:mod:`dosctl.plot`.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import time
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from .._io import prepare_output_folder, save_figure_atomic, sha256_file, write_text_atomic
from .._validate import as_int
from ..attacks.budgeted import BudgetedAttack, budgeted_attack
from ..attacks.named import iid_delivery, nonstationary_closed_loop_policy
from ..attacks.nonstationary import nonstationary_attack
from ..attacks.policy import NonStationaryPolicy
from ..closedloop import Simulation, simulate
from ..config import SystemConfig, load_system
from ..design import MPCDesign
from ..detection import DetectionRegion, Monitor, alarm_probability
from ..moments import expected_closed_loop_cost
from ..monitors import RunningMeanMonitor, clopper_pearson
from ..protocols import Protocol, as_protocol
from ..tables import format_table

__all__ = [
    "MANIFEST_FORMAT",
    "PAPER_TERMINAL_COSTS",
    "Reproduction",
    "claims_table",
    "paper_channels",
    "reproduce",
    "run_reproduction",
]

#: The paper's reported terminal costs (Section VII, 1000 realisations), keyed by the paper's
#: channel (``"shared"``: M = 0.7; ``"independent"``: M = diag(0.7, 0.01)), protocol, attack.
PAPER_TERMINAL_COSTS: dict[tuple[str, str, str], float] = {
    ("independent", "udp", "nominal"): 7.671,
    ("independent", "udp", "iid"): 13.26,
    ("independent", "udp", "nonstationary"): 18.217,
    ("independent", "tcp", "nominal"): 7.3483,
    ("independent", "tcp", "iid"): 8.6890,
    ("independent", "tcp", "nonstationary"): 8.5251,
    ("shared", "udp", "nominal"): 7.736,
    ("shared", "udp", "iid"): 8.695,
    ("shared", "udp", "nonstationary"): 8.862,
    ("shared", "tcp", "nominal"): 7.3473,
    ("shared", "tcp", "iid"): 7.3687,
    ("shared", "tcp", "nonstationary"): 7.3697,
}

#: What the paper gives of its test system (Section VII): A, B, and per channel the nominal
#: delivery and the detection half-width.
PAPER_A = np.array([[1.03, 0.005], [0.35, 0.5]])
PAPER_B = np.eye(2)
PAPER_CHANNELS: dict[str, tuple[float | tuple[float, ...], float]] = {
    "shared": (0.7, 0.1),
    "independent": ((0.7, 0.01), 0.1),
}

ATTACKS = ("nominal", "iid", "nonstationary")
PROTOCOLS = (Protocol.UDP, Protocol.TCP)
#: Burn-in of the monitor used for the reported detection rates (the test as printed alarms at
#: k = 1 with probability one, see notebook 03).
DETECTION_BURN_IN = 10
#: The readings of the detection constraint of the "memory" table (issue 14): the
#: non-stationary attacker under Section VI as printed, under the monitor's running mean after
#: its burn-in and under the mean over the run, then the attack under an exact alarm budget.
READINGS = ("per-step", "running-mean", "horizon-mean", "alarm-budget")
#: Columns of the "memory" table printed by ``dosctl reproduce`` (the CSV has all of them).
MEMORY_PRINTED = (
    "channel", "protocol", "reading", "status", "horizon_gain_over_iid_pct", "terminal_cost_mc",
    "terminal_cost_ci99_low", "terminal_cost_ci99_high", "gain_over_iid_pct",
    "catch_probability", "catch_ci99_low", "catch_ci99_high", "iid_catch_probability",
    "relaxed_decisions", "uncertified_decisions", "paper_terminal_cost",
    "paper_gain_over_iid_pct",
)
#: Families of the alarm-budgeted attack in the reproduction: the IID and front-loaded
#: families, each certified (Chebyshev bounds and subdivision), and the free schedule (SLSQP
#: from their optima with exact gradients of cost and alarm probability: a local optimum,
#: labelled ``local``); about a second per configuration on the paper system.
MEMORY_BUDGET_FAMILIES = ("iid", "front-loaded", "schedule")
#: Confidence level of the Monte Carlo intervals of the "memory" table.
MEMORY_LEVEL = 0.99
#: Relative optimality tolerance of each closed-loop decision of the history-keeping receding
#: attacker (``readings_realizations``): a certified decision is within 0.01 % of its window's
#: optimum, far below the Monte Carlo resolution of the terminal cost (its 99 % interval is
#: several % wide at a few hundred realisations); about 20 % faster than the default 1e-6.
READINGS_TOL = 1e-4
#: Node limit of each such decision (a decision cut short counts as uncertified).
READINGS_MAX_NODES = 2000
#: The ``format`` field of ``manifest.json``.
MANIFEST_FORMAT = "dosctl-reproduce-manifest/1"


def paper_channels(cfg: SystemConfig) -> dict[str, str]:
    """The channels of ``cfg`` that are the paper's test system, mapped to the paper's names.

    A channel is the paper's when the plant's A and B are the paper's and its nominal delivery
    and detection half-width are those of the paper's shared channel (0.7, eps 0.1) or
    independent channels (diag(0.7, 0.01), L = 0.1 I). The choices the paper leaves open
    (horizon, weights, noise, initial state) do not enter: the paper's numbers belong to its
    system, and ours are shown beside them.

    Parameters
    ----------
    cfg : SystemConfig
        A loaded system.

    Returns
    -------
    dict
        Channel name in ``cfg`` -> ``"shared"`` or ``"independent"``; empty for other systems.
    """
    found: dict[str, str] = {}
    for name in cfg.channels:
        plant = cfg.plants[name]
        if plant.A.shape != PAPER_A.shape or plant.B.shape != PAPER_B.shape:
            continue
        if not (np.allclose(plant.A, PAPER_A, rtol=0, atol=1e-12)
                and np.allclose(plant.B, PAPER_B, rtol=0, atol=1e-12)):
            continue
        eps = np.atleast_1d(np.asarray(cfg.epsilon[name], dtype=float))
        for key, (delivery, e) in PAPER_CHANNELS.items():
            d = np.atleast_1d(np.asarray(delivery, dtype=float))
            same_kind = plant.shared_channel == (d.size == 1)
            if (same_kind and np.allclose(np.atleast_1d(plant.channel_delivery), d, atol=1e-12)
                    and np.allclose(eps, e, atol=1e-12) and key not in found.values()):
                found[name] = key
                break
    return found


@dataclass
class Reproduction:
    """Everything ``dosctl reproduce`` computes: tables, simulations and timing.

    Attributes
    ----------
    config : SystemConfig
        The system.
    terminal_costs, horizon_costs, detection, claims, memory : pandas.DataFrame
        The tables (columns documented in :func:`run_reproduction`).
    simulations : dict
        ``(channel, protocol value, attack) -> Simulation`` for the attacks of
        ``terminal_costs``, and ``(channel, protocol value, "alarm-budget")`` for the run of
        the ``memory`` table's alarm-budgeted attack.
    seconds : float
        Wall time of the computation.
    steps, realizations, seed : int
        Run length, realisations per run and base seed (a run's own seed is in its row).
    paper : dict
        :func:`paper_channels` of the system (empty unless it is the paper's).
    budgeted : dict
        ``(channel, protocol value) -> BudgetedAttack``: the alarm-budgeted attacks of the
        ``memory`` table (with their families' table).
    """

    config: SystemConfig
    terminal_costs: pd.DataFrame
    horizon_costs: pd.DataFrame
    detection: pd.DataFrame
    claims: pd.DataFrame
    memory: pd.DataFrame
    simulations: dict[tuple[str, str, str], Simulation] = field(repr=False)
    seconds: float = 0.0
    steps: int = 0
    realizations: int = 0
    seed: int = 0
    paper: dict[str, str] = field(default_factory=dict)
    budgeted: dict[tuple[str, str], BudgetedAttack] = field(default_factory=dict, repr=False)

    @property
    def tables(self) -> dict[str, pd.DataFrame]:
        """The tables by file stem."""
        return {
            "terminal_costs": self.terminal_costs,
            "horizon_costs": self.horizon_costs,
            "detection": self.detection,
            "claims": self.claims,
            "memory": self.memory,
        }

    @property
    def is_paper_system(self) -> bool:
        """Whether any channel is the paper's test system (its numbers are then shown)."""
        return bool(self.paper)


def _count(name: str, value: Any, default: int, low: int) -> int:
    """``value`` checked as an integer >= ``low``; ``None`` takes the system file's ``default``."""
    return default if value is None else as_int(name, value, minimum=low)


def _run_seed(base_seed: int, channel_index: int, protocol_index: int) -> int:
    """Seed of one configuration's runs (common to its three attacks)."""
    return base_seed + 10 * channel_index + protocol_index


def _horizon_row(
    design: MPCDesign, protocol: Protocol, x0: Any, region: DetectionRegion, iid_means: Any
) -> dict[str, Any]:
    ns = nonstationary_attack(design, protocol, x0, region)
    row: dict[str, Any] = {f"x0_{i}": float(v) for i, v in enumerate(np.ravel(x0))}
    row.update({
        "horizon_cost_nominal": design.expected_cost(protocol, x0),
        "horizon_cost_iid": design.expected_cost(protocol, x0, iid_means),
        "horizon_cost_nonstationary": ns.expected_cost,
    })
    row.update({f"iid_alpha_{i}": float(a) for i, a in enumerate(np.ravel(iid_means))})
    row.update({"ns_certified": bool(ns.certified), "ns_gap": float(ns.gap)})
    return row


def _catch_mc(sim: Simulation) -> tuple[float, float, float]:
    """Monte Carlo P(alarm by the last step) with its Clopper-Pearson interval."""
    assert sim.alarms is not None
    caught = int(np.sum(sim.alarms.first_alarm >= 0))
    lo, hi = clopper_pearson(caught, sim.realizations, MEMORY_LEVEL)
    return caught / sim.realizations, float(lo), float(hi)


def _reading_burn_in(reading: str) -> int:
    """The burn-in of a reading: the monitor's for the running mean, none otherwise."""
    return DETECTION_BURN_IN if reading == "running-mean" else 0


def _memory_rows(
    design: MPCDesign,
    protocol: Protocol,
    region: DetectionRegion,
    monitor: Monitor,
    run: dict[str, Any],
    sims: dict[str, Simulation],
    iid_catch: float,
    iid_exact: float,
    paper_key: str | None,
    bar: Any,
    keep: dict[str, Any],
    iid_means: Any = None,
    readings_realizations: int | None = None,
) -> list[dict[str, Any]]:
    """The rows of the "memory" table of one channel and protocol (one per reading).

    The run of the alarm-budgeted attack is stored in ``keep`` under ``"alarm-budget"``, the
    attack itself under ``"budgeted"``; with ``readings_realizations`` the closed-loop runs of
    the history-keeping attacker under ``running-mean`` and ``horizon-mean`` are stored under
    their reading.
    """
    T, R, seed = int(run["steps"]), int(run["realizations"]), int(run["seed"])
    iid_short: Simulation | None = None
    x0 = design.plant.x_mean
    rows = []
    for reading in READINGS:
        nan = np.nan
        closed: dict[str, Any] = dict.fromkeys(
            ("terminal_cost_mc", "terminal_cost_ci99_low", "terminal_cost_ci99_high",
             "terminal_cost_exact", "gain_over_iid", "gain_over_iid_pct", "catch_probability",
             "catch_ci99_low", "catch_ci99_high", "catch_rate_mc"), nan)
        horizon = {"horizon_cost": nan, "iid_horizon_cost": nan, "horizon_gain_over_iid_pct": nan}
        budget, method, attacker = nan, "", "state feedback"
        sim: Simulation | None = None
        iid_sim = sims["iid"]
        counts: dict[str, Any] = {"decisions": nan, "relaxed_decisions": nan,
                                  "uncertified_decisions": nan, "max_violation": nan,
                                  "closed_loop_seconds": nan}
        if reading == "alarm-budget":
            monitor_b = RunningMeanMonitor(region, burn_in=DETECTION_BURN_IN)
            att = budgeted_attack(design, protocol, monitor_b, steps=T, region=region,
                                  families=MEMORY_BUDGET_FAMILIES, progress=False)
            sim = simulate(design, protocol, att.delivery, steps=T, realizations=R, seed=seed,
                           region=monitor, progress=False)
            keep[reading], keep["budgeted"] = sim, att
            bar.update(1)
            # the initial distribution of the Monte Carlo (plant.x_mean, plant.x_cov)
            exact = expected_closed_loop_cost(design, protocol, att.delivery,
                                              steps=T).terminal_cost
            catch = float(alarm_probability(att.schedule, region, T,
                                            burn_in=DETECTION_BURN_IN)[-1]) + 0.0
            closed.update(terminal_cost_exact=exact, catch_probability=catch,
                          catch_ci99_low=catch, catch_ci99_high=catch)
            budget, method, attacker = float(att.budget), "exact", "fixed schedule"
            status = f"{'certified' if att.certified else 'local'} ({att.family})"
        else:
            ns = nonstationary_attack(design, protocol, x0, region, constraint=reading,
                                      burn_in=_reading_burn_in(reading))
            horizon = {
                "horizon_cost": ns.expected_cost,
                "iid_horizon_cost": ns.iid_expected_cost,
                "horizon_gain_over_iid_pct": 100.0 * (ns.expected_cost - ns.iid_expected_cost)
                / ns.iid_expected_cost,
            }
            if reading == "per-step":
                sim = sims["nonstationary"]
                status = "receding"
            elif readings_realizations is None:
                # the receding attacker that keeps the monitor's history: opt-in (module notes)
                attacker, status = "open loop at X_0", "closed loop not run"
            else:
                Rr = readings_realizations
                # the attacker plans against the judging monitor's region and burn-in
                pol = NonStationaryPolicy(design, protocol, monitor.region, constraint=reading,
                                          burn_in=monitor.burn_in if reading == "running-mean"
                                          else 0, steps=T,
                                          tol=READINGS_TOL, max_nodes=READINGS_MAX_NODES)
                t_cl = time.perf_counter()
                sim = simulate(design, protocol, pol.closed_loop, steps=T, realizations=Rr,
                               seed=seed, region=monitor, progress=False)
                t_cl = time.perf_counter() - t_cl
                if iid_short is None:
                    # common random numbers at Rr realisations: the IID run of the same seed
                    iid_short = simulate(design, protocol, iid_means, steps=T, realizations=Rr,
                                         seed=seed, region=monitor, progress=False)
                iid_sim = iid_short
                keep[reading] = sim
                bar.update(1)
                status = "receding with history"
                counts = {"decisions": pol.misses, "relaxed_decisions": pol.relaxed,
                          "uncertified_decisions": pol.uncertified,
                          "max_violation": pol.max_violation, "closed_loop_seconds": t_cl}
        if sim is not None:
            lo, hi = sim.terminal_cost_ci(MEMORY_LEVEL)
            rate, c_lo, c_hi = _catch_mc(sim)
            base_cost = iid_sim.terminal_cost
            closed.update(
                terminal_cost_mc=sim.terminal_cost, terminal_cost_ci99_low=lo,
                terminal_cost_ci99_high=hi, gain_over_iid=sim.terminal_cost - base_cost,
                gain_over_iid_pct=100.0 * (sim.terminal_cost - base_cost) / base_cost,
                catch_rate_mc=rate,
            )
            if method != "exact":
                method = "monte carlo"
                closed.update(catch_probability=rate, catch_ci99_low=c_lo, catch_ci99_high=c_hi)
        row: dict[str, Any] = {
            "channel": run["channel"],
            "protocol": run["protocol"],
            "reading": reading,
            "burn_in": _reading_burn_in(reading) if reading != "alarm-budget" else nan,
            "attacker": attacker,
            "status": status,
            "seed": seed,
            "steps": T,
            "realizations": sim.realizations if sim is not None else R,
            **{k: closed[k] for k in ("terminal_cost_mc", "terminal_cost_ci99_low",
                                      "terminal_cost_ci99_high", "terminal_cost_exact")},
            "iid_terminal_cost_mc": iid_sim.terminal_cost,
            "iid_terminal_cost_exact": iid_exact,
            "gain_over_iid": closed["gain_over_iid"],
            "gain_over_iid_pct": closed["gain_over_iid_pct"],
            "catch_probability": closed["catch_probability"],
            "catch_ci99_low": closed["catch_ci99_low"],
            "catch_ci99_high": closed["catch_ci99_high"],
            "catch_method": method,
            "catch_rate_mc": closed["catch_rate_mc"],
            "iid_catch_probability": iid_catch,
            "budget": budget,
            **horizon,
            **counts,
        }
        if paper_key is not None:
            ns_p = PAPER_TERMINAL_COSTS[(paper_key, protocol.value, "nonstationary")]
            iid_p = PAPER_TERMINAL_COSTS[(paper_key, protocol.value, "iid")]
            row.update({
                "paper_terminal_cost": ns_p,
                "paper_iid_terminal_cost": iid_p,
                "paper_gain_over_iid": ns_p - iid_p,
                "paper_gain_over_iid_pct": 100.0 * (ns_p - iid_p) / iid_p,
            })
        rows.append(row)
    return rows


def run_reproduction(
    system: str | Path | SystemConfig | None = None,
    *,
    realizations: int | None = None,
    steps: int | None = None,
    seed: int | None = None,
    progress: bool | None = None,
    readings_realizations: int | None = None,
) -> Reproduction:
    """Run the Section VII reproduction on a system and return its tables (no output written).

    Parameters
    ----------
    system : path or SystemConfig, optional
        System TOML file, or a loaded one (default: the embedded paper test system). Any
        channel names and any numbers of states and inputs.
    realizations, steps : int, optional
        Override the file's ``[simulation]`` settings (each >= 1).
    seed : int, optional
        Override the file's base seed (>= 0). The runs of channel ``c`` (0-based, file order)
        and protocol ``p`` (0: UDP-like, 1: TCP-like) use ``seed + 10 c + p``, shared by the
        three attacks (common random numbers); each row states its seed.
    progress : bool, optional
        Progress bars (``None``: automatic, only on a terminal).
    readings_realizations : int, optional
        Realisations (>= 1) of the closed-loop runs of the history-keeping receding attacker
        under the ``running-mean`` and ``horizon-mean`` readings of the ``memory`` table (same
        seed as the configuration's other runs).  ``None`` (default): not run, those rows give
        the open-loop optimum and say ``closed loop not run``.

    Returns
    -------
    Reproduction
        Tables, all tidy (snake_case columns, one number per cell):

        * ``terminal_costs``: ``channel, protocol`` (``udp``/``tcp``), ``attack, seed, steps,
          realizations``, ``paper_terminal_cost`` (only for the paper's system),
          ``terminal_cost_mc``, ``terminal_cost_ci99_low``, ``terminal_cost_ci99_high``
          (Monte Carlo mean and its 99% interval), ``terminal_cost_exact`` (moment recursion,
          NaN for the state-feedback non-stationary attacker);
        * ``horizon_costs``: ``channel, protocol, shared_channel, x0_0..x0_{n-1}``,
          ``horizon_cost_nominal``, ``horizon_cost_iid``, ``horizon_cost_nonstationary``
          (expected horizon cost at X_0, eq11/eq:31), ``iid_alpha_0..iid_alpha_{m-1}``,
          ``ns_certified``, ``ns_gap``;
        * ``detection``: ``channel, protocol, attack, seed, steps, realizations, burn_in``,
          ``alarm_rate_mc``, ``alarm_probability_exact`` (by the last step), ``mean_delivery``;
        * ``claims``: ``claim, where, holds, evidence`` (:func:`claims_table`);
        * ``memory`` (does memory pay?): per channel, protocol and reading of
          :data:`READINGS`, ``channel, protocol, reading, burn_in`` (of the reading's
          constraint), ``attacker`` (``state feedback`` or ``fixed schedule``), ``status``
          (``receding``, or the budgeted attack's certificate status), ``seed, steps,
          realizations``, ``terminal_cost_mc`` with ``terminal_cost_ci99_low/high`` (the
          terminal-cost measure), ``terminal_cost_exact`` (moment recursion, fixed schedules
          only), ``iid_terminal_cost_mc``, ``iid_terminal_cost_exact``, ``gain_over_iid``
          (``terminal_cost_mc - iid_terminal_cost_mc``, common random numbers),
          ``gain_over_iid_pct``, ``catch_probability`` (P(alarm by the last step), burn-in
          :data:`DETECTION_BURN_IN`) with ``catch_ci99_low/high`` and ``catch_method``
          (``exact``: the monitor's dynamic programme; ``monte carlo``: Clopper-Pearson 99 %),
          ``catch_rate_mc`` (the run's alarm rate, also for fixed schedules),
          ``iid_catch_probability`` (exact), ``budget`` (the alarm budget), for the
          history-keeping closed-loop rows (``readings_realizations``) ``decisions`` (windows
          solved), ``relaxed_decisions``, ``uncertified_decisions``, ``max_violation`` and
          ``closed_loop_seconds`` (NaN elsewhere; ``realizations`` and
          ``iid_terminal_cost_mc`` are then those of the ``R'``-realisation runs) and, for
          the paper's system, ``paper_terminal_cost``, ``paper_iid_terminal_cost``,
          ``paper_gain_over_iid`` and ``paper_gain_over_iid_pct`` (the paper's non-stationary
          and IID numbers).

    Raises
    ------
    ConfigError
        If the system file is invalid.
    InputError
        If ``realizations``, ``steps``, ``seed`` or ``readings_realizations`` is not an integer
        in range.
    """
    t0 = time.perf_counter()
    cfg = system if isinstance(system, SystemConfig) else load_system(system)
    R = _count("realizations", realizations, cfg.realizations, 1)
    Rr = None if readings_realizations is None else as_int(
        "readings_realizations", readings_realizations, minimum=1)
    T = _count("steps", steps, cfg.steps, 1)
    base_seed = _count("seed", seed, cfg.seed, 0)
    paper = paper_channels(cfg)
    cost_rows: list[dict[str, Any]] = []
    horizon_rows: list[dict[str, Any]] = []
    det_rows: list[dict[str, Any]] = []
    memory_rows: list[dict[str, Any]] = []
    budgeted: dict[tuple[str, str], BudgetedAttack] = {}
    sims: dict[tuple[str, str, str], Simulation] = {}
    # one bar over all runs; tqdm's disable=None keeps it quiet when not on a terminal
    bar = tqdm(
        total=len(PROTOCOLS) * (len(ATTACKS) + 1 + (0 if Rr is None else 2)) * len(cfg.designs),
        desc="reproduce",
        unit="run",
        disable=None if progress is None or progress else True,
        leave=False,
    )
    for ci, (channel, design) in enumerate(cfg.designs.items()):
        region = cfg.region(channel)
        monitor = Monitor(region, burn_in=DETECTION_BURN_IN)
        x0 = design.plant.x_mean
        shared = bool(design.plant.shared_channel)
        for pi, protocol in enumerate(PROTOCOLS):
            run_seed = _run_seed(base_seed, ci, pi)
            iid_means = iid_delivery(design, protocol, region, x0)
            hrow = _horizon_row(design, protocol, x0, region, iid_means)
            horizon_rows.append(
                {"channel": channel, "protocol": protocol.value, "shared_channel": shared, **hrow}
            )
            specs: dict[str, Any] = {
                "nominal": "nominal",
                "iid": iid_means,
                "nonstationary": nonstationary_closed_loop_policy(design, protocol, region),
            }
            exact_of: dict[str, tuple[float, float]] = {}
            for attack in ATTACKS:
                # common random numbers: the three attacks of a configuration share the seed,
                # so their differences are the attack's, not the sampling's
                sim = simulate(
                    design,
                    protocol,
                    specs[attack],
                    steps=T,
                    realizations=R,
                    seed=run_seed,
                    region=monitor,
                    progress=False,
                )
                bar.update(1)
                sims[(channel, protocol.value, attack)] = sim
                run = {
                    "channel": channel,
                    "protocol": protocol.value,
                    "attack": attack,
                    "seed": run_seed,
                    "steps": T,
                    "realizations": R,
                }
                lo, hi = sim.terminal_cost_ci(0.99)
                exact = np.nan
                if attack != "nonstationary":
                    delivery = None if attack == "nominal" else iid_means
                    # the Monte Carlo's initial distribution: X0 ~ N(x_mean, x_cov)
                    exact = expected_closed_loop_cost(
                        design, protocol, delivery, steps=T
                    ).terminal_cost
                row: dict[str, Any] = dict(run)
                if paper:
                    key = paper.get(channel)
                    row["paper_terminal_cost"] = (
                        PAPER_TERMINAL_COSTS[(key, protocol.value, attack)]
                        if key is not None
                        else np.nan
                    )
                row.update({
                    "terminal_cost_mc": sim.terminal_cost,
                    "terminal_cost_ci99_low": lo,
                    "terminal_cost_ci99_high": hi,
                    "terminal_cost_exact": exact,
                })
                cost_rows.append(row)
                alarms = sim.alarms
                mc_rate = float(np.mean(alarms.first_alarm >= 0)) if alarms is not None else np.nan
                exact_rate = np.nan
                if attack != "nonstationary":
                    p = (
                        design.plant.channel_delivery
                        if attack == "nominal"
                        else (float(iid_means[0]) if region.shared else iid_means)
                    )
                    exact_rate = (
                        float(alarm_probability(p, region, T, burn_in=DETECTION_BURN_IN)[-1])
                        + 0.0  # no -0.0 in the table
                    )
                exact_of[attack] = (exact, exact_rate)
                det_rows.append({
                    **run,
                    "burn_in": DETECTION_BURN_IN,
                    "alarm_rate_mc": mc_rate,
                    "alarm_probability_exact": exact_rate,
                    "mean_delivery": float(sim.delivered.mean()),
                })
            kept: dict[str, Any] = {}
            memory_rows += _memory_rows(
                design, protocol, region, monitor,
                {"channel": channel, "protocol": protocol.value, "seed": run_seed, "steps": T,
                 "realizations": R},
                {a: sims[(channel, protocol.value, a)] for a in ATTACKS},
                iid_catch=exact_of["iid"][1], iid_exact=exact_of["iid"][0],
                paper_key=paper.get(channel) if paper else None, bar=bar, keep=kept,
                iid_means=iid_means, readings_realizations=Rr,
            )
            budgeted[(channel, protocol.value)] = kept.pop("budgeted")
            for reading, kept_sim in kept.items():
                sims[(channel, protocol.value, reading)] = kept_sim
    bar.close()
    costs = pd.DataFrame(cost_rows)
    horizon = pd.DataFrame(horizon_rows)
    return Reproduction(
        config=cfg,
        terminal_costs=costs,
        horizon_costs=horizon,
        detection=pd.DataFrame(det_rows),
        claims=claims_table(costs, horizon, paper=paper),
        memory=pd.DataFrame(memory_rows),
        simulations=sims,
        seconds=time.perf_counter() - t0,
        steps=T,
        realizations=R,
        seed=base_seed,
        paper=paper,
        budgeted=budgeted,
    )


def _signed(v: float) -> str:
    """Signed text: ``+0.1234``, or ``-3.8e-06`` for a difference too small for 4 decimals."""
    v = round(v, 12) + 0.0
    return f"{v:+.4f}" if v == 0.0 or abs(v) >= 5e-5 else f"{v:+.2g}"


def claims_table(
    costs: pd.DataFrame, horizon: pd.DataFrame, *, paper: Mapping[str, str] | None = None
) -> pd.DataFrame:
    """The paper's qualitative claims of Section VII and whether each holds on this system.

    Parameters
    ----------
    costs, horizon : pandas.DataFrame
        ``terminal_costs`` and ``horizon_costs`` of :func:`run_reproduction`.
    paper : mapping, optional
        :func:`paper_channels` of the system: the paper's numbers are quoted in the claims
        only for those channels.

    Returns
    -------
    pandas.DataFrame
        Columns ``claim, where, holds, evidence``. Per channel: UDP-like is more vulnerable
        than TCP-like; the non-stationary attack is never worse than the best IID attack
        (expected horizon cost, per protocol); for TCP-like the two are close. Per channel with
        independent channels (m > 1): non-stationary outperforms IID in closed loop (UDP-like).
        Per pair of a shared and an independent channel: the scalar-channel gap is smaller.
    """
    paper = dict(paper or {})
    mc: dict[tuple[str, str, str], float] = {
        (str(r["channel"]), as_protocol(str(r["protocol"])).value, str(r["attack"])): float(
            r["terminal_cost_mc"]
        )
        for r in costs.to_dict("records")
    }
    records: list[dict[str, Any]] = [
        {str(k): v for k, v in r.items()} for r in horizon.to_dict("records")
    ]
    hz = {
        (str(r["channel"]), as_protocol(str(r["protocol"])).value, a): float(
            r[f"horizon_cost_{a}"]
        )
        for r in records
        for a in ATTACKS
    }
    alphas = [c for c in horizon.columns if c.startswith("iid_alpha_")]
    shared = {str(r["channel"]): bool(r["shared_channel"]) for _, r in horizon.iterrows()}
    multi = {
        str(r["channel"]): int(r[alphas].notna().sum()) > 1 for _, r in horizon.iterrows()
    }
    channels = list(dict.fromkeys(str(c) for c in horizon["channel"]))
    rows = []

    def add(claim: str, where: str, holds: bool, evidence: str) -> None:
        rows.append({"claim": claim, "where": where, "holds": bool(holds), "evidence": evidence})

    def gap(ch: str) -> float:
        return mc[(ch, "udp", "nonstationary")] - mc[(ch, "udp", "iid")]

    for ch in channels:
        inc = {
            p: max(mc[(ch, p, "iid")], mc[(ch, p, "nonstationary")]) - mc[(ch, p, "nominal")]
            for p in ("udp", "tcp")
        }
        add(
            "UDP-like is more vulnerable than TCP-like",
            ch,
            inc["udp"] > inc["tcp"],
            f"largest terminal-cost increase UDP {inc['udp']:.4f} vs TCP {inc['tcp']:.4f}",
        )
        for p in ("udp", "tcp"):
            h_ns, h_iid = hz[(ch, p, "nonstationary")], hz[(ch, p, "iid")]
            add(
                "non-stationary is never worse than the best IID attack (horizon cost)",
                f"{ch}, {p.upper()}",
                h_ns >= h_iid - 1e-9 * max(1.0, abs(h_iid)),
                f"expected horizon cost {h_ns:.4f} vs {h_iid:.4f}",
            )
        gap_tcp = mc[(ch, "tcp", "nonstationary")] - mc[(ch, "tcp", "iid")]
        add(
            "for TCP-like, non-stationary and IID are close",
            ch,
            abs(gap_tcp) <= 0.05 * mc[(ch, "tcp", "nominal")],
            f"terminal-cost difference {_signed(gap_tcp)} (5% of nominal = "
            f"{0.05 * mc[(ch, 'tcp', 'nominal')]:.4f})",
        )
    for ch in channels:
        if shared[ch] or not multi[ch]:
            continue
        quoted = ""
        if paper.get(ch) == "independent":
            quoted = (
                f" (paper: {PAPER_TERMINAL_COSTS[('independent', 'udp', 'nonstationary')]} vs "
                f"{PAPER_TERMINAL_COSTS[('independent', 'udp', 'iid')]})"
            )
        add(
            f"non-stationary outperforms IID in closed loop{quoted}",
            f"{ch}, UDP",
            gap(ch) > 0,
            f"terminal-cost difference {_signed(gap(ch))}",
        )
    for s in (c for c in channels if shared[c]):
        for i in (c for c in channels if not shared[c] and multi[c]):
            gap_s, gap_i = gap(s), gap(i)
            vacuous = " (both zero: holds vacuously)" if max(abs(gap_s), abs(gap_i)) < 1e-12 else ""
            add(
                "the scalar-channel gap (non-stationary over IID) is smaller than the "
                "multi-channel one",
                f"{s} vs {i}, UDP",
                abs(gap_s) <= abs(gap_i),
                f"{s} {_signed(gap_s)} vs {i} {_signed(gap_i)}{vacuous}",
            )
    return pd.DataFrame(rows, columns=["claim", "where", "holds", "evidence"])


def _figures(rep: Reproduction, outdir: Path) -> list[Path]:
    """Figs. 3-4 of the paper (labels fig3, fig3a, fig4, fig4a) with a cost-over-time panel.

    One PNG per (channel, protocol): the mean state of each attack with its 5-95 % band
    (:func:`dosctl.plot.trajectories`) and the cumulative stage cost beside it.  The paper's
    channels ``shared`` / ``independent`` give ``fig3*`` / ``fig4*``; any other channel name
    gives ``trajectories_{channel}_{protocol}.png``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plot import trajectories

    paths = []
    names = {
        ("shared", "tcp"): "fig3",
        ("shared", "udp"): "fig3a",
        ("independent", "tcp"): "fig4",
        ("independent", "udp"): "fig4a",
    }
    configs = list(dict.fromkeys((ch, pr) for ch, pr, _ in rep.simulations))
    for channel, proto in configs:
        fig_name = names.get((channel, proto), "trajectories")
        sims = {a: rep.simulations[(channel, proto, a)] for a in ATTACKS}
        plant = rep.config.plants[channel]
        R = sims[ATTACKS[0]].realizations
        title = (
            f"{fig_name}: {proto.upper()}-like, M = {plant.channel_delivery}, "
            f"eps = {rep.config.epsilon[channel]} (mean of {R} runs, 5-95 % band)"
        )
        fig = trajectories(sims, cost_panel=True, title=title)
        paths.append(save_figure_atomic(fig, outdir / f"{fig_name}_{channel}_{proto}.png", dpi=110))
        plt.close(fig)
    return paths


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds").replace("+00:00", "Z")


def _manifest(base: dict[str, Any], status: str, files: list[Path], outdir: Path,
              **extra: Any) -> dict[str, Any]:
    return {
        **base,
        "status": status,
        **extra,
        "files": [
            {"name": p.relative_to(outdir).as_posix(), "sha256": sha256_file(p),
             "bytes": p.stat().st_size}
            for p in files
        ],
    }


def _write_manifest(outdir: Path, manifest: dict[str, Any]) -> Path:
    return write_text_atomic(outdir / "manifest.json", json.dumps(manifest, indent=2) + "\n")


def reproduce(
    out: str | Path = "dosctl-output",
    system: str | Path | None = None,
    realizations: int | None = None,
    echo: Callable[[str], None] = print,
    progress: bool | None = None,
    *,
    steps: int | None = None,
    seed: int | None = None,
    readings_realizations: int | None = None,
) -> Reproduction:
    """Run the reproduction, print the tables through ``echo``, write CSV, PNG and a manifest.

    ``out`` is checked before any computation, and stale temporaries of killed runs in it are
    removed. Every file is written atomically (temporary file, then rename) with the usual
    permissions. ``manifest.json`` is written first with ``"status": "running"`` and rewritten
    last with ``"complete"`` (or ``"failed"`` and the error), so a folder always says which run
    its files come from:

    .. code-block:: text

        {"format": "dosctl-reproduce-manifest/1", "run_id": "<uuid4 hex>",
         "dosctl_version": "0.1.0", "python": "3.11.7", "pid": 1234,
         "system": {"name": ..., "path": ..., "sha256": ..., "paper_system": true},
         "seed": 0, "realizations": 1000, "steps": 50, "readings_realizations": null,
         "started_at": "2026-01-01T00:00:00Z", "status": "complete",
         "finished_at": "2026-01-01T00:00:12Z", "seconds": 12.3,
         "files": [{"name": "terminal_costs.csv", "sha256": ..., "bytes": ...}, ...]}

    Parameters
    ----------
    out : str or Path
        Output folder (created if missing).
    system : path, optional
        System TOML file (default: the embedded paper test system).
    realizations, steps, seed : int, optional
        Override the file's ``[simulation]`` settings (see :func:`run_reproduction`).
    readings_realizations : int, optional
        Realisations of the history-keeping closed-loop rows of the ``memory`` table (see
        :func:`run_reproduction`; ``None``: not run); recorded in the manifest.
    echo : callable
        Where the text goes.
    progress : bool, optional
        Progress bar (``None``: only on a terminal).

    Returns
    -------
    Reproduction
        The tables and simulations.

    Raises
    ------
    OutputError
        If ``out`` is an existing file, cannot be created or is not writable (before any work).
    ConfigError, InputError
        On an invalid system file or setting.
    """
    from .._version import __version__

    # every input is checked before anything is created or computed
    cfg = load_system(system)
    R = _count("realizations", realizations, cfg.realizations, 1)
    T = _count("steps", steps, cfg.steps, 1)
    base_seed = _count("seed", seed, cfg.seed, 0)
    Rr = None if readings_realizations is None else as_int(
        "readings_realizations", readings_realizations, minimum=1)
    outdir = prepare_output_folder(out, "out")
    paper = paper_channels(cfg)
    base: dict[str, Any] = {
        "format": MANIFEST_FORMAT,
        "run_id": uuid.uuid4().hex,
        "dosctl_version": __version__,
        "python": platform.python_version(),
        "pid": os.getpid(),
        "system": {
            "name": cfg.name,
            "path": str(cfg.path),
            "sha256": sha256_file(cfg.path),
            "paper_system": bool(paper),
        },
        "seed": base_seed,
        "realizations": R,
        "steps": T,
        "readings_realizations": Rr,
        "started_at": _now(),
    }
    _write_manifest(outdir, _manifest(base, "running", [], outdir, finished_at=None))
    written: list[Path] = []
    t0 = time.perf_counter()
    try:
        rep = run_reproduction(cfg, realizations=R, steps=T, seed=base_seed, progress=progress,
                               readings_realizations=Rr)
        echo(f"dosctl reproduce: {cfg.name}")
        echo(f"system file: {cfg.path}")
        beside = (
            "the paper's values beside ours"
            if paper
            else "not the paper's test system: its values are not shown"
        )
        readings = ("" if Rr is None else
                    f" ({Rr} for the history-keeping attacker of the memory table)")
        echo(f"{R} realisations{readings} x {T} steps per configuration; {beside}\n")
        titles = {
            "terminal_costs": "Terminal cost (mean cumulative stage cost at the last step)",
            "horizon_costs": "Expected horizon cost at X_0 (paper's model, eq11/eq:31)",
            "detection": f"Detection: probability of an alarm by the last step (burn-in "
            f"{DETECTION_BURN_IN})",
            "claims": "The paper's claims on this system",
            "memory": "Does memory pay? The non-stationary attack under each reading of the "
            "detection constraint and under an exact alarm budget (P(alarm by the last step) "
            "<= the IID attack's), terminal cost and probability that the monitor catches it "
            f"by step {T} (burn-in {DETECTION_BURN_IN}; exact for fixed schedules, Monte Carlo "
            "with its 99% interval for state feedback)",
        }
        for key, df in rep.tables.items():
            shown = df[[c for c in MEMORY_PRINTED if c in df]] if key == "memory" else df
            echo(f"{titles[key]}:\n{format_table(shown)}\n")
            written.append(write_text_atomic(outdir / f"{key}.csv", df.to_csv(index=False)))
        written += _figures(rep, outdir)
    except BaseException as exc:
        _write_manifest(outdir, _manifest(
            base, "failed", [p for p in written if p.is_file()], outdir, finished_at=_now(),
            seconds=round(time.perf_counter() - t0, 3), error=f"{type(exc).__name__}: {exc}",
        ))
        raise
    manifest = _write_manifest(outdir, _manifest(
        base, "complete", written, outdir, finished_at=_now(),
        seconds=round(time.perf_counter() - t0, 3),
    ))
    echo(f"wrote {len(written) + 1} files to {outdir}/ in {rep.seconds:.1f} s "
         f"(manifest: {manifest.name})")
    return rep
