"""``verify check-composition`` end to end on the paper's 3-robot example (one run, shared by the tests)."""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import pytest

from proofs.certificate import certificate_from_json, certificate_to_json, read_certificate
from proofs.checker import check_certificate
from verify.cli import main

ROOT = Path(__file__).resolve().parents[2]
THREE = ROOT / "examples" / "three_robots.yaml"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("composition")
    baseline = out / "baseline.json"
    baseline.write_text(json.dumps({"tolerance": 0.05, "certificates": [
        {"id": "prepares/R3/SB13>S13S23", "verdict": "CERTIFIED", "margin": 0.05},
        {"id": "controller/NOPE/goal", "verdict": "CERTIFIED", "margin": 1.0},
        {"id": "controller/SB12/domain", "verdict": "CERTIFIED", "margin": 10.0},
    ]}))
    proc = subprocess.run([sys.executable, "-m", "verify", "check-composition", str(THREE), "--json",
                           str(out / "report.json"), "--certificates", str(out / "certs"), "--expect", str(baseline),
                           "--quiet"], capture_output=True, text=True, cwd=ROOT, timeout=900)
    return proc, out


def test_required_relations_are_certified(run):
    proc, out = run
    report = json.loads((out / "report.json").read_text())
    assert report["verdict"] == "CERTIFIED", proc.stdout
    required = {(p["source"], p["target"]): p["verdict"] for p in report["prepares"] if p["required"]}
    assert required == {("SB13", "S13S23"): "CERTIFIED", ("SB23", "S13S23"): "CERTIFIED"}
    assert report["paths"]["R3"]["SB13"] == ["SB13", "S13S23"]
    assert report["versions"]["cvxpy"] and report["seed"] == 1
    # the paper's candidate (18) is refuted in every mode where R3 switches (a finding, not a failure)
    modes = {m["mode"]: m["verdict"] for m in report["switched"]["candidate_18"]["modes"]}
    assert modes.get("q1") == "refuted"


def test_expect_names_each_lost_certificate(run):
    proc, _ = run
    assert proc.returncode == 1  # the composition holds, but the baseline expects more
    lost = [line for line in proc.stdout.splitlines() if line.startswith("LOST")]
    assert any("controller/NOPE/goal" in line for line in lost)
    assert any("controller/SB12/domain" in line and "margin shrank" in line for line in lost)
    assert not any("SB13>S13S23" in line for line in lost)


