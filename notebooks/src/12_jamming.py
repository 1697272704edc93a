# %% [markdown]
# # 12 — The energy-limited jammer: the worst schedule of at most n dropped packets
#
# Beyond the paper. The paper's attacker chooses delivery means inside a detection region; a
# physical jammer is limited by energy instead: it can jam at most $n$ of the $T$ transmissions
# of a run, and chooses which (Zhang, Cheng, Shi, Chen, IEEE TCST 24(3), 2016). A jammed packet
# is lost; every other one still goes through the nominal channel, whose own losses stay random
# ($V = 1$ means **delivered**). `dosctl.jamming_schedule` finds the worst schedule for the
# exact expected closed-loop cost of the run (the moments recursion of
# `dosctl.expected_closed_loop_cost`, Section VII's terminal cost), certified by a branch and
# bound whose bounds come from the same moments.
#
# 1. the worst cost against the budget $n$ on the paper system, $T = 50$;
# 2. the structure of the worst schedules: one consecutive block, or not;
# 3. the jammer against the paper's IID attacker at the same expected number of lost packets;
# 4. the jammer against a monitor, under an alarm budget;
# 5. the monitors of `dosctl defend` against the jammer: how much the best one reduces its damage.

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import dosctl
from dosctl.model.random_systems import draw_design
from dosctl.monitors import WindowMonitor
from dosctl.paper.notebook import show
from dosctl.studies import jamming_monitor_table, jamming_point

cfg = dosctl.load_system()
T = cfg.steps  # run length of the paper system (50 steps)

# %% [markdown]
# ## 1. Cost against the budget
# Both channel models, UDP-like, $n$ from 0 to 25 of $T$ transmissions (on independent
# channels the budget counts transmissions of either input). `certified` is the branch and
# bound's certificate (gap within $10^{-6}$ relative); `nodes` the nodes it searched.

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for channel in ("shared", "independent"):
    d = cfg.designs[channel]
    for n in (0, 1, 2, 5, 10, 15, 20, 25):
        r = dosctl.jamming_schedule(d, "udp", n, T)
        rows.append({"channel": channel, "n": n, "cost": r.expected_cost,
                     "increase": r.cost_increase, "certified": r.certified,
                     "jammed steps": f"{r.jammed_steps.min()}..{r.jammed_steps.max()}"
                     if n else "-",
                     "inputs jammed": str(np.asarray(r.jamming).sum(axis=0).astype(int).tolist())})
costs = pd.DataFrame(rows)
show(costs)

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
for channel, g in costs.groupby("channel"):
    ax.plot(g["n"], g["cost"], marker="o", label=channel)
ax.set_xlabel("budget n (jammed transmissions of T = 50)")
ax.set_ylabel("exact expected cost of the run")
ax.set_title("Worst jamming schedule, UDP-like, paper system")
ax.legend()
plt.show()

# %% [markdown]
# ## 2. One consecutive block?
# On the paper system every worst schedule above is one block at the start of the run (on
# independent channels, of the first input only: the second delivers with probability 0.01
# anyway). Where the cited papers' assumptions hold — a scalar plant with an LQ cost — the
# test suite checks by brute force that the worst schedule is one block. On two-state plants it
# need not be: on the random plant below (seed 6, independent channels) the worst schedule
# jams every other step, and the best single block is far from it. `runs` counts the maximal
# runs of consecutive jammed steps.

# %%
# NBVAL_CHECK_OUTPUT
d6 = draw_design(np.random.default_rng(6), 2, 2, 3, shared=False)
rows = []
for family in ("schedule", "block"):
    r = dosctl.jamming_schedule(d6, "udp", 3, 8, family=family)
    rows.append({"family": family, "cost": r.expected_cost, "certified": r.certified,
                 "jammed steps": str(r.jammed_steps.tolist())})
show(pd.DataFrame(rows))

# %% [markdown]
# ## 3. The jammer against the paper's IID attacker
# The IID attack of Theorems 1–2 (on the detection region, at the initial mean) delivers with
# mean $a$ at every step: $T(1 - a)$ packets lost in expectation on the attacked channel. The
# jammer with $n$ jammed transmissions loses $n + (T - n)(1 - \mu)$; equal losses at
# $n = T(\mu - a)/\mu$ (`iid_count`). Both costs are the exact expected closed-loop cost of the
# run; the jammer at the two whole counts around `iid_count`.

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for channel in ("shared", "independent"):
    for protocol in ("udp", "tcp"):
        p = jamming_point(channel, protocol, 1, T)
        rows.append({"channel": channel, "protocol": protocol,
                     "iid delivery": p["iid_delivery"], "iid cost": p["iid_cost"],
                     "iid_count": p["iid_count"], "jammer (floor)": p["jam_floor_cost"],
                     "jammer (ceil)": p["jam_ceil_cost"]})
show(pd.DataFrame(rows))

# %% [markdown]
# Concentrating the same expected losses on a block of consecutive steps costs the loop far
# more than spreading them as the IID attacker does; the IID attacker is held by the detection
# region, the jammer only by its energy.
#
# ## 4. Against a monitor
# A window monitor (the mean of the last 4 deliveries against $\mu = 0.7$, half-width 0.3) and
# an alarm budget: the worst schedule of at most 4 jammed steps in 12 whose exact probability of
# an alarm by step 12 stays under the budget (`alarm`). Without jamming the monitor alarms with
# probability about 0.35 by step 12 (its false alarms): the budget cannot be lower.

# %%
# NBVAL_CHECK_OUTPUT
shared = cfg.designs["shared"]
mon = WindowMonitor(0.7, 0.3, window=4)
rows = []
for beta in (1.0, 0.6, 0.4):
    r = dosctl.jamming_schedule(shared, "udp", 4, 12, monitor=mon, probability=beta)
    rows.append({"budget": beta, "cost": r.expected_cost, "alarm": r.alarm_probability,
                 "certified": r.certified, "jammed steps": str(r.jammed_steps.tolist())})
show(pd.DataFrame(rows))

# %% [markdown]
# ## 5. The monitors of `dosctl defend` against the jammer
# Each monitor of `dosctl defend` (the running mean with burn-in, the window, the CUSUM) is
# calibrated to the same false-alarm probability 0.01 over the run; the jammer then plays its
# worst schedule of at most $n$ jammed steps that keeps that monitor's exact alarm probability
# under 0.1 (`alarm`). The certificate is monitor-aware: the search bounds, for every partial
# schedule, the least alarm probability of any completion (the monitor's own automaton, with a
# jammer that even sees the monitor's state), caps the jams left to a completion by it, and
# keeps to the most jams the first $t$ steps may hold for the same reason (the profile).
# `upper_bound` is the certified worst case; `reduction` is how much of the unmonitored
# jammer's damage (its cost increase over the nominal run) the monitor removes for certain
# (at the upper bound), `reduction_found` the same at the schedule found; `best` marks the
# monitor with the least certified worst case. A small run ($n = 6$, $T = 30$) keeps the
# notebook short; `dosctl.studies.jamming_monitor_table` runs the paper's $n = 10$, $T = 50$.

# %%
# NBVAL_CHECK_OUTPUT
table = jamming_monitor_table("shared", "udp", count=6, steps=30, false_alarm=0.01,
                              budget=0.1, time_limit=20.0)
show(table[["monitor", "cost", "upper_bound", "certified", "alarm", "reduction",
            "reduction_found", "jammed", "best"]])
