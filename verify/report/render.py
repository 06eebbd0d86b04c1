"""Render a :class:`~verify.report.build.ReportData` as HTML (one file, figures embedded) and Markdown."""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

from verify.formation.kinds import certifier_of

from .build import ReportData, config_text, report_json

__all__ = ["render_html", "render_markdown", "write_report"]

_CSS = """
body { font-family: system-ui, sans-serif; max-width: 1200px; margin: 2em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.92em; }
th, td { border: 1px solid #bbb; padding: 0.3em 0.55em; vertical-align: top; text-align: left; }
th { background: #f0f0f0; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.CERTIFIED { color: #00734d; font-weight: 600; } .REFUTED { color: #b34700; font-weight: 600; }
.INCONCLUSIVE { color: #666; font-weight: 600; }
pre { background: #f7f7f7; padding: 0.6em; overflow-x: auto; white-space: pre-wrap; word-break: break-word; }
img { max-width: 100%; border: 1px solid #ddd; }
.reason { white-space: pre-wrap; word-break: break-word; max-width: 60em; }
nav a { margin-right: 1em; }
"""


def _deg(x, digits=2):
    return "-" if x is None else f"{math.degrees(x):.{digits}f}"


def _num(x, spec=".4g"):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def _assumptions(data: ReportData, r) -> str:
    """What the controller's certificates assume, in words (the idealised loop's row)."""
    a = data.formation.assumptions
    ctrl = data.formation.controller(r.controller)
    stated = data.composition.loops.get(r.controller, {}).get("assumptions")
    parts = []
    if stated:  # the composition's own statement: the leader region and how saturation is handled
        parts.append(f"leaders: {stated['leader_region']}")
        parts.append(f"saturation {stated['saturation']}")
    else:
        leaders = ", ".join(ctrl.leaders) if getattr(ctrl, "leaders", ()) else ""
        parts.append(f"reference inputs v in [{a.V_min:g}, {a.V_max:g}] m/s, |w| <= {a.W_max:g} rad/s")
        if leaders and certifier_of(r.kind).cascade:
            parts.append(f"leaders ({leaders}) in their certified goal sets")
        if data.options.check_input_limits:
            robot = data.formation.robot(r.robot)
            lim = [f"v_max = {robot.v_max:g} m/s" if robot.v_max else None,
                   f"w_max = {robot.w_max:g} rad/s" if robot.w_max else None]
            lim = [x for x in lim if x]
            parts.append("inputs proved inside " + (", ".join(lim) if lim else "no limits (none configured)"))
        else:
            parts.append("unsaturated loop (input limits not checked)")
    rate = data.formation.sensors.rate
    parts.append(f"idealised loop: continuous-time law on the exact state and the exact leader velocities (the "
                 f"{rate:g} Hz camera, its noise and the EKF are the sampled loop's, below)")
    return "; ".join(parts)


def _ms(x) -> str:
    return "-" if x is None else f"{x * 1e3:.2f}"


def _sampled_rows(data: ReportData) -> list[dict]:
    """One row per controller with a sampled-loop verdict (``check_composition(..., sampled=True)``)."""
    rows = []
    for name, loop in data.composition.loops.items():
        s = loop.get("sampled_loop")
        if s is None:
            continue
        a = s["assumptions"]
        rows.append({"id": f"sampled/{name}", "cells": [
            name, ("verdict", s["verdict"]), ("num", _ms(loop.get("t_star"))),
            ("num", _ms(s.get("t_star_exact_state"))),
            ("num", _ms(a["sample_period_s"])), ("num", _num(a["range_error_m"], "g")),
            ("num", _num(a["bearing_error_deg"], ".2f")), ("num", _num(a["heading_error_deg"], ".2f")),
            ("num", _num(a["leader_v_error_m_s"], "g")), ("num", _num(a["leader_w_error_rad_s"], "g")),
            ("reason", f"{a.get('saturation', '')}; estimation bounds from {a.get('source', 'the config')}"),
            ("reason", s.get("reason") or "-")]})
    return rows


