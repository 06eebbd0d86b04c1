"""Monte Carlo regions from certified domains and goals (``verify check-composition``).

``verify check-composition`` certifies, for every controller, a **domain** (invariant) and a
**goal** (attracting) in controller coordinates:

* SBC: :math:`\\{|l - l^d| \\le E_l, |\\psi - \\psi^d| \\le E_\\psi, |e_\\theta| \\le E_\\theta\\}`;
* SSC: :math:`\\{|l_{ik} - l_{ik}^d| \\le E_l, |l_{jk} - l_{jk}^d| \\le E_l, |e_\\theta| \\le E_\\theta\\}`
  (:math:`e_\\theta` with respect to the first leader),

with :math:`e_\\theta = \\theta_{leader} - \\theta_{follower}`. Both are boxes in the coordinates the
Monte Carlo engine samples (:func:`sim.montecarlo.state_names`), so they become
:class:`sim.regions.BoxRegion` objects. The certificates assume (cascade) that every leader sits
in its own goal and that the reference robot's inputs satisfy ``v in [V_min, V_max]``,
``|w| <= W_max`` (``formation.assumptions``): :func:`certified_campaign` turns both assumptions
into a :class:`sim.montecarlo.ControllerSetup` per controller (leaders drawn in their goals, inputs
drawn inside the bounds), so that a run that starts in a certified domain and does not reach the
certified goal is a genuine soundness alarm.

Beside them, ``check-composition`` certifies each SBC for the sampled loop the robots run (zero-order hold
at the camera rate, the estimation errors of ``assumptions.estimation``; :mod:`verify.formation.sampled`).
Where that certificate is CERTIFIED, :func:`certified_campaign` hands it to the engine as a
:class:`sim.robust_check.RobustClaim` (its domain, robust goal, period, error bounds, the leader's input
envelope and the reference's change per period), against which every run with the EKF in the loop is checked:
inside its assumptions, a run that leaves the domain or misses the robust goal is a soundness alarm.

Sources: a ``check-composition --json`` report (:func:`load_composition`) or an in-process
certification (:func:`certify_in_process`, :func:`sets_from_results`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hybrid.errors import InputError
from hybrid.formation import Formation
from sim.kinds import sampled_kinds
from sim.montecarlo import ControllerSetup, ReferenceInputs, sampled_kind, state_names
from sim.regions import BoxRegion
from sim.robust_check import RobustClaim
from verify.formation.cache import CertificationCache
from verify.formation.domains import DomainOptions, certify_controllers
from verify.formation.sampled import certify_sampled

__all__ = ["CompositionFileError", "CertifiedSets", "SampledSets", "load_composition", "sets_from_results",
           "certify_in_process", "domain_region", "goal_region", "widened", "reference_inputs",
           "certified_campaign", "robust_claim"]


class CompositionFileError(InputError):
    """A ``check-composition`` JSON report is unreadable, malformed or does not match the config."""


@dataclass(frozen=True)
class SampledSets:
    """One controller's sampled-loop certificate (``sampled_loop`` of a composition row; angles in radians).

    Attributes
    ----------
    verdict, reason : str
        Its verdict at the config's period and, when not CERTIFIED, why.
    domain, goal : tuple of float or None
        ``(e_l, e_psi, e_theta)`` of the invariant domain and the robust goal.
    period : float or None
        The sample period [s].
    errors : tuple of float
        Bounds on the range, bearing, relative-heading, leader speed and turn-rate errors [m, rad, rad, m/s, rad/s].
    reference_change : tuple of float
        ``(dv, dw)``: the reference's change per period the certificate allows.
    leader : str or None
        The leader robot, and ``leader_envelope`` ``(v_lo, v_hi, w)`` its inputs are assumed in (None: unknown).
    """

    verdict: str
    reason: str = ""
    domain: tuple[float, float, float] | None = None
    goal: tuple[float, float, float] | None = None
    period: float | None = None
    errors: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    reference_change: tuple[float, float] = (0.0, 0.0)
    leader: str | None = None
    leader_envelope: tuple[float, float, float] | None = None

    @property
    def certified(self) -> bool:
        """CERTIFIED with a domain, a goal, a period and a leader envelope (everything a check needs)."""
        return (self.verdict == "CERTIFIED" and self.domain is not None and self.goal is not None
                and self.period is not None and self.leader_envelope is not None)


@dataclass(frozen=True)
class CertifiedSets:
    """One controller's certified domain and goal half-widths (angles in radians).

    Attributes
    ----------
    controller, robot, kind, verdict : str
        As in the composition report (``verdict`` is ``CERTIFIED``, ``REFUTED`` or ``INCONCLUSIVE``).
    domain, goal : tuple of float or None
        ``(e_l, e_psi, e_theta)``: output half-widths and orientation bound; None when not certified.
    source : str
        Where the sets come from (a report file or ``in-process certification``).
    sampled : SampledSets or None
        The sampled-loop certificate (None: not analysed).
    """

    controller: str
    robot: str
    kind: str
    verdict: str
    domain: tuple[float, float, float] | None
    goal: tuple[float, float, float] | None
    source: str
    sampled: SampledSets | None = None

    @property
    def certified(self) -> bool:
        """True when the verdict is CERTIFIED and both sets are known."""
        return self.verdict == "CERTIFIED" and self.domain is not None and self.goal is not None


def _sets_of(region_json: dict | None, where: str) -> tuple[float, float, float] | None:
    if region_json is None:
        return None
    try:
        e_l = float(region_json["e_l"])
        e_psi = math.radians(float(region_json["e_psi_deg"]))
        e_theta = math.radians(float(region_json["e_theta_deg"]))
    except KeyError as exc:
        raise CompositionFileError(f"{where}: missing key {exc}") from None
    except (TypeError, ValueError) as exc:
        raise CompositionFileError(f"{where}: {' '.join(str(exc).split())}") from None
    if not all(math.isfinite(x) and x >= 0 for x in (e_l, e_psi, e_theta)):
        raise CompositionFileError(f"{where}: half-widths must be finite and non-negative")
    return e_l, e_psi, e_theta


def _number(block: dict, key: str, where: str, default=None) -> float:
    value = block.get(key, default)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise CompositionFileError(f"{where}: key '{key}': not a number ({value!r})") from None
    if not (math.isfinite(x) and x >= 0):
        raise CompositionFileError(f"{where}: key '{key}': must be finite and non-negative")
    return x


def _sampled_of(block, where: str) -> SampledSets | None:
    """A row's ``sampled_loop`` block (None when the row has none)."""
    if block is None:
        return None
    if not isinstance(block, dict):
        raise CompositionFileError(f"{where}: not an object")
    verdict = str(block.get("verdict", "INCONCLUSIVE"))
    reason = str(block.get("reason") or "")
    a = block.get("assumptions")
    if not isinstance(a, dict):
        return SampledSets(verdict, reason or "no assumptions recorded")
    aw = f"{where}.assumptions"
    period = _number(a, "sample_period_s", aw) if a.get("sample_period_s") is not None else None
    errors = (_number(a, "range_error_m", aw, 0.0), math.radians(_number(a, "bearing_error_deg", aw, 0.0)),
              math.radians(_number(a, "heading_error_deg", aw, 0.0)), _number(a, "leader_v_error_m_s", aw, 0.0),
              _number(a, "leader_w_error_rad_s", aw, 0.0))
    change = a.get("reference_change_per_period") or [0.0, 0.0]
    if not (isinstance(change, list) and len(change) == 2):
        raise CompositionFileError(f"{aw}: key 'reference_change_per_period': expected [dv, dw]")
    ref = (_number({"dv": change[0]}, "dv", aw), _number({"dw": change[1]}, "dw", aw))
    env = block.get("leader_envelope")
    leader, envelope = None, None
    if isinstance(env, dict):
        ew = f"{where}.leader_envelope"
        leader = str(env.get("robot"))
        try:
            envelope = (float(env["v_lo"]), _number(env, "v_hi", ew), _number(env, "w", ew))
        except (KeyError, TypeError, ValueError):
            raise CompositionFileError(f"{ew}: expected numbers v_lo, v_hi, w") from None
    return SampledSets(verdict, reason, _sets_of(block.get("domain"), f"{where}.domain"),
                       _sets_of(block.get("goal"), f"{where}.goal"), period, errors, ref, leader, envelope)


