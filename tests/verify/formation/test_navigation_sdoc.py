"""AutonNavig's reach certificate and SDoC's domain and goal (issue 4), on ``examples/three_robots.yaml``.

* NAV3 (speed 0.8, k = 2, R3's w_max = 4) is certified to bring R1 or R2 within r2 = 3 m from 6 m; a
  follower not faster than its leaders is refuted with an exact witness, which a simulation of the
  simulator's own law confirms; a flipped heading gain is never certified; tampered certificates are
  rejected by ``verify check-certificate`` (exit 1); simulated runs started inside the certified set reach
  range within the certified time.
* AVOID3's internal model is the simulator's law (finite differences of ``sim/controllers.py::sdoc_law``
  with ``sim/obstacles.py``); its domain and goal are certified with exact ``angle_band`` claims.
"""

from __future__ import annotations

import dataclasses
import json
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import yaml

from hybrid.config import load_config
from proofs.certificate import certificate_from_json, certificate_to_json, write_certificate
from proofs.checker import check_certificate
from proofs.reach_claims import NavEscapeWitness, check_nav_escape
from proofs.verdict import Verdict
from verify.cli import main as verify_main
from verify.formation.domains import DomainOptions, certify_sbc, reference_envelope
from verify.formation.kinds.navigation import NavigationResult, certify_navigation
from verify.formation.kinds.sdoc import SDoCResult, certify_sdoc, sdoc_eta_dot, sdoc_internal_model

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"


@pytest.fixture(scope="module")
def formation():
    return load_config(EXAMPLES / "three_robots.yaml")


@pytest.fixture(scope="module")
def leaders(formation):
    """R2's SB12 certificate (its goal envelope and goal pose) and the envelopes NAV3 needs."""
    sb12 = certify_sbc(formation, formation.controller("SB12"), reference_envelope(formation))
    assert sb12.verdict is Verdict.CERTIFIED and sb12.envelope is not None
    return {"R1": reference_envelope(formation), "R2": sb12.envelope}, {"SB12": sb12}


@pytest.fixture(scope="module")
def nav(formation, leaders):
    envelopes, results = leaders
    return certify_navigation(formation, formation.controller("NAV3"), envelopes, results)


def _with_controller(formation, name, **changes):
    ctrls = tuple(dataclasses.replace(c, **changes) if c.name == name else c for c in formation.controllers)
    return dataclasses.replace(formation, controllers=ctrls)


# ---------------------------------------------------------------------------------------------- AutonNavig
def test_nav_certified_on_the_example(nav):
    assert isinstance(nav, NavigationResult)
    assert nav.verdict is Verdict.CERTIFIED, nav.reason
    r = nav.reach
    assert r.leaders == ("R1", "R2") and r.radius == 3.0 and r.r_max == 6.0
    # the leader envelope is R2's certified one (faster than R1's V_max = 0.55)
    assert 0.55 < r.leader_speed < 0.8 and "certified goal envelope" in r.leader_speed_source
    assert 0 < r.spread < math.radians(25) and r.top > math.radians(165)
    assert 0 < r.time < 120
    (name, cert), = nav.certificates
    assert name == "reach" and cert.claim.kind == "nav_reach"
    again = certificate_from_json(certificate_to_json(cert))
    assert check_certificate(again).valid


def test_nav_refuted_with_witness_when_not_faster(formation, leaders):
    envelopes, results = leaders
    slow = _with_controller(formation, "NAV3", speed=0.6)  # <= R2's certified speed bound 0.661
    res = certify_navigation(slow, slow.controller("NAV3"), envelopes, results)
    assert res.verdict is Verdict.REFUTED, res.reason
    wit = res.reach.witness
    assert wit["initial"]["beta"] == "0" and Fraction(wit["rho_dot"]) >= 0
    w = NavEscapeWitness(Fraction(wit["follower_speed"]), Fraction(wit["leader"]["v"]), Fraction(wit["initial"]["rho"]))
    assert check_nav_escape(w, Fraction(2), Fraction(1, 10))
    # speed equal to the reference's V_max, single leader: refuted too (rho' = 0 exactly)
    assert not check_nav_escape(NavEscapeWitness(Fraction(9, 10), Fraction(1, 2), Fraction(3)), Fraction(2),
                                Fraction(1, 10))


