# %% [markdown]
# # 10 — Does memory pay?
#
# The paper's headline numerical claim (Section VII) is that an attacker with memory, who
# changes the delivery means from step to step (Section VI), does much better than one who
# holds them constant (IID): with independent channels under UDP-like operation it reports a
# terminal cost of 18.217 for the non-stationary attack against 13.26 for the IID one (nominal
# 7.671). On our parameters the two are equal (notebook 08). This notebook asks the question
# properly: **how much does memory pay, under each reading of the detection constraint, and at
# equal risk of being caught?**
#
# The non-stationary attacker must keep "the mean in the detection region $\mathcal C$". That
# sentence has several readings:
#
# * **per-step** (Section VI as printed): every step's mean lies in $\mathcal C$;
# * **running-mean**: the *expected running mean* of deliveries lies in $\mathcal C$ at every
#   step the monitor tests (after its burn-in of 10 steps) — the monitor's own statistic;
# * **horizon-mean**: only the mean over the whole horizon (in closed loop: over the whole run)
#   lies in $\mathcal C$;
# * **alarm-budget**: no reading of $\mathcal C$ at all, but an exact budget on what the
#   attacker risks: $P(\text{alarm by step } T) \le \beta$, with $\beta$ the detection
#   probability of the IID attack that sits on the boundary (computed exactly by the monitor's
#   dynamic programme over delivery counts).
#
# Each reading gets its certified open-loop optimum at $X_0$ over the operator's horizon
# (`nonstationary_attack(..., constraint=..., burn_in=...)`). In closed loop, Section VI's
# reading is the receding attacker of notebook 08, and the budgeted attack is a schedule fixed
# in advance over the run (exact cost and exact catch probability, plus its Monte Carlo run).
# The receding attacker that keeps the monitor's history under the two looser readings runs in
# closed loop with a few realisations per configuration (`READINGS_REALIZATIONS`: the
# `realizations` column below; `dosctl reproduce --readings-realizations R` sets another
# number): every one of its
# $R \times T$
# decisions is a certified polytope QP (milliseconds to a tenth of a second each, no reuse
# across realisations: the state directions differ), so these few runs are most of the
# reproduction's time, and their intervals are wide.
#
# Remember: $V = 1$ means **delivered**; a smaller mean is a stronger packet-drop attack.

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import dosctl
from dosctl.attacks.nonstationary import nonstationary_attack
from dosctl.monitors.detection import alarm_probability
from dosctl.paper.notebook import num, show
from dosctl.paper.reproduce import (
    DETECTION_BURN_IN,
    PAPER_TERMINAL_COSTS,
    READINGS,
    run_reproduction,
)
from dosctl.studies import fit

rep = run_reproduction()  # the embedded paper system, its [simulation] settings
cfg, T = rep.config, rep.steps
mem = rep.memory

# %% [markdown]
# ## Each reading's optimal open-loop schedule
# At $X_0$, over the operator's horizon $N$, the schedule each reading allows the attacker to
# choose (`nonstationary_attack(..., constraint=..., burn_in=...)`, certified), for independent
# channels under UDP-like operation. The region is $[0.6, 0.8]$ for the first channel and
# $[0, 0.11]$ for the second. With $N = 10$ and the monitor's burn-in of 10, the running-mean
# reading tests no step *inside* the horizon, so its open-loop optimum is the whole box
# $[0, 1]$: drop everything. Only an attacker who carries the run's history meets the
# monitor's constraint after step 10: the closed loop below.

# %%
# NBVAL_CHECK_OUTPUT
design, region = cfg.designs["independent"], cfg.region("independent")
x0 = design.plant.x_mean
readings = [("per-step", 0), ("running-mean", DETECTION_BURN_IN), ("horizon-mean", 0)]
fig, axes = plt.subplots(1, 2, figsize=(10, 3.2), sharey=True)
rows = []
for reading, burn in readings:
    att = nonstationary_attack(design, "udp", x0, region, constraint=reading, burn_in=burn)
    for i, ax in enumerate(axes):
        ax.step(np.arange(1, design.horizon + 1), att.delivery[:, i], where="mid",
                label=f"{reading} (burn-in {burn})")
    rows.append({"reading": reading, "burn_in": burn, "expected_horizon_cost": att.expected_cost,
                 "iid_expected_horizon_cost": att.iid_expected_cost,
                 "certified": att.certified,
                 "schedule_channel_0": " ".join(num(v, 2) for v in att.delivery[:, 0]),
                 "schedule_channel_1": " ".join(num(v, 2) for v in att.delivery[:, 1])})
