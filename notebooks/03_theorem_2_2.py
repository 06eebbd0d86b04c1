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
# # 03 — Theorem 2.2 made quantitative: SSC orientation bounds and the extra assumptions eps1, eps2
#
# Theorem 2.2 of the paper: if the reference drives with `v_i > V_min > 0`, `|w_i| < W_max`, the
# **leaders'** relative velocity `delta_v = v_i - v_j` and relative orientation
# `delta_theta = theta_i - theta_j` are bounded by small positive numbers `eps1`, `eps2`, and the
# follower starts with `|theta_i(t0) - theta_k(t0)| < c2·π`, then under the SSC law (6)–(7) the
# outputs converge and (8) is stable. As for Theorem 2.1 (`notebooks/02_theorem_2_1.py`) the outputs
# converge exactly (claim `eq8` of `verify derive`); what needs a proof is the internal dynamics
# `e = theta_i - theta_k`, and the paper gives no number. formcert gives, for S13S23 of
# `examples/three_robots.yaml` (follower R3 of R1, the reference, and R2, which runs SB12):
#
# * the **certified ultimate bound** `ē` (every trajectory with converged outputs enters `|e| <= ē`)
#   and the **admissible c\*** (it does so from every `|e(0)| < c*·π`; the paper assumes `c2`),
# * the **worst case the vertex scan finds** and the worst case **simulation** finds beside them,
# * what `eps1`, `eps2` are replaced by, whether the paper's assumptions are sufficient (they are
#   not: a counterexample), and the condition formcert actually needs (the SSC determinant),
# * a sweep over `V_min × W_max`.
#
# `verify.bounds` has `sweep_sbc` but no SSC counterpart, so the sweep is built here from public
# functions (`certify_sbc`, `ssc_parameter_arcs`, `ssc_internal_model`, `scan_band`, `certify_claim`);
# it is checked against `verify.bounds.controller_bounds` at the config's own assumptions.

# %%
import dataclasses
import math
import tempfile
import time
from fractions import Fraction
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
import yaml
from IPython.display import Markdown, display

import hybrid
from hybrid.config import load_config
from hybrid.formation import Reference, ssc_point
from proofs.certificate import Claim
from proofs.formation_claims import AngleBandData, AngleBoundData, vertices
from proofs.verdict import Verdict
from sim.batch import SimulationOptions, simulate
from sim.controllers import relative_geometry, ssc_law
from sim.montecarlo import place_initial_states
from verify.bounds import controller_bounds
from verify.formation.domains import DomainOptions, certify_sbc, reference_envelope, scan_band
from verify.formation.internal import Envelope, OutputBox, ssc_internal_model
from verify.formation.kinds.ssc import ssc_mode, ssc_parameter_arcs
from verify.formation.kit import leader_goals
from verify.sos.certify import certify_claim

T_START = time.perf_counter()
ROOT = Path(hybrid.__file__).resolve().parents[1]
THREE = ROOT / "examples" / "three_robots.yaml"
full = load_config(THREE)
a = full.assumptions
print(f"three_robots assumptions: V_min={a.V_min}, V_max={a.V_max}, W_max={a.W_max}, c2={a.c2}, "
      f"eps1={a.eps1} m/s, eps2={math.degrees(a.eps2):g} deg")

# S13S23's certificates depend only on R1's envelope (the assumptions) and on SB12 (R2's only
# controller), so a copy of the example with just SB12 and S13S23 (the desired mode q3) certifies the
# same S13S23 in a fraction of the time (SB13, SB23 and the guards are not needed).
data = yaml.safe_load(THREE.read_text())
data["controllers"] = {k: v for k, v in data["controllers"].items() if k in ("SB12", "S13S23")}
data["modes"] = {"q3": data["modes"]["q3"]}
data.pop("switching")
data["desired_mode"] = data["initial_mode"] = "q3"
tmp = Path(tempfile.mkdtemp())
(tmp / "q3.yaml").write_text(yaml.safe_dump(data))
f3 = load_config(tmp / "q3.yaml")
SSC_NAME = "S13S23"
ssc = f3.controller(SSC_NAME)
d_k = f3.robot(ssc.robot).d

# %% [markdown]
# ## The config's own assumptions (`verify.bounds.controller_bounds`)
#
# For an SSC, `controller_bounds` reports the goal's certified bound and the vertex scan's worst case;
# its `admissible_c` is the certified *domain* (outputs anywhere in the domain's separation box, not
# only converged), which formcert asks for at the paper's `c2` exactly.

