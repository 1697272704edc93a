# %% [markdown]
# # 13 — Bursty loss: Gilbert–Elliott channels
#
# Beyond the paper, whose deliveries are independent Bernoulli draws (label `eq1`; $V = 1$ means
# **delivered**). Real links lose packets in bursts. A Gilbert–Elliott link is good or bad; it
# delivers with probability $d_G$ when good and $d_B$ when bad, and moves good → bad with
# probability $p$, bad → good with $r$. Its stationary mean delivery is
# $\mu = \pi_G d_G + \pi_B d_B$ with $\pi = (r, p)/(p + r)$, the correlation of its state one
# step apart is $\lambda = 1 - p - r$; $\lambda = 0$ is the paper's IID channel.
#
# This notebook holds the embedded system's nominal mean delivery fixed and makes its losses
# bursty (a link that delivers when good and loses when bad), and asks what burstiness alone
# does — all exact, from the mode-conditioned moments of the Markov jump linear system and the
# running mean's count programme with the chain's state (`docs/bursty.md`):
#
# 1. to the expected cost of the run and to the stability margin;
# 2. to the paper's monitor, calibrated to a false-alarm rate under IID loss;
# 3. where the loop stops being mean-square stable in the $(p, r)$ plane;
#
# checks the exact numbers against Monte Carlo runs that draw the chain, then shows every
# monitor's real false-alarm rate on the bursty channel and the attacker who acts on the chain.

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import dosctl
from dosctl.paper.notebook import num, show
from dosctl.studies.bursty import burstiness_table

cfg = dosctl.load_system()
T = cfg.steps  # the reproduction's run length (50 steps)
CORRELATIONS = (0.0, 0.25, 0.5, 0.75, 0.9, 0.95)

# %% [markdown]
# ## 1. Cost and stability margin against burstiness, at the nominal mean
# Shared channel ($\mu = 0.7$) and independent channels ($\mu = (0.7, 0.01)$), UDP-like and
# TCP-like. `terminal_cost` is the exact expected cost summed over the run,
# `cost_increase_pct` its increase over the IID channel of the same mean, `spectral_radius`
# that of the augmented second-moment operator (mean-square stable iff below 1).

# %%
# NBVAL_CHECK_OUTPUT
tables = {}
for channel in ("shared", "independent"):
    for protocol in ("udp", "tcp"):
        tab = burstiness_table(cfg.designs[channel], protocol, CORRELATIONS, steps=T)
        tab.insert(0, "protocol", protocol)
        tab.insert(0, "channel", channel)
        tables[channel, protocol] = tab
cost_cols = ["channel", "protocol", "correlation", "mean_burst_length", "terminal_cost",
             "cost_increase_pct", "spectral_radius"]
every = pd.concat(tables.values(), ignore_index=True)
show(every[cost_cols])

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
for (channel, protocol), tab in tables.items():
    axes[0].plot(tab["correlation"], tab["terminal_cost"], marker="o",
                 label=f"{channel}, {protocol}")
    axes[1].plot(tab["correlation"], tab["spectral_radius"], marker="o",
                 label=f"{channel}, {protocol}")
axes[0].set(xlabel="state correlation $\\lambda$", ylabel=f"expected cost over {T} steps",
            yscale="log", title="cost at equal mean delivery")
axes[1].axhline(1.0, color="k", lw=0.8, ls="--")
axes[1].set(xlabel="state correlation $\\lambda$", ylabel="spectral radius",
            title="mean-square stability margin")
axes[0].legend(fontsize=8)
fig.tight_layout()

# %% [markdown]
# At the same mean delivery, burstiness alone multiplies the cost: the loop spends long
# stretches open while the plant's unstable mode ($\rho(A) > 1$) grows, and the margin to
# mean-square instability shrinks as the bursts lengthen until, at the largest correlation of
# the table, the loop is no longer mean-square stable — at a mean delivery far above the IID
# critical delivery of section 3.

# %%
# NBVAL_CHECK_OUTPUT
shared_udp = tables["shared", "udp"].set_index("correlation")
ratio = shared_udp.loc[0.9, "terminal_cost"] / shared_udp.loc[0.0, "terminal_cost"]
rho0, rho9 = shared_udp.loc[0.0, "spectral_radius"], shared_udp.loc[0.9, "spectral_radius"]
print(f"shared channel, UDP-like: cost x{num(ratio, 2)} at lambda 0.9 over the IID channel; "
      f"spectral radius {num(rho0, 3)} -> {num(rho9, 3)}")

# %% [markdown]
# ## 2. The paper's monitor on a bursty channel
# The running-mean test (burn-in 10) calibrated to a false-alarm rate of 5 % by step 50 under
# IID loss (`iid_threshold`), run on the bursty channel of the same mean: its real false-alarm
# rate (`iid_false_alarm_on_chain`, exact), and the half-width a calibration under the chain
# needs (`chain_threshold`, `dosctl.calibrate(..., chain=)`) with the rate it achieves. A
# half-width that covers $[0, 1]$ never alarms: on the burstiest channels the running mean
# cannot be calibrated to 5 % at all, because a single long burst right after the burn-in
# already empties it.

