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

from .design import (
    apply_overrides,
    expand_design,
    load_config_raw,
    load_sweep,
    point_config,
    point_overrides,
    resolve_path,
)
from .output import required_ids, stderr_say, sweep_to_json, table_columns, table_rows, write_table
from .run import describe_point, evaluate_point, make_payload, open_store, run_sweep
from .spec import (
    CAMPAIGN_STREAM,
    DESIGN_STREAM,
    MAX_POINTS,
    PointResult,
    SweepAxis,
    SweepDesign,
    SweepPayload,
    SweepPoint,
    SweepResult,
    SweepSpec,
)

__all__ = [
    "SweepAxis", "SweepDesign", "SweepPoint", "SweepPayload", "PointResult", "SweepResult", "SweepSpec",
    "CAMPAIGN_STREAM", "DESIGN_STREAM", "MAX_POINTS",
    "load_sweep", "load_config_raw", "resolve_path", "expand_design", "apply_overrides", "point_overrides",
    "point_config", "evaluate_point", "make_payload", "open_store", "describe_point", "run_sweep",
    "required_ids", "table_columns", "table_rows", "write_table", "sweep_to_json", "stderr_say",
]
