"""Separation-bearing control ``SB_ijC`` (paper eqs. (2)-(5)): the follower keeps ``l_d``, ``psi_d`` to one leader.

Error states: :math:`e_l = l^d - l`, :math:`e_\\psi = \\psi^d - \\psi`, :math:`e_\\theta = \\theta_i - \\theta_j`;
the closed loop of the outputs is exactly :math:`\\dot e_l = -k_1 e_l`, :math:`\\dot e_\\psi = -k_2 e_\\psi`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import sympy as sp

from ..closed_loop import FollowerClosedLoop, exact_angle, exact_number, robot_inputs
from ..kinematics import edge_symbols, real, sbc_linearization
from ..paper import P
from ..schema_fields import Angle, Name, Positive, StrictModel, doc_field
from .base import BuildContext, ControllerKind, PaperClosedLoop, PaperOutputRate, StateNames

__all__ = ["SBC", "SBCSpec", "SbcKind", "KIND"]


class SBCSpec(StrictModel):
    """Separation-bearing control (SBC, eqs. (2)-(5)): the follower keeps l and psi to one leader."""

    type: Literal["SBC"] = doc_field("controller kind")
    robot: Name = doc_field("the follower's id")
    leader: Name = doc_field("the leader's id")
    l_d: Positive = doc_field("desired separation l^d from the leader's centre to the follower's camera", "m")
    psi_d: Angle = doc_field("desired bearing psi^d of the follower's camera, counter-clockwise from the leader's "
                             "heading", "deg")
    k1: Positive = doc_field("separation gain (s = k1 (l^d - l))", "1/s")
    k2: Positive = doc_field("bearing gain (b = k2 (psi^d - psi))", "1/s")


@dataclass(frozen=True)
class SBC:
    """Separation-bearing control ``SB_ijC``: ``robot`` keeps ``l_d`` and ``psi_d`` from ``leader``."""

    name: str
    robot: str
    leader: str
    l_d: float
    psi_d: float  # [rad]
    k1: float
    k2: float
    kind: str = field(default="SBC", init=False)

    @property
    def leaders(self) -> tuple[str, ...]:
        return (self.leader,)


@dataclass(frozen=True)
class SbcKind(ControllerKind):
    """The SBC kind (see the module docstring)."""

    name = "SBC"
    controller = SBC
    spec = SBCSpec

    def build(self, name: str, spec: SBCSpec, ctx: BuildContext) -> SBC:
        ctx.check_leader(spec.leader, spec.robot, f"{ctx.key}.leader")
        ctx.check_separation(spec.l_d, f"{ctx.key}.l_d")
        return SBC(name, spec.robot, spec.leader, float(spec.l_d), ctx.angle(spec.psi_d, f"{ctx.key}.psi_d"),
                   float(spec.k1), float(spec.k2))

    def state_names(self, ctrl: SBC) -> StateNames:
        i, j = ctrl.leader, ctrl.robot
        return StateNames((f"e_l_{i}_{j}", f"e_psi_{i}_{j}"), f"e_theta_{j}")

    def desired_point(self, ctrl: SBC, leaders) -> tuple[float, float] | None:
        """``C_i + l_d u(theta_i + psi_d)``."""
        if ctrl.leader not in leaders:
            return None
        cx, cy, th = leaders[ctrl.leader]
        return cx + ctrl.l_d * math.cos(th + ctrl.psi_d), cy + ctrl.l_d * math.sin(th + ctrl.psi_d)

    def closed_loop(self, ctrl: SBC, heading, d, model, d_float) -> FollowerClosedLoop:
        i, j = ctrl.leader, ctrl.robot
        names = self.state_names(ctrl)
        law = sbc_linearization(model=model)
        g = edge_symbols("i", "j")
        e_l, e_psi = (real(n) for n in names.outputs)
        e_theta = real(names.internal)
        k1, k2 = exact_number(ctrl.k1), exact_number(ctrl.k2)
        l_d, psi_d = exact_number(ctrl.l_d), exact_angle(ctrl.psi_d)
        vi, wi = robot_inputs(i)
        th_i = -heading[i]
        s_sym, b_sym = law.targets
        sub = {g.l: l_d - e_l, g.psi: psi_d - e_psi, g.theta_i: th_i, g.theta_j: th_i - e_theta,
               g.v_i: vi, g.w_i: wi, g.d: d, s_sym: k1 * e_l, b_sym: k2 * e_psi}
        v, w = law.v.xreplace(sub), law.w.xreplace(sub)
        # the outputs' closed loop is exactly the assigned rates (checked by hybrid.paper_claims 'eq5-exact')
        rates = (-k1 * e_l, -k2 * e_psi, wi - w)
        eta = rates[2] + vi / d * sp.sin(e_theta)
        return FollowerClosedLoop(j, ctrl.name, self.name, (i,), (e_l, e_psi), e_theta, (), (), rates, v, w,
                                  ((vi, wi),), eta, (("k1", ctrl.k1), ("k2", ctrl.k2)), d_float)

    def paper_closed_loop(self, ctrl: SBC) -> PaperClosedLoop:
        return PaperClosedLoop("(5)", "eq5-exact",
                               ((P.k1, ctrl.k1), (P.k2, ctrl.k2), (P.l_d, ctrl.l_d), (P.psi_d, ctrl.psi_d)))

    def paper_output_rates(self, ctrl: SBC) -> tuple[PaperOutputRate, ...]:
        return (PaperOutputRate("e_l", 0, P.k1, "k1", ctrl.k1, "d(s)/d(l)"),
                PaperOutputRate("e_psi", 1, P.k2, "k2", ctrl.k2, "d(b)/d(psi)"))


KIND = SbcKind()
