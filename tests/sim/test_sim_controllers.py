"""The control laws make the outputs obey the paper's linear dynamics (finite-difference checks)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from hybrid.config import load_config
from hybrid.formation import CircleObstacle, PolygonObstacle
from sim.batch import SimulationOptions, simulate
from sim.controllers import relative_geometry, sbc_law, sdoc_law, separation_state, ssc_law, wrap_angle
from sim.obstacles import nearest_obstacle, obstacle_distance

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
D = 0.1


def _step(pose, v, w, h):
    """Exact unicycle flow over ``h`` (arc), so the finite difference only sees the outputs' curvature."""
    x, y, th = pose[..., 0], pose[..., 1], pose[..., 2]
    th1 = th + w * h
    small = np.abs(w) < 1e-12
    ws = np.where(small, 1.0, w)
    dx = np.where(small, v * h * np.cos(th), v / ws * (np.sin(th1) - np.sin(th)))
    dy = np.where(small, v * h * np.sin(th), -v / ws * (np.cos(th1) - np.cos(th)))
    return np.stack([x + dx, y + dy, th1], axis=-1)


def _random_pair(rng, n):
    leader = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-np.pi, np.pi, n)])
    l = rng.uniform(0.5, 2.0, n)
    psi = rng.uniform(-np.pi, np.pi, n)
    e = rng.uniform(-1.2, 1.2, n)
    th_j = leader[:, 2] - e
    p = leader[:, :2] + l[:, None] * np.column_stack([np.cos(leader[:, 2] + psi), np.sin(leader[:, 2] + psi)])
    follower = np.column_stack([p[:, 0] - D * np.cos(th_j), p[:, 1] - D * np.sin(th_j), th_j])
    return leader, follower


def test_relative_geometry_inverts_the_construction():
    rng = np.random.default_rng(0)
    leader, follower = _random_pair(rng, 50)
    l, psi, gamma, e = relative_geometry(leader, follower, D)
    p = follower[:, :2] + D * np.column_stack([np.cos(follower[:, 2]), np.sin(follower[:, 2])])
    np.testing.assert_allclose(l, np.hypot(*(p - leader[:, :2]).T))
    np.testing.assert_allclose(wrap_angle(gamma - (leader[:, 2] + psi - follower[:, 2])), 0, atol=1e-12)


def test_sbc_makes_separation_and_bearing_obey_eq5():
    rng = np.random.default_rng(1)
    n, h = 200, 1e-5
    leader, follower = _random_pair(rng, n)
    v_i, w_i = rng.uniform(0.1, 1.0, n), rng.uniform(-0.5, 0.5, n)
    l_d, psi_d, k1, k2 = 1.0, math.radians(150), 1.3, 0.7
    l, psi, _, e = relative_geometry(leader, follower, D)
    v_j, w_j, _ = sbc_law(l, psi, e, v_i, w_i, l_d, psi_d, k1, k2, D)
    lp, psip, _, _ = relative_geometry(_step(leader, v_i, w_i, h), _step(follower, v_j, w_j, h), D)
    lm, psim, _, _ = relative_geometry(_step(leader, v_i, w_i, -h), _step(follower, v_j, w_j, -h), D)
    np.testing.assert_allclose((lp - lm) / (2 * h), k1 * (l_d - l), atol=1e-5)
    np.testing.assert_allclose(wrap_angle(psip - psim) / (2 * h), k2 * wrap_angle(psi_d - psi), atol=1e-5)


