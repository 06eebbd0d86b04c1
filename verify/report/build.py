"""Run every computation the report shows, once (see :mod:`verify.report`)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from hybrid.formation import Formation

__all__ = ["ReportOptions", "ReportData", "build_report", "report_json"]


@dataclass(frozen=True)
class ReportOptions:
    """What the report computes.

    Attributes
    ----------
    check_input_limits : bool
        Certify the saturated robots (the default of ``verify check-composition``).
    bounds : bool
        Compute the Theorem 2.1/2.2 bounds (``verify bounds``).
    simulate : bool
        Simulate the config (camera model and EKF in the loop).
    simulation_duration : float or None
        Simulated seconds (None: the config's).
    montecarlo_runs : int
        Monte Carlo runs per SBC/SSC controller on its certified domain (0: none; kept small).
    montecarlo_duration : float
        Simulated seconds per Monte Carlo run.
    seed : int or None
        Seed of the falsification searches, the simulation and the Monte Carlo (None: the config's).
    sampled : bool
        Also certify the sampled, noisy loop at the config's camera rate (T* per controller), as
        ``verify check-composition`` does by default.
    """

    check_input_limits: bool = True
    bounds: bool = True
    simulate: bool = True
    simulation_duration: float | None = None
    montecarlo_runs: int = 40
    montecarlo_duration: float = 15.0
    seed: int | None = None
    sampled: bool = True


@dataclass(frozen=True)
class ReportData:
    """Everything the report shows, and how it was produced (options, seed, versions, timings)."""

    config: str
    formation: Formation
    options: ReportOptions
    seed: int
    composition: object  # verify.composition.CompositionReport
    bounds: tuple = ()  # verify.bounds.BoundRow
    simulation: object | None = None  # sim.batch.SimulationResult
    simulation_summary: dict | None = None
    montecarlo: object | None = None  # verify.crosscheck.montecarlo result
    montecarlo_notes: tuple[str, ...] = ()
    versions: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)


def build_report(formation: Formation, options: ReportOptions = ReportOptions(), progress=None,
                 config: str | None = None) -> ReportData:
    """Run the composition check, the bounds, a simulation and a small Monte Carlo for one config.

    Parameters
    ----------
    formation : hybrid.formation.Formation
        A loaded config.
    options : ReportOptions, optional
    progress : callable, optional
        Called with one message per step.
    config : str, optional
        The config's name in the report (default: the file it was loaded from).

    Returns
    -------
    ReportData
    """
    from hybrid.provenance import versions
    from verify.composition import CompositionOptions, check_composition
    from verify.formation.domains import DomainOptions

    say = progress or (lambda msg: None)
    config = config or (str(formation.source) if formation.source is not None else formation.name)
    seed = formation.seed if options.seed is None else options.seed
    timings = {}
    t0 = time.perf_counter()
    say("composition check")
    comp = check_composition(formation, CompositionOptions(
        domains=DomainOptions(check_input_limits=options.check_input_limits),
        switched=len(formation.modes) > 1, seed=seed, sampled=options.sampled), progress=say, config=config)
    timings["composition"] = time.perf_counter() - t0
    bounds = ()
    if options.bounds:
        from verify.bounds import controller_bounds

        t = time.perf_counter()
        say("Theorem 2.1/2.2 bounds")
        bounds = tuple(controller_bounds(formation, progress=say))
        timings["bounds"] = time.perf_counter() - t
    sim_result = sim_summary = None
    if options.simulate:
        from sim.batch import SimulationOptions, simulate
        from sim.metrics import summary

        t = time.perf_counter()
        say(f"simulation (seed {seed})")
        sim_result = simulate(formation, SimulationOptions(seed=seed, duration=options.simulation_duration))
        sim_summary = summary(sim_result, formation)
        timings["simulation"] = time.perf_counter() - t
    mc, notes = None, ()
    if options.montecarlo_runs >= 2:
        mc, notes = _montecarlo(formation, comp, options, seed, say)
        timings["montecarlo"] = sum(r.seconds for r in mc.reports) if mc is not None else 0.0
    timings["total"] = time.perf_counter() - t0
    return ReportData(config, formation, options, seed, comp, bounds, sim_result, sim_summary, mc, tuple(notes),
                      versions(), timings)


def _montecarlo(formation, comp, options: ReportOptions, seed: int, say):
    from sim.montecarlo import MonteCarloOptions
    from verify.campaign import InProcessExecutor
    from verify.crosscheck.certified_regions import certified_campaign, sets_from_results
    from verify.crosscheck.montecarlo import run_montecarlo

    certified = sets_from_results(comp.controllers, "this report's composition check")
    regions, setups, notes = certified_campaign(formation, certified)
    if not regions:
        return None, [*notes, "no certified SBC/SSC domain: no Monte Carlo cross-check"]
    say(f"Monte Carlo: {options.montecarlo_runs} runs per controller (seed {seed})")
    mc_options = MonteCarloOptions(n_runs=options.montecarlo_runs, seed=seed, duration=options.montecarlo_duration,
                                   outer="validity", progress=False)
    with InProcessExecutor() as executor:
        result = run_montecarlo(formation, mc_options, regions, setups, executor)
    return result, notes


def _deg(x):
    return None if x is None else math.degrees(x)


def report_json(data: ReportData, certificate_files: dict[str, str] | None = None) -> dict:
    """The verdicts of every table of the report (what the page shows), as JSON-ready data."""
    comp = data.composition
    files = certificate_files or {}
    required = set(comp.required_pairs)
    out = {
        "config": data.config, "formation": data.formation.name, "seed": data.seed,
        "composition": "CERTIFIED" if comp.ok else "NOT CERTIFIED",
        "controllers": [{
            "controller": r.controller, "robot": r.robot, "kind": r.kind, "verdict": r.verdict.name,
            "reason": r.reason,
            "domain": None if r.domain is None else {"e_l": r.domain.e_l, "e_psi_deg": _deg(r.domain.e_psi),
                                                     "e_theta_deg": _deg(r.domain.e_theta_bound)},
            "goal": None if r.goal is None else {"e_l": r.goal.e_l, "e_psi_deg": _deg(r.goal.e_psi),
                                                 "e_theta_deg": _deg(r.goal.e_theta_bound)},
            "certificates": {n: files.get(f"{r.controller}/{n}") for n, _ in r.certificates},
            # what the row assumes, and (with ReportOptions.sampled) the sampled loop's verdict and T*
            **{k: v for k, v in comp.loops.get(r.controller, {}).items()
               if k in ("assumptions", "t_star", "sampled_loop")},
        } for r in comp.controllers.values()],
        "prepares": [{
            "robot": p.robot, "source": p.source, "target": p.target, "verdict": p.verdict.name,
            "required": (p.robot, p.source, p.target) in required, "margin": p.margin, "reason": p.reason,
            "witness": p.witness, "certificate": files.get(f"prepares/{p.robot}/{p.source}>{p.target}"),
        } for p in comp.prepares],
        "paths": {robot: {c: (list(p) if p else None) for c, p in m.items()} for robot, m in comp.paths.items()},
        "switched": comp.switched,
        "bounds": [{"controller": b.controller, "kind": b.kind, "verdict": b.verdict.name,
                    "e_theta_bound_deg": b.e_theta_bound_deg, "worst_found_deg": b.worst_found_deg,
                    "admissible_c": b.admissible_c, "paper_c": b.paper_c, "holds": b.holds,
                    "condition": b.condition} for b in data.bounds],
        "simulation": data.simulation_summary,
        "montecarlo": None if data.montecarlo is None else {
            "alarm_count": data.montecarlo.alarm_count, "notes": list(data.montecarlo_notes),
            "controllers": [{"controller": r.controller, "runs": r.runs, "certified": r.certified,
                             "alarms": len(r.alarms), "volume_ratio": r.volume_ratio,
                             "ideal": r.ideal, "ekf": r.ekf} for r in data.montecarlo.reports]},
        "options": vars(data.options) if not hasattr(data.options, "__dataclass_fields__") else {
            k: getattr(data.options, k) for k in data.options.__dataclass_fields__},
        "versions": data.versions, "timings": data.timings,
    }
    return out


def config_text(data: ReportData) -> str | None:
    """The config file's text, when the formation was loaded from a file."""
    src = data.formation.source
    try:
        return Path(src).read_text(encoding="utf-8") if src is not None else None
    except OSError:
        return None
