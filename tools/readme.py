"""Regenerate the generated blocks of README.md from runs of the code.

Blocks are delimited by ``<!-- generated:NAME -->`` and ``<!-- /generated:NAME -->``. Run from
the repository root::

    uv run python tools/readme.py

The test suite checks that the blocks equal what the code produces now.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd

from dosctl.infra.tables import format_markdown
from dosctl.model.protocols import as_protocol

__all__ = [
    "BLOCKS",
    "DEFENDER_TV_MONITORS",
    "README_COLUMNS",
    "benchmark_block",
    "bursty_block",
    "defender_block",
    "errata_block",
    "findings_block",
    "memory_block",
    "render",
    "terminal_cost_block",
]

#: Columns of ``terminal_costs.csv`` shown in the README, and their human headers there.
README_COLUMNS: dict[str, str] = {
    "channel": "channel",
    "protocol": "protocol",
    "attack": "attack",
    "paper_terminal_cost": "paper",
    "terminal_cost_mc": "ours (Monte Carlo)",
    "terminal_cost_ci99_low": "99% CI low",
    "terminal_cost_ci99_high": "99% CI high",
    "terminal_cost_exact": "ours (exact)",
}


def terminal_cost_block(costs: pd.DataFrame | None = None) -> str:
    """Paper vs ours: the terminal-cost table of ``dosctl reproduce`` (README headers)."""
    if costs is None:
        from dosctl.paper.reproduce import run_reproduction

        costs = run_reproduction().terminal_costs
    view = costs[list(README_COLUMNS)].rename(columns=README_COLUMNS)
    view["protocol"] = [str(as_protocol(p)) for p in view["protocol"]]
    return format_markdown(view)


def errata_block() -> str:
    """The errata found in the paper's closed forms (``dosctl.errata()``), one line each."""
    from dosctl.paper.errata import errata

    df = errata()
    df = df[df["status"] == "erratum"]
    rows = pd.DataFrame({
        "label": df["label"],
        "corrected": df["corrected"],
        "witness (live)": df["witness"],
    })
    return format_markdown(rows)


def findings_block() -> str:
    """Numbers quoted in "What was found beyond the paper", computed on the paper system."""
    from dosctl.infra.config import load_system
    from dosctl.loop.moments import critical_delivery
    from dosctl.monitors.detection import alarm_probability, false_alarm_probability

    cfg = load_system()
    region = cfg.region("shared")
    T = cfg.steps
    lo = float(region.bounds[0][0])
    rows = []
    for burn in (0, 10, 20):
        rows.append({
            "monitor (shared channel, mu 0.7, eps 0.1)": f"burn-in {burn}",
            f"false alarm by step {T}": float(false_alarm_probability(region, T, burn_in=burn)[-1]),
            f"boundary attack (alpha = {lo:g}) caught by step {T}": float(
                alarm_probability(lo, region, T, burn_in=burn)[-1]
            ),
        })
    crit = [{
        "channel": ch,
        "protocol": p,
        "model cost at X0": d.expected_cost(p),
        "exact cost at X0": d.exact_expected_cost(p),
        "critical delivery (mean-square)": critical_delivery(d, p),
    } for ch, d in cfg.designs.items() for p in ("udp", "tcp")]
    return format_markdown(pd.DataFrame(rows)) + "\n\n" + format_markdown(pd.DataFrame(crit))


#: The state correlations of the README's bursty-loss table.
BURSTY_CORRELATIONS = (0.0, 0.5, 0.75, 0.9, 0.95)


