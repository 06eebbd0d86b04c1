"""The sweep file's schema and the frozen sweep model (axes, points, design, payload, results).

The file format is described in :mod:`verify.crosscheck.sweep`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, StrictStr

from verify.campaign.engine import CampaignResult
from verify.composition import CompositionOptions

#: spawn-key prefixes: campaign chunks (per-point Monte Carlo seeds) and random-design draws
CAMPAIGN_STREAM, DESIGN_STREAM = 0, 1
#: a grid larger than this is almost certainly a typo (each point is a full composition check)
MAX_POINTS = 100_000
MAX_FILE_BYTES = 1_000_000
FOLLOWERS = "@followers"
#: fixed columns of the table, which an axis name must not shadow
RESERVED_COLUMNS = frozenset({"index", "status", "ok", "required_certified", "required_total", "certified", "refuted",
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
    #: also certify the sampled, noisy loop at each point's camera rate (T* per controller in the table)
    sampled: StrictBool | None = None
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
    sampled : tuple of (controller, verdict, t_star)
        With the ``sampled`` option: each controller's sampled-loop verdict and its T* [s] (None: no period
        certified), else ().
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
    sampled: tuple[tuple[str, str, float | None], ...] = ()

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
