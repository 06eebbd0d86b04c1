"""The YAML schema of a formation config (pydantic, strict, no extra keys).

This module only says what a well-formed file looks like; cross-field rules (the graph is a DAG,
leaders exist, triangle inequalities, ...) live in :mod:`hybrid.config`, and the frozen model the
rest of formcert consumes lives in :mod:`hybrid.formation`.

Units: lengths in metres, times in seconds, **angles in degrees** (converted to radians on load).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictInt, StrictStr

Number = float  # strict mode: int or float, never bool or str; NaN and inf are refused
Positive = Annotated[Number, Field(gt=0)]
NonNegative = Annotated[Number, Field(ge=0)]
Name = Annotated[StrictStr, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$", max_length=40)]
ExprText = StrictStr | float


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


class RobotSpec(_Strict):
    name: Name
    pose: Annotated[list[Number], Field(min_length=3, max_length=3)]  # x [m], y [m], theta [deg]
    d: Positive  # offset of the controlled point ahead of the axle [m]
    v_max: Positive | None = None
    w_max: Positive | None = None


class CircleRef(_Strict):
    speed: Positive
    radius: Positive
    direction: Literal["ccw", "cw"] = "ccw"


class PiecewiseSegment(_Strict):
    until: Positive | None = None  # the last segment has no end
    v: Number
    w: Number


class ReferenceSpec(_Strict):
    robot: Name
    v: ExprText | None = None  # expression in t
    w: ExprText | None = None
    circle: CircleRef | None = None
    piecewise: Annotated[list[PiecewiseSegment], Field(min_length=1)] | None = None


class SBCSpec(_Strict):
    type: Literal["SBC"]
    robot: Name
    leader: Name
    l_d: Positive
    psi_d: Number  # [deg]
    k1: Positive
    k2: Positive


class SSCSpec(_Strict):
    type: Literal["SSC"]
    robot: Name
    leaders: Annotated[list[Name], Field(min_length=2, max_length=2)]
    l_d: Annotated[list[Positive], Field(min_length=2, max_length=2)]
    k1: Positive
    # Which of the two mirror solutions is desired: the follower's point lies to the left or the right
    # of the directed line from leaders[0] to leaders[1].
    side: Literal["left", "right"] = "left"


class SDoCSpec(_Strict):
    type: Literal["SDoC"]
    robot: Name
    leader: Name
    obstacle: Name
    l_d: Positive
    delta0: Positive
    k0: Positive
    k1: Positive


class AutonNavigSpec(_Strict):
    type: Literal["AutonNavig"]
    robot: Name
    speed: Positive
    k: Positive  # heading gain


ControllerSpec = Annotated[SBCSpec | SSCSpec | SDoCSpec | AutonNavigSpec, Field(discriminator="type")]


class CircleObstacle(_Strict):
    type: Literal["circle"]
    center: Annotated[list[Number], Field(min_length=2, max_length=2)]
    radius: Positive


class PolygonObstacle(_Strict):
    type: Literal["polygon"]
    vertices: Annotated[list[Annotated[list[Number], Field(min_length=2, max_length=2)]], Field(min_length=3)]


ObstacleSpec = Annotated[CircleObstacle | PolygonObstacle, Field(discriminator="type")]


class SensorSpec(_Strict):
    r1: Positive
    r2: Positive
    rate: Positive = 30
    range_noise: NonNegative = 0.0  # standard deviation [m]
    bearing_noise: NonNegative = 0.0  # standard deviation [deg]
    dropout: Annotated[Number, Field(ge=0, lt=1)] = 0.0  # probability a detection is lost


class RuleSpec(_Strict):
    when: StrictStr
    use: Name


class AssumptionSpec(_Strict):
    V_min: Positive
    V_max: Positive
    W_max: NonNegative
    c1: Annotated[Number, Field(gt=0, lt=1)] = 0.5
    c2: Annotated[Number, Field(gt=0, lt=1)] = 0.5
    eps1: NonNegative = 0.05  # bound on |v_i - v_j| assumed by Theorem 2.2 [m/s]
    eps2: NonNegative = 5.0  # bound on |theta_i - theta_j| assumed by Theorem 2.2 [deg]


class HoldSpec(_Strict):
    robot: Name
    start: NonNegative
    duration: Positive


class SimulationSpec(_Strict):
    duration: Positive = 60.0
    substeps: Annotated[StrictInt, Field(ge=1, le=100)] = 1
    disturbances: list[HoldSpec] = []


class ConfigSpec(_Strict):
    name: Name
    description: StrictStr = ""
    seed: Annotated[StrictInt, Field(ge=0)] = 0
    robots: Annotated[list[RobotSpec], Field(min_length=1)]
    reference: ReferenceSpec
    controllers: Annotated[dict[Name, ControllerSpec], Field(min_length=0)]
    obstacles: dict[Name, ObstacleSpec] = {}
    sensors: SensorSpec
    constants: dict[Name, Number] = {}
    modes: Annotated[dict[Name, dict[Name, Name]], Field(min_length=1)]
    switching: dict[Name, Annotated[list[RuleSpec], Field(min_length=1)]] = {}
    desired_mode: Name
    initial_mode: Name | None = None
    assumptions: AssumptionSpec
    simulation: SimulationSpec = SimulationSpec()
