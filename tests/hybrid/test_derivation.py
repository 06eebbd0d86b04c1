"""Conventions, internal dynamics (13)-(14) and the cascaded closed loops of every mode."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from hybrid.config import load_config
from hybrid.derivation import V_REF, W_REF, FormationDerivation, sbc_internal_dynamics, ssc_internal_dynamics
from hybrid.formation import T
from hybrid.kinematics import COORDINATOR, Convention, edge_symbols, identity_residual, real
from hybrid.paper_claims import convention_residuals

ROOT = Path(__file__).resolve().parents[2]
THREE = load_config(ROOT / "examples" / "three_robots.yaml")
SIX = load_config(ROOT / "examples" / "six_robots.yaml")


# -- conventions (the docstring of hybrid/formation.py) ------------------------------------------
def test_coordinator_convention_satisfies_printed_closed_loops():
    res = convention_residuals(COORDINATOR)
    assert res["sbc"] < 1e-10 and res["ssc"] < 1e-10


@pytest.mark.parametrize("convention", [
    Convention(bearing_sense=-1),                                  # bearing measured clockwise
    Convention(point_sign=-1),                                     # point behind the axle
    Convention(separation_to="centre", bearing_of="centre"),       # l, psi to the follower's centre
    Convention(bearing_of="centre"),                               # psi of C_j instead of P_j
    Convention(separation_from="follower"),                        # l, psi from the follower
], ids=["clockwise", "behind-axle", "centre-to-centre", "psi-of-centre", "from-follower"])
def test_other_conventions_make_printed_formulas_fail(convention):
    res = convention_residuals(convention)
    assert res["sbc"] > 1e-3 and res["ssc"] > 1e-3


# -- (13)-(14) ---------------------------------------------------------------------------------
def test_sbc_eta_is_explicit_and_non_vanishing():
    internal = sbc_internal_dynamics()
    s = edge_symbols("i", "j")
    e, sb, bb = internal.e_theta, real("s_ij"), real("b_ij")
    gamma = e + s.psi
    expected = s.w_i * (1 - s.l / s.d * sp.cos(gamma)) - (sb * sp.sin(gamma) + s.l * sp.cos(gamma) * bb) / s.d
    assert identity_residual(internal.eta - expected) == 0
    assert identity_residual(internal.e_theta_dot - (internal.nominal + internal.eta)) == 0
    # eta == 0 for every e_theta only when w_i = 0 and both output errors vanish
    assert internal.vanishing == (((bb, 0), (s.w_i, 0), (sb, 0)),)
    assert sp.simplify(internal.nominal_linearization + s.v_i / s.d) == 0


def test_ssc_eta_vanishes_only_under_exact_theorem_assumptions():
    internal = ssc_internal_dynamics()
    a, b = edge_symbols("i", "k"), edge_symbols("j", "k")
    assert internal.vanishing, "eta must vanish for v_i = v_j, theta_i = theta_j, w_i = 0"
    at = {a.psi: 0.4, b.psi: 1.9, a.d: 0.1, a.v_i: 0.5, a.theta_i: 0.0, internal.e_theta: 0.2, a.w_i: 0.0}
    base = float(internal.eta_converged.subs({**at, b.v_i: 0.5, b.theta_i: 0.0}))
    assert abs(base) < 1e-12
    assert abs(float(internal.eta_converged.subs({**at, b.v_i: 0.55, b.theta_i: 0.0}))) > 1e-3  # eps1
    assert abs(float(internal.eta_converged.subs({**at, b.v_i: 0.5, b.theta_i: 0.08}))) > 1e-3  # eps2


# -- mode closed loops -------------------------------------------------------------------------
def test_three_robot_modes_have_expected_states():
    deriv = FormationDerivation(THREE)
    q1, q2, q3 = (deriv.derive(m) for m in ("q1", "q2", "q3"))
    assert [str(s) for s in q1.states] == ["e_l_R1_R2", "e_psi_R1_R2", "e_theta_R2",
                                           "e_l_R1_R3", "e_psi_R1_R3", "e_theta_R3"]
    assert [str(s) for s in q3.states][3:] == ["e_l_R1_R3", "e_l_R2_R3", "e_theta_R3", "psi_R1_R3", "psi_R2_R3"]
    # outputs decay exactly at the config's gains
    assert q1.dynamics[0] == -q1.states[0] and q1.dynamics[1] == -q1.states[1]
    # cascade: R3 following R2 feels R2's own closed loop
    assert real("e_theta_R2") in q2.dynamics[5].free_symbols
    assert real("e_psi_R1_R2") in q2.dynamics[5].free_symbols


@pytest.mark.parametrize("mode", [m.name for m in SIX.modes])
def test_six_robot_modes_are_closed_odes(mode):
    loop = FormationDerivation(SIX).derive(mode)
    allowed = set(loop.states) | set(loop.params) | {V_REF, W_REF}
    for rate in loop.dynamics:
        assert rate.free_symbols <= allowed
    assert loop.order[0] == "R1" and len(loop.followers) == 5


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def _measured(formation, mode, poses) -> dict[str, float]:
    """Error states of ``mode`` measured from raw poses ``{robot: (x, y, theta)}``, independently of the
    derivation: ``P_j = C_j + d u(th_j)``, ``l, psi`` of ``P_j - C_i`` from the leader's heading, bearings
    wrapped so that ``e_psi = psi^d - psi`` lies in ``[-pi, pi)``; ``gamma0`` from a circle's nearest point."""
    values: dict[str, float] = {}
    for robot, cname in formation.mode(mode).assignment:
        ctrl = formation.controller(cname)
        xj, yj, thj = poses[robot]
        d = formation.robot(robot).d
        pj = (xj + d * math.cos(thj), yj + d * math.sin(thj))

        def polar(leader, pj=pj):
            xi, yi, thi = poses[leader]
            return math.hypot(pj[0] - xi, pj[1] - yi), math.atan2(pj[1] - yi, pj[0] - xi) - thi

        if ctrl.kind == "SBC":
            l, psi = polar(ctrl.leader)
            values[f"e_l_{ctrl.leader}_{robot}"] = ctrl.l_d - l
            values[f"e_psi_{ctrl.leader}_{robot}"] = _wrap(ctrl.psi_d - psi)
        elif ctrl.kind == "SSC":
            for leader, ld in zip(ctrl.leaders, ctrl.l_d, strict=True):
                l, psi = polar(leader)
                values[f"e_l_{leader}_{robot}"] = ld - l
                values[f"psi_{leader}_{robot}"] = _wrap(psi)
        elif ctrl.kind == "SDoC":
            l, psi = polar(ctrl.leader)
            values[f"e_l_{ctrl.leader}_{robot}"] = ctrl.l_d - l
            values[f"psi_{ctrl.leader}_{robot}"] = _wrap(psi)
            obstacle = formation.obstacle(ctrl.obstacle)
            if obstacle.kind == "circle":
                dx, dy = pj[0] - obstacle.center[0], pj[1] - obstacle.center[1]
                values[f"e_delta_{robot}"] = ctrl.delta0 - (math.hypot(dx, dy) - obstacle.radius)
                values[f"gamma0_{robot}"] = _wrap(math.atan2(dy, dx) + math.pi / 2 - thj)  # tangent direction
        if ctrl.leaders:
            values[f"e_theta_{robot}"] = _wrap(poses[ctrl.leaders[0]][2] - thj)
    return values


