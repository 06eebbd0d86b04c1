"""Transitions are obligations: where a guard can fire, the target controller's state is in its certified domain.

For a robot ``k`` and a transition ``A -> B`` (the rules select ``B`` while ``A`` runs), the states where the
guard can fire are those reachable while ``A`` runs:

* ``reachable = "domain"``: ``A`` is only ever entered inside its certified domain (the run claim of
  :mod:`verify.run_claim` establishes it); the domain is invariant under ``A``, so ``A`` runs inside it.
  The obligation is :math:`D_A \\cap G_B \\subseteq D_B` (``D_B`` with its certified side for SSC), stated
  over the box that parametrises ``D_A`` (the follower's output errors and orientation, its leaders in
  their certified goals) as one ``interval_inclusion`` claim. A guard is a premise: each constraint ``c`` of
  ``D_B`` is claimed as "``c`` holds, or an atom of the guard's clause fails", through a smooth upper
  bound of the minimum (:func:`verify.inclusion.min_upper_bound`). When no state of ``D_A`` satisfies
  the guard the transition is vacuous (the claim says so: every clause has an atom false everywhere). A guard
  that is false by the config's constants alone (or by obstacle distances that are infinite because the config
  has no obstacle) leaves nothing for a certificate to state: that transition is reported vacuous but
  INCONCLUSIVE, since CERTIFIED needs a checked certificate file, and the run claim does not count it as one.
* ``reachable = "region"``: nothing is certified about where ``A`` runs except its rule's region (the
  follower's heading is unknown there). The transition is then refuted by a witness: a pose where the
  guard of ``B`` holds, within ``HANDOVER_DISTANCE`` of a pose where ``A``'s rule holds (a hand-over
  point), and outside ``D_B`` -- re-checked with outward-rounded interval arithmetic. The guards measure
  ranges only, so a mirror-side witness (the SSC side violated) is reported beside it when one exists.

Obstacle distances: with no obstacle in the config every ``delta`` is infinite. With obstacles their
place relative to the formation is not bounded by any certificate: a ``delta`` atom is dropped from a
guard when certifying (an over-approximation of where the guard fires) and taken as "far from every
obstacle" in a witness; a transition *to* an obstacle controller stays INCONCLUSIVE.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from hybrid.automaton import HybridAutomaton
from hybrid.formation import Formation
from hybrid.guards import compile_guard, measurements
from proofs.certificate import Certificate
from proofs.interval import Constraint, leaf_violation, point_violation
from proofs.verdict import Verdict
from verify.formation.kinds import certifier_of
from verify.formation.kit import ControllerResult, region_level
from verify.formation.prepares import SymbolicPoses, domain_constraints
from verify.inclusion import InclusionOptions, decide_inclusion, min_upper_bound
from verify.separation import poses_at

__all__ = ["TransitionResult", "decide_transition", "transition_pairs", "transition_to_json", "HANDOVER_DISTANCE",
           "guard_of", "mode_running"]

#: a region witness lies this close [m] to a point where the source's rule holds (a hand-over point)
HANDOVER_DISTANCE = Fraction(1, 1000)


@dataclass(frozen=True)
class TransitionResult:
    """The verdict of one transition obligation ``robot: source -> target``."""

    robot: str
    source: str
    target: str
    reachable: str  # "domain" or "region": where the source is known to run
    verdict: Verdict
    reason: str
    #: the guard never fires where the source runs: CERTIFIED when a checked certificate proves it, INCONCLUSIVE
    #: (no certificate) when only the config's constants and absent obstacles say so
    vacuous: bool
    witness: dict | None
    mirror_witness: dict | None
    certificate: Certificate | None
    leaves: int


def transition_pairs(formation: Formation) -> list[tuple[str, str, str]]:
    """``(robot, source, target)`` for every transition of the automaton, each once."""
    auto = HybridAutomaton.from_formation(formation)
    out = []
    for t in auto.transitions:
        src = formation.mode(t.source).controller_of(t.robot)
        dst = formation.mode(t.target).controller_of(t.robot)
        if (t.robot, src, dst) not in out:
            out.append((t.robot, src, dst))
    return out


def guard_of(formation: Formation, robot: str, target: str) -> sp.Basic:
    """Where the rules of ``robot`` select ``target`` (the union of its rules; the rules are disjoint)."""
    guards = [r.guard for r in formation.rules_of(robot) if r.controller == target]
    return sp.Or(*guards) if len(guards) > 1 else (guards[0] if guards else sp.false)


def mode_running(formation: Formation, robot: str, controller: str):
    """A declared mode in which ``robot`` runs ``controller`` (the desired mode first), or None."""
    for m in [formation.mode(formation.desired_mode), *formation.modes]:
        if m.controller_of(robot) == controller:
            return m
    return None


def _consts(formation: Formation) -> dict:
    return {sp.Symbol(k, real=True): sp.Rational(Fraction(repr(float(v))).numerator,
                                                 Fraction(repr(float(v))).denominator)
            for k, v in formation.constant_values().items()}


class GuardAtoms:
    """Guard atoms as functions of the symbolic poses: an atom holds iff ``h < 0`` (strict) or ``h <= 0``."""

    def __init__(self, formation: Formation, poses: SymbolicPoses):
        self.f = formation
        self.poses = poses
        self.table = measurements(formation.robots)
        self.consts = _consts(formation)
        self.obstacles = bool(formation.obstacles)

    def convert(self, atom) -> tuple[str, object]:
        """``("h", (h, strict))`` or ``("const", bool)`` (no obstacle: delta infinite) or ``("delta", None)``."""
        atom = atom.subs(self.consts)
        if atom in (sp.true, sp.false):
            return "const", bool(atom)
        names = {str(s) for s in atom.free_symbols}
        kinds = {self.table[n].kind for n in names if n in self.table}
        if "delta" in kinds:
            if self.obstacles:
                return "delta", None
            lhs_delta = any(str(s) in self.table and self.table[str(s)].kind == "delta" for s in atom.lhs.free_symbols)
            big = isinstance(atom, sp.StrictGreaterThan | sp.GreaterThan) == lhs_delta
            return "const", big
        subs = {}
        for n in names:
            leader, follower = self.table[n].robots
            subs[sp.Symbol(n, real=True, nonnegative=True)] = self.poses.distance(leader, follower)
        diff = (atom.lhs - atom.rhs).subs(subs)
        if isinstance(atom, sp.StrictLessThan):
            return "h", (diff, True)
        if isinstance(atom, sp.LessThan):
            return "h", (diff, False)
        if isinstance(atom, sp.StrictGreaterThan):
            return "h", (-diff, True)
        if isinstance(atom, sp.GreaterThan):
            return "h", (-diff, False)
        raise ValueError(f"guard atom {atom} is not an inequality")

    def clauses(self, guard, witness: bool) -> list[list[tuple[sp.Expr, bool]]]:
        """The guard's DNF clauses as lists of ``(h, strict)``; unsatisfiable clauses dropped.

        ``witness``: delta atoms evaluated as "far from every obstacle" (else dropped, over-approximating).
        """
        dnf = sp.to_dnf(guard.subs(self.consts), simplify=False)
        raw = dnf.args if isinstance(dnf, sp.Or) else (dnf,)
        out = []
        for clause in raw:
            atoms = clause.args if isinstance(clause, sp.And) else (clause,)
            hs, dead = [], False
            for a in atoms:
                neg = isinstance(a, sp.Not)
                base = a.args[0] if neg else a
                kind, val = self.convert(base)
                if kind == "delta":
                    if not witness:
                        continue
                    lhs_delta = True
                    big = isinstance(base, sp.StrictGreaterThan | sp.GreaterThan) == lhs_delta
                    kind, val = "const", big
                if kind == "const":
                    if bool(val) == neg:
                        dead = True
                    continue
                h, strict = val
                hs.append((-h, not strict) if neg else (h, strict))
            if not dead:
                out.append(hs)
        return out


def _holds(h: sp.Expr, strict: bool, point: dict, variables) -> bool:
    """Interval evaluation proves the atom ``h < 0`` (``h <= 0``) at a rational point."""
    c = Constraint("atom", sp.sstr(h), h, None, Fraction(0), strict)
    return leaf_violation([c], {k: (point[k], point[k]) for k in variables}) is None


def _to_constraints(raw):
    return [Constraint(n, t, e, lo, hi, s) for n, t, e, lo, hi, s in raw]


def _invariant_box_atoms(formation: Formation, robot: str, source: str, atoms: GuardAtoms) -> list:
    """The source's rule as a premise, when it is a box of the source's own ranges around their set points.

    Such a box is invariant while the source runs (its outputs decay exactly and monotonically, ``eq5``/
    ``eq8``), and the source is only entered where its rule holds, so it runs inside it.
    """
    rules = [r for r in formation.rules_of(robot) if r.controller == source]
    ctrl = formation.controller(source)
    if len(rules) != 1 or not certifier_of(ctrl).pose_domain:
        return []
    guard = rules[0].guard.subs(atoms.consts)
    parts = guard.args if isinstance(guard, sp.And) else (guard,)
    table = atoms.table
    lds = certifier_of(ctrl).set_points(ctrl)
    bounds: dict = {}
    for a in parts:
        if not isinstance(a, sp.core.relational.Relational) or len(a.free_symbols) != 1:
            return []
        sym = next(iter(a.free_symbols))
        m = table.get(str(sym))
        if m is None or m.kind != "l" or m.robots[1] != robot or m.robots[0] not in lds:
            return []
        const = (a.rhs if a.lhs == sym else a.lhs)
        if not const.is_number:
            return []
        upper = isinstance(a, sp.LessThan | sp.StrictLessThan) == (a.lhs == sym)
        bounds.setdefault(m.robots[0], {})["hi" if upper else "lo"] = float(const)
    for leader, ld in lds.items():
        b = bounds.get(leader, {})
        if not (b.get("lo", -math.inf) < ld < b.get("hi", math.inf)) or len(b) != 2:
            return []
    out = []
    for a in parts:
        kind, val = atoms.convert(a)
        if kind != "h":
            return []
        out.append(val)
    return out


def _contradiction(clause, n) -> list | None:
    """Two atoms ``h1 <(=) 0``, ``h2 <(=) 0`` with ``h1 + h2`` a positive constant cannot both hold (exact)."""
    for i, (h1, s1) in enumerate(clause):
        for h2, s2 in clause[i + 1:]:
            k = h1 + h2
            if k.free_symbols:
                continue
            k = sp.Rational(k)
            if k > 0 or (k == 0 and (s1 or s2)):
                return [(f"clause{n}_contradiction", "two atoms of the clause on the same measured expression "
                                                     "contradict each other", k, Fraction(0), None, k > 0)]
    return None


def _explore(options: InclusionOptions) -> InclusionOptions:
    """A smaller budget for the attempts that may fail (the final claim gets the full one)."""
    return InclusionOptions(min(options.max_leaves, 400), options.max_depth, min(options.samples, 50), options.seed)


def _rat(q: Fraction) -> sp.Rational:
    return sp.Rational(q.numerator, q.denominator)


def _parts(c) -> list[tuple[str, str, sp.Expr, bool]]:
    """A domain constraint ``lo <= e <= hi`` as ``(name, text, t, strict)`` with ``t <= 0`` (``< 0``) meaning it."""
    name, text, expr, lo, hi, strict = c
    out = []
    if lo is not None:
        out.append((f"{name}_lower", text, _rat(lo) - expr, strict))
    if hi is not None:
        out.append((f"{name}_upper", text, expr - _rat(hi), strict))
    return out


def _decide_part(variables, box, part, clause, n, options, source_levels=(), sample=None):
    """``("ok", constraints)`` proving the part where the clause holds, ``("witness", witness)`` refuting it, or
    ``("no", point or None, reason)``.

    In order: the part follows from one atom of the clause on the same measured expression (then the claim is
    the exact comparison of the two constants); it holds on the whole box; it holds or an atom fails (one
    smooth-minimum constraint).
    """
    name, text, t, strict = part
    for m, (h, h_strict) in enumerate(clause):
        diff = h - t  # identical measured expressions cancel (sympy collects equal terms)
        if not diff.free_symbols:
            # atom: t + diff <(=) 0, i.e. t <(=) -diff; it implies t <(=) 0 when -diff <= 0 (strict: < when needed)
            k = sp.Rational(diff)
            ok = (-k < 0) or (-k == 0 and (h_strict or not strict))
            if ok:
                # checked by the checker too: the constant -diff is <= 0 (< 0 when the part is strict and the atom not)
                return "ok", [(f"clause{n}_{name}_by_atom{m}", f"{text}: implied by guard atom {m} (same measured "
                                                               f"expression)", -k, None, Fraction(0),
                               bool(strict and not h_strict))]
    for e_name, rho_a in source_levels:
        # the source's own orientation level: on its domain 1 - cos(e_A) <= rho_A exactly (the box of e_A is
        # rounded outwards, so interval evaluation would see slightly more): t = (1 - cos e_A - rho_A) + k
        k = t - (1 - sp.cos(sp.Symbol(e_name, real=True)) - _rat(rho_a))
        if not k.free_symbols and (k < 0 or (k == 0 and not strict)):
            return "ok", [(f"clause{n}_{name}_by_source_level", f"{text}: implied by the source's domain level "
                                                                f"1 - cos({e_name}) <= {float(rho_a):.6g}",
                           k, None, Fraction(0), bool(strict))]
    plain = [(f"{name}", text, t, None, Fraction(0), strict)]
    got = decide_inclusion(variables, box, plain, _explore(options))
    if got.verdict is Verdict.CERTIFIED:
        return "ok", plain
    point = got.witness["point"] if got.witness else None
    found = sample() if sample is not None else None  # a refutation is cheaper to find than the disjunctive claim
    if found is not None:
        return "witness", found, ""
    disj = min_upper_bound([t] + [-h for h, _ in clause])
    raw = [(f"clause{n}_{name}", f"{text} unless the guard's clause {n} fails", disj, None, Fraction(0), True)]
    got2 = decide_inclusion(variables, box, raw, options)
    if got2.verdict is Verdict.CERTIFIED:
        return "ok", raw
    return "no", point or (got2.witness or {}).get("point"), got2.reason or got.reason


def decide_transition(formation: Formation, results: dict[str, ControllerResult], robot: str, source: str,
                      target: str, reachable: str, options: InclusionOptions = InclusionOptions()) -> TransitionResult:
    """Decide one transition obligation (see the module docstring for ``reachable``)."""

    def done(verdict, reason, vacuous=False, witness=None, mirror=None, cert=None, leaves=0):
        return TransitionResult(robot, source, target, reachable, verdict, reason, vacuous, witness, mirror, cert,
                                leaves)

    tgt = formation.controller(target)
    res_b = results.get(target)
    lands = certifier_of(tgt).pose_domain
    target_ok = lands and res_b is not None and res_b.domain is not None and res_b.verdict is Verdict.CERTIFIED
    if not target_ok and reachable != "domain":
        why = (f"{target} is a {tgt.kind} controller: no certified domain to land in" if not lands
               else f"{target} has no certified domain")
        return done(Verdict.INCONCLUSIVE, why)
    mode = mode_running(formation, robot, source)
    if mode is None:
        return done(Verdict.INCONCLUSIVE, f"no declared mode runs {source}")
    guard = guard_of(formation, robot, target)
    if reachable == "domain":
        return _decide_in_domain(formation, results, robot, source, target, dict(mode.assignment), guard, options,
                                 done)
    return _refute_in_region(formation, results, robot, source, target, dict(mode.assignment), guard, done)


def _decide_in_domain(formation, results, robot, source, target, assignment, guard, options, done):
    res_a = results.get(source)
    if res_a is None or res_a.domain is None:
        return done(Verdict.INCONCLUSIVE, f"{source} has no certified domain")
    poses = SymbolicPoses(formation, assignment, results, frozenset({source}))
    try:
        poses.pose(robot)
        atoms = GuardAtoms(formation, poses)
        clauses = atoms.clauses(guard, witness=False)
    except LookupError:
        return done(Verdict.INCONCLUSIVE, f"no certified goal for {', '.join(dict.fromkeys(poses.missing))}")
    variables, box = tuple(poses.variables), tuple(poses.box)
    levels = [(f"e_{source}", region_level(res_a.domain))]
    premise = _invariant_box_atoms(formation, robot, source, atoms)
    clauses = [premise + clause for clause in clauses]
    if not clauses:
        # nothing is left to state as a claim: not a certificate, whatever the config's arithmetic says
        why = "the config's constants" + (" and infinite obstacle distances (the config has no obstacle)"
                                          if not formation.obstacles else "")
        return done(Verdict.INCONCLUSIVE, f"vacuous, no certificate: the guard of {target} is false everywhere by "
                                          f"{why}; no certificate file states it, so the run does not count it as "
                                          f"one", vacuous=True)
    proved: list = []
    live = []
    for n, clause in enumerate(clauses):
        # vacuous clause: two of its atoms contradict each other (exactly), or one is false on the whole domain
        empty = _contradiction(clause, n)
        for m, (h, strict) in enumerate(clause if empty is None else ()):
            raw = [(f"clause{n}_atom{m}_false", f"guard atom {m} of clause {n} fails", -h, None, Fraction(0),
                    not strict)]
            if decide_inclusion(variables, box, raw, _explore(options)).verdict is Verdict.CERTIFIED:
                empty = raw
                break
        if empty is not None:
            proved += empty
        else:
            live.append((n, clause))
    vacuous = not live
    if live:
        tgt = formation.controller(target)
        if not certifier_of(tgt).pose_domain:
            return done(Verdict.INCONCLUSIVE, f"the guard of {target} can fire inside {source}'s domain and {target} "
                                              f"is a {tgt.kind} controller: no certified domain to land in")
        res_b = results.get(target)
        if res_b is None or res_b.domain is None or res_b.verdict is not Verdict.CERTIFIED:
            return done(Verdict.INCONCLUSIVE, f"the guard of {target} can fire inside {source}'s domain and {target} "
                                              f"has no certified domain")
        try:
            dom, why = domain_constraints(formation, robot, target, poses, results)
        except LookupError:
            return done(Verdict.INCONCLUSIVE, f"no certified goal for {', '.join(dict.fromkeys(poses.missing))}")
        if why:
            return done(Verdict.INCONCLUSIVE, why)
        variables, box = tuple(poses.variables), tuple(poses.box)
    for n, clause in live:
        for c in dom:
            for part in _parts(c):
                got = _decide_part(variables, box, part, clause, n, options, levels,
                                   lambda cl=clause: _sample_witness(poses, variables, box, cl, dom, options))
                if got[0] == "ok":
                    proved += got[1]
                    continue
                if got[0] == "witness":
                    return done(Verdict.REFUTED, f"the guard of {target} fires inside {source}'s domain at a state "
                                                 f"outside {target}'s domain: {got[1]['violated']}", witness=got[1])
                point = got[1]
                wit = _check_domain_witness(poses, variables, point, clause, dom) if point else None
                if wit is not None:
                    return done(Verdict.REFUTED, f"the guard of {target} fires inside {source}'s domain at a state "
                                                 f"outside {target}'s domain: {wit['violated']}", witness=wit)
                return done(Verdict.INCONCLUSIVE, f"{part[0]} of {target}'s domain where the guard fires: {got[2]}")
    final = decide_inclusion(variables, box, proved, options)
    if final.verdict is not Verdict.CERTIFIED:
        return done(Verdict.INCONCLUSIVE, f"combined claim: {final.reason}", leaves=final.leaves)
    why = (f"the guard of {target} never fires inside {source}'s domain" if vacuous
           else f"wherever the guard fires inside {source}'s domain, {robot} is in {target}'s domain")
    return done(Verdict.CERTIFIED, why, vacuous=vacuous, cert=final.certificate, leaves=final.leaves)


def _sample_witness(poses, variables, box, clause, dom, options, samples: int = 300) -> dict | None:
    """Random rational points of the box: one where the clause holds and the target's domain fails, re-checked."""
    rng = random.Random(options.seed)
    for _ in range(samples):
        point = {k: str(lo + (hi - lo) * Fraction(rng.randrange(10**6 + 1), 10**6))
                 for k, (lo, hi) in zip(variables, box, strict=True)}
        wit = _check_domain_witness(poses, variables, point, clause, dom)
        if wit is not None:
            return wit
    return None


