"""Each controller's certified domain and goal, follower by follower (a cascade over the graph).

For a leader-following controller the state is (output errors, orientation error ``e``). Its

* **domain** is :math:`D = \\{|e_l| \\le E_l, |e_\\psi| \\le E_\\psi, 1 - \\cos e \\le \\rho_D\\}` and its
* **goal** is :math:`G = \\{|e_l| \\le \\varepsilon_l, |e_\\psi| \\le \\varepsilon_\\psi, 1 - \\cos e \\le \\rho_G\\}`.

The outputs decay exactly and monotonically (``eq5``/``eq8`` of ``verify derive``), so the output
boxes are invariant and the small one is reached in finite time. Two exact ``angle_band``
certificates settle the orientation: with outputs in the large box, :math:`\\{1-\\cos e \\le \\rho_D\\}`
is invariant (``domain``); with outputs in the small box, every trajectory from it enters
:math:`\\{1 - \\cos e \\le \\rho_G\\}` in finite time and stays (``goal``). Both hold for every
time-varying leader input inside the leader's envelope: the theorems' bounds for the reference
robot, or the envelope certified (``angle_bound``) for a leader that is itself a follower in its goal.

Cascade assumption (the paper's "R2 has already reached its equilibrium point"): a follower's
certificates use its leaders' *goal* envelopes, so an n-robot formation is certified follower by
follower and the cost is linear in the number of followers.
"""

from __future__ import annotations

import multiprocessing

from hybrid.formation import Formation, toposort
from proofs.verdict import Verdict

from .internal import Envelope
from .kinds import CERTIFIERS, CertifyContext, certifier_of
from .kinds.sbc import certify_sbc
from .kit import (
    DOMAIN_BAND,
    BandScan,
    ControllerResult,
    DomainOptions,
    Region,
    reference_envelope,
    scan_band,
    union_envelope,
)
from .vertex_scan import single_threaded_blas

# The pipelines are per kind (verify/formation/kinds/), their pieces in verify/formation/kit.py; the names
# below stay importable from here for the code that reads the results (DOMAIN_BAND: the sampled loop's).
__all__ = ["DomainOptions", "Region", "BandScan", "ControllerResult", "scan_band", "certify_sbc",
           "certify_controllers", "reference_envelope", "DOMAIN_BAND"]


def certify_controllers(formation: Formation, options: DomainOptions = DomainOptions(),
                        progress=None, workers: int = 1) -> dict[str, ControllerResult]:
    """Certify every controller of every follower, leaders first (the cascade).

    Each controller is certified by its kind's :class:`verify.formation.kinds.KindCertifier`
    (:data:`verify.formation.kinds.CERTIFIERS`), once every leader it follows has a certified goal envelope.

    Parameters
    ----------
    formation : Formation
        The config.
    options : DomainOptions
        Domain and goal sizes, scan grid, back-offs, input limits.
    progress : callable or None
        Called with one line per controller.
    workers : int
        Processes certifying at once. The cascade is cut into waves (the robots whose leaders all have
        envelopes); the controllers of a wave are independent of each other, so with ``workers > 1`` they
        run in forked worker processes. The results are the same as with one worker, in the same order.

    Returns
    -------
    dict
        Controller name -> :class:`ControllerResult`.

    Raises
    ------
    verify.formation.kinds.UnknownKindError
        When a controller's kind has no registered certifier (before any certification runs).
    """
    for ctrl in formation.controllers:
        certifier_of(ctrl.kind)  # an unregistered kind is an error up front, never a silent skip
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    with single_threaded_blas():
        return _certify_cascade(formation, options, progress, workers)


def _certify_cascade(formation: Formation, options: DomainOptions, progress, workers: int
                     ) -> dict[str, ControllerResult]:
    edges = [(ld, c.robot) for c in formation.controllers for ld in c.leaders]
    order = [r for r in toposort([r.name for r in formation.robots], edges) if r != formation.reference.robot]
    envelopes: dict[str, Envelope] = {formation.reference.robot: reference_envelope(formation)}
    leaders = frozenset(ld for c in formation.controllers for ld in c.leaders)
    results: dict[str, ControllerResult] = {}
    ctx = CertifyContext(formation, envelopes, results, options, leaders)
    # one robot at a time, as the cascade reads; with workers, every robot whose leaders are done at once
    waves = _waves(formation, order) if workers > 1 else [[robot] for robot in order]
    for wave in waves:
        todo = [ctrl for robot in wave for ctrl in formation.palette(robot)]
        if workers > 1 and len(todo) > 1:
            if progress:
                progress(f"certifying {', '.join(c.name for c in todo)} on {min(workers, len(todo))} processes")
            for ctrl, res in zip(todo, _certify_forked(ctx, todo, workers), strict=True):
                results[ctrl.name] = res
        else:
            for ctrl in todo:
                if progress:
                    progress(f"certifying {ctrl.name} ({ctrl.kind}) of {ctrl.robot}")
                results[ctrl.name] = _certify_one(ctx, ctrl)
        for robot in wave:
            robot_envs = [results[c.name].envelope for c in formation.palette(robot)
                          if results[c.name].envelope is not None]
            if robot_envs and len(robot_envs) == len([c for c in formation.palette(robot) if c.leaders]):
                envelopes[robot] = union_envelope(robot_envs)
    return results


def _certify_one(ctx: CertifyContext, ctrl) -> ControllerResult:
    missing = [ld for ld in ctrl.leaders if ld not in ctx.envelopes]
    if missing:
        why = f"leader(s) {', '.join(missing)} have no certified goal envelope"
        return ControllerResult(ctrl.name, ctrl.robot, ctrl.kind, Verdict.INCONCLUSIVE, why, None, None, None)
    return CERTIFIERS[ctrl.kind].certify(ctx, ctrl)


def _waves(formation: Formation, order: list[str]) -> list[list[str]]:
    """The cascade as waves: each robot in the first wave after every robot it follows."""
    level: dict[str, int] = {formation.reference.robot: -1}
    for robot in order:
        level[robot] = 1 + max((level.get(ld, -1) for c in formation.palette(robot) for ld in c.leaders), default=-1)
    waves: dict[int, list[str]] = {}
    for robot in order:
        waves.setdefault(level[robot], []).append(robot)
    return [waves[k] for k in sorted(waves)]


#: what a forked worker certifies from (set just before the fork, so nothing is pickled on the way in)
_FORK_STATE: dict = {}


def _certify_forked_task(index: int) -> ControllerResult:
    return _certify_one(_FORK_STATE["ctx"], _FORK_STATE["todo"][index])


def _certify_forked(ctx: CertifyContext, todo: list, workers: int) -> list[ControllerResult]:
    """``todo`` certified in forked processes; the results in ``todo``'s order."""
    _FORK_STATE.update(ctx=ctx, todo=todo)
    try:
        with multiprocessing.get_context("fork").Pool(min(workers, len(todo))) as pool:
            return pool.map(_certify_forked_task, range(len(todo)), chunksize=1)
    finally:
        _FORK_STATE.clear()
