"""The frozen model of a formation: robots, controllers, formation graph, modes, rules.

Built by :func:`hybrid.config.load_config` from a validated YAML file; every other part of
formcert (derivations, certificates, simulator) consumes these objects and never the raw YAML.

Conventions (stated once, tested in ``tests/hybrid/test_derivation.py``):

* A unicycle ``R_j`` has pose ``(x_j, y_j, theta_j)``; its *controlled point* (where its
  omnidirectional camera sits) is ``P_j = (x_j + d cos theta_j, y_j + d sin theta_j)``, ``d > 0``.
* ``l_ij = |P_j - C_i|`` is the distance from the leader's centre ``C_i = (x_i, y_i)`` to the
  follower's point, and ``psi_ij`` is the angle of ``P_j - C_i`` measured counter-clockwise from the
  leader's heading: ``P_j = C_i + l_ij (cos(theta_i + psi_ij), sin(theta_i + psi_ij))``.
* ``gamma_ij = theta_i + psi_ij - theta_j``; the orientation error is ``e_theta = theta_i - theta_j``.
* Config angles are in degrees; every angle in this model is in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from .kinds import kind_of
from .kinds.navigation import AutonNavig
from .kinds.sbc import SBC
from .kinds.sdoc import SDoC
from .kinds.ssc import SSC, ssc_point

__all__ = [
    "Robot", "SBC", "SSC", "SDoC", "AutonNavig", "Controller", "CircleObstacle", "PolygonObstacle",
    "Obstacle", "Sensors", "Reference", "Mode", "Rule", "Assumptions", "Estimation", "Hold", "Simulation", "Formation",
    "T", "ssc_point", "toposort", "find_cycle",
]

#: The time symbol of reference-input expressions.
T = sp.Symbol("t", real=True)


@dataclass(frozen=True)
class Robot:
    name: str
    index: int  # 1-based position in the config, used by guard names such as ``l13``
    x: float
    y: float
    theta: float  # [rad]
    d: float
    v_max: float | None = None
    w_max: float | None = None
    radius: float = 0.15  # body radius [m]
    #: half-widths (x [m], y [m], theta [rad]) of the whole-run claim's box of initial poses
    initial_set: tuple[float, float, float] = (0.005, 0.005, math.radians(0.5))


#: The shipped controller kinds (their dataclasses live in :mod:`hybrid.kinds`, re-exported here).
Controller = SBC | SSC | SDoC | AutonNavig


@dataclass(frozen=True)
class CircleObstacle:
    name: str
    center: tuple[float, float]
    radius: float
    kind: str = field(default="circle", init=False)


@dataclass(frozen=True)
class PolygonObstacle:
    name: str
    vertices: tuple[tuple[float, float], ...]
    kind: str = field(default="polygon", init=False)


Obstacle = CircleObstacle | PolygonObstacle


@dataclass(frozen=True)
class Sensors:
    r1: float
    r2: float
    rate: float
    range_noise: float
    bearing_noise: float  # [rad]
    dropout: float


@dataclass(frozen=True)
class Reference:
    """The reference robot's inputs as exact sympy expressions of :data:`T`."""

    robot: str
    v: sp.Expr
    w: sp.Expr
    kind: str  # "expression", "circle" or "piecewise"

    def numeric(self):
        """``(v(t), w(t))`` as numpy-vectorised callables."""
        v = sp.lambdify(T, self.v, "numpy")
        w = sp.lambdify(T, self.w, "numpy")
        return v, w


@dataclass(frozen=True)
class Mode:
    name: str
    assignment: tuple[tuple[str, str], ...]  # (robot, controller name), in robot order

    def controller_of(self, robot: str) -> str:
        for r, c in self.assignment:
            if r == robot:
                return c
        raise KeyError(robot)


@dataclass(frozen=True)
class Rule:
    """``if guard then use controller`` in one robot's decision module."""

    robot: str
    text: str
    guard: sp.Basic  # unevaluated sympy Boolean over guard symbols
    controller: str


@dataclass(frozen=True)
class Assumptions:
    """Bounds assumed by Theorems 2.1 and 2.2 (angles in radians)."""

    V_min: float
    V_max: float
    W_max: float
    c1: float
    c2: float
    eps1: float
    eps2: float
    estimation: Estimation | None = None


@dataclass(frozen=True)
class Estimation:
    """Bounds on the estimation errors at a sample (angles in radians); see ``assumptions.estimation``."""

    range_error: float
    bearing_error: float
    heading_error: float
    v_error: float
    w_error: float


@dataclass(frozen=True)
class Hold:
    robot: str
    start: float
    duration: float


@dataclass(frozen=True)
class Simulation:
    duration: float
    substeps: int
    disturbances: tuple[Hold, ...]


