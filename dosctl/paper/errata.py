r"""Errata of Sections IV-V of the paper, each with a numeric witness computed live.

:func:`errata` evaluates every closed form of "IID Attack Construction" and "Cost Increase
Analysis" **as printed** (literally: :math:`X^\top F^\top G^{-1}(\cdot)G^{-1}FX`, the printed
gains, signs and candidate sets) against direct evaluation of the paper's expected cost
(:meth:`MPCDesign.expected_cost` / :meth:`MPCDesign.attack_quadratic`, dense grids, finite
differences) on real instances, and reports the corrected form. Rows whose printed form holds
are kept (``status = "holds"``) so the table is a complete audit.

Instances
---------
* the paper system (``dosctl.load_system()``): channel ``shared`` (:math:`\mu = 0.7`) and
  ``independent`` (``diag(0.7, 0.01)``), state ``x_mean = (1, 1)``; or the ``design``/``x``
  given to :func:`errata` in their place;
* the paper plant with another scalar delivery (:func:`paper_variant`) where an erratum needs
  a regime (``mu = 0.6`` for eq44, ``0.3`` for the TCP-like condition, ``0.9`` for lem1);
* fixtures found by search (:data:`FIXTURES`, :func:`fixture_design`): a concave UDP-like
  plant (concavity is rare: about 20 % of random 2x2 plants at a random state, and never on
  the paper plant at its weights) and an independent-channel TCP-like plant with all
  :math:`\mu_i > 1/2`; search: ``rng = np.random.default_rng(seed)``,
  ``A = round(0.7 * rng.normal(size=(2, 2)), 1)``, ``B = round(rng.normal(size=(2, 2)), 1)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import pandas as pd

from .._validate import FloatArray, as_vector, ensure_instance
from ..attacks.cost_increase import open_loop_increase, perfect_channel_increase
from ..attacks.iid import iid_attack, scalar_attack_term
from ..config import load_system
from ..design import MPCDesign, prediction_matrices
from ..detection import DetectionRegion
from ..errors import InputError
from ..plant import NetworkedPlant, reachability_rank
from ..protocols import Protocol, as_protocol

__all__ = ["FIXTURES", "errata", "fixture_design", "paper_variant", "printed"]

#: Fixture plants found by search (module notes). Matrices as stored; every witness number is
#: recomputed from them.
FIXTURES: dict[str, dict[str, Any]] = {
    "concave-udp": {
        "seed": 3927,
        "A": [[-0.8, -0.7], [-0.7, 0.5]],
        "B": [[0.4, 0.9], [-1.2, -1.9]],
        "delivery": 0.9,
        "horizon": 3,
        "Psi": 0.01,
        "x": [1.0, 1.0],
        "why": "shared channel, UDP-like f concave at x with alpha_max inside [0, 1]",
    },
    "tcp-independent-above-half": {
        "seed": 2152,
        "A": [[-0.3, -0.8], [-0.3, -1.3]],
        "B": [[0.1, -0.1], [-1.5, -1.3]],
        "delivery": [0.6, 0.9],
        "horizon": 3,
        "Psi": 0.01,
        "x": [1.0, 1.0],
        "why": "independent channels with every mu_i > 1/2 and TCP-like g(1) > 0",
    },
}

_RTOL = 1e-8


def fixture_design(name: str) -> tuple[MPCDesign, FloatArray]:
    """Build a fixture of :data:`FIXTURES`: ``Q = Omega = I``, ``Psi = psi I``, noise 0.01 I.

    Returns
    -------
    (MPCDesign, ndarray)
        The design and the witness state.
    """
    if name not in FIXTURES:
        raise InputError(f"name must be one of {sorted(FIXTURES)}; found {name!r}")
    f = FIXTURES[name]
    A = np.array(f["A"], dtype=float)
    B = np.array(f["B"], dtype=float)
    n, m = B.shape
    sys = control.ss(A, B, np.eye(n), np.zeros((n, m)), True)
    x = np.array(f["x"], dtype=float)
    plant = NetworkedPlant(sys, f["delivery"], 0.01 * np.eye(n), x_mean=x)
    design = MPCDesign(plant, f["horizon"], np.eye(n), np.eye(n), f["Psi"] * np.eye(m))
    return design, x


def paper_variant(delivery: float, design: MPCDesign | None = None) -> MPCDesign:
    """The paper system's shared-channel design (or ``design``) with another scalar delivery."""
    base = load_system().designs["shared"] if design is None else design
    plant = base.plant.with_delivery(float(delivery))
    return MPCDesign(plant, base.horizon, base.Q, base.Omega, base.Psi)


