"""Parameter sweeps of the composition check: where in parameter space do the certificates hold?

A sweep file (``SWEEP.yaml``) declares a *design* over parameters of a formation config, each
addressed by a dotted path into the config's YAML::

    name: k1_d_wmax
    design: grid                 # or: random (then give n, and a seed here or with --seed)
    parameters:
      k1:                        # the axis name (a column of the table)
        paths: [controllers.*.k1]   # tied: one value sets every matching path
        values: [0.5, 1.0, 2.0]
      d:
        path: robots.@followers.d
        range: {min: 0.05, max: 0.15, steps: 3}   # grid: linspace (scale: log for geomspace)
      W_max:
        path: assumptions.W_max
        range: {min: 0.05, max: 0.2, steps: 4}
    options: {switched: false, grid: 1000}        # resolution of the searches (never their soundness)

Path segments are mapping keys, list indices, or a robot's (any list item's) ``name``; a segment with
``*``, ``?`` or ``[...]`` matches every key or name it fits (``controllers.SB*.k1``), and
``robots.@followers.d`` selects every robot but the reference robot. A path that ends on a list of
numbers (an SSC's ``l_d``) sets every entry. Every path is resolved against the base config when the
sweep file is loaded, so a typo is a bad input, not fifty failed points.

Each point is the base config's YAML with the point's values written in, validated by the normal config
loader (a point whose config is invalid becomes an ``invalid`` row with the loader's reason), then
checked by :func:`verify.composition.check_composition` and optionally cross-checked by Monte Carlo
(:func:`sim.montecarlo.run_montecarlo`). Points run through :func:`verify.campaign.run_campaign`, one
point per chunk, with a :class:`verify.campaign.ChunkStore`: a stopped sweep resumes from the points it
has written and never recomputes one.

Streams: the campaign's chunks draw from ``SeedSequence(seed, spawn_key=(0, index))`` (the Monte Carlo
seed of a point comes from there) and a random design's axis ``k`` from
``SeedSequence(seed, spawn_key=(1, k))``, so the design and the Monte Carlo runs never share a stream.
"""

from __future__ import annotations

import copy
import csv
import fnmatch
import io
import itertools
import math
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, StrictStr, ValidationError

from hybrid import schema as config_schema
from hybrid.config import ConfigError, _clean_loc, load_config_text
from hybrid.errors import InputError
from hybrid.yaml_io import read_yaml_mapping
from verify.campaign import (
    ChunkOutcome,
    ChunkStore,
    Executor,
    Session,
    campaign_parameters,
    run_campaign,
)
from verify.campaign.engine import CampaignResult
from verify.composition import CompositionOptions, check_composition
from verify.files import atomic_write_bytes
from verify.formation.domains import DomainOptions
from verify.formation.prepares import PreparesOptions

__all__ = [
    "SweepAxis",
    "SweepDesign",
    "SweepPoint",
    "SweepPayload",
    "PointResult",
    "SweepResult",
    "load_sweep",
    "load_config_raw",
    "expand_design",
    "apply_overrides",
    "evaluate_point",
    "run_sweep",
    "table_columns",
    "table_rows",
    "write_table",
    "sweep_to_json",
]

#: spawn-key prefixes: campaign chunks (per-point Monte Carlo seeds) and random-design draws
CAMPAIGN_STREAM, DESIGN_STREAM = 0, 1
#: a grid larger than this is almost certainly a typo (each point is a full composition check)
MAX_POINTS = 100_000
_MAX_BYTES = 1_000_000
_FOLLOWERS = "@followers"
#: fixed columns of the table, which an axis name must not shadow
_RESERVED = frozenset({"index", "status", "ok", "required_certified", "required_total", "certified", "refuted",
                       "inconclusive", "seconds", "error"})

Key = str | int  # one step of a path into the config's YAML: a mapping key or a list index


# ------------------------------------------------------------------------------------------------ schema


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


_Number = float  # strict: int or float, never bool or str
_AxisName = Annotated[StrictStr, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$", max_length=40)]


class RangeSpec(_Strict):
    """``min``..``max``; a grid takes ``steps`` values (linspace, or geomspace with ``scale: log``),
    a random design draws uniformly (in the logarithm with ``scale: log``)."""

    min: _Number
    max: _Number
    steps: Annotated[StrictInt, Field(ge=2, le=10_000)] | None = None
    scale: Literal["linear", "log"] = "linear"


class AxisSpec(_Strict):
    """One swept parameter: where it goes (``path`` or tied ``paths``) and its ``values`` or ``range``."""

    path: Annotated[StrictStr, Field(min_length=1, max_length=200)] | None = None
    paths: Annotated[list[Annotated[StrictStr, Field(min_length=1, max_length=200)]],
                     Field(min_length=1, max_length=100)] | None = None
    values: Annotated[list[_Number], Field(min_length=1, max_length=10_000)] | None = None
    range: RangeSpec | None = None


class OptionsSpec(_Strict):
    """Resolution knobs of the composition check. Left out: the library's default. Coarser searches stay
    sound (the exact checker decides every certificate); they only find fewer or smaller ones."""

    switched: StrictBool | None = None
    check_input_limits: StrictBool | None = None
    grid: Annotated[StrictInt, Field(ge=20, le=1_000_000)] | None = None
    box_steps: Annotated[StrictInt, Field(ge=0, le=60)] | None = None
    back_off: Annotated[list[Annotated[_Number, Field(ge=0, lt=1)]], Field(min_length=1, max_length=20)] | None = None
    max_e_l_fraction: Annotated[_Number, Field(gt=0, le=1)] | None = None
    max_e_psi: Annotated[_Number, Field(gt=0, lt=180)] | None = None  # degrees, like the config
    max_leaves: Annotated[StrictInt, Field(ge=1, le=10_000_000)] | None = None
    max_depth: Annotated[StrictInt, Field(ge=1, le=200)] | None = None


class SweepSpec(_Strict):
    name: _AxisName | None = None
    description: StrictStr = ""
    design: Literal["grid", "random"]
    n: Annotated[StrictInt, Field(ge=1, le=MAX_POINTS)] | None = None
    seed: Annotated[StrictInt, Field(ge=0)] | None = None
    parameters: Annotated[dict[_AxisName, AxisSpec], Field(min_length=1, max_length=20)]
    options: OptionsSpec = OptionsSpec()


# ------------------------------------------------------------------------------------------ frozen model


@dataclass(frozen=True)
class SweepAxis:
    """One swept parameter, resolved against the base config.

    Attributes
    ----------
    name : str
        Axis name (a column of the table).
    patterns : tuple of str
        The paths as written in the sweep file.
    paths : tuple of tuple
        Concrete paths into the config's YAML (keys and list indices) that the axis sets, all to one value.
    labels : tuple of str
        ``paths`` written with robot names instead of list indices (``robots.R3.d``).
    values : tuple of float or None
        Grid values, or a random design's choices; None for a random draw from ``low``..``high``.
    low, high : float or None
        Range of a random draw (or of a grid range).
    scale : {"linear", "log"}
    """

    name: str
    patterns: tuple[str, ...]
    paths: tuple[tuple[Key, ...], ...]
    labels: tuple[str, ...]
    values: tuple[float, ...] | None
    low: float | None = None
    high: float | None = None
    scale: str = "linear"


@dataclass(frozen=True)
class SweepPoint:
    """One point of the design: its position in the sweep and each axis's value (in axis order)."""

    index: int
    values: tuple[tuple[str, float], ...]

    def value(self, axis: str) -> float:
        return dict(self.values)[axis]


@dataclass(frozen=True)
class SweepDesign:
    """A loaded, validated sweep: the design, its points and the composition options of every point.

    Attributes
    ----------
    file, config : str
        The sweep file and the base config.
    name, description, kind : str
        ``kind`` is ``"grid"`` or ``"random"``.
    seed : int
        The sweep seed (from ``--seed``, else the file, else 0).
    axes : tuple of SweepAxis
    points : tuple of SweepPoint
    options : CompositionOptions
        Options of every point's check (``seed`` is replaced by each point's config seed).
    options_given : dict
        The ``options:`` block as written (for the report).
    base : dict
        The base config's YAML as a plain dict.
    """

    file: str
    config: str
    name: str
    description: str
    kind: str
    seed: int
    axes: tuple[SweepAxis, ...]
    points: tuple[SweepPoint, ...]
    options: CompositionOptions
    options_given: dict
    base: dict = field(repr=False)


@dataclass(frozen=True)
class SweepPayload:
    """What every point's task needs (shipped once to each worker, fingerprinted by the store)."""

    config: str
    base: dict
    axes: tuple[SweepAxis, ...]
    points: tuple[SweepPoint, ...]
    options: CompositionOptions
    montecarlo_runs: int = 0
    montecarlo_duration: float = 30.0


@dataclass(frozen=True)
class PointResult:
    """What one point produced (stored by the campaign; one row of the table).

    Attributes
    ----------
    index : int
    values : tuple of (str, float)
        The point's axis values.
    status : {"ok", "invalid", "error"}
        ``ok``: the check ran (whatever its verdicts); ``invalid``: the point's config was rejected by the
        loader (``reason``); ``error``: the check raised (``reason``; never stored, so it runs again on
        resume).
    reason : str
    ok : bool or None
        The composition verdict (every required certificate CERTIFIED); None unless ``status == "ok"``.
    rows : tuple of (id, verdict, margin, required)
        The report's certificate rows.
    composition_seed : int or None
        Seed of the composition's falsification searches (the point's config seed).
    montecarlo : dict
        Monte Carlo summary (``runs``, ``seed``, ``alarms``, ``success_min``, per controller), or {}.
    seconds : float
        Wall time of the point on its worker.
    """

    index: int
    values: tuple[tuple[str, float], ...]
    status: str
    reason: str = ""
    ok: bool | None = None
    rows: tuple[tuple[str, str, float | None, bool], ...] = ()
    composition_seed: int | None = None
    montecarlo: dict = field(default_factory=dict)
    seconds: float = 0.0

    def value(self, axis: str) -> float:
        return dict(self.values)[axis]

    def count(self, verdict: str, required_only: bool = False) -> int:
        return sum(1 for _, v, _, req in self.rows if v == verdict and (req or not required_only))

    @property
    def required_total(self) -> int:
        return sum(1 for *_, req in self.rows if req)


@dataclass(frozen=True)
class SweepResult:
    """A finished (or partly failed) sweep: one :class:`PointResult` per point, in point order."""

    design: SweepDesign
    points: tuple[PointResult, ...]
    campaign: CampaignResult
    montecarlo_runs: int
    computed: int  # points computed in this run (the others were resumed from the store)

    @property
    def failed(self) -> int:
        return sum(1 for p in self.points if p.status == "error")

    @property
    def invalid(self) -> int:
        return sum(1 for p in self.points if p.status == "invalid")

    @property
    def certified(self) -> int:
        return sum(1 for p in self.points if p.ok)


# -------------------------------------------------------------------------------------------- loading


def _fail(file: str, key: str, reason: str):
    raise ConfigError(file, key, reason)


def _read_yaml(path: str | Path, what: str) -> dict:
    return read_yaml_mapping(path, what, _MAX_BYTES)


def load_config_raw(path: str | Path) -> dict:
    """The base config as a plain dict, after checking that it loads (a bad base config is bad input).

    Raises
    ------
    ConfigError
        If the file is unreadable or not a valid formation config.
    """
    data = _read_yaml(path, "config file")
    load_config_text(yaml.safe_dump(data, sort_keys=False), str(path), source=Path(path))
    return data


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _is_pattern(segment: str) -> bool:
    return any(ch in segment for ch in "*?[")


def _children(node: Any, segment: str, base: dict, prefix: tuple[Key, ...]) -> list[tuple[Key, str, Any]]:
    """(key, label, child) of ``node`` matched by one path segment."""
    if isinstance(node, dict):
        if _is_pattern(segment):
            return [(k, str(k), v) for k, v in node.items() if fnmatch.fnmatchcase(str(k), segment)]
        return [(segment, segment, node[segment])] if segment in node else []
    if isinstance(node, list):
        if segment == _FOLLOWERS:
            if prefix != ("robots",):
                return []
            reference = (base.get("reference") or {}).get("robot")
            return [(i, str(item.get("name")), item) for i, item in enumerate(node)
                    if isinstance(item, dict) and item.get("name") != reference]
        if segment.isdigit():
            i = int(segment)
            return [(i, segment, node[i])] if i < len(node) else []
        named = [(i, str(item["name"]), item) for i, item in enumerate(node)
                 if isinstance(item, dict) and isinstance(item.get("name"), str)]
        if _is_pattern(segment):
            return [(i, label, item) for i, label, item in named if fnmatch.fnmatchcase(label, segment)]
        return [(i, label, item) for i, label, item in named if label == segment]
    return []


def resolve_path(base: dict, pattern: str) -> tuple[list[tuple[tuple[Key, ...], str]], str]:
    """Every concrete numeric leaf of ``base`` that ``pattern`` addresses.

    Returns
    -------
    matches : list of (path, label)
        Concrete paths (keys and list indices) and their labels (names instead of indices). A list of
        numbers expands to its entries; an absent last key under an existing mapping is a match (the
        config may omit a key that has a default, e.g. ``sensors.range_noise``) when the path has no
        wildcard.
    why : str
        Why nothing matched (empty when something did).
    """
    segments = pattern.split(".")
    if any(not s for s in segments):
        return [], "empty segment in the path"
    frontier: list[tuple[tuple[Key, ...], tuple[str, ...], Any]] = [((), (), base)]
    wild = False
    for depth, segment in enumerate(segments):
        last = depth == len(segments) - 1
        wild = wild or _is_pattern(segment) or segment == _FOLLOWERS
        nxt = []
        for path, label, node in frontier:
            found = _children(node, segment, base, path)
            if not found and last and not wild and isinstance(node, dict) and not _is_pattern(segment):
                nxt.append(((*path, segment), (*label, segment), None))  # a key the config leaves at its default
            nxt.extend(((*path, k), (*label, lab), child) for k, lab, child in found)
        if not nxt:
            shown = ".".join(segments[: depth + 1])
            return [], f"'{shown}' matches nothing in the config"
        frontier = nxt
    matches: list[tuple[tuple[Key, ...], str]] = []
    not_numbers = []
    for path, label, node in frontier:
        if node is None or _is_number(node):
            matches.append((path, ".".join(label)))
        elif isinstance(node, list) and node and all(_is_number(x) for x in node):
            matches.extend(((*path, i), ".".join((*label, str(i)))) for i in range(len(node)))
        else:
            not_numbers.append(".".join(label))
    if not_numbers and not wild:
        return [], f"'{not_numbers[0]}' is not a number in the config"
    if not matches:
        return [], "matches no numeric parameter of the config"
    return matches, ""


def apply_overrides(base: dict, overrides: list[tuple[tuple[Key, ...], float]]) -> dict:
    """A deep copy of ``base`` with each ``(path, value)`` written in (the base is never modified)."""
    data = copy.deepcopy(base)
    for path, value in overrides:
        node = data
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return data


def _check_known_keys(file: str, key: str, base: dict, paths: list[tuple[Key, ...]], probe: float) -> None:
    """A path the config omits must still be a key the config schema knows (else every point is invalid)."""
    data = apply_overrides(base, [(p, probe) for p in paths])
    try:
        config_schema.ConfigSpec.model_validate(data)
    except ValidationError as exc:
        wanted = {tuple(p) for p in paths}
        for err in exc.errors():
            if err.get("type") == "extra_forbidden" and tuple(_clean_loc(err["loc"])) in wanted:
                where = ".".join(str(x) for x in _clean_loc(err["loc"]))
                _fail(file, key, f"'{where}' is not a key of the config schema")


def _reason(err: dict) -> str:
    if err.get("type") == "missing":
        return "required key is missing"
    if err.get("type") == "extra_forbidden":
        return "unknown key"
    msg = err.get("msg", "invalid value")
    value = err.get("input")
    if isinstance(value, str | int | float | bool) and len(repr(value)) < 40:
        return f"{msg} (got {value!r})"
    return msg


def _round(x: float) -> float:
    """12 significant digits: ``linspace`` noise (0.15000000000000002) would otherwise reach the configs."""
    return float(f"{x:.12g}")


def load_sweep(path: str | Path, config: str | Path, seed: int | None = None) -> SweepDesign:
    """Read and validate a sweep file against its base config and expand its design.

    Parameters
    ----------
    path : str or Path
        The sweep YAML.
    config : str or Path
        The base formation config.
    seed : int, optional
        Overrides the file's ``seed`` (``--seed``).

    Raises
    ------
    ConfigError
        ``FILE: key.path: reason`` for any problem of either file.
    """
    file = str(path)
    base = load_config_raw(config)
    data = _read_yaml(path, "sweep file")
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        _fail(file, ".".join(str(p) for p in err["loc"]), _reason(err))
    except RecursionError:
        _fail(file, "", "nested too deeply")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise InputError(f"--seed {seed}: must be a non-negative integer")
    if spec.design == "random" and spec.n is None:
        _fail(file, "n", "a random design needs the number of points n")
    if spec.design == "grid" and spec.n is not None:
        _fail(file, "n", "only a random design has n (a grid has one point per combination)")

    axes: list[SweepAxis] = []
    owner: dict[tuple[Key, ...], str] = {}
    for name, a in spec.parameters.items():
        key = f"parameters.{name}"
        if name in _RESERVED or name.startswith("mc_"):
            _fail(file, key, f"'{name}' is a column of the sweep table; name the axis otherwise")
        if (a.path is None) == (a.paths is None):
            _fail(file, key, "give exactly one of 'path' and 'paths'")
        if (a.values is None) == (a.range is None):
            _fail(file, key, "give exactly one of 'values' and 'range'")
        low = high = None
        scale = "linear"
        if a.range is not None:
            r = a.range
            low, high, scale = float(r.min), float(r.max), r.scale
            if not low < high:
                _fail(file, f"{key}.range.max", f"max must exceed min ({r.min} >= {r.max})")
            if scale == "log" and low <= 0:
                _fail(file, f"{key}.range.min", f"a log scale needs min > 0 (got {r.min})")
            if spec.design == "grid" and r.steps is None:
                _fail(file, f"{key}.range.steps", "a grid range needs steps")
            if spec.design == "random" and r.steps is not None:
                _fail(file, f"{key}.range.steps", "a random design draws from the range; steps is for grids")
            if spec.design == "grid":
                spaced = np.geomspace(low, high, r.steps) if scale == "log" else np.linspace(low, high, r.steps)
                values = tuple(_round(float(x)) for x in spaced)
            else:
                values = None
        else:
            values = tuple(float(v) for v in a.values)
            if len(set(values)) != len(values):
                _fail(file, f"{key}.values", "values repeat")
        patterns = (a.path,) if a.path is not None else tuple(a.paths)
        paths: list[tuple[Key, ...]] = []
        labels: list[str] = []
        for n, pattern in enumerate(patterns):
            where = f"{key}.path" if a.path is not None else f"{key}.paths.{n}"
            matches, why = resolve_path(base, pattern)
            if not matches:
                _fail(file, where, f"{pattern}: {why}")
            for p, label in matches:
                if p in owner:
                    _fail(file, where, f"{label} is already set by "
                                       f"{'this axis' if owner[p] == name else 'axis ' + owner[p]}")
                owner[p] = name
                paths.append(p)
                labels.append(label)
        probe = values[0] if values else float(low)
        _check_known_keys(file, key, base, paths, probe)
        axes.append(SweepAxis(name, patterns, tuple(paths), tuple(labels), values, low, high, scale))

    resolved_seed = seed if seed is not None else (spec.seed if spec.seed is not None else 0)
    n_points = spec.n if spec.design == "random" else math.prod(len(ax.values) for ax in axes)
    if n_points > MAX_POINTS:
        _fail(file, "parameters", f"the design has {n_points} points, more than {MAX_POINTS}")
    design = SweepDesign(file=file, config=str(config), name=spec.name or Path(file).stem,
                         description=spec.description, kind=spec.design, seed=resolved_seed, axes=tuple(axes),
                         points=(), options=_composition_options(spec.options),
                         options_given=spec.options.model_dump(exclude_none=True), base=base)
    return replace(design, points=expand_design(design.kind, design.axes, design.seed, spec.n))


def _composition_options(o: OptionsSpec) -> CompositionOptions:
    """CompositionOptions with the given knobs and the library's defaults for everything else."""
    dom, prep, comp = {}, {}, {}
    for name in ("check_input_limits", "grid", "box_steps", "max_e_l_fraction"):
        if getattr(o, name) is not None:
            dom[name] = getattr(o, name)
    if o.back_off is not None:
        dom["back_off"] = tuple(float(x) for x in o.back_off)
    if o.max_e_psi is not None:
        dom["max_e_psi"] = math.radians(o.max_e_psi)
    for name in ("max_leaves", "max_depth"):
        if getattr(o, name) is not None:
            prep[name] = getattr(o, name)
    if o.switched is not None:
        comp["switched"] = o.switched
    return CompositionOptions(domains=DomainOptions(**dom), prepares=PreparesOptions(**prep), **comp)


def expand_design(kind: str, axes: tuple[SweepAxis, ...], seed: int, n: int | None = None) -> tuple[SweepPoint, ...]:
    """The points of a design, in a fixed order.

    A grid is the Cartesian product of the axes' values (the first axis varies slowest). A random design
    draws ``n`` values per axis from its own stream ``SeedSequence(seed, spawn_key=(1, k))``: uniform in
    the range (in its logarithm for ``scale: log``) or uniform among the listed values. Same seed, same
    points, whatever the machine.
    """
    if kind == "grid":
        combos = itertools.product(*(ax.values for ax in axes))
        return tuple(SweepPoint(i, tuple((ax.name, float(v)) for ax, v in zip(axes, combo, strict=True)))
                     for i, combo in enumerate(combos))
    if n is None:
        raise ValueError("a random design needs n")
    columns = []
    for k, ax in enumerate(axes):
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(DESIGN_STREAM, k))))
        if ax.values is not None:
            columns.append([ax.values[i] for i in rng.integers(0, len(ax.values), size=n)])
        elif ax.scale == "log":
            lo, hi = math.log(ax.low), math.log(ax.high)
            columns.append(np.exp(lo + rng.random(n) * (hi - lo)).tolist())
        else:
            columns.append((ax.low + rng.random(n) * (ax.high - ax.low)).tolist())
    return tuple(SweepPoint(i, tuple((ax.name, float(col[i])) for ax, col in zip(axes, columns, strict=True)))
                 for i in range(n))


