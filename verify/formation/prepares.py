"""Sequential composition: does controller A *prepare* controller B (goal(A) inside domain(B))?

Both controllers belong to one robot ``k``; they speak of different coordinates (A may follow R1
by separation-bearing, B may keep separations from R1 and R2). The map between them goes through
the geometry: every robot's pose is written symbolically in the reference robot's frame as a
function of the goal variables of the controllers in play (leaders in their goals), and B's
coordinates, its domain and the rule that selects it become expressions of those variables.

The decision is an ``interval_inclusion`` claim over the product of the goal boxes, proved by
bisection with rigorous interval arithmetic (re-checked by :mod:`proofs.interval`), or refuted by a
rational point of the goal box at which a constraint is *proved* violated.
Obstacles are assumed away from the formation (``delta`` guards are taken as satisfied by
``delta >= ...`` atoms and failed by ``delta < ...`` atoms).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from hybrid.formation import Formation
from hybrid.guards import measurements
from proofs.certificate import Certificate
from proofs.verdict import Verdict
from verify.inclusion import InclusionOptions, decide_inclusion

from .exact import grid_rational, to_sympy
from .kinds import CERTIFIERS, certifier_of
from .kit import ControllerResult

__all__ = ["PreparesResult", "decide_prepares", "PreparesOptions", "SymbolicPoses", "domain_constraints"]


@dataclass(frozen=True)
class PreparesOptions:
    max_leaves: int = 4000
    max_depth: int = 24


@dataclass(frozen=True)
class PreparesResult:
    robot: str
    source: str
    target: str
    verdict: Verdict
    reason: str
    margin: float | None  # smallest normalised slack of B's constraints over goal(A) (>0: inside)
    witness: dict | None
    certificate: Certificate | None
    leaves: int
    seconds: float


class SymbolicPoses:
    """Symbolic poses (centre, point, heading) in the reference frame, variables created on demand.

    Every robot's controller of ``assignment`` contributes its certified *goal* box (leaders in their goals:
    the cascade assumption), except the controllers named in ``in_domain``, which contribute their
    certified *domain* box (the states they may be running in).
    """

    def __init__(self, formation: Formation, assignment: dict[str, str], results: dict[str, ControllerResult],
                 in_domain: frozenset[str] = frozenset(), free: dict | None = None):
        self.f = formation
        self.assignment = assignment
        self.results = results
        self.in_domain = in_domain
        #: robot -> ((x_lo, x_hi), (y_lo, y_hi), (th_lo, th_hi)): a free pose (centre, heading), any frame
        self.free = dict(free or {})
        #: (leader, follower) -> the variable that *is* |P_follower - C_leader| in this parametrisation
        self.known: dict[tuple[str, str], sp.Symbol] = {}
        self.variables: list[str] = []
        self.box: list[tuple[Fraction, Fraction]] = []
        self.cache: dict[str, tuple] = {}
        self.missing: list[str] = []

    def distance(self, leader: str, follower: str) -> sp.Expr:
        """``|P_follower - C_leader|``: the parametrisation's own variable when it is one (exact, and tight under
        interval evaluation), else the Euclidean norm of the symbolic poses."""
        lx, ly = self.pose(leader)[:2]
        fx, fy = self.pose(follower)[2:4]
        known = self.known.get((leader, follower))
        return known if known is not None else sp.sqrt((fx - lx) ** 2 + (fy - ly) ** 2)

    def var(self, name: str, centre, half) -> sp.Symbol:
        self.variables.append(name)
        if isinstance(centre, Fraction) and isinstance(half, Fraction):  # a free pose's exact box
            self.box.append((centre - half, centre + half))
        else:
            self.box.append((grid_rational(centre - half, up=False), grid_rational(centre + half, up=True)))
        return sp.Symbol(name, real=True)

    def pose(self, robot: str):
        if robot in self.cache:
            return self.cache[robot]
        d = to_sympy(self.f.robot(robot).d)
        if robot in self.free:  # a free pose: the centre and heading vary in the given box
            (xl, xh), (yl, yh), (tl, th_) = self.free[robot]
            cx = self.var(f"x_{robot}", (xl + xh) / 2, (xh - xl) / 2)
            cy = self.var(f"y_{robot}", (yl + yh) / 2, (yh - yl) / 2)
            th = self.var(f"th_{robot}", (tl + th_) / 2, (th_ - tl) / 2)
            out = (cx, cy, cx + d * sp.cos(th), cy + d * sp.sin(th), th)
            self.cache[robot] = out
            return out
        if robot == self.f.reference.robot:
            out = (sp.Integer(0), sp.Integer(0), d, sp.Integer(0), sp.Integer(0))
            self.cache[robot] = out
            return out
        cname = self.assignment[robot]
        ctrl = self.f.controller(cname)
        res = self.results.get(cname)
        g = None if res is None else (res.domain if cname in self.in_domain else res.goal)
        if g is None:
            self.missing.append(cname)
            raise LookupError(cname)
        e = self.var(f"e_{cname}", 0.0, g.e_theta_bound)
        placed = certifier_of(ctrl).symbolic_pose(self, ctrl, g, robot, e)
        if placed is None:  # the kind places no follower point from its leaders (no pose domain)
            self.missing.append(cname)
            raise LookupError(cname)
        px, py, th = placed
        out = (px - d * sp.cos(th), py - d * sp.sin(th), px, py, th)
        self.cache[robot] = out
        return out


def _rule_constraints(formation: Formation, robot: str, target: str, poses: SymbolicPoses) -> tuple[list, str]:
    """Constraints saying the decision module of ``robot`` selects ``target`` (conjunctive guards only)."""
    rules = [r for r in formation.rules_of(robot) if r.controller == target]
    if not formation.rules_of(robot):
        return [], ""
    if len(rules) != 1:
        return [], f"{len(rules)} rules select {target}; only one conjunctive rule is supported"
    guard = rules[0].guard
    consts = {sp.Symbol(k, real=True): to_sympy(v) for k, v in formation.constant_values().items()}
    atoms = list(guard.args) if isinstance(guard, sp.And) else [guard]
    table = measurements(formation.robots)
    out = []
    for n, atom in enumerate(atoms):
        if not isinstance(atom, sp.core.relational.Relational):
            return [], f"guard of {target} is not a conjunction of comparisons"
        names = {str(s) for s in atom.free_symbols} - {str(c) for c in consts}
        kinds = {table[nm].kind for nm in names if nm in table}
        if "delta" in kinds:
            if isinstance(atom, sp.StrictGreaterThan | sp.GreaterThan) and str(atom.lhs).startswith("delta"):
                continue  # obstacles far away: delta >= ... holds
            return [], f"guard atom {atom} needs an obstacle distance"
        subs = {}
        for nm in names:
            m = table[nm]
            leader, follower = m.robots
            lx, ly = poses.pose(leader)[:2]
            fx, fy = poses.pose(follower)[2:4]
            subs[sp.Symbol(nm, real=True, nonnegative=True)] = sp.sqrt((fx - lx) ** 2 + (fy - ly) ** 2)
        diff = (atom.lhs - atom.rhs).subs(consts).subs(subs)
        strict = isinstance(atom, sp.StrictLessThan | sp.StrictGreaterThan)
        if isinstance(atom, sp.StrictLessThan | sp.LessThan):
            out.append((f"guard_{n}", f"rule selecting {target}: {atom}", diff, None, Fraction(0), strict))
        elif isinstance(atom, sp.StrictGreaterThan | sp.GreaterThan):
            out.append((f"guard_{n}", f"rule selecting {target}: {atom}", diff, Fraction(0), None, strict))
        else:
            return [], f"guard atom {atom} is an equation"
    return out, ""


def domain_constraints(formation: Formation, robot: str, target: str, poses: SymbolicPoses,
                       results: dict[str, ControllerResult]) -> tuple[list, str]:
    """``(name, text, expr, lower, upper, strict)`` tuples saying the robot is in ``target``'s certified domain."""
    return _domain_constraints(formation, robot, target, poses, results)


