"""End to end: the certified example's run claim, its synthesized rules, its simulation (real certification)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from hybrid.config import load_config, load_config_text
from verify.cli import main
from verify.composition import CompositionOptions, check_composition, report_to_json, write_certificates
from verify.supervisor_synthesis import synthesize_rules

ROOT = Path(__file__).resolve().parents[2]
CERTIFIED = ROOT / "examples" / "three_robots_certified.yaml"
PAPER_RULES = """switching:
  R3:
    - {when: "l13 < r1 and l23 < r1", use: S13S23}
    - {when: "l13 <= l23 and l23 >= r1 and l13 < r2", use: SB13}
    - {when: "l13 > l23 and l13 >= r1 and l23 < r2", use: SB23}
    - {when: "l13 >= r2 and l23 >= r2", use: NAV3}
"""


@pytest.fixture(scope="module")
def certified(tmp_path_factory):
    formation = load_config(CERTIFIED)
    report = check_composition(formation, str(CERTIFIED), CompositionOptions(switched=False))
    out = tmp_path_factory.mktemp("certified")
    files = write_certificates(report, out / "certificates")
    return formation, report, report_to_json(report, files)


def test_run_claim_of_the_certified_example_is_certified(certified):
    _, _, data = certified
    run = data["run"]
    assert run["verdict"] == "CERTIFIED", run["reason"]
    assert set(run["initial_set"]) == {"R1", "R2", "R3"}
    assert run["initial_set"]["R3"]["half_widths"][0] == 0.005
    kinds = {s["kind"] for s in run["steps"]}
    assert {"initial", "transition", "progress", "separation", "controller"} <= kinds
    assert all(s["verdict"] == "CERTIFIED" for s in run["steps"])


def test_transitions_carry_certificates_that_check(certified, capsys):
    _, _, data = certified
    trans = {(t["robot"], t["from"], t["to"]): t for t in data["transitions"]}
    handover = trans[("R3", "SB13", "S13S23")]
    assert handover["verdict"] == "CERTIFIED" and handover["reachable"] == "domain" and not handover["vacuous"]
    assert Path(handover["certificate"]).is_file()
    assert main(["check-certificate", handover["certificate"]]) == 0
    for t in data["transitions"]:
        assert t["verdict"] in ("CERTIFIED", "REFUTED", "INCONCLUSIVE")
        if t["verdict"] == "CERTIFIED":  # vacuous or not: CERTIFIED rests on a certificate file
            assert t["certificate"] is not None and Path(t["certificate"]).is_file()
        if t["verdict"] == "REFUTED":
            assert t["witness"] is not None
    capsys.readouterr()


def test_synthesize_supervisor_reproduces_the_shipped_rules(certified):
    formation, report, _ = certified
    text = CERTIFIED.read_text()
    block = re.compile(r"^# switching rules written.*?(?=^desired_mode:)", re.S | re.M)
    paper = load_config_text(block.sub(PAPER_RULES, text))
    assert len(paper.rules) == 4
    synth = synthesize_rules(paper, report.controllers, report.paths)
    assert [(r.robot, r.when, r.use) for r in synth.rules] == [(r.robot, r.text, r.controller) for r in formation.rules]


def test_synthesize_supervisor_bad_output_is_a_one_line_error(tmp_path, capsys):
    code = main(["synthesize-supervisor", str(CERTIFIED), "-o", str(tmp_path / "no" / "such" / "dir.yaml")])
    err = capsys.readouterr().err
    assert code == 2 and "does not exist" in err and len(err.strip().splitlines()) == 1


def test_simulate_ends_in_the_certified_triangle(tmp_path, capsys):
    out = tmp_path / "sim.json"
    assert main(["simulate", str(CERTIFIED), "--json", str(out), "--duration", "20"]) == 0
    capsys.readouterr()
    data = json.loads(out.read_text())
    poses = data["final_poses"]
    assert set(poses) == {"R1", "R2", "R3"} and all(len(p) == 3 for p in poses.values())
    assert data["final_mode"] == "q3"
    c1, c2, c3 = poses["R1"], poses["R2"], poses["R3"]
    px, py = c3[0] + 0.1 * math.cos(c3[2]), c3[1] + 0.1 * math.sin(c3[2])
    cross = (c2[0] - c1[0]) * (py - c1[1]) - (c2[1] - c1[1]) * (px - c1[0])
    assert cross > 0.5  # left of R1 -> R2: the certified triangle, not its mirror (sign of the SSC determinant)
    bearing = math.degrees(math.atan2(py - c1[1], px - c1[0]) - c1[2]) % 360
    assert bearing == pytest.approx(155.545, abs=2.0)  # the bearing SB13's goal and S13S23's equilibrium share
