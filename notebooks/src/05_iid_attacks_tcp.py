# %% [markdown]
# # 05 — IID attacks on a TCP-like loop (Section IV-B)
#
# With a TCP-like protocol the operator learns which packets were delivered and uses
# $G_F = \Psi + \Delta^\Gamma\bar\nu$ in its law $\Upsilon^* = -G_F^{-1}FX_k$ (`eq:Upsilon`).
# The attacker solves `eq:TCP-opt`: maximise the paper's TCP-like cost `eq:31` subject to
# $M^\alpha \in C(M, L)$. **$V = 1$ means delivered**: $\alpha \to 0$ opens the loop,
# $\alpha = 1$ is a perfect channel. On a shared channel ($\bar\nu^\alpha = \alpha I$) the
# attack term is `eq:g-TCP`; with $Y = \Upsilon^*$ and $\langle M\rangle = Y^\top M Y$,
#
# $$g(\alpha) = h_\mathrm{TCP}\alpha^2 + b\alpha,\qquad h_\mathrm{TCP} = \langle\Delta^\Gamma\rangle
#   \ge 0,\qquad b = -\langle 2\Delta^\Gamma\bar\nu + \Psi\rangle,$$
#
# with derivatives `eq32` and `eq:second-deriv-TCP`, convexity lem4, Theorem 2 (`thm2`), the
# minimiser $\alpha_\mathrm{min}$ and the value $g(1)$ of `eq:g1`.
#
# What this notebook shows:
# * $g$ is convex (lem4's statement holds; its proof does not: witnesses below), so the
#   attack sits on a bound; Theorem 2 prints the *value* $\max\{g(\min C), g(\max C)\}$, the
#   attack is the argmax; and $\alpha_\mathrm{min} = \mu + \langle\Psi\rangle/(2h) > \mu$, so
#   with $\mu \ge \epsilon$ the **lower bound** is always optimal (0.6 on the paper system);
# * $\alpha_\mathrm{min}$ as printed (with $G_G$) is wrong; the corrected one uses $G_F$;
# * on $[0, 1]$, $\alpha^* = 1$ iff $g(1) > 0$; the paper's matrix condition
#   $\Delta^\Gamma(I - 2\bar\nu) \succ \Psi$ is sufficient, not necessary — on the paper plant
#   at unit weights it holds for **no** $\mu$, while $\alpha^* = 1$ for $\mu < 0.485$;
# * "$\bar\nu \succ \tfrac12 I \Rightarrow$ attack 0" holds on a scalar channel, fails with
#   independent channels;
# * the paper's TCP-like cost is a **model**: it drops the variance
#   $(I\odot\Delta^\Gamma)\bar\nu^\alpha(I - \bar\nu^\alpha)$; under the exact expectation
#   the nominal cost nearly doubles and, with independent channels, the model's optimal attack
#   is no longer optimal.

# %%
import control
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy.optimize import brentq

import dosctl
from dosctl.paper.fixtures import fixture_design, paper_variant, printed
from dosctl.paper.notebook import direct_term, num, show


cfg = dosctl.load_system()
d = cfg.designs["shared"]            # paper system, shared channel, mu = 0.7
di = cfg.designs["independent"]      # paper system, diag(0.7, 0.01)
x0 = cfg.plants["shared"].x_mean     # (1, 1)
region = cfg.region("shared")        # C(0.7, 0.1)
dt, xt = fixture_design("tcp-independent-above-half")   # independent channels (0.6, 0.9)
grid01 = np.linspace(0.0, 1.0, 101)



# %% [markdown]
# ## $g$ (`eq:g-TCP`), `eq32`, `eq:second-deriv-TCP`
# Closed form against the expected cost minus its constant, and the derivatives against
# central differences ("scalar attack" on an independent design: the same $\alpha$ on both).