def bursty_block() -> str:
    """Burstiness at the paper's nominal mean delivery (shared channel): cost, margin, alarms."""
    from dosctl.infra.config import load_system
    from dosctl.loop.moments import critical_delivery
    from dosctl.studies.bursty import burstiness_table

    cfg = load_system()
    d, T = cfg.designs["shared"], cfg.steps
    tabs = {p: burstiness_table(d, p, BURSTY_CORRELATIONS, steps=T) for p in ("udp", "tcp")}
    udp = tabs["udp"]

    def at(column: str, correlation: float) -> float:
        return float(udp.loc[udp["correlation"] == correlation, column].iloc[0])

    unstable = udp.loc[~udp["mean_square_stable"], "correlation"]
    first = f"{unstable.iloc[0]:g}" if len(unstable) else "none of the correlations shown"
    mu = float(d.plant.channel.spec)  # type: ignore[arg-type]
    text = (
        f"At the paper's nominal mean delivery {mu:g} (shared channel, {T} steps, exact), "
        f"burstiness alone multiplies the UDP-like expected cost by "
        f"{at('terminal_cost', 0.9) / at('terminal_cost', 0.0):.1f} at state "
        f"correlation 0.9 and the loop stops being mean-square stable at {first}, although the "
        f"IID critical delivery is {critical_delivery(d, 'udp'):.3f}. The paper's running mean "
        f"(burn-in 10) calibrated to 5 % false alarms under IID loss alarms with probability "
        f"{at('iid_false_alarm_on_chain', 0.75):.2f} on the channel of correlation 0.75."
    )
    cols = {"correlation": "correlation", "mean_burst_length": "mean burst",
            "terminal_cost": "cost", "cost_increase_pct": "increase (%)",
            "spectral_radius": "spectral radius", "iid_false_alarm_on_chain":
            "IID-calibrated false alarm", "chain_threshold": "chain-calibrated eps"}
    view = pd.concat([t.assign(protocol=str(as_protocol(p))) for p, t in tabs.items()])
    view = view[["protocol", *cols]].rename(columns=cols)
    return text + "\n\n" + format_markdown(view)


#: Columns of ``memory.csv`` shown in the README, and their headers there.
MEMORY_COLUMNS: dict[str, str] = {
    "channel": "channel",
    "protocol": "protocol",
    "reading": "reading",
    "realizations": "realisations",
    "horizon_gain_over_iid_pct": "open loop at X0: gain over IID (%)",
    "terminal_cost_mc": "closed loop: terminal cost",
    "gain_over_iid_pct": "gain over IID (%)",
    "catch_probability": "P(caught by the end)",
    "paper_gain_over_iid_pct": "paper: gain (%)",
}


def _pct(v: float) -> str:
    return f"{round(v, 1) + 0.0:+.1f} %"


def _history_sentence(memory: pd.DataFrame) -> str:
    """The closed-loop rows of the history-keeping receding attacker, in one sentence."""
    hist = memory[memory["reading"].isin(["running-mean", "horizon-mean"])]
    ran = hist[hist["status"] == "receding with history"]
    if ran.empty:
        return ("Their closed-loop rows, where the receding attacker keeps the monitor's "
                "history, were not run (`dosctl reproduce --readings-realizations 0`).")
    R = int(ran["realizations"].iloc[0])
    decisions = int(ran["decisions"].sum())
    uncertified = int(ran["uncertified_decisions"].sum())
    c_lo, c_hi = float(ran["catch_probability"].min()), float(ran["catch_probability"].max())
    catch = f"{c_lo:.2f}" if c_lo == c_hi else f"{c_lo:.2f} to {c_hi:.2f}"
    low = float(ran["catch_ci99_low"].min())
    return (
        f"In closed loop the receding attacker that keeps the monitor's history ({R} "
        f"realisations per configuration, {decisions:,} decisions, each a certified polytope "
        f"QP, {uncertified} of them uncertified) raises the terminal cost by "
        f"{_pct(float(ran['gain_over_iid_pct'].min()))} to "
        f"{_pct(float(ran['gain_over_iid_pct'].max()))} over IID, but the monitor catches it "
        f"with probability {catch} (Monte Carlo; the lowest 99 % bound is {low:.2f}): it keeps "
        f"the *expected* running mean inside C while the monitor tests the realised one."
    )