# %%
# the theorem speaks of the unsaturated loop (the paper has no input limits): formcert's certificates for the
# robot's v_max/w_max (check_input_limits) are notebook 06's and `verify check-composition`'s business
OPTIONS = DomainOptions(check_input_limits=False)
t0 = time.perf_counter()
rows = {r.controller: r for r in controller_bounds(f3, OPTIONS)}
row = rows[SSC_NAME]
print(f"{row.controller} ({row.kind}): {row.verdict.name}; certified bound {row.e_theta_bound_deg:.3f} deg, worst "
      f"found {row.worst_found_deg:.3f} deg; domain orientation {row.admissible_c:.4f} pi (asked: c2 = {row.paper_c}),"
      f" scan limit {row.admissible_worst_c:.4f} pi")
print(row.condition)
print(f"({time.perf_counter() - t0:.1f} s)")

# %% [markdown]
# ## The SSC counterpart of `sweep_sbc`, from public functions
#
# `ssc_goal_bound(formation)` does what `certify_ssc` does for the goal, and returns what
# `_sbc_bound` returns for an SBC:
#
# 1. certify each leader's SBC (R2: SB12, led by the reference) — its goal and its input envelope;
# 2. the arcs of the bearings `psi_ik`, `psi_jk` and of `theta_i - theta_j` that the leaders' goals
#    imply (`ssc_parameter_arcs`, interval arithmetic);
# 3. the time-rescaled internal dynamics `D · e'` (`ssc_internal_model`); the rescaling is sound only
#    where `D` (`±d sin(gamma_jk - gamma_ik)` up to a positive factor) `> 0` on the whole box: its
#    minimum over the box's vertices (D is multilinear in the parameters) and an exact `angle_bound`
#    certificate of it;
# 4. the vertex scan and the exact `angle_band` certificate from the scan's outer limit into the
#    smallest level: certified bound `ē = acos(1 - lo)`, admissible `c* = acos(1 - hi) / π`.

# %%
def short(x: float, up: bool) -> Fraction:
    """A short rational just above (up) or below x."""
    q = Fraction(x).limit_denominator(10**6)
    step = Fraction(1, 10**6)
    while (q < x) if up else (q > x):
        q += step if up else -step
    return q


def rho(e: float) -> float:
    return 1.0 - math.cos(e)


def certify_goal_band(model, scan):
    """(certified bound [deg], admissible c*) from the scan's band, backing off like verify does."""
    for margin in OPTIONS.back_off:
        lo, hi = short(rho(scan.inner) * (1 + margin) + 1e-9, up=True), short(rho(scan.outer) * (1 - margin), up=False)
        if not 0 < lo < hi < 2:
            continue
        if certify_claim(Claim("angle_band", model.system, AngleBandData(lo, hi))).verdict is Verdict.CERTIFIED:
            return math.degrees(math.acos(1 - float(lo))), math.acos(1 - float(hi)) / math.pi
    return None, None


def d_min_of(model, D) -> float:
    return float(min(D.evaluate({**dict(zip(model.parameters, v, strict=True)), "s_e": 0, "c_e": 1})
                     for v in vertices(model.box)))


def ssc_goal_bound(formation, name=SSC_NAME, envelope_j=None, heading_half=None) -> dict:
    """Certified ultimate bound, admissible c*, scan worst case and the parameters of one SSC's goal.

    ``envelope_j`` / ``heading_half`` replace the second leader's certified envelope / the certified
    arc of theta_i - theta_j (to test the paper's eps1, eps2 in their place).
    """
    ctrl = formation.controller(name)
    ref_env = reference_envelope(formation)
    leaders = {c.name: certify_sbc(formation, c, ref_env, OPTIONS) for c in formation.controllers
               if c.kind == "SBC" and c.robot in ctrl.leaders and c.leader == formation.reference.robot}
    envs = {formation.reference.robot: ref_env} | {r.robot: r.envelope for r in leaders.values()}
    arcs = ssc_parameter_arcs(formation, ctrl, ssc_mode(formation, ctrl), leader_goals(leaders),
                              OPTIONS.goal_e_l)
    bearings, heading = arcs[:2], arcs[2]
    if heading_half is not None:  # the bearing from C_j is measured from theta_j: its arc widens with theta_j's
        bearings = (bearings[0], (bearings[1][0], bearings[1][1] - heading[1] + heading_half))
        heading = (heading[0], heading_half)
    env_i, env_j = envs[ctrl.leaders[0]], envelope_j or envs[ctrl.leaders[1]]
    model, D, _ = ssc_internal_model(ctrl, formation.robot(ctrl.robot).d, env_i, env_j,
                                     OutputBox(short(OPTIONS.goal_e_l, up=True)), bearings, heading)
    dmin = d_min_of(model, D)
    scan = scan_band(model, OPTIONS.grid)
    out = {"d_min": dmin, "heading_half_deg": math.degrees(heading[1]), "env_i": env_i, "env_j": env_j,
           "dv_max": float(max(env_j.v_hi - env_i.v_lo, env_i.v_hi - env_j.v_lo)),
           "worst_deg": math.degrees(scan.inner) if scan.ok else None,
           "limit_c": scan.outer / math.pi if scan.ok else None, "bound_deg": None, "c_star": None,
           "nonsingular": False}
    if dmin <= 0 or not scan.ok:
        return out
    nonsingular = certify_claim(Claim("angle_bound", model.system,
                                      AngleBoundData(-D, -short(dmin * 0.999, up=False), Fraction(1))))
    out["nonsingular"] = nonsingular.verdict is Verdict.CERTIFIED
    if out["nonsingular"]:
        out["bound_deg"], out["c_star"] = certify_goal_band(model, scan)
    return out


