"""The exact checker on hand-made certificates: acceptance, tampering, format errors, CLI exit codes."""

import json
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

import pytest

from proofs.certificate import (
    Certificate,
    Claim,
    Identity,
    SosTerm,
    SystemSpec,
    certificate_from_json,
    certificate_to_json,
    write_certificate,
)
from proofs.checker import check_certificate
from proofs.claims import CLAIM_KINDS, InclusionClaimData, LyapunovClaimData
from proofs.exceptions import CertificateFormatError, UnknownClaimKindError
from proofs.polynomial import Polynomial
from verify.commands import check_certificate as check_cmd

F = Fraction
V2 = ("x", "y")
X, Y = (Polynomial.variable(V2, n) for n in V2)
LIN = ((1, 0), (0, 1))


def diag(*d):
    return tuple(tuple(F(d[i]) if i == j else F(0) for j in range(len(d))) for i in range(len(d)))


def linear_lyapunov_certificate() -> Certificate:
    """x' = -x + y, y' = -x - y, V = x^2 + y^2: Vdot = -2x^2 - 2y^2."""
    system = SystemSpec(V2, (), (-X + Y, -X - Y), (F(0), F(0)))
    claim = Claim("lyapunov", system, LyapunovClaimData(X * X + Y * Y))
    # V - 1/2 m = 1/2 (x^2 + y^2); -Vdot - 1 m = x^2 + y^2 (slightly off: the projection repairs it)
    ids = (Identity("V_positive", F(1, 2), (SosTerm("1", LIN, diag(F(1, 2), F(1, 2))),)),
           Identity("decrease", F(1), (SosTerm("1", LIN, ((F(1) + F(1, 10**6), F(1, 10**7)),
                                                          (F(1, 10**7), F(1)))),)))
    return Certificate(claim, ids)


def test_valid_certificate_and_json_roundtrip(tmp_path):
    cert = linear_lyapunov_certificate()
    res = check_certificate(cert)
    assert res.valid, res.reason
    assert {r.name for r in res.identities} == {"V_positive", "decrease"}
    again = certificate_from_json(json.loads(json.dumps(certificate_to_json(cert))))
    assert check_certificate(again).valid
    path = tmp_path / "c.json"
    write_certificate(cert, path)
    assert check_cmd.run(_ns(path)) == 0


def _ns(path):
    import argparse

    return argparse.Namespace(file=str(path), json_out=None)


def test_tampered_dynamics_is_rejected():
    cert = linear_lyapunov_certificate()
    system = replace(cert.claim.system, dynamics=(-X + Y * 3, -X - Y))  # now -Vdot has a -4xy term ... still PD?
    bad = replace(cert, claim=replace(cert.claim, system=system))
    # -Vdot = 2x^2 - 4xy... with eps = 1: x^2 - 4xy + y^2 is indefinite
    res = check_certificate(bad)
    assert not res.valid and res.failing_identity == "decrease"


def test_tampered_V_and_negative_gram_are_rejected():
    cert = linear_lyapunov_certificate()
    bad_v = replace(cert, claim=replace(cert.claim, data=LyapunovClaimData(X * X + Y * Y - X * Y * 3)))
    assert not check_certificate(bad_v).valid
    ids = list(cert.identities)
    ids[0] = replace(ids[0], sos=(SosTerm("1", LIN, ((F(1), F(2)), (F(2), F(1)))),))
    # V - eps m = 1/2 (x^2 + y^2) is forced by projection: gram -> [[1/2, 0], [0, 1/2]] is PSD!
    # so use a non-PSD multiplier Gram of a hypothesis instead (not repairable by the projection)
    res = check_certificate(replace(cert, identities=tuple(ids)))
    assert res.valid  # the projection fixes sigma_0 entirely from the claim
    system = cert.claim.system
    region = (("region_disc", 1 - X * X - Y * Y),)
    claim = replace(cert.claim, data=LyapunovClaimData(X * X + Y * Y, region))
    ids = list(cert.identities)
    ids[1] = replace(ids[1], sos=ids[1].sos + (SosTerm("region_disc", ((0, 0),), ((F(-1, 10**30),),)),))
    res = check_certificate(Certificate(replace(claim, system=system), tuple(ids)))
    assert not res.valid and "not PSD" in res.reason


