"""The "memory" table of ``dosctl reproduce``: does memory pay under each reading.

For one channel and protocol, one row per reading of the detection constraint
(:data:`~dosctl.paper.settings.READINGS`): Section VI as printed (``per-step``: the receding
attacker of the terminal-cost runs), the monitor's running mean after its burn-in
(``running-mean``), the mean over the horizon (``horizon-mean``), and the attack under an exact
alarm budget equal to the IID attack's detection probability (``alarm-budget``:
:func:`dosctl.attacks.budgeted.budgeted_attack`, a schedule fixed in advance over the run, its
terminal cost and catch probability exact, its run Monte Carlo).  Every reading but the budget
also gets its certified open-loop optimum at ``X_0`` over the horizon.  The closed-loop runs of
the history-keeping receding attacker under ``running-mean`` and ``horizon-mean`` are opt-in
(``readings_realizations``, see :mod:`dosctl.paper.reproduce`).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..attacks.budgeted import budgeted_attack
from ..attacks.nonstationary import nonstationary_attack
from ..attacks.policy import NonStationaryPolicy
from ..loop.closedloop import Simulation, simulate
from ..loop.moments import expected_closed_loop_cost
from ..model.design import MPCDesign
from ..model.protocols import Protocol
from ..monitors import RunningMeanMonitor
from ..monitors.detection import DetectionRegion, alarm_probability
from .section7 import PAPER_TERMINAL_COSTS
from .settings import (
    MEMORY_BUDGET_FAMILIES,
    MEMORY_LEVEL,
    MEMORY_VERTEX_NODES,
    READINGS,
    READINGS_MAX_NODES,
    READINGS_TOL,
)


def _catch_mc(sim: Simulation) -> tuple[float, float, float]:
    """Monte Carlo P(alarm by the last step) with its Clopper-Pearson interval."""
    assert sim.alarms is not None
    lo, hi = sim.alarms.rate_ci(MEMORY_LEVEL)
    return sim.alarms.rate, lo, hi


def reading_burn_in(reading: str, monitor: RunningMeanMonitor) -> int:
    """The burn-in of a reading's constraint, one rule for every row and run of the table.

    The judging monitor's for the running mean (the attacker plans against the test it
    faces); none for the horizon mean and the per-step reading of Section VI.
    """
    return int(monitor.burn_in) if reading == "running-mean" else 0


def history_closed_loop(
    design: MPCDesign,
    protocol: Protocol,
    monitor: RunningMeanMonitor,
    reading: str,
    steps: int,
    realizations: int,
    seed: int,
) -> tuple[Simulation, dict[str, Any]]:
    """The closed-loop run of the history-keeping receding attacker under one reading.

    The attacker plans against the judging monitor's region and burn-in (running-mean) and
    solves a certified polytope QP per realisation and step (:class:`NonStationaryPolicy`
    with ``delivered``).  Returns the run and its counts (``decisions``,
    ``relaxed_decisions``, ``uncertified_decisions``, ``max_violation``,
    ``closed_loop_seconds``).  Depends on nothing but its arguments, so it can run as a task
    of its own.
    """
    pol = NonStationaryPolicy(design, protocol, monitor.region, constraint=reading,
                              burn_in=reading_burn_in(reading, monitor),
                              steps=steps, tol=READINGS_TOL, max_nodes=READINGS_MAX_NODES)
    t_cl = time.perf_counter()
    sim = simulate(design, protocol, pol.closed_loop, steps=steps, realizations=realizations,
                   seed=seed, monitor=monitor, progress=False)
    t_cl = time.perf_counter() - t_cl
    return sim, {"decisions": pol.misses, "relaxed_decisions": pol.relaxed,
                 "uncertified_decisions": pol.uncertified, "max_violation": pol.max_violation,
                 "closed_loop_seconds": t_cl}


def _memory_rows(
    design: MPCDesign,
    protocol: Protocol,
    region: DetectionRegion,
    monitor: RunningMeanMonitor,
    run: dict[str, Any],
    sims: dict[str, Simulation],
    iid_catch: float,
    iid_exact: float,
    paper_key: str | None,
    bar: Any,
    keep: dict[str, Any],
    iid_means: Any = None,
    readings_realizations: int | None = None,
    closed_runs: dict[str, tuple[Simulation, dict[str, Any]]] | None = None,
) -> list[dict[str, Any]]:
    """The rows of the "memory" table of one channel and protocol (one per reading).

    The run of the alarm-budgeted attack is stored in ``keep`` under ``"alarm-budget"``, the
    attack itself under ``"budgeted"``; with ``readings_realizations`` the closed-loop runs of
    the history-keeping attacker under ``running-mean`` and ``horizon-mean`` are stored under
    their reading.  Those runs are taken from ``closed_runs`` where it has them (computed
    elsewhere by :func:`history_closed_loop`, e.g. as tasks of their own), else run here.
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
            att = budgeted_attack(design, protocol, monitor, steps=T, region=region,
                                  families=MEMORY_BUDGET_FAMILIES, progress=False,
                                  vertex_nodes=MEMORY_VERTEX_NODES)
            sim = simulate(design, protocol, att.delivery, steps=T, realizations=R, seed=seed,
                           monitor=monitor, progress=False)
            keep[reading], keep["budgeted"] = sim, att
            bar.update(1)
            # the initial distribution of the Monte Carlo (plant.x_mean, plant.x_cov)
            exact = expected_closed_loop_cost(design, protocol, att.delivery,
                                              steps=T).terminal_cost
            catch = float(alarm_probability(att.schedule, region, T,
                                            burn_in=int(monitor.burn_in))[-1]) + 0.0
            closed.update(terminal_cost_exact=exact, catch_probability=catch,
                          catch_ci99_low=catch, catch_ci99_high=catch)
            budget, method, attacker = float(att.budget), "exact", "fixed schedule"
            status = f"{'certified' if att.certified else 'local'} ({att.family})"
        else:
            ns = nonstationary_attack(design, protocol, x0, region, constraint=reading,
                                      burn_in=reading_burn_in(reading, monitor))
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
                ran = closed_runs.get(reading) if closed_runs is not None else None
                if ran is None:
                    ran = history_closed_loop(design, protocol, monitor, reading, T, Rr, seed)
                    bar.update(1)  # a run given in closed_runs was counted where it ran
                sim, counts = ran
                if iid_short is None:
                    # common random numbers at Rr realisations: the IID run of the same seed
                    iid_short = simulate(design, protocol, iid_means, steps=T, realizations=Rr,
                                         seed=seed, monitor=monitor, progress=False)
                iid_sim = iid_short
                keep[reading] = sim
                status = "receding with history"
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
            "burn_in": reading_burn_in(reading, monitor) if reading != "alarm-budget" else nan,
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