t0 = time.perf_counter()
base = ssc_goal_bound(f3)
print(f"ssc_goal_bound at the config's assumptions ({time.perf_counter() - t0:.1f} s):")
print(f"  certified bound {base['bound_deg']:.3f} deg (controller_bounds: {row.e_theta_bound_deg:.3f}), worst found "
      f"{base['worst_deg']:.3f} deg (controller_bounds: {row.worst_found_deg:.3f})")
print(f"  admissible c* = {base['c_star']:.4f} (scan limit {base['limit_c']:.4f}, paper's c2 = {a.c2}); "
      f"D >= {base['d_min']:.4f} on the box, certified: {base['nonsingular']}")

# %% [markdown]
# ## eps1 and eps2: what the paper assumes, what formcert uses
#
# * **Paper**: `|v_i - v_j| < eps1` and `|theta_i - theta_j| < eps2` for the two leaders (the config
#   says `eps1`, `eps2`), nothing about where the leaders are relative to each other.
# * **formcert** (`verify/formation/kinds/ssc.py`): the leaders sit in their *certified goals* (cascade).
#   That gives (i) a box for each leader's speed — R1's `[V_min, V_max]`, R2's certified envelope
#   of SB12 — so `|v_i - v_j|` is bounded by the boxes, (ii) an arc of `theta_i - theta_j` (R2's
#   certified orientation bound), (iii) arcs of the bearings `psi_ik`, `psi_jk`, and (iv) the
#   condition the paper does not state: the SSC determinant `D = ±d sin(gamma_jk - gamma_ik)` is
#   bounded away from 0 on the whole parameter box (the time rescaling `D · e'` keeps invariant and
#   attracting sets only where `D > 0`; certified exactly, `angle_bound`).

# %%
dv_cert, dth_cert = base["dv_max"], base["heading_half_deg"]
display(Markdown("\n".join([
    "| quantity | paper (config) | formcert's certified box |", "| --- | --- | --- |",
    f"| abs(v_i - v_j) | < eps1 = {a.eps1:g} m/s | <= {dv_cert:.3f} m/s (R1 in [{float(base['env_i'].v_lo):.3f}, "
    f"{float(base['env_i'].v_hi):.3f}], R2 in [{float(base['env_j'].v_lo):.3f}, {float(base['env_j'].v_hi):.3f}]) |",
    f"| abs(theta_i - theta_j) | < eps2 = {math.degrees(a.eps2):g} deg | <= {dth_cert:.3f} deg |",
    "| leaders' relative position | not constrained | bearing arcs from the leaders' goals |",
    f"| determinant D = d sin(gamma_jk - gamma_ik) | not stated | >= {base['d_min']:.4f} (certified) |"])))

# %% [markdown]
# ### (a) The paper's eps1, eps2 in place of the cascade's numbers
#
# Keep the leaders' certified geometry but widen the relative heading to `eps2` and R2's speed box
# to `[V_min - eps1, V_max + eps1]` (a box containing every `v_j` with `|v_i - v_j| < eps1`). R2's
# certified speed envelope is wider than that, so it is not `eps1` that limits the certificate:

# %%
env_eps = Envelope.from_floats(a.V_min - a.eps1, a.V_max + a.eps1, float(base["env_j"].w))
with_eps = ssc_goal_bound(f3, envelope_j=env_eps, heading_half=a.eps2)
print(f"with eps1 = {a.eps1:g} m/s, eps2 = {math.degrees(a.eps2):g} deg: certified bound "
      f"{with_eps['bound_deg']:.3f} deg (worst {with_eps['worst_deg']:.3f}), c* = {with_eps['c_star']:.4f}, "
      f"D >= {with_eps['d_min']:.4f}")
