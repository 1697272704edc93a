r"""Errata of Section IV-B (TCP-like IID attacks): ``eq:g-TCP`` to ``thm2``, ``lem4``."""

from __future__ import annotations

from typing import Any

import control
import numpy as np

from ...attacks.cost_increase import perfect_channel_increase
from ...attacks.iid import iid_attack, scalar_attack_term
from ...model.design import MPCDesign, prediction_matrices
from ...model.plant import NetworkedPlant, reachability_rank
from ...model.protocols import Protocol
from ..fixtures import fixture_design, paper_variant, printed
from .check import Check, Context, holds_row, row
from .witness import close, direct_term, fd1, fd2, fmt, grid_points, xs

__all__ = ["CHECKS"]


def g_tcp(c: Context) -> dict[str, Any]:
    """eq:g-TCP: the TCP-like attack term g against the expected cost."""
    d, x, inst = c.main, c.main_x, c.main_name
    T = Protocol.TCP
    P = printed(d, T, x)
    a = 0.6
    return holds_row(
        "eq:g-TCP",
        r"g(\alpha)=-X'F'G_F^{-1}\alpha(\Delta^\Gamma(2\bar\nu-\alpha I)+\Psi)G_F^{-1}FX",
        P.g(a),
        float(direct_term(d, T, x, a)),
        f"direct E[J](alpha={a}) - const",
        x,
        inst,
    )


def g_first_derivative(c: Context) -> dict[str, Any]:
    """eq32: g' against a central difference."""
    d, x, inst = c.main, c.main_x, c.main_name
    T = Protocol.TCP
    P = printed(d, T, x)
    a = 0.6
    return holds_row(
        "eq32",
        r"g'(\alpha)=-X'F'G_F^{-1}(\Delta^\Gamma(2\bar\nu-2\alpha I)+\Psi)G_F^{-1}FX",
        P.g1(a),
        fd1(d, T, x, a),
        f"central difference of E[J] at alpha={a}",
        x,
        inst,
    )


def g_second_derivative(c: Context) -> dict[str, Any]:
    """eq:second-deriv-TCP: g'' against a second difference."""
    d, x, inst = c.main, c.main_x, c.main_name
    T = Protocol.TCP
    P = printed(d, T, x)
    a = 0.6
    return holds_row(
        "eq:second-deriv-TCP",
        r"g''(\alpha)=2X'F'G_F^{-1}\Delta^\Gamma G_F^{-1}FX",
        P.g2(),
        fd2(d, T, x, a),
        "second difference of E[J]",
        x,
        inst,
    )


def alpha_min(c: Context) -> dict[str, Any]:
    """alpha_min after thm2: the printed form uses G_G where G_F is meant."""
    d, x, inst = c.main, c.main_x, c.main_name
    T = Protocol.TCP
    P = printed(d, T, x)
    grid = grid_points(0.0, 1.0)
    vals = direct_term(d, T, x, grid)
    amin_grid = float(grid[int(np.argmin(vals))])
    amin_p = P.alpha_min()
    amin_c = scalar_attack_term(d, T, x).alpha_min
    return row(
        "alpha_min (after thm2)",
        "erratum",
        r"\alpha_{min}=\frac12 h_{TCP}^{-1}X'F'G_G^{-1}(2\Delta^\Gamma\bar\nu+\Psi)"
        r"G_G^{-1}FX",
        r"\alpha_{min}=\frac12 h_{TCP}^{-1}X'F'G_F^{-1}(2\Delta^\Gamma\bar\nu+\Psi)"
        r"G_F^{-1}FX (=\mu+\langle\Psi\rangle/(2h_{TCP})>\mu for \bar\nu=\mu I)",
        f"printed {fmt(amin_p)} vs corrected {fmt(float(amin_c or np.nan))} vs argmin of "
        f"direct E[J] on a 10^4 grid of [0, 1] {fmt(amin_grid)} at x={xs(x)}",
        abs(amin_p - amin_grid) > 2e-4,
        inst,
    )