def _sections(data: ReportData, files: dict[str, str], figures: dict[str, str]):
    """The report as a list of (kind, payload) blocks both renderers share."""
    comp, f = data.composition, data.formation
    n_req = sum(1 for r in comp.rows if r.required)
    n_ok = sum(1 for r in comp.rows if r.required and r.verdict == "CERTIFIED")
    b = []
    b.append(("h1", f"formcert report: {f.name}"))
    b.append(("p", f"{f.description}" if f.description else ""))
    b.append(("p", f"Config {data.config}; seed {data.seed}; formcert {data.versions.get('formcert', '?')}; "
                   f"{len(f.robots)} robots, {len(f.modes)} modes, desired mode {f.desired_mode}."))
    b.append(("verdict", ("CERTIFIED" if comp.ok else "NOT CERTIFIED", f"required certificates {n_ok}/{n_req} "
                          f"CERTIFIED; switching rules "
                          f"{'complete and disjoint' if comp.guards.ok else 'have issues (below)'}")))
    b.append(("links", [("composition JSON", "composition.json"), ("verdicts JSON", "report.json"),
                        ("Markdown version", "report.md")]))
    b.append(("h2", "The formation"))
    b.append(("img", (figures["formation"], "the desired formation and the initial poses")))
    for issue in comp.guards.issues:
        b.append(("p", f"switching-rule issue: {issue.kind}: {issue.robot}: {issue.detail}"))
    # controllers
    b.append(("h2", "Controllers: certified domain and goal"))
    b.append(("p", "Domain: an invariant set the controller is certified on; goal: the set it is certified to "
                   "reach. |e_l| in m, angles in degrees. Each row's assumptions are those its certificates make."))
    rows = []
    for r in comp.controllers.values():
        d, g = r.domain, r.goal
        worst = r.scans.get("goal").inner if r.scans.get("goal") else None
        certs = [(n, files.get(f"{r.controller}/{n}")) for n, _ in r.certificates]
        rows.append({"id": f"controller/{r.controller}", "cells": [
            r.controller, r.robot, r.kind, ("verdict", r.verdict.name),
            ("num", _num(d.e_l, ".3f") if d else "-"), ("num", _deg(d.e_psi) if d else "-"),
            ("num", _deg(d.e_theta_bound) if d else "-"), ("num", _num(g.e_l, ".3f") if g else "-"),
            ("num", _deg(g.e_theta_bound) if g else "-"), ("num", _deg(worst)),
            ("links", [(n, p) for n, p in certs if p]), ("reason", r.reason or "-"),
            ("reason", _assumptions(data, r))]})
    b.append(("table", (["controller", "robot", "kind", "verdict", "domain |e_l| [m]", "domain |e_psi| [deg]",
                         "domain |e_theta| [deg]", "goal |e_l| [m]", "goal |e_theta| [deg]",
                         "worst case found [deg]", "certificates", "reason", "assumptions"], rows)))
    sampled = _sampled_rows(data)
    if sampled:
        period = 1.0 / f.sensors.rate
        b.append(("h2", "The sampled, noisy loop"))
        b.append(("p", f"The robots as the config runs them: the law held for one camera period T = "
                       f"{period * 1e3:.2f} ms ({f.sensors.rate:g} Hz), computed from estimated poses and leader "
                       "velocities whose errors stay inside the bounds below. T* is the largest period for which the "
                       "controller's sampled-loop certificates hold (T* exact state: with exact measurements); a "
                       "verdict other than CERTIFIED means the rows above hold only for the idealised loop."))
        b.append(("table", (["controller", "verdict", "T* [ms]", "T* exact state [ms]", "T [ms]",
                             "|range err| [m]", "|bearing err| [deg]", "|heading err| [deg]", "|v err| [m/s]",
                             "|w err| [rad/s]", "assumptions", "reason"], sampled)))
    # prepares
    b.append(("h2", "Prepares relations and the certified run"))
    b.append(("img", (figures["prepares"], "prepares graph")))
    if comp.prepares:
        required = set(comp.required_pairs)
        rows = []
        for p in comp.prepares:
            cert = files.get(f"prepares/{p.robot}/{p.source}>{p.target}")
            evidence = ("links", [("certificate", cert)]) if cert else (
                ("pre", json.dumps(p.witness, indent=1, default=str)) if p.witness else ("reason", "-"))
            rows.append({"id": f"prepares/{p.robot}/{p.source}>{p.target}", "cells": [
                p.robot, f"{p.source} prepares {p.target}", "yes" if (p.robot, p.source, p.target) in required
                else "", ("verdict", p.verdict.name), ("num", _num(p.margin, ".4f")), evidence,
                ("reason", p.reason or "-")]})
        b.append(("table", (["robot", "relation", "required", "verdict", "margin", "certificate or witness",
                             "reason"], rows)))
    else:
        b.append(("p", "No prepares relations: no robot has more than one leader-following controller."))
    lines = []
    for robot, paths in comp.paths.items():
        for c, path in paths.items():
            lines.append(f"{robot}: {c}: " + (" -> ".join(path) if path else "no certified path"))
    for robot, step in getattr(comp, "reach", {}).items():
        head = (f"reaches range ({step['goal']}) within {step['time']:.1f} s from {step['from']}"
                if step.get("time") is not None else f"reach not certified ({step['verdict']})")
        lines.append(f"{robot}: {step['controller']}: {head}; then the rules hand over (being in range does not "
                     f"place the robot in a certified domain)")
    b.append(("p", "Certified paths to the desired mode (the backchain):"))
    b.append(("list", lines))
    # switched
    if comp.switched:
        b.append(("h2", "Switched stability"))
        rows = []
        for name, res in comp.switched.items():
            if not isinstance(res, dict):
                continue
            verdict = str(res.get("verdict") or "")
            if name == "candidate_18":
                verdict = ", ".join(f"{m['mode']}: {m['verdict']}" for m in res.get("modes") or [])
            if name == "dwell_time" and res.get("tau"):
                verdict += f" (tau <= {math.ceil(res['tau'] * 1e3) / 1e3:.3f} s)"
            rows.append({"id": f"switched/{name}", "cells": [name, verdict,
                                                             ("reason", str(res.get("reason") or "")),
                                                             ("reason", str(res.get("statement") or ""))]})
        b.append(("table", (["test", "verdict", "reason", "statement"], rows)))
    # bounds
    if data.bounds:
        b.append(("h2", "Theorems 2.1 and 2.2, quantitative"))
        a = f.assumptions
        b.append(("p", f"V_min = {a.V_min:g} m/s, V_max = {a.V_max:g} m/s, W_max = {a.W_max:g} rad/s; the "
                       f"theorems as stated (unsaturated loop), leaders in their certified goals."))
        rows = [{"id": f"bounds/{r.controller}", "cells": [
            r.controller, r.kind, ("verdict", r.verdict.name), ("num", _num(r.e_theta_bound_deg, ".3f")),
            ("num", _num(r.worst_found_deg, ".3f")), ("num", _num(r.admissible_c, ".4f")), ("num", f"{r.paper_c:g}"),
            r.holds, ("reason", r.condition)]} for r in data.bounds]
        b.append(("table", (["controller", "kind", "verdict", "certified |e_theta| bound [deg]",
                             "worst case found [deg]", "admissible c*", "paper's c", "claim", "condition"], rows)))
    # simulation
    if "simulation" in figures:
        s = data.simulation_summary or {}
        b.append(("h2", "Simulation"))
        seq = " -> ".join(f"{m['mode']} at {m['time']:.2f} s" for m in s.get("mode_sequence", []))
        b.append(("p", f"{s.get('duration', 0):g} s, camera model and EKF in the loop, seed {s.get('seed')}; "
                       f"modes: {seq or '-'}; switches {s.get('event_counts', {}).get('switches', 0)}, chattering "
                       f"{s.get('event_counts', {}).get('chattering', 0)}."))
        b.append(("img", (figures["simulation"], "simulation")))
    if "montecarlo" in figures and data.montecarlo is not None:
        mc = data.montecarlo
        b.append(("h2", "Monte Carlo cross-check of the certified domains"))
        b.append(("p", f"{data.options.montecarlo_runs} runs per controller, {data.options.montecarlo_duration:g} s "
                       f"each, seed {data.seed}: half start in the certified domain (a run that leaves it or misses "
                       f"the goal is a soundness alarm), half in the controller's validity box. Soundness alarms: "
                       f"{mc.alarm_count}."))
        rows = [{"id": f"montecarlo/{r.controller}", "cells": [
            r.controller, str(r.runs), ("num", _pct(r.ideal.get("inside_stayed_and_reached"))),
            ("num", _pct(r.ekf.get("inside_stayed_and_reached"))), ("num", str(len(r.alarms))),
            ("num", _num(r.volume_ratio, ".3g"))]} for r in mc.reports]
        b.append(("table", (["controller", "runs", "ideal: stayed and reached", "EKF: stayed and reached",
                             "alarms", "empirical basin / certified domain"], rows)))
        for note in data.montecarlo_notes:
            b.append(("p", f"note: {note}"))
        b.append(("img", (figures["montecarlo"], "Monte Carlo")))
    text = config_text(data)
    if text is not None:
        b.append(("h2", "The config"))
        b.append(("pre", text))
    b.append(("h2", "Provenance"))
    b.append(("pre", json.dumps({"versions": data.versions, "timings_s": {k: round(v, 2) for k, v in
                                                                           data.timings.items()},
                                 "options": report_json(data)["options"]}, indent=1)))
    return b


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}%"


