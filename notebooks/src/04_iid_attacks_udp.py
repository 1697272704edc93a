# %% [markdown]
# # 04 — IID attacks on a UDP-like loop (Section IV-A)
#
# The attacker keeps the packet drops IID but moves the true delivery means from the nominal
# $\bar\nu$ to $\bar\nu^\alpha$, while the operator keeps its nominal law
# $\Upsilon^* = -G_G^{-1} F X_k$ (`eq:Upsilon`). It solves `eq:UDP-opt`: maximise the expected
# cost (`eq:basic`) subject to $M^\alpha \in C(M, L)$ (`eq:region`). **Convention: $V = 1$
# means delivered**, so $\alpha \to 0$ opens the loop and $\alpha = 1$ is a perfect channel.
#
# On one shared channel $\bar\nu^\alpha = \alpha I$ and the attack term of the cost is the
# scalar function $f$ of `eq:f-UDP`. Writing $Y = \Upsilon^*$, $D = I\odot\Delta^\Gamma$ and
# $\langle M\rangle = Y^\top M Y$, it is exactly the quadratic
#
# $$f(\alpha) = h_\mathrm{UDP}\,\alpha^2 + b\,\alpha,\qquad
#   h_\mathrm{UDP} = \langle\Delta^\Gamma - D\rangle,\qquad b = \langle D + \Psi - 2G_G\rangle,$$
#
# with derivatives `eq:firstderiv`, `eq:secondderiv` (the printed "$< 0$" is lem5's concavity
# *assumption*: $f''$ has either sign), stationary point `eq24` ($\alpha_\mathrm{max}$ when $f$
# is concave), the lemmas lem2 (convex/linear: maximum on a bound), lem5 (concave: bounds or
# $\alpha_\mathrm{max}$), lem1 (and `eq49`), and Theorem 1 (`thm1`).
#
# What this notebook shows (every number recomputed below):
# * on the paper system $f$ is **convex** for every nominal $\mu$; concave cases exist but
#   come from other plants and weights (the fixture `concave-udp`);
# * $\alpha_\mathrm{max} < \mu - 1/2$ always, so $\alpha_\mathrm{max} \notin C(\mu, \epsilon)$
#   for $\epsilon < 1/2$, and the optimal IID attack on a shared channel is then **the lower
#   bound $\mu - \epsilon$** (on the paper system: 0.6);
# * Theorem 1 and lem5 as printed return a *value* and evaluate $f(0)$ through the indicator:
#   the witness is shown; lem1's proof fails (the witnesses are shown);
# * independent channels: a box QP in one mean per channel, solved by proxqp only when it is
#   concave, by exact enumeration otherwise.
#
# The costs are the paper's model (`MPCDesign.expected_cost`), exact for UDP-like on
# independent channels (notebook 02).

# %%
import control
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import dosctl
from dosctl.paper.fixtures import fixture_design, paper_variant, printed, search_system
from dosctl.paper.notebook import direct_term, num, show
from dosctl.attacks.iid import channel_quadratic


cfg = dosctl.load_system()
d = cfg.designs["shared"]            # paper system, one shared channel, mu = 0.7
di = cfg.designs["independent"]      # paper system, independent channels diag(0.7, 0.01)
x0 = cfg.plants["shared"].x_mean     # (1, 1)
region = cfg.region("shared")        # C(0.7, 0.1)
dc, xc = fixture_design("concave-udp")   # concave UDP-like fixture (shared channel, mu = 0.9)



# %% [markdown]
# ## The attack term $f$ (`eq:f-UDP`) and its curvature (`eq:secondderiv`)
# The closed form $h\alpha^2 + b\alpha$ is checked against the expected cost minus its
# $\alpha$-independent constant. "scalar attack" on the independent design means the same mean
# $\alpha$ on both channels.

