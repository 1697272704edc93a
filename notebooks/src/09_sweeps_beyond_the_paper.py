# %% [markdown]
# # 09 — Sweeps beyond the paper
#
# Three parameter studies built on `dosctl.sweep` (any `concurrent.futures` executor,
# deterministic per-point seeds, error rows, resumable journals), all in `dosctl.studies`:
#
# * **(a) regimes** of the optimal IID attack (Theorems 1-2, labels `thm1`, `thm2`) on the
#   paper's plant over the weight ratio $\Omega/\Psi$, the horizon, the nominal delivery $\mu$,
#   the region half-width $\epsilon$ and the protocol: is the attack at the region's **lower**
#   bound, its **upper** bound (more delivery than nominal is the most harmful attack) or in the
#   **interior** ($\alpha_\max$ of `eq24`)?
# * **(b) memory gain**: the optimal non-stationary attack against the best IID attack on the
#   paper system, in the paper's cost model, in the exact expectation and in the closed loop;
# * **(c) random plants**: how often, and by how much, attacker memory pays.
#
# This notebook runs small grids serially so that it finishes in well under a minute. The full
# studies are one call each (or the `dosctl sweep` command, which calls the same functions):
#
# ```python
# from dosctl import studies
# df_a = studies.regime_study()              # 1,000 points, local process pool
# df_b = studies.memory_gain_study()         # 144 points
# df_c = studies.random_plant_study()        # 50 plants x 5 shapes: 800 points
# studies.regime_study(out="regimes.csv")    # journalled: an interrupted run resumes
# ```
#
# `executor=` takes any `concurrent.futures.Executor` (a dask `Client.get_executor()` works
# unchanged). The full 1,000-point study (a) takes a few seconds (see `python -m
# benchmarks.bench_sweep`).

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from dosctl import studies
from dosctl.paper.notebook import show

pd.set_option("display.width", 140)


# %% [markdown]
# ## (a) Where the optimal IID attack sits
#
# The paper plant (`A`, `B`, $\Sigma_W$, $\bar X = (1, 1)$ from `data/paper_test_system.toml`),
# $Q = \Psi = I$, $\Omega = \text{ratio}\cdot I$ per step, one shared channel with delivery $\mu$,
# region $C(\mu, \epsilon)$ clipped to $[0, 1]$.
#
# **What the closed forms say** (module notes of `dosctl.studies`, checked in the tests on
# random designs). On a scalar nominal channel the attack term $h\alpha^2 + b\alpha$ has its
# stationary point at $s = \mu + (\langle\Psi\rangle + \langle I\odot\Delta^\Gamma\rangle)/(2h)$
# (UDP-like) or $s = \mu + \langle\Psi\rangle/(2\langle\Delta^\Gamma\rangle)$ (TCP-like). A convex
# term is maximised at the bound farther from $s > \mu$; a concave one has
# $\alpha_\max = s < \mu - 1/2$. So:
#
# * a region **not clipped at 0** ($\mu \ge \epsilon$) always puts the optimum on its **lower**
#   bound, for both protocols and every state (unless the UDP-like term is concave and
#   $\epsilon > 1/2$);
# * **upper** needs $\mu < \epsilon$ (the lower bound is clipped to 0, the open loop) and
#   $s < (\mu + \epsilon)/2$;
# * **interior** needs $\epsilon > 1/2$ and a concave UDP-like term.
#
# The grid below (280 points) samples small $\mu$ on purpose.

# %%
grid_a = studies.regime_grid(
    ratios=np.logspace(-2, 2, 7), horizons=(5, 20),
    deliveries=(0.05, 0.1, 0.2, 0.4, 0.7), epsilons=(0.1, 0.3),
)
df_a = studies.regime_study("serial", grid_a)
print(len(df_a), "points, errors:", int(df_a["error"].notna().sum()))

# %%
# NBVAL_CHECK_OUTPUT
show(studies.summarise_regimes(df_a))
print()
print("every point with mu >= eps is 'lower':",
      bool((df_a.loc[~df_a.clipped_lower, "regime"] == "lower").all()))
up = df_a[df_a.regime == "upper"]
print("every 'upper' point has s < (mu + eps) / 2:",
      bool((up.stationary < (up.delivery + up.epsilon) / 2).all()))
print("curvature of the attack term:", df_a.groupby("protocol")["curvature"]
      .value_counts().to_dict())

