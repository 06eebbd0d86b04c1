"""SOS search machinery: bases, exact reductions, solver status maps, and 'never CERTIFIED from a status'."""

from dataclasses import replace
from fractions import Fraction

import numpy as np
import pytest
from formcert_systems import vanderpol

import verify.solvers as solvers
from proofs.certificate import Claim
from proofs.claims import LevelClaimData
from proofs.exact_psd import gram_polynomial
from proofs.polynomial import Polynomial
from proofs.verdict import Verdict
from verify.solvers import BackendResult, SolverOptions, SolveStatus, clarabel_backend, scs_backend
from verify.sos import certify_claim
from verify.sos.basis import half_newton_basis, prune_diagonal
from verify.sos.program import SosOptions, choose_bases
from verify.sos.reductions import (
    NormalizeCoefficients,
    PsatzData,
    RawSolution,
    ReductionChain,
    ScaleVariables,
    Translate,
)

F = Fraction


def test_half_newton_basis_excludes_constant_and_high_monomials():
    # support of x^2 + x^4 y^2 + y^2: half hull = {x, y, x^2 y, x y}, and not 1 or x^3
    support = [(2, 0), (4, 2), (0, 2)]
    basis = half_newton_basis(support, 2, 3)
    assert (0, 0) not in basis and (3, 0) not in basis
    assert {(1, 0), (0, 1), (2, 1)} <= set(basis)
    # x y: 2*(1,1) = (2,2) lies in the hull but only off-diagonal terms can produce it -> kept when cross exists
    pruned = prune_diagonal([(1, 0), (0, 1), (3, 0)], {(2, 0), (0, 2)})
    assert (3, 0) not in pruned


def test_status_maps_only_optimal_is_solved():
    assert clarabel_backend.STATUS_MAP["Solved"] is SolveStatus.SOLVED
    assert clarabel_backend.STATUS_MAP["AlmostSolved"] is SolveStatus.INACCURATE
    assert scs_backend.STATUS_MAP["solved"] is SolveStatus.SOLVED
    assert scs_backend.STATUS_MAP["solved_inaccurate"] is SolveStatus.INACCURATE
    assert [k for k, v in clarabel_backend.STATUS_MAP.items() if v is SolveStatus.SOLVED] == ["Solved"]
    assert [k for k, v in scs_backend.STATUS_MAP.items() if v is SolveStatus.SOLVED] == ["solved"]


def _identity_residual(data: PsatzData, sol: RawSolution) -> Polynomial:
    res = data.target - data.margin.scale(sol.epsilon)
    hyps, eqs = dict(data.hypotheses), dict(data.equalities)
    for name, basis, gram in sol.sos:
        s = gram_polynomial(data.variables, basis, gram)
        res = res - (s if name == "1" else s * hyps[name])
    for name, p in sol.free:
        res = res - p * eqs[name]
    return res


def test_reductions_invert_exactly():
    v = ("x", "y")
    x, y = (Polynomial.variable(v, n) for n in v)
    # identity in the original variables: (x-1)^2 y^2 + 3 = sigma_0 + 1*(g) with g = 2, sigma_0 = (x-1)^2 y^2 + 1
    g = Polynomial.constant(v, 2)
    data = PsatzData("t", v, (x - 1) ** 2 * y * y + 3, Polynomial.zero(v), (("g", g),), ())
    chain_steps = []
    d = data
    for step in (Translate((("x", F(1)),)), ScaleVariables((("x", F(4)), ("y", F(1, 2))))):
        chain_steps.append(step)
        d = step.apply(d)
    norm = NormalizeCoefficients.for_data(d)
    chain_steps.append(norm)
    d = norm.apply(d)
    # solve the reduced identity by hand: target' = c * (16 x^2 y^2 / 4) ... build from the reduced data
    t = d.target
    k = dict(d.hypotheses)["g"].coefficient((0, 0))
    coeff_const = t.coefficient((0, 0))
    lam = coeff_const / 2 / k  # use half of the constant via the hypothesis multiplier
    rest = t - dict(d.hypotheses)["g"].scale(lam)
    basis = ((0, 0), (1, 1))
    gram = ((rest.coefficient((0, 0)), F(0)), (F(0), rest.coefficient((2, 2))))
    sol = RawSolution(F(0), (("1", basis, gram), ("g", ((0, 0),), ((lam,),))), ())
    assert _identity_residual(d, sol).is_zero()
    back = ReductionChain(tuple(chain_steps)).invert(sol, v)
    assert _identity_residual(data, back).is_zero()


