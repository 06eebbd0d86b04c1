"""Generate ``docs/results.md`` from the computations themselves (no hand-typed numbers).

One command (from the repository root, ~1.5 min on one core)::

    .venv/bin/python scripts/readme_results.py               # writes docs/results.md
    .venv/bin/python scripts/readme_results.py --check       # exit 1 if docs/results.md is stale
    .venv/bin/python scripts/readme_results.py -o FILE        # write elsewhere

Sections: the claims table of the paper (``hybrid.claims.build_claims`` on examples/three_robots.yaml),
the composition table (``verify.composition.check_composition`` with the switched-stability verdicts),
Theorem 2.1's certified bound for the Fig. 8 controller (``verify.bounds.controller_bounds``), and the
reproduced figures in ``docs/figures/`` with their final separations (``sim.batch.simulate``). Timings
and versions are left out so that the file only changes when a result does.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid.claims import build_claims  # noqa: E402
from hybrid.config import load_config  # noqa: E402

THREE = "examples/three_robots.yaml"
SBC_EXPERIMENT = "examples/sbc_experiment.yaml"
FIGURES = {"fig6_three_robots.png": ("Fig. 6: three robots, mode switching and obstacle avoidance", THREE),
           "fig8_sbc_experiment.png": ("Fig. 8: separation-bearing control with a manual hold", SBC_EXPERIMENT)}


def _cell(text, n: int | None = None) -> str:
    text = " ".join(str(text).split()).replace("|", "\\|")
    return text if n is None or len(text) <= n else text[: n - 1] + "…"


def _deg(x) -> str:
    return "-" if x is None else f"{math.degrees(x):.2f}"


def claims_section(formation) -> list[str]:
    claims = build_claims(formation)
    counts = {v: sum(1 for c in claims if c.verdict == v) for v in ("confirmed", "refuted", "conditional")}
    out = ["## The paper's claims", "",
           f"`verify derive {THREE}`: {len(claims)} claims, " + ", ".join(f"{n} {v}" for v, n in counts.items())
           + ". Every printed formula is compared with the sympy derivation; *refuted* comes with a "
           "counterexample, *conditional* with the condition (`notebooks/01_derivations.py`).", "",
           "| id | verdict | statement | condition or counterexample |", "| --- | --- | --- | --- |"]
    out += [f"| `{c.id}` | **{c.verdict}** | {_cell(c.statement)} | {_cell(c.condition_or_counterexample, 400)} |"
            for c in claims]
    return out


def composition_section(formation) -> list[str]:
    from verify.composition import CompositionOptions, check_composition

    report = check_composition(formation, THREE, CompositionOptions(seed=formation.seed))
    required = set(report.required_pairs)
    n_req = sum(1 for r in report.rows if r.required)
    n_ok = sum(1 for r in report.rows if r.required and r.verdict == "CERTIFIED")
    out = ["## Sequential composition of the three-robot example", "",
           f"`verify check-composition {THREE}`: switching rules "
           f"{'complete and disjoint' if report.guards.ok else 'with issues'}; required certificates "
           f"{n_ok}/{n_req} CERTIFIED; composition **{'CERTIFIED' if report.ok else 'NOT CERTIFIED'}** "
           "(`notebooks/04_composition.py`; regression baseline `tests/certificates/three_robots.json`).", "",
           "### Controllers", "",
           "| controller | kind | verdict | domain: abs(e_l) [m] | abs(e_psi) [deg] | abs(e_theta) [deg] | "
           "goal: abs(e_theta) [deg] | worst case found [deg] |",
           "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in report.controllers.values():
        d, g, sc = r.domain, r.goal, r.scans.get("goal")
        verdict = r.verdict.name + (f" ({_cell(r.reason)})" if r.reason and not d else "")
        out.append(f"| {r.controller} | {r.kind} | {verdict} | {f'{d.e_l:.3f}' if d else '-'} | "
                   f"{_deg(d.e_psi) if d else '-'} | {_deg(d.e_theta_bound) if d else '-'} | "
                   f"{_deg(g.e_theta_bound) if g else '-'} | {_deg(sc.inner) if sc else '-'} |")
    out += ["", "### Prepares relations (decided ones; pairs with SDoC / AutonNavig are inconclusive: no "
            "certified domain or goal for them yet)", "",
            "| robot | relation | required | verdict | margin |", "| --- | --- | --- | --- | --- |"]
    for p in report.prepares:
        if p.verdict.name == "INCONCLUSIVE":
            continue
        out.append(f"| {p.robot} | {p.source} prepares {p.target} | "
                   f"{'yes' if (p.robot, p.source, p.target) in required else ''} | {p.verdict.name} | "
                   f"{'-' if p.margin is None else f'{p.margin:.4f}'} |")
    out += ["", "Certified paths to the desired mode: " + "; ".join(
        f"{robot}: {c} {'→ ' + ' → '.join(path[1:]) if path and len(path) > 1 else ('(desired)' if path else '—')}"
        for robot, paths in report.paths.items() for c, path in paths.items()) + "."]
    sw = report.switched
    if sw:
        out += ["", "### Switched stability", "", "| test | verdict | detail |", "| --- | --- | --- |"]
        c18 = sw.get("candidate_18", {})
        if "modes" in c18:
            verdicts = ", ".join(f"{m['mode']}: {m['verdict']}" for m in c18["modes"])
            reasons = _cell("; ".join(sorted({m["reason"] for m in c18["modes"]})), 300)
            out.append(f"| the paper's candidate (18) | {verdicts} | {reasons} |")
        cl = sw.get("common_lyapunov", {})
        out.append(f"| common Lyapunov function | {cl.get('verdict', '-')} | {_cell(cl.get('reason', ''), 400)} |")
        dw = sw.get("dwell_time", {})
        tau = f"tau <= {dw['tau']:.4f} s; " if dw.get("tau") else ""
        detail = _cell(dw.get("statement") or dw.get("reason"), 300)
        out.append(f"| dwell time | {dw.get('verdict', '-')} | {tau}{detail} |")
    return out


def bounds_section() -> list[str]:
    from verify.bounds import controller_bounds

    f = load_config(ROOT / SBC_EXPERIMENT)
    out = ["## Theorem 2.1, quantitative", "",
           f"`verify bounds {SBC_EXPERIMENT}` (V_min = {f.assumptions.V_min:g} m/s, W_max = {f.assumptions.W_max:g} "
           "rad/s; sweep in `notebooks/02_theorem_2_1.py`):", "",
           "| controller | certified abs(e_theta) bound [deg] | worst case found [deg] | admissible c* | paper's c1 "
           "| verdict |", "| --- | --- | --- | --- | --- | --- |"]
    for r in controller_bounds(f):
        fmt = lambda x, s=".3f": "-" if x is None else format(x, s)  # noqa: E731
        out.append(f"| {r.controller} | {fmt(r.e_theta_bound_deg)} | {fmt(r.worst_found_deg)} | "
                   f"{fmt(r.admissible_c, '.4f')} | {r.paper_c:g} | {r.holds} |")
    return out


def figures_section(directory: Path) -> list[str]:
    from sim.batch import SimulationOptions, simulate
    from sim.metrics import final_outputs

    out = ["## Reproduced figures", "", "Simulated with the camera model and the EKF in the loop "
           "(`verify simulate CONFIG --plot F`; details and what differs from the paper in "
           "[figures.md](figures.md); `notebooks/05_figures.py`).", ""]
    for name, (title, config) in FIGURES.items():
        f = load_config(ROOT / config)
        final = final_outputs(simulate(f, SimulationOptions(ekf=True)), f)
        finals = []
        for cname, o in final.items():
            if o["type"] == "SBC" and any(m == cname for _, m in f.mode(f.desired_mode).assignment):
                finals.append(f"{cname}: l = {o['l']:.3f} m, psi = {o['psi_deg']:.1f} deg")
            elif o["type"] == "SSC":
                finals.append(f"{cname}: " + ", ".join(f"{k} = {v:.3f} m" for k, v in o.items()
                                                        if k.startswith("l_") and not k.endswith(("_d", "_error"))))
        out += [f"### {title}", "", f"`{config}`, final values: " + "; ".join(finals) + ".", ""]
        rel = Path("figures") / name
        out.append(f"![{title}]({rel.as_posix()})" if (directory / rel).exists()
                   else f"(figure `{rel.as_posix()}` not generated yet: see figures.md)")
        out.append("")
    return out


def render() -> str:
    formation = load_config(ROOT / THREE)
    lines = ["# Results", "",
             "<!-- generated by `.venv/bin/python scripts/readme_results.py`; do not edit by hand -->", "",
             "Every number below is computed by formcert when this file is generated.", ""]
    lines += claims_section(formation) + [""]
    lines += composition_section(formation) + [""]
    lines += bounds_section() + [""]
    lines += figures_section(ROOT / "docs")
    return "\n".join(lines).rstrip() + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "results.md"))
    ap.add_argument("--check", action="store_true", help="exit 1 if the output file differs from a fresh render")
    args = ap.parse_args(argv)
    text = render()
    out = Path(args.output)
    if args.check:
        if not out.exists() or out.read_text() != text:
            print(f"{out} is stale: run .venv/bin/python scripts/readme_results.py", file=sys.stderr)
            return 1
        print(f"{out} is up to date")
        return 0
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
