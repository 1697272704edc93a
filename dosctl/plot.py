r"""Figures of a design under attack, each returning a :class:`matplotlib.figure.Figure`.

Every function takes the objects a user already has (a :class:`~dosctl.Simulation`, an
:class:`~dosctl.MPCDesign`, a :class:`~dosctl.DetectionRegion`, a
:class:`~dosctl.NonStationaryAttack`) and draws one figure:

* :func:`trajectories`: the mean state with its 5-95 % band, per attack (Figs. 3-4 of the
  paper, labels ``fig3``, ``fig3a``, ``fig4``, ``fig4a``);
* :func:`cost_over_time`: the mean cumulative stage cost with its band, per attack;
* :func:`attack_terms`: :math:`f(\alpha)` (UDP-like, label ``eq:f-UDP``) and
  :math:`g(\alpha)` (TCP-like, label ``eq:g-TCP``) over the detection region, the optimum
  of Theorems 1-2 marked;
* :func:`alarm_curves`: the probability of an alarm by step ``k`` (label ``eq:region``) for
  the nominal channel and the boundary attack;
* :func:`schedule_heatmap`: a non-stationary schedule (Section VI) over (step, input).

Curves stay distinguishable in greyscale: each series has its own line style, marker and
band hatching, not only its own colour. matplotlib is imported when a function is called,
not when :mod:`dosctl` is imported. (Slightly over 500 lines: five small figure functions and
their shared greyscale styling, one concept.)
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ._validate import (
    FloatArray,
    as_float_array,
    as_int,
    as_probability,
    ensure_instance,
)
from .attacks.iid import f_udp, g_tcp, iid_attack
from .attacks.nonstationary import NonStationaryAttack
from .errors import DimensionError, InputError
from .loop.closedloop import Simulation
from .loop.moments import ClosedLoopMoments
from .model.design import MPCDesign
from .model.protocols import Protocol
from .monitors.detection import DetectionRegion, alarm_probability

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "SERIES_STYLES",
    "SeriesStyle",
    "alarm_curves",
    "attack_terms",
    "cost_over_time",
    "schedule_heatmap",
    "trajectories",
]


@dataclass(frozen=True)
class SeriesStyle:
    """How one series is drawn: colour, line style, marker and band hatching.

    Attributes
    ----------
    color : str
        Line and band colour.
    linestyle : str
        matplotlib line style.
    marker : str
        Marker, drawn every few points so that overlapping curves stay visible.
    hatch : str
        Hatching of the band (readable in greyscale).
    band_alpha : float
        Opacity of the band fill.
    linewidth : float
        Line width in points.
    """

    color: str
    linestyle: str
    marker: str
    hatch: str
    band_alpha: float
    linewidth: float


#: Styles of the series, in order: nominal, IID attack, non-stationary attack, then more.
#: Widths decrease so that a later curve drawn on an earlier one leaves it visible.
SERIES_STYLES: tuple[SeriesStyle, ...] = (
    SeriesStyle("#1b4f9c", "-", "o", "", 0.22, 2.6),
    SeriesStyle("#c8102e", "--", "s", "////", 0.12, 2.0),
    SeriesStyle("#2a9d3f", ":", "^", "\\\\\\\\", 0.08, 2.2),
    SeriesStyle("#7b3294", "-.", "D", "....", 0.08, 1.6),
    SeriesStyle("#e08214", (0, (5, 1, 1, 1)), "v", "xx", 0.08, 1.4),  # type: ignore[arg-type]
)

_LABELS = {"nominal": "nominal", "iid": "IID attack", "nonstationary": "non-stationary"}


def _style(i: int) -> SeriesStyle:
    return SERIES_STYLES[i % len(SERIES_STYLES)]


def _label(key: str) -> str:
    return _LABELS.get(key, key)


def _pyplot() -> Any:
    import matplotlib.pyplot as plt

    return plt


def _markevery(n: int, i: int) -> tuple[int, int]:
    """Markers every ~n/8 points, offset per series so markers of equal curves interleave."""
    every = max(1, n // 8)
    return (min(i * max(1, every // 3), n - 1 if n > 0 else 0), every)


def _title(fig: Figure, text: str | None, width_in: float) -> None:
    if text:
        chars = max(30, int(width_in * 11))
        fig.suptitle(textwrap.fill(text, chars), fontsize="medium")


def _series(
    ax: Axes,
    t: FloatArray,
    mean: FloatArray,
    lo: FloatArray | None,
    hi: FloatArray | None,
    i: int,
    label: str,
) -> None:
    s = _style(i)
    ax.plot(
        t,
        mean,
        color=s.color,
        linestyle=s.linestyle,
        marker=s.marker,
        markevery=_markevery(len(t), i),
        markersize=5,
        linewidth=s.linewidth,
        label=label,
        zorder=3 + i,
    )
    if lo is not None and hi is not None:
        ax.fill_between(
            t,
            lo,
            hi,
            facecolor=s.color,
            alpha=s.band_alpha,
            hatch=s.hatch or None,
            edgecolor=s.color,
            linewidth=0.7,
            linestyle=s.linestyle,
            label=f"{label} 5-95 %",
            zorder=1,
        )


def _simulations(simulations: Mapping[str, Simulation]) -> dict[str, Simulation]:
    if not isinstance(simulations, Mapping) or not simulations:
        raise InputError(
            "simulations must be a non-empty mapping {label: Simulation}; found "
            f"{type(simulations).__name__}"
        )
    out = {}
    for k, v in simulations.items():
        out[str(k)] = ensure_instance(f"simulations[{k!r}]", v, Simulation)
    n = {s.states.shape[2] for s in out.values()}
    if len(n) != 1:
        raise DimensionError(f"simulations have different state dimensions {sorted(n)}")
    return out


def _quantiles(q: Sequence[float]) -> tuple[float, float]:
    arr = as_float_array("quantiles", q)
    if arr.shape != (2,):
        raise DimensionError(f"quantiles must be two floats (lo, hi); found shape {arr.shape}")
    lo, hi = (as_probability("quantiles", float(v)) for v in arr)
    if not lo < hi:
        raise InputError(f"quantiles must satisfy 0 <= lo < hi <= 1; found ({lo}, {hi})")
    return lo, hi


def _draw_cost(ax: Axes, sims: Mapping[str, Simulation], qlo: float, qhi: float) -> None:
    for i, (key, sim) in enumerate(sims.items()):
        c = sim.cumulative_cost
        t = np.arange(c.shape[1], dtype=float)
        lo, hi = np.quantile(c, [qlo, qhi], axis=0)
        _series(ax, t, c.mean(axis=0), lo, hi, i, _label(key))
    ax.set_xlabel("step k")
    ax.set_ylabel("cumulative stage cost")
    ax.set_title("cost over time", fontsize="medium")
    ax.grid(True, alpha=0.3)


def trajectories(
    simulations: Mapping[str, Simulation],
    *,
    quantiles: Sequence[float] = (0.05, 0.95),
    cost_panel: bool = False,
    title: str | None = None,
) -> Figure:
    """Mean state trajectory with a quantile band, one panel per state, one series per run.

    Parameters
    ----------
    simulations : mapping of str to Simulation
        Labelled runs (e.g. ``{"nominal": ..., "iid": ..., "nonstationary": ...}``); the keys
        ``nominal``, ``iid``, ``nonstationary`` are shown as "nominal", "IID attack",
        "non-stationary", other keys as given.
    quantiles : (float, float), optional
        Lower and upper quantile of the band (default 5 % and 95 %).
    cost_panel : bool, optional
        Add a last panel with the cumulative stage cost (as :func:`cost_over_time`).
    title : str, optional
        Figure title (wrapped to the figure width).

    Returns
    -------
    matplotlib.figure.Figure
        ``n`` axes (``n + 1`` with ``cost_panel``); each holds one line and one band per
        simulation.  The legend is on the first axes.
    """
    sims = _simulations(simulations)
    qlo, qhi = _quantiles(quantiles)
    n = next(iter(sims.values())).states.shape[2]
    panels = n + int(bool(cost_panel))
    width = max(6.0, 4.6 * panels)
    fig, axes = _pyplot().subplots(
        1, panels, figsize=(width, 3.8), squeeze=False, layout="constrained"
    )
    for i, (key, sim) in enumerate(sims.items()):
        t = np.arange(sim.states.shape[1], dtype=float)
        mean = sim.states.mean(axis=0)
        lo, hi = np.quantile(sim.states, [qlo, qhi], axis=0)
        for j, ax in enumerate(axes[0][:n]):
            _series(ax, t, mean[:, j], lo[:, j], hi[:, j], i, _label(key))
    for j, ax in enumerate(axes[0][:n]):
        ax.set_xlabel("step k")
        ax.set_ylabel(f"state x{j + 1}")
        ax.grid(True, alpha=0.3)
    if cost_panel:
        _draw_cost(axes[0][n], sims, qlo, qhi)
    axes[0][0].legend(fontsize="small")
    _title(fig, title, width)
    return fig


def cost_over_time(
    simulations: Mapping[str, Simulation],
    *,
    exact: Mapping[str, ClosedLoopMoments] | None = None,
    quantiles: Sequence[float] = (0.05, 0.95),
    title: str | None = None,
) -> Figure:
    """Mean cumulative stage cost against step, with a quantile band, per attack.

    Parameters
    ----------
    simulations : mapping of str to Simulation
        Labelled runs, as for :func:`trajectories`.
    exact : mapping of str to ClosedLoopMoments, optional
        Exact expected cumulative costs (:func:`dosctl.expected_closed_loop_cost`) drawn as
        thin black lines with the same marker, for the keys given.
    quantiles : (float, float), optional
        Band quantiles of the cumulative cost (default 5 % and 95 %).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        One axes: a line and a band per simulation, plus a line per ``exact`` entry.
    """
    sims = _simulations(simulations)
    qlo, qhi = _quantiles(quantiles)
    ex = dict(exact or {})
    width = 6.4
    fig, ax = _pyplot().subplots(figsize=(width, 4.0), layout="constrained")
    keys = list(sims)
    _draw_cost(ax, sims, qlo, qhi)
    for key, mom in ex.items():
        mom = ensure_instance(f"exact[{key!r}]", mom, ClosedLoopMoments)
        i = keys.index(key) if key in keys else len(keys)
        t = np.arange(mom.steps, dtype=float)
        ax.plot(
            t,
            mom.cumulative_cost,
            color="black",
            linestyle=(0, (1, 1)),
            marker=_style(i).marker,
            markerfacecolor="white",
            markevery=_markevery(len(t), i + 1),
            markersize=4,
            linewidth=1.0,
            label=f"{_label(key)} (exact)",
            zorder=10,
        )
    ax.legend(fontsize="small")
    _title(fig, title, width)
    return fig


def attack_terms(
    design: MPCDesign,
    region: DetectionRegion,
    x: Any = None,
    *,
    points: int = 201,
    title: str | None = None,
) -> Figure:
    r"""The attack terms :math:`f(\alpha)` and :math:`g(\alpha)` over the region, optimum marked.

    On a shared channel the terms are functions of one :math:`\alpha` (labels ``eq:f-UDP``,
    ``eq:g-TCP``).  On independent channels they are functions of the vector
    :math:`\alpha = (\alpha_1, \dots, \alpha_m)` (the expected horizon cost of labels
    ``eq11``/``eq:31`` less its constant, :meth:`dosctl.MPCDesign.attack_quadratic`): each
    input gets its section through the optimum, :math:`\alpha_i` over its interval of the
    region with the other means at the optimal IID attack's, so every curve peaks at the
    marked optimum.

    Parameters
    ----------
    design : MPCDesign
        The operator's design.
    region : DetectionRegion
        The region :math:`\mathcal{C}(M, L)` (label ``eq:region``) of the design's channel
        model: shared (scalar :math:`\mu`) or independent (one interval per input).
    x : array_like (n,) or None, optional
        State; ``None`` takes the expectation over the initial-state distribution.
    points : int, optional
        Grid points over each interval of the region (``>= 2``).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        One row of two axes per input (one row on a shared channel), UDP-like :math:`f`
        (:func:`dosctl.attacks.iid.f_udp`) left and TCP-like :math:`g`
        (:func:`dosctl.attacks.iid.g_tcp`) right, each with the curve, the nominal mean
        (vertical line) and the optimum of :func:`dosctl.iid_attack` (a marker, label
        "optimum").

    Raises
    ------
    InputError
        If ``points < 2``, or the region does not fit the design's channel model
        (:func:`dosctl.iid_attack`).
    """
    d = ensure_instance("design", design, MPCDesign)
    reg = ensure_instance("region", region, DetectionRegion)
    points = as_int("points", points, minimum=2)
    rows = 1 if reg.shared else reg.dim
    width = 9.0
    fig, axes = _pyplot().subplots(
        rows, 2, figsize=(width, 3.8 * rows), layout="constrained", squeeze=False
    )
    lows, highs = (np.asarray(v, dtype=float).reshape(-1) for v in reg.bounds)
    for j, (proto, fn, name) in enumerate(
        zip((Protocol.UDP, Protocol.TCP), (f_udp, g_tcp), ("f", "g"), strict=True)
    ):
        s = _style(j)
        opt = np.asarray(iid_attack(d, proto, x, reg).delivery, dtype=float).reshape(-1)
        quad = None if reg.shared else d.attack_quadratic(proto, x)
        for i in range(rows):
            ax = axes[i, j]
            alphas = np.linspace(lows[i], highs[i], points)
            if quad is None:
                vals = np.asarray(fn(d, x, alphas), dtype=float)
                at_opt = float(np.asarray(fn(d, x, opt[0])))
                what, var = f"{name}(α), {proto}", "α"
            else:
                means = np.repeat(opt[None, :], points, axis=0)
                means[:, i] = alphas
                vals = np.array([_term(d, quad, a) for a in means])
                at_opt = _term(d, quad, opt)
                what, var = f"{name}(α), {proto}, input {i}", f"α_{i}"
            ax.plot(alphas, vals, color=s.color, linestyle=s.linestyle,
                    linewidth=s.linewidth, label=what)
            ax.plot([opt[i]], [at_opt], linestyle="none", marker="*", markersize=14,
                    color="black", label=f"optimum {var}* = {opt[i]:.4g}", zorder=5)
            ax.axvline(float(reg.delivery[i]), color="grey", linestyle=":", linewidth=1.2,
                       label="nominal μ" if quad is None else f"nominal μ_{i}")
            if quad is None:
                ax.set_xlabel("attacker's delivery mean α")
                ax.set_title(f"{proto}: {name}(α) on C(μ, ε)", fontsize="medium")
            else:
                ax.set_xlabel(f"attacker's delivery mean α_{i} (the others at the optimum)")
                ax.set_title(f"{proto}: {name}(α) along input {i}", fontsize="medium")
            ax.set_ylabel(f"{name}(α)")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize="small")
    _title(fig, title, width)
    return fig


def _term(d: MPCDesign, quad: Any, alpha: FloatArray) -> float:
    """The attack term at constant means ``alpha`` (m,): the expected cost less its constant."""
    return float(quad.value(d.attack_means(alpha).ravel())) - float(quad.const)


def alarm_curves(
    region: DetectionRegion,
    steps: int,
    *,
    attacks: Mapping[str, Any] | None = None,
    burn_in: int = 0,
    title: str | None = None,
) -> Figure:
    """Probability of an alarm by step ``k``: nominal channel, boundary attack, others.

    Parameters
    ----------
    region : DetectionRegion
        The region ``C(M, L)`` monitored by the test of label ``eq:region``.
    steps : int
        Number of steps (``>= 1``).
    attacks : mapping of str to delivery means, optional
        Further true means to draw (anything :func:`dosctl.alarm_probability` accepts as
        ``p``).  Always drawn first: ``nominal`` (``p = M``, the false-alarm probability) and
        ``boundary attack`` (``p`` the region's lower bound ``M - L``).
    burn_in : int, optional
        No test for ``k <= burn_in``.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        One axes with one line per series (``2 + len(attacks)``).
    """
    reg = ensure_instance("region", region, DetectionRegion)
    lower = reg.bounds[0]
    series: dict[str, Any] = {
        "nominal": float(reg.delivery[0]) if reg.shared else reg.delivery,
        "boundary attack": float(lower[0]) if reg.shared else lower,
    }
    series.update(dict(attacks or {}))
    width = 6.4
    fig, ax = _pyplot().subplots(figsize=(width, 4.0), layout="constrained")
    for i, (key, p) in enumerate(series.items()):
        prob = alarm_probability(p, reg, steps, burn_in=burn_in)
        t = np.arange(1, steps + 1, dtype=float)
        _series(ax, t, prob, None, None, i, key)
    ax.set_xlabel("step k")
    ax.set_ylabel("P(alarm by step k)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    _title(fig, title, width)
    return fig


def schedule_heatmap(
    schedule: NonStationaryAttack | Any,
    region: DetectionRegion | None = None,
    *,
    annotate: bool | None = None,
    title: str | None = None,
) -> Figure:
    """A non-stationary schedule of delivery means as a heat map over (step, input).

    Parameters
    ----------
    schedule : NonStationaryAttack or array_like, shape (N, m)
        The attack (its ``delivery``) or the means directly.
    region : DetectionRegion, optional
        Sets the colour scale to the region's bounds (otherwise ``[0, 1]``).
    annotate : bool, optional
        Write each mean in its cell (so the map reads in greyscale); default when
        ``N * m <= 120``.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        One axes with the image (steps along x, inputs along y) and a colour bar.
    """
    if isinstance(schedule, NonStationaryAttack):
        a = np.asarray(schedule.delivery, dtype=float)
    else:
        a = as_float_array("schedule", schedule)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.size == 0:
        raise DimensionError(f"schedule must have shape (N, m); found {a.shape}")
    N, m = a.shape
    if region is not None:
        reg = ensure_instance("region", region, DetectionRegion)
        vmin, vmax = float(np.min(reg.bounds[0])), float(np.max(reg.bounds[1]))
    else:
        vmin, vmax = 0.0, 1.0
    if annotate is None:
        annotate = N * m <= 120
    width = max(6.0, min(12.0, 1.5 + 0.45 * N))
    fig, ax = _pyplot().subplots(figsize=(width, 1.6 + 0.6 * m), layout="constrained")
    im = ax.imshow(a.T, aspect="auto", cmap="viridis", vmin=vmin, vmax=vmax, origin="lower")
    if annotate:
        mid = 0.5 * (vmin + vmax)
        for k in range(N):
            for j in range(m):
                ax.text(
                    k,
                    j,
                    f"{a[k, j]:.2f}",
                    ha="center",
                    va="center",
                    fontsize="x-small",
                    color="white" if a[k, j] < mid else "black",
                )
    ax.set_xlabel("step of the horizon")
    ax.set_ylabel("input")
    ax.set_xticks(range(N))
    ax.set_yticks(range(m), [f"u{j + 1}" for j in range(m)])
    fig.colorbar(im, ax=ax, label="delivery mean")
    _title(fig, title, width)
    return fig
