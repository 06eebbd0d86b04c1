"""The hybrid supervisor: per-robot decision modules, mode naming, switch and chattering logs.

Each follower's rules ``formation.rules_of(robot)`` are compiled once with
:func:`hybrid.guards.compile_guard` and evaluated every sample on *measured* values (camera ranges,
obstacle distances). The first rule whose guard holds selects the controller; when none holds the
robot keeps its controller. Robots without rules keep the controller of the initial mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid.formation import Formation
from hybrid.guards import compile_guard

__all__ = ["SupervisorOptions", "SwitchEvent", "ChatterEvent", "SingularityEvent", "Supervisor"]


@dataclass(frozen=True)
class SupervisorOptions:
    """Thresholds of the supervisor's reports.

    Parameters
    ----------
    chatter_switches : int
        Chattering is more than this many switches of one robot ...
    chatter_window : float
        ... within this many seconds.
    singular_threshold : float
        ``|sin(gamma_jk - gamma_ik)|`` (SSC) or ``|cos(gamma_0j - gamma_ij)|`` (SDoC) below this is
        reported as a singularity.
    min_separation : float
        A separation ``l`` below this [m] (SBC/SDoC bearing undefined) is reported as a singularity.
    damp_below, damping : float
        SSC/SDoC solve their 2x2 system by damped least squares with ``mu = damping (1 -
        |det|/damp_below)^2`` when ``|det| < damp_below`` (exact printed law above it).
    lost_after : int
        A missed detection keeps the last measured range for this many samples, then the target
        counts as unseen (range = inf), since a robot cannot tell a dropout from leaving ``r2``.
    max_events : int
        At most this many events of each kind are kept (their total count is always kept).
    """

    chatter_switches: int = 6
    chatter_window: float = 2.0
    singular_threshold: float = 0.05
    min_separation: float = 0.02
    damp_below: float = 0.2
    damping: float = 0.05
    lost_after: int = 5
    max_events: int = 10_000


@dataclass(frozen=True)
class SwitchEvent:
    time: float
    copy: int
    robot: str
    from_controller: str
    to_controller: str
    mode: str  # the formation mode after the switch


@dataclass(frozen=True)
class ChatterEvent:
    time: float
    copy: int
    robot: str
    switches: int  # switches counted in the window ending at ``time``
    window: float


@dataclass(frozen=True)
class SingularityEvent:
    time: float
    copy: int
    robot: str
    controller: str
    kind: str  # "sin(gamma_jk-gamma_ik)", "cos(gamma_0j-gamma_ij)" or "l"
    value: float


class Supervisor:
    """Compiled decision modules of every follower of ``formation`` (vectorised over copies)."""

    def __init__(self, formation: Formation, fixed: dict[str, str] | None = None):
        fixed = dict(fixed or {})
        self.formation = formation
        self.followers = formation.followers
        self.palettes = tuple(tuple(c.name for c in formation.palette(r)) for r in self.followers)
        start_mode = formation.mode(formation.initial_mode or formation.desired_mode)
        self.initial = np.array([pal.index(fixed.get(r, start_mode.controller_of(r)))
                                 for r, pal in zip(self.followers, self.palettes, strict=True)], dtype=np.int64)
        constants = formation.constant_values()
        self.rules: list[list[tuple[object, int]]] = []
        for r, pal in zip(self.followers, self.palettes, strict=True):
            if r in fixed:
                self.rules.append([])
                continue
            self.rules.append([(compile_guard(rule.guard, constants), pal.index(rule.controller))
                               for rule in formation.rules_of(r)])
        self.variables = sorted({v for rules in self.rules for pred, _ in rules
                                 for v in getattr(pred, "variables", ())})
        # mode naming: mixed-radix code of the controller indices -> name
        self.sizes = np.array([len(p) for p in self.palettes], dtype=np.int64)
        self.radix = np.concatenate([[1], np.cumprod(self.sizes[:-1])]).astype(np.int64) if len(self.sizes) else \
            np.zeros(0, dtype=np.int64)
        total = int(np.prod(self.sizes)) if len(self.sizes) else 1
        names = []
        for code in range(total):
            idx = [(code // int(self.radix[f])) % int(self.sizes[f]) for f in range(len(self.followers))]
            names.append(self._name_of(idx))
        self.mode_names = tuple(names)

    def _name_of(self, idx) -> str:
        assignment = tuple((r, self.palettes[f][i]) for f, (r, i) in enumerate(zip(self.followers, idx, strict=True)))
        for m in self.formation.modes:
            if m.assignment == assignment:
                return m.name
        return "+".join(f"{r}:{c}" for r, c in assignment)

    def mode_code(self, active: np.ndarray) -> np.ndarray:
        """Index into :attr:`mode_names` of each copy's assignment; ``active`` is (N, F)."""
        return active @ self.radix if len(self.radix) else np.zeros(active.shape[0], dtype=np.int64)

    def select(self, values: dict[str, np.ndarray], active: np.ndarray) -> np.ndarray:
        """New (N, F) controller indices: the first rule that holds, else the current controller."""
        new = active.copy()
        for f, rules in enumerate(self.rules):
            if not rules:
                continue
            decided = np.zeros(active.shape[0], dtype=bool)
            col = new[:, f]
            for pred, idx in rules:
                hit = pred(values) & ~decided
                col[hit] = idx
                decided |= hit
            new[:, f] = col
        return new
