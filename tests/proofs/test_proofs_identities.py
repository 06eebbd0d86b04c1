"""Property tests of single identities: exact SOS decompositions are accepted (after rounding noise),
and any target that is negative somewhere is rejected whatever the Gram matrix says."""

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from proofs.certificate import Identity, SosTerm
from proofs.checker import check_identity
from proofs.claims import Obligation
from proofs.exact_psd import gram_polynomial
from proofs.polynomial import Polynomial

F = Fraction
V = ("x", "y")
BASIS = ((0, 0), (1, 0), (0, 1), (1, 1))
ints = st.integers(-3, 3)


def _gram(rows):
    n = len(BASIS)
    return tuple(tuple(sum(F(r[i]) * r[j] for r in rows) + (F(1) if i == j else 0) for j in range(n))
                 for i in range(n))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(ints, min_size=4, max_size=4), min_size=1, max_size=3),
       st.lists(st.integers(-1000, 1000), min_size=16, max_size=16))
def test_sos_target_accepted_with_noisy_gram(rows, noise):
    gram = _gram(rows)  # positive definite (B^T B + I)
    target = gram_polynomial(V, BASIS, gram)
    noisy = tuple(tuple(gram[i][j] + F(noise[4 * min(i, j) + max(i, j)], 10**9) for j in range(4))
                  for i in range(4))
    ob = Obligation("t", target, Polynomial.zero(V), False, (), ())
    report = check_identity(ob, Identity("t", F(0), (SosTerm("1", BASIS, noisy),)))
    assert report.valid, report.reason


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(ints, min_size=4, max_size=4), min_size=1, max_size=3),
       st.integers(-2, 2), st.integers(-2, 2))
def test_target_negative_somewhere_is_rejected(rows, px, py):
    gram = _gram(rows)
    target = gram_polynomial(V, BASIS, gram)
    point = (F(px), F(py))
    # make the target negative at the point: subtract (value + 1) there via a constant
    bad = target - (target.evaluate(point) + 1)
    assert bad.evaluate(point) < 0
    ob = Obligation("t", bad, Polynomial.zero(V), False, (), ())
    report = check_identity(ob, Identity("t", F(0), (SosTerm("1", BASIS, gram),)))
    assert not report.valid