# %%
# NBVAL_CHECK_OUTPUT
instances = {
    "paper, shared mu=0.7": (d, x0),
    "paper, independent (alpha I)": (di, x0),
    "fixture tcp-independent (0.6, 0.9)": (dt, xt),
}
rows = []
for name, (des, x) in instances.items():
    t = dosctl.attacks.iid.scalar_attack_term(des, "tcp", x)
    err = np.abs(t.value(grid01) - direct_term(des, "tcp", x, grid01)).max()
    a, h = 0.6, 1e-3
    c = [des.expected_cost("tcp", x, v) for v in (a - h, a, a + h)]
    rows.append({"instance": name, "h_TCP": t.h, "b": t.b, "curvature": t.curvature(),
                 "closed form ok": bool(err < 1e-9 * (1 + abs(t.h) + abs(t.b))),
                 "g'(0.6) eq32": t.derivative(a), "central diff": (c[2] - c[0]) / (2 * h),
                 "g'' eq:second-deriv-TCP": t.second_derivative,
                 "second diff": (c[2] - 2 * c[1] + c[0]) / h**2,
                 "alpha_min": t.alpha_min, "g(1) eq:g1": t.value(1.0)})
show(pd.DataFrame(rows))

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
for ax, (name, (des, x)) in zip(axes, list(instances.items())[::2]):
    t = dosctl.attacks.iid.scalar_attack_term(des, "tcp", x)
    ax.plot(grid01, t.value(grid01), label="g (closed form)")
    ax.plot(grid01[::5], direct_term(des, "tcp", x, grid01[::5]), "o", ms=3, label="E[J] - const")
    ax.axhline(0, color="k", lw=0.5)
    if t.alpha_min is not None and t.alpha_min <= 1:
        ax.plot([t.alpha_min], [t.value(t.alpha_min)], "r*", ms=12, label="alpha_min")
    if des.plant.shared_channel:
        lo, hi = (float(b[0]) for b in region.bounds)
        ax.axvspan(lo, hi, color="tab:green", alpha=0.15, label="C(0.7, 0.1)")
    ax.set_title(name)
    ax.set_xlabel(r"attacker's delivery mean $\alpha$ (same on every channel)")
