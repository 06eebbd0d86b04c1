"""The claims table: verdicts on the shipped example, mutations of the printed formulas, the CLI."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import sympy as sp

from hybrid.config import load_config
from hybrid.formation import SBC
from hybrid.paper import PAPER, P
from hybrid.paper_claims import _eq19_residual as eq19_residual
from hybrid.paper_claims import build_claims
from verify.cli import main

ROOT = Path(__file__).resolve().parents[2]
THREE = load_config(ROOT / "examples" / "three_robots.yaml")
SIX = load_config(ROOT / "examples" / "six_robots.yaml")

EXPECTED_THREE = {
    "eq1": "confirmed", "eq2-3": "confirmed", "eq4": "confirmed", "eq5": "confirmed", "eq5-exact": "confirmed",
    "eq6-7": "confirmed", "eq8": "confirmed", "eq9": "confirmed", "eq10-11": "confirmed", "eq12": "confirmed",
    "sdoc-singular": "refuted", "ssc-singular": "confirmed", "eq13": "confirmed", "eq14": "conditional",
    "eq15": "confirmed", "eq16": "confirmed", "eq17": "confirmed", "mode:q4": "conditional",
    "mode:q5": "confirmed", "eq19": "conditional", "thm2.1": "conditional", "thm2.2": "conditional",
}


@pytest.fixture(scope="module")
def three_claims():
    return {c.id: c for c in build_claims(THREE)}


def _verdicts(printed, formation=THREE):
    return {c.id: c.verdict for c in build_claims(formation, printed)}


def test_three_robot_verdicts(three_claims):
    assert {k: c.verdict for k, c in three_claims.items()} == EXPECTED_THREE


def test_evidence_is_residual_or_witness(three_claims):
    assert "= 0, 0" in three_claims["eq2-3"].evidence
    assert "k = 0" in three_claims["sdoc-singular"].condition_or_counterexample
    assert "(2k+1) pi/2" in three_claims["sdoc-singular"].condition_or_counterexample
    assert "-0.0852" in three_claims["eq19"].evidence  # l23 - l23^d at d = 0.1
    assert "v_i > 0" in three_claims["eq14"].condition_or_counterexample
    assert "w_i (1 - (l/d) cos(e_theta + psi))" in three_claims["eq14"].evidence
    assert "14.149 deg" in three_claims["thm2.1"].evidence  # asin(W_max (d + l)/V_min)


# -- mutations: one sign flipped in a printed formula -> the claim is refuted --------------------
S, B, G, L = P.s_ij, P.b_ij, P.gamma_ij, P.ij.l


@pytest.mark.parametrize(("mutation", "refuted"), [
    (dict(eq2=S * sp.cos(G) + L * sp.sin(G) * (B + P.ij.w_i) + P.ij.v_i * sp.cos(P.ij.theta_i - P.ij.theta_j)),
     {"eq2-3", "eq5", "eq5-exact", "eq15", "eq16", "eq17", "mode:q4", "mode:q5"}),
    (dict(eq4=(PAPER.eq4[0], -P.k1 * (P.l_d - L), PAPER.eq4[2])), {"eq4", "eq5", "eq5-exact", "eq15"}),
    (dict(eq7=-PAPER.eq7), {"eq6-7", "eq8", "eq17"}),
    (dict(eq9=(PAPER.eq9[0], PAPER.eq9[1], -PAPER.eq9[2], PAPER.eq9[3])), {"eq9"}),
    (dict(eq11=-PAPER.eq11), {"eq10-11", "eq12", "mode:q5"}),
    (dict(eq1=(P.v * sp.cos(P.theta), -P.v * sp.sin(P.theta), P.w)), {"eq2-3", "eq5-exact", "eq9"}),
    (dict(eq13=P.ij.w_j - P.ij.w_i), {"eq13"}),
    (dict(eq14_nominal=P.ij.v_i / P.ij.d * sp.sin(P.e_theta)), {"eq14"}),
], ids=["sign-in-2", "k1-in-4", "sign-in-7", "sign-in-9", "sign-in-11", "y-in-1", "sign-in-13", "sign-in-14"])
def test_mutated_printed_formula_is_refuted(mutation, refuted):
    verdicts = _verdicts(dataclasses.replace(PAPER, **mutation))
    for cid in refuted:
        assert verdicts[cid] == "refuted", cid


def test_corrected_singular_set_is_confirmed():
    corrected = dataclasses.replace(PAPER, sdoc_singular=(2 * P.k_int + 1) * sp.pi / 2)
    claims = {c.id: c for c in build_claims(THREE, corrected)}
    assert claims["sdoc-singular"].verdict == "confirmed"


def test_flipped_gain_in_config_is_refuted():
    ctrls = tuple(dataclasses.replace(c, k1=-c.k1) if isinstance(c, SBC) and c.name == "SB12" else c
                  for c in THREE.controllers)
    verdicts = {c.id: c.verdict for c in build_claims(dataclasses.replace(THREE, controllers=ctrls))}
    assert verdicts["eq4"] == "refuted"


# -- (19) -------------------------------------------------------------------------------------
def test_eq19_residual_vanishes_only_for_d_zero():
    args = (1, 1, 1, sp.pi / 2)
    assert sp.simplify(eq19_residual(PAPER, *args, 0)) == 0
    assert sp.simplify(eq19_residual(PAPER, *args, 0, sign=-1)) == 0  # the mirror solution
    assert abs(float(eq19_residual(PAPER, *args, sp.Rational(1, 10)))) > 1e-2
    d = sp.Symbol("d", positive=True)
    assert sp.limit(eq19_residual(PAPER, *args, d), d, 0) == 0


def test_eq19_wrong_law_of_cosines_is_refuted():
    wrong = dataclasses.replace(PAPER, eq19=sp.acos((P.l12d**2 + P.l13d**2 + P.l23d**2) / (4 * P.l12d * P.l13d))
                                + P.psi12d)
    claims = {c.id: c for c in build_claims(THREE, wrong)}
    assert claims["eq19"].verdict == "refuted"


# -- other configs and the CLI ----------------------------------------------------------------
def test_six_robots_all_modes():
    claims = {c.id: c for c in build_claims(SIX)}
    for mode in (m.name for m in SIX.modes):
        assert claims[f"mode:{mode}"].verdict == "confirmed"
    assert claims["eq19"].verdict == "conditional"
    ssc = [c for _, c in SIX.mode(SIX.desired_mode).assignment if SIX.controller(c).kind == "SSC"]
    assert any(name in claims["thm2.2"].evidence for name in ssc)


def test_cli_derive_writes_every_row(tmp_path, capsys):
    out = tmp_path / "claims.json"
    assert main(["derive", str(ROOT / "examples" / "three_robots.yaml"), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "sdoc-singular" in text and "refuted" in text
    data = json.loads(out.read_text())
    assert {row["id"]: row["verdict"] for row in data["claims"]} == EXPECTED_THREE
    assert set(data["claims"][0]) == {"id", "statement", "verdict", "condition_or_counterexample", "evidence"}


def test_cli_derive_bad_input(tmp_path, capsys):
    assert main(["derive", str(tmp_path / "missing.yaml")]) == 2
    assert "file not found" in capsys.readouterr().err
    assert main(["derive", str(ROOT / "examples" / "sbc_experiment.yaml"), "--json",
                 str(tmp_path / "no" / "dir.json")]) == 2


ODD = """
name: odd
description: two robots, piecewise reference, polygon obstacle
seed: 2
robots:
  - {name: A, pose: [0.0, 0.0, 0.0], d: 0.2}
  - {name: B, pose: [-1.0, 0.5, 0.0], d: 0.2}
