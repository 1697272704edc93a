"""The runs of the Section VII reproduction on any system, and the tables they give.

For every channel of the system and each protocol (:data:`~dosctl.paper.settings.PROTOCOLS`),
the three attacks (:data:`~dosctl.paper.settings.ATTACKS`) are simulated with common random
numbers, their exact terminal cost and alarm probability computed where they exist, and the
"memory" table's rows added (:mod:`~dosctl.paper.memory_table`).  :func:`run_reproduction`
returns everything as a :class:`Reproduction`; writing it out is
:func:`dosctl.paper.reproduce.reproduce`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._validate import as_int
from ..attacks.budgeted import BudgetedAttack
from ..attacks.markov import markov_attack
from ..attacks.named import iid_delivery, nonstationary_closed_loop_policy
from ..attacks.nonstationary import nonstationary_attack
from ..attacks.problem import AlarmBudget, AttackProblem, RegionConstraint
from ..errors import ConfigError, DosctlError
from ..infra.config import SystemConfig, load_system
from ..infra.progress import progress_bar
from ..loop.closedloop import Simulation, simulate
from ..loop.moments import expected_closed_loop_cost
from ..model.design import MPCDesign
from ..model.protocols import Protocol
from ..monitors import RunningMeanMonitor
from ..monitors.detection import DetectionRegion, alarm_probability
from .claims import claims_table
from .memory_table import _memory_rows, history_closed_loop
from .section7 import PAPER_TERMINAL_COSTS, paper_channels
from .settings import (
    ATTACKS,
    DETECTION_BURN_IN,
    HISTORY_READINGS,
    PROTOCOLS,
    READINGS,
    READINGS_REALIZATIONS,
)

__all__ = ["BURSTY_REASON", "Reproduction", "bursty_left_out", "run_reproduction"]

#: Why the reproduction leaves most of its tables out on a Gilbert-Elliott channel entry.
BURSTY_REASON = (
    "the paper's IID and non-stationary attacks set IID delivery means, and its expected "
    "horizon costs (labels eq11, eq:basic, eq:31), the memory table's readings and alarm budget "
    "and the claims built on them assume IID deliveries across steps; on a Gilbert-Elliott "
    "channel the attacker acts on the chain (the worst stationary Markov attack in the region, "
    "dosctl.markov_attack)"
)

#: What the reproduction computes on a Gilbert-Elliott channel entry, and what it leaves out.
BURSTY_COMPUTED = (
    "terminal_costs: the nominal run (Monte Carlo on the chain, exact moments on the chain)",
    "detection: the nominal run (the paper's running mean; exact alarm probability on the "
    "chain)",
    "terminal_costs and detection: the worst stationary Markov attack in the region "
    "(attack 'markov': dosctl.markov_attack, certified where its search closes within its "
    "node limit, its exact cost and alarm probability on the attacker's chain, its Monte "
    "Carlo on that chain)",
)
BURSTY_OMITTED = (
    "terminal_costs and detection: the iid and nonstationary attacks",
    "horizon_costs",
    "memory",
    "claims",
    "figures: the attacks' trajectories (the nominal one is drawn)",
)
#: The attacks run on a Gilbert-Elliott entry (:data:`BURSTY_COMPUTED`).
BURSTY_ATTACKS = ("nominal", "markov")


def bursty_left_out(cfg: SystemConfig) -> list[dict[str, Any]]:
    """What the reproduction computes and leaves out on each Gilbert-Elliott entry, and why.

    Known before any run (printed first and recorded in ``manifest.json`` as ``left_out``).

    Returns
    -------
    list of dict
        One per bursty entry, file order: ``channel``, ``model`` (``"gilbert-elliott"``),
        ``computed``, ``left_out`` (lists of str) and ``reason``; empty without one.
    """
    return [
        {"channel": channel, "model": "gilbert-elliott", "computed": list(BURSTY_COMPUTED),
         "left_out": list(BURSTY_OMITTED), "reason": BURSTY_REASON}
        for channel in cfg.bursty
    ]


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
        :func:`~dosctl.paper.section7.paper_channels` of the system (empty unless it is the
        paper's).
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


def _cost_columns(sim: Simulation, exact: float) -> dict[str, float]:
    """A run's terminal-cost columns: Monte Carlo mean, its 99 % interval, the exact value."""
    lo, hi = sim.terminal_cost_ci(0.99)
    return {"terminal_cost_mc": sim.terminal_cost, "terminal_cost_ci99_low": lo,
            "terminal_cost_ci99_high": hi, "terminal_cost_exact": exact}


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


