"""The Monte Carlo engine: regions, campaign statistics, soundness alarms, the CLI verb."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hybrid.config import load_config
from sim.certificate_regions import region_from_certificate
from sim.montecarlo import (
    MonteCarloOptions,
    default_region,
    place_initial_states,
    relative_state,
    reproduce_alarm,
)
from sim.regions import BoxRegion, RegionFileError, SampleRegion, SublevelRegion, load_region
from verify.cli import main
from verify.crosscheck.montecarlo import run_montecarlo

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_box_and_sublevel_regions():
    box = BoxRegion(("a", "b"), (0.0, -1.0), (2.0, 1.0))
    assert isinstance(box, SampleRegion) and box.volume() == pytest.approx(4.0)
    pts = box.sample(np.random.default_rng(0), 500)
    assert box.contains(pts).all() and not box.contains(np.array([2.5, 0.0]))
    disc = SublevelRegion(("a", "b"), lambda x: (x[..., 0] - 1) ** 2 + x[..., 1] ** 2, 1.0, (0.0, -1.0), (2.0, 1.0))
    assert isinstance(disc, SampleRegion)
    assert disc.contains(disc.sample(np.random.default_rng(1), 300)).all()
    assert disc.volume() == pytest.approx(math.pi, rel=0.02)
    wide = box.scaled(2.0, floor=[0.5, -np.inf])
    assert wide.lower == (0.5, -2.0) and wide.upper == (3.0, 2.0)


def test_region_files(tmp_path):
    good = tmp_path / "SB12.json"
    good.write_text(json.dumps({"controller": "SB12", "variables": ["l", "psi", "e_theta"],
                                "region": {"type": "sublevel", "level": 0.05, "lower": [0.1, 2.0, -1.0],
                                           "upper": [1.1, 4.3, 1.0],
                                           "polynomial": {"monomials": [[2, 0, 0], [1, 0, 0], [0, 0, 0], [0, 0, 2]],
                                                          "coefficients": [1.0, -1.2, 0.36, 0.1]}}}))
    name, region = load_region(good)
    assert name == "SB12" and region.certified
    assert region.contains(np.array([0.6, 3.0, 0.0])) and not region.contains(np.array([0.9, 3.0, 0.0]))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"controller": "SB12", "variables": ["l"], "region": {"type": "box"}}))
    with pytest.raises(RegionFileError, match="bad.json"):
        load_region(bad)
    with pytest.raises(RegionFileError, match="not found"):
        load_region(tmp_path / "none.json")


def test_placement_realises_the_sampled_states():
    f = load_config(EXAMPLES / "three_robots.yaml")
    names = [r.name for r in f.robots]
    for cname in ("SB13", "SB23", "S13S23"):
        ctrl = f.controller(cname)
        region = default_region(f, ctrl)
        states = region.sample(np.random.default_rng(2), 50)
        poses, valid = place_initial_states(f, ctrl, states)
        back = relative_state(ctrl, poses, names, 0.1)
        diff = back - states
        diff[:, 1:] = np.angle(np.exp(1j * diff[:, 1:])) if cname.startswith("SB") else diff[:, 1:]
        diff[:, 2] = np.angle(np.exp(1j * diff[:, 2]))
        np.testing.assert_allclose(diff[valid], 0.0, atol=1e-9)


def _small(**kw):
    base = dict(n_runs=40, seed=7, duration=8.0, progress=False, controllers=("SB12",))
    base.update(kw)
    return MonteCarloOptions(**base)


def test_campaign_statistics_and_reproducibility():
    f = load_config(EXAMPLES / "sbc_experiment.yaml")
    a = run_montecarlo(f, _small())
    b = run_montecarlo(f, _small())
    (ra,) = a.reports
    assert ra.runs == 40 and ra.ideal["inside_runs"] >= 20
    assert ra.ideal["inside_reached"] > 0.9 and ra.ekf["inside_reached"] > 0.8
    assert ra.ekf["ekf_success_rate"] > 0.8 and ra.ekf_errors["abs_heading_error_deg"]["median"] < 10
    assert ra.volume_ratio > 1.0 and not ra.certified and ra.alarm_count == 0
    assert json.dumps(a.to_json(), default=str) == json.dumps(b.to_json(), default=str)
    c = run_montecarlo(f, _small(seed=8))
    assert not np.array_equal(c.reports[0].scatter["states"], ra.scatter["states"])
    chunked = run_montecarlo(f, _small(chunk_size=15))  # 3 chunks, same totals
    assert chunked.reports[0].ideal["inside_runs"] + chunked.reports[0].ideal["outer_runs"] == 40


def test_unsound_certificate_raises_alarms_and_exit_1(tmp_path, capsys):
    cert = tmp_path / "certs"
    cert.mkdir()
    # "certifies" almost everything, including the follower facing away from its leader: must be refuted
    (cert / "SB12.json").write_text(json.dumps({
        "controller": "SB12", "variables": ["l", "psi", "e_theta"],
        "region": {"type": "box", "lower": [0.1, 0.5, -3.1], "upper": [2.5, 5.8, 3.1]}}))
    out = tmp_path / "mc.json"
    code = main(["montecarlo", str(EXAMPLES / "sbc_experiment.yaml"), "-n", "30", "--seed", "3", "--certificates",
                 str(cert), "--json", str(out), "--duration", "6", "--no-progress"])
    assert code == 1
    text = capsys.readouterr().out
    assert "SOUNDNESS ALARM: seed 3" in text
    data = json.loads(out.read_text())
    alarm = data["controllers"][0]["alarms"][0]
    assert data["alarm_count"] > 0 and set(alarm["initial_state"]) == {"l", "psi", "e_theta"}
    # the alarm is reproducible from what the report says
    f = load_config(EXAMPLES / "sbc_experiment.yaml")
    again = reproduce_alarm(f, alarm, duration=6.0)
    state = relative_state(f.controller("SB12"), again.poses[:, 0], ["R1", "R2"], 0.1)
    box = BoxRegion(("l", "psi", "e_theta"), (0.1, 0.5, -3.1), (2.5, 5.8, 3.1))
    lo, hi = box.bounding_box()
    state[:, 1:] = ((lo + hi) / 2)[1:] + np.angle(np.exp(1j * (state[:, 1:] - ((lo + hi) / 2)[1:])))
    final = state[-31:].mean(axis=0)  # the campaign's goal is judged on the last second
    reached = abs(final[0] - 0.6) < 0.05 and abs(np.angle(np.exp(1j * (final[1] - np.pi)))) < math.radians(5)
    assert box.contains(state).all() == (not alarm["left_region"])
    assert reached == (not alarm["missed_goal"])


def test_sound_small_certificate_passes(tmp_path):
    cert = tmp_path / "certs"
    cert.mkdir()
    f = load_config(EXAMPLES / "sbc_experiment.yaml")
    # l and psi converge monotonically under SBC, so a box in them is invariant; e_theta (the internal
    # dynamics) overshoots a little, so its range is wider
    box = default_region(f, f.controller("SB12"), half_l=0.05, half_angle=math.radians(5))
    lower, upper = list(box.lower), list(box.upper)
    lower[2], upper[2] = lower[2] - 0.8, upper[2] + 0.8
    (cert / "SB12.json").write_text(json.dumps({"controller": "SB12", "variables": list(box.names),
                                                "region": {"type": "box", "lower": lower, "upper": upper}}))
    plot = tmp_path / "mc.png"
    code = main(["montecarlo", str(EXAMPLES / "sbc_experiment.yaml"), "-n", "20", "--seed", "1", "--certificates",
                 str(cert), "--plot", str(plot), "--duration", "6"])
    assert code == 0 and plot.stat().st_size > 10_000
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["certs", "mc.png"]  # atomic: no temporary file left


def test_cli_bad_input(tmp_path):
    cfg = str(EXAMPLES / "sbc_experiment.yaml")
    assert main(["montecarlo", cfg, "-n", "1"]) == 2
    assert main(["montecarlo", cfg, "--certificates", str(tmp_path / "nope")]) == 2
    assert main(["montecarlo", cfg, "--controller", "NOPE", "-n", "4"]) == 2


def _write_roa_certificate(path, level):
    """A formcert-certificate/1 roa claim V = e1^2 + e2^2 + e3^2 <= level in SBC error coordinates."""
    from fractions import Fraction

    from proofs.certificate import Certificate, Claim, SystemSpec, write_certificate
    from proofs.claims import LevelClaimData
    from proofs.polynomial import Polynomial

    names = ("e1", "e2", "e3")
    x = [Polynomial.variable(names, n) for n in names]
    system = SystemSpec(states=names, parameters=(), dynamics=tuple(-xi for xi in x),
                        equilibrium=(Fraction(0),) * 3)
    V = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
    write_certificate(Certificate(Claim("roa", system, LevelClaimData(V, Fraction(level))), ()), path)


def test_formcert_certificate_becomes_a_sublevel_region(tmp_path):
    f = load_config(EXAMPLES / "sbc_experiment.yaml")
    ctrl = f.controller("SB12")
    path = tmp_path / "SB12.json"
    _write_roa_certificate(path, "1/100")
    region = region_from_certificate(path, f, ctrl)
    assert region.certified and region.names == ("l", "psi", "e_theta")
    assert region.contains(np.array([0.6, math.pi, 0.0])) and not region.contains(np.array([0.8, math.pi, 0.0]))
    assert region.volume() == pytest.approx(4 / 3 * math.pi * 0.1 ** 3, rel=0.1)
    pts = region.sample(np.random.default_rng(0), 200)
    assert np.all((pts[:, 0] - 0.6) ** 2 + (pts[:, 1] - math.pi) ** 2 + pts[:, 2] ** 2 <= 0.01 + 1e-12)
    # a certificate in the directory is picked up by the CLI by its file name (e_theta ~ 0.5 on the circle,
    # so this ball about e_theta = 0 is not invariant there: the campaign must raise alarms)
    code = main(["montecarlo", str(EXAMPLES / "sbc_experiment.yaml"), "-n", "10", "--certificates", str(tmp_path),
                 "--duration", "4", "--no-progress"])
    assert code == 1