def point_overrides(axes: tuple[SweepAxis, ...], point: SweepPoint) -> list[tuple[tuple[Key, ...], float]]:
    """Every ``(path, value)`` a point writes into the base config (tied axes write several paths)."""
    values = dict(point.values)
    return [(p, values[ax.name]) for ax in axes for p in ax.paths]


def point_config(payload: SweepPayload, point: SweepPoint):
    """The point's Formation, through the normal loader (raises ConfigError if the point is invalid)."""
    data = apply_overrides(payload.base, point_overrides(payload.axes, point))
    return load_config_text(yaml.safe_dump(data, sort_keys=False), f"{payload.config} [point {point.index}]",
                            source=Path(payload.config))


# ------------------------------------------------------------------------------------------ per point


def evaluate_point(chunk, payload: SweepPayload) -> PointResult:
    """The campaign task: check one point (``chunk.start``). Top level so that workers can import it.

    An invalid point config is a result (``status="invalid"``), not an error; anything the check raises
    propagates, so the engine records it as a failed chunk and a resumed sweep tries the point again.
    """
    began = time.perf_counter()
    point = payload.points[chunk.start]
    try:
        formation = point_config(payload, point)
    except ConfigError as exc:
        return PointResult(point.index, point.values, "invalid", f"{exc.key or '<root>'}: {exc.reason}",
                           seconds=time.perf_counter() - began)
    options = replace(payload.options, seed=formation.seed)
    report = check_composition(formation, payload.config, options)
    rows = tuple((r.id, r.verdict, None if r.margin is None else float(r.margin), bool(r.required))
                 for r in report.rows)
    montecarlo = {}
    if payload.montecarlo_runs > 0:
        # the point's own stream, so its Monte Carlo runs do not depend on which points ran before it
        mc_seed = int(chunk.seed_sequence().generate_state(1)[0])
        montecarlo = _montecarlo(formation, report, payload.montecarlo_runs, payload.montecarlo_duration, mc_seed)
    return PointResult(point.index, point.values, "ok", "", bool(report.ok), rows, formation.seed, montecarlo,
                       time.perf_counter() - began)


