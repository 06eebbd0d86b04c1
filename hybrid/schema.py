"""The YAML schema of a formation config (pydantic, strict, no extra keys).

This module only says what a well-formed file looks like; cross-field rules (the graph is a DAG,
leaders exist, triangle inequalities, ...) live in :mod:`hybrid.config`, and the frozen model the
rest of formcert consumes lives in :mod:`hybrid.formation`. A controller entry is the spec model of its
kind's module in :mod:`hybrid.kinds`; the ``controllers`` union is assembled from the registry.

Units: lengths in metres, times in seconds, **angles in degrees** (converted to radians on load). An
angle may also be written with an explicit unit, ``"2.0944 rad"`` or ``"120 deg"``; a bare number that
looks like radians (within 0.0015 of a multiple of pi/12 but not a whole number, such as 2.0944 or
1.5708) is refused, since it is almost certainly not meant as that many degrees.

Every field carries a ``description`` and, where it has one, a ``unit`` (``json_schema_extra``): the
reference page ``docs/config.md`` and the editor schema ``docs/formcert-config.schema.json`` are
generated from them (``scripts/config_reference.py``; ``--check`` in the test suite).
"""

from __future__ import annotations

import functools
from typing import Annotated, Literal, Union

from pydantic import BaseModel, Field, StrictInt, StrictStr, create_model  # noqa: F401 (BaseModel re-exported)

from .kinds import KINDS
from .schema_fields import (  # noqa: F401 (ANGLE_TEXT_PATTERN, AngleText re-exported for the loader and docs)
    ANGLE_TEXT_PATTERN,
    Angle,
    AngleText,
    ExprText,
    Name,
    NonNegative,
    Number,
    Positive,
    StrictModel,
    doc_field,
)

_f = doc_field  # short: every field of the schema is documented
_Strict = StrictModel


class RobotSpec(_Strict):
    """A unicycle robot. Its controlled point (the camera) is ``d`` ahead of the axle centre."""

    name: Name = _f("robot id, used everywhere else in the file (R1, R2, ...)")
    pose: Annotated[list[Angle], Field(min_length=3, max_length=3)] = _f(
        "initial pose [x, y, theta]: x and y in m, theta in deg (or with a unit, '0.52 rad')", "m, m, deg")
    d: Positive = _f("offset of the controlled point (camera) ahead of the axle centre", "m")
    v_max: Positive | None = _f("speed limit |v| <= v_max; certificates prove the inputs stay inside it (none: "
                                "unlimited)", "m/s", default=None)
    w_max: Positive | None = _f("turn-rate limit |w| <= w_max (none: unlimited)", "rad/s", default=None)
    radius: Positive = _f("body radius: the centres of robots i and j must stay radius_i + radius_j + clearance "
                          "apart (checked in the desired goal and along the certified run)", "m", default=0.15)
    initial_set: Annotated[list[NonNegative], Field(min_length=3, max_length=3)] | None = _f(
        "half-widths [x, y, theta] of the box of initial poses the whole-run claim starts from (default: "
        "0.005 m, 0.005 m, 0.5 deg)", "m, m, deg", default=None)


class CircleRef(_Strict):
    """The reference robot drives a circle at constant speed."""

    speed: Positive = _f("constant speed", "m/s")
    radius: Positive = _f("circle radius", "m")
    direction: Literal["ccw", "cw"] = _f("turning direction: ccw (left) or cw (right)", default="ccw")


class PiecewiseSegment(_Strict):
    """One constant piece of the reference inputs."""

    until: Positive | None = _f("end time of this piece; the last piece has none", "s", default=None)
    v: Number = _f("speed on this piece", "m/s")
    w: Number = _f("turn rate on this piece", "rad/s")