def _cell_html(cell, data_uri) -> str:
    if isinstance(cell, str):
        return f"<td>{html.escape(cell)}</td>"
    kind, value = cell
    if kind == "verdict":
        return f'<td class="verdict {value}">{html.escape(value)}</td>'
    if kind == "num":
        return f'<td class="num">{html.escape(value)}</td>'
    if kind == "links":
        return "<td>" + "<br>".join(f'<a href="{html.escape(p)}">{html.escape(n)}</a>' for n, p in value) + "</td>"
    if kind == "pre":
        return f"<td><pre>{html.escape(value)}</pre></td>"
    return f'<td class="reason">{html.escape(value)}</td>'


def render_html(data: ReportData, files: dict[str, str], figures: dict[str, str], root: Path) -> str:
    """One self-contained page: the figures embedded as data URIs, links relative to ``root``."""
    out = ['<!DOCTYPE html>', '<html lang="en"><head><meta charset="utf-8">',
           '<link rel="icon" href="data:,">', f"<title>formcert report: {html.escape(data.formation.name)}</title>",
           f"<style>{_CSS}</style></head><body>"]
    for kind, payload in _sections(data, files, figures):
        if kind in ("h1", "h2"):
            anchor = payload.split(":")[0].lower().replace(" ", "-")
            out.append(f'<{kind} id="{html.escape(anchor)}">{html.escape(payload)}</{kind}>')
        elif kind == "p" and payload:
            out.append(f"<p>{html.escape(payload)}</p>")
        elif kind == "verdict":
            verdict, detail = payload
            cls = "CERTIFIED" if verdict == "CERTIFIED" else "REFUTED"
            out.append(f'<p>composition: <strong id="composition-verdict" class="{cls}">{verdict}</strong> '
                       f"({html.escape(detail)})</p>")
        elif kind == "links":
            out.append("<nav>" + "".join(f'<a href="{html.escape(h)}">{html.escape(t)}</a>' for t, h in payload)
                       + "</nav>")
        elif kind == "img":
            path, alt = payload
            uri = "data:image/png;base64," + base64.b64encode((root / path).read_bytes()).decode("ascii")
            out.append(f'<figure><img src="{uri}" alt="{html.escape(alt)}"><figcaption>{html.escape(alt)} '
                       f'(<a href="{html.escape(path)}">PNG</a>)</figcaption></figure>')
        elif kind == "list":
            out.append("<ul>" + "".join(f"<li>{html.escape(x)}</li>" for x in payload) + "</ul>")
        elif kind == "pre":
            out.append(f"<pre>{html.escape(payload)}</pre>")
        elif kind == "table":
            head, rows = payload
            out.append("<table><thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head)
                       + "</tr></thead><tbody>")
            for row in rows:
                out.append(f'<tr data-id="{html.escape(row["id"])}">'
                           + "".join(_cell_html(c, None) for c in row["cells"]) + "</tr>")
            out.append("</tbody></table>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def _cell_md(cell) -> str:
    if isinstance(cell, str):
        text = cell
    else:
        kind, value = cell
        if kind == "links":
            text = ", ".join(f"[{n}]({p})" for n, p in value) or "-"
        elif kind == "verdict":
            text = f"**{value}**"
        elif kind == "pre":
            text = "`" + " ".join(value.split()) + "`"
        else:
            text = value
    return " ".join(str(text).split()).replace("|", "\\|")


def render_markdown(data: ReportData, files: dict[str, str], figures: dict[str, str]) -> str:
    """The same report as Markdown (figures by relative path)."""
    out = []
    for kind, payload in _sections(data, files, figures):
        if kind == "h1":
            out += [f"# {payload}", ""]
        elif kind == "h2":
            out += [f"## {payload}", ""]
        elif kind == "p" and payload:
            out += [payload, ""]
        elif kind == "verdict":
            out += [f"composition: **{payload[0]}** ({payload[1]})", ""]
        elif kind == "links":
            out += [" · ".join(f"[{t}]({h})" for t, h in payload), ""]
        elif kind == "img":
            out += [f"![{payload[1]}]({payload[0]})", ""]
        elif kind == "list":
            out += [f"* {x}" for x in payload] + [""]
        elif kind == "pre":
            out += ["```", payload.rstrip("\n"), "```", ""]
        elif kind == "table":
            head, rows = payload
            out.append("| " + " | ".join(_cell_md(h) for h in head) + " |")
            out.append("| " + " | ".join("---" for _ in head) + " |")
            out += ["| " + " | ".join(_cell_md(c) for c in row["cells"]) + " |" for row in rows]
            out.append("")
    return "\n".join(out)


def write_report(data: ReportData, directory: str | Path, progress=None) -> dict[str, Path]:
    """Write the report into ``directory`` (created): HTML, Markdown, JSON, figures, certificates.

    Returns
    -------
    dict of str to pathlib.Path
        ``html``, ``markdown``, ``json``, ``composition`` and each figure.
    """
    from hybrid.provenance import versions
    from sim.plots import plot_montecarlo, plot_simulation
    from verify.commands._common import write_json_atomic, write_text_atomic
    from verify.composition import report_to_json, write_certificates

    from .figures import plot_formation, plot_prepares_graph

    say = progress or (lambda msg: None)
    root = Path(directory)
    (root / "figures").mkdir(parents=True, exist_ok=True)
    say(f"writing the report into {root}")
    raw = write_certificates(data.composition, root / "certificates")
    files = {k: str(Path(v).relative_to(root)) for k, v in raw.items()}
    figures = {"formation": "figures/formation.png", "prepares": "figures/prepares.png"}
    plot_formation(data.formation, root / figures["formation"])
    plot_prepares_graph(data.composition, data.formation, root / figures["prepares"])
    if data.simulation is not None:
        figures["simulation"] = "figures/simulation.png"
        plot_simulation(data.simulation, data.formation, root / figures["simulation"])
    if data.montecarlo is not None and data.montecarlo.reports:
        figures["montecarlo"] = "figures/montecarlo.png"
        plot_montecarlo(data.montecarlo, root / figures["montecarlo"])
    comp_json = report_to_json(data.composition, files)
    comp_json.update({"seed": data.seed, "versions": versions()})
    write_json_atomic(root / "composition.json", comp_json, kind="composition")
    write_json_atomic(root / "report.json", report_json(data, files), kind="report")
    write_text_atomic(root / "report.md", render_markdown(data, files, figures))
    write_text_atomic(root / "report.html", render_html(data, files, figures, root))
    return {"html": root / "report.html", "markdown": root / "report.md", "json": root / "report.json",
            "composition": root / "composition.json", **{k: root / v for k, v in figures.items()}}
