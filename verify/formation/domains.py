"""Each controller's certified domain and goal, follower by follower (a cascade over the graph).

For a leader-following controller the state is (output errors, orientation error ``e``). Its

* **domain** is :math:`D = \\{|e_l| \\le E_l, |e_\\psi| \\le E_\\psi, 1 - \\cos e \\le \\rho_D\\}` and its
* **goal** is :math:`G = \\{|e_l| \\le \\varepsilon_l, |e_\\psi| \\le \\varepsilon_\\psi, 1 - \\cos e \\le \\rho_G\\}`.

The outputs decay exactly and monotonically (``eq5``/``eq8`` of ``verify derive``), so the output
boxes are invariant and the small one is reached in finite time. Two exact ``angle_band``
certificates settle the orientation: with outputs in the large box, :math:`\\{1-\\cos e \\le \\rho_D\\}`
is invariant (``domain``); with outputs in the small box, every trajectory from it enters
:math:`\\{1 - \\cos e \\le \\rho_G\\}` in finite time and stays (``goal``). Both hold for every
time-varying leader input inside the leader's envelope: the theorems' bounds for the reference
robot, or the envelope certified (``angle_bound``) for a leader that is itself a follower in its goal.

Cascade assumption (the paper's "R2 has already reached its equilibrium point"): a follower's
certificates use its leaders' *goal* envelopes, so an n-robot formation is certified follower by
follower and the cost is linear in the number of followers.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from hybrid.formation import SBC, SSC, Formation
from proofs.certificate import Certificate, Claim
from proofs.formation_claims import AngleBandData, AngleBoundData, vertices
from proofs.verdict import Verdict
from verify.sos.certify import certify_claim

from .exact import to_fraction
from .internal import Envelope, InternalModel, OutputBox, sbc_internal_model, sbc_joint_model

__all__ = ["DomainOptions", "Region", "BandScan", "ControllerResult", "scan_band", "certify_sbc",
           "certify_controllers", "reference_envelope"]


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
        The certificates are for the unsaturated closed loop. With True, a controller of a robot with
        ``v_max``/``w_max`` is certified only if its inputs provably stay inside them on the domain;
        with False (default) the result's reason states that the limits were not checked.
    """

    max_e_l_fraction: float = 0.5
    max_e_psi: float = math.radians(30.0)
    goal_e_l: float = 0.01
    goal_e_psi: float = math.radians(0.5)
    orientation: float | None = None
    grid: int = 4_000
    box_steps: int = 10
    back_off: tuple[float, ...] = (1e-3, 1e-2, 5e-2, 0.2)
    check_input_limits: bool = False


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
        return 0 <= self.inner < self.outer


@dataclass(frozen=True)
class ControllerResult:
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


def reference_envelope(formation: Formation) -> Envelope:
    a = formation.assumptions
    return Envelope.from_floats(a.V_min, a.V_max, a.W_max)