def test_escape_witness_in_the_simulators_law():
    """The witness run with sim/controllers.py's law: the distance never shrinks (leader as fast, straight away)."""
    from sim.controllers import auton_navig_law

    speed, v_leader, d, dt = 0.55, 0.55, 0.1, 0.01
    leader = np.array([3.0, 0.0, 0.0])
    follower = np.array([-0.1, 0.0, 0.0])  # camera point at the origin, facing the leader
    dist0 = None
    for _ in range(3000):
        th = follower[2]
        dx = leader[0] - follower[0] - d * math.cos(th)
        dy = leader[1] - follower[1] - d * math.sin(th)
        rng, bearing = math.hypot(dx, dy), math.atan2(dy, dx) - th
        dist0 = rng if dist0 is None else dist0
        assert rng >= dist0 - 1e-9
        v, w, _ = auton_navig_law(np.array(bearing), speed, 2.0)
        follower = follower + dt * np.array([float(v) * math.cos(th), float(v) * math.sin(th), float(w)])
        leader = leader + dt * np.array([v_leader, 0.0, 0.0])


def test_flipped_heading_gain_is_never_certified(formation, leaders, nav):
    envelopes, results = leaders
    flipped = _with_controller(formation, "NAV3", k=-2.0)
    res = certify_navigation(flipped, flipped.controller("NAV3"), envelopes, results)
    assert res.verdict is not Verdict.CERTIFIED
    # and the valid certificate with k flipped in its claim is rejected by the checker
    cert = nav.certificates[0][1]
    bad = dataclasses.replace(cert, claim=dataclasses.replace(
        cert.claim, data=dataclasses.replace(cert.claim.data, k=-cert.claim.data.k)))
    assert not check_certificate(bad).valid


@pytest.mark.parametrize("key, value", [("time", "10"), ("leader_speed", "7/10"), ("k", "-2"), ("speed", "1/2"),
                                        ("spread", "0"), ("w_max", "1")])
def test_tampered_reach_certificate_rejected_by_the_cli(nav, tmp_path, capsys, key, value):
    path = tmp_path / "reach.json"
    write_certificate(nav.certificates[0][1], path)
    assert verify_main(["check-certificate", str(path)]) == 0
    data = json.loads(path.read_text())
    data["claim"][key] = value
    path.write_text(json.dumps(data))
    assert verify_main(["check-certificate", str(path)]) == 1
    assert "INVALID" in capsys.readouterr().out


def test_tampered_split_tree_rejected(nav, tmp_path):
    path = tmp_path / "reach.json"
    write_certificate(nav.certificates[0][1], path)
    data = json.loads(path.read_text())
    data["claim"]["trees"] = {name: "leaf" for name in data["claim"]["trees"]}  # no bisection: not provable
    path.write_text(json.dumps(data))
    assert verify_main(["check-certificate", str(path)]) == 1


def test_simulation_reaches_range_within_the_certified_time(formation, nav):
    """Runs started inside the certified set (rho_min <= R_max, bearings <= Gamma_t) reach r2 within T."""
    from sim.batch import SimulationOptions, simulate

    r = nav.reach
    shape = formation.desired_shape("q4")  # R2 starts in its SB12 goal, R1 at the origin heading 0
    rng = np.random.default_rng(4)
    n = 24
    poses = np.zeros((n, 3, 3))
    poses[:, 1] = [shape["R2"][0], shape["R2"][1], 0.0]
    k = 0
    while k < n:
        ang, dist, th = rng.uniform(-math.pi, math.pi), rng.uniform(r.radius + 0.3, r.r_max), rng.uniform(-3.1, 3.1)
        p = np.array([dist * math.cos(ang), dist * math.sin(ang)])
        c3 = p - 0.1 * np.array([math.cos(th), math.sin(th)])
        ranges, bearings = [], []
        for ld in (0, 1):
            v = poses[k, ld, :2] - p
            ranges.append(float(np.hypot(*v)))
            bearings.append(abs((math.atan2(v[1], v[0]) - th + math.pi) % (2 * math.pi) - math.pi))
        if not (r.radius < min(ranges) <= r.r_max and max(bearings) < r.top):
            continue
        poses[k, 2] = [c3[0], c3[1], th]
        k += 1
    opts = SimulationOptions(n_copies=n, ekf=False, duration=math.ceil(r.time), seed=0,
                             fixed_controllers=(("R2", "SB12"), ("R3", "NAV3")))
    res = simulate(formation, opts, poses0=poses)
    l13, _ = res.separation("R1", "R3", 0.1)
    l23, _ = res.separation("R2", "R3", 0.1)
    reached = np.minimum(l13, l23) < r.radius
    assert reached.any(axis=0).all(), "a run started in the certified set missed range within T"
    first = np.argmax(reached, axis=0)
    assert float(res.times[first].max()) <= r.time


