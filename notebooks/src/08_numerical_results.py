# %% [markdown]
# # 08 — Numerical results (Section VII) reproduced
#
# Section VII of the paper compares the nominal loop, the optimal IID attack and the
# non-stationary attack on one test system, for a shared channel $M = 0.7$ and independent
# channels $M = \mathrm{diag}(0.7, 0.01)$, each under TCP-like and UDP-like operation, with
# $\epsilon = 0.1$ ($L = 0.1 I$), averaging 1000 realisations. It reports one "terminal cost"
# per configuration and attack, and the mean state trajectories (figures `fig3`, `fig3a`,
# `fig4`, `fig4a`).
#
# `dosctl.paper.reproduce.run_reproduction()` runs all twelve simulations on the embedded paper
# test system (the same function runs any system file: `run_reproduction("my_plant.toml")`),
# with three attacks:
#
# * **nominal** — the channel as the operator assumes it;
# * **iid** — the optimal IID attack (Theorems 1-2 on the shared channel, the per-channel box QP
#   on independent channels), computed once at $X_0$ and **held fixed** for the whole run;
# * **nonstationary** — the Section VI attack, **re-solved from the current state at every
#   step** with its first block applied (receding horizon), so it adapts to each realisation.
#
# The terminal cost is read as the mean over realisations of the cumulative stage cost at the
# last step. All Monte Carlo runs are seeded, so the numbers below are deterministic; they are
# printed at 4 decimals. Remember: $V = 1$ means **delivered**.
#
# The tables are tidy: snake_case columns, one number per cell (the IID means are
# `iid_alpha_0`, `iid_alpha_1`, ...), and every row of `terminal_costs` names its `seed`,
# `steps` and `realizations`, so `dosctl simulate --channel C --protocol P --attack A --steps S
# --realizations R --seed K` re-runs it. The paper's numbers (`paper_terminal_cost`) appear
# because this is the paper's system, recognised by its $A$, $B$ and channels.

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import dosctl
from dosctl.paper.notebook import show
from dosctl.paper.reproduce import PAPER_TERMINAL_COSTS, claims_table, run_reproduction

fmt4 = lambda v: f"{v:.4f}"  # noqa: E731
# the embedded system, its [simulation] settings; the memory table's history-keeping closed
# loop (the slowest runs) is notebook 10's
rep = run_reproduction(readings_realizations=0)
cfg = rep.config

# %% [markdown]
# ## The parameters
# The paper gives $A$, $B$, the two channels, $\epsilon$ and the number of realisations. The
# horizon $N$, the weights $Q$, $\Omega$, $\Psi$, the noise covariance $\Sigma_W$, the initial
# state $X_0$ and the run length come from a reference that is not available; dosctl chooses
# them, with a reason for each, and **did not tune them** to hit the paper's numbers.

# %%
# NBVAL_CHECK_OUTPUT
design = cfg.designs["independent"]
plant = design.plant
print(cfg.name)
print("A =", plant.A.tolist(), "| B =", plant.B.tolist())
print("channels:", {ch: cfg.plants[ch].channel_delivery for ch in cfg.channels},
      "| epsilon:", cfg.epsilon)
print("CHOSEN: N =", design.horizon, "| Q =", design.Q.tolist(),
      "| Omega per step =", design.Omega[:2, :2].tolist(),
      "| Psi per step =", design.Psi[:2, :2].tolist())
print("CHOSEN: Sigma_W =", plant.noise_cov.tolist(), "| X0 =", plant.x_mean.tolist(),
      "| X0 covariance =", plant.x_cov.tolist())
print("CHOSEN: steps =", cfg.steps, "| realisations =", cfg.realizations, "| seed =", cfg.seed)
print()
for key, reason in cfg.reasons.items():
    print(f"{key:>10}: {reason}")

# %% [markdown]
# ## Terminal costs: the paper beside ours
# `terminal_cost_mc` is the mean of 1000 realisations with its 99% confidence interval
# (`terminal_cost_ci99_low`, `terminal_cost_ci99_high`); `terminal_cost_exact` is the
# expected cost from the exact first- and second-moment recursions of the jump-linear closed
# loop (`dosctl.expected_closed_loop_cost`), available whenever the delivery means do not depend
# on the state (nominal and IID). The non-stationary attacker is a state-feedback policy, so it
# has Monte Carlo only.

