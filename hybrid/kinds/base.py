"""The controller kind: everything the model layer knows about one kind of controller, in one object.

A kind (SBC, SSC, SDoC, AutonNavig, ...) is a frozen :class:`ControllerKind` registered in :data:`KINDS`
under its name, the ``type`` of its config entry and the ``kind`` of its controller dataclass. The rest of
:mod:`hybrid` asks the kind of a controller (:func:`kind_of`) instead of testing its class:

* config: the pydantic model of the entry (:attr:`ControllerKind.spec`) and its construction
  (:meth:`ControllerKind.build`, cross-field checks through a :class:`BuildContext`);
* formation: the follower's goal point given its leaders' poses (:meth:`ControllerKind.desired_point`) and
  why a goal cannot exist (:meth:`ControllerKind.goal_problem`);
* derivation: the names of its error states (:meth:`ControllerKind.state_names`) and its closed loop
  (:meth:`ControllerKind.closed_loop`);
* paper claims: the printed closed loop the paper gives for it and its output error rates
  (:meth:`ControllerKind.paper_closed_loop`, :meth:`ControllerKind.paper_output_rates`).

Adding a kind is one module in :mod:`hybrid.kinds` and its registration line in ``hybrid/kinds/__init__.py``
(a test may also :func:`register` one at run time).
"""

from __future__ import annotations

import abc
import dataclasses
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, NoReturn

import sympy as sp

from ..closed_loop import FollowerClosedLoop
from ..kinematics import Unicycle

__all__ = ["ControllerKind", "BuildContext", "StateNames", "PaperClosedLoop", "PaperOutputRate", "KINDS",
           "register", "unregister", "kind_of", "of_kind"]

#: A pose ``(x, y, theta)``: centre [m] and heading [rad].
Pose = tuple[float, float, float]


@dataclass(frozen=True)
class BuildContext:
    """What a kind's :meth:`ControllerKind.build` may consult and how it reports a problem.

    Attributes
    ----------
    key : str
        The entry's key, ``controllers.<name>`` (problems are reported under it).
    d : float
        The follower's offset of its controlled point [m].
    r2 : float
        The sensing range [m]; every desired separation must be below it.
    robots, obstacles : frozenset of str
        The names the config defines.
    fail : callable
        ``fail(key, reason)`` records a problem and abandons the entry (it does not return).
    angle : callable
        ``angle(value, key)``: a config angle in radians (degrees, or text with a unit).
    """

    key: str
    d: float
    r2: float
    robots: frozenset[str]
    obstacles: frozenset[str]
    fail: Callable[[str, str], NoReturn]
    angle: Callable[[Any, str], float]

    def check_leader(self, leader: str, robot: str, key: str) -> None:
        """The leader exists and is not the follower itself."""
        if leader not in self.robots:
            self.fail(key, f"unknown leader '{leader}'")
        if leader == robot:
            self.fail(key, f"robot '{robot}' cannot follow itself")

    def check_separation(self, l_d, key: str) -> None:
        """A desired separation exceeds the offset ``d`` and lies inside the sensing range."""
        if not l_d > self.d:
            self.fail(key, f"desired separation {l_d} must exceed the offset d = {self.d}")
        if not l_d < self.r2:
            self.fail(key, f"desired separation {l_d} is outside the sensing range r2 = {self.r2}")


@dataclass(frozen=True)
class StateNames:
    """Names of a follower's error states in a mode's closed loop (see :mod:`hybrid.derivation`).

    Attributes
    ----------
    outputs : tuple of str
        The controlled outputs' errors (``e_l_R1_R2``, ``e_psi_R1_R2``, ...).
    internal : str or None
        The orientation error ``e_theta_<robot>`` (None without a closed loop).
    auxiliary : tuple of str
        Further states whose rates are derived (bearings ``psi_<leader>_<robot>``).
    params : tuple of str
        Exogenous bounded parameters (``gamma0_<robot>``).
    """

    outputs: tuple[str, ...] = ()
    internal: str | None = None
    auxiliary: tuple[str, ...] = ()
    params: tuple[str, ...] = ()

    @property
    def states(self) -> tuple[str, ...]:
        return (*self.outputs, *((self.internal,) if self.internal is not None else ()), *self.auxiliary)


@dataclass(frozen=True)
class PaperClosedLoop:
    """The closed loop the paper prints for one controller instance.

    Attributes
    ----------
    equation : str
        The printed equation's label, ``"(5)"``.
    check : str
        The key of its generic residuals in :mod:`hybrid.paper_claims` (``"eq5-exact"``).
    values : tuple
        ``((paper symbol, value), ...)``: the controller's numbers for the printed symbols.
    """

    equation: str
    check: str
    values: tuple[tuple[sp.Symbol, float], ...]


