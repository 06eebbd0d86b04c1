"""What verify asks of a controller kind: :class:`KindCertifier`, one instance per kind.

The model facet of a kind (its dataclass, leaders, law) lives in :mod:`hybrid`; this is its certification
facet. Each kind's module (:mod:`verify.formation.kinds.sbc`, ...) subclasses :class:`KindCertifier` and
its package registers the instance in :data:`verify.formation.kinds.CERTIFIERS`, keyed by ``ctrl.kind``.
Nothing in ``verify`` outside the kind modules asks which kind a controller is: it asks the certifier.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from hybrid.formation import Formation

from ..geometry import GoalSpec, PoseBox
from ..internal import Envelope
from ..kit import ControllerResult, DomainOptions, Region

__all__ = ["KindCertifier", "CertifyContext", "UnknownKindError", "LeaderFollowingLaw", "BearingSetPoint"]


class UnknownKindError(LookupError):
    """A controller kind with no registered certifier (a programming error, never a silent skip)."""


@dataclass(frozen=True)
class CertifyContext:
    """What a kind's pipeline may read while the cascade is certified, leaders first.

    Attributes
    ----------
    formation : Formation
        The config.
    envelopes : Mapping[str, Envelope]
        Robot -> its certified goal envelope so far (the reference robot's: the theorems' bounds). A live
        view: :func:`verify.formation.domains.certify_controllers` adds a robot once its palette is done.
    results : Mapping[str, ControllerResult]
        Controller name -> its result so far (live, as ``envelopes``).
    options : DomainOptions
        How large a domain to ask for and how converged a goal must be.
    leaders : frozenset of str
        Robots some controller follows: their controllers' goal envelopes are needed.
    """

    formation: Formation
    envelopes: Mapping[str, Envelope]
    results: Mapping[str, ControllerResult]
    options: DomainOptions
    leaders: frozenset[str]


@dataclass(frozen=True)
class BearingSetPoint:
    """The separation and bearing a controller holds to one leader (SBC's ``l^d``, ``psi^d``).

    At equilibrium the follower's point sits at ``C_leader + l_d u(theta_leader + psi_d)``.
    """

    leader: str
    l_d: float  # [m]
    psi_d: float  # [rad]


@dataclass(frozen=True)
class LeaderFollowingLaw:
    """The switched facet of a kind: what the Section 3.2 analysis (:mod:`verify.formation.switched`) asks of it.

    The analysis studies one follower ``k`` whose desired-mode law keeps separations to two leaders ``i, j``
    (the *shared-error* law, SSC's (7)), in every mode in which ``k`` runs a leader-following law with respect
    to those leaders, the leaders themselves placed by the bearing laws they run in the desired mode. A kind
    without this facet (``KindCertifier.switched is None``) is not a leader-following law there: its modes are
    skipped with the reason. Subclass per kind; the defaults say "not this kind's role".

    Attributes
    ----------
    shared_error : bool
        The kind is the follower's shared-error law: its controller has ``leaders`` ``(i, j)``, ``l_d``
        ``(l_ik^d, l_jk^d)`` and ``side``, and with its leaders at equilibrium each separation error decays
        as ``e' = -k e``, ``k`` = :meth:`shared_gain` (SSC's (8); the exact recast of
        :mod:`verify.formation.switched.recast` relies on it).
    """

    shared_error: bool = False

    def bearing(self, ctrl) -> BearingSetPoint | None:
        """The separation and bearing ``ctrl`` holds to one leader, or None (it holds no bearing).

        A bearing law places its robot at equilibrium (the analysis puts the leaders there), takes the bearing
        of eq. (19) when it follows leader ``i``, and is the law the V4 claim of Section 3.2 is about.
        """
        return None

    def shared_gain(self, ctrl):
        """The rate ``k`` of the separation errors under a shared-error law (only when :attr:`shared_error`)."""
        raise NotImplementedError(f"{type(self).__name__} is not a shared-error law")

    def velocity(self, B, ctrl, leaders, pose, d, psi_d=None) -> tuple:
        """The inputs ``(v, w)`` of ``ctrl``'s derived law on the arithmetic backend ``B``.

        Parameters
        ----------
        B
            The backend (:mod:`verify.formation.switched.backends`).
        ctrl
            The controller.
        leaders : tuple
            ``(pose, (v, w))`` of each of ``ctrl.leaders``, in that order (backend numbers).
        pose
            The follower's centre pose ``(x, y, theta)``.
        d
            The follower's offset (a backend number).
        psi_d : Fraction or None
            For a bearing law, the bearing to use (the configured one or eq. (19)'s); None otherwise.
        """
        raise NotImplementedError(f"{type(self).__name__}.velocity")


@dataclass(frozen=True)
class KindCertifier:
    """The certification facet of one controller kind (subclass per kind; defaults: "not this kind's business").

    Attributes
    ----------
    kind : str
        The kind's name, ``ctrl.kind`` (the registry key).
    pose_domain : bool
        The certified domain is a set of the follower's poses relative to its leaders, stated by
        :meth:`domain_constraints`: prepares relations, transitions and the run claim can land in it, and a
        certified domain must contain its own goal.
    sided : bool
        The domain holds poses on one side only (its mirror image has the same ranges but is not in it).
    reaches : bool
        The kind certifies *reaching* its leaders (a reach time), not a leader-following domain; its goal's
        ``e_l`` is a range, not a separation error.
    cascade : bool
        Its certificates assume its leaders sit in their certified goal sets.
    paper_constant : str or None
        The theorems' constant (``"c1"``, ``"c2"``) bounding its domain's orientation, when the paper states a
        theorem for the kind (:func:`verify.bounds.controller_bounds` makes a row of it).
    theorem_condition : str
        What that row's certificate assumes, in words.
    sampled_loop : bool
        :mod:`verify.formation.sampled` builds certificates for the kind's zero-order-hold camera loop.
    switched : LeaderFollowingLaw or None
        The kind's role in the switched analysis of Section 3.2 (optional: None, the default, is "not a
        leader-following law" there, and the analysis skips or refuses it with the reason).
    """

    kind: str
    pose_domain: bool = False
    sided: bool = False
    reaches: bool = False
    cascade: bool = False
    paper_constant: str | None = None
    theorem_condition: str = ""
    sampled_loop: bool = False
    switched: LeaderFollowingLaw | None = None

    def certify(self, ctx: CertifyContext, ctrl) -> ControllerResult:
        """Domain, goal (and goal envelope) of ``ctrl``, its leaders' envelopes all in ``ctx.envelopes``."""
        raise NotImplementedError(f"{type(self).__name__}.certify")

    def describe(self, ctrl) -> str:
        """One line for ``verify model``: the kind, who follows whom, its parameters."""
        raise NotImplementedError(f"{type(self).__name__}.describe")

    def set_points(self, ctrl) -> dict[str, float]:
        """Leader -> the desired range ``l^d`` to it (the ranges the rules measure), for range-keeping kinds."""
        return {}

    def goal_model(self, formation: Formation, ctrl, env: Envelope, options: DomainOptions):
        """The goal's internal model with the leader's inputs in ``env`` (a theorem's direct bound), or None."""
        return None

    @property
    def has_goal_model(self) -> bool:
        """The kind builds its goal model from a leader envelope alone (:meth:`goal_model`)."""
        return type(self).goal_model is not KindCertifier.goal_model

    def pose_box(self, boxes: Mapping[str, PoseBox], ctrl, d: float, goal: GoalSpec) -> PoseBox | None:
        """Interval enclosure of the follower's pose with its leaders in ``boxes`` and itself in ``goal``."""
        return None

    def symbolic_pose(self, poses, ctrl, region: Region, robot: str, e) -> tuple | None:
        """``(px, py, theta)`` of the follower's point as expressions of ``poses``' variables, or None.

        ``poses`` is a :class:`verify.formation.prepares.SymbolicPoses`: the kind creates the variables of
        ``region`` (its goal or domain) with ``poses.var`` and places its leaders with ``poses.pose``; ``e``
        is the orientation error's variable, already created.
        """
        return None

    def domain_constraints(self, poses, ctrl, robot: str, region: Region) -> list | None:
        """``(name, text, expr, lower, upper, strict)`` saying ``robot`` is in ``region``, or None (not stated)."""
        return None
