"""Two-sided orientation bands: the exact ``angle_interval`` claim, its search, and ``verify bounds --json``."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from hybrid.config import load_config
from proofs.certificate import AngleRecast, Certificate, Claim, OriginalSystem, SystemSpec
from proofs.checker import check_certificate
from proofs.formation_claims import AngleIntervalData, vertices
from proofs.polynomial import Polynomial
from verify.exact_rounding import near
from verify.formation.bands import goal_interval
from verify.formation.internal import OutputBox, _derived_sbc_w, sbc_internal_model
from verify.formation.kit import BAND_DEN, DomainOptions, reference_envelope, scan_band

ROOT = Path(__file__).resolve().parents[3]


def _toy(p_box):
    """e' = -sin(e) + p (p in the box), recast in (s, c): the band is [asin(p_lo), asin(p_hi)]."""
    v = ("s", "c", "p")
    s, c, p = (Polynomial.variable(v, x) for x in v)
    g = p - s
    return SystemSpec(states=("s", "c"), parameters=("p",), dynamics=(c * g, -(s * g)),
                      equilibrium=(Fraction(0), Fraction(1)), parameter_box=(p_box,),
                      angles=(AngleRecast("e", "s", "c"),), original=OriginalSystem(("e",), ("p - sin(e)",)))


def _check(system, ends) -> bool:
    cert = Certificate(claim=Claim("angle_interval", system, AngleIntervalData(*ends)), identities=())
    return check_certificate(cert).valid


def _t(e):
    return Fraction(math.tan(e / 2)).limit_denominator(10**8)


def test_exact_claim_on_a_lopsided_toy_band():
    system = _toy((Fraction(1, 10), Fraction(3, 10)))
    lo, hi = math.asin(0.1), math.asin(0.3)  # e' > 0 below asin(0.1), e' < 0 above asin(0.3)
    assert _check(system, (_t(-2.0), _t(lo - 1e-4), _t(hi + 1e-4), _t(2.0)))
    # each end just inside the true band is rejected (a root of e' at the vertex that makes it)
    assert not _check(system, (_t(-2.0), _t(lo + 1e-3), _t(hi + 1e-4), _t(2.0)))
    assert not _check(system, (_t(-2.0), _t(lo - 1e-4), _t(hi - 1e-3), _t(2.0)))
    # an outer end past pi - asin(0.3) (where -sin(e) + p turns positive again) is rejected
    assert not _check(system, (_t(-2.0), _t(lo - 1e-4), _t(hi + 1e-4), _t(math.pi - 0.2)))


@pytest.fixture(scope="module")
def sb12_model():
    three = load_config(ROOT / "examples" / "three_robots.yaml")
    o = DomainOptions()
    box = OutputBox(Fraction(repr(o.goal_e_l)), near(o.goal_e_psi, BAND_DEN, up=True))
    return sbc_internal_model(three.controller("SB12"), 0.1, reference_envelope(three), box)


def test_three_robot_sb12_band_is_lopsided_certified_and_tight(sb12_model):
    scan = scan_band(sb12_model, 4000)
    interval, why = goal_interval(sb12_model, scan.inner, scan.outer)
    assert interval is not None, why
    assert check_certificate(interval.certificate).valid
    w = interval.worst
    assert interval.lower <= w.lower < 0 < w.upper <= interval.upper
    assert interval.width_ratio <= 1.10  # within 10% of the worst case's width
    assert abs(w.lower) < 0.8 * w.upper  # lopsided: the symmetric bound wastes the lower side
    assert max(-interval.lower, interval.upper) <= scan.inner * 1.05 + 1e-3
    # independent check: the internal dynamics driven by random vertex inputs end up inside the band
    f = sb12_model.e_dot_numeric()
    verts = np.array([[float(x) for x in v] for v in vertices(sb12_model.box)])
    rng = np.random.default_rng(3)
    for e0 in (-1.2, 1.2):
        e, late = e0, []
        for step in range(20_000):
            if step % 300 == 0:
                p = verts[rng.integers(len(verts))]
            e += 1e-3 * f(e, *p)
            if step > 10_000:
                late.append(e)
        assert interval.lower <= min(late) and max(late) <= interval.upper


def test_tampered_ends_and_flipped_law_are_rejected(sb12_model):
    scan = scan_band(sb12_model, 4000)
    interval, _ = goal_interval(sb12_model, scan.inner, scan.outer)
    data = interval.certificate.claim.data
    narrower = replace(data, upper_inner=(data.upper_inner + data.lower_inner) / 2)
    bad = replace(interval.certificate, claim=Claim("angle_interval", interval.certificate.claim.system, narrower))
    assert not check_certificate(bad).valid
    v_i = sp.Symbol("v_i", real=True)
    three = load_config(ROOT / "examples" / "three_robots.yaml")
    flipped = sbc_internal_model(three.controller("SB12"), 0.1, reference_envelope(three),
                                 OutputBox(Fraction(1, 500), Fraction(1, 1000)), law_w=_derived_sbc_w().subs(v_i, -v_i))
    wrong = Certificate(claim=Claim("angle_interval", flipped.system, data), identities=())
    assert not check_certificate(wrong).valid


def test_bounds_json_carries_both_ends(tmp_path):
    out = tmp_path / "b.json"
    cmd = [sys.executable, "-m", "verify", "bounds", str(ROOT / "examples" / "sbc_experiment.yaml"), "--sweep", "0",
           "--json", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    (row,) = json.loads(out.read_text())["rows"]
    lo, hi = row["e_theta_lower_deg"], row["e_theta_upper_deg"]
    wlo, whi = row["worst_lower_deg"], row["worst_upper_deg"]
    assert lo <= wlo < 0 < whi <= hi
    assert (hi - lo) <= 1.10 * (whi - wlo)
    assert max(-lo, hi) <= row["e_theta_bound_deg"] + 1e-9  # never looser than the symmetric bound
    assert "two-sided band" in proc.stdout
