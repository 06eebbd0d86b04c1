"""The band/domain kit: the pieces every leader-following certification pipeline is built from.

A leader-following controller (SBC, SSC, SDoC) is certified in the same stages, whatever its law:

1. **scan** -- :func:`scan_band`: the numeric worst case of :math:`\\dot V = \\sin(e)\\,\\dot e` over the
   vertices of the parameter box, along the orientation error ``e`` (:class:`BandScan`);
2. **band** (the goal) -- :func:`certify_goal_band`: an exact ``angle_band`` claim between the scan's worst
   cases, backed off until the checker accepts (:func:`certify_band`);
3. **domain** -- :func:`orientation_domain` over a box search (:func:`largest_domain_box`, or a kind's own),
   each candidate proved by :func:`prove_domain` (the thin invariant band :func:`certify_domain_band`);
4. **input limits** -- :func:`certify_input_limits`: exact ``angle_bound`` claims that the law stays inside
   the robot's ``v_max``/``w_max`` on the domain (:func:`inputs_within` is the numeric prefilter);
5. **envelope** -- :func:`certify_envelope`: certified bounds on the follower's own inputs over its goal,
   what the next follower of the cascade takes as its leader's envelope.

The kinds (:mod:`verify.formation.kinds`) string these stages together; what differs between them (the
model, the box searched, extra claims such as SSC's nonsingularity, SDoC's two branches, the wording of
their verdicts) stays in the kind's module. This module knows no controller kind.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from hybrid.formation import Formation
from proofs.certificate import Certificate, Claim
from proofs.formation_claims import AngleBandData, AngleBoundData, vertices
from proofs.polynomial import Polynomial
from proofs.verdict import Verdict
from verify.exact_rounding import near
from verify.sos.certify import certify_claim

from .bands import goal_interval
from .exact import to_fraction
from .geometry import GoalSpec
from .internal import Envelope, InternalModel, OutputBox
from .vertex_scan import VertexScan, box_vertices, vertex_array

__all__ = ["DomainOptions", "Region", "BandScan", "ControllerResult", "GoalBand", "reference_envelope",
           "VertexScan", "vertex_array", "exact_min_on_vertices", "scan_band", "orientation_level", "BAND_DEN",
           "certify_band",
           "certify_goal_band", "certify_envelope", "validity_margin", "DOMAIN_BAND", "certify_domain_band",
           "robot_limits", "limited_robot", "required_orientation", "inputs_within", "largest_domain_box",
           "orientation_domain", "prove_domain", "shrink_note", "unchecked_limits_note", "domain_note",
           "certify_goal_interval", "certify_input_limits", "union_envelope", "region_level", "contains_goal",
           "leader_goals"]


#: The claims' levels and boxes are short rationals: :func:`verify.exact_rounding.near` with this denominator,
#: rounded on the side that weakens the claim (keeps the exact checker fast).
BAND_DEN = 10**6


@dataclass(frozen=True)
class DomainOptions:
    """How large a domain to ask for and how converged a goal must be.

    Attributes
    ----------
    max_e_l_fraction : float
        The largest domain ``E_l`` tried, as a fraction of the validity margin ``min(l^d - d, r2 - l^d)``.
    max_e_psi : float
        The largest domain ``E_psi`` tried [rad].
    goal_e_l, goal_e_psi : float
        ``eps_l`` [m] and ``eps_psi`` [rad] of the goal.
    orientation : float or None
        Required domain orientation bound as a fraction of pi (None: the theorems' c1 / c2 of the config).
    grid : int
        Points of the numeric scan of the orientation error over (0, pi).
    box_steps : int
        Bisection steps on the domain's output box scale.
    back_off : tuple of float
        Relative margins tried, in order, between the numeric worst case and the claimed level.
    check_input_limits : bool
        With True (default), a controller of a robot with ``v_max``/``w_max`` is certified only on a
        domain where its inputs provably stay inside them (exact ``angle_bound`` claims), so that the
        certificates hold for the saturated robot; the domain's orientation bound shrinks below the
        theorems' c1/c2 when it must (the reason says so). With False the certificates are for the
        unsaturated loop and the reason states that the limits were not checked.
    orientation_steps : int
        Orientation bounds tried between the goal's and c1/c2*pi when the input limits force the domain
        below c1/c2 (the largest-volume one that proves is kept).
    """

    max_e_l_fraction: float = 0.5
    max_e_psi: float = math.radians(30.0)
    goal_e_l: float = 0.002
    goal_e_psi: float = math.radians(0.1)
    orientation: float | None = None
    grid: int = 4_000
    box_steps: int = 10
    back_off: tuple[float, ...] = (1e-3, 1e-2, 5e-2, 0.2)
    check_input_limits: bool = True
    orientation_steps: int = 4


@dataclass(frozen=True)
class Region:
    """Output-error half-widths and the orientation level :math:`1 - \\cos e \\le \\rho`."""

    e_l: float
    e_psi: float
    rho: float

    @property
    def e_theta_bound(self) -> float:
        """The orientation error bound in radians."""
        return math.acos(1.0 - self.rho)


@dataclass(frozen=True)
class BandScan:
    """Numeric worst case of dV/dt over the parameter box's vertices, along ``e`` in (0, pi).

    ``inner`` is the largest ``|e|`` where some vertex gives dV/dt >= 0 inside the first decrease band
    (a lower bound on any goal this V can certify); ``outer`` the smallest ``|e|`` past it where that
    happens again (an upper bound on any domain). ``witness_*`` are (e, vertex index) there.
    """

    inner: float
    outer: float
    witness_inner: tuple[float, int] | None
    witness_outer: tuple[float, int] | None

    @property
    def ok(self) -> bool:
        """True when the scan shows a band of decrease (``0 <= inner < outer``)."""
        return 0 <= self.inner < self.outer


@dataclass(frozen=True)
class ControllerResult:
    """One controller's certification: verdict, reason, certified domain, goal and goal envelope.

    Attributes
    ----------
    controller, robot, kind : str
        The controller's name, its robot and its kind (``ctrl.kind``).
    verdict : Verdict
        CERTIFIED only when every certificate in ``certificates`` was accepted by the checker.
    reason : str
        Why (or, for CERTIFIED, what the certificates assume beyond the config).
    domain, goal : Region or None
        The certified invariant domain and the goal reached from it.
    envelope : Envelope or None
        Certified bounds on the follower's inputs over its goal (its followers' leader envelope).
    scans : dict
        ``name -> BandScan``: the numeric worst cases the claims were placed between.
    certificates : tuple of (str, Certificate)
        Every certificate the verdict rests on, by name.
    seconds : float
        Wall time of the certification.
    goal_interval : CertifiedInterval or None
        The goal's two-sided orientation band (:mod:`verify.formation.bands`), when certified.
    """

    controller: str
    robot: str
    kind: str
    verdict: Verdict
    reason: str
    domain: Region | None
    goal: Region | None
    envelope: Envelope | None
    scans: dict = field(default_factory=dict)  # name -> BandScan
    certificates: tuple[tuple[str, Certificate], ...] = ()
    seconds: float = 0.0
    #: the goal's two-sided orientation band (:mod:`verify.formation.bands`), when certified
    goal_interval: object | None = None


def reference_envelope(formation: Formation) -> Envelope:
    """The reference robot's input envelope: the theorems' ``V_min``, ``V_max``, ``W_max``."""
    a = formation.assumptions
    return Envelope.from_floats(a.V_min, a.V_max, a.W_max)


def exact_min_on_vertices(p: Polynomial, parameters: tuple[str, ...], box, fixed: dict[str, Fraction]) -> Fraction:
    """The smallest exact value of ``p`` over the box's vertices (the other variables at ``fixed``).

    Floats rank the vertices (one vectorised pass); the exact value is then computed only where the
    float value, within its rounding bound (``1e-10`` of the sum of the terms' magnitudes, far above the
    error of a few products per term), could still be the smallest. Same result as evaluating every vertex
    exactly, at a fraction of the cost.
    """
    verts = box_vertices(tuple(box))
    index = {q: k for k, q in enumerate(parameters)}
    values = np.zeros(len(verts))
    scale = np.zeros(len(verts))
    for mono, coeff in p.items():
        term = np.full(len(verts), float(coeff))
        for name, e in zip(p.variables, mono, strict=True):
            if e:
                term = term * (float(fixed[name]) ** e if name in fixed else verts[:, index[name]] ** e)
        values += term
        scale += np.abs(term)
    slack = 1e-10 * scale
    candidates = np.flatnonzero(values - slack <= np.min(values + slack))
    exact = vertices(box)
    return min(p.evaluate({**dict(zip(parameters, exact[k], strict=True)), **fixed}) for k in candidates)


def scan_band(model: InternalModel, grid: int) -> BandScan:
    r"""Scan dV/dt = sin(e) e' at every vertex of the parameter box (exact worst case for multilinear e').

    Parameters
    ----------
    model : InternalModel
        The internal dynamics and their parameter box.
    grid : int
        Points of the orientation error in (0, pi).

    Returns
    -------
    BandScan
        The first band of decrease (``inner``, ``outer``) and the vertices that bound it.

    Notes
    -----
    Coarse to fine, with the result of the full grid: the worst case is evaluated at every 16th grid
    point first; every vertex's ``dV/dt`` is Lipschitz in ``e`` with a constant ``L`` read off its recast
    coefficients (:math:`\sum_t |A_t(p)|\,(a_t + b_t + 1)` for the terms :math:`A_t(p)\, s^{a_t} c^{b_t}`
    of ``e'``, since :math:`|d(s^{a+1} c^b)/de| \le a + b + 1`), so the worst case between two evaluated
    points lies within ``L`` times the distance of theirs. Only the points whose sign these bounds leave
    open (near the band's ends) are evaluated, at every 4th point and then at every point; the decided
    points keep their sign by a margin far above the rounding of the products. The band's ends and their
    witness vertices are those of the full scan (:func:`scan_band_full`, the reference the tests compare).
    """
    es = np.linspace(math.pi / grid, math.pi * (1 - 1 / grid), grid)
    scan = VertexScan.of(model, model.e_dot, vertex_array(model))
    coeffs = scan.coefficients(scan.verts)  # angle monomials x vertices, for the bound and every evaluation
    lipschitz = float(np.max(np.abs(coeffs).T @ (scan.angle_exp.sum(axis=1) + 1.0)))
    worst = np.full(grid, np.nan)
    arg = np.full(grid, -1, dtype=int)

    def evaluate(idx: np.ndarray) -> None:
        idx = idx[np.isnan(worst[idx])]
        if len(idx):
            worst[idx], arg[idx] = _worst_on_vertices(scan, es[idx], coeffs)

    evaluate(np.unique(np.r_[np.arange(0, grid, 16), grid - 1]))
    for stride in (4, 1):
        open_ = np.flatnonzero(_signs(worst, es, lipschitz) == 0)  # signs neither evaluated nor bounded
        if not len(open_):
            break
        evaluate(open_[open_ % stride == 0] if stride > 1 else open_)
    good = _signs(worst, es, lipschitz) < 0
    evaluate(np.array([i for i in _witness_indices(good) if 0 <= i < grid], dtype=int))
    return _band_scan(es, good, arg)


def _witness_indices(good: np.ndarray) -> tuple[int, ...]:
    """The grid points whose argmax vertex the band reports: its two ends, or the last point without a band."""
    if not good.any():
        return (len(good) - 1,)
    i1 = int(np.argmax(good))
    rest = good[i1:]
    return i1 - 1, i1 + (int(np.argmin(rest)) if not rest.all() else len(rest))


def _band_scan(es: np.ndarray, good: np.ndarray, arg: np.ndarray) -> BandScan:
    """The first band of decrease on the grid (``good``: worst case < 0) and its witness vertices (``arg``)."""
    if not good.any():
        return BandScan(math.pi, 0.0, (float(es[-1]), int(arg[-1])), None)
    below, above = _witness_indices(good)
    inner = float(es[below]) if below >= 0 else 0.0
    outer = float(es[above]) if above < len(es) else math.pi
    w_in = (inner, int(arg[below])) if below >= 0 else None
    w_out = (outer, int(arg[above])) if above < len(es) else None
    return BandScan(inner, outer, w_in, w_out)


def _worst_on_vertices(scan: VertexScan, es: np.ndarray, coeffs: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Max over the vertices of ``max(sin(e) e'(e), sin(-e) e'(-e))`` at each ``e``, and the first vertex that
    attains it (``coeffs``: :meth:`VertexScan.coefficients` at every vertex, when already computed)."""
    worst = np.full(es.shape, -np.inf)
    arg = np.zeros(es.shape, dtype=int)
    g_pos = np.sin(es)[:, None] * scan.angle_basis(es)
    g_neg = np.sin(-es)[:, None] * scan.angle_basis(-es)
    rows = np.arange(len(es))
    if coeffs is None:
        blocks = scan.blocks(len(es))
    else:
        step = max(1, scan.BLOCK // max(len(es), 1))
        blocks = ((start, coeffs[:, start:start + step]) for start in range(0, coeffs.shape[1], step))
    with np.errstate(all="ignore"):
        for start, block in blocks:
            vals = np.maximum(g_pos @ block, g_neg @ block)
            best = vals.argmax(axis=1)
            top = vals[rows, best]
            better = top > worst
            worst = np.where(better, top, worst)
            arg = np.where(better, best + start, arg)
    return worst, arg


def _signs(worst: np.ndarray, es: np.ndarray, lipschitz: float) -> np.ndarray:
    """-1 / +1 where the worst case is known negative / non-negative (evaluated, or bounded from the nearest
    evaluated points on both sides), 0 where it is open."""
    known = np.flatnonzero(~np.isnan(worst))
    sign = np.zeros(len(es), dtype=int)
    sign[known] = np.where(worst[known] < 0, -1, 1)
    # far above the products' rounding (a few ulps of the largest term), so a bounded sign is the evaluated one
    tol = 1e-9 * (1.0 + float(np.max(np.abs(worst[known]))))
    pos = np.searchsorted(known, np.arange(len(es)))
    left = known[np.clip(pos - 1, 0, len(known) - 1)]
    right = known[np.clip(pos, 0, len(known) - 1)]
    d_left, d_right = np.abs(es - es[left]), np.abs(es[right] - es)
    upper = np.minimum(worst[left] + lipschitz * d_left, worst[right] + lipschitz * d_right)
    lower = np.maximum(worst[left] - lipschitz * d_left, worst[right] - lipschitz * d_right)
    bounded = np.isnan(worst)
    sign[bounded & (upper < -tol)] = -1
    sign[bounded & (lower > tol)] = 1
    return sign


def scan_band_full(model: InternalModel, grid: int) -> BandScan:
    """:func:`scan_band` evaluated at every grid point (the reference of the coarse-to-fine scan)."""
    es = np.linspace(math.pi / grid, math.pi * (1 - 1 / grid), grid)
    worst, arg = _worst_on_vertices(VertexScan.of(model, model.e_dot, vertex_array(model)), es)
    return _band_scan(es, worst < 0, arg)


def orientation_level(e: float) -> float:
    """The level :math:`1 - \\cos e` of the orientation error ``e``."""
    return 1.0 - math.cos(e)


def certify_band(model: InternalModel, inner: float, outer: float, back_off) -> tuple:
    """Try claimed levels between the numeric worst cases, backing off until the checker accepts.

    Parameters
    ----------
    model : InternalModel
        The internal dynamics.
    inner, outer : float
        The scan's worst cases [rad] (:class:`BandScan`): the band claimed lies strictly between them.
    back_off : sequence of float
        Relative margins tried, in order.

    Returns
    -------
    result : object or None
        The last ``angle_band`` attempt (CERTIFIED when a level was accepted).
    lo, hi : Fraction or None
        The certified goal level and the outer level it is entered from (None, None: none accepted).
    """
    last = None
    for margin in back_off:
        lo = near(orientation_level(inner) * (1 + margin) + 1e-9, BAND_DEN, up=True)
        hi = near(orientation_level(outer) * (1 - margin), BAND_DEN, up=False)
        if not 0 < lo < hi < 2:
            continue
        result = certify_claim(Claim("angle_band", model.system, AngleBandData(lo, hi, model.spec)))
        last = result
        if result.verdict is Verdict.CERTIFIED:
            return result, lo, hi
    return last, None, None


def certify_envelope(model: InternalModel, rho: Fraction, back_off) -> tuple[Envelope | None, list, str]:
    """Certified bounds on the follower's (v, w) over its goal: ``angle_bound`` claims, exact.

    Parameters
    ----------
    model : InternalModel
        The goal's internal model (its ``follower_inputs`` are bounded).
    rho : Fraction
        The goal's orientation level.
    back_off : sequence of float
        Relative pads tried on the numeric extremes.

    Returns
    -------
    envelope : Envelope or None
        ``v in [v_lo, v_hi]``, ``|w| <= w`` (None: not certified).
    certificates : list
        ``(envelope_v_max, ...)`` certificates.
    reason : str
        Why not, when ``envelope`` is None.
    """
    e_max = math.acos(1 - float(rho))
    es = np.linspace(-e_max, e_max, 2001)
    v_poly, w_poly = (model.polynomial(x) for x in model.follower_inputs)
    # the numeric guess the exact claims then prove: the recast inputs at every (angle, vertex), in blocks of
    # vertices (all 4096 vertices of a joint model at once took 2.9 GB)
    verts = vertex_array(model)
    vmin = vmax = wabs = None
    for poly, kind in ((v_poly, "v"), (w_poly, "w")):
        scan = VertexScan(poly, verts)
        basis = scan.angle_basis(es)
        lo, hi = math.inf, -math.inf
        for _, block in scan.blocks(len(es)):
            vals = basis @ block
            lo, hi = min(lo, float(vals.min())), max(hi, float(vals.max()))
        if kind == "v":
            vmin, vmax = lo, hi
        else:
            wabs = max(abs(lo), abs(hi))
    certs = []
    for margin in back_off:
        pad = margin * max(1.0, abs(vmax), wabs)
        bounds = {"v_max": (v_poly, near(vmax + pad, BAND_DEN, up=True)),
                  "v_min": (-v_poly, near(-(vmin - pad), BAND_DEN, up=True)),
                  "w_max": (w_poly, near(wabs + pad, BAND_DEN, up=True)),
                  "w_min": (-w_poly, near(wabs + pad, BAND_DEN, up=True))}
        certs = []
        failed = ""
        for name, (p, upper) in bounds.items():
            quantity = ("-" if name.endswith("_min") else "") + name[0] if model.spec is not None else None
            r = certify_claim(Claim("angle_bound", model.system,
                                    AngleBoundData(p, upper, rho, model.spec, quantity)))
            if r.verdict is not Verdict.CERTIFIED:
                failed = f"{name}: {r.reason}"
                break
            certs.append((f"envelope_{name}", r.certificate))
        if not failed:
            v_lo = -bounds["v_min"][1]
            env = Envelope(v_lo, bounds["v_max"][1], bounds["w_max"][1])
            return env, certs, ""
    return None, [], failed


def validity_margin(formation: Formation, l_d: float, d: float) -> float:
    """Room for a separation error around ``l_d``: above the offset ``d`` and below the range ``r2``."""
    return min(l_d - d, formation.sensors.r2 - l_d)


#: The domain claim is decrease on the thin band [(1 - DOMAIN_BAND) e_req, e_req] of orientation error: enough
#: for {1 - cos e <= rho_D} to be invariant (trajectories cannot cross its boundary outwards).
DOMAIN_BAND = 0.02


def certify_domain_band(model: InternalModel, e_required: float, back_off) -> tuple:
    """``angle_band`` on the thin band just inside ``1 - cos e = rho(e_required)``; ``(result, rho_D)``.

    Decrease on :math:`[(1 - \\text{DOMAIN\\_BAND})\\, e_{req}, e_{req}]` makes :math:`\\{1 - \\cos e \\le \\rho_D\\}`
    invariant. ``rho_D`` is None when no level in ``back_off`` was accepted (``result``: the last attempt).
    """
    last = None
    for margin in back_off:
        hi = near(orientation_level(e_required) * (1 - margin / 10), BAND_DEN, up=False)
        lo = near(orientation_level(e_required * (1 - DOMAIN_BAND)), BAND_DEN, up=True)
        if not 0 < lo < hi < 2:
            continue
        last = certify_claim(Claim("angle_band", model.system, AngleBandData(lo, hi, model.spec)))
        if last.verdict is Verdict.CERTIFIED:
            return last, hi
    return last, None


def robot_limits(robot) -> list[tuple[int, float]]:
    """``(input index, limit)`` for the robot's declared limits (0: v, 1: w)."""
    if robot is None:
        return []
    return [(k, lim) for k, lim in enumerate((robot.v_max, robot.w_max)) if lim is not None]


def inputs_within(model: InternalModel, e_max: float, robot, grid: int = 400) -> bool:
    """Numeric vertex scan: do the follower's |v|, |w| stay inside the robot's limits for |e| <= e_max?

    A prefilter for the exact ``angle_bound`` claims of :func:`certify_input_limits` (vertices decide
    for multilinear inputs; the grid in ``e`` is what makes it numeric).
    """
    if not robot_limits(robot):
        return True
    es = np.linspace(-e_max, e_max, grid)
    verts = vertex_array(model)
    scans = [VertexScan.of(model, x, verts) for x in model.follower_inputs]
    scale_scan = None if model.input_scale is None else VertexScan.of(model, model.input_scale, verts)
    factors = [s.angle_basis(es) for s in scans]
    scale_factor = None if scale_scan is None else scale_scan.angle_basis(es)
    limits = robot_limits(robot)
    with np.errstate(all="ignore"):
        for (_, block), *others in zip(scans[0].blocks(len(es)), *(s.blocks(len(es)) for s in scans[1:]),
                                       *([scale_scan.blocks(len(es))] if scale_scan is not None else []),
                                       strict=True):
            blocks = [block] + [b for _, b in others]
            scale = 1.0
            if scale_factor is not None:
                scale = scale_factor @ blocks[-1]
                if not np.all(scale > 0):
                    return False
            for k, limit in limits:
                if np.abs((factors[k] @ blocks[k]) / scale).max() > limit:
                    return False
    return True


def largest_domain_box(make_model, e_l_max: float, e_psi_max: float, e_required: float,
                       steps: int, grid: int, robot=None, memo: dict | None = None):
    """Bisect the scale of the output box so the scan still shows decrease out to ``e_required``.

    With ``robot`` given, the box must also keep the follower's inputs inside the robot's limits.
    Returns ``(scale, box, model, scan)`` for the largest scale found, or None.
    """
    best = None
    lo, hi = 0.0, 1.0
    if robot is not None:
        # fail fast: if even the smallest box tried needs more than the limits, no box will do
        tiny = 0.5 ** steps
        model = make_model(OutputBox(near(e_l_max * tiny, BAND_DEN, up=False),
                                     near(e_psi_max * tiny, BAND_DEN, up=False)))
        if not inputs_within(model, e_required, robot):
            return None
    for step in range(steps + 1):
        scale = hi if step == 0 else 0.5 * (lo + hi)
        box = OutputBox(near(e_l_max * scale, BAND_DEN, up=False), near(e_psi_max * scale, BAND_DEN, up=False))
        if memo is not None and box in memo:
            model, scan = memo[box]  # the scan does not depend on e_required: reuse it across orientations
        else:
            model = make_model(box)
            scan = scan_band(model, min(grid, 500))  # coarse: the exact check decides afterwards
            if memo is not None:
                memo[box] = (model, scan)
        inside = e_required * (1 - 1.5 * DOMAIN_BAND) > scan.inner and scan.outer > e_required * (1 + DOMAIN_BAND)
        if scan.ok and inside and inputs_within(model, e_required, robot):
            best = (scale, box, model, scan)
            if step == 0:
                break
            lo = scale
        else:
            hi = scale
    return best


def orientation_domain(search, prove, e_required: float, e_goal: float, may_shrink: bool, steps: int):
    """The domain at orientation bound ``e_required``, or (``may_shrink``) the largest one below it.

    ``search(e) -> (scale, ..., scan) | None`` finds an output box numerically (``scale``: its size as a
    fraction of the largest tried; inputs inside the limits when they are checked) and
    ``prove(e, made) -> ((region, certificates) | None, reason)`` certifies it exactly. Input limits can
    force the orientation bound below the theorems' c*pi; then ``steps`` bounds between the goal's
    ``e_goal`` (the domain must contain the goal) and ``e_required`` are searched and proved in order
    of the domain's volume, :math:`\text{scale}^2 e` (a thin box at a wide angle is as useless to a
    prepares relation as a wide box at a thin one). Returns ``((proved, scan) | None, e, reason)``.
    """
    why = ""

    def attempt(e, made):
        nonlocal why
        if made is None:
            return None
        proved, reason = prove(e, made)
        if proved is None:
            why = reason
            return None
        return proved, made[-1]

    best = attempt(e_required, search(e_required))
    if best is not None or not may_shrink:
        return best, e_required, why
    lo = e_goal * 1.02
    if lo >= e_required:
        return None, e_required, why
    ladder = [lo + (e_required - lo) * k / steps for k in range(steps - 1, -1, -1)]
    found = [(e, made) for e in ladder if (made := search(e)) is not None]
    for e, made in sorted(found, key=lambda em: -(em[1][0] ** 2) * em[0]):
        got = attempt(e, made)
        if got is not None:
            return got, e, ""
    why = (f"no domain between the goal's |e| <= {math.degrees(e_goal):.1f} deg and c*pi = "
           f"{math.degrees(e_required):.1f} deg keeps the inputs inside the robot's limits"
           + (f" ({why})" if why else ""))
    return None, e_required, why


def shrink_note(robot, name: str, e_dom: float, e_required: float) -> str:
    """The reason a domain below the theorems' ``name``*pi (c1, c2) carries: the robot's limits forced it."""
    return (f"orientation domain |e| <= {math.degrees(e_dom):.1f} deg < {name}*pi = "
            f"{math.degrees(e_required):.1f} deg: the largest-volume domain found that keeps {robot.name}'s "
            f"inputs inside v_max={robot.v_max}, w_max={robot.w_max} (certified)")



def certify_goal_interval(model: InternalModel, scan: BandScan, certs: list):
    """The goal's two-sided band (certificate ``goal_interval`` appended to ``certs``), or None.

    Parameters
    ----------
    model : InternalModel
        The goal's internal model.
    scan : BandScan
        Its symmetric scan (the window the two ends are searched in).
    certs : list
        ``(name, certificate)`` pairs; the ``goal_interval`` certificate is appended when certified.

    Returns
    -------
    CertifiedInterval or None
    """
    interval, _ = goal_interval(model, scan.inner, scan.outer)
    if interval is not None:
        certs.append(("goal_interval", interval.certificate))
    return interval


def unchecked_limits_note(robot) -> str:
    """The reason a certificate of the unsaturated loop carries (empty when the robot declares no limits)."""
    if robot.v_max is None and robot.w_max is None:
        return ""
    return (f"certified for the unsaturated loop: {robot.name}'s input limits (v_max={robot.v_max}, "
            f"w_max={robot.w_max}) are not checked (use --check-input-limits)")


def certify_input_limits(robot, model: InternalModel, rho: Fraction) -> tuple[list, str]:
    r"""Exact ``angle_bound`` claims that the follower's inputs stay inside the robot's limits on the domain.

    Why this makes the certificates hold for the saturated robot: on the closed domain the unsaturated
    law never reaches a limit, so the saturated and the unsaturated vector fields agree there; the domain
    is invariant for the latter, hence for the former, and the goal claims are reached inside it.
    With a positive ``model.input_scale`` :math:`D` (SSC: the inputs are :math:`N/D`), :math:`|N/D| \le u`
    is claimed as :math:`\pm N - u D \le 0`. Returns (certificates, reason).
    """
    if not robot_limits(robot):
        return [], ""
    scaled = model.input_scale is not None
    scale = model.polynomial(model.input_scale) if scaled else None
    checks = []
    for k, limit in robot_limits(robot):
        p = model.polynomial(model.follower_inputs[k])
        name = ("v", "w")[k]
        bound = to_fraction(limit)
        for q, tag in ((p, "max"), (-p, "min")):
            if scaled:
                checks.append((f"limit_{name}_{tag}", q - scale * Polynomial.constant(q.variables, bound),
                               Fraction(0), limit, None))
            else:
                checks.append((f"limit_{name}_{tag}", q, bound, limit, ("-" if tag == "min" else "") + name))
    spec = model.spec
    if spec is not None:  # the limit claims name the robot's limits they are about
        spec = dataclasses.replace(spec, v_max=None if robot.v_max is None else to_fraction(robot.v_max),
                                   w_max=None if robot.w_max is None else to_fraction(robot.w_max))
    certs = []
    for name, p, upper, limit, quantity in checks:
        data = AngleBoundData(p, upper, rho, spec, quantity) if spec is not None and quantity else \
            AngleBoundData(p, upper, rho)
        r = certify_claim(Claim("angle_bound", model.system, data))
        if r.verdict is not Verdict.CERTIFIED:
            which = "speed" if "_v_" in name else "turn rate"
            return [], f"the domain needs a {which} beyond the robot's limit {limit:g}: {r.reason[:120]}"
        certs.append((name, r.certificate))
    return certs, ""


def union_envelope(envs: list[Envelope]) -> Envelope:
    """The smallest envelope containing every one of ``envs`` (a robot's whole palette)."""
    return Envelope(min(e.v_lo for e in envs), max(e.v_hi for e in envs), max(e.w for e in envs))


@dataclass(frozen=True)
class GoalBand:
    """The goal stage of a pipeline: the goal model's scan and its certified band (when one is).

    Attributes
    ----------
    scan : BandScan
        The numeric worst case over the goal's parameter box.
    result : object or None
        The last ``angle_band`` attempt (its ``reason`` says why none was accepted), None when the scan
        showed no band or no level was admissible.
    rho : Fraction or None
        The certified goal level :math:`\\rho_G` (None: not certified).
    rho_outer : Fraction or None
        The outer level the band is entered from (a domain's level must not exceed it).
    """

    scan: BandScan
    result: object | None
    rho: Fraction | None
    rho_outer: Fraction | None

    @property
    def unbounded(self) -> bool:
        """True when the scan shows no orientation band at all (the kind reports REFUTED)."""
        return not self.scan.ok


def certify_goal_band(model: InternalModel, options: DomainOptions) -> GoalBand:
    """Scan the goal model and certify its band (stages 1 and 2 of the module docstring).

    Parameters
    ----------
    model : InternalModel
        The internal dynamics with converged outputs (the goal's output box).
    options : DomainOptions
        ``grid`` (the scan) and ``back_off`` (the levels tried).

    Returns
    -------
    GoalBand
    """
    scan = scan_band(model, options.grid)
    if not scan.ok:
        return GoalBand(scan, None, None, None)
    result, rho, rho_outer = certify_band(model, scan.inner, scan.outer, options.back_off)
    return GoalBand(scan, result, rho, rho_outer)


def limited_robot(formation: Formation, robot_name: str, options: DomainOptions):
    """The robot whose input limits the certificates must respect, or None (none declared, or not checked)."""
    robot = formation.robot(robot_name)
    return robot if options.check_input_limits and robot_limits(robot) else None


def required_orientation(formation: Formation, options: DomainOptions, constant: str) -> float:
    """The domain's orientation bound [rad]: ``options.orientation`` or the theorems' ``constant`` (c1, c2) times pi."""
    c = options.orientation if options.orientation is not None else getattr(formation.assumptions, constant)
    return c * math.pi


def prove_domain(model: InternalModel, e_required: float, rho_outer: Fraction, options: DomainOptions, limited,
                 extra=None) -> tuple[Fraction | None, list, str]:
    """Prove one candidate domain exactly (stages 3 and 4): its invariant band, extra claims, input limits.

    Parameters
    ----------
    model : InternalModel
        The candidate domain's internal model.
    e_required : float
        The orientation bound [rad] the domain is asked for.
    rho_outer : Fraction
        The goal band's outer level: a domain level above it is not entered into the goal.
    options : DomainOptions
        ``back_off`` for the levels tried.
    limited : Robot or None
        The robot whose input limits are proved on the domain (:func:`limited_robot`).
    extra : callable or None
        ``extra() -> (certificates, reason)``: the kind's own claims on the domain (SSC: nonsingularity),
        proved after the band and before the limits; a non-empty ``reason`` rejects the candidate.

    Returns
    -------
    rho_D : Fraction or None
        The certified domain level (None: not proved, see ``reason``).
    certificates : list
        ``(name, certificate)``: ``domain``, the extra ones, then the ``limit_*`` ones.
    reason : str
    """
    dom_res, rho_d = certify_domain_band(model, e_required, options.back_off)
    if rho_d is None or rho_d > rho_outer:
        return None, [], f"domain: {dom_res.reason if dom_res else 'no admissible level'}"
    proved = [("domain", dom_res.certificate)]
    if extra is not None:
        more, why = extra()
        if why:
            return None, [], why
        proved += more
    if limited is not None:
        limit_certs, why = certify_input_limits(limited, model, rho_d)
        if why:
            return None, [], why
        proved += limit_certs
    return rho_d, proved, ""


def domain_note(robot, options: DomainOptions, e_dom: float, e_required: float, constant: str) -> str:
    """The note a certified domain carries: unchecked limits, or the shrink below ``constant``*pi."""
    note = unchecked_limits_note(robot) if not options.check_input_limits else ""
    if e_dom < e_required:
        note = shrink_note(robot, constant, e_dom, e_required)
    return note


def region_level(region: Region) -> Fraction:
    """The region's orientation level as the short rational the inclusion claims state (grid 1e-9)."""
    return Fraction(region.rho).limit_denominator(10**9)


def contains_goal(domain: Region | None, goal: Region | None) -> bool:
    """A certified domain must contain its own goal (output half-widths and orientation level, same side)."""
    if domain is None or goal is None:
        return False
    if getattr(domain, "side", None) != getattr(goal, "side", None):
        return False
    return domain.e_l >= goal.e_l and domain.e_psi >= goal.e_psi and domain.rho >= goal.rho


def leader_goals(results: dict[str, ControllerResult]) -> dict[str, GoalSpec]:
    """Controller name -> its certified goal as half-widths (the pose enclosures of :mod:`.geometry` use them)."""
    return {name: GoalSpec(r.goal.e_l, r.goal.e_psi, r.goal.e_theta_bound)
            for name, r in results.items() if r.goal is not None}
