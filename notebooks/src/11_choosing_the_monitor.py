# %% [markdown]
# # 11 — Choosing the monitor: the defender's frontier
#
# Beyond the paper. The paper's detector is the running mean of the deliveries
# (label `eq:region`, $V = 1$ means **delivered**); the attacks of Sections IV–VI only ask that
# the attack **mean** stays in the region $C(M, L)$. An operator has to choose a monitor and its
# threshold, and pays for every false alarm. This notebook puts the pieces of dosctl together for
# the defender:
#
# 1. the false-alarm problem of the paper's test as printed (burn-in 0) and with a burn-in of 10;
# 2. every monitor family of `dosctl.monitors` (running mean, fixed window, EWMA, two-sided
#    CUSUM) calibrated to one false-alarm rate over the run (`dosctl.monitors.calibrate`: exact
#    where the monitor's state is finite, Monte Carlo with its interval otherwise);
# 3. for each calibrated monitor, the worst attack against it under an alarm budget
#    (`dosctl.attacks.budgeted.budgeted_attack`: IID means and time-varying schedules), and the
#    frontier: worst-case cost increase against the false-alarm probability, one curve per family
#    (`dosctl.studies.defender_study`, run through `dosctl.sweep`);
# 4. the recommended monitor per channel model and protocol, and its margin over the paper's
#    running mean (burn-in 10, recalibrated to the same rate);
# 5. time-varying attacks, the free schedule's certified upper bound and the attacker who
#    randomises, and whether the recommendation is certified;
# 6. the randomised defence: the operator draws its monitor at random.

# %%
import time

import matplotlib.pyplot as plt
import pandas as pd

import dosctl
from dosctl import studies
from dosctl.monitors import RunningMeanMonitor, calibrate
from dosctl.paper.notebook import num, show

cfg = dosctl.load_system()
T = cfg.steps  # run length of the paper system (50 steps)
RATE = 0.01  # the common false-alarm rate: P(alarm by step T) at the nominal channel

# %% [markdown]
# ## 1. The false-alarm problem of the paper's test
# Shared channel, $\mu = 0.7$, $\epsilon = 0.1$. As printed (no burn-in) the running mean is 0 or
# 1 at $k = 1$ and the test alarms at once, with probability one. A burn-in of 10 steps helps but
# still alarms on the nominal channel most of the time by step 50 — about as often as it catches
# the paper's boundary IID attack (the optimal attack of Theorems 1–2, on the region's lower
# bound). The test cannot tell an attack from the nominal channel.

# %%
# NBVAL_CHECK_OUTPUT
shared, region = cfg.designs["shared"], cfg.region("shared")
boundary = float(dosctl.iid_attack(shared, "udp", shared.plant.x_mean, region).delivery)
rows = []
for burn in (0, 10):
    mon = RunningMeanMonitor(region, 0.1, burn_in=burn)
    rows.append({
        "monitor": f"running mean, eps 0.1, burn-in {burn}",
        f"false alarm by step {T}": mon.false_alarm_probability(T).values[-1],
        f"boundary attack (alpha {boundary:.2f}) caught": mon.alarm_probability(
            boundary, T).values[-1],
        "method": mon.false_alarm_probability(T).method,
    })
show(pd.DataFrame(rows))

# %% [markdown]
# ## 2. Calibration of each family to one false-alarm rate
# Every member is calibrated to $P(\text{alarm by step } T) \le 0.01$ at the nominal means:
# `calibrate` returns the **smallest** threshold that meets the target. For count- and
# lattice-based monitors (running mean, window, CUSUM) the rate is exact and a step function of
# the threshold, so the achieved rate is usually below the target; the EWMA's state is
# continuous and takes up to $2^k$ values, so over 50 steps it is calibrated by Monte Carlo
# (seeded, common random numbers, target met by the upper end of the 99 % Clopper–Pearson
# interval). The running mean with burn-in 0 calibrates to a half-width so wide that it only
# fires on extreme runs: the price of its start-up alarms.

