"""Controller-bound formation claims: the closed loop derived by the checker from the controller itself.

A one-angle formation claim (``angle_band``, ``angle_bound``) may name its controller in a ``controller``
object. The checker then derives the follower's internal dynamics *itself*, exactly, from the control law
below and the controller's numbers, and requires

* the claim's dynamics to be that system (equal modulo :math:`s^2 + c^2 = 1` of each bearing / leader-angle
  parameter pair, on which the parameters live),
* the parameter box to be the one the controller's assumptions give (leader inputs, output errors, exactly;
  the boxes around :math:`(\\cos\\psi, \\sin\\psi)` must contain the bearing arc, proved with interval
  arithmetic),
* for ``angle_bound`` with a ``quantity``: ``p`` to be that input of the follower (``v``, ``w`` or minus
  one of them).

A certificate whose gains, ``d``, ``l^d``, ``psi^d`` or box were edited is rejected: the derived dynamics no
longer match. SBC is covered (also a follower whose leader runs an SBC in its goal: ``leader`` is then the
leader's own spec, whose law gives the leader's inputs), and SSC (:class:`SscSpec`: gains, ``d``, ``side``, leader
inputs, declared bearing arcs; the claim's dynamics are a positive time rescaling of the closed loop, whose
positivity on the box -- the side -- the checker proves at the box's vertices), and SDoC (:class:`SdocSpec` in
:mod:`proofs.controller_sdoc`: gains, ``d``, obstacle, ``delta0``, leader speeds, geometry box and branch). What
the three share (the derived system, normal forms, arc and vertex tests, JSON pieces) is
:mod:`proofs.controller_base`; this module holds SBC, SSC and the registry of kinds (:func:`controller_from_json`,
:func:`check_controller`).

The SBC law (paper eqs. (2)-(3), as derived by input-output linearisation of :math:`(l, \\psi)`), with
:math:`\\gamma = \\psi + \\theta_i - \\theta_j = \\psi + e`, :math:`s = k_1(l^d - l)`, :math:`b = k_2(\\psi^d - \\psi)`:

.. math::
    \\omega_j = \\frac{(b l + l\\omega_i)\\cos\\gamma + s\\sin\\gamma - v_i\\sin\\psi\\cos\\gamma
    + v_i\\sin\\gamma\\cos\\psi}{d},\\qquad
    v_j = -(b l + l\\omega_i)\\sin\\gamma + s\\cos\\gamma + v_i\\sin\\psi\\sin\\gamma + v_i\\cos\\psi\\cos\\gamma,

and :math:`\\dot e = \\omega_i - \\omega_j`. Parameters (the ring variables after the states ``s_e, c_e``):
``v_l, w_l`` (leader inputs), ``e_l = l^d - l``, ``b``, ``c_psi, s_psi`` (the actual bearing).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from typing import Any

from proofs.controller_base import (
    STATES,
    DerivedSystem,
    Positivity,
    arc_contained,
    arc_field,
    cos_arc_contained,
    input_limits_field,
    input_limits_json,
    interval_field,
    name_field,
    normal_form,
    object_field,
    positive_on_box,
    reduce_circle,
)
from proofs.controller_sdoc import ObstacleSpec, SdocSpec, derive_sdoc, sdoc_from_json
from proofs.exceptions import CertificateFormatError
from proofs.polynomial import Polynomial, format_rational, parse_rational
from proofs.ssc_geometry import ssc_arc_failures

__all__ = ["SbcSpec", "LeaderSpec", "SscSpec", "SdocSpec", "ObstacleSpec", "ControllerSpec", "controller_from_json",
           "controller_to_json", "derive_sbc", "derive_ssc", "derive_sdoc", "check_controller", "normal_form",
           "reduce_circle", "DerivedSystem", "SBC_PARAMETERS", "SBC_JOINT_PARAMETERS", "SSC_PARAMETERS", "SIDES",
           "QUANTITIES", "describe"]

SBC_PARAMETERS = ("v_l", "w_l", "e_l", "b", "c_psi", "s_psi")
SBC_JOINT_PARAMETERS = ("v_g", "w_g", "e_lL", "b_L", "c_psiL", "s_psiL", "s_eL", "c_eL", "e_l", "b", "c_psi", "s_psi")
#: what ``angle_bound.quantity`` may name: the follower's input, or minus it
QUANTITIES = ("v", "-v", "w", "-w")


@dataclass(frozen=True)
class SbcSpec:
    """Separation-bearing controller ``name`` of ``robot`` following ``leader``, as a claim assumes it.

    ``e_l``, ``e_psi``: half-widths of the output errors the claim allows; ``leader_v``, ``leader_w``: the
    leader's input box (its envelope) unless ``leader_law`` gives the leader's inputs by its own SBC;
    ``v_max``, ``w_max``: the robot's input limits (None: none), recorded so that a limit claim says which.
    """

    name: str
    robot: str
    leader: str
    k1: Fraction
    k2: Fraction
    d: Fraction
    l_d: Fraction
    psi_d: Fraction
    e_l: Fraction
    e_psi: Fraction
    leader_v: tuple[Fraction, Fraction] | None
    leader_w: tuple[Fraction, Fraction] | None
    v_max: Fraction | None = None
    w_max: Fraction | None = None
    leader_law: LeaderSpec | None = None

    @property
    def kind(self) -> str:
        return "SBC"

    @property
    def circle_pairs(self) -> tuple[tuple[str, str], ...]:
        """(sin, cos) parameter pairs that live on the unit circle."""
        pairs = (("s_psi", "c_psi"),)
        if self.leader_law is not None:
            pairs += (("s_psiL", "c_psiL"), ("s_eL", "c_eL"))
        return pairs

    def derive(self) -> DerivedSystem:
        return derive_sbc(self)

    def to_json(self) -> dict[str, Any]:
        return _sbc_to_json(self)

    def describe(self) -> str:
        return _describe_sbc(self)

    # -- what the composition glue (``proofs/composition.py``) asks of a controller
    def identity(self) -> tuple:
        """What a goal and a domain certificate of one controller must agree on."""
        return (self.kind, self.name, self.robot, self.leader, self.k1, self.k2, self.d, self.l_d, self.psi_d,
                self.leader_v, self.leader_w, self.leader_law)

    def goal_boxes(self) -> dict[str, tuple[Fraction, Fraction]]:
        """The goal's output boxes, by the prefix of a prepares claim's goal variable (``l_C``, ``psi_C``)."""
        return {"l": (self.l_d - self.e_l, self.l_d + self.e_l), "psi": (self.psi_d - self.e_psi,
                                                                        self.psi_d + self.e_psi)}

    def outputs_within(self, domain: SbcSpec) -> bool:
        """The outputs this (goal) claim allows lie in those of ``domain`` (beyond the separations)."""
        return self.e_psi <= domain.e_psi

    def geometry_failures(self, goals) -> list[str]:
        """An SBC claim declares no geometry beyond its own outputs (its bearing arc is ``psi^d +- E_psi``)."""
        return []

    #: constraints of domain(this) a prepares claim into it must state
    domain_constraints = ("separation", "bearing", "orientation")


@dataclass(frozen=True)
class LeaderSpec:
    """The leader runs ``spec`` (an SBC with an input box) and sits in its goal: ``|e_L| <= e_bound``."""

    spec: SbcSpec
    e_bound: Fraction


#: the SSC internal dynamics' parameters (after the states ``s_e, c_e``; ``e = theta_i - theta_k``)
SSC_PARAMETERS = ("v_i", "v_j", "w_i", "e_li", "e_lj", "c_pi", "s_pi", "c_pj", "s_pj", "c_dt", "s_dt")
SIDES = {"left": -1, "right": 1}  # the sign of d sin(gamma_ik - gamma_jk) is minus the triangle's orientation


@dataclass(frozen=True)
class SscSpec:
    """Separation-separation controller ``name`` of ``robot`` keeping ``l_d`` from ``leaders`` on ``side``.

    The law (input-output linearisation of :math:`(l_{ik}, l_{jk})`, :math:`s_{ik} = k_1(l^d_{ik} - l_{ik})`)
    does not involve :math:`l^d` itself; the claim's box must contain the declared arcs of the bearings
    ``psi_ik``, ``psi_jk`` and of the leaders' relative heading ``dtheta`` (that they contain what the leaders'
    goals and ``l_d +- E_l`` imply is proved by the composition glue, :meth:`geometry_failures`, when one leader
    follows the other by an SBC whose goal is a step: :mod:`proofs.ssc_geometry`). ``side`` fixes the sign of the
    determinant :math:`d\\sin(\\gamma_{ik} - \\gamma_{jk})` (``left``: negative, the follower's point left of
    the directed line from ``leaders[0]`` to ``leaders[1]``); the claim's dynamics must be the internal
    dynamics times that determinant times ``SIDES[side]`` (a positive time rescaling, which the checker proves
    positive on the box), up to a positive constant.
    """

    name: str
    robot: str
    leaders: tuple[str, str]
    k1: Fraction
    d: Fraction
    l_d: tuple[Fraction, Fraction]
    side: str
    e_l: Fraction
    leader_v: tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]]
    leader_w: tuple[Fraction, Fraction]
    arcs: tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction], tuple[Fraction, Fraction]]
    v_max: Fraction | None = None
    w_max: Fraction | None = None

    @property
    def kind(self) -> str:
        return "SSC"

    @property
    def circle_pairs(self) -> tuple[tuple[str, str], ...]:
        return (("s_pi", "c_pi"), ("s_pj", "c_pj"), ("s_dt", "c_dt"))

    def derive(self) -> DerivedSystem:
        return derive_ssc(self)

    def to_json(self) -> dict[str, Any]:
        f = format_rational
        pair = lambda iv: [f(iv[0]), f(iv[1])]
        return {"kind": "SSC", "name": self.name, "robot": self.robot, "leaders": list(self.leaders),
                "k1": f(self.k1), "d": f(self.d), "l_d": [f(x) for x in self.l_d], "side": self.side,
                "outputs": {"e_l": f(self.e_l)},
                "leader_inputs": {"v_i": pair(self.leader_v[0]), "v_j": pair(self.leader_v[1]),
                                  "w_i": pair(self.leader_w)},
                "arcs": {k: pair(a) for k, a in zip(("psi_ik", "psi_jk", "dtheta"), self.arcs, strict=True)},
                "input_limits": input_limits_json(self.v_max, self.w_max)}

    def identity(self) -> tuple:
        return (self.kind, self.name, self.robot, self.leaders, self.k1, self.d, self.l_d, self.side,
                self.leader_v, self.leader_w)

    def goal_boxes(self) -> dict[str, tuple[Fraction, Fraction]]:
        """The goal's separation boxes ``l1_C``, ``l2_C``: ``l^d +- E_l`` of each leader."""
        return {f"l{k + 1}": (l - self.e_l, l + self.e_l) for k, l in enumerate(self.l_d)}

    def outputs_within(self, domain: SscSpec) -> bool:
        return True  # the separations are compared by the glue itself; SSC has no bearing output

    def geometry_failures(self, goals) -> list[str]:
        """The declared arcs against the goal of the SBC by which one leader follows the other (``goals``: the
        composition's ``(spec, level)`` of every goal); not re-derived (no failure) unless exactly one such goal."""
        placing = [(s, level) for s, level in goals if isinstance(s, SbcSpec) and s.robot != s.leader
                   and {s.robot, s.leader} == set(self.leaders)]
        return ssc_arc_failures(self, *placing[0]) if len(placing) == 1 else []

    domain_constraints = ("separation_0", "separation_1", "orientation")

    def describe(self) -> str:
        return (f"{self.name} (SSC of {self.robot} from {self.leaders[0]}, {self.leaders[1]}: k1={self.k1}, "
                f"d={self.d}, l^d=({self.l_d[0]}, {self.l_d[1]}), side {self.side}; outputs |e_l| <= "
                f"{float(self.e_l):.6g}; leader inputs v_i in [{float(self.leader_v[0][0]):g}, "
                f"{float(self.leader_v[0][1]):g}], v_j in [{float(self.leader_v[1][0]):g}, "
                f"{float(self.leader_v[1][1]):g}], |w_i| <= {float(self.leader_w[1]):g})")


