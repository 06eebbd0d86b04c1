r"""Certificates for the sampled, noisy loop: zero-order hold at the camera rate, estimation errors as disturbances.

The certificates of :mod:`verify.formation.domains` are for the idealised loop: the law evaluated
continuously on the exact state and the exact leader velocities. The robots run it differently: at
each camera sample :math:`t_k` the law is evaluated on *estimates* and the inputs are held for the
period :math:`T` (zero-order hold). This module certifies separation-bearing controllers (SBC) for that
loop; everything it still assumes is in :class:`LoopAssumptions` and printed beside the verdict.

The argument (SB\ :sub:`ij`\ C, leader :math:`i`, follower :math:`j`, state :math:`x = (e_l, e_\psi, e)`)
-------------------------------------------------------------------------------------------------------

*Applied input.* On :math:`[t_k, t_k + T)` the follower applies :math:`u_k = u^*(\hat x_k, \hat v_k, \hat\omega_k)`,
the law at the estimates taken at :math:`t_k`. Compared with the state at the current time :math:`t`,
every argument is off by at most an estimation error at the sample plus the state's motion since it:

.. math::

    |\hat l - l(t)| \le n_l + T\,|\dot l|_R,\quad |\hat\gamma - \gamma(t)| \le n_\beta + T\,|\dot\gamma|_R,\quad
    |\hat e - e(t)| \le n_e + T\,|\dot e|_R,\quad |\hat\psi - \psi(t)| \le n_\beta + n_e + T\,|\dot\psi|_R,

:math:`|\hat v - v_i(t)| \le \varepsilon_v`, :math:`|\hat\omega - \omega_i(t)| \le \varepsilon_\omega` (the stated EKF
bounds, which cover the hold interval), where :math:`|\cdot|_R` are rate bounds valid on a region
:math:`R` that contains the state on the whole interval :math:`[t_k, t]` (below).

*Internal dynamics, exactly.* :math:`\dot e = \omega_i - \omega_j` with :math:`\omega_j` the law of (3) at the
perturbed arguments. (3) depends on :math:`\hat\gamma` only through :math:`\cos\hat\gamma, \sin\hat\gamma` with
:math:`\hat\gamma = e + (\hat\gamma - e)`, on :math:`\hat\omega` only through :math:`b + \hat\omega`, on
:math:`\hat v` through :math:`\hat v\sin\hat e`. So the SBC internal model of :mod:`verify.formation.internal`
with *widened* parameter boxes (the bearing arc by the :math:`\hat\gamma` error, :math:`b` by :math:`k_2`\ times the
:math:`\hat\psi` error plus :math:`\varepsilon_\omega`, the speed box by :math:`\varepsilon_v`, the separation box by
the :math:`\hat l` error) plus one additive parameter :math:`z = \hat v(\sin\hat e - \sin e)/d`,
:math:`|z| \le \hat v_{max}\,|\hat e - e|/d`, is the true internal dynamics of the sampled loop for every
intersample behaviour. It stays multilinear, so the exact ``angle_band`` / ``angle_bound`` claims decide it.

*Outputs.* The law solves the output equations at the estimates, so the true outputs obey
:math:`\dot e_l = -k_1 e_l + D_l(t)`, :math:`\dot e_\psi = -k_2 e_\psi + D_\psi(t)` with

.. math::

    |D_l| \le k_1\delta_l + \|(v_j, d\omega_j)\|\,\delta_\gamma + \varepsilon_v + \hat v_{max}\delta_\psi,\qquad
    |D_\psi| \le k_2\delta_\psi + \frac{\|(v_j, d\omega_j)\|\delta_\gamma + \varepsilon_v
      + \hat v_{max}\delta_\psi}{l_{min}}
      + \frac{\delta_l}{l_{min}}\,(k_2(E_\psi + \delta_\psi) + W + \varepsilon_\omega) + \varepsilon_\omega

(the :math:`\delta` are the argument errors above, :math:`\|(v_j, d\omega_j)\|` the certified applied-input
bound on :math:`R`; the :math:`1/l` term uses the law's design equation :math:`\hat N/\hat l = k_2(\psi^d -
\hat\psi) + \hat\omega`). An output box :math:`|e_l| \le E_l` is invariant when :math:`k_1 E_l > |D_l|` and the
outputs enter :math:`|e_l| \le |D_l|/k_1` (inflated goal box, an ultimate bound) exponentially.

*Rates and regions.* :math:`|\dot e|_R \le W + |\omega_j|_R`, :math:`|\dot l|_R \le k_1 E_l + |D_l|`,
:math:`|\dot\psi|_R \le k_2 E_\psi + |D_\psi|`, :math:`|\dot\gamma|_R \le |\dot e|_R + |\dot\psi|_R`; these and the
argument errors are solved as a fixed point on each region; the applied inputs' bounds on :math:`R` are
certified (exact ``angle_bound``, which also proves that no input limit binds: saturation excluded).
The domain :math:`D = R_0` is invariant: its band claim holds with the disturbances of :math:`R_0`, and a
trajectory started in :math:`D` at a sample stays in :math:`D` (the first exit time would have to cross a
band where :math:`\dot V < 0`). The goal is reached in stages: with the disturbances of :math:`R_k`
(valid from the first sample after entering :math:`R_k`), the outputs enter the box :math:`|D|/k` and
the orientation the level :math:`\rho_{k+1}` (an exact ``angle_band`` claim from :math:`\rho_k`), which is
invariant under those disturbances; :math:`R_{k+1}` is that set, with smaller rates. The last region is
the robust goal; its certified applied-input envelope is what a follower of this robot assumes.

*T\*.* All disturbance bounds grow with :math:`T`; :math:`T^*` is the largest period (bisection, then
proved exactly) for which the domain and the goal stages above all certify.

What is not proved here: the scalar rate/disturbance arithmetic is floating point (padded by 1e-6
relative), the estimation bounds are assumptions (the Monte Carlo counts runs that violate them,
:mod:`sim.robust_check`), and separation-separation controllers (SSC) have no sampled-data certificate yet.

*Why not SSC (measured on examples/three_robots.yaml).* The construction above carries over in principle (widen
the SSC parameter arcs :math:`\psi_{ik}, \psi_{jk}, \delta_\theta` by the estimation errors and the intersample
motion, bound the output disturbances through the law's 2x2 inverse, whose determinant
:math:`d\sin(\gamma_{jk} - \gamma_{ik})` must then be bounded away from 0 at the *estimated* arguments, and
time-rescale by it), but for the example it cannot certify anything, for two measured reasons. (1) The
cascade: the SSC arcs come from the second leader's goal box, and R2's only sampled-loop certificate (SB12)
is INCONCLUSIVE at 30 Hz (exact-state T* = 12.9 ms < 33.3 ms; with the configured errors
:math:`|D_l| \le 0.52` against :math:`k_1E_l = 0.098`), so R2 has no sampled-loop goal to build on. (2) The
configured leader-speed error enters each separation directly: :math:`\dot l_{ik}` picks up
:math:`(\hat v_i - v_i)\cos\psi_{ik}`, :math:`0.35 \cdot |\cos 155.5^\circ| = 0.32` m/s at S13S23's goal (0.073 m/s
even with R1->R3's measured 0.080 m/s), against :math:`k_1E_l = 0.062` m/s of S13S23's certified domain: the
separation box would have to grow at least 5x to stay invariant, where the inputs reach the limits.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from fractions import Fraction
from functools import lru_cache

import numpy as np
import sympy as sp

from hybrid.formation import SBC, Formation
from proofs.certificate import AngleRecast, Certificate, Claim, OriginalSystem, Provenance, SystemSpec
from proofs.checker import check_certificate
from proofs.formation_claims import AngleBandData, AngleBoundData, vertices
from proofs.polynomial import Polynomial
from proofs.verdict import Verdict
from verify.exact_rounding import near

from .exact import arc_box
from .internal import E, Envelope, InternalModel, OutputBox, sbc_internal_model
from .kinds import certifier_of
from .kit import DOMAIN_BAND, ControllerResult, Region, reference_envelope, scan_band

__all__ = ["LoopAssumptions", "Disturbance", "SampledResult", "SampledOptions", "robust_sbc_model",
           "certify_sampled_sbc", "certify_sampled", "loop_assumptions"]

Z = "z_e"  # the additive parameter v_hat (sin e_hat - sin e) / d


@dataclass(frozen=True)
class LoopAssumptions:
    """What the sampled-loop certificates assume (angles in radians).

    ``period`` is the zero-order-hold period; the others bound, at each sample, the errors of the
    values the law uses: separation, bearing of the leader, relative heading, leader speed and turn rate.
    """

    period: float
    range_error: float
    bearing_error: float
    heading_error: float
    v_error: float
    w_error: float
    source: str = ""
    #: bounds on how much the reference robot's (v, w) change within one period (the law holds their values at
    #: the sample); numeric over the config's simulated horizon. Followers that lead hold their inputs too.
    reference_v_change: float = 0.0
    reference_w_change: float = 0.0

    def to_json(self) -> dict:
        return {"sample_period_s": self.period, "range_error_m": self.range_error,
                "bearing_error_deg": math.degrees(self.bearing_error),
                "heading_error_deg": math.degrees(self.heading_error),
                "leader_v_error_m_s": self.v_error, "leader_w_error_rad_s": self.w_error,
                "reference_change_per_period": [self.reference_v_change, self.reference_w_change],
                "leaders_sampled_synchronously": True, "source": self.source}


def reference_change(formation: Formation, period: float) -> tuple[float, float]:
    """Largest change of the reference's v and w over one period (numeric, the simulated horizon, padded 25%)."""
    fv, fw = formation.reference.numeric()
    horizon = max(formation.simulation.duration, 10 * period)
    t = np.arange(0.0, horizon, max(period / 4, horizon / 200_000))
    out = []
    for f in (fv, fw):
        a = np.broadcast_to(np.asarray(f(t), dtype=float), t.shape)
        b = np.broadcast_to(np.asarray(f(t + period), dtype=float), t.shape)
        out.append(1.25 * float(np.max(np.abs(b - a))) if len(t) else 0.0)
    return out[0], out[1]


