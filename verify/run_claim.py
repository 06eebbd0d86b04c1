"""One certified run: from every state of the initial set, the hybrid system under its rules reaches the
desired mode's goal, on the certified side, with every pair of robots apart along the way and in the goal.

The claim is a chain of steps, each a certificate (CERTIFIED only if every step is):

``initial``
    each robot's initial box (``initial_set`` of the config, world frame) lies in the certified domain of the
    controller the rules select there, and the rules select it on the whole box; a robot that other robots
    follow must start inside its certified *goal* (the followers' certificates assume their leaders there,
    and a goal is invariant).
``controller``
    the domain and goal certificates of every controller the run can execute (reach: from the domain the
    goal is entered in finite time; the domain is invariant).
``transition``
    every transition out of a controller the run can execute (:mod:`verify.transitions`): ``domain`` when
    that controller is only ever entered in its domain (a greatest fixpoint over the transitions and the
    initial set), else ``region``.
``progress``
    the controllers the run can execute form an acyclic graph of transitions ending in the desired one, and
    each non-desired one prepares (its goal lies inside the domain and rule of) a successor: it cannot run
    forever.
``separation``
    :mod:`verify.separation` over every pair of robots, each in the region the run can put it in, and over
    the desired mode's goal.

Assumptions stated with the verdict (and :data:`LOOP`, its label): the certificates are for the
continuous-time loop on the true relative poses (the simulator's 30 Hz camera loop, with and without the EKF,
is cross-checked by ``verify montecarlo --run``); the reference robot's inputs are
within the config's ``assumptions``; obstacles, when the config has any, are not bounded relative to the
formation (their transitions stay INCONCLUSIVE).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from fractions import Fraction

from hybrid.formation import Formation, toposort
from proofs.certificate import Certificate
from proofs.interval import Constraint, leaf_violation
from proofs.verdict import Verdict
from verify.formation.kinds import certifier_of
from verify.formation.kit import ControllerResult
from verify.formation.prepares import SymbolicPoses, domain_constraints
from verify.inclusion import InclusionOptions, decide_inclusion
from verify.separation import decide_separation, desired_separation
from verify.transitions import (
    GuardAtoms,
    TransitionResult,
    decide_transition,
    guard_of,
    mode_running,
    transition_pairs,
    transition_to_json,
)

__all__ = ["RunStep", "RunClaim", "decide_run", "initial_step", "relative_boxes", "run_to_json", "transitions_to_json",
           "initial_boxes", "ASSUMPTIONS", "LOOP"]

#: which loop the run claim is about, printed beside its verdict (the label, not a footnote)
LOOP = "ideal loop: continuous time, true relative poses"

ASSUMPTIONS = (
    "continuous-time loop: the certificates do not model the 30 Hz camera sampling (cross-checked by "
    "`verify montecarlo --run`)",
    "true relative poses: the laws and guards read the robots' true relative poses; the EKF's estimates of the "
    "leaders' velocities and the camera's noise are not modelled (`verify montecarlo --run` reports the EKF loop "
    "beside the ideal one, and only the ideal one can raise an alarm)",
    "the reference robot's inputs stay within the config's assumptions (V_min..V_max, |w| <= W_max)",
    "a follower's certificates hold while its leaders are in their certified goals (leaders start there)",
)


@dataclass(frozen=True)
class RunStep:
    kind: str  # initial, controller, transition, progress, separation
    id: str
    robots: tuple[str, ...]
    verdict: Verdict
    detail: str
    certificate: Certificate | None = None
    witness: dict | None = None
    ref: str | None = None  # id of a certificate written by the composition (controller/prepares rows)


@dataclass(frozen=True)
class RunClaim:
    verdict: Verdict
    initial_set: dict
    steps: tuple[RunStep, ...]
    transitions: tuple[TransitionResult, ...]
    executed: dict  # robot -> controllers the run can execute
    entered_in_domain: tuple[str, ...]
    chains: dict = field(default_factory=dict)  # follower -> verdict of the steps of its chain
    reason: str = ""


def initial_boxes(formation: Formation) -> dict[str, tuple]:
    """Each robot's initial box (centre x, y, heading) as rational intervals, world frame."""
    out = {}
    for r in formation.robots:
        hx, hy, ht = r.initial_set
        box = []
        for c, h in ((r.x, hx), (r.y, hy), (r.theta, ht)):
            cq, hq = Fraction(c).limit_denominator(10**9), Fraction(h).limit_denominator(10**9)
            box.append((cq - hq, cq + hq))
        out[r.name] = tuple(box)
    return out