# ---------------------------------------------------------------------------------------------- JSON
_KEYS = {"kind", "name", "robot", "leader", "k1", "k2", "d", "l_d", "psi_d", "outputs", "leader_inputs",
         "input_limits", "leader_law"}


def controller_from_json(raw: Any, where: str = "claim.controller") -> ControllerSpec:
    """The controller spec of a claim, by its ``kind`` (``SBC``, ``SSC`` or ``SDoC``)."""
    kind = raw.get("kind") if isinstance(raw, Mapping) else None
    parse = _PARSERS.get(kind) if isinstance(kind, str) else None
    if parse is None:
        raise CertificateFormatError(f"{where}.kind: only {', '.join(sorted(_PARSERS))} controllers are derived "
                                     "by the checker")
    return parse(raw, where)


def _sbc_from_json(raw: Any, where: str) -> SbcSpec:
    data = object_field(raw, _KEYS, where)
    names = [name_field(data, key, where) for key in ("name", "robot", "leader")]
    num = {k: parse_rational(data.get(k), f"{where}.{k}") for k in ("k1", "k2", "d", "l_d", "psi_d")}
    if num["d"] == 0:
        raise CertificateFormatError(f"{where}.d: the law divides by d")
    out = object_field(data.get("outputs"), {"e_l", "e_psi"}, f"{where}.outputs")
    e_l, e_psi = (parse_rational(out.get(k), f"{where}.outputs.{k}") for k in ("e_l", "e_psi"))
    if e_l < 0 or e_psi < 0:
        raise CertificateFormatError(f"{where}.outputs: half-widths must be non-negative")
    v_max, w_max = input_limits_field(data, where)
    leader_law = None
    leader_v = leader_w = None
    if data.get("leader_law") is not None:
        if data.get("leader_inputs") is not None:
            raise CertificateFormatError(f"{where}: leader_inputs and leader_law exclude each other")
        lw = object_field(data["leader_law"], {"controller", "e_bound"}, f"{where}.leader_law")
        inner = _sbc_from_json(lw.get("controller"), f"{where}.leader_law.controller")
        if inner.leader_law is not None:
            raise CertificateFormatError(f"{where}.leader_law: one level of leader law at most")
        bound = parse_rational(lw.get("e_bound"), f"{where}.leader_law.e_bound")
        leader_law = LeaderSpec(inner, bound)
    else:
        inputs = object_field(data.get("leader_inputs"), {"v", "w"}, f"{where}.leader_inputs")
        leader_v = interval_field(inputs.get("v"), f"{where}.leader_inputs.v")
        leader_w = interval_field(inputs.get("w"), f"{where}.leader_inputs.w")
    return SbcSpec(*names, num["k1"], num["k2"], num["d"], num["l_d"], num["psi_d"], e_l, e_psi, leader_v,
                   leader_w, v_max, w_max, leader_law)