# %%
# NBVAL_CHECK_OUTPUT
mon_cols = ["channel", "correlation", "iid_threshold", "iid_false_alarm_on_chain",
            "chain_threshold", "chain_false_alarm"]
show(every[every["protocol"] == "udp"][mon_cols])

# %% [markdown]
# ## 3. The critical curve in the $(p, r)$ plane
# For each $p$, the smallest recovery probability $r$ that keeps the loop mean-square stable
# (`dosctl.critical_curve`, the counterpart of `critical_delivery`), the same chain on every
# draw. On the diagonal $p + r = 1$ the chain is IID, and there the curve meets the IID critical
# delivery (`critical_delivery`): the mean delivery of a chain on the curve rises far above it
# as the correlation grows.

# %%
# NBVAL_CHECK_OUTPUT
ps = np.array([0.02, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0])
curves = {}
for channel in ("shared", "independent"):
    curve = dosctl.critical_curve(cfg.designs[channel], "udp", ps, grid=101)
    curve.insert(0, "channel", channel)
    curves[channel] = curve
show(pd.concat(curves.values(), ignore_index=True))
iid_critical = dosctl.critical_delivery(cfg.designs["shared"], "udp")
on_diagonal = dosctl.critical_curve(cfg.designs["shared"], "udp", [1 - iid_critical])
print(f"IID critical delivery, shared channel, UDP-like: {num(iid_critical)}; the curve at "
      f"p = 1 - that: critical r {num(on_diagonal['critical_bad_to_good'].iloc[0])}")

# %%
fig, ax = plt.subplots(figsize=(5, 3.6))
for channel, curve in curves.items():
    ax.plot(curve["good_to_bad"], curve["critical_bad_to_good"], marker="o", label=channel)
ax.plot([0, 1], [1, 0], color="k", lw=0.8, ls=":", label="IID ($p + r = 1$)")
ax.set(xlabel="good → bad $p$", ylabel="critical bad → good $r$",
       title="mean-square stable above the curve (UDP-like)")
ax.legend(fontsize=8)
fig.tight_layout()

# %% [markdown]
# ## 4. Monte Carlo draws of the chain agree with the exact numbers
# `dosctl.simulate` on a plant whose channel is a Gilbert–Elliott channel draws the chain (the
# same seed gives the same numbers); the exact cost and the exact alarm probability of the
# chain-calibrated monitor lie inside the simulation's 99.9 % intervals.

# %%
# NBVAL_CHECK_OUTPUT
design = cfg.designs["shared"]
chain = dosctl.GilbertElliott.with_mean(0.7, 0.75)
bursty_plant = design.plant.with_channel(dosctl.Channel.gilbert_elliott(
    float(chain.good_to_bad[0]), float(chain.bad_to_good[0]), shared=True))
bursty = dosctl.MPCDesign(bursty_plant, design.horizon, design.Q, design.Omega, design.Psi)
monitor = dosctl.calibrate(dosctl.RunningMeanMonitor(0.7, 0.1, burn_in=10), 0.05, T,
                           chain=chain).monitor
sim = dosctl.simulate(bursty, "udp", steps=T, realizations=4000, seed=0, monitor=monitor)
exact = dosctl.expected_closed_loop_cost(bursty, "udp", steps=T).terminal_cost
lo, hi = sim.terminal_cost_ci(0.999)
alo, ahi = sim.alarms.rate_ci(0.999)
print(f"cost: exact {num(exact)}, Monte Carlo interval [{num(lo)}, {num(hi)}], "
      f"inside: {lo <= exact <= hi}")
print(f"alarm by step {T}: exact {num(sim.alarms.exact.values[-1])}, Monte Carlo interval "
      f"[{num(alo)}, {num(ahi)}], inside: {alo <= sim.alarms.exact.values[-1] <= ahi}")

# %% [markdown]
# ## 5. Every monitor on a bursty channel
# Each monitor of `dosctl defend` calibrated to a 5 % false-alarm rate under IID loss, then run
# on the bursty channel of the same mean (shared channel): its real false-alarm rate by step
# $T$. Exact where the monitor's programme is (running mean, window, CUSUM: the programme
# carries the chain's state); the EWMA's state space grows with $T$, so it is Monte Carlo, with
# its interval.

# %%
# NBVAL_CHECK_OUTPUT
from dosctl.studies.bursty import iid_calibrated_false_alarms

fa = iid_calibrated_false_alarms(cfg.designs["shared"], steps=T)
show(fa[["monitor", "correlation", "iid_false_alarm", "false_alarm_on_chain", "method"]])