def _configuration(
    cfg: SystemConfig,
    ci: int,
    pi: int,
    built: dict[str, tuple[DetectionRegion, RunningMeanMonitor]],
    R: int,
    T: int,
    base_seed: int,
    Rr: int | None,
    paper: dict[str, str],
    bar: Any,
    closed_runs: dict[str, tuple[Simulation, dict[str, Any]]] | None = None,
) -> dict[str, Any]:
    """The runs of one channel entry (index ``ci``) under one protocol (index ``pi``).

    Independent of every other configuration (its own seed, :func:`_run_seed`), so the
    configurations can run on any executor; ``bar.update`` counts its runs.  Returns its rows
    (``cost``, ``horizon``, ``det``, ``memory``), ``sims`` and ``budgeted``.  Its
    history-keeping closed-loop runs are taken from ``closed_runs`` where given (run as tasks
    of their own, :func:`_history_run`), else run here.
    """
    channel, design = list(cfg.designs.items())[ci]
    protocol = PROTOCOLS[pi]
    region, monitor = built[channel]
    x0 = design.plant.x_mean
    shared = bool(design.plant.shared_channel)
    piece: dict[str, Any] = {"cost": [], "horizon": [], "det": [], "memory": [], "sims": {},
                             "budgeted": {}}
    run_seed = _run_seed(base_seed, ci, pi)
    if cfg.chain(channel) is not None:
        _bursty_configuration(cfg, channel, design, protocol, monitor, R, T, run_seed, paper,
                              bar, piece)
        return piece
    iid_means = iid_delivery(design, protocol, region, x0)
    hrow = _horizon_row(design, protocol, x0, region, iid_means)
    piece["horizon"].append(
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
            monitor=monitor,
            progress=False,
        )
        bar.update(1)
        piece["sims"][(channel, protocol.value, attack)] = sim
        run = {
            "channel": channel,
            "protocol": protocol.value,
            "attack": attack,
            "seed": run_seed,
            "steps": T,
            "realizations": R,
        }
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
        row.update(_cost_columns(sim, exact))
        piece["cost"].append(row)
        alarms = sim.alarms
        mc_rate = alarms.rate if alarms is not None else np.nan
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
        piece["det"].append({
            **run,
            "burn_in": DETECTION_BURN_IN,
            "alarm_rate_mc": mc_rate,
            "alarm_probability_exact": exact_rate,
            "mean_delivery": float(sim.delivered.mean()),
        })
    kept: dict[str, Any] = {}
    piece["memory"] += _memory_rows(
        design, protocol, region, monitor,
        {"channel": channel, "protocol": protocol.value, "seed": run_seed, "steps": T,
         "realizations": R},
        {a: piece["sims"][(channel, protocol.value, a)] for a in ATTACKS},
        iid_catch=exact_of["iid"][1], iid_exact=exact_of["iid"][0],
        paper_key=paper.get(channel) if paper else None, bar=bar, keep=kept,
        iid_means=iid_means, readings_realizations=Rr, closed_runs=closed_runs,
    )
    piece["budgeted"][(channel, protocol.value)] = kept.pop("budgeted")
    for reading, kept_sim in kept.items():
        piece["sims"][(channel, protocol.value, reading)] = kept_sim
    if isinstance(bar, _Count):
        piece["stages"] = bar.n
    return piece