# ------------------------------------------------------------------ printed forms (literal)
@dataclass(frozen=True)
class _Printed:
    """The paper's forms evaluated literally, with the paper's ``G^{-1}`` on both sides."""

    design: MPCDesign
    protocol: Protocol
    x: FloatArray

    @property
    def G(self) -> FloatArray:
        return self.design.gain(self.protocol)

    def form(self, M: FloatArray, G: FloatArray | None = None) -> float:
        """``X'F'G^{-1} M G^{-1} F X`` exactly as printed."""
        Gi = np.linalg.inv(self.G if G is None else G)
        F = self.design.F
        return float(self.x @ F.T @ Gi @ M @ Gi @ F @ self.x)

    def left(self, M: FloatArray) -> float:
        """``X'F'G^{-1} M F X`` as printed (eq39-like forms)."""
        Gi = np.linalg.inv(self.G)
        F = self.design.F
        return float(self.x @ F.T @ Gi @ M @ F @ self.x)

    @property
    def eye(self) -> FloatArray:
        return np.eye(self.G.shape[0])

    def f(self, a: float) -> float:
        """eq:f-UDP."""
        d = self.design
        D = d.Delta_Gamma_diag
        M = a * (a * d.Delta_Gamma + (1 - a) * D + d.Psi - 2 * self.G)
        return self.form(M)

    def f1(self, a: float) -> float:
        """eq:firstderiv."""
        d = self.design
        D = d.Delta_Gamma_diag
        return self.form(2 * a * d.Delta_Gamma + (1 - 2 * a) * D + d.Psi - 2 * self.G)

    def f2(self) -> float:
        """eq:secondderiv."""
        d = self.design
        return 2 * self.form(d.Delta_Gamma - d.Delta_Gamma_diag)

    def h_udp(self) -> float:
        d = self.design
        return self.form(d.Delta_Gamma - d.Delta_Gamma_diag)

    def alpha_max(self) -> float:
        """eq24."""
        d = self.design
        return 0.5 / self.h_udp() * self.form(2 * self.G - d.Psi - d.Delta_Gamma_diag)

    def g(self, a: float) -> float:
        """eq:g-TCP."""
        d = self.design
        return -self.form(a * (d.Delta_Gamma @ (2 * d.Vbar - a * self.eye) + d.Psi))

    def g1(self, a: float) -> float:
        """eq32."""
        d = self.design
        return -self.form(d.Delta_Gamma @ (2 * d.Vbar - 2 * a * self.eye) + d.Psi)

    def g2(self) -> float:
        """eq:second-deriv-TCP."""
        return 2 * self.form(self.design.Delta_Gamma)

    def alpha_min(self) -> float:
        """alpha_min after thm2, with the printed G_G inside and h_TCP with G_F."""
        d = self.design
        GG = d.gain(Protocol.UDP)
        GF = d.gain(Protocol.TCP)
        h_tcp = self.form(d.Delta_Gamma, GF)
        return 0.5 / h_tcp * self.form(2 * d.Delta_Gamma @ d.Vbar + d.Psi, GG)

    def g_at_1(self) -> float:
        """eq:g1."""
        d = self.design
        return self.form(d.Delta_Gamma @ (self.eye - 2 * d.Vbar) - d.Psi)

    def f_at_1(self) -> float:
        """Sec. V-A, E[J^1] minus its constant."""
        d = self.design
        D = d.Delta_Gamma_diag
        return self.form((self.eye - 2 * d.Vbar) @ (d.Delta_Gamma - D)) - self.form(D + d.Psi)

    def eq44(self) -> tuple[float, float]:
        d = self.design
        D = d.Delta_Gamma_diag
        return self.form((self.eye - 2 * d.Vbar) @ (d.Delta_Gamma - D)), self.form(D + d.Psi)

    def open_loop(self) -> float:
        """eq39 / Sec. V-B alpha*->0: X'F'G^{-1} Vbar F X."""
        return self.left(self.design.Vbar)

    def udp_perfect_increase(self, scalar: float | None) -> float:
        """Sec. V-A alpha*=1 increase; ``(Vbar - 2I)`` read as ``scalar`` or moved inside."""
        d = self.design
        first = self.form(d.Delta_Gamma + d.Psi)
        if scalar is not None:
            return first + scalar * self.left(self.eye)
        return first + self.left(d.Vbar - 2 * self.eye)

    def alpha_max_increase(self) -> float:
        """Sec. V-A alpha_max increase as printed (``+ h^{-1}/4 (...)^2``)."""
        d = self.design
        inner = self.form(2 * self.G - d.Psi - d.Delta_Gamma_diag)
        return self.open_loop() + 0.25 / self.h_udp() * inner**2

    def tcp_perfect_increase(self) -> float:
        """Sec. V-B alpha*=1 increase: g(1) + X'F'G^{-1} Vbar F X."""
        return self.g_at_1() + self.open_loop()

    def lem1_f1_at_1(self) -> float:
        """Proof of lem1: f'(1) = <2(I - Vbar)Delta - Psi - (3I - 2Vbar) D>."""
        d = self.design
        D = d.Delta_Gamma_diag
        return self.form(
            2 * (self.eye - d.Vbar) @ d.Delta_Gamma - d.Psi - (3 * self.eye - 2 * d.Vbar) @ D
        )

    def eq49(self) -> float:
        d = self.design
        return -self.form(d.Psi + d.Delta_Gamma_diag)


def printed(design: MPCDesign, protocol: Protocol | str, x: Any) -> _Printed:
    """The paper's closed forms evaluated literally at state ``x`` (for witnesses)."""
    return _Printed(design, as_protocol(protocol), as_vector("x", x, design.plant.n))


# --------------------------------------------------------------------------- direct values
def _direct_term(design: MPCDesign, p: Protocol, x: Any, alpha: FloatArray | float) -> Any:
    """Attack term from the cost quadratic (independent of the closed forms)."""
    q = design.attack_quadratic(p, x)
    a = np.asarray(alpha, dtype=float)
    return q.H.sum() * a * a + q.c.sum() * a


def _fd1(design: MPCDesign, p: Protocol, x: Any, a: float, h: float = 1e-3) -> float:
    def cost(t: float) -> float:
        return design.expected_cost(p, x, t)

    return (cost(a + h) - cost(a - h)) / (2 * h)


def _fd1_left(design: MPCDesign, p: Protocol, x: Any, a: float, h: float = 1e-3) -> float:
    """One-sided second-order difference (exact for a quadratic), staying inside [0, 1]."""

    def cost(t: float) -> float:
        return design.expected_cost(p, x, t)

    return (3 * cost(a) - 4 * cost(a - h) + cost(a - 2 * h)) / (2 * h)


def _fd2(design: MPCDesign, p: Protocol, x: Any, a: float, h: float = 1e-2) -> float:
    def cost(t: float) -> float:
        return design.expected_cost(p, x, t)

    return (cost(a + h) - 2 * cost(a) + cost(a - h)) / (h * h)