for i, ax in enumerate(axes):
    ax.axhspan(*(float(b[i]) for b in region.bounds), color="0.9", label="region C")
    ax.set(title=f"channel {i} (nominal {design.plant.delivery[i]:g})", xlabel="step k")
axes[0].set_ylabel("delivery mean")
axes[1].legend(fontsize=8)
plt.show()
show(pd.DataFrame(rows))

# %% [markdown]
# ## In closed loop: the memory table of `dosctl reproduce`
# One row per channel, protocol and reading, 1000 realisations of 50 steps with the seeds of the
# terminal-cost table (common random numbers: the budgeted run shares its configuration's seed
# with the IID run), `READINGS_REALIZATIONS` for the history-keeping attacker (`realizations`;
# its gain is over an IID run of the same realisations and seed). `horizon_gain_over_iid_pct` is the open-loop
# gain above (the paper's model, one horizon at $X_0$); `terminal_cost_mc` is the
# terminal-cost measure (mean cumulative stage cost at the last step, with its 99 % interval)
# and `gain_over_iid_pct` is over the IID attack's Monte Carlo cost in the same configuration.
# The paper's non-stationary and IID numbers sit beside ours.

# %%
# NBVAL_CHECK_OUTPUT
cols = ["channel", "protocol", "reading", "status", "realizations", "horizon_gain_over_iid_pct",
        "terminal_cost_mc", "terminal_cost_ci99_low", "terminal_cost_ci99_high",
        "terminal_cost_exact", "iid_terminal_cost_mc", "gain_over_iid_pct",
        "paper_terminal_cost", "paper_iid_terminal_cost", "paper_gain_over_iid_pct"]
show(mem[cols], na_rep="—")

# %% [markdown]
# ## Who gets caught
# `catch_probability` is the probability that the monitor (running mean, burn-in 10) has
# alarmed by step 50: exact (its dynamic programme over delivery counts) for the budgeted
# schedule, fixed in advance; Monte Carlo with its 99 % Clopper-Pearson interval for the
# state-feedback attacker. `catch_rate_mc` is the runs' alarm frequency also for the fixed
# schedule (it must agree with the exact value), and `iid_catch_probability` the IID
# attack's exact detection probability: the budget.

# %%
# NBVAL_CHECK_OUTPUT
show(mem[["channel", "protocol", "reading", "attacker", "realizations", "catch_probability",
          "catch_ci99_low", "catch_ci99_high", "catch_method", "catch_rate_mc",
          "iid_catch_probability", "budget"]], na_rep="—")

# %% [markdown]
# The history-keeping attacker gains far more than any other in closed loop, and is caught in
# every one of its runs: it keeps the *expected* running mean inside $\mathcal C$ at each tested
# step, while the monitor tests the *realised* one, which its own drops push out. Each of its
# decisions is certified (`uncertified_decisions`); `relaxed_decisions` counts the windows the
# realised history made infeasible, where it steers back at the least violation
# (`max_violation`, running-mean units).

# %%
# NBVAL_CHECK_OUTPUT
show(mem[mem.status == "receding with history"][
    ["channel", "protocol", "reading", "decisions", "relaxed_decisions", "uncertified_decisions",
     "max_violation"]])

# %% [markdown]
# The probability of an alarm by step $k$ on independent channels: exact for the schedules
# fixed in advance (the IID attack and the budgeted one), the runs' frequency for the receding
# per-step attacker.

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 3.2), sharey=True)
steps = np.arange(1, T + 1)
for ax, proto in zip(axes, ("udp", "tcp"), strict=True):
    iid = rep.simulations[("independent", proto, "iid")].means[0]
    ax.plot(steps, alarm_probability(iid, region, T, burn_in=DETECTION_BURN_IN), "k",
            label="IID (exact)")
    budgeted = rep.budgeted[("independent", proto)].schedule
    ax.plot(steps, alarm_probability(budgeted, region, T, burn_in=DETECTION_BURN_IN), "k--",
            label="alarm budget (exact)")
    first = rep.simulations[("independent", proto, "nonstationary")].alarms.first_alarm
    ax.plot(steps, [np.mean((first >= 0) & (first < k)) for k in steps],
            label="per-step receding (Monte Carlo)")
    ax.set(title=f"independent channels, {proto.upper()}-like", xlabel="step k")
axes[0].set_ylabel("P(alarm by step k)")
axes[1].legend(fontsize=8)
plt.show()

# %% [markdown]
# ## The alarm-budgeted attack against the simple families
# `budgeted_attack` maximises the exact expected cost of a schedule over the whole run subject
# to $P(\text{alarm by } T) \le \beta$, the budget being the IID boundary attack's detection
# probability. The reproduction searches the IID family and the front-loaded one (drop first,
# then a constant mean), each certified by Chebyshev bounds and subdivision, and a free
# schedule (SLSQP from their optima with exact gradients of the cost and of the monitor's
# alarm probability; a local optimum, labelled `local`, never called optimal). The winners'
# schedules, and each family per configuration:

# %%
# NBVAL_CHECK_OUTPUT
fam = pd.concat([a.families.assign(channel=ch, protocol=p)
                 for (ch, p), a in rep.budgeted.items()], ignore_index=True)
show(fam[["channel", "protocol", "family", "expected_cost", "cost_increase",
          "alarm_probability", "alarm_method", "certified", "upper_bound", "drop_steps"]])

# %%
fig, ax = plt.subplots(figsize=(6, 3))
for (ch, p), a in rep.budgeted.items():
    ax.step(steps, a.schedule[:, 0], where="mid", label=f"{ch}, {p.upper()}-like")
ax.set(xlabel="step k", ylabel="delivery mean (channel 0)",
       title="alarm-budgeted schedules over the run")
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## The unknown parameters
# Could another choice of the parameters the paper does not give ($N$, $Q$, $\Omega$, $\Psi$,
# $\Sigma_W$, $X_0$, the run length) reproduce its twelve numbers? `dosctl.studies.fit`
# searches a documented family: $Q = I$, $\Omega = \omega I$, $\Psi = \psi I$, horizon $N$,
# run length $T$, $X_0$ on a circle with the radius and $\Sigma_W = sI$ **fitted exactly**
# (the costs of schedules fixed in advance are linear in $X_0X_0^\top$ and $\Sigma_W$), the
# non-stationary attacker on the mean path (exact moments). Here a small grid under the
# per-step reading, run now; `fit_study(grid=fit_grid(readings=("per-step",)))` runs the 324
# points of the full per-step grid in about two minutes. The embedded system is never
# replaced by the fitted one.

# %%
# NBVAL_CHECK_OUTPUT
grid = fit.fit_grid(readings=("per-step",), horizons=(5, 10), steps=(20, 50), psis=(1.0,),
                    omegas=(1.0,), angles=2)
fitted = fit.fit_residuals(fit.fit_study(executor="serial", grid=grid), PAPER_TERMINAL_COSTS)
summary = fit.summarise_fit(fitted)
show(summary)
best = fit.best_fit(fitted)
print(f"best setting: {best['reading']}, N = {best['horizon']}, T = {best['steps']}, "
      f"psi = {best['psi']:g}, omega = {best['omega']:g}, angle = {num(best['angle'], 3)}, "
      f"|X0| = {num(best['x0_radius'])}, Sigma_W = {num(best['noise'])} I")
show(fit.fitted_costs(best, PAPER_TERMINAL_COSTS))

# %% [markdown]
# ## The answer

# %%
# NBVAL_CHECK_OUTPUT
m = mem.set_index(["channel", "protocol", "reading"])


def at(reading, col, channel="independent", proto="udp"):
    return float(m.loc[(channel, proto, reading), col])


per = mem[mem.reading == "per-step"]["gain_over_iid_pct"].abs().max()
bud = mem[mem.reading == "alarm-budget"]["gain_over_iid_pct"]
worst = summary["min_max_rel_residual"].min()
print(
    f"Under Section VI as printed memory pays at most {num(per, 2)} % over the IID attack in "
    f"closed loop (independent channels, UDP-like: {num(at('per-step', 'terminal_cost_mc'))} vs "
    f"{num(at('per-step', 'iid_terminal_cost_mc'))}; the paper: 18.217 vs 13.26, +37.4 %).\n"
    f"Over one horizon at X0 the looser readings gain far more: "
    f"{num(at('horizon-mean', 'horizon_gain_over_iid_pct'), 1)} % (horizon mean) and "
    f"{num(at('running-mean', 'horizon_gain_over_iid_pct'), 1)} % (running mean, burn-in "
    f"{DETECTION_BURN_IN}: no step of the horizon is tested).\n"
    f"At equal risk (alarm budget {num(at('alarm-budget', 'budget'), 3)}, the IID attack's "
    f"probability of being caught by step {T}) the budgeted schedule gains "
    f"{num(bud.min(), 1)} % to {num(bud.max(), 1)} % over IID in closed loop (Monte Carlo "
    f"with common random numbers), its catch probability exact.\n"
    f"So memory pays, a lot, when it is spent on timing the drops against the monitor; under "
    f"the paper's own per-step reading it pays nothing on our parameters.\n"
    f"No setting of this fit grid brings every entry within {num(100 * worst, 1)} % of the "
    f"paper's numbers under the per-step reading."
)