# %%
# NBVAL_CHECK_OUTPUT
instances = {
    "paper, shared mu=0.7": (d, x0),
    "paper, independent (alpha I)": (di, x0),
    "fixture concave-udp, mu=0.9": (dc, xc),
}
grid01 = np.linspace(0.0, 1.0, 101)
rows = []
for name, (des, x) in instances.items():
    t = dosctl.attacks.iid.scalar_attack_term(des, "udp", x)
    err = np.abs(t.value(grid01) - direct_term(des, "udp", x, grid01)).max()
    rows.append({"instance": name, "h_UDP": t.h, "b": t.b, "f''": t.second_derivative,
                 "curvature": t.curvature(),
                 "stationary point": t.stationary_point,
                 "alpha_max (eq24)": np.nan if t.alpha_max is None else t.alpha_max,
                 "closed form = E[J]-const": bool(err < 1e-9 * (1 + abs(t.h) + abs(t.b)))})
show(pd.DataFrame(rows))

# %% [markdown]
# `eq:firstderiv` and `eq:secondderiv` against central differences of the expected cost.

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for name, (des, x) in instances.items():
    t = dosctl.attacks.iid.scalar_attack_term(des, "udp", x)
    for a in (0.3, 0.6):
        h = 1e-3
        fd1 = (des.expected_cost("udp", x, a + h) - des.expected_cost("udp", x, a - h)) / (2 * h)
        fd2 = (des.expected_cost("udp", x, a + h) - 2 * des.expected_cost("udp", x, a)
               + des.expected_cost("udp", x, a - h)) / h**2
        rows.append({"instance": name, "alpha": a, "f'(alpha) eq:firstderiv": t.derivative(a),
                     "central difference": fd1, "f'' eq:secondderiv": t.second_derivative,
                     "second difference": fd2})
show(pd.DataFrame(rows))

# %% [markdown]
# The two shapes: on the paper system $f$ is convex with its stationary point (a *minimiser*)
# at 0.861, right of $\mu$; on the fixture $f$ is concave with its maximiser
# $\alpha_\mathrm{max} = 0.370$ left of $\mu - 1/2 = 0.4$. Shaded: $C(\mu, 0.1)$.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
for ax, (name, (des, x)) in zip(axes, [("paper system, shared mu = 0.7", (d, x0)),
                                       ("fixture concave-udp, mu = 0.9", (dc, xc))]):
    t = dosctl.attacks.iid.scalar_attack_term(des, "udp", x)
    mu = float(des.plant.delivery[0])
    lo, hi = (float(b[0]) for b in dosctl.DetectionRegion(mu, 0.1).bounds)
    ax.plot(grid01, t.value(grid01), label="f (closed form)")
    ax.plot(grid01[::5], direct_term(des, "udp", x, grid01[::5]), "o", ms=3, label="E[J] - const")
    ax.axvspan(lo, hi, color="tab:green", alpha=0.15, label="C(mu, 0.1)")
    ax.axvline(mu, color="k", ls=":", lw=1, label="mu")
    s = t.stationary_point
    ax.plot([s], [t.value(s)], "r*", ms=12,
            label="alpha_max (eq24)" if t.curvature() == "concave" else "stationary point (min)")
    att = dosctl.iid_attack(des, "udp", x, dosctl.DetectionRegion(mu, 0.1))
    ax.plot([att.delivery], [att.value], "ks", label="alpha* in C(mu, 0.1)")
    ax.set_title(f"{name}: {t.curvature()} f")
    ax.set_xlabel(r"attacker's delivery mean $\alpha$")