def load_composition(path: str | Path, formation: Formation | None = None) -> dict[str, CertifiedSets]:
    """Certified sets of every controller of a ``verify check-composition --json`` report.

    Parameters
    ----------
    path : str or Path
        The JSON report.
    formation : Formation, optional
        When given, every controller of the report must exist in it with the same robot and kind.

    Returns
    -------
    dict of str to CertifiedSets

    Raises
    ------
    CompositionFileError
        If the file is missing, not JSON, malformed, or does not match ``formation``.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise CompositionFileError(f"{path}: file not found") from None
    except (OSError, ValueError) as exc:
        raise CompositionFileError(f"{path}: not readable JSON: {' '.join(str(exc).split())}") from None
    if not isinstance(data, dict) or not isinstance(data.get("controllers"), list):
        raise CompositionFileError(f"{path}: key 'controllers': missing (not a check-composition report)")
    out: dict[str, CertifiedSets] = {}
    for k, entry in enumerate(data["controllers"]):
        where = f"{path}: controllers[{k}]"
        if not isinstance(entry, dict):
            raise CompositionFileError(f"{where}: not an object")
        try:
            name, robot, kind, verdict = (str(entry[key]) for key in ("name", "robot", "kind", "verdict"))
        except KeyError as exc:
            raise CompositionFileError(f"{where}: missing key {exc}") from None
        if formation is not None:
            try:
                ctrl = formation.controller(name)
            except KeyError:
                raise CompositionFileError(f"{where}: no controller '{name}' in {formation.name} "
                                           f"(report made for another config?)") from None
            if ctrl.robot != robot or ctrl.kind != kind:
                raise CompositionFileError(f"{where}: '{name}' is {kind} of {robot} in the report but {ctrl.kind} "
                                           f"of {ctrl.robot} in {formation.name}")
        out[name] = CertifiedSets(name, robot, kind, verdict, _sets_of(entry.get("domain"), f"{where}.domain"),
                                  _sets_of(entry.get("goal"), f"{where}.goal"), str(path),
                                  _sampled_of(entry.get("sampled_loop"), f"{where}.sampled_loop"))
    return out


def _sampled_from_result(res) -> SampledSets:
    """:class:`SampledSets` from a :class:`verify.formation.sampled.SampledResult` (its JSON, so both sources agree)."""
    block = res.to_json()
    block["assumptions"] = res.assumptions.to_json()
    return _sampled_of(block, f"sampled loop of {res.controller}")


def sets_from_results(results: dict, source: str = "in-process certification",
                      sampled: dict | None = None) -> dict[str, CertifiedSets]:
    """Certified sets from :func:`verify.formation.domains.certify_controllers` results (and, when given,
    :func:`verify.formation.sampled.certify_sampled` results)."""
    out = {}
    sampled = sampled or {}
    for name, r in results.items():
        def triple(region):
            return None if region is None else (float(region.e_l), float(region.e_psi), float(region.e_theta_bound))

        s = sampled.get(name)
        out[name] = CertifiedSets(name, r.robot, r.kind, r.verdict.name, triple(r.domain), triple(r.goal), source,
                                  None if s is None else _sampled_from_result(s))
    return out


def certify_in_process(formation: Formation, progress: Callable[[str], None] | None = None,
                       sampled: bool = True, cache_dir: str | None = None) -> dict[str, CertifiedSets]:
    """Certify every controller's domain and goal now (seconds for the three-robot example), and with
    ``sampled`` each SBC's sampled-loop certificate; with ``cache_dir`` through the certification cache
    (:mod:`verify.formation.cache`: loaded and every certificate re-checked when nothing changed)."""
    if cache_dir is None:
        results = certify_controllers(formation, progress=progress)
    else:
        results, _ = CertificationCache(cache_dir).certify(
            formation, DomainOptions(), lambda: certify_controllers(formation, progress=progress), progress)
    loops = certify_sampled(formation, results, progress=progress) if sampled else None
    return sets_from_results(results, sampled=loops)


def _box(formation: Formation, ctrl, half: tuple[float, float, float], certified: bool, source: str) -> BoxRegion:
    e_l, e_psi, e_theta = half
    lo, hi = sampled_kind(ctrl).goal_box(ctrl, (e_l, e_psi, min(e_theta, math.pi)))
    return BoxRegion(state_names(ctrl), lo, hi, certified, source)


def domain_region(formation: Formation, sets: CertifiedSets) -> BoxRegion:
    """The certified domain of ``sets.controller`` as a box in its sampled coordinates."""
    if sets.domain is None:
        raise InputError(f"controller '{sets.controller}': no certified domain ({sets.verdict})")
    return _box(formation, formation.controller(sets.controller), sets.domain, sets.certified,
                f"certified domain ({sets.source})")


def goal_region(formation: Formation, sets: CertifiedSets) -> BoxRegion:
    """The certified goal of ``sets.controller`` as a box in its sampled coordinates."""
    if sets.goal is None:
        raise InputError(f"controller '{sets.controller}': no certified goal ({sets.verdict})")
    return _box(formation, formation.controller(sets.controller), sets.goal, sets.certified,
                f"certified goal ({sets.source})")


def widened(region: BoxRegion, factor: float, variable: str = "e_theta", certified: bool = True) -> BoxRegion:
    """``region`` with ``variable``'s half-width times ``factor`` (angles capped at pi), marked ``certified``.

    For testing the alarms: a deliberately wrong "certified" region must be refuted.
    """
    k = region.names.index(variable)
    lo, hi = list(region.lower), list(region.upper)
    mid, half = (lo[k] + hi[k]) / 2, (hi[k] - lo[k]) / 2 * factor
    if variable in ("psi", "e_theta"):
        half = min(half, math.pi)
    lo[k], hi[k] = mid - half, mid + half
    return BoxRegion(region.names, tuple(lo), tuple(hi), certified, f"{factor:g} x {variable} of {region.source}")


def reference_inputs(formation: Formation, **kwargs) -> ReferenceInputs:
    """The reference input bounds the certificates assume (``formation.assumptions``)."""
    a = formation.assumptions
    return ReferenceInputs(a.V_min, a.V_max, a.W_max, **kwargs)


def _leader_chain(formation: Formation, ctrl) -> list[str]:
    """Controllers (desired mode) of ``ctrl``'s transitive leaders that are followers, leaders first."""
    desired = dict(formation.mode(formation.desired_mode).assignment)
    chain: list[str] = []

    def visit(robot: str, seen: frozenset):
        if robot == formation.reference.robot or robot in seen or robot not in desired:
            return
        cname = desired[robot]
        for ld in formation.controller(cname).leaders:
            visit(ld, seen | {robot})
        if cname not in chain:
            chain.append(cname)

    for ld in ctrl.leaders:
        visit(ld, frozenset({ctrl.robot}))
    return chain