print(f"  (cascade's numbers: {base['bound_deg']:.3f} deg, c* = {base['c_star']:.4f}; R2's certified speed box is "
      f"{float(base['env_j'].v_hi - base['env_j'].v_lo):.3f} m/s wide against "
      f"{float(env_eps.v_hi - env_eps.v_lo):.3f})")

# %% [markdown]
# ### (b) Counterexample: the paper's assumptions do not keep the leaders' triangle non-degenerate
#
# Nothing in Theorem 2.2 bounds the leaders' relative *position*. Two leaders that satisfy it
# strictly — same speed `V = (V_min + V_max)/2` (`delta_v = 0 < eps1`), constant relative heading
# `|delta_theta| = 0.9 eps2 < eps2`, no turning (`w_i = 0 < W_max`) — drift apart at
# `2 V sin(delta_theta / 2)`. Start them abreast `l^d = 1 m` apart with R3 at its desired
# separations behind them (the example's equilateral triangle) and `e(0) = 0 < c2·π`, and run the
# SSC law (6)–(7) (`sim.controllers.ssc_law`, RK4, true state). Once `|C_i C_j| >= l_ik^d + l_jk^d`
# no point has both desired separations, so the output error cannot converge to zero; on the way
# the determinant `sin(gamma_jk - gamma_ik)` of (6)–(7) goes to 0, the commanded turn rate blows up
# and the orientation error leaves `c2·π`.

# %%
V, dth = (a.V_min + a.V_max) / 2, 0.9 * a.eps2


def leader_poses(t):
    """Leader i straight along x; leader j (on i's left) with heading dth, drifting away."""
    return np.array([V * t, 0.0, 0.0]), np.array([V * math.cos(dth) * t, ssc.l_d[0] + V * math.sin(dth) * t, dth])


def follower_rhs(t, x):
    p_i, p_j = leader_poses(t)
    l_i, psi_i, g_i, e_i = relative_geometry(p_i, x, d_k)
    l_j, psi_j, g_j, _ = relative_geometry(p_j, x, d_k)
    v, w, det = ssc_law(l_i, psi_i, g_i, V, l_j, psi_j, g_j, V, ssc.l_d[0], ssc.l_d[1], ssc.k1, d_k)
    return np.array([v * math.cos(x[2]), v * math.sin(x[2]), w]), (l_i, l_j, e_i, w, det)


p0 = ssc_point((0.0, 0.0), (0.0, ssc.l_d[0]), ssc.l_d, ssc.side)
x = np.array([p0[0] - d_k, p0[1], 0.0])  # camera point at P_k, heading 0: e(0) = 0
h, t, drift = 0.005, 0.0, []
while t < 40.0:
    k1, info = follower_rhs(t, x)
    k2, _ = follower_rhs(t + h / 2, x + h / 2 * k1)
    k3, _ = follower_rhs(t + h / 2, x + h / 2 * k2)
    k4, _ = follower_rhs(t + h, x + h * k3)
    drift.append((t, *info))
    x, t = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t + h
    if not np.all(np.isfinite(x)):
        break
drift = np.array(drift, dtype=float)
t_d, l_i_d, l_j_d, e_d, w_d, det_d = drift.T
sep = np.hypot(*(np.array([leader_poses(tt)[1][:2] - leader_poses(tt)[0][:2] for tt in t_d]).T))
t_star = float(t_d[np.argmax(sep >= sum(ssc.l_d))]) if (sep >= sum(ssc.l_d)).any() else math.inf
i_leave = int(np.argmax(np.abs(e_d) > a.c2 * math.pi)) if (np.abs(e_d) > a.c2 * math.pi).any() else None
print(f"delta_v = 0, delta_theta = {math.degrees(dth):.2f} deg, V = {V:g}: leaders {sum(ssc.l_d):g} m apart at "
      f"t* = {t_star:.2f} s; min |det| = {np.abs(det_d).min():.2e}, max |w_k| = {np.abs(w_d).max():.1f} rad/s "
      f"(R3's w_max is {f3.robot(ssc.robot).w_max})")
after = t_d > t_star
err_after = max(np.abs(l_i_d[after] - ssc.l_d[0]).max(), np.abs(l_j_d[after] - ssc.l_d[1]).max())
print(f"  max output error after t*: {err_after:.3f} m; |e| leaves c2*pi at t = {t_d[i_leave]:.2f} s, "
      f"max |e| = {np.degrees(np.abs(e_d)).max():.1f} deg")