def _with_period(loop: LoopAssumptions, formation: Formation, period: float) -> LoopAssumptions:
    dv, dw = reference_change(formation, period)
    return replace(loop, period=period, reference_v_change=dv, reference_w_change=dw)


def loop_assumptions(formation: Formation, period: float | None = None) -> LoopAssumptions:
    """The config's loop: ``1/sensors.rate`` and its ``assumptions.estimation`` (or 3 sigma of the camera)."""
    T = 1.0 / formation.sensors.rate if period is None else period
    est = getattr(formation.assumptions, "estimation", None)
    s = formation.sensors
    dv, dw = reference_change(formation, T)
    if est is None:
        return LoopAssumptions(T, 3 * s.range_noise, 3 * s.bearing_noise, 0.0, 0.0, 0.0,
                               "no assumptions.estimation in the config: 3 sigma of the camera noise, exact leader "
                               "velocities and relative heading", dv, dw)
    return LoopAssumptions(T, est.range_error, est.bearing_error, est.heading_error, est.v_error, est.w_error,
                           "assumptions.estimation of the config", dv, dw)


@dataclass(frozen=True)
class Disturbance:
    """Half-widths of the law's argument errors and the output disturbances on one region."""

    d_l: float
    d_psi: float
    d_gamma: float
    d_e: float
    d_v: float
    d_w: float
    out_l: float  # |D_l|
    out_psi: float  # |D_psi|
    rate_e: float


