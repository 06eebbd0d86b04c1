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

# The pipelines are per kind (verify/formation/kinds/), their pieces in verify/formation/kit.py; the names
# below stay importable from here for the code that reads the results (DOMAIN_BAND: the sampled loop's).
__all__ = ["DomainOptions", "Region", "BandScan", "ControllerResult", "scan_band", "certify_sbc",
           "certify_controllers", "reference_envelope", "DOMAIN_BAND"]


def certify_controllers(formation: Formation, options: DomainOptions = DomainOptions(),
                        progress=None) -> dict[str, ControllerResult]:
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
    edges = [(ld, c.robot) for c in formation.controllers for ld in c.leaders]
    order = toposort([r.name for r in formation.robots], edges)
    envelopes: dict[str, Envelope] = {formation.reference.robot: reference_envelope(formation)}
    leaders = frozenset(ld for c in formation.controllers for ld in c.leaders)
    results: dict[str, ControllerResult] = {}
    ctx = CertifyContext(formation, envelopes, results, options, leaders)
    for robot in order:
        if robot == formation.reference.robot:
            continue
        robot_envs = []
        for ctrl in formation.palette(robot):
            if progress:
                progress(f"certifying {ctrl.name} ({ctrl.kind}) of {robot}")
            missing = [ld for ld in ctrl.leaders if ld not in envelopes]
            if missing:
                why = f"leader(s) {', '.join(missing)} have no certified goal envelope"
                res = ControllerResult(ctrl.name, robot, ctrl.kind, Verdict.INCONCLUSIVE, why, None, None, None)
            else:
                res = CERTIFIERS[ctrl.kind].certify(ctx, ctrl)
            results[ctrl.name] = res
            if res.envelope is not None:
                robot_envs.append(res.envelope)
        if robot_envs and len(robot_envs) == len([c for c in formation.palette(robot) if c.leaders]):
            envelopes[robot] = union_envelope(robot_envs)
    return results
