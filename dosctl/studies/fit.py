r"""Study (e): which of the paper's unknown parameters come closest to its twelve terminal costs.

Section VII takes ``N``, ``Q``, ``Omega``, ``Psi``, ``Sigma_W``, ``X_0`` and the run length from
a reference we do not have (``data/paper_test_system.toml`` states our choices; they were not
tuned). This study asks how close *any* setting of a documented family gets to the paper's
twelve terminal costs (:data:`dosctl.paper.reproduce.PAPER_TERMINAL_COSTS`: two channels x two
protocols x nominal / IID / non-stationary), under each reading of the detection constraint.
It never replaces the embedded system: it reports residuals.

The family (one grid point of :func:`fit_point`)
------------------------------------------------
The paper's ``A``, ``B``, channels (``0.7`` shared; ``diag(0.7, 0.01)``) and half-width
``0.1``; ``Q = I``, ``Omega = omega I`` per step, ``Psi = psi I``, horizon ``N``, run length
``T`` (``steps``), ``X_0 = r (cos angle, sin angle)`` (a known state), ``Sigma_W = s I``.

``r`` and ``s`` are not gridded: they are **fitted exactly**. Every attack compared here is a
delivery schedule *fixed in advance* from the direction of ``X_0`` (below), so the exact moment
recursion (:func:`dosctl.expected_closed_loop_cost`) is linear in ``(X_0 X_0', Sigma_W)`` and
each terminal cost is :math:`J_e = r^2 a_e + s\,b_e` with :math:`a_e` (unit ``X_0``, no noise)
and :math:`b_e` (``X_0 = 0``, ``Sigma_W = I``) computed once. The pair minimising the sum of
squared *relative* residuals :math:`\sum_e (J_e / P_e - 1)^2` over :math:`r^2, s \ge 0` is a
two-variable non-negative least-squares problem (:func:`scipy.optimize.nnls`). A common scale
of ``Q`` and ``Psi`` multiplies every cost and is absorbed by ``(r^2, s)``, which is why
``Q = I``.

The attacks (the same measure as ``dosctl reproduce``: the expected cumulative stage cost at the
last step)
-------------------------------------------------------------------------------------------------
* ``nominal``: the plant's nominal means;
* ``iid``: the optimal IID attack at ``X_0`` (:func:`dosctl.attacks.named.iid_delivery`), held
  over the run;
* ``nonstationary``, per-step reading: the receding attacker **on the mean path**
  (:func:`mean_path_schedule`): at step ``k`` the Section VI schedule is solved from the mean
  state :math:`\bar x_k` and its first step applied, :math:`\bar x_{k+1} = (A - B P_k K)\bar
  x_k`. A schedule fixed in advance, so its cost is exact; the Monte Carlo receding attacker
  (which reacts to the noise) stays out of the search loop and :func:`receding_check`
  compares the two at a chosen point (on the paper system they agree within the Monte Carlo
  interval).
* ``nonstationary``, running-mean and horizon-mean readings: the reading's certified open-loop
  optimum at ``X_0`` over the horizon, then the IID mean (:func:`open_loop_schedule`), and
  ``meets_reading`` says whether that schedule meets the reading over the whole run (the
  running mean fails when the horizon ends inside the burn-in). The receding attacker that
  keeps the monitor's history is not used here: each of its decisions is a certified
  polytope QP (slower for the running mean than for the horizon mean), far too slow per point
  on the mean path.

Readings (:data:`FIT_READINGS`): ``"per-step"`` (Section VI as printed), ``"running-mean"``
(the expected running mean in C at every monitored step after ``burn_in``), ``"horizon-mean"``.

Cost: a per-step point is ``4 (T + 2)`` cheap solves and moment runs;
:data:`fit_study` runs :func:`fit_grid` through :func:`dosctl.sweep`.

Over 500 lines for one reason: it is one study, the documented family of parameters, the
point, the grid, the schedules of each reading and the residuals, all of the one fit.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy.optimize import nnls

from .._validate import FloatArray, as_float, as_int
from ..attacks.named import iid_delivery
from ..attacks.nonstationary import nonstationary_attack
from ..errors import InputError
from ..loop.moments import expected_closed_loop_cost
from ..model.design import MPCDesign
from ..model.protocols import Protocol, as_protocol
from ..monitors.detection import DetectionRegion
from ._common import ok_rows, paper_system
from .study import Study

#: Burn-in of the running-mean reading: the monitor's of ``dosctl reproduce`` (its
#: ``DETECTION_BURN_IN``; the studies do not import the paper package).
DETECTION_BURN_IN = 10

__all__ = [
    "DETECTION_BURN_IN",
    "FIT_ATTACKS",
    "FIT_CHANNELS",
    "FIT_READINGS",
    "best_fit",
    "fit_entries",
    "fit_grid",
    "fit_point",
    "fit_residuals",
    "fit_study",
    "fitted_costs",
    "mean_path_schedule",
    "open_loop_schedule",
    "receding_check",
    "summarise_fit",
]

#: Readings of the detection constraint searched.
FIT_READINGS = ("per-step", "running-mean", "horizon-mean")
#: The paper's channel names, protocols and attacks, in the order of the twelve entries.
FIT_CHANNELS = ("shared", "independent")
FIT_PROTOCOLS = ("udp", "tcp")
FIT_ATTACKS = ("nominal", "iid", "nonstationary")


def fit_entries() -> list[tuple[str, str, str]]:
    """The twelve ``(channel, protocol, attack)`` entries of the paper's table, in order."""
    return [(c, p, a) for c in FIT_CHANNELS for p in FIT_PROTOCOLS for a in FIT_ATTACKS]


