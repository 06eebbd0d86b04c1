"""``verify model CONFIG``: print the formation model (robots, palettes, modes, graph, rules)."""

from __future__ import annotations

import math

from ._common import add_config_argument, load


def add_parser(subparsers):
    p = subparsers.add_parser("model", help="print the formation model",
                              description="Print robots, controller palettes, modes with their formation "
                                          "graphs, the switching rules and the hybrid automaton.")
    add_config_argument(p)
    return p


def describe_controller(c) -> str:
    """One line: the controller's kind, who follows whom, its parameters (the kind's own description)."""
    # imported here, not at the top: the certifiers load sympy and the SOS layer, and `verify model --help`
    # must start fast
    from verify.formation.kinds import certifier_of

    return certifier_of(c).describe(c)


def format_model(f) -> str:
    from hybrid.automaton import HybridAutomaton  # here: it loads sympy, and `verify model --help` must start fast

    out = [f"formation {f.name}: {f.description}", "robots:"]
    for r in f.robots:
        role = "reference" if r.name == f.reference.robot else "follower"
        out.append(f"  {r.index}. {r.name:4s} ({r.x:g}, {r.y:g}, {math.degrees(r.theta):g} deg)  d={r.d:g}  {role}")
    out.append(f"reference inputs ({f.reference.kind}): v(t) = {f.reference.v},  w(t) = {f.reference.w}")
    out.append(f"sensors: r1={f.sensors.r1:g}  r2={f.sensors.r2:g}  rate={f.sensors.rate:g} Hz")
    out.append("controllers:")
    for c in f.controllers:
        out.append(f"  {c.name:8s} {describe_controller(c)}")
    out.append("modes:")
    for m in f.modes:
        flag = "  (desired)" if m.name == f.desired_mode else ""
        assign = ", ".join(f"{r}:{c}" for r, c in m.assignment)
        edges = " ".join(f"{a}->{b}" for a, b in f.edges(m.name))
        out.append(f"  {m.name:8s} {assign}{flag}\n           graph: {edges}")
    a = HybridAutomaton.from_formation(f)
    out.append("switching rules:")
    for r in f.rules:
        out.append(f"  {r.robot}: if {r.text} then {r.controller}")
    out.append("transitions:")
    for t in a.transitions:
        out.append(f"  {t.source} -> {t.target}  when {t.robot}: {t.text}")
    return "\n".join(out)


def run(args) -> int:
    print(format_model(load(args.config)))
    return 0
