r"""Study (e): the defender's frontier — which delivery monitor minimises the worst attack.

The operator watches the deliveries ``V_k`` with a monitor of
:mod:`dosctl.monitors` (the paper's running mean of label ``eq:region``, a fixed window, an
EWMA, a two-sided CUSUM).  Every monitor of the grid is **calibrated to a common false-alarm
rate** ``P(alarm by step T) <= false_alarm`` at the nominal means
(:func:`dosctl.monitors.calibrate`: exact where the monitor's state is finite, Monte Carlo
with its interval otherwise, e.g. the EWMA over 50 steps).  The attacker then plays **the
worst attack against that monitor** under an alarm budget ``P(alarm by T) <= budget``
(:func:`dosctl.attacks.budgeted.budgeted_attack`: IID means and time-varying schedules, each
family certified or local).  The defender's frontier is that worst attack's cost increase
against the false-alarm probability, one curve per monitor family; the recommended monitor
minimises the worst case at each rate, per channel model and protocol.

**Monitors compared on equal searches.**  The free-schedule family needs exact alarm
probabilities (its gradient); against a Monte Carlo monitor its row is only the best structured
start (``not_optimised``).  With every family searched on the full grid of the paper system
(``dosctl defend --monitors all``) the EWMA then shows the smallest worst case found, only
because no free schedule was searched against it.  :func:`recommend_monitor` therefore compares
only the monitors whose every searched family ran and names the others in ``not_compared``.

One sweep point per (channel, protocol, monitor, false-alarm rate), :func:`defender_point`; the
grid of :func:`defender_grid` runs through :func:`dosctl.sweep` (:data:`defender_study`),
so a large grid runs on a process pool or dask.  Every Monte Carlo part (calibration of a
monitor without an exact probability, the engine's Monte Carlo alarm probabilities, the
probability that the paper's boundary IID attack is caught) is seeded by the point's seed: the
frontier is a function of the base seed.

Monitor members (:func:`make_monitor`): ``running_mean`` (parameter: the burn-in; the paper's
test is burn-in 10 at ``eps = 0.1``, here its half-width is recalibrated), ``window`` (window
length ``w``), ``ewma`` (weight ``lambda``), ``cusum`` (allowance ``kappa``).  With independent
channels a ``scaled`` member uses per-channel thresholds proportional to the standard deviation
``sqrt(mu_i (1 - mu_i))`` of a delivery (on one shared channel it is the unscaled member).

**Bursty channels.**  On a Gilbert--Elliott channel entry (``model = "gilbert-elliott"``)
every monitor is calibrated under the entry's nominal chain (:func:`dosctl.monitors.calibrate`,
``chain=``), and the row gives beside it the threshold calibrated under IID deliveries of the
same mean and that monitor's real false-alarm rate on the chain.  The attacker there sets the
chain, not IID means: the worst attack is the worst stationary Markov attack under the same
alarm budget (:func:`dosctl.markov_attack` with the calibrated monitor, family ``"markov"``,
certified by its branch and bound where the search closes), whatever families the grid asks
for on IID entries; with ``budget=None`` its default budget is the alarm probability of the
worst IID attack on the region, the chains' means then also kept in the region.  Such rows
are ranked like the others (:func:`frontier_table`, :func:`recommend_monitor`), within their
entry; :func:`chain_rows` gives their calibration columns.

Over 500 lines for one reason: it is one study, its point, grid, frontier table,
recommendation and figure, each short, all reading the same rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from .._validate import as_bool, as_float, as_int, as_probability, as_rng
from ..attacks.iid import iid_attack
from ..errors import DosctlError, InputError
from ..model.protocols import as_protocol
from ..monitors import (
    CusumMonitor,
    DeliveryMonitor,
    EWMAMonitor,
    RunningMeanMonitor,
    WindowMonitor,
    calibrate,
)
from ..monitors.detection import DetectionRegion
from ..monitors.spec import monitor_label as _label
from ._common import ok_rows, relative_gain, study_system
from .study import Study

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = [
    "ALL_MONITORS",
    "ATTACK_FAMILIES",
    "CHAIN_FAMILY",
    "CLI_MONITORS",
    "DEFAULT_BUDGET",
    "MEANS_FAMILIES",
    "MONITOR_FAMILIES",
    "PAPER_MONITOR",
    "chain_rows",
    "check_defender_grid",
    "defence_game_table",
    "defender_grid",
    "defender_point",
    "defender_study",
    "frontier_summary",
    "frontier_table",
    "make_monitor",
    "monitor_label",
    "plot_frontier",
    "recommend_monitor",
]

#: Monitor families, as :attr:`dosctl.monitors.DeliveryMonitor.family`, and the meaning of
#: their ``parameter``.
MONITOR_FAMILIES: dict[str, str] = {
    "running_mean": "burn_in",
    "window": "window",
    "ewma": "lam",
    "cusum": "drift",
}

#: Attack families the budgeted engine searches (the default of ``families``): the schedules
#: of delivery means and the attacker who randomises between deterministic schedules.
ATTACK_FAMILIES = ("iid", "front-loaded", "schedule", "mixed")
#: The families whose attacks are schedules of delivery means (the ``worst`` columns).
MEANS_FAMILIES = ("iid", "front-loaded", "schedule")

#: The reference: the paper's running mean with a burn-in of 10 steps (``family``,
#: ``parameter``, ``scaled``), recalibrated to the common false-alarm rate.
PAPER_MONITOR = ("running_mean", 10.0, False)

#: Every member of the grid, ``(family, parameter)``: what ``dosctl defend --monitors all``
#: uses, and :func:`defender_grid`'s default (the CLI's default is :data:`CLI_MONITORS`).
ALL_MONITORS: tuple[tuple[str, float], ...] = (
    ("running_mean", 0.0),
    ("running_mean", 10.0),
    ("running_mean", 20.0),
    ("window", 5.0),
    ("window", 10.0),
    ("window", 16.0),
    ("ewma", 0.1),
    ("ewma", 0.2),
    ("ewma", 0.3),
    ("cusum", 0.05),
    ("cusum", 0.1),
    ("cusum", 0.2),
)

#: Members of ``dosctl defend`` (a smaller grid, so that its default runs in tens of seconds):
#: the paper's reference and the members whose exact alarm probabilities are cheap (the window
#: of 16 steps has 2^16 patterns, the EWMA is Monte Carlo, the CUSUM with kappa 0.05 a large
#: lattice: slow inside the attack search).
CLI_MONITORS: tuple[tuple[str, float], ...] = (
    ("running_mean", 10.0),
    ("running_mean", 20.0),
    ("window", 10.0),
    ("cusum", 0.1),
    ("cusum", 0.2),
)

#: The attacker's alarm budget of the defender's grid: the same risk for every monitor (the
#: engine's own default, ``budget=None``, is the monitor's detection probability of the paper's
#: boundary IID attack, which differs per monitor and makes that attack the worst IID one).
DEFAULT_BUDGET = 0.1

#: The attack family searched on a Gilbert-Elliott channel entry: the attacker's chain.
CHAIN_FAMILY = "markov"

#: What the attack is on a Gilbert-Elliott channel entry (``dosctl defend`` says so before any
#: point runs).
CHAIN_REASON = (
    "its monitors are calibrated under the nominal chain, and the attacker sets the chain: "
    "the worst stationary Markov attack under the same alarm budget (family markov, "
    "dosctl.markov_attack), not the families of IID delivery means"
)
#: Node limit of the Markov attack's search at a point (a limit by nodes keeps every machine's
#: frontier the same; a shared chain closes in a few thousand, independent links may not).
CHAIN_MAX_NODES = 20_000


def _family(family: Any) -> str:
    if family not in MONITOR_FAMILIES:
        raise InputError(f"monitor must be one of {list(MONITOR_FAMILIES)}; found {family!r}")
    return str(family)


def monitor_label(family: str, parameter: float, scaled: bool = False) -> str:
    """Short name of a monitor member, e.g. ``"window(w=10)"`` or ``"cusum(kappa=0.1)"``.

    The spelling of :mod:`dosctl.monitors.spec`, which ``dosctl simulate --monitor`` reads.

    Parameters
    ----------
    family : str
        One of :data:`MONITOR_FAMILIES`.
    parameter : float
        Its parameter (burn-in, window, lambda or kappa).
    scaled : bool, optional
        Per-channel thresholds proportional to the delivery's standard deviation.
    """
    return _label(_family(family), parameter, scaled)


def _scale(region: DetectionRegion, scaled: bool) -> list[float] | None:
    """Per-channel factors ``sd_i / max_j sd_j`` (``sd = sqrt(mu (1 - mu))``), or ``None``."""
    if not scaled or region.shared:
        return None
    mu = np.asarray(region.delivery, dtype=float)
    sd = np.sqrt(mu * (1.0 - mu))
    if not np.all(sd > 0.0):
        raise InputError(
            f"scaled monitors need nominal deliveries strictly inside (0, 1); found {mu.tolist()}"
        )
    return (sd / sd.max()).tolist()


def make_monitor(
    region: DetectionRegion,
    family: str,
    parameter: float,
    threshold: float,
    scaled: bool = False,
) -> DeliveryMonitor:
    """One monitor member on the nominal means and channel model of ``region``.

    Parameters
    ----------
    region : DetectionRegion
        Gives the nominal delivery means and the channel model (shared or independent); its
        ``epsilon`` is not used (the threshold is).
    family : str
        ``"running_mean"`` (label ``eq:region``; ``parameter`` = burn-in), ``"window"``
        (window length), ``"ewma"`` (weight ``lambda``) or ``"cusum"`` (allowance ``kappa``).
    parameter : float
        The family's parameter.
    threshold : float
        The threshold (half-width, or the CUSUM decision threshold).
    scaled : bool, optional
        Per-channel thresholds ``threshold * sd_i / max sd`` (independent channels only).

    Returns
    -------
    DeliveryMonitor
        The monitor.

    Raises
    ------
    InputError
        For an unknown family or a bad parameter.
    """
    fam = _family(family)
    scale = _scale(region, scaled)
    if fam == "running_mean":
        return RunningMeanMonitor(
            region, threshold, burn_in=_integral("parameter", parameter, 0), scale=scale
        )
    if fam == "window":
        return WindowMonitor(
            region, threshold, window=_integral("parameter", parameter, 1), scale=scale
        )
    if fam == "ewma":
        return EWMAMonitor(region, threshold, lam=as_float("parameter", parameter), scale=scale)
    return CusumMonitor(region, threshold, drift=as_float("parameter", parameter), scale=scale)


def _integral(name: str, value: Any, minimum: int) -> int:
    """An integer parameter given as an integral float (grids are floats)."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    return as_int(name, value, minimum=minimum)


