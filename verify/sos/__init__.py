"""SOS search: Gram-matrix programs, reduced bases, exact reductions, certificate extraction."""

from verify.sos.certify import CertificationResult, Timings, certify_claim, solve_obligation
from verify.sos.program import SosOptions, solve_psatz
from verify.sos.sos_program import AffinePolynomial, BasisChoice, SosProgram, SosProgramResult

__all__ = ["CertificationResult", "Timings", "certify_claim", "solve_obligation", "SosOptions", "solve_psatz",
           "AffinePolynomial", "BasisChoice", "SosProgram", "SosProgramResult"]
