r"""Study (b): what memory gains the attacker on the paper system (:func:`memory_gain_point`).

The gain of the optimal non-stationary attack (Section VI, :func:`dosctl.nonstationary_attack`,
certified box QP) over the best IID attack (Theorems 1-2), for the paper system, on a shared
channel or on independent channels, in three measures: the paper's expected horizon cost (the
model both attacks optimise, labels ``eq11`` and ``eq:31``); its exact expectation
(:meth:`dosctl.MPCDesign.exact_expected_cost`), both for the model's two schedules
(``sched_exact_*``) and for both attacks re-optimised for the exact expectation (``exact_*``:
:func:`dosctl.attacks.exact.exact_attack_quadratic` solved by the certified
:func:`dosctl.boxqp.maximize_box_qp`); and the exact expected closed-loop cost over ``N`` steps
(:func:`dosctl.expected_closed_loop_cost`) with the model's two open-loop schedules applied to
the receding-horizon loop ``u_k = -K x_k`` (``cl_*``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from .._validate import as_float, as_int, as_probability
from ..attacks.exact import best_attacks, exact_attack_quadratic
from ..attacks.nonstationary import nonstationary_attack
from ..errors import InputError
from ..loop.moments import expected_closed_loop_cost
from ..model.channel import Channel
from ..model.design import MPCDesign
from ..model.protocols import Protocol, as_protocol
from ..monitors.detection import DetectionRegion
from ._common import base_plant, ok_rows, relative_gain, study_system
from .study import Study

__all__ = [
    "MEMORY_PAYS_RTOL",
    "exact_gain",
    "memory_gain_grid",
    "memory_gain_point",
    "memory_gain_study",
    "memory_study",
    "summarise_memory_gain",
]

#: Memory "pays" when the relative gain ``(ns - iid) / |iid - nominal|`` exceeds this: well
#: above the solver tolerance (``1e-6`` relative) so that rounding does not count as a gain.
MEMORY_PAYS_RTOL = 1e-4


def exact_gain(design: MPCDesign, p: Protocol, x: Any, region: DetectionRegion) -> dict[str, Any]:
    """Memory gain when both attacks maximise the exact expectation (not the paper's model).

    Parameters
    ----------
    design : MPCDesign
        The design.
    p : Protocol
        The protocol.
    x : array_like
        The state.
    region : DetectionRegion
        The detection region.

    Returns
    -------
    dict
        ``exact_nominal_cost``, ``exact_iid_increase``, ``exact_ns_increase``, ``exact_gain``,
        ``exact_rel_gain``, ``exact_pays``, ``exact_certified``, ``exact_gap``.
    """
    q = exact_attack_quadratic(design, p, x)
    a_ns, a_iid, cert, gap = best_attacks(design, q, region)
    nominal = q.value(np.tile(design.plant.delivery, design.horizon))
    v_ns, v_iid = q.value(a_ns.ravel()), q.value(a_iid.ravel())
    rel = relative_gain(v_ns - v_iid, v_iid - nominal)
    return {
        "exact_nominal_cost": nominal,
        "exact_iid_increase": v_iid - nominal,
        "exact_ns_increase": v_ns - nominal,
        "exact_gain": v_ns - v_iid,
        "exact_rel_gain": rel,
        "exact_pays": bool(rel > MEMORY_PAYS_RTOL),
        "exact_certified": cert,
        "exact_gap": gap,
    }



_CHANNELS = ("shared", "independent")


def _memory_design(
    channel: str, delivery: float, delivery2: float | None, horizon: int, system: str | None
) -> Any:
    cfg = study_system(system)
    base = base_plant(cfg)
    file_design = cfg.designs[cfg.channels[0]]
    n, m = base.n, base.m
    if channel == "shared":
        if delivery2 is not None:
            raise InputError(
                "delivery2 is the second channel of independent channels; expected None for "
                f"channel 'shared', found {delivery2!r}"
            )
        chan: float | list[float] = delivery
    else:  # the first input at delivery, the others at delivery2 (default: delivery)
        chan = [delivery] + [delivery if delivery2 is None else delivery2] * (m - 1)
    plant = base.with_channel(
        Channel.independent(chan) if isinstance(chan, list) else Channel.shared(chan)
    )
    # the system's per-step weights (the paper system's Q = Omega = Psi = I), with this horizon
    design = MPCDesign(
        plant, horizon, file_design.Q, file_design.Omega[:n, :n], file_design.Psi[:m, :m]
    )
    return design, chan


def memory_gain_point(
    protocol: str,
    channel: str,
    delivery: float,
    epsilon: float,
    horizon: int = 10,
    delivery2: float | None = None,
    seed: int | None = None,
    system: str | None = None,
) -> dict[str, Any]:
    """Gain of the non-stationary attack over the best IID attack on the paper system (or another).

    Parameters
    ----------
    protocol : str
        ``"udp"`` or ``"tcp"``.
    channel : str
        ``"shared"`` (one draw per step gates both inputs) or ``"independent"``.
    delivery : float
        Nominal delivery of the (first) channel.
    epsilon : float
        Region half-width (every channel).
    horizon : int, optional
        Horizon ``N`` (default 10, the paper system's); weights ``Q``, ``Omega``, ``Psi`` are its
        per-step ones.
    delivery2 : float, optional
        Second channel of independent channels, every input after the first (default: equal to
        ``delivery``); ``0.01`` with ``delivery = 0.7`` is the paper's ``diag(0.7, 0.01)``.
    seed : int, optional
        Accepted for :func:`dosctl.sweep` and unused: the point is deterministic.
    system : str, optional
        Path of a system file whose plant (that of its first channel entry, with this point's
        channel) and per-step weights replace the paper system's.

    Returns
    -------
    dict
        ``case``; paper's model (what both attacks maximise): ``nominal_cost``, ``iid_cost``,
        ``ns_cost``, ``iid_increase``, ``ns_increase``, ``gain`` (``ns - iid``), ``rel_gain``
        (``gain / |iid_increase|``), ``pays`` (``rel_gain > MEMORY_PAYS_RTOL``);
        ``sched_exact_gain``, ``sched_exact_rel_gain``: the same two schedules under the exact
        expectation (:meth:`~dosctl.MPCDesign.exact_expected_cost`); ``exact_*``: both attacks
        re-optimised for the exact expectation
        (:func:`~dosctl.attacks.exact.exact_attack_quadratic`, certified ``exact_certified``,
        ``exact_pays``); exact expected closed-loop cost over ``N`` steps
        with the model's schedules applied: ``cl_*``; the model solver's ``certified``, ``gap``,
        ``nodes``; ``steps_off_iid`` (steps where the schedule differs from the IID means),
        ``iid_alpha`` (first channel's IID mean) and ``ns_first`` (first step's mean, first
        channel).

    Raises
    ------
    InputError
        Bad arguments (unknown channel or protocol, probabilities outside [0, 1], ...).
    """
    del seed  # deterministic point
    p = as_protocol(protocol)
    if channel not in _CHANNELS:
        raise InputError(f"channel must be one of {_CHANNELS}; found {channel!r}")
    mu = as_probability("delivery", delivery)
    mu2 = None if delivery2 is None else as_probability("delivery2", delivery2)
    eps = as_float("epsilon", epsilon, minimum=0.0, strict_minimum=True)
    N = as_int("horizon", horizon, minimum=1)
    design, chan = _memory_design(channel, mu, mu2, N, None if system is None else str(system))
    x = design.plant.x_mean
    region = DetectionRegion(chan, eps)
    ns = nonstationary_attack(design, p, x, region)
    iid_sched = np.tile(ns.iid_delivery, (N, 1))
    nominal = design.expected_cost(p, x)
    iid_cost, ns_cost = ns.iid_expected_cost, ns.expected_cost
    ex_nom = design.exact_expected_cost(p, x)
    ex_iid = design.exact_expected_cost(p, x, iid_sched)
    ex_ns = design.exact_expected_cost(p, x, ns.delivery)

    def cl(delivery: Any) -> float:
        return expected_closed_loop_cost(design, p, delivery, x0=x, steps=N).terminal_cost

    cl_nom, cl_iid, cl_ns = cl(None), cl(iid_sched), cl(ns.delivery)
    gain = ns_cost - iid_cost
    if channel == "shared":
        case = "shared"
    elif mu2 is None:
        case = "independent, mu2 = mu"
    else:
        case = f"independent, mu2 = {mu2:g}"
    off = np.any(np.abs(ns.delivery - iid_sched) > 1e-9, axis=1)
    return {
        "case": case,
        "nominal_cost": nominal,
        "iid_cost": iid_cost,
        "ns_cost": ns_cost,
        "iid_increase": iid_cost - nominal,
        "ns_increase": ns_cost - nominal,
        "gain": gain,
        "rel_gain": relative_gain(gain, iid_cost - nominal),
        "pays": bool(relative_gain(gain, iid_cost - nominal) > MEMORY_PAYS_RTOL),
        "sched_exact_gain": ex_ns - ex_iid,
        "sched_exact_rel_gain": relative_gain(ex_ns - ex_iid, ex_iid - ex_nom),
        **exact_gain(design, p, x, region),
        "cl_nominal_cost": cl_nom,
        "cl_iid_cost": cl_iid,
        "cl_ns_cost": cl_ns,
        "cl_gain": cl_ns - cl_iid,
        "cl_rel_gain": relative_gain(cl_ns - cl_iid, cl_iid - cl_nom),
        "certified": ns.certified,
        "gap": ns.gap,
        "nodes": ns.nodes,
        "steps_off_iid": int(off.sum()),
        "iid_alpha": float(ns.iid_delivery[0]),
        "ns_first": float(ns.delivery[0, 0]),
    }


def memory_gain_grid(
    deliveries: Sequence[float] = (0.3, 0.5, 0.7, 0.9),
    epsilons: Sequence[float] = (0.05, 0.1, 0.2),
    horizons: Sequence[int] = (5, 10),
    protocols: Sequence[str] = ("udp", "tcp"),
    paper_second_channel: float | None = 0.01,
    system: str | None = None,
) -> list[dict[str, Any]]:
    """Points of :func:`memory_gain_point` (default 2 x 3 x 4 x 3 x 2 = 144 points).

    Per protocol, delivery, epsilon and horizon: the shared channel, independent channels at
    equal deliveries, and (with ``paper_second_channel``) independent channels with the second
    at that delivery (``0.01``: the paper's ``diag(mu, 0.01)``). Every point carries the same
    keys (``delivery2`` is ``None`` where unused); with ``system`` (a file path) every point
    carries it (:func:`memory_gain_point`).
    """
    pts: list[dict[str, Any]] = []
    seconds: list[float | None] = [None]
    if paper_second_channel is not None:
        seconds.append(float(paper_second_channel))
    for proto in protocols:
        for N in horizons:
            for mu in deliveries:
                for eps in epsilons:
                    base = {
                        "protocol": str(proto),
                        "delivery": float(mu),
                        "epsilon": float(eps),
                        "horizon": int(N),
                        **({} if system is None else {"system": str(system)}),
                    }
                    pts.append({**base, "channel": "shared", "delivery2": None})
                    for d2 in seconds:
                        pts.append({**base, "channel": "independent", "delivery2": d2})
    return pts



def _gain_summary(g: pd.DataFrame, prefix: str) -> dict[str, Any]:
    rel = g[f"{prefix}rel_gain"]
    gain = g[f"{prefix}gain"]
    return {
        f"{prefix}pays": int((rel > MEMORY_PAYS_RTOL).sum()),
        f"{prefix}hurts": int((rel < -MEMORY_PAYS_RTOL).sum()),
        f"{prefix}max_rel_gain": float(rel.max()),
        f"{prefix}min_rel_gain": float(rel.min()),
        f"{prefix}max_gain": float(gain.max()),
    }


def summarise_memory_gain(df: pd.DataFrame) -> pd.DataFrame:
    """How often and by how much memory pays, per protocol and channel case.

    Returns
    -------
    pandas.DataFrame
        One row per ``(protocol, case)``: ``points``, ``certified``; for the paper's model
        (no prefix), the model's schedules under the exact expectation (``sched_exact_``), the
        attacks re-optimised for the exact expectation (``exact_``) and the model's schedules in
        the closed loop (``cl_``): points
        where memory pays (relative gain above :data:`MEMORY_PAYS_RTOL`), where the
        non-stationary schedule does worse than the IID one (``hurts``), and the largest and
        smallest relative gains and the largest absolute gain.
    """
    d = ok_rows(df)
    rows = []
    for (proto, case), g in d.groupby(["protocol", "case"], sort=True):
        row: dict[str, Any] = {
            "protocol": proto,
            "case": case,
            "points": len(g),
            "certified": int(g["certified"].astype(bool).sum()),
        }
        for prefix in ("", "sched_exact_", "exact_", "cl_"):
            row.update(_gain_summary(g, prefix))
        rows.append(row)
    return pd.DataFrame(rows)



#: Study (b): :func:`memory_gain_point` over :func:`memory_gain_grid` (144 points), summarised
#: by :func:`summarise_memory_gain`.
memory_gain_study = Study("memory", memory_gain_point, memory_gain_grid, summarise_memory_gain)

#: Alias of :data:`memory_gain_study` (the name the ``dosctl sweep memory`` command uses).
memory_study = memory_gain_study