def test_every_written_certificate_checks_and_tampering_breaks_it(run):
    _, out = run
    files = sorted(f for f in (out / "certs").glob("*.json") if f.name != "composition.json")
    assert len(files) >= 8
    for f in files:
        assert check_certificate(read_certificate(f)).valid, f.name
    domain = out / "certs" / "SB12.domain.json"
    proc = subprocess.run([sys.executable, "-m", "verify", "check-certificate", str(domain)], capture_output=True,
                          text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for f in files:
        raw = certificate_to_json(read_certificate(f))
        claim = raw["claim"]
        if "outer_level" in claim:  # claim a larger invariant set than was proved
            claim["outer_level"] = "19999/10000"
        elif "upper" in claim:  # claim a tighter bound
            claim["upper"] = str(-10**6) if not claim["upper"].startswith("-") else "-1000000"
        elif "constraints" in claim:  # demand more than the goal satisfies
            for c in claim["constraints"]:
                if c.get("upper") is not None:
                    c["upper"] = "-1000"
                elif c.get("lower") is not None:  # one-sided (e.g. a separation): demand an impossible lower bound
                    c["lower"] = "1000"
        else:
            continue
        tampered = out / f"tampered_{f.name}"
        tampered.write_text(json.dumps(raw))
        # the verb in-process (the interpreter starts once, not ~50 times; the subprocess above covers the exit);
        # it re-checks with check_certificate, so INVALID (not a format error) is what exit 1 must say
        said = io.StringIO()
        with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
            rc = main(["check-certificate", str(tampered)])
        assert rc == 1 and said.getvalue().startswith("INVALID"), (f.name, said.getvalue())


# ---------------------------------------------------------------------------------------------- composition.json
def _check(path) -> tuple[int, str]:
    proc = subprocess.run([sys.executable, "-m", "verify", "check-certificate", str(path)], capture_output=True,
                          text=True, cwd=ROOT, timeout=600)
    return proc.returncode, proc.stdout + proc.stderr


def test_composition_certificate_lists_every_step_and_checks(run):
    _, out = run
    comp = json.loads((out / "certs" / "composition.json").read_text())
    kinds = {s["kind"] for s in comp["steps"]}
    assert {"domain", "goal", "limit", "envelope", "prepares", "reach"} <= kinds
    files = {s["file"] for s in comp["steps"]}
    assert files == {f.name for f in (out / "certs").glob("*.json")} - {"composition.json"}
    prep = next(s for s in comp["steps"] if s["id"] == "prepares/R3/SB13>S13S23")
    assert prep["from"] == "goal(SB13)" and prep["to"] == "domain(S13S23)"
    code, text = _check(out / "certs" / "composition.json")
    assert code == 0 and "VALID composition" in text, text


def _copy(out, tmp_path):
    import shutil

    target = tmp_path / "certs"
    shutil.copytree(out / "certs", target)
    return target


def test_composition_certificate_edited_swapped_deleted_or_reglued_fails_naming_the_step(run, tmp_path):
    _, out = run
    d = _copy(out, tmp_path)
    (d / "prepares.R3.SB13.S13S23.json").write_text((d / "prepares.R3.SB13.S13S23.json").read_text() + " ")
    code, text = _check(d / "composition.json")
    assert code == 1 and "prepares/R3/SB13>S13S23" in text and "sha256" in text, text

    d = _copy(out, tmp_path / "swap")
    a, b = d / "SB13.goal.json", d / "SB13.domain.json"
    ta, tb = a.read_text(), b.read_text()
    a.write_text(tb)
    b.write_text(ta)
    code, text = _check(d / "composition.json")
    assert code == 1 and "controller/SB13/" in text, text

    d = _copy(out, tmp_path / "delete")
    (d / "SB12.goal.json").unlink()
    code, text = _check(d / "composition.json")
    assert code == 1 and "controller/SB12/goal" in text and "missing" in text, text

    # re-glued: the goal step of SB13 points at its domain file, hash updated: every file checks, the glue not
    d = _copy(out, tmp_path / "reglue")
    comp = json.loads((d / "composition.json").read_text())
    dom = next(s for s in comp["steps"] if s["id"] == "controller/SB13/domain")
    goal = next(s for s in comp["steps"] if s["id"] == "controller/SB13/goal")
    goal["file"], goal["sha256"] = dom["file"], dom["sha256"]
    comp["steps"] = [s for s in comp["steps"] if s is not dom]
    (d / "composition.json").write_text(json.dumps(comp))
    code, text = _check(d / "composition.json")
    assert code == 1 and "SB13" in text, text


def test_every_certified_verdict_names_a_file_the_checker_accepts(run):
    """Walk the check-composition JSON: each CERTIFIED (any case) sits next to certificate files that check."""
    _, out = run
    report = json.loads((out / "report.json").read_text())
    checked: dict[str, bool] = {}

    def accepted(path: str) -> bool:
        if path not in checked:
            checked[path] = check_certificate(read_certificate(path)).valid
        return checked[path]

    found = []

    def walk(node, where):
        if isinstance(node, dict):
            verdict = node.get("verdict")
            if isinstance(verdict, str) and verdict.lower() == "certified":
                paths = []
                if isinstance(node.get("certificate"), str):
                    paths.append(node["certificate"])
                if isinstance(node.get("certificates"), dict):
                    paths += [p for p in node["certificates"].values() if p]
                if isinstance(node.get("files"), list):
                    paths += node["files"]
                if where == "report":  # the composition verdict: its composition.json must check
                    code, text = _check(node["composition_certificate"])
                    assert code == 0, text
                    paths.append(node["composition_certificate"])
                assert paths, f"{where}: CERTIFIED without a certificate file"
                assert all(p == node.get("composition_certificate") or accepted(p) for p in paths), where
                found.append(where)
            for k, v in node.items():
                walk(v, f"{where}.{k}")
        elif isinstance(node, list):
            # (degree, verdict, reason) rows such as common_lyapunov.linear_parts carry no file
            assert not (len(node) >= 2 and node[1] == "certified"), f"{where}: certified without a file"
            for i, v in enumerate(node):
                walk(v, f"{where}[{i}]")

    walk(report, "report")
    assert len(found) >= 20  # controllers, prepares and the certificate rows
    dwell = report["switched"]["dwell_time"]
    assert dwell["verdict"] == "linearised"


def test_ssc_certificates_are_bound_to_their_controller_and_side(run):
    """The S13S23 goal certificate names its SSC (side included); the checker re-derives the closed loop, so a
    certificate whose ``side`` (or gain) was flipped is rejected, not accepted as a claim about the mirror."""
    _, out = run
    path = next(p for p in (out / "certs").glob("*S13S23*goal*.json") if "nonsingular" not in p.name)
    data = json.loads(path.read_text())
    spec = data["claim"]["controller"]
    assert spec["kind"] == "SSC" and spec["side"] == "left" and spec["leaders"] == ["R1", "R2"]
    assert check_certificate(certificate_from_json(data)).valid
    for key, value in (("side", "right"), ("k1", "3"), ("d", "1/5")):
        bad = json.loads(path.read_text())
        bad["claim"]["controller"][key] = value
        result = check_certificate(certificate_from_json(bad))
        assert not result.valid and "not the closed loop" in result.reason, (key, result.reason)


def test_sdoc_certificates_are_bound_to_their_controller_and_obstacle(run, tmp_path):
    """AVOID3's certificates name the SDoC (gains, obstacle, delta0, branch); the checker re-derives the loop and
    the curvature box, so an edited spec is rejected, also inside a composition whose hashes were updated."""
    import hashlib

    _, out = run
    path = out / "certs" / "AVOID3.goal_beta0.json"
    data = json.loads(path.read_text())
    spec = data["claim"]["controller"]
    assert spec["kind"] == "SDoC" and spec["obstacle"]["name"] == "rock" and spec["delta0"] == "1/4"
    assert check_certificate(certificate_from_json(data)).valid
    for edit, words in ((lambda c: c.update(k0="2"), "not the closed loop"),
                        (lambda c: c.update(delta0="3/10"), "box of kap"),
                        (lambda c: c["obstacle"].update(radius="1/2"), "box of kap"),
                        (lambda c: c["geometry"].update(flip=-c["geometry"]["flip"]), "not the closed loop")):
        bad = json.loads(path.read_text())
        edit(bad["claim"]["controller"])
        result = check_certificate(certificate_from_json(bad))
        assert not result.valid and words in result.reason, result.reason
    d = _copy(out, tmp_path)
    bad = json.loads((d / path.name).read_text())
    bad["claim"]["controller"]["k1"] = "2"
    (d / path.name).write_text(json.dumps(bad))
    comp = json.loads((d / "composition.json").read_text())
    step = next(s for s in comp["steps"] if s["file"] == path.name)
    step["sha256"] = hashlib.sha256((d / path.name).read_bytes()).hexdigest()
    (d / "composition.json").write_text(json.dumps(comp))
    code, text = _check(d / "composition.json")
    assert code == 1 and "controller/AVOID3/goal_beta0" in text and "not the closed loop" in text, text
    # one set per branch: each goal glued to its own domain, so goals swapped between branches (hashes updated)
    # are valid files that the glue refuses
    comp = json.loads((out / "certs" / "composition.json").read_text())
    steps = {s["id"]: s for s in comp["steps"]}
    assert steps["controller/AVOID3/goal_beta0"]["kind"] == "goal"
    assert steps["controller/AVOID3/goal_beta0"]["from"] == "domain(AVOID3/beta0)"
    assert steps["controller/AVOID3/limit_w_max_betapi"]["to"] == "domain(AVOID3/betapi)"
    d = _copy(out, tmp_path / "branches")
    a, b = steps["controller/AVOID3/goal_beta0"], steps["controller/AVOID3/goal_betapi"]
    a["file"], b["file"], a["sha256"], b["sha256"] = b["file"], a["file"], b["sha256"], a["sha256"]
    (d / "composition.json").write_text(json.dumps(comp))
    code, text = _check(d / "composition.json")
    assert code == 1 and "AVOID3/beta" in text and "name different controllers" in text, text


def test_ssc_arcs_narrower_than_the_leaders_goals_imply_fail_the_composition(run, tmp_path):
    """The S13S23 goal with a narrower psi_jk arc is a valid file on its own (its box still contains the arc);
    the glue re-derives the arcs from goal(SB12) and l_d +- E_l and refuses it, naming the step."""
    import hashlib

    _, out = run
    d = _copy(out, tmp_path)
    path = d / "S13S23.goal.json"
    data = json.loads(path.read_text())
    centre, half = data["claim"]["controller"]["arcs"]["psi_jk"]
    data["claim"]["controller"]["arcs"]["psi_jk"] = [centre, str(Fraction(half) / 4)]
    assert check_certificate(certificate_from_json(data)).valid
    path.write_text(json.dumps(data))
    comp = json.loads((d / "composition.json").read_text())
    step = next(s for s in comp["steps"] if s["id"] == "controller/S13S23/goal")
    step["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    (d / "composition.json").write_text(json.dumps(comp))
    code, text = _check(d / "composition.json")
    assert code == 1 and "controller/S13S23/goal" in text and "narrower than the leaders' goals imply" in text, text
