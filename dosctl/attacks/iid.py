r"""The optimal IID attack (Section IV of the paper, "IID Attack Construction").

The attack term and its closed forms (labels ``eq:f-UDP``, ``eq:g-TCP``, ``eq24``) are in
:mod:`dosctl.attacks.closed_forms` (re-exported here).

**Optimal attack** (:func:`iid_attack`). On a shared-channel region the candidates of Theorems
1-2 (labels ``thm1``, ``thm2``) are the region bounds and the stationary point when it lies in
the region; the attack returned is the **argmax** (the theorems print a maximum of values) and
is always feasible. On an independent-channel region the attack is one mean per channel,
constant over the horizon: a box QP in ``m`` variables with :math:`H_r = E^\top H E`,
:math:`c_r = E^\top c`, :math:`E = 1_N \otimes I_m`. It is solved by the one box-QP stack of
the package, :mod:`dosctl.boxqp`: a concave problem (:math:`H_r \preceq 0`) by
:func:`dosctl.boxqp.maximize_box_qp` (one convex QP by projected Newton steps, proxqp only
where those leave a gap, certified by a Frank-Wolfe bound), then checked by
:func:`dosctl.boxqp.concave.kkt_violation`; any other by exact face enumeration
(:func:`dosctl.boxqp.enumeration.enumerate_faces`, up to :data:`ENUMERATION_MAX_CHANNELS`
channels) or the certified branch-and-bound of :func:`~dosctl.boxqp.maximize_box_qp`, where an
uncertified answer is an error. proxqp never sees a nonconvex problem (given one, it reports
it solved at a stationary point, which can be the worst point of the box).
The candidate table lists the optimum and, up to :data:`ENUMERATION_MAX_CHANNELS` channels,
every vertex of the region.

All costs here are the paper's model (:meth:`MPCDesign.expected_cost`): exact for UDP-like on
independent channels, a model for TCP-like and on a shared channel.
"""


from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from .._validate import FloatArray
from ..boxqp import BoxQPResult, maximize_box_qp
from ..boxqp.concave import kkt_violation
from ..boxqp.enumeration import enumerate_faces
from ..errors import DimensionError, InputError, SolverError
from ..model.design import AttackQuadratic, MPCDesign
from ..model.protocols import Protocol
from ..monitors.detection import DetectionRegion
from .closed_forms import (
    CURVATURE_RTOL,
    Curvature,
    ScalarAttackTerm,
    _channel_quadratic,
    _scalar_term,
    alpha_max,
    alpha_min,
    attack_term,
    attack_term_derivative,
    attack_term_second_derivative,
    channel_quadratic,
    curvature,
    f_udp,
    g_tcp,
    quadratic_form,
    scalar_attack_term,
)
from .problem import AttackProblem, RegionConstraint, register
from .result import Attack

__all__ = [
    "CURVATURE_RTOL",
    "ENUMERATION_MAX_CHANNELS",
    "KKT_RTOL",
    "Curvature",
    "IIDAttack",
    "ScalarAttackTerm",
    "alpha_max",
    "alpha_min",
    "attack_term",
    "attack_term_derivative",
    "attack_term_second_derivative",
    "channel_quadratic",
    "curvature",
    "f_udp",
    "g_tcp",
    "iid_attack",
    "quadratic_form",
    "scalar_attack_term",
]

#: Largest number of channels solved by exact face enumeration (``3**m`` faces); the candidate
#: table lists every vertex up to this size.
ENUMERATION_MAX_CHANNELS = 8

#: Relative tolerance of the KKT check of the concave solve (``boxqp.concave.kkt_violation``).
KKT_RTOL = 1e-7


def _box_value(H: FloatArray, c: FloatArray, p: FloatArray) -> float:
    return float(p @ H @ p + c @ p)


# ------------------------------------------------------------------------------ the attack
@dataclass(frozen=True, eq=False, kw_only=True)
class IIDAttack(Attack):
    r"""An optimal IID attack (labels ``thm1``, ``thm2``; Section VI for independent channels).

    The fields of :class:`~dosctl.attacks.result.Attack` (``delivery``, ``expected_cost``,
    ``nominal_cost``, ``cost_increase``, ``certified``, ``upper_bound``, ``gap``, ``method``,
    ``protocol``) and the IID family's own.  Every IID attack is solved to a certificate:
    ``certified`` is always ``True``; ``gap`` is 0 for an exact answer (closed form, face
    enumeration, linear objective) and the box-QP solver's certified gap otherwise.

    Attributes
    ----------
    delivery : float or ndarray (m,)
        The optimal true delivery mean: a float for a shared-channel region (the argmax of
        Theorems 1-2), an (m,) array of per-channel means, constant over time, for an
        independent-channel region. Always inside the region.
    expected_cost, nominal_cost : float
        The paper's expected horizon cost under the attack and nominally.
    cost_increase : float
        ``expected_cost - nominal_cost``.
    certified : bool
        Always ``True``.
    upper_bound : float
        Upper bound on the optimal expected cost (``expected_cost`` itself when exact).
    gap : float
        ``upper_bound - expected_cost`` on the attack term (0 when exact).
    method : str
        How the maximum was found.
    protocol : Protocol
        The operator's protocol.
    value : float
        Attack term at ``delivery`` (expected cost minus the delivery-independent constant).
    nominal_value : float
        Attack term at the nominal means.
    curvature : str
        ``"concave"``, ``"convex"``, ``"linear"`` (or ``"indefinite"`` for independent
        channels), of the objective in the attack variables.
    candidates : pandas.DataFrame
        Every candidate considered: ``candidate``, ``delivery``, ``value``, ``feasible``,
        ``argmax``.
    """

    value: float
    nominal_value: float
    curvature: str
    candidates: pd.DataFrame

    @property
    def shared(self) -> bool:
        """True when ``delivery`` is one mean for all inputs (shared-channel region)."""
        return isinstance(self.delivery, float)

    def _extra(self) -> dict[str, Any]:
        return {"value": self.value, "nominal_value": self.nominal_value,
                "curvature": self.curvature}


