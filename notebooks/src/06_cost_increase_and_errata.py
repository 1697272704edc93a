# %% [markdown]
# # 06 — Cost increase of IID attacks, and the errata of Sections IV–V
#
# Section V ("Cost Increase Analysis") evaluates $E[J^*_A] - E[J^*]$ in closed form for three
# attacks on $C = [0, 1]$: $\alpha^* \to 0$ (open loop, `eq39`), $\alpha^* = 1$ (perfect
# channel; condition `eq44`, and `eq:g1` for TCP-like) and $\alpha^* = \alpha_\mathrm{max}$
# (UDP-like, concave $f$, `eq24`). **$V = 1$ means delivered.** With $Y = \Upsilon^*$,
# $D = I\odot\Delta^\Gamma$, $\langle M\rangle = Y^\top M Y$, the corrected forms are
#
# * $\alpha \to 0$: $X^\top F^\top G^{-\top}\bar\nu FX = \langle\bar\nu G\rangle$ (the print has
#   $G^{-1}$, equal only when $G$ is symmetric: a scalar nominal channel);
# * $\alpha = 1$, UDP-like: $\langle\Delta^\Gamma + \Psi\rangle + X^\top F^\top G_G^{-\top}
#   (\bar\nu - 2I)FX$ (the print multiplies a scalar form by the matrix $\bar\nu - 2I$);
#   TCP-like: $g(1) + \langle\bar\nu G_F\rangle$ (as printed);
# * $\alpha_\mathrm{max}$: $\langle\bar\nu G_G\rangle - \tfrac14 h_\mathrm{UDP}^{-1}
#   \langle 2G_G - \Psi - D\rangle^2$ (the print has $+$; with $h_\mathrm{UDP} < 0$ its value
#   falls below the $\alpha \to 0$ increase instead of above it).
#
# and the conditions: the perfect channel raises the cost iff
# $(1-\mu)\langle\Delta^\Gamma - D\rangle > \langle\Psi + D\rangle$ (UDP-like) or
# $(1-\mu)\langle\Delta^\Gamma\rangle > \langle\Psi\rangle$ (TCP-like); the printed `eq44` is
# instead $f(1) \ge f(0)$, the condition for $\alpha^* = 1$ on $[0, 1]$. Every closed form is
# compared with a direct difference of expected costs (`cost_increase_table`); the complete
# audit, with live witnesses, is `dosctl.paper.errata()` at the end.

# %%
import re
import textwrap

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import dosctl
from dosctl.attacks.cost_increase import (
    alpha_max_increase,
    open_loop_increase,
    perfect_channel_beats_open_loop,
    perfect_channel_condition,
    perfect_channel_increase,
)
from dosctl.paper.fixtures import fixture_design, paper_variant, printed
from dosctl.paper.notebook import num, show


cfg = dosctl.load_system()
d, di = cfg.designs["shared"], cfg.designs["independent"]
x0 = cfg.plants["shared"].x_mean
dc, xc = fixture_design("concave-udp")
dt, xt = fixture_design("tcp-independent-above-half")

# %% [markdown]
# ## Closed forms against direct differences of expected costs
# `cost_increase_table` evaluates each corrected closed form and the difference
# `expected_cost(protocol, x, alpha) - expected_cost(protocol, x)` (for a condition: the cost
# difference it decides). The stationary point of a convex $f$ and $\alpha_\mathrm{min}$ of $g$
# are included (both minimisers: the operator's best channel). Conditions needing a scalar
# nominal channel are omitted for the independent designs.

# %%
# NBVAL_CHECK_OUTPUT
instances = {
    "paper shared (mu=0.7)": (d, x0),
    "paper independent diag(0.7, 0.01)": (di, x0),
    "fixture concave-udp (mu=0.9)": (dc, xc),
    "fixture tcp-independent (0.6, 0.9)": (dt, xt),
}
worst = 0.0
for name, (des, x) in instances.items():
    tab = dosctl.cost_increase_table(des, x)
    worst = max(worst, float((tab["abs_error"] / np.maximum(1.0, tab["direct"].abs())).max()))
    print(f"--- {name}")
    show(tab[["protocol", "quantity", "label", "alpha", "closed_form", "direct", "agree"]])
