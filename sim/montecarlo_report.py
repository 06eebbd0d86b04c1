"""Statistics of a controller's Monte Carlo runs: success rates, soundness alarms, empirical basin volume.

:func:`score_controller` turns the chunks of one controller (:class:`sim.montecarlo.ChunkRuns`, in chunk
order) into a :class:`ControllerReport`:

* the fraction of runs that stayed in the region and reached the goal (ideal state and EKF),
* **soundness alarms**: ideal runs that start inside a *certified* region and leave it or miss the
  goal (each records the seed, chunk and initial state to reproduce it, :func:`sim.montecarlo.reproduce_alarm`),
* the empirical region-of-attraction volume (inside the outer box) against the region's volume,
* the EKF success rate and estimation-error statistics,
* with a sampled-loop claim (:mod:`sim.robust_check`), the EKF runs against it: how many were checked, how many
  violated its assumptions (by reason), the **robust soundness alarms** (a step inside the assumptions that left
  the certified domain or the robust goal, in any run), the checked runs not yet in the robust goal at the end
  (counted: no reach time is certified) and the estimation errors observed along the checked runs.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hybrid.formation import Formation
from hybrid.provenance import versions

from .montecarlo import ChunkPayload, ChunkRuns, MonteCarloOptions, state_names
from .robust_check import ERROR_NAMES, REASONS

__all__ = ["ControllerReport", "MonteCarloResult", "score_controller", "montecarlo_result"]


@dataclass(frozen=True)
class ControllerReport:
    """Monte Carlo statistics of one controller (``ideal`` and ``ekf`` dicts of the same keys)."""

    controller: str
    kind: str
    variables: tuple[str, ...]
    region_source: str
    certified: bool
    region_volume: float
    outer_volume: float
    runs: int
    invalid: int  # samples without a geometric realisation (SSC triangle inequality)
    ideal: dict
    ekf: dict
    empirical_volume: float  # outer volume x fraction of valid outer samples reaching the goal (ideal)
    volume_ratio: float  # empirical / region volume
    alarms: tuple[dict, ...]
    alarm_count: int
    ekf_errors: dict
    # up to MonteCarloOptions.plot_samples runs for plots (arrays; left out of the JSON)
    scatter: dict = field(default_factory=dict, repr=False, compare=False)
    success_fraction: float | None = None  # ideal runs from inside the region that stayed and reached the goal
    sets: dict = field(default_factory=dict)  # region, outer box, certified goal, leader goals, input bounds
    # wall time and executor of the campaign (left out of the JSON, which is identical on every executor)
    seconds: float = field(default=0.0, compare=False)
    executor: str = field(default="", compare=False)
    #: the EKF runs against the sampled-loop claim (``claim`` None, with ``reason``, when there is none)
    robust: dict = field(default_factory=dict)
    robust_alarms: tuple[dict, ...] = ()
    robust_alarm_count: int = 0


@dataclass(frozen=True)
class MonteCarloResult:
    formation: str
    seed: int
    options: dict
    reports: tuple[ControllerReport, ...]
    versions: dict

    @property
    def alarm_count(self) -> int:
        """Soundness alarms of every controller: ideal runs against the idealised claims, EKF runs against the
        sampled-loop claims."""
        return sum(r.alarm_count + r.robust_alarm_count for r in self.reports)

    def to_json(self) -> dict:
        return {"formation": self.formation, "seed": self.seed, "options": self.options, "versions": self.versions,
                "alarm_count": self.alarm_count,
                "controllers": [{k: v for k, v in vars(r).items() if k not in self._not_json} for r in self.reports]}

    _not_json = frozenset({"scatter", "seconds", "executor"})


def _rates(inside, valid, stayed, reached) -> dict:
    def frac(mask, ok):
        m = mask & valid
        return float(np.mean(ok[m])) if m.any() else None

    return {
        "inside_runs": int((inside & valid).sum()), "outer_runs": int((~inside & valid).sum()),
        "inside_stayed_and_reached": frac(inside, stayed & reached),
        "inside_reached": frac(inside, reached),
        "inside_stayed": frac(inside, stayed),
        "outer_reached": frac(~inside, reached),
    }


def _region_json(region) -> dict:
    lo, hi = region.bounding_box()
    return {"variables": list(region.names), "lower": [float(x) for x in lo], "upper": [float(x) for x in hi],
            "certified": bool(region.certified), "source": region.source}


def _cat(runs: Sequence[ChunkRuns], name: str) -> np.ndarray:
    return np.concatenate([getattr(r, name) for r in runs])


def _sim_cat(runs: Sequence[ChunkRuns], name: str) -> np.ndarray:
    return np.concatenate([getattr(r.simulation, name) for r in runs])


def _alarms(formation: Formation, payload: ChunkPayload, controller_index: int,
            runs: Sequence[ChunkRuns]) -> tuple[list[dict], int]:
    """The first ``max_alarms`` soundness alarms of a certified region, and how many there are."""
    opts, region = payload.options, payload.region
    names = [r.name for r in formation.robots]
    alarms: list[dict] = []
    alarm_count = 0
    for res in runs:
        sim = res.simulation
        bad = res.inside & res.valid & ~(sim.stayed_ideal & sim.reached_ideal)
        alarm_count += int(bad.sum())
        for k in np.flatnonzero(bad)[: max(opts.max_alarms - len(alarms), 0)]:
            profile = res.profiles[int(res.group[k])]
            alarms.append({
                "controller": payload.controller, "controller_index": controller_index, "seed": opts.seed,
                "chunk": res.index, "index_in_chunk": int(k), "run": res.start + int(k),
                "initial_state": dict(zip(region.names, map(float, res.states[k]), strict=True)),
                "leader_states": {c: dict(zip(state_names(formation.controller(c)), map(float, v[k]), strict=True))
                                  for c, v in res.leader_states},
                "initial_poses": {nm: [float(x) for x in res.poses0[k, r]] for r, nm in enumerate(names)},
                "reference": profile, "duration": opts.duration,
                "final_state": dict(zip(region.names, map(float, sim.final_ideal[k]), strict=True)),
                "left_region": bool(not sim.stayed_ideal[k]), "missed_goal": bool(not sim.reached_ideal[k]),
                "saturated": bool(sim.saturated_ideal[k])})
    return alarms, alarm_count


def _robust(formation: Formation, payload: ChunkPayload, controller_index: int, runs: Sequence[ChunkRuns],
            valid: np.ndarray) -> tuple[dict, list[dict], int]:
    """The EKF runs against the controller's sampled-loop claim: summary, first alarms, alarm count."""
    setup, opts = payload.setup, payload.options
    claim = setup.robust if setup is not None else None
    if claim is None:
        note = setup.robust_note if setup is not None and setup.robust_note else "no sampled-loop certificate given"
        return {"claim": None, "reason": note, "ekf_runs": int(valid.sum()), "checked": 0,
                "assumption_violations": 0, "violations_by_reason": {}, "alarms": 0}, [], 0
    rr = [r.simulation.robust for r in runs]
    checked, reason, k0 = (np.concatenate([getattr(x, k) for x in rr]) for k in ("checked", "reason", "k0"))
    alarm = np.concatenate([x.alarm for x in rr])
    observed = np.concatenate([x.observed for x in rr])
    dt = rr[0].dt if rr else 0.0
    checked, alarm = checked & valid, alarm & valid
    violated = valid & ~checked
    by_reason = {REASONS[c]: int(((reason == c) & violated).sum()) for c in range(1, len(REASONS))}
    seen = {}
    for k, name in enumerate(ERROR_NAMES):
        col = observed[checked, k]
        seen[name] = float(np.max(col)) if len(col) else None
    k0_checked = k0[checked] * dt
    alarms: list[dict] = []
    count = int(alarm.sum())
    for res, x in zip(runs, rr, strict=True):
        for k in np.flatnonzero(x.alarm & res.valid)[: max(opts.max_alarms - len(alarms), 0)]:
            alarms.append({
                "controller": payload.controller, "controller_index": controller_index, "seed": opts.seed,
                "chunk": res.index, "index_in_chunk": int(k), "run": res.start + int(k), "loop": "EKF",
                "initial_state": dict(zip(state_names(formation.controller(payload.controller)),
                                          map(float, res.states[k]), strict=True)),
                "k0_s": float(x.k0[k] * x.dt),
                "state_at_k0": [float(s) for s in x.state_k0[k]],
                "alarm_t_s": float(x.alarm_step[k] * x.dt),
                "state_at_alarm": [float(s) for s in x.state_at_alarm[k]],
                "final_state": [float(s) for s in res.simulation.final_ekf[k]]
                if res.simulation.final_ekf is not None else None,
                "left_domain": bool(x.left_domain[k]), "left_goal": bool(x.left_goal[k]),
                "missed_goal": bool(x.missed_goal[k]),
                "observed_errors": dict(zip(ERROR_NAMES, map(float, x.observed[k]), strict=True)),
                "reference": res.profiles[int(res.group[k])], "duration": opts.duration})
    summary = {"claim": claim.to_json(), "ekf_runs": int(valid.sum()), "checked": int(checked.sum()),
               "assumption_violations": int(violated.sum()),
               "violations_by_reason": {k: v for k, v in by_reason.items() if v},
               "alarms": count, "warmup_s": opts.robust_warmup,
               "checked_not_in_goal_at_end": int((np.concatenate([x.missed_goal for x in rr]) & checked).sum()),
               "k0_s_max": float(np.max(k0_checked)) if len(k0_checked) else None,
               "observed_errors_max": seen}
    return summary, alarms, count


