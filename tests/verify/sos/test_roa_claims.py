"""Other claim kinds end to end (invariant, attracting, lyapunov, common_lyapunov), the SYSTEM.yaml
loader and the ``verify roa`` command module."""

import argparse
import json
from fractions import Fraction
from pathlib import Path

import pytest
from formcert_systems import vanderpol

from proofs.certificate import Claim, SystemSpec, read_certificate
from proofs.checker import check_certificate
from proofs.claims import LevelClaimData
from proofs.polynomial import Polynomial
from proofs.verdict import Verdict
from verify.commands import roa as roa_cmd
from verify.lmi import common_quadratic_lyapunov, lyapunov_equation_exact, lyapunov_lmi
from verify.roa import smallest_attracting_level
from verify.solvers import SolveStatus
from verify.sos import certify_claim
from verify.system_file import SystemFileError, load_system_file, load_system_text

F = Fraction
ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples" / "systems"


def test_invariant_claim_true_and_false_levels():
    system, V = vanderpol()
    ok = certify_claim(Claim("invariant", system, LevelClaimData(V, F(2))))
    assert ok.verdict is Verdict.CERTIFIED, ok.reason
    # {V <= 3} sticks out of the limit cycle: not invariant, so never certified
    bad = certify_claim(Claim("invariant", system, LevelClaimData(V, F(3))))
    assert bad.verdict is not Verdict.CERTIFIED


def test_ultimate_bound_under_bounded_disturbance():
    v = ("x", "y", "d")
    x, y, d = (Polynomial.variable(v, n) for n in v)
    system = SystemSpec(("x", "y"), ("d",), (-x + d, -y), (F(0), F(0)), ((F(-1, 10), F(1, 10)),))
    res = smallest_attracting_level(system, x * x + y * y, F(1))
    assert res.verdict is Verdict.CERTIFIED, res.reason
    # exact answer: Vdot = -2V + 2xd < 0 iff |x| |d| < V; worst case needs V > 0.01
    assert 0.01 <= float(res.level) <= 0.0125
    assert check_certificate(res.certificate).valid


def test_lyapunov_lmi_and_common_lyapunov():
    p = lyapunov_equation_exact([[F(0), F(-1)], [F(1), F(-1)]])
    assert p == [[F(3, 2), F(-1, 2)], [F(-1, 2), F(1)]]
    single = lyapunov_lmi([[F(0), F(-1)], [F(1), F(-1)]])
    assert single.status is SolveStatus.SOLVED and single.certification.verdict is Verdict.CERTIFIED
    a1 = [[F(-1), F(1)], [F(0), F(-1)]]
    a2 = [[F(-1), F(0)], [F(1), F(-1)]]
    common = common_quadratic_lyapunov([a1, a2])
    assert common.certification.verdict is Verdict.CERTIFIED
    assert common.certification.certificate.claim.kind == "common_lyapunov"
    # two Hurwitz modes without a common quadratic Lyapunov function
    b1 = [[F(-1), F(10)], [F(0), F(-1)]]
    b2 = [[F(-1), F(0)], [F(10), F(-1)]]
    none = common_quadratic_lyapunov([b1, b2])
    assert none.status is not SolveStatus.SOLVED and none.certification is None


def test_common_lyapunov_tamper_unstable_mode():
    from dataclasses import replace

    a1 = [[F(-1), F(1)], [F(0), F(-1)]]
    a2 = [[F(-1), F(0)], [F(1), F(-1)]]
    cert = common_quadratic_lyapunov([a1, a2]).certification.certificate
    data = cert.claim.data
    x1 = Polynomial.variable(cert.claim.system.variables, "x1")
    modes = (data.modes[0], (data.modes[1][0] + x1 * 2, data.modes[1][1]))
    bad = replace(cert, claim=replace(cert.claim, data=replace(data, modes=modes)))
    res = check_certificate(bad)
    assert not res.valid and res.failing_identity == "decrease_mode_1"