# %% [markdown]
# ### (c) The condition formcert needs instead: the determinant on the parameter box
#
# The same in a parameter box (what formcert certifies over): the leaders frozen `L` apart, speeds in
# `[V_min, V_min + eps1/2]`, `|delta_theta| <= eps2/2`, `|w_i| <= W_max`, outputs converged — every
# vertex satisfies the paper's assumptions strictly. The vertex scan keeps a wide decrease band while
# the triangle flattens, but the determinant's minimum falls to 0, and once the box reaches `D <= 0`
# (exact rational values at two vertices of opposite sign) it contains points where (6)–(7) divide
# by zero: `certify_ssc` reports such a box REFUTED ("reaches the SSC singular set").

# %%
env_cx = Envelope.from_floats(a.V_min, a.V_min + a.eps1 / 2, a.W_max)
half_i, half_dth = math.radians(0.5), a.eps2 / 2


def flat_model(L: float):
    """S13S23's goal internal dynamics with the leaders frozen L apart (abreast, R2 on R1's left, R3 behind)."""
    ci, cj = (0.0, 0.0), (0.0, L)
    p = ssc_point(ci, cj, ssc.l_d, ssc.side)
    psi_i, psi_j = math.atan2(p[1] - ci[1], p[0] - ci[0]), math.atan2(p[1] - cj[1], p[0] - cj[0])
    ui, uj = np.subtract(ci, p), np.subtract(cj, p)
    apex_deg = math.degrees(math.acos(np.clip(ui @ uj / np.linalg.norm(ui) / np.linalg.norm(uj), -1, 1)))
    model, D, _ = ssc_internal_model(ssc, d_k, env_cx, env_cx, OutputBox(short(OPTIONS.goal_e_l, up=True)),
                                     ((psi_i, half_i), (psi_j, half_i + half_dth)), (0.0, half_dth))
    return model, D, apex_deg


flat_rows = []
for L in (1.0, 1.6, 1.9, 1.97, 1.99, 1.995, 1.999):
    model, D, apex_deg = flat_model(L)
    scan = scan_band(model, OPTIONS.grid)
    d_values = [D.evaluate({**dict(zip(model.parameters, v, strict=True)), "s_e": 0, "c_e": 1})
                for v in vertices(model.box)]  # exact rationals
    flat_rows.append((L, apex_deg, min(d_values), max(d_values), scan.outer / math.pi if scan.ok else None))
display(Markdown("\n".join(["| leaders apart L [m] | apex angle at P_k [deg] | D on the box's vertices | "
                             "scan limit c* |", "| --- | --- | --- | --- |"]
                           + [f"| {L:g} | {ap:.2f} | [{float(lo):.3e}, {float(hi):.3e}] | "
                              f"{'no band' if c is None else f'{c:.4f}'} |" for L, ap, lo, hi, c in flat_rows])))
for L, ap, lo, hi, c in flat_rows:
    print(f"  L = {L:5g} m  apex {ap:6.2f} deg  D in [{float(lo):+.3e}, {float(hi):+.3e}]  scan limit "
          f"{'none' if c is None else f'{c:.4f}'}")

# **Verdict on Theorem 2.2.** As printed, with `eps1`, `eps2`, the theorem is **refuted** by (b):
# its assumptions hold strictly, yet the leaders' triangle with the follower's point degenerates in
# finite time, the output error stops converging and the orientation error leaves `c2·π`. It
# **holds only under** a bound on the leaders' relative *position* that keeps the determinant
# `D = ±d sin(gamma_jk - gamma_ik) >= D_min > 0` on the whole parameter box (c) — which formcert
# obtains from the cascade (R2 in SB12's certified goal, so the triangle cannot drift) and certifies
# exactly. Under that condition the numbers above are certified; the leaders' `|delta_v|` may then be
# far beyond `eps1` (the boxes of the two speeds, uncorrelated), `|delta_theta|` is what the leader's
# certificate gives (here inside `eps2`), and (a) shows that with the paper's `eps1`, `eps2` in place
# of the cascade's numbers (same geometry) the bound also holds.

# %% [markdown]
# ## Sweep over V_min and W_max
#
# Each grid point changes R1's envelope, hence SB12's goal and envelope, hence S13S23's parameter box:
# everything is re-certified.

