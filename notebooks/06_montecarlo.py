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
# # 06 — Certified regions against Monte Carlo outcomes, with and without the EKF
#
# `verify check-composition` certifies, per controller, a **domain** (invariant: outputs in a box,
# `|e_theta| <= E_theta`) and a **goal** (reached from the domain), assuming the leaders sit in
# their own certified goals and the reference's inputs satisfy `v ∈ [V_min, V_max]`, `|w| <= W_max`.
# `verify.crosscheck.montecarlo.run_montecarlo` checks that empirically: initial states drawn in the certified
# domain and in a box twice as wide around it, the leaders drawn in their goals, the reference's
# inputs drawn piecewise constant inside the assumptions (and the config's own), each run simulated
# once with the true state and once with the EKF in the loop (camera model, noise).
#
# * An ideal run that starts in a certified domain and leaves it or misses the certified goal is a
#   **soundness alarm**. The certificates are proofs about the *unsaturated* closed loop unless the
#   input limits were certified too, so an alarm from a run whose commands hit the robot's
#   `v_max`/`w_max` is a limit of the model, not of the proof; an alarm from an unsaturated run would
#   be a bug. Asserted below: every alarm is attributed to saturation (or there are none).
# * EKF runs are reported, never alarms: the certificates say nothing about the estimator.
#
# Here for SB12 and SB13 of `examples/three_robots.yaml` (R2 and R3 following the reference R1),
# with a small `n` so that the notebook runs in well under a minute. `verify montecarlo
# examples/three_robots.yaml -n 1000` does every controller (it certifies them all first).

# %%
import math
import tempfile
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import yaml
from IPython.display import Markdown, display

import hybrid
from hybrid.config import load_config
from sim.montecarlo import MonteCarloOptions, reproduce_alarm
from verify.crosscheck.certified_regions import certified_campaign, certify_in_process
from verify.crosscheck.montecarlo import run_montecarlo

T_START = time.perf_counter()
ROOT = Path(hybrid.__file__).resolve().parents[1]
THREE = ROOT / "examples" / "three_robots.yaml"
formation = load_config(THREE)
CONTROLLERS = ("SB12", "SB13")
N_RUNS, SEED, DURATION = 100, 2026, 15.0

# %% [markdown]
# ## Certified domains and goals
#
# SB12's and SB13's certificates depend only on the reference's envelope (the assumptions) and on
# their own parameters (both are led by R1), so a copy of the example with just those two (mode q1)
# certifies the same domains and goals in seconds (`tests/verify/crosscheck/test_montecarlo_certified.py` checks them
# against the full `check-composition` report). Whatever the library does about input limits
# (certificates for the unsaturated loop, or domains that keep the inputs inside `v_max`/`w_max`)
# is what is tested here.

# %%
data = yaml.safe_load(THREE.read_text())
data["controllers"] = {k: v for k, v in data["controllers"].items() if k in CONTROLLERS}
data["modes"] = {"q1": data["modes"]["q1"]}
data.pop("switching")
data["desired_mode"] = data["initial_mode"] = "q1"
tmp = Path(tempfile.mkdtemp())
(tmp / "q1.yaml").write_text(yaml.safe_dump(data))
t0 = time.perf_counter()
certified = certify_in_process(load_config(tmp / "q1.yaml"))
print(f"certification: {time.perf_counter() - t0:.1f} s")
for s in certified.values():
    dom = "-" if s.domain is None else (f"|e_l| <= {s.domain[0]:.3f} m, |e_psi| <= {math.degrees(s.domain[1]):.2f} "
                                        f"deg, |e_theta| <= {math.degrees(s.domain[2]):.2f} deg")
    goal = "-" if s.goal is None else f"|e_theta| <= {math.degrees(s.goal[2]):.2f} deg"
    print(f"  {s.controller}: {s.verdict}; domain {dom}; goal {goal}")
regions, setups, notes = certified_campaign(formation, certified)
for note in notes:
    print("note:", note)

# %% [markdown]
# ## The campaign

# %%
options = MonteCarloOptions(n_runs=N_RUNS, seed=SEED, duration=DURATION, controllers=CONTROLLERS, progress=False)
t0 = time.perf_counter()
result = run_montecarlo(formation, options, regions, setups)
print(f"Monte Carlo: {time.perf_counter() - t0:.1f} s for {len(result.reports)} x {N_RUNS} runs x (ideal + EKF)")


def pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.0f}%"