@dataclass(frozen=True)
class SampledOptions:
    """How hard to search: goal stages, the bisection of T*, back-offs and scan resolution."""

    stages: int = 4
    grid: int = 1500
    t_min: float = 1e-4
    t_max: float = 0.5
    bisection: int = 7
    back_off: tuple[float, ...] = (1e-2, 5e-2, 0.2)
    pad: float = 1e-6
    domain_orientations: tuple[float, ...] = (1.0, 0.7, 0.45, 0.3)
    domain_boxes: tuple[float, ...] = (1.0, 2.5, 1.6, 0.6)


@dataclass(frozen=True)
class SampledResult:
    controller: str
    verdict: Verdict
    reason: str
    assumptions: LoopAssumptions
    domain: tuple[float, float, float] | None = None  # (E_l, E_psi, e_theta) [m, rad, rad]
    goal: tuple[float, float, float] | None = None
    envelope: Envelope | None = None
    t_star: float | None = None
    certificates: tuple[tuple[str, Certificate], ...] = ()
    stages: tuple[tuple[float, float, float], ...] = ()
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        reg = _reg_json
        return {"verdict": self.verdict.name, "reason": self.reason, "t_star": self.t_star,
                "t_star_exact_state": self.extra.get("t_star_exact_state"),
                "domain": reg(self.domain), "goal": reg(self.goal),
                "envelope": None if self.envelope is None else {"v_lo": float(self.envelope.v_lo),
                                                               "v_hi": float(self.envelope.v_hi),
                                                               "w": float(self.envelope.w)},
                "stages": [reg(s) for s in self.stages],
                **{k: v for k, v in self.extra.items() if k != "t_star_exact_state"}}


# ------------------------------------------------------------------------------------------- the model
def _short(x: float, up: bool) -> Fraction:
    """A short rational on the side ``up`` of ``x`` (best approximation with denominator <= 1e7, stepped)."""
    return near(x, 10**7, up)


@lru_cache(maxsize=256)
def _with_z(e_dot: sp.Expr, params: tuple[str, ...]):
    z = sp.Symbol(Z, real=True)
    return sp.expand(e_dot - z), params + (Z,)


def robust_sbc_model(ctrl: SBC, d: float, env: Envelope, e_l: float, e_psi: float,
                     dist: Disturbance) -> InternalModel:
    """The SBC internal dynamics of the sampled loop: widened boxes plus the additive ``z_e`` (module docstring)."""
    base = sbc_internal_model(ctrl, d, env, OutputBox(_short(e_l, True), _short(e_psi, True)))
    k2 = float(ctrl.k2)
    v_hi = float(env.v_hi) + dist.d_v
    (clo, chi), (slo, shi) = arc_box(ctrl.psi_d, e_psi + dist.d_gamma)
    b = k2 * (e_psi + dist.d_psi) + dist.d_w
    zb = v_hi * dist.d_e / d
    box = ((_short(float(env.v_lo) - dist.d_v, False), _short(v_hi, True)), (-env.w, env.w),
           (-_short(e_l + dist.d_l, True), _short(e_l + dist.d_l, True)), (-_short(b, True), _short(b, True)),
           (clo, chi), (slo, shi), (-_short(zb, True), _short(zb, True)))
    e_dot, params, dynamics, original, inputs = _robust_symbolic(base)
    system = SystemSpec(states=("s_e", "c_e"), parameters=params, dynamics=dynamics,
                        equilibrium=(Fraction(0), Fraction(1)), parameter_box=box,
                        angles=(AngleRecast("e", "s_e", "c_e"),), original=original)
    return InternalModel(ctrl.name, system, e_dot, params, box, inputs)


_SYMBOLIC: dict = {}