def _families(families: Any) -> tuple[str, ...]:
    """``families`` as a tuple of names (a comma-separated string is accepted: CSV/JSON rows)."""
    if isinstance(families, str):
        names = tuple(f.strip() for f in families.split(",") if f.strip())
    else:
        names = tuple(str(f) for f in families)
    if not names:
        raise InputError(f"families must name at least one attack family; found {families!r}")
    return names


def defender_point(
    channel: str,
    protocol: str,
    monitor: str,
    parameter: float,
    false_alarm: float,
    steps: int = 50,
    budget: float | None = None,
    families: str = "iid,front-loaded,schedule,mixed",
    scaled: bool = False,
    system: str | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """One point of the frontier: calibrate a monitor, then the worst attack against it.

    Parameters
    ----------
    channel : str
        A channel entry of the config (``"shared"`` or ``"independent"`` for the
        paper's).
    protocol : str
        ``"udp"`` or ``"tcp"``.
    monitor : str
        Monitor family (:data:`MONITOR_FAMILIES`).
    parameter : float
        Its parameter (burn-in, window, lambda, kappa).
    false_alarm : float
        Target ``P(alarm by step steps) <= false_alarm`` at the nominal means.
    steps : int, optional
        Run length ``T`` (default 50).
    budget : float, optional
        The attacker's alarm budget ``P(alarm by T) <= budget``; ``None``: the engine's
        default (:func:`dosctl.attacks.budgeted.budgeted_attack`), this monitor's detection
        probability of the paper's boundary IID attack (attacks compared at equal risk).
    families : str, optional
        Attack families searched, comma-separated (default all of :data:`ATTACK_FAMILIES`).
    scaled : bool, optional
        Per-channel thresholds proportional to the delivery's standard deviation.
    system : str, optional
        Path of a config file (default: the embedded paper system).
    seed : int, optional
        Seed of every Monte Carlo part (given by :func:`dosctl.sweep`).

    Returns
    -------
    dict
        ``label``, ``threshold``, ``false_alarm_achieved`` (its Monte Carlo interval
        ``false_alarm_ci_low``/``_high``), ``calibration`` (``"exact"`` or
        ``"monte_carlo"``); the worst schedule of delivery means found (over the
        requested families of :data:`MEANS_FAMILIES`): ``nominal_cost``, ``expected_cost``,
        ``cost_increase``, ``relative_increase``, ``attack_alarm_probability``,
        ``alarm_method``, ``attack_budget``, ``worst_family``, ``status`` (``"certified"``
        or ``"local"``), ``upper_increase`` (a bound on the worst schedule of means, over
        ``nominal_cost``: NaN when a family has none) and ``gap``; ``searched`` (the
        families), ``not_optimised`` (the searched families whose search could not run on
        this monitor: ``"schedule"`` for a Monte Carlo monitor, whose worst case is then a
        weaker lower bound); per family ``increase_<family>``, ``status_<family>``,
        ``upper_<family>`` (its bound over ``nominal_cost``) and ``before_alarm_<family>``
        (the expected cost accrued before the first alarm under that family's attack,
        :func:`dosctl.cost_before_alarm`; NaN without an automaton), the ``"mixed"``
        family being the randomised attack; the paper's boundary IID attack (the optimal IID
        attack in the region ``C(M, L)``, Theorems 1-2): ``boundary_alpha`` and
        ``boundary_caught`` (its alarm probability by ``T`` under this monitor) with
        ``boundary_caught_method``.
    """
    from ..attacks.budgeted import budgeted_attack

    cfg = study_system(None if system is None else str(system))
    if channel not in cfg.designs:
        raise InputError(f"channel must be one of {cfg.channels}; found {channel!r}")
    proto = as_protocol(protocol)
    beta = as_probability("false_alarm", false_alarm)
    T = as_int("steps", steps, minimum=1)
    if budget is not None and not (isinstance(budget, float) and math.isnan(budget)):
        budget = as_probability("budget", budget)
    else:
        budget = None
    names = _families(families)
    scaled = as_bool("scaled", scaled)
    design, region = cfg.designs[channel], cfg.region(channel)
    rng = as_rng("seed", seed)
    cal_seed, attack_seed, catch_seed = (int(s) for s in rng.integers(0, 2**63 - 1, size=3))

    def member(h: float) -> DeliveryMonitor:
        return make_monitor(region, monitor, parameter, h, bool(scaled))

    chain = cfg.chain(channel)
    if chain is not None:
        return _chain_point(design, proto, region, member, monitor, parameter, bool(scaled),
                            beta, T, budget, chain, cal_seed, catch_seed)
    cal = calibrate(member, beta, T, seed=cal_seed)
    res = budgeted_attack(
        design, proto, cal.monitor, steps=T, budget=budget, region=region, families=names,
        seed=attack_seed, before_alarm=True,
    )
    fams = res.families.set_index("family", drop=False)
    means = [f for f in names if f in MEANS_FAMILIES] or list(names)
    worst = fams.loc[means].sort_values("expected_cost", kind="stable").iloc[-1]
    nominal = float(res.nominal_cost)
    bounds = fams.loc[means, "upper_bound"].astype(float)
    upper = float(max(bounds.max(), worst["expected_cost"])) if bounds.notna().all() else math.nan
    certified = bool(fams.loc[means, "certified"].all()
                     and upper - float(worst["expected_cost"]) <= 1e-4 * abs(nominal))
    boundary = iid_attack(design, proto, design.plant.x_mean, region)
    alpha = np.atleast_1d(np.asarray(boundary.delivery, dtype=float))
    caught = cal.monitor.alarm_probability(
        alpha if not region.shared else float(alpha[0]), T, seed=catch_seed
    )
    row: dict[str, Any] = {
        "label": monitor_label(monitor, parameter, bool(scaled)),
        "threshold": cal.threshold,
        "false_alarm_achieved": cal.achieved,
        "false_alarm_ci_low": cal.ci_low,
        "false_alarm_ci_high": cal.ci_high,
        "calibration": cal.method,
        "nominal_cost": nominal,
        "expected_cost": float(worst["expected_cost"]),
        "cost_increase": float(worst["cost_increase"]),
        "relative_increase": relative_gain(float(worst["cost_increase"]), nominal),
        "upper_increase": upper - nominal,
        "gap": upper - float(worst["expected_cost"]),
        "attack_alarm_probability": float(worst["alarm_probability"]),
        "alarm_method": str(worst["alarm_method"]),
        "attack_budget": float(res.budget),
        "budget_source": str(res.budget_source),
        "worst_family": str(worst["family"]),
        "status": "certified" if certified else "local",
        "searched": ",".join(names),
    }
    row["not_optimised"] = ",".join(
        str(f) for f, ok in zip(fams["family"], fams["optimised"], strict=True) if not ok
    )
    for _, r in fams.iterrows():
        name = str(r["family"])
        row[f"increase_{name}"] = float(r["cost_increase"])
        row[f"status_{name}"] = "certified" if bool(r["certified"]) else "local"
        row[f"upper_{name}"] = float(r["upper_bound"]) - nominal
        row[f"before_alarm_{name}"] = float(r["cost_before_alarm"])
    row["boundary_alpha"] = ",".join(f"{a:.6g}" for a in alpha)
    row["boundary_caught"] = float(caught.values[-1])
    row["boundary_caught_method"] = caught.method
    return row


def _chain_point(design: Any, proto: Any, region: DetectionRegion, member: Any, monitor: str,
                 parameter: float, scaled: bool, beta: float, T: int, budget: float | None,
                 chain: Any, cal_seed: int, catch_seed: int) -> dict[str, Any]:
    """A point on a Gilbert-Elliott entry: calibrations, then the worst Markov attack (notes).

    ``iid_threshold`` is the threshold calibrated under IID deliveries of the chain's mean and
    ``iid_false_alarm_on_chain`` that monitor's false-alarm probability by ``T`` on the chain
    (exact where the monitor's programme takes the chain's state, else Monte Carlo seeded by
    the point).  The attack columns are those of the family :data:`CHAIN_FAMILY`; the paper's
    boundary IID attack and the cost before the first alarm, which assume IID deliveries, are
    NaN.
    """
    from ..attacks.markov import markov_attack

    cal = calibrate(member, beta, T, seed=cal_seed, chain=chain)
    iid = calibrate(member, beta, T, seed=cal_seed)
    on_chain = iid.monitor.alarm_probability(chain, T, seed=catch_seed)
    res = markov_attack(design, proto, steps=T, monitor=cal.monitor, probability=budget,
                        region=region if budget is None else None,
                        max_nodes=CHAIN_MAX_NODES)
    nominal, cost = float(res.nominal_cost), float(res.expected_cost)
    upper = max(float(res.upper_bound), cost)
    status = "certified" if res.certified else "local"
    nan = math.nan
    return {
        "label": monitor_label(monitor, parameter, scaled),
        "threshold": cal.threshold,
        "false_alarm_achieved": cal.achieved,
        "false_alarm_ci_low": cal.ci_low,
        "false_alarm_ci_high": cal.ci_high,
        "calibration": cal.method,
        "iid_threshold": iid.threshold,
        "iid_false_alarm_on_chain": float(on_chain.values[-1]),
        "iid_false_alarm_method": on_chain.method,
        "nominal_cost": nominal, "expected_cost": cost,
        "cost_increase": float(res.cost_increase),
        "relative_increase": relative_gain(float(res.cost_increase), nominal),
        "upper_increase": upper - nominal, "gap": upper - cost,
        "attack_alarm_probability": float(res.alarm_probability), "alarm_method": "exact",
        "attack_budget": float(res.alarm_budget), "budget_source": str(res.budget_source),
        "worst_family": CHAIN_FAMILY,
        "status": status,
        "searched": CHAIN_FAMILY,
        "not_optimised": "",
        f"increase_{CHAIN_FAMILY}": float(res.cost_increase),
        f"status_{CHAIN_FAMILY}": status,
        f"upper_{CHAIN_FAMILY}": upper - nominal,
        f"before_alarm_{CHAIN_FAMILY}": nan,
        "attack_good_to_bad": ",".join(f"{v:.6g}" for v in res.good_to_bad),
        "attack_bad_to_good": ",".join(f"{v:.6g}" for v in res.bad_to_good),
        "attack_delivery": ",".join(f"{v:.6g}" for v in np.atleast_1d(res.delivery)),
        "boundary_alpha": "", "boundary_caught": nan, "boundary_caught_method": "",
    }


def chain_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The rows of Gilbert-Elliott entries (those with ``iid_threshold``), without errors."""
    d = ok_rows(df)
    if "iid_threshold" not in d:
        return d.iloc[0:0]
    return d[d["iid_threshold"].notna()]


def _attacked(df: pd.DataFrame) -> pd.DataFrame:
    """Rows without an error whose worst attack was searched."""
    d = ok_rows(df)
    return d if "cost_increase" not in d else d[d["cost_increase"].notna()]


def check_defender_grid(points: Sequence[dict[str, Any]]) -> None:
    """Build every region, monitor and attack problem of ``points`` before any point runs.

    What :func:`defender_point` builds before its heavy steps (the calibration, the attack
    search): the channel's region, the monitor member (the threshold-0 template
    :func:`dosctl.monitors.calibrate` starts from), the alarm-budget attack problem and the
    boundary IID attack's region problem (:class:`~dosctl.attacks.problem.AttackProblem`
    checks each at construction).  A grid that cannot run fails in seconds
    (:func:`dosctl.infra.preflight.check_channels`).

    Parameters
    ----------
    points : sequence of dict
        Points of :func:`defender_grid`.

    Raises
    ------
    ConfigError
        Naming the channel entry (``channels.NAME``) and the member that cannot run.
    """
    from ..attacks.problem import AlarmBudget, AttackProblem, RegionConstraint
    from ..infra.preflight import check_channels

    systems = list(dict.fromkeys(p.get("system") for p in points))
    for system in systems:
        mine = [p for p in points if p.get("system") == system]
        cfg = study_system(None if system is None else str(system))

        def build(channel: str, design: Any, region: DetectionRegion,
                  mine: list[dict[str, Any]] = mine) -> None:
            for p in (q for q in mine if q["channel"] == channel):
                label = monitor_label(p["monitor"], p["parameter"], bool(p["scaled"]))
                try:
                    mon = make_monitor(region, p["monitor"], p["parameter"], 0.0,
                                       bool(p["scaled"]))
                    chain = design.plant.channel.burst
                    budget = p.get("budget")
                    budget = None if budget is None or budget != budget else float(budget)
                    AttackProblem(design, p["protocol"], None,
                                  AlarmBudget(mon, budget, int(p["steps"])))
                    if chain is not None:  # the Markov attack: no boundary IID attack
                        mon.alarm_probability(chain, 1, realizations=1)
                        continue
                    AttackProblem(design, p["protocol"], design.plant.x_mean,
                                  RegionConstraint(region))
                except DosctlError as exc:
                    raise InputError(f"{label} under {p['protocol']}: {exc}") from exc

        chans = list(dict.fromkeys(str(p["channel"]) for p in mine))
        check_channels(cfg, "dosctl defend", build, channels=chans)


def defender_grid(
    channels: Sequence[str] | None = None,
    protocols: Sequence[str] = ("udp", "tcp"),
    monitors: Sequence[tuple[str, float]] = ALL_MONITORS,
    false_alarms: Sequence[float] = (0.01,),
    steps: int = 50,
    budget: float | None = DEFAULT_BUDGET,
    families: Sequence[str] = ATTACK_FAMILIES,
    system: str | Path | None = None,
    scaled: bool = True,
) -> list[dict[str, Any]]:
    """Points of :func:`defender_point`: channels x protocols x monitors x false-alarm rates.

    Parameters
    ----------
    channels : sequence of str, optional
        Channel configurations (default: every channel of the system).
    protocols : sequence of str, optional
        Protocols (default both).
    monitors : sequence of (family, parameter), optional
        Monitor members (default :data:`ALL_MONITORS`).
    false_alarms : sequence of float, optional
        Common false-alarm rates (default ``(0.01,)``).
    steps : int, optional
        Run length ``T`` (default 50).
    budget : float or None, optional
        Attacker's alarm budget (default :data:`DEFAULT_BUDGET`; ``None``: the engine's
        default, which depends on the monitor).
    families : sequence of str, optional
        Attack families searched (default :data:`ATTACK_FAMILIES`).
    system : path, optional
        System file (default: the embedded paper system).
    scaled : bool, optional
        Add the scaled member of the running mean with burn-in 10 on channel entries
        with more than one channel (default ``True``).

    Returns
    -------
    list of dict
        The points, monitors varying fastest.

    Raises
    ------
    InputError
        For an unknown channel, protocol, monitor family or an empty axis.
    """
    sys_arg = None if system is None else str(system)
    cfg = study_system(sys_arg)
    chans = list(cfg.channels if channels is None else channels)
    for ch in chans:
        if ch not in cfg.designs:
            raise InputError(f"channels must be among {cfg.channels}; found {ch!r}")
    protos = [as_protocol(p).value for p in protocols]
    mons = [(_family(f), as_float("monitor parameter", p)) for f, p in monitors]
    rates = [as_probability("false_alarm", b) for b in false_alarms]
    fams = ",".join(_families(tuple(families)))
    T = as_int("steps", steps, minimum=1)
    if not (chans and protos and mons and rates):
        raise InputError("defender_grid needs at least one channel, protocol, monitor and rate")
    points = []
    for ch in chans:
        members = [(f, p, False) for f, p in mons]
        if scaled and not cfg.region(ch).shared and ("running_mean", 10.0) in mons:
            members.append(("running_mean", 10.0, True))
        for proto in protos:
            for rate in rates:
                for fam, par, sc in members:
                    points.append({
                        "channel": ch, "protocol": proto, "monitor": fam, "parameter": par,
                        "scaled": sc, "false_alarm": rate, "steps": T, "budget": budget,
                        "families": fams, "system": sys_arg,
                    })
    return points


_KEYS = ["channel", "protocol", "false_alarm"]


def frontier_table(df: pd.DataFrame) -> pd.DataFrame:
    """The frontier: per channel, protocol, rate and monitor family, its best member.

    Parameters
    ----------
    df : pandas.DataFrame
        A table of :data:`defender_study`.

    Returns
    -------
    pandas.DataFrame
        One row per ``(channel, protocol, false_alarm, monitor)``: ``label`` of the member with
        the smallest worst-case ``cost_increase``, its ``false_alarm_achieved``,
        ``cost_increase``, ``relative_increase``, ``worst_family``, ``status``,
        ``boundary_caught`` and (when the table has it) ``not_optimised``; groups in grid order,
        by ``cost_increase`` within each group.
    """
    d = _attacked(df)
    if d.empty:
        raise InputError("frontier_table needs at least one row without an error whose attack "
                         "was searched")
    cols = ["label", "false_alarm_achieved", "calibration", "cost_increase",
            "relative_increase", "worst_family", "status", "boundary_caught"]
    if "not_optimised" in d.columns:
        cols.append("not_optimised")
    d = d.assign(_group=d.groupby(_KEYS, sort=False).ngroup())  # groups in grid order
    best = (
        d.sort_values(["cost_increase", "boundary_caught"], ascending=[True, False],
                      kind="stable")
        .groupby([*_KEYS, "monitor"], sort=False, as_index=False)
        .first()
    )
    out = best.sort_values(["_group", "cost_increase"], kind="stable")
    return out[[*_KEYS, "monitor", *cols]].reset_index(drop=True)


def recommend_monitor(df: pd.DataFrame) -> pd.DataFrame:
    """The monitor minimising the worst attack, per channel, protocol and false-alarm rate.

    Parameters
    ----------
    df : pandas.DataFrame
        A table of :data:`defender_study`.

    Returns
    -------
    pandas.DataFrame
        One row per ``(channel, protocol, false_alarm)``: ``recommended`` (its label: the
        least worst schedule of means found), ``cost_increase`` (that worst case, a lower
        bound), ``upper_increase`` (its bound), ``certified`` (``True`` only when that bound
        is below the worst case found against every other monitor compared: then no schedule
        of means can reverse the ranking), ``overlap`` (the monitors whose worst case found
        is within the recommended one's bound, which the recommendation does not beat for
        certain); the same against the randomised attack (family ``"mixed"``, NaN/empty
        without it): ``recommended_mixed``, ``mixed_increase``, ``mixed_certified``,
        ``mixed_overlap``; under the operator's other objective, the cost accrued before the
        first alarm (the largest over the families of means of ``before_alarm_<family>``,
        each family's worst attack for the whole run): ``recommended_before_alarm`` and its
        ``before_alarm_cost``; ``status``, ``paper_increase`` (worst case under
        the paper's running mean with burn-in 10 recalibrated to the same rate, NaN if not in
        the grid), ``margin`` (``paper_increase - cost_increase``), ``margin_relative``
        (``margin / paper_increase``), ``nominal_cost`` and ``not_compared``: the monitors left
        out because some searched attack family could not run on them (``not_optimised``,
        e.g. the free schedule against the Monte Carlo EWMA), whose smaller worst case found
        would compare a weaker attack search; they are only recommended when no monitor of the
        group had every family searched.
    """
    d = _attacked(df)
    if d.empty:
        raise InputError("recommend_monitor needs at least one row without an error whose "
                         "attack was searched")
    rows = []
    fam, par, _ = PAPER_MONITOR
    for key, g in d.groupby(_KEYS, sort=False):  # grid order
        full = _fully_searched(g)
        pool = g[full] if full.any() else g
        # ties (equal worst cases) go to the monitor that catches the paper's attack more often
        best = pool.sort_values(
            ["cost_increase", "boundary_caught"], ascending=[True, False], kind="stable"
        ).iloc[0]
        left_out = g[~full] if full.any() else g.iloc[0:0]
        ref = g[(g["monitor"] == fam) & (g["parameter"] == par) & (~g["scaled"].astype(bool))]
        paper = float(ref["cost_increase"].iloc[0]) if len(ref) else math.nan
        margin = paper - float(best["cost_increase"])
        others = pool[pool.index != best.name]
        upper = float(best.get("upper_increase", math.nan))
        overlap = _overlap(others, "cost_increase", upper)
        mixed = _mixed_choice(pool)
        before = [c for c in (f"before_alarm_{f}" for f in MEANS_FAMILIES) if c in pool.columns]
        react = pool[before].max(axis=1) if before else pd.Series(math.nan, index=pool.index)
        quick = pool.loc[[react.idxmin()]].iloc[0] if react.notna().any() else None
        rows.append({
            **dict(zip(_KEYS, key, strict=True)),
            "recommended": best["label"],
            "cost_increase": float(best["cost_increase"]),
            "upper_increase": upper,
            "certified": bool(math.isfinite(upper) and overlap.empty),
            "overlap": ",".join(str(lab) for lab in overlap["label"]),
            **mixed,
            "recommended_before_alarm": "" if quick is None else quick["label"],
            "before_alarm_cost": math.nan if quick is None else float(react.min()),
            "status": best["status"],
            "paper_increase": paper,
            "margin": margin,
            "margin_relative": margin / paper if paper and not math.isnan(paper) else math.nan,
            "nominal_cost": float(best["nominal_cost"]),
            "not_compared": ",".join(str(lab) for lab in left_out["label"]),
        })
    return pd.DataFrame(rows)


def _overlap(others: pd.DataFrame, found: str, upper: float) -> pd.DataFrame:
    """The others whose worst case ``found`` is within the bound ``upper`` (all without one).

    Those are the monitors the recommendation does not beat for certain.
    """
    return others[others[found] <= upper] if math.isfinite(upper) else others


def _mixed_choice(pool: pd.DataFrame) -> dict[str, Any]:
    """The monitor minimising the randomised attack (NaN columns without that family).

    Certified when its bound is below the value found against every other monitor.
    """
    if "increase_mixed" not in pool.columns or pool["increase_mixed"].isna().all():
        return {"recommended_mixed": "", "mixed_increase": math.nan,
                "mixed_certified": False, "mixed_overlap": ""}
    p = pool[pool["increase_mixed"].notna()]
    best = p.sort_values("increase_mixed", kind="stable").iloc[0]
    upper = float(best["upper_mixed"])
    overlap = _overlap(p[p.index != best.name], "increase_mixed", upper)
    return {"recommended_mixed": best["label"], "mixed_increase": float(best["increase_mixed"]),
            "mixed_certified": bool(overlap.empty and len(p) == len(pool)),
            "mixed_overlap": ",".join(str(lab) for lab in overlap["label"])}


def defence_game_table(df: pd.DataFrame, *, max_nodes: int = 100_000) -> pd.DataFrame:
    """The randomised defence per channel, protocol and rate (:func:`dosctl.randomised_defence`).

    The operator draws one of the group's monitors at random (each calibrated to the same
    false-alarm rate, rebuilt from the row's ``threshold``); the attacker randomises between
    deterministic schedules, knowing the mixture, not the draw, within the same alarm budget.
    Monitors without an automaton (a Monte Carlo EWMA, a long window) are left out, and so are
    Gilbert-Elliott entries (their attacker sets the chain, not a schedule of deliveries).

    Parameters
    ----------
    df : pandas.DataFrame
        A table of :data:`defender_study`.
    max_nodes : int, optional
        Node limit of each search over deterministic schedules (default 100000).

    Returns
    -------
    pandas.DataFrame
        One row per ``(channel, protocol, false_alarm)`` with two monitors or more:
        ``mixture`` (``label: probability`` of the members played), ``value`` and
        ``upper_bound`` (the game's value over the nominal cost, from the attacker's side and
        the operator's), ``certified``, ``best_pure`` and ``best_pure_increase`` (the best
        monitor played alone against the same attacker), ``gain`` (``best_pure_increase -
        upper_bound``: what randomising the monitor saves for certain; negative when the
        searches could not show a saving), ``response`` (the attacker's best response:
        ``weight x cost increase [monitors it alarms]``), ``searches``, ``left_out``.
    """
    from ..attacks.budget.game import randomised_defence
    from ..monitors.automaton import channel_automaton

    d = _attacked(df)
    d = d.drop(chain_rows(d).index)  # the attacker sets the chain there, not schedules
    rows = []
    for key, g in d.groupby(_KEYS, sort=False):
        g = g[_fully_searched(g)]
        first = g.iloc[0]
        cfg = study_system(None if _blank(first["system"]) else str(first["system"]))
        design, region = cfg.designs[str(first["channel"])], cfg.region(str(first["channel"]))
        T = int(first["steps"])
        mons, labels, left = [], [], []
        for _, r in g.iterrows():
            mon = make_monitor(region, str(r["monitor"]), float(r["parameter"]),
                               float(r["threshold"]), bool(r["scaled"]))
            if all(channel_automaton(mon, i, T) is not None for i in range(mon.dim)):
                mons.append(mon)
                labels.append(str(r["label"]))
            else:
                left.append(str(r["label"]))
        if len(mons) < 2:
            continue
        game = randomised_defence(design, str(first["protocol"]), mons, steps=T,
                                  budget=float(first["attack_budget"]), labels=labels,
                                  max_nodes=max_nodes)
        best = game.pure.sort_values("upper_bound", kind="stable").iloc[0]
        rows.append({
            **dict(zip(_KEYS, key, strict=True)),
            "mixture": ", ".join(f"{lab}: {p:.3f}" for lab, p in
                                 zip(game.labels, game.mixture, strict=True) if p > 5e-4),
            "value": game.value,
            "upper_bound": game.upper_bound,
            "certified": game.certified,
            "best_pure": game.best_pure,
            "best_pure_increase": float(best["upper_bound"]),
            "gain": float(best["upper_bound"]) - game.upper_bound,
            "response": "; ".join(
                f"{r['weight']:.3f} x {r['cost_increase']:.4g}"
                + (f" [{r['alarms']}]" if r["alarms"] else " [silent]")
                for _, r in game.response.iterrows()),
            "searches": len(game.searches),
            "left_out": ",".join(left),
        })
    return pd.DataFrame(rows)


def _blank(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v)) or v == ""


def _fully_searched(g: pd.DataFrame) -> pd.Series:
    """Rows whose every searched attack family ran (tables without the column: all)."""
    if "not_optimised" not in g.columns:
        return pd.Series(True, index=g.index)
    # a CSV round trip reads a column of empty strings as NaN
    return ~g["not_optimised"].map(lambda v: isinstance(v, str) and v != "").astype(bool)


def frontier_summary(df: pd.DataFrame) -> pd.DataFrame:
    """One wide row per channel, protocol and rate: each family's best worst case, the winner.

    Parameters
    ----------
    df : pandas.DataFrame
        A table of :data:`defender_study`.

    Returns
    -------
    pandas.DataFrame
        Columns ``channel``, ``protocol``, ``false_alarm``, one column per monitor family
        present (the smallest worst-case cost increase among its members), ``paper
        (burn-in 10)`` (the paper's running mean recalibrated), ``recommended``, ``margin``
        and ``margin_relative`` (of :func:`recommend_monitor`) and ``status`` (``"certified"``
        only if every row of the group is).
    """
    front = frontier_table(df)
    wide = front.pivot_table(index=_KEYS, columns="monitor", values="cost_increase",
                             aggfunc="min", sort=False)
    wide = wide[[f for f in MONITOR_FAMILIES if f in wide.columns]]
    wide.columns = [str(c) for c in wide.columns]
    rec = recommend_monitor(df).set_index(_KEYS)
    d = _attacked(df)
    certified = d.groupby(_KEYS)["status"].agg(lambda s: "certified" if (s == "certified").all()
                                              else "local")
    out = wide.join(rec[["paper_increase", "recommended", "margin", "margin_relative"]])
    out = out.rename(columns={"paper_increase": "paper (burn-in 10)"})
    out["status"] = certified
    return out.reset_index()


_STYLES = (  # greyscale-distinguishable: line style and marker per family
    ("-", "o", "#1b4f9c"),
    ("--", "s", "#c8102e"),
    (":", "^", "#2a9d3f"),
    ("-.", "D", "#7b3294"),
    ((0, (5, 1, 1, 1)), "v", "#e08214"),
)


def plot_frontier(df: pd.DataFrame, *, title: str | None = None) -> Figure:
    """The frontier figure: worst-attack cost increase against the false-alarm probability.

    One panel per (channel, protocol), one curve per monitor family (its best member at each
    rate, :func:`frontier_table`); the x axis is the achieved false-alarm probability.
    matplotlib is imported here, not with the module.

    Parameters
    ----------
    df : pandas.DataFrame
        A table of :data:`defender_study`.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib.pyplot as plt

    front = frontier_table(df)
    panels = list(front.groupby(["channel", "protocol"], sort=False))
    ncol = min(2, len(panels))
    nrow = math.ceil(len(panels) / ncol)
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(5.2 * ncol, 3.6 * nrow), layout="constrained", squeeze=False
    )
    families = list(MONITOR_FAMILIES)
    for ax, ((ch, proto), g) in zip(axes.ravel(), panels, strict=False):
        for i, fam in enumerate(families):
            s = g[g["monitor"] == fam].sort_values("false_alarm_achieved")
            if s.empty:
                continue
            ls, mk, col = _STYLES[i % len(_STYLES)]
            ax.plot(s["false_alarm_achieved"], s["cost_increase"], linestyle=ls, marker=mk,
                    color=col, markerfacecolor="white", markersize=6, linewidth=1.8, label=fam)
        ax.set_title(f"{ch} channel, {as_protocol(str(proto))}", fontsize=10)
        ax.set_xlabel("false-alarm probability by step T")
        ax.set_ylabel("worst attack's cost increase")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    return fig


def _summary(df: pd.DataFrame) -> pd.DataFrame:
    return recommend_monitor(df)


#: Study (e): :func:`defender_point` over :func:`defender_grid` (default: the paper system,
#: both channels and protocols, 12-13 monitors at false alarm 0.01 by step 50), summarised by
#: :func:`recommend_monitor`.
defender_study = Study("defender", defender_point, defender_grid, _summary)
