"""Test fixture: a controller kind registered at run time, ``Polar`` (SBC with one gain for both outputs).

The model facet (:class:`PolarKind`) is what ``hybrid.kinds.register`` takes; tests of the floors above add
their facets (a certifier, a switched facet) to their own registries for the test's duration.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal

from hybrid.kinds import ControllerKind
from hybrid.kinds import sbc as sbc_kind
from hybrid.schema_fields import Angle, Name, Positive, StrictModel, doc_field

__all__ = ["PolarSpec", "Polar", "PolarKind"]


class PolarSpec(StrictModel):
    """Test kind: separation-bearing control with one gain for both outputs."""

    type: Literal["Polar"] = doc_field("controller kind")
    robot: Name = doc_field("the follower's id")
    leader: Name = doc_field("the leader's id")
    l_d: Positive = doc_field("desired separation", "m")
    psi_d: Angle = doc_field("desired bearing", "deg")
    k: Positive = doc_field("gain of both outputs", "1/s")


@dataclass(frozen=True)
class Polar:
    name: str
    robot: str
    leader: str
    l_d: float
    psi_d: float
    k: float
    kind: str = field(default="Polar", init=False)

    @property
    def leaders(self) -> tuple[str, ...]:
        return (self.leader,)

    def as_sbc(self) -> sbc_kind.SBC:
        return sbc_kind.SBC(self.name, self.robot, self.leader, self.l_d, self.psi_d, self.k, self.k)


@dataclass(frozen=True)
class PolarKind(ControllerKind):
    name = "Polar"
    controller = Polar
    spec = PolarSpec

    def build(self, name, spec, ctx):
        ctx.check_leader(spec.leader, spec.robot, f"{ctx.key}.leader")
        ctx.check_separation(spec.l_d, f"{ctx.key}.l_d")
        return Polar(name, spec.robot, spec.leader, float(spec.l_d), ctx.angle(spec.psi_d, f"{ctx.key}.psi_d"),
                     float(spec.k))

    def state_names(self, ctrl):
        return sbc_kind.KIND.state_names(ctrl.as_sbc())

    def desired_point(self, ctrl, leaders):
        return sbc_kind.KIND.desired_point(ctrl.as_sbc(), leaders)

    def closed_loop(self, ctrl, heading, d, model, d_float):
        loop = sbc_kind.KIND.closed_loop(ctrl.as_sbc(), heading, d, model, d_float)
        return dataclasses.replace(loop, kind=self.name, gains=(("k", ctrl.k),))
