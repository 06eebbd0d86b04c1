"""Fast numeric forms of the derived closed loops: numpy (lambdify with common subexpressions) and CasADi.

For the simulator and the falsifier. Everything is generated from the sympy expressions of
:mod:`hybrid.derivation`, so the numbers are exactly the derivation's (tests compare to 1e-12).

.. math::

    \\dot x = f(x, p), \\qquad p = (v_{ref}, \\omega_{ref}, \\gamma_{0,\\cdot}, \\dots)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from .derivation import V_REF, W_REF, ModeClosedLoop

__all__ = ["NumericMode", "NumericFollower", "compile_mode", "compile_follower", "to_casadi", "lambdify_vector",
           "states_from_poses"]


def lambdify_vector(args: Sequence[sp.Symbol], exprs: Sequence[sp.Expr]):
    """``f(*args) -> ndarray`` of ``exprs`` (numpy, common subexpressions shared), broadcasting args."""
    raw = sp.lambdify(list(args), list(exprs), modules="numpy", cse=True)

    def f(*values):
        out = raw(*values)
        return np.asarray(np.broadcast_arrays(*[np.asarray(o, dtype=float) for o in out]), dtype=float)

    return f


@dataclass(frozen=True)
class NumericMode:
    """Compiled vector field of one mode.

    Attributes
    ----------
    states, params
        Names, in the order of ``x`` and ``p``; ``params`` starts with ``v_ref, omega_ref``.
    f
        ``f(x, p) -> xdot``; ``x`` of shape ``(n,)`` or ``(n, N)`` (N points), ``p`` likewise.
    inputs
        ``inputs(x, p) -> ndarray (2 * robots,)``: every robot's ``(v, w)``, robots in ``robots`` order.
    casadi
        ``casadi.Function("f_<mode>", [x, p], [xdot])``.
    casadi_inputs
        ``casadi.Function("u_<mode>", [x, p], [u])`` with ``u`` as in ``inputs``.
    """

    mode: str
    states: tuple[str, ...]
    params: tuple[str, ...]
    robots: tuple[str, ...]
    f: Any
    inputs: Any
    casadi: Any
    casadi_inputs: Any


def compile_mode(loop: ModeClosedLoop, casadi: bool = True) -> NumericMode:
    """numpy and CasADi forms of ``loop.dynamics`` and the robots' closed-loop inputs."""
    states = list(loop.states)
    params = [V_REF, W_REF, *loop.params]
    exprs = list(loop.dynamics)
    inputs = [e for _, v, w in loop.inputs for e in (v, w)]
    robots = tuple(r for r, _, _ in loop.inputs)
    f_np = lambdify_vector([*states, *params], exprs)
    u_np = lambdify_vector([*states, *params], inputs)
    n = len(states)

    def f(x, p):
        x, p = np.asarray(x, dtype=float), np.asarray(p, dtype=float)
        return f_np(*x[:n], *p)

    def u(x, p):
        x, p = np.asarray(x, dtype=float), np.asarray(p, dtype=float)
        return u_np(*x[:n], *p)

    ca_f = ca_u = None
    if casadi:
        import casadi as ca

        x_sx, p_sx = ca.SX.sym("x", max(n, 1)), ca.SX.sym("p", len(params))
        table = {s: x_sx[i] for i, s in enumerate(states)} | {s: p_sx[i] for i, s in enumerate(params)}
        cache: dict = {}
        ca_f = ca.Function(f"f_{loop.mode}", [x_sx, p_sx],
                           [ca.vertcat(*[to_casadi(e, table, cache) for e in exprs]) if exprs else ca.SX(0, 1)])
        ca_u = ca.Function(f"u_{loop.mode}", [x_sx, p_sx], [ca.vertcat(*[to_casadi(e, table, cache) for e in inputs])])
    return NumericMode(loop.mode, tuple(map(str, states)), tuple(map(str, params)), robots, f, u, ca_f, ca_u)