def _entry(c: str, p: str, a: str) -> str:
    return f"{c}_{p}_{a}"


@functools.lru_cache(maxsize=64)
def _designs(
    horizon: int, psi: float, omega: float, channel: str
) -> tuple[MPCDesign, MPCDesign, DetectionRegion]:
    """(noise-free design, unit-noise design, region) of one channel of the family."""
    cfg = paper_system()
    base = cfg.plants[channel]
    n, m = base.n, base.m
    designs = []
    for noise in (0.0, 1.0):
        plant = type(base)(base.sys, base.channel, noise * np.eye(n))
        designs.append(MPCDesign(plant, horizon, np.eye(n), omega * np.eye(n), psi * np.eye(m)))
    return designs[0], designs[1], cfg.region(channel)


def mean_path_schedule(
    design: MPCDesign,
    protocol: Protocol | str,
    region: DetectionRegion,
    x0: Any,
    steps: int,
) -> FloatArray:
    r"""The per-step receding attacker's schedule on the mean path (fixed in advance from ``x0``).

    At step ``k`` the Section VI schedule (per-step reading) is solved from the mean state
    :math:`\bar x_k` and its first step :math:`p_k` applied; the mean then follows
    :math:`\bar x_{k+1} = (A - B\,\mathrm{diag}(p_k) K)\bar x_k` (the mean recursion of
    :func:`dosctl.expected_closed_loop_cost`).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    region : DetectionRegion
        The detection region.
    x0 : array_like (n,)
        The initial state (only its direction matters: the objective is homogeneous).
    steps : int
        Run length ``T``.

    Returns
    -------
    numpy.ndarray, shape (steps, m)
        The schedule.
    """
    p = as_protocol(protocol)
    steps = as_int("steps", steps, minimum=1)
    plant = design.plant
    A, B = plant.A, plant.B
    K = design.feedback_gain(p)
    x = np.asarray(x0, dtype=float).copy()
    out = np.empty((steps, plant.m))
    for k in range(steps):
        if not np.any(x):
            out[k] = plant.delivery
        else:
            out[k] = nonstationary_attack(design, p, x, region).delivery[0]
        x = A @ x - B @ (out[k][:, None] * K) @ x
    return out


