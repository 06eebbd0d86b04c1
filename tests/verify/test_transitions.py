"""Transitions as obligations, SSC side, separation, the whole-run claim (regions given as numbers: fast)."""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import pytest
from formcert_regions import diamond_results, three_robot_results

from hybrid.config import load_config, load_config_text
from proofs.certificate import certificate_from_json, certificate_to_json
from proofs.checker import check_certificate
from proofs.interval import Constraint, leaf_violation, point_violation
from proofs.verdict import Verdict
from verify.composition import _goal_inside_domain
from verify.formation.kinds.ssc import SidedRegion
from verify.formation.kit import contains_goal
from verify.formation.prepares import SymbolicPoses, decide_prepares, domain_constraints
from verify.inclusion import InclusionOptions
from verify.run_claim import decide_run, initial_step, relative_boxes
from verify.separation import desired_separation
from verify.transitions import GuardAtoms, decide_transition, guard_of, transition_to_json

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "three_robots.yaml"
CERTIFIED = ROOT / "examples" / "three_robots_certified.yaml"
PATHS = {"R3": {"SB13": ("SB13", "S13S23"), "SB23": ("SB23", "S13S23"), "S13S23": ("S13S23",), "NAV3": None,
                "AVOID3": None}}


def _frac(point):
    return {k: Fraction(v) for k, v in point.items()}


# -- SSC side ------------------------------------------------------------------------------------------------
def test_ssc_regions_carry_the_side_and_a_domain_must_contain_its_goal():
    goal = SidedRegion(0.002, 0.0, 0.1, "left")
    assert goal.det_sign == 1 and SidedRegion(0.002, 0.0, 0.1, "right").det_sign == -1
    assert contains_goal(SidedRegion(0.06, 0.0, 0.99, "left"), goal)
    assert not contains_goal(SidedRegion(0.00044, 0.0, 0.99, "left"), goal)  # the 0.00044 < 0.002 case
    assert not contains_goal(SidedRegion(0.06, 0.0, 0.99, "right"), goal)  # the mirror's domain is another set
    res = three_robot_results(s13s23_e_l=0.00044)
    out = _goal_inside_domain(res)
    assert out["S13S23"].verdict is Verdict.INCONCLUSIVE and out["S13S23"].domain is None
    assert "does not contain the goal" in out["S13S23"].reason
    assert out["SB13"].verdict is Verdict.CERTIFIED


def test_the_mirror_of_a_certified_ssc_state_is_not_in_its_domain():
    f = load_config(PAPER)
    res = three_robot_results()
    poses = SymbolicPoses(f, {"R2": "SB12", "R3": "S13S23"}, res, frozenset({"S13S23"}))
    poses.pose("R3")
    raw, why = domain_constraints(f, "R3", "S13S23", poses, res)
    assert not why
    cons = [Constraint(*c) for c in raw]
    centre = {k: (lo + hi) / 2 for k, (lo, hi) in zip(poses.variables, poses.box, strict=True)}
    assert leaf_violation(cons, {k: (v, v) for k, v in centre.items()}) is None
    # the same two separations on the other side of the R1 -> R2 line: reflect R3's point, keep its heading
    at = {sympy_symbol(k): v for k, v in centre.items()}
    px, py = (float(e.subs(at)) for e in poses.pose("R3")[2:4])
    cx2, cy2 = (float(e.subs(at)) for e in poses.pose("R2")[:2])
    th = float(poses.pose("R3")[4].subs(at))
    ux, uy = cx2 / math.hypot(cx2, cy2), cy2 / math.hypot(cx2, cy2)
    dot = px * ux + py * uy
    mx, my = 2 * dot * ux - px, 2 * dot * uy - py  # reflection across the line through C1 = 0 and C2
    free = {"R3": tuple((Fraction(v).limit_denominator(10**7),) * 2 for v in
                        (mx - 0.1 * math.cos(th), my - 0.1 * math.sin(th), th))}
    mirror = SymbolicPoses(f, {"R2": "SB12"}, res, free=free)
    mirror.pose("R3")
    raw_m, _ = domain_constraints(f, "R3", "S13S23", mirror, res)
    point = {k: lo for k, (lo, hi) in zip(mirror.variables, mirror.box, strict=True)}
    point.update({k: centre[k] for k in point if k in centre})
    bad = point_violation([Constraint(*c) for c in raw_m], point)
    assert bad is not None and bad.startswith("side")


