"""The composition certificate ``formcert-composition-certificate/1``: a composition checked from files alone.

``DIR/composition.json`` lists every step of a ``verify check-composition`` report (controller domains,
goals, input limits, envelopes, prepares relations, reach steps, and whatever other certificate the report
wrote) by file name and SHA-256 of the file's bytes, with the sets the step starts from and ends in.
:func:`check_composition_file` re-checks it with nothing but :mod:`proofs`:

1. every file exists inside the directory, its hash matches, and :func:`proofs.checker.check_certificate`
   accepts it (``step <id>: ...`` names the first failure);
2. the *glue*: the sets a step names are the sets its certificate proves, and one step's end set is the next
   one's start set (see :func:`glue_failures`): a goal certificate's set is the goal box its claim states;
   the box a ``prepares`` claim quantifies over must contain the goal set of every controller it places
   (its controller-bound claim gives ``l^d``, ``psi^d`` and the output half-widths, its ``level`` the angle),
   and the claim's constraints must be the target's certified domain (half-widths and orientation level);
   a controller's goal outputs lie in its domain, its goal claim starts from the domain's angle, its limit
   claims are stated on its domain and name the robot's limits, its envelope claims on its goal. A controller
   certified on branches (SDoC: one geometry box with :math:`\\beta` near 0, one near :math:`\\pi`) has one set
   per branch, ``domain(C/beta0)``, ``goal(C/beta0)``; each goal is glued to the domain of its branch, and a
   branch set is not the source or target of a prepares claim. An SDoC goal's distance box ``delta_C`` must
   contain its controller's ``delta0 +- E_delta`` and a prepares claim into an SDoC domain keeps the distance
   (constraint ``distance``) inside ``E_delta``.

The bearing arcs an SSC claim declares are re-derived: when one of its leaders follows the other by an SBC
whose goal is a step, the declared arcs must contain the bearings and the relative heading that goal and the
SSC's ``l^d +- E_l`` allow (:mod:`proofs.ssc_geometry`, interval arithmetic with bisection); otherwise (no such
goal, or more than one) they are not. What the glue does *not* re-derive: the geometry inside a ``prepares``
constraint (the expression of a separation in the goal variables) is the writer's, checked only by the interval
proof of that claim; the arcs of an SDoC claim (they depend on the formation's desired shape). An SSC goal's
separation boxes are checked against its controller's ``l^d +- E_l`` like an SBC goal's ``l_C``, ``psi_C``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from proofs import interval_arith
from proofs.certificate import Certificate, certificate_from_json
from proofs.checker import check_certificate
from proofs.exceptions import CertificateFormatError
from proofs.jsonio import MAX_FILE_BYTES, loads_json, require_keys
from proofs.polynomial import format_rational

__all__ = ["COMPOSITION_FORMAT", "Step", "CompositionCheck", "read_composition", "check_composition_file",
           "glue_failures", "sha256_file", "step_kind", "MAX_STEPS"]

COMPOSITION_FORMAT = "formcert-composition-certificate/1"
MAX_STEPS = 10000
_STEP_KEYS = ("kind", "id", "file", "sha256", "from", "to", "controller")


@dataclass(frozen=True)
class Step:
    """One step: a certificate ``file`` (relative to the composition's directory) with its hash and sets."""

    kind: str
    id: str
    file: str
    sha256: str
    start: str | None = None  # the set the step starts from, e.g. "goal(SB13)"
    end: str | None = None  # the set it ends in, e.g. "domain(S13S23)"
    controller: str | None = None

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "id": self.id, "file": self.file, "sha256": self.sha256, "from": self.start,
                "to": self.end, "controller": self.controller}


@dataclass(frozen=True)
class CompositionCheck:
    valid: bool
    failing_step: str | None
    reason: str
    steps: int
    elapsed_seconds: float


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def step_kind(certificate_id: str) -> tuple[str, str | None]:
    """``(kind, controller)`` of a report's certificate id (``SB12/domain``, ``prepares/R3/A>B``, ...)."""
    head, _, name = certificate_id.partition("/")
    if head == "prepares":
        return "prepares", None
    for kind in ("domain", "goal", "reach"):
        if name == kind:
            return kind, head
    for prefix in ("limit", "envelope"):
        if name.startswith(prefix + "_"):
            return prefix, head
    return "certificate", head or None