def _shared_attack(
    design: MPCDesign, p: Protocol, x: FloatArray | None, region: DetectionRegion
) -> tuple[float, float, float, str, pd.DataFrame, str]:
    term = _scalar_term(design, p, x)
    lo, hi = (float(b[0]) for b in region.bounds)
    curv = term.curvature()
    rows: list[dict[str, Any]] = [
        {"candidate": "lower bound", "delivery": lo},
        {"candidate": "upper bound", "delivery": hi},
    ]
    s = term.stationary_point
    if s is not None:
        if curv == "concave":
            name = "alpha_max (eq24, maximiser)"
        elif p is Protocol.TCP:
            name = "alpha_min (minimiser)"
        else:
            name = "stationary point (minimiser)"
        rows.append({"candidate": name, "delivery": float(s)})
    for r in rows:
        r["value"] = float(term.value(r["delivery"]))
        r["feasible"] = bool(lo <= r["delivery"] <= hi)
    feas = [i for i, r in enumerate(rows) if r["feasible"]]
    best = max(feas, key=lambda i: rows[i]["value"])  # first maximum on ties
    for i, r in enumerate(rows):
        r["argmax"] = i == best
    label = "Theorem 1 (thm1)" if p is Protocol.UDP else "Theorem 2 (thm2)"
    method = (
        f"closed form, {label}: argmax of the attack term over the region bounds and the "
        f"stationary point if inside ({curv})"
    )
    value = float(rows[best]["value"])  # exact: the bound is the value
    return float(rows[best]["delivery"]), value, value, curv, pd.DataFrame(rows), method