class ReferenceSpec(_Strict):
    """The reference (lead) robot's inputs: exactly one of v/w expressions, ``circle`` or ``piecewise``."""

    robot: Name = _f("the reference robot's id; it follows these inputs, no controller")
    v: ExprText | None = _f("speed as an expression in t (grammar-parsed: + - * / ** sin cos exp ...)", "m/s",
                            default=None)
    w: ExprText | None = _f("turn rate as an expression in t (needs v beside it; default 0)", "rad/s",
                            default=None)
    circle: CircleRef | None = _f("drive a circle instead of v/w expressions", default=None)
    piecewise: Annotated[list[PiecewiseSegment], Field(min_length=1)] | None = _f(
        "piecewise-constant inputs instead of v/w expressions", default=None)


def _controller_union(specs: tuple[type, ...]):
    """A ``controllers`` entry: one of the kinds' spec models, selected by its ``type``."""
    return Annotated[Union[specs], Field(discriminator="type")]  # noqa: UP007 (a union built from a tuple)


def _kind_names() -> str:
    """``SBC, SSC, SDoC or AutonNavig``: the registered kinds, for the documentation."""
    names = list(KINDS)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


#: The spec models of the kinds registered when this module was imported (the shipped kinds).
_SHIPPED_SPECS = tuple(kind.spec for kind in KINDS.values())
ControllerSpec = _controller_union(_SHIPPED_SPECS)


class CircleObstacle(_Strict):
    """A disc."""

    type: Literal["circle"] = _f("obstacle shape")
    center: Annotated[list[Number], Field(min_length=2, max_length=2)] = _f("centre [x, y]", "m")
    radius: Positive = _f("radius", "m")


class PolygonObstacle(_Strict):
    """A convex polygon (vertices in order)."""

    type: Literal["polygon"] = _f("obstacle shape")
    vertices: Annotated[list[Annotated[list[Number], Field(min_length=2, max_length=2)]], Field(min_length=3)] = _f(
        "vertices [[x, y], ...] in order", "m")


ObstacleSpec = Annotated[CircleObstacle | PolygonObstacle, Field(discriminator="type")]


class SensorSpec(_Strict):
    """The omnidirectional camera: ranges, rate and noise."""

    r1: Positive = _f("range within which a leader is detected reliably (guards may use r1)", "m")
    r2: Positive = _f("range beyond which nothing is seen (r1 < r2; desired separations must be < r2)", "m")
    rate: Positive = _f("camera rate (the controllers' sampling rate in simulation)", "Hz", default=30)
    range_noise: NonNegative = _f("standard deviation of a range measurement", "m", default=0.0)
    bearing_noise: Angle = _f("standard deviation of a bearing measurement (>= 0)", "deg", default=0.0)
    dropout: Annotated[Number, Field(ge=0, lt=1)] = _f("probability that a detection is lost", default=0.0)


class RuleSpec(_Strict):
    """A switching rule: when ``when`` holds, the robot uses ``use``."""

    when: StrictStr = _f("guard, e.g. 'l13 < r1 and delta3 > da' (grammar-parsed; names: l13 or l_R1_R3, delta3, "
                         "r1, r2, constants)")
    use: Name = _f("the controller selected when the guard holds (one of this robot's)")


class EstimationSpec(_Strict):
    """Stated bounds on the errors of what each follower's law uses at a camera sample (the EKF's estimates)."""

    range_error: NonNegative = _f("|l_hat - l|, the separation's estimation error", "m")
    bearing_error: NonNegative = _f("|gamma_hat - gamma|, the error of the leader's bearing", "deg")
    heading_error: NonNegative = _f("|e_hat - e|, the error of the relative heading", "deg")
    v_error: NonNegative = _f("|v_hat - v_leader| over the hold interval", "m/s")
    w_error: NonNegative = _f("|w_hat - w_leader| over the hold interval", "rad/s")


