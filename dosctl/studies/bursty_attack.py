r"""Study: whether an attacker gains more by making losses bursty than by adding losses.

Beyond the paper.  On a design at its nominal mean delivery ``mu`` (the paper's, 0.7 on the
embedded system) and the detection region ``C(mu, eps)`` (label ``eq:region``), four
attackers, each the certified optimum of its family on the exact expected closed-loop cost of
a run of ``steps`` steps (:func:`dosctl.markov_attack`, the chains started stationary):

``"iid"``
    The paper's attacker on the exact closed-loop cost: IID deliveries (``p + r = 1``, the
    family's band ``(0, 0)``), the mean anywhere in the region (typically at its edge).
``"markov at the iid mean"``
    The same mean as the IID attacker, the burstiness chosen: what burstiness adds on top of
    the added losses.
``"markov in the region"``
    Mean and burstiness both chosen.
``"markov at the nominal mean"``
    The nominal mean kept (no added losses at all), only the burstiness chosen.

With ``monitor`` the attackers are also held to the monitor's exact alarm probability
(``P(alarm by steps) <= probability``, :class:`~dosctl.attacks.problem.AlarmBudget`, the mean
still in the region); without it the region alone, which does not see burstiness (the
correlation band's upper end, by default ``1 - 1/steps``, then binds).  The answer to the
study's question is the ratio ``cost_increase`` of ``"markov at the nominal mean"`` over
``"iid"`` (``gain_over_iid``): above 1, burstiness alone is worth more than the losses the
region allows.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from .._validate import as_float, as_int
from ..attacks.markov import MarkovAttack, markov_attack
from ..model.design import MPCDesign, parse_design_protocol
from ..model.gilbert_elliott import GilbertElliott
from ..model.protocols import Protocol
from ..monitors import DeliveryMonitor
from ..monitors.detection import DetectionRegion

__all__ = ["BURSTY_ATTACKERS", "BURSTY_ATTACK_COLUMNS", "bursty_attack_table"]

#: The attackers of :func:`bursty_attack_table`, in row order (after ``"nominal"``).
BURSTY_ATTACKERS = ("iid", "markov at the iid mean", "markov in the region",
                    "markov at the nominal mean")

#: Columns of :func:`bursty_attack_table`, in order.
BURSTY_ATTACK_COLUMNS = (
    "attacker", "mean_delivery", "correlation", "mean_burst_length", "expected_cost",
    "cost_increase", "gain_over_iid", "alarm_probability", "certified", "gap",
)


def _cell(a: Any) -> float | tuple[float, ...]:
    v = np.atleast_1d(np.asarray(a, dtype=float))
    return float(v[0]) if v.size == 1 else tuple(float(x) for x in v)


def bursty_attack_table(
    design: MPCDesign,
    protocol: Protocol | str,
    *,
    epsilon: float = 0.1,
    steps: int = 50,
    correlation: Any = None,
    monitor: DeliveryMonitor | None = None,
    probability: float | None = None,
    tol: float = 1e-4,
    max_nodes: int = 50_000,
    time_limit: float | None = None,
) -> pd.DataFrame:
    r"""The IID attacker against the Markov attackers at the nominal mean (module notes).

    Parameters
    ----------
    design : MPCDesign
        The operator's design (IID or bursty channel; its nominal means are the region's
        centre).
    protocol : Protocol or str
        ``"tcp"`` or ``"udp"``.
    epsilon : float, optional
        Half-width of the detection region (default 0.1, the paper's).
    steps : int, optional
        Run length (default 50, the reproduction's).
    correlation : (float, float), optional
        The Markov attackers' band of ``1 - p - r`` (default ``(-1, 1 - 1/steps)``).
    monitor : DeliveryMonitor, optional
        Hold every attacker also to this monitor's exact alarm budget.
    probability : float, optional
        The budget (with ``monitor``; ``None``: the IID attacker's alarm probability, so that
        the Markov attackers are compared at its risk).
    tol, max_nodes, time_limit : optional
        The searches' tolerance and limits (:func:`dosctl.markov_attack`).

    Returns
    -------
    pandas.DataFrame
        One row ``"nominal"`` then one per attacker of :data:`BURSTY_ATTACKERS`, columns
        :data:`BURSTY_ATTACK_COLUMNS`: the stationary mean (a float, or one per channel),
        the correlation and mean burst length of the chain, its exact cost, the increase over
        nominal, ``gain_over_iid`` (the increase over the IID attacker's), the alarm
        probability (NaN without a monitor), whether the search certified it and its gap.

    Examples
    --------
    >>> from dosctl import load_system
    >>> cfg = load_system()
    >>> tab = bursty_attack_table(cfg.designs["shared"], "udp", steps=10,
    ...                           correlation=(0.0, 0.5))
    >>> bool(tab.loc[4, "expected_cost"] > tab.loc[0, "expected_cost"])
    True
    """
    design, proto = parse_design_protocol(design, protocol)
    steps = as_int("steps", steps, minimum=1)
    eps = as_float("epsilon", epsilon, minimum=0.0)
    region = DetectionRegion.around(design, eps)
    opts: dict[str, Any] = {"steps": steps, "region": region, "monitor": monitor,
                            "tol": tol, "max_nodes": max_nodes, "time_limit": time_limit}
    iid = markov_attack(design, proto, correlation=(0.0, 0.0), probability=probability, **opts)
    if monitor is not None and probability is None:
        probability = iid.alarm_probability
    opts["probability"] = probability
    nominal_mean = design.plant.channel.mean
    results: list[tuple[str, MarkovAttack]] = [
        ("iid", iid),
        ("markov at the iid mean", markov_attack(design, proto, correlation=correlation,
                                                 mean=iid.delivery, **opts)),
        ("markov in the region", markov_attack(design, proto, correlation=correlation,
                                               **opts)),
        ("markov at the nominal mean", markov_attack(design, proto, correlation=correlation,
                                                     mean=nominal_mean, **opts)),
    ]
    channel = design.plant.channel
    nominal_chain = (channel.burst if channel.burst is not None
                     else GilbertElliott.with_mean(np.atleast_1d(nominal_mean)[:channel.dim],
                                                   0.0))
    rows: list[dict[str, Any]] = [{
        "attacker": "nominal", "mean_delivery": _cell(nominal_mean),
        "correlation": _cell(nominal_chain.correlation),
        "mean_burst_length": _cell(nominal_chain.mean_burst_length()),
        "expected_cost": iid.nominal_cost, "cost_increase": 0.0,
        "alarm_probability": np.nan if monitor is None else float(
            monitor.alarm_probability(nominal_chain if channel.burst is not None
                                      else nominal_mean, steps).values[-1]),
        "certified": True, "gap": 0.0,
    }]
    for name, res in results:
        rows.append({
            "attacker": name, "mean_delivery": _cell(res.delivery),
            "correlation": _cell(res.correlation),
            "mean_burst_length": _cell(res.mean_burst_length),
            "expected_cost": res.expected_cost, "cost_increase": res.cost_increase,
            "alarm_probability": res.alarm_probability, "certified": res.certified,
            "gap": res.gap,
        })
    out = pd.DataFrame(rows)
    out["gain_over_iid"] = out["cost_increase"] / iid.cost_increase if iid.cost_increase > 0 \
        else np.nan
    return out[list(BURSTY_ATTACK_COLUMNS)]
