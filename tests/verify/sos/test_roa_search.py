"""The V search (shape step + certified level step, SOS V step with the certified multiplier) and the
SosProgram object it is built on."""

import argparse
from fractions import Fraction

import numpy as np
import pytest
from formcert_systems import limit_cycle_area, sublevel_area, vanderpol

from proofs.checker import check_certificate
from proofs.polynomial import Polynomial
from proofs.verdict import Verdict
from verify.commands import roa as roa_cmd
from verify.roa import RoaOptions
from verify.solvers import SolveStatus
from verify.sos.lyapunov_search import VSearchOptions, search_lyapunov, sublevel_volume
from verify.sos.program import SosOptions
from verify.sos.sos_program import SosProgram


def test_sos_program_finds_the_smallest_shift_that_makes_a_quartic_sos():
    # p(x) = x^4 - 2x^2 + t is SOS iff t >= 1 (min of x^4 - 2x^2 is -1)
    v = ("x",)
    x = Polynomial.variable(v, "x")
    prog = SosProgram(v)
    shift, cols = prog.new_free([Polynomial.constant(v, 1)])
    prog.add_sos(shift + (x**4 - x * x * 2), [(0,), (1,), (2,)])
    prog.set_objective({cols[0]: 1.0}, "minimize")
    out = prog.solve()
    assert out.backend.status is SolveStatus.SOLVED
    assert abs(out.objective - 1.0) < 1e-5
    assert out.coefficients(cols)[0] == pytest.approx(1.0, abs=1e-5)
    # infeasible: x^4 - 2x^2 + t with t <= 1/2
    prog.add_linear_le({cols[0]: 1.0}, 0.5)
    assert prog.solve().values is None


def test_search_V_covers_the_van_der_pol_basin_and_certifies_the_V_it_returns():
    # issue 17's coverage target (95 % of the area inside the limit cycle; LyZNet's degree-6 SOS V covers 94.1 %)
    # with a degree-6 V (a quartic V levels off near 84 % in benchmarks/bench_roa.py)
    system, V0 = vanderpol()
    options = VSearchOptions(roa=RoaOptions(sos=SosOptions(multiplier_degree=2, low_degree_multipliers=False),
                                            max_multiplier_degree=4, escalation_budget=20.0),
                             iterations=2, restarts=1, shape_evaluations=300, simulation_points=3000,
                             directions=120, radial_points=80, samples=6000, time_budget=60.0)
    out = search_lyapunov(system, V0, 6, options)
    res = out.result
    assert res.verdict is Verdict.CERTIFIED and check_certificate(res.certificate).valid
    assert res.certificate.claim.data.V == out.V and out.V.degree() == 6
    area = limit_cycle_area(1.0)
    first_level, first_volume = out.history[0]
    assert sublevel_area(V0, first_level) < 0.5 * area  # the quadratic V's ellipse covers ~47 % of the basin
    assert sublevel_area(out.V, float(res.level), points=701) >= 0.95 * area
    best_volume = max(vol for _, vol in out.history)
    assert best_volume > 1.8 * first_volume
    rng = np.random.default_rng(1)
    pts = [rng.uniform(lo, hi, 4000) for lo, hi in out.box]
    assert sublevel_volume(out.V, float(res.level), pts, out.box) > sublevel_volume(V0, first_level, pts, out.box)


def test_search_V_flag_is_validated(tmp_path, capsys):
    path = tmp_path / "vdp.yaml"
    path.write_text('state: [x1, x2]\ndynamics: ["-x2", "x1 + (x1^2 - 1)*x2"]\n')
    args = argparse.Namespace(system=str(path), json_out=None, certificate=None, solver="clarabel", seed=0,
                              time_limit=60.0, no_falsify=True, budget=10.0, search_v=3)
    assert roa_cmd.run(args) == 2
    assert "--search-V" in capsys.readouterr().err
    assert Fraction  # noqa: B018
