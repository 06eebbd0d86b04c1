"""sim.robust_check: which EKF runs a sampled-loop claim is about (k0, reasons) and which of them are alarms."""

from __future__ import annotations

import numpy as np

from sim.regions import BoxRegion
from sim.robust_check import REASONS, RobustClaim, RobustRecorder

NAMES = ("l", "psi", "e_theta")
DOMAIN = BoxRegion(NAMES, (0.9, 1.4, -0.5), (1.1, 1.7, 0.5), True)
GOAL = BoxRegion(NAMES, (0.98, 1.5, -0.1), (1.02, 1.6, 0.1), True)
CLAIM = RobustClaim(DOMAIN, GOAL, 0.01, (0.01, 0.01, 0.01, 0.01, 0.01), "R1", (0.4, 0.6), 0.2, (0.001, 0.001))


def _recorder(n_runs: int, steps: int) -> RobustRecorder:
    return RobustRecorder(CLAIM, ["R1", "R2"], "R2", 0.1, 0, steps - 1, n_runs, (False, True, True))


def test_k0_reasons_and_alarms_from_recorded_samples():
    rec = _recorder(5, 10)
    inside, in_goal = np.array([1.0, 1.55, 0.0]), np.array([1.0, 1.55, 0.05])
    rec.fail[:] = 0
    rec.fail[:4, 0] = REASONS.index("heading_error")  # 0: the EKF settles at k = 4, then checked, fine
    rec.fail[9, 1] = REASONS.index("w_error")  # 1: broken at the last sample, past the warm-up: a violation
    rec.fail[:2, 4] = REASONS.index("leader_inputs")  # 4: k0 = 2 ...
    for k in range(10):
        rec.states[k] = inside
        rec.in_domain[k], rec.in_goal[k] = True, k >= 6
    rec.in_domain[0, 2] = False  # 2: outside the domain where the assumptions start (k0 = 0)
    rec.in_domain[7, 3] = False  # 3: checked, then leaves the domain: an alarm
    rec.in_goal[8, 4] = False  # 4: ... outside the robust goal in the settle window: an alarm
    rec.states[5, 0] = in_goal
    runs = rec.finish(0.01, warmup_steps=5, window_start=6, nonfinite=np.zeros(5, dtype=bool))
    assert list(runs.k0) == [4, 10, 0, 0, 2]
    assert [REASONS[c] for c in runs.reason] == ["inside", "w_error", "initial_region", "inside", "inside"]
    assert list(runs.checked) == [True, False, False, True, True]
    assert list(runs.alarm) == [False, False, False, True, True]
    assert runs.left_domain[3] and not runs.missed_goal[3] and runs.missed_goal[4] and not runs.left_domain[4]
    assert np.allclose(runs.state_k0[0], inside) and np.isnan(runs.state_k0[1]).all()
    # a simulated period other than the certificate's: no run is checked
    other = rec.finish(0.02, warmup_steps=5, window_start=6, nonfinite=np.zeros(5, dtype=bool))
    assert not other.checked.any() and {REASONS[c] for c in other.reason} == {"sample_period"}
    frozen = rec.finish(0.01, warmup_steps=5, window_start=6, nonfinite=np.array([1, 0, 0, 0, 0], dtype=bool))
    assert not frozen.checked[0] and REASONS[frozen.reason[0]] == "non_finite"



