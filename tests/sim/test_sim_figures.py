"""Key numbers of the paper's Fig. 6 (three robots) and Fig. 8 (SBC with a hold)."""

from __future__ import annotations

import math
import sys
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


# ---- the shapes the figures show: which triangle, which side, which bearings ---------------------------------
def _triangle_points(a, b, la, lb):
    """The two points at distances ``la`` from ``a`` and ``lb`` from ``b``: (left of a->b, right of a->b)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    base = math.hypot(dx, dy)
    along = (la**2 - lb**2 + base**2) / (2 * base)
    h = math.sqrt(max(la**2 - along**2, 0.0))
    ux, uy = dx / base, dy / base
    foot = (a[0] + along * ux, a[1] + along * uy)
    return (foot[0] - h * uy, foot[1] + h * ux), (foot[0] + h * uy, foot[1] - h * ux)


def _check_ssc_shapes(formation, res):
    """Every SSC follower ends within 2 cm of one of its two triangles, on the side final_shape reports."""
    from sim.metrics import final_shape

    shape = final_shape(res, formation)
    idx = {r: k for k, r in enumerate(res.robots)}
    sides = {}
    for robot, entry in shape.items():
        if "side" not in entry:
            continue
        ctrl = formation.controller(entry["controller"])
        a, b = (res.final_poses[0, idx[lead]] for lead in ctrl.leaders)
        x, y, th = res.final_poses[0, idx[robot]]
        d = formation.robot(robot).d
        p = (x + d * math.cos(th), y + d * math.sin(th))
        left, right = _triangle_points(a, b, *ctrl.l_d)
        dist = {"left": math.dist(p, left), "right": math.dist(p, right)}
        nearest = min(dist, key=dist.get)
        assert dist[nearest] < 0.02, (robot, dist)
        assert entry["side"] == nearest  # the reported side is the triangle the follower is in
        bearing = math.degrees(math.atan2(p[1] - a[1], p[0] - a[0]) - a[2]) % 360
        assert entry["from"][ctrl.leaders[0]]["bearing_deg"] == pytest.approx(bearing, abs=1e-9)
        sides[robot] = entry
    return sides


@pytest.mark.parametrize("ekf", [True, False])
def test_certified_rules_end_in_the_certified_triangle_at_its_bearing(ekf):
    f = load_config(EXAMPLES / "three_robots_certified.yaml")
    res = simulate(f, SimulationOptions(ekf=ekf))
    sides = _check_ssc_shapes(f, res)
    r3 = sides["R3"]
    assert r3["side"] == r3["config_side"] == "left"
    # the bearing SB13's goal and S13S23's equilibrium share (eq. (19) measured to the controlled point)
    assert r3["from"]["R1"]["bearing_deg"] == pytest.approx(155.5, abs=1.5)
    assert final_outputs(res, f)["SB12"]["psi_deg"] == pytest.approx(90.0, abs=3.0)


def test_paper_rules_end_in_a_triangle_and_report_its_side(fig6):
    f, res = fig6
    r3 = _check_ssc_shapes(f, res)["R3"]
    # the paper's range rules cannot see the side: whichever triangle R3 ends in, its bearing is that one's
    expected = 155.5 if r3["side"] == "left" else 35.3
    assert r3["from"]["R1"]["bearing_deg"] == pytest.approx(expected, abs=2.0)


def _figures_script():
    import importlib.util

    spec = importlib.util.spec_from_file_location("figures_script", EXAMPLES.parent / "scripts" / "figures.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_shipped_figures_and_their_page_are_up_to_date():
    """docs/figures.md's generated part and every figure's data digest match fresh simulations.
    Regenerate: .venv/bin/python scripts/figures.py"""
    mod = _figures_script()
    section, files = mod.render()
    assert mod.stale(section, files) == []
    # the check can fail: another number in the page, or a figure drawn from other data
    assert mod.stale(section.replace("q3", "q4", 1), files)[0].startswith("docs/figures.md")
    path, (tag, draw) = next(iter(files.items()))
    other = {path: (tag.replace("sha256:", "sha256:0"), draw)}
    assert "drawn from other data" in mod.stale(section, other)[0]
