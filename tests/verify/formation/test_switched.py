"""Switched stability of the 3-robot formation (Section 3.2): candidate (18), V4 claim, CLF, dwell time."""

from __future__ import annotations

import json
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import yaml

from hybrid.config import load_config, load_config_text
from proofs.verdict import Verdict
from sim.controllers import relative_geometry, sbc_law, ssc_law, wrap_angle
from verify.formation import switched as sw

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "three_robots.yaml"
OPTS = sw.SearchOptions(starts=6, seed=3)
SLICE = sw.SearchBox(fixed=(("l", Fraction(1)), ("e_theta", Fraction(0))))  # e_l13 = 0, e_theta13 = 0


def _mutated(d: float | None = None, k: float | None = None):
    cfg = yaml.safe_load(EXAMPLE.read_text())
    if d is not None:
        for r in cfg["robots"]:
            r["d"] = d
    if k is not None:
        for c in cfg["controllers"].values():
            for key in ("k1", "k2"):
                if key in c:
                    c[key] = k
    return load_config_text(yaml.safe_dump(cfg))


@pytest.fixture(scope="module")
def formation():
    return load_config(EXAMPLE)


@pytest.fixture(scope="module")
def candidate(formation):
    return sw.test_candidate_18(formation, options=OPTS)


# ---------------------------------------------------------------------------------------------- independent check
def _simulated_vdot(formation, mode: str, witness: sw.DecreaseWitness, h: float = 1e-4) -> float:
    """dV/dt by central differences of V along RK4 steps of the closed loop, with sim.controllers' laws."""
    f = formation
    poses = dict(witness.poses)
    point = dict(witness.point)
    v, w = float(point["v"]), float(point["w"])
    d = {r.name: r.d for r in f.robots}
    sb12, ssc = f.controller("SB12"), f.controller("S13S23")
    psi19 = math.acos(0.5) + sb12.psi_d  # eq. (19) with l^d = 1

    def rates(x):
        p1, p2, p3 = x[0], x[1], x[2]
        l, psi, _, e = relative_geometry(p1, p2, d["R2"])
        v2, w2, _ = sbc_law(l, psi, e, v, w, sb12.l_d, sb12.psi_d, sb12.k1, sb12.k2, d["R2"])
        ctrl = f.controller(f.mode(mode).controller_of("R3"))
        if ctrl.kind == "SBC":
            lead, (vl, wl) = (p1, (v, w)) if ctrl.leader == "R1" else (p2, (v2, w2))
            psi_d = psi19 if ctrl.leader == "R1" else ctrl.psi_d
            l, psi, _, e = relative_geometry(lead, p3, d["R3"])
            v3, w3, _ = sbc_law(l, psi, e, vl, wl, ctrl.l_d, psi_d, ctrl.k1, ctrl.k2, d["R3"])
        else:
            li, pi, gi, _ = relative_geometry(p1, p3, d["R3"])
            lj, pj, gj, _ = relative_geometry(p2, p3, d["R3"])
            v3, w3, _ = ssc_law(li, pi, gi, v, lj, pj, gj, v2, ssc.l_d[0], ssc.l_d[1], ssc.k1, d["R3"])
        out = []
        for p, (vv, ww) in zip((p1, p2, p3), ((v, w), (v2, w2), (v3, w3)), strict=True):
            out.append([vv * math.cos(p[2]), vv * math.sin(p[2]), ww])
        return np.array(out)

    def step(x, dt):
        k1 = rates(x)
        k2 = rates(x + dt / 2 * k1)
        k3 = rates(x + dt / 2 * k2)
        k4 = rates(x + dt * k3)
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def V(x):
        l13 = relative_geometry(x[0], x[2], d["R3"])[0]
        l23 = relative_geometry(x[1], x[2], d["R3"])[0]
        return 0.5 * ((ssc.l_d[0] - l13) ** 2 + (ssc.l_d[1] - l23) ** 2 + wrap_angle(x[0][2] - x[2][2]) ** 2)

    x0 = np.array([poses["R1"], poses["R2"], poses["R3"]], dtype=float)
    return float((V(step(x0, h)) - V(step(x0, -h))) / (2 * h))


