"""Separation and distance-to-obstacle control (paper eqs. (9)-(12)): ``l_d`` to a leader, ``delta0`` to an obstacle.

Error states: :math:`e_l`, :math:`e_\\delta = \\delta_0 - \\delta`, :math:`e_\\theta`, the auxiliary bearing
:math:`\\psi_{ij}`, and the boundary direction :math:`\\gamma_{0j} = \\theta_0 - \\theta_j` as an exogenous
bounded parameter (it depends on the obstacle's shape). The goal depends on the obstacle, so the
formation defines no place for the follower.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import sympy as sp

from ..closed_loop import FollowerClosedLoop, exact_number, robot_inputs
from ..kinematics import edge_kinematics, edge_symbols, real, sdoc_linearization
from ..paper import P
from ..schema_fields import Name, Positive, StrictModel, doc_field
from .base import BuildContext, ControllerKind, PaperClosedLoop, PaperOutputRate, StateNames

__all__ = ["SDoC", "SDoCSpec", "SdocKind", "KIND"]


class SDoCSpec(StrictModel):
    """Separation and distance-to-obstacle control (SDoC, eqs. (9)-(12))."""

    type: Literal["SDoC"] = doc_field("controller kind")
    robot: Name = doc_field("the follower's id")
    leader: Name = doc_field("the leader's id")
    obstacle: Name = doc_field("the obstacle's name (a key of 'obstacles')")
    l_d: Positive = doc_field("desired separation to the leader", "m")
    delta0: Positive = doc_field("distance to keep from the obstacle", "m")
    k0: Positive = doc_field("obstacle-distance gain", "1/s")
    k1: Positive = doc_field("separation gain", "1/s")


@dataclass(frozen=True)
class SDoC:
    """Separation and distance-to-obstacle control: ``l_d`` from ``leader``, ``delta0`` from ``obstacle``."""

    name: str
    robot: str
    leader: str
    obstacle: str
    l_d: float
    delta0: float
    k0: float
    k1: float
    kind: str = field(default="SDoC", init=False)

    @property
    def leaders(self) -> tuple[str, ...]:
        return (self.leader,)


@dataclass(frozen=True)
class SdocKind(ControllerKind):
    """The SDoC kind (see the module docstring)."""

    name = "SDoC"
    controller = SDoC
    spec = SDoCSpec

    def build(self, name: str, spec: SDoCSpec, ctx: BuildContext) -> SDoC:
        ctx.check_leader(spec.leader, spec.robot, f"{ctx.key}.leader")
        if spec.obstacle not in ctx.obstacles:
            ctx.fail(f"{ctx.key}.obstacle", f"unknown obstacle '{spec.obstacle}'")
        ctx.check_separation(spec.l_d, f"{ctx.key}.l_d")
        return SDoC(name, spec.robot, spec.leader, spec.obstacle, float(spec.l_d), float(spec.delta0),
                    float(spec.k0), float(spec.k1))

    def state_names(self, ctrl: SDoC) -> StateNames:
        i, j = ctrl.leader, ctrl.robot
        return StateNames((f"e_l_{i}_{j}", f"e_delta_{j}"), f"e_theta_{j}", (f"psi_{i}_{j}",), (f"gamma0_{j}",))

    def closed_loop(self, ctrl: SDoC, heading, d, model, d_float) -> FollowerClosedLoop:
        i, j = ctrl.leader, ctrl.robot
        names = self.state_names(ctrl)
        law = sdoc_linearization(model=model)
        g = edge_symbols("i", "j")
        th0 = real("theta_0")
        e_l, e_delta = (real(n) for n in names.outputs)
        (psi,), (gamma0,) = (real(n) for n in names.auxiliary), (real(n) for n in names.params)
        e_theta = real(names.internal)
        k0, k1 = exact_number(ctrl.k0), exact_number(ctrl.k1)
        vi, wi = robot_inputs(i)
        th_i = -heading[i]
        th_j = th_i - e_theta
        s1, s0 = law.targets
        sub = {g.l: exact_number(ctrl.l_d) - e_l, g.psi: psi, g.theta_i: th_i, g.theta_j: th_j, th0: gamma0 + th_j,
               g.v_i: vi, g.w_i: wi, g.d: d, s1: k1 * e_l, s0: k0 * e_delta}
        v, w = law.v.xreplace(sub), law.w.xreplace(sub)
        edge = edge_kinematics("i", "j", model=model)
        psi_rate = edge.psi_dot.xreplace({g.v_j: v, g.w_j: w}).xreplace(sub)
        rates = (-k1 * e_l, -k0 * e_delta, wi - w, psi_rate)
        eta = rates[2] + vi / d * sp.sin(e_theta)
        return FollowerClosedLoop(j, ctrl.name, self.name, (i,), (e_l, e_delta), e_theta, (psi,), (gamma0,), rates,
                                  v, w, ((vi, wi),), eta, (("k0", ctrl.k0), ("k1", ctrl.k1)), d_float)

    def paper_closed_loop(self, ctrl: SDoC) -> PaperClosedLoop:
        return PaperClosedLoop("(12)", "eq12",
                               ((P.k1, ctrl.k1), (P.k0, ctrl.k0), (P.l_d, ctrl.l_d), (P.delta_0, ctrl.delta0)))

    def paper_output_rates(self, ctrl: SDoC) -> tuple[PaperOutputRate, ...]:
        return (PaperOutputRate("e_l", 0, P.k1, "k1", ctrl.k1, "d(s)/d(l)"),)


KIND = SdocKind()
