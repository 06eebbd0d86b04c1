"""Load a formation config: YAML (safe) -> schema (pydantic) -> cross-checks -> frozen Formation.

Every problem is reported as one line, ``FILE: KEY.PATH: reason``; a :class:`ConfigError` carries all
the problems found in a file at once (one line each), so a user fixes a file in one round:

* schema problems (missing, unknown or ill-typed keys) all together; an unknown key is named with the
  nearest known key (``controllers.SB12.k_2: unknown key (did you mean k2?)``);
* then the cross-field checks of every robot, obstacle, controller, mode and rule (a problem of one
  item does not hide another's; checks that need a valid earlier section wait for it);
* robots are named by their id (``robots.R3.d``), not by their position in the list;
* angles are in degrees, or carry a unit (``"2.0944 rad"``, ``"120 deg"``); a bare number that looks
  like radians (2.0944, 1.5708: within 0.0015 of a multiple of pi/12 and not a whole number) is refused.
"""

from __future__ import annotations

import contextlib
import difflib
import math
import re
import types
import typing
from pathlib import Path

import sympy as sp
from pydantic import ValidationError

from . import schema
from .errors import ConfigError
from .expr import ExpressionError, parse_expression, parse_guard
from .formation import (
    Assumptions,
    CircleObstacle,
    Estimation,
    Formation,
    Hold,
    Mode,
    PolygonObstacle,
    Reference,
    Robot,
    Rule,
    Sensors,
    Simulation,
    T,
    find_cycle,
)
from .guards import guard_symbols
from .kinds import KINDS, BuildContext, kind_of
from .yaml_io import parse_yaml_mapping, read_yaml_mapping

__all__ = ["ConfigError", "load_config", "load_config_text", "build_formation", "parse_angle", "clean_loc"]

_MAX_BYTES = 2_000_000


class _Skip(Exception):
    """One item of a section is invalid (recorded); the loader goes on with the next item."""


class _Problems:
    """Collects the cross-field problems of a file; raises them all at a section boundary."""

    def __init__(self, file: str):
        self.file, self.items = file, []

    def fail(self, key: str, reason: str):
        self.items.append((key, reason))
        raise _Skip

    @contextlib.contextmanager
    def item(self):
        try:
            yield
        except _Skip:
            pass

    def raise_if_any(self) -> None:
        if self.items:
            (k, r), *more = self.items
            raise ConfigError(self.file, k, r, more)


def load_config(path: str | Path) -> Formation:
    """Read, validate and build the formation of a YAML config file.

    Parameters
    ----------
    path : str or pathlib.Path
        A YAML config (reference: ``docs/config.md``).

    Returns
    -------
    hybrid.formation.Formation
        The frozen model every verb and the Python API consume (angles in radians).

    Raises
    ------
    ConfigError
        Every problem of the file, one ``FILE: KEY: reason`` line each.
    """
    path = Path(path)
    return _load_data(read_yaml_mapping(path, "config file", _MAX_BYTES), str(path), path)


def load_config_text(text: str, file: str = "<string>", source: Path | None = None) -> Formation:
    """Like :func:`load_config` for YAML text (``file`` names it in error messages)."""
    return _load_data(parse_yaml_mapping(text, file), file, source)


def _load_data(data: dict, file: str, source: Path | None) -> Formation:
    model = schema.config_spec()
    known = list(model.model_fields)
    if not any(k in known for k in data):
        raise ConfigError(file, "", f"not a formcert config: no known top-level key (expected {', '.join(known)})")
    try:
        spec = model.model_validate(data)
    except ValidationError as exc:
        problems = _schema_problems(exc.errors(), data)
        (key, reason), *more = problems
        raise ConfigError(file, key, reason, more) from None
    except RecursionError:
        raise ConfigError(file, "", "nested too deeply") from None
    return build_formation(spec, file, source)


