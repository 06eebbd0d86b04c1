"""The switched analysis of Section 3.2 asks the kinds registry (``KindCertifier.switched``), never a kind by name.

A kind registered at run time (``Polar``, tests/formcert_kinds.py) without the facet is skipped or refused with
the reason; with a facet that delegates to SBC's law it is analysed exactly like the SBC it mirrors.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction
from pathlib import Path

import pytest
from formcert_kinds import Polar, PolarKind

from hybrid.config import load_config, load_config_text
from hybrid.kinds import register, unregister
from verify.formation import switched as sw
from verify.formation.kinds import CERTIFIERS, BearingSetPoint, KindCertifier, LeaderFollowingLaw
from verify.formation.kinds.sbc import SBCSwitched
from verify.formation.switched.backends import FloatBackend
from verify.formation.switched.geometry import mode_field
from verify.formation.switched.problem import bearing_of, law_of, leader_following_modes

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "three_robots.yaml"
SB23 = "  SB23: {type: SBC, robot: R3, leader: R2, l_d: 1.0, psi_d: 215.876, k1: 1.0, k2: 1.0}"
SB12 = "  SB12: {type: SBC, robot: R2, leader: R1, l_d: 1.0, psi_d: 90.0, k1: 1.0, k2: 1.0}"


@dataclasses.dataclass(frozen=True)
class PolarSwitched(LeaderFollowingLaw):
    """A bearing law: Polar is SBC with k1 = k2 = k, so it delegates to SBC's facet."""

    def bearing(self, ctrl: Polar) -> BearingSetPoint:
        return SBCSwitched().bearing(ctrl.as_sbc())

    def velocity(self, B, ctrl: Polar, leaders, pose, d, psi_d=None):
        return SBCSwitched().velocity(B, ctrl.as_sbc(), leaders, pose, d, psi_d)


def _polar(line: str, switched: LeaderFollowingLaw | None, monkeypatch):
    """The 3-robot example with ``line``'s SBC run as Polar (same numbers, k = k1 = k2 = 1) and its certifier."""
    text = EXAMPLE.read_text()
    assert line in text
    name = line.split(":")[0].strip()
    rest = line.split("{", 1)[1]
    entry = "{type: Polar," + rest.split(",", 1)[1].replace(" k1: 1.0, k2: 1.0", " k: 1.0")
    monkeypatch.setitem(CERTIFIERS, "Polar", KindCertifier("Polar", switched=switched))
    return load_config_text(text.replace(line, f"  {name}: {entry}"), "polar.yaml")


@pytest.fixture
def polar_kind():
    register(PolarKind())
    yield
    unregister("Polar")


@pytest.fixture(scope="module")
def example():
    return load_config(EXAMPLE)


def test_the_shipped_kinds_roles():
    roles = {k: c.switched for k, c in CERTIFIERS.items()}
    assert roles["SDoC"] is None and roles["AutonNavig"] is None  # not leader-following laws in Section 3.2
    assert [k for k, law in roles.items() if law is not None and law.shared_error] == ["SSC"]
    example = load_config(EXAMPLE)
    sb13, ssc = example.controller("SB13"), example.controller("S13S23")
    assert bearing_of(sb13) == BearingSetPoint("R1", sb13.l_d, sb13.psi_d)
    assert bearing_of(ssc) is None and law_of(ssc).shared_gain(ssc) == ssc.k1
    with pytest.raises(NotImplementedError, match="not a shared-error law"):
        law_of(sb13).shared_gain(sb13)


def test_follower_problem_finds_the_shared_error_law_through_the_registry(example, monkeypatch):
    prob, psi19 = sw.follower_problem(example, None, True)
    assert prob.follower == "R3" and prob.ssc is example.controller("S13S23") and prob.leaders == ("R1", "R2")
    assert psi19 is not None and dict(prob.psi_override) == {"SB13": Fraction(psi19)}  # (19) on the SBC to R1
    # without the SSC's facet no robot runs a shared-error law: the analysis says so, as for an SBC-only config
    monkeypatch.setitem(CERTIFIERS, "SSC", dataclasses.replace(CERTIFIERS["SSC"], switched=None))
    with pytest.raises(ValueError, match="no robot runs an SSC in the desired mode q3"):
        sw.follower_problem(example, None, True)
    with pytest.raises(ValueError, match="R3 does not run an SSC"):
        sw.follower_problem(example, "R3", True)


def test_the_velocity_comes_from_the_kinds_facet(example, monkeypatch):
    prob, _ = sw.follower_problem(example, None, True)
    x, v = (0.01, -0.02, 0.03), 0.5
    ref = mode_field(prob, FloatBackend, "q3", x, v, 0.0)
    calls = []

    @dataclasses.dataclass(frozen=True)
    class Spy(type(CERTIFIERS["SSC"].switched)):
        def velocity(self, B, ctrl, leaders, pose, d, psi_d=None):
            calls.append((ctrl.name, len(leaders), psi_d))
            v_, w_ = super().velocity(B, ctrl, leaders, pose, d, psi_d)
            return 2 * v_, w_  # a changed law must change the field: the analysis evaluates the facet's law

    monkeypatch.setitem(CERTIFIERS, "SSC", dataclasses.replace(CERTIFIERS["SSC"], switched=Spy()))
    spied = mode_field(prob, FloatBackend, "q3", x, v, 0.0)
    assert calls == [("S13S23", 2, None)]
    assert spied != ref


def test_a_follower_kind_without_the_facet_is_skipped_with_the_reason(polar_kind, monkeypatch):
    f = _polar(SB23, None, monkeypatch)
    prob, _ = sw.follower_problem(f, None, True)
    use, skip = leader_following_modes(prob)
    assert use == ["q1", "q3"]
    assert ("q2", "R3 runs Polar (SB23): not following the SSC's leaders") in skip
    assert {m for m, _ in skip} == {"q2", "q4", "q5"}
    with pytest.raises(NotImplementedError, match="R3 runs Polar in q2: not a leader-following law"):
        sw.mode_jacobian(f, "q2", Fraction(1, 2))
    assert sw.ssc_goal_error(f, "q2") is None


def test_a_leader_kind_without_the_facet_cannot_be_placed(polar_kind, monkeypatch):
    f = _polar(SB12, None, monkeypatch)
    prob, psi19 = sw.follower_problem(f, None, True)
    assert psi19 is None  # (19) needs R2 to hold a bearing to R1
    use, skip = leader_following_modes(prob)
    assert use == [] and {r for _, r in skip} == {"a leader does not run an SBC"}
    with pytest.raises(NotImplementedError, match=r"leader R2 must follow by SBC in the desired mode \(got Polar\)"):
        sw.mode_jacobian(f, "q3", Fraction(1, 2))


@pytest.mark.parametrize("line", [SB23, SB12], ids=["follower", "leader"])
def test_a_kind_with_the_facet_is_analysed_like_the_law_it_mirrors(polar_kind, monkeypatch, example, line):
    f = _polar(line, PolarSwitched(), monkeypatch)
    prob, psi19 = sw.follower_problem(f, None, True)
    ref, ref19 = sw.follower_problem(example, None, True)
    assert psi19 == ref19 and prob.psi_override == ref.psi_override
    assert leader_following_modes(prob) == leader_following_modes(ref)
    for mode in ("q1", "q2", "q3"):
        assert sw.mode_jacobian(f, mode, Fraction(1, 2)) == sw.mode_jacobian(example, mode, Fraction(1, 2))
        assert sw.ssc_goal_error(f, mode) == sw.ssc_goal_error(example, mode)