def _domain_constraints(formation: Formation, robot: str, target: str, poses: SymbolicPoses,
                        results: dict[str, ControllerResult]) -> tuple[list, str]:
    ctrl = formation.controller(target)
    res = results.get(target)
    if res is None or res.domain is None:
        return [], f"{target} has no certified domain"
    poses.pose(robot)  # the follower first: its variables come before any the constraints add
    out = certifier_of(ctrl).domain_constraints(poses, ctrl, robot, res.domain)
    if out is None:
        landing = " and ".join(k for k, c in CERTIFIERS.items() if c.pose_domain)
        return [], (f"prepares into a {ctrl.kind} domain is not decided (only {landing} target domains are; "
                    f"the {ctrl.kind} certificates themselves are reported with the controller)")
    return out, ""


def _margin(constraints, box) -> float:
    """Normalised worst slack at the box centre (positive: inside), for reporting."""
    centre = {k: (lo + hi) / 2 for k, (lo, hi) in box.items()}
    worst = math.inf
    for c in constraints:
        # 30-digit floats, not the exact rationals: a reported number (the decision is the certificate's),
        # and exact substitution into the nested square roots cost a second per relation
        point = {s: sp.Float(float(centre[str(s)]), 30) for s in c.expr.free_symbols if str(s) in centre}
        v = float(c.expr.xreplace(point))
        if c.lower is not None:
            worst = min(worst, v - float(c.lower))
        if c.upper is not None:
            worst = min(worst, float(c.upper) - v)
    return worst