def _raw_states(formation, mode, poses):
    """Error states (and geometric parameters) of ``mode`` measured from raw poses, by name."""
    loop = FormationDerivation(formation).derive(mode)
    values = _measured(formation, mode, poses)
    return {str(s): values.get(str(s), math.nan) for s in (*loop.states, *loop.params)}


class _Numeric:
    """numpy forms of a mode's closed loop: ``f(x, p)`` and every robot's ``(v, w)`` (``p = v_ref, w_ref, ...``)."""

    def __init__(self, loop):
        args = [*loop.states, V_REF, W_REF, *loop.params]
        self.robots = tuple(r for r, _, _ in loop.inputs)
        self._f = sp.lambdify(args, list(loop.dynamics), "numpy", cse=True)
        self._u = sp.lambdify(args, [e for _, v, w in loop.inputs for e in (v, w)], "numpy", cse=True)

    def f(self, x, p):
        return np.asarray(self._f(*x, *p), dtype=float)

    def inputs(self, x, p):
        return np.asarray(self._u(*x, *p), dtype=float)


def _step(poses, inputs, h):
    out = {}
    for r, (x, y, th) in poses.items():
        v, w = inputs[r]
        out[r] = (x + v * (math.sin(th + w * h) - math.sin(th)) / w if abs(w) > 1e-12 else x + v * h * math.cos(th),
                  y - v * (math.cos(th + w * h) - math.cos(th)) / w if abs(w) > 1e-12 else y + v * h * math.sin(th),
                  th + w * h)
    return out