@dataclass(frozen=True)
class PaperOutputRate:
    """One output error of a controller and the gain (4) assigns to its rate.

    Attributes
    ----------
    error : str
        The error's name in the claims text (``"e_l"``).
    rate : int
        Which assigned rate of the printed (4) it has: 0 for ``s = k1 (l^d - l)``, 1 for
        ``b = k2 (psi^d - psi)`` (the order of the generic ``eq4-rates`` derivatives).
    gain, gain_name : sympy.Symbol, str
        The printed gain symbol and its config name (``k1``).
    value : float
        The controller's gain.
    derivative : str
        The derivative the claim reports (``"d(s)/d(l)"``).
    """

    error: str
    rate: int
    gain: sp.Symbol
    gain_name: str
    value: float
    derivative: str


@dataclass(frozen=True)
class ControllerKind(abc.ABC):
    """One kind of controller (frozen, registered once in :data:`KINDS` by :func:`register`).

    Class attributes
    ----------------
    name : str
        The kind's tag: ``type`` of its config entry, ``kind`` of its controller dataclass.
    controller : type
        The frozen controller dataclass (with ``name``, ``robot``, ``leaders`` and ``kind``).
    spec : type
        The pydantic model of its config entry (fields built from :mod:`hybrid.schema_fields`).
    """

    name: ClassVar[str]
    controller: ClassVar[type]
    spec: ClassVar[type]

    @abc.abstractmethod
    def build(self, name: str, spec, ctx: BuildContext):
        """The controller of a validated config entry (cross-field problems through ``ctx.fail``)."""

    @abc.abstractmethod
    def state_names(self, ctrl) -> StateNames:
        """Names of the follower's error states under ``ctrl``."""

    @abc.abstractmethod
    def closed_loop(self, ctrl, heading: Mapping[str, sp.Expr], d: sp.Expr, model: Unicycle,
                    d_float: float) -> FollowerClosedLoop | None:
        """The follower's closed loop, or None when the kind has none.

        Parameters
        ----------
        heading
            ``h_r = theta_ref - theta_r`` of every robot placed so far (every leader of ``ctrl`` is in it).
        d, d_float
            The follower's offset, exact and as configured.
        model
            The kinematic model the control law is derived on.
        """

    def desired_point(self, ctrl, leaders: Mapping[str, Pose]) -> tuple[float, float] | None:
        """The follower's controlled point at the controller's goal, given its leaders' poses.

        ``leaders`` maps each leader to its ``(x, y, theta)``. None when the goal is not defined by
        the formation (no leader, an obstacle-defined goal) or does not exist.
        """
        return None

    def goal_problem(self, ctrl, centres: Mapping[str, tuple[float, float]]) -> tuple[str, str] | None:
        """Why no goal exists for ``ctrl`` with its leaders' desired centres (headings equal).

        Returns ``(key under the controller, reason)``, or None when there is nothing to object to.
        """
        return None

    def paper_closed_loop(self, ctrl) -> PaperClosedLoop | None:
        """The closed loop the paper prints for ``ctrl`` (None: the paper gives none)."""
        return None

    def paper_output_rates(self, ctrl) -> tuple[PaperOutputRate, ...]:
        """The output errors whose rates (4) assigns, with the controller's gains."""
        return ()


#: Every registered kind by name, in registration order (the config schema's union follows it).
KINDS: dict[str, ControllerKind] = {}


def _tag_of(spec: type) -> str | None:
    field = getattr(spec, "model_fields", {}).get("type")
    args = typing.get_args(field.annotation) if field is not None else ()
    return args[0] if len(args) == 1 else None


def register(kind: ControllerKind) -> ControllerKind:
    """Add ``kind`` to :data:`KINDS` (its name, controller ``kind`` and spec ``type`` must agree).

    Raises
    ------
    TypeError
        ``kind`` is not a :class:`ControllerKind`.
    ValueError
        The name is taken, or the controller dataclass / spec model carry another tag.
    """
    if not isinstance(kind, ControllerKind):
        raise TypeError(f"not a ControllerKind: {kind!r}")
    if kind.name in KINDS:
        raise ValueError(f"controller kind {kind.name!r} is registered already")
    tags = {f.name: f.default for f in dataclasses.fields(kind.controller)}
    if tags.get("kind") != kind.name:
        raise ValueError(f"{kind.controller.__name__}.kind must default to {kind.name!r}")
    if _tag_of(kind.spec) != kind.name:
        raise ValueError(f"{kind.spec.__name__}.type must be Literal[{kind.name!r}]")
    KINDS[kind.name] = kind
    return kind


def unregister(name: str) -> None:
    """Remove a kind registered at run time (tests); unknown names are ignored."""
    KINDS.pop(name, None)


def kind_of(ctrl) -> ControllerKind:
    """The registered kind of a controller (by its ``kind`` tag).

    Raises
    ------
    TypeError
        ``ctrl`` carries no registered kind.
    """
    kind = KINDS.get(getattr(ctrl, "kind", None))
    if kind is None:
        raise TypeError(f"unknown controller {ctrl!r}")
    return kind


def of_kind(controllers: Iterable, name: str) -> tuple:
    """The controllers of kind ``name`` (a claim about one kind, e.g. Theorem 2.1 for SBC, selects them)."""
    return tuple(c for c in controllers if c.kind == name)
