# %% [markdown]
# # 03 — Monitoring of packet losses and attack detection (`eq:region`)
#
# Section "Monitoring of Packet Losses and Attack Detection" of the paper. The operator estimates
# the delivery mean of each actuation channel by the running average of the deliveries
# ($V = 1$ means **delivered**),
# $\hat\mu_k = \frac1k \sum_{j \le k} V_j$, and declares an attack at step $k$ when
# $\widehat M_k \notin C(M, L)$, the hypercube of `eq:region` centred at the nominal means $M$ with
# half-widths $L = \mathrm{diag}(\epsilon_1, \dots, \epsilon_m)$. The paper's attacks
# (Theorems 1–2, the QPs of Section V) only ask that the attack **mean** lies in $C(M, L)$.
#
# This notebook computes what the test actually does: exact alarm probabilities by dynamic
# programming over delivery counts (`dosctl.alarm_probability`), checked against Monte Carlo
# (`dosctl.simulate` with a `dosctl.RunningMeanMonitor`), and — beyond the paper — IID attacks
# that respect a budget on the **probability** of being detected
# (`dosctl.attacks.detection_aware`).

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy import stats

import dosctl
from dosctl.attacks.detection_aware import detection_aware_attack, detection_tradeoff
from dosctl.paper.notebook import show

cfg = dosctl.load_system()
T = cfg.steps  # run length of the paper system (50 steps)


# %% [markdown]
# ## The region on the paper system
# Shared channel: $M = 0.7$, $\epsilon = 0.1$ (one draw per step gates both inputs, so the region
# is the interval $C(\mu, \epsilon)$). Independent channels: $M = \mathrm{diag}(0.7, 0.01)$,
# $L = 0.1 I$; the region is clipped to $[0, 1]^m$, so the second channel's interval is
# $[0, 0.11]$.

# %%
# NBVAL_CHECK_OUTPUT
for channel in cfg.channels:
    region = cfg.region(channel)
    lo, hi = region.bounds
    print(f"{channel:>11}: {region!r}")
    print(f"{'':>11}  lower {np.round(lo, 4)}, upper {np.round(hi, 4)}, dimension {region.dim}")

# %% [markdown]
# ## The running mean of one run
# One nominal run of the shared channel over 200 steps. At $k = 1$ the running mean is 0 or 1,
# outside $[0.6, 0.8]$ whatever happens: **the test as printed alarms at once**. A burn-in (no
# test for $k \le 10$) or a time-varying half-width $L_k$ — which the paper allows — are the
# remedies. We use the schedule
# $\epsilon_k = \max\left(\epsilon, 3\sqrt{\mu(1-\mu)/k}\right)$: three standard deviations of
# $\hat\mu_k$ under the nominal channel, never tighter than the paper's $\epsilon$ (reached at
# $k = 189$).

# %%
shared = cfg.designs["shared"]
region = cfg.region("shared")
x0 = cfg.plants["shared"].x_mean
mu, eps = 0.7, 0.1


def schedule(k):
    """Time-varying half-width eps_k of the paper's L_k."""
    return max(eps, 3.0 * np.sqrt(mu * (1.0 - mu) / k))


monitors = {
    "as printed": dosctl.RunningMeanMonitor(region),
    "burn-in 10": dosctl.RunningMeanMonitor(region, burn_in=10),
    "burn-in 20": dosctl.RunningMeanMonitor(region, burn_in=20),
    "eps_k schedule": dosctl.RunningMeanMonitor(region, epsilon_schedule=schedule),
}
run = dosctl.simulate(shared, "udp", "nominal", x0=x0, steps=200, realizations=1, seed=3)

# %%
# NBVAL_CHECK_OUTPUT
delivered = run.delivered[0]
print("first deliveries (1 = delivered):", delivered[:10, 0].astype(int))
print("running mean at k = 1..5:", np.round(run.running_delivery[0, :5, 0], 4))
for name, mon in monitors.items():
    alarm = mon.run(delivered)  # per step: does the test fail at step k?
    first = int(np.argmax(alarm)) if alarm.any() else -1
    print(f"{name:>15}: first alarm at step {first + 1 if first >= 0 else 'none'}")

