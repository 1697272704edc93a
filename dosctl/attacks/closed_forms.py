r"""Closed forms of the IID attack term (Section IV of the paper, "IID Attack Construction").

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

The optimal attack built on these closed forms is :mod:`dosctl.attacks.iid`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._validate import FloatArray, as_float_array, as_vector, ensure_instance
from ..errors import InputError
from ..model.design import AttackQuadratic, MPCDesign
from ..model.protocols import Protocol, as_protocol

__all__ = [
    "CURVATURE_RTOL",
    "Curvature",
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
    "quadratic_form",
    "scalar_attack_term",
]

#: Curvature class of the scalar attack term.
Curvature = Literal["concave", "convex", "linear"]

#: Relative tolerance of the curvature test: ``|f''| <= CURVATURE_RTOL * scale`` is "linear",
#: with ``scale = 2 (<Delta^Gamma> + <I o Delta^Gamma>)`` (UDP-like) or
#: ``2 <Delta^Gamma>`` (TCP-like), the sizes of the two terms whose difference is ``f''``.
CURVATURE_RTOL = 1e-9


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