def open_loop_schedule(
    design: MPCDesign,
    protocol: Protocol | str,
    region: DetectionRegion,
    x0: Any,
    steps: int,
    *,
    reading: str,
    burn_in: int = DETECTION_BURN_IN,
) -> tuple[FloatArray, bool]:
    """The reading's open-loop optimum at ``x0`` over the horizon, then the IID mean.

    The certified optimum of :func:`dosctl.nonstationary_attack` under ``reading`` for the
    first ``min(N, steps)`` steps, the best constant schedule inside ``C`` after them. Whether
    the whole schedule satisfies the reading **over the run** is returned beside it: under the
    horizon-mean reading always (the run's mean is a convex combination of two means in
    ``C``), under the running-mean reading when the horizon reaches past the burn-in.

    Returns
    -------
    (numpy.ndarray of shape (steps, m), bool)
        The schedule and whether it meets the reading over the run (``steps`` samples).
    """
    p = as_protocol(protocol)
    if reading not in FIT_READINGS:
        raise InputError(f"reading must be one of {FIT_READINGS}; found {reading!r}")
    b = as_int("burn_in", burn_in, minimum=0) if reading == "running-mean" else 0
    ns = nonstationary_attack(design, p, x0, region, constraint=reading, burn_in=b)
    N = min(design.horizon, steps)
    out = np.tile(ns.iid_delivery, (steps, 1))
    out[:N] = ns.delivery[:N]
    return out, _meets_reading(out, region, reading, b)


def _meets_reading(sched: FloatArray, region: DetectionRegion, reading: str, burn_in: int) -> bool:
    """Whether the expected running means of ``sched`` meet ``reading`` over the whole run."""
    lo, hi = (np.broadcast_to(np.asarray(v, dtype=float), (sched.shape[1],)) for v in
              region.bounds)
    if region.shared:
        lo, hi, sched = lo[:1], hi[:1], sched[:, :1]
    j = np.arange(1, sched.shape[0] + 1)[:, None]
    run = np.cumsum(sched, axis=0) / j
    tol = 1e-9
    if reading == "per-step":
        rows = sched
    elif reading == "horizon-mean":
        rows = run[-1:]
    else:
        rows = run[burn_in:]
    return bool(np.all(rows >= lo - tol) and np.all(rows <= hi + tol))


def _coefficients(
    reading: str, horizon: int, steps: int, psi: float, omega: float, angle: float, burn_in: int
) -> tuple[dict[str, tuple[float, float]], bool]:
    """``entry -> (a_e, b_e)`` and whether every non-stationary schedule meets the reading."""
    u = np.array([math.cos(angle), math.sin(angle)])
    out: dict[str, tuple[float, float]] = {}
    feasible = True
    for c in FIT_CHANNELS:
        d0, d1, region = _designs(horizon, psi, omega, c)
        for pname in FIT_PROTOCOLS:
            p = as_protocol(pname)
            if reading == "per-step":
                ns = mean_path_schedule(d0, p, region, u, steps)
            else:
                ns, ok = open_loop_schedule(d0, p, region, u, steps, reading=reading,
                                            burn_in=burn_in)
                feasible = feasible and ok
            scheds: dict[str, Any] = {
                "nominal": None,
                "iid": iid_delivery(d0, p, region, u),
                "nonstationary": ns,
            }
            for a, sched in scheds.items():
                ca = expected_closed_loop_cost(d0, p, sched, x0=u, steps=steps).terminal_cost
                cb = expected_closed_loop_cost(
                    d1, p, sched, x0=np.zeros(2), steps=steps
                ).terminal_cost
                out[_entry(c, pname, a)] = (float(ca), float(cb))
    return out, feasible


def _nnls_scale(
    coef: dict[str, tuple[float, float]], targets: dict[tuple[str, str, str], float]
) -> tuple[float, float]:
    """``(r^2, s) >= 0`` minimising the sum of squared relative residuals to ``targets``."""
    rows = []
    for c, pn, a in fit_entries():
        t = targets[(c, pn, a)]
        ca, cb = coef[_entry(c, pn, a)]
        rows.append([ca / t, cb / t])
    sol, _ = nnls(np.array(rows), np.ones(len(rows)))
    return float(sol[0]), float(sol[1])