# %%
# NBVAL_CHECK_OUTPUT
costs = rep.terminal_costs.copy()
show(costs)
paper_col = {(r.channel, r.protocol, r.attack): r.paper_terminal_cost
             for r in costs.itertuples()}
print("paper column = PAPER_TERMINAL_COSTS:", paper_col == PAPER_TERMINAL_COSTS)

# %% [markdown]
# Our absolute numbers are not the paper's: the terminal cost scales with the unknown $Q$,
# $\Psi$, $\Sigma_W$, $X_0$ and run length. The relative increases over each configuration's own
# nominal cost are more comparable:

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for (ch, p), grp in costs.groupby(["channel", "protocol"], sort=False):
    g = grp.set_index("attack")
    for attack in ("iid", "nonstationary"):
        rows.append({
            "channel": ch, "protocol": p, "attack": attack,
            "paper_increase_pct": 100 * (g.loc[attack, "paper_terminal_cost"]
                                         / g.loc["nominal", "paper_terminal_cost"] - 1),
            "ours_increase_pct_mc":
                100 * (g.loc[attack, "terminal_cost_mc"] / g.loc["nominal", "terminal_cost_mc"] - 1),
        })
show(pd.DataFrame(rows), 2)

# %% [markdown]
# The Monte Carlo means agree with the exact values within their confidence intervals:

# %%
# NBVAL_CHECK_OUTPUT
ex = costs.dropna(subset=["terminal_cost_exact"])
inside = ((ex["terminal_cost_ci99_low"] <= ex["terminal_cost_exact"])
          & (ex["terminal_cost_exact"] <= ex["terminal_cost_ci99_high"]))
print("exact value inside the 99% CI:", int(inside.sum()), "of", len(ex))
print(f"largest |MC - exact|: "
      f"{np.abs(ex['terminal_cost_mc'] - ex['terminal_cost_exact']).max():.4f}")

# %% [markdown]
# ## Expected horizon cost at $X_0$ (the paper's model)
# What each attacker optimises: the expected cost over one horizon at $X_0$ (`eq11`/`eq:basic`
# for UDP-like, `eq:31` for TCP-like). The non-stationary optimum is certified (`ns_gap` is its
# optimality gap). This is where "the non-stationary attack is never worse than IID" holds by
# construction.

# %%
# NBVAL_CHECK_OUTPUT
hz = rep.horizon_costs.copy()
hz["ns_gap_below_1e-6"] = hz.pop("ns_gap") < 1e-6
hz["ns_minus_iid"] = hz["horizon_cost_nonstationary"] - hz["horizon_cost_iid"]
show(hz)

# %% [markdown]
# ## Mean state trajectories (figures `fig3`, `fig3a`, `fig4`, `fig4a`)
# Solid: the mean of 1000 realisations, with the 5-95% band of the realisations shaded.
# Dashed: the exact mean $E[X_k]$ from the moment recursion for the nominal and IID runs. The
# non-stationary curve lies on the IID one (identical runs on the shared channel); the attacks
# slow the convergence visibly only in the first 10-15 steps, UDP-like more than TCP-like.

# %%
labels = {"nominal": "nominal", "iid": "IID attack", "nonstationary": "non-stationary"}
figures = {("shared", "tcp"): "fig3", ("shared", "udp"): "fig3a",
           ("independent", "tcp"): "fig4", ("independent", "udp"): "fig4a"}