def test_ssc_makes_both_separations_obey_eq8():
    rng = np.random.default_rng(2)
    n, h = 400, 1e-5
    li, lk = _random_pair(rng, n)
    lj = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-np.pi, np.pi, n)])
    vi, wi, vj, wj = (rng.uniform(0.1, 1.0, n), rng.uniform(-0.5, 0.5, n), rng.uniform(0.1, 1.0, n),
                      rng.uniform(-0.5, 0.5, n))
    l1, psi1, g1, _ = relative_geometry(li, lk, D)
    l2, psi2, g2, _ = relative_geometry(lj, lk, D)
    ok = np.abs(np.sin(g2 - g1)) > 0.3  # away from the singularity
    v, w, det = ssc_law(l1, psi1, g1, vi, l2, psi2, g2, vj, 1.0, 1.2, 0.8, D)
    np.testing.assert_allclose(det, np.sin(g2 - g1))
    sp = [relative_geometry(_step(a, va, wa, s * h), _step(lk, v, w, s * h), D)[0]
          for s in (1, -1) for a, va, wa in ((li, vi, wi), (lj, vj, wj))]
    np.testing.assert_allclose(((sp[0] - sp[2]) / (2 * h))[ok], (0.8 * (1.0 - l1))[ok], atol=1e-5)
    np.testing.assert_allclose(((sp[1] - sp[3]) / (2 * h))[ok], (0.8 * (1.2 - l2))[ok], atol=1e-5)
    # and the computation is the printed (6)-(7)
    s1, s2 = 0.8 * (1.0 - l1), 0.8 * (1.2 - l2)
    v_printed = (s1 * np.sin(g2) - s2 * np.sin(g1) + vi * np.cos(psi1) * np.sin(g2)) / np.sin(g2 - g1) \
        - vj * np.cos(psi2) * np.sin(g1) / np.sin(g2 - g1)
    w_printed = (-s1 * np.cos(g2) + s2 * np.cos(g1) - vi * np.cos(psi1) * np.cos(g2)) / (D * np.sin(g2 - g1)) \
        + vj * np.cos(psi2) * np.cos(g1) / (D * np.sin(g2 - g1))
    np.testing.assert_allclose(v[ok], v_printed[ok], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(w[ok], w_printed[ok], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("obstacle", [CircleObstacle("c", (0.3, -0.4), 0.5),
                                      PolygonObstacle("p", ((0.0, -1.5), (1.5, -1.2), (1.0, -0.6), (-0.3, -0.8)))])
def test_sdoc_makes_separation_and_obstacle_distance_obey_eq12(obstacle):
    rng = np.random.default_rng(3)
    n, h = 300, 1e-6
    leader, follower = _random_pair(rng, n)
    vi, wi = rng.uniform(0.1, 1.0, n), rng.uniform(-0.5, 0.5, n)

    def outputs(lead, fol):
        l, psi, g, _ = relative_geometry(lead, fol, D)
        p = fol[:, :2] + D * np.column_stack([np.cos(fol[:, 2]), np.sin(fol[:, 2])])
        delta, th0 = obstacle_distance(obstacle, p)
        return l, psi, g, delta, th0

    l, psi, g, delta, th0 = outputs(leader, follower)
    g0 = wrap_angle(th0 - follower[:, 2])
    v, w, det = sdoc_law(l, psi, g, vi, delta, g0, 1.0, 0.3, 0.9, 1.1, D)
    lp, _, _, dp, _ = outputs(_step(leader, vi, wi, h), _step(follower, v, w, h))
    lm, _, _, dm, _ = outputs(_step(leader, vi, wi, -h), _step(follower, v, w, -h))
    ok = (np.abs(det) > 0.3) & (delta > 0.05)
    np.testing.assert_allclose(((lp - lm) / (2 * h))[ok], (1.1 * (1.0 - l))[ok], atol=1e-4)
    # the polygon's distance has kinks (nearest feature changes); keep points with a smooth distance
    smooth = ok & (np.abs((dp + dm - 2 * delta) / h) < 1e-2)
    assert smooth.sum() > n // 4
    np.testing.assert_allclose(((dp - dm) / (2 * h))[smooth], (0.9 * (0.3 - delta))[smooth], atol=1e-4)


def test_obstacle_distance_sign_and_normal_convention():
    circle = CircleObstacle("c", (1.0, 0.0), 0.5)
    delta, th0 = obstacle_distance(circle, np.array([[2.0, 0.0], [1.2, 0.0]]))
    np.testing.assert_allclose(delta, [0.5, -0.3])
    # outward normal (sin th0, -cos th0) points from the centre to the point: +x here
    np.testing.assert_allclose(np.sin(th0), [1.0, 1.0], atol=1e-12)
    square = PolygonObstacle("s", ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)))
    delta, th0 = obstacle_distance(square, np.array([[0.5, -0.5], [0.5, 0.25], [2.0, 2.0]]))
    np.testing.assert_allclose(delta, [0.5, -0.25, math.sqrt(2)])
    np.testing.assert_allclose(np.column_stack([np.sin(th0), -np.cos(th0)])[:2], [[0, -1], [0, -1]], atol=1e-12)
    best, _, idx = nearest_obstacle([circle, square], np.array([[2.2, 0.0]]))
    assert idx[0] == 0 and best[0] == pytest.approx(0.7)