def test_bases_for_vanderpol_decrease():
    system, V = vanderpol()
    m = Polynomial.variable(system.variables, "x1") ** 2 + Polynomial.variable(system.variables, "x2") ** 2
    vdot = V.lie_derivative(system.dynamics, system.states)
    data = PsatzData("decrease", system.variables, m * (V - 2), m, (("Vdot_nonneg", vdot),), ())
    bases = choose_bases(data, SosOptions())
    assert bases.total_degree == 4
    assert (0, 0) not in bases.sigma0 and all(1 <= sum(b) <= 2 for b in bases.sigma0)


def _vdp_claim(level=Fraction(2)):  # noqa: B008
    system, V = vanderpol()
    return Claim("roa", system, LevelClaimData(V, level))


def test_inaccurate_solver_never_certifies(monkeypatch):
    def fake(problem, options):
        return BackendResult(options.solver, "fake", SolveStatus.INACCURATE, "AlmostSolved", 0.0)

    monkeypatch.setattr(solvers.clarabel_backend, "solve", fake)
    monkeypatch.setattr(solvers.scs_backend, "solve", fake)
    res = certify_claim(_vdp_claim(), SolverOptions(), epsilons={"decrease": F(1, 10**6)})
    assert res.verdict is Verdict.INCONCLUSIVE and res.certificate is None
    assert "AlmostSolved" in res.reason


def test_perturbed_solution_is_rejected_by_the_checker(monkeypatch):
    """A solver reporting success with a wrong answer: the checker, not the status, decides."""
    real = solvers.clarabel_backend.solve

    def lying(problem, options):
        result = real(problem, options)
        for var in problem.variables():
            if var.value is not None and var.name().startswith("Q_"):
                var.save_value(var.value - 5.0 * np.eye(var.shape[0]))  # still "Solved", but indefinite
        return result

    monkeypatch.setattr(solvers.clarabel_backend, "solve", lying)
    res = certify_claim(_vdp_claim(), SolverOptions(retry_other=False), epsilons={"decrease": F(1, 10**6)})
    assert res.verdict is Verdict.INCONCLUSIVE
    assert res.check is not None and not res.check.valid and "not PSD" in res.check.reason
    # and claims that are false are never certified even by an honest solver
    res = certify_claim(_vdp_claim(F(5, 2)), SolverOptions(), epsilons={"decrease": F(1, 10**6)})
    assert res.verdict is not Verdict.CERTIFIED


@pytest.mark.parametrize("solver", ["clarabel", "scs"])
def test_both_backends_certify_vanderpol(solver):
    res = certify_claim(_vdp_claim(), SolverOptions(solver=solver), epsilons={"decrease": F(1, 10**6)})
    assert res.verdict is Verdict.CERTIFIED, res.reason
    assert res.certificate.provenance.solver == solver
    assert res.check.valid


def test_unknown_solver_rejected():
    with pytest.raises(ValueError):
        solvers.solve(None, replace(SolverOptions(), solver="mosek"))


INTERFACES = [SolverOptions(), SolverOptions(interface="direct")]


@pytest.mark.parametrize("options", INTERFACES, ids=["cvxpy", "direct"])
def test_sos_program_psatz_constraint_on_an_interval_and_on_the_circle(options):
    """min t with t - x >= 0 on 1 - x^2 >= 0 is 1; min t with t - x - y >= 0 on x^2 + y^2 = 1 is sqrt(2)."""
    from verify.sos.sos_program import AffinePolynomial, BasisChoice, SosProgram

    v = ("x",)
    x = Polynomial.variable(v, "x")
    prog = SosProgram(v)
    t, cols = prog.new_free([Polynomial.constant(v, 1)])
    bases = BasisChoice(2, ((0,), (1,)), (("interval", ((0,),)),), ())
    prog.add_psatz(t - AffinePolynomial.constant(x), bases, (("interval", 1 - x * x),))
    prog.set_objective({cols[0]: 1.0}, "minimize")
    out = prog.solve(options)
    assert out.backend.status is SolveStatus.SOLVED and out.objective == pytest.approx(1.0, abs=1e-6)
    v2 = ("x", "y")
    x, y = Polynomial.variable(v2, "x"), Polynomial.variable(v2, "y")
    prog = SosProgram(v2)
    t, cols = prog.new_free([Polynomial.constant(v2, 1)])
    circle = (("circle", x * x + y * y - 1),)
    bases = BasisChoice(2, ((0, 0), (1, 0), (0, 1)), (), (("circle", ((0, 0),)),))
    prog.add_psatz(t - AffinePolynomial.constant(x + y), bases, (), circle)
    prog.set_objective({cols[0]: 1.0}, "minimize")
    assert prog.solve(options).objective == pytest.approx(2**0.5, abs=1e-6)
    # without the equality's multiplier t - x - y is no SOS for any t (no x^2 term for the x cross term)
    prog = SosProgram(v2)
    t, cols = prog.new_free([Polynomial.constant(v2, 1)])
    prog.add_psatz(t - AffinePolynomial.constant(x + y), BasisChoice(2, bases.sigma0, (), ()))
    prog.set_objective({cols[0]: 1.0}, "minimize")
    assert prog.solve(options).values is None


