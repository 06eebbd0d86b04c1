"""The claim-kind registry is extensible: a new kind is certified and checked with no other code."""

from dataclasses import dataclass
from fractions import Fraction

import pytest

from proofs.certificate import Claim, SystemSpec, certificate_from_json, certificate_to_json
from proofs.checker import check_certificate
from proofs.claims import CLAIM_KINDS, ClaimKind, Obligation, polynomial_field, register_claim_kind
from proofs.polynomial import Polynomial, format_rational, parse_rational
from proofs.verdict import Verdict
from verify.sos import certify_claim

F = Fraction


@dataclass(frozen=True)
class UpperBoundData:
    p: Polynomial
    bound: Fraction


if "test_disc_upper_bound" not in CLAIM_KINDS:

    @register_claim_kind
    class DiscUpperBound(ClaimKind):
        """On the unit disc, p <= bound."""

        name = "test_disc_upper_bound"

        def parse(self, data, system):
            return UpperBoundData(polynomial_field(data, "p", system), parse_rational(data["bound"], "claim.bound"))

        def encode(self, data):
            return {"p": data.p.to_json(), "bound": format_rational(data.bound)}

        def obligations(self, system, data):
            v = system.variables
            disc = 1 - sum((Polynomial.variable(v, x) ** 2 for x in system.states), Polynomial.zero(v))
            return (Obligation("upper", data.bound - data.p, Polynomial.zero(v), False, (("disc", disc),), (),
                               "p <= bound on the unit disc"),)


def test_new_kind_is_certified_and_checked():
    v = ("x", "y")
    x, y = (Polynomial.variable(v, n) for n in v)
    system = SystemSpec(v, (), (x * 0, y * 0), (F(0), F(0)))
    p = x * y * 2 + x * x  # max on the unit disc: the top eigenvalue (1 + sqrt 5)/2 = 1.618
    good = certify_claim(Claim("test_disc_upper_bound", system, UpperBoundData(p, F(162, 100))))
    assert good.verdict is Verdict.CERTIFIED, good.reason
    again = certificate_from_json(certificate_to_json(good.certificate))
    assert check_certificate(again).valid
    bad = certify_claim(Claim("test_disc_upper_bound", system, UpperBoundData(p, F(161, 100))))
    assert bad.verdict is not Verdict.CERTIFIED


def test_duplicate_registration_rejected():
    with pytest.raises(ValueError):
        register_claim_kind(type("Again", (ClaimKind,), {"name": "roa"}))
