"""Reach claims: autonomous navigation brings a follower into range of its leaders in a certified time.

``nav_reach``
    The AutonNavig law of ``sim/controllers.py`` (``auton_navig_law``, as the batch simulator applies it):
    the follower's controlled point :math:`P` drives at the constant speed
    :math:`s = \\min(\\text{speed}, v_{max})` and turns at :math:`\\omega = \\sigma(\\beta) =
    \\operatorname{clip}(k\\beta, -\\omega_{max}, \\omega_{max})`, where :math:`\\beta \\in (-\\pi, \\pi]` is the
    bearing of the targeted leader's centre :math:`C` in the follower's frame (the nearest of its leaders).
    With :math:`\\rho = |C - P|` and :math:`\\alpha` the leader's heading relative to the line of sight,
    differentiating :math:`C - P = \\rho\\,u(\\theta + \\beta)` along the unicycle kinematics (1) gives

    .. math::

        \\dot\\rho = -s\\cos\\beta - d\\,\\sigma(\\beta)\\sin\\beta + v_L\\cos\\alpha, \\qquad
        \\dot\\beta = -\\sigma(\\beta)\\,\\Bigl(1 + \\frac{d\\cos\\beta}{\\rho}\\Bigr)
                      + \\frac{s\\sin\\beta + v_L\\sin\\alpha}{\\rho},

    for every leader motion with :math:`|v_L| \\le V` (its heading, hence :math:`\\alpha(t)`, arbitrary: no
    turn-rate bound is used). An inactive leader's bearing :math:`\\beta_o` obeys the same equation with
    :math:`\\sigma(\\beta_a)` of the active bearing. The checker builds these expressions from the claim's
    numbers itself (``speed, v_max, k, w_max, d, leader_speed``); the certificate only supplies split trees.

    **Obligations** (with :math:`u = 1/\\rho \\in [0, 1/r]`, :math:`\\Delta` = ``spread``,
    :math:`\\Gamma_t = \\pi - \\Delta/2`, and bands :math:`\\Gamma_b = x_0 < x_1 < \\dots < x_m = \\Gamma_t` of
    the bearing, ``breaks`` :math:`= (x_0, \\dots, x_{m-1})`, with rates :math:`c_j` and growths :math:`a_j`),
    each an interval inclusion over a box covered by the leaves of its split tree and re-evaluated with
    outward rounding:

    * ``bearing@j``: :math:`\\beta \\in [x_j, x_{j+1}]`:
      :math:`-\\sigma(\\beta)(1 + d u\\cos\\beta) + u(s\\sin\\beta + V) \\le -c_j` (the active bearing shrinks);
    * ``other@j`` (only if :math:`\\Delta > 0`): :math:`\\beta_o \\in [x_j, x_{j+1}]`,
      :math:`\\delta \\in [0, \\Delta]`: the same with :math:`\\sigma(\\beta_o - \\delta)` (an inactive leader's
      bearing, when it is the largest, shrinks too: the active one is within :math:`\\Delta` of it and not larger);
    * ``growth@j``: :math:`\\beta \\in [0, x_{j+1}]`: :math:`-s\\cos\\beta - d\\sigma(\\beta)\\sin\\beta + V \\le a_j`
      (how fast the distance can grow while :math:`\\Gamma \\le x_{j+1}`);
    * ``distance``: :math:`\\beta \\in [0, \\Gamma_b]`: the same :math:`\\le -c_B`;
    * ``time``: :math:`T > T_A + \\max(0, R_{max} + G - r)/c_B` with
      :math:`T_A = \\sum_j (x_{j+1} - x_j)/c_j` and :math:`G = \\sum_j \\max(a_j, 0)(x_{j+1} - x_j)/c_j`.

    **Meaning.** Let :math:`\\Gamma = \\max_i |\\beta_i|` over the leaders the law chooses from, and
    :math:`\\rho_{min} = \\min_i \\rho_i`. If the leaders' centres are seen from :math:`P` within an angle
    :math:`\\Delta` of each other whenever :math:`\\rho_{min} \\ge r` (for one leader :math:`\\Delta = 0`), then from
    every state with :math:`\\rho_{min}(0) \\le R_{max}` and :math:`\\Gamma(0) < \\Gamma_t` (any heading when
    :math:`\\Delta = 0`), :math:`\\rho_{min}(t) < r` for some :math:`t \\le T`. (Strict: at
    :math:`\\Gamma = \\Gamma_t` two leaders may straddle "straight behind" and the one not targeted turns away.)

    **Why.** The system is symmetric under :math:`(\\beta, \\alpha) \\mapsto (-\\beta, -\\alpha)` (:math:`\\sigma`
    odd, the disturbance set symmetric), so :math:`\\beta \\ge 0` suffices. While :math:`\\rho_{min} \\ge r`,
    every :math:`u_i \\le 1/r`; ``bearing@j`` and ``other@j`` give :math:`D^+\\Gamma \\le -c_j` on band :math:`j`
    (for :math:`\\Gamma < \\Gamma_t` the bearings within :math:`\\Delta` of the largest one do not wrap around
    :math:`\\pm\\pi`), so :math:`\\Gamma` crosses band :math:`j` once, within :math:`(x_{j+1} - x_j)/c_j`, is at
    most :math:`\\Gamma_b` from :math:`T_A` on, and stays there (the flow points inwards on
    :math:`\\Gamma = \\Gamma_b`); switching the target leader does not change :math:`\\Gamma`. Meanwhile the active
    bearing is at most :math:`\\Gamma`, so :math:`D^+\\rho_{min} \\le a_j` in band :math:`j` (``growth@j``: at most
    :math:`G` in all), and from :math:`T_A` on :math:`D^+\\rho_{min} \\le -c_B` (``distance``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction

import mpmath

from proofs.claims import ClaimKind, register_claim_kind
from proofs.exceptions import CertificateFormatError, ClaimError
from proofs.interval import PRECISION_BITS, SplitNode, iv_precision, split_tree_from_json, split_tree_to_json
from proofs.polynomial import format_rational, parse_rational

__all__ = ["NavReachData", "NavReachClaim", "NavEscapeWitness", "check_nav_escape", "nav_obligation_boxes",
           "nav_leaf_violation", "reach_time_bound"]

iv = mpmath.iv


@dataclass(frozen=True)
class NavReachData:
    """The numbers of a ``nav_reach`` claim (all exact rationals; ``v_max``/``w_max`` None: no limit).

    ``breaks`` are the lower ends :math:`x_0 = \\Gamma_b < \\dots < x_{m-1}` of the bearing bands (the last band
    ends at :math:`\\pi - \\Delta/2`), ``bearing_rates`` and ``growths`` one per band; ``trees`` maps each
    obligation name (``bearing@j``, ``other@j``, ``growth@j``, ``distance``) to its split tree.
    """

    speed: Fraction
    v_max: Fraction | None
    k: Fraction
    w_max: Fraction | None
    d: Fraction
    leader_speed: Fraction
    radius: Fraction
    spread: Fraction
    breaks: tuple[Fraction, ...]
    bearing_rates: tuple[Fraction, ...]
    growths: tuple[Fraction, ...]
    distance_rate: Fraction
    r_max: Fraction
    time: Fraction
    trees: tuple[tuple[str, SplitNode], ...] = ()

    @property
    def effective_speed(self) -> Fraction:
        return self.speed if self.v_max is None else min(self.speed, self.v_max)

    @property
    def level(self) -> Fraction:
        return self.breaks[0]

    def tree(self, name: str) -> SplitNode:
        return dict(self.trees).get(name, SplitNode())


def _q(x: Fraction):
    return iv.mpf(x.numerator) / iv.mpf(x.denominator)


def _sigma(data: NavReachData, beta):
    """Interval of ``clip(k beta, -w_max, w_max)`` (monotone in beta, so the ends suffice)."""
    kb = _q(data.k) * beta
    if data.w_max is None:
        return kb
    w = _q(data.w_max)
    lo = min(max(kb.a, -w.b), w.b)
    hi = min(max(kb.b, -w.b), w.b)
    return iv.mpf([lo, hi])


def _band_ends(data: NavReachData):
    """``[(x_j, x_{j+1})]`` as intervals, the last upper end :math:`\\pi - \\Delta/2` enclosed outward."""
    top = iv.pi - _q(data.spread) / 2
    ends = [_q(x) for x in data.breaks] + [top]
    return list(zip(ends[:-1], ends[1:], strict=True))


def nav_obligation_boxes(data: NavReachData) -> dict[str, dict[str, tuple]]:
    """Root box of each obligation: variable -> (lower, upper) as mpmath intervals (pi enclosed outward)."""
    with iv_precision(PRECISION_BITS):
        zero = iv.mpf(0)
        u_hi = 1 / _q(data.radius)
        out: dict[str, dict[str, tuple]] = {"distance": {"b": (zero, _q(data.level))}}
        for j, (lo, hi) in enumerate(_band_ends(data)):
            out[f"bearing@{j}"] = {"b": (lo, hi), "u": (zero, u_hi)}
            if data.spread > 0:
                out[f"other@{j}"] = {"b": (lo, hi), "delta": (zero, _q(data.spread)), "u": (zero, u_hi)}
            out[f"growth@{j}"] = {"b": (zero, hi)}
        return out


def _value(data: NavReachData, name: str, box: Mapping[str, tuple]):
    """Interval of the obligation's left-hand side over ``box`` (the bound it must respect is in ``_bound``)."""
    var = {k: iv.mpf([lo.a, hi.b]) for k, (lo, hi) in box.items()}
    s, d, V = _q(data.effective_speed), _q(data.d), _q(data.leader_speed)
    b = var["b"]
    kind = name.split("@")[0]
    if kind in ("bearing", "other"):
        u = var["u"]
        turn = _sigma(data, b - var["delta"]) if kind == "other" else _sigma(data, b)
        return -turn * (1 + d * u * iv.cos(b)) + u * (s * iv.sin(b) + V)
    return -s * iv.cos(b) - d * _sigma(data, b) * iv.sin(b) + V