# %% [markdown]
# The regime map: the fraction of points (over horizons and $\epsilon$) whose optimal attack is
# at the **upper** bound, per ratio and $\mu$. It is zero for every $\mu \ge 0.4$ (no clipping),
# and it grows with the ratio: a heavier state weight makes $\Delta^\Gamma$ (hence $h$) larger
# relative to $\Psi$, which pulls $s$ towards $\mu$ until over-delivery beats the open loop.
# No point of this grid is concave (UDP-like terms are all convex at $\bar X$) and every
# $\epsilon \le 0.3 < 1/2$, so the interior regime cannot occur.

# %%
# NBVAL_CHECK_OUTPUT
for proto in ("udp", "tcp"):
    m = studies.regime_map(df_a, proto)
    m.index = [f"{r:.3g}" for r in m.index]
    m.columns = [f"{c:.2f}" for c in m.columns]
    print(f"{proto.upper()}-like: fraction 'upper' (rows: Omega/Psi ratio, columns: mu)")
    show(m, 2, index=True)
    print()

# %% [markdown]
# The paper's "surprise" (after `eq39`: the cost can *increase* although the attacker lets
# *more* packets through) is a different question: does the upper bound raise the cost above
# nominal, $f(\mu + \epsilon) > f(\mu)$? The closed forms give $\epsilon > 2(s - \mu)$: common,
# and independent of clipping. More delivery often hurts; it is the *best* attack only when the
# region reaches 0.

# %%
fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, sharey=True)
for j, proto in enumerate(("udp", "tcp")):
    for i, (col, val, title) in enumerate((("regime", "upper", "optimal attack at the upper bound"),
                                           ("upper_hurts", True, "upper bound raises the cost"))):
        m = studies.regime_map(df_a, proto, col, val)
        ax = axes[i, j]
        im = ax.imshow(m.values, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="viridis")
        ax.set_xticks(range(m.shape[1]), [f"{v:g}" for v in m.columns])
        ax.set_yticks(range(m.shape[0]), [f"{v:.2g}" for v in m.index])
        ax.set_title(f"{proto.upper()}-like: {title}", fontsize=10)
        if i == 1:
            ax.set_xlabel(r"nominal delivery $\mu$")
        if j == 0:
            ax.set_ylabel(r"$\Omega / \Psi$")
fig.colorbar(im, ax=axes, label="fraction of (horizon, $\\epsilon$) points")
plt.show()

# %% [markdown]
# How much each regime costs the operator: the relative cost increase of the optimal attack
# over the nominal horizon cost. Where the upper bound wins, the TCP-like loop loses most: at
# small $\mu$ the operator's law $G_F = \Psi + \Delta^\Gamma\bar\nu$ is tuned for a poor
# channel (large inputs, expecting most to be lost), and delivering *more* of them is the most
# harmful attack.

# %%
# NBVAL_CHECK_OUTPUT
tab = (df_a.groupby(["protocol", "regime"])["relative_increase"]
       .agg(["count", "median", "max"]).reset_index())
show(tab, 3)

# %% [markdown]
# ## (b) What memory buys on the paper system
#
# `memory_gain_point` solves the optimal non-stationary attack (certified box QP,
# `nonstationary_attack`) and the best IID attack at $\bar X$, on a shared channel, independent
# channels at equal deliveries, and independent channels with the second at 0.01 (the paper's
# $\mathrm{diag}(0.7, 0.01)$ when $\mu = 0.7$). Three measures of the gain
# $(\text{non-stationary} - \text{IID})/|\text{IID} - \text{nominal}|$:
#
# * the paper's expected horizon cost (what both attacks maximise: `rel_gain`);
# * `sched_exact_*`: the same two schedules under the exact expectation (`exact_expected_cost`);
#   `exact_*`: both attacks re-optimised for the exact expectation (`exact_attack_quadratic`);
# * `cl_*`: the exact expected closed-loop cost over $N$ steps with the two open-loop schedules
#   applied to the receding-horizon loop $u_k = -K x_k$.

# %%
grid_b = studies.memory_gain_grid(deliveries=(0.5, 0.7, 0.9), epsilons=(0.1, 0.2),
                                  horizons=(10,))
df_b = studies.memory_gain_study("serial", grid_b)
print(len(df_b), "points, errors:", int(df_b["error"].notna().sum()))

# %%
# NBVAL_CHECK_OUTPUT
cols = ["protocol", "case", "points", "certified", "pays", "max_rel_gain", "exact_pays",
        "exact_max_rel_gain", "cl_pays", "cl_hurts", "cl_min_rel_gain"]
show(studies.summarise_memory_gain(df_b)[cols])

