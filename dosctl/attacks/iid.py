r"""IID attack construction (Section IV of the paper, "IID Attack Construction").

The attacker replaces the true delivery means by :math:`\bar\nu^\alpha` while the operator
keeps its nominal law :math:`\Upsilon^* = -G^{-1} F X_k` (label ``eq:Upsilon``). Write
:math:`Y = \Upsilon^*`, :math:`D = I \odot \Delta^\Gamma` and, for a matrix :math:`M`,
:math:`\langle M \rangle = Y^\top M Y` (with ``x=None``: :math:`\mathrm{tr}(M\,E[YY^\top])`,
the expectation over the initial-state distribution).

**Scalar channel attack** :math:`\bar\nu^\alpha = \alpha I` (same mean on every input and
step). Using :math:`F X_k = -G Y`, the attack term of the expected cost (the cost minus its
:math:`\alpha`-independent constant) is exactly quadratic,

.. math::

    f(\alpha) &= h_\mathrm{UDP}\,\alpha^2 + b_\mathrm{UDP}\,\alpha, \quad
    h_\mathrm{UDP} = \langle \Delta^\Gamma - D \rangle, \quad
    b_\mathrm{UDP} = \langle D + \Psi - 2 G_G \rangle
    \qquad \text{(labels eq:f-UDP, eq:firstderiv, eq:secondderiv)}

    g(\alpha) &= h_\mathrm{TCP}\,\alpha^2 + b_\mathrm{TCP}\,\alpha, \quad
    h_\mathrm{TCP} = \langle \Delta^\Gamma \rangle, \quad
    b_\mathrm{TCP} = -\langle 2\Delta^\Gamma\bar\nu + \Psi \rangle
    \qquad \text{(labels eq:g-TCP, eq32, eq:second-deriv-TCP)}

so that ``expected_cost(protocol, x, alpha) == const + f(alpha)`` exactly (``const`` the
constant of :meth:`MPCDesign.attack_quadratic`; equivalently ``f(a) = a^2 1'H1 + a c'1``).
The printed forms :math:`X^\top F^\top G^{-1}(\cdot)G^{-1}F X` equal :math:`\langle\cdot\rangle`
only when ``G`` is symmetric, i.e. for a scalar nominal channel :math:`\bar\nu = \mu I`; with
independent nominal channels the left factor is :math:`G^{-\top}` (see :mod:`dosctl.errata`).

The stationary point :math:`-b/(2h)` is ``alpha_max`` (label ``eq24``) when ``f`` is concave
and ``alpha_min`` (the minimiser of the convex ``g``, printed with :math:`G_G` where
:math:`G_F` is meant) for TCP-like. On a scalar nominal channel
:math:`\alpha_\mathrm{max} = \mu - \langle\Psi + D\rangle/(2|h_\mathrm{UDP}|) < \mu - 1/2`
(because :math:`\langle\Delta^\Gamma\rangle > 0` gives :math:`|h_\mathrm{UDP}| < \langle D
\rangle`), and :math:`\alpha_\mathrm{min} = \mu + \langle\Psi\rangle/(2h_\mathrm{TCP}) > \mu`.

**Optimal attack** (:func:`iid_attack`). On a shared-channel region the candidates of Theorems
1-2 (labels ``thm1``, ``thm2``) are the region bounds and the stationary point when it lies in
the region; the attack returned is the **argmax** (the theorems print a maximum of values) and
is always feasible. On an independent-channel region the attack is one mean per channel,
constant over the horizon: a box QP in ``m`` variables with :math:`H_r = E^\top H E`,
:math:`c_r = E^\top c`, :math:`E = 1_N \otimes I_m`. It is solved by the one box-QP stack of
the package, :mod:`dosctl.boxqp`: a concave problem (:math:`H_r \preceq 0`) by
:func:`dosctl.boxqp.maximize_box_qp` (one convex QP through proxqp, its only caller in dosctl,
certified by a Frank-Wolfe bound), then checked by
:func:`dosctl.boxqp.concave.kkt_violation`; any other by exact face enumeration
(:func:`dosctl.boxqp.enumeration.enumerate_faces`, up to :data:`ENUMERATION_MAX_CHANNELS`
channels) or the certified branch-and-bound of :func:`~dosctl.boxqp.maximize_box_qp`, where an
uncertified answer is an error. proxqp never sees a nonconvex problem (NOTES, proxsuite trap).
The candidate table lists the optimum and, up to :data:`ENUMERATION_MAX_CHANNELS` channels,
every vertex of the region.

All costs here are the paper's model (:meth:`MPCDesign.expected_cost`): exact for UDP-like on
independent channels, a model for TCP-like and on a shared channel (NOTES §2).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pandas as pd

from .._validate import FloatArray, as_float_array, as_int, as_vector, ensure_instance
from ..boxqp import BoxQPResult, maximize_box_qp
from ..boxqp.concave import kkt_violation
from ..boxqp.enumeration import enumerate_faces
from ..design import AttackQuadratic, MPCDesign
from ..detection import DetectionRegion, check_region
from ..errors import DimensionError, InputError, SolverError
from ..protocols import Protocol, as_protocol
from ._direction_cache import DirectionCache
from .problem import AttackProblem, RegionConstraint, register
from .result import Attack

__all__ = [
    "CURVATURE_RTOL",
    "ENUMERATION_MAX_CHANNELS",
    "Curvature",
    "IIDAttack",
    "IIDPolicy",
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

#: Curvature class of the scalar attack term.
Curvature = Literal["concave", "convex", "linear"]

#: Relative tolerance of the curvature test: ``|f''| <= CURVATURE_RTOL * scale`` is "linear",
#: with ``scale = 2 (<Delta^Gamma> + <I o Delta^Gamma>)`` (UDP-like) or
#: ``2 <Delta^Gamma>`` (TCP-like), the sizes of the two terms whose difference is ``f''``.
CURVATURE_RTOL = 1e-9

#: Largest number of channels solved by exact face enumeration (``3**m`` faces); the candidate
#: table lists every vertex up to this size.
ENUMERATION_MAX_CHANNELS = 8

#: Relative tolerance of the KKT check of the concave solve (``boxqp.concave.kkt_violation``).
KKT_RTOL = 1e-7


# ---------------------------------------------------------------------------------- helpers


def quadratic_form(design: MPCDesign, protocol: Protocol | str, x: Any, M: FloatArray) -> float:
    r""":math:`\langle M\rangle = \Upsilon^{*\top} M \Upsilon^*` (or its expectation for ``None``).

    Equals :math:`X^\top F^\top G^{-\top} M G^{-1} F X`; the paper writes :math:`G^{-1}` on
    the left, which is the same only for symmetric ``G`` (scalar nominal channel).
    """
    U = ensure_instance("design", design, MPCDesign).law_moment(protocol, x)
    return float(np.sum(np.asarray(M) * U))


def _as_alpha(alpha: Any) -> FloatArray:
    return as_float_array("alpha", alpha)


def _out(v: FloatArray) -> float | FloatArray:
    return float(v) if v.ndim == 0 else v


# ------------------------------------------------------------------------ scalar attack term
@dataclass(frozen=True)
class ScalarAttackTerm:
    r"""The attack term :math:`f` (UDP-like) or :math:`g` (TCP-like) as :math:`h\alpha^2 + b\alpha`.

    Built by :func:`scalar_attack_term` from the paper's matrices (corrected forms, module
    notes). ``h`` is half the second derivative (:math:`h_\mathrm{UDP}`, label ``eq24``, or
    :math:`h_\mathrm{TCP}`), ``b`` the first derivative at 0.

    Attributes
    ----------
    protocol : Protocol
        The operator's protocol.
    h, b : float
        Coefficients, ``term(alpha) = h alpha^2 + b alpha``.
    scale : float
        Size of ``f''`` used by the curvature test (see :data:`CURVATURE_RTOL`).
    nominal_value : float
        The attack term at the nominal means, :math:`-\langle\bar\nu G\rangle`
        (:math:`= -X^\top F^\top G^{-\top}\bar\nu F X`, label ``eq39``); for a scalar channel
        equal to ``term(mu)``.
    """

    protocol: Protocol
    h: float
    b: float
    scale: float
    nominal_value: float

    def value(self, alpha: Any) -> float | FloatArray:
        """Attack term at ``alpha`` (float or array, any real value), labels eq:f-UDP/eq:g-TCP."""
        a = _as_alpha(alpha)
        return _out(self.h * a * a + self.b * a)

    def derivative(self, alpha: Any) -> float | FloatArray:
        """First derivative ``2 h alpha + b``, labels ``eq:firstderiv`` / ``eq32``."""
        a = _as_alpha(alpha)
        return _out(2.0 * self.h * a + self.b)

    @property
    def second_derivative(self) -> float:
        """Second derivative ``2 h``, labels ``eq:secondderiv`` / ``eq:second-deriv-TCP``."""
        return 2.0 * self.h

    def curvature(self, rtol: float = CURVATURE_RTOL) -> Curvature:
        """``"linear"`` if ``|f''| <= rtol * scale``, else ``"concave"`` / ``"convex"``."""
        if rtol < 0:
            raise InputError(f"rtol must be >= 0; found {rtol!r}")
        if abs(self.second_derivative) <= rtol * self.scale or self.scale == 0.0:
            return "linear"
        return "concave" if self.h < 0 else "convex"

    @property
    def stationary_point(self) -> float | None:
        """``-b / (2 h)`` (label ``eq24`` for UDP-like); ``None`` when the term is linear."""
        if self.curvature() == "linear":
            return None
        return -self.b / (2.0 * self.h)

    @property
    def alpha_max(self) -> float | None:
        """Global maximiser (label ``eq24``) when the term is concave, else ``None``."""
        return self.stationary_point if self.curvature() == "concave" else None

    @property
    def alpha_min(self) -> float | None:
        """Global minimiser when the term is convex (``alpha_min`` for TCP-like), else ``None``."""
        return self.stationary_point if self.curvature() == "convex" else None


def scalar_attack_term(
    design: MPCDesign, protocol: Protocol | str, x: Any = None
) -> ScalarAttackTerm:
    r"""The scalar-channel attack term (``f``: label ``eq:f-UDP``; ``g``: label ``eq:g-TCP``).

    Parameters
    ----------
    design : MPCDesign
        The operator's design (nominal channel scalar or independent).
    protocol : Protocol or str
        ``"udp"`` for ``f``, ``"tcp"`` for ``g``.
    x : array_like (n,) or None
        State; ``None`` takes the expectation over the initial-state distribution.

    Returns
    -------
    ScalarAttackTerm
        ``h``, ``b`` of ``h alpha^2 + b alpha`` from the corrected closed forms:
        UDP-like :math:`h = \langle\Delta^\Gamma - D\rangle`,
        :math:`b = \langle D + \Psi - 2G_G\rangle`; TCP-like
        :math:`h = \langle\Delta^\Gamma\rangle`, :math:`b = -\langle 2\Delta^\Gamma\bar\nu +
        \Psi\rangle`.
    """
    d = ensure_instance("design", design, MPCDesign)
    return _scalar_term(d, as_protocol(protocol), _as_state(d, x))


def _as_state(d: MPCDesign, x: Any) -> FloatArray | None:
    """The state as an (n,) vector, or None (expectation over the initial-state law)."""
    return None if x is None else as_vector("x", x, d.plant.n)


def _scalar_term(d: MPCDesign, p: Protocol, x: FloatArray | None) -> ScalarAttackTerm:
    """:func:`scalar_attack_term` on parsed arguments."""
    U = d._law_moment(p, x)

    def qf(M: FloatArray) -> float:
        return float(np.sum(M * U))

    DG, Dd, Psi, G = d.Delta_Gamma, d.Delta_Gamma_diag, d.Psi, d._gain(p)
    if p is Protocol.UDP:
        h = qf(DG - Dd)
        b = qf(Dd + Psi - 2.0 * G)
        scale = 2.0 * (qf(DG) + qf(Dd))
    else:
        h = qf(DG)
        b = -qf(2.0 * DG @ d.Vbar + Psi)
        scale = 2.0 * qf(DG)
    nominal = -qf(d.Vbar @ G)
    return ScalarAttackTerm(protocol=p, h=h, b=b, scale=abs(scale), nominal_value=nominal)


def attack_term(
    design: MPCDesign, protocol: Protocol | str, x: Any, alpha: Any
) -> float | FloatArray:
    """Attack term ``f(alpha)`` (UDP-like, label ``eq:f-UDP``) or ``g(alpha)`` (``eq:g-TCP``).

    Equals ``design.expected_cost(protocol, x, alpha) - design.attack_quadratic(protocol,
    x).const`` for ``alpha`` in [0, 1]; defined for any real ``alpha`` (float or array).
    """
    return scalar_attack_term(design, protocol, x).value(alpha)


def f_udp(design: MPCDesign, x: Any, alpha: Any) -> float | FloatArray:
    """UDP-like attack term ``f(alpha)``, label ``eq:f-UDP`` (see :func:`attack_term`).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    x : array_like (n,) or None
        State; ``None`` takes the expectation over the initial-state distribution.
    alpha : float or array_like
        Attacker's delivery mean(s), the same on every input and step.
    """
    return attack_term(design, Protocol.UDP, x, alpha)


def g_tcp(design: MPCDesign, x: Any, alpha: Any) -> float | FloatArray:
    """TCP-like attack term ``g(alpha)``, label ``eq:g-TCP`` (see :func:`attack_term`).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    x : array_like (n,) or None
        State; ``None`` takes the expectation over the initial-state distribution.
    alpha : float or array_like
        Attacker's delivery mean(s), the same on every input and step.
    """
    return attack_term(design, Protocol.TCP, x, alpha)


def attack_term_derivative(
    design: MPCDesign, protocol: Protocol | str, x: Any, alpha: Any
) -> float | FloatArray:
    r"""First derivative, labels ``eq:firstderiv`` (UDP-like) and ``eq32`` (TCP-like).

    UDP-like :math:`\langle 2\alpha\Delta^\Gamma + (1-2\alpha)D + \Psi - 2G_G\rangle`;
    TCP-like :math:`-\langle \Delta^\Gamma(2\bar\nu - 2\alpha I) + \Psi\rangle`.
    """
    return scalar_attack_term(design, protocol, x).derivative(alpha)


def attack_term_second_derivative(
    design: MPCDesign, protocol: Protocol | str, x: Any = None
) -> float:
    r"""Second derivative, labels ``eq:secondderiv`` / ``eq:second-deriv-TCP``.

    UDP-like :math:`2\langle\Delta^\Gamma - D\rangle` (any sign); TCP-like
    :math:`2\langle\Delta^\Gamma\rangle \ge 0` (label ``lem4``).
    """
    return scalar_attack_term(design, protocol, x).second_derivative


def curvature(
    design: MPCDesign, protocol: Protocol | str, x: Any = None, rtol: float = CURVATURE_RTOL
) -> Curvature:
    """Curvature class of ``f`` / ``g``: ``"concave"``, ``"convex"`` or ``"linear"``.

    ``"linear"`` when ``|f''| <= rtol * scale`` (:data:`CURVATURE_RTOL`), which includes
    ``x = 0`` (the term vanishes).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"udp"`` (``f``) or ``"tcp"`` (``g``).
    x : array_like (n,) or None
        State; ``None`` takes the expectation over the initial-state distribution.
    rtol : float
        Relative tolerance on the second derivative for "linear".
    """
    return scalar_attack_term(design, protocol, x).curvature(rtol)


def alpha_max(design: MPCDesign, x: Any = None) -> float | None:
    r"""Maximiser of the concave UDP-like ``f`` (label ``eq24``); ``None`` if ``f`` is not concave.

    :math:`\alpha_\mathrm{max} = \tfrac12 h_\mathrm{UDP}^{-1}\langle 2G_G - \Psi - D\rangle`
    (printed correctly, up to :math:`G^{-\top}` for independent nominal channels).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    x : array_like (n,) or None
        State; ``None`` takes the expectation over the initial-state distribution.
    """
    return scalar_attack_term(design, Protocol.UDP, x).alpha_max


def alpha_min(design: MPCDesign, x: Any = None) -> float | None:
    r"""Minimiser of the convex TCP-like ``g`` (after label ``thm2``); ``None`` if ``g`` is linear.

    :math:`\alpha_\mathrm{min} = \tfrac12 h_\mathrm{TCP}^{-1}\langle 2\Delta^\Gamma\bar\nu +
    \Psi\rangle` with :math:`Y = -G_F^{-1}FX` — the paper prints :math:`G_G` (erratum).

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    x : array_like (n,) or None
        State; ``None`` takes the expectation over the initial-state distribution.
    """
    return scalar_attack_term(design, Protocol.TCP, x).alpha_min


# ------------------------------------------------------------------- independent channels
def channel_quadratic(
    design: MPCDesign, protocol: Protocol | str, x: Any = None
) -> tuple[FloatArray, FloatArray, float]:
    r"""Per-channel quadratic ``(H_r, c_r, const)`` of a time-constant attack (Section VI).

    With ``p`` the (m,) per-channel means and :math:`E = 1_N \otimes I_m` (``a = E p``):
    ``expected_cost(protocol, x, p) == p' H_r p + c_r' p + const``,
    :math:`H_r = E^\top H E`, :math:`c_r = E^\top c` from :meth:`MPCDesign.attack_quadratic`.
    """
    d = ensure_instance("design", design, MPCDesign)
    return _channel_quadratic(d, as_protocol(protocol), _as_state(d, x))


def _channel_quadratic(
    d: MPCDesign, p: Protocol, x: FloatArray | None, q: AttackQuadratic | None = None
) -> tuple[FloatArray, FloatArray, float]:
    """:func:`channel_quadratic` on parsed arguments (``q``: the design's quadratic, if known)."""
    q = d._attack_quadratic(p, x) if q is None else q
    E = np.kron(np.ones((d.horizon, 1)), np.eye(d.plant.m))
    Hr = E.T @ q.H @ E
    return 0.5 * (Hr + Hr.T), E.T @ q.c, q.const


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
                "proxqp via qpsolvers on the concave box QP (H_r negative semidefinite, "
                f"largest eigenvalue {eig.max():.3g}): convex QP, KKT verified, global"
            )
            bound = float(res.upper_bound)
        elif m <= ENUMERATION_MAX_CHANNELS:
            a, _, n = enumerate_faces(H, c, lo, hi)
            method = f"concave box QP; proxqp failed its KKT check, exact face enumeration ({n})"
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
    # vertices as reference candidates (the UDP/TCP vertex structure of NOTES §2)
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