def _bound(data: NavReachData, name: str):
    kind, _, j = name.partition("@")
    if kind in ("bearing", "other"):
        return -_q(data.bearing_rates[int(j)])
    if kind == "growth":
        return _q(data.growths[int(j)])
    return -_q(data.distance_rate)


def nav_leaf_violation(data: NavReachData, name: str, box: Mapping[str, tuple]) -> str | None:
    """None when interval evaluation proves the obligation on ``box``; else why not."""
    with iv_precision(PRECISION_BITS):
        value, bound = _value(data, name, box), _bound(data, name)
        if value.b <= bound.a:
            return None
        return (f"{name}: value in [{mpmath.nstr(value.a, 8)}, {mpmath.nstr(value.b, 8)}] "
                f"above {mpmath.nstr(bound.a, 8)}")


def reach_time_bound(data: NavReachData):
    """Intervals of :math:`T_A + \\max(0, R_{max} + G - r)/c_B` (``time`` must exceed its upper end) and :math:`T_A`."""
    with iv_precision(PRECISION_BITS):
        t_a, growth = iv.mpf(0), iv.mpf(0)
        for (lo, hi), c, a in zip(_band_ends(data), data.bearing_rates, data.growths, strict=True):
            dt = (hi - lo) / _q(c)
            t_a += dt
            if a > 0:  # a band where the distance may shrink contributes nothing (at least 0 s in it)
                growth += _q(a) * dt
        rest = _q(data.r_max) + growth - _q(data.radius)
        rest = iv.mpf([max(rest.a, 0), max(rest.b, 0)])
        return t_a + rest / _q(data.distance_rate), t_a


