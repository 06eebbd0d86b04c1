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


# ---- sampled rays (the default upper bound of `verify roa`) --------------------------------------
def test_sampled_rays_bound_the_level_tightly_and_from_above():
    from formcert_systems import true_level_planar

    from verify.falsify import SampleOptions, sampled_roa_bound

    system, V = vanderpol()
    truth = true_level_planar(system, V)
    res = sampled_roa_bound(system, V, 2.3, SampleOptions(seed=0))
    assert res.witness is not None and res.witness_check.valid
    assert truth * (1 - 1e-9) <= res.upper_bound <= truth * 1.01
    # the witness refutes its own level, exactly, and not a level below the true one
    assert check_witness(res.witness, Claim("roa", system, LevelClaimData(V, res.witness.level))).valid
    low = replace(res.witness, level=F(2))
    assert not check_witness(low, Claim("roa", system, LevelClaimData(V, F(2)))).valid
    assert sampled_roa_bound(system, V, 2.3, SampleOptions(seed=0)).witness == res.witness  # seeded


def test_sampled_rays_with_parameters_angles_and_no_counterexample():
    from verify.falsify import SampleOptions, sampled_roa_bound

    # x' = -x + a x^3 with a in [1/2, 1], V = x^2: dV/dt >= 0 from |x| = 1 (a = 1), so the bound is ~1
    v = ("x", "a")
    x, a = (Polynomial.variable(v, n) for n in v)
    from proofs.certificate import SystemSpec

    system = SystemSpec(("x",), ("a",), (-x + a * x * x * x,), (F(0),), ((F(1, 2), F(1)),))
    res = sampled_roa_bound(system, x * x, 1.0, SampleOptions(seed=1))
    assert res.witness_check.valid and 1.0 <= res.upper_bound <= 1.01
    assert dict(res.witness.original_point)["a"] == 1  # the worst vertex of the parameter box
    # globally stable: no point with dV/dt >= 0 exists, none is reported
    stable = SystemSpec(("x",), (), (-x.rename(("x",)),), (F(0),))
    assert sampled_roa_bound(stable, Polynomial.variable(("x",), "x") ** 2, 1.0).upper_bound is None
    # the pendulum in (s, c, w): rays in the original (theta, w), the witness checked with intervals
    psys, pV = pendulum(F(1, 2))
    pres = sampled_roa_bound(psys, pV, 1.0)
    assert pres.upper_bound is None or pres.witness_check.valid