def _montecarlo(formation, report, runs: int, duration: float, seed: int) -> dict:
    """Monte Carlo cross-check of the point's certified domains (in this worker, in-process)."""
    from sim.montecarlo import MonteCarloOptions
    from verify.crosscheck.certified_regions import certified_campaign, sets_from_results
    from verify.crosscheck.montecarlo import run_montecarlo

    regions, setups, _notes = certified_campaign(formation, sets_from_results(report.controllers))
    options = MonteCarloOptions(n_runs=runs, seed=seed, duration=duration, progress=False)
    result = run_montecarlo(formation, options, regions, setups)
    per = {r.controller: {"certified": r.certified, "alarms": r.alarm_count, "success": r.success_fraction}
           for r in result.reports}
    successes = [r.success_fraction for r in result.reports if r.certified and r.success_fraction is not None]
    return {"runs": runs, "seed": seed, "duration": duration, "alarms": result.alarm_count,
            "success_min": min(successes) if successes else None, "controllers": per}


# ------------------------------------------------------------------------------------------ running


class _ProgressSession(Session):
    def __init__(self, inner: Session, on_outcome: Callable[[Any], None]):
        self._inner, self._on_outcome = inner, on_outcome
        self.capacity = inner.capacity

    def submit(self, chunk) -> None:
        self._inner.submit(chunk)

    def wait(self):
        outcomes = self._inner.wait()
        for outcome in outcomes:
            self._on_outcome(outcome)
        return outcomes