def fit_point(
    reading: str,
    horizon: int,
    steps: int,
    psi: float,
    omega: float,
    angle: float,
    burn_in: int = DETECTION_BURN_IN,
    seed: int | None = None,
) -> dict[str, Any]:
    r"""The twelve terminal costs at one setting of the family, as ``(a_e, b_e)`` pairs.

    Parameters
    ----------
    reading : str
        Reading of the detection constraint (:data:`FIT_READINGS`).
    horizon : int
        MPC horizon ``N``.
    steps : int
        Run length ``T`` (the terminal cost is the expected cumulative stage cost at ``T``).
    psi, omega : float
        ``Psi = psi I``, ``Omega = omega I`` per step (``Q = I``).
    angle : float
        Direction of ``X_0`` in radians.
    burn_in : int, optional
        Burn-in of the running-mean reading (default: the reproduction's monitor, 10).
    seed : int, optional
        Accepted for :func:`dosctl.sweep` and unused: the point is exact.

    Returns
    -------
    dict
        Per entry ``<channel>_<protocol>_<attack>`` (:func:`fit_entries`): ``unit_x0_<entry>``
        (:math:`a_e`, the terminal cost from the unit ``X_0`` without noise) and
        ``unit_noise_<entry>`` (:math:`b_e`, from ``X_0 = 0`` with ``Sigma_W = I``); the cost
        at ``(r, s)`` is :math:`r^2 a_e + s b_e`. :func:`fit_residuals` fits ``(r, s)`` to the
        paper's numbers.

    Raises
    ------
    InputError
        Bad arguments.
    """
    del seed  # exact point
    if reading not in FIT_READINGS:
        raise InputError(f"reading must be one of {FIT_READINGS}; found {reading!r}")
    N = as_int("horizon", horizon, minimum=1)
    T = as_int("steps", steps, minimum=1)
    psi_v = as_float("psi", psi, minimum=0.0, strict_minimum=True)
    omega_v = as_float("omega", omega, minimum=0.0, strict_minimum=True)
    ang = as_float("angle", angle)
    b = as_int("burn_in", burn_in, minimum=0)
    coef, feasible = _coefficients(reading, N, T, psi_v, omega_v, ang, b)
    row: dict[str, Any] = {"meets_reading": feasible}
    for e, (ca, cb) in coef.items():
        row[f"unit_x0_{e}"] = ca
        row[f"unit_noise_{e}"] = cb
    return row


def _check_targets(targets: Any) -> dict[tuple[str, str, str], float]:
    if not isinstance(targets, dict):
        raise InputError(
            "targets must be a dict (channel, protocol, attack) -> cost such as "
            f"dosctl.paper.reproduce.PAPER_TERMINAL_COSTS; found {type(targets).__name__}"
        )
    missing = [k for k in fit_entries() if k not in targets]
    if missing:
        raise InputError(
            f"targets must have the twelve entries of fit_entries(); missing {missing}"
        )
    out = {k: as_float(f"targets[{k!r}]", targets[k]) for k in fit_entries()}
    bad = [k for k, v in out.items() if not v > 0]
    if bad:
        raise InputError(f"targets must be positive costs; found {[(k, out[k]) for k in bad]}")
    return out