def _bursty_configuration(
    cfg: SystemConfig,
    channel: str,
    design: MPCDesign,
    protocol: Protocol,
    monitor: RunningMeanMonitor,
    R: int,
    T: int,
    run_seed: int,
    paper: dict[str, str],
    bar: Any,
    piece: dict[str, Any],
) -> None:
    """The runs of a Gilbert-Elliott entry (:data:`BURSTY_COMPUTED`).

    The nominal run and the worst stationary Markov attack in the region
    (:func:`dosctl.markov_attack`), with the same seed (common random numbers).  The Monte
    Carlo draws the chain (:func:`dosctl.simulate`); the exact terminal cost is the moments on
    the chain (:func:`dosctl.expected_closed_loop_cost`, the attack's ``expected_cost``) and
    the exact alarm probability the monitor's programme on the chain (Monte Carlo of the
    chain, seeded by the run's seed, where the monitor has none).
    """
    for attack in BURSTY_ATTACKS:
        if attack == "nominal":
            spec: Any = "nominal"
            chain = cfg.chain(channel)
            exact = expected_closed_loop_cost(design, protocol, steps=T).terminal_cost
        else:
            spec = markov_attack(design, protocol, steps=T, region=monitor.region)
            chain, exact = spec.chain, spec.expected_cost
        sim = simulate(design, protocol, spec, steps=T, realizations=R, seed=run_seed,
                       monitor=monitor, progress=False)
        bar.update(1)
        piece["sims"][(channel, protocol.value, attack)] = sim
        run = {"channel": channel, "protocol": protocol.value, "attack": attack,
               "seed": run_seed, "steps": T, "realizations": R}
        row: dict[str, Any] = dict(run)
        if paper:
            row["paper_terminal_cost"] = np.nan
        row.update(_cost_columns(sim, exact))
        piece["cost"].append(row)
        caught = monitor.alarm_probability(chain, T, seed=run_seed)
        piece["det"].append({
            **run,
            "burn_in": DETECTION_BURN_IN,
            "alarm_rate_mc": sim.alarms.rate if sim.alarms is not None else np.nan,
            "alarm_probability_exact": (float(caught.values[-1]) + 0.0
                                        if caught.method == "exact" else np.nan),
            "mean_delivery": float(sim.delivered.mean()),
        })
    if isinstance(bar, _Count):
        piece["stages"] = bar.n


class _Count:
    """A stand-in of the bar inside a worker: counts the runs of one configuration."""

    def __init__(self) -> None:
        self.n = 0

    def update(self, n: int = 1) -> None:
        """Count ``n`` finished runs."""
        self.n += n


def _preflight(
    cfg: SystemConfig, steps: int
) -> dict[str, tuple[DetectionRegion, RunningMeanMonitor]]:
    """Build every region, monitor and attack problem of the runs before the first one runs.

    A config that cannot run fails in seconds, naming its channel entry, not after minutes of
    Monte Carlo: each problem is checked at construction (:class:`AttackProblem`). Returns
    each channel's region and monitor, which the runs use.
    """
    built: dict[str, tuple[DetectionRegion, RunningMeanMonitor]] = {}
    for channel, design in cfg.designs.items():
        try:
            region = cfg.region(channel)
            monitor = RunningMeanMonitor(region, burn_in=DETECTION_BURN_IN)
            if cfg.chain(channel) is not None:  # its runs: bursty_left_out
                for protocol in PROTOCOLS:
                    expected_closed_loop_cost(design, protocol, steps=1)
                    AttackProblem(design, protocol, None, RegionConstraint(region))
                built[channel] = (region, monitor)
                continue
            for protocol in PROTOCOLS:
                for reading in READINGS[:-1]:  # the region's readings; then the alarm budget
                    burn_in = DETECTION_BURN_IN if reading == "running-mean" else 0
                    AttackProblem(design, protocol, design.plant.x_mean,
                                  RegionConstraint(region, reading, burn_in=burn_in))
                AttackProblem(design, protocol, None, AlarmBudget(monitor, None, steps))
        except DosctlError as exc:
            raise ConfigError(
                f"{cfg.path}: channels.{channel} cannot run the reproduction: {exc}"
            ) from exc
        built[channel] = (region, monitor)
    return built


def _history_run(
    cfg: SystemConfig, ci: int, pi: int,
    built: dict[str, tuple[DetectionRegion, RunningMeanMonitor]], reading: str, T: int,
    base_seed: int, Rr: int,
) -> tuple[Simulation, dict[str, Any]]:
    """The history-keeping closed-loop run of configuration ``(ci, pi)`` under ``reading``."""
    channel, design = list(cfg.designs.items())[ci]
    return history_closed_loop(design, PROTOCOLS[pi], built[channel][1], reading, T, Rr,
                               _run_seed(base_seed, ci, pi))


def _history_size(design: MPCDesign, reading: str) -> int:
    """The size of one decision of a history-keeping run: variables times (variables + rows).

    A schedule has ``v = N c`` variables (``c`` channels: 1 shared, ``m`` independent); the
    running-mean reading has two rows per channel and step, the horizon-mean two per channel.
    """
    c = 1 if design.plant.shared_channel else design.plant.m
    v = design.horizon * c
    rows = 2 * c * (design.horizon if reading == "running-mean" else 1)
    return v * (v + rows)