def g_at_one(c: Context) -> dict[str, Any]:
    """eq:g1: g(1) against the expected cost."""
    d, x, inst = c.main, c.main_x, c.main_name
    T = Protocol.TCP
    P = printed(d, T, x)
    return holds_row(
        "eq:g1",
        r"g(1)=X'F'G_F^{-1}(\Delta^\Gamma(I-2\bar\nu)-\Psi)G_F^{-1}FX, g(0)=0",
        P.g_at_1(),
        float(direct_term(d, T, x, 1.0)),
        "direct E[J](alpha=1) - const",
        x,
        inst,
    )


def theorem2(c: Context) -> dict[str, Any]:
    """thm2: the printed maximum is a value, not an argmax."""
    d, x, inst = c.main, c.main_x, c.main_name
    T = Protocol.TCP
    P = printed(d, T, x)
    lo, hi = (float(b[0]) for b in c.region.bounds)
    printed_star = max(P.g(lo), P.g(hi))
    att = iid_attack(d, T, x, c.region)
    return row(
        "thm2",
        "erratum",
        r"\alpha^*_{TCP}=\max\{g(\min C),g(\max C)\}",
        r"\alpha^*_{TCP}=\arg\max_{\alpha\in\{\min C,\max C\}}g(\alpha) (g convex, lem4; "
        r"the proof cites Lemma 1 where lem2 is meant)",
        f"printed gives the value {fmt(printed_star)}; correct alpha* = "
        f"{fmt(float(att.delivery))} (g = {fmt(att.value)}) on C = [{fmt(lo)}, {fmt(hi)}] "
        f"at x={xs(x)}",
        not close(printed_star, float(att.delivery)),
        inst,
    )


def perfect_channel_condition(c: Context) -> dict[str, Any]:
    """eq:g1 and Sec. V-B: when alpha* = 1, and when the perfect channel raises the cost."""
    d, x, inst = c.main, c.main_x, c.main_name
    T = Protocol.TCP
    grid = grid_points(0.0, 1.0)
    dv = paper_variant(0.3, None)
    xv = dv.plant.x_mean
    Mm = dv.Delta_Gamma @ (np.eye(dv.Vbar.shape[0]) - 2 * dv.Vbar) - dv.Psi
    lam = float(np.linalg.eigvalsh(0.5 * (Mm + Mm.T)).min())
    g1v = float(direct_term(dv, T, xv, 1.0))
    gv = direct_term(dv, T, xv, grid)
    a_star = float(grid[int(np.argmax(gv))])
    inc_main = perfect_channel_increase(d, T, x)
    g1_main = float(direct_term(d, T, x, 1.0))
    return row(
        "eq:g1 (alpha*=1 condition), Sec. V-B",
        "erratum",
        r"if \Delta^\Gamma(I-2\bar\nu)\succ\Psi the maximising \alpha is 1 or 0; \alpha^*=1 "
        r"beats \alpha^*\to0 only when \Delta^\Gamma(I-2\bar\nu)\succ\Psi",
        r"on [0,1]: \alpha^*=1 iff g(1)=\langle\Delta^\Gamma(I-2\bar\nu)-\Psi\rangle>0 "
        r"(state dependent); the matrix inequality (on the symmetric part) is sufficient, "
        r"not necessary. The perfect channel raises the cost over nominal iff "
        r"(1-\mu)\langle\Delta^\Gamma\rangle>\langle\Psi\rangle, a different condition",
        f"paper plant mu = 0.3: g(1) = {fmt(g1v)} > 0 and argmax of direct E[J] over a "
        f"10^4 grid of [0, 1] is {fmt(a_star)}, yet lambda_min(sym(Delta(I-2Vbar)) - Psi) "
        f"= {fmt(lam)} < 0 at x={xs(xv)}; paper system mu = 0.7: g(1) = {fmt(g1_main)} "
        f"< 0 but the alpha = 1 increase is {fmt(inc_main)} > 0",
        bool(g1v > 0 and lam < 0),
        "paper plant mu = 0.3; " + inst,
    )