def _check_domain_witness(poses, variables, point_text, clause, dom) -> dict | None:
    """A point of the source's domain where the clause holds and a target constraint fails (both proved)."""
    if point_text is None:
        return None
    point = {k: Fraction(v) for k, v in point_text.items()}
    try:
        if not all(_holds(h, s, point, variables) for h, s in clause):
            return None
        bad = point_violation(_to_constraints(dom), point)
    except Exception:  # an interval the evaluation cannot bound (sqrt of a negative box): no proof either way
        return None
    if bad is None:
        return None
    robots = [r for r in poses.cache]
    return {"point": point_text, "violated": bad, "poses": poses_at(poses, robots, point),
            "frame": "reference robot's frame (m, rad)"}


def _refute_in_region(formation, results, robot, source, target, assignment, guard, done):
    """A hand-over point of the rules where the target's domain fails (numeric search, exact re-check)."""
    r2 = formation.sensors.r2
    others = {r: c for r, c in assignment.items() if r != robot}
    base = SymbolicPoses(formation, {**others, robot: source}, results)
    leaders = [ld for ld in formation.controller(target).leaders]
    try:
        for ld in leaders:
            base.pose(ld)
    except LookupError:
        return done(Verdict.INCONCLUSIVE, f"no certified goal for {', '.join(dict.fromkeys(base.missing))}")
    placed = []
    for r in others:
        try:
            base.pose(r)
            placed.append(r)
        except LookupError:
            continue
    placed.append(formation.reference.robot)
    centre = {k: (lo + hi) / 2 for k, (lo, hi) in zip(base.variables, base.box, strict=True)}
    at = {sp.Symbol(k, real=True): sp.Rational(v.numerator, v.denominator) for k, v in centre.items()}
    lead_xy = {r: tuple(float(sp.sympify(c).subs(at)) for c in base.pose(r)[:2]) for r in dict.fromkeys(placed)}
    consts = formation.constant_values()
    g_b = compile_guard(guard, consts)
    src_rules = [r.guard for r in formation.rules_of(robot) if r.controller == source]
    if not src_rules:
        return done(Verdict.INCONCLUSIVE, f"no rule selects {source}: where it runs is not stated by the rules")
    g_a = compile_guard(sp.Or(*src_rules) if len(src_rules) > 1 else src_rules[0], consts)
    step = 0.02
    xs = np.arange(-r2 - 1.0, r2 + 1.0, step)
    X, Y = np.meshgrid(xs, xs)
    X, Y = X.ravel(), Y.ravel()
    table = measurements(formation.robots)
    # only what the two guards read (a constant guard reads nothing: one array still gives it its shape)
    read = set(getattr(g_a, "variables", ())) | set(getattr(g_b, "variables", ()))
    wanted = [m for m in set(table.values()) if m.name in read] or list(set(table.values()))[:1]

    def values(px, py):
        out = {}
        for m in wanted:
            if m.kind == "delta":
                out[m.name] = np.full(px.shape, np.inf)
            elif m.robots[1] == robot and m.robots[0] in lead_xy:
                lx, ly = lead_xy[m.robots[0]]
                out[m.name] = np.hypot(px - lx, py - ly)
            else:
                out[m.name] = np.full(px.shape, np.nan)
        return out

    try:
        hit_b = g_b(values(X, Y))
    except KeyError:
        return done(Verdict.INCONCLUSIVE, "the guard measures robots the search does not place")
    eta = float(HANDOVER_DISTANCE) * 0.9
    near_a = np.zeros_like(hit_b)
    for ang in np.linspace(0, 2 * math.pi, 16, endpoint=False):
        near_a |= g_a(values(X + eta * math.cos(ang), Y + eta * math.sin(ang)))
    cand = np.flatnonzero(hit_b & near_a)
    if cand.size == 0:
        return done(Verdict.INCONCLUSIVE, f"{source} runs outside its certified domain (the rules enter it elsewhere) "
                                          f"and no hand-over point to {target} was found")
    lead_th = float(sp.sympify(base.pose(leaders[0])[4]).subs(at))
    found, mirror = None, None
    sided = certifier_of(formation.controller(target)).sided
    rng = np.random.default_rng(0)
    order = np.concatenate([cand[:: max(1, cand.size // 15)], rng.choice(cand, min(cand.size, 15))])
    for idx in order:
        args = (formation, results, robot, source, target, assignment, guard, src_rules, centre, float(X[idx]),
                float(Y[idx]), lead_th)
        if found is None:
            found = _region_witness(*args)
        if sided and mirror is None:
            # the guards see ranges only: a hand-over point on the mirror side refutes whatever the domain's size
            mirror = _region_witness(*args, only_side=True)
        if found is not None and (mirror is not None or not sided):
            break
    primary = found or mirror
    if primary is None:
        return done(Verdict.INCONCLUSIVE, f"{source} runs outside its certified domain; no hand-over point re-checked "
                                          f"outside {target}'s domain")
    return done(Verdict.REFUTED, f"{source} runs outside its certified domain (heading unknown); at a hand-over point "
                                 f"the rules select {target} outside its domain: {primary['violated']}",
                witness=primary, mirror=mirror if mirror is not primary else None)


def _region_witness(formation, results, robot, source, target, assignment, guard, src_rules, centre, x, y, th,
                    only_side: bool = False):
    """Exact re-check of a candidate hand-over point ``P = (x, y)`` (heading ``th``, the leader's)."""
    q = lambda v: Fraction(v).limit_denominator(10**7)  # noqa: E731
    d = formation.robot(robot).d
    pth = q(th)
    px, py = q(x - d * math.cos(th)), q(y - d * math.sin(th))  # the centre behind the candidate point
    free = {robot: ((px, px), (py, py), (pth, pth))}
    poses = SymbolicPoses(formation, {r: c for r, c in assignment.items() if r != robot}, results, free=free)
    try:
        poses.pose(robot)
        atoms_b = GuardAtoms(formation, poses).clauses(guard, witness=True)
        dom, why = domain_constraints(formation, robot, target, poses, results)
    except LookupError:
        return None
    if why:
        return None
    if only_side:
        dom = [c for c in dom if c[0] == "side"]
    point = {}
    for name, (lo, hi) in zip(poses.variables, poses.box, strict=True):
        point[name] = centre.get(name, (lo + hi) / 2)
    for name in poses.variables:
        if name == f"x_{robot}":
            point[name] = px
        elif name == f"y_{robot}":
            point[name] = py
        elif name == f"th_{robot}":
            point[name] = pth
    variables = tuple(poses.variables)
    try:
        if not any(all(_holds(h, s, point, variables) for h, s in clause) for clause in atoms_b):
            return None
        bad = point_violation(_to_constraints(dom), point)
        if bad is None:
            return None
        # the hand-over: a point within HANDOVER_DISTANCE where the source's rule holds (exactly)
        near = None
        for k in range(16):
            ang = 2 * math.pi * k / 16
            qx = px + q(float(HANDOVER_DISTANCE) * 0.9 * math.cos(ang))
            qy = py + q(float(HANDOVER_DISTANCE) * 0.9 * math.sin(ang))
            if (qx - px) ** 2 + (qy - py) ** 2 > HANDOVER_DISTANCE**2:
                continue
            p2 = {**point, f"x_{robot}": qx, f"y_{robot}": qy}
            poses2 = SymbolicPoses(formation, {r: c for r, c in assignment.items() if r != robot}, results,
                                   free={robot: ((qx, qx), (qy, qy), (pth, pth))})
            poses2.pose(robot)
            atoms_a = GuardAtoms(formation, poses2).clauses(sp.Or(*src_rules), witness=True)
            if any(all(_holds(h, s, p2, tuple(poses2.variables)) for h, s in cl) for cl in atoms_a):
                near = [str(qx), str(qy)]
                break
        if near is None:
            return None
    except Exception:  # interval evaluation could not bound an expression at the point: not a witness
        return None
    robots = list(poses.cache)
    return {"point": {k: str(v) for k, v in point.items()}, "violated": bad,
            "poses": poses_at(poses, robots, point), "handover_from": {robot: near, "rule_of": source},
            "assumes": "leaders at the centre of their certified goals; obstacles far away",
            "frame": f"{formation.reference.robot}'s frame (m, rad)"}


def transition_to_json(t: TransitionResult, certificate: str | None = None) -> dict:
    return {"robot": t.robot, "from": t.source, "to": t.target, "reachable": t.reachable, "verdict": t.verdict.name,
            "vacuous": t.vacuous, "reason": t.reason, "certificate": certificate, "witness": t.witness,
            "mirror_witness": t.mirror_witness, "leaves": t.leaves}
