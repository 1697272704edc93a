r"""Cost increase of IID attacks in closed form (Section V of the paper, "Cost Increase Analysis").

The increase of an attack with scalar mean :math:`\alpha` is
``expected_cost(protocol, x, alpha) - expected_cost(protocol, x)``; with the attack term
:math:`f` / :math:`g` of :mod:`dosctl.attacks.iid` it is ``term(alpha) - nominal_value``.
Notation as in :mod:`dosctl.attacks.iid`: :math:`Y = \Upsilon^* = -G^{-1}FX`,
:math:`D = I\odot\Delta^\Gamma`,
:math:`\langle M\rangle = Y^\top M Y` (expectation over :math:`X` for ``x=None``), and the
nominal attack term is :math:`-\langle\bar\nu G\rangle = -X^\top F^\top G^{-\top}\bar\nu F X`.

Corrected closed forms (both protocols, each with its own ``G``; errata in
:mod:`dosctl.errata`):

* :math:`\alpha^*\to 0` (label ``eq39``; TCP-like in Sec. V-B):
  :math:`X^\top F^\top G^{-\top}\bar\nu F X = \langle\bar\nu G\rangle > 0`. The printed
  :math:`G^{-1}` is right only for a scalar nominal channel.
* :math:`\alpha^* = 1`: :math:`\langle\Delta^\Gamma + \Psi\rangle + X^\top F^\top G^{-\top}
  (\bar\nu - 2I) F X`; the UDP-like print has a matrix :math:`(\bar\nu - 2I)` times a scalar
  quadratic form (right only when read as the scalar :math:`\mu - 2`). TCP-like, as printed:
  :math:`g(1) + \langle\bar\nu G_F\rangle`, :math:`g(1) = \langle\Delta^\Gamma(I - 2\bar\nu) -
  \Psi\rangle` (label ``eq:g1``).
* :math:`\alpha^* = \alpha_\mathrm{max}` (UDP-like, concave ``f``, label ``eq24``):
  :math:`\langle\bar\nu G_G\rangle - \tfrac14 h_\mathrm{UDP}^{-1}\langle 2G_G - \Psi - D
  \rangle^2`; the paper prints ``+`` (with :math:`h_\mathrm{UDP} < 0` the printed term is
  negative and its "> 0" claim fails).

Conditions on a scalar nominal channel :math:`\bar\nu = \mu I` (factorised exactly, so the
"closed form" equals the direct increase):

* the perfect channel increases the cost iff :math:`(1-\mu)\langle\Delta^\Gamma - D\rangle >
  \langle\Psi + D\rangle` (UDP-like; increase :math:`(1-\mu)[(1-\mu)h_\mathrm{UDP} -
  \langle\Psi+D\rangle]`) or :math:`(1-\mu)\langle\Delta^\Gamma\rangle > \langle\Psi\rangle`
  (TCP-like). The printed eq44, :math:`\langle(I - 2\bar\nu)(\Delta^\Gamma - D)\rangle \ge
  \langle D + \Psi\rangle`, is instead the condition for :math:`\alpha = 1` to beat
  :math:`\alpha\to0` (``f(1) >= f(0)``, valid for any diagonal :math:`\bar\nu`), i.e. for
  :math:`\alpha^* = 1` on :math:`[0, 1]`; likewise the TCP-like :math:`g(1) > 0` of ``eq:g1``,
  whose matrix form :math:`\Delta^\Gamma(I - 2\bar\nu) \succ \Psi` is sufficient, not necessary.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from .._validate import FloatArray, as_float, ensure_instance
from ..errors import InputError
from ..model.design import MPCDesign, parse_design_protocol
from ..model.protocols import Protocol, as_protocol
from .iid import scalar_attack_term

__all__ = [
    "CostCondition",
    "alpha_max_increase",
    "cost_increase_table",
    "direct_increase",
    "open_loop_increase",
    "perfect_channel_beats_open_loop",
    "perfect_channel_condition",
    "perfect_channel_increase",
    "stationary_increase",
]


def _qf(design: MPCDesign, protocol: Protocol, x: Any) -> Any:
    U = design._law_moment(protocol, x)

    def qf(M: FloatArray) -> float:
        return float(np.sum(np.asarray(M) * U))

    return qf



def _scalar_mu(design: MPCDesign, what: str) -> float:
    d = design.plant.delivery
    if np.any(d != d[0]):
        raise InputError(
            f"{what} needs a scalar nominal channel (all delivery means equal, Vbar = mu I); "
            f"found delivery {np.array2string(d)}"
        )
    return float(d[0])


def direct_increase(design: MPCDesign, protocol: Protocol | str, x: Any, alpha: float) -> float:
    """``expected_cost(protocol, x, alpha) - expected_cost(protocol, x)`` (the paper's model).

    For ``alpha`` outside [0, 1] (a stationary point may lie there) the cost's quadratic in
    the means (:meth:`MPCDesign.attack_quadratic`) is evaluated beyond the unit interval.
    """
    return _direct(*parse_design_protocol(design, protocol), x, as_float("alpha", alpha))


def _direct(d: MPCDesign, p: Protocol, x: Any, alpha: float) -> float:
    if 0.0 <= alpha <= 1.0:
        return d._expected_cost(p, x, float(alpha)) - d._expected_cost(p, x)
    q = d._attack_quadratic(p, x)
    a = np.full(d.horizon * d.plant.m, float(alpha))
    return q.value(a) - d._expected_cost(p, x)


def open_loop_increase(design: MPCDesign, protocol: Protocol | str, x: Any = None) -> float:
    r"""Increase of the :math:`\alpha^*\to0` attack (label ``eq39``; TCP-like in Sec. V-B).

    :math:`X^\top F^\top G^{-\top}\bar\nu F X` (expectation over :math:`X` for ``None``): the
    cost reduction the controller achieves nominally. The paper's :math:`G^{-1}` is right only
    for a scalar nominal channel.
    """
    return _open_loop(*parse_design_protocol(design, protocol), x)


def _open_loop(d: MPCDesign, p: Protocol, x: Any) -> float:
    return float(_qf(d, p, x)(d.Vbar @ d._gain(p)))


def perfect_channel_increase(design: MPCDesign, protocol: Protocol | str, x: Any = None) -> float:
    r"""Increase of the :math:`\alpha^* = 1` attack (Sec. V-A/V-B, "perfect channel").

    UDP-like: :math:`\langle\Delta^\Gamma + \Psi\rangle + X^\top F^\top G_G^{-\top}(\bar\nu -
    2I)FX` (the print puts :math:`(\bar\nu - 2I)` outside the quadratic form). TCP-like:
    :math:`g(1) + X^\top F^\top G_F^{-\top}\bar\nu FX`, :math:`g(1) = \langle\Delta^\Gamma
    (I - 2\bar\nu) - \Psi\rangle` (label ``eq:g1``).
    """
    return _perfect(*parse_design_protocol(design, protocol), x)


def _perfect(d: MPCDesign, p: Protocol, x: Any) -> float:
    qf = _qf(d, p, x)
    G = d._gain(p)
    eye = np.eye(G.shape[0])
    if p is Protocol.UDP:
        return qf(d.Delta_Gamma + d.Psi) + qf((d.Vbar - 2.0 * eye) @ G)
    g1 = qf(d.Delta_Gamma @ (eye - 2.0 * d.Vbar) - d.Psi)
    return g1 + qf(d.Vbar @ G)


def stationary_increase(design: MPCDesign, protocol: Protocol | str, x: Any = None) -> float:
    r"""Increase at the stationary point :math:`-b/(2h)` of the scalar attack term.

    :math:`\langle\bar\nu G\rangle - b^2/(4h)`. UDP-like with concave ``f``: the
    :math:`\alpha_\mathrm{max}` attack (label ``eq24``). TCP-like: :math:`\alpha_\mathrm{min}`,
    the best channel for the operator (the result is <= 0 on a scalar nominal channel).

    Raises
    ------
    InputError
        If the term is linear (no stationary point).
    """
    return _stationary(*parse_design_protocol(design, protocol), x)


def _stationary(d: MPCDesign, p: Protocol, x: Any) -> float:
    t = scalar_attack_term(d, p, x)
    if t.curvature() == "linear":
        raise InputError(
            f"the {p} attack term must be curved for a stationary point; found it linear "
            f"(f'' = {t.second_derivative:.3g})"
        )
    return _open_loop(d, p, x) - t.b * t.b / (4.0 * t.h)


def alpha_max_increase(design: MPCDesign, x: Any = None) -> float:
    r"""Increase of the :math:`\alpha_\mathrm{max}` attack (UDP-like, Sec. V-A, corrected sign).

    :math:`X^\top F^\top G_G^{-\top}\bar\nu FX - \tfrac14 h_\mathrm{UDP}^{-1}\langle 2G_G -
    \Psi - D\rangle^2 > 0` (the paper prints ``+``).

    Raises
    ------
    InputError
        If ``f`` is not concave (then :math:`\alpha_\mathrm{max}` does not exist).
    """
    d = ensure_instance("design", design, MPCDesign)
    t = scalar_attack_term(d, Protocol.UDP, x)
    if t.curvature() != "concave":
        raise InputError(
            "alpha_max exists only for a concave f; expected f'' < 0, found "
            f"{t.curvature()} (f'' = {t.second_derivative:.6g})"
        )
    return _stationary(d, Protocol.UDP, x)


@dataclass(frozen=True)
class CostCondition:
    """A condition ``lhs > rhs`` with the exact increase it decides.

    Attributes
    ----------
    label : str
        The paper's label or section.
    statement : str
        What the condition decides.
    lhs, rhs : float
        The two sides.
    margin : float
        A quantity with the sign of ``lhs - rhs`` that equals the direct cost difference it
        decides (see :func:`cost_increase_table`).
    """

    label: str
    statement: str
    lhs: float
    rhs: float
    margin: float

    @property
    def holds(self) -> bool:
        """``lhs > rhs``."""
        return self.lhs > self.rhs


def perfect_channel_condition(
    design: MPCDesign, protocol: Protocol | str, x: Any = None
) -> CostCondition:
    r"""Whether the perfect channel (:math:`\alpha = 1`) increases the cost (corrected eq44).

    Scalar nominal channel :math:`\mu`: UDP-like :math:`(1-\mu)\langle\Delta^\Gamma - D\rangle
    > \langle\Psi + D\rangle`, TCP-like :math:`(1-\mu)\langle\Delta^\Gamma\rangle >
    \langle\Psi\rangle`; ``margin`` is :math:`(1-\mu)(\mathrm{lhs} - \mathrm{rhs})`, equal to
    the increase (the term is quadratic with :math:`f'(\mu) = -\mathrm{rhs}`, label ``eq49``).

    Raises
    ------
    InputError
        If the nominal channel is not scalar.
    """
    return _condition(*parse_design_protocol(design, protocol), x)


def _condition(d: MPCDesign, p: Protocol, x: Any) -> CostCondition:
    mu = _scalar_mu(d, "perfect_channel_condition")
    qf = _qf(d, p, x)
    if p is Protocol.UDP:
        lhs = (1.0 - mu) * qf(d.Delta_Gamma - d.Delta_Gamma_diag)
        rhs = qf(d.Psi + d.Delta_Gamma_diag)
        label = "eq44 (corrected)"
    else:
        lhs = (1.0 - mu) * qf(d.Delta_Gamma)
        rhs = qf(d.Psi)
        label = "Sec. V-B alpha*=1 (corrected)"
    return CostCondition(
        label=label,
        statement="alpha = 1 increases the expected cost over nominal",
        lhs=lhs,
        rhs=rhs,
        margin=(1.0 - mu) * (lhs - rhs),
    )


def perfect_channel_beats_open_loop(
    design: MPCDesign, protocol: Protocol | str, x: Any = None
) -> CostCondition:
    r"""Whether :math:`\alpha = 1` beats :math:`\alpha\to0`: ``term(1) > term(0) = 0``.

    UDP-like: eq44 as printed, :math:`\langle(I-2\bar\nu)(\Delta^\Gamma - D)\rangle >
    \langle D + \Psi\rangle`; TCP-like: ``eq:g1``, :math:`\langle\Delta^\Gamma(I - 2\bar\nu)
    \rangle > \langle\Psi\rangle`. Valid for any diagonal :math:`\bar\nu`; ``margin`` =
    ``term(1)``. On :math:`[0, 1]` this decides :math:`\alpha^* = 1` (convex or linear term;
    a concave ``f`` has :math:`f(1) < 0` on a scalar channel).
    """
    return _beats(*parse_design_protocol(design, protocol), x)


def _beats(d: MPCDesign, p: Protocol, x: Any) -> CostCondition:
    qf = _qf(d, p, x)
    eye = np.eye(d.Vbar.shape[0])
    if p is Protocol.UDP:
        lhs = qf((eye - 2.0 * d.Vbar) @ (d.Delta_Gamma - d.Delta_Gamma_diag))
        rhs = qf(d.Delta_Gamma_diag + d.Psi)
        label = "eq44 (as printed)"
    else:
        lhs = qf(d.Delta_Gamma @ (eye - 2.0 * d.Vbar))
        rhs = qf(d.Psi)
        label = "eq:g1"
    return CostCondition(
        label=label,
        statement="alpha = 1 gives a larger cost than alpha -> 0",
        lhs=lhs,
        rhs=rhs,
        margin=lhs - rhs,
    )


def cost_increase_table(
    design: MPCDesign,
    x: Any = None,
    protocols: tuple[str, ...] = ("udp", "tcp"),
    rtol: float = 1e-9,
) -> pd.DataFrame:
    """Closed forms of Section V against direct differences of expected costs.

    Parameters
    ----------
    design : MPCDesign
        The design.
    x : array_like (n,) or None
        State; ``None`` for the expectation over the initial state.
    protocols : tuple of str
        Protocols to include.
    rtol : float
        Relative tolerance of the ``agree`` column.

    Returns
    -------
    pandas.DataFrame
        One row per quantity: ``protocol``, ``quantity``, ``label``, ``alpha``, ``closed_form``,
        ``direct`` (``expected_cost(protocol, x, alpha) - expected_cost(protocol, x)``, or the
        cost difference the condition decides), ``abs_error``, ``agree``. Conditions that
        need a scalar nominal channel are omitted otherwise; the stationary row is omitted for
        a linear term.
    """
    d = ensure_instance("design", design, MPCDesign)
    rtol = as_float("rtol", rtol, minimum=0.0)
    if isinstance(protocols, str):
        protocols = (protocols,)
    parsed = [as_protocol(name) for name in protocols]
    rows: list[dict[str, Any]] = []

    def add(p: Protocol, quantity: str, label: str, alpha: float, cf: float, direct: float) -> None:
        err = abs(cf - direct)
        rows.append(
            {
                "protocol": str(p),
                "quantity": quantity,
                "label": label,
                "alpha": alpha,
                "closed_form": cf,
                "direct": direct,
                "abs_error": err,
                "agree": bool(err <= rtol * max(1.0, abs(direct))),
            }
        )

    scalar = bool(np.all(d.plant.delivery == d.plant.delivery[0]))
    for p in parsed:
        lab0 = "eq39" if p is Protocol.UDP else "Sec. V-B alpha*->0"
        add(
            p,
            "increase, alpha -> 0",
            lab0,
            0.0,
            _open_loop(d, p, x),
            _direct(d, p, x, 0.0),
        )
        lab1 = "Sec. V-A alpha*=1" if p is Protocol.UDP else "Sec. V-B alpha*=1"
        add(
            p,
            "increase, alpha = 1",
            lab1,
            1.0,
            _perfect(d, p, x),
            _direct(d, p, x, 1.0),
        )
        t = scalar_attack_term(d, p, x)
        s = t.stationary_point
        if s is not None:
            if p is Protocol.UDP and t.curvature() == "concave":
                q, lab = "increase, alpha_max (maximiser)", "Sec. V-A alpha_max"
            elif p is Protocol.UDP:
                q, lab = "increase, stationary point (minimiser)", "eq24 (convex f)"
            else:
                q, lab = "increase, alpha_min (minimiser)", "alpha_min (after thm2)"
            add(p, q, lab, float(s), _stationary(d, p, x), _direct(d, p, x, float(s)))
        c = _beats(d, p, x)
        cost1 = d._expected_cost(p, x, 1.0) - d._expected_cost(p, x, 0.0)
        add(
            p, "condition: alpha=1 beats alpha->0 (margin = term(1))", c.label, 1.0, c.margin, cost1
        )
        if scalar:
            c2 = _condition(d, p, x)
            add(
                p,
                "condition: alpha=1 increases the cost (margin = increase)",
                c2.label,
                1.0,
                c2.margin,
                _direct(d, p, x, 1.0),
            )
    return pd.DataFrame(rows)
