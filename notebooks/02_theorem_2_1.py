# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 02 — Theorem 2.1 made quantitative: SBC orientation bounds
#
# Theorem 2.1 of the paper: if the leader drives with `v_i > V_min > 0`, `|w_i| < W_max` and the
# initial relative orientation satisfies `|e_theta(t0)| < c1·π`, then the SBC outputs converge and
# the internal dynamics (the orientation error `e_theta`) stay bounded. The paper gives no number.
# `verify.bounds` turns it into two certified numbers per controller (exact `angle_band`
# certificates of the internal dynamics with the outputs in their converged box):
#
# * the **certified ultimate bound** `ē`: every trajectory enters `|e_theta| <= ē`;
# * the **admissible c\*** : it does so from every `|e_theta(0)| < c*·π` (the paper assumes `c1`);
#
# and beside each, the **worst case the vertex scan finds** (no Lyapunov function `1 - cos e` can
# give a smaller bound) — the gap is how tight the certificate is.
#
# We sweep `V_min × W_max` (3 × 3) for the Fig. 8 controller (`examples/sbc_experiment.yaml`,
# SB12: `l^d = 0.6 m`, `psi^d = 180°`, `d = 0.1 m`) and, with `sweep_sbc`, for SB12 of the
# three-robot example.

# %%
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

import hybrid
from hybrid.config import load_config
from verify.bounds import controller_bounds, sweep_sbc

ROOT = Path(hybrid.__file__).resolve().parents[1]
sbc = load_config(ROOT / "examples" / "sbc_experiment.yaml")
three = load_config(ROOT / "examples" / "three_robots.yaml")
a = sbc.assumptions
print(f"sbc_experiment assumptions: V_min={a.V_min}, V_max={a.V_max}, W_max={a.W_max}, c1={a.c1}")

# %% [markdown]
# ## The config's own assumptions

# %%
t0 = time.perf_counter()
(row,) = controller_bounds(sbc)
print(f"{row.controller} ({row.kind}): certified bound {row.e_theta_bound_deg:.3f} deg, worst found "
      f"{row.worst_found_deg:.3f} deg; admissible c* = {row.admissible_c:.4f} (scan limit "
      f"{row.admissible_worst_c:.4f}, paper's c1 = {row.paper_c}) -> {row.holds}")
print(row.condition)
print(f"({time.perf_counter() - t0:.1f} s)")

# %% [markdown]
# ## Sweep over V_min and W_max (controller_bounds per grid point)

# %%
V_MIN = [0.15, 0.20, 0.25]
W_MAX = [0.10, 0.20, 0.30]
bound = np.full((3, 3), np.nan)
worst = np.full((3, 3), np.nan)
c_star = np.full((3, 3), np.nan)
c_worst = np.full((3, 3), np.nan)
holds = np.empty((3, 3), dtype=object)
t0 = time.perf_counter()
for i, vm in enumerate(V_MIN):
    for j, wm in enumerate(W_MAX):
        f = dataclasses.replace(sbc, assumptions=dataclasses.replace(a, V_min=vm, W_max=wm))
        (r,) = controller_bounds(f)
        bound[i, j], worst[i, j] = r.e_theta_bound_deg, r.worst_found_deg
        c_star[i, j], c_worst[i, j], holds[i, j] = r.admissible_c, r.admissible_worst_c, r.holds
print(f"sweep: {time.perf_counter() - t0:.1f} s")

from IPython.display import Markdown, display

lines = ["| V_min \\ W_max | " + " | ".join(f"{w:g} rad/s" for w in W_MAX) + " |",
         "| --- |" + " --- |" * len(W_MAX)]
for i, vm in enumerate(V_MIN):
    lines.append(f"| {vm:g} m/s | " + " | ".join(
        f"{bound[i, j]:.2f}° (worst {worst[i, j]:.2f}°), c* {c_star[i, j]:.3f} [{holds[i, j]}]"
        for j in range(len(W_MAX))) + " |")
display(Markdown("certified bound (worst found), admissible c\\* [Thm 2.1 with c1 = 0.5]\n\n" + "\n".join(lines)))

# %%
import matplotlib

import matplotlib.pyplot as plt

fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
for i, vm in enumerate(V_MIN):
    axes[0].plot(W_MAX, bound[i], "o-", label=f"certified, V_min = {vm:g}")
    axes[0].plot(W_MAX, worst[i], "k:", lw=0.8)
    axes[1].plot(W_MAX, c_star[i], "o-", label=f"V_min = {vm:g}")
axes[0].set_xlabel("W_max [rad/s]")
axes[0].set_ylabel("|e_theta| bound [deg]")
axes[0].set_title("SB12 (Fig. 8): certified bound (dotted: worst found)")
axes[0].legend(fontsize=8)
axes[1].axhline(a.c1, color="r", ls="--", label="paper's c1")
axes[1].set_xlabel("W_max [rad/s]")
axes[1].set_ylabel("admissible c*")
axes[1].set_title("admissible initial orientation |e_theta(0)| < c* pi")
axes[1].legend(fontsize=8)
fig.tight_layout()
plt.show()

# %% [markdown]
# ## The three-robot example's SB12 (`sweep_sbc`)

# %%
V3 = [0.35, 0.45, 0.55]
W3 = [0.05, 0.10, 0.20]
t0 = time.perf_counter()
sweep3 = sweep_sbc(three, three.controller("SB12"), V3, W3)
print(f"sweep_sbc: {time.perf_counter() - t0:.1f} s")
print("certified |e_theta| bound [deg], rows V_min =", V3, "columns W_max =", W3)
print(np.array2string(sweep3, precision=3))

# %% [markdown]
# ## Key numbers (asserted)
#
# Every certified bound is at least the worst case found (a certificate can only be conservative);
# the bound grows with W_max (a faster-turning leader perturbs more) and shrinks with V_min
# (the nominal decay `-(v/d) sin e` is stronger); the admissible c\* shrinks with W_max.

# %%
assert row.verdict.name == "CERTIFIED" and row.holds == "confirmed"
assert row.e_theta_bound_deg >= row.worst_found_deg
assert row.admissible_c <= row.admissible_worst_c + 1e-9 and row.admissible_c >= row.paper_c
assert np.isfinite(bound).all()
assert (bound >= worst).all() and (c_star <= c_worst + 1e-9).all()
assert (np.diff(bound, axis=1) > 0).all(), "bound must grow with W_max"
assert (np.diff(bound, axis=0) < 0).all(), "bound must shrink as V_min grows"
assert (np.diff(c_star, axis=1) < 0).all(), "admissible c* must shrink with W_max"
assert np.isfinite(sweep3).all()
assert (np.diff(sweep3, axis=1) > 0).all() and (np.diff(sweep3, axis=0) < 0).all()
print("all assertions hold")