@pytest.mark.parametrize("mode", ["q1", "q2", "q3", "q5"])
def test_derived_cascade_matches_raw_geometry(mode):
    """d/dt of the raw-geometry error states (central difference) equals the derived vector field."""
    loop = FormationDerivation(THREE).derive(mode)
    num = _Numeric(loop)
    rng = np.random.default_rng(3)
    for _ in range(3):
        poses = {"R1": (0.3, -0.2, rng.uniform(-1, 1)),
                 "R2": (rng.uniform(-1.2, -0.6), rng.uniform(0.6, 1.2), rng.uniform(-1, 1)),
                 "R3": (rng.uniform(-1.4, -0.6), rng.uniform(-0.8, 0.3), rng.uniform(-1, 1))}
        states = _raw_states(THREE, mode, poses)
        x = np.array([states[str(s)] for s in loop.states])
        p = np.array([0.5, 0.07, *(states[str(q)] for q in loop.params)])
        u = num.inputs(x, p)
        inputs = {r: (u[2 * i], u[2 * i + 1]) for i, r in enumerate(num.robots)}
        h = 1e-6
        plus = _raw_states(THREE, mode, _step(poses, inputs, h))
        minus = _raw_states(THREE, mode, _step(poses, inputs, -h))
        fd = np.array([(plus[str(s)] - minus[str(s)]) / (2 * h) for s in loop.states])
        np.testing.assert_allclose(num.f(x, p), fd, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("mode", ["start", SIX.desired_mode])
def test_six_robot_cascade_matches_raw_geometry(mode):
    loop = FormationDerivation(SIX).derive(mode)
    num = _Numeric(loop)
    shape = SIX.desired_shape(mode)
    rng = np.random.default_rng(5)
    poses = {r: (shape[r][0] + rng.uniform(-0.15, 0.15), shape[r][1] + rng.uniform(-0.15, 0.15),
                 rng.uniform(-0.4, 0.4)) for r in shape}
    states = _raw_states(SIX, mode, poses)
    x = np.array([states[str(s)] for s in loop.states])
    p = np.array([0.4, 0.04])
    u = num.inputs(x, p)
    inputs = {r: (u[2 * i], u[2 * i + 1]) for i, r in enumerate(num.robots)}
    h = 1e-6
    plus = _raw_states(SIX, mode, _step(poses, inputs, h))
    minus = _raw_states(SIX, mode, _step(poses, inputs, -h))
    fd = np.array([(plus[str(s)] - minus[str(s)]) / (2 * h) for s in loop.states])
    np.testing.assert_allclose(num.f(x, p), fd, rtol=1e-6, atol=1e-6)


def test_autonomous_navigation_inputs_are_parameters():
    """A robot under AutonNavig has no closed loop: its inputs are the mode's free parameters, passed through."""
    loop = FormationDerivation(THREE).derive("q4")
    assert [str(p) for p in loop.params] == ["v_R3", "omega_R3"]
    assert not loop.follower("R3").supported
    num = _Numeric(loop)
    u = num.inputs(np.zeros(len(loop.states)), np.array([0.5, 0.0, 0.8, 0.3]))
    k = num.robots.index("R3")
    assert list(u[2 * k:2 * k + 2]) == [0.8, 0.3]


def test_config_reference_substitution():
    loop = FormationDerivation(THREE).derive("q1")
    dyn = loop.with_reference()
    assert all(V_REF not in e.free_symbols and W_REF not in e.free_symbols for e in dyn)
    assert any(T in e.free_symbols for e in dyn)  # w_ref = 0.1 sin(0.2 t) enters e_theta_R2'
