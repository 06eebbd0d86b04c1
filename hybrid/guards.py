"""Guard vocabulary and evaluation.

A guard is text in the safe grammar of :mod:`hybrid.expr` over these names:

* ``l13`` (robots by 1-based config index, when there are at most 9 robots) or ``l_R1_R3``
  (robots by name): the separation from the first robot's centre to the second robot's
  controlled point, i.e. the range the second robot's camera measures to the first;
* ``delta3`` / ``delta_R3``: the distance from the robot's controlled point to the nearest obstacle;
* ``r1``, ``r2``: the sensor radii; any name in the config's ``constants``.

Guards are parsed once into sympy Booleans and compiled into numpy predicates for the simulator.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import sympy as sp

__all__ = ["Measurement", "measurements", "guard_variables", "guard_symbols", "compile_guard"]


@dataclass(frozen=True)
class Measurement:
    """What a guard variable measures: ``kind`` ``"l"`` (robots = (leader, follower)) or ``"delta"``."""

    name: str  # canonical name, e.g. ``l_R1_R3``
    kind: str
    robots: tuple[str, ...]

    @property
    def symbol(self) -> sp.Symbol:
        return sp.Symbol(self.name, real=True, nonnegative=True)


def measurements(robots: Iterable) -> dict[str, Measurement]:
    """Every measurement a guard may use, keyed by each of its spellings (``l13`` and ``l_R1_R3``)."""
    robots = list(robots)
    out: dict[str, Measurement] = {}
    short = len(robots) <= 9
    for a in robots:
        for b in robots:
            if a.name == b.name:
                continue
            m = Measurement(f"l_{a.name}_{b.name}", "l", (a.name, b.name))
            out[m.name] = m
            if short:
                out[f"l{a.index}{b.index}"] = m
        m = Measurement(f"delta_{a.name}", "delta", (a.name,))
        out[m.name] = m
        if short:
            out[f"delta{a.index}"] = m
    return out


def guard_variables(robots: Iterable) -> dict[str, sp.Symbol]:
    """Guard spelling -> sympy symbol (nonnegative real, named canonically)."""
    return {k: m.symbol for k, m in measurements(robots).items()}


def guard_symbols(robots: Iterable, constants: Iterable[str]) -> dict[str, sp.Symbol]:
    """Every name a guard may use: measurements plus named constants (positive reals)."""
    names: dict[str, sp.Symbol] = dict(guard_variables(robots))
    for c in constants:
        names[c] = sp.Symbol(c, real=True)
    return names


def compile_guard(guard: sp.Basic, constants: Mapping[str, float]):
    """Compile a parsed guard into ``f(values: dict[str, ndarray]) -> bool ndarray``.

    ``values`` maps canonical measurement names (``l_R1_R3``, ``delta_R3``) to arrays.
    """
    subs = {s: sp.Float(constants[str(s)]) for s in guard.free_symbols if str(s) in constants}
    expr = guard.subs(subs)
    variables = sorted((s for s in expr.free_symbols), key=str)
    if expr is sp.true or expr is sp.false:
        const = bool(expr)
        return lambda values: np.full(np.shape(next(iter(values.values()), 0.0)), const)
    fn = sp.lambdify(variables, expr, modules=[{"And": np.logical_and, "Or": np.logical_or,
                                                "Not": np.logical_not}, "numpy"])
    names = [str(v) for v in variables]

    def predicate(values: Mapping[str, np.ndarray]) -> np.ndarray:
        return np.asarray(fn(*(values[n] for n in names)), dtype=bool)

    predicate.variables = tuple(names)
    return predicate
