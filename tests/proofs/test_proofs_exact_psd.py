"""Exact LDL^T PSD decisions and the Gram projection."""

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from proofs.exact_psd import gram_polynomial, ldl_psd, project_gram
from proofs.polynomial import Polynomial

F = Fraction


def test_positive_definite():
    r = ldl_psd([[2, 1], [1, 2]])
    assert r.psd and r.positive_definite and r.rank == 2 and r.min_pivot == F(3, 2)


def test_singular_psd_with_zero_rows():
    # rank one plus a zero row/column in the middle
    m = [[1, 0, 2], [0, 0, 0], [2, 0, 4]]
    r = ldl_psd(m)
    assert r.psd and not r.positive_definite and r.rank == 1


def test_indefinite_by_a_tiny_rational_amount():
    tiny = F(1, 10**30)
    assert not ldl_psd([[1, 0], [0, -tiny]]).psd
    # PSD rank-one matrix perturbed so that the determinant is -1e-30
    m = [[1, 1], [1, 1 - tiny]]
    assert not ldl_psd(m).psd
    assert ldl_psd([[1, 1], [1, 1 + tiny]]).positive_definite


def test_zero_diagonal_with_off_diagonal_is_not_psd():
    r = ldl_psd([[0, 1], [1, 0]])
    assert not r.psd and "zero diagonal" in r.reason


def test_non_symmetric_rejected():
    assert not ldl_psd([[1, 2], [0, 1]]).psd


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.integers(-4, 4), min_size=3, max_size=3), min_size=2, max_size=4))
def test_gram_of_factor_is_psd_and_shift_breaks_it(rows):
    # B^T B is PSD; subtracting more than its smallest eigenvalue direction breaks it
    n = 3
    gram = [[sum(F(r[i]) * r[j] for r in rows) for j in range(n)] for i in range(n)]
    assert ldl_psd(gram).psd
    vec = [F(1), F(2), F(-1)]
    quad = sum(vec[i] * gram[i][j] * vec[j] for i in range(n) for j in range(n))
    shifted = [[gram[i][j] - (vec[i] * vec[j] * (quad + 1)) / (sum(v * v for v in vec) ** 2) for j in range(n)]
               for i in range(n)]
    assert not ldl_psd(shifted).psd


def test_projection_reproduces_target_exactly():
    v = ("x", "y")
    basis = ((1, 0), (0, 1))
    target = Polynomial.from_sympy("2*x**2 + 2*x*y + 3*y**2", v)
    gram = ((F(2) + F(1, 10**9), F(1, 2)), (F(1, 2), F(3)))
    res = project_gram(v, basis, gram, target)
    assert res.gram is not None
    assert gram_polynomial(v, basis, res.gram) == target
    assert res.gram[0][1] == res.gram[1][0] == F(1)


def test_projection_fails_for_unreachable_monomial():
    v = ("x", "y")
    res = project_gram(v, ((1, 0),), ((F(1),),), Polynomial.from_sympy("x**2 + y", v))
    assert res.gram is None and "not in the span" in res.reason
