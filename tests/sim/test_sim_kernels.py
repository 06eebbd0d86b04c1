"""The compiled sample loop (sim.kernels) against the numpy reference path, and its per-copy options."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hybrid.config import load_config
from hybrid.formation import Hold, PolygonObstacle
from sim.batch import SimulationOptions, initial_poses, simulate
from sim.montecarlo import with_reference

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _perturbed(formation, n, seed=0, spread=0.2):
    rng = np.random.default_rng(seed)
    poses = initial_poses(formation, n)
    poses[:, 1:, :2] += rng.uniform(-spread, spread, (n, len(formation.robots) - 1, 2))
    poses[:, 1:, 2] += rng.uniform(-0.3, 0.3, (n, len(formation.robots) - 1))
    return poses


def _both(formation, poses0, **kw):
    opts = SimulationOptions(n_copies=len(poses0), seed=7, **kw)
    ref = simulate(formation, dataclasses.replace(opts, kernel="numpy"), poses0=poses0)
    fast = simulate(formation, opts, poses0=poses0)
    return ref, fast


def _assert_agree(ref, fast, tol=1e-9):
    np.testing.assert_allclose(fast.poses, ref.poses, rtol=0, atol=tol)
    np.testing.assert_allclose(fast.controls, ref.controls, rtol=0, atol=tol)
    np.testing.assert_array_equal(fast.active, ref.active)
    if ref.estimates is not None:
        np.testing.assert_allclose(fast.estimates, ref.estimates, rtol=0, atol=tol)
    assert fast.event_counts == ref.event_counts
    assert [(e.time, e.copy, e.to_controller) for e in fast.switches] == \
        [(e.time, e.copy, e.to_controller) for e in ref.switches]
    assert [(e.time, e.copy, e.kind) for e in fast.singularities] == \
        [(e.time, e.copy, e.kind) for e in ref.singularities]
    np.testing.assert_array_equal(fast.nonfinite, ref.nonfinite)
    np.testing.assert_allclose(fast.min_clearance, ref.min_clearance, rtol=0, atol=tol)


@pytest.mark.parametrize("ekf", [True, False])
def test_kernel_agrees_with_numpy_three_robots(ekf):
    f = load_config(EXAMPLES / "three_robots.yaml")
    # rounding differences grow along the sampled EKF loop (saturated turn rates), so the horizon is short
    ref, fast = _both(f, _perturbed(f, 6), ekf=ekf, duration=2.0 if ekf else 8.0)
    _assert_agree(ref, fast)
    assert ref.event_counts["switches"] > 0  # the supervisor acts on both paths


def test_kernel_agrees_on_six_robots_with_held_robots():
    f = load_config(EXAMPLES / "six_robots.yaml")
    holds = (Hold(f.robots[2].name, 0.5, 0.4), Hold(f.reference.robot, 1.0, 0.3))
    f = dataclasses.replace(f, simulation=dataclasses.replace(f.simulation, disturbances=holds))
    for ekf in (False, True):
        ref, fast = _both(f, _perturbed(f, 4, seed=1), ekf=ekf, duration=2.0)
        _assert_agree(ref, fast)


def test_kernel_agrees_with_a_polygon_obstacle_in_sdoc():
    """The rock as a polygon, R3 started next to it in AVOID3 (SDoC reads the polygon's distance and normal)."""
    f = load_config(EXAMPLES / "three_robots.yaml")
    (cx, cy), r = f.obstacles[0].center, f.obstacles[0].radius
    angles = np.linspace(0, 2 * np.pi, 7)[:-1]
    rock = PolygonObstacle("rock", tuple((cx + r * np.cos(a), cy + r * np.sin(a)) for a in angles))
    f = dataclasses.replace(f, obstacles=(rock,))
    poses0 = _perturbed(f, 4, seed=2, spread=0.05)
    poses0[:, 2] = [cx - 0.45, cy - 0.1, 0.3]  # R3 beside the rock, inside the avoidance guard
    poses0[:, 0] = [cx - 0.8, cy - 0.9, 0.6]
    poses0[:, 1] = [cx - 0.2, cy - 1.7, 0.6]
    for ekf in (False, True):
        ref, fast = _both(f, poses0, ekf=ekf, duration=1.5)
        _assert_agree(ref, fast)
        assert (ref.active[:, :, 1] == list(ref.palettes[1]).index("AVOID3")).any()


def test_kernel_agrees_with_a_sign_flipped_controller():
    """A mutated gain reaches the kernel's tables (and the two paths still agree on the broken loop)."""
    f = load_config(EXAMPLES / "three_robots.yaml")
    bad = dataclasses.replace(f, controllers=tuple(dataclasses.replace(c, k1=-c.k1) if c.name == "SB12" else c
                                                   for c in f.controllers))
    poses0 = _perturbed(f, 3)
    ref, fast = _both(bad, poses0, ekf=False, duration=3.0)
    _assert_agree(ref, fast)
    good = simulate(f, SimulationOptions(n_copies=3, seed=7, ekf=False, duration=3.0), poses0=poses0)
    assert np.abs(good.poses[-1] - fast.poses[-1]).max() > 1e-3


def test_a_copy_does_not_depend_on_its_batch():
    """True-state copies under fixed controllers are bit-identical alone and in any batch (chunking)."""
    f = load_config(EXAMPLES / "three_robots.yaml")
    fixed = (("R2", "SB12"), ("R3", "S13S23"))
    poses0 = _perturbed(f, 5, seed=3, spread=0.05)
    opts = SimulationOptions(n_copies=5, seed=1, ekf=False, duration=3.0, fixed_controllers=fixed)
    batch = simulate(f, opts, poses0=poses0)
    for n in (0, 3):
        alone = simulate(f, dataclasses.replace(opts, n_copies=1, seed=99), poses0=poses0[n:n + 1])
        np.testing.assert_array_equal(alone.poses[:, 0], batch.poses[:, n])


def test_per_copy_references_and_ekf_copies_match_separate_runs():
    f = load_config(EXAMPLES / "three_robots.yaml")
    fixed = (("R2", "SB12"), ("R3", "SB13"))
    turn = with_reference(f, [(1.0, 0.45, 0.05), (None, 0.55, -0.1)])
    poses0 = _perturbed(f, 4, seed=4, spread=0.05)
    opts = SimulationOptions(n_copies=4, seed=2, duration=2.0, fixed_controllers=fixed)
    mixed = simulate(f, opts, poses0=poses0, references=[f.reference, turn.reference],
                     reference_index=np.array([0, 1, 0, 1]), ekf_copies=np.array([False, False, True, True]))
    ideal = dataclasses.replace(opts, ekf=False, n_copies=1)
    for n, formation in ((0, f), (1, turn)):
        alone = simulate(formation, ideal, poses0=poses0[n:n + 1])
        np.testing.assert_array_equal(alone.poses[:, 0], mixed.poses[:, n])
        ref_path = simulate(formation, dataclasses.replace(ideal, kernel="numpy"), poses0=poses0[n:n + 1])
        np.testing.assert_allclose(ref_path.poses[:, 0], mixed.poses[:, n], rtol=0, atol=1e-9)
    # the EKF copies hold their controls over a sample: they are not the true-state runs
    assert np.abs(mixed.poses[-1, 2] - simulate(f, ideal, poses0=poses0[2:3]).poses[-1, 0]).max() > 1e-6
    assert mixed.ekf and mixed.estimates is not None


def test_ekf_copies_of_a_mixed_batch_are_the_all_ekf_runs():
    """The EKF copies of a mixed batch are bit-identical to the same copies of an all-EKF batch (same draws):
    skipping the true-state copies' filters changes nothing else; those filters are not run."""
    f = load_config(EXAMPLES / "three_robots.yaml")
    fixed = (("R2", "SB12"), ("R3", "SB13"))
    poses0 = _perturbed(f, 4, seed=5, spread=0.05)
    opts = SimulationOptions(n_copies=4, seed=3, duration=2.0, fixed_controllers=fixed)
    mixed = simulate(f, opts, poses0=poses0, ekf_copies=np.array([False, True, False, True]))
    every = simulate(f, opts, poses0=poses0)
    for n in (1, 3):
        np.testing.assert_array_equal(mixed.poses[:, n], every.poses[:, n])
        np.testing.assert_array_equal(mixed.estimates[:, n], every.estimates[:, n])
    assert np.abs(mixed.poses[-1, 0] - every.poses[-1, 0]).max() > 1e-6  # copy 0 ran the true-state loop
    first = mixed.estimates[0, 0]
    np.testing.assert_array_equal(mixed.estimates[:, 0], np.broadcast_to(first, mixed.estimates[:, 0].shape))
    assert not mixed.nonfinite.any()


def test_true_state_copies_of_a_mixed_batch_under_the_rules_are_the_all_true_state_runs():
    """Under the switching rules the guards read every copy's camera: the true-state copies of a mixed batch
    switch exactly as in a batch without the EKF (same draws); with fixed controllers they skip the camera."""
    f = load_config(EXAMPLES / "three_robots.yaml")
    poses0 = _perturbed(f, 4, seed=6)
    opts = SimulationOptions(n_copies=4, seed=4, duration=4.0)
    mixed = simulate(f, opts, poses0=poses0, ekf_copies=np.array([False, True, False, True]))
    ideal = simulate(f, dataclasses.replace(opts, ekf=False), poses0=poses0)
    assert ideal.event_counts["switches"] > 0
    for n in (0, 2):
        np.testing.assert_array_equal(mixed.poses[:, n], ideal.poses[:, n])
        np.testing.assert_array_equal(mixed.active[:, n], ideal.active[:, n])


def test_per_copy_options_are_refused_on_the_numpy_path():
    f = load_config(EXAMPLES / "three_robots.yaml")
    with pytest.raises(ValueError, match="kernel='numba'"):
        simulate(f, SimulationOptions(n_copies=2, duration=0.1, kernel="numpy"), ekf_copies=np.array([True, False]))
    with pytest.raises(ValueError, match="reference_index"):
        simulate(f, SimulationOptions(n_copies=2, duration=0.1), references=[f.reference],
                 reference_index=np.array([0, 1]))