def sympy_symbol(name):
    import sympy as sp

    return sp.Symbol(name, real=True)


# -- transitions ---------------------------------------------------------------------------------------------
def test_paper_rules_hand_over_to_s13s23_outside_its_domain_and_on_the_mirror_side():
    f = load_config(PAPER)
    res = three_robot_results()
    tr = decide_transition(f, res, "R3", "SB13", "S13S23", "region")
    assert tr.verdict is Verdict.REFUTED and tr.witness is not None
    # re-check the witness: the guard of S13S23 holds there and the domain of S13S23 is violated
    free = {"R3": tuple((Fraction(v),) * 2 for v in (tr.witness["point"]["x_R3"], tr.witness["point"]["y_R3"],
                                                     tr.witness["point"]["th_R3"]))}
    poses = SymbolicPoses(f, {"R2": "SB12"}, res, free=free)
    poses.pose("R3")
    point = _frac(tr.witness["point"])
    clauses = GuardAtoms(f, poses).clauses(guard_of(f, "R3", "S13S23"), witness=True)
    box = {k: (point[k], point[k]) for k in poses.variables}
    assert any(all(leaf_violation([Constraint("a", "", h, None, Fraction(0), s)], box) is None for h, s in cl)
               for cl in clauses)
    raw, _ = domain_constraints(f, "R3", "S13S23", poses, res)
    assert point_violation([Constraint(*c) for c in raw], point) is not None
    # R3 sits at the hand-over: within 1 mm of SB13's region, at l23 about r1 = 1.5 m
    assert tr.witness["handover_from"]["rule_of"] == "SB13"
    assert tr.mirror_witness is not None and tr.mirror_witness["violated"].startswith("side")


def test_synthesized_rules_make_the_hand_over_an_obligation_that_holds():
    f = load_config(CERTIFIED)
    res = three_robot_results()
    tr = decide_transition(f, res, "R3", "SB13", "S13S23", "domain")
    assert tr.verdict is Verdict.CERTIFIED and not tr.vacuous
    assert check_certificate(tr.certificate).valid
    # tampering with the certificate (claiming the mirror side) is caught by the checker
    data = certificate_to_json(tr.certificate)
    assert data["claim"]["kind"] == "interval_inclusion"
    side = next(c for c in data["claim"]["constraints"] if c["name"].startswith("side"))
    side["expr"] = f"-({side['expr']})"
    assert not check_certificate(certificate_from_json(data)).valid
    back = decide_transition(f, res, "R3", "S13S23", "SB13", "domain")
    assert back.verdict is Verdict.CERTIFIED and back.vacuous
    # vacuous and CERTIFIED: the emptiness of the firing set is itself a checked certificate
    assert back.certificate is not None and check_certificate(back.certificate).valid


def test_a_guard_false_by_constants_alone_is_vacuous_but_not_certified():
    """No certificate file can stand behind it, so it is not CERTIFIED (it was, with no certificate: issue 12)."""
    text = CERTIFIED.read_text()
    rule = 'l23 <= 1.062402", use: S13S23}'
    assert rule in text and "obstacles:" not in text
    # no obstacle in the config: every delta is infinite, so `delta3 < 0.5` never holds and the guard never fires
    f = load_config_text(text.replace(rule, 'l23 <= 1.062402 and delta3 < 0.5", use: S13S23}', 1))
    tr = decide_transition(f, three_robot_results(), "R3", "SB13", "S13S23", "domain")
    assert tr.vacuous and tr.certificate is None
    assert tr.verdict is Verdict.INCONCLUSIVE
    assert tr.reason.startswith("vacuous, no certificate") and "no obstacle" in tr.reason
    row = transition_to_json(tr)
    assert row["verdict"] == "INCONCLUSIVE" and row["vacuous"] and row["certificate"] is None


def test_mutations_of_the_synthesized_config_are_caught():
    text = CERTIFIED.read_text()
    # 1. a guard box wider than the domain it claims (shrinking the certified domain below the guard)
    wide = text.replace("l13 >= 0.937598 and l13 <= 1.062402 and l23 >= 0.937598 and l23 <= 1.062402\", use: "
                        "S13S23", "l13 >= 0.9 and l13 <= 1.1 and l23 >= 0.937598 and l23 <= 1.062402\", use: S13S23")
    assert wide != text
    f = load_config_text(wide)
    tr = decide_transition(f, three_robot_results(), "R3", "SB13", "S13S23", "domain")
    assert tr.verdict is Verdict.REFUTED
    # 2. the same guards with the domain of S13S23 certified smaller
    f = load_config(CERTIFIED)
    tr = decide_transition(f, three_robot_results(s13s23_e_l=0.04), "R3", "SB13", "S13S23", "domain")
    assert tr.verdict is not Verdict.CERTIFIED
    # 3. side flipped: S13S23 certified for the right, SB13's domain lies left of R1 -> R2
    flipped = load_config_text(text.replace("side: left", "side: right"))
    tr = decide_transition(flipped, three_robot_results(side="right"), "R3", "SB13", "S13S23", "domain")
    assert tr.verdict is Verdict.REFUTED and "side" in tr.witness["violated"]