for (ch, p), name in figures.items():
    d = cfg.designs[ch]
    fig, axes = plt.subplots(1, d.plant.n, figsize=(11, 3.4))
    for attack in ("nominal", "iid", "nonstationary"):
        sim = rep.simulations[(ch, p, attack)]
        t = np.arange(sim.states.shape[1])
        mean = sim.states.mean(axis=0)
        q05, q95 = np.quantile(sim.states, [0.05, 0.95], axis=0)
        exact = None
        if attack != "nonstationary":
            delivery = None if attack == "nominal" else sim.means[0, 0]
            exact = dosctl.expected_closed_loop_cost(d, p, delivery, steps=cfg.steps).mean
        for i, ax in enumerate(axes):
            (line,) = ax.plot(t, mean[:, i], label=labels[attack])
            ax.fill_between(t, q05[:, i], q95[:, i], color=line.get_color(), alpha=0.15)
            if exact is not None:
                ax.plot(t, exact[:, i], "--", color=line.get_color(), lw=1)
            ax.set_xlabel("step k")
            ax.set_ylabel(f"x{i + 1}")
    axes[0].legend()
    fig.suptitle(f"{name}: {p.upper()}-like, M = {d.plant.channel_delivery}, "
                 f"eps = {cfg.epsilon[ch]}")
    plt.tight_layout()
    plt.show()

# %% [markdown]
# ## Detection
# The operator's monitor tests the running mean of deliveries against $[\mu - \epsilon,
# \mu + \epsilon]$. As printed, the test alarms at $k = 1$ with probability one (the running
# mean is 0 or 1), so the reproduction uses a burn-in of 10 steps. `alarm_probability_exact`
# is the exact probability for a constant mean (dynamic programming over delivery counts,
# `dosctl.alarm_probability`).

# %%
# NBVAL_CHECK_OUTPUT
show(rep.detection)

# %% [markdown]
# Even without an attack the monitor alarms in about 77-79% of the runs by step 50: with
# $\epsilon = 0.1$ and a fixed threshold, the running mean leaves the interval by chance. The
# attacks sit on the boundary of the region (mean 0.6 on channel 1, 0 on channel 2), and an
# attack whose mean is on the boundary crosses it about half the time: the alarm rate rises to
# about 87-90%. "Undetectable in expectation" is not undetected.
#
# ## The paper's claims under our parameters

# %%
# NBVAL_CHECK_OUTPUT
# each verdict from the difference the claim names with its 99% interval (the attacks of a
# configuration share their random numbers, so their differences are paired)
claims = claims_table(rep.terminal_costs, rep.horizon_costs, paper=rep.paper,
                      simulations=rep.simulations)
with pd.option_context("display.max_colwidth", 200, "display.width", 250):
    show(claims)

# %% [markdown]
# ## Memory in the attack: what the receding-horizon attacker actually does
# The IID attacker holds its mean fixed; the non-stationary attacker re-solves the Section VI
# problem from the current state at every step and applies the first block. The state changes
# direction along a run, so its first-step means could change. How often do they differ from
# the IID means?

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for ch in cfg.channels:
    for p in ("udp", "tcp"):
        iid = rep.simulations[(ch, p, "iid")]
        ns = rep.simulations[(ch, p, "nonstationary")]
        differs = np.any(~np.isclose(ns.means, iid.means), axis=-1)
        rows.append({"channel": ch, "protocol": p,
                     "iid means": np.array2string(iid.means[0, 0], precision=2),
                     "share of (run, step) where ns differs": float(differs.mean()),
                     "runs where ns ever differs": float(differs.any(axis=1).mean())})
show(pd.DataFrame(rows))

# %% [markdown]
# On the shared channel the non-stationary attacker applies **exactly the IID means** at every
# step of every run (notebook 07: its first step is 0.6 in every direction of the state). On
# independent channels it deviates in 1.5% (UDP-like) and 4.2% (TCP-like) of the steps, when the
# state's direction falls in one of the narrow switching bands of notebook 07.
#
# The horizon-cost gain of 0.0033 for TCP-like on independent channels comes from the *late*
# steps of the schedule at $X_0$ (notebook 07: channel 1 rises to 0.8 from step 5). A
# receding-horizon attacker never applies those steps: it applies only the first block, which in
# the direction of $X_0$ is the IID mean, and re-solves.
#
# The reproduction simulates the three attacks of a configuration with **common random numbers**
# (one seed per configuration: the same channel uniforms and noise), so where the means agree the
# realisations are identical and the paired difference of terminal costs measures the attack,
# not the sampling. Where the non-stationary attacker deviates, it wins in some runs and loses in
# others; the mean difference is of order 1e-5 and inside its 99% interval:

# %%
# NBVAL_CHECK_OUTPUT
rows = []
R = cfg.realizations
for ch in cfg.channels:
    for p in ("udp", "tcp"):
        iid = rep.simulations[(ch, p, "iid")]
        ns = rep.simulations[(ch, p, "nonstationary")]
        diff = ns.cumulative_cost[:, -1] - iid.cumulative_cost[:, -1]
        rows.append({"channel": ch, "protocol": p,
                     "identical runs": bool(np.array_equal(ns.states, iid.states)),
                     "paired ns - iid": float(diff.mean()),
                     "99% half-width": 2.5758 * float(diff.std(ddof=1)) / np.sqrt(R),
                     "largest |difference| in a run": float(np.abs(diff).max())})
sci = lambda v: f"{v:.2e}"  # noqa: E731
print(pd.DataFrame(rows).to_string(index=False, float_format=fmt4, formatters={
    "paired ns - iid": sci, "99% half-width": sci}))

# %% [markdown]
# Without common random numbers the comparison would be decided by noise: the same IID attack
# (shared channel, UDP-like, mean 0.6) simulated with five different seeds gives terminal costs
# that spread over about twice the 99% half-width of one run, far more than any non-stationary
# gain here.

# %%
# NBVAL_CHECK_OUTPUT
d = cfg.designs["shared"]
iid_means = rep.simulations[("shared", "udp", "iid")].means[0, 0]
tc = [dosctl.simulate(d, "udp", iid_means, steps=cfg.steps, realizations=R, seed=s).terminal_cost
      for s in range(1, 6)]
print("terminal cost of the same IID attack, seeds 1-5:", ", ".join(f"{v:.4f}" for v in tc))
print(f"spread (max - min): {max(tc) - min(tc):.4f}")

# %% [markdown]
# ## Discussion
# **Which claims hold under our parameters** (claims table above).
#
# * *UDP-like is more vulnerable than TCP-like*: holds on both channels (the largest
#   terminal-cost increase is 1.0059 against 0.5764 on the shared channel, 0.9350 against 0.6268
#   on independent channels).
# * *The non-stationary attack is never worse than the best IID attack*: holds for the expected
#   horizon cost, where it is a theorem (the IID schedules are a subset) and dosctl's optimum is
#   certified (gap < 1e-6). It is not a statement about 50-step Monte Carlo costs: the attacker
#   optimises one horizon from the current state, not the run.
# * *For TCP-like, non-stationary and IID are close*: holds, trivially: under common random
#   numbers their terminal costs agree to 4 decimals on both channels.
# * *Non-stationary outperforms IID in closed loop* (the paper's 18.217 against 13.26, UDP-like,
#   independent channels): **does not hold** — the paired difference is zero to 4 decimals.
# * *The scalar-channel gap is smaller than the multi-channel one*: holds only vacuously (both
#   gaps are zero to 4 decimals).
#
# **Why our numbers differ from the paper's.** The paper's test system comes from a reference we
# do not have. $N$, $Q$, $\Omega$, $\Psi$, $\Sigma_W$, $X_0$, the run length and what the
# "terminal cost" sums are unknown; we chose them (reasons printed above) and did **not** tune
# them. Absolute costs differ (ours 5.77-8.29, the paper's 7.35-18.22), and so do the relative
# increases: ours are 9-16% in every configuration, the paper's range from 0.3% (TCP-like, shared
# channel) to 137% (non-stationary, UDP-like, independent channels).
#
# **Receding horizon against a fixed mean.** The IID attacker computes its mean once at $X_0$ and
# holds it; the non-stationary attacker re-solves at every step and applies the first block of
# its schedule. On our parameters the optimal schedule is almost always "drop as much as the
# region allows" (the lowest mean on every channel), which *is* the IID attack. So attacker
# memory pays little: in the certified expected horizon cost the gain is 0 in three
# configurations and 0.0033 (0.06%) for TCP-like with independent channels, and in closed loop it
# is zero to 4 decimals. The paper's large non-stationary gain is not reproduced under our
# parameters; whether it appears under the paper's own (unknown) parameters cannot be decided
# from the paper.
