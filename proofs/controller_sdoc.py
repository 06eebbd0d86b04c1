"""The SDoC controller spec: the checker derives the separation / distance-to-obstacle closed loop itself.

The law (paper eqs. (10)-(11)) keeps the separation :math:`l_{ij}` from the leader and the distance
:math:`\\delta` from the obstacle; with :math:`\\eta = \\gamma_{0j} = \\theta_0 - \\theta_j` (the follower's heading
against the boundary tangent :math:`\\theta_0` of the virtual robot :math:`R_0`), :math:`\\beta = \\gamma_{0j} -
\\gamma_{ij}` (its determinant is :math:`\\cos\\beta`), :math:`s_{ij} = k_1 e_l`, :math:`s_{0j} = k_0 e_\\delta`,
:math:`a = s_{ij} + v_i\\cos\\psi_{ij}`:

.. math::
    v_j \\cos\\beta = a\\cos\\eta + s_{0j}\\sin\\gamma_{ij}, \\qquad
    d\\,\\omega_j \\cos\\beta = a\\sin\\eta - s_{0j}\\cos\\gamma_{ij}, \\qquad \\gamma_{ij} = \\eta - \\beta.

:math:`R_0` is the nearest boundary point; it slides with the tangential velocity of the follower's point,
:math:`v_j\\cos\\eta + d\\,\\omega_j\\sin\\eta` (= :math:`A/\\cos\\beta`, :math:`A = a - s_{0j}\\sin\\beta`), and the
tangent turns at :math:`\\kappa` per unit of it (:math:`\\kappa` the curvature of the :math:`\\delta`-offset of the
boundary). So :math:`\\dot\\eta = \\kappa (v_j\\cos\\eta + d\\omega_j\\sin\\eta) - \\omega_j`, and the checker derives

.. math::
    \\sigma\\cos\\beta\\;\\dot\\eta = \\sigma\\bigl(\\kappa A - (A\\sin\\eta - s_{0j}\\cos\\beta\\cos\\eta)/d\\bigr),

a time rescaling by :math:`\\sigma\\cos\\beta` (``sign_cos`` :math:`= \\sigma`), which it proves positive on the box
(the box avoids the singular set :math:`\\cos\\beta = 0`: the vertices decide, :math:`c_b` enters linearly). The
claim's angle is :math:`e = \\eta` (``flip = 1``) or :math:`e = \\eta - \\pi` (``flip = -1``, the heading settles
backwards along the boundary); ``flip`` must be the sliding direction: :math:`\\sigma\\,\\text{flip}\\,A > 0` on the
box (multilinear: the vertices decide).

Parameters (after the states ``s_e, c_e``): ``v_l`` (the leader's speed), ``e_l = l^d - l``,
``e_d = delta0 - delta``, ``c_psi`` (cosine of the bearing :math:`\\psi_{ij}`), ``c_b, s_b`` (the angle
:math:`\\beta`), ``kap`` (:math:`\\kappa`). Boxes, exactly: ``v_l`` the leader's speeds, ``e_l = [-E_l, E_l]``,
``e_d = [-E_delta, E_delta]``, ``kap`` the obstacle's curvature over :math:`\\delta \\in [\\delta_0 - E_\\delta,
\\delta_0 + E_\\delta]` (a circle of radius :math:`R`: :math:`[1/(R + \\delta_{max}), 1/(R + \\delta_{min})]`; a convex
polygon, straight edges and convex vertices: :math:`[0, 1/\\delta_{min}]`; the checker proves the polygon convex,
exactly). The ``c_psi`` box contains :math:`\\cos` of the declared bearing arc, the ``(c_b, s_b)`` boxes the declared
:math:`\\beta` arc (100-bit interval arithmetic). Not re-derived: how the bearing and :math:`\\beta` arcs follow from
the formation (the search's geometry: the bearing of the robot's desired place from the leader, a margin from the
singular set); the certificate holds while they stay in the box.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from proofs.controller_base import (
    STATES,
    DerivedSystem,
    Positivity,
    arc_field,
    input_limits_field,
    input_limits_json,
    interval_field,
    name_field,
    normal_form,
    object_field,
    reduce_circle,
)
from proofs.exceptions import CertificateFormatError
from proofs.polynomial import Polynomial, format_rational, parse_rational

__all__ = ["SDOC_PARAMETERS", "OBSTACLE_KINDS", "ObstacleSpec", "SdocSpec", "derive_sdoc", "sdoc_from_json"]

SDOC_PARAMETERS = ("v_l", "e_l", "e_d", "c_psi", "c_b", "s_b", "kap")
OBSTACLE_KINDS = ("circle", "polygon")
#: a polygon obstacle has at most this many vertices (its convexity test is quadratic)
MAX_POLYGON_VERTICES = 256


@dataclass(frozen=True)
class ObstacleSpec:
    """The obstacle an SDoC keeps ``delta0`` from: a ``circle`` (``center``, ``radius``) or a ``polygon``."""

    name: str
    kind: str
    center: tuple[Fraction, Fraction] | None = None
    radius: Fraction | None = None
    vertices: tuple[tuple[Fraction, Fraction], ...] = ()

    def curvature_box(self, delta_lo: Fraction, delta_hi: Fraction) -> tuple[Fraction, Fraction]:
        """:math:`\\kappa` over :math:`\\delta \\in [\\delta_{lo}, \\delta_{hi}]` (``delta_lo > 0``)."""
        if self.kind == "circle":
            return 1 / (self.radius + delta_hi), 1 / (self.radius + delta_lo)
        return Fraction(0), 1 / delta_lo

    def convexity_failure(self) -> str | None:
        """Why the polygon is not strictly convex (None: it is, or the obstacle is a circle); exact."""
        if self.kind != "polygon":
            return None
        pts = self.vertices
        n = len(pts)
        cross = lambda o, a, b: (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
        orient = cross(pts[0], pts[1], pts[2]) if n >= 3 else 0
        if orient == 0:
            return f"obstacle {self.name}: the polygon's first three vertices are collinear"
        # strictly convex (and winding once): every vertex off an edge lies strictly on the inner side of its line
        for i in range(n):
            a, b = pts[i], pts[(i + 1) % n]
            for k in range(n):
                if k in (i, (i + 1) % n):
                    continue
                if cross(a, b, pts[k]) * orient <= 0:
                    return (f"obstacle {self.name}: the polygon is not convex (vertex {k} is not inside edge {i}); "
                            "kappa in [0, 1/delta] needs a convex obstacle")
        return None

    def to_json(self) -> dict[str, Any]:
        f = format_rational
        if self.kind == "circle":
            return {"name": self.name, "kind": "circle", "center": [f(x) for x in self.center],
                    "radius": f(self.radius)}
        return {"name": self.name, "kind": "polygon", "vertices": [[f(x), f(y)] for x, y in self.vertices]}

    def describe(self) -> str:
        if self.kind == "circle":
            return f"circle {self.name} of radius {self.radius}"
        return f"convex polygon {self.name} ({len(self.vertices)} vertices)"


@dataclass(frozen=True)
class SdocSpec:
    """Separation / distance-to-obstacle controller ``name`` of ``robot``: ``l_d`` from ``leader``, ``delta0`` from
    ``obstacle``.

    ``e_l``, ``e_delta``: half-widths of the output errors; ``leader_v``: the leader's speeds;
    ``psi_arc``, ``beta_arc``: ``(centre, half-width)`` of the bearing :math:`\\psi_{ij}` and of
    :math:`\\beta = \\gamma_{0j} - \\gamma_{ij}` (the branch: around 0 or :math:`\\pi`); ``sign_cos``: the sign of
    :math:`\\cos\\beta` on the box; ``flip``: the sliding direction (``-1``: the angle is :math:`\\eta - \\pi`);
    ``v_max``, ``w_max``: the robot's input limits (None: none), recorded so that a limit claim says which.
    """

    name: str
    robot: str
    leader: str
    obstacle: ObstacleSpec
    k0: Fraction
    k1: Fraction
    d: Fraction
    l_d: Fraction
    delta0: Fraction
    e_l: Fraction
    e_delta: Fraction
    leader_v: tuple[Fraction, Fraction]
    psi_arc: tuple[Fraction, Fraction]
    beta_arc: tuple[Fraction, Fraction]
    sign_cos: int
    flip: int
    v_max: Fraction | None = None
    w_max: Fraction | None = None

    @property
    def kind(self) -> str:
        return "SDoC"

    @property
    def circle_pairs(self) -> tuple[tuple[str, str], ...]:
        return (("s_b", "c_b"),)

    @property
    def curvature(self) -> tuple[Fraction, Fraction]:
        """The ``kap`` box the obstacle gives over the output box of the distance."""
        return self.obstacle.curvature_box(self.delta0 - self.e_delta, self.delta0 + self.e_delta)

    def derive(self) -> DerivedSystem:
        return derive_sdoc(self)

    def to_json(self) -> dict[str, Any]:
        f = format_rational
        pair = lambda iv: [f(iv[0]), f(iv[1])]
        return {"kind": "SDoC", "name": self.name, "robot": self.robot, "leader": self.leader,
                "obstacle": self.obstacle.to_json(), "k0": f(self.k0), "k1": f(self.k1), "d": f(self.d),
                "l_d": f(self.l_d), "delta0": f(self.delta0),
                "outputs": {"e_l": f(self.e_l), "e_delta": f(self.e_delta)},
                "leader_inputs": {"v": pair(self.leader_v)},
                "geometry": {"psi": pair(self.psi_arc), "beta": pair(self.beta_arc), "sign_cos": self.sign_cos,
                             "flip": self.flip},
                "input_limits": input_limits_json(self.v_max, self.w_max)}

    def describe(self) -> str:
        return (f"{self.name} (SDoC of {self.robot}: l^d={self.l_d} from {self.leader}, delta0={self.delta0} from "
                f"{self.obstacle.describe()}; k0={self.k0}, k1={self.k1}, d={self.d}; outputs |e_l| <= "
                f"{float(self.e_l):.6g}, |e_delta| <= {float(self.e_delta):.6g}; leader speed in "
                f"[{float(self.leader_v[0]):g}, {float(self.leader_v[1]):g}]; psi in {float(self.psi_arc[0]):.9g} +- "
                f"{float(self.psi_arc[1]):.6g} rad, beta in {float(self.beta_arc[0]):.9g} +- "
                f"{float(self.beta_arc[1]):.6g} rad, sign(cos beta) {self.sign_cos:+d}, heading "
                f"{'along' if self.flip == 1 else 'against'} the boundary tangent)")

    # -- what the composition glue (``proofs/composition.py``) asks of a controller
    def identity(self) -> tuple:
        """What a goal and a domain certificate of one controller (on one branch) must agree on."""
        return (self.kind, self.name, self.robot, self.leader, self.obstacle, self.k0, self.k1, self.d, self.l_d,
                self.delta0, self.leader_v, self.psi_arc, self.beta_arc, self.sign_cos, self.flip)

    def goal_boxes(self) -> dict[str, tuple[Fraction, Fraction]]:
        """The goal's output boxes, by the prefix of a prepares claim's goal variable (``l_C``, ``delta_C``)."""
        return {"l": (self.l_d - self.e_l, self.l_d + self.e_l),
                "delta": (self.delta0 - self.e_delta, self.delta0 + self.e_delta)}

    def outputs_within(self, domain: SdocSpec) -> bool:
        """The distance error this (goal) claim allows lies in that of ``domain`` (the separation: the glue)."""
        return self.e_delta <= domain.e_delta

    #: constraints of domain(this) a prepares claim into it must state
    domain_constraints = ("separation", "distance", "orientation")

    def geometry_failures(self, goals) -> list[str]:
        """Not re-derived: the bearing and beta arcs depend on the formation's desired shape (module docstring)."""
        return []


def derive_sdoc(spec: SdocSpec) -> DerivedSystem:
    """``sign_cos * cos(beta)`` times the internal dynamics, from the law (10)-(11) and the spec alone."""
    variables = STATES + SDOC_PARAMETERS
    var = {n: Polynomial.variable(variables, n) for n in variables}
    s_e, c_e, c_b, s_b = var["s_e"], var["c_e"], var["c_b"], var["s_b"]
    sin_eta, cos_eta = s_e.scale(spec.flip), c_e.scale(spec.flip)  # eta = e + (pi if flip == -1 else 0)
    a = var["e_l"].scale(spec.k1) + var["v_l"] * var["c_psi"]
    s0 = var["e_d"].scale(spec.k0)
    sin_g = sin_eta * c_b - cos_eta * s_b  # gamma_ij = eta - beta
    cos_g = cos_eta * c_b + sin_eta * s_b
    v_num = a * cos_eta + s0 * sin_g  # v_j cos(beta), eq. (10)
    w_num = (a * sin_eta - s0 * cos_g).scale(1 / spec.d)  # w_j cos(beta), eq. (11)
    sliding = reduce_circle(v_num * cos_eta + (w_num * sin_eta).scale(spec.d), *STATES)  # A = T cos(beta)
    g = normal_form(reduce_circle((var["kap"] * sliding - w_num).scale(spec.sign_cos), *STATES), spec)
    exact = (("v_l", spec.leader_v), ("e_l", (-spec.e_l, spec.e_l)), ("e_d", (-spec.e_delta, spec.e_delta)),
             ("kap", spec.curvature))
    arcs = (("c_psi", None, *spec.psi_arc), ("c_b", "s_b", *spec.beta_arc))
    positive = (
        Positivity(c_b.scale(spec.sign_cos), "the time rescaling sign_cos cos(beta)",
                   "the box reaches the singular set cos(beta) = 0 or the other branch"),
        Positivity(normal_form(sliding.scale(spec.sign_cos * spec.flip), spec),
                   "the sliding speed sign_cos flip A (A / cos(beta): the speed along the boundary)",
                   "the heading does not settle along one direction on this box (flip or the box is wrong)"),
    )
    failures = tuple(x for x in (spec.obstacle.convexity_failure(),) if x)
    return DerivedSystem(SDOC_PARAMETERS, exact, arcs, (c_e * g, -(s_e * g)), {}, up_to_positive_factor=True,
                         positive=positive, failures=failures)