print(f"\nall rows agree: relative error below 1e-9 everywhere: {worst < 1e-9}")

# %% [markdown]
# ## As printed vs corrected
# The printed forms evaluated literally ($X^\top F^\top G^{-1}(\cdot)G^{-1}FX$, printed gains
# and signs) on the instance where they fail, beside the corrected form and the direct
# difference.

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for p, label in (("udp", "eq39 (alpha -> 0)"), ("tcp", "Sec. V-B alpha -> 0")):
    for name, des in (("shared", d), ("independent", di)):
        rows.append({"quantity": label, "instance": f"paper {name}",
                     "as printed": printed(des, p, x0).open_loop(),
                     "corrected": open_loop_increase(des, p, x0),
                     "direct": des.expected_cost(p, x0, 0.0) - des.expected_cost(p, x0)})
rows.append({"quantity": "Sec. V-A alpha = 1 (read as scalar mu - 2)", "instance": "paper shared",
             "as printed": printed(d, "udp", x0).udp_perfect_increase(0.7 - 2.0),
             "corrected": perfect_channel_increase(d, "udp", x0),
             "direct": d.expected_cost("udp", x0, 1.0) - d.expected_cost("udp", x0)})
rows.append({"quantity": "Sec. V-A alpha = 1 (Vbar - 2I inside, G^-1)",
             "instance": "paper independent",
             "as printed": printed(di, "udp", x0).udp_perfect_increase(None),
             "corrected": perfect_channel_increase(di, "udp", x0),
             "direct": di.expected_cost("udp", x0, 1.0) - di.expected_cost("udp", x0)})
amax = dosctl.attacks.iid.alpha_max(dc, xc)
rows.append({"quantity": "Sec. V-A alpha_max (sign)", "instance": "fixture concave-udp",
             "as printed": printed(dc, "udp", xc).alpha_max_increase(),
             "corrected": alpha_max_increase(dc, xc),
             "direct": dc.expected_cost("udp", xc, amax) - dc.expected_cost("udp", xc)})
rows.append({"quantity": "Sec. V-B alpha = 1", "instance": "paper shared",
             "as printed": printed(d, "tcp", x0).tcp_perfect_increase(),
             "corrected": perfect_channel_increase(d, "tcp", x0),
             "direct": d.expected_cost("tcp", x0, 1.0) - d.expected_cost("tcp", x0)})
tab = pd.DataFrame(rows)
tab["printed holds"] = (tab["as printed"] - tab["direct"]).abs() < 1e-8 * (1 + tab["direct"].abs())
show(tab)

# %% [markdown]
# The $\alpha_\mathrm{max}$ attack on the concave fixture: $f(\alpha_\mathrm{max}) > 0 = f(0)$,
# so its increase exceeds the open-loop one (the paper's last claim of Sec. V-A holds once the
# sign is corrected).

# %%
# NBVAL_CHECK_OUTPUT
t = dosctl.attacks.iid.scalar_attack_term(dc, "udp", xc)
print(f"alpha_max = {num(amax)}, f(alpha_max) = {num(t.value(amax))} = -b^2/(4h) = {num(-t.b**2 / (4 * t.h))}")
print(f"increase: alpha_max {num(alpha_max_increase(dc, xc))} > alpha -> 0 {num(open_loop_increase(dc, 'udp', xc))}"
      f" > 0 > alpha = 1 {num(perfect_channel_increase(dc, 'udp', xc))}")

# %% [markdown]
# ## When does the perfect channel increase the cost? (`eq44`, Sec. V-B)
# On the paper plant with a scalar nominal channel $\mu$, three quantities for each protocol:
# the direct increase at $\alpha = 1$; the corrected condition (margin equal to that increase);
# and the printed condition — `eq44` for UDP-like, $g(1) > 0$ (`eq:g1`) for TCP-like — which
# decides $f(1) > f(0)$, i.e. whether $\alpha = 1$ beats the open loop, not whether it raises
# the cost. Where the two conditions disagree the printed one is wrong about the increase.

