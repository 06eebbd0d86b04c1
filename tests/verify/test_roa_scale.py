"""Scale (sign-symmetry Gram blocks, one SDP per strict obligation) and input scope (algebraic constants
as proved parameter intervals, one-line refusals of what stays out of scope)."""

import argparse
import sys
from fractions import Fraction
from pathlib import Path

import pytest

from proofs.certificate import read_certificate
from proofs.checker import check_certificate
from proofs.polynomial import Polynomial
from proofs.verdict import Verdict
from verify.commands import roa as roa_cmd
from verify.roa import largest_roa_level
from verify.sos.symmetry import sign_symmetries, split_by_character
from verify.system_file import SystemFileError, load_system_text

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))


def test_sign_symmetries_and_blocks():
    v = ("x", "y", "z")
    x, y, z = (Polynomial.variable(v, n) for n in v)
    assert sorted(sign_symmetries([x * x + y * y + z * z], 3)) == [(0, 0, 1), (0, 1, 0), (1, 0, 0)]
    # x*y couples the signs of x and y; z still flips alone
    syms = sign_symmetries([x * y + z * z], 3)
    assert len(syms) == 2 and all((s[0] + s[1]) % 2 == 0 for s in syms)
    assert sign_symmetries([x + y * y * z], 3) == [(0, 1, 0)]
    blocks = split_by_character([(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0)], syms)
    assert sorted(len(b) for b in blocks) == [1, 1, 2] and {(1, 0, 0), (0, 1, 0)} in [set(b) for b in blocks]


def test_eight_state_chain_certified_near_one_with_block_grams():
    from bench_roa import coupled_chain

    system, V = coupled_chain(8)
    res = largest_roa_level(system, V)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    assert 0.99 <= float(res.level) < 1.0  # the true level is exactly 1
    assert check_certificate(res.certificate).valid
    assert res.notes["reductions"]["sign_symmetries"] == 8
    assert res.notes["reductions"]["largest_gram_block"] <= 8
    # the certificate holds one ordinary (block-diagonal) Gram matrix per multiplier
    sigma0 = next(t for t in res.certificate.identity("decrease").sos if t.multiplies == "1")
    assert len(sigma0.basis) > 8 and len(sigma0.gram) == len(sigma0.basis)


def test_eight_state_chain_by_dsos_is_checked_like_sos():
    # DSOS (diagonally dominant Gram matrices, linear programs) is the scale fallback; the rounded matrices
    # go through the same exact PSD check
    from dataclasses import replace

    from bench_roa import coupled_chain

    from verify.roa import RoaOptions

    system, V = coupled_chain(8)
    options = RoaOptions()
    res = largest_roa_level(system, V, replace(options, sos=replace(options.sos, gram_cone="dd")))
    assert res.verdict is Verdict.CERTIFIED, res.reason
    assert 0.99 <= float(res.level) < 1.0
    assert check_certificate(res.certificate).valid
    assert res.notes["reductions"]["gram_cone"] == "dd"


def test_dsos_fallback_when_the_sdp_fails(monkeypatch):
    """Every SDP 'hits its time limit' (a fake backend); the roa search falls back to DSOS, whose LPs solve, and
    the result is still decided by the exact checker."""
    from bench_roa import coupled_chain

    import verify.solvers as solvers
    from verify.solvers import BackendResult, SolverOptions, SolveStatus

    real = solvers.clarabel_backend.solve

    def no_sdp(problem, options):
        if any(v.attributes.get("PSD") for v in problem.variables()):
            return BackendResult(options.solver, "fake", SolveStatus.TIME_LIMIT, "MaxTime", 0.0)
        return real(problem, options)

    monkeypatch.setattr(solvers.clarabel_backend, "solve", no_sdp)
    from verify.roa import RoaOptions

    system, V = coupled_chain(6)
    options = RoaOptions(solver=SolverOptions(retry_other=False))
    res = largest_roa_level(system, V, options)
    assert res.verdict is Verdict.CERTIFIED and 0.99 <= float(res.level) < 1.0
    assert check_certificate(res.certificate).valid
    assert res.notes["reductions"]["gram_cone"] == "dd" and "MaxTime" in res.notes["dsos_fallback"]
    no_fallback = largest_roa_level(system, V, RoaOptions(solver=SolverOptions(retry_other=False),
                                                          dsos_fallback=False))
    assert no_fallback.verdict is Verdict.INCONCLUSIVE and no_fallback.certificate is None


@pytest.mark.parametrize("expr, word", [("exp(x2)", "exp(x2)"), ("abs(x2)", "Abs(x2)"), ("x2^(1/2)", "sqrt(x2)")])
def test_out_of_scope_is_one_line_in_our_words(expr, word):
    with pytest.raises(SystemFileError) as info:
        load_system_text(f'state: [x1, x2]\ndynamics: ["-x1 + {expr}", "-x2"]', "sys.yaml")
    msg = str(info.value)
    assert msg.startswith("sys.yaml: dynamics[0]: ") and word in msg and "outside what formcert certifies" in msg
    assert "\n" not in msg and "generators" not in msg


def test_algebraic_constant_becomes_a_proved_parameter_interval(tmp_path, capsys):
    text = 'state: [th, w]\ndynamics: ["w", "-sin(th + pi/3) + sin(pi/3) - w"]\nangles: [th]\n'
    loaded = load_system_text(text)
    system = loaded.system
    assert system.parameters == ("alg1",)
    (lo, hi), = system.parameter_box
    assert lo < Fraction(17320508075688, 10**13) < hi and hi - lo < Fraction(1, 10**8)  # the interval holds sqrt(3)
    assert "sqrt(3)" in loaded.assumptions[0] and "alg1" in loaded.assumptions[0]
    path = tmp_path / "shifted.yaml"
    path.write_text(text)
    cert = tmp_path / "cert.json"
    args = argparse.Namespace(system=str(path), json_out=None, certificate=str(cert), solver="clarabel", seed=0,
                              time_limit=60.0, no_falsify=True, budget=10.0, search_v=None)
    assert roa_cmd.run(args) == 0
    certificate = read_certificate(cert)
    assert check_certificate(certificate).valid
    # the checker recasts the rewritten original (constants -> parameters) itself
    assert "alg1" in " ".join(certificate.claim.system.original.dynamics)
    out = capsys.readouterr().out
    assert "CERTIFIED" in out and "alg1" in out
