"""The robustness map of a sweep: where in parameter space the required certificates hold.

The first two axes of the sweep are the panels' x and y, the third (if any) gives one panel per value
(grid) or per third of its range (random design). A cell's colour is the number of required
certificates CERTIFIED there, from red (none) to green (all: the composition is certified); grey
crosses are points whose config is invalid, black ones points whose check failed with an error. A
bold frame marks a certified composition; a grid cell also shows one mark per required prepares
relation (certified, refuted, inconclusive).
With more than three axes each cell shows the worst point over the axes not drawn.
"""

from __future__ import annotations

import io
from collections import defaultdict
from pathlib import Path

import numpy as np

from hybrid.errors import InputError
from verify.files import atomic_write_bytes

from .output import required_ids

_MARK = {"CERTIFIED": "\u2713", "REFUTED": "\u2717", "INCONCLUSIVE": "?"}

__all__ = ["plot_robustness_map"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # files only: never open a window (workers, CI, ssh)
    import matplotlib.pyplot as plt

    return plt


def _score(point) -> float:
    """Required certificates CERTIFIED; -1 invalid config, -2 error (sorted below every verdict)."""
    if point.status == "invalid":
        return -1.0
    if point.status == "error":
        return -2.0
    return float(point.count("CERTIFIED", True))


def _panels(result, axes):
    """(title, points) per panel: one per value of the third axis (grid) or per third of its range."""
    points = result.points
    if len(axes) < 3:
        return [("", list(points))]
    third = axes[2]
    if third.values is not None:
        return [(f"{third.name} = {v:.6g}", [p for p in points if p.value(third.name) == v]) for v in third.values]
    values = np.array([p.value(third.name) for p in points])
    edges = np.quantile(values, [0, 1 / 3, 2 / 3, 1]) if len(values) >= 3 else np.array([values.min(), values.max()])
    out = []
    for k in range(len(edges) - 1):
        lo, hi = edges[k], edges[k + 1]
        last = k == len(edges) - 2
        members = [p for p in points if lo <= p.value(third.name) < hi or (last and p.value(third.name) == hi)]
        out.append((f"{third.name} in [{lo:.4g}, {hi:.4g}]", members))
    return out


def plot_robustness_map(result, path: str | Path) -> Path:
    """Draw the map of a :class:`verify.crosscheck.sweep.SweepResult` into ``path`` (PNG or SVG by its suffix).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    InputError
        If the suffix is neither ``.png`` nor ``.svg``.
    """
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in {"png", "svg"}:
        raise InputError(f"{path}: plot file must end in .png or .svg")
    plt = _pyplot()
    from matplotlib.colors import BoundaryNorm, ListedColormap

    design = result.design
    axes = list(design.axes[:3])
    hidden = [ax.name for ax in design.axes[3:]]
    totals = [p.required_total for p in result.points if p.status == "ok"]
    n_req = max(totals) if totals else 0
    # cividis: colour-blind safe and monotone in lightness (red-green maps are not)
    greens = plt.get_cmap("cividis")(np.linspace(0.05, 0.95, n_req + 1)) if n_req else plt.get_cmap("cividis")([0.95])
    cmap = ListedColormap(greens)
    norm = BoundaryNorm(np.arange(-0.5, n_req + 1.5), cmap.N)
    grid = design.kind == "grid"

    # the required prepares relations, shown per grid cell as one mark each (legend under the figure)
    prepares = [rid for rid in required_ids(result.points) if rid.startswith("prepares/")]
    panels = _panels(result, axes)
    fig, grid_axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels) + 1.2, 4.0), squeeze=False,
                                  sharey=True)
    x_axis = axes[0]
    y_axis = axes[1] if len(axes) > 1 else None
    for ax, (title, members) in zip(grid_axes[0], panels, strict=True):
        # worst point per cell: a cell is only as robust as the worst combination of the hidden axes
        cells: dict[tuple[float, float], list] = defaultdict(list)
        for p in members:
            cells[(p.value(x_axis.name), p.value(y_axis.name) if y_axis else 0.0)].append(p)
        for (x, y), group in cells.items():
            worst = min(group, key=_score)
            score = _score(worst)
            if grid:
                xi = x_axis.values.index(x)
                yi = y_axis.values.index(y) if y_axis else 0
                pos = (xi, yi)
            else:
                pos = (x, y)
            if score < 0:
                ax.scatter(*pos, marker="x", s=120 if grid else 40, color="0.55" if score == -1 else "black",
                           zorder=3)
                continue
            color = cmap(norm(score))
            certified = bool(worst.ok)
            if grid:
                ax.add_patch(plt.Rectangle((pos[0] - 0.5, pos[1] - 0.5), 1, 1, facecolor=color, edgecolor="white"))
                if certified:  # a bold frame: the composition itself is certified here
                    ax.add_patch(plt.Rectangle((pos[0] - 0.44, pos[1] - 0.44), 0.88, 0.88, fill=False,
                                               edgecolor="black", linewidth=1.6, zorder=2))
                verdicts = {rid: v for rid, v, _, _ in worst.rows}
                marks = "".join(_MARK.get(verdicts.get(rid), "-") for rid in prepares)
                text = f"{int(score)}/{worst.required_total}" + (f"\n{marks}" if marks else "")
                ax.text(*pos, text, ha="center", va="center", fontsize=7,
                        fontweight="bold" if certified else "normal")
            else:
                ax.scatter(*pos, s=70 if certified else 50, color=color, edgecolor="black" if certified else "0.4",
                           linewidth=1.6 if certified else 0.5, zorder=3)
        if grid:
            ax.set_xlim(-0.5, len(x_axis.values) - 0.5)
            ax.set_xticks(range(len(x_axis.values)), [f"{v:.4g}" for v in x_axis.values])
            ny = len(y_axis.values) if y_axis else 1
            ax.set_ylim(-0.5, ny - 0.5)
            ax.set_yticks(range(ny), [f"{v:.4g}" for v in y_axis.values] if y_axis else [""])
        else:
            ax.grid(alpha=0.3)
            if x_axis.scale == "log":
                ax.set_xscale("log")
            if y_axis is not None and y_axis.scale == "log":
                ax.set_yscale("log")
        if title:
            ax.set_title(title, fontsize=10)
    grid_axes[0][0].set_ylabel(_label(y_axis) if y_axis else "")
    fig.supxlabel(_label(x_axis), fontsize=10)
    if prepares and grid:
        names = ", ".join(rid.split("/", 2)[2].replace(">", " > ") for rid in prepares)
        fig.text(0.5, -0.06, f"cell: required certified / required; marks: {names} "
                             "(\u2713 certified, \u2717 refuted, ? inconclusive); bold frame: composition certified",
                 ha="center", fontsize=8)
    mappable = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    bar = fig.colorbar(mappable, ax=grid_axes[0].tolist(), ticks=range(n_req + 1), fraction=0.04, pad=0.02)
    bar.set_label(f"required certificates CERTIFIED (of {n_req})")
    heading = (f"{design.name}: {len(result.points)} points, composition CERTIFIED at {result.certified}"
               f"{f', {result.invalid} invalid config (grey x)' if result.invalid else ''}"
               f"{f', {result.failed} failed (black x)' if result.failed else ''}")
    if hidden:
        heading += f"; worst over {', '.join(hidden)}"
    fig.suptitle(heading, fontsize=11)
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=120, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def _label(axis) -> str:
    return f"{axis.name}  ({', '.join(axis.patterns)})"