# ---------------------------------------------------------------------------------------------- (18)
def test_candidate_18_refuted_in_q1_with_independently_verified_witness(formation, candidate):
    by_mode = {t.mode: t for t in candidate.modes}
    assert set(by_mode) == {"q1", "q2", "q3"}
    assert {m for m, _ in candidate.skipped_modes} == {"q4", "q5"}
    assert candidate.used_eq19 and candidate.psi_d_eq19 == pytest.approx(math.radians(150), abs=1e-12)
    t = by_mode["q1"]
    assert t.verdict is Verdict.REFUTED and t.controller == "SB13"
    w = t.witness
    assert w.proved and w.enclosure[0] > 0 and w.enclosure[1] - w.enclosure[0] < 1e-30 + 1e-12 * abs(w.value)
    sim_vdot = _simulated_vdot(formation, "q1", w)
    assert sim_vdot > 0
    assert sim_vdot == pytest.approx(w.value, rel=1e-5)


def test_candidate_18_refuted_in_every_leader_following_mode(formation, candidate):
    for t in candidate.modes:  # q2 (SB23C) and even the desired mode q3 (S13S23C)
        assert t.verdict is Verdict.REFUTED, t.mode
        assert _simulated_vdot(formation, t.mode, t.witness) == pytest.approx(t.witness.value, rel=1e-5)


def test_q3_refuted_arbitrarily_close_to_the_goal(formation):
    """V3's derivative is indefinite at second order in the desired mode: not even a local Lyapunov function."""
    r = sw.test_candidate_18(formation, box=sw.SearchBox(l=0.01, psi=0.01, e_theta=0.01), options=OPTS,
                             modes=("q3",))
    (t,) = r.modes
    assert t.verdict is Verdict.REFUTED and t.witness.V < 1e-3
    assert _simulated_vdot(formation, "q3", t.witness) > 0


def test_q1_slice_e_l_zero_e_theta_zero(formation):
    """At l13 = l13^d, e_theta = 0 (only psi13 off) dV/dt = -e4 l23' > 0 between l23^d and SB13C's goal."""
    r = sw.test_candidate_18(formation, box=SLICE, options=OPTS, modes=("q1",))
    (t,) = r.modes
    w = t.witness
    assert t.verdict is Verdict.REFUTED
    pt = dict(w.point)
    assert pt["l"] == 1 and pt["e_theta"] == 0
    ((_, (lo, hi)),) = r.goal_errors  # e4 at SB13C's goal: l23 != l23^d because d > 0
    assert 0.085 < lo <= hi < 0.0853
    errs = dict(w.errors)
    assert 0 < errs["e_jk"] < lo  # l23 lies strictly between its SB13C-goal value and l23^d
    # the slice supremum is ~ k2 e4(goal)^2 / 4 (l23 moves monotonically with psi13)
    assert w.value == pytest.approx(lo**2 / 4, rel=0.05)
    assert _simulated_vdot(formation, "q1", w) == pytest.approx(w.value, rel=1e-4)


def test_v4_claim_refuted_in_q1(candidate):
    v4 = {t.mode: t for t in candidate.v4_claim}
    assert set(v4) == {"q1", "q2"}
    t = v4["q1"]
    assert t.quantity == "e_jk*de_jk/dt" and t.verdict is Verdict.REFUTED and t.witness.enclosure[0] > 0


