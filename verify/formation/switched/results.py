"""Results of the switched-stability checks: frozen records of what was decided and how.

Every result of :mod:`verify.formation.switched` is one of these dataclasses; :func:`to_json` turns any of
them into JSON-ready data (Fractions as ``"p/q"`` strings, verdicts as their values).
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass
from fractions import Fraction

from proofs.verdict import Verdict, Witness

QUANTITIES = ("dV/dt", "e_ik*de_ik/dt", "e_jk*de_jk/dt")


@dataclass(frozen=True)
class SearchBox:
    """Half-widths of the neighbourhood searched, around the desired formation point.

    ``l`` [m] for ``l_ik``, ``psi`` [rad] for ``psi_ik``, ``e_theta`` [rad]; ``fixed`` pins coordinates
    (names ``l``, ``psi``, ``e_theta``, ``v``, ``w``) to exact values, e.g. the slice ``{"l": l^d,
    "e_theta": 0}``. ``w_zero``: straight-line reference (``w = 0``); otherwise ``w`` ranges over
    ``[-W_max, W_max]``.
    """

    l: float = 0.2
    psi: float = 0.3
    e_theta: float = 0.2
    fixed: tuple[tuple[str, Fraction], ...] = ()
    w_zero: bool = True


@dataclass(frozen=True)
class SearchOptions:
    starts: int = 12
    seed: int = 0
    max_iterations: int = 200
    denominator: int = 10**6  # rational rounding of optimiser points


@dataclass(frozen=True)
class DecreaseWitness:
    """A point where the tested rate is positive, proved by interval arithmetic.

    ``point``: exact coordinates (``l``, ``psi``, ``e_theta`` of the follower w.r.t. its first leader,
    reference inputs ``v``, ``w``; radians). ``poses``: ``(robot, (x, y, theta))`` as floats (the
    reference robot at the origin, leaders at their equilibrium). ``enclosure``: interval of the rate
    at ``point`` (outward-rounded to floats); ``proved`` iff its lower end is positive.
    """

    mode: str
    quantity: str  # one of QUANTITIES
    point: tuple[tuple[str, Fraction], ...]
    poses: tuple[tuple[str, tuple[float, float, float]], ...]
    value: float
    enclosure: tuple[float, float]
    proved: bool
    V: float
    errors: tuple[tuple[str, float], ...]  # e_ik, e_jk, e_theta at the point
    witness: Witness


@dataclass(frozen=True)
class ModeTest:
    """Decision of one claim in one mode; ``max_found`` is the best float value the search reached."""

    mode: str
    controller: str
    quantity: str
    verdict: Verdict
    witness: DecreaseWitness | None
    max_found: float | None
    box: SearchBox
    reason: str
    starts: int
    seed: int
    seconds: float


@dataclass(frozen=True)
class Candidate18Result:
    follower: str
    leaders: tuple[str, str]
    desired_mode: str
    psi_d_eq19: float | None  # (19) for the SBC of the follower w.r.t. leader i (None if not applicable)
    psi_d_config: float | None
    used_eq19: bool
    modes: tuple[ModeTest, ...]  # V_k in every leader-following mode
    #: the V4 claim: e * de/dt <= 0 for the separation the SBC does not control (e4 = e_jk in q1, e1 in q2)
    v4_claim: tuple[ModeTest, ...]
    #: mode -> enclosure of that uncontrolled SSC separation error at the SBC's goal (w = 0, e_theta = 0)
    goal_errors: tuple[tuple[str, tuple[float, float]], ...]
    skipped_modes: tuple[tuple[str, str], ...]  # (mode, why)
    solver: str = "casadi/ipopt multi-start + mpmath.iv re-evaluation"
    seconds: float = 0.0


@dataclass(frozen=True)
class ModeOffset:
    """The mode's vector field in shared error coordinates at the desired point x* (intervals)."""

    mode: str
    controller: str
    offset: tuple[tuple[float, float], ...]
    moves_equilibrium: bool  # some component's enclosure excludes 0 (proved)


@dataclass(frozen=True)
class CommonLyapunovResult:
    """``verdict`` is about a common Lyapunov function of the nonlinear modes with minimum at x*.

    REFUTED when some mode provably moves x* (``offsets``); the linear-part search is recorded in
    ``linear_parts`` (degree -> (Verdict, reason)); CERTIFIED only via the exact checker.
    """

    verdict: Verdict
    reason: str
    shared_equilibrium: bool
    offsets: tuple[ModeOffset, ...]
    goal_errors: tuple[tuple[str, tuple[float, float]], ...]
    linear_parts: tuple[tuple[int, str, str], ...]  # (degree, verdict value, reason)
    P: tuple[tuple[Fraction, ...], ...] | None
    v: Fraction
    coordinates: tuple[str, ...]
    solver: str
    seconds: float
    # ---- issue 4 section 4: the polynomial (exact recast) search; fields added, old ones unchanged
    nonexistence: tuple[NonExistenceWitness, ...] = ()
    polynomial_search: tuple[SosAttempt, ...] = ()  # one entry per degree tried
    polynomial_verdict: str = ""  # certified / inconclusive / skipped (the verdict of the recast search)
    polynomial_reason: str = ""
    region: SosRegion | None = None
    polynomial_coordinates: tuple[str, ...] = ()
    V: str | None = None  # the certified common V (sympy text), if any
    certificate: dict | None = None  # formcert-certificate/1 JSON of the common_lyapunov claim
    side_certificates: tuple[dict, ...] = ()  # the two inclusion (sector) certificates
    sector_K: Fraction | None = None
    recast_residual: float | None = None  # recast vs the derived laws (float spot check)
    produced_by: str = ""