def memory_block(memory: pd.DataFrame | None = None) -> str:
    """Does memory pay? The answer in sentences and the ``memory`` table of ``dosctl reproduce``.

    Every number is read from the table (a fresh run when ``memory`` is ``None``).
    """
    if memory is None:
        from dosctl.paper.reproduce import run_reproduction

        memory = run_reproduction().memory
    m = memory.set_index(["channel", "protocol", "reading"])

    def at(reading: str, col: str, channel: str = "independent", proto: str = "udp") -> float:
        value: Any = m.loc[(channel, proto, reading), col]
        return float(value)

    T = int(memory["steps"].iloc[0])
    per_step = memory[memory["reading"] == "per-step"]
    budget = memory[memory["reading"] == "alarm-budget"]
    best = float(per_step["gain_over_iid_pct"].abs().max())
    text = (
        f"Under Section VI as printed (every step's mean in C) memory pays nothing in closed "
        f"loop: the receding attacker's terminal cost is within {best:.2f} % of the IID "
        f"attack's in every configuration ({_pct(at('per-step', 'gain_over_iid_pct'))} with "
        f"independent channels under UDP-like, where the paper reports "
        f"{_pct(at('per-step', 'paper_gain_over_iid_pct'))}). "
        f"Looser readings let the attacker gain much more over one horizon at X0 (independent "
        f"UDP-like: {_pct(at('horizon-mean', 'horizon_gain_over_iid_pct'))} when only the "
        f"horizon's mean must lie in C, {_pct(at('running-mean', 'horizon_gain_over_iid_pct'))} "
        f"under the monitor's running mean, which tests no step of a horizon inside its "
        f"burn-in). {_history_sentence(memory)} "
        f"At equal risk, under an exact alarm budget equal to the IID attack's probability of "
        f"being caught by step {T} ({at('alarm-budget', 'budget'):.3f}), the best schedule "
        f"found raises the terminal cost by {_pct(float(budget['gain_over_iid_pct'].min()))} "
        f"to {_pct(float(budget['gain_over_iid_pct'].max()))} over IID "
        f"({', '.join(sorted(set(budget['status'])))}): memory pays when the attacker times "
        f"its drops against the monitor, not under the paper's per-step reading."
    )
    view = memory[list(MEMORY_COLUMNS)].rename(columns=MEMORY_COLUMNS)
    view["protocol"] = [str(as_protocol(p)) for p in view["protocol"]]
    return text + "\n\n" + format_markdown(view)

#: Monitors of the README's second defender table: the paper's running mean and the CUSUMs.
DEFENDER_TV_MONITORS = (("running_mean", 10.0), ("cusum", 0.1), ("cusum", 0.2))


def _span(values: pd.Series, fmt: str = ".0f") -> str:
    lo, hi = float(values.min()), float(values.max())
    return f"{lo:{fmt}}" if f"{lo:{fmt}}" == f"{hi:{fmt}}" else f"{lo:{fmt}}-{hi:{fmt}}"