@dataclass(frozen=True)
class NumericFollower:
    """Compiled local closed loop of one follower: ``f(x, u_leaders, p)`` and ``law(x, u_leaders, p)``.

    ``u_leaders`` is ``(v_i, omega_i[, v_j, omega_j])`` in the controller's leader order, ``p`` its
    exogenous parameters (``gamma0`` for SDoC) followed by any leader heading errors the law needs.
    """

    robot: str
    states: tuple[str, ...]
    leader_inputs: tuple[str, ...]
    params: tuple[str, ...]
    f: Any
    law: Any


def compile_follower(follower) -> NumericFollower:
    """numpy form of a :class:`~hybrid.derivation.FollowerClosedLoop` (leader inputs as arguments)."""
    states = list(follower.states)
    inputs = [s for pair in follower.leader_inputs for s in pair]
    free = set().union(*(e.free_symbols for e in (*follower.rates, follower.v, follower.w)))
    params = [*follower.params, *sorted(free - set(states) - set(inputs) - set(follower.params), key=str)]
    f_np = lambdify_vector([*states, *inputs, *params], list(follower.rates))
    law_np = lambdify_vector([*states, *inputs, *params], [follower.v, follower.w])
    n, m = len(states), len(inputs)

    def f(x, u, p=()):
        return f_np(*np.asarray(x, dtype=float)[:n], *np.asarray(u, dtype=float)[:m], *np.asarray(p, dtype=float))

    def law(x, u, p=()):
        return law_np(*np.asarray(x, dtype=float)[:n], *np.asarray(u, dtype=float)[:m], *np.asarray(p, dtype=float))

    return NumericFollower(follower.robot, tuple(map(str, states)), tuple(map(str, inputs)),
                           tuple(map(str, params)), f, law)


def to_casadi(expr: sp.Expr, table: dict, cache: dict | None = None):
    """Translate a sympy expression into CasADi (``table``: symbol -> SX/MX); shared nodes are reused."""
    import casadi as ca

    cache = {} if cache is None else cache
    unary = {sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.exp: ca.exp, sp.log: ca.log,
             sp.Abs: ca.fabs, sp.asin: ca.asin, sp.acos: ca.acos, sp.atan: ca.atan}

    def go(e):
        if e in cache:
            return cache[e]
        if e.is_Symbol:
            out = table[e]
        elif e.is_Number or e is sp.pi or e is sp.E:
            out = float(e)
        elif e.is_Add:
            out = 0
            for a in e.args:
                out = out + go(a)
        elif e.is_Mul:
            out = 1
            for a in e.args:
                out = out * go(a)
        elif e.is_Pow:
            base, ex = e.args
            out = ca.sqrt(go(base)) if ex == sp.Rational(1, 2) else go(base) ** go(ex)
        elif e.func in unary:
            out = unary[e.func](go(e.args[0]))
        elif e.func is sp.atan2:
            out = ca.atan2(go(e.args[0]), go(e.args[1]))
        elif e.func is sp.Min:
            out = ca.fmin(go(e.args[0]), go(e.args[1]))
        elif e.func is sp.Max:
            out = ca.fmax(go(e.args[0]), go(e.args[1]))
        elif isinstance(e, sp.Piecewise):
            out = None
            for value, cond in reversed(e.args):
                branch = go(value)
                out = branch if out is None or cond is sp.true else ca.if_else(go_bool(cond), branch, out)
        else:
            raise TypeError(f"cannot translate {type(e).__name__} to CasADi: {e}")
        cache[e] = out
        return out

    def go_bool(c):
        rel = {sp.StrictLessThan: lambda a, b: a < b, sp.LessThan: lambda a, b: a <= b,
               sp.StrictGreaterThan: lambda a, b: a > b, sp.GreaterThan: lambda a, b: a >= b}
        if c is sp.true:
            return 1
        if c is sp.false:
            return 0
        if type(c) in rel:
            return rel[type(c)](go(c.args[0]), go(c.args[1]))
        if isinstance(c, sp.And):
            return ca.logic_and(*[go_bool(a) for a in c.args[:2]]) if len(c.args) == 2 else \
                ca.logic_and(go_bool(c.args[0]), go_bool(sp.And(*c.args[1:])))
        if isinstance(c, sp.Or):
            return ca.logic_or(*[go_bool(a) for a in c.args[:2]]) if len(c.args) == 2 else \
                ca.logic_or(go_bool(c.args[0]), go_bool(sp.Or(*c.args[1:])))
        if isinstance(c, sp.Not):
            return ca.logic_not(go_bool(c.args[0]))
        raise TypeError(f"cannot translate condition {c}")

    return go(sp.sympify(expr))