def relative_boxes(formation: Formation) -> dict[str, tuple]:
    """Boxes around each robot's initial pose *in the reference robot's initial frame*, covering the initial set.

    Every constraint of the claim is invariant under rigid motions, so the reference robot can be fixed at the
    origin with heading 0 and the others' relative poses bounded: with :math:`R` the rotation by the
    reference's heading error :math:`|\\delta| \\le h_{\theta,1}`,

    .. math:: |R^{-1}(C_k - C_1) - (C_k - C_1)^0| \\le \\sqrt{2}(h_k + h_1) + |C_k - C_1|^0 h_{\theta,1}

    (positions), and heading half-widths :math:`h_{\theta,k} + h_{\theta,1}`. Fewer variables than the
    world-frame product (each bisection step halves fewer sides), a sound over-approximation.
    """
    ref = formation.robot(formation.reference.robot)
    c, s = math.cos(-ref.theta), math.sin(-ref.theta)
    h1 = max(ref.initial_set[0], ref.initial_set[1])
    out = {}
    for r in formation.robots:
        if r.name == ref.name:
            continue
        dx, dy = r.x - ref.x, r.y - ref.y
        rx, ry = c * dx - s * dy, s * dx + c * dy
        # bound |d rotated| <= |d| h_theta1 via |R(delta) - I| <= |delta|, positions by sqrt(2) * max half-width
        pad = math.sqrt(2.0) * (max(r.initial_set[0], r.initial_set[1]) + h1) + math.hypot(dx, dy) * ref.initial_set[2]
        pad *= 1.0 + 1e-9
        th = r.theta - ref.theta
        hth = (r.initial_set[2] + ref.initial_set[2]) * (1.0 + 1e-9)
        box = []
        for centre, half in ((rx, pad), (ry, pad), (th, hth)):
            cq = Fraction(centre).limit_denominator(10**9)
            hq = Fraction(half).limit_denominator(10**9) + Fraction(1, 10**9)
            box.append((cq - hq, cq + hq))
        out[r.name] = tuple(box)
    return out


def _leaders(formation: Formation) -> set[str]:
    return {ld for c in formation.controllers for ld in c.leaders}


def initial_step(formation: Formation, results, robot: str, ctrl: str, boxes, options) -> RunStep:
    """The initial box of ``robot`` inside the domain (goal, for a leader) of ``ctrl``, and the rules select it."""
    is_leader = robot in _leaders(formation)
    where = "goal" if is_leader else "domain"
    res = results.get(ctrl)
    c = formation.controller(ctrl)
    if not certifier_of(c).pose_domain or res is None or res.verdict is not Verdict.CERTIFIED or res.domain is None:
        return RunStep("initial", f"initial/{robot}", (robot,), Verdict.INCONCLUSIVE,
                       f"{robot} starts under {ctrl}, which has no certified domain")
    region = res.goal if is_leader else res.domain
    as_region = {**results, ctrl: dataclasses.replace(res, domain=region)}
    mode = mode_running(formation, robot, ctrl)
    involved = {robot, *c.leaders} - {formation.reference.robot}
    free = {r: boxes[r] for r in involved}
    poses = SymbolicPoses(formation, dict(mode.assignment), as_region, free=free)
    try:
        raw, why = domain_constraints(formation, robot, ctrl, poses, as_region)
    except LookupError:
        return RunStep("initial", f"initial/{robot}", (robot,), Verdict.INCONCLUSIVE, "a leader has no certified goal")
    if why:
        return RunStep("initial", f"initial/{robot}", (robot,), Verdict.INCONCLUSIVE, why)
    rule_note = "no rules: it keeps its controller"
    if formation.rules_of(robot):
        atoms = GuardAtoms(formation, poses)
        clauses = atoms.clauses(guard_of(formation, robot, ctrl), witness=False)
        chosen = None
        centre = {k: (lo + hi) / 2 for k, (lo, hi) in zip(poses.variables, poses.box, strict=True)}
        # only a clause that holds at the box's centre can hold on all of it
        clauses = [cl for cl in clauses if all(_holds_at(h, st, centre) for h, st in cl)]
        for clause in clauses:
            extra = [(f"rule_atom{m}", f"the rule selecting {ctrl} holds (atom {m})", h, None, Fraction(0), s)
                     for m, (h, s) in enumerate(clause)]
            got = decide_inclusion(tuple(poses.variables), tuple(poses.box), raw + extra, options)
            if got.verdict is Verdict.CERTIFIED:
                chosen = got
                break
        if chosen is None:
            got = decide_inclusion(tuple(poses.variables), tuple(poses.box), raw, options)
            why = (f"the initial box is not inside {ctrl}'s certified {where}: {got.reason}"
                   if got.verdict is not Verdict.CERTIFIED else
                   f"the rules do not provably select {ctrl} on the whole initial box")
            return RunStep("initial", f"initial/{robot}", (robot,), Verdict.INCONCLUSIVE, why, witness=got.witness)
        rule_note = f"the rules select {ctrl} there"
    else:
        chosen = decide_inclusion(tuple(poses.variables), tuple(poses.box), raw, options)
        if chosen.verdict is not Verdict.CERTIFIED:
            return RunStep("initial", f"initial/{robot}", (robot,), Verdict.INCONCLUSIVE,
                           f"the initial box is not inside {ctrl}'s certified {where}: {chosen.reason}",
                           witness=chosen.witness)
    return RunStep("initial", f"initial/{robot}", (robot,), Verdict.CERTIFIED,
                   f"{robot}'s initial box lies in {ctrl}'s certified {where}; {rule_note}", chosen.certificate)


