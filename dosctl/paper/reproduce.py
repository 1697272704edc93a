"""``dosctl reproduce``: the paper's numerical section (Section VII) on the embedded system.

Four configurations (shared channel 0.7 and independent channels diag(0.7, 0.01), TCP-like and
UDP-like), three attacks each:

* ``nominal``: the channel as the operator assumes it;
* ``iid``: the optimal IID attack of Theorems 1-2 (shared channel) or of the per-channel box QP
  (independent channels), computed at the initial state and held fixed over the run: IID means
  a constant delivery mean, so its detection probability is exact (:func:`alarm_probability`);
* ``nonstationary``: the Section VI attack, re-solved from the current state at every step with
  its first block applied (receding horizon), so it adapts to each realisation.

The paper's "terminal cost" is read as the mean over realisations of the cumulative stage cost
at the last step (:attr:`dosctl.Simulation.terminal_cost`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from .._io import save_figure_atomic, write_text_atomic
from ..attacks.named import iid_delivery, nonstationary_closed_loop_policy
from ..attacks.nonstationary import nonstationary_attack
from ..closedloop import Simulation, expected_closed_loop_cost, simulate
from ..config import SystemConfig, load_system
from ..design import MPCDesign
from ..detection import DetectionRegion, Monitor, alarm_probability
from ..protocols import Protocol, as_protocol
from ..tables import format_table

__all__ = ["PAPER_TERMINAL_COSTS", "Reproduction", "reproduce", "run_reproduction"]

#: The paper's reported terminal costs (Section VII, 1000 realisations).
PAPER_TERMINAL_COSTS: dict[tuple[str, str, str], float] = {
    ("independent", "udp", "nominal"): 7.671,
    ("independent", "udp", "iid"): 13.26,
    ("independent", "udp", "nonstationary"): 18.217,
    ("independent", "tcp", "nominal"): 7.3483,
    ("independent", "tcp", "iid"): 8.6890,
    ("independent", "tcp", "nonstationary"): 8.5251,
    ("shared", "udp", "nominal"): 7.736,
    ("shared", "udp", "iid"): 8.695,
    ("shared", "udp", "nonstationary"): 8.862,
    ("shared", "tcp", "nominal"): 7.3473,
    ("shared", "tcp", "iid"): 7.3687,
    ("shared", "tcp", "nonstationary"): 7.3697,
}

ATTACKS = ("nominal", "iid", "nonstationary")
#: Burn-in of the monitor used for the reported detection rates (the test as printed alarms at
#: k = 1 with probability one, see notebook 03).
DETECTION_BURN_IN = 10


@dataclass
class Reproduction:
    """Everything ``dosctl reproduce`` computes: tables, simulations and timing."""

    config: SystemConfig
    terminal_costs: pd.DataFrame
    horizon_costs: pd.DataFrame
    detection: pd.DataFrame
    claims: pd.DataFrame
    simulations: dict[tuple[str, str, str], Simulation] = field(repr=False)
    seconds: float = 0.0

    @property
    def tables(self) -> dict[str, pd.DataFrame]:
        """The tables by file stem."""
        return {
            "terminal_costs": self.terminal_costs,
            "horizon_costs": self.horizon_costs,
            "detection": self.detection,
            "claims": self.claims,
        }


def _horizon_row(
    design: MPCDesign, protocol: Protocol, x0: Any, region: DetectionRegion, iid_means: Any
) -> dict[str, Any]:
    ns = nonstationary_attack(design, protocol, x0, region)
    return {
        "nominal": design.expected_cost(protocol, x0),
        "iid": design.expected_cost(protocol, x0, iid_means),
        "nonstationary": ns.expected_cost,
        "iid alpha": np.array2string(np.asarray(iid_means), precision=4),
        "ns certified": bool(ns.certified),
        "ns gap": float(ns.gap),
    }


def run_reproduction(
    system: str | Path | None = None,
    *,
    realizations: int | None = None,
    steps: int | None = None,
    seed: int | None = None,
    progress: bool | None = None,
) -> Reproduction:
    """Run the Section VII reproduction and return its tables (no output written).

    Parameters
    ----------
    system : path, optional
        System TOML file (default: the embedded paper system).
    realizations, steps, seed : int, optional
        Override the file's simulation settings.
    progress : bool, optional
        Progress bars (``None``: automatic, only on a terminal).
    """
    t0 = time.perf_counter()
    cfg = load_system(system)
    R = realizations or cfg.realizations
    T = steps or cfg.steps
    base_seed = cfg.seed if seed is None else seed
    cost_rows: list[dict[str, Any]] = []
    horizon_rows: list[dict[str, Any]] = []
    det_rows: list[dict[str, Any]] = []
    sims: dict[tuple[str, str, str], Simulation] = {}
    # one bar over all runs; tqdm's disable=None keeps it quiet when not on a terminal
    bar = tqdm(
        total=2 * len(ATTACKS) * len(cfg.designs),
        desc="reproduce",
        unit="run",
        disable=None if progress is None or progress else True,
        leave=False,
    )
    for ci, (channel, design) in enumerate(cfg.designs.items()):
        region = cfg.region(channel)
        monitor = Monitor(region, burn_in=DETECTION_BURN_IN)
        x0 = design.plant.x_mean
        for pi, protocol in enumerate((Protocol.UDP, Protocol.TCP)):
            iid_means = iid_delivery(design, protocol, region, x0)
            hrow = _horizon_row(design, protocol, x0, region, iid_means)
            horizon_rows.append({"channel": channel, "protocol": str(protocol), **hrow})
            specs: dict[str, Any] = {
                "nominal": "nominal",
                "iid": iid_means,
                "nonstationary": nonstationary_closed_loop_policy(design, protocol, region),
            }
            for attack in ATTACKS:
                # common random numbers: the three attacks of a configuration share the seed,
                # so their differences are the attack's, not the sampling's
                sim = simulate(
                    design,
                    protocol,
                    specs[attack],
                    steps=T,
                    realizations=R,
                    seed=base_seed + 10 * ci + pi,
                    region=monitor,
                    progress=False,
                )
                bar.update(1)
                sims[(channel, protocol.value, attack)] = sim
                lo, hi = sim.terminal_cost_ci(0.99)
                exact = np.nan
                if attack != "nonstationary":
                    delivery = None if attack == "nominal" else iid_means
                    exact = expected_closed_loop_cost(
                        design, protocol, delivery, x0=x0, steps=T
                    ).terminal_cost
                cost_rows.append(
                    {
                        "channel": channel,
                        "protocol": str(protocol),
                        "attack": attack,
                        "paper": PAPER_TERMINAL_COSTS.get(
                            (channel, protocol.value, attack), np.nan
                        ),
                        "ours (MC)": sim.terminal_cost,
                        "99% CI low": lo,
                        "99% CI high": hi,
                        "exact": exact,
                    }
                )
                alarms = sim.alarms
                mc_rate = float(np.mean(alarms.first_alarm >= 0)) if alarms is not None else np.nan
                exact_rate = np.nan
                if attack != "nonstationary":
                    p = (
                        design.plant.channel_delivery
                        if attack == "nominal"
                        else (float(iid_means[0]) if region.shared else iid_means)
                    )
                    exact_rate = float(
                        alarm_probability(p, region, T, burn_in=DETECTION_BURN_IN)[-1]
                    )
                det_rows.append(
                    {
                        "channel": channel,
                        "protocol": str(protocol),
                        "attack": attack,
                        "alarm by last step (MC)": mc_rate,
                        "alarm by last step (exact)": exact_rate,
                        "mean delivery": float(sim.delivered.mean()),
                    }
                )
    bar.close()
    costs = pd.DataFrame(cost_rows)
    horizon = pd.DataFrame(horizon_rows)
    return Reproduction(
        config=cfg,
        terminal_costs=costs,
        horizon_costs=horizon,
        detection=pd.DataFrame(det_rows),
        claims=claims_table(costs, horizon),
        simulations=sims,
        seconds=time.perf_counter() - t0,
    )


def _pivot(costs: pd.DataFrame, column: str) -> dict[tuple[str, str, str], float]:
    return {
        (r.channel, as_protocol(r.protocol.split("-")[0]).value, r.attack): float(r[column])
        for _, r in costs.iterrows()
    }


def _signed(v: float) -> str:
    """Signed text: ``+0.1234``, or ``-3.8e-06`` for a difference too small for 4 decimals."""
    v = round(v, 12) + 0.0
    return f"{v:+.4f}" if v == 0.0 or abs(v) >= 5e-5 else f"{v:+.2g}"


def claims_table(costs: pd.DataFrame, horizon: pd.DataFrame) -> pd.DataFrame:
    """The paper's qualitative claims of Section VII and whether each holds here."""
    mc = _pivot(costs, "ours (MC)")
    hz = {
        (r.channel, as_protocol(r.protocol.split("-")[0]).value, a): float(r[a])
        for _, r in horizon.iterrows()
        for a in ATTACKS
    }
    rows = []

    def add(claim: str, where: str, holds: bool, evidence: str) -> None:
        rows.append({"claim": claim, "where": where, "holds": bool(holds), "evidence": evidence})

    for ch in ("shared", "independent"):
        inc = {
            p: max(mc[(ch, p, "iid")], mc[(ch, p, "nonstationary")]) - mc[(ch, p, "nominal")]
            for p in ("udp", "tcp")
        }
        add(
            "UDP-like is more vulnerable than TCP-like",
            ch,
            inc["udp"] > inc["tcp"],
            f"largest terminal-cost increase UDP {inc['udp']:.4f} vs TCP {inc['tcp']:.4f}",
        )
        for p in ("udp", "tcp"):
            h_ns, h_iid = hz[(ch, p, "nonstationary")], hz[(ch, p, "iid")]
            add(
                "non-stationary is never worse than the best IID attack (horizon cost)",
                f"{ch}, {p.upper()}",
                h_ns >= h_iid - 1e-9 * max(1.0, abs(h_iid)),
                f"expected horizon cost {h_ns:.4f} vs {h_iid:.4f}",
            )
        gap_tcp = mc[(ch, "tcp", "nonstationary")] - mc[(ch, "tcp", "iid")]
        add(
            "for TCP-like, non-stationary and IID are close",
            ch,
            abs(gap_tcp) <= 0.05 * mc[(ch, "tcp", "nominal")],
            f"terminal-cost difference {_signed(gap_tcp)} (5% of nominal = "
            f"{0.05 * mc[(ch, 'tcp', 'nominal')]:.4f})",
        )
    gap_s = mc[("shared", "udp", "nonstationary")] - mc[("shared", "udp", "iid")]
    gap_i = mc[("independent", "udp", "nonstationary")] - mc[("independent", "udp", "iid")]
    add(
        "non-stationary outperforms IID in closed loop (paper: 18.217 vs 13.26)",
        "independent, UDP",
        gap_i > 0,
        f"terminal-cost difference {_signed(gap_i)}",
    )
    vacuous = " (both zero: holds vacuously)" if max(abs(gap_s), abs(gap_i)) < 1e-12 else ""
    add(
        "the scalar-channel gap (non-stationary over IID) is smaller than the multi-channel one",
        "UDP",
        abs(gap_s) <= abs(gap_i),
        f"shared {_signed(gap_s)} vs independent {_signed(gap_i)}{vacuous}",
    )
    return pd.DataFrame(rows)