_SSC_KEYS = {"kind", "name", "robot", "leaders", "k1", "d", "l_d", "side", "outputs", "leader_inputs", "arcs",
             "input_limits"}


def _ssc_from_json(raw: Any, where: str) -> SscSpec:
    data = object_field(raw, _SSC_KEYS, where)
    for key in ("name", "robot"):
        name_field(data, key, where)
    leaders = data.get("leaders")
    if not isinstance(leaders, list) or len(leaders) != 2 or not all(isinstance(x, str) and x for x in leaders):
        raise CertificateFormatError(f"{where}.leaders: expected two robot names")
    k1, d = (parse_rational(data.get(k), f"{where}.{k}") for k in ("k1", "d"))
    if d == 0:
        raise CertificateFormatError(f"{where}.d: the law divides by d")
    l_d = data.get("l_d")
    if not isinstance(l_d, list) or len(l_d) != 2:
        raise CertificateFormatError(f"{where}.l_d: expected two separations")
    l_d = tuple(parse_rational(x, f"{where}.l_d") for x in l_d)
    side = data.get("side")
    if not isinstance(side, str) or side not in SIDES:
        raise CertificateFormatError(f"{where}.side: expected 'left' or 'right'")
    outputs = object_field(data.get("outputs"), {"e_l"}, f"{where}.outputs")
    e_l = parse_rational(outputs.get("e_l"), f"{where}.outputs.e_l")
    if e_l < 0:
        raise CertificateFormatError(f"{where}.outputs.e_l: must be non-negative")
    inputs = object_field(data.get("leader_inputs"), {"v_i", "v_j", "w_i"}, f"{where}.leader_inputs")
    v_i, v_j, w_i = (interval_field(inputs.get(k), f"{where}.leader_inputs.{k}") for k in ("v_i", "v_j", "w_i"))
    arcs_raw = object_field(data.get("arcs"), {"psi_ik", "psi_jk", "dtheta"}, f"{where}.arcs")
    arcs = []
    for key in ("psi_ik", "psi_jk", "dtheta"):
        arcs.append(arc_field(arcs_raw.get(key), f"{where}.arcs.{key}"))
    v_max, w_max = input_limits_field(data, where)
    return SscSpec(data["name"], data["robot"], (leaders[0], leaders[1]), k1, d, l_d, side, e_l, (v_i, v_j), w_i,
                   tuple(arcs), v_max, w_max)