def test_tiny_d_changes_the_witnesses_as_predicted(formation):
    f = _mutated(d=1e-6)
    # e4 at SB13C's goal is O(d): the goal is (almost) the SSC's equilibrium
    lo, hi = sw.ssc_goal_error(f, "q1")
    assert 0 < lo <= hi < 1e-6
    r = sw.test_candidate_18(f, box=SLICE, options=OPTS, modes=("q1",))
    (t,) = r.modes
    # on the slice e_l13 = e_theta = 0 the witness shrinks to ~ k2 e4(goal)^2/4 ~ 1.9e-13 (from 1.8e-3 at d = 0.1)
    assert t.max_found is not None and t.max_found < 1e-12
    if t.witness is not None:
        assert t.witness.value == pytest.approx(lo**2 / 4, rel=0.05)
    # ... but the V4 claim still fails away from the goal: l13 = 0.2, psi13 = psi13^d, e_theta = 0
    psi19 = Fraction(sw.eq19_bearing(sw.follower_problem(f, None, True)[0])).limit_denominator(10**12)
    pt = {"l": Fraction(1, 5), "psi": psi19, "e_theta": Fraction(0), "v": Fraction(1, 2), "w": Fraction(0)}
    enc = sw.evaluate_point(f, "q1", pt)
    assert enc["e_jk*de_jk/dt"][0] > 0.02  # l23 decreases away from l23^d = 1 (e4 > 0, l23' < 0)
    assert enc["e_jk"][0] > 0.08
    assert enc["dV/dt"][1] < -0.6  # while V3 itself decreases there (k1 e1^2 dominates)
    # off the slice (e_theta free) (18) fails even harder: the e_theta coupling of w3 grows like 1/d
    full = sw.test_candidate_18(f, options=OPTS, modes=("q1",)).modes[0]
    assert full.verdict is Verdict.REFUTED and full.witness.value > 1e3


def test_reproducible_with_same_seed(formation):
    a = sw.test_candidate_18(formation, options=OPTS, modes=("q1",))
    b = sw.test_candidate_18(formation, options=OPTS, modes=("q1",))
    assert a.modes[0].witness.point == b.modes[0].witness.point
    assert a.modes[0].seed == OPTS.seed and a.modes[0].starts == OPTS.starts
    doc = json.loads(json.dumps(sw.to_json(a)))
    assert doc["modes"][0]["verdict"] == "refuted" and doc["modes"][0]["witness"]["proved"] is True


# ---------------------------------------------------------------------------------------------- CLF and dwell time
def test_common_lyapunov_impossible_modes_do_not_share_equilibrium(formation):
    r = sw.common_lyapunov_search(formation, degrees=(2,))
    assert r.verdict is Verdict.REFUTED and not r.shared_equilibrium
    off = {o.mode: o for o in r.offsets}
    assert off["q1"].moves_equilibrium and off["q2"].moves_equilibrium and not off["q3"].moves_equilibrium
    lo, hi = off["q1"].offset[1]  # de4/dt at x* in q1: SB13C drives l23 away from l23^d
    assert lo > 0.05
    assert dict(r.goal_errors)["q1"][0] > 0.085
    # the linear parts (Jacobians at x*, offsets dropped) do have a common quadratic Lyapunov function
    assert r.linear_parts[0][:2] == (2, "linearised") and r.P is not None


def test_dwell_time_positive_finite_and_decreases_with_gains(formation):
    r1 = sw.dwell_time(formation)
    assert r1.verdict is Verdict.LINEARISED and "LOCAL" in r1.statement and "LINEARISED" in r1.statement
    assert 0 < r1.tau < 100 and math.isfinite(r1.tau)
    assert r1.tau >= math.log(float(r1.mu)) / float(r1.rate) * (1 - 1e-12)
    for m in r1.modes:
        assert 0 < m.a <= m.b and m.c > 0 and m.rate == m.c / m.b
        assert all(e.real < 0 for e in m.eigenvalues)
    r2 = sw.dwell_time(_mutated(k=2.0))
    assert r2.verdict is Verdict.LINEARISED and r2.tau < r1.tau


# ---------------------------------------------------------------------------------------------- common SOS search
TWO_SSC = Path(__file__).resolve().parents[2] / "data" / "switched_two_ssc.yaml"


@pytest.fixture(scope="module")
def two_ssc():
    return load_config(TWO_SSC)


@pytest.fixture(scope="module")
def shared_result(two_ssc):
    return sw.common_lyapunov_search(two_ssc)


def _flipped(formation, name: str):
    """``formation`` with the gain of controller ``name`` sign-flipped (the schema itself rejects k1 <= 0)."""
    import dataclasses

    ctrls = tuple(dataclasses.replace(c, k1=-c.k1) if c.name == name else c for c in formation.controllers)
    return dataclasses.replace(formation, controllers=ctrls)