class _ProgressExecutor(Executor):
    """Wraps an executor to report each point as it comes back (the engine only draws a tty bar)."""

    def __init__(self, inner: Executor, on_outcome: Callable[[Any], None]):
        self._inner, self._on_outcome = inner, on_outcome

    @property
    def description(self) -> str:
        return self._inner.description

    @contextmanager
    def session(self, fn, payload) -> Iterator[Session]:
        with self._inner.session(fn, payload) as inner:
            yield _ProgressSession(inner, self._on_outcome)


def make_payload(design: SweepDesign, montecarlo_runs: int = 0, montecarlo_duration: float = 30.0) -> SweepPayload:
    return SweepPayload(design.config, design.base, design.axes, design.points, design.options,
                        int(montecarlo_runs), float(montecarlo_duration))


def open_store(design: SweepDesign, payload: SweepPayload, directory: str | Path) -> tuple[ChunkStore, int]:
    """Bind the store to this sweep (refusing another sweep's store) and count the points already in it."""
    store = ChunkStore(directory)
    params = campaign_parameters(evaluate_point, payload, len(design.points), 1, design.seed, (CAMPAIGN_STREAM,))
    store.open(params)
    return store, len(store.load(len(design.points)))


def describe_point(design: SweepDesign, result: PointResult) -> str:
    values = ", ".join(f"{k}={v:.6g}" for k, v in result.values)
    if result.status == "invalid":
        return f"({values}): invalid config: {result.reason}"
    if result.status == "error":
        return f"({values}): ERROR {result.reason}"
    verdict = "CERTIFIED" if result.ok else "NOT CERTIFIED"
    mc = ""
    if result.montecarlo:
        mc = f"; Monte Carlo {result.montecarlo['alarms']} alarm(s)"
    return (f"({values}): {verdict}, {result.count('CERTIFIED', True)}/{result.required_total} required certified"
            f"{mc}, {result.seconds:.1f} s")