_PARSERS = {"SBC": _sbc_from_json, "SSC": _ssc_from_json, "SDoC": sdoc_from_json}
#: a controller the checker derives a closed loop from
ControllerSpec = SbcSpec | SscSpec | SdocSpec


def controller_to_json(spec: ControllerSpec) -> dict[str, Any]:
    return spec.to_json()


def _sbc_to_json(spec: SbcSpec) -> dict[str, Any]:
    f = format_rational
    out: dict[str, Any] = {"kind": "SBC", "name": spec.name, "robot": spec.robot, "leader": spec.leader,
                           "k1": f(spec.k1), "k2": f(spec.k2), "d": f(spec.d), "l_d": f(spec.l_d),
                           "psi_d": f(spec.psi_d), "outputs": {"e_l": f(spec.e_l), "e_psi": f(spec.e_psi)},
                           "input_limits": input_limits_json(spec.v_max, spec.w_max)}
    if spec.leader_law is not None:
        out["leader_law"] = {"controller": _sbc_to_json(spec.leader_law.spec),
                             "e_bound": f(spec.leader_law.e_bound)}
    else:
        out["leader_inputs"] = {"v": [f(x) for x in spec.leader_v], "w": [f(x) for x in spec.leader_w]}
    return out


def describe(spec: ControllerSpec) -> str:
    """One line naming the controller, for the claim's meaning."""
    return spec.describe()