# %%
k = np.arange(1, 201)
lo_k, hi_k = region.bounds_for(monitors["eps_k schedule"].epsilon_table(200))
fig, ax = plt.subplots(figsize=(9, 3.5))
ax.plot(k, run.running_delivery[0, :, 0], label=r"running mean $\hat\mu_k$")
ax.axhspan(0.6, 0.8, color="C2", alpha=0.15, label=r"$C(\mu, \epsilon) = [0.6, 0.8]$")
ax.plot(k, lo_k[:, 0], "k--", lw=1, label=r"$\mu \pm \epsilon_k$ (schedule)")
ax.plot(k, hi_k[:, 0], "k--", lw=1)
ax.axvline(10.5, color="C3", lw=1, ls=":", label="end of burn-in 10")
ax.set_xscale("log")
ax.set_xlabel("step k")
ax.set_ylim(-0.02, 1.02)
ax.legend(loc="lower right", fontsize=8)
ax.set_title("One nominal run of the shared channel (M = 0.7)")
plt.show()

# %% [markdown]
# ## Exact false-alarm probability by step k
# `dosctl.false_alarm_probability` propagates the distribution of the delivery count over the
# paths that have not alarmed (exact; the independent-channel alarm is the union of the channel
# alarms). As printed the false-alarm probability is 1 from the first step. A burn-in only delays
# the problem: with burn-in 10 the nominal channel is flagged with probability 0.52 at step 11
# and 0.78 by step 50 — most of the false alarms come right after the burn-in, when
# $\hat\mu_k$ is still noisy. The schedule keeps it at about 3 % by step 50, 4 % by step 1000.

# %%
# NBVAL_CHECK_OUTPUT
ks = [1, 2, 5, 10, 11, 20, 50, 100, 200, 1000]
rows = []
for channel in cfg.channels:
    reg = cfg.region(channel)
    for name, kw in [
        ("as printed", {}),
        ("burn-in 10", {"burn_in": 10}),
        ("burn-in 20", {"burn_in": 20}),
        ("eps_k schedule", {"epsilon_schedule": schedule}),
        ("schedule + burn-in 10", {"epsilon_schedule": schedule, "burn_in": 10}),
    ]:
        fa = dosctl.false_alarm_probability(reg, max(ks), **kw)
        rows.append({"channel": channel, "monitor": name, **{f"k={j}": fa[j - 1] for j in ks}})
fa_table = pd.DataFrame(rows)
show(fa_table)

# %%
kk = np.arange(1, 501)
fig, ax = plt.subplots(figsize=(8, 3.5))
for name, kw in [
    ("as printed", {}),
    ("burn-in 10", {"burn_in": 10}),
    ("burn-in 20", {"burn_in": 20}),
    ("eps_k schedule", {"epsilon_schedule": schedule}),
    ("schedule + burn-in 10", {"epsilon_schedule": schedule, "burn_in": 10}),
]:
    ax.plot(kk, dosctl.false_alarm_probability(region, kk.size, **kw), label=name)
ax.set_xscale("log")
ax.set_xlabel("step k")
ax.set_ylabel("P(false alarm by step k)")
ax.set_title("Nominal shared channel (M = 0.7, eps = 0.1)")
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## Attacks at the boundary and inside: exact against Monte Carlo
# For a run of $T = 50$ steps. "Boundary" and "inside" refer to the region the monitor
# effectively tests, the intersection of the regions of the tested steps
# (`RunningMeanMonitor.effective_region`, the paper's rule for a time-varying $L_k$):
# $[0.6, 0.8]$ with the burn-in; $\mu \pm \epsilon_{50} = [0.5056, 0.8944]$ with the schedule.
# Monte Carlo: 2000 runs of the closed loop
# (`dosctl.simulate(..., monitor=RunningMeanMonitor(...))`), 99 % Wilson interval.