# ---------------------------------------------------------------------------------------------- JSON
_SDOC_KEYS = {"kind", "name", "robot", "leader", "obstacle", "k0", "k1", "d", "l_d", "delta0", "outputs",
              "leader_inputs", "geometry", "input_limits"}
_OBSTACLE_KEYS = {"circle": {"name", "kind", "center", "radius"}, "polygon": {"name", "kind", "vertices"}}


def _point(raw: Any, where: str) -> tuple[Fraction, Fraction]:
    if not isinstance(raw, list) or len(raw) != 2:
        raise CertificateFormatError(f"{where}: expected [x, y]")
    return parse_rational(raw[0], where), parse_rational(raw[1], where)


def _obstacle_from_json(raw: Any, where: str) -> ObstacleSpec:
    kind = raw.get("kind") if isinstance(raw, Mapping) else None
    if kind not in _OBSTACLE_KEYS:
        raise CertificateFormatError(f"{where}.kind: expected one of {', '.join(OBSTACLE_KINDS)}")
    data = object_field(raw, _OBSTACLE_KEYS[kind], where)
    name = name_field(data, "name", where)
    if kind == "circle":
        radius = parse_rational(data.get("radius"), f"{where}.radius")
        if radius <= 0:
            raise CertificateFormatError(f"{where}.radius: must be positive")
        return ObstacleSpec(name, kind, _point(data.get("center"), f"{where}.center"), radius)
    raw_v = data.get("vertices")
    if not isinstance(raw_v, list) or not 3 <= len(raw_v) <= MAX_POLYGON_VERTICES:
        raise CertificateFormatError(f"{where}.vertices: expected 3 to {MAX_POLYGON_VERTICES} points [x, y]")
    return ObstacleSpec(name, kind, vertices=tuple(_point(p, f"{where}.vertices[{k}]") for k, p in enumerate(raw_v)))