def certified_campaign(formation: Formation, certified: dict[str, CertifiedSets],
                       reference: ReferenceInputs | None = None
                       ) -> tuple[dict[str, BoxRegion], dict[str, ControllerSetup], list[str]]:
    """Regions, setups and notes for :func:`verify.crosscheck.montecarlo.run_montecarlo` from certified sets.

    Every SBC/SSC controller with a certified domain and goal gets its domain as the (certified)
    region and a setup: its goal, each follower-leader's goal (the leader's desired-mode controller;
    a leader without a certified goal stays at its desired place, with a note) and the reference
    input bounds (default :func:`reference_inputs`). Controllers without certified sets get no
    region (the engine then uses an uncertified default box) and a note.
    """
    reference = reference if reference is not None else reference_inputs(formation)
    regions: dict[str, BoxRegion] = {}
    setups: dict[str, ControllerSetup] = {}
    notes: list[str] = []
    for ctrl in formation.controllers:
        if ctrl.kind not in sampled_kinds():
            continue
        sets = certified.get(ctrl.name)
        if sets is None or not sets.certified:
            why = "not in the composition report" if sets is None else f"{sets.verdict}, no certified domain/goal"
            notes.append(f"{ctrl.name}: {why}; default box, no alarms")
            continue
        leaders = []
        for cname in _leader_chain(formation, ctrl):
            lsets = certified.get(cname)
            if lsets is None or not lsets.certified:
                notes.append(f"{ctrl.name}: leader controller {cname} has no certified goal; its robot starts at "
                             f"its desired place")
                continue
            leaders.append((cname, goal_region(formation, lsets)))
        regions[ctrl.name] = domain_region(formation, sets)
        claim, why = robust_claim(formation, sets)
        setups[ctrl.name] = ControllerSetup(goal_region(formation, sets), tuple(leaders), reference, claim, why)
    return regions, setups, notes