def read_composition(text: str, where: str) -> tuple[Step, ...]:
    data = loads_json(text, where)
    require_keys(data, ("format", "config", "steps", "comment"), where)
    if data.get("format") != COMPOSITION_FORMAT:
        raise CertificateFormatError(f"{where}: format: expected {COMPOSITION_FORMAT!r}")
    raw = data.get("steps")
    if not isinstance(raw, list) or not raw or len(raw) > MAX_STEPS:
        raise CertificateFormatError(f"{where}: steps: expected a non-empty list (at most {MAX_STEPS})")
    steps = []
    for i, s in enumerate(raw):
        w = f"{where}: steps[{i}]"
        require_keys(s, _STEP_KEYS, w)
        for key in ("kind", "id", "file", "sha256"):
            if not isinstance(s.get(key), str) or not s[key]:
                raise CertificateFormatError(f"{w}.{key}: expected a non-empty string")
        for key in ("from", "to", "controller"):
            if s.get(key) is not None and not isinstance(s[key], str):
                raise CertificateFormatError(f"{w}.{key}: expected a string or null")
        steps.append(Step(s["kind"], s["id"], s["file"], s["sha256"].lower(), s.get("from"), s.get("to"),
                          s.get("controller")))
    ids = [s.id for s in steps]
    if len(set(ids)) != len(ids):
        raise CertificateFormatError(f"{where}: steps: repeated id")
    return tuple(steps)


# ---------------------------------------------------------------------------------------------- glue
@dataclass(frozen=True)
class _Set:
    """A controller's certified set as its certificate states it."""

    controller: str
    cert: Certificate
    e_l: Fraction  # output half-width
    rho: Fraction  # 1 - cos e <= rho
    spec: Any  # proofs.controllers.SbcSpec or None

    @property
    def box(self) -> dict:
        s = self.cert.claim.system
        return dict(zip(s.parameters, s.parameter_box, strict=True))


def _cos_at_most(h: Fraction, bound: Fraction) -> bool:
    """``cos h <= bound``, proved with outward-rounded interval arithmetic (ends compared exactly)."""
    return interval_arith.cos(interval_arith.from_rational(h))[1] <= bound


def _cos_at_least(h: Fraction, bound: Fraction) -> bool:
    return interval_arith.cos(interval_arith.from_rational(h))[0] >= bound


def _output_half_width(cert: Certificate) -> Fraction | None:
    s = cert.claim.system
    box = dict(zip(s.parameters, s.parameter_box, strict=True))
    names = [n for n in ("e_l", "e_li", "e_lj") if n in box]
    if not names or any(box[n][0] != -box[n][1] for n in names):
        return None
    return min(box[n][1] for n in names)


def _controller_set(step: Step, cert: Certificate) -> tuple[_Set | None, str]:
    data = cert.claim.data
    if cert.claim.kind != "angle_band":
        return None, f"a {step.kind} step must be an angle_band claim, not {cert.claim.kind}"
    e_l = _output_half_width(cert)
    if e_l is None:
        return None, "its claim has no symmetric output box (e_l)"
    spec = getattr(data, "controller", None)
    if spec is not None and spec.name != step.controller:
        return None, f"its claim is about controller {spec.name}, the step says {step.controller}"
    rho = data.level if step.kind == "goal" else data.outer_level
    return _Set(step.controller, cert, e_l, rho, spec), ""


def _same_controller(a, b) -> bool:
    return a.identity() == b.identity()