def _on_executor(
    executor: Executor, cfg: SystemConfig, configs: list[tuple[int, int]],
    built: dict[str, tuple[DetectionRegion, RunningMeanMonitor]], R: int, T: int,
    base_seed: int, Rr: int | None, paper: dict[str, str], bar: Any,
) -> list[dict[str, Any]]:
    """The configurations as tasks of ``executor``; their pieces in file order.

    The history-keeping closed-loop runs (by far the longest, :data:`HISTORY_READINGS`) are
    tasks of their own, submitted first, the largest decision problems first
    (:func:`_history_size`); a configuration is submitted when its own runs are
    done, with them, so the workers stay busy until the last short task.  Each task has its
    configuration's seed, so the pieces are those of the run in this process.
    """
    hist: dict[Future[Any], tuple[int, str]] = {}
    waiting: dict[int, dict[str, tuple[Simulation, dict[str, Any]]]] = {}
    if Rr is not None:
        history: list[tuple[int, str]] = []
        for k, (ci, _pi) in enumerate(configs):
            if cfg.chain(list(cfg.designs)[ci]) is None:
                waiting[k] = {}
                history += [(k, reading) for reading in HISTORY_READINGS]
        # the largest decision problems first (longest processing time first: the last task
        # to start is a short one, so the workers end together)
        designs = list(cfg.designs.values())
        history.sort(key=lambda kr: -_history_size(designs[configs[kr[0]][0]], kr[1]))
        for k, reading in history:
            ci, pi = configs[k]
            run = executor.submit(_history_run, cfg, ci, pi, built, reading, T, base_seed, Rr)
            hist[run] = (k, reading)

    def submit(k: int, runs: dict[str, tuple[Simulation, dict[str, Any]]] | None) -> Future[Any]:
        ci, pi = configs[k]
        return executor.submit(_configuration, cfg, ci, pi, built, R, T, base_seed, Rr, paper,
                               _Count(), runs)

    tasks: dict[Future[Any], int] = {submit(k, None): k for k in range(len(configs))
                                     if k not in waiting}
    done: dict[int, dict[str, Any]] = {}
    pending: set[Future[Any]] = set(hist) | set(tasks)
    while pending:
        finished, pending = wait(pending, return_when=FIRST_COMPLETED)
        for fut in finished:
            if fut in hist:
                k, reading = hist[fut]
                waiting[k][reading] = fut.result()
                bar.update(1)
                if len(waiting[k]) == len(HISTORY_READINGS):
                    nxt = submit(k, waiting.pop(k))
                    tasks[nxt] = k
                    pending.add(nxt)
            else:
                done[tasks[fut]] = fut.result()
                for _ in range(int(done[tasks[fut]].pop("stages"))):
                    bar.update(1)  # a line per run off a terminal, as in this process
    return [done[k] for k in range(len(configs))]  # in file order, whatever ended first