def test_example_nonexistence_proved_and_polynomial_search_skipped(formation):
    r = sw.common_lyapunov_search(formation)
    assert r.verdict is Verdict.REFUTED and not r.shared_equilibrium
    # one witness per mode that moves x*: both SBC modes; the desired SSC mode q3 fixes it
    wit = {w.mode: w for w in r.nonexistence}
    assert set(wit) == {"q1", "q2"}
    w = wit["q1"]
    assert w.x_star == (0, 0, 0) and w.desired_mode == "q3" and w.controller == "SB13"
    lo, hi = dict(zip(sw.COORDS, w.field_at_x_star, strict=True))[w.component]
    assert lo > 0 or hi < 0  # the enclosure excludes 0: proved
    assert w.mode_equilibrium is not None and w.mode_equilibrium[1][0] > 0.085  # SB13C's goal: e_jk != 0
    assert sw.recheck_nonexistence(formation, w) and sw.recheck_nonexistence(formation, wit["q2"])
    # the degree-2/4 search is skipped with the reason, and recorded per degree
    assert [(a.degree, a.status) for a in r.polynomial_search] == [(2, "skipped"), (4, "skipped")]
    assert "non-existence is proved" in r.polynomial_search[1].reason and r.polynomial_verdict == "skipped"
    doc = json.loads(json.dumps(sw.to_json(r)))  # backward compatible: old keys kept, new ones added
    assert doc["verdict"] == "refuted" and doc["linear_parts"][0][:2] == [2, "linearised"]
    assert doc["nonexistence"][0]["argument"] and doc["region"]["e_l"] == "1/20"


def test_recheck_rejects_a_forged_witness(formation, two_ssc):
    w = sw.common_lyapunov_search(formation, degrees=(2,)).nonexistence[0]
    import dataclasses

    assert not sw.recheck_nonexistence(formation, dataclasses.replace(w, mode="q3"))  # q3 fixes x*


def test_shared_equilibrium_certified_at_degree_2(shared_result):
    r = shared_result
    assert r.shared_equilibrium and not r.nonexistence
    assert r.verdict is Verdict.CERTIFIED and r.polynomial_verdict == "certified"
    assert [(a.degree, a.status) for a in r.polynomial_search] == [(2, "certified"), (4, "not needed")]
    assert r.polynomial_search[0].check_valid is True
    assert r.recast_residual is not None and r.recast_residual < 1e-9  # recast == the derived laws' field
    assert r.certificate["claim"]["kind"] == "common_lyapunov" and len(r.side_certificates) == 2


def _write(tmp_path, doc, name):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def _check_cli(path) -> int:
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "verify", "check-certificate", str(path)], capture_output=True,
                          text=True, cwd=Path(__file__).resolve().parents[3]).returncode


def test_shared_certificates_accepted_by_cli_and_tampering_rejected(shared_result, tmp_path):
    from proofs.certificate import certificate_from_json
    from proofs.checker import check_certificate

    r = shared_result
    assert all(check_certificate(certificate_from_json(doc)).valid for doc in r.side_certificates)
    assert _check_cli(_write(tmp_path, r.certificate, "common.json")) == 0
    # the same identities for a V without its s_theta^2 term (state index 2): must not pass
    bad = json.loads(json.dumps(r.certificate))
    bad["claim"]["V"] = [t for t in bad["claim"]["V"] if t[0][2] == 0]
    assert bad["claim"]["V"] != r.certificate["claim"]["V"]
    assert _check_cli(_write(tmp_path, bad, "bad.json")) == 1
    bad2 = json.loads(json.dumps(r.certificate))
    bad2["claim"]["modes"][0][0] = bad2["claim"]["modes"][0][2]  # e_ik' := s': another system
    assert not check_certificate(certificate_from_json(bad2)).valid


