"""The problem: one follower's switched system, exact data from the config.

The follower ``k`` runs an SSC :math:`S_{ik}S_{jk}C` in the desired mode; :func:`follower_problem` builds
:class:`FollowerProblem` (optionally with the SBC bearing from eq. (19), :func:`eq19_bearing`), and
:func:`leader_following_modes` lists the modes in which ``k`` follows the SSC's leaders.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from hybrid.formation import SBC, SSC, Formation

from ..exact import to_fraction

__all__ = ["FollowerProblem", "follower_problem", "eq19_bearing", "leader_following_modes"]


@dataclass(frozen=True)
class FollowerProblem:
    """Exact data of one follower's switched system (rationals from the config's decimals)."""

    formation: Formation
    follower: str
    leaders: tuple[str, str]
    ssc: SSC
    psi_override: tuple[tuple[str, Fraction], ...] = ()  # controller name -> psi_d (e.g. from (19))

    def d(self, robot: str) -> Fraction:
        return to_fraction(self.formation.robot(robot).d)

    def psi_d(self, ctrl: SBC) -> Fraction:
        return dict(self.psi_override).get(ctrl.name, to_fraction(ctrl.psi_d))


def follower_problem(formation: Formation, follower: str | None,
                     use_eq19: bool) -> tuple[FollowerProblem, float | None]:
    """The problem of ``follower`` (default: the first robot running an SSC in the desired mode) and (19)'s
    bearing (None when it does not apply); with ``use_eq19`` the SBCs w.r.t. leader ``i`` use that bearing."""
    desired = formation.mode(formation.desired_mode)
    candidates = []
    for robot, cname in desired.assignment:
        if isinstance(formation.controller(cname), SSC):
            candidates.append(robot)
    if follower is None:
        if not candidates:
            raise ValueError(f"no robot runs an SSC in the desired mode {desired.name}")
        follower = candidates[0]
    ctrl = formation.controller(desired.controller_of(follower))
    if not isinstance(ctrl, SSC):
        raise ValueError(f"{follower} does not run an SSC in the desired mode")
    prob = FollowerProblem(formation, follower, ctrl.leaders, ctrl)
    psi19 = eq19_bearing(prob)
    if use_eq19 and psi19 is not None:
        overrides = []
        for c in formation.palette(follower):
            if isinstance(c, SBC) and c.leader == ctrl.leaders[0]:
                overrides.append((c.name, Fraction(psi19)))
        prob = FollowerProblem(formation, follower, ctrl.leaders, ctrl, tuple(overrides))
    return prob, psi19


def eq19_bearing(prob: FollowerProblem) -> float | None:
    """(19): psi_ik^d = acos((l_ij^d^2 + l_ik^d^2 - l_jk^d^2)/(2 l_ij^d l_ik^d)) + psi_ij^d."""
    f = prob.formation
    i, j = prob.leaders
    try:
        cj = f.controller(f.mode(f.desired_mode).controller_of(j))
    except KeyError:
        return None
    if not isinstance(cj, SBC) or cj.leader != i:
        return None
    lij, lik, ljk = cj.l_d, prob.ssc.l_d[0], prob.ssc.l_d[1]
    arg = (lij**2 + lik**2 - ljk**2) / (2 * lij * lik)
    if not -1 <= arg <= 1:
        return None
    return math.acos(arg) + cj.psi_d


def leader_following_modes(prob: FollowerProblem) -> tuple[list[str], list[tuple[str, str]]]:
    """Modes in which the follower follows the SSC's leaders (by SBC or SSC), and the others with the reason."""
    f = prob.formation
    use, skip = [], []
    for m in f.modes:
        ctrl = f.controller(m.controller_of(prob.follower))
        leaders_ok = all(isinstance(f.controller(m.controller_of(r)), SBC)
                         for r in prob.leaders if r != f.reference.robot)
        if not leaders_ok:
            skip.append((m.name, "a leader does not run an SBC"))
        elif isinstance(ctrl, SBC) and ctrl.leader in prob.leaders or isinstance(ctrl, SSC) and \
                set(ctrl.leaders) == set(prob.leaders):
            use.append(m.name)
        else:
            skip.append((m.name, f"{prob.follower} runs {ctrl.kind} ({ctrl.name}): not following the SSC's leaders"))
    return use, skip