@pytest.mark.parametrize("options", INTERFACES, ids=["cvxpy", "direct"])
def test_sos_program_shared_coefficients_linear_equalities_and_gram_read_back(options):
    """One V's coefficients enter two constraints (AffinePolynomial.linear); a linear equality pins them; the
    Gram matrix read back reproduces the SOS polynomial; dyadic rounding is to the grid asked for."""
    from verify.sos.sos_program import AffinePolynomial, SosProgram

    v = ("x", "y")
    x, y = Polynomial.variable(v, "x"), Polynomial.variable(v, "y")
    terms = [x * x, x * y, y * y]
    prog = SosProgram(v)
    V, cols = prog.new_free(terms)
    doubled = AffinePolynomial.linear(v, cols, [p.scale(2) for p in terms])
    assert doubled.terms == V.scale(2).terms
    gram, first = prog.new_gram(((1, 0), (0, 1)))
    prog.add_zero(V - gram)  # V = z^T Q z, Q PSD
    prog.add_linear_eq({cols[0]: 1.0, cols[2]: 1.0}, 1.0)  # trace 1
    prog.add_linear_eq({cols[1]: 1.0}, 0.5)
    prog.set_objective({cols[0]: 1.0}, "minimize")
    out = prog.solve(options)
    assert out.backend.status is SolveStatus.SOLVED
    a, b, c = (float(out.values[j]) for j in cols)
    assert a + c == pytest.approx(1.0, abs=1e-7) and b == pytest.approx(0.5, abs=1e-7)
    assert a == pytest.approx((1 - 3**0.5 / 2) / 2, abs=1e-5)  # smallest a with a (1 - a) >= (b/2)^2: PSD binds
    q = out.gram(first, 2)
    assert q == pytest.approx(q.T) and q[0, 0] == pytest.approx(a, abs=1e-7) and 2 * q[0, 1] == pytest.approx(b)
    assert np.linalg.eigvalsh(q).min() > -1e-7
    assert all(r.denominator <= 2**10 for r in out.dyadic(cols, 10))
    assert prog.new_gram(()) == (AffinePolynomial(v), -1)  # an empty basis is the zero polynomial


def test_dd_gram_cone_is_a_strict_subset_of_psd():
    """t x^2 + 4xy + y^2 over (x, y): PSD iff t >= 4; diagonally dominant needs 1 >= 2, so DSOS is infeasible --
    the cone is really applied; (x + y)^2 is DD already."""
    from verify.sos.sos_program import SosProgram

    v = ("x", "y")
    x, y = Polynomial.variable(v, "x"), Polynomial.variable(v, "y")
    outs = {}
    for cone in ("psd", "dd"):
        prog = SosProgram(v, cone)
        t, cols = prog.new_free([x * x])
        prog.add_sos(t + x * y * 4 + y * y, [(1, 0), (0, 1)])
        prog.set_objective({cols[0]: 1.0}, "minimize")
        outs[cone] = prog.solve()
    assert outs["psd"].objective == pytest.approx(4.0, abs=1e-5)
    assert outs["dd"].values is None
    prog = SosProgram(v, "dd")  # (x + y)^2 + t x^2: DD at t = 0 already
    t, cols = prog.new_free([x * x])
    prog.add_sos(t + (x + y) * (x + y), [(1, 0), (0, 1)])
    prog.add_bounds(cols[0], lower=0.0)
    prog.set_objective({cols[0]: 1.0}, "minimize")
    assert prog.solve().objective == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(ValueError, match="gram_cone"):
        SosProgram(v, "sdd")


