r"""Study (f): the energy-limited jammer — cost against its budget, blocks, and the IID attacker.

The jammer of :func:`dosctl.jamming_schedule` (beyond the paper; Zhang, Cheng, Shi, Chen,
IEEE TCST 24(3) 2016) jams at most ``n`` of the ``T`` transmissions of a run; its certified
worst schedule maximises the exact closed-loop cost of the run (Section VII's terminal cost).
One sweep point (:func:`jamming_point`) per (system: the paper's channel or a random plant,
protocol, ``n``) answers three questions:

* **cost against n**: the worst cost and its increase over the nominal run;
* **is one consecutive block optimal?** the best single block (the cited papers' structure,
  family ``"block"``) against the certified optimum: ``block_optimal``, ``block_loss`` (the
  relative shortfall of the best block), and the structure of the optimum (``first``,
  ``last``, ``runs``: the number of maximal runs of jammed steps);
* **the jammer against the paper's IID attacker** at the same expected number of lost
  packets: the IID attack of Theorems 1-2 (labels ``thm1``/``thm2``, on the detection
  region, at the initial mean) with delivery ``a`` loses ``T (1 - a)`` packets per channel in
  expectation; the jammer with ``n`` jammed transmissions loses ``n + (T - n)(1 - mu)`` (per
  channel on independent channels, where only the first, most attackable, channel is
  compared).  :func:`iid_equivalent_count` gives the ``n`` of equal expected losses and the
  point reports the IID cost and the jammer's at ``floor`` and ``ceil`` of it.

:func:`summarise_jamming` reduces the table to one row per system and protocol.

**Against a monitor** (:func:`jamming_monitor_table`): the monitors of ``dosctl defend``
(:data:`dosctl.studies.defender.CLI_MONITORS`: the running mean, the window, the CUSUM), each
calibrated to the same false-alarm rate (:func:`dosctl.monitors.calibrate`), and the worst
schedule of at most ``n`` jammed of ``T`` that keeps each one's exact alarm probability by
``T`` under a budget, certified by the monitor-aware bound of
:mod:`dosctl.attacks.jamming.alarm`.  One row per monitor: the worst jammed cost, its upper
bound and gap, the alarm probability reached, and the reduction of the jammer's damage (its
cost increase over the nominal run) against the unmonitored jammer; the best monitor is the
one with the least certified worst case (upper bound).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from .._validate import as_float, as_int, as_probability
from ..attacks.iid import iid_attack
from ..attacks.jamming import jamming_schedule
from ..errors import InputError
from ..loop.moments import expected_closed_loop_cost
from ..model.design import MPCDesign
from ..model.random_systems import draw_design
from ..monitors import calibrate
from ._common import ok_rows
from ._common import paper_system as _paper
from .study import Grid, Study

__all__ = ["iid_equivalent_count", "jamming_grid", "jamming_monitor_table", "jamming_point",
           "jamming_study", "summarise_jamming"]


def _design(system: str, seed: int) -> MPCDesign:
    if system in ("shared", "independent"):
        return _paper().designs[system]
    if system in ("random-shared", "random-independent"):
        return draw_design(np.random.default_rng(seed), 2, 2, 3,
                           shared=system == "random-shared")
    raise InputError(
        "system must be 'shared', 'independent' (the paper's channels), 'random-shared' or "
        f"'random-independent'; found {system!r}"
    )


def iid_equivalent_count(nominal: float, iid: float, steps: int) -> float:
    """The jammed count ``n`` with the IID attack's expected losses on one channel.

    ``T (1 - a) = n + (T - n)(1 - mu)`` gives ``n = T (mu - a) / mu`` (0 when ``mu = 0``).
    """
    return 0.0 if nominal <= 0.0 else steps * max(nominal - iid, 0.0) / nominal


def _runs(jammed: np.ndarray) -> int:
    """Maximal runs of consecutive jammed steps."""
    if jammed.size == 0:
        return 0
    return int(1 + np.count_nonzero(np.diff(jammed) > 1))


def jamming_point(
    system: str = "shared",
    protocol: str = "udp",
    count: int = 5,
    steps: int = 50,
    plant_seed: int = 0,
    time_limit: float = 60.0,
    seed: int = 0,
) -> dict[str, Any]:
    """One point of the study (module notes): the worst schedule, the best block, the IID attack.

    Parameters
    ----------
    system : str
        ``"shared"``/``"independent"`` (the paper's channels) or ``"random-shared"`` /
        ``"random-independent"`` (:func:`dosctl.model.random_systems.draw_design`, 2 states,
        2 inputs, horizon 3, seeded by ``plant_seed``).
    protocol : str
        ``"udp"`` or ``"tcp"``.
    count, steps : int
        The budget ``n`` and the run length ``T``.
    plant_seed : int
        Seed of a random plant.
    time_limit : float
        Seconds of the branch and bound (its bound stays valid when it stops).
    seed : int
        The sweep's seed (unused: the point is deterministic).

    Returns
    -------
    dict
        ``cost``, ``nominal``, ``increase``, ``certified``, ``gap``, ``nodes``,
        ``seconds``, ``jammed``, ``first``, ``last``, ``runs``, ``block_cost``,
        ``block_optimal``, ``block_loss``; for the paper's channels also ``iid_delivery``,
        ``iid_cost``, ``iid_count`` (equal expected losses), ``jam_floor_cost`` and
        ``jam_ceil_cost``.
    """
    del seed
    count = as_int("count", count, minimum=0)
    steps = as_int("steps", steps, minimum=1)
    d = _design(system, as_int("plant_seed", plant_seed, minimum=0))
    res = jamming_schedule(d, protocol, count, steps, time_limit=time_limit)
    block = jamming_schedule(d, protocol, count, steps, family="block")
    js = res.jammed_steps
    row: dict[str, Any] = {
        "cost": res.expected_cost,
        "nominal": res.nominal_cost,
        "increase": res.cost_increase,
        "certified": res.certified,
        "gap": res.gap,
        "nodes": res.nodes,
        "seconds": res.solve_time,
        "jammed": int(res.expected_jammed),
        "first": int(js[0]) if js.size else -1,
        "last": int(js[-1]) if js.size else -1,
        "runs": _runs(js),
        "block_cost": block.expected_cost,
        "block_optimal": bool(block.expected_cost >= res.expected_cost
                              - 1e-6 * max(1.0, abs(res.expected_cost))),
        "block_loss": (res.expected_cost - block.expected_cost) / abs(res.expected_cost),
    }
    if system in ("shared", "independent"):
        cfg = _paper()
        mean = d.plant.x_mean
        iid = iid_attack(d, protocol, mean, cfg.region(system))
        a = float(np.atleast_1d(iid.delivery)[0])
        mu = float(np.atleast_1d(d.plant.channel.mean)[0])
        n_eq = iid_equivalent_count(mu, a, steps)
        row["iid_delivery"] = a
        row["iid_cost"] = expected_closed_loop_cost(d, protocol, iid.delivery,
                                                    steps=steps).terminal_cost
        row["iid_count"] = n_eq
        row["jam_floor_cost"] = jamming_schedule(d, protocol, math.floor(n_eq), steps,
                                                 time_limit=time_limit).expected_cost
        row["jam_ceil_cost"] = jamming_schedule(d, protocol, math.ceil(n_eq), steps,
                                                time_limit=time_limit).expected_cost
    return row


def jamming_grid(
    systems: tuple[str, ...] = ("shared", "independent"),
    protocols: tuple[str, ...] = ("udp", "tcp"),
    counts: tuple[int, ...] = (0, 1, 2, 5, 10, 15, 20, 25),
    steps: int = 50,
) -> Grid:
    """The default grid: the paper's channels, both protocols, ``n`` up to 25 of 50 steps."""
    grid: dict[str, list[Any]] = {"system": list(systems), "protocol": list(protocols),
                                  "count": list(counts), "steps": [steps]}
    return grid


def summarise_jamming(df: pd.DataFrame) -> pd.DataFrame:
    """One row per system and protocol: how often one block is optimal, the worst shortfall."""
    rows = ok_rows(df)
    out = rows.groupby(["system", "protocol"], sort=False).agg(
        points=("cost", "size"),
        certified=("certified", "mean"),
        block_optimal=("block_optimal", "mean"),
        worst_block_loss=("block_loss", "max"),
        max_seconds=("seconds", "max"),
    )
    return out.reset_index()


#: Study (f): the jammer's cost against its budget, blocks and the IID attacker.
jamming_study = Study("jamming", jamming_point, jamming_grid, summarise_jamming)


def jamming_monitor_table(
    system: str = "shared",
    protocol: str = "udp",
    count: int = 10,
    steps: int = 50,
    false_alarm: float = 0.01,
    budget: float = 0.1,
    monitors: tuple[tuple[str, float], ...] | None = None,
    time_limit: float = 60.0,
    plant_seed: int = 0,
) -> pd.DataFrame:
    """The jammer against each monitor of ``dosctl defend`` (module notes, "Against a monitor").

    Parameters
    ----------
    system, protocol : str
        As for :func:`jamming_point` (a random plant: its channel means, its monitors).
    count, steps : int
        The budget ``n`` and the run length ``T``.
    false_alarm : float
        Every monitor's calibrated ``P(alarm by T)`` at the nominal means.
    budget : float
        The jammer's alarm budget ``P(alarm by T) <= budget``.
    monitors : tuple of (family, parameter), optional
        Members (:func:`dosctl.studies.defender.make_monitor`); default
        :data:`dosctl.studies.defender.CLI_MONITORS`.  A member without an exact alarm
        probability over ``T`` (the EWMA over 50 steps) is skipped: the search needs it.
    time_limit : float
        Seconds of each branch and bound (its bound stays valid when it stops).
    plant_seed : int
        Seed of a random plant.

    Returns
    -------
    pandas.DataFrame
        One row per monitor after an ``"unmonitored"`` row: ``monitor``, ``threshold``,
        ``false_alarm`` (achieved), ``cost``, ``upper_bound``, ``certified``, ``gap``,
        ``alarm`` (the schedule's exact alarm probability), ``reduction`` (``1 -`` the
        increase over the nominal cost relative to the unmonitored jammer's, on the
        certified upper bound: the least reduction the certificate guarantees; clipped at 0,
        the certificate's slack),
        ``reduction_found`` (the same at the schedule found), ``jammed`` (the steps),
        ``nodes``, ``seconds``, ``best`` (the least upper bound).
    """
    from ..monitors.region import DetectionRegion
    from .defender import CLI_MONITORS, make_monitor, monitor_label

    count = as_int("count", count, minimum=0)
    steps = as_int("steps", steps, minimum=1)
    fa = as_probability("false_alarm", false_alarm)
    beta = as_probability("budget", budget)
    time_limit = as_float("time_limit", time_limit, minimum=0.0, strict_minimum=True)
    d = _design(system, as_int("plant_seed", plant_seed, minimum=0))
    ch = d.plant.channel
    mean = np.asarray(ch.mean, dtype=float)
    region = DetectionRegion(float(mean[0]) if d.plant.shared_channel else mean, 0.1)
    free = jamming_schedule(d, protocol, count, steps, time_limit=time_limit)
    damage = free.cost_increase

    def reduction(cost: float, nominal: float) -> float:
        # a monitor only removes schedules: a negative value is the certificate's slack
        return max(0.0, 1.0 - (cost - nominal) / damage) if damage > 0 else 0.0

    def row(label: str, res: Any, threshold: float, achieved: float) -> dict[str, Any]:
        up = res.upper_bound
        return {
            "monitor": label, "threshold": threshold, "false_alarm": achieved,
            "cost": res.expected_cost, "upper_bound": up, "certified": res.certified,
            "gap": res.gap, "alarm": res.alarm_probability,
            "reduction": reduction(up, res.nominal_cost),
            "reduction_found": reduction(res.expected_cost, res.nominal_cost),
            "jammed": str(res.jammed_steps.tolist()), "nodes": res.nodes,
            "seconds": res.solve_time,
        }

    rows = [row("unmonitored", free, math.nan, math.nan)]
    for family, parameter in (CLI_MONITORS if monitors is None else monitors):
        def member(h: float, family: str = family, parameter: float = parameter) -> Any:
            return make_monitor(region, family, parameter, h)

        cal = calibrate(member, fa, steps, seed=0)
        if not cal.monitor.exact_available(steps):
            continue
        res = jamming_schedule(d, protocol, count, steps, monitor=cal.monitor,
                               probability=beta, time_limit=time_limit)
        rows.append(row(monitor_label(family, parameter), res, cal.threshold, cal.achieved))
    df = pd.DataFrame(rows)
    mon = df.index[1:]
    df["best"] = False
    if len(mon):
        df.loc[df.loc[mon, "upper_bound"].idxmin(), "best"] = True
    return df