def _holds_at(h, strict, point) -> bool:
    try:
        return leaf_violation([Constraint("atom", "", h, None, Fraction(0), strict)],
                              {k: (v, v) for k, v in point.items()}) is None
    except (ValueError, ArithmeticError, KeyError):
        return False


def decide_run(formation: Formation, results: dict[str, ControllerResult], prepares=(), paths=None,
               options: InclusionOptions = InclusionOptions(), progress=None) -> RunClaim:
    """Decide the whole-run claim (see the module docstring)."""
    say = progress or (lambda msg: None)
    boxes = initial_boxes(formation)
    rel = relative_boxes(formation)
    start = formation.mode(formation.initial_mode or formation.desired_mode)
    desired = formation.mode(formation.desired_mode)
    steps: list[RunStep] = []
    initial_ok: dict[str, bool] = {}
    for robot in formation.followers:
        say(f"run: initial set of {robot}")
        step = initial_step(formation, results, robot, start.controller_of(robot), rel, options)
        steps.append(step)
        initial_ok[robot] = step.verdict is Verdict.CERTIFIED

    pairs = transition_pairs(formation)
    memo: dict = {}

    quick = InclusionOptions(max_leaves=300, max_depth=options.max_depth, samples=60, seed=options.seed)

    def decide(robot, a, b, mode, budget=None):
        key = (robot, a, b, mode)
        if key not in memo:
            say(f"run: transition {robot}: {a} -> {b} ({mode})")
            memo[key] = decide_transition(formation, results, robot, a, b, mode, budget or options)
        return memo[key]

    certified = {n for n, r in results.items() if r.verdict is Verdict.CERTIFIED and r.domain is not None
                 and certifier_of(formation.controller(n)).pose_domain}
    entered = {start.controller_of(r) for r in formation.followers if initial_ok[r]} | certified
    while True:
        executed = {}
        for robot in formation.followers:
            a0 = start.controller_of(robot)
            seen, todo = {a0}, [a0]
            while todo:
                a = todo.pop()
                for r, s, t in pairs:
                    if r != robot or s != a:
                        continue
                    tr = decide(robot, s, t, "domain" if s in entered else "region")
                    if tr.vacuous:
                        continue
                    if t not in seen:
                        seen.add(t)
                        todo.append(t)
            executed[robot] = seen
        drop = set()
        for robot, seen in executed.items():
            a0 = start.controller_of(robot)
            if a0 in entered and not initial_ok[robot]:
                drop.add(a0)
            for r, s, t in pairs:
                if r == robot and s in seen and t in entered:
                    tr = decide(robot, s, t, "domain" if s in entered else "region")
                    if not tr.vacuous and tr.verdict is not Verdict.CERTIFIED:
                        drop.add(t)
        if not drop & entered:
            break
        entered -= drop

    transitions = []
    for r, s, t in pairs:
        mode = "domain" if s in entered else "region"
        # a transition out of a controller the run never executes is reported with a smaller search budget
        tr = decide(r, s, t, mode, None if s in executed.get(r, set()) else quick)
        transitions.append(tr)
        if s in executed.get(r, set()):
            steps.append(RunStep("transition", f"transition/{r}/{s}>{t}", (r,), tr.verdict, tr.reason, tr.certificate,
                                 tr.witness))

    for robot, seen in executed.items():
        for c in sorted(seen):
            res = results.get(c)
            ok = res is not None and res.verdict is Verdict.CERTIFIED and res.domain is not None
            steps.append(RunStep("controller", f"controller/{c}", (robot,), Verdict.CERTIFIED if ok else
                                 (res.verdict if res is not None and res.verdict is not Verdict.CERTIFIED
                                  else Verdict.INCONCLUSIVE),
                                 f"{c}: domain invariant, goal reached in finite time" if ok else
                                 f"{c} has no certified domain and goal", ref=f"controller/{c}/domain"))
        steps.append(_progress_step(formation, robot, seen, desired.controller_of(robot), prepares, transitions))

    say("run: separation along the run and in the goal")
    steps += _separation_steps(formation, results, executed, options)
    sep = desired_separation(formation, results, options)
    steps.append(RunStep("separation", f"separation/goal/{formation.desired_mode}", sep.robots, sep.verdict,
                         sep.reason or f"every pair apart in the goal of {formation.desired_mode}", sep.certificate,
                         sep.witness))

    verdict, reason = _verdict(steps, formation)
    chains = _chains(formation, steps)
    initial = {r: {"pose": [formation.robot(r).x, formation.robot(r).y, formation.robot(r).theta],
                   "half_widths": list(formation.robot(r).initial_set),
                   "box": [[str(lo), str(hi)] for lo, hi in boxes[r]]} for r in boxes}
    return RunClaim(verdict, initial, tuple(steps), tuple(transitions),
                    {r: sorted(s) for r, s in executed.items()}, tuple(sorted(entered & set().union(*executed.values())
                                                                              if executed else set())),
                    chains, reason)