def states_from_poses(formation, loop: ModeClosedLoop, poses) -> tuple[np.ndarray, np.ndarray]:
    """Error states and exogenous parameters of ``loop`` measured from raw poses.

    Parameters
    ----------
    poses
        ``{robot: (x, y, theta)}`` (centres and headings, radians).

    Returns
    -------
    x, extra
        ``x`` in ``loop.states`` order; ``extra`` the values of ``loop.params`` that geometry defines
        (``gamma0_Rj`` from the nearest obstacle point, circles only; AutonNavig inputs are NaN: they
        are the simulator's own). The convention is :mod:`hybrid.formation`'s: ``P_j = C_j + d u(th_j)``,
        ``l, psi`` of ``P_j - C_i`` from the leader's heading, bearings wrapped so that
        ``e_psi = psi^d - psi`` lies in ``[-pi, pi)``.
    """
    import math

    from .formation import SBC, SSC, CircleObstacle, SDoC

    values: dict[str, float] = {}
    for robot, cname in formation.mode(loop.mode).assignment:
        ctrl = formation.controller(cname)
        xj, yj, thj = poses[robot]
        d = formation.robot(robot).d
        pj = (xj + d * math.cos(thj), yj + d * math.sin(thj))

        def polar(leader, pj=pj):
            xi, yi, thi = poses[leader]
            return math.hypot(pj[0] - xi, pj[1] - yi), math.atan2(pj[1] - yi, pj[0] - xi) - thi

        def wrap(a):
            return (a + math.pi) % (2 * math.pi) - math.pi

        if isinstance(ctrl, SBC):
            l, psi = polar(ctrl.leader)
            values[f"e_l_{ctrl.leader}_{robot}"] = ctrl.l_d - l
            values[f"e_psi_{ctrl.leader}_{robot}"] = wrap(ctrl.psi_d - psi)
            values[f"e_theta_{robot}"] = wrap(poses[ctrl.leader][2] - thj)
        elif isinstance(ctrl, SSC):
            for leader, ld in zip(ctrl.leaders, ctrl.l_d, strict=True):
                l, psi = polar(leader)
                values[f"e_l_{leader}_{robot}"] = ld - l
                values[f"psi_{leader}_{robot}"] = wrap(psi)
            values[f"e_theta_{robot}"] = wrap(poses[ctrl.leaders[0]][2] - thj)
        elif isinstance(ctrl, SDoC):
            l, psi = polar(ctrl.leader)
            values[f"e_l_{ctrl.leader}_{robot}"] = ctrl.l_d - l
            values[f"e_theta_{robot}"] = wrap(poses[ctrl.leader][2] - thj)
            values[f"psi_{ctrl.leader}_{robot}"] = wrap(psi)
            obstacle = formation.obstacle(ctrl.obstacle)
            if isinstance(obstacle, CircleObstacle):
                dx, dy = pj[0] - obstacle.center[0], pj[1] - obstacle.center[1]
                values[f"e_delta_{robot}"] = ctrl.delta0 - (math.hypot(dx, dy) - obstacle.radius)
                # tangent direction th0 with outward normal n = (sin th0, -cos th0)
                values[f"gamma0_{robot}"] = wrap(math.atan2(dy, dx) + math.pi / 2 - thj)
    x = np.array([values.get(str(s), math.nan) for s in loop.states])
    extra = np.array([values.get(str(p), math.nan) for p in loop.params])
    return x, extra