def fit_residuals(df: pd.DataFrame, targets: dict[tuple[str, str, str], float]) -> pd.DataFrame:
    r"""Fit ``(|X_0|, Sigma_W)`` at every point of a :data:`fit_study` table to ``targets``.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`fit_point` (rows with an error are dropped).
    targets : dict
        ``(channel, protocol, attack) -> terminal cost``: the paper's
        :data:`dosctl.paper.reproduce.PAPER_TERMINAL_COSTS`.

    Returns
    -------
    pandas.DataFrame
        ``df`` with ``x0_radius`` (``r``), ``noise`` (``s``: ``Sigma_W = s I``),
        ``rms_rel_residual`` (root mean square of :math:`J_e/P_e - 1` over the twelve entries),
        ``max_rel_residual`` (largest :math:`|J_e/P_e - 1|`), ``max_abs_residual`` (largest
        :math:`|J_e - P_e|`) and per entry ``cost_<entry>`` and ``rel_<entry>``.
    """
    tg = _check_targets(targets)
    d = ok_rows(df).reset_index(drop=True)
    rows = []
    for rec in d.to_dict("records"):
        coef = {
            e: (float(rec[f"unit_x0_{e}"]), float(rec[f"unit_noise_{e}"]))
            for e in (_entry(*k) for k in fit_entries())
        }
        r2, s = _nnls_scale(coef, tg)
        row: dict[str, Any] = {"x0_radius": math.sqrt(r2), "noise": s}
        rel, ab, per = [], [], {}
        for k in fit_entries():
            e = _entry(*k)
            cost = r2 * coef[e][0] + s * coef[e][1]
            per[f"cost_{e}"] = cost
            per[f"rel_{e}"] = cost / tg[k] - 1.0
            rel.append(cost / tg[k] - 1.0)
            ab.append(cost - tg[k])
        row.update({
            "rms_rel_residual": float(np.sqrt(np.mean(np.square(rel)))),
            "max_rel_residual": float(np.max(np.abs(rel))),
            "max_abs_residual": float(np.max(np.abs(ab))),
            **per,
        })
        rows.append(row)
    return pd.concat([d, pd.DataFrame(rows, index=d.index)], axis=1)


def fit_grid(
    readings: Sequence[str] = FIT_READINGS,
    horizons: Sequence[int] = (3, 5, 10),
    steps: Sequence[int] = (10, 20, 50),
    psis: Sequence[float] = (0.1, 1.0, 10.0),
    omegas: Sequence[float] = (1.0, 10.0),
    angles: int = 6,
) -> list[dict[str, Any]]:
    """Points of :func:`fit_point` (default 3 x 3 x 3 x 3 x 2 x 6 = 972 points).

    ``angles`` equally spaced directions of ``X_0`` in ``[0, pi)`` (the costs depend on the
    direction only up to sign).
    """
    k = as_int("angles", angles, minimum=1)
    return [
        {"reading": str(r), "horizon": int(N), "steps": int(T), "psi": float(ps),
         "omega": float(om), "angle": float(j * math.pi / k)}
        for r in readings for N in horizons for T in steps for ps in psis for om in omegas
        for j in range(k)
    ]


def best_fit(fitted: pd.DataFrame, reading: str | None = None) -> pd.Series:
    """The row of ``fitted`` (:func:`fit_residuals`) with the smallest ``rms_rel_residual``.

    Parameters
    ----------
    fitted : pandas.DataFrame
        A table of :func:`fit_residuals`.
    reading : str, optional
        Restrict to one reading.
    """
    d = fitted if reading is None else fitted[fitted["reading"] == reading]
    if d.empty or "rms_rel_residual" not in d:
        raise InputError(
            "fitted must be a non-empty table of fit_residuals"
            f"{'' if reading is None else ' with rows of reading ' + repr(reading)}"
        )
    best: pd.Series = d.iloc[int(np.argmin(d["rms_rel_residual"].to_numpy()))]
    return best


def fitted_costs(row: pd.Series, targets: dict[tuple[str, str, str], float]) -> pd.DataFrame:
    """The twelve entries of one fitted row (:func:`best_fit`) beside ``targets``.

    Returns
    -------
    pandas.DataFrame
        ``channel, protocol, attack, paper, fitted, abs_residual, rel_residual``.
    """
    tg = _check_targets(targets)
    r = dict(row)
    out = []
    for c, pn, a in fit_entries():
        e = _entry(c, pn, a)
        cost = float(r[f"cost_{e}"])
        out.append({"channel": c, "protocol": pn, "attack": a, "paper": tg[(c, pn, a)],
                    "fitted": cost, "abs_residual": cost - tg[(c, pn, a)],
                    "rel_residual": cost / tg[(c, pn, a)] - 1.0})
    return pd.DataFrame(out)