# -- separation ----------------------------------------------------------------------------------------------
def test_diamond_with_r4_on_the_left_collides_with_r1():
    f = load_config(ROOT / "tests" / "data" / "diamond_left.yaml")
    s = desired_separation(f, diamond_results("left"))
    assert s.verdict is Verdict.REFUTED
    close = s.witness["too_close"]
    assert set(close) == {"R1-R4"} and close["R1-R4"]["distance"] == pytest.approx(0.2, abs=0.01)
    assert close["R1-R4"]["required"] == pytest.approx(0.4)
    assert s.pairs["R1-R4"][1] == pytest.approx(0.2, abs=1e-6)


def test_diamond_with_r4_on_the_safe_side_is_separated():
    f = load_config(ROOT / "tests" / "data" / "diamond_right.yaml")
    s = desired_separation(f, diamond_results("right"))
    assert s.verdict is Verdict.CERTIFIED and check_certificate(s.certificate).valid
    assert min(nominal for _, nominal in s.pairs.values()) > 0.9


def test_radius_and_clearance_are_config_keys():
    text = (ROOT / "tests" / "data" / "diamond_right.yaml").read_text()
    f = load_config_text(text.replace("name: diamond_right", "name: diamond_right\nclearance: 0.9"))
    assert f.clearance == 0.9 and f.robots[0].radius == 0.15
    s = desired_separation(f, diamond_results("right"))
    assert s.verdict is Verdict.REFUTED  # 0.15 + 0.15 + 0.9 = 1.2 m > the 1.0 m R2-R3 spacing


# -- the whole run -------------------------------------------------------------------------------------------
def _prepares(f, res):
    return tuple(decide_prepares(f, "R3", a, "S13S23", res) for a in ("SB13", "SB23"))


def test_run_claim_on_the_synthesized_config_is_certified():
    f = load_config(CERTIFIED)
    res = three_robot_results()
    run = decide_run(f, res, _prepares(f, res), PATHS)
    assert run.verdict is Verdict.CERTIFIED, run.reason
    kinds = {s.kind for s in run.steps}
    assert kinds == {"initial", "controller", "transition", "progress", "separation"}
    assert run.executed["R3"] == ["S13S23", "SB13"]
    for s in run.steps:
        if s.certificate is not None:
            assert check_certificate(s.certificate).valid, s.id


def test_run_claim_flipped_side_or_leader_outside_its_goal_is_not_certified():
    text = CERTIFIED.read_text()
    f = load_config_text(text.replace("side: left", "side: right"))
    res = three_robot_results(side="right")
    assert decide_run(f, res, _prepares(f, res), PATHS).verdict is not Verdict.CERTIFIED
    # R2 starting 5 cm off its goal: the followers' certificates assume it there
    moved = text.replace("pose: [-0.586603, 0.816025, 30.0]", "pose: [-0.536603, 0.816025, 30.0]")
    f = load_config_text(moved)
    step = initial_step(f, three_robot_results(), "R2", "SB12", relative_boxes(f), InclusionOptions())
    assert step.verdict is Verdict.INCONCLUSIVE and "goal" in step.detail


def test_initial_set_key_sets_the_box():
    text = CERTIFIED.read_text()
    f = load_config_text(text.replace("initial_set: [0.005, 0.005, 1.0]", "initial_set: [0.03, 0.03, 1.0]"))
    assert f.robot("R3").initial_set[0] == 0.03
    res = three_robot_results()
    step = initial_step(f, res, "R3", "SB13", relative_boxes(f), InclusionOptions(max_leaves=400))
    # l13 = 1.08 m +- 4 cm reaches past SB13's domain (|e_l| <= 0.105): not inside, so the run is not certified
    assert step.verdict is Verdict.INCONCLUSIVE and "not inside" in step.detail