def _noise_free(formation, **robot_changes):
    robots = tuple(dataclasses.replace(r, **robot_changes) if r.name != formation.reference.robot else r
                   for r in formation.robots)
    sensors = dataclasses.replace(formation.sensors, range_noise=0.0, bearing_noise=0.0, dropout=0.0)
    return dataclasses.replace(formation, robots=robots, sensors=sensors)


def test_simulated_separation_decays_as_eq5():
    """Ideal closed loop, no saturation: l(t) = l_d + (l_0 - l_d) exp(-k1 t) to integration accuracy."""
    f = load_config(EXAMPLES / "sbc_experiment.yaml")
    f = _noise_free(f, v_max=None, w_max=None)
    f = dataclasses.replace(f, simulation=dataclasses.replace(f.simulation, disturbances=()))
    res = simulate(f, SimulationOptions(ekf=False, duration=8.0, substeps=4))
    ctrl = f.controller("SB12")
    l, psi = res.separation("R1", "R2", 0.1)
    l_exact = ctrl.l_d + (l[0, 0] - ctrl.l_d) * np.exp(-ctrl.k1 * res.times)
    psi_err0 = wrap_angle(psi[0, 0] - ctrl.psi_d)
    psi_exact = ctrl.psi_d + psi_err0 * np.exp(-ctrl.k2 * res.times)
    np.testing.assert_allclose(l[:, 0], l_exact, atol=1e-6)
    np.testing.assert_allclose(wrap_angle(psi[:, 0] - psi_exact), 0.0, atol=1e-6)


def test_sign_flipped_gain_does_not_converge():
    f = load_config(EXAMPLES / "sbc_experiment.yaml")
    f = dataclasses.replace(f, simulation=dataclasses.replace(f.simulation, disturbances=()))
    good = simulate(f, SimulationOptions(ekf=False, duration=20.0))
    bad_ctrl = tuple(dataclasses.replace(c, k1=-c.k1) for c in f.controllers)
    bad = simulate(dataclasses.replace(f, controllers=bad_ctrl), SimulationOptions(ekf=False, duration=20.0))
    l_good, _ = good.separation("R1", "R2", 0.1)
    l_bad, _ = bad.separation("R1", "R2", 0.1)
    assert abs(l_good[-1, 0] - 0.6) < 0.02
    assert abs(l_bad[-1, 0] - 0.6) > 0.3


def test_separation_state_is_relative_geometry_without_gamma():
    rng = np.random.default_rng(11)
    pose_i, pose_j = rng.uniform(-3, 3, (2, 7, 5, 3))
    l, psi, _, e = relative_geometry(pose_i, pose_j, 0.1)
    l2, psi2, e2 = separation_state(pose_i, pose_j, 0.1)
    for a, b in ((l, l2), (psi, psi2), (e, e2)):
        np.testing.assert_array_equal(a, b)
    l3, none, e3 = separation_state(pose_i, pose_j, 0.1, bearing=False)
    assert none is None
    np.testing.assert_array_equal(l3, l)
    np.testing.assert_array_equal(e3, e)