def _certified(res: BoxQPResult, curv: str, m: int, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """The point of a certified box-QP result; an uncertified one is an error."""
    if not res.certified:
        raise SolverError(
            f"maximize_box_qp did not certify the maximum of the {curv} box QP (m = {m}); "
            f"expected gap <= {res.tol:.3g} * max(1, |value|), found gap {res.gap:.3g}"
        )
    return np.clip(np.asarray(res.x, dtype=float), lo, hi)


def _independent_attack(
    design: MPCDesign,
    p: Protocol,
    x: FloatArray | None,
    region: DetectionRegion,
    q: AttackQuadratic,
) -> tuple[FloatArray, float, float, str, pd.DataFrame, str]:
    """The box QP of an independent-channel IID attack: ``(delivery, value, bound, ...)``.

    ``bound`` is an upper bound on the attack term: the value itself for an exact answer,
    the certified bound of :func:`~dosctl.boxqp.maximize_box_qp` otherwise.
    """
    m = design.plant.m
    if region.dim != m:
        raise DimensionError(
            f"region must have one channel per input for an independent-channel attack; "
            f"expected dim {m}, found {region.dim}"
        )
    if design.plant.shared_channel:
        raise InputError(
            "region has independent channels but the plant has one shared channel (one draw "
            "gates all inputs); expected a shared-channel DetectionRegion (float delivery), "
            f"found one with {region.dim} channels"
        )
    H, c, _ = _channel_quadratic(design, p, x, q)
    lo, hi = (np.asarray(b, dtype=float) for b in region.bounds)
    eig = np.linalg.eigvalsh(H)
    scale = max(float(np.abs(eig).max()), 1e-300)
    tol = CURVATURE_RTOL * max(scale, float(np.abs(c).max()), 1e-300)
    rows: list[dict[str, Any]] = []
    bound: float | None = None  # None: exact (the bound is the value)
    if np.all(np.abs(eig) <= tol):
        curv = "linear"
        a = np.where(c > 0, hi, lo).astype(float)
        method = "linear objective: each channel at the bound its coefficient favours (exact)"
    elif eig.max() <= tol:
        curv = "concave"
        res = maximize_box_qp(H, c, lo, hi)
        a = np.clip(np.asarray(res.x, dtype=float), lo, hi)
        if res.certified and res.method == "concave-qp" and kkt_violation(H, c, lo, hi, a) <= (
            KKT_RTOL
        ):
            method = (
                "concave box QP (H_r negative semidefinite, largest eigenvalue "
                f"{eig.max():.3g}) by dosctl.boxqp's projected Newton (proxqp only where that "
                "leaves a gap): convex QP, KKT verified, global"
            )
            bound = float(res.upper_bound)
        elif m <= ENUMERATION_MAX_CHANNELS:
            a, _, n = enumerate_faces(H, c, lo, hi)
            method = (f"concave box QP; the convex solver's point failed its KKT check, exact "
                      f"face enumeration ({n})")
        else:
            a = _certified(res, curv, m, lo, hi)
            bound = float(res.upper_bound)
            method = f"{curv} box QP: certified global maximum by dosctl.boxqp ({res.method})"
    else:
        curv = "convex" if eig.min() >= -tol else "indefinite"
        if m <= ENUMERATION_MAX_CHANNELS:
            a, _, n = enumerate_faces(H, c, lo, hi)
            method = (
                f"{curv} box QP (H_r eigenvalues {eig.min():.3g} .. {eig.max():.3g}): global "
                f"maximum by exact face enumeration over 3^{m} faces ({n} feasible points); "
                "proxqp not used (nonconvex)"
            )
        else:
            res = maximize_box_qp(H, c, lo, hi)
            a = _certified(res, curv, m, lo, hi)
            bound = float(res.upper_bound)
            method = f"{curv} box QP: certified global maximum by dosctl.boxqp (branch-and-bound)"
    value = _box_value(H, c, a)
    rows.append({"candidate": "optimum", "delivery": tuple(float(v) for v in a), "value": value})
    # vertices as reference candidates (the UDP/TCP vertex structure of Section VI)
    if m <= ENUMERATION_MAX_CHANNELS:
        for bits in itertools.product((0, 1), repeat=m):
            v = np.where(np.array(bits) == 1, hi, lo).astype(float)
            rows.append(
                {
                    "candidate": "vertex " + "".join("h" if b else "l" for b in bits),
                    "delivery": tuple(float(t) for t in v),
                    "value": _box_value(H, c, v),
                }
            )
    for r in rows:
        arr = np.array(r["delivery"])
        r["feasible"] = bool(np.all(arr >= lo) and np.all(arr <= hi))
        r["argmax"] = r["candidate"] == "optimum"
    upper = value if bound is None else max(bound, value)
    return a, value, upper, curv, pd.DataFrame(rows), method


def iid_attack(
    design: MPCDesign, protocol: Protocol | str, x: Any, region: DetectionRegion
) -> IIDAttack:
    r"""The optimal IID attack inside a detection region (labels ``thm1``, ``thm2``).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    x : array_like (n,) or None
        State; ``None`` maximises the expectation over the initial-state distribution.
    region : DetectionRegion
        The safe region ``C(M, L)`` (label ``eq:region``). Shared-channel region (float
        delivery): one mean :math:`\bar\nu^\alpha = \alpha I` for every input and step.
        Independent-channel region: one mean per channel, constant over the horizon.

    Returns
    -------
    IIDAttack
        The argmax, always feasible, with its value, cost increase and candidate table.

    Raises
    ------
    InputError, DimensionError
        Bad arguments.
    RegionError, RegionDimensionError
        A region that does not fit the plant's channel (its model, centre or dimension).
    SolverError
        The box-QP solver did not certify the maximum (independent channels).
    """
    problem = AttackProblem(design, protocol, x, RegionConstraint(region), state_name="x")
    return _solve_iid(problem)


@register(RegionConstraint, "iid")
def _solve_iid(problem: AttackProblem) -> IIDAttack:
    """The ``"iid"`` family of a region problem, for every reading.

    A constant schedule is in the region at every step iff its running and horizon means are.
    """
    con = problem.constraint
    assert isinstance(con, RegionConstraint)
    return _iid(problem.design, problem.protocol, problem.x0, con.region)


def _iid(d: MPCDesign, p: Protocol, x: FloatArray | None, reg: DetectionRegion) -> IIDAttack:
    """:func:`iid_attack` on checked arguments (the region fits the plant)."""
    q = d._attack_quadratic(p, x)
    delivery: float | FloatArray
    if reg.shared:
        delivery, value, upper, curv, cand, method = _shared_attack(d, p, x, reg)
    else:
        delivery, value, upper, curv, cand, method = _independent_attack(d, p, x, reg, q)
    nominal_cost = q.value(d.attack_means(None).ravel())
    cost = q.value(d.attack_means(delivery).ravel())
    gap = float(upper) - float(value)
    return IIDAttack(
        delivery=delivery,
        expected_cost=cost,
        nominal_cost=nominal_cost,
        cost_increase=cost - nominal_cost,
        certified=True,
        upper_bound=cost if gap == 0.0 else float(upper) + q.const,
        gap=gap,
        method=method,
        protocol=p,
        value=float(value),
        nominal_value=nominal_cost - q.const,
        curvature=curv,
        candidates=cand,
    )