def _grid(lo: float, hi: float, n: int = 10001) -> FloatArray:
    return np.linspace(lo, hi, n)


def _close(a: float, b: float, rtol: float = _RTOL) -> bool:
    return abs(a - b) <= rtol * max(1.0, abs(a), abs(b))


def _fmt(v: float) -> str:
    """Six significant digits; rounding noise (|v| < 1e-9) prints as zero on every machine."""
    if v == 0.0:
        return "0"
    if abs(v) < 1e-9:
        return "0 (|.| < 1e-9)"
    return f"{v:.6g}"


def _xs(x: FloatArray) -> str:
    return np.array2string(np.asarray(x), precision=4, separator=", ")


# ------------------------------------------------------------------------------- the table
@dataclass
class _Ctx:
    main: MPCDesign
    main_x: FloatArray
    main_name: str
    indep: MPCDesign
    indep_x: FloatArray
    indep_name: str
    region: DetectionRegion


def _row(
    label: str,
    status: str,
    printed_text: str,
    corrected: str,
    witness: str,
    fails: bool,
    instance: str,
) -> dict[str, Any]:
    return {
        "label": label,
        "status": status,
        "as printed": printed_text,
        "corrected": corrected,
        "witness": witness,
        "printed fails on witness": bool(fails),
        "instance": instance,
    }


def _holds_row(
    label: str, printed_text: str, pv: float, dv: float, what: str, x: FloatArray, inst: str
) -> dict[str, Any]:
    ok = _close(pv, dv, 1e-6)
    return _row(
        label,
        "holds" if ok else "erratum",
        printed_text,
        "(as printed)" if ok else "see witness",
        f"printed {_fmt(pv)} vs {what} {_fmt(dv)} at x={_xs(x)}",
        not ok,
        inst,
    )


