"""Claim kinds: what each claim means and which polynomial obligations prove it.

Every obligation is a Positivstellensatz implication that the checker derives *from the claim alone*:

.. math::
    \\forall x:\\; g_i(x) \\ge 0\\ (i),\\; h_k(x) = 0\\ (k) \\;\\Longrightarrow\\; t(x) \\ge \\varepsilon\\, e(x),

certified by the polynomial identity
:math:`t - \\varepsilon e = \\sigma_0 + \\sum_i \\sigma_i g_i + \\sum_k \\lambda_k h_k` with SOS
:math:`\\sigma_i` (Gram matrices) and free :math:`\\lambda_k`. ``strict`` obligations need
:math:`\\varepsilon > 0`.

Adding a kind: subclass :class:`ClaimKind`, implement ``parse``/``encode``/``obligations`` (and
optionally ``preconditions``/``meaning``) and decorate with :func:`register_claim_kind`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from proofs.exceptions import CertificateFormatError, ClaimError, UnknownClaimKindError
from proofs.polynomial import Polynomial, format_rational, parse_rational
from proofs.recast import check_recast
from proofs.system import SystemSpec

__all__ = [
    "Obligation", "ClaimKind", "CLAIM_KINDS", "register_claim_kind", "get_claim_kind",
    "LevelClaimData", "AttractingClaimData", "InclusionClaimData", "LyapunovClaimData", "CommonLyapunovClaimData",
    "equality_constraints", "box_hypotheses", "state_distance", "system_preconditions", "invariance_failures",
]


@dataclass(frozen=True)
class Obligation:
    """One implication to certify; see the module docstring for the identity.

    Attributes
    ----------
    name : str
        Identity name in the certificate.
    target, margin : Polynomial
        :math:`t` and :math:`e`.
    strict : bool
        Require :math:`\\varepsilon > 0`.
    hypotheses : tuple of (name, Polynomial)
        :math:`g_i \\ge 0`.
    equalities : tuple of (name, Polynomial)
        :math:`h_k = 0`.
    meaning : str
        Human-readable statement of what the identity proves.
    """

    name: str
    target: Polynomial
    margin: Polynomial
    strict: bool
    hypotheses: tuple[tuple[str, Polynomial], ...]
    equalities: tuple[tuple[str, Polynomial], ...]
    meaning: str = ""


class ClaimKind:
    """Base class of a claim kind (a registry entry)."""

    name: str = ""
    #: claim keys the kind accepts besides those its ``encode`` writes (any other key is a format error)
    optional_keys: tuple[str, ...] = ()

    def parse(self, data: Mapping[str, Any], system: SystemSpec) -> Any:
        raise NotImplementedError

    def encode(self, data: Any) -> dict[str, Any]:
        raise NotImplementedError

    def obligations(self, system: SystemSpec, data: Any) -> tuple[Obligation, ...]:
        raise NotImplementedError

    def preconditions(self, system: SystemSpec, data: Any) -> list[str]:
        """Exact side conditions (not identities); each returned string is a failure."""
        return system_preconditions(system)

    def meaning(self, system: SystemSpec, data: Any) -> str:
        return self.name


CLAIM_KINDS: dict[str, ClaimKind] = {}


def register_claim_kind(cls: type[ClaimKind]) -> type[ClaimKind]:
    """Class decorator: instantiate and register under ``cls.name``."""
    if not cls.name or cls.name in CLAIM_KINDS:
        raise ValueError(f"claim kind name {cls.name!r} is empty or already registered")
    CLAIM_KINDS[cls.name] = cls()
    return cls


def get_claim_kind(name: object) -> ClaimKind:
    if not isinstance(name, str) or name not in CLAIM_KINDS:
        raise UnknownClaimKindError(f"claim.kind: unknown kind {name!r}; known: {', '.join(sorted(CLAIM_KINDS))}")
    return CLAIM_KINDS[name]


# ---------------------------------------------------------------------------------------------- helpers
def equality_constraints(system: SystemSpec) -> tuple[tuple[str, Polynomial], ...]:
    """:math:`s^2 + c^2 - 1` for each recast angle (derived, never read) plus the declared extra ones."""
    v = system.variables
    circles = []
    for a in system.angles:
        s, c = Polynomial.variable(v, a.sin_name), Polynomial.variable(v, a.cos_name)
        circles.append((f"circle_{a.angle}", s * s + c * c - 1))
    return tuple(circles) + tuple(system.extra_equalities)


def box_hypotheses(system: SystemSpec) -> tuple[tuple[str, Polynomial], ...]:
    """:math:`(p - a)(b - p) \\ge 0` for each parameter :math:`p \\in [a, b]`."""
    v = system.variables
    out = []
    for p, (lo, hi) in zip(system.parameters, system.parameter_box, strict=True):
        x = Polynomial.variable(v, p)
        out.append((f"box_{p}", (x - lo) * (hi - x)))
    return tuple(out)


def state_distance(system: SystemSpec, weights: tuple[Fraction, ...] | None = None,
                   exponents: tuple[int, ...] | None = None) -> Polynomial:
    """:math:`\\sum_i w_i (x_i - x_i^*)^{2 e_i}` over the states, :math:`w_i > 0` (default 1), integers
    :math:`e_i \\ge 1` (default 1): positive off the equilibrium and unbounded at infinity."""
    v = system.variables
    weights = weights or tuple(Fraction(1) for _ in system.states)
    exponents = exponents or tuple(1 for _ in system.states)
    total = Polynomial.zero(v)
    for name, e, w, k in zip(system.states, system.equilibrium, weights, exponents, strict=True):
        d = Polynomial.variable(v, name) - e
        total = total + ((d * d) ** k).scale(w)
    return total


def lie_derivative(system: SystemSpec, V: Polynomial, field: tuple[Polynomial, ...] | None = None) -> Polynomial:
    return V.lie_derivative(field if field is not None else system.dynamics, system.states)


def system_preconditions(system: SystemSpec) -> list[str]:
    """The equilibrium satisfies the equalities; a declared original system recasts exactly."""
    failures = []
    point = dict(zip(system.states, system.equilibrium, strict=True))
    for name, h in equality_constraints(system):
        if any(h.depends_on(p) for p in system.parameters):
            failures.append(f"equality {name} depends on a parameter")
            continue
        if h.evaluate({**point, **{p: Fraction(0) for p in system.parameters}}) != 0:
            failures.append(f"equilibrium violates equality {name}")
    if system.original is not None:
        failures.extend(check_recast(system))
    return failures


def polynomial_field(data: Mapping[str, Any], key: str, system: SystemSpec, states_only: bool = True) -> Polynomial:
    if key not in data:
        raise CertificateFormatError(f"claim: missing key '{key}'")
    p = Polynomial.from_json(data[key], system.variables, f"claim.{key}")
    if states_only and any(p.depends_on(q) for q in system.parameters):
        raise ClaimError(f"claim.{key}: must not depend on parameters")
    return p


def _level(data: Mapping[str, Any], key: str) -> Fraction:
    if key not in data:
        raise CertificateFormatError(f"claim: missing key '{key}'")
    value = parse_rational(data[key], f"claim.{key}")
    if value <= 0:
        raise ClaimError(f"claim.{key}: must be positive")
    return value


def region_constraints(data: Mapping[str, Any], system: SystemSpec) -> tuple[tuple[str, Polynomial], ...]:
    out = []
    for i, r in enumerate(data.get("region", [])):
        if not isinstance(r, Mapping) or set(r) != {"name", "polynomial"}:
            raise CertificateFormatError(f"claim.region[{i}]: expected {{name, polynomial}}")
        out.append((f"region_{r['name']}", Polynomial.from_json(r["polynomial"], system.variables,
                                                                f"claim.region[{i}]")))
    return tuple(out)


def encode_region(region: tuple[tuple[str, Polynomial], ...]) -> list[dict[str, Any]]:
    return [{"name": n.removeprefix("region_"), "polynomial": p.to_json()} for n, p in region]


def v_positive_obligation(system: SystemSpec, V: Polynomial, weights: tuple[Fraction, ...] | None = None,
                exponents: tuple[int, ...] | None = None) -> Obligation:
    return Obligation("V_positive", V, state_distance(system, weights, exponents), True, (),
                      equality_constraints(system), "V(x) >= eps*sum_i w_i (x_i-x*_i)^(2 e_i) on the variety")


def invariance_failures(system: SystemSpec, fields: tuple[tuple[Polynomial, ...], ...] | None = None) -> list[str]:
    """Each equality ``h = 0`` of the variety must be preserved by the flow, exactly.

    ``dh/dt = grad h . f`` must lie in the ideal generated by the equalities (then ``h' = L(x) h`` along a
    trajectory, so ``h(0) = 0`` gives ``h = 0`` for all time). Decided exactly: zero as a polynomial (the
    recast circles ``s^2 + c^2 - 1`` with ``s' = c g``, ``c' = -s g``) or, otherwise, reduction to zero by a
    Groebner basis over the rationals. Without this, a claim "on the variety" would speak of points that the
    flow leaves.
    """
    eqs = equality_constraints(system)
    if not eqs:
        return []
    failures: list[str] = []
    basis = None
    for j, f in enumerate(fields if fields is not None else (system.dynamics,)):
        for name, h in eqs:
            hdot = h.lie_derivative(f, system.states)
            if hdot.is_zero():
                continue
            if basis is None:
                basis = _groebner([p for _, p in eqs])
            if not _reduces_to_zero(hdot, basis):
                where = f" along mode {j}" if fields is not None else ""
                failures.append(f"equality {name} is not invariant{where}: its derivative is not in the ideal of "
                                "the equalities (the flow leaves the constraint set)")
    return failures


def _groebner(polys: list[Polynomial]):
    import sympy as sp

    variables = polys[0].variables
    symbols = [sp.Symbol(v, real=True) for v in variables]
    by_name = dict(zip(variables, symbols, strict=True))
    return sp.groebner([p.to_sympy(by_name) for p in polys], *symbols, order="grevlex", domain=sp.QQ), by_name


def _reduces_to_zero(p: Polynomial, basis) -> bool:
    groebner, by_name = basis
    _, remainder = groebner.reduce(p.to_sympy(by_name))
    return remainder == 0


def v_preconditions(system: SystemSpec, V: Polynomial,
                     fields: tuple[tuple[Polynomial, ...], ...] | None = None) -> list[str]:
    failures = system_preconditions(system) + invariance_failures(system, fields)
    point = dict(zip(system.states, system.equilibrium, strict=True))
    point.update({p: Fraction(0) for p in system.parameters})
    if V.evaluate(point) != 0:
        failures.append("V(x*) != 0")
    return failures


# ---------------------------------------------------------------------------------------------- kinds
@dataclass(frozen=True)
class LevelClaimData:
    """``V`` (states only), a positive rational ``level`` and (roa only) the ``power`` k of the target
    multiplier :math:`\\|x-x^*\\|^{2k}` (a positive integer; it does not change the meaning)."""

    V: Polynomial
    level: Fraction
    power: int = 1
    weights: tuple[Fraction, ...] | None = None  # roa only: positive weights of the distance m
    exponents: tuple[int, ...] | None = None  # roa only: m = sum_i w_i (x_i - x*_i)^(2 e_i), e_i in 1..4


@register_claim_kind
class RoaClaim(ClaimKind):
    """Region of attraction: :math:`\\{V \\le \\gamma\\} \\setminus \\{x^*\\} \\subset \\{\\dot V < 0\\}`.

    Obligations: ``V_positive`` (:math:`V \\ge \\varepsilon\\, d`) and ``decrease``, with the distance
    :math:`d = \\sum_i w_i (x_i-x_i^*)^{2e_i}` and :math:`m = d^k` (:math:`k` = ``power``, :math:`w` =
    ``distance_weights`` > 0, :math:`e` = ``distance_exponents`` in 1..4, defaults 1; none changes the
    meaning -- :math:`d > 0` off :math:`x^*` and :math:`d \\to \\infty` at infinity -- they only shape the SOS
    relaxation; exponents > 1 certify a V without a quadratic part, e.g. :math:`V = x^4`):

    .. math:: \\dot V \\ge 0,\\ \\text{box} \\Rightarrow m\\,(V - \\gamma) \\ge \\varepsilon\\, m,

    i.e. :math:`\\dot V(x) \\ge 0, x \\ne x^* \\Rightarrow V(x) \\ge \\gamma + \\varepsilon > \\gamma`.
    """

    name = "roa"
    optional_keys = ("distance_weights", "distance_exponents")

    def parse(self, data, system):
        power = data.get("power", 1)
        if not isinstance(power, int) or isinstance(power, bool) or not 1 <= power <= 8:
            raise ClaimError("claim.power: expected an integer in 1..8")
        weights = None
        if data.get("distance_weights") is not None:
            raw = data["distance_weights"]
            if not isinstance(raw, list) or len(raw) != len(system.states):
                raise ClaimError(f"claim.distance_weights: expected {len(system.states)} positive rationals")
            weights = tuple(parse_rational(w, "claim.distance_weights") for w in raw)
            if any(w <= 0 for w in weights):
                raise ClaimError("claim.distance_weights: weights must be positive")
        exponents = None
        if data.get("distance_exponents") is not None:
            raw = data["distance_exponents"]
            if (not isinstance(raw, list) or len(raw) != len(system.states)
                    or any(not isinstance(e, int) or isinstance(e, bool) or not 1 <= e <= 4 for e in raw)):
                raise ClaimError(f"claim.distance_exponents: expected {len(system.states)} integers in 1..4")
            exponents = tuple(raw)
        return LevelClaimData(polynomial_field(data, "V", system), _level(data, "level"), power, weights, exponents)

    def encode(self, data):
        out = {"V": data.V.to_json(), "level": format_rational(data.level), "power": data.power}
        if data.weights is not None:
            out["distance_weights"] = [format_rational(w) for w in data.weights]
        if data.exponents is not None:
            out["distance_exponents"] = list(data.exponents)
        return out

    def obligations(self, system, data):
        m = state_distance(system, data.weights, data.exponents) ** data.power
        vdot = lie_derivative(system, data.V)
        return (
            v_positive_obligation(system, data.V, data.weights, data.exponents),
            Obligation("decrease", m * (data.V - data.level), m, True,
                       (("Vdot_nonneg", vdot),) + box_hypotheses(system), equality_constraints(system),
                       "Vdot(x) >= 0 and x != x* imply V(x) > level, for all parameters in the box"),
        )

    def preconditions(self, system, data):
        return v_preconditions(system, data.V)

    def meaning(self, system, data):
        return (f"for all parameters in the box: {{V <= {data.level}}} minus the equilibrium lies in "
                "{dV/dt < 0}, V positive definite: the sublevel set is an invariant region of attraction")


@register_claim_kind
class InvariantClaim(ClaimKind):
    """Positive invariance of :math:`\\{V \\le \\gamma\\}`, proved by strict decrease on the level set.

    Obligation ``boundary_decrease``: :math:`V = \\gamma,\\ \\text{box} \\Rightarrow -\\dot V \\ge \\varepsilon`
    with :math:`\\varepsilon > 0`. (A trajectory leaving the set would cross :math:`V = \\gamma` with
    :math:`\\dot V \\ge 0`.) ``V_positive`` makes the set compact.
    """

    name = "invariant"

    def parse(self, data, system):
        return LevelClaimData(polynomial_field(data, "V", system), _level(data, "level"))

    def encode(self, data):
        return {"V": data.V.to_json(), "level": format_rational(data.level)}

    def obligations(self, system, data):
        one = Polynomial.constant(system.variables, 1)
        return (
            v_positive_obligation(system, data.V),
            Obligation("boundary_decrease", -lie_derivative(system, data.V), one, True, box_hypotheses(system),
                       equality_constraints(system) + (("on_level_set", data.V - data.level),),
                       "V(x) = level implies dV/dt <= -eps < 0"),
        )

    def preconditions(self, system, data):
        return v_preconditions(system, data.V)

    def meaning(self, system, data):
        return f"{{V <= {data.level}}} is compact and positively invariant for all parameters in the box"


@dataclass(frozen=True)
class AttractingClaimData:
    """``V``, inner ``level`` and ``outer_level`` > level."""

    V: Polynomial
    level: Fraction
    outer_level: Fraction


@register_claim_kind
class AttractingClaim(ClaimKind):
    """Ultimate bound: on :math:`\\gamma \\le V \\le R`, :math:`\\dot V \\le -\\varepsilon` for all parameters.

    Hence :math:`\\{V \\le R\\}` and :math:`\\{V \\le \\gamma\\}` are invariant and every trajectory from
    :math:`\\{V \\le R\\}` enters :math:`\\{V \\le \\gamma\\}` within time :math:`(R-\\gamma)/\\varepsilon`.
    """

    name = "attracting"

    def parse(self, data, system):
        d = AttractingClaimData(polynomial_field(data, "V", system), _level(data, "level"), _level(data, "outer_level"))
        if d.outer_level <= d.level:
            raise ClaimError("claim.outer_level: must exceed level")
        return d

    def encode(self, data):
        return {"V": data.V.to_json(), "level": format_rational(data.level),
                "outer_level": format_rational(data.outer_level)}

    def obligations(self, system, data):
        one = Polynomial.constant(system.variables, 1)
        hyps = (("outside_level", data.V - data.level), ("inside_outer", data.outer_level - data.V))
        return (
            v_positive_obligation(system, data.V),
            Obligation("band_decrease", -lie_derivative(system, data.V), one, True, hyps + box_hypotheses(system),
                       equality_constraints(system), "level <= V <= outer_level implies dV/dt <= -eps"),
        )

    def preconditions(self, system, data):
        return v_preconditions(system, data.V)

    def meaning(self, system, data):
        return (f"for all parameters in the box, trajectories starting in {{V <= {data.outer_level}}} enter "
                f"{{V <= {data.level}}} in finite time and stay there")


@dataclass(frozen=True)
class InclusionClaimData:
    """``inner`` :math:`g_A`, ``outer`` :math:`g_B`: claims :math:`\\{g_A \\le 0\\} \\subset \\{g_B \\le 0\\}`."""

    inner: Polynomial
    outer: Polynomial


@register_claim_kind
class InclusionClaim(ClaimKind):
    """:math:`\\{g_A \\le 0\\} \\subset \\{g_B \\le 0\\}` on the variety.

    Obligation ``inclusion``: :math:`-g_A \\ge 0 \\Rightarrow -g_B \\ge 0` (non-strict).
    """

    name = "inclusion"

    def parse(self, data, system):
        return InclusionClaimData(polynomial_field(data, "inner", system, False),
                                  polynomial_field(data, "outer", system, False))

    def encode(self, data):
        return {"inner": data.inner.to_json(), "outer": data.outer.to_json()}

    def obligations(self, system, data):
        zero = Polynomial.zero(system.variables)
        return (Obligation("inclusion", -data.outer, zero, False, (("inside_inner", -data.inner),)
                           + box_hypotheses(system), equality_constraints(system), "g_A <= 0 implies g_B <= 0"),)

    def meaning(self, system, data):
        return "{inner <= 0} is a subset of {outer <= 0} (on the variety, for parameters in the box)"


@dataclass(frozen=True)
class LyapunovClaimData:
    """``V`` and an optional region :math:`\\{r_j \\ge 0\\}` (empty: global)."""

    V: Polynomial
    region: tuple[tuple[str, Polynomial], ...] = ()


@register_claim_kind
class LyapunovClaim(ClaimKind):
    """:math:`V(x^*)=0`, :math:`V \\ge \\varepsilon_1\\|x-x^*\\|^2`, and
    :math:`\\dot V \\le -\\varepsilon_2\\|x-x^*\\|^2` on the region for all parameters."""

    name = "lyapunov"

    def parse(self, data, system):
        return LyapunovClaimData(polynomial_field(data, "V", system), region_constraints(data, system))

    def encode(self, data):
        return {"V": data.V.to_json(), "region": encode_region(data.region)}

    def obligations(self, system, data):
        m = state_distance(system)
        return (
            v_positive_obligation(system, data.V),
            Obligation("decrease", -lie_derivative(system, data.V), m, True, data.region + box_hypotheses(system),
                       equality_constraints(system), "dV/dt <= -eps*|x-x*|^2 on the region"),
        )

    def preconditions(self, system, data):
        return v_preconditions(system, data.V)

    def meaning(self, system, data):
        where = "on the region" if data.region else "globally"
        return f"V is positive definite and dV/dt negative definite {where}"


@dataclass(frozen=True)
class CommonLyapunovClaimData:
    """``V``, vector fields ``modes`` (each a tuple of polynomials) and an optional region."""

    V: Polynomial
    modes: tuple[tuple[Polynomial, ...], ...]
    region: tuple[tuple[str, Polynomial], ...] = ()


@register_claim_kind
class CommonLyapunovClaim(ClaimKind):
    """One :math:`V` decreasing along every mode :math:`f_j`.

    Obligations ``V_positive`` and ``decrease_mode_j``:
    :math:`\\nabla V\\cdot f_j \\le -\\varepsilon\\|x-x^*\\|^2` on the region.

    The system's own ``dynamics`` are ignored by this kind (only its variables/equilibrium matter).
    """

    name = "common_lyapunov"

    def parse(self, data, system):
        modes_raw = data.get("modes")
        if not isinstance(modes_raw, list) or not modes_raw:
            raise CertificateFormatError("claim.modes: expected a non-empty list of vector fields")
        modes = []
        for j, f in enumerate(modes_raw):
            if not isinstance(f, list) or len(f) != len(system.states):
                raise CertificateFormatError(f"claim.modes[{j}]: expected {len(system.states)} polynomials")
            modes.append(tuple(Polynomial.from_json(p, system.variables, f"claim.modes[{j}][{i}]")
                               for i, p in enumerate(f)))
        return CommonLyapunovClaimData(polynomial_field(data, "V", system), tuple(modes),
                                       region_constraints(data, system))

    def encode(self, data):
        return {"V": data.V.to_json(), "modes": [[p.to_json() for p in f] for f in data.modes],
                "region": encode_region(data.region)}

    def obligations(self, system, data):
        m = state_distance(system)
        out = [v_positive_obligation(system, data.V)]
        for j, f in enumerate(data.modes):
            out.append(Obligation(f"decrease_mode_{j}", -lie_derivative(system, data.V, f), m, True,
                                  data.region + box_hypotheses(system), equality_constraints(system),
                                  f"grad V . f_{j} <= -eps*|x-x*|^2 on the region"))
        return tuple(out)

    def preconditions(self, system, data):
        failures = [f for f in v_preconditions(system, data.V, data.modes) if "recast" not in f]
        return failures

    def meaning(self, system, data):
        return f"V is a common Lyapunov function of {len(data.modes)} vector fields"