def defender_block(df: pd.DataFrame | None = None, tv: pd.DataFrame | None = None,
                   game: pd.DataFrame | None = None) -> str:
    """The defender's frontier on the paper system at false alarm 0.01 by step 50 (seed 0).

    First table: ``dosctl defend``'s default grid (both channels and protocols, the members
    ``CLI_MONITORS``, IID attacks, budget 0.1). Second table: the paper's running mean and
    two CUSUMs against every attack family (IID, front-loaded, the free schedule with its
    bound, and the randomised attack). Third table: the randomised defence on the shared
    channel (``dosctl defend --game``). The sentences are written from the tables.
    """
    from dosctl.studies.defender import (
        CLI_MONITORS,
        DEFAULT_BUDGET,
        PAPER_MONITOR,
        defence_game_table,
        defender_grid,
        defender_study,
        frontier_summary,
        recommend_monitor,
    )

    fa, T = 0.01, 50
    if df is None:
        grid = defender_grid(monitors=CLI_MONITORS, false_alarms=(fa,), steps=T,
                             families=("iid",))
        df = defender_study(executor="serial", grid=grid, seed=0)
    if tv is None:
        grid = defender_grid(monitors=DEFENDER_TV_MONITORS, false_alarms=(fa,), steps=T,
                             families=("iid", "front-loaded", "schedule", "mixed"),
                             scaled=False)
        tv = defender_study(executor="serial", grid=grid, seed=0)
    if game is None:  # the first table's shared-channel monitors, calibrated there
        game = defence_game_table(df[df["channel"] == "shared"])
    rec, rec_tv = recommend_monitor(df), recommend_monitor(tv)
    paper = tv[(tv["monitor"] == PAPER_MONITOR[0]) & (tv["parameter"] == PAPER_MONITOR[1])]
    ratio = paper["cost_increase"] / paper["increase_iid"]
    n_cert = int(rec_tv["certified"].sum())
    mixed_cert = bool(rec_tv["mixed_certified"].all())
    rel_gap = tv["upper_increase"] / tv["cost_increase"]
    text = (
        f"Every monitor of `dosctl.monitors` is calibrated to the same false-alarm probability, "
        f"{fa:g} by step {T} (exactly; the EWMA by seeded Monte Carlo), and the worst attack "
        f"against each is searched at the same alarm budget, {DEFAULT_BUDGET:g} by step {T}. "
        f"Against IID attacks (first table: `dosctl defend`'s default grid, certified) the "
        f"best monitor is {', '.join(sorted(set(rec['recommended'])))} in every case, which "
        f"cuts the worst cost increase of the paper's running mean with burn-in 10 by "
        f"{_span(100 * rec['margin_relative'])} %. Time-varying schedules (second table: "
        f"front-loaded drops, certified within their family, and a free schedule, a local "
        f"optimum) raise the paper's monitor's worst case {_span(ratio)} times over its IID "
        f"worst case; {', '.join(sorted(set(rec_tv['recommended'])))} still wins, by "
        f"{_span(100 * rec_tv['margin_relative'])} %. A monitor that forgets (or, with a "
        f"burn-in, ignores) the start of the run is attacked there.\n\n"
        f"That ranking is certified in {n_cert} of {len(rec_tv)} cases. The free schedule's "
        f"upper bound (`bound` below) is the value of the attacker who randomises: cost and "
        f"alarm are multilinear in the delivery means, so the budget's Lagrangian peaks at a "
        f"deterministic schedule, and a coin at the start (the worst silent schedule with "
        f"probability {1 - DEFAULT_BUDGET:g}, the worst of all with "
        f"probability {DEFAULT_BUDGET:g}) attains it. It is {_span(rel_gap, '.1f')} times the "
        f"worst schedule of means found, so it cannot rank the monitors against schedules of "
        f"means. Against the randomised attack itself (`randomised`, exact and certified on "
        f"both sides where `status` says so) the best monitor is "
        f"{', '.join(sorted(set(rec_tv['recommended_mixed'])))}"
        f"{', certified in every case' if mixed_cert else ' (not certified everywhere)'}."
    )
    view = frontier_summary(df).drop(columns=["false_alarm"])
    view["protocol"] = [str(as_protocol(p)) for p in view["protocol"]]
    view = view.rename(columns={"running_mean": "running mean (best burn-in)",
                                "margin_relative": "margin (relative)"})
    tv_view = tv[["channel", "protocol", "label", "false_alarm_achieved", "increase_iid",
                  "increase_front-loaded", "increase_schedule", "upper_increase",
                  "increase_mixed", "status_mixed", "before_alarm_schedule"]].rename(columns={
                      "label": "monitor",
                      "false_alarm_achieved": "false alarm",
                      "increase_iid": "worst IID",
                      "increase_front-loaded": "worst front-loaded",
                      "increase_schedule": "worst schedule",
                      "upper_increase": "bound",
                      "increase_mixed": "randomised",
                      "status_mixed": "status",
                      "before_alarm_schedule": "cost before alarm (absolute)"})
    tv_view["protocol"] = [str(as_protocol(p)) for p in tv_view["protocol"]]
    out = text + "\n\n" + format_markdown(view) + "\n\n" + format_markdown(tv_view)
    if len(game):
        out += (
            "\n\nThe randomised defence (`dosctl defend --game`, shared channel): the operator "
            "draws its monitor at random, each calibrated to the same false-alarm rate, and "
            "the randomised attacker knows the mixture, not the draw. The game's value lies "
            "between `value` (a mixture of schedules the attacker can play against every "
            "choice of the operator) and `upper bound` (what `mixture` holds every such "
            f"attacker to); against the best monitor alone "
            f"({', '.join(sorted(set(game['best_pure'])))}, column `alone`) randomising "
            f"saves at most "
            f"{_span(game['best_pure_increase'] - game['value'], '.2f')} and, for certain, "
            f"{_span(game['gain'].clip(lower=0.0), '.2f')}."
        )
        gv = game[["protocol", "mixture", "value", "upper_bound", "certified", "best_pure",
                   "best_pure_increase", "response"]].rename(columns={
                       "upper_bound": "upper bound", "best_pure": "best alone",
                       "best_pure_increase": "alone", "response": "attacker's response"})
        gv["protocol"] = [str(as_protocol(p)) for p in gv["protocol"]]
        out += "\n\n" + format_markdown(gv)
    return out


