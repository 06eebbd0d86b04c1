"""The whole-run Monte Carlo driver: chunked on the campaign engine, identical on every executor."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hybrid.config import load_config
from sim.run_montecarlo import GoalTarget, RunChunkPayload, RunMonteCarloOptions, goal_target, reproduce_run
from verify.campaign import InProcessExecutor, ProcessPoolExecutor
from verify.crosscheck.run_montecarlo import run_whole_montecarlo

CERTIFIED = Path(__file__).resolve().parents[3] / "examples" / "three_robots_certified.yaml"


def _targets(formation, e_l=0.01):
    out = []
    for robot, cname in formation.mode(formation.desired_mode).assignment:
        t = goal_target(robot, formation.controller(cname), e_l, math.radians(5), math.radians(10))
        if t is not None:
            out.append(t)
    return tuple(out)


def test_rows_do_not_depend_on_the_executor_and_a_run_is_reproduced():
    formation = load_config(CERTIFIED)
    options = RunMonteCarloOptions(n_runs=5, seed=11, duration=4.0, chunk=2)
    targets = _targets(formation)
    here = run_whole_montecarlo(formation, targets, False, options, InProcessExecutor())
    with ProcessPoolExecutor(workers=2) as pool:
        there = run_whole_montecarlo(formation, targets, False, options, pool)
    assert here.runs == there.runs and len(here.runs) == 10
    assert [r["chunk"] for r in here.runs if not r["ekf"]] == [0, 0, 1, 1, 2]
    assert len({tuple(r["initial_poses"]["R3"]) for r in here.runs}) == 5  # five different initial states
    payload = RunChunkPayload(formation, targets, False, options)
    assert reproduce_run(payload, 4)["rows"] == [r for r in here.runs if r["run"] == 4]
    with pytest.raises(ValueError, match="run 5 is not in 0..4"):
        reproduce_run(payload, 5)


def test_a_goal_the_runs_miss_is_an_alarm_only_under_a_certified_claim():
    formation = load_config(CERTIFIED)
    options = RunMonteCarloOptions(n_runs=3, seed=2, duration=4.0, chunk=3, ekf=False)
    # the follower's goal moved 0.2 m away from where its controller drives it: no run can end in it
    moved = tuple(GoalTarget(t.robot, t.controller, t.kind, t.leaders, tuple(x + 0.2 for x in t.l_d), t.e_l,
                             t.e_theta, t.psi_d, t.e_psi, t.side) for t in _targets(formation))
    claimed = run_whole_montecarlo(formation, moved, True, options)
    assert claimed.summary["ideal"]["reached"] == 0 and len(claimed.alarms) == 3
    assert set(claimed.summary) == {"ideal"}  # ekf=False: no EKF variant
    unclaimed = run_whole_montecarlo(formation, moved, False, options)
    assert unclaimed.alarms == () and unclaimed.runs == claimed.runs