# %%
# NBVAL_CHECK_OUTPUT
cols = ["protocol", "case", "delivery", "epsilon", "iid_increase", "rel_gain",
        "exact_rel_gain", "cl_rel_gain", "steps_off_iid"]
show(df_b.loc[df_b.pays | df_b.exact_pays, cols].sort_values(["protocol", "case", "delivery"]))

# %% [markdown]
# On the paper system at $\bar X$ memory pays only with the paper's unequal channels
# $(\mu, 0.01)$, and little: at most about 1.2 % of the IID attack's cost increase in the paper's
# model (up to 4.5 % when both attacks optimise the exact expectation, TCP-like; 0.02 % UDP-like).
# With a shared channel or equal channels the model's best non-stationary schedule *is* the IID
# one (re-optimised for the exact expectation, equal TCP-like channels gain up to 1.9 % in the
# full 144-point study). In the closed loop the open-loop optimal schedule does *worse* than the
# IID one wherever it differs here, $N = 10$ (negative `cl_rel_gain`, down to -11 %): it was
# optimised for the horizon prediction from $\bar X$, not for the receding-horizon loop (in the
# full study it gains at most 1.1 %, in three TCP-like cases with $N = 5$). The paper's large UDP-like gap (IID 13.26 vs
# non-stationary 18.217 on $\mathrm{diag}(0.7, 0.01)$) is not reproduced by the open-loop
# optimum under our stated parameters.

# %% [markdown]
# ## (c) Random plants
#
# `random_plant(n, m, seed, shared)` draws, from `numpy.random.default_rng(seed)` in a fixed
# order, a reachable plant ($n \le 4$, $m \le 2$, $\mathrm{rank}\,B = m$, spectral radius in
# $[0.5, 1.2]$), log-uniform diagonal weights, channel means in $[0.3, 0.95]$,
# $\epsilon \in [0.05, 0.25]$ and a random state direction. The same seed gives the same plant
# for both protocols and both channel models. (The sweep grid names it `plant_seed`: `sweep`
# passes its own per-point `seed`, which would give every protocol a different plant.)

# %%
grid_c = studies.random_plant_grid(plants=12)
df_c = studies.random_plant_study("serial", grid_c)
print(len(df_c), "points, errors:", int(df_c["error"].notna().sum()))

# %%
# NBVAL_CHECK_OUTPUT
cols = ["protocol", "shared", "points", "certified", "pays", "pays_fraction",
        "median_rel_gain_when_pays", "max_rel_gain", "sched_exact_hurts", "exact_pays",
        "exact_median_rel_gain_when_pays"]
show(studies.summarise_random_plants(df_c)[cols], 3)
print()
print("IID regime on shared channels (regions are never clipped here):",
      df_c.loc[df_c.shared, "iid_regime"].value_counts().to_dict())

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.5), sharey=True)
bins = np.logspace(-6, 2, 33)
for ax, proto in zip(axes, ("udp", "tcp")):
    for shared, style in ((True, "step"), (False, "stepfilled")):
        g = df_c[(df_c.protocol == proto) & (df_c.shared == shared)]
        ax.hist(np.clip(g.rel_gain, 1e-6, None), bins=bins, histtype=style, alpha=0.6,
                label="shared channel" if shared else "independent channels")
    ax.set_xscale("log")
    ax.set_title(f"{proto.upper()}-like: relative gain of memory (paper's model)")
    ax.set_xlabel(r"(ns - iid) / |iid - nominal|  (clipped at $10^{-6}$)")
axes[0].set_ylabel("plants")
axes[0].legend()
plt.show()

# %% [markdown]
# **Findings.** Memory pays far more often on random plants than on the paper system, and much
# more under the TCP-like model: there the non-stationary attack can multiply the IID attack's
# cost increase (up to about 11x). Much of that is the model: the TCP-like expression drops the
# variance term (`eq:31` is a model); under the exact expectation the model's non-stationary
# schedule is sometimes *worse* than its IID schedule (`sched_exact_hurts`), and with both attacks
# re-optimised for the exact expectation the median shared-channel gain (where memory pays)
# falls from 32 % to 1 % in this sample (17 % to 3 % in the full 800-point study). With
# independent channels memory still pays on most TCP-like plants (median gain 13 % here, 6 % in
# the full study). UDP-like gains are frequent with independent channels but small (median a few
# tenths of a percent, at most 6 % here and 13 % in the full 800-point study). The
# shared-channel IID attack is always at the lower bound, as the closed forms predict for
# unclipped regions. Every solve was certified.