def _robust_symbolic(base: InternalModel):
    """The box-independent part of :func:`robust_sbc_model` (cached: recasting is the slow step)."""
    key = (base.e_dot, base.parameters, base.follower_inputs)
    if key not in _SYMBOLIC:
        e_dot, params = _with_z(base.e_dot, base.parameters)
        shell = replace(base, parameters=params)
        g = shell.polynomial(e_dot)
        s, c = Polynomial.variable(g.variables, "s_e"), Polynomial.variable(g.variables, "c_e")
        v_f, w_f = base.follower_inputs
        _SYMBOLIC[key] = (e_dot, params, (c * g, -(s * g)), OriginalSystem(("e",), (sp.sstr(e_dot),)),
                          (v_f, sp.expand(w_f + sp.Symbol(Z, real=True))))
    return _SYMBOLIC[key]


@lru_cache(maxsize=256)
def _inputs_numeric(inputs, params):
    syms = [E] + [sp.Symbol(p, real=True) for p in params]
    return tuple(sp.lambdify(syms, x, "numpy", cse=True) for x in inputs)


def _input_range(model: InternalModel, e_max: float, grid: int = 121) -> tuple[float, float, float]:
    """Numeric (min v, max v, max |w|) of the modelled inputs over the box's vertices and ``|e| <= e_max``."""
    fv, fw = _inputs_numeric(model.follower_inputs, model.parameters)
    es = np.linspace(-e_max, e_max, grid)[:, None]
    verts = np.array([[float(x) for x in v] for v in vertices(model.box)])
    cols = [verts[:, k][None, :] for k in range(verts.shape[1])]
    shape = (len(es), len(verts))
    v = np.broadcast_to(fv(es, *cols), shape)
    w = np.broadcast_to(fw(es, *cols), shape)
    return float(v.min()), float(v.max()), float(np.abs(w).max())


def _disturbance(ctrl: SBC, d: float, env: Envelope, e_l: float, e_psi: float, loop: LoopAssumptions,
                 v_abs: float, w_abs: float, iterations: int = 60) -> Disturbance | None:
    """The argument errors and output disturbances on a region with applied inputs |v| <= v_abs, |w| <= w_abs."""
    T, k1, k2 = loop.period, float(ctrl.k1), float(ctrl.k2)
    l_min = float(ctrl.l_d) - e_l
    hyp = math.hypot(v_abs, d * w_abs)
    dv, dw = loop.v_error, loop.w_error
    # the reference's inputs keep changing during the hold (zero in the loop of a follower-led controller)
    dv, dw = dv + loop.reference_v_change, dw + loop.reference_w_change
    v_hat = float(env.v_hi) + dv
    rate_e = float(env.w) + w_abs
    d_e = loop.heading_error + T * rate_e
    out_l = out_psi = 0.0
    for _ in range(iterations):
        rate_l, rate_psi = k1 * e_l + out_l, k2 * e_psi + out_psi
        d_l = loop.range_error + T * rate_l
        d_psi = loop.bearing_error + loop.heading_error + T * rate_psi
        d_gamma = loop.bearing_error + T * (rate_e + rate_psi)
        l_hat_min = l_min - d_l
        if l_hat_min <= d or d_gamma > math.pi / 4:
            return None
        new_l = k1 * d_l + hyp * d_gamma + dv + v_hat * d_psi
        # N_hat / l_hat = k2 (psi^d - psi_hat) + w_hat (the law's design equation), so the 1/l error is small
        ratio = d_l / l_min  # |l_hat / l - 1|
        new_psi = (k2 * d_psi + (hyp * d_gamma + dv + v_hat * d_psi) / l_min
                   + ratio * (k2 * (e_psi + d_psi) + float(env.w) + dw) + dw)
        if abs(new_l - out_l) <= 1e-12 * (1 + new_l) and abs(new_psi - out_psi) <= 1e-12 * (1 + new_psi):
            break
        out_l, out_psi = new_l, new_psi
    else:
        return None
    pad = 1 + 1e-6
    return Disturbance(d_l * pad, d_psi * pad, d_gamma * pad, d_e * pad, dv, dw, new_l * pad, new_psi * pad, rate_e)


def _prove(claim: Claim) -> tuple[Certificate | None, str]:
    """An exact (no-multiplier) claim handed straight to the checker: the certificate if and only if it is valid."""
    cert = Certificate(claim=claim, identities=(), provenance=Provenance(solver="exact", status="checked"))
    check = check_certificate(cert)
    return (cert, "") if check.valid else (None, check.reason)


@dataclass(frozen=True)
class _Region:
    e_l: float
    e_psi: float
    e_theta: float
    dist: Disturbance
    model: InternalModel  # the region's own model (its inputs, under its own disturbances)
    v_range: tuple[float, float]  # numeric range of the applied speed (the cos(e_hat) term included)
    w_num: float  # numeric max of the applied |w|
    v_abs: float  # the bounds the disturbances assume (>= 1.002 x the numeric values; certified exactly)
    w_abs: float