def run_sweep(design: SweepDesign, executor: Executor, store_dir: str | Path | None,
              montecarlo_runs: int = 0, montecarlo_duration: float = 30.0,
              say: Callable[[str], None] | None = None) -> SweepResult:
    """Run every point of ``design`` on ``executor``, one point per chunk, resuming from ``store_dir``.

    Parameters
    ----------
    design : SweepDesign
    executor : verify.campaign.Executor
        Not closed here.
    store_dir : path or None
        The campaign store (a directory of its own); None runs without one (nothing resumes).
    montecarlo_runs : int
        Monte Carlo runs per controller per point (0: no Monte Carlo).
    montecarlo_duration : float
        Simulated seconds per Monte Carlo run.
    say : callable, optional
        Receives one progress line per finished point.

    Returns
    -------
    SweepResult
    """
    payload = make_payload(design, montecarlo_runs, montecarlo_duration)
    n = len(design.points)
    store = None
    already = 0
    if store_dir is not None:
        store, already = open_store(design, payload, store_dir)
    done = [already]

    def on_outcome(outcome) -> None:
        if say is None or (isinstance(outcome, ChunkOutcome) and outcome.interrupted):
            return
        if not isinstance(outcome, ChunkOutcome):  # a worker died: the engine retries the point
            say(f"point {outcome.index + 1}/{n}: {outcome.reason}")
            return
        done[0] += 1
        point = design.points[outcome.index]
        if outcome.ok:
            text = describe_point(design, outcome.value)
        else:
            text = describe_point(design, PointResult(point.index, point.values, "error",
                                                      f"{outcome.error_type}: {outcome.message}"))
        say(f"point {outcome.index + 1}/{n} [{done[0]}/{n} done] {text}")

    if say is not None and already:
        say(f"resuming: {already} of {n} points already in {store_dir}")
    campaign = run_campaign(evaluate_point, payload, n_items=n, chunk_size=1, seed=design.seed,
                            executor=_ProgressExecutor(executor, on_outcome), store=store, progress=False,
                            spawn_prefix=(CAMPAIGN_STREAM,))
    errors = {e.index: e for e in campaign.errors}
    points = []
    for point, value in zip(design.points, campaign.results, strict=True):
        if point.index in errors:
            e = errors[point.index]
            points.append(PointResult(point.index, point.values, "error", f"{e.kind}: {e.error_type}: {e.message}",
                                      seconds=campaign.chunk_seconds[point.index]))
        else:
            points.append(value)
    computed = sum(1 for a in campaign.attempts if a > 0)
    return SweepResult(design, tuple(points), campaign, int(montecarlo_runs), computed)


