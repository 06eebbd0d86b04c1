"""The problem: one follower's switched system, exact data from the config.

The follower ``k`` runs a shared-error law (an SSC :math:`S_{ik}S_{jk}C`) in the desired mode;
:func:`follower_problem` builds :class:`FollowerProblem` (optionally with the SBC bearing from eq. (19),
:func:`eq19_bearing`), and :func:`leader_following_modes` lists the modes in which ``k`` follows the SSC's
leaders. What a controller is in this analysis -- the shared-error law, a bearing law, a leader-following
law at all -- its kind's certifier says (:attr:`verify.formation.kinds.KindCertifier.switched`, read through
:func:`law_of` and :func:`bearing_of`); no kind is named here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from hybrid.formation import Controller, Formation

from ..exact import to_fraction
from ..kinds import BearingSetPoint, LeaderFollowingLaw, certifier_of

__all__ = ["FollowerProblem", "follower_problem", "eq19_bearing", "leader_following_modes", "law_of", "bearing_of",
           "leader_set_point"]


def law_of(ctrl) -> LeaderFollowingLaw | None:
    """The switched facet of ``ctrl``'s kind; None: not a leader-following law in this analysis."""
    return certifier_of(ctrl).switched


def bearing_of(ctrl) -> BearingSetPoint | None:
    """The separation and bearing ``ctrl`` holds to one leader (an SBC's), or None."""
    law = law_of(ctrl)
    return None if law is None else law.bearing(ctrl)


def _shared_error(ctrl) -> bool:
    law = law_of(ctrl)
    return law is not None and law.shared_error


def leader_set_point(formation: Formation, robot: str) -> BearingSetPoint:
    """The bearing set point that places leader ``robot`` at equilibrium (its law in the desired mode).

    Raises
    ------
    NotImplementedError
        The leader runs no bearing law in the desired mode.
    """
    ctrl = formation.controller(formation.mode(formation.desired_mode).controller_of(robot))
    point = bearing_of(ctrl)
    if point is None:
        raise NotImplementedError(f"leader {robot} must follow by SBC in the desired mode (got {ctrl.kind})")
    return point


@dataclass(frozen=True)
class FollowerProblem:
    """Exact data of one follower's switched system (rationals from the config's decimals)."""

    formation: Formation
    follower: str
    leaders: tuple[str, str]
    ssc: Controller  # the follower's shared-error law in the desired mode (an SSC)
    psi_override: tuple[tuple[str, Fraction], ...] = ()  # controller name -> psi_d (e.g. from (19))

    def d(self, robot: str) -> Fraction:
        return to_fraction(self.formation.robot(robot).d)

    def psi_d(self, ctrl) -> Fraction:
        """The bearing of the bearing law ``ctrl``: the override (eq. (19)) or the configured one."""
        return dict(self.psi_override).get(ctrl.name, to_fraction(bearing_of(ctrl).psi_d))


def follower_problem(formation: Formation, follower: str | None,
                     use_eq19: bool) -> tuple[FollowerProblem, float | None]:
    """The problem of ``follower`` (default: the first robot running an SSC in the desired mode) and (19)'s
    bearing (None when it does not apply); with ``use_eq19`` the SBCs w.r.t. leader ``i`` use that bearing."""
    desired = formation.mode(formation.desired_mode)
    candidates = []
    for robot, cname in desired.assignment:
        if _shared_error(formation.controller(cname)):
            candidates.append(robot)
    if follower is None:
        if not candidates:
            raise ValueError(f"no robot runs an SSC in the desired mode {desired.name}")
        follower = candidates[0]
    ctrl = formation.controller(desired.controller_of(follower))
    if not _shared_error(ctrl):
        raise ValueError(f"{follower} does not run an SSC in the desired mode")
    prob = FollowerProblem(formation, follower, ctrl.leaders, ctrl)
    psi19 = eq19_bearing(prob)
    if use_eq19 and psi19 is not None:
        overrides = []
        for c in formation.palette(follower):
            point = bearing_of(c)
            if point is not None and point.leader == ctrl.leaders[0]:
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
    point = bearing_of(cj)
    if point is None or point.leader != i:
        return None
    lij, lik, ljk = point.l_d, prob.ssc.l_d[0], prob.ssc.l_d[1]
    arg = (lij**2 + lik**2 - ljk**2) / (2 * lij * lik)
    if not -1 <= arg <= 1:
        return None
    return math.acos(arg) + point.psi_d


def leader_following_modes(prob: FollowerProblem) -> tuple[list[str], list[tuple[str, str]]]:
    """Modes in which the follower follows the SSC's leaders (by SBC or SSC), and the others with the reason.

    A mode is used when every leader (but the reference robot) runs a bearing law and the follower runs a
    leader-following law (its kind has the switched facet) whose leaders are among the SSC's.
    """
    f = prob.formation
    use, skip = [], []
    for m in f.modes:
        ctrl = f.controller(m.controller_of(prob.follower))
        leaders_ok = all(bearing_of(f.controller(m.controller_of(r))) is not None
                         for r in prob.leaders if r != f.reference.robot)
        if not leaders_ok:
            skip.append((m.name, "a leader does not run an SBC"))
        elif law_of(ctrl) is not None and set(ctrl.leaders) <= set(prob.leaders):
            use.append(m.name)
        else:
            skip.append((m.name, f"{prob.follower} runs {ctrl.kind} ({ctrl.name}): not following the SSC's leaders"))
    return use, skip