rows = ["| controller | region | runs inside / outer / invalid | ideal: stayed & reached | ideal: saturated | alarms "
        "| EKF: stayed & reached | EKF: reached | EKF estimate OK | empirical / certified volume |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
for r in result.reports:
    rows.append(f"| {r.controller} | {'certified' if r.certified else 'default box'} | {r.ideal['inside_runs']} / "
                f"{r.ideal['outer_runs']} / {r.invalid} | {pct(r.ideal['inside_stayed_and_reached'])} | "
                f"{pct(r.ideal.get('inside_saturated'))} | {r.alarm_count} | "
                f"{pct(r.ekf['inside_stayed_and_reached'])} | "
                f"{pct(r.ekf['inside_reached'])} | {pct(r.ekf.get('ekf_success_rate'))} | {r.volume_ratio:.2f} |")
display(Markdown("\n".join(rows)))
print("\n".join(rows))

# %% [markdown]
# ## Alarms, and what they are attributed to
#
# For every alarm the campaign records the seed, chunk and initial poses; `reproduce_alarm` re-runs
# it exactly (true state, recorded). An alarm counts as *saturated* when the campaign says so (its
# `saturated` flag, when the Monte Carlo records it) or when the reproduced run's commands reach the
# robot's `v_max` or `w_max` at some sample.


# %%
def alarm_saturated(alarm: dict) -> tuple[bool, str]:
    if "saturated" in alarm:
        return bool(alarm["saturated"]), "campaign flag"
    ctrl = formation.controller(alarm["controller"])
    robot = formation.robot(ctrl.robot)
    res = reproduce_alarm(formation, alarm)
    j = res.robot_index(ctrl.robot)
    v, w = np.abs(res.controls[:, 0, j, 0]), np.abs(res.controls[:, 0, j, 1])
    hit = (robot.v_max is not None and (v >= robot.v_max - 1e-9).any()) or \
        (robot.w_max is not None and (w >= robot.w_max - 1e-9).any())
    return bool(hit), "reproduced run"


attribution = {}
for r in result.reports:
    attribution[r.controller] = [alarm_saturated(al) for al in r.alarms]
    n_sat = sum(s for s, _ in attribution[r.controller])
    print(f"{r.controller}: {r.alarm_count} alarm(s), {n_sat} from saturated runs")
    for al, (sat, how) in list(zip(r.alarms, attribution[r.controller], strict=True))[:5]:
        state = ", ".join(f"{k} = {v:.3f}" for k, v in al["initial_state"].items())
        print(f"  run {al['run']} (chunk {al['chunk']}): {state}; left region: {al['left_region']}, missed goal: "
              f"{al['missed_goal']}; saturated: {sat} ({how})")

# %% [markdown]
# **Why the EKF runs "leave" the domain.** The EKF starts every pair filter at `e = 0` (std 1 rad)
# and the leader's speed at the middle of `[V_min, V_max]` (`docs/ekf.md`), while the true
# `e_theta` is drawn anywhere in the domain (up to its certified bound). The controllers use
# `psi = gamma - e` from the estimate, so for the first samples they steer by a bearing that is
# off by the true `e_theta`, and the outputs leave the domain's narrow output box before the
# filter converges; almost all of them still reach the goal (within the campaign's tolerances,
# since the EKF cannot beat the sensor noise). The certificates are for the true-state loop, so
# these are findings about the estimator, not alarms.

# %%
fig, axes = plt.subplots(len(result.reports), 2, figsize=(12, 4.2 * len(result.reports)), squeeze=False)
for row_axes, r in zip(axes, result.reports, strict=True):
    sc = r.scatter
    x = sc["states"]
    k_l, k_e = 0, r.variables.index("e_theta")
    for ax, key, title in ((row_axes[0], "i", "true state"), (row_axes[1], "e", "EKF in the loop")):
        ok = sc["valid"] & sc[f"reached_{key}"] & sc[f"stayed_{key}"]
        left = sc["valid"] & sc[f"reached_{key}"] & ~sc[f"stayed_{key}"]
        miss = sc["valid"] & ~sc[f"reached_{key}"]
        for mask, colour, label in ((ok, "tab:green", "stayed & reached goal"), (left, "tab:orange",
                                    "reached goal, left region"), (miss, "tab:red", "missed goal")):
            ax.scatter(x[mask, k_l], np.degrees(x[mask, k_e]), s=8, c=colour, label=f"{label} ({mask.sum()})")
        for name, style in (("domain", "k-"), ("goal", "b--")):
            box = r.sets.get(name)
            if box:
                lo, hi = box["lower"], box["upper"]
                ax.plot([lo[k_l], hi[k_l], hi[k_l], lo[k_l], lo[k_l]],
                        np.degrees([lo[k_e], lo[k_e], hi[k_e], hi[k_e], lo[k_e]]), style,
                        label=f"certified {name}" if box["certified"] else name)
        ax.set_xlabel(f"{r.variables[k_l]} [m]")
        ax.set_ylabel("e_theta [deg]")
        ax.set_title(f"{r.controller}: {title}")
        ax.legend(fontsize=7)
fig.tight_layout()
plt.show()

# %% [markdown]
# ## Key properties (asserted)
#
# These hold whatever the saturation handling of the certificates: every ideal run that starts in a
# certified domain and whose inputs never saturated stays in it and reaches the certified goal, i.e.
# every alarm comes from a saturated run; the alarm count is exactly the failed ideal runs from inside;
# EKF runs never raise alarms.

# %%
assert {r.controller for r in result.reports} == set(CONTROLLERS)
assert any(r.certified for r in result.reports), "no certified region to check"
for r in result.reports:
    ide, ekf = r.ideal, r.ekf
    assert r.runs == N_RUNS and ide["inside_runs"] + ide["outer_runs"] + r.invalid == N_RUNS
    assert ekf["inside_runs"] == ide["inside_runs"], "ideal and EKF runs share their initial states"
    if not r.certified:
        assert r.alarm_count == 0, "an uncertified region raises no alarms"
        continue
    assert ide["inside_runs"] > 0
    # alarms are exactly the ideal runs from inside that left the domain or missed the goal (EKF runs: never)
    failed = round(ide["inside_runs"] * (1 - ide["inside_stayed_and_reached"]))
    assert r.alarm_count == failed, (r.controller, r.alarm_count, failed)
    assert len(r.alarms) == r.alarm_count <= options.max_alarms, "every alarm is recorded and examined"
    # soundness: no alarm from an unsaturated run
    unsaturated_alarms = [al for al, (sat, _) in zip(r.alarms, attribution[r.controller], strict=True) if not sat]
    assert not unsaturated_alarms, f"{r.controller}: soundness alarm without saturation: {unsaturated_alarms[:1]}"
    sat = ide.get("inside_saturated")
    if sat is not None and r.alarm_count:
        assert sat > 0, "alarms from saturated runs need saturated runs"
print(f"total alarms {result.alarm_count}, all attributed to saturation; "
      f"{time.perf_counter() - T_START:.0f} s in all")