def test_direct_interface_bounds_inequalities_and_larger_grams_match_cvxpy():
    """The direct Clarabel data (triangle variables, sqrt(2)-scaled PSD rows, bounds and inequalities as the
    nonnegative cone) solves the same program as cvxpy: min t with t x^2 + 4xy + y^2 PSD is 4; with t <= 3
    it is infeasible; a 3 x 3 Gram (x^4 + ... over (x^2, xy, y^2)) and an inequality give the same optimum."""
    from verify.sos.sos_program import SosProgram

    v = ("x", "y")
    x, y = Polynomial.variable(v, "x"), Polynomial.variable(v, "y")
    results = {}
    for name, options in zip(("cvxpy", "direct"), INTERFACES, strict=True):
        prog = SosProgram(v)
        t, cols = prog.new_free([x * x])
        prog.add_sos(t + x * y * 4 + y * y, [(1, 0), (0, 1)])
        prog.add_bounds(cols[0], lower=-10.0, upper=10.0)
        prog.set_objective({cols[0]: 1.0}, "minimize")
        first = prog.solve(options)
        prog.add_bounds(cols[0], upper=3.0)
        assert prog.solve(options).values is None, name
        prog = SosProgram(v)  # max s with x^4 + 3 x^3 y + 4 x^2 y^2 + y^4 - s x^2 y^2 SOS, s + u <= 5, u >= 1/2
        s_poly, s_cols = prog.new_free([x * x * y * y])
        u = prog.new_scalar()
        fixed = x**4 + x**3 * y * 3 + x * x * y * y * 4 + y**4
        prog.add_sos(s_poly.scale(-1) + fixed, [(2, 0), (1, 1), (0, 2)])
        prog.add_linear_le({s_cols[0]: 1.0, u: 1.0}, 5.0)
        prog.add_bounds(u, lower=0.5)
        prog.set_objective({s_cols[0]: 1.0}, "maximize")
        second = prog.solve(options)
        assert first.backend.status is SolveStatus.SOLVED and second.backend.status is SolveStatus.SOLVED, name
        results[name] = (first.objective, second.objective, second.values[s_cols[0]] + second.values[u])
    assert results["cvxpy"][0] == pytest.approx(4.0, abs=1e-5)
    assert results["direct"] == pytest.approx(results["cvxpy"], abs=1e-5)


def test_quadratic_V_positive_needs_no_sdp_and_is_checked_exactly():
    """A quadratic V's positivity identity V - eps |x|^2 = z^T G z has a unique Gram matrix: closed_form_quadratic
    takes it (eps half the smallest relative eigenvalue, no SDP); the certificate is the checker's to accept,
    and an indefinite form gets no closed form (the SDP then decides, and fails)."""
    from verify.sos.certify import quadratic_form_solution

    sos = SosOptions(closed_form_quadratic=True)
    res = certify_claim(_vdp_claim(), SolverOptions(interface="direct"), sos, epsilons={"decrease": F(1, 10**6)})
    assert res.verdict is Verdict.CERTIFIED and res.check.valid, res.reason
    by_name = {a.name: a for a in res.attempts}
    assert by_name["V_positive"].programs == () and by_name["decrease"].programs
    ident = res.certificate.identity("V_positive")
    assert 0 < ident.epsilon < 1  # V = 3/2 x1^2 - x1 x2 + x2^2: eigenvalues (5 -+ sqrt 5)/4 of |x|^2
    v = ("x1", "x2")
    x1, x2 = (Polynomial.variable(v, n) for n in v)
    margin = x1 * x1 + x2 * x2
    data = PsatzData("V_positive", v, x1 * x1 - x2 * x2, margin, (), ())
    assert quadratic_form_solution(data) is None
    cubic = PsatzData("V_positive", v, x1 * x1 + x2 * x2 * x2, margin, (), ())
    assert quadratic_form_solution(cubic) is None  # not a form: the SDP's business
    sol = quadratic_form_solution(PsatzData("V_positive", v, x1 * x1 * 4 + x2 * x2, margin, (), ()))
    assert sol.epsilon == F(1, 2) and sol.sos[0][2] == ((F(7, 2), F(0)), (F(0), F(1, 2)))


def test_half_newton_basis_matches_an_lp_on_random_supports():
    """The exact integer tests, the Clarabel LP (Farkas functional re-checked in rationals) and the Qhull
    fallback together decide 2 alpha in conv(N) as HiGHS' LP does, on forms (a hyperplane), supports in a
    coordinate hyperplane and full-dimensional ones."""
    import random

    from scipy.optimize import linprog

    from proofs.polynomial import monomials_up_to_degree

    rng = random.Random(5)
    for trial in range(60):
        n, deg = rng.randint(1, 4), rng.choice([2, 4, 6])
        support = set()
        for _ in range(rng.randint(1, 12)):
            if trial % 3 == 0:
                e = [0] * n
                for _ in range(deg):
                    e[rng.randrange(n)] += 1
            else:
                e = [rng.randint(0, deg // 2 + 1) for _ in range(n)]
                if trial % 3 == 2:
                    e[0] = 0
            support.add(tuple(e))
        pts = np.array(sorted(support), dtype=float)
        expected = []
        for m in monomials_up_to_degree(n, deg // 2 + 1):
            a_eq = np.vstack([pts.T, np.ones((1, len(pts)))])
            res = linprog(np.zeros(len(pts)), A_eq=a_eq, b_eq=np.concatenate([2.0 * np.array(m), [1.0]]),
                          bounds=(0, None), method="highs")
            if res.status == 0:
                expected.append(m)
        assert half_newton_basis(support, n, deg // 2 + 1) == expected, (n, sorted(support))