def _figures(rep: Reproduction, outdir: Path) -> list[Path]:
    """Figs. 3-4 of the paper (labels fig3, fig3a, fig4, fig4a) with a cost-over-time panel.

    One PNG per (channel, protocol): the mean state of each attack with its 5-95 % band
    (:func:`dosctl.plot.trajectories`) and the cumulative stage cost beside it.  The paper's
    channels ``shared`` / ``independent`` give ``fig3*`` / ``fig4*``; any other channel name
    gives ``trajectories_{channel}_{protocol}.png``.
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
        fig_name = names.get((channel, proto), "trajectories")
        sims = {a: rep.simulations[(channel, proto, a)] for a in ATTACKS}
        plant = rep.config.plants[channel]
        R = sims[ATTACKS[0]].realizations
        title = (
            f"{fig_name}: {proto.upper()}-like, M = {plant.channel_delivery}, "
            f"eps = {rep.config.epsilon[channel]} (mean of {R} runs, 5-95 % band)"
        )
        fig = trajectories(sims, cost_panel=True, title=title)
        paths.append(save_figure_atomic(fig, outdir / f"{fig_name}_{channel}_{proto}.png", dpi=110))
        plt.close(fig)
    return paths


def reproduce(
    out: str | Path = "dosctl-output",
    system: str | Path | None = None,
    realizations: int | None = None,
    echo: Callable[[str], None] = print,
    progress: bool | None = None,
) -> Reproduction:
    """Run the reproduction, print the tables through ``echo``, write CSV and PNG to ``out``.

    Every file is written atomically (temporary file, then rename).
    """
    rep = run_reproduction(system, realizations=realizations, progress=progress)
    cfg = rep.config
    outdir = Path(out)
    echo(f"dosctl reproduce: {cfg.name}")
    echo(f"system file: {cfg.path}")
    R = rep.simulations[next(iter(rep.simulations))].states.shape[0]
    T = rep.simulations[next(iter(rep.simulations))].states.shape[1] - 1
    echo(f"{R} realisations x {T} steps per configuration; paper values beside ours\n")
    titles = {
        "terminal_costs": "Terminal cost (mean cumulative stage cost at the last step)",
        "horizon_costs": "Expected horizon cost at X_0 (paper's model, eq11/eq:31)",
        "detection": f"Detection: probability of an alarm by the last step (burn-in "
        f"{DETECTION_BURN_IN})",
        "claims": "The paper's claims under our parameters",
    }
    written = []
    for key, df in rep.tables.items():
        echo(f"{titles[key]}:\n{format_table(df)}\n")
        written.append(write_text_atomic(outdir / f"{key}.csv", df.to_csv(index=False)))
    written += _figures(rep, outdir)
    echo(f"wrote {len(written)} files to {outdir}/ in {rep.seconds:.1f} s")
    return rep
