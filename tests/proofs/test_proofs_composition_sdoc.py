"""The composition glue on SDoC sets: one set per branch (``domain(AVOID3/beta0)``), goal boxes with the distance.

The certificates here are hand-built (the glue reads claims, not their proofs); the end-to-end run on the
example is ``tests/verify/test_check_composition.py``.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import sympy as sp
from formcert_arcs import outward_arc

from proofs.certificate import AngleRecast, Certificate, Claim, SystemSpec
from proofs.composition import Step, glue_failures
from proofs.controllers import ObstacleSpec, SdocSpec, derive_sdoc
from proofs.formation_claims import AngleBandData
from proofs.interval import Constraint, IntervalInclusionData, SplitNode

F = Fraction
ROCK = ObstacleSpec("rock", "circle", (F(67, 20), F(99, 20)), F(1, 5))
GOAL = SdocSpec("AVOID3", "R3", "R1", ROCK, F(1), F(1), F(1, 10), F(1), F(1, 4), F(1, 500), F(1, 500),
                (F(9, 20), F(11, 20)), (F(2714, 1000), F(1, 2)), (F(0), F(1)), 1, -1)
DOMAIN = dataclasses.replace(GOAL, e_l=F(4, 25), e_delta=F(1, 50))
OTHER_BRANCH = dataclasses.replace(GOAL, beta_arc=(F(314159, 100000), F(1)), sign_cos=-1, flip=1)


def _band(spec: SdocSpec, level: Fraction, outer: Fraction) -> Certificate:
    derived = derive_sdoc(spec)
    box = dict(derived.exact_box)
    for c_name, s_name, centre, half in derived.arcs:
        c_box, s_box = outward_arc(centre, half)
        box[c_name] = c_box
        if s_name is not None:
            box[s_name] = s_box
    system = SystemSpec(("s_e", "c_e"), derived.parameters, derived.dynamics, (F(0), F(1)),
                        tuple(box[p] for p in derived.parameters), (AngleRecast("e", "s_e", "c_e"),))
    return Certificate(Claim("angle_band", system, AngleBandData(level, outer, spec)), ())


def _pair(branch: str, goal: SdocSpec = GOAL, domain: SdocSpec = DOMAIN, goal_set: str | None = None):
    name = f"AVOID3/{branch}"
    goal_set = goal_set or name
    steps = (Step("domain", f"controller/AVOID3/domain_{branch}", f"d_{branch}.json", "0" * 64, f"domain({name})",
                  f"domain({name})", "AVOID3"),
             Step("goal", f"controller/AVOID3/goal_{branch}", f"g_{branch}.json", "0" * 64, f"domain({goal_set})",
                  f"goal({goal_set})", "AVOID3"))
    certs = {steps[0].id: _band(domain, F(1, 10), F(1, 5)), steps[1].id: _band(goal, F(1, 40), F(1, 2))}
    return steps, certs


def test_one_set_per_branch_and_each_goal_glued_to_its_domain():
    s0, c0 = _pair("beta0")
    s1, c1 = _pair("betapi", OTHER_BRANCH, dataclasses.replace(OTHER_BRANCH, e_l=F(4, 25), e_delta=F(1, 50)))
    assert glue_failures(s0 + s1, {**c0, **c1}) == []


def test_a_goal_of_another_obstacle_distance_or_branch_is_not_glued():
    for goal in (dataclasses.replace(GOAL, delta0=F(3, 10)), dataclasses.replace(GOAL, obstacle=dataclasses.replace(
            ROCK, radius=F(1, 4))), OTHER_BRANCH):
        steps, certs = _pair("beta0", goal)
        failures = glue_failures(steps, certs)
        assert failures and "name different controllers" in failures[0][1], failures


def test_a_goal_wider_in_the_distance_than_its_domain_is_not_glued():
    steps, certs = _pair("beta0", dataclasses.replace(GOAL, e_delta=F(1, 20)))
    failures = glue_failures(steps, certs)
    assert failures and "name different controllers" in failures[0][1], failures


def test_a_branch_set_must_be_of_the_steps_controller():
    for bad in ("SB12/beta0", "AVOID3/", "AVOID3/a/b"):
        steps, certs = _pair("beta0", goal_set=bad)
        failures = glue_failures(steps, certs)
        assert any("a goal step goes from" in why for _, why in failures), (bad, failures)
    steps, certs = _pair("beta0", goal_set="AVOID3/betapi")  # a goal with no domain of its branch
    assert any("goal(AVOID3/betapi) without a domain step" in why for _, why in glue_failures(steps, certs))


def _prepares(delta_box, distance) -> tuple[tuple[Step, ...], dict]:
    """A prepares claim from goal(AVOID3) into domain(AVOID3) (plain sets): the distance is glued too."""
    steps, certs = _pair("x")
    steps = tuple(dataclasses.replace(s, start=s.start.replace("AVOID3/x", "AVOID3"),
                                      end=s.end.replace("AVOID3/x", "AVOID3")) for s in steps)
    certs = {s.id: c for s, c in zip(steps, certs.values(), strict=True)}
    variables = ("e_AVOID3", "l_AVOID3", "delta_AVOID3")
    box = ((F(-1, 4), F(1, 4)), (F(99, 100), F(101, 100)), delta_box)
    zero = sp.Integer(0)
    constraints = (Constraint("separation", "0", zero, F(-1, 10), F(1, 10)),
                   Constraint("distance", "0", zero, *distance),
                   Constraint("orientation", "0", zero, None, F(1, 20)))
    data = IntervalInclusionData(variables, box, constraints, SplitNode())
    prep = Step("prepares", "prepares/R3/AVOID3>AVOID3", "p.json", "0" * 64, "goal(AVOID3)", "domain(AVOID3)")
    system = certs[steps[0].id].claim.system
    return steps + (prep,), {**certs, prep.id: Certificate(Claim("interval_inclusion", system, data), ())}


def test_a_prepares_claim_places_the_sdoc_goal_distance_and_keeps_the_domain_distance():
    steps, certs = _prepares((F(62, 250), F(63, 250)), (F(-1, 100), F(1, 100)))
    assert glue_failures(steps, certs) == []
    steps, certs = _prepares((F(1, 4), F(63, 250)), (F(-1, 100), F(1, 100)))  # misses delta0 - E_delta
    failures = glue_failures(steps, certs)
    assert any("box of delta_AVOID3 does not contain goal(AVOID3)" in why for _, why in failures), failures
    steps, certs = _prepares((F(62, 250), F(63, 250)), (F(-1, 10), F(1, 100)))  # beyond the domain's E_delta
    failures = glue_failures(steps, certs)
    assert any("distance: bounds outside domain(AVOID3)" in why for _, why in failures), failures