def _check_tree(data: NavReachData, name: str, tree: SplitNode, box: dict) -> str | None:
    stack = [(tree, box)]
    while stack:
        node, b = stack.pop()
        if node.var is None:
            why = nav_leaf_violation(data, name, b)
            if why:
                where = ", ".join(f"{k} in [{mpmath.nstr(lo.a, 10)}, {mpmath.nstr(hi.b, 10)}]"
                                  for k, (lo, hi) in b.items())
                return f"{name}: leaf not proved: {why} (box {where})"
            continue
        if node.var not in b:
            return f"{name}: split on unknown variable {node.var}"
        lo, hi = b[node.var]
        at = _q(node.at)
        if not (lo.b < at.a and at.b < hi.a):
            return f"{name}: split point {node.at} of {node.var} not inside its interval"
        stack.append((node.low, {**b, node.var: (lo, at)}))
        stack.append((node.high, {**b, node.var: (at, hi)}))
    return None


def _opt_rational(data, key) -> Fraction | None:
    return None if data.get(key) is None else parse_rational(data[key], f"claim.{key}")


def _rationals(data, key) -> tuple[Fraction, ...]:
    raw = data.get(key)
    if not isinstance(raw, list) or not raw:
        raise CertificateFormatError(f"claim.{key}: expected a non-empty list of rationals")
    return tuple(parse_rational(x, f"claim.{key}[{i}]") for i, x in enumerate(raw))