# %%
# NBVAL_CHECK_OUTPUT
rows = []
for mu in np.round(np.arange(0.1, 0.96, 0.1), 2):
    dv = paper_variant(float(mu))
    row = {"mu": mu}
    for p, tag in (("udp", "UDP"), ("tcp", "TCP")):
        inc = dv.expected_cost(p, x0, 1.0) - dv.expected_cost(p, x0)
        cor = perfect_channel_condition(dv, p, x0)
        pr = perfect_channel_beats_open_loop(dv, p, x0)
        row[f"{tag} increase at 1"] = inc
        row[f"{tag} corrected"] = cor.holds
        row[f"{tag} printed"] = pr.holds
        row[f"{tag} margin = increase"] = bool(abs(cor.margin - inc) < 1e-9 * (1 + abs(inc)))
    rows.append(row)
show(pd.DataFrame(rows))

# %% [markdown]
# The increases of the three attacks across $\mu$ on the paper plant. UDP-like: $\alpha = 1$
# raises the cost for $\mu \le 0.6$ on this grid (printed `eq44` holds only for $\mu \le 0.3$);
# TCP-like for every $\mu \le 0.9$ here, although `eq:g1` is negative from $\mu \approx 0.485$.
# The open-loop attack always raises it (`eq39` $> 0$).

# %%
mus = np.linspace(0.05, 0.95, 37)
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
for ax, p in zip(axes, ("udp", "tcp")):
    inc0, inc1 = [], []
    for mu in mus:
        dv = paper_variant(float(mu))
        inc0.append(open_loop_increase(dv, p, x0))
        inc1.append(perfect_channel_increase(dv, p, x0))
    ax.plot(mus, inc0, label=r"$\alpha \to 0$ (eq39)")
    ax.plot(mus, inc1, label=r"$\alpha = 1$")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_yscale("symlog", linthresh=1)
    ax.set_title(f"{p.upper()}-like, paper plant")
    ax.set_xlabel(r"nominal delivery $\mu$")
axes[0].set_ylabel(r"$E[J_A] - E[J^*]$")
axes[0].legend()
plt.show()

# %% [markdown]
# ## The errata table
# `dosctl.paper.errata()` evaluates every closed form of Sections IV–V **as printed** against direct
# evaluation of the expected cost on real instances (the paper system, paper plant variants,
# the fixtures) and records the corrected form and a numeric witness; rows whose printed form
# holds are kept (`status = holds`), so the table is a complete audit. Each row is printed as
# a block. Two edits are made for stable output, nothing else: numbers that are rounding noise
# ($|v| < 10^{-9}$, printed by the library in scientific notation) are shown as `0 (|.| < 1e-9)`,
# and the lem1 witness state for $f'(1) = 0$ — one of the two null directions of an
# indefinite form, chosen by the eigenvector signs of the linear-algebra library — is replaced
# by a pointer to notebook 04, which computes one with fixed signs.

# %%
# NBVAL_CHECK_OUTPUT
table = dosctl.paper.errata()
TINY = re.compile(r"-?\d+(?:\.\d+)?e-(\d+)")


def stable(text):
    text = TINY.sub(lambda m: "0 (|.| < 1e-9)" if int(m.group(1)) >= 9 else m.group(0), text)
    return re.sub(r"(f'\(1\) = 0 \(\|\.\| < 1e-9\)) at x=\[[^\]]*\]",
                  r"\1 at a state x != 0 (sign-convention dependent; see notebook 04)", text)


print(table["status"].value_counts().to_string())
print("printed form fails on its witness:", int(table["printed fails on witness"].sum()),
      "of", len(table), "rows")
for i, row in table.iterrows():
    print()
    print(f"[{i:2d}] {row['label']}  --  {row['status']}"
          f"{'  (printed form fails on the witness)' if row['printed fails on witness'] else ''}")
    for key in ("as printed", "corrected", "witness", "instance"):
        body = stable(str(row[key]))
        print(textwrap.fill(body, width=100, initial_indent=f"     {key:>10}: ",
                            subsequent_indent=" " * 18, break_on_hyphens=False,
                            break_long_words=False))