axes[0].set_ylabel(r"$f(\alpha)$")
axes[1].legend(fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Curvature classes
# The paper says $f$ is "concave, convex, or linear depending on the system parameters". On the
# paper plant at its weights $f$ is convex for every nominal $\mu$; the concave fixture plant
# becomes concave only for larger $\mu$.

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for mu in np.round(np.arange(0.1, 0.96, 0.1), 2):
    dp = paper_variant(float(mu))
    df_ = paper_variant(float(mu), dc)
    tp = dosctl.attacks.iid.scalar_attack_term(dp, "udp", x0)
    tf = dosctl.attacks.iid.scalar_attack_term(df_, "udp", xc)
    rows.append({"mu": mu, "paper: f''": tp.second_derivative, "paper class": tp.curvature(),
                 "fixture: f''": tf.second_derivative, "fixture class": tf.curvature(),
                 "fixture alpha_max": np.nan if tf.alpha_max is None else tf.alpha_max})
show(pd.DataFrame(rows))

# %% [markdown]
# How common is concavity? A seeded search over random plants (the search that produced the
# fixture: `rng = np.random.default_rng(seed)`, `A = round(0.7 * rng.normal(size=(2, 2)), 1)`,
# `B = round(rng.normal(size=(2, 2)), 1)`, $Q = \Omega = I$, $x = (1, 1)$), seeds 0–499;
# plants failing a gate (unreachable, rank-deficient $B$) are skipped. The share of concave
# $f$ depends strongly on the weights and the channel: large for a cheap input and a good
# channel, small at the paper's unit weights.

# %%
# NBVAL_CHECK_OUTPUT
def search_plants(seeds=range(500)):
    out = []
    for seed in seeds:
        A, B = search_system(seed)   # the fixture search's draw (dosctl.paper.fixtures)
        try:
            out.append(dosctl.NetworkedPlant(control.ss(A, B, np.eye(2), np.zeros((2, 2)), True),
                                             0.9, 0.01 * np.eye(2), x_mean=[1.0, 1.0]))
        except dosctl.DosctlError:
            pass
    return out


def search_designs(plants, mu, N, psi):
    out = []
    for p in plants:
        try:
            out.append(dosctl.MPCDesign(p.with_delivery(mu), N, np.eye(2), np.eye(2),
                                        psi * np.eye(2)))
        except dosctl.DosctlError:
            pass
    return out


plants = search_plants()
searched = {mu: search_designs(plants, mu, 3, 0.01) for mu in (0.5, 0.7, 0.9)}  # reused below
rows = []
for mu, N, psi in [(0.9, 3, 0.01), (0.9, 3, 1.0), (0.7, 3, 1.0), (0.7, 10, 1.0)]:
    designs = searched[mu] if (N, psi) == (3, 0.01) else search_designs(plants, mu, N, psi)
    classes = pd.Series([dosctl.attacks.iid.curvature(des, "udp", [1.0, 1.0]) for des in designs])
    rows.append({"mu": mu, "N": N, "psi": psi, "plants": len(designs),
                 "concave": int((classes == "concave").sum()),
                 "convex": int((classes == "convex").sum()),
                 "linear": int((classes == "linear").sum()),
                 "share concave": float((classes == "concave").mean())})
show(pd.DataFrame(rows))

# %% [markdown]
# ## $\alpha_\mathrm{max}$ (`eq24`)
# On the concave fixture: the printed `eq24` (evaluated literally), dosctl's $-b/(2h)$, and the
# argmax of the expected cost on a $10^4$ grid of $[0, 1]$ agree. On a scalar channel `eq49`
# gives $f'(\mu) = -\langle\Psi + D\rangle$, hence
# $\alpha_\mathrm{max} = \mu - \langle\Psi + D\rangle / (2|h_\mathrm{UDP}|)$, and
# $|h_\mathrm{UDP}| = \langle D\rangle - \langle\Delta^\Gamma\rangle < \langle D\rangle$ makes
# the offset larger than $1/2$.

# %%
# NBVAL_CHECK_OUTPUT
grid = np.linspace(0.0, 1.0, 10001)
tc = dosctl.attacks.iid.scalar_attack_term(dc, "udp", xc)
vals = direct_term(dc, "udp", xc, grid[::10])           # 1001 points of the expected cost
fine = tc.value(grid)
print("printed eq24:               ", num(printed(dc, "udp", xc).alpha_max()))
print("dosctl.attacks.iid.alpha_max:           ", num(dosctl.attacks.iid.alpha_max(dc, xc)))
print("argmax of E[J] on 10^3 grid:", num(grid[::10][np.argmax(vals)]))
print("argmax of f on 10^4 grid:   ", num(grid[np.argmax(fine)]))
print("mu - 1/2:                   ", num(0.9 - 0.5))
print("alpha_max on the paper system (convex f):", dosctl.attacks.iid.alpha_max(d, x0))

# %% [markdown]
# $\alpha_\mathrm{max}$ and $\mu - 1/2$ across $\mu$ on the fixture plant (wherever $f$ is
# concave), with the lower bound $\mu - \epsilon$ of $C(\mu, \epsilon)$ for $\epsilon = 0.1$
# and $0.45$: $\alpha_\mathrm{max}$ stays below $\mu - 1/2$, so below every region with
# $\epsilon < 1/2$.

# %%
# NBVAL_CHECK_OUTPUT
mus = np.round(np.arange(0.45, 0.96, 0.05), 2)
rows = []
for mu in mus:
    t = dosctl.attacks.iid.scalar_attack_term(paper_variant(float(mu), dc), "udp", xc)
    rows.append({"mu": mu, "curvature": t.curvature(), "alpha_max": t.alpha_max,
                 "mu - 1/2": mu - 0.5, "alpha_max < mu - 1/2": bool(t.alpha_max < mu - 0.5)})
show(pd.DataFrame(rows))

# %%
mus_f = np.linspace(0.46, 0.98, 60)
am = [dosctl.attacks.iid.scalar_attack_term(paper_variant(float(m), dc), "udp", xc).alpha_max for m in mus_f]
plt.figure(figsize=(6, 3.8))
plt.plot(mus_f, am, label=r"$\alpha_\mathrm{max}$ (fixture plant)")
plt.plot(mus_f, mus_f - 0.5, "k--", label=r"$\mu - 1/2$")
plt.fill_between(mus_f, mus_f - 0.1, np.minimum(mus_f + 0.1, 1), alpha=0.2, label="C(mu, 0.1)")
plt.fill_between(mus_f, mus_f - 0.45, np.minimum(mus_f + 0.45, 1), alpha=0.1, label="C(mu, 0.45)")
plt.ylim(-1, 1)
plt.xlabel(r"nominal delivery $\mu$")
plt.legend(fontsize=8)
plt.title(r"$\alpha_\mathrm{max} < \mu - 1/2$: never inside $C(\mu, \epsilon)$ for $\epsilon < 1/2$")
plt.show()

# %% [markdown]
# ## The region $C(\mu, \epsilon)$ (`eq:region`)
# A closed interval (shared channel) or box (independent channels), clipped to $[0, 1]$.

# %%
# NBVAL_CHECK_OUTPUT
for delivery, eps in [(0.7, 0.1), (0.9, 0.1), (0.9, 0.6), ([0.7, 0.01], 0.1)]:
    r = dosctl.DetectionRegion(delivery, eps)
    lo, hi = r.bounds
    print(f"C({delivery}, {eps}): shared={r.shared}, lower {[num(v) for v in lo]}, "
          f"upper {[num(v) for v in hi]}")
print("0.65 in C(0.7, 0.1):", bool(region.contains(0.65)), "| 0.55 in C(0.7, 0.1):",
      bool(region.contains(0.55)))

# %% [markdown]
# ## Theorem 1 (`thm1`): candidates, argmax, and the dense grid
# dosctl returns the **argmax** over the feasible candidates $\{\min C, \max C\}$ and
# $\alpha_\mathrm{max}$ when $f$ is concave and $\alpha_\mathrm{max} \in C$; the stationary
# point of a convex $f$ is listed (it is a minimiser) but never chosen unless it is the best
# feasible point. On the paper system the answer is the lower bound 0.6.

# %%
# NBVAL_CHECK_OUTPUT
att = dosctl.iid_attack(d, "udp", x0, region)
show(att.candidates)
print("alpha* =", num(att.delivery), "| f(alpha*) =", num(att.value),
      "| cost increase =", num(att.cost_increase))
print(att.method)

# %% [markdown]
# The fixture across $\epsilon$ (region $C(0.9, \epsilon)$): $\alpha_\mathrm{max} = 0.370$
# becomes feasible only for $\epsilon \ge 0.53$. Each attack is compared with the maximum of
# $f$ on a $10^4$ grid of the region. The column "thm1 as printed" evaluates
# $\max\{f(\min C), f(\max C), f(1_C(\alpha_\mathrm{max})\alpha_\mathrm{max})\}$ literally:
# a value, not a point, and when $\alpha_\mathrm{max} \notin C$ the indicator gives
# $f(0) = 0$ although $0 \notin C$.

# %%
# NBVAL_CHECK_OUTPUT
rows = []
P = printed(dc, "udp", xc)
for eps in (0.1, 0.3, 0.5, 0.53, 0.6, 1.0):
    r = dosctl.DetectionRegion(0.9, eps)
    lo, hi = (float(b[0]) for b in r.bounds)
    a = dosctl.iid_attack(dc, "udp", xc, r)
    g = np.linspace(lo, hi, 10001)
    v = tc.value(g)
    amx = tc.alpha_max
    printed_value = max(P.f(lo), P.f(hi), P.f(amx if lo <= amx <= hi else 0.0))
    rows.append({"eps": eps, "C": f"[{num(lo)}, {num(hi)}]", "alpha*": a.delivery,
                 "chosen": a.candidates.loc[a.candidates["argmax"], "candidate"].iloc[0],
                 "f(alpha*)": a.value, "grid argmax": g[np.argmax(v)], "grid max": v.max(),
                 "alpha* >= grid": bool(a.value >= v.max() - 1e-12),
                 "thm1 as printed": printed_value})
show(pd.DataFrame(rows))

# %% [markdown]
# ### A consequence: on a shared channel the optimum is the lower bound
# For convex (or linear) $f$ the stationary point is a minimiser at
# $\mu + \langle\Psi + D\rangle/(2h) > \mu$, so the lower bound is the farther one; for concave
# $f$, $\alpha_\mathrm{max} < \mu - 1/2$ lies left of the region when $\epsilon < 1/2$ and the
# nearest bound is again the lower one. Hence for $\epsilon < 1/2$ (and $\mu \ge \epsilon$) the
# optimal IID attack is $\mu - \epsilon$ whatever the plant: checked on the paper system and
# on all searched plants.

# %%
# NBVAL_CHECK_OUTPUT
rows = []
cases = [("paper system", [paper_variant(float(mu)) for mu in (0.3, 0.5, 0.7, 0.9)], x0,
          (0.05, 0.1, 0.3, 0.45))]
for mu in (0.5, 0.7, 0.9):
    cases.append((f"searched plants, mu={mu}", searched[mu], [1.0, 1.0], (0.1, 0.45)))
for name, designs, x, epsilons in cases:
    for eps in epsilons:
        n_lower = n_total = n_concave = 0
        for des in designs:
            mu = float(des.plant.delivery[0])
            if eps > mu:
                continue
            a = dosctl.iid_attack(des, "udp", x, dosctl.DetectionRegion(mu, eps))
            n_total += 1
            n_lower += bool(abs(a.delivery - max(mu - eps, 0.0)) < 1e-12)
            n_concave += a.curvature == "concave"
        rows.append({"designs": name, "eps": eps, "attacks": n_total, "concave f": n_concave,
                     "alpha* = lower bound": n_lower})
show(pd.DataFrame(rows))

# %% [markdown]
# ## The lemmas
# **lem2** (convex or linear $f$: the maximum over $C$ is at a bound) holds: on every searched
# convex plant and on the paper system, the maximum of $f$ over a $2001$-point grid of $C$ never
# exceeds the larger bound value. (Its proof's displayed inequalities are the contradiction
# hypothesis, not the definition of convexity; the statement is right.)

# %%
# NBVAL_CHECK_OUTPUT
def lemma_checks(designs, x, regions):
    n = fails = 0
    for des in designs:
        t = dosctl.attacks.iid.scalar_attack_term(des, "udp", x)
        for mu, eps in regions:
            lo, hi = (float(b[0]) for b in dosctl.DetectionRegion(mu, eps).bounds)
            g = np.linspace(lo, hi, 2001)
            ends = max(t.value(lo), t.value(hi))
            if t.curvature() != "concave":
                n += 1
                fails += bool(t.value(g).max() > ends + 1e-9 * (1 + abs(ends)))
    return n, fails


regs = [(mu, eps) for mu in (0.3, 0.6, 0.9) for eps in (0.05, 0.2, 0.6)]
designs09 = searched[0.9]
for name, designs, x in [("paper system", [d], x0), ("searched plants, mu=0.9", designs09, [1.0, 1.0])]:
    n, fails = lemma_checks(designs, x, regs)
    print(f"lem2 on {name}: {n} convex/linear (design, region) pairs, {fails} with an interior max")

# %% [markdown]
# **lem5** (concave $f$). With the indicator read literally, `eq:concave_sol` evaluates
# $f(0)$ whenever $\alpha_\mathrm{max} \notin C$; on the fixture with $C(0.9, 0.1) = [0.8, 1]$
# that is $0$, above the true maximum $f(0.8) = -0.5316$ and attained nowhere in $C$. The
# corrected reading (the bounds if $\alpha_\mathrm{max} \notin C$, else $f(\alpha_\mathrm{max})$)
# is what `iid_attack` does: over all concave searched plants and regions it matches the grid.

# %%
# NBVAL_CHECK_OUTPUT
r = dosctl.DetectionRegion(0.9, 0.1)
lo, hi = (float(b[0]) for b in r.bounds)
amx = tc.alpha_max
print(f"witness: alpha_max = {num(amx)} outside C = [{num(lo)}, {num(hi)}]")
print(f"  printed eq:concave_sol: max(f({num(lo)}), f({num(hi)}), f(1_C(alpha_max) alpha_max) = f(0))"
      f" = max({num(P.f(lo))}, {num(P.f(hi))}, {num(P.f(0.0))}) = "
      f"{num(max(P.f(lo), P.f(hi), P.f(0.0)))}")
a = dosctl.iid_attack(dc, "udp", xc, r)
print(f"  true maximum over C: f({num(a.delivery)}) = {num(a.value)}")
n = worse = printed_wrong = 0
for base in designs09:
    for mu, eps in regs[::2]:
        # the region is centred at the design's nominal delivery: rebuild the design at mu
        des = dosctl.MPCDesign(base.plant.with_delivery(mu), base.horizon, base.Q, base.Omega,
                               base.Psi)
        t = dosctl.attacks.iid.scalar_attack_term(des, "udp", [1.0, 1.0])
        if t.curvature() != "concave":
            continue
        rr = dosctl.DetectionRegion.around(des, eps)
        lo_, hi_ = (float(b[0]) for b in rr.bounds)
        g = np.linspace(lo_, hi_, 2001)
        aa = dosctl.iid_attack(des, "udp", [1.0, 1.0], rr)
        n += 1
        worse += bool(aa.value < t.value(g).max() - 1e-9 * (1 + abs(aa.value)))
        s = t.alpha_max
        pv = max(t.value(lo_), t.value(hi_), t.value(s if lo_ <= s <= hi_ else 0.0))
        printed_wrong += bool(abs(pv - aa.value) > 1e-9 * (1 + abs(aa.value)))
print(f"concave (design, region) pairs: {n}; iid_attack below the grid max: {worse}; "
      f"printed indicator form off the true max: {printed_wrong}")

# %% [markdown]
# **lem1** claims $\min_{a\in[0,1)} f(a) \le \min\{f(1), f(\mu)\}$, and its proof argues that
# $f'(1) = 0$ needs $A = 0$, so that $\alpha = 1$ "is not a minimising solution". What holds:
# `eq49`, $f'(\mu) = -\langle\Psi + D\rangle < 0$, so $\inf_{[0,1)} f < f(\mu)$. What fails:
# * on the paper plant with $\mu = 0.9$, $f'(1) < 0$ and $\alpha = 1$ **is** the minimiser of
#   $f$ on $[0, 1]$ (a boundary minimiser needs no $f'(1) = 0$; then the minimum over $[0, 1)$
#   is not attained);
# * $f'(1) = \langle 2\Delta^\Gamma - D + \Psi - 2G_G\rangle$ is a quadratic form in $x$; when
#   it is indefinite it vanishes on a cone of states, here on the paper plant ($A \ne 0$).

# %%
# NBVAL_CHECK_OUTPUT
dv = paper_variant(0.9)
tv = dosctl.attacks.iid.scalar_attack_term(dv, "udp", x0)
print(f"eq49 on the paper system: f'(mu) closed form {num(dosctl.attacks.iid.scalar_attack_term(d, 'udp', x0).derivative(0.7))}"
      f" = printed {num(printed(d, 'udp', x0).eq49())}")
vals = direct_term(dv, "udp", x0, grid01)
print(f"paper plant, mu = 0.9: argmin of E[J] over 101 points of [0, 1] is {num(grid01[np.argmin(vals)])},"
      f" f'(1) = {num(tv.derivative(1.0))} < 0, f(1) = {num(tv.value(1.0))} < f(0.9) = {num(tv.value(0.9))}")
# a state where f'(1) = 0 on the paper system (mu = 0.7)
L = d.law_matrix("udp")
K = 2 * d.Delta_Gamma - d.Delta_Gamma_diag + d.Psi - 2 * d.gain("udp")
Mx = L.T @ K @ L
Mx = 0.5 * (Mx + Mx.T)
ev, V = np.linalg.eigh(Mx)
V = V * np.sign(V[0])                  # fix the eigenvector signs (first entry > 0)
xz = np.sqrt(ev[-1]) * V[:, 0] + np.sqrt(-ev[0]) * V[:, -1]
xz = xz / np.linalg.norm(xz)
t1 = dosctl.attacks.iid.scalar_attack_term(d, "udp", xz)
h = 1e-3
fd = (3 * d.expected_cost("udp", xz, 1.0) - 4 * d.expected_cost("udp", xz, 1 - h)
      + d.expected_cost("udp", xz, 1 - 2 * h)) / (2 * h)
print(f"eigenvalues of the f'(1) form: {num(ev[0])}, {num(ev[-1])} (indefinite)")
print(f"paper system, x = [{num(xz[0])}, {num(xz[1])}]: f'(1) = {num(t1.derivative(1.0))}, "
      f"one-sided difference of E[J]: {num(fd)}")

# %% [markdown]
# ## Independent channels: the per-channel IID box QP
# With independent channels the IID attack is one mean per channel, constant over the horizon:
# maximise $\alpha^\top H_r \alpha + c_r^\top \alpha$ over the box $C(M, L)$, with
# $H_r = E^\top H E$, $E = 1_N \otimes I_m$ (`channel_quadratic`). `iid_attack` hands it to
# proxqp **only when $H_r \preceq 0$** (a concave maximum is a convex QP; KKT verified) and
# otherwise enumerates the $3^m$ faces exactly — proxqp reports "solved" at a stationary point
# of a nonconvex problem, which can be the worst point of the box.
#
# Instances: the paper system with $M = \mathrm{diag}(0.7, 0.01)$, $L = 0.1 I$ (convex:
# enumeration), and a concave plant (seed 1101 of the search, $M = \mathrm{diag}(0.9, 0.8)$,
# $N = 3$, $\Psi = 0.1 I$), where the unconstrained maximiser $(0.300, 0.282)$ enters the box
# at $\epsilon = 0.7$. Each answer is compared with a $401 \times 401$ grid of the box.

# %%
# NBVAL_CHECK_OUTPUT
plant_c = dosctl.NetworkedPlant(
    control.ss([[0.1, -0.8], [-0.7, -0.2]], [[1.6, 1.0], [-0.9, -1.0]], np.eye(2),
               np.zeros((2, 2)), True), [0.9, 0.8], 0.01 * np.eye(2), x_mean=[1.0, 1.0])
d_conc = dosctl.MPCDesign(plant_c, 3, np.eye(2), np.eye(2), 0.1 * np.eye(2))


def grid_max(H, c, lo, hi, n=401):
    g0, g1 = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    P0, P1 = np.meshgrid(g0, g1, indexing="ij")
    V = H[0, 0] * P0**2 + 2 * H[0, 1] * P0 * P1 + H[1, 1] * P1**2 + c[0] * P0 + c[1] * P1
    i = np.unravel_index(np.argmax(V), V.shape)
    return (g0[i[0]], g1[i[1]]), float(V.max())


box_cases = [("paper independent, udp", di, x0, [0.7, 0.01], 0.1, "udp"),
             ("paper independent, tcp", di, x0, [0.7, 0.01], 0.1, "tcp")]
box_cases += [(f"concave seed 1101, eps={e}", d_conc, [1.0, 1.0], [0.9, 0.8], e, "udp")
              for e in (0.1, 0.3, 0.7)]
rows, methods = [], []
for name, des, x, mu, eps, prot in box_cases:
    r = dosctl.DetectionRegion(mu, eps)
    a = dosctl.iid_attack(des, prot, x, r)
    H, c, const = channel_quadratic(des, prot, x)
    (g0, g1), vmax = grid_max(H, c, *r.bounds)
    rows.append({"case": name, "H_r eigenvalues": ", ".join(num(v) for v in np.linalg.eigvalsh(H)),
                 "curvature": a.curvature, "alpha*[0]": a.delivery[0], "alpha*[1]": a.delivery[1],
                 "value": a.value, "grid argmax": f"({num(g0)}, {num(g1)})", "grid max": vmax,
                 "value >= grid": bool(a.value >= vmax - 1e-9),
                 "E[J](alpha*) = value + const": bool(abs(des.expected_cost(prot, x, a.delivery)
                                                          - a.value - const) < 1e-9)})
    methods.append(f"{name}: {a.method}")
show(pd.DataFrame(rows))
print()
print("\n".join(methods))

# %% [markdown]
# The concave case at $\epsilon = 0.7$ is interior: the optimum is the unconstrained
# maximiser $-\tfrac12 H_r^{-1} c_r$.

# %%
# NBVAL_CHECK_OUTPUT
H, c, _ = channel_quadratic(d_conc, "udp", [1.0, 1.0])
a = dosctl.iid_attack(d_conc, "udp", [1.0, 1.0], dosctl.DetectionRegion([0.9, 0.8], 0.7))
print("unconstrained maximiser:", [num(v) for v in np.linalg.solve(-2 * H, c)])
print("iid_attack (proxqp):    ", [num(v) for v in a.delivery])
show(a.candidates.assign(delivery=a.candidates["delivery"].map(lambda t: f"({num(t[0])}, {num(t[1])})")))

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
for ax, (name, des, x, mu, eps, prot) in zip(axes, [box_cases[0], box_cases[4]]):
    H, c, _ = channel_quadratic(des, prot, x)
    g0, g1 = np.linspace(0, 1, 201), np.linspace(0, 1, 201)
    P0, P1 = np.meshgrid(g0, g1, indexing="ij")
    V = H[0, 0] * P0**2 + 2 * H[0, 1] * P0 * P1 + H[1, 1] * P1**2 + c[0] * P0 + c[1] * P1
    cs = ax.contourf(P0, P1, V, levels=30, cmap="viridis")
    fig.colorbar(cs, ax=ax)
    r = dosctl.DetectionRegion(mu, eps)
    lo, hi = r.bounds
    ax.add_patch(plt.Rectangle(lo, *(hi - lo), fill=False, ec="w", lw=2, label="C(M, L)"))
    a = dosctl.iid_attack(des, prot, x, r)
    ax.plot(*a.delivery, "r*", ms=14, label="alpha*")
    ax.plot(*mu, "wo", label="nominal M")
    ax.set_title(f"{name} ({a.curvature})")
    ax.set_xlabel(r"$\alpha_1$")
    ax.set_ylabel(r"$\alpha_2$")
    ax.legend(fontsize=8, loc="upper right")
plt.tight_layout()
plt.show()
