"""Matplotlib figures of a simulation and of a Monte Carlo campaign (Agg backend; PNG or SVG by extension).

Conventions every figure keeps: one physical unit per axis, named in its label; angles wrapped (a
bearing is drawn in the 360-degree window that keeps its desired value away from the edges, and the
line is broken where it wraps instead of drawn across); limits chosen from the data's bulk, and when
samples fall outside, the axis says how many and how far; the Okabe-Ito colour-blind-safe palette,
with line styles and markers that still tell the series apart in grey scale; the mode axis lists every
mode of the config, visited or not; a hold is shaded and named only when the config has one.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from hybrid.errors import InputError
from hybrid.formation import CircleObstacle, Formation

from .batch import SimulationResult
from .kinds import sim_kind
from .metrics import controller_outputs

__all__ = ["plot_simulation", "plot_montecarlo", "save_figure", "figure_bytes", "simulation_figure",
           "montecarlo_figure", "montecarlo_plot_bytes", "run_montecarlo_figure", "run_montecarlo_plot_bytes",
           "wrap_degrees", "PALETTE"]

#: Okabe & Ito's colour-blind-safe palette
PALETTE = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442", "#000000")
_COLORS = PALETTE  # the name older code used


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _figure_format(path: str | Path) -> str:
    fmt = Path(path).suffix.lower().lstrip(".")
    if fmt not in {"png", "svg"}:
        raise InputError(f"{path}: plot file must end in .png or .svg")
    return fmt


def save_figure(fig, path: str | Path) -> None:
    """Save as PNG or SVG according to the suffix."""
    fig.savefig(Path(path), format=_figure_format(path), dpi=120, bbox_inches="tight")


def figure_bytes(fig, path: str | Path) -> bytes:
    """The file :func:`save_figure` would write to ``path`` (PNG or SVG by its suffix), as bytes: for a
    caller that writes it atomically."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format=_figure_format(path), dpi=120, bbox_inches="tight")
    return buffer.getvalue()


def wrap_degrees(values_deg: np.ndarray, centre_deg: float | tuple[float, float]) -> np.ndarray:
    """Angles in a 360-degree window: ``(lo, hi)`` given, or the one that keeps ``centre_deg`` far from its
    edges ([0, 360) when the centre is within 90 degrees of 180, else (-180, 180]); a wrap jump becomes a
    gap (NaN) instead of a line across the axis."""
    window = centre_deg if isinstance(centre_deg, tuple) else _window(centre_deg)
    if window[0] == 0.0:
        wrapped = np.mod(values_deg, 360.0)
    else:
        wrapped = np.mod(values_deg + 180.0, 360.0) - 180.0
    out = np.array(wrapped, dtype=float)
    if out.ndim == 1 and out.size > 1:
        jumps = np.flatnonzero(np.abs(np.diff(out)) > 180.0)
        out[jumps + 1] = np.nan
    return out


def _window(*centres_deg: float) -> tuple[float, float]:
    """[0, 360) unless every centre is nearer 0 than 180 degrees, then (-180, 180]."""
    if centres_deg and all(abs(math.remainder(c, 360.0)) < 90.0 for c in centres_deg):
        return (-180.0, 180.0)
    return (0.0, 360.0)


def _robust_limits(ax, arrays, unit: str, pad: float = 0.15, symmetric: bool = False) -> None:
    """Limits from the 0.5-99.5 percentiles of the data (spikes do not squash the rest); when some samples
    fall outside, a note on the axis says how many and their extreme, so nothing is clipped silently."""
    data = np.concatenate([np.ravel(np.asarray(a, dtype=float)) for a in arrays]) if arrays else np.array([])
    data = data[np.isfinite(data)]
    if data.size == 0:
        return
    lo, hi = np.percentile(data, [0.5, 99.5])
    full_lo, full_hi = float(data.min()), float(data.max())
    span = hi - lo
    if span <= 0:
        span = max(abs(hi), 1e-3)
    lo, hi = lo - pad * span, hi + pad * span
    if symmetric:
        m = max(abs(lo), abs(hi))
        lo, hi = -m, m
    if full_lo >= lo and full_hi <= hi:  # everything fits: the plain extent, padded
        return
    ax.set_ylim(lo, hi)
    n_out = int(np.sum((data < lo) | (data > hi)))
    ax.annotate(f"{n_out} of {data.size} samples off-scale (range {full_lo:.3g} to {full_hi:.3g} {unit})",
                xy=(0.01, 0.01), xycoords="axes fraction", fontsize=7, color="0.25",
                bbox={"fc": "white", "ec": "0.7", "alpha": 0.85})