def test_epsilon_rules_and_identity_set():
    cert = linear_lyapunov_certificate()
    ids = list(cert.identities)
    ids[1] = replace(ids[1], epsilon=F(0))
    res = check_certificate(replace(cert, identities=tuple(ids)))
    assert not res.valid and "epsilon > 0" in res.reason
    ids = list(cert.identities)
    ids[1] = replace(ids[1], epsilon=F(5))  # too large a margin: residual x^2+y^2-3m not PSD
    assert not check_certificate(replace(cert, identities=tuple(ids))).valid
    missing = replace(cert, identities=cert.identities[:1])
    res = check_certificate(missing)
    assert not res.valid and res.failing_identity == "decrease" and "missing" in res.reason
    extra = replace(cert, identities=cert.identities + (replace(cert.identities[0], name="bogus"),))
    assert not check_certificate(extra).valid


def test_V_must_vanish_at_equilibrium():
    cert = linear_lyapunov_certificate()
    bad = replace(cert, claim=replace(cert.claim, data=LyapunovClaimData(X * X + Y * Y + 1)))
    res = check_certificate(bad)
    assert not res.valid and res.failing_identity == "preconditions"


def test_inclusion_claim():
    system = SystemSpec(V2, (), (X * 0, Y * 0), (F(0), F(0)))
    # {x^2 + y^2 - 1 <= 0} subset of {x^2 + 2 y^2 - 4 <= 0}: 4 - x^2 - 2y^2 = 2 (1 - x^2 - y^2) + (x^2 + 2)
    claim = Claim("inclusion", system, InclusionClaimData(X * X + Y * Y - 1, X * X + Y * Y * 2 - 4))
    ident = Identity("inclusion", F(0), (SosTerm("1", ((0, 0), (1, 0), (0, 1)), diag(2, 1, 0)),
                                          SosTerm("inside_inner", ((0, 0),), ((F(2),),))))
    assert check_certificate(Certificate(claim, (ident,))).valid
    wrong = Claim("inclusion", system, InclusionClaimData(X * X + Y * Y - 1, X * X + Y * Y * 2 - F(3, 2)))
    assert not check_certificate(Certificate(wrong, (ident,))).valid


def test_format_errors_and_cli_exit_codes(tmp_path):
    data = certificate_to_json(linear_lyapunov_certificate())
    with pytest.raises(CertificateFormatError):
        certificate_from_json({**data, "format": "other/1"})
    with pytest.raises(UnknownClaimKindError):
        certificate_from_json({**data, "claim": {**data["claim"], "kind": "nope"}})
    bad_gram = json.loads(json.dumps(data))
    bad_gram["identities"][0]["sos"][0]["gram"] = [["1"]]
    with pytest.raises(CertificateFormatError):
        certificate_from_json(bad_gram)
    (tmp_path / "garbage.json").write_text("{not json")
    assert check_cmd.run(_ns(tmp_path / "garbage.json")) == 2
    assert check_cmd.run(_ns(tmp_path / "missing.json")) == 2
    tampered = json.loads(json.dumps(data))
    tampered["claim"]["V"] = [[[2, 0], "1"], [[1, 1], "-3"], [[0, 2], "1"]]
    (tmp_path / "t.json").write_text(json.dumps(tampered))
    assert check_cmd.run(_ns(tmp_path / "t.json")) == 1


def test_registry_has_required_kinds():
    assert {"roa", "invariant", "attracting", "inclusion", "lyapunov", "common_lyapunov"} <= set(CLAIM_KINDS)


#: what the trusted core may import: the standard library, exact-arithmetic and parsing libraries, itself
ALLOWED_IMPORTS = {"sympy", "mpmath", "flint", "lark", "proofs"}


def _imports(path):
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name.split(".")[0], node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative import: inside proofs/
                yield "proofs", node.lineno
            else:
                yield node.module.split(".")[0], node.lineno


def test_proofs_imports_nothing_of_verify_sim_hybrid_or_a_solver():
    """AST walk over every file of proofs/ (also imports inside functions): only the allow-list."""
    import sys

    root = Path(__file__).resolve().parents[2] / "proofs"
    files = sorted(root.glob("*.py"))
    assert len(files) >= 10
    bad = [f"{f.name}:{line}: {mod}" for f in files for mod, line in _imports(f)
           if mod not in ALLOWED_IMPORTS and mod not in sys.stdlib_module_names]
    assert not bad, bad


def test_checker_does_not_import_solvers():
    import subprocess
    import sys

    code = ("import sys, proofs, proofs.checker, proofs.composition, proofs.controllers, proofs.expr;"
            "bad=[m for m in ('cvxpy','clarabel','scs','casadi','verify','sim','hybrid','numpy') if m in sys.modules];"
            " print(bad); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