def robust_claim(formation: Formation, sets: CertifiedSets) -> tuple[RobustClaim | None, str]:
    """The controller's sampled-loop certificate as a :class:`sim.robust_check.RobustClaim`, or None and why not.

    Only a CERTIFIED sampled-loop row becomes a claim (its verdict comes from the checker; nothing here
    decides one). The reference's change per period is checked only when the leader is the reference robot (a
    follower-leader holds its inputs over the period, as the certificate assumes and the simulator does).
    """
    s = sets.sampled
    if s is None:
        return None, "no sampled-loop certificate (the report has no sampled_loop block: --no-sampled?)"
    if not s.certified:
        if s.verdict == "CERTIFIED":
            return None, "the sampled-loop row lacks its period or its leader_envelope (regenerate the report)"
        return None, f"sampled loop {s.verdict}: {s.reason or 'no reason recorded'}"
    ctrl = formation.controller(sets.controller)
    if s.leader not in ctrl.leaders:
        return None, f"the sampled-loop row's leader {s.leader} is not a leader of {ctrl.name}"
    domain = _box(formation, ctrl, s.domain, True, f"sampled-loop domain ({sets.source})")
    goal = _box(formation, ctrl, s.goal, True, f"sampled-loop robust goal ({sets.source})")
    v_lo, v_hi, w = s.leader_envelope
    change = s.reference_change if s.leader == formation.reference.robot else None
    return RobustClaim(domain, goal, s.period, s.errors, s.leader, (v_lo, v_hi), w, change,
                       f"sampled-loop certificate ({sets.source})"), ""
