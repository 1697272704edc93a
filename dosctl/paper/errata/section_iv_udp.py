r"""Errata of Section IV-A (UDP-like IID attacks): ``eq:f-UDP`` to ``lem2``, ``eq49``, ``lem1``."""

from __future__ import annotations

from typing import Any

import numpy as np

from ...attacks.iid import iid_attack, scalar_attack_term
from ...model.protocols import Protocol
from ...monitors.detection import DetectionRegion
from ..fixtures import fixture_design, paper_variant, printed
from .check import Check, Context, holds_row, row
from .witness import close, direct_term, fd1, fd1_left, fd2, fmt, grid_points, xs

__all__ = ["CHECKS"]


def f_udp(c: Context) -> dict[str, Any]:
    """eq:f-UDP: the UDP-like attack term f against the expected cost."""
    d, x, inst = c.main, c.main_x, c.main_name
    U = Protocol.UDP
    P = printed(d, U, x)
    a = 0.6
    return holds_row(
        "eq:f-UDP",
        r"f(\alpha)=X'F'G_G^{-1}\alpha(\alpha\Delta^\Gamma+(1-\alpha)(I\odot\Delta^\Gamma)"
        r"+\Psi-2G_G)G_G^{-1}FX",
        P.f(a),
        float(direct_term(d, U, x, a)),
        f"direct E[J](alpha={a}) - const",
        x,
        inst,
    )


def f_udp_independent(c: Context) -> dict[str, Any]:
    """eq:f-UDP and its kin on independent channels: the printed form needs a symmetric G."""
    U = Protocol.UDP
    a = 0.6
    di, xi = c.indep, c.indep_x
    Pi = printed(di, U, xi)
    pv, dv = Pi.f(a), float(direct_term(di, U, xi, a))
    Gs = float(np.abs(di.gain(U) - di.gain(U).T).max())
    fails = not close(pv, dv)
    return row(
        "eq:f-UDP, eq:g-TCP, eq:31, eq24 (independent nominal channels)",
        "erratum" if fails else "holds",
        r"X'F'G^{-1}(\cdot)G^{-1}FX",
        r"X'F'G^{-\top}(\cdot)G^{-1}FX=\Upsilon^{*\top}(\cdot)\Upsilon^*; the printed form "
        r"needs G symmetric, i.e. a scalar nominal channel \bar\nu=\mu I",
        f"f({a}): printed {fmt(pv)} vs direct {fmt(dv)} at x={xs(xi)}; max|G_G - G_G'| = {fmt(Gs)}",
        fails,
        c.indep_name,
    )


def firstderiv(c: Context) -> dict[str, Any]:
    """eq:firstderiv: f' against a central difference."""
    d, x, inst = c.main, c.main_x, c.main_name
    U = Protocol.UDP
    P = printed(d, U, x)
    a = 0.6
    return holds_row(
        "eq:firstderiv",
        r"f'(\alpha)=\Upsilon^{*\top}(2\alpha\Delta^\Gamma+(1-2\alpha)(I\odot\Delta^\Gamma)"
        r"+\Psi-2G_G)\Upsilon^*",
        P.f1(a),
        fd1(d, U, x, a),
        f"central difference of E[J] at alpha={a}",
        x,
        inst,
    )


def secondderiv(c: Context) -> dict[str, Any]:
    """eq:secondderiv: f'' against a second difference; its sign is an assumption."""
    d, x, inst = c.main, c.main_x, c.main_name
    U = Protocol.UDP
    P = printed(d, U, x)
    a = 0.6
    f2p, f2d = P.f2(), fd2(d, U, x, a)
    r = holds_row(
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
        f"f'' = {fmt(f2d)} here)"
    )
    return r


def alpha_max(c: Context) -> dict[str, Any]:
    """eq24: alpha_max against the argmax of the direct cost (concave fixture)."""
    U = Protocol.UDP
    dc, xc = fixture_design("concave-udp")
    Pc = printed(dc, U, xc)
    grid = grid_points(0.0, 1.0)
    vals = direct_term(dc, U, xc, grid)
    am_grid = float(grid[int(np.argmax(vals))])
    return row(
        "eq24",
        "holds" if abs(Pc.alpha_max() - am_grid) <= 2e-4 else "erratum",
        r"\alpha_{max}=\frac12 h_{UDP}^{-1}X'F'G_G^{-1}(2G_G-\Psi-I\odot\Delta^\Gamma)"
        r"G_G^{-1}FX",
        "(as printed, for a concave f)",
        f"printed alpha_max {fmt(Pc.alpha_max())} vs argmax of direct E[J] on a 10^4 grid "
        f"of [0, 1]: {fmt(am_grid)} at x={xs(xc)}",
        abs(Pc.alpha_max() - am_grid) > 2e-4,
        "fixture concave-udp",
    )