def _rows_iv_udp(c: _Ctx) -> list[dict[str, Any]]:
    d, x, inst = c.main, c.main_x, c.main_name
    U = Protocol.UDP
    P = printed(d, U, x)
    rows = []
    a = 0.6
    rows.append(
        _holds_row(
            "eq:f-UDP",
            r"f(\alpha)=X'F'G_G^{-1}\alpha(\alpha\Delta^\Gamma+(1-\alpha)(I\odot\Delta^\Gamma)"
            r"+\Psi-2G_G)G_G^{-1}FX",
            P.f(a),
            float(_direct_term(d, U, x, a)),
            f"direct E[J](alpha={a}) - const",
            x,
            inst,
        )
    )
    # independent channels: G not symmetric
    di, xi = c.indep, c.indep_x
    Pi = printed(di, U, xi)
    pv, dv = Pi.f(a), float(_direct_term(di, U, xi, a))
    Gs = float(np.abs(di.gain(U) - di.gain(U).T).max())
    fails = not _close(pv, dv)
    rows.append(
        _row(
            "eq:f-UDP, eq:g-TCP, eq:31, eq24 (independent nominal channels)",
            "erratum" if fails else "holds",
            r"X'F'G^{-1}(\cdot)G^{-1}FX",
            r"X'F'G^{-\top}(\cdot)G^{-1}FX=\Upsilon^{*\top}(\cdot)\Upsilon^*; the printed form "
            r"needs G symmetric, i.e. a scalar nominal channel \bar\nu=\mu I",
            f"f({a}): printed {_fmt(pv)} vs direct {_fmt(dv)} at x={_xs(xi)}; "
            f"max|G_G - G_G'| = {_fmt(Gs)}",
            fails,
            c.indep_name,
        )
    )
    rows.append(
        _holds_row(
            "eq:firstderiv",
            r"f'(\alpha)=\Upsilon^{*\top}(2\alpha\Delta^\Gamma+(1-2\alpha)(I\odot\Delta^\Gamma)"
            r"+\Psi-2G_G)\Upsilon^*",
            P.f1(a),
            _fd1(d, U, x, a),
            f"central difference of E[J] at alpha={a}",
            x,
            inst,
        )
    )
    f2p, f2d = P.f2(), _fd2(d, U, x, a)
    r = _holds_row(
        "eq:secondderiv",
        r"f''(\alpha)=2\Upsilon^{*\top}(\Delta^\Gamma-I\odot\Delta^\Gamma)\Upsilon^*<0",
        f2p,
        f2d,
        "second difference of E[J]",
        x,
        inst,
    )
    r["corrected"] = (
        "(as printed; '< 0' is the concavity assumption of lem5, not a fact: "
        f"f'' = {_fmt(f2d)} here)"
    )
    rows.append(r)
    # eq24 on the concave fixture
    dc, xc = fixture_design("concave-udp")
    Pc = printed(dc, U, xc)
    grid = _grid(0.0, 1.0)
    vals = _direct_term(dc, U, xc, grid)
    am_grid = float(grid[int(np.argmax(vals))])
    rows.append(
        _row(
            "eq24",
            "holds" if abs(Pc.alpha_max() - am_grid) <= 2e-4 else "erratum",
            r"\alpha_{max}=\frac12 h_{UDP}^{-1}X'F'G_G^{-1}(2G_G-\Psi-I\odot\Delta^\Gamma)"
            r"G_G^{-1}FX",
            "(as printed, for a concave f)",
            f"printed alpha_max {_fmt(Pc.alpha_max())} vs argmax of direct E[J] on a 10^4 grid "
            f"of [0, 1]: {_fmt(am_grid)} at x={_xs(xc)}",
            abs(Pc.alpha_max() - am_grid) > 2e-4,
            "fixture concave-udp",
        )
    )
    # alpha_max < mu - 1/2
    tc = scalar_attack_term(dc, U, xc)
    mu = float(dc.plant.delivery[0])
    am = float(tc.alpha_max) if tc.alpha_max is not None else float("nan")
    rows.append(
        _row(
            "lem5 (feasibility of alpha_max)",
            "note",
            r"the \alpha_{max} construction ... allows the attacker to operate away from the "
            r"boundary",
            r"scalar channel: \alpha_{max}=\mu-\langle\Psi+I\odot\Delta^\Gamma\rangle/"
            r"(2|h_{UDP}|)<\mu-1/2 (|h_{UDP}|<\langle I\odot\Delta^\Gamma\rangle since "
            r"\Delta^\Gamma\succ0), so \alpha_{max}\in C(\mu,\epsilon) needs \epsilon>1/2; with "
            r"\epsilon=0.1 Theorem 1 reduces to the bounds",
            f"alpha_max {_fmt(am)} < mu - 1/2 = {_fmt(mu - 0.5)} at x={_xs(xc)}",
            False,
            "fixture concave-udp",
        )
    )
    # Theorem 1 on the paper system: value, not argmax; indicator gives f(0)
    lo, hi = (float(b[0]) for b in c.region.bounds)
    t = scalar_attack_term(d, U, x)
    s = t.stationary_point
    s_in = s is not None and lo <= s <= hi
    ind = float(P.f(s if s_in and s is not None else 0.0))
    printed_star = max(P.f(lo), P.f(hi), ind)
    att = iid_attack(d, U, x, c.region)
    rows.append(
        _row(
            "thm1",
            "erratum",
            r"\alpha^*_{UDP}=\max\{f(\min C),f(\max C),f(1_C(\alpha_{max})\alpha_{max})\}",
            r"\alpha^*_{UDP}=\arg\max f over the feasible candidates \{\min C,\max C\}\cup"
            r"\{\alpha_{max}: f concave, \alpha_{max}\in C\}",
            f"printed gives the value {_fmt(printed_star)} (f(1_C(alpha_s) alpha_s) = f(0) = "
            f"{_fmt(ind)} since the stationary point {_fmt(s if s is not None else np.nan)} is "
            f"outside C = [{_fmt(lo)}, {_fmt(hi)}]; 0 is infeasible); correct alpha* = "
            f"{_fmt(float(att.alpha))} with f(alpha*) = {_fmt(att.value)} at x={_xs(x)}",
            not _close(printed_star, float(att.alpha)),
            inst,
        )
    )
    # lem5 indicator on the concave fixture with a narrow region
    reg = DetectionRegion(mu, 0.1)
    lo2, hi2 = (float(b[0]) for b in reg.bounds)
    in2 = lo2 <= am <= hi2
    printed_max = max(Pc.f(lo2), Pc.f(hi2), Pc.f(am if in2 else 0.0))
    att2 = iid_attack(dc, U, xc, reg)
    rows.append(
        _row(
            "lem5 (eq:concave_sol)",
            "erratum",
            r"\max f=\max\{f(\min C),f(\max C),f(1_C(\alpha_{max})\alpha_{max})\}",
            r"\max f=\max\{f(\min C),f(\max C)\} if \alpha_{max}\notin C, f(\alpha_{max}) "
            r"otherwise; the indicator form evaluates f(0), and 0\notin C in general",
            f"alpha_max {_fmt(am)} outside C = [{_fmt(lo2)}, {_fmt(hi2)}]: printed max "
            f"{_fmt(printed_max)} (= f(0)) vs true max over C {_fmt(att2.value)} at alpha = "
            f"{_fmt(float(att2.alpha))}, x={_xs(xc)}",
            not _close(printed_max, att2.value),
            "fixture concave-udp, C(0.9, 0.1)",
        )
    )
    # lem2 holds
    grid = _grid(lo, hi)
    vals = _direct_term(d, U, x, grid)
    gm = float(vals.max())
    end = max(float(_direct_term(d, U, x, lo)), float(_direct_term(d, U, x, hi)))
    rows.append(
        _row(
            "lem2",
            "holds" if _close(gm, end) else "erratum",
            r"f convex or linear on C \Rightarrow \max f=\max\{f(\min C),f(\max C)\}",
            "(statement as printed; the proof's displayed inequalities are the contradiction "
            "hypothesis, not convexity)",
            f"{t.curvature()} f: max over a 10^4 grid of C {_fmt(gm)} vs max of the bounds "
            f"{_fmt(end)} at x={_xs(x)}",
            not _close(gm, end),
            inst,
        )
    )
    return rows


