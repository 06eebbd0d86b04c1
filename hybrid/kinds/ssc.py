"""Separation-separation control ``S_ikS_jkC`` (paper eqs. (6)-(8)): the follower keeps ``l_d`` to two leaders.

Error states: :math:`e_{l,ik}, e_{l,jk}`, :math:`e_\\theta = \\theta_i - \\theta_k` (first leader) and the
bearings :math:`\\psi_{ik}, \\psi_{jk}` as auxiliary states (they enter :math:`\\gamma_{ik}, \\gamma_{jk}`;
their rates are derived too, so the closed loop is an ODE). The goal is the apex of the triangle on
the leaders' centres with sides ``l_d`` on the configured ``side``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated, Literal

import sympy as sp
from pydantic import Field

from ..closed_loop import FollowerClosedLoop, exact_number, robot_inputs
from ..kinematics import edge_kinematics, edge_symbols, real, ssc_linearization
from ..paper import P
from ..schema_fields import Name, Positive, StrictModel, doc_field
from .base import BuildContext, ControllerKind, PaperClosedLoop, PaperOutputRate, StateNames

__all__ = ["SSC", "SSCSpec", "SscKind", "KIND", "ssc_point"]


class SSCSpec(StrictModel):
    """Separation-separation control (SSC, eqs. (6)-(8)): the follower keeps l to two leaders."""

    type: Literal["SSC"] = doc_field("controller kind")
    robot: Name = doc_field("the follower's id")
    leaders: Annotated[list[Name], Field(min_length=2, max_length=2)] = doc_field("the two leaders' ids [i, j]")
    l_d: Annotated[list[Positive], Field(min_length=2, max_length=2)] = doc_field(
        "desired separations [l_ik^d, l_jk^d] to the two leaders", "m")
    k1: Positive = doc_field("separation gain of both outputs", "1/s")
    # Which of the two mirror solutions is desired
    side: Literal["left", "right"] = doc_field(
        "which of the two mirror solutions is desired: the follower's camera lies to the left or the right of "
        "the directed line from leaders[0] to leaders[1]", default="left")


@dataclass(frozen=True)
class SSC:
    """Separation-separation control ``S_ikS_jkC``: ``robot`` keeps ``l_d[0]``, ``l_d[1]`` from two leaders."""

    name: str
    robot: str
    leaders: tuple[str, str]
    l_d: tuple[float, float]
    k1: float
    side: str = "left"
    kind: str = field(default="SSC", init=False)


def ssc_point(ci, cj, l_d, side: str) -> tuple[float, float] | None:
    """The point at distances ``l_d`` from centres ``ci`` and ``cj`` on the given side, or None."""
    dx, dy = cj[0] - ci[0], cj[1] - ci[1]
    base = math.hypot(dx, dy)
    a, b = l_d
    if base <= 0 or not (abs(a - b) < base < a + b):
        return None
    along = (a * a - b * b + base * base) / (2 * base)
    h = math.sqrt(max(a * a - along * along, 0.0))
    ux, uy = dx / base, dy / base
    sign = 1.0 if side == "left" else -1.0
    return (ci[0] + along * ux - sign * h * uy, ci[1] + along * uy + sign * h * ux)


@dataclass(frozen=True)
class SscKind(ControllerKind):
    """The SSC kind (see the module docstring)."""

    name = "SSC"
    controller = SSC
    spec = SSCSpec

    def build(self, name: str, spec: SSCSpec, ctx: BuildContext) -> SSC:
        if spec.leaders[0] == spec.leaders[1]:
            ctx.fail(f"{ctx.key}.leaders", "the two leaders must be different robots")
        for n, ld in enumerate(spec.leaders):
            ctx.check_leader(ld, spec.robot, f"{ctx.key}.leaders.{n}")
        for n, ld in enumerate(spec.l_d):
            ctx.check_separation(ld, f"{ctx.key}.l_d.{n}")
        return SSC(name, spec.robot, (spec.leaders[0], spec.leaders[1]), (float(spec.l_d[0]), float(spec.l_d[1])),
                   float(spec.k1), spec.side)

    def state_names(self, ctrl: SSC) -> StateNames:
        (i, j), k = ctrl.leaders, ctrl.robot
        return StateNames((f"e_l_{i}_{k}", f"e_l_{j}_{k}"), f"e_theta_{k}", (f"psi_{i}_{k}", f"psi_{j}_{k}"))

    def desired_point(self, ctrl: SSC, leaders) -> tuple[float, float] | None:
        """The triangle's apex on the leaders' centres (:func:`ssc_point`); headings do not enter."""
        if not all(ld in leaders for ld in ctrl.leaders):
            return None
        return ssc_point(leaders[ctrl.leaders[0]], leaders[ctrl.leaders[1]], ctrl.l_d, ctrl.side)

    def goal_problem(self, ctrl: SSC, centres) -> tuple[str, str] | None:
        """The strict triangle inequality between the leaders' desired distance and ``l_d``."""
        if not all(ld in centres for ld in ctrl.leaders):
            return None  # a leader without a formation-defined place: nothing to check statically
        ci, cj = centres[ctrl.leaders[0]], centres[ctrl.leaders[1]]
        if ssc_point(ci, cj, ctrl.l_d, ctrl.side) is not None:
            return None
        base = math.hypot(cj[0] - ci[0], cj[1] - ci[1])
        a, b = ctrl.l_d
        return "l_d", (f"desired separations {a} and {b} violate the strict triangle inequality with the "
                       f"leaders' desired distance {base:.6g}")

    def closed_loop(self, ctrl: SSC, heading, d, model, d_float) -> FollowerClosedLoop:
        (i, j), k = ctrl.leaders, ctrl.robot
        names = self.state_names(ctrl)
        law = ssc_linearization(model=model)
        a, b = edge_symbols("i", "k"), edge_symbols("j", "k")
        e1, e2 = (real(n) for n in names.outputs)
        psi1, psi2 = (real(n) for n in names.auxiliary)
        e_theta = real(names.internal)
        k1 = exact_number(ctrl.k1)
        l1, l2 = (exact_number(x) for x in ctrl.l_d)
        (vi, wi), (vj, wj) = robot_inputs(i), robot_inputs(j)
        th_i, th_j = -heading[i], -heading[j]
        th_k = th_i - e_theta
        s1, s2 = law.targets
        sub = {a.l: l1 - e1, b.l: l2 - e2, a.psi: psi1, b.psi: psi2, a.theta_i: th_i, b.theta_i: th_j,
               a.theta_j: th_k, a.v_i: vi, b.v_i: vj, a.w_i: wi, b.w_i: wj, a.d: d, s1: k1 * e1, s2: k1 * e2}
        v, w = law.v.xreplace(sub), law.w.xreplace(sub)
        ea, eb = edge_kinematics("i", "k", model=model), edge_kinematics("j", "k", model=model)
        inputs = {a.v_j: v, a.w_j: w}
        psi1_rate = ea.psi_dot.xreplace(inputs).xreplace(sub)
        psi2_rate = eb.psi_dot.xreplace(inputs).xreplace(sub)
        rates = (-k1 * e1, -k1 * e2, wi - w, psi1_rate, psi2_rate)
        eta = rates[2] + vi / d * sp.sin(e_theta)
        return FollowerClosedLoop(k, ctrl.name, self.name, (i, j), (e1, e2), e_theta, (psi1, psi2), (), rates, v, w,
                                  ((vi, wi), (vj, wj)), eta, (("k1", ctrl.k1),), d_float)

    def paper_closed_loop(self, ctrl: SSC) -> PaperClosedLoop:
        return PaperClosedLoop("(8)", "eq8", ((P.k1, ctrl.k1), (P.l_ik_d, ctrl.l_d[0]), (P.l_jk_d, ctrl.l_d[1])))

    def paper_output_rates(self, ctrl: SSC) -> tuple[PaperOutputRate, ...]:
        return (PaperOutputRate("e_l", 0, P.k1, "k1", ctrl.k1, "d(s)/d(l)"),)


KIND = SscKind()