# %%
# NBVAL_CHECK_OUTPUT
R = 2000
z = stats.norm.ppf(0.995)


def wilson(hits, n):
    p = hits / n
    centre = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
    return centre - half, centre + half


rows = []
for name in ("burn-in 10", "eps_k schedule"):
    mon = monitors[name]
    lo_e, hi_e = (float(b[0]) for b in mon.effective_region(T).bounds)
    kw = {"burn_in": mon.burn_in, "epsilon_schedule": schedule if "schedule" in name else None}
    cases = [
        ("lower boundary", lo_e),
        ("inside", 0.5 * (lo_e + mu)),
        ("nominal", mu),
        ("inside", 0.5 * (hi_e + mu)),
        ("upper boundary", hi_e),
    ]
    for seed, (where, alpha) in enumerate(cases):
        exact = dosctl.alarm_probability(alpha, region, T, **kw)[-1]
        sim = dosctl.simulate(shared, "udp", alpha, x0=x0, steps=T, realizations=R, seed=seed,
                              monitor=mon)
        hits = int(np.sum(sim.alarms.first_alarm >= 0))
        lo_ci, hi_ci = wilson(hits, R)
        rows.append({"monitor": name, "attack": where, "alpha": alpha, "exact": exact,
                     "Monte Carlo": hits / R, "CI low": lo_ci, "CI high": hi_ci,
                     "in CI": bool(lo_ci <= exact <= hi_ci)})
mc_table = pd.DataFrame(rows)
show(mc_table)

# %% [markdown]
# ## "Undetectable in expectation" is not undetected
# The paper's optimal UDP-like IID attack on the shared channel is the lower bound of the
# region, $\alpha = \mu - \epsilon = 0.6$ (the expected cost decreases in $\alpha$ on
# $[0.6, 0.8]$). Its mean lies in $C(\mu, \epsilon)$, yet at every step the running mean is below
# $0.6$ with probability close to $1/2$ (the count is binomial with mean exactly on the bound), and
# the probability of having been caught by step $k$ tends to one: the running mean of a walk
# centred on the boundary crosses it again and again. Under the burn-in monitor it is caught by
# step 50 with probability 0.90 (against 0.78 false alarms); under the schedule with probability
# 0.20 by step 50 (the band is still wide) but 0.87 by step 1000 (against 0.04).

# %%
# NBVAL_CHECK_OUTPUT
ks = [11, 20, 50, 100, 200, 500, 1000]
bounds = dosctl.RunningMeanMonitor(region).count_bounds(max(ks))
rows = []
for alpha in (0.6, 0.65, 0.7):
    inst = [stats.binom.cdf(bounds[0][j - 1, 0] - 1, j, alpha)
            + stats.binom.sf(bounds[1][j - 1, 0], j, alpha) for j in ks]
    rows.append({"alpha": alpha, "quantity": "P(mu_hat_k outside [0.6, 0.8])",
                 **{f"k={j}": v for j, v in zip(ks, inst)}})
    for name, kw in [("burn-in 10", {"burn_in": 10}),
                     ("eps_k schedule", {"epsilon_schedule": schedule})]:
        p = dosctl.alarm_probability(alpha, region, max(ks), **kw)
        rows.append({"alpha": alpha, "quantity": f"P(alarm by k), {name}",
                     **{f"k={j}": p[j - 1] for j in ks}})
show(pd.DataFrame(rows))

# %%
kk = np.arange(1, 1001)
fig, ax = plt.subplots(figsize=(8, 3.5))
for alpha, style in ((0.6, "-"), (0.65, "-."), (0.7, "--")):
    for name, kw, color in [("burn-in 10", {"burn_in": 10}, "C0"),
                            ("schedule", {"epsilon_schedule": schedule}, "C1")]:
        ax.plot(kk, dosctl.alarm_probability(alpha, region, kk.size, **kw), style, color=color,
                label=f"alpha = {alpha}, {name}")