def _prepares_failures(step: Step, cert: Certificate, goals: Mapping[str, _Set], domains: Mapping[str, _Set]):
    if cert.claim.kind != "interval_inclusion":
        return [f"a prepares step must be an interval_inclusion claim, not {cert.claim.kind}"]
    data = cert.claim.data
    source = (step.start or "").removeprefix("goal(").removesuffix(")")
    target = (step.end or "").removeprefix("domain(").removesuffix(")")
    if step.start != f"goal({source})" or step.end != f"domain({target})":
        return ["a prepares step goes from goal(A) to domain(B)"]
    box = dict(zip(data.variables, data.box, strict=True))
    groups: dict[str, dict[str, tuple[Fraction, Fraction]]] = {}
    for name, interval in box.items():
        prefix, _, ctrl = name.partition("_")
        if prefix not in ("e", "l", "psi", "l1", "l2", "delta") or not ctrl:
            return [f"variable {name} is not a goal variable e_/l_/psi_/l1_/l2_/delta_<controller>"]
        groups.setdefault(ctrl, {})[prefix] = interval
    if source not in groups:
        return [f"the claim does not place the source {source}"]
    failures = []
    for ctrl, vars_ in groups.items():
        g = goals.get(ctrl)
        if g is None:
            failures.append(f"no goal step for {ctrl}, whose goal the claim assumes")
            continue
        lo, hi = vars_.get("e", (Fraction(0), Fraction(0)))
        h = min(-lo, hi)
        if "e" not in vars_ or h < 0 or not _cos_at_most(h, 1 - g.rho):
            failures.append(f"the box of e_{ctrl} does not contain goal({ctrl})'s angle 1 - cos e <= {g.rho}")
        if g.spec is None:  # a goal claim without a controller: only the widths of its separations are checked
            for prefix in ("l1", "l2"):
                got = vars_.get(prefix)
                if got is None or got[1] - got[0] < 2 * g.e_l:
                    failures.append(f"the box of {prefix}_{ctrl} is narrower than goal({ctrl})'s |e_l| <= {g.e_l}")
            continue
        for prefix, (a, b) in g.spec.goal_boxes().items():
            got = vars_.get(prefix)
            if got is None or not (got[0] <= a and b <= got[1]):
                failures.append(f"the box of {prefix}_{ctrl} does not contain goal({ctrl}): "
                                f"[{format_rational(a)}, {format_rational(b)}]")
    d = domains.get(target)
    if d is None:
        return failures + [f"no domain step for the target {target}"]
    cons = {c.name: c for c in data.constraints}
    needed = d.spec.domain_constraints if d.spec is not None else ("separation_0", "separation_1", "orientation")
    for name in needed:
        c = cons.get(name)
        if c is None:
            failures.append(f"the claim has no constraint {name} of domain({target})")
        elif name.startswith("separation") and not (c.lower is not None and c.upper is not None and
                                                    -d.e_l <= c.lower and c.upper <= d.e_l):
            failures.append(f"{name}: bounds outside domain({target})'s |e_l| <= {d.e_l}")
        elif name == "orientation" and not (c.upper is not None and c.upper <= d.rho):
            failures.append(f"orientation: 1 - cos e <= {c.upper} is not inside domain({target})'s {d.rho}")
        elif name == "distance" and not (c.lower is not None and c.upper is not None and
                                         -d.spec.e_delta <= c.lower and c.upper <= d.spec.e_delta):
            failures.append(f"distance: bounds outside domain({target})'s |e_delta| <= {d.spec.e_delta}")
        elif name == "bearing" and not (c.lower is not None and _cos_at_least(d.spec.e_psi, c.lower)):
            failures.append(f"bearing: cos(psi - psi^d) >= {c.lower} is not inside domain({target})'s "
                            f"|e_psi| <= {d.spec.e_psi}")
    return failures


def _set_name(text: str | None, kind: str, controller: str | None) -> str | None:
    """``C`` or ``C/branch`` of ``kind(C)`` / ``kind(C/branch)`` naming a set of ``controller`` (None: it does not)."""
    if controller is None or text is None or not (text.startswith(f"{kind}(") and text.endswith(")")):
        return None
    inner = text[len(kind) + 1:-1]
    if inner == controller:
        return inner
    branch = inner.removeprefix(controller + "/")
    ok = inner.startswith(controller + "/") and branch and not any(ch in branch for ch in "/()")
    return inner if ok else None