def score_controller(formation: Formation, payload: ChunkPayload, controller_index: int, runs: Sequence[ChunkRuns],
                     seconds: float = 0.0, executor: str = "") -> ControllerReport:
    """The statistics of one controller's runs (see the module docstring).

    Parameters
    ----------
    formation : Formation
        The formation model.
    payload : ChunkPayload
        What the chunks were run with (controller, region, outer box, setup, options).
    controller_index : int
        The controller's place in the campaign (recorded in the alarms: it keys the random streams).
    runs : sequence of ChunkRuns
        Every chunk's runs, in chunk order.
    seconds, executor
        Wall time and executor of the campaign (recorded, left out of the JSON).

    Returns
    -------
    ControllerReport
    """
    opts, region, outer, setup = payload.options, payload.region, payload.outer, payload.setup
    ctrl = formation.controller(payload.controller)
    states, inside, valid, from_outer = (_cat(runs, k) for k in ("states", "inside", "valid", "from_outer"))
    stayed_i, reached_i, saturated_i = (_sim_cat(runs, k) for k in ("stayed_ideal", "reached_ideal",
                                                                     "saturated_ideal"))
    stayed_e, reached_e, err_e, nonfinite = (_sim_cat(runs, k) for k in ("stayed_ekf", "reached_ekf", "errors_ekf",
                                                                         "nonfinite"))
    alarms, alarm_count = _alarms(formation, payload, controller_index, runs) if region.certified else ([], 0)
    ideal = _rates(inside, valid, stayed_i, reached_i)
    in_valid = inside & valid
    # runs from the region whose command reached a limit: the certificates are for the unsaturated
    # loop unless the input limits were certified too, so these are the runs where that matters
    ideal["inside_saturated"] = float(np.mean(saturated_i[in_valid])) if in_valid.any() else None
    ekf = _rates(inside, valid, stayed_e, reached_e)
    err = err_e[valid & reached_e] if (valid & reached_e).any() else err_e[valid]
    ok_est = (err_e[:, 0] < opts.ekf_tol_v) & (err_e[:, 1] < opts.ekf_tol_w) & \
        (err_e[:, 2] < opts.ekf_tol_heading) & ~nonfinite
    ekf["ekf_success_rate"] = float(np.mean(ok_est[valid])) if valid.any() else None
    ekf_errors = {}
    for k, key in enumerate(("abs_v_error", "abs_w_error", "abs_heading_error_deg")):
        col = err[:, k] * (180 / math.pi if k == 2 else 1.0)
        ekf_errors[key] = {"mean": float(np.mean(col)), "median": float(np.median(col)),
                           "p95": float(np.percentile(col, 95)), "max": float(np.max(col))} if len(col) else {}
    # the outer-box half of the samples is uniform in the outer box, so the empirical basin inside it
    # has volume vol(outer) * P(reach | uniform in outer box); unrealisable states count as misses
    robust, robust_alarms, robust_count = _robust(formation, payload, controller_index, runs, valid)
    frac_outer = float(np.mean((reached_i & valid)[from_outer])) if from_outer.any() else 0.0
    empirical = outer.volume() * frac_outer
    rvol = region.volume()
    sets = {"domain": _region_json(region), "outer": _region_json(outer)}
    if setup is not None:
        sets["goal"] = None if setup.goal is None else _region_json(setup.goal)
        sets["leader_goals"] = {c: _region_json(g) for c, g in setup.leader_goals}
        sets["reference"] = None if setup.reference is None else dataclasses.asdict(setup.reference)
    scatter = {"states": states, "inside": inside, "valid": valid, "reached_i": reached_i, "stayed_i": stayed_i,
               "reached_e": reached_e, "stayed_e": stayed_e, "err_e": err_e}
    return ControllerReport(
        controller=ctrl.name, kind=ctrl.kind, variables=tuple(region.names), region_source=region.source,
        certified=region.certified, region_volume=rvol, outer_volume=outer.volume(), runs=opts.n_runs,
        invalid=int((~valid).sum()), ideal=ideal, ekf=ekf, empirical_volume=empirical,
        volume_ratio=empirical / rvol if rvol > 0 else math.inf, alarms=tuple(alarms), alarm_count=alarm_count,
        ekf_errors=ekf_errors,
        scatter={k: v[: opts.plot_samples] for k, v in scatter.items()} | {"box": region.bounding_box()},
        success_fraction=ideal["inside_stayed_and_reached"], sets=sets, seconds=seconds, executor=executor,
        robust=robust, robust_alarms=tuple(robust_alarms), robust_alarm_count=robust_count)


def montecarlo_result(formation: Formation, opts: MonteCarloOptions, chunk_size: int,
                      reports: Sequence[ControllerReport]) -> MonteCarloResult:
    """The campaign's result: the reports, the options as run (JSON-ready) and the versions."""
    opts_json = {k: v for k, v in vars(opts).items() if k not in {"supervisor", "ekf_options"}}
    opts_json["controllers"] = list(opts.controllers)
    opts_json["chunk_size"] = chunk_size
    return MonteCarloResult(formation.name, opts.seed, opts_json, tuple(reports), versions())
