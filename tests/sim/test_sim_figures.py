"""Key numbers of the paper's Fig. 6 (three robots) and Fig. 8 (SBC with a hold)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hybrid.config import load_config
from sim.batch import SimulationOptions, simulate
from sim.metrics import final_outputs, hold_recovery, summary

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def fig6():
    f = load_config(EXAMPLES / "three_robots.yaml")
    return f, simulate(f, SimulationOptions(ekf=True))


@pytest.fixture(scope="module")
def fig8():
    f = load_config(EXAMPLES / "sbc_experiment.yaml")
    return f, simulate(f, SimulationOptions(ekf=True))


def test_fig6_mode_sequence_and_avoidance(fig6):
    f, res = fig6
    modes = [m for _, m in res.mode_sequence(0)]
    assert modes[0] == "q1" and modes[-1] == "q3"
    assert "q5" in modes[modes.index("q3"):]  # an AVOID3 episode after reaching q3 ...
    assert any(s.to_controller == "AVOID3" for s in res.switches)
    assert res.min_clearance[0, res.robot_index("R3")] > 0.1  # ... without collision
    assert not res.chattering and not res.nonfinite.any()


def test_fig6_final_formation(fig6):
    f, res = fig6
    final = final_outputs(res, f)
    assert abs(final["S13S23"]["l_R1"] - 1.0) < 0.06
    assert abs(final["S13S23"]["l_R2"] - 1.0) < 0.06
    assert abs(final["SB12"]["l"] - 1.0) < 0.03
    assert abs(final["SB12"]["psi_error_deg"]) < 3.0


def test_fig6_also_with_true_state():
    f = load_config(EXAMPLES / "three_robots.yaml")
    res = simulate(f, SimulationOptions(ekf=False))
    modes = [m for _, m in res.mode_sequence(0)]
    assert modes[0] == "q1" and modes[-1] == "q3" and "q5" in modes
    final = final_outputs(res, f)
    assert abs(final["S13S23"]["l_R1"] - 1.0) < 1e-3 and abs(final["S13S23"]["l_R2"] - 1.0) < 1e-3


def test_fig8_separation_bearing_and_recovery(fig8):
    f, res = fig8
    final = final_outputs(res, f)["SB12"]
    assert abs(final["l"] - 0.6) < 0.02
    assert abs(final["psi_error_deg"]) < 3.0
    (rec,) = hold_recovery(res, f)
    assert rec["peak_separation_error"] > 0.3  # the hold visibly perturbs the separation
    assert rec["recovery_time"] is not None and rec["recovery_time"] < 8.0
    # the held robot did not move during the hold
    k0, k1 = np.searchsorted(res.times, [65.05, 67.95])
    j = res.robot_index("R2")
    np.testing.assert_allclose(res.poses[k0:k1, 0, j], res.poses[k0, 0, j][None].repeat(k1 - k0, 0), atol=1e-12)
    report = summary(res, f)
    assert report["seed"] == 8 and report["versions"]["numpy"] == np.__version__
    assert math.isclose(report["dt"], 1 / 30)


def test_polygon_obstacle_is_avoided_by_sdoc():
    """The same scenario with a square rock: AVOID3 engages by the rules and R3 never touches it."""
    import dataclasses

    from hybrid.formation import PolygonObstacle

    f = load_config(EXAMPLES / "three_robots.yaml")
    square = PolygonObstacle("rock", ((3.15, 4.75), (3.55, 4.75), (3.55, 5.15), (3.15, 5.15)))
    res = simulate(dataclasses.replace(f, obstacles=(square,)), SimulationOptions(ekf=True))
    modes = [m for _, m in res.mode_sequence(0)]
    assert "q5" in modes and modes[-1] == "q3"
    assert res.min_clearance[0, res.robot_index("R3")] > 0.2


def test_autonomous_navigation_finds_the_leaders():
    """R3 starts beyond r2 of both leaders: AutonNavig (q4) first, then the formation (q3)."""
    from sim.batch import initial_poses

    f = load_config(EXAMPLES / "three_robots.yaml")
    poses0 = initial_poses(f, 1)
    poses0[0, 2] = [-3.0, 3.5, 0.0]
    res = simulate(f, SimulationOptions(ekf=False), poses0=poses0)
    modes = [m for _, m in res.mode_sequence(0)]
    assert modes[0] == "q4" and modes[-1] == "q3"
    assert np.all(res.min_clearance[0] > 0)