#: Where the committed benchmark run lives (``uv run python -m benchmarks`` writes it).
BENCH_RESULTS = Path(__file__).resolve().parent.parent / "benchmarks" / "results"
#: The peers of the solver benchmark, in the order shown.
BENCH_PEERS = ("gurobi", "xpress", "scip")


def _ratio(v: float) -> str:
    return f"{v:.2f}"


def benchmark_block(results: Path | None = None) -> str:
    """The committed benchmark run (``benchmarks/results/``) in words and two tables.

    Reads the CSV files and ``meta.json`` written by ``uv run python -m benchmarks``; nothing is
    timed here, so the block changes only when a new run is committed.
    """
    import json
    import math

    res = BENCH_RESULTS if results is None else results
    meta = json.loads((res / "meta.json").read_text(encoding="utf-8"))
    paper = pd.read_csv(res / "solver_paper.csv")
    summary = pd.read_csv(res / "solver_summary.csv")
    dense = pd.read_csv(res / "solver_dense.csv")
    lines = [
        f"From the committed run of {_run_of(meta, 'solver_paper')}. Ratios are the peer's "
        "time over dosctl's, single-threaded and interleaved on identical data.",
        "",
    ]
    peers = [p for p in BENCH_PEERS if f"ratio_{p}" in paper.columns]
    rows = []
    for _, r in summary.iterrows():
        fam = paper if r["channel"] == "all" else paper[
            (paper["channel"] == r["channel"]) & (paper["protocol"] == r["protocol"])]
        row: dict[str, Any] = {
            "channel": r["channel"],
            "protocol": r["protocol"] if r["channel"] == "all" else str(as_protocol(r["protocol"])),
            "instances": int(r["instances"]),
            "certified": int(fam["certified"].sum()),
            "agree": int(fam["agree"].sum()),
        }
        for peer in peers:
            if f"ratio_{peer}_geomean" not in r or math.isnan(r[f"ratio_{peer}_geomean"]):
                continue
            row[f"{peer} median"] = _ratio(r[f"ratio_{peer}_median"])
            row[f"{peer} min"] = _ratio(r[f"ratio_{peer}_min"])
            row[f"{peer} geomean"] = _ratio(r[f"ratio_{peer}_geomean"])
        rows.append(row)
    table = pd.DataFrame(rows)
    lines += ["Paper attack QPs (Nm = 20 to 200, three state directions; median of 3 runs):", "",
              format_markdown(table), ""]
    if "ratio_gurobi_geomean" in summary.columns:
        total = summary[summary["channel"] == "all"].iloc[0]  # summarise's row over all
        lo, gm = float(total["ratio_gurobi_min"]), float(total["ratio_gurobi_geomean"])
        lines += [
            f"Against Gurobi: slowest ratio {lo:.2f} (goal: at least 1 on every "
            f"instance: {'met' if lo >= 1.0 else 'not met'}), geometric mean {gm:.2f} "
            f"(goal: at least 3: {'met' if gm >= 3.0 else 'not met'}).",
            "",
        ]
    drows = []
    for _, r in dense.iterrows():
        row = {"n": int(r["n"]), "seed": int(r["seed"]),
               "dosctl s": f"{r['dosctl_s']:.2f}", "certified": bool(r["certified"]),
               "nodes": int(r["nodes"])}
        for peer in ("gurobi", "xpress"):
            if f"{peer}_s" in dense.columns and not math.isnan(r[f"{peer}_s"]):
                stopped = str(r.get(f"{peer}_stopped_at_limit", "")) == "True"
                row[f"{peer} s"] = f"{r[f'{peer}_s']:.2f}" + (" (limit)" if stopped else "")
        drows.append(row)
    met = int(dense["target_met"].sum())
    lines += [
        "Dense random box QPs (`H = (M + M')/sqrt 2` with standard normal `M`, box [0, 1]; one "
        "run per seed; \"(limit)\": stopped by the 30 s limit without a certificate):",
        "",
        format_markdown(pd.DataFrame(drows)),
        "",
        f"Certified within 5 s: {met} of {len(dense)} seeds.",
    ]
    if (res / "families_summary.csv").is_file():
        lines += ["", *_families_lines(res, meta)]
    return "\n".join(lines)


