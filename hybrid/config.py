"""Load a formation config: YAML (safe) -> schema (pydantic) -> cross-checks -> frozen Formation.

Every problem is a :class:`ConfigError` whose message is one line, ``FILE: KEY.PATH: reason``.
"""

from __future__ import annotations

import math
from pathlib import Path

import sympy as sp
import yaml
from pydantic import ValidationError

from . import schema
from .errors import InputError
from .expr import ExpressionError, parse_expression, parse_guard
from .formation import (
    SBC,
    SSC,
    Assumptions,
    AutonNavig,
    CircleObstacle,
    Formation,
    Hold,
    Mode,
    PolygonObstacle,
    Reference,
    Robot,
    Rule,
    SDoC,
    Sensors,
    Simulation,
    T,
    find_cycle,
    ssc_point,
)
from .guards import guard_symbols

__all__ = ["ConfigError", "load_config", "load_config_text", "build_formation"]

_MAX_BYTES = 2_000_000


class ConfigError(InputError):
    """A config file is unreadable or invalid; ``str()`` is ``FILE: KEY: reason`` on one line."""

    def __init__(self, file: str, key: str, reason: str):
        self.file, self.key, self.reason = file, key, " ".join(str(reason).split())
        super().__init__(f"{file}: {key or '<root>'}: {self.reason}")