# %%
V_MIN = [0.35, 0.45, 0.55]
W_MAX = [0.05, 0.10, 0.15]
keys = ("bound_deg", "worst_deg", "c_star", "limit_c", "d_min", "heading_half_deg")
grid = {k: np.full((len(V_MIN), len(W_MAX)), np.nan) for k in keys}
nonsingular = np.zeros((len(V_MIN), len(W_MAX)), dtype=bool)
t0 = time.perf_counter()
for i, vm in enumerate(V_MIN):
    for j, wm in enumerate(W_MAX):
        fij = dataclasses.replace(f3, assumptions=dataclasses.replace(a, V_min=vm, V_max=max(a.V_max, vm), W_max=wm))
        r = ssc_goal_bound(fij)
        for k in keys:
            grid[k][i, j] = np.nan if r[k] is None else r[k]
        nonsingular[i, j] = r["nonsingular"]
print(f"sweep: {time.perf_counter() - t0:.1f} s")
lines = ["| V_min \\ W_max | " + " | ".join(f"{w:g} rad/s" for w in W_MAX) + " |", "| --- |" + " --- |" * len(W_MAX)]
for i, vm in enumerate(V_MIN):
    lines.append(f"| {vm:g} m/s | " + " | ".join(
        f"{grid['bound_deg'][i, j]:.2f}° (worst {grid['worst_deg'][i, j]:.2f}°), c* {grid['c_star'][i, j]:.3f}, "
        f"D >= {grid['d_min'][i, j]:.3f}, dθ <= {grid['heading_half_deg'][i, j]:.2f}°"
        for j in range(len(W_MAX))) + " |")
display(Markdown(f"S13S23: certified bound (worst found), admissible c\\* [paper's c2 = {a.c2}], determinant "
                 "minimum, certified leaders' relative heading\n\n" + "\n".join(lines)))

# %% [markdown]
# ## The worst case simulation finds
#
# The formation in mode q3 (true state, no switching) under constant reference inputs at the vertices
# `v = V_min`, `w = ±W_max` of the assumptions and under the config's own `v(t), w(t)`, R2 at its
# desired place and R3 at its desired separations with `e(0)` spread over `±0.9·c2·π`. The theorem
# (and the certificate) is about the unsaturated loop, so the robots' `v_max`, `w_max` are lifted
# here (with them R3's turn rate saturates in the first second from `|e(0)|` near `c2·π`). The
# largest `|e|` over the last 10 s is what the certified bound must cover.

# %%
names = [r.name for r in f3.robots]
unsaturated = dataclasses.replace(f3, robots=tuple(dataclasses.replace(r, v_max=None, w_max=None) for r in f3.robots))
e0s = np.linspace(-0.9 * a.c2 * math.pi, 0.9 * a.c2 * math.pi, 5)
states = np.stack([np.full_like(e0s, ssc.l_d[0]), np.full_like(e0s, ssc.l_d[1]), e0s], axis=1)
poses0, valid = place_initial_states(unsaturated, ssc, states)
assert valid.all()
profiles = [(str(a.V_min), str(a.W_max)), (str(a.V_min), str(-a.W_max)), None]
i_lead, i_fol = names.index(ssc.leaders[0]), names.index(ssc.robot)
sim_worst = {}
t0 = time.perf_counter()
for prof in profiles:
    fp = unsaturated if prof is None else dataclasses.replace(unsaturated, reference=Reference(
        f3.reference.robot, sp.sympify(prof[0]), sp.sympify(prof[1]), "expression"))
    res = simulate(fp, SimulationOptions(n_copies=len(e0s), ekf=False, duration=30.0, record=True,
                                         fixed_controllers=tuple(f3.mode("q3").assignment)), poses0=poses0)
    assert not res.nonfinite.any()
    late = res.times >= res.times[-1] - 10.0
    e = np.angle(np.exp(1j * (res.poses[:, :, i_lead, 2] - res.poses[:, :, i_fol, 2])))
    label = "config v(t), w(t)" if prof is None else f"v = {prof[0]}, w = {prof[1]}"
    sim_worst[label] = float(np.degrees(np.abs(e[late]).max()))
print(f"simulations: {time.perf_counter() - t0:.1f} s")
for label, worst in sim_worst.items():
    print(f"  {label:24s} max |e| over the last 10 s: {worst:6.3f} deg")
worst_sim = max(sim_worst.values())
print(f"worst simulated {worst_sim:.3f} deg <= vertex scan {base['worst_deg']:.3f} deg <= certified "
      f"{base['bound_deg']:.3f} deg")

