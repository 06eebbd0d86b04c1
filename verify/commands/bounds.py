"""``verify bounds CONFIG``: Theorems 2.1 and 2.2 as certified numbers, with a sweep and the worst cases."""

from __future__ import annotations

import math
from dataclasses import asdict

from hybrid.provenance import versions

from ._common import Progress, add_config_argument, check_output_file, load, write_json_atomic


def add_parser(subparsers):
    p = subparsers.add_parser(
        "bounds", help="certified orientation bounds and admissible initial orientations (Theorems 2.1, 2.2)",
        description="For the config's V_min, V_max, W_max, gains and d: the certified bound on the internal "
                    "dynamics' orientation error, the admissible initial relative orientation (c1 for SBC, c2 for "
                    "SSC) beside the paper's assumption, the worst case found by the vertex scan (how tight), and "
                    "a sweep of the bound over V_min and W_max for each SBC led by the reference robot.")
    add_config_argument(p)
    p.add_argument("--json", metavar="FILE", help="write the rows and the sweep as JSON")
    p.add_argument("--plot", metavar="FILE", help="plot the sweep (PNG or SVG)")
    p.add_argument("--sweep", type=int, default=5, metavar="N", help="sweep points per axis (default 5, 0: none)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    return p


def _fmt(x, spec=".3f"):
    return "-" if x is None else format(x, spec)


def _grid(lo: float, hi: float, n: int) -> list[float]:
    """``n`` evenly spaced values from ``lo`` to ``hi``, rounded to 12 significant digits (no float noise)."""
    if n == 1:
        return [float(f"{lo:.12g}")]
    return [float(f"{lo + (hi - lo) * k / (n - 1):.12g}") for k in range(n)]


def run(args) -> int:
    import numpy as np  # noqa: F401  (heavy imports only once the verb runs)

    from verify.bounds import controller_bounds, reference_led, sweep_sbc

    formation = load(args.config)
    check_output_file(args.plot, "--plot", (".png", ".svg"))
    check_output_file(args.json, "--json")
    with Progress(quiet=args.quiet) as progress:
        rows = controller_bounds(formation, progress=progress)
        a = formation.assumptions
        print(f"assumptions: V_min={a.V_min:g} V_max={a.V_max:g} W_max={a.W_max:g} c1={a.c1:g} c2={a.c2:g} "
              f"eps1={a.eps1:g} eps2={math.degrees(a.eps2):g} deg")
        print(f"  {'controller':10s} {'kind':4s} {'bound [deg]':>11s} {'worst found':>11s} {'c*':>7s} "
              f"{'c* limit':>8s} {'paper c':>7s}  verdict")
        for r in rows:
            print(f"  {r.controller:10s} {r.kind:4s} {_fmt(r.e_theta_bound_deg):>11s} {_fmt(r.worst_found_deg):>11s} "
                  f"{_fmt(r.admissible_c, '.4f'):>7s} {_fmt(r.admissible_worst_c, '.4f'):>8s} {r.paper_c:7g}  "
                  f"{r.holds}: {r.condition}")
        for r in rows:
            if r.e_theta_lower_deg is not None:
                print(f"  {r.controller:10s} two-sided band [{r.e_theta_lower_deg:.3f}, {r.e_theta_upper_deg:.3f}] deg "
                      f"(certified), worst case found [{r.worst_lower_deg:.3f}, {r.worst_upper_deg:.3f}] deg")
        sweeps = {}
        if args.sweep > 0:
            vs = _grid(a.V_min * 0.5, a.V_min * 1.5, args.sweep)
            ws = _grid(0.0, max(a.W_max, 1e-3) * 2.0, args.sweep)
            for ctrl in reference_led(formation):
                progress(f"sweeping {ctrl.name} over V_min x W_max ({args.sweep} x {args.sweep})")
                sweeps[ctrl.name] = {"V_min": vs, "W_max": ws, "bound_deg": sweep_sbc(formation, ctrl, vs, ws).tolist()}
    if args.plot and sweeps:
        _plot(sweeps, args.plot, a)
    if args.json:
        # a bound that is not certified is null (strict JSON has no NaN)
        data = {"config": args.config, "rows": [_row_json(r) for r in rows], "sweeps": sweeps, "versions": versions()}
        write_json_atomic(args.json, data, kind="bounds")
    return 0


def _row_json(r):
    d = asdict(r)
    d["verdict"] = r.verdict.name
    return d


def _plot(sweeps, path, a):
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(sweeps)
    fig, axes = plt.subplots(1, n, figsize=(4.8 * n, 4), squeeze=False)
    for ax, (name, s) in zip(axes[0], sweeps.items(), strict=True):
        z = np.array(s["bound_deg"], dtype=float)
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis",
                       extent=[s["W_max"][0], s["W_max"][-1], s["V_min"][0], s["V_min"][-1]])
        ax.plot([a.W_max], [a.V_min], "r*", ms=12, label="config")
        ax.set_xlabel("W_max [rad/s]")
        ax.set_ylabel("V_min [m/s]")
        ax.set_title(f"{name}: certified |e_theta| bound\n(white: none certified)")
        fig.colorbar(im, ax=ax, label="certified |e_theta| bound [deg]")
        ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
