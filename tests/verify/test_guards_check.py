"""check-guards: exact coverage/overlap decisions, with witnesses that re-evaluate."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import sympy as sp
import yaml

from hybrid.automaton import HybridAutomaton
from hybrid.config import load_config, load_config_text
from verify.guards_check import check_guards

ROOT = Path(__file__).resolve().parents[2]
THREE = ROOT / "examples" / "three_robots.yaml"

PAPER_RULES = [  # Section 3.1, verbatim
    {"when": "l13 < l23 and l23 > r1 and l13 < r2", "use": "SB13"},
    {"when": "l13 > l23 and l13 > r1 and l23 < r2", "use": "SB23"},
    {"when": "l13 < r1 and l23 < r1", "use": "S13S23"},
    {"when": "l13 > r2 and l23 > r2", "use": "NAV3"},
]


def with_rules(rules, **sensor_changes):
    data = yaml.safe_load(THREE.read_text())
    data["switching"] = {"R3": rules}
    data["sensors"].update(sensor_changes)
    return load_config_text(yaml.safe_dump(data), "test.yaml")


def _holds(formation, robot, index, witness):
    rule = formation.rules_of(robot)[index]
    consts = {sp.Symbol(k, real=True): sp.nsimplify(v) for k, v in formation.constant_values().items()}
    point = {s: sp.Rational(witness[str(s)]) for s in rule.guard.free_symbols if str(s) in witness}
    return bool(rule.guard.subs(consts).subs(point))


@pytest.mark.parametrize("path", sorted((ROOT / "examples").glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_examples_are_complete_and_disjoint(path):
    report = check_guards(load_config(path))
    assert report.ok, report.issues


def test_paper_rules_have_gaps_at_ties_and_boundaries():
    f = with_rules(PAPER_RULES)
    report = check_guards(f)
    gaps = [i for i in report.issues if i.kind == "gap"]
    assert gaps and not [i for i in report.issues if i.kind == "overlap"]
    for g in gaps:  # every witness really is a gap, re-evaluated here independently
        assert not any(_holds(f, "R3", k, g.witness) for k in range(4))
    ties = [g for g in gaps if g.witness["l_R1_R3"] == g.witness["l_R2_R3"]]
    boundary = [g for g in gaps if "3/2" in (g.witness["l_R1_R3"], g.witness["l_R2_R3"])]
    assert ties and boundary
    assert len(gaps) >= 5  # each kind of gap cell is reported, not only the first


def test_overlap_is_found_with_witness():
    rules = [{"when": "l13 < r2", "use": "SB13"}, {"when": "l23 < r2", "use": "SB23"},
             {"when": "l13 >= r2 and l23 >= r2", "use": "NAV3"}]
    f = with_rules(rules)
    report = check_guards(f)
    overlaps = [i for i in report.issues if i.kind == "overlap"]
    assert len(overlaps) == 1 and overlaps[0].rules == (0, 1)
    assert _holds(f, "R3", 0, overlaps[0].witness) and _holds(f, "R3", 1, overlaps[0].witness)


def test_desired_separation_beyond_r1_is_reported():
    f = with_rules(yaml.safe_load(THREE.read_text())["switching"]["R3"], r1=0.9)
    report = check_guards(f)
    assert any(i.kind == "desired-mode" and i.robot == "R3" for i in report.issues)


def test_automaton_transitions():
    f = load_config(THREE)
    a = HybridAutomaton.from_formation(f)
    assert set(a.successors("q1")) == {"q2", "q3", "q4", "q5"}
    assert a.reachable_from("q4") >= {"q3"}
    assert all(t.robot == "R3" for t in a.transitions)


def test_cli_exit_codes_and_json(tmp_path):
    out = tmp_path / "g.json"
    ok = subprocess.run([sys.executable, "-m", "verify", "check-guards", str(THREE), "--json", str(out)],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    data = json.loads(out.read_text())
    assert data["ok"] is True and data["versions"]["z3-solver"]
    bad = tmp_path / "paper.yaml"
    d = yaml.safe_load(THREE.read_text())
    d["switching"] = {"R3": PAPER_RULES}
    bad.write_text(yaml.safe_dump(d))
    proc = subprocess.run([sys.executable, "-m", "verify", "check-guards", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 1 and "GAP" in proc.stdout


def test_every_verb_has_help_and_version():
    from verify.cli import build_parser

    parser = build_parser()
    verbs = parser._subparsers._group_actions[0].choices
    assert {"model", "check-guards"} <= set(verbs)
    for verb in verbs:
        for flag in ("--help", "--version"):
            proc = subprocess.run([sys.executable, "-m", "verify", verb, flag], capture_output=True, text=True)
            assert proc.returncode == 0, (verb, flag, proc.stderr)
            assert proc.stdout.strip()