def _rows_lem1(c: _Ctx) -> list[dict[str, Any]]:
    U = Protocol.UDP
    rows = []
    d, x = c.main, c.main_x
    P = printed(d, U, x)
    mu = float(d.plant.delivery[0])
    rows.append(
        _holds_row(
            "eq49",
            r"f'(\mu)=-X'F'G_G^{-1}(\Psi+I\odot\Delta^\Gamma)G_G^{-1}FX",
            P.eq49(),
            _fd1(d, U, x, mu),
            "central difference of E[J] at alpha=mu",
            x,
            c.main_name,
        )
    )
    # (a) f'(1) expression; (b) f'(1) = 0 at some x != 0; (c) argmin over [0, 1] is 1
    L = d.law_matrix(U)
    D = d.Delta_Gamma_diag
    K = 2 * d.Delta_Gamma - D + d.Psi - 2 * d.gain(U)
    M = L.T @ K @ L
    M = 0.5 * (M + M.T)
    ev, V = np.linalg.eigh(M)
    # fix the eigenvectors' signs (LAPACK builds may differ): first nonzero entry positive
    V = V * np.where(V[np.argmax(np.abs(V) > 1e-12, axis=0), range(V.shape[1])] < 0, -1, 1)
    if ev[0] < 0 < ev[-1]:
        xz = np.sqrt(ev[-1]) * V[:, 0] + np.sqrt(-ev[0]) * V[:, -1]
        xz = xz / np.linalg.norm(xz)
        fz = _fd1_left(d, U, xz, 1.0)
        zero_txt = (
            f"f'(1) = {_fmt(fz)} at x={_xs(xz)} (A != 0, B = I), against the proof's claim "
            "that f'(1) = 0 needs A = 0"
        )
    else:
        zero_txt = "f'(1) keeps one sign on this instance"
    f1p = P.lem1_f1_at_1()
    f1d = _fd1_left(d, U, x, 1.0)
    dv = paper_variant(0.9, None)
    xv = dv.plant.x_mean
    grid = _grid(0.0, 1.0)
    vals = _direct_term(dv, U, xv, grid)
    amin = float(grid[int(np.argmin(vals))])
    fder1 = _fd1_left(dv, U, xv, 1.0)
    rows.append(
        _row(
            "lem1",
            "erratum",
            r"\min_{a\in[0,1)}f(a)\le\min\{f(1),f(\mu)\}; proof: f'(1)=0 only if A=0, so "
            r"\alpha=1 is not a minimiser",
            r"\inf_{[0,1)}f<f(\mu) (since f'(\mu)=-\langle\Psi+I\odot\Delta^\Gamma\rangle<0, "
            r"eq49), but \alpha=1 CAN minimise f on [0,1] (a boundary minimiser needs no "
            r"f'(1)=0; then the min over [0,1) does not exist), and f'(1)=0 is a scalar "
            r"equation that holds on a cone of states of almost any plant",
            f"printed f'(1) expression {_fmt(f1p)} vs difference of E[J] {_fmt(f1d)} at "
            f"x={_xs(x)} (holds); {zero_txt}; paper plant with mu = 0.9: argmin of direct E[J] "
            f"over a 10^4 grid of [0, 1] is {_fmt(amin)}, f'(1) = {_fmt(fder1)} < 0",
            amin == 1.0,
            f"{c.main_name}; paper plant mu = 0.9",
        )
    )
    return rows