def above_half(c: Context) -> dict[str, Any]:
    """Sec. IV-B: nu_bar > I/2 does not make 0 the optimal attack on independent channels."""
    d, x, inst = c.main, c.main_x, c.main_name
    T = Protocol.TCP
    grid = grid_points(0.0, 1.0)
    dt, xt = fixture_design("tcp-independent-above-half")
    g1t = float(direct_term(dt, T, xt, 1.0))
    gtv = direct_term(dt, T, xt, grid)
    a_t = float(grid[int(np.argmax(gtv))])
    g1s = float(direct_term(d, T, x, 1.0))
    return row(
        "Sec. IV-B (nu_bar > I/2 => attack 0)",
        "erratum",
        r"for \bar\nu\succ\frac12 I the optimal attack strategy is \bar\nu^\alpha=0",
        r"true for a scalar channel \mu\ge1/2 on [0,1] (g(1)=\langle(1-2\mu)\Delta^\Gamma-"
        r"\Psi\rangle<0=g(0)); false for independent channels; with a detection region "
        r"not containing 0 the optimum is the better bound",
        f"independent mu = {dt.plant.delivery.tolist()}: g(1) = {fmt(g1t)} > 0, argmax of "
        f"direct E[J] over a 10^4 grid of [0, 1] is {fmt(a_t)} at x={xs(xt)}; scalar "
        f"paper system mu = 0.7: g(1) = {fmt(g1s)} < 0 (claim holds there)",
        bool(a_t > 0.5),
        "fixture tcp-independent-above-half; " + inst,
    )


def lemma4(c: Context) -> dict[str, Any]:
    """lem4 (proof): reachability is not what makes Delta^Gamma definite."""
    T = Protocol.TCP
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
    return row(
        "lem4 (proof)",
        "erratum",
        r"reachable (A,B) \Rightarrow rank(\Gamma)=\max\{Nn,Nm\} \Rightarrow "
        r"\Delta^\Gamma\succ0; X_k\ne0 \Rightarrow g''>0",
        r"statement holds: g''=2\langle\Delta^\Gamma\rangle\ge0 always. \Delta^\Gamma\succ0 "
        r"iff rank\Gamma=Nm iff rank B=m (Omega\succ0); reachability is neither necessary "
        r"nor sufficient; strictness needs FX_k\ne0, not X_k\ne0",
        f"Omega = I, N = 3: reachable A=[[0,1],[1,0]], B=[[1,1],[0,0]] (rank of "
        f"[B, AB] = {reachability_rank(A1, B1)}) has lambda_min(Delta^Gamma) = {fmt(lam1)};"
        f" unreachable A = I, B = [1; 0] (rank {reachability_rank(A2, B2)}) has "
        f"lambda_min = {fmt(lam2)} > 0; A = diag(0, 1), B = I, x = (1, 0) != 0 gives "
        f"g'' = {fmt(t3.second_derivative)}",
        bool(lam1 <= 1e-12),
        "constructed plants",
    )


#: The checks of this section, in table order.
CHECKS: tuple[Check, ...] = (
    Check("eq:g-TCP", g_tcp),
    Check("eq32", g_first_derivative),
    Check("eq:second-deriv-TCP", g_second_derivative),
    Check("alpha_min (after thm2)", alpha_min),
    Check("eq:g1", g_at_one),
    Check("thm2", theorem2),
    Check("eq:g1 (alpha*=1 condition), Sec. V-B", perfect_channel_condition),
    Check("Sec. IV-B (nu_bar > I/2 => attack 0)", above_half),
    Check("lem4 (proof)", lemma4),
)