# ---------------------------------------------------------------------------------------------- SDoC
def test_sdoc_model_is_the_simulators_law():
    """eta' of the certified model equals the finite-difference rate of the simulated closed loop."""
    from hybrid.formation import CircleObstacle
    from sim.controllers import relative_geometry, sdoc_law, wrap_angle
    from sim.obstacles import obstacle_distance

    ob = CircleObstacle("rock", (0.0, 0.0), 0.2)
    d, k0, k1, l_d, delta0, vi, wi, h = 0.1, 1.0, 1.0, 1.0, 0.25, 0.5, 0.07, 1e-6
    rng = np.random.default_rng(1)

    def state(pi_, pj):
        l, psi, g, _ = relative_geometry(pi_, pj, d)
        point = pj[:2] + d * np.array([math.cos(pj[2]), math.sin(pj[2])])
        delta, th0 = obstacle_distance(ob, point)
        return float(l), float(psi), float(g), float(delta), float(th0)

    checked = 0
    while checked < 6:
        a = rng.uniform(0, 2 * math.pi)
        pj = np.array([0.45 * math.cos(a), 0.45 * math.sin(a), rng.uniform(-3, 3)])
        pi_ = np.array([pj[0] + rng.uniform(-1, 1), pj[1] + rng.uniform(-1, 1), rng.uniform(-3, 3)])
        l, psi, g, delta, th0 = state(pi_, pj)
        g0 = float(wrap_angle(th0 - pj[2]))
        v, w, det = sdoc_law(l, psi, g, vi, delta, g0, l_d, delta0, k0, k1, d)
        if abs(float(det)) < 0.3:  # near the singular set the inputs are huge and forward differences poor
            continue
        checked += 1
        pj2 = pj + h * np.array([v * math.cos(pj[2]), v * math.sin(pj[2]), w])
        pi2 = pi_ + h * np.array([vi * math.cos(pi_[2]), vi * math.sin(pi_[2]), wi])
        l2, _, _, delta2, th02 = state(pi2, pj2)
        fd = float(wrap_angle((th02 - pj2[2]) - g0)) / h
        beta = float(wrap_angle(th0 - pi_[2] - psi))
        model = sdoc_eta_dot(k0, k1, d, vi, l_d - l, delta0 - delta, psi, beta, 1 / (0.2 + delta), g0)
        assert model == pytest.approx(fd, rel=1e-4, abs=1e-4)
        assert math.cos(beta) == pytest.approx(float(det))
        assert (l2 - l) / h == pytest.approx(k1 * (l_d - l), abs=1e-4)  # eq. (12), exactly up to the step
        assert (delta2 - delta) / h == pytest.approx(k0 * (delta0 - delta), abs=1e-4)


def test_sdoc_polynomial_model_matches_eta_dot(formation):
    """The rescaled polynomial system is sign(cos b) cos b * eta' at a point (flip: eta = e + pi)."""
    import sympy as sp

    from verify.formation.internal import E

    ctrl = formation.controller("AVOID3")
    env = reference_envelope(formation)
    m = sdoc_internal_model(ctrl, 0.1, env, Fraction(1, 20), Fraction(1, 50), (math.radians(155.5), 0.5),
                            (0.0, 1.0), (Fraction(2), Fraction(2)))
    point = dict(v_l=0.5, e_l=0.03, e_d=-0.01, c_psi=math.cos(2.7), c_b=math.cos(0.4), s_b=math.sin(0.4), kap=2.0)
    e = 0.3
    val = float(m.e_dot.subs({E: e, **{sp.Symbol(k, real=True): v for k, v in point.items()}}))
    a = 0.03 + 0.5 * math.cos(2.7) - 0.01 * -1 * math.sin(0.4)  # A < 0 here: the heading settles backwards
    flip = -1 if a / math.cos(0.4) < 0 else 1
    eta = e + (math.pi if flip == -1 else 0.0)
    ref = math.cos(0.4) * sdoc_eta_dot(1.0, 1.0, 0.1, 0.5, 0.03, -0.01, 2.7, 0.4, 2.0, eta)
    assert val == pytest.approx(ref, rel=1e-9)


@pytest.fixture(scope="module")
def sdoc(formation):
    return certify_sdoc(formation, formation.controller("AVOID3"), {"R1": reference_envelope(formation)}, {},
                        DomainOptions(check_input_limits=False))


def test_sdoc_certified_on_the_example(sdoc):
    assert isinstance(sdoc, SDoCResult)
    assert sdoc.verdict is Verdict.CERTIFIED, sdoc.reason
    dom, goal = sdoc.domain, sdoc.goal
    assert dom.e_l >= goal.e_l and sdoc.e_delta_domain >= sdoc.e_delta_goal
    assert dom.e_theta_bound >= goal.e_theta_bound
    assert math.degrees(dom.e_theta_bound) > 89.0  # c1 * pi of the config
    assert 0.25 - sdoc.e_delta_domain > 0 and 0.25 + sdoc.e_delta_domain < 0.35  # no contact, inside delta < da
    assert "circle of radius 0.2" in sdoc.reason and "cos beta" in sdoc.reason
    names = {n for n, _ in sdoc.certificates}
    assert {"domain_beta0", "goal_beta0", "domain_betapi", "goal_betapi"} <= names
    for _, cert in sdoc.certificates:
        assert check_certificate(certificate_from_json(certificate_to_json(cert))).valid


