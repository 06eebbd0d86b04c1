"""Switched stability of a formation's modes (issue 4, section 4): Section 3.2 of the paper, checked.

Three pure functions, each returning a frozen result that records how it was produced:

* :func:`test_candidate_18` -- the paper's candidate (18),
  :math:`V_k = \\tfrac12[(l_{ik}^d - l_{ik})^2 + (l_{jk}^d - l_{jk})^2 + (\\theta_i - \\theta_k)^2]`
  for a follower ``k`` whose desired-mode controller is :math:`S_{ik}S_{jk}C`, tested in every mode
  in which ``k`` runs a leader-following law (SBC or SSC), with the leaders at their equilibrium
  (:math:`V_{12} = 0`: desired relative poses, all headings equal to the reference heading). A mode is
  REFUTED only by a witness whose :math:`\\dot V > 0` is proved with interval arithmetic
  (``mpmath.iv``) at a rational point; otherwise it is INCONCLUSIVE ("no counterexample found").
  The V4 claim of Section 3.2 (:math:`e_4\\dot e_4 \\le 0` in the SBC modes) is tested separately.
* :func:`common_lyapunov_search` -- first decides whether the modes share the desired equilibrium
  :math:`x^*` (each mode's vector field at :math:`x^*`, enclosed by intervals); if some mode moves
  :math:`x^*` no common Lyapunov function with its minimum at :math:`x^*` can exist (a Lyapunov
  function decreasing along that mode would have to decrease from its minimum): REFUTED, with one
  :class:`NonExistenceWitness` per such mode (:func:`recheck_nonexistence` re-evaluates it), and the
  polynomial search is skipped. Otherwise it searches a common SOS Lyapunov function of degree 2, then 4,
  on the *exact polynomial recast* of the modes (:func:`.polynomial_search.polynomial_search`; SSC modes of the
  follower, states ``e_ik, e_jk, s, c`` with ``s^2 + c^2 = 1``, on the region :class:`SosRegion`): a numeric V
  search, then multipliers for the fixed rational V, and CERTIFIED only if
  :func:`proofs.checker.check_certificate` accepts the ``common_lyapunov`` certificate and the two
  ``inclusion`` certificates of the sector it uses. An infeasible search is reported as "none found at
  degrees ..." (not a proof of non-existence); a mode with gain ``k <= 0`` is unstable (exactly
  ``e' = -k e``), which proves non-existence. The common quadratic Lyapunov function for the *linear
  parts* (Jacobians at :math:`x^*`, :func:`verify.lmi.common_quadratic_lyapunov`) is still reported.
* :func:`dwell_time` -- multiple quadratic Lyapunov functions :math:`V_q = x^T P_q x` from exact
  rational Lyapunov equations for the Jacobians at :math:`x^*`, decay rates :math:`\\lambda_q` and the
  ratio :math:`\\mu` proved by exact :math:`LDL^T` tests (in coordinates with ``e_theta`` weighted by a
  scale chosen from a grid); any dwell time :math:`\\tau > \\ln\\mu/\\lambda`
  makes the *linearised* switched system :math:`\\dot x = A_{\\sigma(t)} x` exponentially stable.
  This is a LOCAL statement about the linearisation (the affine offsets :math:`f_q(x^*)` of modes
  that do not share :math:`x^*` are dropped; they are reported).

Polynomial recast (SSC modes). With the leaders at equilibrium (headings 0, ``w = 0``) and seen from a
frame moving with them, the follower's point ``P`` obeys ``rho_i . P' = l_ik l_ik'`` and
``B . P' = l_ik l_ik' - l_jk l_jk'`` (``rho_i = P - C_i``, ``B = C_j - C_i``, exact rationals from the
config). An SSC with gain ``k`` makes ``l' = k (l^d - l)`` exactly, so ``P' = k G(e)`` with ``G`` the
same rational-algebraic function of ``e = (e_ik, e_jk)`` in every SSC mode, and by the kinematics (1)
``e_theta' = -((v + P'_x) sin e_theta + P'_y cos e_theta) / d``. The claim replaces ``G(e)`` by parameters
``g = (g_x, g_y)`` in the sector ``|g| <= K |e|`` (a region hypothesis), which two ``inclusion``
certificates prove for the true ``G`` on the disc; ``dV/dt`` is affine in ``v``, so the claim lists each
mode at both end speeds (that covers every ``v(t)`` in ``[V_min, V_max]``). The recast is compared with
the derived laws' field (:func:`.geometry.mode_field`) at random points; a mismatch makes the search INCONCLUSIVE.

Coordinates. Everything is evaluated in the reference robot's frame (reference robot at the origin with
heading 0; the problem is invariant under SE(2)). The follower is parametrised relative to its first
SSC leader ``i``: ``l_ik``, ``psi_ik`` and ``e_theta = theta_i - theta_k``; the shared error
coordinates of :func:`common_lyapunov_search` and :func:`dwell_time` are
``x = (l_ik^d - l_ik, l_jk^d - l_jk, theta_i - theta_k)`` with the follower's point on the SSC's side.
Rates are computed from the unicycle model (1) and the control laws *derived* in
:mod:`hybrid.kinematics`; ``l' = (P_k - C_i).(P_k' - C_i')/l`` is plain geometry, so the claimed linear
closed-loop dynamics (5), (8) are not assumed anywhere.

Package layout (one subject per module): :mod:`.results` (the frozen results, :func:`to_json`),
:mod:`.backends` (float, CasADi, interval and dual-interval arithmetic), :mod:`.problem` (one follower's
switched system), :mod:`.geometry` (follower geometry and rates for any backend), :mod:`.enclosures`
(interval enclosures, Jacobians at x*), :mod:`.candidate18`, :mod:`.common_lyapunov` with
:mod:`.recast` (the exact SSC recast) and :mod:`.polynomial_search` (the SOS V search), :mod:`.dwell_time`.
"""

from .backends import IV_PREC
from .candidate18 import test_candidate_18
from .common_lyapunov import common_lyapunov_search, recheck_nonexistence
from .dwell_time import DEFAULT_SCALES, dwell_time
from .enclosures import evaluate_point, mode_jacobian, ssc_goal_error
from .polynomial_search import v_search
from .problem import eq19_bearing, follower_problem
from .recast import SOS_PARAMS, SOS_STATES, mode_fields, ssc_recast
from .results import (
    COORDS,
    QUANTITIES,
    Candidate18Result,
    CommonLyapunovResult,
    DecreaseWitness,
    DwellTimeResult,
    ModeLyapunov,
    ModeOffset,
    ModeTest,
    NonExistenceWitness,
    SearchBox,
    SearchOptions,
    SosAttempt,
    SosRegion,
    to_json,
)

__all__ = [
    "SearchBox", "SearchOptions", "DecreaseWitness", "ModeTest", "Candidate18Result", "ModeOffset",
    "CommonLyapunovResult", "ModeLyapunov", "DwellTimeResult", "test_candidate_18", "common_lyapunov_search",
    "dwell_time", "evaluate_point", "ssc_goal_error", "mode_jacobian", "to_json", "QUANTITIES", "SosRegion",
    "NonExistenceWitness", "SosAttempt", "recheck_nonexistence",
    # also importable (were module-level names of the single-file module)
    "IV_PREC", "COORDS", "DEFAULT_SCALES", "SOS_STATES", "SOS_PARAMS", "follower_problem", "eq19_bearing",
    "ssc_recast", "mode_fields", "v_search",
]