# %% [markdown]
# ## 6. The attacker on the chain: burstiness or added losses?
# `dosctl.markov_attack` sets the chain (its $p, r$; the link still delivers when good and
# loses when bad) to maximise the exact expected cost of the run, with the stationary mean
# inside the detection region $[\mu - \epsilon, \mu + \epsilon]$, certified by branch and
# bound over boxes of chains. Against the paper's IID attacker at the region's edge: the
# Markov attacker at the same mean, anywhere in the region, and keeping the nominal mean (only
# burstier). The correlation band bounds how bursty the attacker may make the link: by default
# a correlation time up to the run (correlation $\le 1 - 1/T$), then at most $0.5$.

# %%
# NBVAL_CHECK_OUTPUT
from dosctl.studies.bursty_attack import bursty_attack_table

cols = ["attacker", "mean_delivery", "correlation", "mean_burst_length", "expected_cost",
        "gain_over_iid", "certified"]
for band in (None, (0.0, 0.5)):
    for protocol in ("udp", "tcp"):
        tab = bursty_attack_table(cfg.designs["shared"], protocol, steps=T, correlation=band)
        print(f"{protocol}, correlation band {'default' if band is None else band}:")
        show(tab[cols])

# %% [markdown]
# The mean-only region is blind to burstiness: keeping the nominal mean and only making the
# losses bursty already raises the cost far beyond the IID attacker's. An operator who also
# watches an alarm budget (`markov_attack(..., monitor=..., probability=...)`) sees bursts: the
# monitors above alarm far more often on bursty deliveries (section 5), which is what limits
# that attacker (next section).

# %% [markdown]
# ## 7. Which monitor still wins when the channel is bursty
# The shared channel made bursty at the nominal mean (correlation $0.5$, the link delivering
# when good and losing when bad). Each monitor of `dosctl defend` is calibrated to a 1 %
# false-alarm rate by step $T$ under this nominal chain, and the attacker sets the chain
# within an alarm budget of $0.1$ by step $T$: the worst stationary Markov attack against that
# monitor (`markov_attack(..., monitor=..., probability=0.1)`, certified by its branch and
# bound, whose boxes of chains are dropped by a lower bound of the monitor's alarm over the
# box). `dosctl defend` on a config with such an entry prints the same ranking.

# %%
# NBVAL_CHECK_OUTPUT
from dosctl.studies.defender import CLI_MONITORS, make_monitor, monitor_label

chain = dosctl.GilbertElliott.with_mean(0.7, 0.5)
bursty = dosctl.MPCDesign(
    design.plant.with_channel(dosctl.Channel.gilbert_elliott(
        float(chain.good_to_bad[0]), float(chain.bad_to_good[0]), shared=True)),
    design.horizon, design.Q, design.Omega, design.Psi)
region = dosctl.DetectionRegion.around(bursty, 0.1)
rows = []
for family, parameter in CLI_MONITORS:
    cal = dosctl.calibrate(lambda h, f=family, p=parameter: make_monitor(region, f, p, h),
                           0.01, T, chain=chain)
    for protocol in ("udp", "tcp"):
        att = dosctl.markov_attack(bursty, protocol, steps=T, monitor=cal.monitor,
                                   probability=0.1)
        rows.append({"protocol": protocol, "monitor": monitor_label(family, parameter),
                     "false_alarm": cal.achieved, "worst_increase": att.cost_increase,
                     "bound": att.upper_bound - att.nominal_cost, "certified": att.certified,
                     "attack_alarm": att.alarm_probability,
                     "attack_mean": float(att.delivery),
                     "attack_correlation": float(att.correlation[0])})
ranking = pd.DataFrame(rows).sort_values(["protocol", "worst_increase"], kind="stable")
show(ranking, digits=2)
for protocol, g in ranking.groupby("protocol", sort=False):
    best, rest = g.iloc[0], g.iloc[1:]
    sure = bool(g["certified"].all() and best["bound"] < rest["worst_increase"].min())
    print(f"{protocol}: {best['monitor']} has the least worst case; ranking certified: {sure}")
blind = ranking[ranking["attack_alarm"] == 0.0]["monitor"].unique()
print(f"monitors the worst chain never alarms: {', '.join(blind) if len(blind) else 'none'}")

# %% [markdown]
# The worst chain is the stickiest the correlation band allows, at a stationary mean *above*
# the nominal one: with about the budget's probability the run starts in the bad state and
# stays there (the monitor alarms, the loop runs open), otherwise it delivers almost every
# packet. It is the randomised attacker of notebook 11 (a coin at the start, then a
# deterministic schedule), played by a stationary chain. The CUSUM keeps the least worst case,
# as against IID schedules (notebook 11). A window of 10 steps calibrated to 1 % on this chain
# is blind: natural runs of ten losses are common enough on a bursty link that its band must
# take every count, and the attacker then drops every packet unseen.