def test_sdoc_with_input_limits_is_certified_on_a_smaller_domain(formation, sdoc):
    res = certify_sdoc(formation, formation.controller("AVOID3"), {"R1": reference_envelope(formation)}, {},
                       DomainOptions(check_input_limits=True))
    assert res.verdict is Verdict.CERTIFIED, res.reason
    assert any(n.startswith("limit_w_max") for n, _ in res.certificates)
    assert res.domain.e_theta_bound <= sdoc.domain.e_theta_bound + 1e-9


@pytest.mark.parametrize("gain", ["k0", "k1"])
def test_sign_flipped_sdoc_gain_is_never_certified(formation, gain):
    flipped = _with_controller(formation, "AVOID3", **{gain: -1.0})
    res = certify_sdoc(flipped, flipped.controller("AVOID3"), {"R1": reference_envelope(flipped)}, {},
                       DomainOptions(check_input_limits=False))
    assert res.verdict is Verdict.REFUTED, res.reason


def test_tampered_sdoc_certificate_rejected_by_the_cli(sdoc, tmp_path):
    cert = dict(sdoc.certificates)["goal_beta0"]
    path = tmp_path / "goal.json"
    write_certificate(cert, path)
    assert verify_main(["check-certificate", str(path)]) == 0
    data = json.loads(path.read_text())
    level = Fraction(data["claim"]["level"])
    data["claim"]["level"] = str(level / 50)  # a tighter goal than the dynamics allow
    path.write_text(json.dumps(data))
    assert verify_main(["check-certificate", str(path)]) == 1


# ---------------------------------------------------------------------------------------------- composition
def test_composition_reports_reach_and_backchain(tmp_path):
    """A reduced copy of the example (R3: SB13, AVOID3, NAV3) keeps the run short; rows are not required."""
    from verify.composition import CompositionOptions, check_composition, report_to_json

    data = yaml.safe_load((EXAMPLES / "three_robots.yaml").read_text())
    data["controllers"] = {k: v for k, v in data["controllers"].items() if k in ("SB12", "SB13", "AVOID3", "NAV3")}
    data["modes"] = {"q1": {"R2": "SB12", "R3": "SB13"}, "q4": {"R2": "SB12", "R3": "NAV3"},
                     "q5": {"R2": "SB12", "R3": "AVOID3"}}
    data["switching"] = {"R3": [{"when": "delta3 < da and l13 < r2", "use": "AVOID3"},
                                {"when": "delta3 >= da and l13 < r2", "use": "SB13"},
                                {"when": "l13 >= r2", "use": "NAV3"}]}
    data["desired_mode"] = "q1"
    cfg = tmp_path / "reduced.yaml"
    cfg.write_text(yaml.safe_dump(data))
    f = load_config(cfg)
    report = check_composition(f, str(cfg), CompositionOptions(domains=DomainOptions(check_input_limits=False),
                                                              switched=False))
    rows = {r.id: r for r in report.rows}
    assert rows["reach/R3/NAV3"].verdict == "CERTIFIED" and not rows["reach/R3/NAV3"].required
    assert rows["reach/R3/NAV3"].margin > 0
    assert rows["controller/AVOID3/domain"].verdict == "CERTIFIED" and not rows["controller/AVOID3/domain"].required
    assert report.ok
    step = report.reach["R3"]
    assert step["controller"] == "NAV3" and step["time"] > 0
    assert step["handover"]["SB13"]["path"] == ["SB13"] and step["handover"]["SB13"]["domain_reached"] is False
    out = report_to_json(report)
    assert out["reach"]["R3"]["verdict"] == "CERTIFIED"
    nav = next(c for c in out["controllers"] if c["name"] == "NAV3")
    assert nav["reach"]["time"] == pytest.approx(step["time"])
    json.dumps(out)  # serialisable
    from verify.commands.check_composition import format_report

    text = format_report(report)
    assert f"R3: NAV3       reaches range (nearest leader within r2 = 3) within {step['time']:.1f} s" in text
    # NAV3 is listed once (its reach step), not a second time as "no certified path"
    assert sum(line.strip().startswith("R3: NAV3") for line in text.splitlines()) == 1
    # AVOID3's certificate is CERTIFIED above: no prepares row may call SDoC domains "not certified"
    assert all("not certified" not in p.reason for p in report.prepares if p.target == "AVOID3")