def _progress_step(formation, robot, seen, target, prepares, transitions) -> RunStep:
    """Acyclic executed graph ending in ``target``; every other executed controller prepares a successor."""
    edges = {(t.source, t.target) for t in transitions
             if t.robot == robot and t.source in seen and t.target in seen and not t.vacuous}
    if target not in seen and len(seen) > 1:
        return RunStep("progress", f"progress/{robot}", (robot,), Verdict.INCONCLUSIVE,
                       f"the run never executes the desired controller {target}")
    out_of_target = sorted(b for a, b in edges if a == target)  # edges is a set: sorted, so the text is stable
    if out_of_target:
        return RunStep("progress", f"progress/{robot}", (robot,), Verdict.INCONCLUSIVE,
                       f"the rules can leave the desired controller {target} (to {', '.join(out_of_target)})")
    # acyclic: repeatedly remove sinks
    nodes = set(seen)
    while True:
        sinks = {n for n in nodes if not any(a == n and b in nodes for a, b in edges)}
        if not sinks:
            break
        nodes -= sinks
        if not nodes:
            break
    if nodes:
        return RunStep("progress", f"progress/{robot}", (robot,), Verdict.INCONCLUSIVE,
                       f"the executed controllers can switch in a cycle ({', '.join(sorted(nodes))})")
    certified = {(p.source, p.target) for p in prepares if p.robot == robot and p.verdict is Verdict.CERTIFIED}
    for a in seen - {target}:
        succ = [b for x, b in edges if x == a]
        if not any((a, b) in certified for b in succ):
            return RunStep("progress", f"progress/{robot}", (robot,), Verdict.INCONCLUSIVE,
                           f"{a} prepares none of its successors ({', '.join(succ) or 'none'}) with a certificate: "
                           f"it could run forever")
    chain = " -> ".join(sorted(seen - {target})) + (" -> " if len(seen) > 1 else "") + target
    return RunStep("progress", f"progress/{robot}", (robot,), Verdict.CERTIFIED,
                   f"finitely many switches ({chain}); each prepares its successor", ref=target)


