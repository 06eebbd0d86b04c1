"""EKF runs checked against the sampled-loop certificates (issue 15, item 2): alarms, assumption violations.

The example's 30 Hz loop has no CERTIFIED sampled-loop certificate (``check-composition``), so the module uses
a copy of ``examples/three_robots.yaml`` with R1 and R2 only (SB12), a 500 Hz camera with little noise and
estimation bounds the EKF then meets after its warm-up (measured: heading 0.35 deg, w 0.015 rad/s after 2 s,
against the bounds 0.6 deg and 0.025 rad/s): there SB12's sampled-loop certificate is CERTIFIED, and the EKF
runs can be checked against it. Runs are few and short (6 s at 500 Hz).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from hybrid.config import load_config
from proofs.verdict import Verdict
from sim.montecarlo import MonteCarloOptions
from verify.cli import main
from verify.crosscheck.certified_regions import certified_campaign, load_composition, reference_inputs
from verify.crosscheck.montecarlo import run_montecarlo
from verify.formation.domains import DomainOptions, certify_controllers
from verify.formation.sampled import SampledOptions, certify_sampled, sampled_row

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"
FAST = DomainOptions(grid=2000, box_steps=6)
RUNS, DURATION, WARMUP = 12, 6.0, 2.0


@pytest.fixture(scope="module")
def fast_loop(tmp_path_factory) -> Path:
    data = yaml.safe_load((EXAMPLES / "three_robots.yaml").read_text())
    data["robots"] = [r for r in data["robots"] if r["name"] in ("R1", "R2")]
    data["controllers"] = {"SB12": data["controllers"]["SB12"]}
    data["modes"] = {"q1": {"R2": "SB12"}}
    for key in ("switching", "obstacles", "constants"):
        data.pop(key)
    data["desired_mode"] = data["initial_mode"] = "q1"
    data["sensors"].update(rate=500, range_noise=5e-5, bearing_noise=0.003)
    data["assumptions"]["estimation"] = {"range_error": 0.001, "bearing_error": 0.05, "heading_error": 0.6,
                                         "v_error": 0.004, "w_error": 0.025}
    path = tmp_path_factory.mktemp("robust") / "fast_loop.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def report(fast_loop, tmp_path_factory) -> Path:
    """Rows as ``check-composition --json`` writes them (idealised verdict and sets, ``sampled_loop`` block)."""
    f = load_config(fast_loop)
    results = certify_controllers(f, FAST)
    loops = certify_sampled(f, results, options=SampledOptions(bisection=4))
    assert loops["SB12"].verdict is Verdict.CERTIFIED, loops["SB12"].reason

    def region(r):
        return {"e_l": float(r.e_l), "e_psi_deg": math.degrees(float(r.e_psi)),
                "e_theta_deg": math.degrees(float(r.e_theta_bound))}

    rows = [{"name": n, "robot": r.robot, "kind": r.kind, "verdict": r.verdict.name, "domain": region(r.domain),
             "goal": region(r.goal), **sampled_row(f, loops[n])} for n, r in results.items()]
    path = tmp_path_factory.mktemp("robust") / "R.json"
    path.write_text(json.dumps({"controllers": rows}))
    return path


def _campaign(formation, sets, **kw):
    regions, setups, _ = certified_campaign(formation, sets, reference_inputs(formation, segment=100.0))
    opts = MonteCarloOptions(n_runs=RUNS, seed=3, duration=DURATION, robust_warmup=WARMUP, progress=False,
                             outer="validity", **kw)
    return run_montecarlo(formation, opts, regions, setups).reports[0]


def test_ekf_runs_inside_the_assumptions_are_checked_without_alarm(fast_loop, report):
    f = load_config(fast_loop)
    r = _campaign(f, load_composition(report, f))
    rb = r.robust
    assert rb["claim"] is not None and rb["claim"]["sample_period_s"] == pytest.approx(1 / 500)
    assert rb["ekf_runs"] == RUNS and rb["checked"] + rb["assumption_violations"] == RUNS
    assert rb["checked"] >= 2, rb  # the runs the claim is about exist ...
    assert rb["alarms"] == 0 and r.robust_alarm_count == 0 and not r.robust_alarms  # ... and it holds for them
    bounds = [rb["claim"][k] for k in ("range_error_m", "bearing_error_deg", "heading_error_deg",
                                       "leader_v_error_m_s", "leader_w_error_rad_s")]
    seen = list(rb["observed_errors_max"].values())
    bounds[1], bounds[2] = math.radians(bounds[1]), math.radians(bounds[2])
    assert all(0 < s <= b * (1 + 1e-6) for s, b in zip(seen, bounds, strict=True)), (seen, bounds)
    assert rb["k0_s_max"] <= WARMUP


def test_a_shrunk_robust_goal_is_a_soundness_alarm_exit_1(fast_loop, report, tmp_path, capsys):
    """A report claiming an orientation goal 0.03x the certified one: runs cross that thin slab while they
    converge to their true ultimate band and leave it again, under the assumptions: alarms (left the goal)."""
    data = json.loads(report.read_text())
    goal = data["controllers"][0]["sampled_loop"]["goal"]
    goal["e_theta_deg"] *= 0.03
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(data))
    out = tmp_path / "mc.json"
    argv = [str(fast_loop), "-n", str(RUNS), "--seed", "3", "--duration", str(DURATION), "--ekf-warmup",
            str(WARMUP), "--quiet", "--json", str(out)]
    assert main(["montecarlo", *argv, "--composition", str(tampered)]) == 1
    text = capsys.readouterr().out
    assert "SOUNDNESS ALARM (EKF loop vs sampled-loop certificate)" in text
    row = json.loads(out.read_text())["controllers"][0]
    assert row["robust_alarm_count"] >= 1 and row["alarm_count"] == 0  # the ideal loop's claim is untouched
    assert row["robust"]["alarms"] == row["robust_alarm_count"] <= row["robust"]["ekf_runs"]  # any run's steps count
    assert all(a["left_goal"] or a["left_domain"] for a in row["robust_alarms"])
    # the untampered report: the same runs, no alarm, the counts printed per controller
    assert main(["montecarlo", *argv, "--composition", str(report)]) == 0
    text = capsys.readouterr().out
    assert "EKF runs checked" in text and "conservatism" in text and "0 alarms" in text


def test_an_estimation_bound_below_what_the_ekf_achieves_is_a_violation_not_an_alarm(fast_loop, report):
    """The same certificate, the example's camera noise (0.01 m, 0.5 deg): the EKF's errors exceed the bounds."""
    f = load_config(fast_loop)
    noisy = replace(f, sensors=replace(f.sensors, range_noise=0.01, bearing_noise=math.radians(0.5)))
    r = _campaign(noisy, load_composition(report, f))
    rb = r.robust
    assert rb["checked"] == 0 and rb["alarms"] == 0 and r.robust_alarm_count == 0
    assert rb["assumption_violations"] == RUNS
    errors = {"range_error", "bearing_error", "heading_error", "v_error", "w_error"}
    assert sum(v for k, v in rb["violations_by_reason"].items() if k in errors) == RUNS, rb["violations_by_reason"]


def test_no_certified_sampled_loop_means_no_ekf_check_and_says_why(fast_loop, report):
    f = load_config(fast_loop)
    sets = load_composition(report, f)
    slow = {n: replace(s, sampled=replace(s.sampled, verdict="INCONCLUSIVE", reason="T* below the period"))
            for n, s in sets.items()}
    _, setups, _ = certified_campaign(f, slow)
    assert setups["SB12"].robust is None and "T* below the period" in setups["SB12"].robust_note
    # a row whose leader envelope is missing (an older report) is not turned into a claim either
    old = {n: replace(s, sampled=replace(s.sampled, leader_envelope=None)) for n, s in sets.items()}
    _, setups, _ = certified_campaign(f, old)
    assert setups["SB12"].robust is None and "leader_envelope" in setups["SB12"].robust_note
    assert np.isfinite(sets["SB12"].sampled.period)
