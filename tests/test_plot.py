"""Rendering tests of dosctl.plot: each figure is drawn with Agg and its artists are checked."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import control
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.image import AxesImage

from dosctl import (
    DetectionRegion,
    InputError,
    MPCDesign,
    NetworkedPlant,
    expected_closed_loop_cost,
    iid_attack,
    load_system,
    nonstationary_attack,
    simulate,
)
from dosctl import plot as dplot


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def paper():
    cfg = load_system()
    design = cfg.designs["shared"]
    return cfg, design, cfg.region("shared")


@pytest.fixture(scope="module")
def sims(paper):
    _, design, region = paper
    return {
        "nominal": simulate(design, "udp", "nominal", steps=12, realizations=40, seed=1),
        "iid": simulate(design, "udp", "iid", steps=12, realizations=40, seed=1, region=region),
        "nonstationary": simulate(design, "udp", 0.6, steps=12, realizations=40, seed=1),
    }


def _lines(ax):
    return [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]


def _legend(ax):
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg is not None else []


def test_trajectories_lines_bands_and_legend(sims):
    fig = dplot.trajectories(sims, title="paper system, UDP-like")
    assert len(dplot.trajectories(sims, cost_panel=True).axes) == 3
    fig.canvas.draw()
    assert len(fig.axes) == 2
    for ax in fig.axes:
        lines = _lines(ax)
        assert [ln.get_label() for ln in lines] == ["nominal", "IID attack", "non-stationary"]
        # distinguishable without colour: line styles and markers all differ
        assert len({ln.get_linestyle() for ln in lines}) == 3
        assert len({ln.get_marker() for ln in lines}) == 3
        bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
        assert len(bands) == 3
        assert len({(b.get_hatch(), round(float(b.get_alpha()), 3)) for b in bands}) == 3
    leg = _legend(fig.axes[0])
    assert len(leg) == 6
    for name in ("nominal", "IID attack", "non-stationary"):
        assert name in leg and f"{name} 5-95 %" in leg
    assert fig.axes[0].get_xlabel() == "step k"


def test_trajectories_one_state_title_fits():
    sys = control.ss([[0.9]], [[1.0]], [[1.0]], [[0.0]], True)
    plant = NetworkedPlant(sys, 0.7, [[0.01]], x_mean=[1.0])
    design = MPCDesign(plant, 3, [[1.0]], [[1.0]], [[0.1]])
    sim = simulate(design, "tcp", "nominal", steps=5, realizations=10, seed=0)
    title = "a long title for a one-state plant that would clip on a narrow figure " * 2
    fig = dplot.trajectories({"nominal": sim, "other": sim}, title=title)
    fig.canvas.draw()
    assert len(fig.axes) == 1
    assert {"nominal", "other"} <= set(_legend(fig.axes[0]))
    bbox = fig._suptitle.get_window_extent(fig.canvas.get_renderer())
    assert bbox.x0 >= 0 and bbox.x1 <= fig.bbox.width + 1


def test_cost_over_time_with_exact(paper, sims):
    _, design, _ = paper
    exact = {"nominal": expected_closed_loop_cost(design, "udp", None, steps=12)}
    fig = dplot.cost_over_time(sims, exact=exact)
    (ax,) = fig.axes
    labels = [ln.get_label() for ln in _lines(ax)]
    assert labels == ["nominal", "IID attack", "non-stationary", "nominal (exact)"]
    assert len(_lines(ax)[0].get_xdata()) == 12
    assert ax.get_ylabel() == "cumulative stage cost"
    assert len([c for c in ax.collections if isinstance(c, PolyCollection)]) == 3


def test_attack_terms_marks_the_optimum(paper):
    _, design, region = paper
    fig = dplot.attack_terms(design, region, points=21)
    assert len(fig.axes) == 2
    lo, hi = region.bounds
    for ax, name in zip(fig.axes, ("f", "g"), strict=True):
        lines = _lines(ax)
        assert lines[0].get_label().startswith(f"{name}(α)")
        x = np.asarray(lines[0].get_xdata())
        assert x[0] == pytest.approx(lo[0]) and x[-1] == pytest.approx(hi[0])
        opt = [ln for ln in lines if ln.get_label().startswith("optimum")]
        assert len(opt) == 1 and lo[0] - 1e-12 <= opt[0].get_xdata()[0] <= hi[0] + 1e-12
        assert "nominal μ" in _legend(ax)


def test_attack_terms_checks_its_region_and_points(paper):
    _, design, _ = paper
    with pytest.raises(InputError, match="region"):  # an independent region on a shared design
        dplot.attack_terms(design, DetectionRegion([0.7, 0.7], 0.1))
    with pytest.raises(InputError, match="points"):
        dplot.attack_terms(design, DetectionRegion(0.7, 0.1), points=1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_attack_terms_on_independent_channels_per_input(seed):
    # issue 21: attack_terms worked only on a shared channel; on independent channels each
    # input gets its section through the optimal IID attack
    from dosctl.model.random_systems import draw_design

    rng = np.random.default_rng(seed)
    design = draw_design(rng, n=3, m=2, shared=False)
    mu = np.asarray(design.plant.channel_delivery, dtype=float)
    region = DetectionRegion(mu, [min(0.1, float(v) / 2) for v in mu])
    x = design.plant.x_mean
    fig = dplot.attack_terms(design, region, x, points=41)
    assert len(fig.axes) == 2 * 2  # one row per input, UDP-like and TCP-like
    lo, hi = region.bounds
    for k, ax in enumerate(fig.axes):
        i, proto = divmod(k, 2)
        protocol = ("udp", "tcp")[proto]
        curve, marker = _lines(ax)[:2]
        a = np.asarray(curve.get_xdata())
        v = np.asarray(curve.get_ydata())
        assert a[0] == pytest.approx(lo[i]) and a[-1] == pytest.approx(hi[i])
        # the optimum, independently: the certified IID attack and the design's expected cost
        opt = np.asarray(iid_attack(design, protocol, x, region).delivery, dtype=float)
        const = design.attack_quadratic(protocol, x).const
        assert marker.get_xdata()[0] == pytest.approx(opt[i])
        peak = design.expected_cost(protocol, x, opt) - const
        assert marker.get_ydata()[0] == pytest.approx(peak, rel=1e-9, abs=1e-9)
        # every point of the curve is the expected cost with input i moved, the others fixed
        for t in (0, 20, 40):
            alpha = opt.copy()
            alpha[i] = a[t]
            assert v[t] == pytest.approx(design.expected_cost(protocol, x, alpha) - const,
                                         rel=1e-9, abs=1e-9)
        # a section through the global optimum peaks there
        assert v.max() <= peak + 1e-7 * max(1.0, abs(peak))
        assert f"nominal μ_{i}" in _legend(ax)


def test_alarm_curves(paper):
    _, _, region = paper
    fig = dplot.alarm_curves(region, 30, burn_in=5, attacks={"alpha = 0.65": 0.65})
    (ax,) = fig.axes
    lines = _lines(ax)
    assert [ln.get_label() for ln in lines] == ["nominal", "boundary attack", "alpha = 0.65"]
    for ln in lines:
        y = np.asarray(ln.get_ydata())
        assert len(y) == 30 and np.all(np.diff(y) >= -1e-12) and np.all(y[:5] == 0.0)
    ind = dplot.alarm_curves(DetectionRegion([0.7, 0.01], 0.1), 10)
    assert len(_lines(ind.axes[0])) == 2


def test_schedule_heatmap(paper):
    cfg = load_system()
    design = cfg.designs["independent"]
    region = cfg.region("independent")
    att = nonstationary_attack(design, "udp", None, region)
    fig = dplot.schedule_heatmap(att, region)
    ax = fig.axes[0]
    imgs = [a for a in ax.get_children() if isinstance(a, AxesImage)]
    assert len(imgs) == 1
    N, m = att.delivery.shape
    assert imgs[0].get_array().shape == (m, N)
    assert len(ax.texts) == N * m
    assert len(fig.axes) == 2  # the image and its colour bar
    fig2 = dplot.schedule_heatmap(np.full((40, 4), 0.5), annotate=None)
    assert len(fig2.axes[0].texts) == 0


def test_bad_inputs(sims):
    with pytest.raises(InputError, match="simulations"):
        dplot.trajectories({})
    with pytest.raises(InputError, match="quantiles"):
        dplot.trajectories(sims, quantiles=(0.9, 0.1))
    with pytest.raises(Exception, match="schedule"):
        dplot.schedule_heatmap(np.zeros((2, 2, 2)))


def test_reproduce_figures_any_channel_name(paper, sims, tmp_path):
    from types import SimpleNamespace

    from dosctl.paper.reproduce import _figures

    _, design, _ = paper
    rep = SimpleNamespace(
        simulations={("mine", "udp", a): s for a, s in sims.items()}
        | {("shared", "tcp", a): s for a, s in sims.items()},
        config=SimpleNamespace(
            plants={"mine": design.plant, "shared": design.plant},
            epsilon={"mine": 0.1, "shared": 0.1},
        ),
        paper={"shared": "shared"},  # paper_channels: the paper's shared channel
    )
    paths = _figures(rep, tmp_path)
    assert [p.name for p in paths] == ["trajectories_mine_udp.png", "fig3_shared_tcp.png"]
    # an own system's channel named like the paper's gets no paper figure name
    rep.paper = {}
    (tmp_path / "own").mkdir()
    again = _figures(rep, tmp_path / "own")
    assert [p.name for p in again] == ["trajectories_mine_udp.png", "trajectories_shared_tcp.png"]
    assert all(p.stat().st_size > 0 for p in paths)