def _rows_iv_tcp(c: _Ctx) -> list[dict[str, Any]]:
    d, x, inst = c.main, c.main_x, c.main_name
    T = Protocol.TCP
    P = printed(d, T, x)
    rows = []
    a = 0.6
    rows.append(
        _holds_row(
            "eq:g-TCP",
            r"g(\alpha)=-X'F'G_F^{-1}\alpha(\Delta^\Gamma(2\bar\nu-\alpha I)+\Psi)G_F^{-1}FX",
            P.g(a),
            float(_direct_term(d, T, x, a)),
            f"direct E[J](alpha={a}) - const",
            x,
            inst,
        )
    )
    rows.append(
        _holds_row(
            "eq32",
            r"g'(\alpha)=-X'F'G_F^{-1}(\Delta^\Gamma(2\bar\nu-2\alpha I)+\Psi)G_F^{-1}FX",
            P.g1(a),
            _fd1(d, T, x, a),
            f"central difference of E[J] at alpha={a}",
            x,
            inst,
        )
    )
    rows.append(
        _holds_row(
            "eq:second-deriv-TCP",
            r"g''(\alpha)=2X'F'G_F^{-1}\Delta^\Gamma G_F^{-1}FX",
            P.g2(),
            _fd2(d, T, x, a),
            "second difference of E[J]",
            x,
            inst,
        )
    )
    grid = _grid(0.0, 1.0)
    vals = _direct_term(d, T, x, grid)
    amin_grid = float(grid[int(np.argmin(vals))])
    amin_p = P.alpha_min()
    amin_c = scalar_attack_term(d, T, x).alpha_min
    rows.append(
        _row(
            "alpha_min (after thm2)",
            "erratum",
            r"\alpha_{min}=\frac12 h_{TCP}^{-1}X'F'G_G^{-1}(2\Delta^\Gamma\bar\nu+\Psi)"
            r"G_G^{-1}FX",
            r"\alpha_{min}=\frac12 h_{TCP}^{-1}X'F'G_F^{-1}(2\Delta^\Gamma\bar\nu+\Psi)"
            r"G_F^{-1}FX (=\mu+\langle\Psi\rangle/(2h_{TCP})>\mu for \bar\nu=\mu I)",
            f"printed {_fmt(amin_p)} vs corrected {_fmt(float(amin_c or np.nan))} vs argmin of "
            f"direct E[J] on a 10^4 grid of [0, 1] {_fmt(amin_grid)} at x={_xs(x)}",
            abs(amin_p - amin_grid) > 2e-4,
            inst,
        )
    )
    rows.append(
        _holds_row(
            "eq:g1",
            r"g(1)=X'F'G_F^{-1}(\Delta^\Gamma(I-2\bar\nu)-\Psi)G_F^{-1}FX, g(0)=0",
            P.g_at_1(),
            float(_direct_term(d, T, x, 1.0)),
            "direct E[J](alpha=1) - const",
            x,
            inst,
        )
    )
    lo, hi = (float(b[0]) for b in c.region.bounds)
    printed_star = max(P.g(lo), P.g(hi))
    att = iid_attack(d, T, x, c.region)
    rows.append(
        _row(
            "thm2",
            "erratum",
            r"\alpha^*_{TCP}=\max\{g(\min C),g(\max C)\}",
            r"\alpha^*_{TCP}=\arg\max_{\alpha\in\{\min C,\max C\}}g(\alpha) (g convex, lem4; "
            r"the proof cites Lemma 1 where lem2 is meant)",
            f"printed gives the value {_fmt(printed_star)}; correct alpha* = "
            f"{_fmt(float(att.alpha))} (g = {_fmt(att.value)}) on C = [{_fmt(lo)}, {_fmt(hi)}] "
            f"at x={_xs(x)}",
            not _close(printed_star, float(att.alpha)),
            inst,
        )
    )
    # matrix condition vs g(1) > 0, paper plant mu = 0.3
    dv = paper_variant(0.3, None)
    xv = dv.plant.x_mean
    Mm = dv.Delta_Gamma @ (np.eye(dv.Vbar.shape[0]) - 2 * dv.Vbar) - dv.Psi
    lam = float(np.linalg.eigvalsh(0.5 * (Mm + Mm.T)).min())
    g1v = float(_direct_term(dv, T, xv, 1.0))
    gv = _direct_term(dv, T, xv, grid)
    a_star = float(grid[int(np.argmax(gv))])
    inc_main = perfect_channel_increase(d, T, x)
    g1_main = float(_direct_term(d, T, x, 1.0))
    rows.append(
        _row(
            "eq:g1 (alpha*=1 condition), Sec. V-B",
            "erratum",
            r"if \Delta^\Gamma(I-2\bar\nu)\succ\Psi the maximising \alpha is 1 or 0; \alpha^*=1 "
            r"beats \alpha^*\to0 only when \Delta^\Gamma(I-2\bar\nu)\succ\Psi",
            r"on [0,1]: \alpha^*=1 iff g(1)=\langle\Delta^\Gamma(I-2\bar\nu)-\Psi\rangle>0 "
            r"(state dependent); the matrix inequality (on the symmetric part) is sufficient, "
            r"not necessary. The perfect channel raises the cost over nominal iff "
            r"(1-\mu)\langle\Delta^\Gamma\rangle>\langle\Psi\rangle, a different condition",
            f"paper plant mu = 0.3: g(1) = {_fmt(g1v)} > 0 and argmax of direct E[J] over a "
            f"10^4 grid of [0, 1] is {_fmt(a_star)}, yet lambda_min(sym(Delta(I-2Vbar)) - Psi) "
            f"= {_fmt(lam)} < 0 at x={_xs(xv)}; paper system mu = 0.7: g(1) = {_fmt(g1_main)} "
            f"< 0 but the alpha = 1 increase is {_fmt(inc_main)} > 0",
            bool(g1v > 0 and lam < 0),
            "paper plant mu = 0.3; " + inst,
        )
    )
    # Vbar > I/2 => optimal attack 0
    dt, xt = fixture_design("tcp-independent-above-half")
    g1t = float(_direct_term(dt, T, xt, 1.0))
    gtv = _direct_term(dt, T, xt, grid)
    a_t = float(grid[int(np.argmax(gtv))])
    g1s = float(_direct_term(d, T, x, 1.0))
    rows.append(
        _row(
            "Sec. IV-B (nu_bar > I/2 => attack 0)",
            "erratum",
            r"for \bar\nu\succ\frac12 I the optimal attack strategy is \bar\nu^\alpha=0",
            r"true for a scalar channel \mu\ge1/2 on [0,1] (g(1)=\langle(1-2\mu)\Delta^\Gamma-"
            r"\Psi\rangle<0=g(0)); false for independent channels; with a detection region "
            r"not containing 0 the optimum is the better bound",
            f"independent mu = {dt.plant.delivery.tolist()}: g(1) = {_fmt(g1t)} > 0, argmax of "
            f"direct E[J] over a 10^4 grid of [0, 1] is {_fmt(a_t)} at x={_xs(xt)}; scalar "
            f"paper system mu = 0.7: g(1) = {_fmt(g1s)} < 0 (claim holds there)",
            bool(a_t > 0.5),
            "fixture tcp-independent-above-half; " + inst,
        )
    )
    # lem4 proof
    A1 = np.array([[0.0, 1.0], [1.0, 0.0]])
    B1 = np.array([[1.0, 1.0], [0.0, 0.0]])
    _, G1, _ = prediction_matrices(A1, B1, 3)
    lam1 = float(np.linalg.eigvalsh(G1.T @ G1).min())
    A2 = np.eye(2)
    B2 = np.array([[1.0], [0.0]])
    _, G2, _ = prediction_matrices(A2, B2, 3)
    lam2 = float(np.linalg.eigvalsh(G2.T @ G2).min())
    A3 = np.array([[0.0, 0.0], [0.0, 1.0]])
    plant3 = NetworkedPlant(
        control.ss(A3, np.eye(2), np.eye(2), np.zeros((2, 2)), True), 0.7, np.zeros((2, 2))
    )
    d3 = MPCDesign(plant3, 3, np.eye(2), np.eye(2), np.eye(2))
    # x in the null space of A: Phi x = 0, so F x = 0 and g is identically zero
    t3 = scalar_attack_term(d3, T, np.array([1.0, 0.0]))
    rows.append(
        _row(
            "lem4 (proof)",
            "erratum",
            r"reachable (A,B) \Rightarrow rank(\Gamma)=\max\{Nn,Nm\} \Rightarrow "
            r"\Delta^\Gamma\succ0; X_k\ne0 \Rightarrow g''>0",
            r"statement holds: g''=2\langle\Delta^\Gamma\rangle\ge0 always. \Delta^\Gamma\succ0 "
            r"iff rank\Gamma=Nm iff rank B=m (Omega\succ0); reachability is neither necessary "
            r"nor sufficient; strictness needs FX_k\ne0, not X_k\ne0",
            f"Omega = I, N = 3: reachable A=[[0,1],[1,0]], B=[[1,1],[0,0]] (rank of "
            f"[B, AB] = {reachability_rank(A1, B1)}) has lambda_min(Delta^Gamma) = {_fmt(lam1)};"
            f" unreachable A = I, B = [1; 0] (rank {reachability_rank(A2, B2)}) has "
            f"lambda_min = {_fmt(lam2)} > 0; A = diag(0, 1), B = I, x = (1, 0) != 0 gives "
            f"g'' = {_fmt(t3.second_derivative)}",
            bool(lam1 <= 1e-12),
            "constructed plants",
        )
    )
    return rows