def alpha_max_feasible(c: Context) -> dict[str, Any]:
    """lem5: alpha_max lies below mu - 1/2 on a scalar channel."""
    U = Protocol.UDP
    dc, xc = fixture_design("concave-udp")
    tc = scalar_attack_term(dc, U, xc)
    mu = float(dc.plant.delivery[0])
    am = float(tc.alpha_max) if tc.alpha_max is not None else float("nan")
    return row(
        "lem5 (feasibility of alpha_max)",
        "note",
        r"the \alpha_{max} construction ... allows the attacker to operate away from the "
        r"boundary",
        r"scalar channel: \alpha_{max}=\mu-\langle\Psi+I\odot\Delta^\Gamma\rangle/"
        r"(2|h_{UDP}|)<\mu-1/2 (|h_{UDP}|<\langle I\odot\Delta^\Gamma\rangle since "
        r"\Delta^\Gamma\succ0), so \alpha_{max}\in C(\mu,\epsilon) needs \epsilon>1/2; with "
        r"\epsilon=0.1 Theorem 1 reduces to the bounds",
        f"alpha_max {fmt(am)} < mu - 1/2 = {fmt(mu - 0.5)} at x={xs(xc)}",
        False,
        "fixture concave-udp",
    )


def theorem1(c: Context) -> dict[str, Any]:
    """thm1: the printed maximum is a value, not an argmax."""
    d, x, inst = c.main, c.main_x, c.main_name
    U = Protocol.UDP
    P = printed(d, U, x)
    lo, hi = (float(b[0]) for b in c.region.bounds)
    t = scalar_attack_term(d, U, x)
    s = t.stationary_point
    s_in = s is not None and lo <= s <= hi
    ind = float(P.f(s if s_in and s is not None else 0.0))
    printed_star = max(P.f(lo), P.f(hi), ind)
    att = iid_attack(d, U, x, c.region)
    return row(
        "thm1",
        "erratum",
        r"\alpha^*_{UDP}=\max\{f(\min C),f(\max C),f(1_C(\alpha_{max})\alpha_{max})\}",
        r"\alpha^*_{UDP}=\arg\max f over the feasible candidates \{\min C,\max C\}\cup"
        r"\{\alpha_{max}: f concave, \alpha_{max}\in C\}",
        f"printed gives the value {fmt(printed_star)} (f(1_C(alpha_s) alpha_s) = f(0) = "
        f"{fmt(ind)} since the stationary point {fmt(s if s is not None else np.nan)} is "
        f"outside C = [{fmt(lo)}, {fmt(hi)}]; 0 is infeasible); correct alpha* = "
        f"{fmt(float(att.delivery))} with f(alpha*) = {fmt(att.value)} at x={xs(x)}",
        not close(printed_star, float(att.delivery)),
        inst,
    )


def concave_solution(c: Context) -> dict[str, Any]:
    """lem5 (eq:concave_sol): the indicator form evaluates f(0)."""
    U = Protocol.UDP
    dc, xc = fixture_design("concave-udp")
    Pc = printed(dc, U, xc)
    tc = scalar_attack_term(dc, U, xc)
    mu = float(dc.plant.delivery[0])
    am = float(tc.alpha_max) if tc.alpha_max is not None else float("nan")
    reg = DetectionRegion(mu, 0.1)
    lo2, hi2 = (float(b[0]) for b in reg.bounds)
    in2 = lo2 <= am <= hi2
    printed_max = max(Pc.f(lo2), Pc.f(hi2), Pc.f(am if in2 else 0.0))
    att2 = iid_attack(dc, U, xc, reg)
    return row(
        "lem5 (eq:concave_sol)",
        "erratum",
        r"\max f=\max\{f(\min C),f(\max C),f(1_C(\alpha_{max})\alpha_{max})\}",
        r"\max f=\max\{f(\min C),f(\max C)\} if \alpha_{max}\notin C, f(\alpha_{max}) "
        r"otherwise; the indicator form evaluates f(0), and 0\notin C in general",
        f"alpha_max {fmt(am)} outside C = [{fmt(lo2)}, {fmt(hi2)}]: printed max "
        f"{fmt(printed_max)} (= f(0)) vs true max over C {fmt(att2.value)} at alpha = "
        f"{fmt(float(att2.delivery))}, x={xs(xc)}",
        not close(printed_max, att2.value),
        "fixture concave-udp, C(0.9, 0.1)",
    )