ax.set_xscale("log")
ax.set_xlabel("step k")
ax.set_ylabel("P(alarm by step k)")
ax.set_title("Boundary attack (0.6), inside (0.65) and nominal (0.7)")
ax.legend(fontsize=7, ncol=2)
plt.show()

# %% [markdown]
# ## The least-detectable mean is not the nominal mean
# The alarm probability by step 50 as a function of the attacker's mean $\alpha$ (exact, shared
# channel). It is unimodal (checked on the grid by `detection_aware_attack`, reported as
# `alarm_unimodal`), but its minimiser is **not** $\mu = 0.7$: the count bounds are integers,
# and a mean above $\mu$ has a smaller variance $\alpha(1-\alpha)$, so the running mean stays in a
# symmetric band more easily. Under the schedule the minimiser is near 0.73: every mean in
# $(0.7, 0.757)$ — an attack that **raises** the delivery probability — is *less* detectable
# than the nominal channel.

# %%
# NBVAL_CHECK_OUTPUT
from scipy.optimize import minimize_scalar

grid = np.linspace(0.0, 1.0, 201)
curves = {}
for name, kw in [("burn-in 10", {"burn_in": 10}), ("eps_k schedule", {"epsilon_schedule": schedule})]:
    def alarm(a, kw=kw):
        return dosctl.alarm_probability(a, region, T, **kw)[-1]
    curves[name] = np.array([alarm(a) for a in grid])
    best = minimize_scalar(alarm, bounds=(0.6, 0.8), method="bounded", options={"xatol": 1e-5})
    print(f"{name:>15}: least-detectable alpha = {best.x:.3f} (alarm {best.fun:.4f}); "
          f"nominal alpha = 0.7 (alarm {alarm(mu):.4f})")

# %%
fig, ax = plt.subplots(figsize=(8, 3.5))
for name, p in curves.items():
    ax.plot(grid, p, label=name)
ax.axvline(mu, color="k", lw=0.8, ls=":")
ax.axvspan(0.6, 0.8, color="C2", alpha=0.1)
ax.set_xlabel(r"attacker's delivery mean $\alpha$")
ax.set_ylabel(f"P(alarm by step {T})")
ax.legend()
plt.show()

# %% [markdown]
# ## Detection-aware IID attacks (beyond the paper)
# `detection_aware_attack` maximises the paper's expected horizon cost
# (`MPCDesign.expected_cost`, `eq11`/`eq:basic` UDP-like, `eq:31` TCP-like) over IID delivery
# means subject to the **exact** probability of an alarm by step $T$ being at most a budget
# $\delta$; with `relative=True`, $\delta$ is the excess over the nominal false-alarm probability.
# Channels are independent, so the alarm probability factorises; each channel's probability is
# tabulated on a grid of its mean, the product grid is searched exhaustively and the best point
# refined on the binding constraint.
#
# The trade-off curve: cost increase over the nominal expected horizon cost against the excess
# detection budget, for both channels and protocols, with the burn-in-10 monitor and with the
# schedule (state $x_0 = (1, 1)$, $T = 50$).

# %%
# NBVAL_CHECK_OUTPUT
budgets = [0.0, 0.01, 0.02, 0.05, 0.1, 0.2]
monitor_kw = {"burn-in 10": {"burn_in": 10}, "eps_k schedule": {"epsilon_schedule": schedule}}
tables = []
for mname, kw in monitor_kw.items():
    for channel in cfg.channels:
        design, reg = cfg.designs[channel], cfg.region(channel)
        for protocol in ("udp", "tcp"):
            df = detection_tradeoff(design, protocol, x0, reg, budgets, steps=T, relative=True,
                                    **kw)
            df.insert(0, "channel", channel)
            df.insert(0, "monitor", mname)
            tables.append(df)
