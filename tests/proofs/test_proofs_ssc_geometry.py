"""The SSC arcs against the leaders' goals (``proofs/ssc_geometry.py``): wide enough accepted, narrower refused."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import pytest

from proofs.controllers import SbcSpec, SscSpec
from proofs.ssc_geometry import ssc_arc_failures

F = Fraction
D = F(1, 10)
#: R2 follows R1 (R1's frame: R2's point at distance 1, bearing 90 deg), in a small goal
SB12 = SbcSpec("SB12", "R2", "R1", F(1), F(1), D, F(1), F(157079633, 100000000), F(1, 1000), F(1, 1000),
               (F(9, 20), F(11, 20)), (F(-1, 10), F(1, 10)))
LEVEL = F(1, 10**6)  # |e| <= 1.42e-3


def _nominal(side: str = "left", leaders=("R1", "R2")):
    """The arcs' centres at the goal's centre, in floats: (psi_ik, psi_jk, dtheta)."""
    c1 = (0.0, 0.0)
    p2 = (math.cos(float(SB12.psi_d)), math.sin(float(SB12.psi_d)))
    c2 = (p2[0] - float(D), p2[1])
    ci, cj = (c1, c2) if leaders == ("R1", "R2") else (c2, c1)
    dx, dy = cj[0] - ci[0], cj[1] - ci[1]
    b = math.hypot(dx, dy)
    along, h = b / 2, math.sqrt(1 - b * b / 4)
    sign = 1 if side == "left" else -1
    k = (ci[0] + along * dx / b - sign * h * dy / b, ci[1] + along * dy / b + sign * h * dx / b)
    return (math.atan2(k[1] - ci[1], k[0] - ci[0]), math.atan2(k[1] - cj[1], k[0] - cj[0]), 0.0)


def _ssc(half: float, side: str = "left", leaders=("R1", "R2"), centres=None) -> SscSpec:
    centres = centres or _nominal(side, leaders)
    arcs = tuple((F(c), F(half)) for c in centres)
    return SscSpec("S13S23", "R3", leaders, F(1), D, (F(1), F(1)), side, F(1, 1000),
                   ((F(9, 20), F(11, 20)), (F(9, 20), F(11, 20))), (F(-1, 10), F(1, 10)), arcs)


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("leaders", [("R1", "R2"), ("R2", "R1")])
def test_arcs_wide_enough_are_accepted_on_either_side_and_order(side, leaders):
    assert ssc_arc_failures(_ssc(0.02, side, leaders), SB12, LEVEL) == []


@pytest.mark.parametrize("half", [1e-4, 1e-3])
def test_arcs_narrower_than_the_goals_imply_are_refused_with_a_point(half):
    why = ssc_arc_failures(_ssc(half), SB12, LEVEL)
    assert why and "narrower than the leaders' goals imply" in why[0] and "(l=" in why[0], why


def test_the_relative_heading_arc_needs_the_leaders_goal_angle():
    spec = _ssc(0.02)
    narrow = dataclasses.replace(spec, arcs=spec.arcs[:2] + ((F(0), F(1, 1000)),))  # |e| reaches 1.41e-3
    why = ssc_arc_failures(narrow, SB12, LEVEL)
    assert why and "declared arc dtheta" in why[0], why
    assert ssc_arc_failures(narrow, SB12, F(1, 10**7)) == []  # |e| <= 4.5e-4


def test_the_mirror_sides_arcs_are_refused():
    mirror = _ssc(0.02, centres=_nominal("right"))  # side left, arcs of the right-hand point
    why = ssc_arc_failures(mirror, SB12, LEVEL)
    assert why and "declared arc psi_ik" in why[0], why


def test_separations_whose_circles_do_not_meet_are_a_singular_geometry():
    far = dataclasses.replace(_ssc(0.02), l_d=(F(3, 10), F(3, 10)))  # leaders ~1.005 apart
    why = ssc_arc_failures(far, SB12, LEVEL)
    assert why and "singular geometry" in why[0], why


def test_the_spec_asks_only_a_direct_sbc_between_its_leaders():
    spec = _ssc(1e-4)  # too narrow: refused when SB12 is among the goals
    assert spec.geometry_failures(((SB12, LEVEL),))
    other = dataclasses.replace(SB12, name="SB32", robot="R2", leader="R3")
    assert spec.geometry_failures(((other, LEVEL),)) == []  # no SBC between R1 and R2: not re-derived
    twin = dataclasses.replace(SB12, name="SB12b")
    assert spec.geometry_failures(((SB12, LEVEL), (twin, LEVEL))) == []  # which one runs is the config's