def run_reproduction(
    system: str | Path | SystemConfig | None = None,
    *,
    realizations: int | None = None,
    steps: int | None = None,
    seed: int | None = None,
    progress: bool | None = None,
    readings_realizations: int = READINGS_REALIZATIONS,
    log: Callable[[str], None] | None = None,
    executor: Executor | None = None,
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
        Progress bar (``None``: automatic, only on a terminal; off a terminal a line per run
        through ``log``, when given).
    log : callable, optional
        Where the progress lines go off a terminal (``dosctl reproduce`` passes its output).
    executor : concurrent.futures.Executor, optional
        Runs each configuration (channel entry x protocol) as one task and each of its
        history-keeping closed-loop runs as one more, submitted first (the longest): a local
        process pool (:func:`dosctl.infra.sweep.process_pool`, ``dosctl reproduce --workers
        N``, by default one per core) or a dask ``Client.get_executor()`` (``dosctl reproduce
        --dask ADDRESS``); ``None`` (default): in this process.  Every configuration has its
        own seed, so the tables are the same on any executor.
    readings_realizations : int, optional
        Realisations (>= 0) of the closed-loop runs of the history-keeping receding attacker
        under the ``running-mean`` and ``horizon-mean`` readings of the ``memory`` table (same
        seed as the configuration's other runs; default
        :data:`~dosctl.paper.settings.READINGS_REALIZATIONS`).  ``0``: not run, those rows give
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
        * ``claims``: ``claim, where, verdict, holds, evidence``
          (:func:`~dosctl.paper.claims.claims_table`);
        * ``memory`` (does memory pay?): per channel, protocol and reading of
          :data:`~dosctl.paper.settings.READINGS`, ``channel, protocol, reading, burn_in`` (of the
          reading's constraint), ``attacker`` (``state feedback`` or ``fixed schedule``),
          ``status`` (``receding``, or the budgeted attack's certificate status), ``seed, steps,
          realizations``, ``terminal_cost_mc`` with ``terminal_cost_ci99_low/high`` (the
          terminal-cost measure), ``terminal_cost_exact`` (moment recursion, fixed schedules only),
          ``iid_terminal_cost_mc``, ``iid_terminal_cost_exact``, ``gain_over_iid``
          (``terminal_cost_mc - iid_terminal_cost_mc``, common random numbers),
          ``gain_over_iid_pct``, ``catch_probability`` (P(alarm by the last step), burn-in
          :data:`~dosctl.paper.settings.DETECTION_BURN_IN`) with ``catch_ci99_low/high`` and
          ``catch_method`` (``exact``: the monitor's dynamic programme; ``monte carlo``:
          Clopper-Pearson 99 %), ``catch_rate_mc`` (the run's alarm rate, also for fixed
          schedules), ``iid_catch_probability`` (exact), ``budget`` (the alarm budget), for the
          history-keeping closed-loop rows (``readings_realizations``) ``decisions`` (windows
          solved), ``relaxed_decisions``, ``uncertified_decisions``, ``max_violation`` and
          ``closed_loop_seconds`` (NaN elsewhere; ``realizations`` and ``iid_terminal_cost_mc`` are
          then those of the ``R'``-realisation runs) and, for the paper's system,
          ``paper_terminal_cost``, ``paper_iid_terminal_cost``, ``paper_gain_over_iid`` and
          ``paper_gain_over_iid_pct`` (the paper's non-stationary and IID numbers).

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
    Rr = as_int("readings_realizations", readings_realizations, minimum=0) or None
    T = _count("steps", steps, cfg.steps, 1)
    base_seed = _count("seed", seed, cfg.seed, 0)
    paper = paper_channels(cfg)
    cost_rows: list[dict[str, Any]] = []
    horizon_rows: list[dict[str, Any]] = []
    det_rows: list[dict[str, Any]] = []
    memory_rows: list[dict[str, Any]] = []
    budgeted: dict[tuple[str, str], BudgetedAttack] = {}
    sims: dict[tuple[str, str, str], Simulation] = {}
    # one bar over all runs on a terminal; off a terminal a line per run through ``log``
    iid_entries = len(cfg.designs) - len(cfg.bursty)
    bursty_runs = len(BURSTY_ATTACKS) * len(cfg.bursty)
    bar = progress_bar(
        len(PROTOCOLS) * ((len(ATTACKS) + 1 + (0 if Rr is None else 2)) * iid_entries
                          + bursty_runs),
        "reproduce", "run", progress, log,
    )
    built = _preflight(cfg, T)
    configs = [(ci, pi) for ci in range(len(cfg.designs)) for pi in range(len(PROTOCOLS))]
    if executor is None:  # in this process, the bar advancing run by run
        pieces = [_configuration(cfg, ci, pi, built, R, T, base_seed, Rr, paper, bar)
                  for ci, pi in configs]
    else:
        pieces = _on_executor(executor, cfg, configs, built, R, T, base_seed, Rr, paper, bar)
    for piece in pieces:
        cost_rows += piece["cost"]
        horizon_rows += piece["horizon"]
        det_rows += piece["det"]
        memory_rows += piece["memory"]
        sims.update(piece["sims"])
        budgeted.update(piece["budgeted"])
    bar.close()
    costs = pd.DataFrame(cost_rows)
    horizon = pd.DataFrame(horizon_rows)
    return Reproduction(
        config=cfg,
        terminal_costs=costs,
        horizon_costs=horizon,
        detection=pd.DataFrame(det_rows),
        claims=(claims_table(costs, horizon, paper=paper, simulations=sims) if horizon_rows
                else pd.DataFrame(columns=["claim", "where", "verdict", "holds", "evidence"])),
        memory=pd.DataFrame(memory_rows),
        simulations=sims,
        seconds=time.perf_counter() - t0,
        steps=T,
        realizations=R,
        seed=base_seed,
        paper=paper,
        budgeted=budgeted,
    )