def _schema_problems(errors, data) -> list[tuple[str, str]]:
    """Every pydantic error as ``(key, reason)``: robots by id, unknown keys with the nearest known key, the
    members of a union (``reference.w``: text or number) merged into one line."""
    merged: dict[str, list[str]] = {}
    for err in errors:
        loc = _trim_union(list(err["loc"]))
        key = ".".join(str(p) for p in _named_loc(clean_loc(loc), data))
        reason = _reason(err)
        if err.get("type") == "extra_forbidden":
            known = _known_keys(loc[:-1], data)
            near = difflib.get_close_matches(str(loc[-1]), known, n=1, cutoff=0.6)
            if near:
                reason += f" (did you mean {near[0]}?)"
            elif known:
                reason += f" (known keys: {', '.join(known)})"
        reasons = merged.setdefault(key, [])
        if reason not in reasons:
            reasons.append(reason)
    return [(k, "; or ".join(r)) for k, r in merged.items()]


def _trim_union(loc: list) -> list:
    """Drop the member tags pydantic appends inside a plain union (``reference.w.str``, ``...pose.2.float``)."""
    model: typing.Any = schema.config_spec()
    for n, part in enumerate(loc):
        nxt = _step(model, part)
        if nxt is None:
            if typing.get_origin(model) in (typing.Union, types.UnionType):
                return loc[:n]
            return loc
        model = nxt
    return loc


def _named_loc(loc: list, data) -> list:
    """``robots.1.d`` -> ``robots.R2.d`` when robot 1 has a unique, valid name."""
    if len(loc) >= 2 and loc[0] == "robots" and isinstance(loc[1], int) and isinstance(data.get("robots"), list):
        robots = data["robots"]
        names = [r.get("name") if isinstance(r, dict) else None for r in robots]
        if 0 <= loc[1] < len(robots):
            name = names[loc[1]]
            if isinstance(name, str) and re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name) and names.count(name) == 1:
                loc = ["robots", name, *loc[2:]]
    return loc


def _known_keys(loc: list, data) -> list[str]:
    """The field names the schema allows at ``loc`` (raw pydantic location, union tags included)."""
    model: typing.Any = schema.config_spec()
    node = data
    for part in loc:
        node = node.get(part) if isinstance(node, dict) else (node[part] if isinstance(node, list)
                                                               and isinstance(part, int) and part < len(node) else None)
        model = _step(model, part)
        if model is None:
            return []
    return list(model.model_fields) if isinstance(model, type) and issubclass(model, schema.BaseModel) else []


def _step(model, part):
    """One step down the schema's types along a pydantic location element."""
    if isinstance(model, type) and issubclass(model, schema.BaseModel):
        field = model.model_fields.get(str(part))
        return None if field is None else _unwrap(field.annotation)
    origin, args = typing.get_origin(model), typing.get_args(model)
    if origin is list:
        return _unwrap(args[0])
    if origin is dict:
        return _unwrap(args[1])
    members = [m for m in args if isinstance(m, type) and issubclass(m, schema.BaseModel)]
    for m in members:  # a discriminated union: the location names the member by its tag
        tag = m.model_fields.get("type")
        if tag is not None and part in typing.get_args(tag.annotation):
            return m
    return None


def _unwrap(tp):
    """Strip ``Annotated`` and ``X | None`` down to the type that has fields or items."""
    while True:
        if typing.get_origin(tp) is typing.Annotated:
            tp = typing.get_args(tp)[0]
            continue
        args = typing.get_args(tp)
        if args and type(None) in args:
            rest = [a for a in args if a is not type(None)]
            tp = rest[0] if len(rest) == 1 else typing.Union[tuple(rest)]  # noqa: UP007
            continue
        return tp


_ANGLE_RE = re.compile(schema.ANGLE_TEXT_PATTERN)


def parse_angle(value, key: str, fail, low: float | None = None) -> float:
    """An angle of the config in radians: a number in degrees, or text with a unit (``"2.0944 rad"``).

    A bare number that looks like radians (not a whole number, within 0.0015 of ``k pi / 12`` for
    ``k = 1..24``) is refused through ``fail(key, reason)``: a bearing of 2.0944 degrees is almost
    certainly 2.0944 radians (120 degrees) written without its unit.
    """
    if isinstance(value, str):
        m = _ANGLE_RE.match(value)
        if m is None:
            fail(key, f"not an angle (got {value!r}); write degrees, or a number with 'deg' or 'rad'")
        number = float(value.strip()[: -3])
        rad = number if m.group(4) == "rad" else math.radians(number)
    else:
        x = float(value)
        if abs(x - round(x)) > 1e-9 and abs(x) <= 2 * math.pi + 0.01:
            k = round(abs(x) / (math.pi / 12))
            if 1 <= k <= 24 and abs(abs(x) - k * math.pi / 12) <= 1.5e-3:
                fail(key, f"{x:g} looks like radians ({x:g} rad = {math.degrees(x):.4g} deg), but angles are in "
                          f"degrees; write {math.degrees(x):.4g}, or '{x:g} rad'")
        rad = math.radians(x)
    if low is not None and rad < low:
        fail(key, f"must be >= {math.degrees(low):g} deg (got {value!r})")
    return rad