def test_every_step_inside_the_assumptions_is_checked_even_before_a_later_violation():
    """The invariance claims are one-period claims: a step from D under the assumptions must end in D, whatever
    the run does later (a violation after the exit does not excuse it); steps across a broken assumption or a
    reference jump are not covered; not having reached the goal by the end is counted, never an alarm."""
    rec = _recorder(6, 12)
    rec.fail[:] = 0
    rec.in_domain[:], rec.in_goal[:] = True, False
    rec.states[:] = np.array([1.0, 1.55, 0.0])
    rec.in_domain[6:, 0] = False  # 0: leaves D at 6 under the assumptions, and the EKF is off only later: alarm
    rec.fail[9:, 0] = REASONS.index("range_error")
    rec.in_domain[6:, 1] = False  # 1: leaves D at 6, but the heading estimate was off at 5: not covered
    rec.fail[5, 1] = REASONS.index("heading_error")
    rec.in_domain[6:, 2] = False  # 2: leaves D across a reference jump (5 -> 6): not covered
    rec.jumped[6, 2] = True
    rec.fail[6, 2] = REASONS.index("reference_change")
    rec.in_goal[4:8, 3] = True  # 3: in the robust goal at 4..7, out at 8 under the assumptions: alarm
    rec.in_goal[3:, 4] = True  # 4: enters the goal and stays: no alarm; 5: never reaches it: counted, no alarm
    runs = rec.finish(0.01, warmup_steps=5, window_start=10, nonfinite=np.zeros(6, dtype=bool))
    assert list(runs.alarm) == [True, False, False, True, False, False]
    assert runs.left_domain[0] and not runs.left_goal[0] and runs.alarm_step[0] == 5
    assert runs.left_goal[3] and not runs.left_domain[3] and runs.alarm_step[3] == 7
    assert not runs.checked[0] and REASONS[runs.reason[0]] == "range_error"  # a violation in the statistics ...
    assert list(runs.alarm_step[[1, 2, 4, 5]]) == [-1, -1, -1, -1]
    assert runs.checked[5] and runs.missed_goal[5] and runs.checked[4] and not runs.missed_goal[4]
    # ... and the same run simulated at another period is not about this certificate at all
    other = rec.finish(0.02, warmup_steps=5, window_start=10, nonfinite=np.zeros(6, dtype=bool))
    assert not other.alarm.any()

def test_observe_measures_the_estimates_against_the_truth_and_the_leader_inputs():
    rec = _recorder(2, 3)
    leader = np.array([0.0, 0.0, 0.0])
    follower = np.array([-0.1, 1.0, 0.0])  # P_2 = (0, 1): l = 1, psi = 90 deg, e = 0
    poses = np.stack([leader, follower])[None].repeat(2, axis=0)
    est = np.zeros((2, 1, 5))
    est[:, 0] = [0.0, -1.0, 0.0, 0.5, 0.0]  # q = C_1 - P_2 in R2's frame: (0, -1), exact
    est[1, 0, 2] = 0.05  # run 1: relative heading off by 0.05 rad > 0.01
    v = np.array([[0.5, 0.3], [0.5, 0.3]])
    w = np.zeros((2, 2))
    state = np.array([[1.0, np.pi / 2, 0.0]] * 2)
    rec.observe(0, poses, est, v, w, state)
    assert np.allclose(rec.errors[0, 0], 0.0, atol=1e-12)
    assert rec.errors[0, 1, 2] == np.float32(0.05) and REASONS[rec.fail[0, 1]] == "heading_error"
    assert rec.fail[0, 0] == 0 and rec.in_domain[0].all() and rec.in_goal[0].all()
    v2 = v.copy()
    v2[0, 0] = 0.7  # outside the leader's envelope (and a jump of the reference)
    v2[1, 0] = 0.55  # inside the envelope, but changed by 0.05 > 0.001 since the last sample
    est[1, 0, 2] = 0.0
    rec.observe(1, poses, est, v2, w, state)
    assert REASONS[rec.fail[1, 0]] == "v_error"  # the estimate (0.5) is off by 0.2 first
    est[:, 0, 3] = v2[:, 0]
    rec.observe(2, poses, est, v2, w, state)
    assert REASONS[rec.fail[2, 0]] == "leader_inputs" and rec.fail[2, 1] == 0
    rec2 = _recorder(1, 2)
    est1 = est[1:].copy()
    rec2.observe(0, poses[1:], est1, v[1:], w[1:], state[1:])
    v3 = v[1:].copy()
    v3[0, 0] = 0.55
    est1[0, 0, 3] = 0.55
    rec2.observe(1, poses[1:], est1, v3, w[1:], state[1:])
    assert REASONS[rec2.fail[1, 0]] == "reference_change"
