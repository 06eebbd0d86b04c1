"""Monte Carlo cross-check of certified domains and goals (issue 5, section 3; issue 7's executors).

Certifying the whole three-robot example takes about a minute (SB23 and S13S23 dominate), so the
module certifies a copy of ``examples/three_robots.yaml`` that keeps only SB12 and SB13 (mode q1):
their domains and goals depend only on the reference robot's envelope and on their own parameters,
so they are the same as in the full example (checked against the numbers of
``verify check-composition examples/three_robots.yaml``), in about 2 s.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from hybrid.config import load_config
from sim.montecarlo import MonteCarloOptions, relative_state, reproduce_alarm
from verify.cli import main
from verify.crosscheck.certified_regions import (
    CertifiedSets,
    CompositionFileError,
    certified_campaign,
    certify_in_process,
    domain_region,
    load_composition,
    reference_inputs,
    widened,
)
from verify.crosscheck.montecarlo import run_montecarlo

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"

#: domain (e_l [m], e_psi [deg], e_theta [deg]) of SB12 and SB13 in ``check-composition`` of the full example
FULL_REPORT_DOMAINS = {"SB12": (0.097998046875, 6.533203124995614, 89.99421312625934),
                       "SB13": (0.10546875, 7.0311927042500395, 89.99421312625934)}


@pytest.fixture(scope="module")
def reduced_config(tmp_path_factory) -> Path:
    data = yaml.safe_load((EXAMPLES / "three_robots.yaml").read_text())
    data["controllers"] = {k: v for k, v in data["controllers"].items() if k in ("SB12", "SB13")}
    data["modes"] = {"q1": {"R2": "SB12", "R3": "SB13"}}
    data.pop("switching")
    data["desired_mode"] = data["initial_mode"] = "q1"
    path = tmp_path_factory.mktemp("mc") / "sb12_sb13.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def certified(reduced_config):
    formation = load_config(reduced_config)
    return formation, certify_in_process(formation)


@pytest.fixture(scope="module")
def composition_file(certified, tmp_path_factory) -> Path:
    """The certified sets written in the ``check-composition --json`` format."""
    _, sets = certified

    def region(t):
        return {"e_l": t[0], "e_psi_deg": math.degrees(t[1]), "rho": 1 - math.cos(t[2]),
                "e_theta_deg": math.degrees(t[2])}

    path = tmp_path_factory.mktemp("mc") / "R.json"
    path.write_text(json.dumps({"controllers": [
        {"name": s.controller, "robot": s.robot, "kind": s.kind, "verdict": s.verdict, "domain": region(s.domain),
         "goal": region(s.goal)} for s in sets.values()]}))
    return path


def _options(**kw):
    base = dict(n_runs=200, seed=11, duration=12.0, progress=False)
    base.update(kw)
    return MonteCarloOptions(**base)


def test_certified_sets_match_the_full_example(certified, composition_file):
    formation, sets = certified
    for name, (e_l, e_psi, e_theta) in FULL_REPORT_DOMAINS.items():
        assert sets[name].certified
        assert sets[name].domain == pytest.approx((e_l, math.radians(e_psi), math.radians(e_theta)), rel=1e-9)
    again = load_composition(composition_file, formation)
    for name in sets:
        assert again[name].domain == pytest.approx(sets[name].domain)
        assert again[name].goal == pytest.approx(sets[name].goal)
    box = domain_region(formation, sets["SB12"])
    assert box.certified and box.names == ("l", "psi", "e_theta")
    assert box.contains(np.array([1.0, math.pi / 2, 1.5])) and not box.contains(np.array([1.0, math.pi / 2, 1.6]))


def test_no_soundness_alarm_in_certified_domains(certified):
    formation, sets = certified
    regions, setups, notes = certified_campaign(formation, sets, reference_inputs(formation, profiles_per_chunk=2))
    assert not notes and set(regions) == {"SB12", "SB13"}
    result = run_montecarlo(formation, _options(), regions, setups)
    assert result.alarm_count == 0
    for rep in result.reports:
        assert rep.certified and rep.runs == 200 and rep.ideal["inside_runs"] >= 100
        assert rep.success_fraction == 1.0
        assert rep.volume_ratio >= 1.0  # the empirical basin contains the certified domain
        assert rep.ekf["ekf_success_rate"] > 0.9
        assert rep.sets["goal"]["certified"] and rep.sets["reference"]["w_max"] == pytest.approx(0.1)


def test_a_wrong_certified_region_raises_alarms(certified):
    """Bearing errors 20x the certified box (|psi - psi^d| up to 130 deg): the inputs saturate, the
    outputs stop decaying monotonically and leave the box."""
    formation, sets = certified
    regions, setups, _ = certified_campaign(formation, sets, reference_inputs(formation, profiles_per_chunk=1))
    wrong = {"SB12": widened(regions["SB12"], 20.0, "psi")}
    result = run_montecarlo(formation, _options(controllers=("SB12",), n_runs=100), wrong, setups)
    (rep,) = result.reports
    assert rep.alarm_count > 0 and rep.alarms[0]["left_region"]
    assert rep.alarms[0]["saturated"]  # ... because the commands hit the limits the certificate kept clear of
    alarm = rep.alarms[0]
    assert set(alarm["initial_state"]) == {"l", "psi", "e_theta"}
    # the alarm's run is reproduced from what the report records
    again = reproduce_alarm(formation, alarm)
    state = relative_state(formation.controller("SB12"), again.poses[:, 0], ["R1", "R2", "R3"], 0.1)
    np.testing.assert_allclose(state[0], [alarm["initial_state"][k] for k in ("l", "psi", "e_theta")], atol=1e-9)
    centre = np.mean(wrong["SB12"].bounding_box(), axis=0)
    state[:, 1:] = centre[1:] + np.angle(np.exp(1j * (state[:, 1:] - centre[1:])))
    assert not wrong["SB12"].contains(state).all()


def test_cli_same_results_in_process_and_on_workers(reduced_config, composition_file, tmp_path, capsys):
    common = ["montecarlo", str(reduced_config), "-n", "20", "--seed", "5", "--controller", "SB13",
              "--composition", str(composition_file), "--duration", "8", "--chunk-size", "10", "--no-progress"]
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(common + ["--json", str(a)]) == 0
    assert main(common + ["--json", str(b), "--workers", "2"]) == 0
    ja, jb = json.loads(a.read_text()), json.loads(b.read_text())
    assert ja["controllers"] == jb["controllers"] and ja["alarm_count"] == 0
    (rep,) = ja["controllers"]
    assert rep["controller"] == "SB13" and rep["runs"] == 20 and rep["alarm_count"] == 0
    assert rep["success_fraction"] == 1.0 and rep["volume_ratio"] >= 1.0
    assert {"abs_v_error", "abs_w_error", "abs_heading_error_deg"} <= set(rep["ekf_errors"])
    assert "montecarlo" in ja["timings"]


def test_the_same_campaign_on_a_local_dask_cluster(reduced_config, composition_file, tmp_path):
    """Issue 7: in-process, 2 local workers and a LocalCluster of 2 workers give identical reports."""
    distributed = pytest.importorskip("distributed")
    common = ["montecarlo", str(reduced_config), "-n", "16", "--seed", "9", "--controller", "SB12",
              "--composition", str(composition_file), "--duration", "6", "--chunk-size", "4", "--no-progress"]
    outs = {name: tmp_path / f"{name}.json" for name in ("inprocess", "pool", "dask")}
    assert main(common + ["--json", str(outs["inprocess"])]) == 0
    assert main(common + ["--json", str(outs["pool"]), "--workers", "2"]) == 0
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as c:
        assert main(common + ["--json", str(outs["dask"]), "--scheduler", c.scheduler_address]) == 0
    reports = {name: json.loads(path.read_text())["controllers"] for name, path in outs.items()}
    assert reports["inprocess"] == reports["pool"] == reports["dask"]
    assert reports["dask"][0]["runs"] == 16 and reports["dask"][0]["alarm_count"] == 0


def test_cli_bad_composition(reduced_config, tmp_path):
    cfg = str(reduced_config)
    assert main(["montecarlo", cfg, "--composition", str(tmp_path / "none.json")]) == 2
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"controllers": [{"name": "SB99", "robot": "R2", "kind": "SBC", "verdict": "CERTIFIED",
                                                "domain": None, "goal": None}]}))
    assert main(["montecarlo", cfg, "--composition", str(bad)]) == 2
    with pytest.raises(CompositionFileError, match="SB99"):
        load_composition(bad, load_config(reduced_config))
    assert main(["montecarlo", cfg, "--workers", "0", "--default-regions"]) == 2


def test_uncertified_controllers_get_a_note(certified):
    formation, sets = certified
    partial = dict(sets)
    partial["SB13"] = CertifiedSets("SB13", "R3", "SBC", "INCONCLUSIVE", None, None, "test")
    regions, setups, notes = certified_campaign(formation, partial)
    assert set(regions) == {"SB12"} and any("SB13" in n for n in notes)


def test_in_process_certification_goes_through_the_cache(tmp_path, capsys):
    """Without --composition the Monte Carlo certifies first; with --cache DIR a second run loads that
    certification (every certificate re-checked) and gives the same report."""
    sbc = EXAMPLES / "sbc_experiment.yaml"
    cache = tmp_path / "cache"
    common = ["montecarlo", str(sbc), "-n", "6", "--seed", "2", "--cache", str(cache)]
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(common + ["--json", str(a)]) == 0
    first = capsys.readouterr().err
    assert main(common + ["--json", str(b)]) == 0
    second = capsys.readouterr().err
    assert "loaded from the cache" not in first and "loaded from the cache" in second
    assert json.loads(a.read_text())["controllers"] == json.loads(b.read_text())["controllers"]
    assert main(["montecarlo", str(sbc), "-n", "6", "--cache", str(a)]) == 2  # a file, not a directory
    assert "--cache: not a directory" in capsys.readouterr().err