def _separation_steps(formation, results, executed, options) -> list[RunStep]:
    """Every pair of robots, each in the region the run can put it in (leaders in their goals)."""
    leaders = _leaders(formation)
    steps = []
    ref = formation.reference.robot
    robots = [ref, *formation.followers]
    for i, a in enumerate(robots):
        for b in robots[i + 1:]:
            opts_a = sorted(executed.get(a, {None})) if a != ref else [None]
            opts_b = sorted(executed.get(b, {None}))
            for ca in opts_a:
                for cb in opts_b:
                    base = mode_running(formation, b, cb) if cb else formation.mode(formation.desired_mode)
                    assignment = dict(base.assignment)
                    if ca is not None:
                        assignment[a] = ca
                    in_domain = frozenset(c for r, c in ((a, ca), (b, cb)) if c is not None and r not in leaders)
                    res = decide_separation(formation, results, assignment, f"{a}:{ca or 'reference'} / {b}:{cb}",
                                            in_domain, robots=(a, b), options=options)
                    steps.append(RunStep("separation", f"separation/run/{a}:{ca or '-'}/{b}:{cb}", (a, b),
                                         res.verdict, res.reason or f"{a} and {b} apart while {b} runs {cb}"
                                         + (f" and {a} runs {ca}" if ca else ""), res.certificate, res.witness))
    return steps


def _verdict(steps, formation) -> tuple[Verdict, str]:
    bad = [s for s in steps if s.verdict is not Verdict.CERTIFIED]
    if not bad:
        return Verdict.CERTIFIED, "every step is certified"
    goal_sep = next((s for s in steps if s.id.startswith("separation/goal/")), None)
    if goal_sep is not None and goal_sep.verdict is Verdict.REFUTED:
        return Verdict.REFUTED, f"the desired formation itself violates the separation: {goal_sep.detail}"
    return Verdict.INCONCLUSIVE, "; ".join(f"{s.id}: {s.verdict.name}" for s in bad[:6]) + (
        f" (+{len(bad) - 6} more)" if len(bad) > 6 else "")


def _chains(formation, steps) -> dict:
    """Per follower: the verdict of the steps that involve it or any robot it follows (transitively)."""
    ups: dict[str, set[str]] = {}
    for r in formation.followers:
        todo, seen = [r], {r}
        while todo:
            x = todo.pop()
            for c in formation.palette(x):
                for ld in c.leaders:
                    if ld not in seen:
                        seen.add(ld)
                        todo.append(ld)
        ups[r] = seen
    # leaders before the robots that follow them (the cascade), ties in the config's order
    cascade = toposort([r.name for r in formation.robots],
                       [(ld, c.robot) for c in formation.controllers for ld in c.leaders])
    out = {}
    for r, chain in ups.items():
        mine = [s for s in steps if set(s.robots) <= chain and (r in s.robots or s.kind != "separation")
                and set(s.robots) & chain]
        ok = all(s.verdict is Verdict.CERTIFIED for s in mine)
        out[r] = {"verdict": "CERTIFIED" if ok else "NOT CERTIFIED", "robots": [x for x in cascade if x in chain],
                  "steps": len(mine), "failing": [s.id for s in mine if s.verdict is not Verdict.CERTIFIED][:8]}
    return out


def _step_files(s: RunStep, files: dict[str, str]) -> list[str]:
    """The certificate files a step rests on (a controller step: all of that controller's files)."""
    if s.id in files:
        return [files[s.id]]
    if s.kind == "controller":
        name = s.id.split("/", 1)[1]
        return [p for k, p in files.items() if k.startswith(f"{name}/")]
    if s.kind == "progress":  # the prepares certificates of the executed controllers, the desired goal's
        robot = s.id.split("/", 1)[1]
        return [p for k, p in files.items() if k.startswith(f"prepares/{robot}/") or k.startswith(f"{s.ref}/")]
    return []


def run_to_json(run: RunClaim, files: dict[str, str] | None = None) -> dict:
    files = files or {}
    steps = [{"kind": s.kind, "id": s.id, "robots": list(s.robots), "verdict": s.verdict.name, "detail": s.detail,
              "certificate": files.get(s.id), "files": _step_files(s, files), "witness": s.witness}
             for s in run.steps]
    return {
        "verdict": run.verdict.name, "loop": LOOP, "reason": run.reason, "assumptions": list(ASSUMPTIONS),
        "initial_set": run.initial_set, "executed": run.executed, "entered_in_domain": list(run.entered_in_domain),
        "chains": {r: {**c, "files": sorted({p for st in steps if r in st["robots"] for p in st["files"]})}
                   for r, c in run.chains.items()},
        "files": sorted({p for st in steps for p in st["files"]}),
        "steps": steps,
    }


def transitions_to_json(run: RunClaim, files: dict[str, str] | None = None) -> list[dict]:
    files = files or {}
    return [transition_to_json(t, files.get(f"transition/{t.robot}/{t.source}>{t.target}")) for t in run.transitions]