def _region(ctrl, d, env, e_l, e_psi, e_theta, loop, robot, start_inputs,
            check_outputs: bool = False) -> tuple[_Region | None, str]:
    """Self-consistent disturbances and input bounds on ``{|e_l| <= e_l, |e_psi| <= e_psi, |e| <= e_theta}``."""
    v_abs, w_abs = start_inputs
    k1, k2 = float(ctrl.k1), float(ctrl.k2)
    for _ in range(16):  # from below: the needed bounds grow with the assumed ones, so this climbs to the fixed point
        dist = _disturbance(ctrl, d, env, e_l, e_psi, loop, v_abs, w_abs)
        if dist is None:
            return None, "the intersample motion and estimation errors exceed what the law tolerates"
        if check_outputs and not (k1 * e_l > dist.out_l and k2 * e_psi > dist.out_psi):
            # the disturbances only grow with the input bounds: no fixed point can make the box invariant
            return None, (f"the output box is not invariant (k1 E_l = {k1 * e_l:.3g} vs |D_l| <= {dist.out_l:.3g}, "
                          f"k2 E_psi = {k2 * e_psi:.3g} vs |D_psi| <= {dist.out_psi:.3g})")
        model = robust_sbc_model(ctrl, d, env, e_l, e_psi, dist)
        vmin, vmax, wabs = _input_range(model, e_theta)
        zv = (float(env.v_hi) + dist.d_v) * dist.d_e  # the speed law's v_hat (cos e_hat - cos e) term
        vmin, vmax = vmin - zv, vmax + zv
        v_need = max(abs(vmin), abs(vmax))
        if v_need * 1.002 <= v_abs and wabs * 1.002 <= w_abs:
            return _Region(e_l, e_psi, e_theta, dist, model, (vmin, vmax), wabs, v_abs, w_abs), ""
        v_abs, w_abs = max(v_abs, v_need * 1.01), max(w_abs, wabs * 1.01)
        if robot is not None and ((robot.v_max is not None and v_abs > robot.v_max * 1.5)
                                  or (robot.w_max is not None and w_abs > robot.w_max * 1.5)):
            break
    return None, "no self-consistent input bound on the region"


def _saturates(region: _Region, robot) -> str:
    if robot is None:
        return ""
    if robot.v_max is not None and region.v_abs > robot.v_max:
        return f"the sampled law needs |v| up to {region.v_abs:.3g} > v_max = {robot.v_max:g}"
    if robot.w_max is not None and region.w_abs > robot.w_max:
        return f"the sampled law needs |w| up to {region.w_abs:.3g} > w_max = {robot.w_max:g}"
    return ""


def _rho(e: float) -> float:
    return 1.0 - math.cos(e)


def _candidate_domains(ideal, goal, l_max: float, options):
    """The idealised loop's domain first, then others (orientation and output box scaled), largest volume first.

    Noise makes the outputs' ultimate box larger than the idealised goal's, so the domain's box may have to
    grow (up to ``l_max`` and 60 deg) while its orientation bound shrinks to keep the inputs inside the limits.
    """
    cands = []
    for fe in options.domain_orientations:
        e = ideal.e_theta_bound * fe
        if e <= goal.e_theta_bound * 1.05:
            continue
        for fb in options.domain_boxes:
            if ideal.e_l * fb < l_max and ideal.e_psi * fb < math.radians(60):
                cands.append(Region(ideal.e_l * fb, ideal.e_psi * fb, _rho(e)))
    rest = sorted(cands[1:], key=lambda r: -(r.e_l * r.e_psi * r.e_theta_bound))
    return cands[:1] + rest


def _domain_region(ctrl, d, env, dom, loop, robot, start, options) -> tuple[_Region | None, str]:
    """The sampled-loop region of a candidate domain, when numerically it is invariant and inside the limits."""
    r0, why = _region(ctrl, d, env, dom.e_l, dom.e_psi, dom.e_theta_bound, loop, robot, start, check_outputs=True)
    if r0 is None:
        return None, why
    sat = _saturates(r0, robot)
    if sat:
        return None, f"{sat} (saturation is excluded, not modelled)"
    scan = scan_band(r0.model, options.grid)
    if not (scan.ok and scan.inner < dom.e_theta_bound * 0.97 and scan.outer > dom.e_theta_bound * 1.02):
        return None, (f"no orientation decrease at |e| = {math.degrees(dom.e_theta_bound):.1f} deg under the "
                      f"sampled-loop disturbances")
    return r0, ""