axes[0].set_ylabel(r"$g(\alpha)$")
axes[0].legend(fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Convexity (lem4)
# The statement holds: $g'' = 2\langle\Delta^\Gamma\rangle \ge 0$ for every design and state —
# checked on the paper system across $\mu$ and on 494 random plants (the search of notebook 04).
# The proof does not: it derives $\Delta^\Gamma \succ 0$ from reachability
# ("$\mathrm{rank}\,\Gamma = \max\{Nn, Nm\}$"), but $\Delta^\Gamma \succ 0$ iff
# $\mathrm{rank}\,\Gamma = Nm$ iff $\mathrm{rank}\,B = m$ ($\Omega \succ 0$): reachability is
# neither necessary nor sufficient; and strict convexity needs $FX_k \ne 0$, not $X_k \ne 0$.

# %%
# NBVAL_CHECK_OUTPUT
def search_designs(mu=0.9, N=3, psi=0.01, seeds=range(500)):
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        A = np.round(0.7 * rng.normal(size=(2, 2)), 1)
        B = np.round(rng.normal(size=(2, 2)), 1)
        try:
            plant = dosctl.NetworkedPlant(control.ss(A, B, np.eye(2), np.zeros((2, 2)), True),
                                          mu, 0.01 * np.eye(2), x_mean=[1.0, 1.0])
            out.append(dosctl.MPCDesign(plant, N, np.eye(2), np.eye(2), psi * np.eye(2)))
        except dosctl.DosctlError:
            pass
    return out


searched = search_designs()
rng = np.random.default_rng(1)
g2 = [dosctl.attacks.iid.scalar_attack_term(des, "tcp", rng.normal(size=2)).second_derivative
      for des in searched]
g2p = [dosctl.attacks.iid.scalar_attack_term(paper_variant(float(m)), "tcp", x0).second_derivative
       for m in np.linspace(0.05, 0.95, 19)]
print(f"searched plants: {len(g2)} designs at random states, min g'' = {num(min(g2))}, "
      f"all > 0: {all(v > 0 for v in g2)}")
print(f"paper plant, 19 values of mu: min g'' = {num(min(g2p))}, all > 0: {all(v > 0 for v in g2p)}")

# %%
# NBVAL_CHECK_OUTPUT
N = 3
for label, A, B in [("reachable, rank B = 1 < m", [[0.0, 1.0], [1.0, 0.0]], [[1.0, 1.0], [0.0, 0.0]]),
                    ("unreachable, rank B = m = 1", np.eye(2), [[1.0], [0.0]])]:
    A, B = np.asarray(A), np.asarray(B)
    _, Gam, _ = dosctl.model.design.prediction_matrices(A, B, N)
    print(f"{label}: reachability rank {dosctl.model.plant.reachability_rank(A, B)} of 2, "
          f"rank Gamma = {np.linalg.matrix_rank(Gam)} (Nm = {N * B.shape[1]}), "
          f"lambda_min(Delta_Gamma) = {num(np.linalg.eigvalsh(Gam.T @ Gam).min())}")
# x != 0 with F x = 0: A = diag(0, 1), x = (1, 0) in the null space of A
plant0 = dosctl.NetworkedPlant(control.ss(np.diag([0.0, 1.0]), np.eye(2), np.eye(2),
                                          np.zeros((2, 2)), True), 0.7, np.zeros((2, 2)))
d0 = dosctl.MPCDesign(plant0, N, np.eye(2), np.eye(2), np.eye(2))
for x in ([1.0, 0.0], [0.0, 1.0]):
    t = dosctl.attacks.iid.scalar_attack_term(d0, "tcp", x)
    print(f"A = diag(0, 1), x = {x}: |F x| = {num(np.linalg.norm(d0.F @ x))}, "
          f"g'' = {num(t.second_derivative)}, curvature {t.curvature()}")

# %% [markdown]
# ## Theorem 2 (`thm2`)
# A convex $g$ is maximised on a bound (the proof cites Lemma 1 where lem2 is meant). dosctl
# returns the argmax among the bounds — with $\alpha_\mathrm{min}$ listed, since it is a
# stationary point, but it is the *worst* point. The printed theorem gives a value:
# $\max\{g(0.6), g(0.8)\} = -19.585$, not a delivery mean.

# %%
# NBVAL_CHECK_OUTPUT
att = dosctl.iid_attack(d, "tcp", x0, region)
show(att.candidates)
lo, hi = (float(b[0]) for b in region.bounds)
P = printed(d, "tcp", x0)
print("thm2 as printed:", num(max(P.g(lo), P.g(hi))), "| alpha* =", num(att.delivery),
      "| cost increase =", num(att.cost_increase))
print(att.method)

# %% [markdown]
# Since $g'(\mu) = -\langle\Psi\rangle < 0$, $\alpha_\mathrm{min} = \mu + \langle\Psi\rangle/(2h) > \mu$
# and, for a region not clipped at 0 ($\mu \ge \epsilon$), the lower bound is farther from
# the minimiser: it is the optimal attack. Checked against a $10^4$ grid on the paper plant and
# on the searched plants.

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for name, designs, x in [("paper plant", [paper_variant(float(m)) for m in (0.3, 0.5, 0.7, 0.9)], x0),
                         ("searched plants, mu=0.9", searched, [1.0, 1.0])]:
    for eps in ((0.05, 0.1, 0.3, 0.6) if name == "paper plant" else (0.1, 0.6)):
        n = lower = below_grid = 0
        for des in designs:
            mu = float(des.plant.delivery[0])
            if eps > mu:
                continue
            r = dosctl.DetectionRegion(mu, eps)
            a = dosctl.iid_attack(des, "tcp", x, r)
            lo_, hi_ = (float(b[0]) for b in r.bounds)
            t = dosctl.attacks.iid.scalar_attack_term(des, "tcp", x)
            gmax = t.value(np.linspace(lo_, hi_, 10001)).max()
            n += 1
            lower += bool(abs(a.delivery - lo_) < 1e-12)
            below_grid += bool(a.value < gmax - 1e-9 * (1 + abs(gmax)))
        rows.append({"designs": name, "eps": eps, "attacks": n, "alpha* = mu - eps": lower,
                     "below grid max": below_grid})
show(pd.DataFrame(rows))

# %% [markdown]
# ## $\alpha_\mathrm{min}$ (after thm2), corrected
# The paper prints $\alpha_\mathrm{min} = \tfrac12 h_\mathrm{TCP}^{-1}
# X^\top F^\top G_G^{-1}(2\Delta^\Gamma\bar\nu + \Psi)G_G^{-1}FX$ with the **UDP-like** gain;
# the minimiser of $g$ uses $G_F$. Against the argmin of the expected cost on a $10^4$ grid:

# %%
# NBVAL_CHECK_OUTPUT
rows = []
grid = np.linspace(0.0, 1.0, 10001)
for mu in (0.3, 0.5, 0.7, 0.9):
    dv = paper_variant(mu)
    t = dosctl.attacks.iid.scalar_attack_term(dv, "tcp", x0)
    rows.append({"mu": mu, "printed (G_G)": printed(dv, "tcp", x0).alpha_min(),
                 "corrected (G_F)": dosctl.attacks.iid.alpha_min(dv, x0),
                 "grid argmin of g": grid[np.argmin(t.value(grid))],
                 "argmin of E[J] (101 pts)": grid01[np.argmin(direct_term(dv, "tcp", x0, grid01))],
                 "mu + <Psi>/(2h)": mu - t.derivative(mu) / (2 * t.h)})
show(pd.DataFrame(rows))

# %% [markdown]
# ## When is $\alpha^* = 1$ optimal? (`eq:g1`)
# On $C = [0, 1]$, $g$ convex with $g(0) = 0$ gives $\alpha^* = 1$ iff
# $g(1) = \langle\Delta^\Gamma(I - 2\bar\nu) - \Psi\rangle > 0$ — a condition on the state.
# The paper states it as the matrix inequality $\Delta^\Gamma(I - 2\bar\nu) \succ \Psi$ (on the
# symmetric part; with $\bar\nu = \mu I$ it reads $(1 - 2\mu)\lambda_\mathrm{min}(\Delta^\Gamma)
# > \psi$). That implies $g(1) > 0$ for every state, but is far from necessary: the paper
# plant has $\lambda_\mathrm{min}(\Delta^\Gamma) = 0.233$, so at $\Psi = I$ the inequality never
# holds, yet $\alpha^* = 1$ for all $\mu$ below 0.485.
#
# Map over the nominal delivery $\mu$ and the input weight $\Psi = \psi I$ (paper plant,
# $N = 10$, $Q = \Omega = I$, $x = (1, 1)$); $\alpha^*$ from `iid_attack` on $C(\mu, 1) = [0, 1]$.

# %%
# NBVAL_CHECK_OUTPUT
def paper_design(mu, psi):
    return dosctl.MPCDesign(d.plant.with_delivery(float(mu)), d.horizon, d.Q, d.Omega,
                            psi * np.eye(2))


def matrix_margin(des):
    M = des.Delta_Gamma @ (np.eye(des.Vbar.shape[0]) - 2 * des.Vbar) - des.Psi
    return float(np.linalg.eigvalsh(0.5 * (M + M.T)).min())


lam_min = float(np.linalg.eigvalsh(d.Delta_Gamma).min())
print("lambda_min(Delta_Gamma) on the paper plant:", num(lam_min))
rows = []
for psi in (0.001, 0.01, 0.1, 1.0):
    mu_g1 = brentq(lambda m: dosctl.attacks.iid.g_tcp(paper_design(m, psi), x0, 1.0), 0.01, 0.99)
    mu_mat = 0.5 * (1 - psi / lam_min)           # (1 - 2 mu) lambda_min = psi
    a_below = dosctl.iid_attack(paper_design(mu_g1 - 0.01, psi), "tcp", x0,
                                dosctl.DetectionRegion(float(mu_g1 - 0.01), 1.0)).delivery
    a_above = dosctl.iid_attack(paper_design(mu_g1 + 0.01, psi), "tcp", x0,
                                dosctl.DetectionRegion(float(mu_g1 + 0.01), 1.0)).delivery
    rows.append({"psi": psi, "alpha*=1 iff mu <": mu_g1,
                 "alpha* at mu-0.01": a_below, "alpha* at mu+0.01": a_above,
                 "matrix condition iff mu <": mu_mat if mu_mat > 0 else np.nan,
                 "matrix margin at mu=0.1": matrix_margin(paper_design(0.1, psi))})
show(pd.DataFrame(rows))

# %%
mus = np.linspace(0.02, 0.98, 33)
psis = np.logspace(-3, 1, 25)
A_star = np.zeros((len(psis), len(mus)))
G1 = np.zeros_like(A_star)
MAT = np.zeros_like(A_star)
for i, psi in enumerate(psis):
    for j, mu in enumerate(mus):
        des = paper_design(mu, psi)
        A_star[i, j] = dosctl.iid_attack(des, "tcp", x0, dosctl.DetectionRegion(float(mu), 1.0)).delivery
        G1[i, j] = dosctl.attacks.iid.g_tcp(des, x0, 1.0)
        MAT[i, j] = matrix_margin(des)
print("grid points with alpha* = 1:", int((A_star == 1).sum()), "| g(1) > 0:", int((G1 > 0).sum()),
      "| matrix condition:", int((MAT > 0).sum()),
      "| matrix condition but alpha* != 1:", int(((MAT > 0) & (A_star != 1)).sum()))
plt.figure(figsize=(7, 4.2))
plt.pcolormesh(mus, psis, A_star, shading="nearest", cmap="coolwarm", vmin=0, vmax=1)
plt.colorbar(label=r"optimal $\alpha^*$ on [0, 1]")
plt.contour(mus, psis, G1, levels=[0], colors="k")
plt.contour(mus, psis, MAT, levels=[0], colors="w", linestyles="--")
plt.plot([], [], "k", label=r"$g(1) = 0$ (eq:g1)")
plt.plot([], [], "w--", label=r"$\lambda_\min(\Delta^\Gamma(I-2\bar\nu) - \Psi) = 0$")
plt.yscale("log")
plt.xlabel(r"nominal delivery $\mu$")
plt.ylabel(r"input weight $\psi$ ($\Psi = \psi I$)")
plt.legend(fontsize=8, loc="upper right", facecolor="0.7")
plt.title(r"$\alpha^* = 1$ (red) vs the paper's sufficient condition (left of the dashed line)")
plt.show()

# %% [markdown]
# ## "For $\bar\nu \succ \tfrac12 I$ the optimal attack is $\bar\nu^\alpha = 0$" (Sec. IV-B)
# True on a scalar channel ($g(1) = \langle(1 - 2\mu)\Delta^\Gamma - \Psi\rangle < 0 = g(0)$ for
# $\mu \ge 1/2$). False with independent channels: the fixture has $M = \mathrm{diag}(0.6, 0.9)
# \succ \tfrac12 I$, yet $g(1) > 0$ for the common mean, and the per-channel optimum on
# $[0, 1]^2$ is $(1, 0)$. With a detection region not containing 0, the optimum is a bound
# anyway.

# %%
# NBVAL_CHECK_OUTPUT
print(f"paper system (scalar mu = 0.7): g(1) = {num(dosctl.attacks.iid.g_tcp(d, x0, 1.0))} < 0, "
      f"alpha* on [0, 1] = {num(dosctl.iid_attack(d, 'tcp', x0, dosctl.DetectionRegion(0.7, 1.0)).delivery)}")
print(f"fixture, M = diag({num(dt.plant.delivery[0])}, {num(dt.plant.delivery[1])}): "
      f"g(1) = {num(dosctl.attacks.iid.g_tcp(dt, xt, 1.0))} > 0 = g(0)")
for eps in (1.0, 0.1):
    r = dosctl.DetectionRegion(dt.plant.delivery, eps)
    a = dosctl.iid_attack(dt, "tcp", xt, r)
    print(f"  per-channel attack on C(M, {eps}): alpha* = ({num(a.delivery[0])}, {num(a.delivery[1])}), "
          f"attack term {num(a.value)} (0 at alpha = 0; 0 in C: {bool(r.contains([0.0, 0.0]))}), "
          f"curvature {a.curvature}")

# %% [markdown]
# ## The paper's TCP-like model vs the exact expectation
# `expected_cost` is `eq:31`; `exact_expected_cost` averages the horizon cost over the
# Bernoulli deliveries of the channel model (shared: one draw per step; independent: one per
# input), $\Upsilon^*$ fixed. The model omits $\langle(I\odot\Delta^\Gamma)\bar\nu^\alpha(I -
# \bar\nu^\alpha)\rangle$, which vanishes only at $\alpha \in \{0, 1\}$.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
for ax, (name, des) in zip(axes, cfg.designs.items()):
    ax.plot(grid01, [des.expected_cost("tcp", x0, a) for a in grid01], label="paper model (eq:31)")
    ax.plot(grid01, [des.exact_expected_cost("tcp", x0, a) for a in grid01], label="exact expectation")
    ax.set_title(f"TCP-like, {name} channel (same alpha on all inputs)")
    ax.set_xlabel(r"$\alpha$")
axes[0].set_ylabel("expected horizon cost")
axes[0].legend()
plt.show()

# %% [markdown]
# The attacks: the model's optimum (`iid_attack`) scored under both costs, and the optimum of
# the exact expectation over the region (grid: 2001 points, or $81\times81$ for the box). On the
# shared channel both pick 0.6; with independent channels the exact optimum moves the second
# channel to its **upper** bound 0.11 (the model's attack then gets about 2 % less than the
# best exact increase). Either way the model puts both the nominal cost and the increase at
# about half their exact values.

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for name, des in cfg.designs.items():
    r = cfg.region(name)
    lo_, hi_ = r.bounds
    a = dosctl.iid_attack(des, "tcp", x0, r)
    nom_model, nom_exact = des.expected_cost("tcp", x0), des.exact_expected_cost("tcp", x0)
    if r.shared:
        pts = [float(v) for v in np.linspace(lo_[0], hi_[0], 2001)]
    else:
        g0, g1 = np.linspace(lo_[0], hi_[0], 81), np.linspace(lo_[1], hi_[1], 81)
        pts = [np.array([u, v]) for u in g0 for v in g1]
    ex = np.array([des.exact_expected_cost("tcp", x0, p) for p in pts])
    best = pts[int(np.argmax(ex))]
    fmt = lambda p: num(p) if np.ndim(p) == 0 else "(" + ", ".join(num(v) for v in p) + ")"
    rows.append({"channel": name, "nominal: model": nom_model, "nominal: exact": nom_exact,
                 "model alpha*": fmt(a.delivery), "its increase: model": a.cost_increase,
                 "its increase: exact": des.exact_expected_cost("tcp", x0, a.delivery) - nom_exact,
                 "exact alpha*": fmt(best), "exact best increase": ex.max() - nom_exact})
show(pd.DataFrame(rows).T, index=True)
