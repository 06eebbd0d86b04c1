"""The system of a claim: a polynomial vector field, its parameters, angles recast as (sin, cos) pairs.

Its JSON form is the ``claim.system`` object of ``proofs/FORMAT.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from proofs.exceptions import CertificateFormatError, ClaimError
from proofs.jsonio import identifier_list, require_key, require_keys
from proofs.polynomial import Polynomial, format_rational, parse_rational

__all__ = ["AngleRecast", "OriginalSystem", "SystemSpec", "system_from_json", "system_to_json", "MAX_VARIABLES"]

MAX_VARIABLES = 64  # states + parameters of a system


@dataclass(frozen=True)
class AngleRecast:
    """An angle state replaced exactly by ``sin_name = sin(angle)``, ``cos_name = cos(angle)``."""

    angle: str
    sin_name: str
    cos_name: str


@dataclass(frozen=True)
class OriginalSystem:
    """The true (possibly trigonometric) system, as strings of the safe grammar ``proofs.expr``."""

    states: tuple[str, ...]
    dynamics: tuple[str, ...]


@dataclass(frozen=True)
class SystemSpec:
    """A polynomial vector field over ``states`` with uncertain ``parameters``.

    Polynomials of a claim live in the ring :math:`\\mathbb{Q}[\\text{states}, \\text{parameters}]`
    (variable order: states, then parameters).
    """

    states: tuple[str, ...]
    parameters: tuple[str, ...]
    dynamics: tuple[Polynomial, ...]
    equilibrium: tuple[Fraction, ...]
    parameter_box: tuple[tuple[Fraction, Fraction], ...] = ()
    angles: tuple[AngleRecast, ...] = ()
    extra_equalities: tuple[tuple[str, Polynomial], ...] = ()
    original: OriginalSystem | None = None

    @property
    def variables(self) -> tuple[str, ...]:
        return self.states + self.parameters


_SYSTEM_KEYS = ("states", "parameters", "parameter_box", "dynamics", "equilibrium", "angles", "equalities",
                "original")


def system_from_json(data: Mapping[str, Any], where: str = "claim.system") -> SystemSpec:
    require_keys(data, _SYSTEM_KEYS, where)
    states = identifier_list(require_key(data, "states", where), f"{where}.states")
    parameters = identifier_list(data.get("parameters", []), f"{where}.parameters")
    if set(states) & set(parameters):
        raise CertificateFormatError(f"{where}: a name is both a state and a parameter")
    if len(states) + len(parameters) > MAX_VARIABLES:
        raise CertificateFormatError(f"{where}: more than {MAX_VARIABLES} states and parameters")
    variables = states + parameters
    dyn = require_key(data, "dynamics", where)
    if not isinstance(dyn, list) or len(dyn) != len(states):
        raise CertificateFormatError(f"{where}.dynamics: expected {len(states)} polynomials")
    dynamics = tuple(Polynomial.from_json(p, variables, f"{where}.dynamics[{i}]") for i, p in enumerate(dyn))
    eq = require_key(data, "equilibrium", where)
    if not isinstance(eq, list) or len(eq) != len(states):
        raise CertificateFormatError(f"{where}.equilibrium: expected {len(states)} rationals")
    equilibrium = tuple(parse_rational(v, f"{where}.equilibrium[{i}]") for i, v in enumerate(eq))
    box_data = data.get("parameter_box", {})
    if not isinstance(box_data, Mapping) or set(box_data) != set(parameters):
        raise CertificateFormatError(f"{where}.parameter_box: expected an interval for every parameter")
    box = []
    for p in parameters:
        iv = box_data[p]
        if not isinstance(iv, list) or len(iv) != 2:
            raise CertificateFormatError(f"{where}.parameter_box.{p}: expected [lo, hi]")
        lo, hi = (parse_rational(v, f"{where}.parameter_box.{p}") for v in iv)
        if lo > hi:
            raise ClaimError(f"{where}.parameter_box.{p}: empty interval")
        box.append((lo, hi))
    angles = []
    used: set[str] = set()
    raw_angles = data.get("angles", [])
    if not isinstance(raw_angles, list):
        raise CertificateFormatError(f"{where}.angles: expected a list")
    for i, a in enumerate(raw_angles):
        w = f"{where}.angles[{i}]"
        require_keys(a, ("angle", "sin", "cos"), w)
        names = tuple(require_key(a, k, w) for k in ("angle", "sin", "cos"))
        if not all(isinstance(n, str) and n.isidentifier() for n in names):
            raise CertificateFormatError(f"{w}: angle, sin and cos must be identifier strings")
        rec = AngleRecast(*names)
        if rec.sin_name not in states or rec.cos_name not in states:
            raise CertificateFormatError(f"{w}: sin/cos names must be states")
        # sin and cos must be two different states, used by no other angle, and the angle itself is no
        # ring variable: otherwise "s = sin e, s = cos e" would make the circle s^2 + s^2 = 1 a lie
        if len(set(names)) != 3 or used & set(names) or rec.angle in states or rec.angle in parameters:
            raise CertificateFormatError(f"{w}: the angle, its sin and its cos need three distinct names that no "
                                         "other angle uses (and the angle is not a state or parameter)")
        used |= set(names)
        angles.append(rec)
    extra = []
    raw_eqs = data.get("equalities", [])
    if not isinstance(raw_eqs, list):
        raise CertificateFormatError(f"{where}.equalities: expected a list")
    for i, e in enumerate(raw_eqs):
        w = f"{where}.equalities[{i}]"
        require_keys(e, ("name", "polynomial"), w)
        name = require_key(e, "name", w)
        if not isinstance(name, str) or not name:
            raise CertificateFormatError(f"{w}.name: expected a non-empty string")
        extra.append((name, Polynomial.from_json(require_key(e, "polynomial", w), variables, f"{w}.polynomial")))
    original = None
    if data.get("original") is not None:
        o = require_keys(data["original"], ("states", "dynamics"), f"{where}.original")
        ostates = identifier_list(require_key(o, "states", f"{where}.original"), f"{where}.original.states")
        odyn = require_key(o, "dynamics", f"{where}.original")
        if not isinstance(odyn, list) or len(odyn) != len(ostates) or not all(isinstance(s, str) for s in odyn):
            raise CertificateFormatError(f"{where}.original.dynamics: expected {len(ostates)} expression strings")
        original = OriginalSystem(ostates, tuple(odyn))
    return SystemSpec(states, parameters, dynamics, equilibrium, tuple(box), tuple(angles), tuple(extra), original)


def system_to_json(system: SystemSpec) -> dict[str, Any]:
    out: dict[str, Any] = {
        "states": list(system.states),
        "parameters": list(system.parameters),
        "parameter_box": {p: [format_rational(lo), format_rational(hi)]
                          for p, (lo, hi) in zip(system.parameters, system.parameter_box, strict=True)},
        "dynamics": [p.to_json() for p in system.dynamics],
        "equilibrium": [format_rational(v) for v in system.equilibrium],
    }
    if system.angles:
        out["angles"] = [{"angle": a.angle, "sin": a.sin_name, "cos": a.cos_name} for a in system.angles]
    if system.extra_equalities:
        out["equalities"] = [{"name": n, "polynomial": p.to_json()} for n, p in system.extra_equalities]
    if system.original is not None:
        out["original"] = {"states": list(system.original.states), "dynamics": list(system.original.dynamics)}
    return out