def _chain(formation: Formation, ctrl: SBC, ideal: ControllerResult, env: Envelope, loop: LoopAssumptions,
           options: SampledOptions, exact: bool, need_envelope: bool = True, failed: dict | None = None):
    """Domain and goal stages of the sampled loop; ``(ok, reason, regions, certificates, goal envelope)``."""
    if ctrl.leader != formation.reference.robot:  # a leader that is a follower holds its inputs over the period
        loop = replace(loop, reference_v_change=0.0, reference_w_change=0.0)
    d = formation.robot(ctrl.robot).d
    robot = formation.robot(ctrl.robot)
    start = (0.05, 0.05)  # the fixed point of each region's input bounds is climbed to from below
    k1, k2 = float(ctrl.k1), float(ctrl.k2)
    r0, first, tried = None, "no candidate domain", 0
    l_max = min(float(ctrl.l_d) - d, formation.sensors.r2 - float(ctrl.l_d)) * 0.9
    for dom in _candidate_domains(ideal.domain, ideal.goal, l_max, options):
        key = (dom.e_l, dom.e_psi, dom.rho)
        if failed is not None and key in failed and failed[key][0] <= loop.period:
            why = failed[key][1]  # every disturbance bound grows with T: it fails at this longer period too
        else:
            r0, why = _domain_region(ctrl, d, env, dom, loop, robot, start, options)
            if r0 is not None:
                break
            if failed is not None:
                failed[key] = (loop.period, why)
        first = why if tried == 0 else first
        tried += 1
    if r0 is None:
        more = f" (and for {tried - 1} smaller domains)" if tried > 1 else ""
        return False, f"domain: at the idealised loop's domain, {first}{more}", [], [], None
    dom = Region(r0.e_l, r0.e_psi, _rho(r0.e_theta))
    certs = []
    env_now = None
    if exact:
        cert, why = _domain_band(r0.model, dom.e_theta_bound, options.back_off)
        if cert is None:
            return False, f"domain: {why}", [r0], [], None
        certs.append(("sampled_domain", cert))
        lim, env_now = _limit_certificates(r0, robot, "sampled_domain_inputs")
        if not lim:
            return False, "domain: the applied-input bounds (rates, limits) did not certify", [r0], [], None
        certs += lim
    regions = [r0]
    cur = r0
    rho_cur = _rho(dom.e_theta_bound)
    bounded = True  # the current region's input bounds are certified (its disturbances may be used)
    for _ in range(options.stages):
        if exact and cur is not r0:
            lim, env_now = _limit_certificates(cur, robot, f"sampled_stage{len(regions) - 1}_inputs")
            if not lim:
                bounded = False
                break
            certs += lim
        e_l = min(cur.e_l, cur.dist.out_l / k1 * 1.02 + 1e-6)
        e_psi = min(cur.e_psi, cur.dist.out_psi / k2 * 1.02 + 1e-7)
        model = robust_sbc_model(ctrl, d, env, e_l, e_psi, cur.dist)
        scan = scan_band(model, options.grid)
        if not scan.ok or scan.outer <= cur.e_theta:
            break
        e_next = scan.inner
        if e_next >= cur.e_theta * 0.99:
            break
        rho_next = None
        if exact:
            for m in options.back_off:
                lo = _short(_rho(e_next) * (1 + m) + 1e-9, True)
                hi = _short(rho_cur, False)
                if not 0 < lo < hi < 2:
                    continue
                cert, _ = _prove(Claim("angle_band", model.system, AngleBandData(lo, hi)))
                if cert is not None:
                    rho_next = float(lo)
                    certs.append((f"sampled_goal_{len(regions)}", cert))
                    break
            if rho_next is None:
                break
        else:
            rho_next = _rho(e_next) * (1 + options.back_off[0])
        e_next = math.acos(1 - rho_next)
        nxt, _ = _region(ctrl, d, env, e_l, e_psi, e_next, loop, robot, start)
        if nxt is None:
            break
        regions.append(nxt)
        cur, rho_cur = nxt, rho_next
        if e_next < 1e-6:
            break
    if len(regions) < 2:
        return False, "goal: no orientation stage certifies inside the domain under the sampled-loop disturbances", \
            regions, certs, None
    tag = f"sampled_stage{len(regions) - 1}_"
    if exact and need_envelope and bounded and not any(n.startswith(tag) for n, _ in certs):
        env_certs, env_now = _limit_certificates(cur, robot, f"sampled_stage{len(regions) - 1}_inputs")
        if not env_certs:
            return False, "goal: its applied-input envelope did not certify", regions, certs, None
        certs += env_certs
    elif exact and need_envelope and not bounded:
        return False, "goal: its applied-input envelope did not certify", regions, certs, None
    return True, "", regions, certs, (env_now if exact and need_envelope else None)


def _domain_band(model: InternalModel, e_dom: float, back_off) -> tuple[Certificate | None, str]:
    """``angle_band`` on the thin band just inside the domain's boundary (invariance), backed off."""
    why = "no admissible level"
    for m in back_off:
        hi = _short(_rho(e_dom) * (1 - m / 10), False)
        lo = _short(_rho(e_dom * (1 - DOMAIN_BAND)), True)
        if not 0 < lo < hi < 2:
            continue
        cert, why = _prove(Claim("angle_band", model.system, AngleBandData(lo, hi)))
        if cert is not None:
            return cert, ""
    return None, why


def _limits_of(robot):
    return [x for x in (robot.v_max, robot.w_max) if x is not None] if robot is not None else []


