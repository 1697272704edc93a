# %% [markdown]
# # 07 — Non-stationary attacks (Section VI)
#
# An IID attacker holds one delivery mean per channel for the whole horizon. Section VI lets the
# mean change from step to step: the attacker picks $\bar\nu^\alpha = \mathrm{diag}(a)$ with
# $a \in \mathbb{R}^{Nm}$, time-major (`a[k*m + i]` is input $i$ at step $k$), and every step's
# means must lie in the safe region $\mathcal{C}(M, L)$ of `eq:region`. Because the operator's
# law $\Upsilon^* = -G^{-1}F X_k$ (`eq:Upsilon`) is fixed at the nominal means, the paper's
# expected cost is a quadratic in $a$:
#
# $$J_A(a) = a^\top H a + c^\top a + \text{const},$$
#
# with, writing $U = \Upsilon^*\Upsilon^{*\top}$ (for a given state; its expectation otherwise),
#
# * UDP-like (`eq11`, `eq:basic`): $H = (\Delta^\Gamma - I\odot\Delta^\Gamma)\circ U$,
# * TCP-like (`eq:31`, the paper's model): $H = \Delta^\Gamma \circ U$.
#
# `design.attack_quadratic(protocol, x)` returns `H, c, const`; `dosctl.nonstationary_attack`
# maximises it over the box with a certificate. Remember: $V = 1$ means **delivered**, so a
# smaller mean is a stronger packet-drop attack.

# %%
import itertools

import control
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import qpsolvers

import dosctl
from dosctl.paper.notebook import show

cfg = dosctl.load_system()
x0 = cfg.plants["independent"].x_mean
configs = [(ch, p) for ch in cfg.channels for p in ("udp", "tcp")]

# %% [markdown]
# ## The quadratic is the expected cost
# `attack_quadratic` reproduces `design.expected_cost` for any schedule. We check it on random
# schedules inside the region for the four configurations of the paper system at
# $X_0 = (1, 1)$.

# %%
# NBVAL_CHECK_OUTPUT
rng = np.random.default_rng(0)
rows = []
for ch, p in configs:
    design, region = cfg.designs[ch], cfg.region(ch)
    N, m = design.horizon, design.plant.m
    lo, hi = (np.broadcast_to(b, (m,)) for b in region.bounds)
    q = design.attack_quadratic(p, x0)
    err = 0.0
    for _ in range(5):
        if design.plant.shared_channel:
            sched = np.repeat(rng.uniform(lo[0], hi[0], size=(N, 1)), m, axis=1)
        else:
            sched = rng.uniform(lo, hi, size=(N, m))
        err = max(err, abs(q.value(sched.ravel()) - design.expected_cost(p, x0, attack=sched)))
    rows.append({"channel": ch, "protocol": p, "Nm": N * m, "const": q.const,
                 "max |quadratic - expected_cost| < 1e-10": err < 1e-10})
show(pd.DataFrame(rows))

# %% [markdown]
# ## Why the optimum is at a vertex for independent channels
# Along one coordinate $a_i$ the objective is $H_{ii} a_i^2 + (\text{linear in } a_i)$.
#
# * UDP-like: $H$ is built from $\Delta^\Gamma - I\odot\Delta^\Gamma$, whose **diagonal is
#   zero**, so the objective is *linear* in each $a_i$ separately (multilinear overall);
# * TCP-like: $H = \Delta^\Gamma\circ U$ is a Hadamard product of two PSD matrices, hence
#   **PSD** (Schur product theorem): the objective is convex.
#
# Either way each coordinate can be pushed to one of its bounds without lowering the value, so a
# maximiser exists at a vertex of the box: a binary quadratic program with $2^{Nm}$ vertices
# ($2^{20}$ here). Maximising a convex function is still hard: the problem is NP-hard in general.

# %%
# NBVAL_CHECK_OUTPUT
design = cfg.designs["independent"]
rows = []
for p in ("udp", "tcp"):
    H = design.attack_quadratic(p, x0).H
    scale = np.abs(H).max()
    ev = np.linalg.eigvalsh(H)
    rows.append({"protocol": p, "max |H_ii|": float(np.abs(np.diag(H)).max()),
                 "min H_ii >= 0": bool(np.diag(H).min() >= 0),
                 "H PSD (min eig >= -1e-12 max|H|)": bool(ev.min() >= -1e-12 * scale),
                 "H indefinite (min eig < 0)": bool(ev.min() < -1e-6 * scale)})