def _run_of(meta: dict[str, Any], table: str) -> str:
    """Which committed run wrote ``table``: its own record, the last run, or ``other_tables``."""
    own = (meta.get("runs") or {}).get(table)
    if own is not None:
        return (f"{own['date'][:10]} (`{own['command']}`; {own['machine']}; load average "
                f"{own.get('load_average', 'not recorded')})")
    tables = {t.strip() for t in str(meta.get("tables", "")).split(",")}
    if table in tables or not meta.get("other_tables"):
        return (f"{meta['date'][:10]} (`{meta['command']}`; {meta['machine']}; load average "
                f"{meta.get('load_average', 'not recorded')})")
    date, _, command = str(meta["other_tables"]).partition(": ")
    return f"{date[:10]} (`{command}`)"


def _families_lines(res: Path, meta: dict[str, Any]) -> list[str]:
    """The families of instances the solver was not tuned for, per family against the peers."""
    import math

    fam = pd.read_csv(res / "families_summary.csv")
    seeds = pd.read_csv(res / "families.csv")["seed"].unique()
    rows = []
    for _, r in fam.iterrows():
        row: dict[str, Any] = {"family": r["family"], "instances": int(r["instances"]),
                               "certified": int(r["certified"]),
                               "no peer better": bool(r["none_better"]),
                               "dosctl median s": f"{r['dosctl_median_s']:.4f}"}
        for peer in BENCH_PEERS:
            for stat in ("min", "median", "geomean"):
                v = r.get(f"ratio_{peer}_{stat}")
                if peer == "gurobi" or stat == "geomean":
                    row[f"{peer} {stat}"] = "—" if v is None or math.isnan(v) else _ratio(v)
        row["goal met"] = bool(r["target_met"])
        rows.append(row)
    met = [str(r["family"]) for _, r in fam.iterrows() if bool(r["target_met"])]
    missed = [str(r["family"]) for _, r in fam.iterrows() if not bool(r["target_met"])]
    return [
        f"Families of instances the solver was not tuned for (run of {_run_of(meta, 'families')}"
        f"; base seed {', '.join(str(int(v)) for v in seeds)}, drawn at run time; CPU seconds; "
        "goals: Gurobi / dosctl at least 1 at the geometric mean and no instance below 1/3, "
        "at least 2 for the polytope family):",
        "",
        format_markdown(pd.DataFrame(rows)),
        "",
        f"Goal met: {', '.join(met) or 'none'}; not met: {', '.join(missed) or 'none'}.",
    ]


BLOCKS: dict[str, Callable[[], str]] = {
    "memory": memory_block,
    "findings": findings_block,
    "terminal-costs": terminal_cost_block,
    "errata": errata_block,
    "defender": defender_block,
    "benchmark": benchmark_block,
    "bursty": bursty_block,
}


def render(text: str, blocks: dict[str, str]) -> str:
    """Replace each generated block of ``text`` by ``blocks[name]``."""
    for name, body in blocks.items():
        tag = re.escape(name)
        pattern = re.compile(
            rf"(<!-- generated:{tag} -->\n)(?:.*?\n)?(<!-- /generated:{tag} -->)", re.S
        )
        if not pattern.search(text):
            raise KeyError(f"README has no generated block {name!r}")
        def fill(m: re.Match[str], body: str = body) -> str:
            return m.group(1) + body + "\n" + m.group(2)

        text = pattern.sub(fill, text)
    return text


def main() -> None:
    """Rewrite README.md in the current folder (atomically)."""
    from dosctl.infra._io import write_text_atomic

    path = Path("README.md")
    text = render(path.read_text(encoding="utf-8"), {k: f() for k, f in BLOCKS.items()})
    write_text_atomic(path, text)
    print(f"updated {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