trade = pd.concat(tables, ignore_index=True)
# `delivery` is a float on the shared channel and one mean per channel otherwise
means = trade["delivery"].map(lambda d: (d,) if isinstance(d, float) else tuple(d))
trade["alpha_0"] = means.map(lambda t: t[0])
trade["alpha_1"] = means.map(lambda t: t[1] if len(t) > 1 else float("nan"))
cols = ["monitor", "channel", "protocol", "budget", "alpha_0", "alpha_1", "cost_increase",
        "alarm_probability", "false_alarm_probability"]
show(trade[cols], na_rep="-")

# %%
fine_budgets = {"burn-in 10": np.linspace(0.0, 0.25, 26),
                "eps_k schedule": np.linspace(0.0, 0.65, 27)}
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
for ax, (mname, kw) in zip(axes, monitor_kw.items()):
    for channel, style in (("shared", "-"), ("independent", "--")):
        design, reg = cfg.designs[channel], cfg.region(channel)
        for protocol, color in (("udp", "C0"), ("tcp", "C1")):
            df = detection_tradeoff(design, protocol, x0, reg, fine_budgets[mname], steps=T,
                                    relative=True, **kw)
            ax.plot(df["budget"], df["cost_increase"], style, color=color,
                    label=f"{channel}, {protocol.upper()}-like")
    # the paper's UDP-like attack on the shared channel: the mean on the effective boundary
    lo_e = float(dosctl.RunningMeanMonitor(region, **kw).effective_region(T).bounds[0][0])
    p_b = dosctl.alarm_probability(lo_e, region, T, **kw)[-1]
    fa = dosctl.false_alarm_probability(region, T, **kw)[-1]
    ax.plot(p_b - fa, shared.expected_cost("udp", x0, lo_e) - shared.expected_cost("udp", x0),
            "ko", label=f"paper's attack, alpha = {lo_e:.3f} (shared, UDP)")
    ax.set_title(f"monitor: {mname}")
    ax.set_xlabel(f"excess detection budget (P(alarm by {T}) - P(false alarm))")
    ax.set_yscale("symlog", linthresh=0.1)
    ax.grid(alpha=0.3)
axes[0].set_ylabel("increase of the expected horizon cost")
axes[0].legend(fontsize=7)
plt.show()

# %% [markdown]
# ### Reading the trade-off
# * **Shared channel, UDP-like:** the cost falls with the delivery mean, so the attack lowers
#   $\alpha$ until the budget binds. The paper's boundary attack ($\alpha = 0.6$ with the burn-in)
#   is one point of this curve, at an excess detection probability of 0.12: paying 2 points of
#   excess detection buys a quarter of its cost increase.
# * **TCP-like under the schedule:** at **zero** excess detection the attacker already gains,
#   by *raising* the delivery mean to about 0.76 — less detectable than the nominal channel
#   (previous section), and costly because the operator's gain is tuned for 0.7. With a larger
#   budget the best attack eventually switches to the other branch (lowering $\alpha$; shared
#   channel, budget 0.2).
# * **Independent channels:** the second channel ($\mu_2 = 0.01$) contributes false alarms at
#   its nominal mean; setting $\alpha_2 = 0$ removes them and frees budget for the first channel,
#   so the curve starts above zero even with the burn-in monitor.
# * Once the budget covers the alarm probability of the open loop ($\alpha = 0$), the attack is
#   unconstrained and the cost jumps to that of the open loop (right end of the burn-in curves).
#
# **Summary.** The test of `eq:region` as printed alarms at $k = 1$ with probability one. With a
# burn-in the false-alarm rate stays high (0.78 by step 50 with burn-in 10); a time-varying
# $L_k$ of three nominal standard deviations brings it to 3 %. A mean on the region's boundary is
# not undetected: at every step its running mean is outside with probability near 1/2, and the
# probability of detection by step $k$ tends to one. The detection-aware attacks price this:
# cost increase as a function of the exact probability of being caught.