def _describe_sbc(spec: SbcSpec) -> str:
    lead = (f"leader {spec.leader} running {spec.leader_law.spec.name} in its goal" if spec.leader_law else
            f"leader inputs v in [{float(spec.leader_v[0]):g}, {float(spec.leader_v[1]):g}], "
            f"w in [{float(spec.leader_w[0]):g}, {float(spec.leader_w[1]):g}]")
    return (f"{spec.name} (SBC of {spec.robot} following {spec.leader}: k1={spec.k1}, k2={spec.k2}, d={spec.d}, "
            f"l^d={spec.l_d}, psi^d={float(spec.psi_d):.9g} rad; outputs |e_l| <= {float(spec.e_l):.6g}, "
            f"|e_psi| <= {float(spec.e_psi):.6g}; {lead})")


# ---------------------------------------------------------------------------------------------- the law
def _sbc_law(variables, k1, l_d, d, vi, wi, e_l, b, c_psi, s_psi, s_e, c_e):
    """``(v_j, w_j)`` of the SBC law as polynomials (``1/d`` is a rational factor)."""
    l = Polynomial.constant(variables, l_d) - e_l
    s = e_l.scale(k1)
    cos_g = c_psi * c_e - s_psi * s_e  # cos(psi + e)
    sin_g = s_psi * c_e + c_psi * s_e  # sin(psi + e)
    w = ((b * l + l * wi) * cos_g + s * sin_g - vi * s_psi * cos_g + vi * sin_g * c_psi).scale(1 / d)
    v = -(b * l + l * wi) * sin_g + s * cos_g + vi * s_psi * sin_g + vi * c_psi * cos_g
    return v, w


