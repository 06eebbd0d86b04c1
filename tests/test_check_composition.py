"""``verify check-composition`` end to end on the paper's 3-robot example (one run, shared by the tests)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from proofs.certificate import certificate_from_json, certificate_to_json, read_certificate
from proofs.checker import check_certificate

ROOT = Path(__file__).resolve().parents[1]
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
    files = sorted((out / "certs").glob("*.json"))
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
        else:
            continue
        tampered = out / f"tampered_{f.name}"
        tampered.write_text(json.dumps(raw))
        assert not check_certificate(certificate_from_json(raw)).valid, f.name
        proc = subprocess.run([sys.executable, "-m", "verify", "check-certificate", str(tampered)],
                              capture_output=True, text=True, cwd=ROOT)
        assert proc.returncode == 1, (f.name, proc.stdout)