def _limit_certificates(region: _Region, robot, tag: str) -> tuple[list, Envelope | None]:
    """Exact ``angle_bound`` claims on the region's applied inputs: ``|w| <= w_abs`` and ``v`` in a range with
    ``|v| <= v_abs`` (the bounds its disturbances assume; inside the robot's limits, checked by the caller).
    Returns (certificates, the certified applied-input envelope) or ([], None)."""
    m = region.model
    v_poly, w_poly = (m.polynomial(x) for x in m.follower_inputs)
    zv = float(m.box[0][1]) * region.dist.d_e  # |v_hat (cos e_hat - cos e)| <= v_hat_max |e_hat - e|
    pad = 1e-4
    w_c = _short(region.w_num * (1 + pad) + 1e-9, True)
    v_hi_c = _short(region.v_range[1] - zv + pad * max(abs(region.v_range[1]), 0.01), True)
    v_lo_c = _short(region.v_range[0] + zv - pad * max(abs(region.v_range[0]), 0.01), False)
    env = Envelope(v_lo_c - _short(zv, True), v_hi_c + _short(zv, True), w_c)
    if not (max(abs(env.v_lo), abs(env.v_hi)) <= region.v_abs and env.w <= region.w_abs):
        return [], None
    rho = _short(_rho(region.e_theta), True)
    if rho >= 2:
        return [], None
    claims = [(f"{tag}_w_max", w_poly, w_c), (f"{tag}_w_min", -w_poly, w_c),
              (f"{tag}_v_max", v_poly, v_hi_c), (f"{tag}_v_min", -v_poly, -v_lo_c)]
    out = []
    for name, p, upper in claims:
        cert, _ = _prove(Claim("angle_bound", m.system, AngleBoundData(p, upper, rho)))
        if cert is None:
            return [], None
        out.append((name, cert))
    return out, env


def certify_sampled_sbc(formation: Formation, ctrl: SBC, ideal: ControllerResult, env: Envelope,
                        loop: LoopAssumptions, options: SampledOptions = SampledOptions(),
                        need_envelope: bool = True) -> SampledResult:
    """The sampled-loop certificates of one SBC at ``loop.period``, and its T* (largest certified period).

    T* is found numerically (bisection) and then proved: its chain of claims is certified exactly and kept
    when the config's period is longer than T* (the row is then INCONCLUSIVE at the config's period).
    """
    start = time.perf_counter()
    if ideal.domain is None or ideal.goal is None:
        return SampledResult(ctrl.name, Verdict.INCONCLUSIVE, "no certified domain and goal for the idealised loop",
                             loop, seconds=time.perf_counter() - start)
    t_star, chain_star = _proved_t_star(formation, ctrl, ideal, env, loop, options, need_envelope, failed := {})
    exact_loop = replace(loop, range_error=0.0, bearing_error=0.0, heading_error=0.0, v_error=0.0, w_error=0.0)
    t_exact = t_star if exact_loop == loop else _proved_t_star(formation, ctrl, ideal, env, exact_loop, options,
                                                                need_envelope, {})[0]
    if t_star is not None and loop.period <= t_star:
        got = _chain(formation, ctrl, ideal, env, loop, options, True, need_envelope)
    else:
        got = _chain(formation, ctrl, ideal, env, loop, options, False, failed=failed)
        if got[0]:
            # T* is the bisection's last certified grid point, a lower bound on the threshold: a period between
            # it and the threshold is decided by its own exact chain, and when that certifies it is a proved T*
            got = _chain(formation, ctrl, ideal, env, loop, options, True, need_envelope)
            if got[0]:
                t_star, chain_star = loop.period, got
        if not got[0] and t_star is not None:
            got = (False, f"the period exceeds T* = {t_star * 1e3:.2f} ms; {got[1]}", [], [], None)
    ok, why, regions, certs, goal_env = got
    seconds = time.perf_counter() - start
    reg = [(r.e_l, r.e_psi, r.e_theta) for r in regions]
    extra = {"t_star_exact_state": t_exact}
    if chain_star is not None:
        star = [(r.e_l, r.e_psi, r.e_theta) for r in chain_star[2]]
        extra["at_t_star"] = {"domain": _reg_json(star[0]), "goal": _reg_json(star[-1])}
        if not ok:
            certs = [(f"t_star_{n}", c) for n, c in chain_star[3]]
    if not ok:
        return SampledResult(ctrl.name, Verdict.INCONCLUSIVE, f"T = {loop.period * 1e3:.2f} ms: {why}", loop,
                             reg[0] if reg else None, None, None, t_star, tuple(certs), tuple(reg), seconds, extra)
    return SampledResult(ctrl.name, Verdict.CERTIFIED, "", loop, reg[0], reg[-1], goal_env, t_star,
                         tuple(certs), tuple(reg), seconds, extra)


_T_STAR: dict = {}  # (formation, controller, ideal result, envelope, errors, options, need_envelope) -> (T*, chain)


def _proved_t_star(formation, ctrl, ideal, env, loop, options, need_envelope, failed):
    """T* found numerically, then its chain proved exactly (backing off by 0.8 up to four times); memoised."""
    key = (id(formation), ctrl.name, id(ideal), env,
           replace(loop, period=0.0, reference_v_change=0.0, reference_w_change=0.0), options, need_envelope)
    if key in _T_STAR and _T_STAR[key][0] is formation and _T_STAR[key][1] is ideal:
        return _T_STAR[key][2]
    out = None, None
    T = _t_star_numeric(formation, ctrl, ideal, env, loop, options, failed)
    for _ in range(4 if T is not None else 0):
        got = _chain(formation, ctrl, ideal, env, _with_period(loop, formation, T), options, True, need_envelope)
        if got[0]:
            out = T, got
            break
        T *= 0.8
    _T_STAR[key] = (formation, ideal, out)
    return out