@dataclass(frozen=True)
class ModeLyapunov:
    """``V_q = x^T P x`` with ``a I <= P <= b I`` and ``dV_q/dt <= -c |x|^2`` (all proved exactly)."""

    mode: str
    P: tuple[tuple[Fraction, ...], ...]
    a: Fraction
    b: Fraction
    c: Fraction
    rate: Fraction  # lambda_q = c / b
    A_mid: tuple[tuple[float, ...], ...]
    eigenvalues: tuple[complex, ...]  # float, informative only


@dataclass(frozen=True)
class DwellTimeResult:
    """Minimum dwell time of the linearised switched system (LOCAL; see the module docstring).

    ``verdict`` is :attr:`Verdict.LINEARISED` when the bound is proved (never CERTIFIED: the modes' offsets
    :math:`f_q(x^*)` are dropped and no certificate file carries it), INCONCLUSIVE otherwise.
    """

    verdict: Verdict
    tau: float | None  # proved upper bound of ln(mu)/lambda; any dwell time > tau works
    mu: Fraction | None
    rate: Fraction | None  # lambda = min_q lambda_q
    modes: tuple[ModeLyapunov, ...]
    v_range: tuple[Fraction, Fraction]
    offsets: tuple[ModeOffset, ...]
    reason: str
    statement: str
    scale: Fraction | None  # weight s of e_theta in the coordinates of the V_q
    seconds: float
    #: which Lyapunov functions the bound uses (issue 4 section 4 asks; added field, old ones unchanged)
    lyapunov_functions: str = ("quadratic V_q = x^T P_q x from exact Lyapunov equations of the Jacobians at x* "
                               "(linearisation only); the polynomial (degree 2/4) per-mode functions of "
                               "common_lyapunov_search are not used")


def to_json(result: object) -> object:
    """A JSON-ready view of any result of this module (Fractions as ``"p/q"`` strings, verdicts as values)."""
    if dataclasses.is_dataclass(result) and not isinstance(result, type):
        return {f.name: to_json(getattr(result, f.name)) for f in dataclasses.fields(result)}
    if isinstance(result, Fraction):
        return str(result)
    if isinstance(result, enum.Enum):
        return result.value
    if isinstance(result, complex):
        return [result.real, result.imag]
    if isinstance(result, tuple | list):
        return [to_json(x) for x in result]
    return result


COORDS = ("e_ik", "e_jk", "e_theta")


# ================================================================================================ polynomial search
@dataclass(frozen=True)
class SosRegion:
    """Region of the polynomial common-Lyapunov search, around the desired point x*.

    ``e_l``: radius [m] of the disc ``e_ik^2 + e_jk^2 <= e_l^2``; ``cos_min``: ``cos e_theta >= cos_min``
    (``|e_theta| <= acos(cos_min)``). Both are exact rationals; the claim is stated on this region.
    """

    e_l: Fraction = Fraction(1, 20)
    cos_min: Fraction = Fraction(49, 50)  # |e_theta| <= 0.2003 rad


@dataclass(frozen=True)
class NonExistenceWitness:
    """Proof that no common Lyapunov function with its minimum at x* exists: ``mode`` moves x*.

    ``x_star`` is the desired point (exact, shared errors); ``field_at_x_star`` the interval enclosure of
    ``f_mode(x*)`` (``IV_PREC`` bits; component ``component`` excludes 0), re-evaluable with
    :func:`recheck_nonexistence`. ``mode_equilibrium``: the mode's own equilibrium in shared errors (its
    SBC goal: ``e_ik``, ``e_jk``, ``e_theta`` enclosures) when the mode runs an SBC, else None.
    """

    mode: str
    controller: str
    v: Fraction
    x_star: tuple[Fraction, ...]
    field_at_x_star: tuple[tuple[float, float], ...]
    component: str
    mode_equilibrium: tuple[tuple[float, float], ...] | None
    desired_mode: str
    argument: str
    #: "moves_equilibrium" (f_mode(x*) != 0, the fields above) or "unstable_mode" (exact recast: gain <= 0)
    kind: str = "moves_equilibrium"


@dataclass(frozen=True)
class SosAttempt:
    """One degree of the polynomial common-Lyapunov search: how it was produced and what the checker said."""

    degree: int
    status: str  # "certified" | "infeasible" | "inconclusive" | "skipped" | "not needed"
    reason: str
    solver: str = ""
    solver_statuses: tuple[str, ...] = ()
    search_margin: float | None = None  # the decrease margin t of the V search (float, informative)
    check_valid: bool | None = None  # proofs.checker.check_certificate on the common_lyapunov certificate
    check_reason: str = ""
    seconds: float = 0.0