def _sign(raw: Any, where: str) -> int:
    if isinstance(raw, bool) or raw not in (1, -1) or not isinstance(raw, int):
        raise CertificateFormatError(f"{where}: expected the integer 1 or -1")
    return raw


def sdoc_from_json(raw: Any, where: str) -> SdocSpec:
    """The :class:`SdocSpec` of a claim's ``controller`` object (unknown keys and bad values: format errors)."""
    data = object_field(raw, _SDOC_KEYS, where)
    names = [name_field(data, key, where) for key in ("name", "robot", "leader")]
    obstacle = _obstacle_from_json(data.get("obstacle"), f"{where}.obstacle")
    num = {k: parse_rational(data.get(k), f"{where}.{k}") for k in ("k0", "k1", "d", "l_d", "delta0")}
    if num["d"] == 0:
        raise CertificateFormatError(f"{where}.d: the law divides by d")
    out = object_field(data.get("outputs"), {"e_l", "e_delta"}, f"{where}.outputs")
    e_l, e_delta = (parse_rational(out.get(k), f"{where}.outputs.{k}") for k in ("e_l", "e_delta"))
    if e_l < 0 or e_delta < 0:
        raise CertificateFormatError(f"{where}.outputs: half-widths must be non-negative")
    if num["delta0"] - e_delta <= 0:
        raise CertificateFormatError(f"{where}.outputs.e_delta: delta0 - e_delta must be positive (the box reaches "
                                     "the obstacle)")
    inputs = object_field(data.get("leader_inputs"), {"v"}, f"{where}.leader_inputs")
    leader_v = interval_field(inputs.get("v"), f"{where}.leader_inputs.v")
    geo = object_field(data.get("geometry"), {"psi", "beta", "sign_cos", "flip"}, f"{where}.geometry")
    psi, beta = (arc_field(geo.get(k), f"{where}.geometry.{k}") for k in ("psi", "beta"))
    sign_cos, flip = (_sign(geo.get(k), f"{where}.geometry.{k}") for k in ("sign_cos", "flip"))
    v_max, w_max = input_limits_field(data, where)
    return SdocSpec(*names, obstacle, num["k0"], num["k1"], num["d"], num["l_d"], num["delta0"], e_l, e_delta,
                    leader_v, psi, beta, sign_cos, flip, v_max, w_max)