def _rows_v(c: _Ctx) -> list[dict[str, Any]]:
    rows = []
    U, T = Protocol.UDP, Protocol.TCP
    d, x, inst = c.main, c.main_x, c.main_name
    di, xi = c.indep, c.indep_x
    # constant of E[J^0_A]
    cfg_const = d.attack_quadratic(U, None).const
    Sx = d.plant.x_cov
    pconst = float(np.trace(Sx @ (d.Q + d.Delta_Phi)) + np.trace(d.Sigma_Xi @ d.Delta_Lambda))
    rows.append(
        _row(
            "Sec. V-A E[J^0_A] (unlabelled)",
            "erratum" if not _close(pconst, cfg_const) else "holds",
            r"E[J^0_A]=tr(\Sigma_X(Q+\Delta^\Phi)+\Sigma_\Xi\Delta^\Lambda)+\max f",
            r"E[J^0_A]=tr((Q+\Delta^\Phi)(\Sigma_X+\bar X\bar X'))+tr(\Sigma_\Xi\Delta^\Lambda)+"
            r"E[f(\alpha^*)] (the mean of X_k is missing; the increases below are conditional on "
            r"X_k, their expectations are tr(\cdot\,E[XX']))",
            f"printed constant {_fmt(pconst)} vs direct {_fmt(cfg_const)} with X_bar = "
            f"{_xs(d.plant.x_mean)}",
            not _close(pconst, cfg_const),
            inst,
        )
    )
    for p, label in ((U, "eq39"), (T, "Sec. V-B alpha*->0")):
        pv_s = printed(d, p, x).open_loop()
        dv_s = d.expected_cost(p, x, 0.0) - d.expected_cost(p, x)
        pv = printed(di, p, xi).open_loop()
        dv = di.expected_cost(p, xi, 0.0) - di.expected_cost(p, xi)
        cf = open_loop_increase(di, p, xi)
        fails = not _close(pv, dv)
        rows.append(
            _row(
                label,
                "erratum" if fails else "holds",
                rf"E[J^0]-E[J^*]=X'F'G_{{{'G' if p is U else 'F'}}}^{{-1}}\bar\nu FX>0",
                r"X'F'G^{-\top}\bar\nu FX=\langle\bar\nu G\rangle (equal to the print only for a "
                r"scalar nominal channel)",
                f"independent channels: printed {_fmt(pv)} vs direct E[J](0) - E[J] {_fmt(dv)} "
                f"(corrected {_fmt(cf)}) at x={_xs(xi)}; shared: printed {_fmt(pv_s)} vs direct "
                f"{_fmt(dv_s)}",
                fails,
                f"{c.indep_name}; {inst}",
            )
        )
    # UDP alpha = 1 cost and increase
    P = printed(d, U, x)
    rows.append(
        _holds_row(
            "Sec. V-A E[J^1] (unlabelled)",
            r"E[J^1]-const=X'F'G_G^{-1}(I-2\bar\nu)(\Delta^\Gamma-I\odot\Delta^\Gamma)G_G^{-1}FX"
            r"-X'F'G_G^{-1}(I\odot\Delta^\Gamma+\Psi)G_G^{-1}FX",
            P.f_at_1(),
            float(_direct_term(d, U, x, 1.0)),
            "direct E[J](1) - const",
            x,
            inst,
        )
    )
    mu = float(d.plant.delivery[0])
    ps = P.udp_perfect_increase(mu - 2.0)
    ds = d.expected_cost(U, x, 1.0) - d.expected_cost(U, x)
    pi = printed(di, U, xi).udp_perfect_increase(None)
    dind = di.expected_cost(U, xi, 1.0) - di.expected_cost(U, xi)
    rows.append(
        _row(
            "Sec. V-A alpha*=1 increase (unlabelled)",
            "erratum",
            r"E[J^1_A]-E[J^*]=X'F'G_G^{-1}(\Delta^\Gamma+\Psi)G_G^{-1}FX+(\bar\nu-2I)"
            r"X'F'G_G^{-1}FX",
            r"X'F'G_G^{-\top}(\Delta^\Gamma+\Psi)G_G^{-1}FX+X'F'G_G^{-\top}(\bar\nu-2I)FX (the "
            r"matrix (\bar\nu-2I) cannot multiply the scalar form; the print is right only read "
            r"as the scalar \mu-2)",
            f"shared: scalar reading (mu-2) {_fmt(ps)} vs direct {_fmt(ds)} at x={_xs(x)}; "
            f"independent: (Vbar-2I) moved inside with G^-1, {_fmt(pi)} vs direct {_fmt(dind)} "
            f"at x={_xs(xi)}",
            True,
            f"{inst}; {c.indep_name}",
        )
    )
    # eq44 on the paper plant with mu = 0.6
    d5 = paper_variant(0.6, None)
    x5 = d5.plant.x_mean
    lhs, rhs = printed(d5, U, x5).eq44()
    inc5 = d5.expected_cost(U, x5, 1.0) - d5.expected_cost(U, x5)
    t5 = scalar_attack_term(d5, U, x5)
    rows.append(
        _row(
            "eq44",
            "erratum",
            r"the cost only increases when X'F'G_G^{-1}(I-2\bar\nu)(\Delta^\Gamma-I\odot"
            r"\Delta^\Gamma)G_G^{-1}FX\ge X'F'G_G^{-1}(I\odot\Delta^\Gamma+\Psi)G_G^{-1}FX>0",
            r"the cost increases iff f(1)>f(\mu), i.e. (1-\mu)\langle\Delta^\Gamma-I\odot"
            r"\Delta^\Gamma\rangle>\langle\Psi+I\odot\Delta^\Gamma\rangle (increase "
            r"(1-\mu)[(1-\mu)h_{UDP}-\langle\Psi+I\odot\Delta^\Gamma\rangle]); eq44 is "
            r"f(1)\ge f(0), the condition for \alpha^*=1 on [0,1] (sufficient, not necessary, "
            r"for an increase)",
            f"paper plant mu = 0.6: eq44 lhs {_fmt(lhs)} < rhs {_fmt(rhs)} (fails) yet the alpha = "
            f"1 increase is {_fmt(inc5)} > 0 (f(1) = {_fmt(float(t5.value(1.0)))}, f(mu) = "
            f"{_fmt(float(t5.value(0.6)))}) at x={_xs(x5)}",
            bool(lhs < rhs and inc5 > 0),
            "paper plant mu = 0.6",
        )
    )
    # alpha_max increase sign
    dc, xc = fixture_design("concave-udp")
    Pc = printed(dc, U, xc)
    tc = scalar_attack_term(dc, U, xc)
    amx = float(tc.alpha_max) if tc.alpha_max is not None else float("nan")
    pinc = Pc.alpha_max_increase()
    dinc = dc.expected_cost(U, xc, amx) - dc.expected_cost(U, xc)
    pf = 0.25 / Pc.h_udp() * Pc.form(2 * Pc.G - dc.Psi - dc.Delta_Gamma_diag) ** 2
    rows.append(
        _row(
            "Sec. V-A alpha_max increase (unlabelled)",
            "erratum",
            r"f(\alpha_{max})=\frac{h_{UDP}^{-1}}4(X'F'G_G^{-1}(2G_G-\Psi-I\odot\Delta^\Gamma)"
            r"G_G^{-1}FX)^2; increase X'F'G_G^{-1}\bar\nu FX+\frac14h_{UDP}^{-1}(\cdot)^2>0",
            r"f(\alpha_{max})=-\frac14h_{UDP}^{-1}(\cdot)^2>0 (h_{UDP}<0); increase "
            r"X'F'G_G^{-\top}\bar\nu FX-\frac14h_{UDP}^{-1}(\cdot)^2, which exceeds the "
            r"\alpha\to0 increase",
            f"printed increase {_fmt(pinc)} (printed f(alpha_max) {_fmt(pf)}) vs direct "
            f"E[J](alpha_max) - E[J] {_fmt(dinc)} (f(alpha_max) = {_fmt(float(tc.value(amx)))}), "
            f"alpha_max = {_fmt(amx)}, x={_xs(xc)}",
            not _close(pinc, dinc),
            "fixture concave-udp",
        )
    )
    # TCP alpha = 1 increase (holds, scalar)
    PT = printed(d, T, x)
    rows.append(
        _holds_row(
            "Sec. V-B alpha*=1 increase (unlabelled)",
            r"E[J^1]-E[J^*]=X'F'G_F^{-1}(\Delta^\Gamma(I-2\bar\nu)-\Psi)G_F^{-1}FX+X'F'G_F^{-1}"
            r"\bar\nu FX",
            PT.tcp_perfect_increase(),
            d.expected_cost(T, x, 1.0) - d.expected_cost(T, x),
            "direct E[J](1) - E[J]",
            x,
            inst,
        )
    )
    return rows