@register_claim_kind
class NavReachClaim(ClaimKind):
    """Autonomous navigation reaches distance < ``radius`` of the nearest leader within ``time`` (module docstring)."""

    name = "nav_reach"

    _KEYS = ("speed", "k", "d", "leader_speed", "radius", "spread", "distance_rate", "r_max", "time")
    _LISTS = ("breaks", "bearing_rates", "growths")

    def parse(self, data, system):
        missing = [k for k in self._KEYS + self._LISTS if k not in data]
        if missing:
            raise CertificateFormatError(f"claim: missing key '{missing[0]}'")
        vals = {k: parse_rational(data[k], f"claim.{k}") for k in self._KEYS}
        lists = {k: _rationals(data, k) for k in self._LISTS}
        if len({len(v) for v in lists.values()}) != 1:
            raise ClaimError("claim: breaks, bearing_rates and growths need one entry per band")
        trees_raw = data.get("trees", {})
        if not isinstance(trees_raw, Mapping):
            raise CertificateFormatError("claim.trees: expected an object of split trees")
        trees = tuple((str(n), split_tree_from_json(t)) for n, t in trees_raw.items())
        out = NavReachData(vals["speed"], _opt_rational(data, "v_max"), vals["k"], _opt_rational(data, "w_max"),
                           vals["d"], vals["leader_speed"], vals["radius"], vals["spread"], lists["breaks"],
                           lists["bearing_rates"], lists["growths"], vals["distance_rate"], vals["r_max"],
                           vals["time"], trees)
        if out.radius <= 0 or out.d < 0 or out.leader_speed < 0 or out.spread < 0 or out.r_max < out.radius:
            raise ClaimError("claim: need radius > 0, d >= 0, leader_speed >= 0, spread >= 0, r_max >= radius")
        if out.effective_speed <= 0 or (out.w_max is not None and out.w_max <= 0):
            raise ClaimError("claim: need a positive speed and w_max")
        if any(c <= 0 for c in out.bearing_rates) or out.distance_rate <= 0:
            raise ClaimError("claim: need positive bearing_rates and distance_rate")
        if any(b <= a for a, b in zip(out.breaks[:-1], out.breaks[1:], strict=True)) or out.breaks[0] <= 0:
            raise ClaimError("claim.breaks: need 0 < x_0 < x_1 < ...")
        return out

    def encode(self, data):
        out = {k: format_rational(getattr(data, k)) for k in self._KEYS}
        out.update({k: [format_rational(x) for x in getattr(data, k)] for k in self._LISTS})
        out["v_max"] = None if data.v_max is None else format_rational(data.v_max)
        out["w_max"] = None if data.w_max is None else format_rational(data.w_max)
        out["trees"] = {n: split_tree_to_json(t) for n, t in data.trees}
        return out

    def obligations(self, system, data):
        return ()  # decided in preconditions by interval arithmetic; there are no SOS identities

    def preconditions(self, system, data):
        with iv_precision(PRECISION_BITS):
            top = iv.pi - _q(data.spread) / 2
            # the spread bound is an angle subtended by a segment shorter than every side: below 60 degrees
            if not _q(data.spread).b < (iv.pi / 3).a:
                return ["spread must be below pi/3"]
            if not _q(data.breaks[-1]).b < top.a:
                return ["need every break below pi - spread/2"]
            boxes = nav_obligation_boxes(data)
            unknown = sorted(set(dict(data.trees)) - set(boxes))
            if unknown:
                return [f"split tree for an unknown obligation {unknown[0]}"]
            for name, box in boxes.items():
                why = _check_tree(data, name, data.tree(name), box)
                if why:
                    return [why]
            bound, _ = reach_time_bound(data)
            if not _q(data.time).a > bound.b:
                return [f"time {data.time} does not exceed T_A + (R_max + G - r)/c_B <= {mpmath.nstr(bound.b, 10)}"]
        return []

    def meaning(self, system, data):
        cone = ("any initial heading" if data.spread == 0 else
                f"initial bearings below pi - {format_rational(data.spread / 2)} rad to every leader")
        return (f"AutonNavig (speed {format_rational(data.effective_speed)}, k = {format_rational(data.k)}) from "
                f"distance <= {format_rational(data.r_max)} and {cone} comes within distance < "
                f"{format_rational(data.radius)} of its nearest leader within {format_rational(data.time)} s, for "
                f"every leader motion with speed <= {format_rational(data.leader_speed)}")
@dataclass(frozen=True)
class NavEscapeWitness:
    """A leader input and an initial state from which AutonNavig never closes the distance.

    The follower faces the leader (:math:`\\beta = 0`) and the leader drives straight away from it
    (:math:`\\alpha = 0`, :math:`\\omega_L = 0`) at ``leader_speed``: then :math:`\\dot\\beta = 0` and
    :math:`\\dot\\rho = v_L - s \\ge 0` for ever, exactly.
    """

    speed: Fraction  # the follower's effective speed min(speed, v_max)
    leader_speed: Fraction
    distance: Fraction

    def to_json(self) -> dict[str, object]:
        return {"initial": {"rho": format_rational(self.distance), "beta": "0"},
                "leader": {"v": format_rational(self.leader_speed), "w": "0", "alpha": "0"},
                "follower_speed": format_rational(self.speed),
                "rho_dot": format_rational(self.leader_speed - self.speed)}


def check_nav_escape(w: NavEscapeWitness, k: Fraction, d: Fraction) -> bool:
    """Exact re-check: at beta = 0, alpha = 0 the bearing rate is 0 and the distance rate is >= 0."""
    sigma0 = k * 0  # clip(k * 0) = 0 whatever the limit
    beta_dot = -sigma0 * (1 + d / w.distance) + (w.speed * 0 + w.leader_speed * 0) / w.distance
    rho_dot = -w.speed * 1 - d * sigma0 * 0 + w.leader_speed * 1
    return w.distance > 0 and beta_dot == 0 and rho_dot >= 0