# -------------------------------------------------------------------------------------------- output


def required_ids(points: tuple[PointResult, ...]) -> list[str]:
    """Ids of the required certificates, in report order, over every point that ran."""
    seen: dict[str, None] = {}
    for p in points:
        for rid, _, _, req in p.rows:
            if req:
                seen.setdefault(rid, None)
    return list(seen)


def table_columns(result: SweepResult) -> list[str]:
    cols = ["index", "status", *(ax.name for ax in result.design.axes), "ok", "required_certified",
            "required_total", "certified", "refuted", "inconclusive"]
    if result.montecarlo_runs:
        cols += ["mc_runs", "mc_alarms", "mc_success_min"]
    cols += ["seconds", "error"]
    for rid in required_ids(result.points):
        cols += [f"{rid}:verdict", f"{rid}:margin"]
    return cols


def table_rows(result: SweepResult) -> list[dict[str, Any]]:
    """One dict per point, keyed by :func:`table_columns` (None where a value does not apply)."""
    ids = required_ids(result.points)
    out = []
    for p in result.points:
        ran = p.status == "ok"
        row: dict[str, Any] = {"index": p.index, "status": p.status, **dict(p.values),
                               "ok": p.ok if ran else None,
                               "required_certified": p.count("CERTIFIED", True) if ran else None,
                               "required_total": p.required_total if ran else None,
                               "certified": p.count("CERTIFIED") if ran else None,
                               "refuted": p.count("REFUTED") if ran else None,
                               "inconclusive": p.count("INCONCLUSIVE") if ran else None}
        if result.montecarlo_runs:
            mc = p.montecarlo or {}
            row |= {"mc_runs": mc.get("runs"), "mc_alarms": mc.get("alarms"), "mc_success_min": mc.get("success_min")}
        row |= {"seconds": round(p.seconds, 3), "error": p.reason or None}
        by_id = {rid: (v, m) for rid, v, m, _ in p.rows}
        for rid in ids:
            verdict, margin = by_id.get(rid, (None, None))
            row[f"{rid}:verdict"], row[f"{rid}:margin"] = verdict, margin
        out.append(row)
    return out


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # shortest round-trip form: the CSV reads back bit for bit
    return str(value)


