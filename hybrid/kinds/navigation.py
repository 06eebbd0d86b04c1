"""Autonomous navigation: no leader is seen; the robot drives at ``speed`` towards the last estimate of one.

The paper gives no closed loop for it: in a mode's derivation the robot's inputs ``(v, omega)`` are
free parameters, and the formation defines no place for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from ..schema_fields import Name, Positive, StrictModel, doc_field
from .base import BuildContext, ControllerKind, StateNames

__all__ = ["AutonNavig", "AutonNavigSpec", "NavigationKind", "KIND"]


class AutonNavigSpec(StrictModel):
    """Autonomous navigation: drive towards the nearest leader until it is in sensing range."""

    type: Literal["AutonNavig"] = doc_field("controller kind")
    robot: Name = doc_field("the robot's id")
    speed: Positive = doc_field("constant speed", "m/s")
    k: Positive = doc_field("heading gain", "1/s")


@dataclass(frozen=True)
class AutonNavig:
    """Autonomous navigation: no leader is seen; drive at ``speed`` towards the last estimate of one."""

    name: str
    robot: str
    speed: float
    k: float
    kind: str = field(default="AutonNavig", init=False)

    @property
    def leaders(self) -> tuple[str, ...]:
        return ()


@dataclass(frozen=True)
class NavigationKind(ControllerKind):
    """The AutonNavig kind (see the module docstring)."""

    name = "AutonNavig"
    controller = AutonNavig
    spec = AutonNavigSpec

    def build(self, name: str, spec: AutonNavigSpec, ctx: BuildContext) -> AutonNavig:
        return AutonNavig(name, spec.robot, float(spec.speed), float(spec.k))

    def state_names(self, ctrl: AutonNavig) -> StateNames:
        return StateNames()

    def closed_loop(self, ctrl: AutonNavig, heading, d, model, d_float) -> None:
        return None


KIND = NavigationKind()