def test_system_file_examples_and_errors(tmp_path):
    vdp = load_system_file(EXAMPLES / "vanderpol.yaml")
    assert vdp.V == vanderpol()[1] and vdp.V_source == "lyapunov-equation"
    pend = load_system_file(EXAMPLES / "pendulum.yaml")
    assert pend.system.states == ("sin_theta", "cos_theta", "w") and pend.system.parameters == ("b",)
    assert pend.system.equilibrium == (0, 1, 0)
    cases = {
        "state: [x]\ndynamics: ['x +']": "dynamics[0]",
        "state: [x]\ndynamics: ['-x']\nparameters: {a: [1, 0]}": "parameters.a",
        "state: [x]\ndynamics: ['-x']\nextra: 1": "extra",
        "state: [x, y]\ndynamics: ['-x']": "dynamics",
        "state: [x]\ndynamics: ['-x + 1']": "equilibrium",
        "state: [x]\ndynamics: ['-x']\nangles: [z]": "angles",
        "state: [x]\ndynamics: ['-x']\nlyapunov: 'x^2 + q'": "lyapunov",
        "state: [theta]\ndynamics: ['-theta']\nangles: [theta]": "outside sin/cos",
        "state: [sin]\ndynamics: ['-sin']": "reserved word",
        "state: [x]\ndynamics: ['-x + exp(x) - 1']": "outside what formcert certifies",
        "[1, 2": "not valid YAML",
    }
    for text, where in cases.items():
        with pytest.raises(SystemFileError) as info:
            load_system_text(text, "S.yaml")
        msg = str(info.value)
        assert msg.startswith("S.yaml: ") and where in msg and "\n" not in msg, msg
    with pytest.raises(ValueError):
        load_system_file(tmp_path / "absent.yaml")


def _args(system, **kw):
    base = dict(system=str(system), json_out=None, certificate=None, solver="clarabel", seed=0, time_limit=60.0,
                no_falsify=False)
    base.update(kw)
    return argparse.Namespace(**base)


def test_roa_command_certifies_and_writes_files(tmp_path, capsys):
    out, cert_path = tmp_path / "r.json", tmp_path / "c.json"
    rc = roa_cmd.run(_args(EXAMPLES / "vanderpol.yaml", json_out=str(out), certificate=str(cert_path)))
    assert rc == 0
    summary = json.loads(out.read_text())
    assert summary["verdict"] == "certified" and summary["certificate"] == str(cert_path)
    assert 2.30 < summary["level_float"] <= summary["upper_bound"]
    assert set(summary["timings"]) >= {"build", "solve", "check", "total"}
    assert summary["solver_status"] and summary["solver_status"][0] == "Solved"
    assert check_certificate(read_certificate(cert_path)).valid
    assert "CERTIFIED" in capsys.readouterr().out


def test_roa_command_refutes_a_false_level_and_rejects_bad_input(tmp_path, capsys):
    sysfile = tmp_path / "vdp3.yaml"
    sysfile.write_text((EXAMPLES / "vanderpol.yaml").read_text() + "level: 3\n")
    out = tmp_path / "r.json"
    assert roa_cmd.run(_args(sysfile, json_out=str(out))) == 1
    summary = json.loads(out.read_text())
    assert summary["verdict"] == "refuted" and summary["witness"] is not None
    bad = tmp_path / "bad.yaml"
    bad.write_text("state: [x]\ndynamics: ['-x +']\n")
    assert roa_cmd.run(_args(bad)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.yaml" in err[0] and "dynamics[0]" in err[0]


def test_add_parser_registers_verbs():
    from verify.commands import check_certificate as check_cmd

    parser = argparse.ArgumentParser(prog="verify")
    sub = parser.add_subparsers(dest="cmd")
    roa_cmd.add_parser(sub)
    check_cmd.add_parser(sub)
    args = parser.parse_args(["roa", "S.yaml", "--solver", "scs", "--seed", "3", "--json", "o.json"])
    assert args.solver == "scs" and args.seed == 3 and args.json_out == "o.json"
    assert parser.parse_args(["check-certificate", "c.json"]).file == "c.json"


def test_indefinite_V_is_never_certified():
    from verify.roa import largest_roa_level

    system, _ = vanderpol()
    x1, x2 = (Polynomial.variable(system.variables, n) for n in system.states)
    res = largest_roa_level(system, x1 * x1 - x2 * x2)
    assert res.verdict is Verdict.INCONCLUSIVE and res.certificate is None
    degenerate = largest_roa_level(system, x1 * x1)
    assert degenerate.verdict is Verdict.INCONCLUSIVE


def test_roa_command_solves_without_cvxpy_or_ipopt_when_the_rays_bound_the_gap(tmp_path):
    """Issue 13: `verify roa` reads polynomial text without sympy, hands its SDPs to Clarabel directly and runs
    IPOPT only when the sampled rays leave a gap above 1 %; the level and the re-checked bound are those of the
    full search."""
    import subprocess
    import sys

    out = tmp_path / "r.json"
    code = ("import sys\nfrom verify.cli import main\n"
            f"rc = main(['roa', {str(EXAMPLES / 'vanderpol.yaml')!r}, '--json', {str(out)!r}])\n"
            "print('MODULES', sorted({m.split('.')[0] for m in sys.modules}))\nprint('RC', rc)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=False)
    assert "RC 0" in proc.stdout, proc.stderr
    loaded = set(next(x for x in proc.stdout.splitlines() if x.startswith("MODULES")).split(" ", 1)[1]
                 .strip("[]").replace("'", "").split(", "))
    assert not loaded & {"cvxpy", "casadi", "sympy"}, loaded & {"cvxpy", "casadi", "sympy"}
    summary = json.loads(out.read_text())
    assert summary["upper_bound_source"] == "sampled rays" and summary["gap"] <= 0.01
    assert 2.30 < summary["level_float"] <= summary["upper_bound"]
    # on request IPOPT runs as well, and the tighter of the two re-checked bounds is reported
    rc = roa_cmd.run(_args(EXAMPLES / "vanderpol.yaml", json_out=str(out), ipopt=True))
    both = json.loads(out.read_text())
    assert rc == 0 and both["upper_bound"] <= summary["upper_bound"] and both["timings"]["falsify"] > 0


SYSTEM_TEXTS = [
    (EXAMPLES / "vanderpol.yaml").read_text(),
    (EXAMPLES / "pendulum.yaml").read_text(),
    (EXAMPLES / "pendulum_nominal.yaml").read_text(),
    "state: [x, y]\ndynamics: ['-(x - 1) + y^2/2 - y', '(x - 1)*y/4 - 2*y + 1/3*(x-1)^3']\nequilibrium: [1, 0]\n",
    "state: [x, y]\ndynamics: ['-x + a*y', '-y - x^3*b']\nparameters: {a: [0.5, 1], b: [-0.1, 0.2]}\n",
    "state: [th, w]\ndynamics: ['w', '-sin(th)*cos(th) - 2*w + 0.5*w^2']\nangles: [th]\nlevel: 0.5\n"
    "lyapunov: '4*(1 - cos(th)) + sin(th)*w + w^2'\n",
]


@pytest.mark.parametrize("text", SYSTEM_TEXTS)
def test_polynomial_text_is_read_without_sympy_into_the_same_system(text, monkeypatch):
    """verify.system_file reads polynomial text directly (no sympy); the system, V (given or from the exact
    Lyapunov equation) and options equal the sympy path's."""
    import verify.system_file as system_file

    direct = load_system_text(text, "S.yaml")
    monkeypatch.setattr(system_file, "DIRECT", False)
    reference = load_system_text(text, "S.yaml")
    assert direct == reference


def test_polynomial_text_of_V_parses_back_to_V():
    from proofs.expr import parse_polynomial

    for text in SYSTEM_TEXTS[:3]:
        loaded = load_system_text(text, "S.yaml")
        V = loaded.V
        angles = {a.angle: (a.sin_name, a.cos_name) for a in loaded.system.angles}
        shown = roa_cmd.polynomial_text(V)
        assert parse_polynomial(shown, V.variables, angles) == V, shown
    assert roa_cmd.polynomial_text(Polynomial.zero(("x",))) == "0"
    x = Polynomial.variable(("x", "y"), "x")
    assert roa_cmd.polynomial_text(-x * x * F(3, 2) + 1) == "-3/2*x**2 + 1"


def test_roa_help_imports_neither_the_trusted_core_nor_numpy():
    """`verify roa --help` builds the roa parser only (issue 13: --help in a tenth of a second)."""
    import subprocess
    import sys

    code = ("import sys\nfrom verify.cli import build_parser\nbuild_parser('roa')\n"
            "print('MODULES', sorted({m.split('.')[0] for m in sys.modules}))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=False)
    line = next(x for x in proc.stdout.splitlines() if x.startswith("MODULES"))
    loaded = set(line.split(" ", 1)[1].strip("[]").replace("'", "").split(", "))
    assert not loaded & {"proofs", "numpy", "scipy", "sympy", "lark"}, loaded & {"proofs", "numpy", "scipy", "sympy"}
