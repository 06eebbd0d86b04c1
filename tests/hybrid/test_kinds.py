"""The controller-kind registry of the model layer (hybrid.kinds): one registered object per kind."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import pytest
from formcert_kinds import Polar, PolarKind

import hybrid.formation
from hybrid.config import ConfigError, load_config, load_config_text
from hybrid.derivation import FormationDerivation
from hybrid.kinds import KINDS, ControllerKind, kind_of, of_kind, register, unregister
from hybrid.kinds import sbc as sbc_kind

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.yaml"))


def test_every_shipped_kind_is_registered_under_its_tag():
    assert list(KINDS) == ["SBC", "SSC", "SDoC", "AutonNavig"]  # the config union's order
    for name, kind in KINDS.items():
        assert isinstance(kind, ControllerKind) and kind.name == name
        assert kind.controller.__dataclass_params__.frozen
        assert kind.spec.model_fields["type"].annotation == Literal[name]
        with pytest.raises(dataclasses.FrozenInstanceError):
            kind.extra = 1  # the kind objects are frozen


def test_formation_reexports_the_kinds_dataclasses():
    for kind in KINDS.values():
        assert getattr(hybrid.formation, kind.controller.__name__) is kind.controller


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_kind_of_every_controller_of_the_examples(path):
    formation = load_config(path)
    assert formation.controllers
    for ctrl in formation.controllers:
        kind = kind_of(ctrl)
        assert kind is KINDS[ctrl.kind] and isinstance(ctrl, kind.controller)
        names = kind.state_names(ctrl)
        assert all(ctrl.robot in n for n in names.states)
    assert sum(len(of_kind(formation.controllers, k)) for k in KINDS) == len(formation.controllers)


def test_unknown_or_clashing_kinds_are_refused():
    with pytest.raises(TypeError, match="unknown controller"):
        kind_of(object())
    with pytest.raises(ValueError, match="registered already"):
        register(sbc_kind.KIND)
    with pytest.raises(TypeError):
        register("SBC")

    @dataclass(frozen=True)
    class Mislabelled(sbc_kind.SbcKind):
        name = "Mislabelled"

    with pytest.raises(ValueError, match="must default to 'Mislabelled'"):
        register(Mislabelled())
    assert "Mislabelled" not in KINDS


def test_sbc_goal_point_turns_with_the_leader():
    ctrl = sbc_kind.SBC("SB", "R2", "R1", 1.0, math.radians(90.0), 1.0, 1.0)
    x, y = sbc_kind.KIND.desired_point(ctrl, {"R1": (1.0, 2.0, math.radians(90.0))})
    assert x == pytest.approx(0.0) and y == pytest.approx(2.0)  # 90 deg left of a leader heading north
    assert sbc_kind.KIND.desired_point(ctrl, {}) is None


# -- a kind registered by a test (tests/formcert_kinds.py): config loading and derivation pick it up ---------
@pytest.fixture
def polar():
    register(PolarKind())
    yield
    unregister("Polar")


def _experiment(entry: str) -> str:
    text = (ROOT / "examples" / "sbc_experiment.yaml").read_text()
    line = "  SB12: {type: SBC, robot: R2, leader: R1, l_d: 0.6, psi_d: 180.0, k1: 1.0, k2: 1.0}"
    assert line in text
    return text.replace(line, f"  SB12: {entry}")


def test_a_registered_kind_is_loaded_placed_and_derived(polar):
    text = _experiment("{type: Polar, robot: R2, leader: R1, l_d: 0.6, psi_d: 180.0, k: 1.0}")
    formation = load_config_text(text, "polar.yaml")
    ctrl = formation.controller("SB12")
    assert isinstance(ctrl, Polar) and ctrl.psi_d == pytest.approx(math.pi)
    reference = load_config(ROOT / "examples" / "sbc_experiment.yaml")
    assert formation.desired_shape() == reference.desired_shape()
    loop = FormationDerivation(formation).derive("track")
    same = FormationDerivation(reference).derive("track")  # k1 = k2 = 1 there: the same closed loop
    assert loop.followers[0].kind == "Polar"
    assert loop.states == same.states and loop.dynamics == same.dynamics


def test_a_registered_kind_gets_the_config_checks(polar):
    with pytest.raises(ConfigError) as err:
        load_config_text(_experiment("{type: Polar, robot: R2, leader: R1, l_d: 0.6, psi_d: 180.0, k_: 1.0}"),
                         "polar.yaml")
    assert "polar.yaml: controllers.SB12.k_: unknown key (did you mean k?)" in str(err.value)
    with pytest.raises(ConfigError) as err:
        load_config_text(_experiment("{type: Polar, robot: R2, leader: R2, l_d: 0.6, psi_d: 180.0, k: 1.0}"),
                         "polar.yaml")
    assert "controllers.SB12.leader: robot 'R2' cannot follow itself" in str(err.value)


def test_an_unregistered_kind_is_an_input_error():
    with pytest.raises(ConfigError) as err:
        load_config_text(_experiment("{type: Polar, robot: R2, leader: R1, l_d: 0.6, psi_d: 180.0, k: 1.0}"),
                         "polar.yaml")
    assert str(err.value).startswith("polar.yaml: controllers.SB12")