def lemma2(c: Context) -> dict[str, Any]:
    """lem2: a convex or linear f is maximised at a bound of C."""
    d, x, inst = c.main, c.main_x, c.main_name
    U = Protocol.UDP
    lo, hi = (float(b[0]) for b in c.region.bounds)
    t = scalar_attack_term(d, U, x)
    grid = grid_points(lo, hi)
    vals = direct_term(d, U, x, grid)
    gm = float(vals.max())
    end = max(float(direct_term(d, U, x, lo)), float(direct_term(d, U, x, hi)))
    return row(
        "lem2",
        "holds" if close(gm, end) else "erratum",
        r"f convex or linear on C \Rightarrow \max f=\max\{f(\min C),f(\max C)\}",
        "(statement as printed; the proof's displayed inequalities are the contradiction "
        "hypothesis, not convexity)",
        f"{t.curvature()} f: max over a 10^4 grid of C {fmt(gm)} vs max of the bounds "
        f"{fmt(end)} at x={xs(x)}",
        not close(gm, end),
        inst,
    )


def eq49(c: Context) -> dict[str, Any]:
    """eq49: f'(mu) against a central difference."""
    U = Protocol.UDP
    d, x = c.main, c.main_x
    P = printed(d, U, x)
    mu = float(d.plant.delivery[0])
    return holds_row(
        "eq49",
        r"f'(\mu)=-X'F'G_G^{-1}(\Psi+I\odot\Delta^\Gamma)G_G^{-1}FX",
        P.eq49(),
        fd1(d, U, x, mu),
        "central difference of E[J] at alpha=mu",
        x,
        c.main_name,
    )


def lemma1(c: Context) -> dict[str, Any]:
    """lem1: alpha = 1 can minimise f, and f'(1) = 0 holds on a cone of states."""
    U = Protocol.UDP
    d, x = c.main, c.main_x
    P = printed(d, U, x)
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
        fz = fd1_left(d, U, xz, 1.0)
        zero_txt = (
            f"f'(1) = {fmt(fz)} at x={xs(xz)} (A != 0, B = I), against the proof's claim "
            "that f'(1) = 0 needs A = 0"
        )
    else:
        zero_txt = "f'(1) keeps one sign on this instance"
    f1p = P.lem1_f1_at_1()
    f1d = fd1_left(d, U, x, 1.0)
    dv = paper_variant(0.9, None)
    xv = dv.plant.x_mean
    grid = grid_points(0.0, 1.0)
    vals = direct_term(dv, U, xv, grid)
    amin = float(grid[int(np.argmin(vals))])
    fder1 = fd1_left(dv, U, xv, 1.0)
    return row(
        "lem1",
        "erratum",
        r"\min_{a\in[0,1)}f(a)\le\min\{f(1),f(\mu)\}; proof: f'(1)=0 only if A=0, so "
        r"\alpha=1 is not a minimiser",
        r"\inf_{[0,1)}f<f(\mu) (since f'(\mu)=-\langle\Psi+I\odot\Delta^\Gamma\rangle<0, "
        r"eq49), but \alpha=1 CAN minimise f on [0,1] (a boundary minimiser needs no "
        r"f'(1)=0; then the min over [0,1) does not exist), and f'(1)=0 is a scalar "
        r"equation that holds on a cone of states of almost any plant",
        f"printed f'(1) expression {fmt(f1p)} vs difference of E[J] {fmt(f1d)} at "
        f"x={xs(x)} (holds); {zero_txt}; paper plant with mu = 0.9: argmin of direct E[J] "
        f"over a 10^4 grid of [0, 1] is {fmt(amin)}, f'(1) = {fmt(fder1)} < 0",
        amin == 1.0,
        f"{c.main_name}; paper plant mu = 0.9",
    )


#: The checks of this section, in table order.
CHECKS: tuple[Check, ...] = (
    Check("eq:f-UDP", f_udp),
    Check("eq:f-UDP, eq:g-TCP, eq:31, eq24 (independent nominal channels)", f_udp_independent),
    Check("eq:firstderiv", firstderiv),
    Check("eq:secondderiv", secondderiv),
    Check("eq24", alpha_max),
    Check("lem5 (feasibility of alpha_max)", alpha_max_feasible),
    Check("thm1", theorem1),
    Check("lem5 (eq:concave_sol)", concave_solution),
    Check("lem2", lemma2),
    Check("eq49", eq49),
    Check("lem1", lemma1),
)
