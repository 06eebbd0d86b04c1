"""The composition check: every controller's domain and goal, every prepares relation, the backchain to
the desired mode, and the switched-stability verdicts, as one frozen report.

Which relations a config *requires*: the certificates (domain and goal) of every controller of the
desired mode and of every leader-following controller of a switching robot's palette, and for each
such controller A of robot k, "A prepares D_k" where D_k is k's controller in the desired mode.
Everything else (reverse relations, AutonNavig, SDoC, the paper's candidate Lyapunov function) is
reported but does not decide the exit code.

AutonNavig has no goal set to prepare another controller's domain with; it has a *reach* certificate
(``nav_reach``: the nearest leader comes into sensing range ``r2`` within a certified time ``T``). Its row is
``reach/<robot>/<controller>`` (margin ``1/T``) and the backchain (:attr:`CompositionReport.reach`) records
the hand-over: in range, the rules select a leader-following controller, whose certified prepares path to
the desired controller follows. Being in range does not place the robot in that controller's certified
domain (an output box around its goal), and the report says so.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from hybrid.formation import Formation
from proofs.certificate import write_certificate
from proofs.verdict import Verdict
from verify.formation.cache import CertificationCache
from verify.formation.domains import ControllerResult, DomainOptions, certify_controllers
from verify.formation.kinds import certifier_of
from verify.formation.kit import contains_goal
from verify.formation.prepares import PreparesOptions, PreparesResult, decide_prepares
from verify.formation.sampled import certify_sampled, row_assumptions, sampled_row
from verify.formation.vertex_scan import single_threaded_blas
from verify.guards_check import GuardReport, check_guards
from verify.run_claim import decide_run, run_to_json, transitions_to_json

__all__ = ["CompositionOptions", "CertificateRow", "CompositionReport", "check_composition", "report_to_json",
           "compare_to_baseline"]


@dataclass(frozen=True)
class CompositionOptions:
    domains: DomainOptions = DomainOptions()
    prepares: PreparesOptions = PreparesOptions()
    switched: bool = True
    seed: int = 0
    #: also certify the sampled, noisy loop (:mod:`verify.formation.sampled`): T* and ``sampled_loop`` per row
    sampled: bool = False
    run: bool = True  # decide the whole-run claim (verify.run_claim) and every transition obligation
    #: processes certifying the controllers of one wave of the cascade at once (same results for any number)
    workers: int = 1
    #: a directory of earlier certifications (:mod:`verify.formation.cache`): loaded and re-checked when the
    #: config, the options, the code and the packages are the same; None: always search
    cache_dir: str | None = None


@dataclass(frozen=True)
class CertificateRow:
    """One line of the certificate table: a stable id, its verdict and a bigger-is-better margin."""

    id: str
    verdict: str
    margin: float | None
    required: bool
    detail: str = ""


@dataclass(frozen=True)
class CompositionReport:
    config: str
    guards: GuardReport
    controllers: dict[str, ControllerResult]
    prepares: tuple[PreparesResult, ...]
    required_pairs: tuple[tuple[str, str, str], ...]
    paths: dict[str, dict[str, tuple[str, ...] | None]]
    switched: dict
    rows: tuple[CertificateRow, ...]
    timings: dict[str, float] = field(default_factory=dict)
    #: robot -> the AutonNavig reach step of the backchain (see the module docstring)
    reach: dict[str, dict] = field(default_factory=dict)
    #: controller -> its JSON extras: ``assumptions``, ``t_star`` and ``sampled_loop`` (:mod:`verify.formation.sampled`)
    loops: dict[str, dict] = field(default_factory=dict)
    #: the whole-run claim (initial set, transitions, progress, separation), or None when not asked for
    run: object = None
    #: how the controllers' certifications were obtained (:class:`verify.formation.cache.CacheUse`), None: no cache
    cache: object = None

    @property
    def ok(self) -> bool:
        return all(r.verdict == "CERTIFIED" for r in self.rows if r.required)


def _follows(ctrl) -> bool:
    return certifier_of(ctrl).pose_domain


def _required(formation: Formation) -> tuple[set[str], list[tuple[str, str, str]]]:
    desired = formation.mode(formation.desired_mode)
    controllers = {c for _, c in desired.assignment if _follows(formation.controller(c))}
    pairs = []
    for robot, target in desired.assignment:
        if not formation.rules_of(robot):
            continue
        for ctrl in formation.palette(robot):
            if ctrl.name != target and _follows(ctrl):
                controllers.add(ctrl.name)
                pairs.append((robot, ctrl.name, target))
    return controllers, pairs


def _backchain(formation: Formation, prepares: tuple[PreparesResult, ...]) -> dict:
    """For each robot and controller, a certified prepares path to the desired controller (or None)."""
    desired = formation.mode(formation.desired_mode)
    out: dict[str, dict[str, tuple[str, ...] | None]] = {}
    for robot, target in desired.assignment:
        edges = {}
        for p in prepares:
            if p.robot == robot and p.verdict is Verdict.CERTIFIED:
                edges.setdefault(p.source, []).append(p.target)
        paths: dict[str, tuple[str, ...] | None] = {target: (target,)}
        frontier = [target]
        while frontier:
            nxt = []
            for node in frontier:
                for src, tgts in edges.items():
                    if node in tgts and src not in paths:
                        paths[src] = (src, *paths[node])
                        nxt.append(src)
            frontier = nxt
        out[robot] = {c.name: paths.get(c.name) for c in formation.palette(robot)}
    return out


def check_composition(formation: Formation, options: CompositionOptions | None = None, progress=None, *legacy,
                      config: str | None = None) -> CompositionReport:
    """Certify a formation's controllers, decide its prepares relations, backchain, test the switched system.

    Parameters
    ----------
    formation : hybrid.formation.Formation
        A loaded config (:func:`hybrid.config.load_config`).
    options : CompositionOptions, optional
        Domain, prepares and switched-stability options and the falsification seed (default
        ``CompositionOptions()``). The older form ``check_composition(formation, "file.yaml", options,
        progress)`` (the config's path second) is still accepted.
    progress : callable, optional
        Called with one message per step (``progress("deciding SB13 prepares S13S23")``).
    config : str, optional
        The name recorded in the report (default: the file the formation was loaded from).

    Returns
    -------
    CompositionReport
        Frozen; :attr:`CompositionReport.ok` is True when every required certificate is CERTIFIED.
        Every CERTIFIED verdict in it comes from :func:`proofs.checker.check_certificate`.

    Notes
    -----
    Runs with numpy's BLAS on one thread (:func:`verify.formation.vertex_scan.single_threaded_blas`): its
    products are small and many, and OpenBLAS's threads cost more than they save.

    Examples
    --------
    >>> from hybrid.config import load_config
    >>> formation = load_config("examples/sbc_experiment.yaml")
    >>> report = check_composition(formation, CompositionOptions(switched=False))  # doctest: +SKIP
    >>> report.ok  # doctest: +SKIP
    True
    """
    if isinstance(options, str | Path):  # the older form: (formation, config_path, options, progress)
        config = str(options)
        options, progress = progress, (legacy[0] if legacy else None)
    elif legacy:
        raise TypeError("check_composition takes (formation, options, progress)")
    options = CompositionOptions() if options is None else options
    if config is None:
        config = str(formation.source) if formation.source is not None else formation.name
    say = progress or (lambda msg: None)
    with single_threaded_blas():  # every stage is small numpy products (see the function's docstring)
        return _check(formation, options, say, config)


def _check(formation: Formation, options: CompositionOptions, say, config: str) -> CompositionReport:
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    say("checking the switching rules (z3)")
    guards = check_guards(formation)
    timings["guards"] = time.perf_counter() - t0

    t1 = time.perf_counter()
    cache = None
    if options.cache_dir is None:
        found = certify_controllers(formation, options.domains, progress=say, workers=options.workers)
    else:
        found, cache = CertificationCache(options.cache_dir).certify(
            formation, options.domains,
            lambda: certify_controllers(formation, options.domains, progress=say, workers=options.workers), say)
    controllers = _goal_inside_domain(found)
    timings["controllers"] = time.perf_counter() - t1
    loops = _loops(formation, controllers, options, say, timings)

    t2 = time.perf_counter()
    required_ctrl, required_pairs = _required(formation)
    prepares = []
    for robot in formation.followers:
        palette = [c.name for c in formation.palette(robot)]
        if len(palette) < 2:
            continue
        for a in palette:
            for b in palette:
                if a != b:
                    say(f"deciding {a} prepares {b}")
                    prepares.append(decide_prepares(formation, robot, a, b, controllers, options.prepares))
    prepares = tuple(prepares)
    timings["prepares"] = time.perf_counter() - t2

    switched = {}
    if options.switched and len(formation.modes) > 1:  # a single mode never switches
        t3 = time.perf_counter()
        say("switched stability: the paper's candidate (18), common Lyapunov function, dwell time")
        switched = _switched(formation, options.seed)
        timings["switched"] = time.perf_counter() - t3

    rows = []
    for name, r in controllers.items():
        req = name in required_ctrl
        dom_margin = r.domain.e_l if r.domain else None
        goal_margin = (math.pi - r.goal.e_theta_bound) if r.goal else None
        if certifier_of(r.kind).reaches and r.goal is not None:
            goal_margin = r.goal.e_l  # its goal is "nearest leader within this range", any heading
        verdict = r.verdict.name
        rows.append(CertificateRow(f"controller/{name}/domain", verdict if r.domain else _not(verdict), dom_margin,
                                   req, r.reason))
        rows.append(CertificateRow(f"controller/{name}/goal", verdict if r.goal else _not(verdict), goal_margin, req,
                                   r.reason))
    for name, r in controllers.items():
        summary = getattr(r, "reach", None)
        if certifier_of(r.kind).reaches:
            ok = r.verdict is Verdict.CERTIFIED and summary is not None
            rows.append(CertificateRow(f"reach/{r.robot}/{name}", r.verdict.name,
                                       1.0 / summary.time if ok and summary.time > 0 else None, False, r.reason))
    pair_set = set(required_pairs)
    for p in prepares:
        rows.append(CertificateRow(f"prepares/{p.robot}/{p.source}>{p.target}", p.verdict.name, p.margin,
                                   (p.robot, p.source, p.target) in pair_set, p.reason))
    paths = _backchain(formation, prepares)
    run = None
    if options.run:
        t4 = time.perf_counter()
        say("the whole run: initial set, transitions, progress, separation")
        run = decide_run(formation, controllers, prepares, paths, progress=say)
        timings["run"] = time.perf_counter() - t4
        for t in run.transitions:
            rows.append(CertificateRow(f"transition/{t.robot}/{t.source}>{t.target}", t.verdict.name, None, False,
                                       t.reason))
        rows.append(CertificateRow("run", run.verdict.name, None, False, run.reason))
    timings["total"] = time.perf_counter() - t0
    return CompositionReport(config, guards, controllers, prepares, tuple(required_pairs), paths, switched,
                             tuple(rows), timings, _reach_steps(formation, controllers, paths), loops,
                             run, cache)


def _loops(formation: Formation, controllers: dict, options: CompositionOptions, say, timings: dict) -> dict:
    """Each row's stated assumptions, and (``options.sampled``) its sampled-loop verdict and T*."""
    t = time.perf_counter()
    sampled = certify_sampled(formation, controllers, progress=say) if options.sampled else {}
    if options.sampled:
        timings["sampled"] = time.perf_counter() - t
    return {name: {"assumptions": row_assumptions(formation, r, options.domains.check_input_limits),
                   **(sampled_row(formation, sampled.get(name)) if options.sampled else {})}
            for name, r in controllers.items()}


def _goal_inside_domain(results: dict[str, ControllerResult]) -> dict[str, ControllerResult]:
    """A leader-following domain that does not contain its own goal is not a certified domain (downgraded)."""
    out = {}
    for name, r in results.items():
        if certifier_of(r.kind).pose_domain and r.verdict is Verdict.CERTIFIED and not contains_goal(r.domain, r.goal):
            why = (f"the domain (|e_l| <= {r.domain.e_l:.3g}) does not contain the goal (|e_l| <= {r.goal.e_l:.3g}):"
                   f" not a certified domain" if r.domain and r.goal else "domain or goal missing")
            r = dataclasses.replace(r, verdict=Verdict.INCONCLUSIVE, reason=why, domain=None)
        out[name] = r
    return out


def _reach_steps(formation: Formation, controllers: dict[str, ControllerResult], paths: dict) -> dict[str, dict]:
    """The AutonNavig step of each robot's backchain: reach range (certified or not), then hand over.

    A robot out of range of every leader runs AutonNavig; the reach certificate brings the nearest leader
    within ``r2`` by time ``T``; the rules then select one of the leader-following controllers, each with
    its certified prepares path (or None) to the desired controller.
    """
    out: dict[str, dict] = {}
    for robot in formation.followers:
        for ctrl in formation.palette(robot):
            if not certifier_of(ctrl).reaches or ctrl.name not in controllers:
                continue
            r = controllers[ctrl.name]
            summary = getattr(r, "reach", None)
            certified = r.verdict is Verdict.CERTIFIED and summary is not None
            handover = {}
            for other in formation.palette(robot):
                if other.name == ctrl.name or not other.leaders:
                    continue
                path = paths.get(robot, {}).get(other.name)
                res = controllers.get(other.name)
                dom = res.domain if res is not None else None
                handover[other.name] = {
                    "path": list(path) if path else None,
                    "domain_reached": False,
                    "why": ("being in range does not imply its certified domain" + (
                        f" (|e_l| <= {dom.e_l:.3g})" if dom is not None else " (none certified)")),
                }
            out[robot] = {
                "controller": ctrl.name, "verdict": r.verdict.name,
                "goal": f"nearest leader within r2 = {formation.sensors.r2:g}",
                "time": summary.time if certified else None,
                "from": (f"distance <= {summary.r_max:g}, bearings {'<' if summary.spread else '<='} "
                         f"{math.degrees(summary.top):.1f} deg"
                         if certified else None),
                "witness": summary.witness if summary is not None else None,
                "handover": handover, "reason": r.reason,
            }
    return out


def _not(verdict: str) -> str:
    return "INCONCLUSIVE" if verdict == "CERTIFIED" else verdict


def _switched(formation: Formation, seed: int) -> dict:
    """The switched-stability verdicts (findings about the paper; they never decide the exit code)."""
    try:
        from verify.formation import switched as sw
    except ImportError as exc:  # pragma: no cover - the module ships with formcert
        return {"error": str(exc)}
    out: dict = {}
    for name, fn in (("candidate_18", lambda: sw.test_candidate_18(formation, options=sw.SearchOptions(seed=seed))),
                     ("common_lyapunov", lambda: sw.common_lyapunov_search(formation)),
                     ("dwell_time", lambda: sw.dwell_time(formation))):
        try:
            out[name] = sw.to_json(fn())
        except (ValueError, LookupError, NotImplementedError) as exc:
            out[name] = {"verdict": "INCONCLUSIVE", "reason": f"not applicable to this config: {exc}"}
    return out


def _region_json(region):
    if region is None:
        return None
    out = {"e_l": region.e_l, "e_psi_deg": math.degrees(region.e_psi), "rho": region.rho,
           "e_theta_deg": math.degrees(region.e_theta_bound)}
    if getattr(region, "side", None) is not None:  # SSC: the sign of the determinant is part of the region
        out["side"] = region.side
        out["det_sign"] = region.det_sign
    return out


def _extra_json(r: ControllerResult) -> dict:
    """The reach numbers of AutonNavig and the distance-to-obstacle half-widths of SDoC, when certified."""
    out = {}
    if getattr(r, "reach", None) is not None:
        out["reach"] = dataclasses.asdict(r.reach)
    if getattr(r, "geometry", None) is not None:
        out["sdoc"] = {"e_delta_domain": r.e_delta_domain, "e_delta_goal": r.e_delta_goal,
                       "geometry": dataclasses.asdict(r.geometry)}
    return out


def report_to_json(report: CompositionReport, certificate_files: dict[str, str] | None = None) -> dict:
    files = certificate_files or {}
    return {
        "config": report.config,
        "verdict": "CERTIFIED" if report.ok else "NOT CERTIFIED",
        "guards": {"ok": report.guards.ok, "issues": [
            {"kind": i.kind, "robot": i.robot, "rules": list(i.rules), "witness": i.witness, "detail": i.detail}
            for i in report.guards.issues]},
        "controllers": [{
            "name": r.controller, "robot": r.robot, "kind": r.kind, "verdict": r.verdict.name, "reason": r.reason,
            "domain": _region_json(r.domain), "goal": _region_json(r.goal),
            "envelope": None if r.envelope is None else {"v_lo": float(r.envelope.v_lo), "v_hi": float(r.envelope.v_hi),
                                                           "w": float(r.envelope.w)},
            "worst_case": {k: {"inner_deg": math.degrees(s.inner), "outer_deg": math.degrees(s.outer)}
                           for k, s in r.scans.items()},
            "certificates": {n: files.get(f"{r.controller}/{n}") for n, _ in r.certificates},
            **_extra_json(r), **report.loops.get(r.controller, {}),
            "seconds": r.seconds} for r in report.controllers.values()],
        "prepares": [{
            "robot": p.robot, "source": p.source, "target": p.target, "verdict": p.verdict.name,
            "required": (p.robot, p.source, p.target) in set(report.required_pairs), "reason": p.reason,
            "margin": p.margin, "witness": p.witness, "leaves": p.leaves, "seconds": p.seconds,
            "certificate": files.get(f"prepares/{p.robot}/{p.source}>{p.target}")} for p in report.prepares],
        "paths": {robot: {c: (list(p) if p else None) for c, p in m.items()} for robot, m in report.paths.items()},
        "reach": {robot: {**step, "certificate": files.get(f"{step['controller']}/reach")}
                  for robot, step in report.reach.items()},
        **_run_json(report, files),
        "switched": report.switched,
        "certificates": [{"id": r.id, "verdict": r.verdict, "margin": r.margin, "required": r.required,
                          "files": _row_files(r.id, files)} for r in report.rows],
        "timings": report.timings,
        "certification_cache": None if report.cache is None else report.cache.to_json(),
    }


def _row_files(row_id: str, files: dict[str, str]) -> list[str]:
    """The certificate files behind a row (a controller row: all of that controller's)."""
    head, _, rest = row_id.partition("/")
    if head == "controller":
        name = rest.split("/")[0]
        return [p for k, p in files.items() if k.startswith(f"{name}/")]
    if head == "reach":
        return [p for k, p in files.items() if k == f"{rest.split('/')[-1]}/reach"]
    return [files[row_id]] if row_id in files else []


def _run_json(report: CompositionReport, files: dict[str, str]) -> dict:
    if report.run is None:
        return {}
    return {"run": run_to_json(report.run, files), "transitions": transitions_to_json(report.run, files)}


def write_certificates(report: CompositionReport, directory: str | Path) -> dict[str, str]:
    """Write every certificate as JSON; returns id -> file path."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    out = {}
    for r in report.controllers.values():
        for name, cert in r.certificates:
            if cert is None:
                continue
            path = directory / f"{r.controller}.{name}.json"
            write_certificate(cert, path)
            out[f"{r.controller}/{name}"] = str(path)
    for p in report.prepares:
        if p.certificate is not None:
            path = directory / f"prepares.{p.robot}.{p.source}.{p.target}.json"
            write_certificate(p.certificate, path)
            out[f"prepares/{p.robot}/{p.source}>{p.target}"] = str(path)
    if report.run is not None:
        for t in report.run.transitions:
            if t.certificate is not None:
                path = directory / f"transition.{t.robot}.{t.source}.{t.target}.json"
                write_certificate(t.certificate, path)
                out[f"transition/{t.robot}/{t.source}>{t.target}"] = str(path)
        for step in report.run.steps:
            if step.certificate is not None and step.id not in out:
                path = directory / ("run." + step.id.replace("/", ".").replace(">", ".").replace(":", "_") + ".json")
                write_certificate(step.certificate, path)
                out[step.id] = str(path)
    return out


def compare_to_baseline(report: CompositionReport, baseline: dict) -> list[str]:
    """Each certificate the baseline has CERTIFIED that is not now, or whose margin shrank too much."""
    tolerance = float(baseline.get("tolerance", 0.05))
    now = {r.id: r for r in report.rows}
    lost = []
    for row in baseline.get("certificates", []):
        if row.get("verdict") != "CERTIFIED":
            continue
        cur = now.get(row["id"])
        if cur is None or cur.verdict != "CERTIFIED":
            lost.append(f"{row['id']}: was CERTIFIED, now {cur.verdict if cur else 'missing'}")
            continue
        old = row.get("margin")
        if old is not None and cur.margin is not None and old > 0 and cur.margin < old * (1 - tolerance):
            lost.append(f"{row['id']}: margin shrank from {old:.6g} to {cur.margin:.6g} (tolerance {tolerance:.0%})")
    return lost
