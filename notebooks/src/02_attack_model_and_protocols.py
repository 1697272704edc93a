# %% [markdown]
# # 02 — Attack model and protocols (Sections II–III)
#
# The operator uses the law of `eq:Upsilon`, $\Upsilon^* = -G^{-1} F X_k$, with
# $G_F = \Psi + \Delta^\Gamma \bar\nu$ (TCP-like: deliveries acknowledged) or
# $G_G = \Psi + \Delta^\Gamma \bar\nu + (I\odot\Delta^\Gamma)(I - \bar\nu)$ (UDP-like), always
# built from the **nominal** means $\bar\nu = I_N \otimes M$. The attacker changes the true
# means to $\bar\nu^\alpha$; the expected cost is `eq11` with `eq:basic` (UDP-like) or `eq:31`
# (TCP-like).
#
# Two facts checked in dosctl's tests:
# * the UDP-like expression is the exact expectation over independent Bernoulli deliveries;
# * the TCP-like expression is the paper's **model**: it drops the variance term
#   $(I\odot\Delta^\Gamma)\bar\nu^\alpha(I-\bar\nu^\alpha)$. dosctl offers the exact
#   expectation beside it (`exact_expected_cost`). On a shared channel, inputs gated by one draw
#   are correlated and the paper's UDP-like formula is not exact either.

# %%
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import dosctl
from dosctl.paper.notebook import show

cfg = dosctl.load_system()
x0 = cfg.plants["independent"].x_mean

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for channel, design in cfg.designs.items():
    for protocol in ("udp", "tcp"):
        rows.append({
            "channel": channel, "protocol": protocol,
            "K (feedback gain)": np.array2string(design.feedback_gain(protocol), precision=3),
            "paper model": design.expected_cost(protocol, x0),
            "exact": design.exact_expected_cost(protocol, x0),
        })
show(pd.DataFrame(rows))

# %% [markdown]
# ## The model against the exact expectation over the attacker's delivery mean
# Same mean $\alpha$ on every input and step. For UDP-like with independent channels the two
# curves coincide; for TCP-like the model is below the exact expectation by the dropped variance.

# %%
alphas = np.linspace(0, 1, 101)
fig, axes = plt.subplots(1, 2, figsize=(10, 3.5), sharey=True)
for ax, channel in zip(axes, cfg.designs):
    design = cfg.designs[channel]
    for protocol, style in (("udp", "-"), ("tcp", "--")):
        ax.plot(alphas, [design.expected_cost(protocol, x0, a) for a in alphas], style,
                label=f"{protocol.upper()} model")
        ax.plot(alphas, [design.exact_expected_cost(protocol, x0, a) for a in alphas], style,
                alpha=0.5, lw=3, label=f"{protocol.upper()} exact")
    ax.set_title(f"{channel} channel")
    ax.set_xlabel(r"attacker's delivery mean $\alpha$")
axes[0].set_ylabel("expected horizon cost")
axes[0].legend()
plt.show()

# %% [markdown]
# ## Checking the exact expectation by enumeration
# On a short horizon we enumerate every delivery pattern and average the horizon cost of `eq4`
# with $\Upsilon^*$ fixed (noise part from the state-covariance recursion).

# %%
# NBVAL_CHECK_OUTPUT
import itertools

import control

small_plant = cfg.plants["shared"]
small = dosctl.MPCDesign(small_plant, 3, np.eye(2), np.eye(2), np.eye(2))

def enumerate_cost(design, protocol, x, alpha):
    ups = design.control_law(protocol, x)
    n, m, N = design.plant.n, design.plant.m, design.horizon
    shared = design.plant.shared_channel
    total = 0.0
    for bits in itertools.product((0, 1), repeat=N if shared else N * m):
        b = np.array(bits, dtype=float)
        prob = np.prod(np.where(b == 1, alpha, 1 - alpha))
        v = np.repeat(b, m) if shared else b
        chi = design.Phi @ x + design.Gamma @ (v * ups)
        total += prob * (x @ design.Q @ x + chi @ design.Omega @ chi
                         + (v * ups) @ design.Psi @ (v * ups))
    P, noise = np.zeros((n, n)), 0.0
    for k in range(N):
        P = design.plant.A @ P @ design.plant.A.T + design.plant.noise_cov
        noise += np.trace(design.Omega[2 * k:2 * k + 2, 2 * k:2 * k + 2] @ P)
    return total + noise

rows = []
for protocol in ("udp", "tcp"):
    for alpha in (0.3, 0.7):
        rows.append({"protocol": protocol, "alpha": alpha,
                     "enumeration": enumerate_cost(small, protocol, x0, alpha),
                     "exact_expected_cost": small.exact_expected_cost(protocol, x0, alpha),
                     "paper model": small.expected_cost(protocol, x0, alpha)})
show(pd.DataFrame(rows), 6)
