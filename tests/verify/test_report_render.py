"""The report's renderers on every kind of row (a refuted relation with its witness, an inconclusive one, the
switched-stability verdicts) without running the expensive checks: a real small composition report, extended."""

from __future__ import annotations

import json
from dataclasses import replace
from html import escape
from pathlib import Path

import yaml

from hybrid.config import load_config_text
from proofs.verdict import Verdict
from verify.composition import CompositionOptions, check_composition
from verify.formation.prepares import PreparesResult
from verify.report import ReportOptions, build_report, write_report

ROOT = Path(__file__).resolve().parents[2]


def test_every_row_kind_rendered_in_full(tmp_path):
    data = yaml.safe_load((ROOT / "examples" / "sbc_experiment.yaml").read_text())
    data["controllers"]["SB12b"] = dict(data["controllers"]["SB12"], psi_d=170.0)
    data["modes"]["other"] = {"R2": "SB12b"}
    formation = load_config_text(yaml.safe_dump(data), "two.yaml")
    options = ReportOptions(bounds=False, simulate=False, montecarlo_runs=0)
    base = build_report(formation, options, config="two.yaml")
    witness = {"point": {"l": "3/5", "psi": "17/6"}, "violated": "bearing", "value": "-1/100"}
    long_reason = "goal(SB12b) leaves domain(SB12) at the witness: " + "x" * 400
    prepares = (PreparesResult("R2", "SB12b", "SB12", Verdict.REFUTED, long_reason, -0.25, witness, None, 1, 0.1),
                PreparesResult("R2", "SB12", "SB12b", Verdict.INCONCLUSIVE, "split tree too deep", None, None, None,
                               64, 0.2))
    switched = {"candidate_18": {"modes": [{"mode": "track", "verdict": "refuted"}], "reason": "dV/dt > 0 at a point"},
                "dwell_time": {"verdict": "certified", "tau": 1.0001468868344143, "statement": "LOCAL: linearised"}}
    comp = replace(base.composition, prepares=prepares, switched=switched)
    out = write_report(replace(base, composition=comp), tmp_path / "r")
    html = out["html"].read_text()
    md = out["markdown"].read_text()
    for text in (long_reason, "split tree too deep", "LOCAL: linearised", "tau &lt;= 1.001 s", "17/6"):
        assert text in html, text
    assert long_reason in md and "| R2 | SB12b prepares SB12 |" in md
    shown = json.loads(out["json"].read_text())
    assert [p["verdict"] for p in shown["prepares"]] == ["REFUTED", "INCONCLUSIVE"]
    assert shown["prepares"][0]["witness"] == witness
    assert 'data-id="prepares/R2/SB12b&gt;SB12"' in html and 'class="verdict REFUTED"' in html
    assert (tmp_path / "r" / "figures" / "prepares.png").stat().st_size > 1000


def test_check_composition_accepts_both_call_forms(tmp_path):
    path = ROOT / "examples" / "sbc_experiment.yaml"
    formation = load_config_text(path.read_text(), str(path), source=path)
    opts = CompositionOptions(switched=False)
    new = check_composition(formation, opts)
    old = check_composition(formation, str(path), opts)
    assert [(r.id, r.verdict) for r in new.rows] == [(r.id, r.verdict) for r in old.rows]
    assert new.config == old.config == str(path)


def test_the_sampled_loop_is_reported_at_the_configs_own_camera_rate(tmp_path):
    """The report certifies the sampled, noisy loop as check-composition does and shows it beside the idealised
    rows: T*, the period, the estimation bounds and the verdict, at the config's rate (here lowered to 2 Hz,
    where no SBC follower is CERTIFIED), never a rate written into the page."""
    data = yaml.safe_load((ROOT / "examples" / "sbc_experiment.yaml").read_text())
    data["sensors"]["rate"] = 2.0
    formation = load_config_text(yaml.safe_dump(data), "two_hertz.yaml")
    report = build_report(formation, ReportOptions(bounds=False, simulate=False, montecarlo_runs=0),
                          config="two_hertz.yaml")
    loops = report.composition.loops
    assert loops and all("sampled_loop" in x for x in loops.values())
    out = write_report(report, tmp_path / "r")
    html, md = out["html"].read_text(), out["markdown"].read_text()
    shown = json.loads(out["json"].read_text())
    for row in shown["controllers"]:
        s = loops[row["controller"]]["sampled_loop"]
        assert row["sampled_loop"]["verdict"] == s["verdict"] != "CERTIFIED"
        assert row["sampled_loop"]["assumptions"]["sample_period_s"] == 0.5
        assert escape(row["assumptions"]["leader_region"], quote=False) in html
    for page in (html, md):
        assert "The sampled, noisy loop" in page and "T = 500.00 ms (2 Hz)" in page
        assert "2 Hz camera" in page and "30 Hz" not in page
    assert 'data-id="sampled/SB12"' in html
    skipped = build_report(formation, ReportOptions(bounds=False, simulate=False, montecarlo_runs=0, sampled=False),
                           config="two_hertz.yaml")
    assert all("sampled_loop" not in x for x in skipped.composition.loops.values())
