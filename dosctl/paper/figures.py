"""Figs. 3-4 of the paper from a reproduction (drawn by :func:`dosctl.plot.trajectories`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..infra._io import save_figure_atomic
from .settings import ATTACKS

if TYPE_CHECKING:
    from .runs import Reproduction


def _figures(rep: Reproduction, outdir: Path) -> list[Path]:
    """Figs. 3-4 of the paper (labels fig3, fig3a, fig4, fig4a) with a cost-over-time panel.

    One PNG per (channel, protocol): the mean state of each attack with its 5-95 % band
    (:func:`dosctl.plot.trajectories`) and the cumulative stage cost beside it.  The channels
    that are the paper's test system (``rep.paper``, :func:`~dosctl.paper.section7.paper_channels`:
    recognised by A, B and the channel, not by name) give ``fig3*`` / ``fig4*``; any other
    channel, whatever its name, gives ``trajectories_{channel}_{protocol}.png``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plot import trajectories

    paths = []
    names = {
        ("shared", "tcp"): "fig3",
        ("shared", "udp"): "fig3a",
        ("independent", "tcp"): "fig4",
        ("independent", "udp"): "fig4a",
    }
    configs = list(dict.fromkeys((ch, pr) for ch, pr, _ in rep.simulations))
    for channel, proto in configs:
        fig_name = names.get((rep.paper.get(channel, ""), proto), "trajectories")
        # a Gilbert-Elliott entry: its nominal run is drawn (runs.bursty_left_out)
        sims = {a: rep.simulations[(channel, proto, a)] for a in ATTACKS
                if (channel, proto, a) in rep.simulations}
        plant = rep.config.plants[channel]
        R = sims[ATTACKS[0]].realizations
        model = "" if plant.channel.burst is None else "Gilbert-Elliott, mean "
        title = (
            f"{fig_name}: {proto}, M = {model}{plant.channel_delivery}, "
            f"eps = {rep.config.epsilon[channel]} (mean of {R} runs, 5-95 % band)"
        )
        fig = trajectories(sims, cost_panel=True, title=title)
        paths.append(save_figure_atomic(fig, outdir / f"{fig_name}_{channel}_{proto}.png", dpi=110))
        plt.close(fig)
    return paths