def decide_prepares(formation: Formation, robot: str, source: str, target: str,
                    results: dict[str, ControllerResult],
                    options: PreparesOptions = PreparesOptions()) -> PreparesResult:
    """Decide ``source`` prepares ``target`` for ``robot``: CERTIFIED, REFUTED (with witness) or INCONCLUSIVE."""
    start = time.perf_counter()

    def done(verdict, reason, margin=None, witness=None, cert=None, leaves=0):
        return PreparesResult(robot, source, target, verdict, reason, margin, witness, cert, leaves,
                              time.perf_counter() - start)

    # the configuration while `source` runs: the mode using it, other robots as in that mode
    mode = next((m for m in [formation.mode(formation.desired_mode), *formation.modes]
                 if m.controller_of(robot) == source), None)
    if mode is None:
        return done(Verdict.INCONCLUSIVE, f"no mode uses {source}")
    assignment = dict(mode.assignment)
    poses = SymbolicPoses(formation, assignment, results)
    try:
        poses.pose(robot)
        raw, why = _domain_constraints(formation, robot, target, poses, results)
        if why:
            return done(Verdict.INCONCLUSIVE, why)
        guard, why = _rule_constraints(formation, robot, target, poses)
        if why:
            return done(Verdict.INCONCLUSIVE, why)
    except LookupError:
        return done(Verdict.INCONCLUSIVE, f"no certified goal for {', '.join(dict.fromkeys(poses.missing))}")
    raw += guard
    # branch and bound on the product of the goal boxes (verify.inclusion): every corner of a box past the
    # budget is tried as a witness, no random one
    got = decide_inclusion(tuple(poses.variables), tuple(poses.box), raw,
                           InclusionOptions(options.max_leaves, options.max_depth, samples=0, corner_limit=None))
    margin = _margin(got.constraints, dict(zip(poses.variables, poses.box, strict=True)))
    if got.verdict is Verdict.REFUTED:
        return done(Verdict.REFUTED, f"goal({source}) point outside domain/rule of {target}: "
                                     f"{got.witness['violated']}", margin, got.witness, None, got.leaves)
    return done(got.verdict, got.reason, margin, None, got.certificate, got.leaves)