_OBSTACLE_TAGS = frozenset({"circle", "polygon"})


def clean_loc(loc) -> list:
    """A pydantic error location without the union member's tag pydantic puts into it.

    ``controllers.SB12.SBC.k1`` -> ``controllers.SB12.k1`` (the tags are the registered controller
    kinds' names and the obstacle shapes).
    """
    loc = list(loc)
    tags = {"controllers": KINDS.keys(), "obstacles": _OBSTACLE_TAGS}
    if len(loc) > 2 and loc[0] in tags and loc[2] in tags[loc[0]]:
        del loc[2]
    return loc


def _reason(err) -> str:
    msg = err.get("msg", "invalid value")
    if err.get("type") == "missing":
        return "required key is missing"
    if err.get("type") == "extra_forbidden":
        return "unknown key"
    value = err.get("input")
    if isinstance(value, str | int | float | bool) and len(repr(value)) < 40 and err.get("type") != "missing":
        return f"{msg} (got {value!r})"
    return msg


def build_formation(spec: schema.ConfigSpec, file: str, source: Path | None = None) -> Formation:
    """Cross-field validation and conversion of a parsed spec into the frozen model.

    Raises
    ------
    ConfigError
        Every problem found, one line each (see the module docstring for what is collected together).
    """
    problems = _Problems(file)
    fail = problems.fail

    # robots --------------------------------------------------------------------------------------
    robots = []
    seen: set[str] = set()
    duplicated = {r.name for r in spec.robots if sum(q.name == r.name for q in spec.robots) > 1}
    for i, r in enumerate(spec.robots):
        rkey = f"robots.{i}" if r.name in duplicated else f"robots.{r.name}"
        with problems.item():
            if r.name in seen:
                fail(f"robots.{i}.name", f"duplicate robot name '{r.name}'")
            seen.add(r.name)
            for n in (0, 1):
                if isinstance(r.pose[n], str):
                    fail(f"{rkey}.pose.{n}", f"x and y are numbers in m (got {r.pose[n]!r})")
            th = parse_angle(r.pose[2], f"{rkey}.pose.2", fail)
            box = Robot.initial_set if r.initial_set is None else (
                float(r.initial_set[0]), float(r.initial_set[1]), math.radians(r.initial_set[2]))
            robots.append(Robot(r.name, i + 1, float(r.pose[0]), float(r.pose[1]), th, float(r.d),
                                _opt(r.v_max), _opt(r.w_max), float(r.radius), box))
    names = {r.name for r in spec.robots}
    by_name = {r.name: r for r in robots}

    # reference -----------------------------------------------------------------------------------
    reference = None
    with problems.item():
        reference = _reference(spec.reference, names, fail)

    # obstacles -----------------------------------------------------------------------------------
    obstacles = []
    for oname, o in spec.obstacles.items():
        with problems.item():
            if isinstance(o, schema.CircleObstacle):
                obstacles.append(CircleObstacle(oname, (float(o.center[0]), float(o.center[1])), float(o.radius)))
            else:
                verts = tuple((float(v[0]), float(v[1])) for v in o.vertices)
                if abs(_polygon_area(verts)) < 1e-12:
                    fail(f"obstacles.{oname}.vertices", "polygon has zero area")
                obstacles.append(PolygonObstacle(oname, verts))
    obstacle_names = set(spec.obstacles)

    # sensors -------------------------------------------------------------------------------------
    s = spec.sensors
    sensors = None
    with problems.item():
        if not s.r1 < s.r2:
            fail("sensors.r1", f"r1 must be smaller than r2 (r1 = {s.r1}, r2 = {s.r2})")
        sensors = Sensors(float(s.r1), float(s.r2), float(s.rate), float(s.range_noise),
                          parse_angle(s.bearing_noise, "sensors.bearing_noise", fail, low=0.0), float(s.dropout))

    # assumptions and simulation (independent of the rest) --------------------------------------
    a = spec.assumptions
    assumptions = None
    with problems.item():
        if not a.V_min <= a.V_max:
            fail("assumptions.V_min", f"V_min must not exceed V_max ({a.V_min} > {a.V_max})")
        est = a.estimation
        estimation = None if est is None else Estimation(float(est.range_error), math.radians(est.bearing_error),
                                                         math.radians(est.heading_error), float(est.v_error),
                                                         float(est.w_error))
        assumptions = Assumptions(float(a.V_min), float(a.V_max), float(a.W_max), float(a.c1), float(a.c2),
                                  float(a.eps1), parse_angle(a.eps2, "assumptions.eps2", fail, low=0.0), estimation)
    sim = spec.simulation
    holds = []
    for n, h in enumerate(sim.disturbances):
        with problems.item():
            if h.robot not in names:
                fail(f"simulation.disturbances.{n}.robot", f"unknown robot '{h.robot}'")
            holds.append(Hold(h.robot, float(h.start), float(h.duration)))
    simulation = Simulation(float(sim.duration), int(sim.substeps), tuple(holds))
    if reference is None or sensors is None or len(robots) != len(spec.robots):
        problems.raise_if_any()  # the controllers need valid robots, reference and sensors

    # controllers ---------------------------------------------------------------------------------
    controllers = []
    def angle(value, key):
        return parse_angle(value, key, fail)

    for cname, c in spec.controllers.items():
        key = f"controllers.{cname}"
        with problems.item():
            if c.robot not in names:
                fail(f"{key}.robot", f"unknown robot '{c.robot}'")
            if c.robot == reference.robot:
                fail(f"{key}.robot", f"'{c.robot}' is the reference robot; it follows the reference inputs")
            ctx = BuildContext(key, by_name[c.robot].d, sensors.r2, frozenset(names), frozenset(obstacle_names),
                               fail, angle)
            controllers.append(KINDS[c.type].build(cname, c, ctx))

    # the palette graph (every controller's leader -> follower edge) must be a DAG
    palette_edges = [(ld, c.robot) for c in controllers for ld in c.leaders]
    cycle = find_cycle([r.name for r in robots], palette_edges)
    with problems.item():
        if cycle:
            fail("controllers", "formation graph has a cycle: " + " -> ".join(cycle))
    # modes and rules are checked against the spec's controllers, so an invalid one causes no second error
    spec_ctrl = spec.controllers

    # modes ---------------------------------------------------------------------------------------
    followers = [r.name for r in robots if r.name != reference.robot]
    modes = []
    for mname, assignment in spec.modes.items():
        with problems.item():
            for robot, cname in assignment.items():
                with problems.item():
                    if robot not in names:
                        fail(f"modes.{mname}.{robot}", f"unknown robot '{robot}'")
                    if cname not in spec_ctrl:
                        near = difflib.get_close_matches(cname, list(spec_ctrl), n=1)
                        fail(f"modes.{mname}.{robot}", f"unknown controller '{cname}'"
                                                        + (f" (did you mean {near[0]}?)" if near else ""))
                    if spec_ctrl[cname].robot != robot:
                        fail(f"modes.{mname}.{robot}",
                             f"controller '{cname}' belongs to robot '{spec_ctrl[cname].robot}', not '{robot}'")
            missing = [f for f in followers if f not in assignment]
            if missing:
                fail(f"modes.{mname}", f"no controller assigned to robot '{missing[0]}'")
            modes.append(Mode(mname, tuple((f, assignment[f]) for f in followers)))
    mode_names = set(spec.modes)
    with problems.item():
        if spec.desired_mode not in mode_names:
            fail("desired_mode", f"unknown mode '{spec.desired_mode}'")
    with problems.item():
        if spec.initial_mode is not None and spec.initial_mode not in mode_names:
            fail("initial_mode", f"unknown mode '{spec.initial_mode}'")

    # switching rules -----------------------------------------------------------------------------
    constants = tuple((k, float(v)) for k, v in spec.constants.items())
    for k, _ in constants:
        with problems.item():
            if k in {"r1", "r2"}:
                fail(f"constants.{k}", "r1 and r2 are the sensor radii; set them under 'sensors'")
    symbols = guard_symbols(robots, ["r1", "r2", *(k for k, _ in constants)])
    rules = []
    for robot, rule_specs in spec.switching.items():
        with problems.item():
            if robot not in names:
                fail(f"switching.{robot}", f"unknown robot '{robot}'")
            for n, rs in enumerate(rule_specs):
                key = f"switching.{robot}.{n}"
                with problems.item():
                    if rs.use not in spec_ctrl:
                        fail(f"{key}.use", f"unknown controller '{rs.use}'")
                    if spec_ctrl[rs.use].robot != robot:
                        fail(f"{key}.use", f"controller '{rs.use}' belongs to robot '{spec_ctrl[rs.use].robot}'")
                    try:
                        guard = parse_guard(rs.when, symbols)
                    except ExpressionError as exc:
                        fail(f"{key}.when", str(exc))
                    rules.append(Rule(robot, rs.when, guard, rs.use))
    problems.raise_if_any()  # the triangle check needs the whole model

    formation = Formation(
        name=spec.name, description=spec.description, seed=spec.seed, robots=tuple(robots),
        reference=reference, controllers=tuple(controllers), obstacles=tuple(obstacles), sensors=sensors,
        constants=constants, modes=tuple(modes), rules=tuple(rules), desired_mode=spec.desired_mode,
        initial_mode=spec.initial_mode, assumptions=assumptions, simulation=simulation, source=source,
        clearance=float(spec.clearance),
    )
    with problems.item():
        _check_goals(formation, fail)
    problems.raise_if_any()
    return formation