@dataclass(frozen=True)
class Formation:
    """A formation ``F = (r, H)``: robots, their controller palettes, modes and switching rules."""

    name: str
    description: str
    seed: int
    robots: tuple[Robot, ...]
    reference: Reference
    controllers: tuple[Controller, ...]
    obstacles: tuple[Obstacle, ...]
    sensors: Sensors
    constants: tuple[tuple[str, float], ...]
    modes: tuple[Mode, ...]
    rules: tuple[Rule, ...]
    desired_mode: str
    initial_mode: str | None
    assumptions: Assumptions
    simulation: Simulation
    source: Path | None = None
    clearance: float = 0.1  # free space required between any two robots' bodies [m]

    # -- lookups -------------------------------------------------------------------------------
    def robot(self, name: str) -> Robot:
        for r in self.robots:
            if r.name == name:
                return r
        raise KeyError(name)

    def controller(self, name: str) -> Controller:
        for c in self.controllers:
            if c.name == name:
                return c
        raise KeyError(name)

    def mode(self, name: str) -> Mode:
        for m in self.modes:
            if m.name == name:
                return m
        raise KeyError(name)

    def obstacle(self, name: str) -> Obstacle:
        for o in self.obstacles:
            if o.name == name:
                return o
        raise KeyError(name)

    @property
    def followers(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.robots if r.name != self.reference.robot)

    def palette(self, robot: str) -> tuple[Controller, ...]:
        return tuple(c for c in self.controllers if c.robot == robot)

    def rules_of(self, robot: str) -> tuple[Rule, ...]:
        return tuple(r for r in self.rules if r.robot == robot)

    def constant_values(self) -> dict[str, float]:
        """Guard constants: ``r1``, ``r2`` and the config's own ``constants``."""
        values = {"r1": self.sensors.r1, "r2": self.sensors.r2}
        values.update(dict(self.constants))
        return values

    # -- formation graph -----------------------------------------------------------------------
    def edges(self, mode: str) -> tuple[tuple[str, str], ...]:
        """Leader -> follower edges of the formation graph ``H`` in ``mode``."""
        out = []
        for robot, cname in self.mode(mode).assignment:
            for leader in self.controller(cname).leaders:
                out.append((leader, robot))
        return tuple(out)

    def topological_order(self, mode: str) -> tuple[str, ...]:
        """Robots of ``mode`` ordered so that every leader comes before its followers."""
        return toposort([r.name for r in self.robots], self.edges(mode))

    def desired_shape(self, mode: str | None = None) -> dict[str, tuple[float, float]]:
        """Desired steady-state centres of every robot in the reference robot's frame.

        The steady state assumed is straight-line motion with all headings equal (``e_theta = 0``),
        the equilibrium of the internal dynamics when ``w = 0``. A robot whose controller defines no
        goal from its leaders (AutonNavig, SDoC: :meth:`hybrid.kinds.ControllerKind.desired_point`), or
        whose leaders have no place, is left out.
        """
        mode = mode or self.desired_mode
        pos: dict[str, tuple[float, float]] = {self.reference.robot: (0.0, 0.0)}
        for robot in self.topological_order(mode):
            if robot == self.reference.robot:
                continue
            ctrl = self.controller(self.mode(mode).controller_of(robot))
            leaders = {ld: (*pos[ld], 0.0) for ld in ctrl.leaders if ld in pos}
            p = kind_of(ctrl).desired_point(ctrl, leaders)
            if p is not None:
                pos[robot] = (p[0] - self.robot(robot).d, p[1])
        return pos


def toposort(nodes: list[str], edges) -> tuple[str, ...]:
    """``nodes`` ordered so that every edge ``(a, b)`` has ``a`` before ``b`` (Kahn; ties in ``nodes`` order).

    Raises
    ------
    ValueError
        The graph has a cycle.
    """
    indeg = {n: 0 for n in nodes}
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for a, b in edges:
        succ[a].append(b)
        indeg[b] += 1
    ready = [n for n in nodes if indeg[n] == 0]
    order = []
    while ready:
        n = ready.pop(0)
        order.append(n)
        for m in succ[n]:
            indeg[m] -= 1
            if indeg[m] == 0:
                ready.append(m)
    if len(order) != len(nodes):
        raise ValueError("formation graph has a cycle")
    return tuple(order)


def find_cycle(nodes, edges) -> list[str] | None:
    """A cycle of the directed graph as a list of nodes, or None when it is acyclic."""
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for a, b in edges:
        succ.setdefault(a, []).append(b)
    color: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        color[n] = 1
        stack.append(n)
        for m in succ.get(n, []):
            if color.get(m, 0) == 1:
                return stack[stack.index(m):] + [m]
            if color.get(m, 0) == 0:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        color[n] = 2
        return None

    for n in nodes:
        if color.get(n, 0) == 0:
            found = visit(n)
            if found:
                return found
    return None
