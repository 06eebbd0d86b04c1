"""Candidate (18) of the paper, tested in every leader-following mode of the follower.

:math:`V_k = \\tfrac12[(l_{ik}^d - l_{ik})^2 + (l_{jk}^d - l_{jk})^2 + (\\theta_i - \\theta_k)^2]`, with the
leaders at their equilibrium. A CasADi/IPOPT multi-start searches for :math:`\\dot V > 0`; a mode is REFUTED
only by a witness whose rate is proved positive with interval arithmetic at a rational point, otherwise it
is INCONCLUSIVE ("no counterexample found"). The V4 claim of Section 3.2 (:math:`e_4\\dot e_4 \\le 0` in
the SBC modes) is tested the same way.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from fractions import Fraction

import mpmath
import numpy as np

from hybrid.formation import Formation
from proofs.verdict import Verdict, Witness
from verify.exact_rounding import on_grid

from .backends import CasadiBackend
from .enclosures import desired_bearing, enclose, goal_error
from .geometry import follower_quantities
from .problem import FollowerProblem, bearing_of, follower_problem, leader_following_modes
from .results import Candidate18Result, DecreaseWitness, ModeTest, SearchBox, SearchOptions

__all__ = ["test_candidate_18"]


def _search(prob: FollowerProblem, mode: str, quantity: str, box: SearchBox, opts: SearchOptions) -> ModeTest:
    """Multi-start IPOPT maximisation of ``quantity`` over ``box``; REFUTED only by a proved witness."""
    t0 = time.perf_counter()
    f = prob.formation
    ctrl_name = f.mode(mode).controller_of(prob.follower)
    A = f.assumptions
    centre = {"l": float(prob.ssc.l_d[0]), "psi": desired_bearing(prob), "e_theta": 0.0}
    lo = {"l": centre["l"] - box.l, "psi": centre["psi"] - box.psi, "e_theta": -box.e_theta,
          "v": A.V_min, "w": 0.0 if box.w_zero else -A.W_max}
    hi = {"l": centre["l"] + box.l, "psi": centre["psi"] + box.psi, "e_theta": box.e_theta,
          "v": A.V_max, "w": 0.0 if box.w_zero else A.W_max}
    fixed = dict(box.fixed)
    for k, val in fixed.items():
        lo[k] = hi[k] = float(val)
    names = ("l", "psi", "e_theta", "v", "w")
    B = CasadiBackend()
    ca = B.module
    z = ca.SX.sym("z", 5)
    q = follower_quantities(prob, B, mode, *(z[n] for n in range(5)))
    solver = ca.nlpsol("switched", "ipopt", {"x": z, "f": -q[quantity]},
                       {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes",
                        "ipopt.max_iter": opts.max_iterations})
    rng = np.random.default_rng(opts.seed)
    lbx, ubx = [lo[n] for n in names], [hi[n] for n in names]
    best: DecreaseWitness | None = None
    best_float: float | None = None
    for _ in range(opts.starts):
        x0 = [float(rng.uniform(a, b)) if b > a else a for a, b in zip(lbx, ubx, strict=True)]
        try:
            sol = solver(x0=x0, lbx=lbx, ubx=ubx)
        except RuntimeError:
            continue
        xs = [float(x) for x in np.asarray(sol["x"]).ravel()]
        val = -float(sol["f"])
        if not math.isfinite(val):
            continue
        best_float = val if best_float is None else max(best_float, val)
        if val <= 0:
            continue
        point = {}
        for n, x, a, b in zip(names, xs, lbx, ubx, strict=True):
            if n in fixed:
                point[n] = Fraction(fixed[n])
                continue
            den = opts.denominator
            r = Fraction(x).limit_denominator(den)
            if r < Fraction(a):
                r = on_grid(a, den, up=True)
            if r > Fraction(b):
                r = on_grid(b, den, up=False)
            point[n] = r
        if box.w_zero and "w" not in fixed:
            point["w"] = Fraction(0)
        w = _witness(prob, mode, quantity, point)
        if w.proved and (best is None or w.enclosure[0] > best.enclosure[0]):
            best = w
    seconds = time.perf_counter() - t0
    if best is not None:
        verdict, reason = Verdict.REFUTED, f"{quantity} > 0 proved at a rational point (interval arithmetic)"
    else:
        verdict = Verdict.INCONCLUSIVE
        reason = ("no counterexample found" + (f" (best float value {best_float:.3g})" if best_float is not None
                                               else " (no start converged)"))
    return ModeTest(mode, ctrl_name, quantity, verdict, best, best_float, box, reason, opts.starts, opts.seed,
                    seconds)


def _witness(prob: FollowerProblem, mode: str, quantity: str, point: Mapping[str, Fraction]) -> DecreaseWitness:
    enc = enclose(prob, mode, point)
    poses = []
    for robot, pose in enc["_poses"].items():  # type: ignore[union-attr]
        poses.append((robot, tuple(float(mpmath.mpf(c.mid)) if hasattr(c, "mid") else float(c) for c in pose)))
    lo_, hi_ = enc[quantity]
    pt = tuple((k, Fraction(point[k])) for k in ("l", "psi", "e_theta", "v", "w"))
    wit = Witness(pt, Fraction(enc["V"][1]).limit_denominator(10**12) + Fraction(1, 10**12), "switched_decrease")
    return DecreaseWitness(mode, quantity, pt, tuple(poses), 0.5 * (lo_ + hi_), (lo_, hi_),
                           bool(enc[f"_proved_{quantity}"][0]), enc["V"][1],
                           tuple((k, 0.5 * sum(enc[k])) for k in ("e_ik", "e_jk", "e_theta")), wit)


def test_candidate_18(formation: Formation, follower: str | None = None, box: SearchBox = SearchBox(),
                      options: SearchOptions = SearchOptions(), v4_box: SearchBox | None = None,
                      use_eq19: bool = True, modes: tuple[str, ...] | None = None) -> Candidate18Result:
    """Test (18) in every leader-following mode of ``follower`` and the V4 claim in its SBC modes.

    ``box``: neighbourhood of the desired point searched for ``dV/dt > 0``; ``v4_box``: for
    ``e4 de4/dt > 0`` (default: ``box``). ``use_eq19``: the SBC w.r.t. leader ``i`` uses psi^d from (19).
    """
    t0 = time.perf_counter()
    prob, psi19 = follower_problem(formation, follower, use_eq19)
    use, skip = leader_following_modes(prob)
    if modes is not None:
        use = [m for m in use if m in modes]
    psi_cfg = None
    for c in formation.palette(prob.follower):
        point = bearing_of(c)
        if point is not None and point.leader == prob.leaders[0]:
            psi_cfg = point.psi_d
    tests, v4, goals = [], [], []
    for m in use:
        tests.append(_search(prob, m, "dV/dt", box, options))
        point = bearing_of(formation.controller(formation.mode(m).controller_of(prob.follower)))
        if point is not None:  # a bearing law (SBC): the V4 claim is about the separation it does not control
            other = "e_jk*de_jk/dt" if point.leader == prob.leaders[0] else "e_ik*de_ik/dt"
            v4.append(_search(prob, m, other, v4_box or box, options))
            g = goal_error(prob, m)
            if g is not None:
                goals.append((m, g))
    return Candidate18Result(prob.follower, prob.leaders, formation.desired_mode, psi19, psi_cfg,
                             use_eq19 and psi19 is not None, tuple(tests), tuple(v4), tuple(goals), tuple(skip),
                             seconds=time.perf_counter() - t0)
