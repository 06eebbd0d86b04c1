"""Switching rules derived from the certificates (sequential composition of funnels).

For each robot with rules, with ``D`` its controller in the desired mode and ``C_1, C_2, ...`` its certified
leader-following controllers that have a certified prepares path to ``D`` (closest first), the rules are

1. ``D`` where the ranges to ``D``'s leaders are inside ``D``'s certified domain (its *range box*);
2. ``C_i`` inside ``C_i``'s range box and outside the boxes before it (this box is rounded outwards: it
   contains every range ``C_i``'s domain allows);
3. the config's own (range) rules outside every box, except that a rule handing over to ``D`` outside
   ``D``'s box hands over to ``C_1`` instead (``D`` is only ever entered inside its domain).

A range box is the part of a certified domain the guards can see (the ranges to the controller's
leaders), with its bounds rounded inwards to ``DIGITS`` decimals, so every hand-over to ``D`` or ``C_i``
happens inside the target's certified separations. What the guards cannot see (bearings, headings, the SSC
side) must come from where the source runs: that is decided per transition by :mod:`verify.transitions`
and for the whole run by :mod:`verify.run_claim`, never assumed here. The result is a partition when the
config's rules are one (the command re-checks it with ``check-guards``).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from hybrid.formation import Formation
from proofs.verdict import Verdict
from verify.exact_rounding import on_grid
from verify.formation.kinds import certifier_of

__all__ = ["SynthesizedRule", "SupervisorSynthesis", "synthesize_rules", "range_box_text", "DIGITS"]

#: decimals of the range-box bounds written into the guards (rounded inwards)
DIGITS = 6


@dataclass(frozen=True)
class SynthesizedRule:
    robot: str
    when: str
    use: str
    why: str


@dataclass(frozen=True)
class SupervisorSynthesis:
    rules: tuple[SynthesizedRule, ...]
    boxes: dict  # robot -> [(controller, guard text)] in priority order
    notes: tuple[str, ...]


def _name(formation: Formation, leader: str, robot: str) -> str:
    a, b = formation.robot(leader), formation.robot(robot)
    return f"l{a.index}{b.index}" if len(formation.robots) <= 9 else f"l_{a.name}_{b.name}"


def _dec(q: Fraction) -> str:
    text = f"{float(q):.{DIGITS}f}"
    assert Fraction(text) == q  # noqa: S101 - q is a multiple of 10^-DIGITS by construction
    return text


def range_box_text(formation: Formation, ctrl, e_l: float, inward: bool = True) -> str:
    """The guard ``l >= l_d - e and l <= l_d + e`` for each leader.

    ``inward``: bounds rounded into the domain's ranges (a hand-over into the controller happens inside its
    certified separations); else rounded outwards by at least one unit of the last decimal (the box then
    contains every range the domain allows, so no other rule fires while the controller runs in it).
    """
    grid = 10**DIGITS
    e = Fraction(repr(float(e_l)))
    parts = []
    for leader, ld in certifier_of(ctrl).set_points(ctrl).items():
        ldq = Fraction(repr(float(ld)))
        if inward:
            lo = on_grid(ldq - e, grid, up=True)
            hi = on_grid(ldq + e, grid, up=False)
        else:
            lo = on_grid(ldq - e, grid, up=False) - Fraction(1, grid)
            hi = on_grid(ldq + e, grid, up=True) + Fraction(1, grid)
        m = _name(formation, leader, ctrl.robot)
        parts.append(f"{m} >= {_dec(lo)} and {m} <= {_dec(hi)}")
    return " and ".join(parts)


def synthesize_rules(formation: Formation, controllers: dict, paths: dict) -> SupervisorSynthesis:
    """Rules from the certified domains (``controllers``: name -> ControllerResult; ``paths``: the backchain)."""
    desired = formation.mode(formation.desired_mode)
    rules: list[SynthesizedRule] = []
    boxes: dict = {}
    notes: list[str] = []
    for robot in dict.fromkeys(r.robot for r in formation.rules):
        target = desired.controller_of(robot)
        res = controllers.get(target)
        own = [r for r in formation.rules if r.robot == robot]
        if res is None or res.verdict is not Verdict.CERTIFIED or res.domain is None or \
                not certifier_of(formation.controller(target)).pose_domain:
            notes.append(f"{robot}: {target} has no certified domain; its rules are kept as they are")
            rules += [SynthesizedRule(robot, r.text, r.controller, "kept: no certified domain to hand over into")
                      for r in own]
            continue
        chain = []
        for ctrl in formation.palette(robot):
            if ctrl.name == target or not certifier_of(ctrl).pose_domain:
                continue
            r = controllers.get(ctrl.name)
            path = paths.get(robot, {}).get(ctrl.name)
            if r is None or r.verdict is not Verdict.CERTIFIED or r.domain is None or not path:
                notes.append(f"{robot}: {ctrl.name} has no certified domain or no certified prepares path to "
                             f"{target}: no box of its own")
                continue
            chain.append((len(path), ctrl.name))
        chain = [c for _, c in sorted(chain, key=lambda x: x[0])]
        order = [target, *chain]
        # the desired controller's box inside its domain (it is entered there and the box is invariant: its
        # outputs decay); the others' boxes around their domains (no other rule fires while they run there)
        texts = {c: range_box_text(formation, formation.controller(c), controllers[c].domain.e_l, inward=c == target)
                 for c in order}
        boxes[robot] = [(c, texts[c]) for c in order]
        for i, c in enumerate(order):
            before = " and ".join(f"not ({texts[p]})" for p in order[:i])
            when = texts[c] + (f" and {before}" if before else "")
            why = ("inside the certified domain's ranges of the desired controller" if i == 0 else
                   f"inside {c}'s certified ranges, outside the boxes of {', '.join(order[:i])}")
            rules.append(SynthesizedRule(robot, when, c, why))
        outside = " and ".join(f"not ({texts[c]})" for c in order)
        leaders_d = set(formation.controller(target).leaders)
        fallback = next((c for c in chain if set(formation.controller(c).leaders) <= leaders_d), None)
        for r in own:
            use = r.controller
            why = "the config's rule, outside every certified box"
            if use == target:
                if fallback is None:
                    notes.append(f"{robot}: the rule '{r.text}' hands over to {target} outside its domain and no "
                                 f"certified controller can take its place: dropped (check-guards reports the gap)")
                    continue
                use = fallback
                why = f"the config's rule for {target}, outside {target}'s certified box: {fallback} instead"
            rules.append(SynthesizedRule(robot, f"({r.text}) and {outside}", use, why))
    return SupervisorSynthesis(tuple(rules), boxes, tuple(notes))