# %%
fig, axes = plt.subplots(1, 3, figsize=(15, 4))
for i, vm in enumerate(V_MIN):
    axes[0].plot(W_MAX, grid["bound_deg"][i], "o-", label=f"certified, V_min = {vm:g}")
    axes[0].plot(W_MAX, grid["worst_deg"][i], "k:", lw=0.8)
    axes[1].plot(W_MAX, grid["c_star"][i], "o-", label=f"V_min = {vm:g}")
axes[0].plot([a.W_max], [worst_sim], "r*", ms=10, label="worst simulated (config's V_min)")
axes[0].set_xlabel("W_max [rad/s]")
axes[0].set_ylabel("|e_theta| bound [deg]")
axes[0].set_title("S13S23: certified bound (dotted: vertex scan)")
axes[0].legend(fontsize=8)
axes[1].axhline(a.c2, color="r", ls="--", label="paper's c2")
axes[1].set_xlabel("W_max [rad/s]")
axes[1].set_ylabel("admissible c*")
axes[1].set_title("|e(0)| < c* pi reaches the bound")
axes[1].legend(fontsize=8)
axes[2].plot(t_d, np.degrees(e_d), label="e = theta_i - theta_k [deg]")
axes[2].axhline(math.degrees(a.c2 * math.pi), color="r", ls="--", label="c2 pi")
axes[2].axhline(-math.degrees(a.c2 * math.pi), color="r", ls="--")
axes[2].axvline(t_star, color="k", ls=":", label="leaders l_ik^d + l_jk^d apart")
axes[2].set_xlabel("t [s]")
axes[2].set_ylabel("e [deg]")
axes[2].set_title(f"counterexample (b): delta_v = 0, delta_theta = {math.degrees(dth):.1f} deg")
ax2 = axes[2].twinx()
ax2.plot(t_d, np.abs(det_d), "g", lw=0.8, label="|det| of (6)-(7)")
ax2.set_ylabel("|sin(gamma_jk - gamma_ik)|")
axes[2].legend(fontsize=8, loc="lower left")
ax2.legend(fontsize=8, loc="lower right")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## Robust bounds beside the ideal ones
#
# Two refinements of the numbers above. (1) The **two-sided band**: the internal dynamics of S13S23
# are lopsided, so its lower and upper ends are certified separately (exact `angle_interval`), beside
# the symmetric bound. (2) The **sampled, noisy loop** (`verify.formation.sampled`): no sampled-data
# certificate is built for SSC yet, so S13S23's certificates hold for the idealised continuous loop
# only; what sampling costs its leader R2 (SB12, the cascade's "R2 in its certified goal") is shown:
# T* with the config's estimation errors and T*_0 with the exact state, beside the 30 Hz camera period.

# %%
from dataclasses import replace as _replace

from verify.formation.domains import certify_sbc, reference_envelope
from verify.formation.sampled import SampledOptions, certify_sampled, loop_assumptions

print(f"{SSC_NAME}: symmetric bound +-{row.e_theta_bound_deg:.3f} deg; two-sided band "
      f"[{row.e_theta_lower_deg:.3f}, {row.e_theta_upper_deg:.3f}] deg (worst case found "
      f"[{row.worst_lower_deg:.3f}, {row.worst_upper_deg:.3f}] deg)")
t0 = time.perf_counter()
sb12_ideal = certify_sbc(f3, f3.controller("SB12"), reference_envelope(f3), _replace(OPTIONS, check_input_limits=True,
                                                                                     grid=2000, box_steps=6))
sampled = certify_sampled(f3, {"SB12": sb12_ideal}, options=SampledOptions(bisection=5))["SB12"]
loop3 = loop_assumptions(f3)


def _ms(t):
    return "-" if t is None else f"{t * 1e3:.2f} ms"


display(Markdown("\n".join([
    "| controller | loop | verdict | goal abs(e_theta) [deg] | T* (config's errors) | T*_0 (exact state) |",
    "| --- | --- | --- | --- | --- | --- |",
    f"| {SSC_NAME} | idealised | {row.verdict.name} | [{row.e_theta_lower_deg:.2f}, {row.e_theta_upper_deg:.2f}] | "
    "no sampled-data certificate for SSC | - |",
    f"| SB12 (leader R2) | idealised | {sb12_ideal.verdict.name} | {math.degrees(sb12_ideal.goal.e_theta_bound):.2f} "
    "| - | - |",
    f"| SB12 (leader R2) | sampled, T = {loop3.period * 1e3:.1f} ms, EKF errors | {sampled.verdict.name} | - | "
    f"{_ms(sampled.t_star)} | {_ms(sampled.extra.get('t_star_exact_state'))} |"])))
print(sampled.reason[:240])
print(f"({time.perf_counter() - t0:.1f} s)")