# ------------------------------------------------------------------------------ the policy
class IIDPolicy:
    """State feedback attack: the IID attack from the current state, for closed-loop runs.

    ``policy(x)`` returns the (m,) true delivery means to apply at the current step: the
    optimal IID attack of :func:`iid_attack` for state ``x`` (a shared-channel region gives
    the same mean on every input). The optimum depends on ``x`` only through ``x x'`` (NOTES
    §2), hence only on its direction up to sign: results are cached by the unit direction
    with a canonical sign, rounded to ``decimals`` digits (LRU, ``cache_size`` entries). At
    ``x = 0`` the attack term vanishes and the region's centre (the nominal means) is
    returned.

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    protocol : Protocol or str
        ``"udp"`` or ``"tcp"``.
    region : DetectionRegion
        The safe region ``C(M, L)``.
    cache_size : int, optional
        Largest number of cached directions (default 4096).
    decimals : int, optional
        Rounding of the direction used as cache key (default 10).
    """

    def __init__(
        self,
        design: MPCDesign,
        protocol: Protocol | str,
        region: DetectionRegion,
        *,
        cache_size: int = 4096,
        decimals: int = 10,
    ) -> None:
        self.design = ensure_instance("design", design, MPCDesign)
        self.protocol = as_protocol(protocol)
        self.region = check_region(region, self.design.plant.channel)
        self.cache_size = as_int("cache_size", cache_size, minimum=1)
        self.decimals = as_int("decimals", decimals, minimum=1)
        self._cache = DirectionCache(self.cache_size, self.decimals)

    @property
    def hits(self) -> int:
        """Calls answered from the cache."""
        return self._cache.hits

    @property
    def misses(self) -> int:
        """Calls that solved a new direction."""
        return self._cache.misses

    def _centre(self) -> FloatArray:
        m = self.design.plant.m
        c = np.asarray(self.region.delivery, dtype=float)
        return np.full(m, float(c[0])) if self.region.shared else c.copy()

    def _means(self, delivery: float | FloatArray) -> FloatArray:
        m = self.design.plant.m
        if isinstance(delivery, float):
            return np.full(m, delivery)
        return np.asarray(delivery, dtype=float).copy()

    def attack(self, x: Any) -> IIDAttack:
        """The full :class:`IIDAttack` at state ``x`` (not cached)."""
        return iid_attack(self.design, self.protocol, x, self.region)

    def __call__(self, x: Any) -> FloatArray:
        """(m,) delivery means of the optimal IID attack at state ``x``."""
        u = DirectionCache.unit(as_vector("x", x, self.design.plant.n))
        if u is None:
            return self._centre()
        return self._cache.lookup(
            u,
            lambda v: self._means(_iid(self.design, self.protocol, v, self.region).delivery),
        )

    def closed_loop(self, k: int, X: Any) -> FloatArray:
        """:data:`dosctl.closedloop.AttackPolicy` form: means ``(R, m)`` for states ``(R, n)``."""
        return np.vstack([self(row) for row in np.atleast_2d(as_float_array("X", X))])

    def __repr__(self) -> str:
        return (
            f"IIDPolicy(protocol={self.protocol}, region shared={self.region.shared}, "
            f"cached={len(self._cache)})"
        )
