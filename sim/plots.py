"""Matplotlib figures of a simulation (Agg backend; PNG or SVG chosen by the file's extension)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hybrid.formation import CircleObstacle, Formation

from .batch import SimulationResult
from .metrics import controller_outputs

__all__ = ["plot_simulation", "plot_montecarlo", "save_figure"]

_COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path) -> None:
    """Save as PNG or SVG according to the suffix."""
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in {"png", "svg"}:
        from hybrid.errors import InputError

        raise InputError(f"{path}: plot file must end in .png or .svg")
    fig.savefig(path, format=fmt, dpi=120, bbox_inches="tight")


def _triangle(ax, x, y, th, size, color):
    pts = np.array([[1.0, 0.0], [-0.6, 0.5], [-0.6, -0.5]]) * size
    c, s = math.cos(th), math.sin(th)
    rot = pts @ np.array([[c, s], [-s, c]])
    ax.fill(rot[:, 0] + x, rot[:, 1] + y, color=color, alpha=0.8, lw=0)


def plot_simulation(result: SimulationResult, formation: Formation, path: str | Path, copy: int = 0) -> None:
    """Trajectories with poses (triangles), mode timeline, separations and bearings against the
    desired values of the controller in use, and EKF estimates against the truth."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(16, 9.5))
    times = result.times
    poses = result.poses[:, copy]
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
    for r, name in enumerate(result.robots):
        col = _COLORS[r % len(_COLORS)]
        ax.plot(poses[:, r, 0], poses[:, r, 1], color=col, lw=1, label=name)
        for k in range(0, len(times), every):
            _triangle(ax, poses[k, r, 0], poses[k, r, 1], poses[k, r, 2], 0.02 * span, col)
    for k in range(0, len(times), every):  # the formation's shape at the same instants
        ax.plot(np.append(poses[k, :, 0], poses[k, 0, 0]), np.append(poses[k, :, 1], poses[k, 0, 1]),
                color="0.7", lw=0.5, zorder=0)
    ax.set_aspect("equal")
    ax.set_title(f"{result.formation}: trajectories (poses every {times[every] - times[0]:.1f} s)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8)
    # -- mode timeline ------------------------------------------------------------------------------
    ax = axes[0, 1]
    codes = result.mode_index[:, copy]
    used = list(dict.fromkeys(int(c) for c in codes))
    pos = {c: n for n, c in enumerate(used)}
    ax.step(times, [pos[int(c)] for c in codes], where="post")
    ax.set_yticks(range(len(used)), [result.mode_names[c] for c in used])
    for hold in formation.simulation.disturbances:
        ax.axvspan(hold.start, hold.start + hold.duration, color="red", alpha=0.15)
    ax.set_title("formation mode (red: robot held)")
    ax.set_xlabel("t [s]")
    # -- separations and bearings of the controller in use ------------------------------------------
    ax_l, ax_p = axes[0, 2], axes[1, 0]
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
                target = ax_p if key == "psi" else ax_l
                scale = 180.0 / math.pi if key == "psi" else 1.0
                if key == "psi":  # draw on the branch of psi_d so that 180 deg does not jump to -180
                    series = desired + np.angle(np.exp(1j * (series - desired)))
                line, = target.plot(times, series * scale, lw=1, label=f"{cname}: {key}")
                target.axhline(desired * scale, color=line.get_color(), ls="--", lw=0.7)
    ax_l.set_title("separations (and obstacle distance) of the controller in use; dashed: desired")
    ax_l.set_xlabel("t [s]")
    ax_l.set_ylabel("[m]")
    ax_l.legend(fontsize=7)
    ax_p.set_title("bearings of the SBC in use; dashed: desired")
    ax_p.set_xlabel("t [s]")
    ax_p.set_ylabel("psi [deg]")
    if ax_p.lines:
        ax_p.legend(fontsize=7)
    # -- estimates vs truth -------------------------------------------------------------------------
    ax_v, ax_e = axes[1, 1], axes[1, 2]
    if result.estimates is not None:
        est, tru = result.estimates[:, copy], result.truth[:, copy]
        for p, (leader, follower) in enumerate(result.pairs):
            col = _COLORS[p % len(_COLORS)]
            ax_v.plot(times, est[:, p, 3], color=col, lw=0.8, label=f"{follower} est. v_{leader}")
            ax_v.plot(times, tru[:, p, 3], color=col, lw=0.8, ls="--")
            ax_v.plot(times, est[:, p, 4], color=col, lw=0.8, alpha=0.5, label=f"{follower} est. w_{leader}")
            ax_v.plot(times, tru[:, p, 4], color=col, lw=0.8, ls=":", alpha=0.5)
            err = np.angle(np.exp(1j * (est[:, p, 2] - tru[:, p, 2])))
            ax_e.plot(times, np.degrees(err), color=col, lw=0.8, label=f"{leader}->{follower}")
        ax_v.set_ylim(-1.5, 1.5)
        ax_e.set_ylim(-45, 45)
        ax_v.legend(fontsize=7)
        ax_e.legend(fontsize=7)
    ax_v.set_title("EKF: leader v, w estimated (solid) vs true (dashed/dotted)")
    ax_v.set_xlabel("t [s]")
    ax_e.set_title("EKF: relative heading error est - true [deg]")
    ax_e.set_xlabel("t [s]")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def plot_montecarlo(result, path: str | Path) -> None:
    """Per controller: initial states (first two coordinates) coloured by outcome, ideal and with
    the EKF, with the region's bounding box; and the distribution of EKF estimation errors."""
    plt = _pyplot()
    reports = result.reports
    fig, axes = plt.subplots(max(len(reports), 1), 3, figsize=(15, 4.2 * max(len(reports), 1)), squeeze=False)
    for row, rep in zip(axes, reports, strict=False):
        sc = rep.scatter
        x = sc["states"]
        scale = [180 / math.pi if n in ("psi", "e_theta") else 1.0 for n in rep.variables]
        for ax, key, title in ((row[0], "i", "true state"), (row[1], "e", "EKF in the loop")):
            ok = sc["valid"] & sc[f"reached_{key}"] & sc[f"stayed_{key}"]
            reached_only = sc["valid"] & sc[f"reached_{key}"] & ~sc[f"stayed_{key}"]
            miss = sc["valid"] & ~sc[f"reached_{key}"]
            for mask, colour, label in ((ok, "tab:green", "stayed & reached"), (reached_only, "tab:orange",
                                        "reached (left region)"), (miss, "tab:red", "missed goal")):
                ax.scatter(x[mask, 0] * scale[0], x[mask, 1] * scale[1], s=4, c=colour, label=label)
            if "box" in sc:
                lo, hi = sc["box"]
                ax.add_patch(plt.Rectangle((lo[0] * scale[0], lo[1] * scale[1]), (hi[0] - lo[0]) * scale[0],
                                           (hi[1] - lo[1]) * scale[1], fill=False, ls="--", color="k",
                                           label=f"region ({'certified' if rep.certified else 'box'})"))
            ax.set_xlabel(rep.variables[0] + (" [deg]" if scale[0] != 1 else ""))
            ax.set_ylabel(rep.variables[1] + (" [deg]" if scale[1] != 1 else ""))
            ax.set_title(f"{rep.controller} ({rep.kind}), {title}")
            ax.legend(fontsize=7, markerscale=3)
        err = sc["err_e"][sc["valid"]]
        if len(err):
            row[2].hist(np.degrees(err[:, 2]), bins=40, alpha=0.6, label="|heading error| [deg]")
            row[2].hist(err[:, 0] * 100, bins=40, alpha=0.6, label="|v error| [cm/s]")
            row[2].hist(err[:, 1] * 100, bins=40, alpha=0.6, label="|w error| [crad/s]")
            row[2].legend(fontsize=7)
        row[2].set_title(f"{rep.controller}: EKF errors over the last second")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