def _opt(v):
    return None if v is None else float(v)


def _reference(spec: schema.ReferenceSpec, names, fail) -> Reference:
    if spec.robot not in names:
        fail("reference.robot", f"unknown robot '{spec.robot}'")
    given = [k for k in ("v", "circle", "piecewise") if getattr(spec, k) is not None]
    if spec.w is not None and "v" not in given:
        fail("reference.w", "'w' needs 'v' beside it")
    if len(given) != 1:
        fail("reference", "give exactly one of 'v' and 'w' (expressions in t), 'circle' or 'piecewise'")
    if spec.v is not None:
        exprs = []
        for key in ("v", "w"):
            raw = getattr(spec, key)
            if raw is None:
                exprs.append(sp.Integer(0))
                continue
            try:
                exprs.append(parse_expression(raw, {"t": T}))
            except ExpressionError as exc:
                fail(f"reference.{key}", str(exc))
        return Reference(spec.robot, exprs[0], exprs[1], "expression")
    if spec.circle is not None:
        c = spec.circle
        v = sp.nsimplify(c.speed, rational=True)
        w = v / sp.nsimplify(c.radius, rational=True) * (1 if c.direction == "ccw" else -1)
        return Reference(spec.robot, v, w, "circle")
    segments = spec.piecewise
    pieces_v, pieces_w = [], []
    last = 0.0
    for n, seg in enumerate(segments):
        final = n == len(segments) - 1
        if seg.until is None and not final:
            fail(f"reference.piecewise.{n}.until", "only the last segment may omit 'until'")
        if seg.until is not None and seg.until <= last:
            fail(f"reference.piecewise.{n}.until", "segment ends must increase")
        cond = sp.true if final else sp.StrictLessThan(T, sp.nsimplify(seg.until, rational=True))
        pieces_v.append((sp.nsimplify(seg.v, rational=True), cond))
        pieces_w.append((sp.nsimplify(seg.w, rational=True), cond))
        last = seg.until or last
    return Reference(spec.robot, sp.Piecewise(*pieces_v), sp.Piecewise(*pieces_w), "piecewise")


def _polygon_area(verts) -> float:
    return 0.5 * sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(verts, verts[1:] + verts[:1], strict=True))


def _check_goals(f: Formation, fail) -> None:
    """Every controller of every mode needs a goal its leaders' desired places admit (SSC: a strict triangle
    between its leaders and its desired separations; :meth:`hybrid.kinds.ControllerKind.goal_problem`)."""
    for mode in f.modes:
        shape = f.desired_shape(mode.name)
        for _, cname in mode.assignment:
            ctrl = f.controller(cname)
            problem = kind_of(ctrl).goal_problem(ctrl, shape)
            if problem is not None:
                key, reason = problem
                fail(f"controllers.{cname}.{key}", f"{reason} in mode '{mode.name}'")
