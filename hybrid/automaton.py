"""The hybrid automaton of a formation: discrete modes, guards, transitions.

Each robot with switching rules carries a decision module (Section 3.1): a list of
``guard -> controller``. A mode is an assignment of one controller to every follower; the automaton
moves from mode ``q`` to mode ``q'`` when one robot's decision module selects a different controller
and the resulting assignment is a declared mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .formation import Formation, Mode, Rule

__all__ = ["Transition", "HybridAutomaton"]


@dataclass(frozen=True)
class Transition:
    source: str
    target: str
    robot: str
    guard: sp.Basic
    text: str


@dataclass(frozen=True)
class HybridAutomaton:
    modes: tuple[Mode, ...]
    rules: tuple[Rule, ...]
    transitions: tuple[Transition, ...]
    desired_mode: str
    initial_mode: str
    undeclared: tuple[tuple[str, str, str], ...]  # (mode, robot, controller) combinations with no mode

    @classmethod
    def from_formation(cls, formation: Formation) -> HybridAutomaton:
        by_assignment = {m.assignment: m.name for m in formation.modes}
        transitions, undeclared = [], []
        for mode in formation.modes:
            for rule in formation.rules:
                if mode.controller_of(rule.robot) == rule.controller:
                    continue
                new = tuple((r, rule.controller if r == rule.robot else c) for r, c in mode.assignment)
                target = by_assignment.get(new)
                if target is None:
                    undeclared.append((mode.name, rule.robot, rule.controller))
                    continue
                transitions.append(Transition(mode.name, target, rule.robot, rule.guard, rule.text))
        return cls(
            modes=formation.modes,
            rules=formation.rules,
            transitions=tuple(transitions),
            desired_mode=formation.desired_mode,
            initial_mode=formation.initial_mode or formation.desired_mode,
            undeclared=tuple(undeclared),
        )

    @property
    def switching_robots(self) -> tuple[str, ...]:
        seen: list[str] = []
        for r in self.rules:
            if r.robot not in seen:
                seen.append(r.robot)
        return tuple(seen)

    def rules_of(self, robot: str) -> tuple[Rule, ...]:
        return tuple(r for r in self.rules if r.robot == robot)

    def successors(self, mode: str) -> tuple[str, ...]:
        return tuple(dict.fromkeys(t.target for t in self.transitions if t.source == mode))

    def reachable_from(self, mode: str) -> set[str]:
        seen, todo = {mode}, [mode]
        while todo:
            for nxt in self.successors(todo.pop()):
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen
