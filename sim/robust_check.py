r"""EKF runs checked against a sampled-loop (robust) certificate: its assumptions per sample, its claim per run.

A sampled-loop certificate (``check-composition``'s ``sampled_loop`` block) is a claim about the loop the
robots run: the law evaluated at each camera sample on estimates and held for the period :math:`T`. It says:
*if at every sample the errors of the values the law uses are inside the stated bounds* (separation, bearing,
relative heading, leader speed and turn rate), *the leader's applied inputs are inside its envelope and the
reference's inputs change by at most* :math:`(\Delta v, \Delta\omega)` *per period, then a state in the domain*
:math:`D` *at a sample stays in* :math:`D` *and enters the robust goal* :math:`G` *(an ultimate bound), which is
invariant.* The claim is time-invariant, so it applies from any sample on.

A :class:`RobustClaim` is that certificate as data (this floor never imports the search it cross-checks). The
:class:`RobustRecorder` evaluates, at every sample of the EKF copies of a chunk, each assumption (the EKF's
estimates against the true relative state, the leader's applied inputs, the reference's change since the last
sample) and whether the true state lies in :math:`D` and in :math:`G`.

**Alarms are decided step by step.** The certificate's invariance claims are one-period claims: a state in
:math:`D` (or in :math:`G`) at sample :math:`k`, with the assumptions holding at :math:`k` and the reference's
change from :math:`k` to :math:`k+1` inside its bound, is in :math:`D` (or :math:`G`) at :math:`k+1`. Every such
step of every run is checked, whatever happens before or after it (a run that leaves :math:`D` while the
assumptions hold and breaks one later is an alarm, not a violation). A **soundness alarm** is a step that
leaves :math:`D` or :math:`G` under the assumptions. Reaching :math:`G` is not an alarm condition: the goal is
entered exponentially and the certificate bounds no reach time, so a run that has not reached :math:`G` by the
settle window (the last ``settle_window`` seconds) is counted (``missed_goal``), not alarmed.

**Statistics.** :math:`k_0` is the first sample after which *every* assumption holds to the end of the run (the
EKF starts from a prior, relative heading 0 whatever the truth, so no run satisfies the bounds from its first
sample). A run is **checked** when :math:`k_0` is within the warm-up allowance
(``MonteCarloOptions.robust_warmup``) and the state is in :math:`D` there; otherwise it is an **assumption
violation**, counted with its reason (the assumption broken last: an estimation error, the leader's inputs,
the reference's change, a non-finite state; or ``initial region``; or a simulated period that is not the
certificate's, in which case no step is checked either).

The reference's change is checked at the samples (its value at one sample against the previous one); a jump
of a piecewise-constant reference profile therefore excludes the step across it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .controllers import relative_geometry, wrap_angle
from .ekf import outputs_from_state
from .regions import BoxRegion

__all__ = ["RobustClaim", "RobustRuns", "RobustRecorder", "ERROR_NAMES", "REASONS"]

#: the estimation errors a sampled-loop certificate bounds, in the order of :attr:`RobustClaim.error_bounds`
ERROR_NAMES = ("range_error", "bearing_error", "heading_error", "v_error", "w_error")
#: why a sample breaks the assumptions (codes 1..8) or a run is not checked (9, 10); 0 is "inside"
REASONS = ("inside", *ERROR_NAMES, "leader_inputs", "reference_change", "non_finite", "initial_region",
           "sample_period")
_LEADER, _CHANGE, _NONFINITE, _INITIAL, _PERIOD = 6, 7, 8, 9, 10
_TOL = 1e-9  # float slack of the interval tests (the bounds themselves are the certificate's)


@dataclass(frozen=True)
class RobustClaim:
    """A sampled-loop certificate of one controller as data (angles in radians).

    Attributes
    ----------
    domain, goal : BoxRegion
        The certified (invariant) domain and the robust goal, in the controller's Monte Carlo coordinates.
    period : float
        The zero-order-hold period the certificate is for [s].
    error_bounds : tuple of float
        Per-sample bounds on the errors of the law's arguments, :data:`ERROR_NAMES` order [m, rad, rad, m/s, rad/s].
    leader : str
        The robot whose estimates the law uses (the controller's leader).
    leader_v : tuple of float
        ``(v_lo, v_hi)``: the leader's applied speed stays in it [m/s].
    leader_w : float
        The leader's applied ``|w|`` stays below it [rad/s].
    reference_change : tuple of float or None
        ``(dv, dw)``: the leader's inputs change by at most this between samples (a reference leader); None when
        the leader holds its inputs over the period (a follower), which the simulator does.
    source : str
        Where the claim comes from.
    """

    domain: BoxRegion
    goal: BoxRegion
    period: float
    error_bounds: tuple[float, float, float, float, float]
    leader: str
    leader_v: tuple[float, float]
    leader_w: float
    reference_change: tuple[float, float] | None = None
    source: str = ""

    def to_json(self) -> dict:
        """The claim as JSON (angles of the bounds in degrees, keys ending in ``_deg``)."""
        lo, hi = self.domain.bounding_box()
        glo, ghi = self.goal.bounding_box()
        b = self.error_bounds
        return {"domain": {"variables": list(self.domain.names), "lower": [float(x) for x in lo],
                           "upper": [float(x) for x in hi]},
                "goal": {"variables": list(self.goal.names), "lower": [float(x) for x in glo],
                         "upper": [float(x) for x in ghi]},
                "sample_period_s": self.period, "range_error_m": b[0], "bearing_error_deg": float(np.degrees(b[1])),
                "heading_error_deg": float(np.degrees(b[2])), "leader_v_error_m_s": b[3],
                "leader_w_error_rad_s": b[4], "leader": self.leader, "leader_v": list(self.leader_v),
                "leader_w": self.leader_w,
                "reference_change_per_period": None if self.reference_change is None else list(self.reference_change),
                "source": self.source}


@dataclass(frozen=True)
class RobustRuns:
    """Per EKF run of a chunk, how it fared against the claim (arrays of length ``chunk.size``).

    Attributes
    ----------
    checked : ndarray of bool
        Inside the assumptions from ``k0`` on and in the domain at ``k0``.
    reason : ndarray of int
        Index into :data:`REASONS` of why a run is not checked (0 for a checked run).
    k0 : ndarray of int
        The sample from which every assumption holds (``n_steps + 1``: never).
    left_domain, left_goal : ndarray of bool
        Some step of the run inside the assumptions left the domain / the robust goal (an alarm).
    alarm_step : ndarray of int
        The first such step's sample (-1: none).
    state_at_alarm : ndarray, shape (n, 3)
        The true relative state at that sample (NaN without an alarm).
    missed_goal : ndarray of bool
        A checked run was outside the robust goal somewhere in the settle window (counted, not an alarm).
    state_k0 : ndarray, shape (n, 3)
        The true relative state at ``k0`` (NaN when ``k0`` is past the end).
    observed : ndarray, shape (n, 5)
        The largest estimation errors from ``k0`` on (:data:`ERROR_NAMES`; NaN when ``k0`` is past the end).
    dt : float
        The simulated sample period [s].
    """

    checked: np.ndarray
    reason: np.ndarray
    k0: np.ndarray
    left_domain: np.ndarray
    left_goal: np.ndarray
    alarm_step: np.ndarray
    state_at_alarm: np.ndarray
    missed_goal: np.ndarray
    state_k0: np.ndarray
    observed: np.ndarray
    dt: float

    @property
    def alarm(self) -> np.ndarray:
        """Runs with a step inside the assumptions that left the certified domain or the robust goal."""
        return self.left_domain | self.left_goal


class RobustRecorder:
    """Records, at every sample of the EKF copies, the assumptions and the claim's sets (see the module docstring).

    Parameters
    ----------
    claim : RobustClaim
        The certificate checked.
    names : sequence of str
        Robot names in the simulator's order.
    robot : str
        The controlled robot.
    d : float
        Its controlled-point offset.
    pair : int
        Index of the (leader, robot) EKF pair in the simulator's estimates.
    n_steps : int
        Samples of the run (``n_steps + 1`` observer calls).
    n : int
        EKF copies (the observer's last ``n`` copies).
    angular : sequence of bool
        Which coordinates are angles (unwrapped about the domain's centre).
    """

    def __init__(self, claim: RobustClaim, names, robot: str, d: float, pair: int, n_steps: int, n: int, angular):
        self.claim = claim
        self.i, self.j, self.d, self.pair, self.n = names.index(claim.leader), names.index(robot), d, pair, n
        lo, hi = claim.domain.bounding_box()
        self.center = (np.asarray(lo) + np.asarray(hi)) / 2
        self.angular = list(angular)
        k = n_steps + 1
        self.fail = np.zeros((k, n), dtype=np.int8)  # REASONS code of the sample's first broken assumption
        self.jumped = np.zeros((k, n), dtype=bool)  # the reference's change from the previous sample is too large
        self.finite = np.ones((k, n), dtype=bool)
        self.in_domain = np.zeros((k, n), dtype=bool)
        self.in_goal = np.zeros((k, n), dtype=bool)
        self.states = np.full((k, n, 3), np.nan, dtype=np.float32)
        self.errors = np.zeros((k, n, 5), dtype=np.float32)
        self.bounds = np.asarray(claim.error_bounds, dtype=float) * (1 + _TOL) + _TOL
        self.prev: tuple[np.ndarray, np.ndarray] | None = None

    def observe(self, k: int, poses: np.ndarray, est: np.ndarray, v: np.ndarray, w: np.ndarray,
                state: np.ndarray) -> None:
        """One sample: ``poses``, ``est`` (EKF states ``(N, P, 5)``), ``v``, ``w`` of every copy; ``state`` the
        controller's relative state of the EKF copies (``(n, 3)``)."""
        n, i, j = self.n, self.i, self.j
        p, est_k = poses[-n:], est[-n:, self.pair]
        l_hat, _, g_hat, e_hat, v_hat, w_hat = outputs_from_state(est_k)
        l, _, g, e = relative_geometry(p[:, i], p[:, j], self.d)
        vi, wi = v[-n:, i], w[-n:, i]
        err = np.stack([np.abs(l_hat - l), np.abs(wrap_angle(g_hat - g)), np.abs(wrap_angle(e_hat - e)),
                        np.abs(v_hat - vi), np.abs(w_hat - wi)], axis=1)
        fail = np.zeros(n, dtype=np.int8)
        over = ~(err <= self.bounds)  # NaN counts as over
        for code in range(5, 0, -1):  # the first broken bound in ERROR_NAMES order wins
            fail[over[:, code - 1]] = code
        c = self.claim
        v_lo, v_hi = c.leader_v
        bad_leader = ~((vi >= v_lo - _TOL) & (vi <= v_hi + _TOL) & (np.abs(wi) <= c.leader_w + _TOL))
        fail[(fail == 0) & bad_leader] = _LEADER
        if c.reference_change is not None and self.prev is not None:
            dv, dw = c.reference_change
            jump = ~((np.abs(vi - self.prev[0]) <= dv + _TOL) & (np.abs(wi - self.prev[1]) <= dw + _TOL))
            fail[(fail == 0) & jump] = _CHANGE
            self.jumped[k] = jump
        x = state.copy()
        for a, is_angle in enumerate(self.angular):
            if is_angle:
                x[:, a] = self.center[a] + wrap_angle(x[:, a] - self.center[a])
        finite = np.isfinite(x).all(axis=1) & np.isfinite(p).all(axis=(1, 2))
        fail[~finite] = _NONFINITE
        self.finite[k] = finite
        self.prev = (vi.copy(), wi.copy())
        self.fail[k], self.errors[k], self.states[k] = fail, err, x
        self.in_domain[k], self.in_goal[k] = c.domain.contains(x), c.goal.contains(x)

    def finish(self, dt: float, warmup_steps: int, window_start: int, nonfinite: np.ndarray) -> RobustRuns:
        """Each run's verdict against the claim (``warmup_steps``: the latest admissible ``k0``; the goal is
        tested on the samples from ``window_start`` on; ``nonfinite`` runs, which the simulator froze, are
        violations)."""
        K, n = self.fail.shape
        bad = self.fail != 0
        any_bad = bad.any(axis=0)
        last_bad = K - 1 - np.argmax(bad[::-1], axis=0)
        k0 = np.where(any_bad, last_bad + 1, 0)
        reason = np.where(any_bad, self.fail[np.clip(last_bad, 0, K - 1), np.arange(n)], 0).astype(np.int8)
        late = k0 > min(warmup_steps, window_start)
        reason = np.where(late, reason, 0)
        inside_k0 = np.zeros(n, dtype=bool)
        ok = ~late
        cols = np.flatnonzero(ok)
        inside_k0[cols] = self.in_domain[k0[cols], cols]
        reason[ok & ~inside_k0] = _INITIAL
        reason[np.asarray(nonfinite, dtype=bool)] = _NONFINITE
        if abs(dt - self.claim.period) > 1e-9 * self.claim.period:
            reason[:] = _PERIOD
        checked = reason == 0
        steps = np.arange(K)[:, None]
        after = steps >= k0[None, :]
        # one step k -> k+1 inside the assumptions: they hold at k, the reference's change to k+1 is in bound
        holds = (self.fail[:-1] == 0) & ~self.jumped[1:] & self.finite[1:]
        if abs(dt - self.claim.period) > 1e-9 * self.claim.period:
            holds[:] = False  # the certificate is about another loop
        out_d = holds & self.in_domain[:-1] & ~self.in_domain[1:]
        out_g = holds & self.in_goal[:-1] & ~self.in_goal[1:]
        left, left_goal = out_d.any(axis=0), out_g.any(axis=0)
        first = np.argmax(out_d | out_g, axis=0)
        alarm_step = np.where(left | left_goal, first, -1)
        missed = checked & ~self.in_goal[window_start:].all(axis=0)
        state_k0 = np.full((n, 3), np.nan)
        observed = np.full((n, 5), np.nan)
        reach = k0 < K
        rc = np.flatnonzero(reach)
        state_k0[rc] = self.states[k0[rc], rc]
        masked = np.where(after[:, :, None], self.errors, 0.0)
        observed[rc] = masked.max(axis=0)[rc]
        state_alarm = np.full((n, 3), np.nan)
        hit = np.flatnonzero(alarm_step >= 0)
        state_alarm[hit] = self.states[alarm_step[hit], hit]
        return RobustRuns(checked, reason, k0, left, left_goal, alarm_step, state_alarm, missed, state_k0, observed,
                          dt)
