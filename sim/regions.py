"""Sets of initial relative states given as data: the :class:`SampleRegion` protocol and its two shapes.

A region is what the Monte Carlo engine (:mod:`sim.montecarlo`) samples initial states in and checks runs
against: an axis-aligned :class:`BoxRegion` (a default box about a goal, a certified domain) or a sublevel
set ``{V(x) <= level}`` of a polynomial (:class:`SublevelRegion`). Region files (:func:`load_region`) and
formcert certificates (:mod:`sim.certificate_regions`) are read into them; where the sets come from (a
certification, a composition report) is the cross-check layer's business (:mod:`verify.crosscheck`).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from hybrid.errors import InputError

__all__ = ["SampleRegion", "BoxRegion", "SublevelRegion", "RegionFileError", "load_region"]


class RegionFileError(InputError):
    """A certificate/region file is unreadable or malformed."""


@runtime_checkable
class SampleRegion(Protocol):
    """A set of initial relative states; ``x`` has shape (..., dim) in the order of ``names``."""

    names: tuple[str, ...]
    certified: bool

    def contains(self, x: np.ndarray) -> np.ndarray: ...

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray: ...

    def volume(self) -> float: ...

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class BoxRegion:
    """The axis-aligned box ``lower <= x <= upper`` (angles in radians)."""

    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    certified: bool = False
    source: str = "default box"

    def contains(self, x):
        x = np.asarray(x, dtype=float)
        return np.all((x >= np.asarray(self.lower)) & (x <= np.asarray(self.upper)), axis=-1)

    def sample(self, rng, n):
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        return lo + (hi - lo) * rng.random((n, len(lo)))

    def volume(self):
        return float(np.prod(np.asarray(self.upper) - np.asarray(self.lower)))

    def bounding_box(self):
        return np.asarray(self.lower, dtype=float), np.asarray(self.upper, dtype=float)

    def scaled(self, factor: float, floor: Sequence[float] | None = None,
               ceiling: Sequence[float] | None = None) -> BoxRegion:
        """The box ``factor`` times as wide about the same centre, clipped to ``[floor, ceiling]``."""
        lo, hi = self.bounding_box()
        mid, half = (lo + hi) / 2, (hi - lo) / 2 * factor
        new_lo, new_hi = mid - half, mid + half
        if floor is not None:
            new_lo = np.maximum(new_lo, floor)
        if ceiling is not None:
            new_hi = np.minimum(new_hi, ceiling)
        return BoxRegion(self.names, tuple(new_lo), tuple(new_hi), False, f"{factor:g} x {self.source}")


@dataclass(frozen=True)
class SublevelRegion:
    """``{x in box : V(x) <= level}`` for a vectorised ``V`` (e.g. a certified Lyapunov function).

    Sampling is by rejection from the bounding box; the volume is estimated once by Monte Carlo
    (``volume_samples`` points from a fixed stream, so it is reproducible).
    """

    names: tuple[str, ...]
    V: Callable[[np.ndarray], np.ndarray]
    level: float
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    certified: bool = True
    source: str = "certificate"
    volume_samples: int = 200_000

    def contains(self, x):
        x = np.asarray(x, dtype=float)
        inside_box = np.all((x >= np.asarray(self.lower)) & (x <= np.asarray(self.upper)), axis=-1)
        with np.errstate(all="ignore"):
            return inside_box & (np.asarray(self.V(x)) <= self.level)

    def sample(self, rng, n):
        box = BoxRegion(self.names, self.lower, self.upper)
        out = np.empty((0, len(self.lower)))
        for _ in range(1000):
            cand = box.sample(rng, max(2 * (n - len(out)), 64))
            out = np.concatenate([out, cand[self.contains(cand)]])
            if len(out) >= n:
                return out[:n]
        raise RegionFileError(f"{self.source}: the sublevel set is (nearly) empty inside its bounding box")

    def volume(self):
        box = BoxRegion(self.names, self.lower, self.upper)
        pts = box.sample(np.random.default_rng(0), self.volume_samples)
        return box.volume() * float(np.mean(self.contains(pts)))

    def bounding_box(self):
        return np.asarray(self.lower, dtype=float), np.asarray(self.upper, dtype=float)


def _polynomial(monomials, coefficients):
    exps = np.asarray(monomials, dtype=int)
    coef = np.asarray(coefficients, dtype=float)

    def V(x):
        x = np.asarray(x, dtype=float)
        return np.sum(coef * np.prod(x[..., None, :] ** exps, axis=-1), axis=-1)

    return V


def load_region(path: str | Path) -> tuple[str, SampleRegion]:
    """Read a region file; returns ``(controller name, region)``.

    Format (JSON; angles in radians)::

        {"controller": "SB12", "variables": ["l", "psi", "e_theta"], "certified": true,
         "region": {"type": "box", "lower": [...], "upper": [...]}}
        {"controller": "SB12", "variables": [...],
         "region": {"type": "sublevel", "level": 0.1, "lower": [...], "upper": [...],
                    "polynomial": {"monomials": [[2, 0, 0], ...], "coefficients": [1.0, ...]}}}

    A sublevel polynomial is in the listed variables themselves (shift them in the coefficients).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        name = str(data["controller"])
        variables = tuple(str(v) for v in data["variables"])
        spec = data["region"]
        lower = tuple(float(v) for v in spec["lower"])
        upper = tuple(float(v) for v in spec["upper"])
        certified = bool(data.get("certified", True))
        if not (len(lower) == len(upper) == len(variables)) or any(a >= b for a, b in zip(lower, upper, strict=True)):
            raise ValueError("lower/upper must have one entry per variable with lower < upper")
        if spec["type"] == "box":
            return name, BoxRegion(variables, lower, upper, certified, str(path))
        if spec["type"] == "sublevel":
            poly = spec["polynomial"]
            if any(len(m) != len(variables) for m in poly["monomials"]):
                raise ValueError("every monomial needs one exponent per variable")
            V = _polynomial(poly["monomials"], poly["coefficients"])
            return name, SublevelRegion(variables, V, float(spec["level"]), lower, upper, certified, str(path))
        raise ValueError(f"unknown region type {spec['type']!r}")
    except FileNotFoundError:
        raise RegionFileError(f"{path}: file not found") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        reason = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
        raise RegionFileError(f"{path}: invalid region file: {' '.join(reason.split())}") from None