def write_table(result: SweepResult, directory: str | Path) -> list[Path]:
    """Write ``table.csv`` (and ``table.parquet`` when pyarrow is importable) atomically into ``directory``."""
    directory = Path(directory)
    columns, rows = table_columns(result), table_rows(result)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in columns])
    written = [directory / "table.csv"]
    atomic_write_bytes(written[0], buffer.getvalue().encode())
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows])
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    written.append(directory / "table.parquet")
    atomic_write_bytes(written[1], sink.getvalue().to_pybytes())
    return written


def sweep_to_json(result: SweepResult, versions: dict | None = None) -> dict:
    """The whole sweep as JSON: design, seeds, options, versions, campaign summary and every point's rows."""
    d, c = result.design, result.campaign
    return {
        "format": "formcert-sweep/1",
        "name": d.name, "description": d.description, "sweep_file": d.file, "config": d.config,
        "design": d.kind, "seed": d.seed, "n_points": len(d.points),
        "axes": [{"name": ax.name, "patterns": list(ax.patterns), "paths": list(ax.labels),
                  "values": None if ax.values is None else list(ax.values), "low": ax.low, "high": ax.high,
                  "scale": ax.scale} for ax in d.axes],
        "options": d.options_given,
        "montecarlo": {"runs": result.montecarlo_runs},
        "versions": versions or {},
        "campaign": {"executor": c.executor, "store": c.store, "seed": c.seed, "spawn_prefix": list(c.spawn_prefix),
                     "payload_sha256": c.payload_sha256, "finished": c.finished, "failed": c.failed,
                     "resumed": c.resumed, "computed": result.computed, "wall_seconds": c.wall_seconds,
                     "started_at": c.started_at},
        "summary": {"certified": result.certified, "not_certified": sum(1 for p in result.points if p.ok is False),
                    "invalid": result.invalid, "failed": result.failed},
        "points": [{"index": p.index, "values": dict(p.values), "status": p.status, "reason": p.reason, "ok": p.ok,
                    "composition_seed": p.composition_seed,
                    "seconds": p.seconds if math.isfinite(p.seconds) else None,  # NaN: the worker died
                    "montecarlo": p.montecarlo,
                    "certificates": [{"id": rid, "verdict": v, "margin": m, "required": req}
                                     for rid, v, m, req in p.rows]} for p in result.points],
    }


def stderr_say(start: float, quiet: bool = False) -> Callable[[str], None]:
    def say(msg: str) -> None:
        if not quiet:
            sys.stderr.write(f"[{time.perf_counter() - start:7.1f}s] {msg}\n")
            sys.stderr.flush()

    return say