def _triangle(ax, x, y, th, size, color):
    pts = np.array([[1.0, 0.0], [-0.6, 0.5], [-0.6, -0.5]]) * size
    c, s = math.cos(th), math.sin(th)
    rot = pts @ np.array([[c, s], [-s, c]])
    ax.fill(rot[:, 0] + x, rot[:, 1] + y, color=color, alpha=0.8, lw=0)


def _shade_holds(ax, formation: Formation, label: bool, end: float = math.inf) -> None:
    holds = [h for h in formation.simulation.disturbances if h.start < end]
    for n, hold in enumerate(holds):
        ax.axvspan(hold.start, hold.start + hold.duration, color="0.5", alpha=0.2,
                   label=f"{hold.robot} held" if label and n == 0 else None)


def simulation_figure(result: SimulationResult, formation: Formation, copy: int = 0):
    """The simulation figure (see :func:`plot_simulation`); returns the matplotlib Figure."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 3, figsize=(17, 13))
    times = result.times
    poses = result.poses[:, copy]
    held = any(h.start < times[-1] for h in formation.simulation.disturbances)  # a hold inside this run
    # -- trajectories -------------------------------------------------------------------------------
    ax = axes[0, 0]
    for ob in formation.obstacles:
        if isinstance(ob, CircleObstacle):
            ax.add_patch(plt.Circle(ob.center, ob.radius, color="0.4", alpha=0.6))
        else:
            ax.add_patch(plt.Polygon(ob.vertices, closed=True, color="0.4", alpha=0.6))
        ax.annotate(ob.name, ob.center if isinstance(ob, CircleObstacle) else ob.vertices[0], fontsize=8)
    span = np.ptp(poses[..., :2].reshape(-1, 2), axis=0).max() or 1.0
    every = max(1, len(times) // 12)
    styles = ("-", "--", "-.", ":")
    for r, name in enumerate(result.robots):
        col = PALETTE[r % len(PALETTE)]
        ax.plot(poses[:, r, 0], poses[:, r, 1], color=col, lw=1, ls=styles[r % len(styles)], label=name)
        for k in range(0, len(times), every):
            _triangle(ax, poses[k, r, 0], poses[k, r, 1], poses[k, r, 2], 0.02 * span, col)
    for k in range(0, len(times), every):  # the formation's shape at the same instants
        ax.plot(np.append(poses[k, :, 0], poses[k, 0, 0]), np.append(poses[k, :, 1], poses[k, 0, 1]),
                color="0.7", lw=0.5, zorder=0)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{result.formation}: trajectories (poses every {times[every] - times[0]:.1f} s)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8)
    # -- mode timeline: every mode of the config on the axis ---------------------------------------
    ax = axes[0, 1]
    order = [m.name for m in formation.modes] + [m for m in result.mode_names
                                                 if m not in {q.name for q in formation.modes}]
    level = np.array([order.index(m) for m in result.mode_names])
    ax.step(times, level[result.mode_index[:, copy]], where="post", color=PALETTE[0])
    ax.set_yticks(range(len(order)), order)  # in the config's order
    ax.set_ylim(-0.5, len(order) - 0.5)
    _shade_holds(ax, formation, label=True, end=times[-1])
    ax.set_title("formation mode" + (" (shaded: a robot held still)" if held else ""))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("mode")
    if held:
        ax.legend(fontsize=7, loc="upper right")
    # -- separations [m] and bearings [deg] of the controller in use --------------------------------
    ax_l, ax_p = axes[0, 2], axes[1, 0]
    l_data, n_line = [], 0
    bearings_desired = [math.degrees(b) for pal in result.palettes for c in pal
                        for b in sim_kind(formation.controller(c)).bearing_set_points(formation.controller(c))]
    window = _window(*bearings_desired)  # one window for every bearing on the axis
    for f in range(len(result.followers)):
        active = result.active[:, copy, f]
        for c_idx, cname in enumerate(result.palettes[f]):
            outs = controller_outputs(result, formation, cname)
            in_use = active == c_idx
            if not outs or not in_use.any():
                continue
            for key, value in outs.items():
                if key.endswith("_d"):
                    continue
                series = np.where(in_use, value[:, copy], np.nan)
                desired = outs[key + "_d"]
                col = PALETTE[n_line % len(PALETTE)]
                n_line += 1
                if key == "psi":
                    d_deg = math.degrees(desired)
                    ax_p.plot(times, wrap_degrees(np.degrees(series), window), color=col, lw=1,
                              label=f"{cname}: psi")
                    ax_p.axhline(wrap_degrees(np.array([d_deg]), window)[0], color=col, ls="--", lw=0.8)
                    ax_p.set_ylim(*window)
                else:
                    ax_l.plot(times, series, color=col, lw=1, label=f"{cname}: {key}")
                    ax_l.axhline(desired, color=col, ls="--", lw=0.8)
                    l_data.append(series)
    _robust_limits(ax_l, l_data, "m")
    ax_l.set_title("separations (and obstacle distance) of the controller in use; dashed: desired", fontsize=10)
    ax_l.set_xlabel("t [s]")
    ax_l.set_ylabel("distance [m]")
    if ax_l.lines:
        ax_l.legend(fontsize=7)
    ax_p.set_title("bearings of the SBC in use (wrapped); dashed: desired", fontsize=10)
    ax_p.set_xlabel("t [s]")
    ax_p.set_ylabel("psi [deg]")
    if ax_p.lines:
        ax_p.legend(fontsize=7)
    # -- EKF: v [m/s], w [rad/s], heading error [deg], each on its own axis ------------------------
    ax_v, ax_w, ax_e = axes[1, 1], axes[1, 2], axes[2, 0]
    if result.estimates is not None:
        est, tru = result.estimates[:, copy], result.truth[:, copy]
        v_data, w_data, e_data = [], [], []
        for p, (leader, follower) in enumerate(result.pairs):
            col = PALETTE[p % len(PALETTE)]
            ax_v.plot(times, est[:, p, 3], color=col, lw=0.9, label=f"{follower}'s estimate of v_{leader}")
            ax_v.plot(times, tru[:, p, 3], color=col, lw=0.9, ls="--")
            ax_w.plot(times, est[:, p, 4], color=col, lw=0.9, label=f"{follower}'s estimate of w_{leader}")
            ax_w.plot(times, tru[:, p, 4], color=col, lw=0.9, ls="--")
            err = np.degrees(np.angle(np.exp(1j * (est[:, p, 2] - tru[:, p, 2]))))
            ax_e.plot(times, err, color=col, lw=0.8, label=f"{leader}->{follower}")
            v_data += [est[:, p, 3], tru[:, p, 3]]
            w_data += [est[:, p, 4], tru[:, p, 4]]
            e_data.append(err)
        _robust_limits(ax_v, v_data, "m/s")
        _robust_limits(ax_w, w_data, "rad/s")
        _robust_limits(ax_e, e_data, "deg", symmetric=True)
        for a in (ax_v, ax_w, ax_e):
            a.legend(fontsize=7)
    ax_v.set_title("EKF: leader speed, estimated (solid) vs true (dashed)", fontsize=10)
    ax_v.set_ylabel("v [m/s]")
    ax_w.set_title("EKF: leader turn rate, estimated (solid) vs true (dashed)", fontsize=10)
    ax_w.set_ylabel("w [rad/s]")
    ax_e.set_title("EKF: relative heading error, estimate - true", fontsize=10)
    ax_e.set_ylabel("heading error [deg]")
    # -- the inputs applied, against the robots' limits ---------------------------------------------
    ax_cv, ax_cw = axes[2, 1], axes[2, 2]
    if result.controls is not None:
        ctl = result.controls[:, copy]
        cv, cw = [], []
        for r, name in enumerate(result.robots):
            col = PALETTE[r % len(PALETTE)]
            ax_cv.plot(times, ctl[:, r, 0], color=col, lw=0.8, ls=styles[r % len(styles)], label=name)
            ax_cw.plot(times, ctl[:, r, 1], color=col, lw=0.8, ls=styles[r % len(styles)], label=name)
            cv.append(ctl[:, r, 0])
            cw.append(ctl[:, r, 1])
            robot = formation.robot(name)
            for lim, a in ((robot.v_max, ax_cv), (robot.w_max, ax_cw)):
                if lim:
                    a.axhline(lim, color=col, ls=":", lw=0.8)
                    a.axhline(-lim, color=col, ls=":", lw=0.8)
        _robust_limits(ax_cv, cv, "m/s")
        _robust_limits(ax_cw, cw, "rad/s", symmetric=True)
        ax_cv.legend(fontsize=7)
        ax_cw.legend(fontsize=7)
    ax_cv.set_title("speed applied (dotted: the robot's limit)", fontsize=10)
    ax_cv.set_ylabel("v [m/s]")
    ax_cw.set_title("turn rate applied (dotted: the robot's limit)", fontsize=10)
    ax_cw.set_ylabel("w [rad/s]")
    for a in (ax_l, ax_p, ax_v, ax_w, ax_e, ax_cv, ax_cw):
        a.set_xlabel("t [s]")
        _shade_holds(a, formation, label=False, end=times[-1])
    fig.tight_layout()
    return fig


def plot_simulation(result: SimulationResult, formation: Formation, path: str | Path, copy: int = 0) -> None:
    """Trajectories with poses (triangles), the mode timeline (every mode), separations [m] and wrapped
    bearings [deg] against the desired values of the controller in use, the EKF's leader speed [m/s],
    turn rate [rad/s] and heading error [deg] against the truth, and the inputs applied against the limits."""
    plt = _pyplot()
    fig = simulation_figure(result, formation, copy)
    save_figure(fig, path)
    plt.close(fig)


_OUTCOMES = (("stayed & reached", PALETTE[0], "o"), ("reached (left region)", PALETTE[1], "^"),
             ("missed goal", PALETTE[3], "x"))


def montecarlo_figure(result):
    """The Monte Carlo figure (see :func:`plot_montecarlo`); returns the matplotlib Figure."""
    plt = _pyplot()
    reports = result.reports
    fig, axes = plt.subplots(max(len(reports), 1), 3, figsize=(15, 4.4 * max(len(reports), 1)), squeeze=False)
    for row, rep in zip(axes, reports, strict=False):
        sc = rep.scatter
        x = sc["states"]
        scale = [180 / math.pi if n in ("psi", "e_psi", "e_theta") else 1.0 for n in rep.variables]
        units = ["deg" if s != 1.0 else "m" for s in scale]
        hidden = [n for n in rep.variables[2:]]
        for ax, key, title in ((row[0], "i", "true state"), (row[1], "e", "EKF in the loop")):
            ok = sc["valid"] & sc[f"reached_{key}"] & sc[f"stayed_{key}"]
            reached_only = sc["valid"] & sc[f"reached_{key}"] & ~sc[f"stayed_{key}"]
            miss = sc["valid"] & ~sc[f"reached_{key}"]
            for mask, (label, colour, marker) in zip((ok, reached_only, miss), _OUTCOMES, strict=True):
                ax.scatter(x[mask, 0] * scale[0], x[mask, 1] * scale[1], s=8, c=colour, marker=marker, label=label)
            if "box" in sc:
                lo, hi = sc["box"]
                ax.add_patch(plt.Rectangle((lo[0] * scale[0], lo[1] * scale[1]), (hi[0] - lo[0]) * scale[0],
                                           (hi[1] - lo[1]) * scale[1], fill=False, ls="--", color="k",
                                           label=f"region ({'certified' if rep.certified else 'box'})"))
            ax.set_xlabel(f"{rep.variables[0]} [{units[0]}]")
            ax.set_ylabel(f"{rep.variables[1]} [{units[1]}]")
            note = f"\nprojection: {', '.join(hidden)} not shown" if hidden else ""
            ax.set_title(f"{rep.controller} ({rep.kind}), {title}{note}", fontsize=10)
            ax.legend(fontsize=7, markerscale=2)
        err = sc["err_e"][sc["valid"]]
        if len(err):
            row[2].hist(np.degrees(err[:, 2]), bins=40, color=PALETTE[0], alpha=0.8)
            text = (f"RMS |v error| = {np.sqrt(np.mean(err[:, 0] ** 2)):.3g} m/s\n"
                    f"RMS |w error| = {np.sqrt(np.mean(err[:, 1] ** 2)):.3g} rad/s")
            row[2].annotate(text, xy=(0.97, 0.97), xycoords="axes fraction", ha="right", va="top", fontsize=8,
                            bbox={"fc": "white", "ec": "0.7"})
        row[2].set_xlabel("|heading error| [deg]")
        row[2].set_ylabel("runs")
        row[2].set_title(f"{rep.controller}: EKF heading error over the last second", fontsize=10)
    fig.tight_layout()
    return fig


def plot_montecarlo(result, path: str | Path) -> None:
    """Per controller: initial states (projected on the first two coordinates, in their own units) marked by
    outcome, ideal and with the EKF, with the region's box; and the EKF heading errors [deg] (speed and turn
    rate errors as RMS numbers in their units)."""
    plt = _pyplot()
    fig = montecarlo_figure(result)
    save_figure(fig, path)
    plt.close(fig)


def montecarlo_plot_bytes(result, path: str | Path) -> bytes:
    """The file :func:`plot_montecarlo` would write to ``path``, as bytes (for an atomic write)."""
    plt = _pyplot()
    fig = montecarlo_figure(result)
    try:
        return figure_bytes(fig, path)
    finally:
        plt.close(fig)


def run_montecarlo_figure(result):
    """The whole-run Monte Carlo figure: outcome counts per variant (ideal, EKF) and the histogram of every
    run's smallest separation margin [m] (0: two robots at ``r_i + r_j + clearance``)."""
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.4))
    keys = [k for k in ("ideal", "ekf") if k in result.summary]
    labels = ("reached the goal", "certified side", "separation kept")
    width = 0.8 / max(len(keys), 1)
    for k, key in enumerate(keys):
        s = result.summary[key]
        counts = [s["reached"], s["side"], s["separation"]]
        xs = np.arange(3) + (k - (len(keys) - 1) / 2) * width
        left.bar(xs, counts, width, color=PALETTE[k], hatch=("", "//")[k % 2], edgecolor="k",
                 label=f"{'true state' if key == 'ideal' else 'EKF in the loop'} ({s['runs']} runs)")
        for x, c in zip(xs, counts, strict=True):
            left.annotate(str(c), (x, c), ha="center", va="bottom", fontsize=8)
    left.set_xticks(np.arange(3), labels)
    left.set_ylabel("runs")
    left.set_title(f"whole-run outcomes (run claim {'CERTIFIED' if result.certified else 'not certified'})",
                   fontsize=10)
    left.legend(fontsize=8)
    margins = {key: np.array([r["min_separation_margin"] for r in result.runs if r["ekf"] == (key == "ekf")])
               for key in keys}
    finite = np.concatenate([m[np.isfinite(m)] for m in margins.values()] or [np.zeros(0)])
    edges = np.histogram_bin_edges(finite, bins=40) if len(finite) else 40  # one set of bins for both variants
    for k, key in enumerate(keys):
        m = margins[key][np.isfinite(margins[key])]
        if len(m):
            right.hist(m, bins=edges, color=PALETTE[k], alpha=0.6, histtype="stepfilled", edgecolor="k",
                       hatch=("", "//")[k % 2], label="true state" if key == "ideal" else "EKF in the loop")
    right.axvline(0.0, color="k", ls="--", label="required distance")
    right.set_xlabel("smallest separation margin over the run [m]")
    right.set_ylabel("runs")
    right.set_title("closest approach of any two robots, minus r_i + r_j + clearance", fontsize=10)
    right.legend(fontsize=8)
    fig.tight_layout()
    return fig


def run_montecarlo_plot_bytes(result, path: str | Path) -> bytes:
    """:func:`run_montecarlo_figure` as the bytes of a PNG or SVG file (by ``path``'s suffix)."""
    plt = _pyplot()
    fig = run_montecarlo_figure(result)
    try:
        return figure_bytes(fig, path)
    finally:
        plt.close(fig)