def summarise_fit(fitted: pd.DataFrame) -> pd.DataFrame:
    """Per reading: the best setting, its residuals, and the bound no setting comes within.

    Parameters
    ----------
    fitted : pandas.DataFrame
        A table of :func:`fit_residuals`.

    Returns
    -------
    pandas.DataFrame
        One row per reading: ``points``, ``points_meeting_reading`` (whose schedules meet the
        reading over the run; the others are left out), the best such point's ``horizon,
        steps, psi, omega, angle, x0_radius, noise``, its ``rms_rel_residual``,
        ``max_rel_residual`` and ``max_abs_residual``, and ``min_max_rel_residual`` (no such
        setting of the grid has every entry within this relative distance of the paper's);
        NaN where no point meets the reading.
    """
    rows = []
    for reading, g_all in fitted.groupby("reading", sort=False):
        g = g_all[g_all["meets_reading"].astype(bool)]
        if g.empty:
            rows.append({"reading": reading, "points": len(g_all), "points_meeting_reading": 0})
            continue
        b = best_fit(g)
        rows.append({
            "reading": reading,
            "points": len(g_all),
            "points_meeting_reading": len(g),
            **{k: b[k] for k in ("horizon", "steps", "psi", "omega", "angle", "x0_radius",
                                 "noise", "rms_rel_residual", "max_rel_residual",
                                 "max_abs_residual")},
            "min_max_rel_residual": float(g["max_rel_residual"].min()),
        })
    return pd.DataFrame(rows)


def receding_check(
    row: pd.Series | dict[str, Any],
    *,
    realizations: int = 200,
    seed: int = 0,
) -> pd.DataFrame:
    """The fit's per-step non-stationary entries against the Monte Carlo receding attacker.

    The search uses the per-step receding attacker on the mean path (exact, fixed in
    advance); this runs the state-feedback receding attacker at the fitted setting
    (``X_0 = r (cos angle, sin angle)``, ``Sigma_W = s I``) and puts its Monte Carlo terminal
    cost beside the fitted one.

    Parameters
    ----------
    row : pandas.Series or dict
        One row of :func:`fit_residuals` (e.g. :func:`best_fit`).
    realizations : int, optional
        Monte Carlo realisations per configuration (default 200: a check, not the search).
    seed : int, optional
        Seed of the runs (configuration ``i`` uses ``seed + i``).

    Returns
    -------
    pandas.DataFrame
        ``channel, protocol, reading, mean_path_exact, receding_mc, receding_ci99_low,
        receding_ci99_high``.
    """
    from ..attacks.named import nonstationary_closed_loop_policy
    from ..loop.closedloop import simulate

    r = dict(row)
    reading = str(r["reading"])
    if reading != "per-step":
        raise InputError(f"row must be of the per-step reading; found reading {reading!r}")
    R = as_int("realizations", realizations, minimum=2)
    seed0 = as_int("seed", seed, minimum=0)
    radius, s = float(r["x0_radius"]), float(r["noise"])
    ang = float(r["angle"])
    x0 = radius * np.array([math.cos(ang), math.sin(ang)])
    out = []
    for i, (c, pn) in enumerate((c, pn) for c in FIT_CHANNELS for pn in FIT_PROTOCOLS):
        d0, _, region = _designs(int(r["horizon"]), float(r["psi"]), float(r["omega"]), c)
        plant = type(d0.plant)(d0.plant.sys, d0.plant.channel, s * np.eye(d0.plant.n))
        d = MPCDesign(plant, d0.horizon, d0.Q, d0.Omega, d0.Psi)
        policy = nonstationary_closed_loop_policy(d, pn, region)
        sim = simulate(d, pn, policy, x0=x0, steps=int(r["steps"]), realizations=R,
                       seed=seed0 + i, progress=False)
        lo, hi = sim.terminal_cost_ci(0.99)
        out.append({"channel": c, "protocol": pn, "reading": reading,
                    "mean_path_exact": float(r[f"cost_{_entry(c, pn, 'nonstationary')}"]),
                    "receding_mc": sim.terminal_cost, "receding_ci99_low": lo,
                    "receding_ci99_high": hi})
    return pd.DataFrame(out)


#: Study (e): :func:`fit_point` over :func:`fit_grid`; :func:`fit_residuals` then fits the
#: scale to the paper's numbers and :func:`summarise_fit` reduces the fitted table.
fit_study = Study("fit", fit_point, fit_grid)
