"""Claim kinds for formation certificates, built on the generic Positivstellensatz obligations.

``attracting_vertices``
    The ultimate-bound claim of ``attracting`` (on :math:`\\gamma \\le V \\le R`,
    :math:`\\dot V \\le -\\varepsilon` for every parameter in the box), proved vertex by vertex.

    Soundness: the checker first verifies, exactly, that :math:`\\dot V(x, p)` has degree at most one
    in every parameter separately (it is *multilinear* in :math:`p`). For fixed :math:`x`, a multilinear
    function on a box attains its maximum at a vertex, so :math:`\\dot V(x, p_k) \\le -\\varepsilon` at
    all :math:`2^m` vertices :math:`p_k` implies it on the whole box. Each vertex is one obligation
    ``band_decrease@k`` in the state variables only, which keeps every SOS program small.

``bound``
    :math:`\\{x : g_i(x) \\ge 0\\}` and every parameter in the box imply :math:`p(x) \\le U`: certifies an
    envelope, e.g. the speeds of a leader that is itself a follower inside its goal set.

``angle_band`` and ``angle_bound``
    The same two statements for a system whose only state is one recast angle :math:`(s, c)` and whose
    ``V`` is :math:`1 - c`: decided *exactly*, with no numeric multipliers at all. After the vertex
    reduction each obligation is a trigonometric polynomial in one angle; the half-angle substitution
    :math:`s = 2t/(1+t^2)`, :math:`c = (1-t^2)/(1+t^2)` times :math:`(1+t^2)^N` turns it into a univariate
    rational polynomial whose sign on the band (an interval in :math:`t^2`, since
    :math:`1 - c = 2t^2/(1+t^2)`) the checker settles by exact real-root counting (Sturm) and one sign
    evaluation. Strict negativity on a compact band gives a positive minimum, hence finite-time entry.

``angle_interval``
    A two-sided band of one recast angle: :math:`\\dot e > 0` on a lower arc and :math:`\\dot e < 0` on an
    upper arc, their ends given as half-angle tangents; the lopsided ultimate bound that the symmetric
    :math:`1 - c` level cannot express. Decided exactly like ``angle_band``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

from proofs.claims import (
    AttractingClaimData,
    ClaimKind,
    Obligation,
    box_hypotheses,
    encode_region,
    equality_constraints,
    lie_derivative,
    polynomial_field,
    region_constraints,
    register_claim_kind,
    system_preconditions,
    v_positive_obligation,
    v_preconditions,
)
from proofs.controllers import (
    QUANTITIES,
    ControllerSpec,
    check_controller,
    controller_from_json,
    controller_to_json,
    describe,
    normal_form,
)
from proofs.exceptions import ClaimError
from proofs.polynomial import Polynomial, format_rational, parse_rational

__all__ = ["vertices", "AttractingVerticesClaim", "BoundClaimData", "BoundClaim", "AngleBandClaim", "AngleBoundClaim",
           "AngleBandData", "AngleBoundData", "MAX_VERTEX_PARAMETERS", "AngleIntervalClaim", "AngleIntervalData",
           "angle_rate"]

#: 2^12 = 4096 vertex obligations at most; beyond that the reduction is the wrong tool.
MAX_VERTEX_PARAMETERS = 12


def vertices(box) -> list[tuple[Fraction, ...]]:
    """All corners of a rational box (a degenerate side contributes one value)."""
    sides = [(lo,) if lo == hi else (lo, hi) for lo, hi in box]
    return list(itertools.product(*sides))


def _not_multilinear(p: Polynomial, parameters, what: str) -> list[str]:
    """Failures for each parameter in which ``p`` has degree above one (the vertex reduction needs <= 1)."""
    return [f"{what} is not multilinear in the parameters: degree {p.degree_in(q)} in {q}"
            for q in parameters if p.degree_in(q) > 1][:1]


def _at_vertex(p: Polynomial, parameters, vertex) -> Polynomial:
    v = p.variables
    return p.substitute({name: Polynomial.constant(v, value) for name, value in zip(parameters, vertex, strict=True)})


@register_claim_kind
class AttractingVerticesClaim(ClaimKind):
    """``attracting``, with the parameter box reduced to its vertices (see the module docstring)."""

    name = "attracting_vertices"

    def parse(self, data, system):
        V = polynomial_field(data, "V", system)
        level = parse_rational(data.get("level"), "claim.level")
        outer = parse_rational(data.get("outer_level"), "claim.outer_level")
        if level <= 0 or outer <= level:
            raise ClaimError("claim: need 0 < level < outer_level")
        if len(system.parameters) > MAX_VERTEX_PARAMETERS:
            raise ClaimError(f"claim: at most {MAX_VERTEX_PARAMETERS} parameters for the vertex reduction")
        return AttractingClaimData(V, level, outer)

    def encode(self, data):
        return {"V": data.V.to_json(), "level": format_rational(data.level),
                "outer_level": format_rational(data.outer_level)}

    def obligations(self, system, data):
        one = Polynomial.constant(system.variables, 1)
        vdot = lie_derivative(system, data.V)
        hyps = (("outside_level", data.V - data.level), ("inside_outer", data.outer_level - data.V))
        eqs = equality_constraints(system)
        out = [v_positive_obligation(system, data.V)]
        for k, vertex in enumerate(vertices(system.parameter_box)):
            target = -_at_vertex(vdot, system.parameters, vertex)
            where = ", ".join(f"{p}={format_rational(x)}" for p, x in zip(system.parameters, vertex, strict=True))
            out.append(Obligation(f"band_decrease@{k}", target, one, True, hyps, eqs,
                                  f"level <= V <= outer_level implies dV/dt <= -eps at vertex {where}"))
        return tuple(out)

    def preconditions(self, system, data):
        return v_preconditions(system, data.V) + _not_multilinear(lie_derivative(system, data.V), system.parameters,
                                                                  "dV/dt")

    def meaning(self, system, data):
        return (f"for all (time-varying) parameters in the box, trajectories starting in {{V <= "
                f"{data.outer_level}}} enter {{V <= {data.level}}} in finite time and stay there")


@dataclass(frozen=True)
class BoundClaimData:
    """``p`` (any polynomial), its claimed upper bound ``upper`` and the ``region`` :math:`g_i \\ge 0`."""

    p: Polynomial
    upper: Fraction
    region: tuple[tuple[str, Polynomial], ...]


@register_claim_kind
class BoundClaim(ClaimKind):
    """:math:`g_i(x) \\ge 0` (region), parameters in the box :math:`\\Rightarrow p(x) \\le U`."""

    name = "bound"

    def parse(self, data, system):
        p = polynomial_field(data, "p", system, states_only=False)
        upper = parse_rational(data.get("upper"), "claim.upper")
        return BoundClaimData(p, upper, region_constraints(data, system))

    def encode(self, data):
        return {"p": data.p.to_json(), "upper": format_rational(data.upper), "region": encode_region(data.region)}

    def obligations(self, system, data):
        one = Polynomial.constant(system.variables, 1)
        return (Obligation("bound", data.upper - data.p, one, False, data.region + box_hypotheses(system),
                           equality_constraints(system), "region and box imply p <= upper"),)

    def preconditions(self, system, data):
        return []

    def meaning(self, system, data):
        return f"p <= {data.upper} on the region for all parameters in the box"


# ---------------------------------------------------------------------------------------------- one angle
def _binomial_poly(i: int, j: int, n: int) -> list[int]:
    """Ascending integer coefficients of ``(2t)^i (1-t^2)^j (1+t^2)^(n-i-j)``."""
    out = [1]

    def mul(a, b):
        r = [0] * (len(a) + len(b) - 1)
        for x, ax in enumerate(a):
            if ax:
                for y, by in enumerate(b):
                    r[x + y] += ax * by
        return r

    for _ in range(i):
        out = mul(out, [0, 2])
    for _ in range(j):
        out = mul(out, [1, 0, -1])
    for _ in range(n - i - j):
        out = mul(out, [1, 0, 1])
    return out


class _HalfAngleForm:
    """``(1+t^2)^N p(2t/(1+t^2), (1-t^2)/(1+t^2), params)`` split by parameter monomial, exactly.

    ``all_vertices(box)`` gives the univariate polynomial at every vertex of the parameter box.
    """

    def __init__(self, p: Polynomial, s_name: str, c_name: str, parameters):
        v = p.variables
        i_s, i_c = v.index(s_name), v.index(c_name)
        idx = [v.index(q) for q in parameters]
        others = [x for k, x in enumerate(v) if k not in (i_s, i_c) and k not in idx and p.depends_on(x)]
        if others:
            raise ClaimError(f"obligation depends on {others}")
        self.n = max((m[i_s] + m[i_c] for m, _ in p.items()), default=0)
        self.parts: dict[tuple[int, ...], list[Fraction]] = {}
        cache: dict[tuple[int, int], list[int]] = {}
        for mono, coeff in p.items():
            key = (mono[i_s], mono[i_c])
            if key not in cache:
                cache[key] = _binomial_poly(*key, self.n)
            pm = tuple(mono[k] for k in idx)
            acc = self.parts.setdefault(pm, [Fraction(0)] * (2 * self.n + 1))
            for k, c in enumerate(cache[key]):
                if c:
                    acc[k] += coeff * c

    def all_vertices(self, box):
        """``(vertex, integer coefficients)`` for every vertex of ``box``, each a positive multiple of ``at``.

        Multilinear forms are evaluated parameter by parameter (a butterfly over the box's corners) in
        integers: a parameter value ``p/q`` multiplies the degree-1 part by ``p`` and the degree-0 part
        by ``q``, which scales the whole polynomial by ``q > 0`` and so keeps every sign.
        """
        import math as _math

        width = 2 * self.n + 1
        den = 1
        for coeffs in self.parts.values():
            for c in coeffs:
                den = den * c.denominator // _math.gcd(den, c.denominator)
        start = {pm: [int(c * den) for c in coeffs] for pm, coeffs in self.parts.items()}
        m = len(box)
        if any(e > 1 for pm in start for e in pm):
            raise ClaimError("not multilinear in the parameters")

        # Every node at depth k holds one vector per parameter monomial's tail pm[k:], the same tails at every
        # node of that depth: so the tails, and which two of depth k merge into each of depth k + 1 (pm[k] = 0
        # and 1), are worked out once per depth, and a node is a plain list of vectors in that order.
        tails = [sorted(start)]
        plans = []
        for _ in range(m):
            index = {t: i for i, t in enumerate(tails[-1])}
            nxt = sorted({t[1:] for t in tails[-1]})
            plans.append([(index.get((0, *t), -1), index.get((1, *t), -1)) for t in nxt])
            tails.append(nxt)
        zero = [0] * width
        # depth first, with an explicit stack (a recursive generator would pass every vertex up m levels);
        # children are pushed in reverse so that vertices come out in the order of :func:`vertices`
        stack = [(0, [start[t] for t in tails[0]], ())]
        while stack:
            k, vectors, chosen = stack.pop()
            if k == m:
                yield chosen, (vectors[0] if vectors else zero)
                continue
            lo, hi = box[k]
            plan = plans[k]
            children = []
            for x in ((lo,) if lo == hi else (lo, hi)):
                num, q = x.numerator, x.denominator
                merged = []
                for ia, ib in plan:
                    if ia < 0:
                        merged.append([num * z for z in vectors[ib]])
                    elif ib < 0:
                        merged.append([q * y for y in vectors[ia]])
                    else:
                        merged.append([q * y + num * z for y, z in zip(vectors[ia], vectors[ib], strict=True)])
                children.append((k + 1, merged, (*chosen, x)))
            stack.extend(reversed(children))


def positive_by_descartes(coeffs: list[int], lo: Fraction, hi: Fraction) -> bool:
    r"""True only if the integer polynomial (ascending ``coeffs``) is > 0 on the closed ``[lo, hi]``.

    Descartes' rule of signs after the Moebius map :math:`t = (lo + hi\,u)/(1 + u)`, :math:`u \in [0, \infty]`:
    :math:`q(u) = (1+u)^n p(t)` with no negative coefficient, :math:`q(0) = p(lo) > 0` and
    :math:`[u^n] q = p(hi) > 0` is positive on the whole interval. An exact, cheap sufficient test (python-flint
    integer polynomials); False means "not shown", and the caller falls back to exact root counting.
    """
    import flint

    n = len(coeffs) - 1
    if n < 0:
        return False
    den = lo.denominator * hi.denominator
    left = flint.fmpz_poly([lo.numerator * hi.denominator, hi.numerator * lo.denominator])  # D (lo + hi u)
    right = flint.fmpz_poly([den, den])  # D (1 + u)
    powers = [flint.fmpz_poly([1])]
    for _ in range(n):
        powers.append(powers[-1] * right)
    acc = flint.fmpz_poly([coeffs[n]])
    for k in range(n - 1, -1, -1):
        acc = acc * left + coeffs[k] * powers[n - k]
    q = [int(c) for c in acc.coeffs()]
    q += [0] * (n + 1 - len(q))
    return q[0] > 0 and q[n] > 0 and all(c >= 0 for c in q)


def _positive_on_band(coeffs: list[Fraction], lo2: Fraction, hi2: Fraction) -> str | None:
    """None when the polynomial (ascending rational coefficients) is > 0 wherever lo2 <= t^2 <= hi2."""
    import math as _math

    from sympy.polys.domains import QQ, ZZ
    from sympy.polys.rootisolation import dup_count_real_roots

    coeffs = [Fraction(c) for c in coeffs]
    while coeffs and coeffs[-1] == 0:
        coeffs = coeffs[:-1]
    if not coeffs:
        return "polynomial is identically zero"
    den = 1
    for c in coeffs:
        den = den * c.denominator // _math.gcd(den, c.denominator)
    ints = [ZZ(int(c * den)) for c in reversed(coeffs)]  # dense, descending

    def value(t: Fraction) -> Fraction:
        acc = Fraction(0)
        for c in reversed(coeffs):
            acc = acc * t + c
        return acc

    # rational enclosures of sqrt(lo2), sqrt(hi2): a wider interval only makes the test stricter
    def sqrt_down(q: Fraction) -> Fraction:
        r = Fraction(_math.isqrt(q.numerator * 10**24 // q.denominator), 10**12)
        return r if r * r <= q else r - Fraction(1, 10**12)

    def sqrt_up(q: Fraction) -> Fraction:
        r = sqrt_down(q)
        return r if r * r >= q else r + Fraction(1, 10**12)

    a, b = sqrt_down(lo2), sqrt_up(hi2)
    ascending = [int(c * den) for c in coeffs]
    for lo, hi in ((a, b), (-b, -a)):
        if positive_by_descartes(ascending, lo, hi):
            continue
        roots = dup_count_real_roots(ints, ZZ, QQ(lo.numerator, lo.denominator), QQ(hi.numerator, hi.denominator))
        if roots:
            return f"{roots} real root(s) for t in [{lo}, {hi}]"
        if value((lo + hi) / 2) <= 0:
            return f"negative at t = {(lo + hi) / 2}"
    return None


#: decide the vertices of a one-angle claim in one python-flint integer matrix product (True) or vertex by
#: vertex as before (False: the baseline ``benchmarks/bench_checker.py`` measures against); same verdicts
BATCH_FLINT = True


def _sqrt_down(q: Fraction) -> Fraction:
    import math as _math

    r = Fraction(_math.isqrt(q.numerator * 10**24 // q.denominator), 10**12)
    return r if r * r <= q else r - Fraction(1, 10**12)


def _sqrt_up(q: Fraction) -> Fraction:
    r = _sqrt_down(q)
    return r if r * r >= q else r + Fraction(1, 10**12)


@lru_cache(maxsize=64)
def _moebius(lo: Fraction, hi: Fraction, n: int):
    """The integer matrix ``M`` with ``q = M c`` (column k: ``D^n (lo + hi u)^k (1 + u)^(n-k)``), as fmpz_mat."""
    import flint

    den = lo.denominator * hi.denominator
    left = flint.fmpz_poly([lo.numerator * hi.denominator, hi.numerator * lo.denominator])
    right = flint.fmpz_poly([den, den])
    cols = []
    for k in range(n + 1):
        q = [int(c) for c in (left**k * right ** (n - k)).coeffs()]
        cols.append(q + [0] * (n + 1 - len(q)))
    return flint.fmpz_mat([[cols[k][i] for k in range(n + 1)] for i in range(n + 1)])


def _positive_vertices(vectors: list[list[int]], lo2: Fraction, hi2: Fraction) -> list[str | None]:
    """:func:`_positive_on_band` for many integer coefficient vectors of one length at once.

    Descartes after the Moebius map (see :func:`positive_by_descartes`) is linear in the coefficients, so all
    vertices are transformed by one exact ``fmpz_mat`` product; a vertex it does not settle falls back to
    :func:`_positive_on_band` (exact root counting).
    """
    import flint

    if not vectors:
        return []
    n = len(vectors[0]) - 1
    a, b = _sqrt_down(lo2), _sqrt_up(hi2)
    settled = [True] * len(vectors)
    C = flint.fmpz_mat([[v[i] for v in vectors] for i in range(n + 1)])
    for lo, hi in ((a, b), (-b, -a)):
        Q = _moebius(lo, hi, n) * C
        rows = Q.tolist()
        for j in range(len(vectors)):
            if settled[j] and not (rows[0][j] > 0 and rows[n][j] > 0 and all(rows[i][j] >= 0 for i in range(n + 1))):
                settled[j] = False
    return [None if ok else _positive_on_band(v, lo2, hi2) for v, ok in zip(vectors, settled, strict=True)]


def _first_failure(form: _HalfAngleForm, box, lo2: Fraction, hi2: Fraction):
    """``(k, vertex, reason)`` of the first vertex where the band test fails, or None."""
    if not BATCH_FLINT:
        for k, (vertex, coeffs) in enumerate(form.all_vertices(box)):
            why = _positive_on_band(coeffs, lo2, hi2)
            if why:
                return k, vertex, why
        return None
    pairs = list(form.all_vertices(box))
    for k, why in enumerate(_positive_vertices([list(c) for _, c in pairs], lo2, hi2)):
        if why:
            return k, pairs[k][0], why
    return None


def _angle_system_check(system, V: Polynomial) -> list[str]:
    failures = []
    if len(system.states) != 2 or len(system.angles) != 1:
        return ["needs exactly one recast angle as the state"]
    a = system.angles[0]
    if set(system.states) != {a.sin_name, a.cos_name}:
        return ["the states must be the recast angle's sine and cosine"]
    expected = 1 - Polynomial.variable(system.variables, a.cos_name)
    if V != expected:
        failures.append("V must be 1 - cos(angle)")
    return failures


def _t2(level: Fraction) -> Fraction:
    return level / (2 - level)  # 1 - c = 2 t^2 / (1 + t^2)


@dataclass(frozen=True)
class AngleBandData:
    level: Fraction
    outer_level: Fraction
    #: the controller whose closed loop the system must be (``proofs.controllers``); None: not bound
    controller: ControllerSpec | None = None


def _parse_controller(data) -> ControllerSpec | None:
    return None if data.get("controller") is None else controller_from_json(data["controller"])


def _encode_controller(out: dict, spec: ControllerSpec | None) -> dict:
    if spec is not None:
        out["controller"] = controller_to_json(spec)
    return out


def _controller_failures(system, spec: ControllerSpec | None):
    if spec is None:
        return [], None
    return check_controller(spec, system)


@register_claim_kind
class AngleBandClaim(ClaimKind):
    """One-angle ``attracting`` with :math:`V = 1 - c`, decided exactly vertex by vertex."""

    name = "angle_band"
    optional_keys = ("controller",)

    def parse(self, data, system):
        level = parse_rational(data.get("level"), "claim.level")
        outer = parse_rational(data.get("outer_level"), "claim.outer_level")
        if not 0 < level < outer < 2:
            raise ClaimError("claim: need 0 < level < outer_level < 2")
        if len(system.parameters) > MAX_VERTEX_PARAMETERS:
            raise ClaimError(f"claim: at most {MAX_VERTEX_PARAMETERS} parameters for the vertex reduction")
        return AngleBandData(level, outer, _parse_controller(data))

    def encode(self, data):
        return _encode_controller({"level": format_rational(data.level), "outer_level":
                                   format_rational(data.outer_level)}, data.controller)

    def obligations(self, system, data):
        return ()  # decided exactly in preconditions; no multipliers are needed

    def preconditions(self, system, data):
        a = system.angles[0] if system.angles else None
        V = (1 - Polynomial.variable(system.variables, a.cos_name)) if a else None
        failures = _angle_system_check(system, V) if a else ["needs exactly one recast angle as the state"]
        if failures:
            return failures
        failures, _ = _controller_failures(system, data.controller)
        if failures:
            return failures
        vdot = lie_derivative(system, V)
        failures = v_preconditions(system, V) + _not_multilinear(vdot, system.parameters, "dV/dt")
        if failures:
            return failures
        lo2, hi2 = _t2(data.level), _t2(data.outer_level)
        form = _HalfAngleForm(-vdot, a.sin_name, a.cos_name, system.parameters)
        bad = _first_failure(form, system.parameter_box, lo2, hi2)
        if bad:
            k, vertex, why = bad
            where = ", ".join(f"{p}={format_rational(x)}" for p, x in zip(system.parameters, vertex, strict=True))
            return failures + [f"band_decrease@{k} ({where}): dV/dt < 0 fails on the band: {why}"]
        return failures

    def meaning(self, system, data):
        who = f"closed loop of {describe(data.controller)}: " if data.controller is not None else ""
        return (f"{who}for all (time-varying) parameters in the box, the angle enters {{1 - cos <= {data.level}}} "
                f"from {{1 - cos <= {data.outer_level}}} in finite time and stays there")


@dataclass(frozen=True)
class AngleBoundData:
    p: Polynomial
    upper: Fraction
    level: Fraction
    controller: ControllerSpec | None = None
    #: with a controller: ``p`` is this input of the follower (``v``, ``-v``, ``w``, ``-w``); None: any p
    quantity: str | None = None


@register_claim_kind
class AngleBoundClaim(ClaimKind):
    """:math:`1 - c \\le` level and parameters in the box imply :math:`p \\le U` (multilinear in parameters)."""

    name = "angle_bound"
    optional_keys = ("controller", "quantity")

    def parse(self, data, system):
        p = polynomial_field(data, "p", system, states_only=False)
        upper = parse_rational(data.get("upper"), "claim.upper")
        level = parse_rational(data.get("level"), "claim.level")
        if not 0 < level < 2:
            raise ClaimError("claim.level: need 0 < level < 2")
        quantity = data.get("quantity")
        if quantity is not None and (quantity not in QUANTITIES or data.get("controller") is None):
            raise ClaimError(f"claim.quantity: one of {', '.join(QUANTITIES)}, and only with a controller")
        return AngleBoundData(p, upper, level, _parse_controller(data), quantity)

    def encode(self, data):
        out = {"p": data.p.to_json(), "upper": format_rational(data.upper), "level": format_rational(data.level)}
        if data.quantity is not None:
            out["quantity"] = data.quantity
        return _encode_controller(out, data.controller)

    def obligations(self, system, data):
        return ()

    def preconditions(self, system, data):
        a = system.angles[0] if len(system.angles) == 1 else None
        if a is None or len(system.states) != 2:
            return ["needs exactly one recast angle as the state"]
        if set(system.states) != {a.sin_name, a.cos_name}:
            return ["the states must be the recast angle's sine and cosine"]
        failures, derived = _controller_failures(system, data.controller)
        if failures:
            return failures
        if data.quantity is not None:
            sign, name = (-1, data.quantity[1:]) if data.quantity.startswith("-") else (1, data.quantity)
            if name not in derived.inputs:
                return [f"claim.quantity: {data.controller.kind} claims do not name the follower's input"]
            if normal_form(data.p, data.controller) != derived.inputs[name].scale(sign):
                return [f"p is not the follower's {data.quantity} under {data.controller.name}'s law"]
        failures = _not_multilinear(data.p, system.parameters, "p")
        if failures:
            return failures
        form = _HalfAngleForm(data.upper - data.p, a.sin_name, a.cos_name, system.parameters)
        bad = _first_failure(form, system.parameter_box, Fraction(0), _t2(data.level))
        if bad:
            return [f"bound@{bad[0]}: p <= upper fails: {bad[2]}"]
        return []

    def meaning(self, system, data):
        if data.controller is not None and data.quantity is not None:
            return (f"the follower's {data.quantity} <= {data.upper} under {describe(data.controller)} wherever "
                    f"1 - cos(e) <= {data.level}, for all parameters in the box")
        return f"p <= {data.upper} wherever 1 - cos(angle) <= {data.level}, for all parameters in the box"


# ---------------------------------------------------------------------------------------------- two-sided band
def _positive_on_t_interval(coeffs: list[int], lo: Fraction, hi: Fraction) -> str | None:
    """None when the integer polynomial (ascending ``coeffs``) is > 0 on the closed ``[lo, hi]`` in ``t``."""
    from sympy.polys.domains import QQ, ZZ
    from sympy.polys.rootisolation import dup_count_real_roots

    while coeffs and coeffs[-1] == 0:
        coeffs = coeffs[:-1]
    if not coeffs:
        return "polynomial is identically zero"
    if positive_by_descartes(coeffs, lo, hi):
        return None
    roots = dup_count_real_roots([ZZ(c) for c in reversed(coeffs)], ZZ, QQ(lo.numerator, lo.denominator),
                                 QQ(hi.numerator, hi.denominator))
    if roots:
        return f"{roots} real root(s) for t in [{lo}, {hi}]"
    mid = (lo + hi) / 2
    value = Fraction(0)
    for c in reversed(coeffs):
        value = value * mid + c
    return f"not positive at t = {mid}" if value <= 0 else None


def _positive_on_t_vertices(vectors: list[list[int]], lo: Fraction, hi: Fraction) -> list[str | None]:
    """:func:`_positive_on_t_interval` for many integer coefficient vectors of one length at once.

    Descartes after the Moebius map (see :func:`positive_by_descartes`) in one exact ``fmpz_mat`` product; the
    map of degree ``n`` is valid for every polynomial of degree at most ``n``, so trailing zero coefficients
    need no trimming. A vector it does not settle is decided by :func:`_positive_on_t_interval`.
    """
    import flint

    if not vectors:
        return []
    n = len(vectors[0]) - 1
    rows = (_moebius(lo, hi, n) * flint.fmpz_mat([[v[i] for v in vectors] for i in range(n + 1)])).tolist()
    out: list[str | None] = []
    for j, v in enumerate(vectors):
        settled = rows[0][j] > 0 and rows[n][j] > 0 and all(rows[i][j] >= 0 for i in range(n + 1))
        out.append(None if settled else _positive_on_t_interval(list(v), lo, hi))
    return out


def angle_rate(system) -> Polynomial:
    """:math:`c\\,\\dot s - s\\,\\dot c`, which equals :math:`\\dot e` on the circle :math:`s^2 + c^2 = 1`."""
    a = system.angles[0]
    v = system.variables
    field = dict(zip(system.states, system.dynamics, strict=True))
    s, c = Polynomial.variable(v, a.sin_name), Polynomial.variable(v, a.cos_name)
    return c * field[a.sin_name] - s * field[a.cos_name]


@dataclass(frozen=True)
class AngleIntervalData:
    """Half-angle tangents :math:`t = \\tan(e/2)` of the four ends, ``lower_outer < lower_inner < upper_inner <
    upper_outer``."""

    lower_outer: Fraction
    lower_inner: Fraction
    upper_inner: Fraction
    upper_outer: Fraction


@register_claim_kind
class AngleIntervalClaim(ClaimKind):
    """A two-sided (lopsided) ultimate band of one angle, decided exactly vertex by vertex.

    With :math:`t = \\tan(e/2)` (monotone on :math:`(-\\pi, \\pi)`), the claim is :math:`\\dot e > 0` for
    :math:`t \\in [t_{lo,out}, t_{lo,in}]` and :math:`\\dot e < 0` for :math:`t \\in [t_{up,in}, t_{up,out}]`, at every
    vertex of the parameter box (:math:`\\dot e = c\\dot s - s\\dot c` must be multilinear in the parameters, so
    the vertices decide for every parameter in the box). For a scalar angle this gives, for every
    time-varying parameter in the box: the arc :math:`[e_{lo,out}, e_{up,out}]` and the arc
    :math:`[e_{lo,in}, e_{up,in}]` are invariant, and every trajectory from the first enters the second in finite
    time (on the compact bands :math:`|\\dot e|` has a positive minimum). Each sign is settled exactly after the
    half-angle substitution times :math:`(1+t^2)^N`, as for ``angle_band``.
    """

    name = "angle_interval"

    def parse(self, data, system):
        keys = ("lower_outer", "lower_inner", "upper_inner", "upper_outer")
        ends = [parse_rational(data.get(k), f"claim.{k}") for k in keys]
        if not ends[0] < ends[1] < ends[2] < ends[3]:
            raise ClaimError("claim: need lower_outer < lower_inner < upper_inner < upper_outer")
        if len(system.parameters) > MAX_VERTEX_PARAMETERS:
            raise ClaimError(f"claim: at most {MAX_VERTEX_PARAMETERS} parameters for the vertex reduction")
        return AngleIntervalData(*ends)

    def encode(self, data):
        return {k: format_rational(getattr(data, k)) for k in ("lower_outer", "lower_inner", "upper_inner",
                                                               "upper_outer")}

    def obligations(self, system, data):
        return ()  # decided exactly in preconditions

    def preconditions(self, system, data):
        if len(system.states) != 2 or len(system.angles) != 1:
            return ["needs exactly one recast angle as the state"]
        a = system.angles[0]
        if set(system.states) != {a.sin_name, a.cos_name}:
            return ["the states must be the recast angle's sine and cosine"]
        failures = system_preconditions(system)
        rate = angle_rate(system)
        failures += _not_multilinear(rate, system.parameters, "de/dt")
        if failures:
            return failures
        sides = (("upper", -rate, data.upper_inner, data.upper_outer, "de/dt < 0"),
                 ("lower", rate, data.lower_outer, data.lower_inner, "de/dt > 0"))
        for side, p, lo, hi, what in sides:
            form = _HalfAngleForm(p, a.sin_name, a.cos_name, system.parameters)
            pairs = list(form.all_vertices(system.parameter_box))
            verdicts = (_positive_on_t_vertices([list(c) for _, c in pairs], lo, hi) if BATCH_FLINT
                        else (_positive_on_t_interval(list(c), lo, hi) for _, c in pairs))
            for k, ((vertex, _), why) in enumerate(zip(pairs, verdicts, strict=True)):
                if why:
                    where = ", ".join(f"{q}={format_rational(x)}"
                                      for q, x in zip(system.parameters, vertex, strict=True))
                    return [f"{side}@{k} ({where}): {what} fails for tan(e/2) in [{lo}, {hi}]: {why}"]
        return []

    def meaning(self, system, data):
        return (f"for all (time-varying) parameters in the box, the angle enters tan(e/2) in [{data.lower_inner}, "
                f"{data.upper_inner}] from tan(e/2) in [{data.lower_outer}, {data.upper_outer}] in finite time and "
                f"stays there")
