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
# # 05 — The paper's Fig. 6 and Fig. 8 with the reference simulator
#
# `sim.batch.simulate` runs the formation at the sensing rate (30 Hz) with the camera model, the
# per-pair EKF in the loop and the hybrid supervisor evaluating the config's switching rules on
# measured ranges (the same as `verify simulate CONFIG --plot F`; see `docs/figures.md` for what
# matches the paper and what was chosen). Each figure is also run on the true state (`ekf=False`)
# for comparison. Figures are written into the working directory (a temporary directory when run
# by the tests) and shown inline; the committed copies live in `docs/figures/`.

# %%
import time
from pathlib import Path

from IPython.display import Image, display

import hybrid
from hybrid.config import load_config
from sim.batch import SimulationOptions, simulate
from sim.metrics import final_outputs, hold_recovery, summary
from sim.plots import plot_simulation

ROOT = Path(hybrid.__file__).resolve().parents[1]
runs = {}
for name in ("three_robots", "sbc_experiment"):
    f = load_config(ROOT / "examples" / f"{name}.yaml")
    for ekf in (True, False):
        t0 = time.perf_counter()
        runs[name, ekf] = (f, simulate(f, SimulationOptions(ekf=ekf)))
        print(f"{name} ({'EKF' if ekf else 'true state'}): {time.perf_counter() - t0:.1f} s")

# %% [markdown]
# ## Fig. 6: three robots, mode switching and obstacle avoidance
#
# R3 starts under SB13C (q1), switches to S13S23C (q3) when both leaders are inside `r1`, leaves
# the formation for the obstacle controller AVOID3 (q5) when the rock comes within `da`, and returns
# to q3; R2 holds `l12 = 1 m`, `psi12 = 90°` throughout.

# %%
f6, r6 = runs["three_robots", True]
plot_simulation(r6, f6, "fig6_three_robots.png")
display(Image("fig6_three_robots.png"))
fig6 = final_outputs(r6, f6)
fig6_true = final_outputs(*runs["three_robots", False][::-1])
modes6 = r6.mode_sequence(0)
print("modes:", " -> ".join(f"{m}@{t:.2f}s" for t, m in modes6))
print(f"final (EKF):   l13 = {fig6['S13S23']['l_R1']:.4f} m, l23 = {fig6['S13S23']['l_R2']:.4f} m, "
      f"l12 = {fig6['SB12']['l']:.4f} m, psi12 = {fig6['SB12']['psi_deg']:.2f} deg")
print(f"final (true):  l13 = {fig6_true['S13S23']['l_R1']:.4f} m, l23 = {fig6_true['S13S23']['l_R2']:.4f} m, "
      f"l12 = {fig6_true['SB12']['l']:.4f} m, psi12 = {fig6_true['SB12']['psi_deg']:.2f} deg")
clear6 = summary(r6, f6)["min_obstacle_clearance"]
print("min obstacle clearance:", {k: round(v, 3) for k, v in clear6.items()})

# %% [markdown]
# ## Fig. 8: separation–bearing control with a manual hold
#
# The follower keeps `l = 0.6 m`, `psi = 180°` behind a leader on a circle; it is held still for 3 s
# at `t = 65 s` and recovers exponentially (`k1 = k2 = 1`) once released.

# %%
f8, r8 = runs["sbc_experiment", True]
plot_simulation(r8, f8, "fig8_sbc_experiment.png")
display(Image("fig8_sbc_experiment.png"))
fig8 = final_outputs(r8, f8)["SB12"]
fig8_true = final_outputs(*runs["sbc_experiment", False][::-1])["SB12"]
(hold8,) = hold_recovery(r8, f8)
print(f"final (EKF):  l = {fig8['l']:.4f} m, psi = {fig8['psi_deg']:.2f} deg")
print(f"final (true): l = {fig8_true['l']:.4f} m, psi = {fig8_true['psi_deg']:.2f} deg")
print(f"hold at {hold8['start']:g} s for {hold8['duration']:g} s: peak |l - l_d| = {hold8['peak_separation_error']:.3f} m, "
      f"peak bearing error {hold8['peak_bearing_error_deg']:.1f} deg, recovered after {hold8['recovery_time']:.2f} s")

# %% [markdown]
# ## Key numbers (asserted)

# %%
modes = [m for _, m in modes6]
assert modes[0] == "q1" and modes[-1] == "q3" and "q5" in modes
assert abs(fig6["S13S23"]["l_R1"] - 1.0) < 0.02 and abs(fig6["S13S23"]["l_R2"] - 1.0) < 0.02
assert abs(fig6["SB12"]["l"] - 1.0) < 0.02 and abs(fig6["SB12"]["psi_error_deg"]) < 2.0
assert abs(fig6_true["S13S23"]["l_R1"] - 1.0) < 1e-3 and abs(fig6_true["S13S23"]["l_R2"] - 1.0) < 1e-3
assert clear6["R3"] > 0.2
assert abs(fig8["l"] - 0.6) < 0.02 and abs(fig8["psi_error_deg"]) < 2.0
assert abs(fig8_true["l"] - 0.6) < 1e-3 and abs(fig8_true["psi_error_deg"]) < 0.1
assert hold8["peak_separation_error"] > 0.5 and hold8["recovery_time"] is not None and hold8["recovery_time"] < 5.0
for (name, ekf), (_, res) in runs.items():
    assert not res.nonfinite.any(), (name, ekf)
print("all assertions hold")
