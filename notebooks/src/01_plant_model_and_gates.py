# %% [markdown]
# # 01 — Plant model and gates (Section II)
#
# The plant of equation `eq1` is $X_{k+1} = A X_k + B V_k U_k + W_k$, where $V_k$ is a diagonal
# matrix of Bernoulli variables and **$V_k = 1$ means the packet is delivered**. In dosctl the
# plant is a python-control discrete-time `StateSpace` wrapped with its channel:
# `delivery` is the probability of delivery — a float for one shared channel (one draw per step
# gates all inputs) or one value per input for independent channels.
#
# Every analysis is gated: reachability of $(A, B)$ and positive definiteness of
# $\Delta^\Gamma = \Gamma^\top \Omega \Gamma$ (the prediction model of figure `big`).

# %%
import control
import numpy as np
import pandas as pd

import dosctl

pd.set_option("display.precision", 4)
cfg = dosctl.load_system()  # the paper's test system, embedded in data/
plant = cfg.plants["independent"]
design = cfg.designs["independent"]
plant, design

# %% [markdown]
# The embedded system: the paper gives $A$, $B$, the channels and $\epsilon$; everything else is a
# stated choice (see `data/paper_test_system.toml`).

# %%
# NBVAL_CHECK_OUTPUT
print("A =\n", plant.A)
print("B =\n", plant.B)
print("independent channels, delivery M =", np.diag(plant.M))
print("reachability rank:", plant.reachability_rank, "of n =", plant.n)
print("smallest eigenvalue of Delta_Gamma: %.6f" % np.linalg.eigvalsh(design.Delta_Gamma).min())

# %%
# NBVAL_CHECK_OUTPUT
for key, reason in cfg.reasons.items():
    print(f"{key:>10}: {reason}")

# %% [markdown]
# ## The prediction matrices
# $\Phi$, $\Gamma$ and $\Lambda$ stack the plant over the horizon $N$. We check them against
# rolling the plant forward with random inputs and noise.

# %%
# NBVAL_CHECK_OUTPUT
rng = np.random.default_rng(0)
x = rng.normal(size=plant.n)
u = rng.normal(size=design.horizon * plant.m)
w = rng.normal(size=design.horizon * plant.n)
states, xk = [], x
for k in range(design.horizon):
    xk = plant.A @ xk + plant.B @ u[2 * k : 2 * k + 2] + w[2 * k : 2 * k + 2]
    states.append(xk)
stacked = design.Phi @ x + design.Gamma @ u + design.Lambda @ w
print("max |rollout - Phi x - Gamma u - Lambda w| < 1e-12:",
      np.abs(np.concatenate(states) - stacked).max() < 1e-12)
print("shapes: Phi", design.Phi.shape, "Gamma", design.Gamma.shape, "Lambda", design.Lambda.shape)

# %% [markdown]
# ## The gates
# Bad input is refused with a dosctl error that names the argument, what was expected and what
# was found. An unreachable pair is caught with the rank found; a $B$ of rank below $m$ makes
# $\Delta^\Gamma$ singular even when the pair is reachable.

# %%
# NBVAL_CHECK_OUTPUT
def attempt(make):
    try:
        make()
    except dosctl.DosctlError as exc:
        print(f"{type(exc).__name__}: {exc}")

I2 = np.eye(2)
sys_dt = control.ss(plant.A, plant.B, I2, np.zeros((2, 2)), 1.0)
attempt(lambda: dosctl.NetworkedPlant(control.ss(plant.A, plant.B, I2, 0 * I2), 0.7, 0.01 * I2))
attempt(lambda: dosctl.NetworkedPlant(sys_dt, 1.3, 0.01 * I2))
attempt(lambda: dosctl.NetworkedPlant(sys_dt, [0.7, 0.01], -I2))
unreach = dosctl.NetworkedPlant(
    control.ss(np.diag([0.9, 0.5]), [[1.0], [0.0]], I2, [[0.0], [0.0]], 1.0), 0.7, 0.01 * I2)
attempt(lambda: dosctl.MPCDesign(unreach, 10, I2, I2, [[1.0]]))
attempt(lambda: dosctl.MPCDesign(plant, 10, I2, I2, [[1.0, 0.2], [0.2, 1.0]]))

# %% [markdown]
# A reachable pair whose $B$ has rank 1 < m: $\Delta^\Gamma$ is singular (its smallest
# eigenvalue is zero up to rounding, so this output is not compared).

# %%
rank_deficient = dosctl.NetworkedPlant(
    control.ss(plant.A, [[1.0, 2.0], [0.0, 0.0]], I2, 0 * I2, 1.0), 0.7, 0.01 * I2)
print("reachable:", rank_deficient.is_reachable)
attempt(lambda: dosctl.MPCDesign(rank_deficient, 10, I2, I2, I2))