def load_config(path: str | Path) -> Formation:
    """Read, validate and build the formation of a YAML config file."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(str(path), "", "file not found") from None
    except IsADirectoryError:
        raise ConfigError(str(path), "", "is a directory, not a config file") from None
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot read: {exc.strerror}") from None
    if len(raw) > _MAX_BYTES:
        raise ConfigError(str(path), "", f"file larger than {_MAX_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(str(path), "", "not UTF-8 text") from None
    return load_config_text(text, str(path), source=path)


def load_config_text(text: str, file: str = "<string>", source: Path | None = None) -> Formation:
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise ConfigError(file, "", f"not valid YAML{where}: {problem}") from None
    except RecursionError:
        raise ConfigError(file, "", "not valid YAML: nested too deeply") from None
    if data is None:
        raise ConfigError(file, "", "empty file")
    if not isinstance(data, dict):
        raise ConfigError(file, "", f"expected a mapping at the top level, got {type(data).__name__}")
    try:
        spec = schema.ConfigSpec.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(p) for p in _clean_loc(err["loc"]))
        raise ConfigError(file, key, _reason(err)) from None
    except RecursionError:
        raise ConfigError(file, "", "nested too deeply") from None
    return build_formation(spec, file, source)


_UNION_TAGS = {"controllers": {"SBC", "SSC", "SDoC", "AutonNavig"}, "obstacles": {"circle", "polygon"}}


def _clean_loc(loc) -> list:
    """pydantic puts the discriminator value into the location (``controllers.SB12.SBC.k1``): drop it."""
    loc = list(loc)
    if len(loc) > 2 and loc[0] in _UNION_TAGS and loc[2] in _UNION_TAGS[loc[0]]:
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
    """Cross-field validation and conversion of a parsed spec into the frozen model."""

    def fail(key: str, reason: str):
        raise ConfigError(file, key, reason)

    # robots --------------------------------------------------------------------------------------
    robots = []
    seen: set[str] = set()
    for i, r in enumerate(spec.robots):
        if r.name in seen:
            fail(f"robots.{i}.name", f"duplicate robot name '{r.name}'")
        seen.add(r.name)
        x, y, th = (float(v) for v in r.pose)
        robots.append(Robot(r.name, i + 1, x, y, math.radians(th), float(r.d),
                            _opt(r.v_max), _opt(r.w_max)))
    names = {r.name for r in robots}
    by_name = {r.name: r for r in robots}

    # reference -----------------------------------------------------------------------------------
    reference = _reference(spec.reference, names, fail)

    # obstacles -----------------------------------------------------------------------------------
    obstacles = []
    for oname, o in spec.obstacles.items():
        if isinstance(o, schema.CircleObstacle):
            obstacles.append(CircleObstacle(oname, (float(o.center[0]), float(o.center[1])), float(o.radius)))
        else:
            verts = tuple((float(v[0]), float(v[1])) for v in o.vertices)
            if abs(_polygon_area(verts)) < 1e-12:
                fail(f"obstacles.{oname}.vertices", "polygon has zero area")
            obstacles.append(PolygonObstacle(oname, verts))
    obstacle_names = {o.name for o in obstacles}

    # sensors -------------------------------------------------------------------------------------
    s = spec.sensors
    if not s.r1 < s.r2:
        fail("sensors.r1", f"r1 must be smaller than r2 (r1 = {s.r1}, r2 = {s.r2})")
    sensors = Sensors(float(s.r1), float(s.r2), float(s.rate), float(s.range_noise),
                      math.radians(s.bearing_noise), float(s.dropout))

    # controllers ---------------------------------------------------------------------------------
    controllers = []
    for cname, c in spec.controllers.items():
        key = f"controllers.{cname}"
        if c.robot not in names:
            fail(f"{key}.robot", f"unknown robot '{c.robot}'")
        if c.robot == reference.robot:
            fail(f"{key}.robot", f"'{c.robot}' is the reference robot; it follows the reference inputs")
        d = by_name[c.robot].d
        if isinstance(c, schema.SBCSpec):
            _check_leader(c.leader, c.robot, names, f"{key}.leader", fail)
            _check_separation(c.l_d, d, sensors, f"{key}.l_d", fail)
            controllers.append(SBC(cname, c.robot, c.leader, float(c.l_d), math.radians(c.psi_d),
                                   float(c.k1), float(c.k2)))
        elif isinstance(c, schema.SSCSpec):
            if c.leaders[0] == c.leaders[1]:
                fail(f"{key}.leaders", "the two leaders must be different robots")
            for n, ld in enumerate(c.leaders):
                _check_leader(ld, c.robot, names, f"{key}.leaders.{n}", fail)
            for n, ld in enumerate(c.l_d):
                _check_separation(ld, d, sensors, f"{key}.l_d.{n}", fail)
            controllers.append(SSC(cname, c.robot, (c.leaders[0], c.leaders[1]),
                                   (float(c.l_d[0]), float(c.l_d[1])), float(c.k1), c.side))
        elif isinstance(c, schema.SDoCSpec):
            _check_leader(c.leader, c.robot, names, f"{key}.leader", fail)
            if c.obstacle not in obstacle_names:
                fail(f"{key}.obstacle", f"unknown obstacle '{c.obstacle}'")
            _check_separation(c.l_d, d, sensors, f"{key}.l_d", fail)
            controllers.append(SDoC(cname, c.robot, c.leader, c.obstacle, float(c.l_d), float(c.delta0),
                                    float(c.k0), float(c.k1)))
        else:
            controllers.append(AutonNavig(cname, c.robot, float(c.speed), float(c.k)))
    ctrl_by_name = {c.name: c for c in controllers}

    # the palette graph (every controller's leader -> follower edge) must be a DAG
    palette_edges = [(ld, c.robot) for c in controllers for ld in c.leaders]
    cycle = find_cycle([r.name for r in robots], palette_edges)
    if cycle:
        fail("controllers", "formation graph has a cycle: " + " -> ".join(cycle))

    # modes ---------------------------------------------------------------------------------------
    followers = [r.name for r in robots if r.name != reference.robot]
    modes = []
    for mname, assignment in spec.modes.items():
        for robot, cname in assignment.items():
            if robot not in names:
                fail(f"modes.{mname}.{robot}", f"unknown robot '{robot}'")
            if cname not in ctrl_by_name:
                fail(f"modes.{mname}.{robot}", f"unknown controller '{cname}'")
            if ctrl_by_name[cname].robot != robot:
                fail(f"modes.{mname}.{robot}",
                     f"controller '{cname}' belongs to robot '{ctrl_by_name[cname].robot}', not '{robot}'")
        missing = [f for f in followers if f not in assignment]
        if missing:
            fail(f"modes.{mname}", f"no controller assigned to robot '{missing[0]}'")
        modes.append(Mode(mname, tuple((f, assignment[f]) for f in followers)))
    mode_names = {m.name for m in modes}
    if spec.desired_mode not in mode_names:
        fail("desired_mode", f"unknown mode '{spec.desired_mode}'")
    if spec.initial_mode is not None and spec.initial_mode not in mode_names:
        fail("initial_mode", f"unknown mode '{spec.initial_mode}'")

    # switching rules -----------------------------------------------------------------------------
    constants = tuple((k, float(v)) for k, v in spec.constants.items())
    for k, _ in constants:
        if k in {"r1", "r2"}:
            fail(f"constants.{k}", "r1 and r2 are the sensor radii; set them under 'sensors'")
    symbols = guard_symbols(robots, ["r1", "r2", *(k for k, _ in constants)])
    for k, _ in constants:
        if k in symbols and k not in {c for c, _ in constants}:
            fail(f"constants.{k}", "name clashes with a guard measurement")
    rules = []
    for robot, rule_specs in spec.switching.items():
        if robot not in names:
            fail(f"switching.{robot}", f"unknown robot '{robot}'")
        for n, rs in enumerate(rule_specs):
            key = f"switching.{robot}.{n}"
            if rs.use not in ctrl_by_name:
                fail(f"{key}.use", f"unknown controller '{rs.use}'")
            if ctrl_by_name[rs.use].robot != robot:
                fail(f"{key}.use", f"controller '{rs.use}' belongs to robot '{ctrl_by_name[rs.use].robot}'")
            try:
                guard = parse_guard(rs.when, symbols)
            except ExpressionError as exc:
                fail(f"{key}.when", str(exc))
            rules.append(Rule(robot, rs.when, guard, rs.use))

    a = spec.assumptions
    if not a.V_min <= a.V_max:
        fail("assumptions.V_min", f"V_min must not exceed V_max ({a.V_min} > {a.V_max})")
    assumptions = Assumptions(float(a.V_min), float(a.V_max), float(a.W_max), float(a.c1), float(a.c2),
                              float(a.eps1), math.radians(a.eps2))

    sim = spec.simulation
    holds = []
    for n, h in enumerate(sim.disturbances):
        if h.robot not in names:
            fail(f"simulation.disturbances.{n}.robot", f"unknown robot '{h.robot}'")
        holds.append(Hold(h.robot, float(h.start), float(h.duration)))
    simulation = Simulation(float(sim.duration), int(sim.substeps), tuple(holds))

    formation = Formation(
        name=spec.name, description=spec.description, seed=spec.seed, robots=tuple(robots),
        reference=reference, controllers=tuple(controllers), obstacles=tuple(obstacles), sensors=sensors,
        constants=constants, modes=tuple(modes), rules=tuple(rules), desired_mode=spec.desired_mode,
        initial_mode=spec.initial_mode, assumptions=assumptions, simulation=simulation, source=source,
    )
    _check_triangles(formation, fail)
    return formation


def _opt(v):
    return None if v is None else float(v)


def _check_leader(leader, robot, names, key, fail):
    if leader not in names:
        fail(key, f"unknown leader '{leader}'")
    if leader == robot:
        fail(key, f"robot '{robot}' cannot follow itself")


def _check_separation(l_d, d, sensors, key, fail):
    if not l_d > d:
        fail(key, f"desired separation {l_d} must exceed the offset d = {d}")
    if not l_d < sensors.r2:
        fail(key, f"desired separation {l_d} is outside the sensing range r2 = {sensors.r2}")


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


def _check_triangles(f: Formation, fail) -> None:
    """Every SSC of every mode needs a strict triangle between its leaders and its desired separations."""
    for mode in f.modes:
        shape = f.desired_shape(mode.name)
        for _, cname in mode.assignment:
            ctrl = f.controller(cname)
            if not isinstance(ctrl, SSC):
                continue
            if not all(ld in shape for ld in ctrl.leaders):
                continue  # a leader without a formation-defined place: nothing to check statically
            ci, cj = shape[ctrl.leaders[0]], shape[ctrl.leaders[1]]
            base = math.hypot(cj[0] - ci[0], cj[1] - ci[1])
            a, b = ctrl.l_d
            if ssc_point(ci, cj, ctrl.l_d, ctrl.side) is None:
                fail(f"controllers.{cname}.l_d",
                     f"desired separations {a} and {b} violate the strict triangle inequality with the "
                     f"leaders' desired distance {base:.6g} in mode '{mode.name}'")