show(pd.DataFrame(rows))

# %% [markdown]
# The certified optimum on the paper system (independent channels) indeed sits on vertices:
# every mean is at a bound of the region $[0.6, 0.8] \times [0, 0.11]$.

# %%
# NBVAL_CHECK_OUTPUT
region = cfg.region("independent")
lo, hi = region.bounds
for p in ("udp", "tcp"):
    att = dosctl.nonstationary_attack(design, p, x0, region)
    at_bound = np.isclose(att.delivery, lo) | np.isclose(att.delivery, hi)
    print(f"{p}: every entry at a bound: {bool(at_bound.all())}; certified: {att.certified}")

# %% [markdown]
# One-dimensional slices make the argument visible: moving one mean with the others at the
# optimum, the UDP-like objective is a straight line and the TCP-like one an upward parabola.

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
for ax, p in zip(axes, ("udp", "tcp"), strict=True):
    q = design.attack_quadratic(p, x0)
    att = dosctl.nonstationary_attack(design, p, x0, region)
    a_opt = att.delivery.ravel()
    for idx in (0, 2, 1):
        ts = np.linspace(lo[idx % 2], hi[idx % 2], 50)
        vals = []
        for t in ts:
            a = a_opt.copy()
            a[idx] = t
            vals.append(q.value(a))
        ax.plot(ts, np.array(vals) - q.value(a_opt),
                label=f"a[{idx}] (step {idx // 2}, input {idx % 2})")
    ax.set_title(f"{p.upper()}-like: slices through the optimum")
    ax.set_xlabel("delivery mean of one coordinate")
    ax.set_ylabel("J_A - J_A(optimum)")
    ax.legend(fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## A shared channel breaks the vertex property
# With one channel, one Bernoulli draw per step gates both inputs: the schedule has one variable
# per step, $a = t \otimes 1_m$, i.e. $a = E t$ with $E = I_N\otimes 1_m$. The objective in $t$
# has quadratic term $E^\top H E$, whose diagonal entry for step $k$ is the **sum of the block's
# entries** $\sum_{i,j} H_{(k,i),(k,j)}$. For UDP-like the block's diagonal is zero but its
# off-diagonal entries (input cross terms) can be negative, so $(E^\top H E)_{kk} < 0$ is
# possible: the objective is concave along $t_k$ and the maximum can be strictly inside the
# interval. The problem becomes a general nonconvex box QP (dosctl branches spatially on such
# coordinates, with an alphaBB bound).
#
# On the paper system the diagonal happens to be nonnegative; on random plants (generated inline
# like the test helpers: random reachable $(A, B)$, SPD $Q$, $\Omega$, diagonal $\Psi$, $N = 3$,
# seeded) it is often negative.

# %%
def random_design(rng, n=2, m=2, N=3, shared=True):
    """A random reachable plant with rank B = m and a random design (as in the tests)."""
    while True:
        A = rng.normal(size=(n, n)) * 0.7
        B = rng.normal(size=(n, m))
        if (np.linalg.matrix_rank(np.asarray(control.ctrb(A, B))) == n
                and np.linalg.matrix_rank(B) == m):
            break
    sys = control.ss(A, B, np.eye(n), np.zeros((n, m)), True)
    delivery = float(rng.uniform(0.2, 0.95)) if shared else rng.uniform(0.2, 0.95, size=m)
    W = rng.normal(size=(n, n)) * 0.2
    plant = dosctl.NetworkedPlant(sys, delivery, W @ W.T, x_mean=rng.normal(size=n))
    Cq, Co = rng.normal(size=(n, n)), rng.normal(size=(n, n))
    return dosctl.MPCDesign(plant, N, Cq @ Cq.T + 0.5 * np.eye(n), Co @ Co.T + 0.5 * np.eye(n),
                            np.diag(rng.uniform(0.2, 2.0, size=m)))


def shared_problem(design, protocol, x):
    """(H_t, c_t) of the one-variable-per-step problem on a shared channel."""
    q = design.attack_quadratic(protocol, x)
    E = np.kron(np.eye(design.horizon), np.ones((design.plant.m, 1)))
    return E.T @ q.H @ E, E.T @ q.c

# %%
# NBVAL_CHECK_OUTPUT
Ht_paper, _ = shared_problem(cfg.designs["shared"], "udp", x0)
print("paper system, shared channel, UDP-like: any negative diagonal entry of E'HE:",
      bool(np.any(np.diag(Ht_paper) < 0)))
rng = np.random.default_rng(7)
neg = sum(bool(np.any(np.diag(shared_problem(random_design(rng), "udp", rng.normal(size=2))[0])
                      < 0)) for _ in range(200))
print(f"random shared-channel designs (N = 3) with a negative diagonal entry: {neg} of 200")

# %% [markdown]
# Now a search (fixed seed) for an instance whose certified optimum has a coordinate **strictly
# inside** its interval, at least 0.05 from both bounds, and beats every vertex by more than 1%.
# The region is $[\mu - 0.5, \mu + 0.5]\cap[0, 1]$ (a wide region makes interior optima easier
# to see). We check the branch-and-bound value against the exhaustive reference
# `enumerate_box_qp`, which enumerates each spatial coordinate as lower bound, upper bound or
# free (stationary point of the free face).

# %%
# NBVAL_CHECK_OUTPUT
rng = np.random.default_rng(1)
for trial in range(500):
    d = random_design(rng)
    x = rng.normal(size=2)
    reg = dosctl.DetectionRegion(d.plant.channel_delivery, 0.5)
    att = dosctl.nonstationary_attack(d, "udp", x, reg)
    t_lo, t_hi = float(reg.bounds[0][0]), float(reg.bounds[1][0])
    Ht, ct = shared_problem(d, "udp", x)
    best_vertex = max(float(v @ Ht @ v + ct @ v)
                      for v in map(np.array, itertools.product((t_lo, t_hi), repeat=3)))
    margin = np.minimum(att.delivery[:, 0] - t_lo, t_hi - att.delivery[:, 0])
    if margin.max() > 0.05 and att.value - best_vertex > 0.01 * abs(best_vertex):
        break
ref = dosctl.boxqp.enumerate_box_qp(Ht, ct, np.full(3, t_lo), np.full(3, t_hi))
print("instance found at trial", trial)
print(f"interval for each step: [{t_lo:.4f}, {t_hi:.4f}]")
print("diagonal of E'HE:", np.array2string(np.diag(Ht), precision=4))
print("optimal schedule t (enumeration):", np.array2string(ref.x, precision=4))
print("optimal schedule t (branch-and-bound):", np.array2string(att.delivery[:, 0], precision=2))
print(f"value: branch-and-bound {att.value:.4f}, enumeration {ref.value:.4f}, "
      f"best vertex {best_vertex:.4f}")
print("certified:", att.certified, "| gap < 1e-6:", att.gap < 1e-6)
print(f"best IID (constant) value {att.iid_value:.4f}")
inner = int(np.argmax(np.minimum(ref.x - t_lo, t_hi - ref.x)))
print("interior coordinate: step", inner, "| its diagonal entry < 0:", bool(Ht[inner, inner] < 0))

# %% [markdown]
# The slice through the optimum along the interior coordinate is a concave parabola with its top
# inside the interval: no vertex can reach it.

# %%
ts = np.linspace(t_lo, t_hi, 200)
vals = []
for t in ts:
    z = ref.x.copy()
    z[inner] = t
    vals.append(z @ Ht @ z + ct @ z)
plt.figure(figsize=(5.5, 3.4))
plt.plot(ts, vals)
plt.axvline(ref.x[inner], ls="--", color="k", lw=0.8)
plt.xlabel(f"delivery mean at step {inner}")
plt.ylabel("attack term a'Ha + c'a")
plt.title("shared channel: interior optimum")
plt.tight_layout()
plt.show()

# %% [markdown]
# ## The proxqp trap
# A tempting shortcut is to hand the box QP to a QP solver. `qpsolvers` (`solve_qp`, or
# `solve_problem` to see the status) minimises
# $\tfrac12 x^\top P x + q^\top x$, so maximising $a^\top H a + c^\top a$ means $P = -2H$,
# $q = -c$. For a maximisation of a convex or indefinite quadratic, $P$ is not PSD: the problem
# is nonconvex and proxqp's guarantees are void. It still reports `found=True`, status
# `PROXQP_SOLVED`, at an interior stationary point. Three 2-variable problems on the box
# $[0, 1]^2$ (the TCP-like, UDP-like and shared-channel curvature patterns), with $c$ placed so
# that the stationary point is $(0.4, 0.5)$:

# %%
# NBVAL_CHECK_OUTPUT
problems = {
    "convex (PSD H, TCP-like)": np.array([[1.0, 0.2], [0.2, 0.5]]),
    "zero diagonal (UDP-like)": np.array([[0.0, 1.0], [1.0, 0.0]]),
    "negative diagonal (shared)": np.array([[-1.0, 1.5], [1.5, 0.3]]),
}
box_lo, box_hi = np.zeros(2), np.ones(2)
grid = np.linspace(0, 1, 201)
rows = []
for name, H in problems.items():
    c = -2.0 * H @ np.array([0.4, 0.5])
    sol = qpsolvers.solve_problem(qpsolvers.Problem(-2.0 * H, -c, lb=box_lo, ub=box_hi),
                                  solver="proxqp")
    xp = sol.x  # Solution.obj is None for proxqp: compute the objective ourselves
    cert = dosctl.boxqp.maximize_box_qp(H, c, box_lo, box_hi)
    enum = dosctl.boxqp.enumerate_box_qp(H, c, box_lo, box_hi)
    G1, G2 = np.meshgrid(grid, grid, indexing="ij")
    fgrid = H[0, 0] * G1**2 + 2 * H[0, 1] * G1 * G2 + H[1, 1] * G2**2 + c[0] * G1 + c[1] * G2
    rows.append({
        "problem": name,
        "proxqp found": sol.found,
        "proxqp status": str(sol.extras["info"].status).split(".")[-1],
        "proxqp x": np.array2string(xp, precision=4),
        "f(proxqp x)": float(xp @ H @ xp + c @ xp),
        "certified max": cert.value,
        "certified x": np.array2string(cert.x, precision=4),
        "enumeration": enum.value,
        "min of f on grid": float(fgrid.min()),
    })
show(pd.DataFrame(rows).T, index=True)
H = problems["convex (PSD H, TCP-like)"]
c = -2.0 * H @ np.array([0.4, 0.5])
x_qp = qpsolvers.solve_qp(-2.0 * H, -c, lb=box_lo, ub=box_hi, solver="proxqp")
print("qpsolvers.solve_qp (no status, just a point) returns", np.array2string(x_qp, precision=4),
      "with f =", f"{x_qp @ H @ x_qp + c @ x_qp:.4f}")

# %% [markdown]
# For the convex case proxqp returned the **global minimum** of $f$, the worst attack in the box,
# labelled SOLVED; for the other two a saddle point, below the certified maximum (at the vertex
# $(1, 1)$) in every case. The same happens on the real problem: the paper system's TCP-like attack
# (independent channels, 20 variables). The cell below prints only robust comparisons: the
# stationary point proxqp lands on is an artefact of its iterations.

# %%
# NBVAL_CHECK_OUTPUT
q = design.attack_quadratic("tcp", x0)
L, U = np.tile(lo, design.horizon), np.tile(hi, design.horizon)
sol = qpsolvers.solve_problem(qpsolvers.Problem(-2.0 * q.H, -q.c, lb=L, ub=U), solver="proxqp")
v_prox = float(sol.x @ q.H @ sol.x + q.c @ sol.x)
cert = dosctl.boxqp.maximize_box_qp(q.H, q.c, L, U)
enum = dosctl.boxqp.enumerate_box_qp(q.H, q.c, L, U)
print("proxqp found:", sol.found, "| status:", str(sol.extras["info"].status).split(".")[-1])
print(f"certified optimum {cert.value:.4f} = enumeration over 2^20 vertices {enum.value:.4f}:",
      abs(cert.value - enum.value) < 1e-8)
print("proxqp value below the certified optimum by more than 0.1:", v_prox < cert.value - 0.1)
print("certified upper bound >= every vertex:", cert.upper_bound >= enum.value)

# %%
print(f"proxqp value on this machine: {v_prox:.4f} (certified optimum {cert.value:.4f})")

# %% [markdown]
# Inside dosctl's branch-and-bound proxqp is only handed **concave** relaxations (the diagonal
# shift makes the quadratic part negative semidefinite, checked by eigenvalues), where its
# answer is a valid bound — and even then its objective is not trusted: a Frank-Wolfe bound is
# computed from whatever point it returns.
#
# ## The certificate
# Every result carries `value` (the best point found), `upper_bound` (a valid bound on the
# maximum over the box), `gap = upper_bound - value` and `certified` (gap within
# `tol * max(1, |value|)`, default `tol = 1e-6`). When a node or time limit stops the search,
# the best point and an *open* bound are returned with `certified=False` — never a claim of
# optimality. On a random 40-variable indefinite QP stopped after one node:

# %%
# NBVAL_CHECK_OUTPUT
rng = np.random.default_rng(3)
n = 40
Araw = rng.normal(size=(n, n))
H40, c40 = (Araw + Araw.T) / 2, rng.normal(size=n)
one = dosctl.boxqp.maximize_box_qp(H40, c40, np.zeros(n), np.ones(n), max_nodes=1)
print(f"stopped after 1 node: certified {one.certified}, gap > 1: {one.gap > 1}, "
      f"upper_bound >= value: {one.upper_bound >= one.value}")
rows = []
for ch, p in configs:
    att = dosctl.nonstationary_attack(cfg.designs[ch], p, x0, cfg.region(ch))
    rows.append({"channel": ch, "protocol": p, "method": att.method, "value": att.value,
                 "upper_bound": att.upper_bound, "gap < 1e-6": att.gap < 1e-6,
                 "certified": att.certified})
show(pd.DataFrame(rows))

# %% [markdown]
# ## The optimal schedule on the paper system
# At $X_0 = (1, 1)$ and at the direction $x = (0, 1)$. Dotted lines: the region bounds; the
# nominal means are 0.7 (and 0.01 for the second independent channel). On the shared channel the
# two inputs share one mean (the lines overlap). The switches late in the horizon are worth
# little: the predicted inputs $\Upsilon^*$ decay along the horizon, so the coefficients of the
# late means are small (see the gains in the table below).

# %%
fig, axes = plt.subplots(2, 4, figsize=(15, 5.5), sharex=True)
for row, (label, x) in enumerate((("X0 = (1, 1)", x0), ("x = (0, 1)", np.array([0.0, 1.0])))):
    for col, (ch, p) in enumerate(configs):
        ax = axes[row, col]
        d, reg = cfg.designs[ch], cfg.region(ch)
        att = dosctl.nonstationary_attack(d, p, x, reg)
        k = np.arange(d.horizon)
        for i in range(d.plant.m):
            ax.step(k, att.delivery[:, i], where="mid", lw=2, label=f"input {i + 1}")
        for b in np.unique(np.concatenate([np.atleast_1d(reg.bounds[0]),
                                           np.atleast_1d(reg.bounds[1])])):
            ax.axhline(b, ls=":", color="gray", lw=0.8)
        ax.set_ylim(-0.05, 0.9)
        ax.set_title(f"{ch}, {p.upper()}-like, {label}", fontsize=9)
        if row == 1:
            ax.set_xlabel("step in the horizon")
axes[0, 0].set_ylabel("delivery mean")
axes[1, 0].set_ylabel("delivery mean")
axes[0, 0].legend(fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Non-stationary against IID
# `value` is the attack term $a^\top H a + c^\top a$, the expected cost minus `const`. Since
# `const` is the cost at $a = 0$ (nothing delivered: the open-loop cost), `value` is negative
# whenever delivered inputs help; `expected_cost` adds `const` back. The best IID attack (one
# mean per channel, constant over the horizon) is a feasible non-stationary schedule, so
# `value >= iid_value` always; `gain_over_iid` is what memory in the attack buys. On the paper
# system at $X_0$ the gain is zero on the shared channel and for UDP-like, and small for
# TCP-like with independent channels: the attacker mostly drops as much as the region allows
# (lowest mean on every channel and step).

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for ch, p in configs:
    d, reg = cfg.designs[ch], cfg.region(ch)
    att = dosctl.nonstationary_attack(d, p, x0, reg)
    rows.append({"channel": ch, "protocol": p,
                 "nominal cost": d.expected_cost(p, x0),
                 "value": att.value, "iid_value": att.iid_value, "gain": att.gain_over_iid,
                 "expected_cost": att.expected_cost, "iid_expected_cost": att.iid_expected_cost,
                 "iid means": np.array2string(att.iid_delivery, precision=2),
                 "schedule = IID": bool(np.allclose(att.delivery, att.iid_delivery))})
show(pd.DataFrame(rows))

# %% [markdown]
# ## The optimum depends on the state only through its direction
# $\Upsilon^* = -G^{-1}F x$ is linear in $x$, so $U = \Upsilon^*\Upsilon^{*\top}$, $H$ and $c$
# (up to `const`) scale with $x x^\top$: the objective is $x^\top M(a) x$. Scaling $x$ by $s$
# multiplies the attack term by $s^2$ and leaves the maximiser unchanged; $-x$ gives the same
# problem.

# %%
# NBVAL_CHECK_OUTPUT
x = np.array([0.3, -1.2])
base = dosctl.nonstationary_attack(design, "tcp", x, region)
for s in (3.0, -1.0, -0.25):
    other = dosctl.nonstationary_attack(design, "tcp", s * x, region)
    print(f"s = {s:+.2f}: same schedule {np.array_equal(other.delivery, base.delivery)}, "
          f"value ratio / s^2 = {other.value / base.value / s**2:.4f}")

# %% [markdown]
# So for a two-state plant the attack is a function of one angle $\theta \in [0, \pi)$.
# `NonStationaryPolicy.precompute` solves on a grid of directions $(\cos\theta, \sin\theta)$;
# the receding-horizon attacker of notebook 08 applies the first step of the schedule. First-step
# means against the angle for the four configurations (360 directions each):

# %%
fig, axes = plt.subplots(1, 4, figsize=(15, 3.2), sharey=True)
switches = {}
for ax, (ch, p) in zip(axes, configs, strict=True):
    pol = dosctl.NonStationaryPolicy(cfg.designs[ch], p, cfg.region(ch))
    first = pol.precompute(360)
    theta = np.arange(360) * 180.0 / 360
    for i in range(first.shape[1]):
        ax.plot(theta, first[:, i], drawstyle="steps-mid", lw=2, label=f"input {i + 1}")
    ax.axvline(np.degrees(np.arctan2(x0[1], x0[0])), color="k", ls="--", lw=0.8)
    ax.set_title(f"{ch}, {p.upper()}-like", fontsize=9)
    ax.set_xlabel("angle of x (degrees)")
    switches[(ch, p)] = first
axes[0].set_ylabel("first-step delivery mean")
axes[0].legend(fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# Which first-step means occur (dashed line above: the direction of $X_0$, 45°). On the shared
# channel the first step is always the lowest mean 0.6; with independent channels narrow bands of
# directions raise channel 2 to its upper bound 0.11 or channel 1 to 0.8 (near 92°, where the
# attack term is close to zero).

# %%
# NBVAL_CHECK_OUTPUT
for (ch, p), first in switches.items():
    vals = np.unique(np.round(first, 4), axis=0)
    print(f"{ch:>11} {p}: first-step means that occur:",
          ", ".join(np.array2string(v) for v in vals))

# %% [markdown]
# The share of the 360 directions taken by each (not compared: a boundary direction is a
# near-tie).

# %%
rows = []
for (ch, p), first in switches.items():
    vals, counts = np.unique(np.round(first, 4), axis=0, return_counts=True)
    for v, cnt in zip(vals, counts, strict=True):
        rows.append({"channel": ch, "protocol": p, "first-step means": np.array2string(v),
                     "directions": int(cnt), "share": cnt / first.shape[0]})
show(pd.DataFrame(rows))
