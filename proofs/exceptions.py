"""Exceptions of the trusted core. Each subclasses a built-in so callers may catch broadly."""

from __future__ import annotations

__all__ = ["CertificateFormatError", "PolynomialError", "ClaimError", "UnknownClaimKindError"]


class CertificateFormatError(ValueError):
    """A certificate file is unreadable or does not follow ``formcert-certificate/1``."""


class PolynomialError(ValueError):
    """An expression is not a polynomial with rational coefficients in the declared variables."""


class ClaimError(CertificateFormatError):
    """A claim is malformed (missing field, wrong variable, non-positive level, ...)."""


class UnknownClaimKindError(ClaimError, KeyError):
    """The claim names a kind that is not in the registry."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else "unknown claim kind"