class AssumptionSpec(_Strict):
    """What the certificates assume about the reference inputs (Theorems 2.1 and 2.2)."""

    V_min: Positive = _f("lower bound on the reference speed", "m/s")
    V_max: Positive = _f("upper bound on the reference speed (V_min <= V_max)", "m/s")
    W_max: NonNegative = _f("bound on the reference turn rate |w|", "rad/s")
    c1: Annotated[Number, Field(gt=0, lt=1)] = _f("Theorem 2.1: initial |e_theta| < c1 pi for SBC", default=0.5)
    c2: Annotated[Number, Field(gt=0, lt=1)] = _f("Theorem 2.2: initial |e_theta| < c2 pi for SSC", default=0.5)
    eps1: NonNegative = _f("Theorem 2.2's bound on |v_i - v_j|", "m/s", default=0.05)
    eps2: Angle = _f("Theorem 2.2's bound on |theta_i - theta_j| (>= 0)", "deg", default=5.0)
    estimation: EstimationSpec | None = _f("bounds on the estimation errors the sampled-loop certificates assume",
                                           default=None)


class HoldSpec(_Strict):
    """A disturbance: the robot is held still for a while (Fig. 8's manual hold)."""

    robot: Name = _f("the held robot's id")
    start: NonNegative = _f("start of the hold", "s")
    duration: Positive = _f("length of the hold", "s")


class SimulationSpec(_Strict):
    """How ``verify simulate`` runs the formation."""

    duration: Positive = _f("simulated time", "s", default=60.0)
    substeps: Annotated[StrictInt, Field(ge=1, le=100)] = _f("RK4 steps per camera sample (1-100)", default=1)
    disturbances: list[HoldSpec] = _f("holds applied during the simulation", default=[])


class ConfigSpec(_Strict):
    """A formation config file (YAML)."""

    name: Name = _f("the formation's name (reports, file names)")
    description: StrictStr = _f("free text shown in reports", default="")
    seed: Annotated[StrictInt, Field(ge=0)] = _f("seed of every random draw (sensor noise, falsification)", default=0)
    robots: Annotated[list[RobotSpec], Field(min_length=1)] = _f("the robots, each with a unique name")
    reference: ReferenceSpec = _f("the reference robot and its inputs")
    controllers: Annotated[dict[Name, ControllerSpec], Field(min_length=0)] = _f(
        f"the controller palette by name; 'type' selects {_kind_names()}")
    obstacles: dict[Name, ObstacleSpec] = _f("obstacles by name; 'type' selects circle or polygon", default={})
    sensors: SensorSpec = _f("the camera model")
    constants: dict[Name, Number] = _f("named numbers the guards may use (not r1/r2)", default={})
    modes: Annotated[dict[Name, dict[Name, Name]], Field(min_length=1)] = _f(
        "modes by name: each follower's controller in that mode ({R2: SB12, R3: SB13})")
    switching: dict[Name, Annotated[list[RuleSpec], Field(min_length=1)]] = _f(
        "each switching robot's rules in order ({R3: [{when: ..., use: ...}, ...]})", default={})
    desired_mode: Name = _f("the mode the formation should end in (the composition backchains to it)")
    initial_mode: Name | None = _f("the mode at t = 0 in simulation (default: chosen by the rules)", default=None)
    assumptions: AssumptionSpec = _f("the bounds on the reference inputs every certificate assumes")
    simulation: SimulationSpec = _f("simulation settings", default=SimulationSpec())
    clearance: NonNegative = _f("free space required between any two robots' bodies", "m", default=0.1)


def config_spec() -> type[ConfigSpec]:
    """The config model for the controller kinds registered now.

    :class:`ConfigSpec` itself for the shipped kinds; a kind registered later (``hybrid.kinds.register``)
    gets a subclass whose ``controllers`` union includes it (built once per set of kinds).
    """
    specs = tuple(kind.spec for kind in KINDS.values())
    return ConfigSpec if specs == _SHIPPED_SPECS else _extended_config_spec(specs)


@functools.cache
def _extended_config_spec(specs: tuple[type, ...]) -> type[ConfigSpec]:
    field = _f(f"the controller palette by name; 'type' selects {_kind_names()}")
    return create_model("ConfigSpec", __base__=ConfigSpec, __doc__=ConfigSpec.__doc__,
                        controllers=(Annotated[dict[Name, _controller_union(specs)], Field(min_length=0)], field))