def _reg_json(r):
    return None if r is None else {"e_l": r[0], "e_psi_deg": math.degrees(r[1]), "e_theta_deg": math.degrees(r[2])}


def _t_star_numeric(formation, ctrl, ideal, env, loop, options, failed: dict) -> float | None:
    """The largest period (geometric bisection) for which the chain holds numerically, or None."""
    def ok(T):
        return _chain(formation, ctrl, ideal, env, _with_period(loop, formation, T), options, False, failed=failed)[0]

    lo, hi = options.t_min, options.t_max
    if not ok(lo):
        return None
    if ok(hi):
        return hi
    for _ in range(options.bisection):
        mid = math.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def certify_sampled(formation: Formation, results: dict[str, ControllerResult], period: float | None = None,
                    options: SampledOptions = SampledOptions(), progress=None) -> dict[str, SampledResult]:
    """Sampled-loop certificates of every SBC of the config, leaders first (a follower of a follower uses its
    leader's sampled-loop goal envelope). Other kinds get an INCONCLUSIVE result saying why."""
    from hybrid.formation import toposort

    loop = loop_assumptions(formation, period)
    edges = [(ld, c.robot) for c in formation.controllers for ld in c.leaders]
    order = toposort([r.name for r in formation.robots], edges)
    envelopes: dict[str, Envelope] = {formation.reference.robot: reference_envelope(formation)}
    leaders = {ld for c in formation.controllers for ld in c.leaders}
    out: dict[str, SampledResult] = {}
    for robot in order:
        envs = []
        palette = formation.palette(robot) if robot != formation.reference.robot else []
        for ctrl in palette:
            ideal = results.get(ctrl.name)
            if ideal is None or not ctrl.leaders:
                continue
            if ideal.verdict is not Verdict.CERTIFIED:
                out[ctrl.name] = SampledResult(ctrl.name, Verdict.INCONCLUSIVE,
                                               "not certified for the idealised loop either", loop)
                continue
            if not certifier_of(ctrl).sampled_loop:
                out[ctrl.name] = SampledResult(ctrl.name, Verdict.INCONCLUSIVE,
                                               f"no sampled-data certificate is built for {ctrl.kind} yet: its "
                                               f"certificates hold for the idealised continuous loop only", loop)
                continue
            if ctrl.leader not in envelopes:
                out[ctrl.name] = SampledResult(ctrl.name, Verdict.INCONCLUSIVE,
                                               f"leader {ctrl.leader} has no sampled-loop goal envelope", loop)
                continue
            if progress:
                progress(f"sampled loop: {ctrl.name} at T = {loop.period:.4g} s and its T*")
            lead = envelopes[ctrl.leader]
            res = certify_sampled_sbc(formation, ctrl, ideal, lead, loop, options, need_envelope=robot in leaders)
            # the leader's input envelope the claim assumes (the Monte Carlo checks the leader's inputs against it)
            res = replace(res, extra={**res.extra, "leader_envelope": {
                "robot": ctrl.leader, "v_lo": float(lead.v_lo), "v_hi": float(lead.v_hi), "w": float(lead.w)}})
            out[ctrl.name] = res
            if res.envelope is not None:
                envs.append(res.envelope)
        if envs and len(envs) == len([c for c in palette if c.leaders]):
            envelopes[robot] = Envelope(min(e.v_lo for e in envs), max(e.v_hi for e in envs), max(e.w for e in envs))
    return out


def row_assumptions(formation: Formation, result: ControllerResult, check_input_limits: bool) -> dict:
    """What a controller row's (idealised-loop) verdict assumes, for the JSON and the text table."""
    robot = formation.robot(result.robot)
    limited = robot.v_max is not None or robot.w_max is not None
    leaders = formation.controller(result.controller).leaders
    ref = formation.reference.robot
    a = formation.assumptions
    region = []
    for ld in leaders:
        region.append(f"{ld}: V_min={a.V_min:g} <= v <= V_max={a.V_max:g}, |w| <= W_max={a.W_max:g}" if ld == ref
                      else f"{ld}: in its certified goal (cascade)")
    if not limited:
        saturation = "no input limits declared"
    elif check_input_limits:
        saturation = "excluded: the inputs are proved inside v_max/w_max on the domain"
    else:
        saturation = "not checked: certified for the unsaturated loop"
    return {"loop": "continuous-time law on the exact state and the exact leader velocities (idealised)",
            "sample_period_s": None, "range_noise_m": 0.0, "bearing_noise_deg": 0.0, "leader_velocity_error": 0.0,
            "leader_region": "; ".join(region) or "none", "saturation": saturation}


def sampled_row(formation: Formation, sampled: SampledResult | None) -> dict:
    """``t_star`` and the ``sampled_loop`` block of a controller row (None/INCONCLUSIVE when not analysed)."""
    if sampled is None:
        return {"t_star": None, "sampled_loop": None}
    a = sampled.assumptions.to_json()
    a["saturation"] = "excluded: the sampled law's inputs are proved inside v_max/w_max on every region"
    block = sampled.to_json()
    block["assumptions"] = a
    return {"t_star": sampled.t_star, "sampled_loop": block}