def derive_sbc(spec: SbcSpec) -> DerivedSystem:
    """The follower's internal dynamics ``(s_e', c_e')`` and inputs, from the law and the spec alone."""
    joint = spec.leader_law is not None
    params = SBC_JOINT_PARAMETERS if joint else SBC_PARAMETERS
    variables = STATES + params
    var = {n: Polynomial.variable(variables, n) for n in variables}
    exact = [("e_l", (-spec.e_l, spec.e_l)), ("b", (-spec.k2 * spec.e_psi, spec.k2 * spec.e_psi))]
    arcs = [("c_psi", "s_psi", spec.psi_d, spec.e_psi)]
    if joint:
        lead = spec.leader_law.spec
        vi, wi = _sbc_law(variables, lead.k1, lead.l_d, lead.d, var["v_g"], var["w_g"], var["e_lL"], var["b_L"],
                          var["c_psiL"], var["s_psiL"], var["s_eL"], var["c_eL"])
        exact += [("v_g", lead.leader_v), ("w_g", lead.leader_w), ("e_lL", (-lead.e_l, lead.e_l)),
                  ("b_L", (-lead.k2 * lead.e_psi, lead.k2 * lead.e_psi))]
        arcs += [("c_psiL", "s_psiL", lead.psi_d, lead.e_psi), ("c_eL", "s_eL", Fraction(0), spec.leader_law.e_bound)]
    else:
        vi, wi = var["v_l"], var["w_l"]
        exact += [("v_l", spec.leader_v), ("w_l", spec.leader_w)]
    v, w = _sbc_law(variables, spec.k1, spec.l_d, spec.d, vi, wi, var["e_l"], var["b"], var["c_psi"], var["s_psi"],
                    var["s_e"], var["c_e"])
    g = normal_form(wi - w, spec)
    dynamics = (var["c_e"] * g, -(var["s_e"] * g))
    return DerivedSystem(params, tuple(exact), tuple(arcs), dynamics,
                         {"v": normal_form(v, spec), "w": normal_form(w, spec)})


def derive_ssc(spec: SscSpec) -> DerivedSystem:
    """The SSC follower's internal dynamics, time-rescaled by ``SIDES[side] * d sin(gamma_ik - gamma_jk)``.

    With :math:`\\gamma_{ik} = \\psi_{ik} + e`, :math:`\\gamma_{jk} = \\psi_{jk} - \\delta_\\theta + e`
    (:math:`\\delta_\\theta = \\theta_i - \\theta_j`), the law of eq. (7) gives

    .. math::
        \\omega_k\\, d \\sin(\\gamma_{ik} - \\gamma_{jk}) = s_{ik}\\cos\\gamma_{jk} - s_{jk}\\cos\\gamma_{ik}
        + v_i\\cos\\psi_{ik}\\cos\\gamma_{jk} - v_j\\cos\\psi_{jk}\\cos\\gamma_{ik},

    and :math:`\\dot e = \\omega_i - \\omega_k`; the determinant does not depend on :math:`e`.
    """
    variables = STATES + SSC_PARAMETERS
    var = {n: Polynomial.variable(variables, n) for n in variables}
    s_e, c_e = var["s_e"], var["c_e"]
    c_pi, s_pi, c_pj, s_pj, c_dt, s_dt = (var[n] for n in ("c_pi", "s_pi", "c_pj", "s_pj", "c_dt", "s_dt"))
    cos_gi = c_pi * c_e - s_pi * s_e
    c_jd = c_pj * c_dt + s_pj * s_dt  # cos(psi_jk - dtheta)
    s_jd = s_pj * c_dt - c_pj * s_dt  # sin(psi_jk - dtheta)
    cos_gj = c_jd * c_e - s_jd * s_e
    num = (var["e_li"].scale(spec.k1) * cos_gj - var["e_lj"].scale(spec.k1) * cos_gi
           + var["v_i"] * c_pi * cos_gj - var["v_j"] * c_pj * cos_gi)
    sin_diff = s_pi * c_pj - c_pi * s_pj  # sin(psi_ik - psi_jk)
    cos_diff = c_pi * c_pj + s_pi * s_pj
    det = (sin_diff * c_dt + cos_diff * s_dt).scale(spec.d)  # d sin(gamma_ik - gamma_jk)
    scale = det.scale(SIDES[spec.side])
    g = normal_form((det * var["w_i"] - num).scale(SIDES[spec.side]), spec)  # (scale) * de/dt
    exact = [("v_i", spec.leader_v[0]), ("v_j", spec.leader_v[1]), ("w_i", spec.leader_w),
             ("e_li", (-spec.e_l, spec.e_l)), ("e_lj", (-spec.e_l, spec.e_l))]
    arcs = [("c_pi", "s_pi", *spec.arcs[0]), ("c_pj", "s_pj", *spec.arcs[1]), ("c_dt", "s_dt", *spec.arcs[2])]
    rescaling = Positivity(normal_form(scale, spec), "the time rescaling d sin(gamma_ik - gamma_jk) x side",
                           "the box reaches the singular set or the other side")
    return DerivedSystem(SSC_PARAMETERS, tuple(exact), tuple(arcs), (c_e * g, -(s_e * g)), {},
                         up_to_positive_factor=True, positive=(rescaling,))