def errata(design: MPCDesign | None = None, x: Any = None) -> pd.DataFrame:
    """The errata table of Sections IV-V, every witness computed now.

    Parameters
    ----------
    design : MPCDesign, optional
        Instance for the rows that hold on any design (default: the paper system's shared
        channel). With a design whose nominal means differ across inputs it also serves the
        independent-channel rows; otherwise those use the paper's ``independent`` channel.
        Regime-specific rows always use their fixtures (see the ``instance`` column).
    x : array_like (n,), optional
        Witness state (default: the design's ``x_mean``).

    Returns
    -------
    pandas.DataFrame
        Columns ``label`` (equation label or lemma), ``status`` (``"erratum"``, ``"holds"``,
        ``"note"``), ``as printed``, ``corrected``, ``witness``, ``printed fails on witness``,
        ``instance``.
    """
    cfg = load_system()
    if design is None:
        main = cfg.designs["shared"]
        main_name = "paper system (shared, mu = 0.7)"
    else:
        main = ensure_instance("design", design, MPCDesign)
        main_name = "given design"
    main_x = main.plant.x_mean.copy() if x is None else as_vector("x", x, main.plant.n)
    if not np.any(main_x):
        raise InputError("x must be a nonzero state for the witnesses; found x = 0")
    uniform = bool(np.all(main.plant.delivery == main.plant.delivery[0]))
    if design is not None and not uniform:
        indep, indep_x, indep_name = main, main_x, main_name
        mu0 = float(np.mean(main.plant.delivery))
        main = paper_variant(mu0, main)
        main_name = f"given design with scalar delivery {mu0:g}"
    else:
        indep = cfg.designs["independent"]
        indep_x = indep.plant.x_mean.copy()
        indep_name = "paper system (independent, diag(0.7, 0.01))"
    mu = float(main.plant.delivery[0])
    eps = cfg.epsilon["shared"]
    region = DetectionRegion(mu, float(eps) if isinstance(eps, float) else float(eps[0]))
    ctx = _Ctx(main, main_x, main_name, indep, indep_x, indep_name, region)
    builders: list[Callable[[_Ctx], list[dict[str, Any]]]] = [
        _rows_iv_udp,
        _rows_lem1,
        _rows_iv_tcp,
        _rows_v,
    ]
    rows: list[dict[str, Any]] = []
    for b in builders:
        rows.extend(b(ctx))
    return pd.DataFrame(rows)
