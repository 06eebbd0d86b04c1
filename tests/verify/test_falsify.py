"""IPOPT counterexample search and exact / interval witness re-checks."""

from dataclasses import replace
from fractions import Fraction

from formcert_systems import pendulum, vanderpol

from proofs.certificate import Claim
from proofs.claims import LevelClaimData
from proofs.polynomial import Polynomial
from proofs.verdict import Witness, check_witness
from verify.falsify import FalsifyOptions, falsify_roa

F = Fraction


def test_vanderpol_witness_bounds_the_level_from_above():
    system, V = vanderpol()
    res = falsify_roa(system, V, FalsifyOptions(starts=12, seed=3))
    assert res.witness is not None and res.witness_check.valid
    # true level 2.3044776: the witness is an upper bound, and a tight one
    assert 2.3044 <= res.upper_bound <= 2.32
    claim = Claim("roa", system, LevelClaimData(V, res.witness.level))
    assert check_witness(res.witness, claim).valid
    # the same point does not refute a lower level
    low = replace(res.witness, level=F(2))
    assert not check_witness(low, Claim("roa", system, LevelClaimData(V, F(2)))).valid
    # nor does the equilibrium
    origin = Witness((("x1", F(0)), ("x2", F(0))), F(3))
    assert not check_witness(origin, Claim("roa", system, LevelClaimData(V, F(3)))).valid


def test_seeded_runs_are_reproducible():
    system, V = vanderpol()
    a = falsify_roa(system, V, FalsifyOptions(starts=4, seed=7))
    b = falsify_roa(system, V, FalsifyOptions(starts=4, seed=7))
    assert a.witness == b.witness


def test_trig_witness_checked_with_intervals():
    system, _ = pendulum()
    s, c, w = (Polynomial.variable(system.variables, n) for n in system.states)
    V = (1 - c) + w * w  # not a good V: dV/dt = -s w - 2 w^2 > 0 for small w < 0 < s
    res = falsify_roa(system, V, FalsifyOptions(starts=12, seed=0))
    assert res.witness is not None and res.witness_check.valid
    names = dict(res.witness.original_point)
    assert set(names) == {"theta", "w"}
    claim = Claim("roa", system, LevelClaimData(V, res.witness.level))
    assert check_witness(res.witness, claim).valid
    # a hand-made point where dV/dt < 0 is not a witness
    bad = Witness((("theta", F(1, 2)), ("w", F(1, 2))), F(10))
    assert not check_witness(bad, Claim("roa", system, LevelClaimData(V, F(10)))).valid