# %% [markdown]
# ## Key numbers (asserted)

# %%
# the notebook's SSC bound is the library's (same certificate, built from public pieces)
assert row.verdict is Verdict.CERTIFIED and row.holds == "confirmed"
assert math.isclose(base["bound_deg"], row.e_theta_bound_deg, rel_tol=1e-9)
assert math.isclose(base["worst_deg"], row.worst_found_deg, rel_tol=1e-9)
# a certificate is conservative: certified >= vertex scan >= simulation; c* <= scan limit; c2 admissible
assert base["nonsingular"] and base["d_min"] > 0
assert base["bound_deg"] >= base["worst_deg"] >= worst_sim
assert base["c_star"] <= base["limit_c"] + 1e-12 and base["c_star"] >= a.c2
assert row.admissible_c is not None and row.admissible_c >= a.c2 * (1 - 1e-3)  # domain certified at c2
# eps1, eps2: formcert's box allows more than eps1 for delta_v; with the paper's eps in place (same geometry)
# the goal still certifies, with c* >= c2
assert dv_cert > a.eps1
assert with_eps["nonsingular"] and with_eps["bound_deg"] is not None and with_eps["c_star"] >= a.c2
assert with_eps["bound_deg"] >= with_eps["worst_deg"]
# counterexample (b): the paper's assumptions hold strictly (delta_v = 0, |delta_theta| < eps2, V > V_min, w_i = 0,
# e(0) = 0) and yet the triangle degenerates, the outputs stop converging and |e| leaves c2*pi
assert V > a.V_min and 0 < dth < a.eps2 and abs(e_d[0]) < 1e-12
assert math.isfinite(t_star) and i_leave is not None and t_d[i_leave] > t_d[np.argmax(np.abs(det_d) < 0.1)] > 0
assert np.abs(det_d).min() < 1e-2 and np.abs(w_d).max() > f3.robot(ssc.robot).w_max
assert np.abs(l_i_d[t_d > t_star] - ssc.l_d[0]).max() > 0.1
assert np.abs(l_i_d[t_d < t_star / 2] - ssc.l_d[0]).max() < 1e-3  # before: the outputs were held exactly
# (c): D > 0 on the box until it reaches the singular set; there the box holds both signs (exact rationals)
assert all(lo > 0 for _, _, lo, _, _ in flat_rows[:-1]) and flat_rows[-1][2] < 0 < flat_rows[-1][3]
assert [r[2] for r in flat_rows[1:]] == sorted((r[2] for r in flat_rows[1:]), reverse=True), "D_min falls with L"
assert flat_rows[0][4] is not None and flat_rows[0][4] >= a.c2  # the equilateral triangle's band reaches c2*pi
# the sweep: all certified and nonsingular; the bound grows with W_max and shrinks with V_min; c* shrinks with W_max
assert nonsingular.all() and np.isfinite(grid["bound_deg"]).all()
assert (grid["bound_deg"] >= grid["worst_deg"]).all() and (grid["c_star"] <= grid["limit_c"] + 1e-12).all()
assert (np.diff(grid["bound_deg"], axis=1) > 0).all(), "bound must grow with W_max"
assert (np.diff(grid["bound_deg"], axis=0) < 0).all(), "bound must shrink as V_min grows"
assert (np.diff(grid["c_star"], axis=1) < 0).all(), "admissible c* must shrink with W_max"
assert (np.diff(grid["heading_half_deg"], axis=1) > 0).all(), "the leaders' relative heading arc grows with W_max"
i0, j0 = V_MIN.index(a.V_min), W_MAX.index(a.W_max)
assert math.isclose(grid["bound_deg"][i0, j0], base["bound_deg"], rel_tol=1e-9)
# robust bounds: the two-sided band is certified end by end and tight; the 30 Hz loop of the leader is not certified,
# and sampling alone already needs a shorter period than the camera's
assert row.e_theta_lower_deg <= row.worst_lower_deg < 0 < row.worst_upper_deg <= row.e_theta_upper_deg
assert row.e_theta_upper_deg - row.e_theta_lower_deg <= 1.1 * (row.worst_upper_deg - row.worst_lower_deg)
assert max(-row.e_theta_lower_deg, row.e_theta_upper_deg) <= row.e_theta_bound_deg + 1e-9
assert sampled.verdict is not Verdict.CERTIFIED
t0_exact = sampled.extra.get("t_star_exact_state")
assert t0_exact is not None and t0_exact < loop3.period
print(f"all assertions hold ({time.perf_counter() - T_START:.0f} s in all)")