def scan_band(model: InternalModel, grid: int) -> BandScan:
    """Scan dV/dt = sin(e) e' at every vertex of the parameter box (exact worst case for multilinear e')."""
    f = model.e_dot_numeric()
    es = np.linspace(math.pi / grid, math.pi * (1 - 1 / grid), grid)
    verts = np.array([[float(x) for x in v] for v in vertices(model.box)])
    worst = np.full(es.shape, -np.inf)
    arg = np.zeros(es.shape, dtype=int)
    block = max(1, 2_000_000 // grid)  # vertices per vectorised block (memory bound)
    for start in range(0, len(verts), block):
        part = verts[start:start + block]
        cols = [part[:, k][None, :] for k in range(part.shape[1])]
        with np.errstate(all="ignore"):
            pos = np.sin(es)[:, None] * f(es[:, None], *cols)
            neg = np.sin(-es)[:, None] * f(-es[:, None], *cols)
        vals = np.broadcast_to(np.maximum(pos, neg), (len(es), len(part)))
        best = vals.argmax(axis=1)
        top = vals[np.arange(len(es)), best]
        better = top > worst
        worst = np.where(better, top, worst)
        arg = np.where(better, best + start, arg)
    good = worst < 0
    if not good.any():
        return BandScan(math.pi, 0.0, (float(es[-1]), int(arg[-1])), None)
    i1 = int(np.argmax(good))
    rest = good[i1:]
    i2 = i1 + (int(np.argmin(rest)) if not rest.all() else len(rest))
    inner = float(es[i1 - 1]) if i1 > 0 else 0.0
    outer = float(es[i2]) if i2 < len(es) else math.pi
    w_in = (inner, int(arg[i1 - 1])) if i1 > 0 else None
    w_out = (outer, int(arg[i2])) if i2 < len(es) else None
    return BandScan(inner, outer, w_in, w_out)


def _rho(e: float) -> float:
    return 1.0 - math.cos(e)


def _short(x: float, up: bool) -> Fraction:
    """A short rational just above (``up``) or below ``x``."""
    q = Fraction(x).limit_denominator(10**6)
    step = Fraction(1, 10**6)
    while (q < x) if up else (q > x):
        q += step if up else -step
    return q


def _certify_band(model: InternalModel, inner: float, outer: float, back_off) -> tuple:
    """Try claimed levels between the numeric worst cases, backing off until the checker accepts."""
    last = None
    for margin in back_off:
        lo = _short(_rho(inner) * (1 + margin) + 1e-9, up=True)
        hi = _short(_rho(outer) * (1 - margin), up=False)
        if not 0 < lo < hi < 2:
            continue
        result = certify_claim(Claim("angle_band", model.system, AngleBandData(lo, hi)))
        last = result
        if result.verdict is Verdict.CERTIFIED:
            return result, lo, hi
    return last, None, None


def _certify_envelope(model: InternalModel, rho: Fraction, back_off) -> tuple[Envelope | None, list, str]:
    """Certified bounds on the follower's (v, w) over its goal: ``angle_bound`` claims, exact."""
    v_expr, w_expr = model.follower_inputs
    import sympy as sp

    from .internal import E

    syms = [E] + [sp.Symbol(p, real=True) for p in model.parameters]
    fv, fw = sp.lambdify(syms, v_expr, "numpy"), sp.lambdify(syms, w_expr, "numpy")
    e_max = math.acos(1 - float(rho))
    es = np.linspace(-e_max, e_max, 2001)
    vmin, vmax, wabs = np.inf, -np.inf, 0.0
    for vert in vertices(model.box):
        p = [float(x) for x in vert]
        v = np.broadcast_to(fv(es, *p), es.shape)
        w = np.broadcast_to(fw(es, *p), es.shape)
        vmin, vmax, wabs = min(vmin, v.min()), max(vmax, v.max()), max(wabs, np.abs(w).max())
    certs = []
    v_poly, w_poly = model.polynomial(v_expr), model.polynomial(w_expr)
    for margin in back_off:
        pad = margin * max(1.0, abs(vmax), wabs)
        bounds = {"v_max": (v_poly, _short(vmax + pad, True)), "v_min": (-v_poly, _short(-(vmin - pad), True)),
                  "w_max": (w_poly, _short(wabs + pad, True)), "w_min": (-w_poly, _short(wabs + pad, True))}
        certs = []
        failed = ""
        for name, (p, upper) in bounds.items():
            r = certify_claim(Claim("angle_bound", model.system, AngleBoundData(p, upper, rho)))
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
    return min(l_d - d, formation.sensors.r2 - l_d)


#: The domain claim is decrease on the thin band [(1 - DOMAIN_BAND) e_req, e_req] of orientation error: enough
#: for {1 - cos e <= rho_D} to be invariant (trajectories cannot cross its boundary outwards).
DOMAIN_BAND = 0.02


def certify_domain_band(model: InternalModel, e_required: float, back_off) -> tuple:
    """``angle_band`` on the thin band just inside ``1 - cos e = rho(e_required)``; ``(result, rho_D)``."""
    last = None
    for margin in back_off:
        hi = _short(_rho(e_required) * (1 - margin / 10), up=False)
        lo = _short(_rho(e_required * (1 - DOMAIN_BAND)), up=True)
        if not 0 < lo < hi < 2:
            continue
        last = certify_claim(Claim("angle_band", model.system, AngleBandData(lo, hi)))
        if last.verdict is Verdict.CERTIFIED:
            return last, hi
    return last, None


def inputs_within(model: InternalModel, e_max: float, robot, grid: int = 400) -> bool:
    """Numeric vertex scan: do the follower's |v|, |w| stay inside the robot's limits for |e| <= e_max?"""
    if robot is None or (robot.v_max is None and robot.w_max is None):
        return True
    import sympy as sp

    from .internal import E

    syms = [E] + [sp.Symbol(p, real=True) for p in model.parameters]
    es = np.linspace(-e_max, e_max, grid)
    verts = np.array([[float(x) for x in v] for v in vertices(model.box)])
    cols = [verts[:, k][None, :] for k in range(verts.shape[1])]
    for expr, limit in zip(model.follower_inputs, (robot.v_max, robot.w_max), strict=True):
        if limit is None:
            continue
        f = sp.lambdify(syms, expr, "numpy")
        vals = np.broadcast_to(f(es[:, None], *cols), (len(es), len(verts)))
        if np.abs(vals).max() > limit:
            return False
    return True


def largest_domain_box(make_model, e_l_max: float, e_psi_max: float, e_required: float,
                       steps: int, grid: int, robot=None):
    """Bisect the scale of the output box so the scan still shows decrease out to ``e_required``.

    With ``robot`` given, the box must also keep the follower's inputs inside the robot's limits.
    Returns ``(scale, box, model, scan)`` for the largest scale found, or None.
    """
    best = None
    lo, hi = 0.0, 1.0
    for step in range(steps + 1):
        scale = hi if step == 0 else 0.5 * (lo + hi)
        box = OutputBox(_short(e_l_max * scale, up=False), _short(e_psi_max * scale, up=False))
        model = make_model(box)
        scan = scan_band(model, min(grid, 1000))  # coarse: the exact check decides afterwards
        inside = e_required * (1 - 1.5 * DOMAIN_BAND) > scan.inner and scan.outer > e_required * (1 + DOMAIN_BAND)
        if scan.ok and inside and inputs_within(model, e_required, robot):
            best = (scale, box, model, scan)
            if step == 0:
                break
            lo = scale
        else:
            hi = scale
    return best


def certify_sbc(formation: Formation, ctrl: SBC, leader_env: Envelope, options: DomainOptions = DomainOptions(),
                law_w=None, law_v=None, joint: tuple | None = None, need_envelope: bool = True) -> ControllerResult:
    """Domain, goal and goal envelope of one separation-bearing controller.

    ``joint = (leader_ctrl, leader_result, grand_env)``: the leader runs an SBC and sits in its goal;
    its inputs enter through its own law (:func:`sbc_joint_model`) instead of the envelope ``leader_env``.
    """
    start = time.perf_counter()
    d = formation.robot(ctrl.robot).d
    if joint is not None:
        leader_ctrl, leader_res, grand_env = joint
        d_l = formation.robot(leader_ctrl.robot).d
        lbox = OutputBox(to_fraction(leader_res.goal.e_l), _short(leader_res.goal.e_psi, up=True))

        def sbc_model(c, _d, _env, box, lw=None, lv=None):
            return sbc_joint_model(c, _d, leader_ctrl, d_l, grand_env, lbox, leader_res.goal.e_theta_bound, box, lw, lv)
    else:
        sbc_model = sbc_internal_model
    c1 = options.orientation if options.orientation is not None else formation.assumptions.c1
    e_required = c1 * math.pi
    goal_box = OutputBox(to_fraction(options.goal_e_l), _short(options.goal_e_psi, up=True))
    m_goal = sbc_model(ctrl, d, leader_env, goal_box, law_w, law_v)
    scan_goal = scan_band(m_goal, options.grid)
    scans = {"goal": scan_goal}

    def result(verdict, reason, domain=None, goal=None, env=None, certs=()):
        return ControllerResult(ctrl.name, ctrl.robot, "SBC", verdict, reason, domain, goal, env, scans,
                                tuple(certs), time.perf_counter() - start)

    if not scan_goal.ok:
        return result(Verdict.REFUTED, "no orientation band where d(1 - cos e)/dt < 0 at every vertex even with "
                                       "converged outputs: the internal dynamics are not bounded under these inputs")
    # goal: from the widest band the converged outputs allow, into the smallest level
    goal_res, rho_G, rho_goal_outer = _certify_band(m_goal, scan_goal.inner, scan_goal.outer, options.back_off)
    if rho_G is None:
        return result(Verdict.INCONCLUSIVE, f"goal: {goal_res.reason if goal_res else 'no admissible level'}")
    certs = [("goal", goal_res.certificate)]
    goal = Region(float(goal_box.e_l), float(goal_box.e_psi), float(rho_G))
    if scan_goal.outer <= e_required:
        return result(Verdict.REFUTED, f"even with converged outputs the orientation band ends at "
                                       f"{math.degrees(scan_goal.outer):.2f} deg < c1*pi = "
                                       f"{math.degrees(e_required):.2f} deg", None, goal, None, certs)
    margin = validity_margin(formation, ctrl.l_d, d)
    found = largest_domain_box(lambda box: sbc_model(ctrl, d, leader_env, box, law_w, law_v),
                               options.max_e_l_fraction * margin, options.max_e_psi, e_required,
                               options.box_steps, options.grid,
                               formation.robot(ctrl.robot) if options.check_input_limits else None)
    if found is None:
        why = "no output box keeps the orientation band out to c1*pi"
        if options.check_input_limits:
            why += " with the follower's inputs inside the robot's limits"
        return result(Verdict.INCONCLUSIVE, why, None, goal, None, certs)
    _, dom_box, m_dom, scan_dom = found
    scans["domain"] = scan_dom
    dom_res, rho_D = certify_domain_band(m_dom, e_required, options.back_off)
    if rho_D is None or rho_D > rho_goal_outer:
        return result(Verdict.INCONCLUSIVE, f"domain: {dom_res.reason if dom_res else 'no admissible level'}",
                      None, goal, None, certs)
    certs.insert(0, ("domain", dom_res.certificate))
    domain = Region(float(dom_box.e_l), float(dom_box.e_psi), float(rho_D))
    note = ""
    if options.check_input_limits:
        limits, why = _certify_input_limits(formation.robot(ctrl.robot), m_dom, rho_D)
        if why:
            return result(Verdict.INCONCLUSIVE, why, None, goal, None, certs)
        certs += limits
    else:
        note = unchecked_limits_note(formation.robot(ctrl.robot))
    if not need_envelope:
        return result(Verdict.CERTIFIED, note, domain, goal, None, certs)
    env, env_certs, why = _certify_envelope(m_goal, rho_G, options.back_off)
    certs += env_certs
    reason = "; ".join(x for x in (note, "" if env is not None else f"goal envelope not certified: {why}") if x)
    return result(Verdict.CERTIFIED, reason, domain, goal, env, certs)


def _joint_leader(formation: Formation, ctrl: SBC, results: dict, envelopes: dict):
    """(leader's SBC, its result, its leader's envelope) when the leader's only controller is a certified SBC."""
    if ctrl.leader == formation.reference.robot:
        return None
    palette = formation.palette(ctrl.leader)
    if len(palette) != 1 or not isinstance(palette[0], SBC):
        return None
    res = results.get(palette[0].name)
    if res is None or res.goal is None or palette[0].leader not in envelopes:
        return None
    return palette[0], res, envelopes[palette[0].leader]


def unchecked_limits_note(robot) -> str:
    if robot.v_max is None and robot.w_max is None:
        return ""
    return (f"certified for the unsaturated loop: {robot.name}'s input limits (v_max={robot.v_max}, "
            f"w_max={robot.w_max}) are not checked (use --check-input-limits)")


def _certify_input_limits(robot, model: InternalModel, rho: Fraction) -> tuple[list, str]:
    """Exact ``angle_bound`` claims that the follower's inputs stay inside the robot's limits on the domain.

    The certificates speak of the unsaturated closed loop; where a robot has ``v_max``/``w_max``, they
    hold for the robot only if its inputs never reach them on the domain. Returns (certificates, reason).
    """
    if robot.v_max is None and robot.w_max is None:
        return [], ""
    v_poly, w_poly = (model.polynomial(x) for x in model.follower_inputs)
    checks = []
    if robot.v_max is not None:
        checks += [("limit_v_max", v_poly, robot.v_max), ("limit_v_min", -v_poly, robot.v_max)]
    if robot.w_max is not None:
        checks += [("limit_w_max", w_poly, robot.w_max), ("limit_w_min", -w_poly, robot.w_max)]
    certs = []
    for name, p, bound in checks:
        r = certify_claim(Claim("angle_bound", model.system, AngleBoundData(p, to_fraction(bound), rho)))
        if r.verdict is not Verdict.CERTIFIED:
            which = "speed" if "v_" in name else "turn rate"
            return [], (f"the domain needs a {which} beyond the robot's limit {bound:g} (the certificates are for "
                        f"the unsaturated loop): {r.reason[:120]}")
        certs.append((name, r.certificate))
    return certs, ""


def _union(envs: list[Envelope]) -> Envelope:
    return Envelope(min(e.v_lo for e in envs), max(e.v_hi for e in envs), max(e.w for e in envs))


def certify_controllers(formation: Formation, options: DomainOptions = DomainOptions(),
                        progress=None) -> dict[str, ControllerResult]:
    """Certify every controller of every follower, leaders first (the cascade)."""
    from hybrid.formation import _toposort

    edges = [(ld, c.robot) for c in formation.controllers for ld in c.leaders]
    order = _toposort([r.name for r in formation.robots], edges)
    envelopes: dict[str, Envelope] = {formation.reference.robot: reference_envelope(formation)}
    leaders = {ld for c in formation.controllers for ld in c.leaders}
    results: dict[str, ControllerResult] = {}
    for robot in order:
        if robot == formation.reference.robot:
            continue
        robot_envs = []
        for ctrl in formation.palette(robot):
            if progress:
                progress(f"certifying {ctrl.name} ({ctrl.kind}) of {robot}")
            missing = [ld for ld in ctrl.leaders if ld not in envelopes]
            if isinstance(ctrl, SBC) and not missing:
                res = certify_sbc(formation, ctrl, envelopes[ctrl.leader], options,
                                  joint=_joint_leader(formation, ctrl, results, envelopes),
                                  need_envelope=robot in leaders)
            elif isinstance(ctrl, SSC) and not missing:
                from .ssc import certify_ssc

                res = certify_ssc(formation, ctrl, envelopes, results, options)
            else:
                why = (f"leader(s) {', '.join(missing)} have no certified goal envelope" if missing
                       else f"no domain/goal certificate is built for {ctrl.kind} yet")
                res = ControllerResult(ctrl.name, robot, ctrl.kind, Verdict.INCONCLUSIVE, why, None, None, None)
            results[ctrl.name] = res
            if res.envelope is not None:
                robot_envs.append(res.envelope)
        if robot_envs and len(robot_envs) == len([c for c in formation.palette(robot) if c.leaders]):
            envelopes[robot] = _union(robot_envs)
    return results