def check_controller(spec: ControllerSpec, system) -> tuple[list[str], DerivedSystem | None]:
    """Failures (empty: the claim's system is the closed loop of ``spec``) and the derived system."""
    derived, mine = _derived(spec)
    if derived.failures:
        return [f"controller {spec.name}: {why}" for why in derived.failures], None
    if system.states != STATES or system.parameters != derived.parameters:
        return [f"controller {spec.name}: expected states {STATES} and parameters {derived.parameters}"], None
    if len(system.angles) != 1 or (system.angles[0].sin_name, system.angles[0].cos_name) != STATES:
        return [f"controller {spec.name}: the state must be the recast orientation error (s_e, c_e)"], None
    box = dict(zip(system.parameters, system.parameter_box, strict=True))
    failures = []
    for name, want in derived.exact_box:
        if box[name] != tuple(want):
            failures.append(f"controller {spec.name}: box of {name} is {[str(x) for x in box[name]]}, the "
                            f"controller's assumptions give {[str(x) for x in want]}")
    for c_name, s_name, centre, half in derived.arcs:
        inside = cos_arc_contained(centre, half, box[c_name]) if s_name is None else \
            arc_contained(centre, half, box[c_name], box[s_name])
        if not inside:
            which = c_name if s_name is None else f"({c_name}, {s_name})"
            failures.append(f"controller {spec.name}: the box of {which} does not contain the arc "
                            f"{float(centre):.9g} +- {float(half):.6g} rad")
    theirs = _normal_dynamics(tuple(system.dynamics), spec.circle_pairs)
    factor = _positive_factor(theirs, mine) if derived.up_to_positive_factor else Fraction(1)
    for k, (m, t) in enumerate(zip(mine, theirs, strict=True)):
        if factor is None or t != m.scale(factor):
            failures.append(f"controller {spec.name}: the claim's dynamics of {STATES[k]} are not the closed loop "
                            "the checker derives from the controller (gains, d, side or the law differ)")
    for condition in derived.positive if not failures else ():
        failures.extend(positive_on_box(spec.name, condition, box))
    return failures, derived


def _derived(spec: ControllerSpec) -> tuple[DerivedSystem, tuple[Polynomial, ...]]:
    """``spec.derive()`` and its dynamics in normal form, computed once per spec (a controller's domain,
    goal, limit and envelope certificates share theirs); a spec that is not hashable is derived each time."""
    try:
        return _derived_cached(spec)
    except TypeError:  # an unhashable spec field: no cache, the same result
        return _derive_and_normalise(spec)


def _derive_and_normalise(spec: ControllerSpec) -> tuple[DerivedSystem, tuple[Polynomial, ...]]:
    derived = spec.derive()
    if derived.failures:
        return derived, ()
    return derived, _normal_dynamics(tuple(derived.dynamics), spec.circle_pairs)


_derived_cached = lru_cache(maxsize=256)(_derive_and_normalise)


@lru_cache(maxsize=1024)
def _normal_dynamics(dynamics: tuple[Polynomial, ...], pairs: tuple[tuple[str, str], ...]) -> tuple[Polynomial, ...]:
    """Each component reduced modulo the state circle and every parameter circle pair (pure, cached)."""
    out = []
    for p in dynamics:
        p = reduce_circle(p, *STATES)
        for s_name, c_name in pairs:
            p = reduce_circle(p, s_name, c_name)
        out.append(p)
    return tuple(out)


def _positive_factor(theirs, mine) -> Fraction | None:
    """The rational ``f > 0`` with ``theirs = f * mine`` read off one coefficient (None: there is none)."""
    for t, m in zip(theirs, mine, strict=True):
        for mono, coeff in m.items():
            if coeff != 0:
                f = t.coefficient(mono) / coeff
                return f if f > 0 else None
    return None
