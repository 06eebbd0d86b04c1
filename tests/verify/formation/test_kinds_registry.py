"""The controller-kind certifier registry (verify/formation/kinds): complete, consistent, loud on a missing kind."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path

import pytest

from hybrid.config import load_config
from hybrid.formation import Controller
from verify.commands.model import describe_controller
from verify.formation.domains import certify_controllers
from verify.formation.kinds import CERTIFIERS, KindCertifier, UnknownKindError, certifier_of

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = sorted((ROOT / "examples").glob("*.yaml"))


def _model_kinds() -> set[str]:
    """Every controller kind the model layer defines (the ``kind`` default of each controller dataclass)."""
    return {cls.__dataclass_fields__["kind"].default for cls in typing.get_args(Controller)}


def test_every_model_kind_has_exactly_one_certifier():
    kinds = _model_kinds()
    assert kinds == {"SBC", "SSC", "SDoC", "AutonNavig"}
    assert set(CERTIFIERS) == kinds
    for name, cert in CERTIFIERS.items():
        assert isinstance(cert, KindCertifier) and cert.kind == name
        assert dataclasses.is_dataclass(cert) and type(cert).__dataclass_params__.frozen
        assert certifier_of(name) is cert


def test_facets_are_consistent_with_the_flags():
    base = KindCertifier
    for cert in CERTIFIERS.values():
        overrides = {m for m in ("certify", "describe", "symbolic_pose", "domain_constraints", "pose_box", "set_points",
                                 "goal_model") if getattr(type(cert), m) is not getattr(base, m)}
        assert {"certify", "describe"} <= overrides, cert.kind
        # a kind whose domain prepares/transitions land in must say how to state and place it
        assert cert.pose_domain == ({"symbolic_pose", "domain_constraints", "pose_box", "set_points"} <= overrides)
        assert not (cert.reaches and cert.pose_domain)
        if cert.paper_constant is not None:
            assert cert.paper_constant in ("c1", "c2") and cert.theorem_condition
        assert cert.has_goal_model == ("goal_model" in overrides)
    assert [k for k, c in CERTIFIERS.items() if c.sided] == ["SSC"]
    assert [k for k, c in CERTIFIERS.items() if c.reaches] == ["AutonNavig"]


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_controller_is_described_by_its_kind(path):
    formation = load_config(path)
    for ctrl in formation.controllers:
        line = describe_controller(ctrl)
        assert line.split()[0] == ctrl.kind and ctrl.robot in line


def test_unknown_kind_is_a_clear_error():
    with pytest.raises(UnknownKindError, match="'Bogus'.*verify/formation/kinds"):
        certifier_of("Bogus")

    @dataclasses.dataclass(frozen=True)
    class Bogus:
        kind: str = "Bogus"

    with pytest.raises(UnknownKindError, match="registered: SBC, SSC, SDoC, AutonNavig"):
        certifier_of(Bogus())
    assert issubclass(UnknownKindError, LookupError)


def test_certify_controllers_refuses_a_kind_without_certifier(monkeypatch):
    """Not a silent skip (nor an INCONCLUSIVE row): the whole certification stops before any work, naming the kind."""
    formation = load_config(ROOT / "examples" / "three_robots.yaml")
    assert "SBC" in {c.kind for c in formation.controllers}
    monkeypatch.delitem(CERTIFIERS, "SBC")
    calls = []
    with pytest.raises(UnknownKindError, match="'SBC'"):
        certify_controllers(formation, progress=calls.append)
    assert calls == []