# %%
# NBVAL_CHECK_OUTPUT
cal_rows = []
for fam, par in studies.ALL_MONITORS:
    c = calibrate(lambda h, f=fam, p=par: studies.make_monitor(region, f, p, h), RATE, T, seed=0)
    cal_rows.append({
        "monitor": studies.monitor_label(fam, par),
        "threshold": c.threshold,
        "false alarm": c.achieved,
        "interval high": c.ci_high,
        "method": c.method,
        "boundary caught": c.monitor.alarm_probability(boundary, T, seed=0).values[-1],
    })
show(pd.DataFrame(cal_rows))

# %% [markdown]
# ## 3. The worst attack against each monitor: the frontier
# For each calibrated monitor the attacker maximises the exact expected closed-loop cost over
# $T$ steps subject to $P(\text{alarm by } T) \le \beta$, with the same budget
# $\beta = 0.1$ against every monitor (`studies.DEFAULT_BUDGET`: the attacker accepts one
# chance in ten of being caught over the run). One sweep point per (channel, protocol, monitor,
# false-alarm rate): both channel models, both protocols, the members of `dosctl defend`
# (`studies.CLI_MONITORS`, plus the scaled running mean on independent channels) at two
# false-alarm rates, so that the frontier has a slope. Here the attacker searches **IID means**
# (certified); the time-varying families follow in section 5. Every Monte Carlo part is seeded
# by the point's seed.

# %%
grid = studies.defender_grid(
    monitors=studies.CLI_MONITORS, false_alarms=(0.01, 0.05), steps=T, families=("iid",),
)
start = time.perf_counter()
df = studies.defender_study(executor="serial", grid=grid, seed=0)
elapsed = time.perf_counter() - start
print(f"{len(df)} points in {elapsed:.1f} s; errors: {int(df['error'].notna().sum())}")

# %%
# NBVAL_CHECK_OUTPUT
front = studies.frontier_table(df)
cols = ["channel", "protocol", "false_alarm", "label", "false_alarm_achieved", "cost_increase",
        "relative_increase", "status", "boundary_caught"]
show(front[cols])

# %%
fig = studies.plot_frontier(df, title=f"Worst IID attack against each monitor family (T = {T})")
plt.show()

# %% [markdown]
# ## 4. The recommendation against IID attacks
# Per channel model, protocol and false-alarm rate, the monitor minimising the worst attack's
# cost increase, and its margin over the paper's running mean with burn-in 10 recalibrated to
# the same rate (`paper_increase`: that monitor's worst case; `margin`: the difference;
# `margin_relative`: the difference over `paper_increase`). `status` says whether the worst
# case is certified (global over the family searched) or local.

# %%
# NBVAL_CHECK_OUTPUT
show(studies.frontier_summary(df))

# %% [markdown]
# ## 5. Time-varying attacks
# The same question with the attacker's time-varying schedules on the shared channel,
# UDP-like, at false alarm 0.01: **front-loaded** ones (deliver nothing for $d$ steps, then a
# constant mean; certified per $d$) and a **free schedule** (SLSQP from the structured optima
# with exact gradients of the cost and of the monitor's alarm probability; a local optimum,
# labelled `local`). A monitor that ignores the first steps (the running mean's burn-in) or
# forgets them is blind to an attack timed against it. `dosctl defend` runs this full search
# by default on every channel model and protocol.

# %%
tv_grid = studies.defender_grid(
    channels=["shared"], protocols=["udp"],
    monitors=[("running_mean", 10.0), ("cusum", 0.1), ("cusum", 0.2)],
    false_alarms=(0.01,), steps=T, families=("iid", "front-loaded", "schedule", "mixed"),
)
tv = studies.defender_study(executor="serial", grid=tv_grid, seed=0)

# %%
# NBVAL_CHECK_OUTPUT
show(tv[["label", "false_alarm_achieved", "increase_iid", "increase_front-loaded",
         "increase_schedule", "worst_family", "status", "attack_alarm_probability"]])

