"""One follower's closed loop in a mode (the unit :mod:`hybrid.derivation` cascades), and exact numbers.

A controller kind (:mod:`hybrid.kinds`) derives its follower's :class:`FollowerClosedLoop` from the
kinematics' control law; :mod:`hybrid.derivation` substitutes the leaders' cascaded inputs. This module
imports no formation model, so the kinds and the derivation can both build on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .kinematics import real

__all__ = ["FollowerClosedLoop", "exact_angle", "exact_number", "robot_inputs"]


def exact_angle(value: float) -> sp.Expr:
    """A config angle (radians, float) as an exact multiple of pi when it is a whole 1/3600 degree."""
    ratio = sp.Rational(value / float(sp.pi)).limit_denominator(648000)
    if abs(float(ratio * sp.pi) - value) < 1e-12:
        return ratio * sp.pi
    return sp.nsimplify(value, rational=True)


def exact_number(value: float) -> sp.Expr:
    """A config float as the exact rational it was written as (``0.1`` -> ``1/10``)."""
    return sp.nsimplify(value, rational=True)


def robot_inputs(robot: str) -> tuple[sp.Symbol, sp.Symbol]:
    """The input symbols ``(v_<robot>, omega_<robot>)`` of a robot."""
    return real(f"v_{robot}"), real(f"omega_{robot}")


@dataclass(frozen=True)
class FollowerClosedLoop:
    """One follower's closed loop in a mode, in terms of its leaders' inputs (symbols).

    Attributes
    ----------
    states, rates
        The follower's error states (outputs first, then ``e_theta``, then auxiliary bearings) and
        their derived rates; ``rates`` use the leader-input symbols ``leader_inputs``.
    v, w
        The follower's control law in these states and the leader inputs.
    leader_inputs
        ``((v_i, omega_i), ...)`` symbols of each leader, in the controller's leader order.
    eta
        The perturbation of (14) for this follower: ``rate(e_theta) + (v_i/d) sin(e_theta)``.
    params
        Exogenous parameters (``gamma0_Rj`` for SDoC), empty otherwise.
    supported
        False for a controller without a closed loop (AutonNavig; ``v, w`` are free inputs).
    """

    robot: str
    controller: str
    kind: str
    leaders: tuple[str, ...]
    outputs: tuple[sp.Symbol, ...]
    internal: sp.Symbol | None
    auxiliary: tuple[sp.Symbol, ...]
    params: tuple[sp.Symbol, ...]
    rates: tuple[sp.Expr, ...]
    v: sp.Expr
    w: sp.Expr
    leader_inputs: tuple[tuple[sp.Symbol, sp.Symbol], ...]
    eta: sp.Expr | None
    gains: tuple[tuple[str, float], ...]
    d: float
    supported: bool = True

    @property
    def states(self) -> tuple[sp.Symbol, ...]:
        return (*self.outputs, *((self.internal,) if self.internal is not None else ()), *self.auxiliary)
