r"""Errata of Section V (cost increase analysis): ``E[J^0_A]``, ``eq39``, ``eq44``, ..."""

from __future__ import annotations

from typing import Any

import numpy as np

from ...attacks.cost_increase import open_loop_increase
from ...attacks.iid import scalar_attack_term
from ...model.protocols import Protocol
from ..fixtures import fixture_design, paper_variant, printed
from .check import Check, Context, holds_row, row
from .witness import close, direct_term, fmt, xs

__all__ = ["CHECKS"]


def _open_loop_row(c: Context, p: Protocol, label: str) -> dict[str, Any]:
    """eq39 (UDP-like) / Sec. V-B alpha*->0 (TCP-like): the open-loop increase."""
    U = Protocol.UDP
    d, x, inst = c.main, c.main_x, c.main_name
    di, xi = c.indep, c.indep_x
    pv_s = printed(d, p, x).open_loop()
    dv_s = d.expected_cost(p, x, 0.0) - d.expected_cost(p, x)
    pv = printed(di, p, xi).open_loop()
    dv = di.expected_cost(p, xi, 0.0) - di.expected_cost(p, xi)
    cf = open_loop_increase(di, p, xi)
    fails = not close(pv, dv)
    return row(
        label,
        "erratum" if fails else "holds",
        rf"E[J^0]-E[J^*]=X'F'G_{{{'G' if p is U else 'F'}}}^{{-1}}\bar\nu FX>0",
        r"X'F'G^{-\top}\bar\nu FX=\langle\bar\nu G\rangle (equal to the print only for a "
        r"scalar nominal channel)",
        f"independent channels: printed {fmt(pv)} vs direct E[J](0) - E[J] {fmt(dv)} "
        f"(corrected {fmt(cf)}) at x={xs(xi)}; shared: printed {fmt(pv_s)} vs direct "
        f"{fmt(dv_s)}",
        fails,
        f"{c.indep_name}; {inst}",
    )


def open_loop_constant(c: Context) -> dict[str, Any]:
    """Sec. V-A E[J^0_A]: the printed constant misses the mean of X_k."""
    U = Protocol.UDP
    d, inst = c.main, c.main_name
    cfg_const = d.attack_quadratic(U, None).const
    Sx = d.plant.x_cov
    pconst = float(np.trace(Sx @ (d.Q + d.Delta_Phi)) + np.trace(d.Sigma_Xi @ d.Delta_Lambda))
    return row(
        "Sec. V-A E[J^0_A] (unlabelled)",
        "erratum" if not close(pconst, cfg_const) else "holds",
        r"E[J^0_A]=tr(\Sigma_X(Q+\Delta^\Phi)+\Sigma_\Xi\Delta^\Lambda)+\max f",
        r"E[J^0_A]=tr((Q+\Delta^\Phi)(\Sigma_X+\bar X\bar X'))+tr(\Sigma_\Xi\Delta^\Lambda)+"
        r"E[f(\alpha^*)] (the mean of X_k is missing; the increases below are conditional on "
        r"X_k, their expectations are tr(\cdot\,E[XX']))",
        f"printed constant {fmt(pconst)} vs direct {fmt(cfg_const)} with X_bar = "
        f"{xs(d.plant.x_mean)}",
        not close(pconst, cfg_const),
        inst,
    )


def open_loop_udp(c: Context) -> dict[str, Any]:
    """eq39: the UDP-like increase of the open-loop attack (alpha -> 0)."""
    return _open_loop_row(c, Protocol.UDP, "eq39")


def open_loop_tcp(c: Context) -> dict[str, Any]:
    """Sec. V-B alpha*->0: the TCP-like increase of the open-loop attack."""
    return _open_loop_row(c, Protocol.TCP, "Sec. V-B alpha*->0")


def udp_perfect_cost(c: Context) -> dict[str, Any]:
    """Sec. V-A E[J^1]: the UDP-like cost of a perfect channel."""
    U = Protocol.UDP
    d, x, inst = c.main, c.main_x, c.main_name
    P = printed(d, U, x)
    return holds_row(
        "Sec. V-A E[J^1] (unlabelled)",
        r"E[J^1]-const=X'F'G_G^{-1}(I-2\bar\nu)(\Delta^\Gamma-I\odot\Delta^\Gamma)G_G^{-1}FX"
        r"-X'F'G_G^{-1}(I\odot\Delta^\Gamma+\Psi)G_G^{-1}FX",
        P.f_at_1(),
        float(direct_term(d, U, x, 1.0)),
        "direct E[J](1) - const",
        x,
        inst,
    )


def udp_perfect_increase(c: Context) -> dict[str, Any]:
    """Sec. V-A alpha* = 1: the matrix (Vbar - 2I) cannot multiply a scalar form."""
    U = Protocol.UDP
    d, x, inst = c.main, c.main_x, c.main_name
    di, xi = c.indep, c.indep_x
    P = printed(d, U, x)
    mu = float(d.plant.delivery[0])
    ps = P.udp_perfect_increase(mu - 2.0)
    ds = d.expected_cost(U, x, 1.0) - d.expected_cost(U, x)
    pi = printed(di, U, xi).udp_perfect_increase(None)
    dind = di.expected_cost(U, xi, 1.0) - di.expected_cost(U, xi)
    return row(
        "Sec. V-A alpha*=1 increase (unlabelled)",
        "erratum",
        r"E[J^1_A]-E[J^*]=X'F'G_G^{-1}(\Delta^\Gamma+\Psi)G_G^{-1}FX+(\bar\nu-2I)"
        r"X'F'G_G^{-1}FX",
        r"X'F'G_G^{-\top}(\Delta^\Gamma+\Psi)G_G^{-1}FX+X'F'G_G^{-\top}(\bar\nu-2I)FX (the "
        r"matrix (\bar\nu-2I) cannot multiply the scalar form; the print is right only read "
        r"as the scalar \mu-2)",
        f"shared: scalar reading (mu-2) {fmt(ps)} vs direct {fmt(ds)} at x={xs(x)}; "
        f"independent: (Vbar-2I) moved inside with G^-1, {fmt(pi)} vs direct {fmt(dind)} "
        f"at x={xs(xi)}",
        True,
        f"{inst}; {c.indep_name}",
    )