def test_sign_flipped_gain_not_certified(two_ssc):
    f = _flipped(two_ssc, "S13S23F")
    r = sw.common_lyapunov_search(f)
    assert r.verdict is Verdict.REFUTED and r.certificate is None
    (w,) = r.nonexistence
    assert w.mode == "q2" and "k = -2" in w.argument and w.kind == "unstable_mode"
    assert sw.recheck_nonexistence(f, w) and not sw.recheck_nonexistence(two_ssc, w)
    assert all(a.status == "skipped" for a in r.polynomial_search)
    # and the degree-2 search itself finds nothing for the mutated modes (margin < 0): no certificate either way
    prob, _ = sw.follower_problem(f, None, True)
    rc, _ = sw.ssc_recast(prob, ["q1", "q2"])
    from proofs.polynomial import Polynomial

    V = sw.SOS_STATES + sw.SOS_PARAMS
    P = {n: Polynomial.variable(V, n) for n in V}
    fields = sw.mode_fields(rc, V, (Fraction(9, 20), Fraction(11, 20)))
    up = {"c_theta": P["c_theta"] + 1}
    one = Polynomial.constant(V, 1)
    e2 = P["e_ik"] ** 2 + P["e_jk"] ** 2
    hyps = (("disc", (one.scale(Fraction(1, 400)) - e2)), ("heading", P["c_theta"] - Fraction(49, 50)),
            ("sector", e2.scale(4) - P["g_x"] ** 2 - P["g_y"] ** 2))
    from verify.solvers import SolverOptions

    coeffs, t, _ = sw.v_search([tuple(x.substitute(up) for x in fq) for fq in fields],
                               tuple((n, g.substitute(up)) for n, g in hyps),
                               ("circle", (P["s_theta"] ** 2 + P["c_theta"] ** 2 - 1).substitute(up)), V, 2,
                               SolverOptions())
    assert coeffs is None or t < 0


def test_sbc_modes_sharing_nothing_not_recast(formation):
    """The recast covers SSC modes; asking it about an SBC mode is reported, never certified."""
    prob, _ = sw.follower_problem(formation, None, True)
    rc, why = sw.ssc_recast(prob, ["q1", "q3"])
    assert rc is None and "SSC modes only" in why


def test_dwell_time_states_it_uses_the_linearisation(formation):
    r = sw.dwell_time(formation, modes=("q3",))
    assert "linearisation only" in r.lyapunov_functions and "not used" in r.lyapunov_functions


def test_dual_interval_backend_encloses_value_and_gradient():
    """The rigorous-Jacobian backend: forward-mode duals over intervals enclose f and grad f (analytic here)."""
    import math

    import mpmath

    from verify.formation.switched.backends import Dual, DualIntervalBackend, IntervalBackend, interval_precision

    x0, y0 = Fraction(3, 5), Fraction(-2, 7)
    old = mpmath.iv.prec
    with interval_precision(120):
        assert mpmath.iv.prec == 120
        B = DualIntervalBackend
        one, zero = IntervalBackend.const(Fraction(1)), IntervalBackend.const(Fraction(0))
        x = Dual(IntervalBackend.const(x0), (one, zero))
        y = Dual(IntervalBackend.const(y0), (zero, one))
        f = B.atan2(y, x) * B.sqrt(x) + B.sin(x) * B.cos(y) / (1 + x) - x**2
        fx, fy = float(x0), float(y0)
        r2 = fx * fx + fy * fy
        value = math.atan2(fy, fx) * math.sqrt(fx) + math.sin(fx) * math.cos(fy) / (1 + fx) - fx * fx
        d_x = (-fy / r2 * math.sqrt(fx) + math.atan2(fy, fx) / (2 * math.sqrt(fx))
               + (math.cos(fx) * (1 + fx) - math.sin(fx)) * math.cos(fy) / (1 + fx) ** 2 - 2 * fx)
        d_y = fx / r2 * math.sqrt(fx) - math.sin(fx) * math.sin(fy) / (1 + fx)
        for enc, truth in ((f.val, value), (f.grad[0], d_x), (f.grad[1], d_y)):
            assert enc.a <= truth + 1e-12 and truth - 1e-12 <= enc.b and enc.delta < 1e-20
    assert mpmath.iv.prec == old  # restored on exit
    with pytest.raises(ValueError):
        x ** -1
