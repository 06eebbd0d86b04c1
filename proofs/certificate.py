"""Certificate data model and the ``formcert-certificate/1`` JSON format (see ``proofs/FORMAT.md``).

A certificate is a *claim* (what is asserted: a system, a kind and its data such as ``V`` and a level)
plus *identities* (multipliers and Gram matrices). The claim alone determines every polynomial the
checker tests; identities only supply the SOS / free multipliers that make those tests succeed.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from proofs.claims import get_claim_kind
from proofs.exceptions import CertificateFormatError
from proofs.jsonio import MAX_FILE_BYTES, MAX_JSON_DEPTH, loads_json, read_json, require_key, require_keys
from proofs.polynomial import MAX_DEGREE, Monomial, Polynomial, format_rational, parse_rational
from proofs.system import MAX_VARIABLES, AngleRecast, OriginalSystem, SystemSpec, system_from_json, system_to_json

__all__ = [
    "FORMAT", "AngleRecast", "OriginalSystem", "SystemSpec", "Claim", "SosTerm", "FreeTerm", "Identity",
    "Provenance", "Certificate", "certificate_from_json", "certificate_to_json", "read_certificate",
    "write_certificate", "dumps_certificate", "system_from_json", "system_to_json", "loads_json", "read_json",
    "require_keys", "MAX_FILE_BYTES", "MAX_VARIABLES", "MAX_BASIS", "MAX_IDENTITIES", "MAX_JSON_DEPTH",
]

FORMAT = "formcert-certificate/1"
SIGMA0 = "1"  # the name under which the free-standing SOS term sigma_0 "multiplies" the constant 1

#: limits (``proofs/FORMAT.md``, "Limits"), checked before any arithmetic; the file size before parsing
#: (MAX_FILE_BYTES, MAX_JSON_DEPTH: :mod:`proofs.jsonio`; MAX_VARIABLES: :mod:`proofs.system`)
MAX_BASIS = 300  # monomials of one Gram basis (a 300 x 300 Gram matrix)
MAX_IDENTITIES = 5000  # identities of one certificate (2^12 vertices + the rest)


@dataclass(frozen=True)
class Claim:
    """What a certificate asserts: ``kind`` (a registry key), the system and kind-specific ``data``."""

    kind: str
    system: SystemSpec
    data: Any  # a frozen dataclass owned by the claim kind


@dataclass(frozen=True)
class SosTerm:
    """:math:`\\sigma = z^T Q z` multiplying the hypothesis named ``multiplies`` (``"1"`` for sigma_0)."""

    multiplies: str
    basis: tuple[Monomial, ...]
    gram: tuple[tuple[Fraction, ...], ...]


@dataclass(frozen=True)
class FreeTerm:
    """A free polynomial multiplier :math:`\\lambda` of the equality constraint named ``multiplies``."""

    multiplies: str
    polynomial: Polynomial


@dataclass(frozen=True)
class Identity:
    """Certificate of one obligation: target - epsilon*margin = sum sos*g + sum free*h."""

    name: str
    epsilon: Fraction
    sos: tuple[SosTerm, ...]
    free: tuple[FreeTerm, ...] = ()


@dataclass(frozen=True)
class Provenance:
    """How the certificate was produced (informative only; the checker ignores it)."""

    solver: str = ""
    status: str = ""
    versions: Mapping[str, str] = field(default_factory=dict)
    timings: Mapping[str, float] = field(default_factory=dict)
    seed: int | None = None
    notes: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Certificate:
    claim: Claim
    identities: tuple[Identity, ...]
    provenance: Provenance = Provenance()

    def identity(self, name: str) -> Identity | None:
        return next((i for i in self.identities if i.name == name), None)


# ---------------------------------------------------------------------------------------------- JSON
def _gram_from_json(data: Any, n: int, where: str) -> tuple[tuple[Fraction, ...], ...]:
    if not isinstance(data, list) or len(data) != n or not all(isinstance(r, list) and len(r) == n for r in data):
        raise CertificateFormatError(f"{where}: expected a {n}x{n} matrix of rational strings")
    return tuple(tuple(parse_rational(v, f"{where}[{i}][{j}]") for j, v in enumerate(row))
                 for i, row in enumerate(data))


def _identity_from_json(data: Mapping[str, Any], variables: tuple[str, ...], where: str) -> Identity:
    require_keys(data, ("name", "epsilon", "sos", "free"), where)
    name = require_key(data, "name", where)
    if not isinstance(name, str):
        raise CertificateFormatError(f"{where}.name: expected a string")
    eps = parse_rational(data.get("epsilon", "0"), f"{where}.epsilon")
    sos = []
    sos_raw = require_key(data, "sos", where)
    if not isinstance(sos_raw, list):
        raise CertificateFormatError(f"{where}.sos: expected a list")
    for k, term in enumerate(sos_raw):
        w = f"{where}.sos[{k}]"
        require_keys(term, ("multiplies", "basis", "gram"), w)
        mult = require_key(term, "multiplies", w)
        if not isinstance(mult, str):
            raise CertificateFormatError(f"{w}.multiplies: expected a string")
        basis_raw = require_key(term, "basis", w)
        if not isinstance(basis_raw, list):
            raise CertificateFormatError(f"{w}.basis: expected a list of exponent lists")
        if len(basis_raw) > MAX_BASIS:
            raise CertificateFormatError(f"{w}.basis: {len(basis_raw)} monomials, above the limit {MAX_BASIS}")
        basis = []
        for b in basis_raw:
            if (not isinstance(b, list) or len(b) != len(variables)
                    or not all(isinstance(e, int) and not isinstance(e, bool) and e >= 0 for e in b)):
                raise CertificateFormatError(f"{w}.basis: each monomial needs {len(variables)} non-negative ints")
            if sum(b) > MAX_DEGREE // 2:
                raise CertificateFormatError(f"{w}.basis: degree {sum(b)} above the limit {MAX_DEGREE // 2}")
            basis.append(tuple(b))
        if len(set(basis)) != len(basis):
            raise CertificateFormatError(f"{w}.basis: repeated monomial")
        gram = _gram_from_json(require_key(term, "gram", w), len(basis), f"{w}.gram")
        sos.append(SosTerm(str(mult), tuple(basis), gram))
    free = []
    free_raw = data.get("free", [])
    if not isinstance(free_raw, list):
        raise CertificateFormatError(f"{where}.free: expected a list")
    for k, term in enumerate(free_raw):
        w = f"{where}.free[{k}]"
        require_keys(term, ("multiplies", "polynomial"), w)
        free.append(FreeTerm(str(require_key(term, "multiplies", w)),
                             Polynomial.from_json(require_key(term, "polynomial", w), variables, f"{w}.polynomial")))
    return Identity(name, eps, tuple(sos), tuple(free))


def _identity_to_json(identity: Identity) -> dict[str, Any]:
    return {
        "name": identity.name,
        "epsilon": format_rational(identity.epsilon),
        "sos": [{"multiplies": t.multiplies, "basis": [list(m) for m in t.basis],
                 "gram": [[format_rational(v) for v in row] for row in t.gram]} for t in identity.sos],
        "free": [{"multiplies": t.multiplies, "polynomial": t.polynomial.to_json()} for t in identity.free],
    }


def certificate_from_json(data: Any) -> Certificate:
    """Parse a decoded JSON object. Raises :class:`CertificateFormatError` on any malformation."""
    require_keys(data, ("format", "claim", "identities", "provenance"), "certificate")
    if data.get("format") != FORMAT:
        raise CertificateFormatError(f"certificate.format: expected {FORMAT!r}, got {str(data.get('format'))[:40]!r}")
    claim_data = require_key(data, "claim", "certificate")
    kind_name = require_key(claim_data, "kind", "claim")
    kind = get_claim_kind(kind_name)
    system = system_from_json(require_key(claim_data, "system", "claim"))
    parsed = kind.parse(claim_data, system)
    allowed = {"kind", "system", *kind.encode(parsed), *kind.optional_keys}
    require_keys(claim_data, allowed, "claim")
    claim = Claim(kind_name, system, parsed)
    ids_raw = require_key(data, "identities", "certificate")
    if not isinstance(ids_raw, list):
        raise CertificateFormatError("certificate.identities: expected a list")
    if len(ids_raw) > MAX_IDENTITIES:
        raise CertificateFormatError(f"certificate.identities: {len(ids_raw)}, above the limit {MAX_IDENTITIES}")
    identities = tuple(_identity_from_json(d, system.variables, f"identities[{i}]") for i, d in enumerate(ids_raw))
    if len({i.name for i in identities}) != len(identities):
        raise CertificateFormatError("certificate.identities: repeated identity name")
    prov = data.get("provenance", {}) or {}
    require_keys(prov, ("solver", "status", "versions", "timings", "seed", "notes"), "certificate.provenance")
    if not all(isinstance(prov.get(k, {}), Mapping) for k in ("versions", "timings", "notes")):
        raise CertificateFormatError("certificate.provenance: versions, timings and notes must be objects")
    provenance = Provenance(str(prov.get("solver", "")), str(prov.get("status", "")), dict(prov.get("versions", {})),
                            dict(prov.get("timings", {})), prov.get("seed"), dict(prov.get("notes", {})))
    return Certificate(claim, identities, provenance)


def certificate_to_json(cert: Certificate) -> dict[str, Any]:
    kind = get_claim_kind(cert.claim.kind)
    claim = {"kind": cert.claim.kind, "system": system_to_json(cert.claim.system)}
    claim.update(kind.encode(cert.claim.data))
    p = cert.provenance
    return {
        "format": FORMAT,
        "claim": claim,
        "identities": [_identity_to_json(i) for i in cert.identities],
        "provenance": {"solver": p.solver, "status": p.status, "versions": dict(p.versions),
                       "timings": dict(p.timings), "seed": p.seed, "notes": dict(p.notes)},
    }


def read_certificate(path: str | Path) -> Certificate:
    """Load a certificate file; unreadable / oversized / non-JSON / malformed files raise CertificateFormatError.

    The size limit is checked before the file is read, duplicate keys and unknown keys are refused (see
    ``proofs/FORMAT.md``, "Limits").
    """
    data = read_json(path)
    try:
        return certificate_from_json(data)
    except CertificateFormatError as exc:
        raise type(exc)(f"{path}: {exc}") from None


def dumps_certificate(cert: Certificate) -> str:
    """JSON text, indented, with innermost lists (exponents, Gram rows, terms) kept on one line."""
    text = json.dumps(certificate_to_json(cert), indent=1)
    innermost = re.compile(r"\[\s*([^\[\]{}]*?)\s*\]")
    for _ in range(2):  # exponent lists, then [exponents, coefficient] terms
        text = innermost.sub(lambda m: "[" + " ".join(m.group(1).split()) + "]", text)
    return text + "\n"


def write_certificate(cert: Certificate, path: str | Path) -> None:
    Path(path).write_text(dumps_certificate(cert), encoding="utf-8")