def eq44(c: Context) -> dict[str, Any]:
    """eq44: the condition printed is f(1) >= f(0), not the condition for an increase."""
    U = Protocol.UDP
    d5 = paper_variant(0.6, None)
    x5 = d5.plant.x_mean
    lhs, rhs = printed(d5, U, x5).eq44()
    inc5 = d5.expected_cost(U, x5, 1.0) - d5.expected_cost(U, x5)
    t5 = scalar_attack_term(d5, U, x5)
    return row(
        "eq44",
        "erratum",
        r"the cost only increases when X'F'G_G^{-1}(I-2\bar\nu)(\Delta^\Gamma-I\odot"
        r"\Delta^\Gamma)G_G^{-1}FX\ge X'F'G_G^{-1}(I\odot\Delta^\Gamma+\Psi)G_G^{-1}FX>0",
        r"the cost increases iff f(1)>f(\mu), i.e. (1-\mu)\langle\Delta^\Gamma-I\odot"
        r"\Delta^\Gamma\rangle>\langle\Psi+I\odot\Delta^\Gamma\rangle (increase "
        r"(1-\mu)[(1-\mu)h_{UDP}-\langle\Psi+I\odot\Delta^\Gamma\rangle]); eq44 is "
        r"f(1)\ge f(0), the condition for \alpha^*=1 on [0,1] (sufficient, not necessary, "
        r"for an increase)",
        f"paper plant mu = 0.6: eq44 lhs {fmt(lhs)} < rhs {fmt(rhs)} (fails) yet the alpha = "
        f"1 increase is {fmt(inc5)} > 0 (f(1) = {fmt(float(t5.value(1.0)))}, f(mu) = "
        f"{fmt(float(t5.value(0.6)))}) at x={xs(x5)}",
        bool(lhs < rhs and inc5 > 0),
        "paper plant mu = 0.6",
    )


def alpha_max_increase(c: Context) -> dict[str, Any]:
    """Sec. V-A alpha_max: the sign of the printed increase."""
    U = Protocol.UDP
    dc, xc = fixture_design("concave-udp")
    Pc = printed(dc, U, xc)
    tc = scalar_attack_term(dc, U, xc)
    amx = float(tc.alpha_max) if tc.alpha_max is not None else float("nan")
    pinc = Pc.alpha_max_increase()
    dinc = dc.expected_cost(U, xc, amx) - dc.expected_cost(U, xc)
    pf = 0.25 / Pc.h_udp() * Pc.form(2 * Pc.G - dc.Psi - dc.Delta_Gamma_diag) ** 2
    return row(
        "Sec. V-A alpha_max increase (unlabelled)",
        "erratum",
        r"f(\alpha_{max})=\frac{h_{UDP}^{-1}}4(X'F'G_G^{-1}(2G_G-\Psi-I\odot\Delta^\Gamma)"
        r"G_G^{-1}FX)^2; increase X'F'G_G^{-1}\bar\nu FX+\frac14h_{UDP}^{-1}(\cdot)^2>0",
        r"f(\alpha_{max})=-\frac14h_{UDP}^{-1}(\cdot)^2>0 (h_{UDP}<0); increase "
        r"X'F'G_G^{-\top}\bar\nu FX-\frac14h_{UDP}^{-1}(\cdot)^2, which exceeds the "
        r"\alpha\to0 increase",
        f"printed increase {fmt(pinc)} (printed f(alpha_max) {fmt(pf)}) vs direct "
        f"E[J](alpha_max) - E[J] {fmt(dinc)} (f(alpha_max) = {fmt(float(tc.value(amx)))}), "
        f"alpha_max = {fmt(amx)}, x={xs(xc)}",
        not close(pinc, dinc),
        "fixture concave-udp",
    )


def tcp_perfect_increase(c: Context) -> dict[str, Any]:
    """Sec. V-B alpha* = 1: the TCP-like increase of a perfect channel."""
    T = Protocol.TCP
    d, x, inst = c.main, c.main_x, c.main_name
    PT = printed(d, T, x)
    return holds_row(
        "Sec. V-B alpha*=1 increase (unlabelled)",
        r"E[J^1]-E[J^*]=X'F'G_F^{-1}(\Delta^\Gamma(I-2\bar\nu)-\Psi)G_F^{-1}FX+X'F'G_F^{-1}"
        r"\bar\nu FX",
        PT.tcp_perfect_increase(),
        d.expected_cost(T, x, 1.0) - d.expected_cost(T, x),
        "direct E[J](1) - E[J]",
        x,
        inst,
    )


#: The checks of this section, in table order.
CHECKS: tuple[Check, ...] = (
    Check("Sec. V-A E[J^0_A] (unlabelled)", open_loop_constant),
    Check("eq39", open_loop_udp),
    Check("Sec. V-B alpha*->0", open_loop_tcp),
    Check("Sec. V-A E[J^1] (unlabelled)", udp_perfect_cost),
    Check("Sec. V-A alpha*=1 increase (unlabelled)", udp_perfect_increase),
    Check("eq44", eq44),
    Check("Sec. V-A alpha_max increase (unlabelled)", alpha_max_increase),
    Check("Sec. V-B alpha*=1 increase (unlabelled)", tcp_perfect_increase),
)