# %%
# NBVAL_CHECK_OUTPUT
rec_tv = studies.recommend_monitor(tv).iloc[0]
paper_row = tv[tv["label"] == "running_mean(burn_in=10)"].iloc[0]
print(
    f"Against every family the paper's running mean (burn-in 10) allows a cost increase of "
    f"{num(paper_row['cost_increase'])}, "
    f"{num(paper_row['cost_increase'] / paper_row['increase_iid'], 1)} "
    f"times its IID worst case; {rec_tv['recommended']} allows {num(rec_tv['cost_increase'])} "
    f"({num(100 * rec_tv['margin_relative'], 1)} % less), status {rec_tv['status']}."
)

# %% [markdown]
# ### Is the recommendation certified?
# The free schedule is a local optimum, a lower bound on the worst schedule of means. Its
# **upper bound** (`upper_increase`) comes from multilinearity: the exact cost and the exact
# alarm probability are expectations of functions of independent Bernoulli deliveries, hence
# affine in each delivery mean, so for every multiplier $\lambda \ge 0$ the Lagrangian
# $J(a) - \lambda (P(a) - \beta)$ peaks at a vertex of $[0, 1]^T$: a deterministic schedule, on
# which the monitor alarms or not. With $A$ the worst deterministic schedule that never alarms
# and $B$ the worst of all (both certified by a branch and bound on the monitor's automaton,
# `dosctl.attacks.budget.vertex`), the worst schedule of means within the budget is at most
# $A + \beta \max(B - A, 0)$. That value is attained by the **randomised attack** (family
# `mixed`): a coin at the start, then the worst silent schedule with probability $1 - \beta$ or
# the worst schedule with probability $\beta$. A recommendation is certified only when its bound
# is below the worst case found against every other monitor (`certified`, `overlap`).
# `before_alarm_*` is what the operator has lost when it reacts: the exact expected cost accrued
# up to the first alarm (`dosctl.cost_before_alarm`) under each family's worst attack.

# %%
# NBVAL_CHECK_OUTPUT
show(tv[["label", "increase_schedule", "upper_increase", "increase_mixed", "status_mixed",
         "before_alarm_schedule", "before_alarm_mixed"]])

# %%
# NBVAL_CHECK_OUTPUT
r = studies.recommend_monitor(tv).iloc[0]
print(
    f"Against schedules of means: {r['recommended']} (worst found {num(r['cost_increase'])}, "
    f"bound {num(r['upper_increase'])}); certified: {bool(r['certified'])} (its bound exceeds "
    f"the worst case found against {r['overlap'] or 'no other monitor'}). Against the "
    f"randomised attack: {r['recommended_mixed']} ({num(r['mixed_increase'])}), certified: "
    f"{bool(r['mixed_certified'])}. By the cost before the first alarm: "
    f"{r['recommended_before_alarm']} ({num(r['before_alarm_cost'])})."
)

# %% [markdown]
# The bound is several times the worst schedule of means found: the coin buys the attacker
# its budget's worth of a run with every transmission lost, which no product of Bernoulli means
# can do without alarming almost surely. So against schedules of means the ranking stays
# uncertified; against the randomised attacker, which does at least as well as every schedule
# of means, the ranking is exact on both sides.
#
# ## 6. The randomised defence
# The operator draws one monitor of the set at random (each calibrated to the same false-alarm
# rate, so the mixture meets it too); the randomised attacker knows the mixture, not the draw,
# and keeps the mixture's alarm probability within the budget. The game is a linear programme
# over deterministic schedules and its dual, solved by column generation over the sets of
# monitors a schedule keeps silent (`dosctl.randomised_defence`, here through
# `studies.defence_game_table` with a node limit per search). `value` is what the attacker can
# get against every mixture, `upper_bound` what the operator's `mixture` holds every such
# attacker to; `gain` is what randomising saves for certain over the best monitor alone.

# %%
# NBVAL_CHECK_OUTPUT
game = studies.defence_game_table(tv, max_nodes=50_000)
show(game[["mixture", "value", "upper_bound", "certified", "best_pure", "best_pure_increase",
           "gain", "response"]])
