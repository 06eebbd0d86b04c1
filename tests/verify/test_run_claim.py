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


# ---- whole-run Monte Carlo (verify montecarlo --run) -------------------------------------------------
def _report_file(tmp_path, data, edit=None):
    data = json.loads(json.dumps(data))
    if edit is not None:
        edit(data)
    path = tmp_path / "composition.json"
    path.write_text(json.dumps(data))
    return path


def test_montecarlo_run_has_no_alarm_and_every_run_is_reproduced(certified, tmp_path, capsys):
    from sim.run_montecarlo import RunChunkPayload, RunMonteCarloOptions, reproduce_run
    from verify.commands.montecarlo_run import targets_from_report

    formation, _, data = certified
    report, out, plot = _report_file(tmp_path, data), tmp_path / "run.json", tmp_path / "run.png"
    code = main(["montecarlo", str(CERTIFIED), "--run", "-n", "6", "--chunk-size", "4", "--seed", "3",
                 "--duration", "20", "--composition", str(report), "--json", str(out), "--plot", str(plot), "--quiet"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    result = json.loads(out.read_text())
    assert result["format"] == "formcert-montecarlo-run/1" and result["run_verdict"] == "CERTIFIED"
    assert result["seed"] == 3 and result["chunk_size"] == 4 and "numpy" in result["versions"]
    ideal = result["summary"]["ideal"]
    assert ideal == {**ideal, "runs": 6, "reached": 6, "side": 6, "separation": 6} and result["alarms"] == []
    assert len(result["runs"]) == 12 and {r["chunk"] for r in result["runs"]} == {0, 1}
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # any run, ideal and EKF, is re-simulated from (seed, chunk size, run) alone
    payload = RunChunkPayload(formation, targets_from_report(formation, data), True,
                              RunMonteCarloOptions(n_runs=6, seed=3, duration=20.0, chunk=4))
    again = reproduce_run(payload, 5)["rows"]
    assert again == [r for r in result["runs"] if r["run"] == 5] and len(again) == 2


def _claim_the_mirror_side(data):
    for entry in data["controllers"]:
        if entry["kind"] == "SSC":
            entry["goal"]["side"] = {"left": "right", "right": "left"}[entry["goal"]["side"]]


def test_montecarlo_run_alarms_when_the_runs_contradict_a_certified_claim(certified, tmp_path, capsys):
    _, _, data = certified
    # a report that claims the mirror triangle: the runs end on the side that was really certified
    report = _report_file(tmp_path, data, _claim_the_mirror_side)
    args = ["montecarlo", str(CERTIFIED), "--run", "-n", "3", "--duration", "20", "--composition", str(report),
            "--quiet"]
    assert main(args) == 1
    printed = capsys.readouterr().out
    assert printed.count("SOUNDNESS ALARM") == 3 and "3 soundness alarm(s)" in printed
    assert "certified side 0/3" in printed
    # the same runs under a run claim that is not CERTIFIED are reported, not alarms
    loose = json.loads(report.read_text())
    loose["run"]["verdict"] = "INCONCLUSIVE"
    report.write_text(json.dumps(loose))
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "SOUNDNESS ALARM" not in printed and "reached the desired goal 0/3" in printed


def test_montecarlo_run_refuses_a_report_of_another_config(certified, tmp_path, capsys):
    _, _, data = certified

    def moved(d):
        d["run"]["initial_set"]["R3"]["pose"][0] += 0.5

    report = _report_file(tmp_path, data, moved)
    code = main(["montecarlo", str(CERTIFIED), "--run", "-n", "2", "--composition", str(report)])
    err = capsys.readouterr().err
    assert code == 2 and "run.initial_set.R3" in err and "another config" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("extra, needle", [
    (["--chunk-size", "0"], "--chunk-size 0: must be positive"),
    (["--controller", "SB13"], "--controller: not used with --run"),
    (["--json", "/no/such/dir/run.json"], "--json"),
    (["--plot", "run.pdf"], ".png or .svg"),
])
def test_montecarlo_run_bad_flags_are_one_line_errors_before_any_work(certified, tmp_path, capsys, extra, needle):
    _, _, data = certified
    report = _report_file(tmp_path, data)
    code = main(["montecarlo", str(CERTIFIED), "--run", "-n", "2", "--composition", str(report), *extra])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_montecarlo_run_refuses_a_report_without_a_run_claim(tmp_path, capsys):
    bad = tmp_path / "old.json"
    bad.write_text(json.dumps({"controllers": [], "run": {"verdict": "MAYBE"}}))
    code = main(["montecarlo", str(CERTIFIED), "--run", "-n", "2", "--composition", str(bad)])
    err = capsys.readouterr().err
    assert code == 2 and "run.verdict" in err and len(err.strip().splitlines()) == 1