def glue_failures(steps: tuple[Step, ...], certs: Mapping[str, Certificate]) -> list[tuple[str, str]]:
    """``(step id, reason)`` for every glue condition that fails (see the module docstring)."""
    out: list[tuple[str, str]] = []
    goals: dict[str, _Set] = {}
    domains: dict[str, _Set] = {}
    set_ids: dict[tuple[str, str], str] = {}
    for step in steps:
        if step.kind in ("domain", "goal"):
            name = _set_name(step.end, step.kind, step.controller)
            if name is None or step.start != f"domain({name})":
                out.append((step.id, f"a {step.kind} step goes from domain({step.controller}[/branch]) to "
                                     f"{step.kind}({step.controller}[/branch])"))
                continue
            made, why = _controller_set(step, certs[step.id])
            if made is None:
                out.append((step.id, why))
                continue
            table = goals if step.kind == "goal" else domains
            if name in table:
                out.append((step.id, f"a second {step.kind} step for {name}"))
            table[name] = made
            set_ids.setdefault((step.kind, name), step.id)
    leader_goals = tuple((g.spec, g.rho) for g in goals.values() if g.spec is not None)
    for (kind, name), sid in set_ids.items():
        made = (goals if kind == "goal" else domains)[name]
        if made.spec is not None:  # the arcs an SSC declares, against its leaders' goals
            out += [(sid, why) for why in made.spec.geometry_failures(leader_goals)]
    for name, g in goals.items():
        d = domains.get(name)
        gid = set_ids[("goal", name)]
        if d is None:
            out.append((gid, f"goal({name}) without a domain step"))
            continue
        if g.e_l > d.e_l or g.cert.claim.data.outer_level < d.rho:
            out.append((gid, f"goal({name}) does not start from domain({name}) (outputs or angle)"))
        if (g.spec is None) != (d.spec is None) or (g.spec is not None and (
                not _same_controller(g.spec, d.spec) or not g.spec.outputs_within(d.spec))):
            out.append((gid, f"the goal and domain certificates of {name} name different controllers"))
    for step in steps:
        cert = certs[step.id]
        if step.kind == "prepares":
            out += [(step.id, why) for why in _prepares_failures(step, cert, goals, domains)]
        elif step.kind in ("limit", "envelope"):
            where = "domain" if step.kind == "limit" else "goal"
            name = _set_name(step.start, where, step.controller)
            home = (domains if step.kind == "limit" else goals).get(name) if name == _set_name(
                step.end, where, step.controller) else None
            s = cert.claim.system
            if home is None:
                out.append((step.id, f"no {where} step for {step.start} (a {step.kind} step of {step.controller} "
                                     f"goes from and to its {where})"))
            elif cert.claim.kind != "angle_bound" or cert.claim.data.level != home.rho or \
                    dict(zip(s.parameters, s.parameter_box, strict=True)) != home.box:
                out.append((step.id, f"not stated on {where}({name}) (its level or box differ)"))
            elif step.kind == "limit":
                data = cert.claim.data
                if data.controller is not None and data.quantity is not None:
                    limit = data.controller.v_max if "v" in data.quantity else data.controller.w_max
                    if limit is None or data.upper != limit:
                        out.append((step.id, f"the bound {data.upper} is not the robot's limit {limit}"))
    return out


def check_composition_file(path: str | Path) -> CompositionCheck:
    """Re-check every step of ``path`` (a ``formcert-composition-certificate/1`` file) and the glue between them."""
    import time

    start = time.perf_counter()
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise CertificateFormatError(f"{path}: cannot read: {exc}") from None
    if size > MAX_FILE_BYTES:
        raise CertificateFormatError(f"{path}: {size} bytes, above the limit of {MAX_FILE_BYTES} bytes")
    steps = read_composition(path.read_text(encoding="utf-8"), str(path))
    root = path.parent.resolve()

    def fail(step: str, reason: str) -> CompositionCheck:
        return CompositionCheck(False, step, reason, len(steps), time.perf_counter() - start)

    certs: dict[str, Certificate] = {}
    seen_files: set[Path] = set()
    for step in steps:
        file = (root / step.file).resolve()
        if root not in file.parents or file in seen_files:
            return fail(step.id, f"file {step.file} is outside the directory or used twice")
        seen_files.add(file)
        if not file.is_file():
            return fail(step.id, f"file {step.file} is missing")
        if file.stat().st_size > MAX_FILE_BYTES:
            return fail(step.id, f"file {step.file} is above the size limit")
        raw = file.read_bytes()
        if hashlib.sha256(raw).hexdigest() != step.sha256:
            return fail(step.id, f"file {step.file} does not have the listed sha256 (edited or swapped)")
        try:
            cert = certificate_from_json(loads_json(raw.decode("utf-8"), step.file))
        except (CertificateFormatError, UnicodeDecodeError) as exc:
            return fail(step.id, f"file {step.file} is not a certificate: {exc}")
        result = check_certificate(cert)
        if not result.valid:
            return fail(step.id, f"certificate {step.file} is invalid: {result.failing_identity}: {result.reason}")
        certs[step.id] = cert
    glue = glue_failures(steps, certs)
    if glue:
        return fail(*glue[0])
    return CompositionCheck(True, None, "", len(steps), time.perf_counter() - start)