reference:
  robot: A
  piecewise:
    - {v: 0.3, w: 0.0, until: 5}
    - {v: 0.3, w: 0.1}
controllers:
  SBAB: {type: SBC, robot: B, leader: A, l_d: 1.0, psi_d: 200.0, k1: 2.0, k2: 0.5}
  AV: {type: SDoC, robot: B, leader: A, obstacle: wall, l_d: 1.0, delta0: 0.4, k0: 1.0, k1: 1.0}
  NAV: {type: AutonNavig, robot: B, speed: 0.5, k: 1.0}
obstacles:
  wall: {type: polygon, vertices: [[2, 2], [3, 2], [3, 3]]}
sensors: {r1: 1.5, r2: 3.0, rate: 30, range_noise: 0.01, bearing_noise: 0.5}
modes:
  m1: {B: SBAB}
  m2: {B: AV}
  m3: {B: NAV}
desired_mode: m1
assumptions: {V_min: 0.25, V_max: 0.35, W_max: 0.1, c1: 0.9, c2: 0.5}
simulation: {duration: 10.0}
"""


def test_other_config_shapes():
    from hybrid.config import load_config_text

    claims = {c.id: c for c in build_claims(load_config_text(ODD))}
    assert claims["mode:m1"].verdict == "confirmed" and claims["mode:m2"].verdict == "confirmed"
    assert claims["mode:m3"].verdict == "conditional"  # AutonNavig only
    assert claims["thm2.2"].evidence == "no SSC in this config"
