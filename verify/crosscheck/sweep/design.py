"""Loading a sweep: config paths resolved against the base config, axes validated, the design expanded."""

from __future__ import annotations

import copy
import fnmatch
import itertools
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import ValidationError

from hybrid import schema as config_schema
from hybrid.config import ConfigError, clean_loc, load_config_text
from hybrid.errors import InputError
from hybrid.yaml_io import read_yaml_mapping
from verify.composition import CompositionOptions
from verify.formation.domains import DomainOptions
from verify.formation.prepares import PreparesOptions

from .spec import (
    DESIGN_STREAM,
    FOLLOWERS,
    MAX_FILE_BYTES,
    MAX_POINTS,
    RESERVED_COLUMNS,
    Key,
    OptionsSpec,
    SweepAxis,
    SweepDesign,
    SweepPayload,
    SweepPoint,
    SweepSpec,
)

# -------------------------------------------------------------------------------------------- loading


def _fail(file: str, key: str, reason: str):
    raise ConfigError(file, key, reason)


def _read_yaml(path: str | Path, what: str) -> dict:
    return read_yaml_mapping(path, what, MAX_FILE_BYTES)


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
        if segment == FOLLOWERS:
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
        wild = wild or _is_pattern(segment) or segment == FOLLOWERS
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
            if err.get("type") == "extra_forbidden" and tuple(clean_loc(err["loc"])) in wanted:
                where = ".".join(str(x) for x in clean_loc(err["loc"]))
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
        if name in RESERVED_COLUMNS or name.startswith("mc_"):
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
    for name in ("switched", "sampled"):
        if getattr(o, name) is not None:
            comp[name] = getattr(o, name)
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
